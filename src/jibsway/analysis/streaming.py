"""``metrics.json`` of a streamed run, computed from every sample as the run goes.

:class:`RunningMetrics` is a sink (:mod:`jibsway.engine.stream`) that gives the numbers
of :func:`jibsway.analysis.metrics.basic_metrics` without the trajectory: maxima are
kept as maxima, the settling indices of ``t_r`` as the last sample outside each band, the
last ``HOLD`` seconds in a short tail, and the sums (trapezoidal rms and effort,
chattering) carried from chunk to chunk.  numpy sums a C-ordered ``(N, 3)`` array along its
first axis row by row, so carrying the sum gives the same floating-point result as one sum
over the whole run.

``t_c`` needs what only the end knows: the last sample of an input outside 2 % of its
largest magnitude around its final value.  That sample is, of the samples after it, either
strictly the largest or strictly the smallest (a later sample at least as far out on the
same side would be outside too), so each input keeps the samples that are strictly larger
(and those strictly smaller) than every later one, a record staircase, and the end tests
``basic_metrics``'s own expression on those alone.  The staircase is short for an input
that settles or oscillates (a few samples per swing back); only an input that moves the
same way at every step of the run keeps one entry per step, 16 bytes.

``tests/test_stream.py`` checks that every value equals ``basic_metrics``'s, bit for bit.
Every sample counts, whatever ``log_dt`` keeps in the trajectory file.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..engine.result import SimulationResult
from ..engine.stream import Block
from ..model.reference import Reference
from .metrics import (
    AXES,
    HOLD,
    INPUTS,
    SETTLING_BAND,
    axis_bands,
    metrics_of_row,
    settled_speed,
)


def _carry(acc: np.ndarray | None, rows: np.ndarray) -> np.ndarray:
    """``sum(axis=0)`` over everything seen so far and ``rows``, in order."""
    if acc is None:
        return rows.sum(axis=0)
    return np.vstack([acc[None, :], rows]).sum(axis=0)


class _Records:
    """The samples of one series strictly larger than every later one (NaN never counts).

    Held as a staircase, indices rising and values falling, in arrays that double as they
    fill; a chunk's maximum drops the entries it reaches, then its own records follow.
    """

    def __init__(self) -> None:
        self.k = np.zeros(64, dtype=np.int64)
        self.v = np.zeros(64)
        self.n = 0

    def add(self, k0: int, y: np.ndarray) -> None:
        later = np.fmax.accumulate(y[::-1])[::-1]  # the largest of y[j:], NaN skipped
        after = np.concatenate([later[1:], [-math.inf]])
        after[np.isnan(after)] = -math.inf  # nothing but NaN later: any number is a record
        top = later[0] if not np.isnan(later[0]) else -math.inf
        # the staircase's values fall: those above the chunk's maximum are a prefix
        self.n = int(np.searchsorted(-self.v[: self.n], -top, side="left"))
        new = np.flatnonzero(y > after)
        need = self.n + new.size
        if need > self.k.size:
            size = max(need, 2 * self.k.size)
            self.k = np.concatenate([self.k[: self.n], np.zeros(size - self.n, np.int64)])
            self.v = np.concatenate([self.v[: self.n], np.zeros(size - self.n)])
        self.k[self.n : need] = k0 + new
        self.v[self.n : need] = y[new]
        self.n = need


class RunningMetrics:
    """The metrics of ``basic_metrics`` of a run fed a block at a time.

    Parameters
    ----------
    reference
        The run's reference (targets, moves, end time).
    dt
        The integration step [s]: sample ``k`` is at ``t = k * dt``.
    """

    def __init__(self, reference: Reference, dt: float) -> None:
        self.reference = reference
        self.dt = dt
        self.targets = reference.targets()
        self.band = axis_bands(reference)
        self.direction = np.sign(self.targets - reference.starts())
        self.after = reference.end_time - 1e-12
        self.samples = 0
        self.t0 = math.nan
        self.swing = np.full(2, -math.inf)
        self.residual = np.full(2, -math.inf)
        self.any_residual = False
        self.outside = np.full(3, -1, dtype=np.int64)  # last sample outside the 2 % band
        self.over = np.full(3, -math.inf)
        self.peak = np.full(3, -math.inf)
        self.trap: np.ndarray | None = None
        self.tv: np.ndarray | None = None
        self.prev_t = math.nan
        self.prev_u: np.ndarray | None = None
        self.first_u: np.ndarray | None = None
        # per input: the samples above every later one, and (negated) those below
        self.highs = [_Records() for _ in INPUTS]
        self.lows = [_Records() for _ in INPUTS]
        self.tail_rows = math.ceil(HOLD / dt) + 3
        self.tail_t: np.ndarray = np.zeros(0)
        self.tail_x: np.ndarray = np.zeros((0, 10))

    def write(self, k0: int, block: Block) -> None:
        m = block.x.shape[0]
        if m == 0:
            return
        with np.errstate(over="ignore", invalid="ignore"):
            self._write(k0, block.x, block.u, m)

    def _write(self, k0: int, x: np.ndarray, u: np.ndarray, m: int) -> None:
        t = np.arange(k0, k0 + m) * self.dt
        if self.samples == 0:
            self.t0 = float(t[0])
            self.first_u = u[0].copy()
        self.samples += m
        self.swing = np.maximum(self.swing, np.max(np.abs(x[:, 3:5]), axis=0))
        mask = t >= self.after
        if np.any(mask):
            self.any_residual = True
            self.residual = np.maximum(self.residual, np.max(np.abs(x[mask, 3:5]), axis=0))
        for i in range(3):
            out = np.abs(x[:, i] - self.targets[i]) > self.band[i]
            if np.any(out):
                self.outside[i] = k0 + int(np.flatnonzero(out)[-1])
            d = self.direction[i] if self.direction[i] != 0 else 1.0
            self.over[i] = np.maximum(self.over[i], np.max(d * (x[:, i] - self.targets[i])))
            self.highs[i].add(k0, u[:, i])
            self.lows[i].add(k0, -u[:, i])
        self.peak = np.maximum(self.peak, np.max(np.abs(u), axis=0))
        # the trapezoid and the differences across the seam with the previous block
        tt = t if self.prev_u is None else np.concatenate([[self.prev_t], t])
        uu = u if self.prev_u is None else np.vstack([self.prev_u[None, :], u])
        if tt.size > 1:
            y = uu**2
            d = np.diff(tt)[:, None]
            self.trap = _carry(self.trap, d * (y[1:] + y[:-1]) / 2.0)
            self.tv = _carry(self.tv, np.abs(np.diff(uu, axis=0)))
        self.prev_t = float(t[-1])
        self.prev_u = u[-1].copy()
        self.tail_t = np.concatenate([self.tail_t, t])[-self.tail_rows :]
        self.tail_x = np.vstack([self.tail_x, x])[-self.tail_rows :]

    def close(self) -> None:
        """Nothing to finish: :meth:`metrics` reads the state."""

    def metrics(self, result: SimulationResult) -> dict[str, Any]:
        """The dict of ``basic_metrics(full result, reference)``; ``result`` is what the
        streamed ``simulate`` returned (status, message, events, warnings)."""
        with np.errstate(over="ignore", invalid="ignore"):
            return self._metrics(result)

    def _time_after(self, last: int) -> float:
        """:func:`~jibsway.analysis.metrics.settling_time` from the last sample outside."""
        if last < 0:
            return float(self.t0)
        if last + 1 >= self.samples:
            return math.nan
        return float(np.float64(last + 1) * self.dt)

    def _metrics(self, result: SimulationResult) -> dict[str, Any]:
        t_end = float(self.tail_t[-1])
        last = self.tail_x[-1]
        err = last[:3] - self.targets
        r1, r2 = (math.nan, math.nan)
        if self.any_residual:
            r1, r2 = (float(v) for v in np.degrees(self.residual))
        th1, th2 = (float(v) for v in np.degrees(self.swing))
        ov = [max(0.0, float(v)) for v in self.over]
        row: dict[str, float] = {}
        for i, name in enumerate(AXES):
            row[f"t_r_{name}"] = self._time_after(int(self.outside[i]))
        for i, name in enumerate(AXES):
            row[f"t_c_{name}"] = self._input_settling(i, t_end)
        es = np.abs(err)
        row |= {
            "e_s_alpha_deg": float(np.degrees(es[0])),
            "e_s_x_m": float(es[1]),
            "e_s_l_m": float(es[2]),
            "theta1m_deg": th1,
            "theta2m_deg": th2,
            "theta1_residual_deg": r1,
            "theta2_residual_deg": r2,
            "overshoot_alpha_deg": float(np.degrees(ov[0])),
            "overshoot_x_m": float(ov[1]),
            "overshoot_l_m": float(ov[2]),
        }
        span = t_end - self.t0
        if span <= 0 or self.trap is None:
            assert self.first_u is not None
            root = np.sqrt(np.mean(self.first_u[None, :] ** 2, axis=0))
        else:
            root = np.sqrt(self.trap / span)
        effort = self.trap if self.trap is not None else np.zeros(3)
        tv = self.tv if self.tv is not None else np.zeros(3)
        for i, name in enumerate(INPUTS):
            row[f"{name}_peak"] = float(self.peak[i])
            row[f"{name}_rms"] = float(root[i])
            row[f"{name}_effort"] = float(effort[i])
            row[f"{name}_chattering"] = float(tv[i])
        done = self._settled()
        for i, name in enumerate(AXES):
            row[f"settled_{name}"] = float(done[i])
        return metrics_of_row(result, self.reference, row, err)

    def _input_settling(self, i: int, t_end: float) -> float:
        """:func:`~jibsway.analysis.metrics.input_settling_times` of input ``i``."""
        assert self.prev_u is not None
        final = float(self.prev_u[i])
        band = SETTLING_BAND * max(float(self.peak[i]), 1e-12)
        last = -1
        for records, sign in ((self.highs[i], 1.0), (self.lows[i], -1.0)):
            y = sign * records.v[: records.n]
            out = np.flatnonzero(np.abs(y - final) > band)
            if out.size:
                last = max(last, int(records.k[out[-1]]))
        ts = self._time_after(last)
        return ts if ts <= t_end - HOLD else math.nan

    def _settled(self) -> np.ndarray:
        """:func:`jibsway.analysis.metrics.settled` on the tail of the run."""
        out = np.zeros(3, dtype=bool)
        t = self.tail_t
        if t.size == 0 or t[-1] - self.t0 < HOLD - 1e-12:
            return out
        window = t >= t[-1] - HOLD - 1e-12
        x = self.tail_x
        err = np.abs(x[-1, :3] - self.targets)
        for i in range(3):
            steady = np.all(np.abs(x[window, i] - x[-1, i]) <= self.band[i])
            limit = settled_speed(float(self.band[i]), float(err[i]))
            slow = np.all(np.abs(x[window, 5 + i]) <= limit)
            out[i] = bool(steady and slow)
        return out
