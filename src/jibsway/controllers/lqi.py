"""``lqi``: linear-quadratic regulation with integral action on the three actuated axes.

Source: K. J. Åström and R. M. Murray, *Feedback Systems*, Princeton University Press, 2008,
Section 6.4 "Integral Action" (the state is augmented with the integral of the output
error and the LQR gain is computed for the augmented system), and Section 10.4
"Integrator Windup" (conditional integration).  The weights follow Bryson's rule (A. E.
Bryson and Y.-C. Ho, *Applied Optimal Control*, 1975; also in G. F. Franklin, J. D. Powell
and A. Emami-Naeini, *Feedback Control of Dynamic Systems*, with the LQR).  The labels
(L1)-(L5) are this module's; the book's own equation numbers are not reproduced.

With ``x = [e_a, de_a, e_x, de_x, e_l, de_l, th1, dth1, th2, dth2]`` (the paper's LQR
order, ``e = q - r(t)``) and ``z`` the integrals of the three position errors:

    (L1) z_dot = E x = [e_a, e_x, e_l]
    (L2) d/dt [x; z] = [[A, 0], [E, 0]] [x; z] + [B; 0] u      (A, B: ``linearize`` at the
         operating point, nominal model, reordered as above)
    (L3) K = lqr(A_aug, B_aug, Q, R)                          (the existing ``lqr``)
    (L4) u = u_op + U_ff r_ddot - K [x; z]
    (L5) z_dot_i = 0 while |u_i| >= u_max_i and e_i u_i < 0    (conditional integration)

``u_op`` is the holding input of the linearization (``Fl = -m g``; the paper's (50) leaves
it out, ``gravity_feedforward = false`` does the same).  ``U_ff r_ddot`` is the input that
accelerates the linearized crane along ``r_ddot`` with the swing at its quasi-steady tilt
(:func:`~jibsway.model.linearize.quasi_static`; on the trolley ``(Mt + m) r_ddot``);
``reference_feedforward = false`` leaves it out.  Why integral
action: friction (9) and a wrong payload mass are loads that a proportional law balances
only with an error, ``e = load / k``; (L1) keeps integrating until that error is zero.
(L5): the controller is told nothing about the drives, so windup protection needs the
limits as ``u_max`` (default inf: off).  An axis whose command is at its limit and whose
error would drive it further stops integrating; the others go on.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._jit import kernel
from .._validate import boolean, entries
from ..errors import InputError
from ..model.linearize import PAPER_STATE_NAMES, linearize, lqr, quasi_static
from ..model.params import PlantParams
from . import kinds
from .base import Controller
from .layout import IO_Q, IO_R, IO_RD, IO_RDD, IO_U, IO_Y, NOMINAL, Field, KernelIo, ParamLayout

PAPER_TARGET = (math.radians(45.0), 0.8, 1.0)
INTEGRALS: tuple[Field, ...] = (("z", 3, "integrals of the position errors (alpha, x, l) (L1)"),)
KERNEL_IO = KernelIo("lqi", state=INTEGRALS, signals=INTEGRALS)
Z0 = KERNEL_IO.z["z"]
ZD = KERNEL_IO.dz["z"]
SIG_Z = KERNEL_IO.sig["z"]
LAYOUT = ParamLayout(
    NOMINAL,
    ("K", (3, 13), "the augmented gain (L3), columns: the paper's LQR order, then z"),
    ("u0", 3, "the operating input u_op"),
    ("U_ff", (3, 3), "the reference feedforward (L4)"),
    ("u_max", 3, "command limits of the anti-windup (L5)"),
    owner="lqi.cp",
)
P_K = LAYOUT["K"]
P_U0 = LAYOUT["u0"]
P_FF = LAYOUT["U_ff"]
P_UMAX = LAYOUT["u_max"]
N_PARAMS = LAYOUT.size
INTEGRAL_NAMES = ("z_alpha", "z_x", "z_l")


def _bryson(largest: tuple[float, ...]) -> tuple[float, ...]:
    """Bryson's rule: weight ``1 / largest^2`` for the largest acceptable value of each."""
    return tuple(1.0 / (v * v) for v in largest)


