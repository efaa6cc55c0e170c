"""``gslqi``: LQR with integral action, its gain scheduled on the measured rope length.

The ``lqi`` design (:mod:`.lqi`, (L1)-(L5)) repeated at every node of a grid of rope
lengths and interpolated linearly in the measured rope length; a floor on the rope tension
the hoist command may ask for.  Sources: the LQI of K. J. Åström and R. M. Murray,
*Feedback Systems*, 2008, Sections 6.4 and 10.4; gain scheduling by linear interpolation
of point designs, W. J. Rugh and J. S. Shamma, "Research on gain scheduling", Automatica
36(10), 1401-1425, 2000 (the scheduling variable is a measured, slowly varying state).
The labels (G1)-(G6) are this module's.

With ``x = [e_a, de_a, e_x, de_x, e_l, de_l, th1, dth1, th2, dth2]`` (the paper's LQR
order, ``e = q - r(t)``), ``z`` the integrals of the three position errors, and the grid
``l_0 < l_1 < ... < l_{N-1}`` (:data:`N_NODES` nodes, evenly spaced over ``rope_range``):

    (G1) K_k = lqr(A_aug(l_k), B_aug(l_k), Q, R)     A_aug, B_aug: (L2) of the nominal
         model linearized at rest at (alpha_op, x_op, l_k)
    (G2) s = clip((l - l_0) / dl, 0, N - 1),  k = min(floor(s), N - 2),  w = s - k
         K(l) = (1 - w) K_k + w K_{k+1},  U_ff(l) likewise       (l: the measured rope)
    (G3) u = u_op + U_ff(l) r_ddot - K(l) [x; z]                    ((L4), scheduled)
    (G4) Fl <- min(Fl, -tension_min)                                 (the tension floor)
    (G5) z_dot = [e_a, e_x, e_l]                                     ((L1))
    (G6) z_dot_i = 0 while the command i is at a limit and e_i would drive it further:
         |u_i| >= u_max_i and e_i u_i < 0, or (hoist) the floor (G4) is active and e_l < 0

Why a schedule.  ``lqi`` designs one gain at the target rope; the rope starts at 0.5 m
and the league's targets reach 1.4 m.  A gain designed for a long rope (a slow pendulum,
``sqrt(g / l)``) pushes the trolley and slew at a short one with the phase it would need
at the long one, and the loop is unstable there (the LQR's swing gains change sign between
0.5 m and 1.4 m): on the shipped league's first 100 draws ``lqi``'s 41 failures are all on
target ropes above 1 m, within the first 1.3 s of the move (the rope is still short), the
swing growing past 10 deg to a slack rope or the 30 deg swing limit.  The
schedule (G2) uses at each instant the gain designed for the rope the crane has; (G2) is
continuous in ``l`` (piecewise linear, constant beyond the grid's ends), so the command
never jumps as the rope is hoisted.

Why a tension floor.  The rope is a rope: ``Fl`` may pull (``Fl < 0``) but never push.
A linear law asks for a push whenever its feedback outweighs the holding force ``m g``;
(G4) caps the request at a pull of ``tension_min``, and (G6) stops the hoist's integral
from winding up against the cap.  The floor bounds only the command: a disturbance that
pushes on the hoist by more than the floor plus the friction can still slacken the rope.

Integral action (G5) takes out what the nominal model gets wrong at rest: the payload's
weight (the league's payload is 0.5-2 kg, the model's 1 kg), friction (9) and constant
loads, as in ``lqi``.  ``u_op`` is the holding input ``(0, 0, -m g)`` of the nominal model
(the same at every rope length); ``U_ff`` is the quasi-steady input per unit reference
acceleration (:func:`~jibsway.model.linearize.quasi_static`).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._jit import kernel
from .._validate import boolean, entries, nonnegative
from ..errors import InputError
from ..model.linearize import linearize, lqr, quasi_static
from ..model.params import PlantParams
from . import kinds
from .layout import IO_Q, IO_R, IO_RD, IO_RDD, IO_U, IO_Y, NOMINAL, KernelIo, ParamLayout
from .lqi import (
    INTEGRAL_NAMES,
    INTEGRALS,
    PAPER_TARGET,
    Q_DEFAULT,
    R_DEFAULT,
    IntegralAction,
    augment_integral,
)

N_NODES = 19
"""Rope-length nodes of the schedule (G1), evenly spaced over ``rope_range``."""
ROPE_RANGE = (0.2, 2.0)
"""Default ends of the schedule's grid [m]: 0.1 m between nodes."""
KERNEL_IO = KernelIo(
    "gslqi",
    state=INTEGRALS,
    signals=[*INTEGRALS, ("schedule_s", 1, "the schedule's position s (G2)")],
)
Z0 = KERNEL_IO.z["z"]
ZD = KERNEL_IO.dz["z"]
SIG_Z = KERNEL_IO.sig["z"]
SIG_S = KERNEL_IO.sig["schedule_s"]
LAYOUT = ParamLayout(
    NOMINAL,
    ("grid", 2, "l_0 and the node spacing dl [m]"),
    ("K", (N_NODES, 3, 13), "the gains (G1) per node"),
    ("U_ff", (N_NODES, 3, 3), "the reference feedforward per node"),
    ("u0", 3, "the operating input u_op"),
    ("u_max", 3, "command limits of the anti-windup (G6)"),
    ("tension_min", 1, "the tension floor (G4) [N]"),
    owner="gslqi.cp",
)
P_GRID = LAYOUT["grid"]
P_K = LAYOUT["K"]
P_FF = LAYOUT["U_ff"]
P_U0 = LAYOUT["u0"]
P_UMAX = LAYOUT["u_max"]
P_TMIN = LAYOUT["tension_min"]
N_PARAMS = LAYOUT.size
SIGNAL_NAMES = (*INTEGRAL_NAMES, "schedule_s")


