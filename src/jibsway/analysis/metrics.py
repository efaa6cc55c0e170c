"""Metrics of a trajectory, as pure functions of arrays, and the metrics derived from them.

Conventions: ``t`` (N,), states ``x`` (N, 10) in SI with angles in rad, inputs ``u`` (N, 3).
Angles are reported in degrees (a documented boundary: tables and reports).

The derived metrics (:data:`DERIVED_METRICS`) combine columns of :data:`METRIC_NAMES`:

- ``reaching_time_s``: the largest ``t_r`` of the three actuated axes (NaN if one never
  settles), the paper's "maximum of reaching time";
- ``positioning_time_s``: the larger ``t_r`` of the jib and the trolley (NaN if one never
  settles), what C5 means by LQR "barely positions";
- ``input_settling_time_s``: the largest ``t_c`` of the three inputs;
- ``largest_swing_deg``: ``max(theta1m, theta2m)``;
- ``residual_swing_deg``: the largest swing after the reference ends.

:func:`score` is the value ``jibsway identify`` and ``jibsway tune`` use: a time that
is never reached within the run (NaN) counts as the run's duration, the latest it could
have been, so a run that does not settle scores worse than one that settles at the end.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Mapping
from typing import Any, ParamSpec, TypeVar

import numpy as np

from ..engine.metric_names import (  # shared with the compiled form (engine/metrics_kernel)
    HOLD as HOLD,
)
from ..engine.metric_names import METRIC_NAMES as METRIC_NAMES
from ..engine.metric_names import SETTLED_FLOOR as SETTLED_FLOOR
from ..engine.metric_names import SETTLED_SPEED as SETTLED_SPEED
from ..engine.metric_names import SETTLING_BAND as SETTLING_BAND
from ..engine.result import SimulationResult
from ..model.reference import Reference
from .verdict import REACHED, cause

P = ParamSpec("P")
R = TypeVar("R")
AXES = ("alpha", "x", "l")
INPUTS = ("T", "Fx", "Fl")


def final_errors(x: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """Signed error ``q_i(t_end) - target_i`` of the three actuated axes (SI)."""
    return x[-1, :3] - targets


def max_swing_deg(x: np.ndarray) -> tuple[float, float]:
    """Largest ``|theta1|`` and ``|theta2|`` over the run [deg]."""
    return (
        float(np.degrees(np.max(np.abs(x[:, 3])))),
        float(np.degrees(np.max(np.abs(x[:, 4])))),
    )


def residual_swing_deg(t: np.ndarray, x: np.ndarray, after: float) -> tuple[float, float]:
    """Largest ``|theta1|``, ``|theta2|`` for ``t >= after`` [deg] (NaN if no such sample)."""
    mask = t >= after - 1e-12
    if not np.any(mask):
        return (math.nan, math.nan)
    return (
        float(np.degrees(np.max(np.abs(x[mask, 3])))),
        float(np.degrees(np.max(np.abs(x[mask, 4])))),
    )


def rms(t: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Root mean square over time of each column of ``y`` (trapezoidal rule)."""
    span = t[-1] - t[0]
    if span <= 0:
        return np.sqrt(np.mean(y**2, axis=0))
    return np.sqrt(np.trapezoid(y**2, t, axis=0) / span)


def total_variation(y: np.ndarray) -> np.ndarray:
    """Sum of ``|y_{k+1} - y_k|`` of each column (a measure of chattering)."""
    return np.sum(np.abs(np.diff(y, axis=0)), axis=0)


def _quiet(fn: Callable[P, R]) -> Callable[P, R]:
    """Metrics of a run that blew up are inf, not a RuntimeWarning on stderr."""

    @functools.wraps(fn)
    def wrapped(*args: P.args, **kwargs: P.kwargs) -> R:
        with np.errstate(over="ignore", invalid="ignore"):
            return fn(*args, **kwargs)

    return wrapped


@_quiet
def basic_metrics(result: SimulationResult, reference: Reference) -> dict[str, Any]:
    """What ``metrics.json`` holds: status, ``reached`` and ``cause``
    (:mod:`~jibsway.analysis.verdict`), every :func:`table2_row` metric under its name,
    the derived metrics of :data:`DERIVED_METRICS`, and the signed final errors.

    The names and values are those of ``table2_row`` (and of a sweep's ``runs.parquet``);
    a time never reached within the run is NaN (``null`` in JSON), never inf.  The flags
    ``settled_*`` are booleans here (1.0 and 0.0 in the numeric tables).
    """
    row = table2_row(result, reference)
    return metrics_of_row(result, reference, row, final_errors(result.x, reference.targets()))


