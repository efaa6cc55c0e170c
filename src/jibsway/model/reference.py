"""Reference trajectories: the cycloid (7) per actuated axis, and sequences of moves.

A move goes from ``start`` to ``target`` in ``t_d`` seconds beginning at ``t_start``::

    r(t) = (target - start) (tau / t_d - sin(2 pi tau / t_d) / (2 pi)) + start,  tau = t - t_start

It satisfies (4)-(6): zero velocity and acceleration at both ends.  A sequence of moves
(Remark 2, continuous positioning tasks) chains moves, each starting where the previous
one ended, no earlier than the previous one finished.

An axis may instead follow an operator's joystick: its ``speeds``, knots ``(t_k, v_k)``
of a piecewise-linear speed (zero before the first knot, held after the last), with
``r`` its exact integral from ``start`` and ``r_ddot`` its slope.  That is the reference
mode of an operator driving speed-mode drives (:mod:`jibsway.controllers.operator`);
:func:`operator_profile` makes the knots of an accelerate, hold, stop command with the
operator's reaction delays.

An axis may carry an input shaper (:mod:`jibsway.model.shaper`): its reference is then
``sum_i A_i r(t - t_i)``, the convolution of the sequence above with the impulse train,
and so are its velocity and acceleration.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

import numpy as np

from .._jit import kernel
from .._validate import nonnegative, positive, real
from ..errors import InputError

AXES = ("alpha", "x", "l")


@dataclass(frozen=True)
class Move:
    """One cycloidal move (7) of one axis.

    Parameters
    ----------
    target
        Final value (rad for alpha, m for x and l).
    t_d
        Duration of the move [s], > 0.
    t_start
        Time the move begins [s], >= 0.
    """

    target: float
    t_d: float = 5.0
    t_start: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "target", real("target", self.target))
        object.__setattr__(self, "t_d", positive("t_d", self.t_d))
        object.__setattr__(self, "t_start", nonnegative("t_start", self.t_start))


UNSHAPED = ((0.0, 1.0),)


@dataclass(frozen=True)
class AxisReference:
    """Reference of one actuated axis: a start value and zero or more moves in time order.

    ``impulses`` is the input shaper's impulse train ``((t_i, A_i), ...)`` (times from 0 in
    increasing order, positive amplitudes summing to 1); the default single unit impulse
    leaves the reference as it is.
    """

    start: float
    moves: tuple[Move, ...] = field(default_factory=tuple)
    impulses: tuple[tuple[float, float], ...] = UNSHAPED
    speeds: tuple[tuple[float, float], ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "start", real("start", self.start))
        object.__setattr__(self, "moves", tuple(self.moves))
        knots = tuple(
            (nonnegative(f"speeds[{i}].t", t), real(f"speeds[{i}].v", v))
            for i, (t, v) in enumerate(self.speeds)
        )
        object.__setattr__(self, "speeds", knots)
        if knots and self.moves:
            raise InputError("speeds", "an axis follows either moves or speeds, not both")
        for i, (a, b) in enumerate(itertools.pairwise(k[0] for k in knots)):
            if not b > a:
                raise InputError(
                    f"speeds[{i + 1}].t", f"times must increase, got {b:g} after {a:g}"
                )
        imp = tuple((float(t), float(a)) for t, a in self.impulses)
        object.__setattr__(self, "impulses", imp)
        times = [t for t, _ in imp]
        if not imp or times[0] != 0.0 or any(b <= a for a, b in itertools.pairwise(times)):
            raise InputError("impulses", "times must start at 0 and increase")
        amps_ok = all(a > 0 and math.isfinite(t) for t, a in imp)
        if not amps_ok or abs(sum(a for _, a in imp) - 1.0) > 1e-9:
            raise InputError("impulses", "amplitudes must be positive and sum to 1")
        end = 0.0
        for i, mv in enumerate(self.moves):
            if mv.t_start < end - 1e-12:
                raise InputError(
                    f"moves[{i}].t_start",
                    f"must be >= {end:g} s, the end of the previous move, got {mv.t_start:g}",
                )
            end = mv.t_start + mv.t_d

    def table(self) -> np.ndarray:
        """Rows ``[t_start, t_d, from, to]`` for the kernel."""
        rows = []
        prev = self.start
        for mv in self.moves:
            rows.append((mv.t_start, mv.t_d, prev, mv.target))
            prev = mv.target
        return np.array(rows, dtype=np.float64).reshape(-1, 4)

    def knot_table(self) -> np.ndarray:
        """Rows ``[t_k, v_k, r(t_k)]`` of the speed knots (the kernel's columns 6-8)."""
        rows = []
        r = self.start
        for i, (t, v) in enumerate(self.speeds):
            if i > 0:
                t0, v0 = self.speeds[i - 1]
                r += 0.5 * (v0 + v) * (t - t0)
            rows.append((t, v, r))
        return np.array(rows, dtype=np.float64).reshape(-1, 3)

    @property
    def final(self) -> float:
        """Value after the last move (or the last speed knot; a last speed that is not zero
        keeps the axis moving, and this is its value at that knot)."""
        if self.speeds:
            return float(self.knot_table()[-1, 2])
        return self.moves[-1].target if self.moves else self.start

    @property
    def end_time(self) -> float:
        """Time the last move ends (or the last speed knot), the shaper's duration included
        (0 without moves)."""
        if self.speeds:
            return self.speeds[-1][0] + self.impulses[-1][0]
        if not self.moves:
            return 0.0
        return self.moves[-1].t_start + self.moves[-1].t_d + self.impulses[-1][0]


@dataclass(frozen=True)
class Reference:
    """References of the three actuated axes (alpha, x, l), SI units."""

    alpha: AxisReference
    x: AxisReference
    l: AxisReference

    def tables(self) -> tuple[np.ndarray, np.ndarray]:
        """``(moves (3, K, 10), counts (3,))`` for :func:`reference_eval`.

        Row ``k`` of axis ``a`` holds move ``k`` (``[t_start, t_d, from, to]``, the first
        ``counts[a]`` rows), in columns 4-5 impulse ``k`` of the axis's shaper
        (``[t_k, A_k]``; ``A = 0`` past the last impulse) and in columns 6-9 speed knot
        ``k`` (``[t_k, v_k, r(t_k), 1]``; column 9 is 0 past the last knot).
        """
        axes = (self.alpha, self.x, self.l)
        tabs = [ax.table() for ax in axes]
        knots = [ax.knot_table() for ax in axes]
        k = max(
            1,
            *(t.shape[0] for t in tabs),
            *(len(ax.impulses) for ax in axes),
            *(kn.shape[0] for kn in knots),
        )
        moves = np.zeros((3, k, 10), dtype=np.float64)
        counts = np.zeros(3, dtype=np.int64)
        for i, (t, ax) in enumerate(zip(tabs, axes, strict=True)):
            moves[i, : t.shape[0], :4] = t
            counts[i] = t.shape[0]
            moves[i, : len(ax.impulses), 4:6] = ax.impulses
            moves[i, : knots[i].shape[0], 6:9] = knots[i]
            moves[i, : knots[i].shape[0], 9] = 1.0
        return moves, counts

    def starts(self) -> np.ndarray:
        """Start values of the three axes."""
        return np.array([self.alpha.start, self.x.start, self.l.start], dtype=np.float64)

    def targets(self) -> np.ndarray:
        """Final values of the three axes."""
        return np.array([self.alpha.final, self.x.final, self.l.final], dtype=np.float64)

    @property
    def end_time(self) -> float:
        """Time the last move of any axis ends."""
        return max(self.alpha.end_time, self.x.end_time, self.l.end_time)

    def evaluate(self, t: np.ndarray | float) -> np.ndarray:
        """Reference, velocity and acceleration at times ``t``: shape (len(t), 9)."""
        ts = np.atleast_1d(np.asarray(t, dtype=np.float64))
        moves, counts = self.tables()
        starts = self.starts()
        out = np.empty((ts.size, 9))
        buf = np.empty(9)
        for i, ti in enumerate(ts):
            reference_eval(ti, moves, counts, starts, buf)
            out[i] = buf
        return out


@kernel(force_inline=True)
def reference_eval(
    t: float, moves: np.ndarray, counts: np.ndarray, starts: np.ndarray, out: np.ndarray
) -> None:
    """(7) ``out = [r (3), r_dot (3), r_ddot (3)]`` at time ``t``, shaped where an axis
    has a shaper: ``sum_k A_k r(t - t_k)`` over the impulses of :meth:`Reference.tables`.

    An unshaped axis has the one impulse ``(0, 1)``, and ``1.0 * r(t - 0.0)`` is ``r(t)``
    to the bit.
    """
    for a in range(3):
        r = 0.0
        rd = 0.0
        rdd = 0.0
        for k in range(moves.shape[1]):
            amp = moves[a, k, 5]
            if amp == 0.0:
                break
            rk, rdk, rddk = _cycloids(t - moves[a, k, 4], moves, counts[a], starts[a], a)
            if k == 0:  # assigned, not added to 0.0, which would turn -0.0 into 0.0
                r = amp * rk
                rd = amp * rdk
                rdd = amp * rddk
            else:
                r += amp * rk
                rd += amp * rdk
                rdd += amp * rddk
        out[a] = r
        out[3 + a] = rd
        out[6 + a] = rdd


@kernel(force_inline=True)
def _cycloids(
    t: float, moves: np.ndarray, count: int, start: float, a: int
) -> tuple[float, float, float]:
    """(7) The sequence of moves of axis ``a``: ``(r, r_dot, r_ddot)`` at time ``t``."""
    two_pi = 2.0 * math.pi
    r = start
    rd = 0.0
    rdd = 0.0
    for k in range(count):
        t0 = moves[a, k, 0]
        if t < t0:
            break
        td = moves[a, k, 1]
        q0 = moves[a, k, 2]
        q1 = moves[a, k, 3]
        tau = t - t0
        if tau >= td:
            r = q1
            rd = 0.0
            rdd = 0.0
        else:
            dq = q1 - q0
            w = two_pi * tau / td
            r = dq * (tau / td - math.sin(w) / two_pi) + q0
            rd = dq * (1.0 - math.cos(w)) / td
            rdd = dq * two_pi * math.sin(w) / (td * td)
    if moves[a, 0, 9] != 0.0:
        return _speed_knots(t, moves, a)
    return r, rd, rdd


@kernel(force_inline=True)
def _speed_knots(t: float, moves: np.ndarray, a: int) -> tuple[float, float, float]:
    """The speed knots of axis ``a`` (columns 6-9 of :meth:`Reference.tables`):
    ``(r, r_dot, r_ddot)`` at time ``t``, the speed linear between knots."""
    if t < moves[a, 0, 6]:
        return moves[a, 0, 8], 0.0, 0.0
    j = 0
    n = moves.shape[1]
    while j + 1 < n and moves[a, j + 1, 9] != 0.0 and t >= moves[a, j + 1, 6]:
        j += 1
    tau = t - moves[a, j, 6]
    v0 = moves[a, j, 7]
    if j + 1 < n and moves[a, j + 1, 9] != 0.0:
        slope = (moves[a, j + 1, 7] - v0) / (moves[a, j + 1, 6] - moves[a, j, 6])
    else:
        slope = 0.0
    return moves[a, j, 8] + v0 * tau + 0.5 * slope * tau * tau, v0 + slope * tau, slope


def operator_profile(
    speed: float, t_start: float, hold: float, push: float = 0.5, reaction: float = 0.3
) -> tuple[tuple[float, float], ...]:
    """Speed knots of an operator's command: at ``t_start + reaction`` [s] the joystick is
    pushed to ``speed`` [m/s, rad/s] over ``push`` [s], held ``hold`` [s] (from when the
    push began), and released over ``push`` seconds ``reaction`` late (an operator stops
    when they see the payload arrive, a reaction time after)."""
    real("speed", speed)
    nonnegative("t_start", t_start)
    positive("hold", hold)
    positive("push", push)
    nonnegative("reaction", reaction)
    if hold < push:
        raise InputError("hold", f"must be >= push ({push:g} s), got {hold:g}")
    t0 = t_start + reaction
    t1 = t0 + push
    t2 = t0 + hold + reaction
    knots = [(t0, 0.0), (t1, speed), (t2, speed), (t2 + push, 0.0)]
    if t0 > 0.0:
        knots.insert(0, (0.0, 0.0))
    return tuple(knots)
