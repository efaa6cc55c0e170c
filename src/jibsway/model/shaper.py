"""Input shapers ZV, ZVD and EI: impulse trains that a reference is convolved with.

A shaped reference is ``r_s(t) = sum_i A_i r(t - t_i)`` with ``sum_i A_i = 1``: the
cycloidal move (7) split into time-shifted copies whose swing responses cancel at the
design frequency.  Its velocity and acceleration are the same sums of the shifted
derivatives, so the shaped reference is evaluated exactly (see
:func:`jibsway.model.reference.reference_eval`), and it ends ``t_n`` (the shaper's
duration) after the unshaped one.

Closed forms, for a mode of natural frequency ``omega`` [rad/s] and damping ratio ``zeta``
(Singer & Seering 1990; Singhose, Seering & Singer 1994)::

    omega_d = omega sqrt(1 - zeta^2),   T_d = 2 pi / omega_d,
    K = exp(-zeta pi / sqrt(1 - zeta^2))

    ZV    A = [1, K] / (1 + K)                     t = [0, T_d / 2]
    ZVD   A = [1, 2 K, K^2] / (1 + K)^2            t = [0, T_d / 2, T_d]
    EI    A = [(1 + V) / 4, (1 - V) / 2, (1 + V) / 4]   t = [0, T_d / 2, T_d]   (zeta = 0)

ZV leaves no residual vibration at ``omega``; ZVD also has zero slope there, so it
tolerates frequency errors: undamped, ``V = cos^2(pi r / 2)`` at ``r`` times ``omega``, at
most 5 % within +-14 % of ``omega`` (and over +-20 % of the rope length), 9.5 % at +-20 %
of ``omega``.  EI accepts the vibration ``V`` (the tolerance, default 5 %) at ``omega`` in
exchange for zeros on both sides, which keeps it at most ``V`` from 0.8003 to 1.1997
times ``omega`` (about +-20 %) for V = 5 %.  The damped EI has no closed form: with
``t_3 = T_d`` its amplitudes and ``t_2`` solve ``V(omega) = V_tol`` and zero vibration at
one frequency on each side of ``omega`` (5 equations, 5 unknowns), which gives the closed
form above at ``zeta = 0`` and agrees within 1e-3 with the polynomial curve fit of damped
EI shapers used in the input-shaping literature.

The residual vibration of an impulse train, relative to a single unit impulse (Singer &
Seering 1990), is::

    V(omega, zeta) = exp(-zeta omega t_n) sqrt(C^2 + S^2),
    C = sum_i A_i exp(zeta omega t_i) cos(omega_d t_i),  S = the same with sin

and, the plant being linear, it is also the residual swing of the shaped move relative
to the unshaped move.

References
----------
N. C. Singer and W. P. Seering, "Preshaping command inputs to reduce system vibration",
ASME J. Dyn. Syst. Meas. Control 112(1), 76-82, 1990.

W. Singhose, W. Seering and N. Singer, "Residual vibration reduction using vector
diagrams to generate shaped inputs", ASME J. Mech. Design 116(2), 654-659, 1994.

W. Singhose, S. Derezinski and N. Singer, "Extra-insensitive input shapers for
controlling flexible spacecraft", AIAA J. Guid. Control Dyn. 19(2), 385-391, 1996.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .._validate import choice, nonnegative, positive
from ..errors import InputError

SHAPERS = ("none", "zv", "zvd", "ei")
MAX_TOLERANCE = 0.25  # EI: beyond this the "vibration tolerance" is no longer small


def residual_vibration(
    times: np.ndarray, amplitudes: np.ndarray, omega: float, zeta: float = 0.0
) -> float:
    """Residual vibration ``V(omega, zeta)`` of an impulse train (module docstring)."""
    t = np.asarray(times, dtype=np.float64)
    a = np.asarray(amplitudes, dtype=np.float64)
    wd = omega * math.sqrt(1.0 - zeta * zeta)
    grow = np.exp(zeta * omega * (t - t[-1]))  # exp(-zeta omega t_n) folded in: no overflow
    return float(math.hypot(np.sum(a * grow * np.cos(wd * t)), np.sum(a * grow * np.sin(wd * t))))


def swing_frequency(l: float, g: float) -> float:
    """The payload's swing frequency ``sqrt(g / l)`` [rad/s]: the default design frequency.

    On free drives the trolley and the jib would raise it (``sqrt(g / l (1 + m / Mt))``
    on the trolley, ``sqrt(g / l (1 + m x^2 / (J0 + Mt x^2)))`` on the slew), but under
    feedback, with the drives' friction, the crane rings at the pendulum frequency: the
    friction's steep slope at rest holds the drives, and the linearization at the target
    has its swing modes at ``sqrt(g / l)`` within 0.1 % (see docs/input_shaping.md).  For a move
    during which the rope is hoisted, the scenario loader designs on the rope length at
    the end of the axis's last move, the length the payload then rings at.
    """
    return math.sqrt(g / l)


@dataclass(frozen=True)
class Shaper:
    """An input shaper designed on one mode.

    Parameters
    ----------
    kind
        ``"zv"``, ``"zvd"`` or ``"ei"`` (``"none"``: a single unit impulse).
    omega
        Undamped natural frequency of the mode [rad/s], > 0.
    zeta
        Damping ratio of the mode, in [0, 1).
    tolerance
        EI only: the vibration ``V`` accepted at ``omega``, in (0, 0.25].
    """

    kind: str
    omega: float = 1.0
    zeta: float = 0.0
    tolerance: float = 0.05

    def __post_init__(self) -> None:
        choice("shaper", self.kind, SHAPERS)
        positive("shaper_frequency", self.omega)
        if not nonnegative("shaper_damping", self.zeta) < 1.0:
            raise InputError("shaper_damping", f"must be in [0, 1), got {self.zeta:g}")
        tol = positive("shaper_tolerance", self.tolerance)
        if tol > MAX_TOLERANCE:
            raise InputError("shaper_tolerance", f"must be in (0, {MAX_TOLERANCE:g}], got {tol:g}")
        self.impulses  # noqa: B018 (design now: a shaper that cannot be designed is refused)

    @property
    def damped_period(self) -> float:
        """``T_d = 2 pi / omega_d`` [s]."""
        return 2.0 * math.pi / (self.omega * math.sqrt(1.0 - self.zeta**2))

    @cached_property
    def impulses(self) -> tuple[tuple[float, float], ...]:
        """``((t_i, A_i), ...)``: times [s] from 0 and amplitudes summing to 1."""
        td = self.damped_period
        z = self.zeta
        k = math.exp(-z * math.pi / math.sqrt(1.0 - z * z))
        if self.kind == "none":
            return ((0.0, 1.0),)
        if self.kind == "zv":
            return ((0.0, 1.0 / (1.0 + k)), (0.5 * td, k / (1.0 + k)))
        if self.kind == "zvd":
            s = (1.0 + k) ** 2
            return ((0.0, 1.0 / s), (0.5 * td, 2.0 * k / s), (td, k * k / s))
        v = self.tolerance
        if z == 0.0:
            return ((0.0, (1.0 + v) / 4.0), (0.5 * td, (1.0 - v) / 2.0), (td, (1.0 + v) / 4.0))
        a1, a2, t2 = _damped_ei(v, z)
        return ((0.0, a1), (t2 * td, a2), (td, 1.0 - a1 - a2))

    @property
    def duration(self) -> float:
        """Time of the last impulse [s]: how much later the shaped reference ends."""
        return self.impulses[-1][0]


def _damped_ei(v: float, zeta: float) -> tuple[float, float, float]:
    """``A_1, A_2`` and ``t_2 / T_d`` of the damped EI shaper (module docstring).

    Solved by continuation from the undamped closed form in steps of 0.02 in ``zeta``, so
    that Newton's method stays on the branch with one zero below and one above ``omega``.
    """
    from scipy.optimize import fsolve

    # the undamped closed form; its zeros sit where cos(pi w) = -(1 - V) / (1 + V)
    w0 = math.acos(-(1.0 - v) / (1.0 + v)) / math.pi
    sol = np.array([(1.0 + v) / 4.0, (1.0 - v) / 2.0, 0.5, w0, 2.0 - w0])
    steps = max(1, math.ceil(zeta / 0.02))
    ok = 1
    for z in np.linspace(0.0, zeta, steps + 1)[1:]:
        sol, _, ok, _ = fsolve(_ei_equations, sol, args=(v, float(z)), full_output=True, xtol=1e-13)
        if ok != 1:
            break
    a1, a2, t2, w_lo, w_hi = (float(x) for x in sol)
    worst = max(abs(e) for e in _ei_equations(sol, v, zeta))
    positive = min(a1, a2, 1.0 - a1 - a2) > 0.0 and 0.0 < t2 < 1.0
    if ok != 1 or worst > 1e-9 or not positive or not w_lo < 1.0 < w_hi:
        raise InputError(
            "shaper_damping",
            f"no EI shaper with positive impulses for damping {zeta:g} and tolerance {v:g}; "
            "use a smaller damping ratio or zvd",
        )
    return a1, a2, t2


def _ei_equations(p: np.ndarray, v: float, zeta: float) -> list[float]:
    """EI's constraints in ``p = [A_1, A_2, t_2 / T_d, w_lo, w_hi]`` (frequencies over
    ``omega``): vibration ``v`` at ``omega``, zero vibration vector at ``w_lo`` and ``w_hi``."""
    a1, a2, t2, w_lo, w_hi = p
    a = np.array([a1, a2, 1.0 - a1 - a2])
    phase = 2.0 * math.pi * np.array([0.0, t2, 1.0])  # omega_d t_i at w = 1
    decay = 2.0 * math.pi * zeta / math.sqrt(1.0 - zeta * zeta)  # zeta omega T_d

    def vector(w: float) -> tuple[float, float]:
        grow = a * np.exp(decay * w * (phase / (2.0 * math.pi) - 1.0))
        return float(np.sum(grow * np.cos(w * phase))), float(np.sum(grow * np.sin(w * phase)))

    c, s = vector(1.0)
    return [math.hypot(c, s) - v, *vector(w_lo), *vector(w_hi)]