def metrics_of_row(
    result: SimulationResult, reference: Reference, row: dict[str, float], err: np.ndarray
) -> dict[str, Any]:
    """:func:`basic_metrics` from a run's :func:`table2_row` and signed final errors ``err``
    (SI): the one place that orders ``metrics.json``'s keys, for runs kept whole and streamed
    (:class:`~jibsway.analysis.streaming.RunningMetrics`) alike."""
    t_r = [row[f"t_r_{a}"] for a in AXES]
    why = cause(result.status.value, (e.name for e in result.events), t_r)
    out: dict[str, Any] = {
        **result.summary(),
        "reached": why == REACHED,  # analysis/verdict.py: the one definition
        "cause": why,
        **{k: (bool(v) if k.startswith("settled_") else v) for k, v in row.items()},
        **{name: metric(row, name) for name in DERIVED_METRICS},
        # signed (e_s_* are their magnitudes): the side of the target the axis stopped on
        "final_error_alpha_deg": float(np.degrees(err[0])),
        "final_error_x_m": float(err[1]),
        "final_error_l_m": float(err[2]),
        "reference_end_s": reference.end_time,
    }
    return out


# name -> (the columns it combines, whether one NaN column makes it NaN)
DERIVED_METRICS: dict[str, tuple[tuple[str, ...], bool]] = {
    "reaching_time_s": (("t_r_alpha", "t_r_x", "t_r_l"), True),
    "positioning_time_s": (("t_r_alpha", "t_r_x"), True),
    "input_settling_time_s": (("t_c_alpha", "t_c_x", "t_c_l"), True),
    "largest_swing_deg": (("theta1m_deg", "theta2m_deg"), False),
    "residual_swing_deg": (("theta1_residual_deg", "theta2_residual_deg"), False),
}

SCORE_NAMES: tuple[str, ...] = (*METRIC_NAMES, *DERIVED_METRICS)
"""Every metric name a fit target or a tuning objective may use."""

TIME_NAMES: frozenset[str] = frozenset(
    n for n in SCORE_NAMES if n.startswith(("t_r_", "t_c_")) or n.endswith("_time_s")
)
"""The metrics that are times, NaN when never reached."""


def metric(metrics: Mapping[str, float], name: str) -> float:
    """The metric ``name`` of a run (Table 2 or derived); NaN where it is undefined."""
    if name in DERIVED_METRICS:
        columns, strict = DERIVED_METRICS[name]
        values = [float(metrics.get(c, math.nan)) for c in columns]
        if strict and any(math.isnan(v) for v in values):
            return math.nan
        finite = [v for v in values if not math.isnan(v)]
        return max(finite) if finite else math.nan
    return float(metrics.get(name, math.nan))


def score(metrics: Mapping[str, float], name: str, duration: float) -> float:
    """:func:`metric`, with a time never reached within the run counted as ``duration``."""
    value = metric(metrics, name)
    if math.isnan(value) and name in TIME_NAMES:
        return float(duration)
    return value


def settling_time(t: np.ndarray, y: np.ndarray, final: float, band: float) -> float:
    """First time after which ``|y - final| <= band`` holds to the end (NaN if it never does).

    Returns ``t[0]`` if it holds throughout, and NaN if it does not hold at the last sample.
    """
    outside = np.abs(y - final) > band
    if not np.any(outside):
        return float(t[0])
    last = int(np.flatnonzero(outside)[-1])
    if last + 1 >= t.size:
        return math.nan
    return float(t[last + 1])


def reaching_times(t: np.ndarray, x: np.ndarray, reference: Reference) -> np.ndarray:
    """Table 2's ``t_r`` per actuated axis: settling into 2 % of the move around the target.

    The paper does not define it; 2 % of ``|q_d - q_0|`` is the usual settling band, and with
    it the paper's RASMC value (5.07 s, just after t_d = 5 s) is a plausible reading.  NaN
    where the axis never settles within the run.
    """
    targets = reference.targets()
    band = axis_bands(reference)
    out = np.empty(3)
    for i in range(3):
        out[i] = settling_time(t, x[:, i], targets[i], float(band[i]))
    return out


def axis_bands(reference: Reference) -> np.ndarray:
    """The 2 % settling band of each actuated axis: of ``|q_d - q_0|``, or 0.02 (SI) if no move."""
    moves = np.abs(reference.targets() - reference.starts())
    return np.where(moves > 0, SETTLING_BAND * moves, SETTLING_BAND)