def rope_nodes(rope_range: tuple[float, float]) -> np.ndarray:
    """The schedule's rope lengths ``(N_NODES,)`` [m]."""
    return np.linspace(rope_range[0], rope_range[1], N_NODES)


@functools.lru_cache(maxsize=32)
def design_table(
    nominal: tuple[float, ...],
    op: tuple[float, float],
    Q: tuple[float, ...],
    R: tuple[float, ...],
    rope_range: tuple[float, float],
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(G1) at every node: gains ``(N_NODES, 3, 13)``, ``U_ff (N_NODES, 3, 3)`` and the
    closed-loop fastest rate per node ``(N_NODES,)`` [1/s].

    ``nominal`` is ``(m, Mt, J0, g)``, ``op`` the ``(alpha, x)`` of the linearization.
    Cached: a league builds the same design for every draw.
    """
    params = PlantParams(*nominal)
    Ks, Us, rates = [], [], []
    for length in rope_nodes(rope_range):
        lin = linearize(np.array([op[0], op[1], length, 0.0, 0.0]), params)
        paper = lin.reordered()
        A_aug, B_aug = augment_integral(paper.A, paper.B)
        K = lqr(A_aug, B_aug, np.diag(Q), np.diag(R))
        Ks.append(K)
        Us.append(quasi_static(lin)[0])
        rates.append(float(np.max(np.abs(np.linalg.eigvals(A_aug - B_aug @ K)))))
    out = (np.array(Ks), np.array(Us), np.array(rates))
    for a in out:
        a.setflags(write=False)
    return out


@dataclass(frozen=True)
class GSLQI(IntegralAction):
    """Gain-scheduled LQI (G1)-(G6).

    Parameters
    ----------
    Q
        13 state weights: the paper's LQR order, then ``z_alpha, z_x, z_l``; default the
        ``lqi`` weights (Bryson's rule, :data:`~jibsway.controllers.lqi.Q_LARGEST`).
    R
        Input weights ``(T, Fx, Fl)``; default the ``lqi`` weights.
    operating_point
        ``(alpha, x, l)`` [rad, m, m]: the slew angle and trolley position the nodes are
        designed at (default the scenario's target, as for ``lqi``); its ``l`` is not used,
        the schedule covers the rope lengths.
    rope_range
        ``(l_0, l_{N-1})``: the ends of the grid [m], ``0 < l_0 < l_{N-1}``; beyond them the
        end gains hold.
    tension_min
        The tension floor (G4) [N], >= 0 (0: the command never pushes; inf is refused).
    gravity_feedforward
        Add the holding input ``u_op``.
    reference_feedforward
        Add ``U_ff(l) r_ddot``.
    u_max
        Command limits for the anti-windup (G6) [N m, N, N]; default inf (off).
    """

    kind = "gslqi"
    kind_id = kinds.GSLQI
    kernel = "gslqi_eval"
    computed = ("K",)
    computed_from = "Q, R, rope_range and the model"
    at_target = "operating_point"
    Q: tuple[float, ...] = Q_DEFAULT
    R: tuple[float, ...] = R_DEFAULT
    operating_point: tuple[float, ...] = PAPER_TARGET
    rope_range: tuple[float, ...] = ROPE_RANGE
    tension_min: float = 1.0
    gravity_feedforward: bool = True
    reference_feedforward: bool = True
    u_max: tuple[float, ...] = (math.inf, math.inf, math.inf)
    K: np.ndarray = field(
        default_factory=lambda: np.zeros((N_NODES, 3, 13)), repr=False, compare=False
    )

    def __post_init__(self) -> None:
        for name, n in (("Q", 13), ("R", 3), ("u_max", 3)):
            object.__setattr__(
                self, name, entries(name, getattr(self, name), n, positive_only=True)
            )
        for name in ("Q", "R"):
            if not all(math.isfinite(v) for v in getattr(self, name)):
                raise InputError(name, "weights must be finite")
        object.__setattr__(
            self, "operating_point", entries("operating_point", self.operating_point, 3)
        )
        lo, hi = entries("rope_range", self.rope_range, 2)
        if not (0.0 < lo < hi and math.isfinite(hi)):
            allowed = f"must be [l_0, l_end] with 0 < l_0 < l_end, got {[lo, hi]}"
            raise InputError("rope_range", allowed)
        object.__setattr__(self, "rope_range", (lo, hi))
        object.__setattr__(self, "tension_min", nonnegative("tension_min", self.tension_min))
        boolean("gravity_feedforward", self.gravity_feedforward)
        boolean("reference_feedforward", self.reference_feedforward)
        alpha, x = float(self.operating_point[0]), float(self.operating_point[1])
        try:
            K, U_ff, rates = design_table(
                tuple(self.nominal.to_array().tolist()),
                (alpha, x),
                self.Q,
                self.R,
                (lo, hi),
            )
        except (ValueError, np.linalg.LinAlgError) as err:
            raise InputError("operating_point", f"no LQR design there: {err}") from None
        object.__setattr__(self, "K", K)
        object.__setattr__(self, "_U_ff", U_ff)
        object.__setattr__(self, "_rate", float(np.max(rates)))
        u_op = np.array([0.0, 0.0, -self.nominal.m * self.nominal.g])
        object.__setattr__(self, "_u_op", u_op)

    def gain(self, length: float) -> np.ndarray:
        """(G2): the interpolated gain ``(3, 13)`` at rope length ``length`` [m]."""
        if not math.isfinite(length):
            raise InputError("length", f"must be a finite rope length [m], got {length!r}")
        k, w = _node(length, self.rope_range[0], _spacing(self.rope_range))
        return np.asarray((1.0 - w) * self.K[k] + w * self.K[k + 1])

    def describe(self) -> dict[str, Any]:
        nodes = rope_nodes(self.rope_range).tolist()  # type: ignore[arg-type]
        return self.integral_describe(before={"rope_nodes": nodes})

    @property
    def signal_names(self) -> tuple[str, ...]:
        return SIGNAL_NAMES

    def params_array(self) -> np.ndarray:
        u0, ff = self.feedforward()
        return LAYOUT.pack(
            nominal=self.nominal.to_array(),
            grid=[self.rope_range[0], _spacing(self.rope_range)],
            K=self.K,
            U_ff=ff,
            u0=u0,
            u_max=self.u_max,
            tension_min=self.tension_min,
        )


def _spacing(rope_range: tuple[float, ...]) -> float:
    return (rope_range[1] - rope_range[0]) / (N_NODES - 1)


def _node(length: float, l0: float, dl: float) -> tuple[int, float]:
    """(G2) in Python: the node index and weight."""
    s = min(max((length - l0) / dl, 0.0), N_NODES - 1.0)
    k = min(int(s), N_NODES - 2)
    return k, s - k


@kernel
def gslqi_eval(cp: np.ndarray, io: np.ndarray) -> None:
    # (G2): the node and weight of the measured rope length
    s = (io[IO_Q + 2] - cp[P_GRID]) / cp[P_GRID + 1]
    if not s > 0.0:  # also a NaN rope: the first node, the engine reports the NaN
        s = 0.0
    elif s > N_NODES - 1.0:
        s = N_NODES - 1.0
    k = min(int(s), N_NODES - 2)
    w = s - k
    ka = P_K + 39 * k
    kb = ka + 39
    fa = P_FF + 9 * k
    fb = fa + 9
    for j in range(3):
        # (G3): u_op + U_ff(l) r_ddot - K(l) [x; z]
        u = cp[P_U0 + j]
        for i in range(3):
            ff = (1.0 - w) * cp[fa + 3 * j + i] + w * cp[fb + 3 * j + i]
            u += ff * io[IO_RDD + i]
        for c in range(13):
            if c < 10:
                idx = c // 2 if c % 2 == 0 else 5 + c // 2  # paper order -> [q, qd]
                val = io[IO_Y + idx]
                if idx < 3:
                    val -= io[IO_R + idx]
                elif 5 <= idx < 8:
                    val -= io[IO_RD + idx - 5]
            else:
                val = io[Z0 + c - 10]
            gain = (1.0 - w) * cp[ka + 13 * j + c] + w * cp[kb + 13 * j + c]
            u -= gain * val
        io[IO_U + j] = u
    floored = io[IO_U + 2] > -cp[P_TMIN]
    if floored:  # (G4): the rope pulls, never pushes
        io[IO_U + 2] = -cp[P_TMIN]
    for i in range(3):
        e = io[IO_Q + i] - io[IO_R + i]
        u = io[IO_U + i]
        # (G5) with (G6): no integration that would drive a limited command further
        held = abs(u) >= cp[P_UMAX + i] and e * u < 0.0
        if i == 2 and floored and e < 0.0:
            held = True
        io[ZD + i] = 0.0 if held else e
        io[SIG_Z + i] = io[Z0 + i]
    io[SIG_S] = s