DEG = math.pi / 180.0
# Largest acceptable values, in the order of Q: errors of 1 deg and 1 cm, rates of
# 10 deg/s and 10 cm/s, swing of 1 deg and 10 deg/s, and integrals of 0.5 deg s and 0.5 cm s
# (an error of that size left for half a second: the integrator's time scale).
Q_LARGEST = (
    *(1.0 * DEG, 10.0 * DEG),
    *(0.01, 0.1),
    *(0.01, 0.1),
    *(1.0 * DEG, 10.0 * DEG),
    *(1.0 * DEG, 10.0 * DEG),
    *(0.5 * DEG, 0.005, 0.005),
)
# Largest acceptable inputs: 5 N m, 10 N, 10 N, twice the peak the fig2 move needs with
# friction (about 2.4 N m and 4 N on slew and trolley) and the hoist's friction plus margin.
R_LARGEST = (5.0, 10.0, 10.0)
Q_DEFAULT = _bryson(Q_LARGEST)
R_DEFAULT = _bryson(R_LARGEST)


def augment_integral(A: np.ndarray, B: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(L2): ``A_aug (13, 13)``, ``B_aug (13, 3)`` from ``A, B`` in the paper's order."""
    E = np.zeros((3, 10))
    E[0, 0] = E[1, 2] = E[2, 4] = 1.0
    A_aug = np.zeros((13, 13))
    A_aug[:10, :10] = A
    A_aug[10:, :10] = E
    B_aug = np.zeros((13, 3))
    B_aug[:10] = B
    return A_aug, B_aug


class IntegralAction(Controller):
    """What ``lqi`` and ``gslqi`` share: the integral states (L1), the closed-loop rate, the
    design entries of ``controller.json`` and the feedforward blocks of ``cp``.

    A subclass sets, in ``__post_init__``, ``K`` (its gain or gains), ``_u_op`` (3,),
    ``_U_ff`` (the feedforward per unit reference acceleration: (3, 3) or one per node)
    and ``_rate`` (the fastest closed-loop rate [1/s]).
    """

    @property
    def state_names(self) -> tuple[str, ...]:
        return INTEGRAL_NAMES

    def fastest_rate(self) -> float:
        return float(self._rate)  # type: ignore[attr-defined]

    def integral_describe(
        self, before: dict[str, Any] | None = None, after: dict[str, Any] | None = None
    ) -> dict[str, Any]:
        """``describe()`` with the design: the gain, its state order and ``u_op``, between
        the entries ``before`` and ``after``, then the closed-loop rate."""
        d = super().describe()
        d.update(before or {})
        d["K"] = np.round(self.K, 12).tolist()  # type: ignore[attr-defined]
        d["K_state_order"] = [*PAPER_STATE_NAMES, *INTEGRAL_NAMES]
        d["u_op"] = self._u_op.tolist()  # type: ignore[attr-defined]
        d.update(after or {})
        d["closed_loop_fastest_rate"] = self.fastest_rate()
        return d

    def feedforward(self) -> tuple[np.ndarray, np.ndarray]:
        """``(u0, U_ff)`` for ``cp``: each zero when its option is off."""
        u_op: np.ndarray = self._u_op  # type: ignore[attr-defined]
        U_ff: np.ndarray = self._U_ff  # type: ignore[attr-defined]
        u0 = u_op if self.gravity_feedforward else np.zeros(3)  # type: ignore[attr-defined]
        ff = U_ff if self.reference_feedforward else np.zeros(U_ff.shape)  # type: ignore[attr-defined]
        return u0, ff


@functools.lru_cache(maxsize=64)
def design(
    nominal: tuple[float, ...],
    op: tuple[float, float, float],
    Q: tuple[float, ...],
    R: tuple[float, ...],
) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """(L2), (L3) on the nominal model ``(m, Mt, J0, g)`` linearized at rest at ``op``
    ``(alpha, x, l)``: the gain ``K`` (3, 13), the holding input ``u_op`` (3), the
    quasi-steady feedforward ``U_ff`` (3, 3) and the closed loop's fastest rate [1/s].

    Cached (read-only arrays): a league or a sweep builds the same design for every draw
    of one nominal model, and the Riccati solve is most of a build.
    """
    lin = linearize(np.array([op[0], op[1], op[2], 0.0, 0.0]), PlantParams(*nominal))
    paper = lin.reordered()
    A_aug, B_aug = augment_integral(paper.A, paper.B)
    K = lqr(A_aug, B_aug, np.diag(Q), np.diag(R))
    rate = float(np.max(np.abs(np.linalg.eigvals(A_aug - B_aug @ K))))
    out = (K, lin.u_op.copy(), quasi_static(lin)[0])
    for a in out:
        a.setflags(write=False)
    return (*out, rate)


@dataclass(frozen=True)
class LQI(IntegralAction):
    """LQR with integral action (L1)-(L5), designed at ``operating_point``.

    Parameters
    ----------
    Q
        13 state weights: the paper's LQR order, then ``z_alpha, z_x, z_l``; default
        Bryson's rule on :data:`Q_LARGEST`.
    R
        Input weights ``(T, Fx, Fl)``; default Bryson's rule on :data:`R_LARGEST`.
    operating_point
        ``(alpha, x, l)`` of the linearization [rad, m, m]; default: the scenario's target
        (the loader passes it, as for ``hsmc`` and ``mpc``: the target is a command the
        controller is given, not knowledge of the plant; a league's drawn target rope is
        then the rope it is designed at); :data:`PAPER_TARGET` when built without one.
    gravity_feedforward
        Add the operating input ``u_op`` (``Fl = -m g``).
    reference_feedforward
        Add ``U_ff r_ddot``.
    u_max
        Command limits for the anti-windup (L5) [N m, N, N]; default inf (off).
    """

    kind = "lqi"
    kind_id = kinds.LQI
    kernel = "lqi_eval"
    computed = ("K",)
    computed_from = "Q, R and the model"
    at_target = "operating_point"
    Q: tuple[float, ...] = Q_DEFAULT
    R: tuple[float, ...] = R_DEFAULT
    operating_point: tuple[float, ...] = PAPER_TARGET
    gravity_feedforward: bool = True
    reference_feedforward: bool = True
    u_max: tuple[float, ...] = (math.inf, math.inf, math.inf)
    K: np.ndarray = field(default_factory=lambda: np.zeros((3, 13)), repr=False, compare=False)

    def __post_init__(self) -> None:
        for name, n in (("Q", 13), ("R", 3), ("u_max", 3)):
            object.__setattr__(
                self, name, entries(name, getattr(self, name), n, positive_only=True)
            )
        object.__setattr__(
            self, "operating_point", entries("operating_point", self.operating_point, 3)
        )
        for name in ("Q", "R"):
            if not all(math.isfinite(v) for v in getattr(self, name)):
                raise InputError(name, "weights must be finite")
        boolean("gravity_feedforward", self.gravity_feedforward)
        boolean("reference_feedforward", self.reference_feedforward)
        alpha, x, length = (float(v) for v in self.operating_point)
        if not length > 0:
            raise InputError("operating_point", "rope length must be > 0")
        nominal = tuple(float(v) for v in self.nominal.to_array())
        K, u_op, U_ff, rate = design(nominal, (alpha, x, length), self.Q, self.R)
        object.__setattr__(self, "K", K.copy())
        object.__setattr__(self, "_u_op", u_op.copy())
        object.__setattr__(self, "_U_ff", U_ff.copy())
        object.__setattr__(self, "_rate", rate)

    def describe(self) -> dict[str, Any]:
        U_ff = np.round(self._U_ff, 12).tolist()  # type: ignore[attr-defined]
        return self.integral_describe(after={"U_ff": U_ff})

    @property
    def signal_names(self) -> tuple[str, ...]:
        return INTEGRAL_NAMES

    def params_array(self) -> np.ndarray:
        u0, ff = self.feedforward()
        return LAYOUT.pack(
            nominal=self.nominal.to_array(), K=self.K, u0=u0, U_ff=ff, u_max=self.u_max
        )


@kernel
def lqi_eval(cp: np.ndarray, io: np.ndarray) -> None:
    for j in range(3):
        # (L4): u_op + U_ff r_ddot - K [x; z]
        u = cp[P_U0 + j]
        for i in range(3):
            u += cp[P_FF + 3 * j + i] * io[IO_RDD + i]
        for s in range(10):
            idx = s // 2 if s % 2 == 0 else 5 + s // 2  # paper order -> [q, qd]
            val = io[IO_Y + idx]
            if idx < 3:
                val -= io[IO_R + idx]
            elif 5 <= idx < 8:
                val -= io[IO_RD + idx - 5]
            u -= cp[P_K + 13 * j + s] * val
        for i in range(3):
            u -= cp[P_K + 13 * j + 10 + i] * io[Z0 + i]
        io[IO_U + j] = u
    for i in range(3):
        e = io[IO_Q + i] - io[IO_R + i]
        u = io[IO_U + i]
        # (L1), with (L5): no integration that would drive a limited command further
        io[ZD + i] = 0.0 if (abs(u) >= cp[P_UMAX + i] and e * u < 0.0) else e
        io[SIG_Z + i] = io[Z0 + i]