def settled(t: np.ndarray, x: np.ndarray, reference: Reference) -> np.ndarray:
    """Per actuated axis: has the run settled, so that its final error is a steady-state error?

    The rule: over the last ``HOLD`` (1 s) of the run, the axis stays within its 2 % band
    (the band of :func:`reaching_times`) of its final value, and its speed stays below
    ``SETTLED_SPEED`` (a tenth) of that band per second *and* a tenth of its final error
    per second (an error below ``SETTLED_FLOOR``, 1 %, of the band counts as 1 % of it): it
    would need at least ten seconds to drift across the band, and at least ten seconds to
    change its final error by that error's own size.  The second bound is why: a final error
    a third of the band in size that still shrinks by a quarter of itself per second (a
    trolley 3 mm off at 0.69 mm/s, its band 10 mm) is a snapshot of a transient, not a
    steady state, although it moves slower than a tenth of the band per second.  A stall
    far from the target has settled (its error is steady relative to itself); whether the
    axis is inside the band of the target is what ``t_r`` says.  An axis still sweeping
    towards its target, or through it, has not settled, and its final error is a snapshot.
    A run shorter than ``HOLD`` has not settled.
    """
    out = np.zeros(3, dtype=bool)
    if t.size == 0 or t[-1] - t[0] < HOLD - 1e-12:
        return out
    window = t >= t[-1] - HOLD - 1e-12
    band = axis_bands(reference)
    err = np.abs(x[-1, :3] - reference.targets())
    for i in range(3):
        steady = np.all(np.abs(x[window, i] - x[-1, i]) <= band[i])
        limit = settled_speed(float(band[i]), float(err[i]))
        slow = np.all(np.abs(x[window, 5 + i]) <= limit)
        out[i] = bool(steady and slow)
    return out


def settled_speed(band: float, final_error: float) -> float:
    """The largest speed of a settled axis (units of the axis per s): a tenth per second of
    its band and of its final error (at least ``SETTLED_FLOOR`` of the band) [band units]."""
    return SETTLED_SPEED * min(band, max(final_error, SETTLED_FLOOR * band))


def input_settling_times(t: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Our reading of the paper's undefined "computational time" ``t_c``, per input.

    The time after which each input stays within 2 % of its largest magnitude around its
    final value: when the controller has finished working on that axis.  The paper reports
    ``t_c`` as a time that RASMC shortens by 31-62 %, so it is a convergence time, not CPU
    time (the most complex law would not be the fastest to compute); C6's "outputs not near
    zero until about 15 s" is the same idea.  The final value is the last sample's, so an
    input counts as settled only if it then stays in the band for ``HOLD`` seconds before
    the run ends (NaN otherwise): a still-drifting input is not settled just before the end.
    """
    out = np.empty(3)
    for i in range(3):
        peak = float(np.max(np.abs(u[:, i])))
        ts = settling_time(t, u[:, i], float(u[-1, i]), SETTLING_BAND * max(peak, 1e-12))
        out[i] = ts if ts <= t[-1] - HOLD else math.nan
    return out


def overshoot(x: np.ndarray, reference: Reference) -> np.ndarray:
    """Largest excursion beyond the target in the direction of the move, per axis (SI, >= 0)."""
    targets = reference.targets()
    direction = np.sign(targets - reference.starts())
    out = np.empty(3)
    for i in range(3):
        d = direction[i] if direction[i] != 0 else 1.0
        out[i] = max(0.0, float(np.max(d * (x[:, i] - targets[i]))))
    return out


def effort(t: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Control effort ``integral of u_i^2 dt`` per input."""
    return np.trapezoid(u**2, t, axis=0)


@_quiet
def table2_row(result: SimulationResult, reference: Reference) -> dict[str, float]:
    """The paper's Table 2 columns for one run, then the extra metrics (see docs)."""
    t, x, u = result.t, result.x, result.u
    tr = reaching_times(t, x, reference)
    tc = input_settling_times(t, u)
    es = np.abs(final_errors(x, reference.targets()))
    th1, th2 = max_swing_deg(x)
    r1, r2 = residual_swing_deg(t, x, reference.end_time)
    ov = overshoot(x, reference)
    peak = np.max(np.abs(u), axis=0)
    root = rms(t, u)
    eff = effort(t, u)
    tv = total_variation(u)
    done = settled(t, x, reference)
    row = {
        "t_r_alpha": tr[0],
        "t_r_x": tr[1],
        "t_r_l": tr[2],
        "t_c_alpha": tc[0],
        "t_c_x": tc[1],
        "t_c_l": tc[2],
        "e_s_alpha_deg": float(np.degrees(es[0])),
        "e_s_x_m": es[1],
        "e_s_l_m": es[2],
        "theta1m_deg": th1,
        "theta2m_deg": th2,
        "theta1_residual_deg": r1,
        "theta2_residual_deg": r2,
        "overshoot_alpha_deg": float(np.degrees(ov[0])),
        "overshoot_x_m": ov[1],
        "overshoot_l_m": ov[2],
    }
    for i, name in enumerate(INPUTS):
        row[f"{name}_peak"] = float(peak[i])
        row[f"{name}_rms"] = float(root[i])
        row[f"{name}_effort"] = float(eff[i])
        row[f"{name}_chattering"] = float(tv[i])
    for i, name in enumerate(AXES):
        row[f"settled_{name}"] = float(done[i])  # 1.0: settled (rule: :func:`settled`)
    return {k: float(v) for k, v in row.items()}
