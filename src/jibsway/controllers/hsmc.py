"""``hsmc``: hierarchical sliding-mode control, one coupled surface per actuated axis.

Source: W. Wang, J. Yi, D. Zhao and D. Liu, "Design of a stable sliding-mode controller for
a class of second-order underactuated systems", IEE Proc. Control Theory Appl. 151(6),
683-690, 2004, and its application to cranes in D. Qian and J. Yi, *Hierarchical Sliding
Mode Control for Under-actuated Cranes*, Springer, 2016.  For a SIMO pair (an actuated
coordinate and the swing it excites, one input) they take a first-layer surface per
coordinate and a second-layer surface that combines them, and reach it with an equivalent
control plus a switching term.  The labels (H1)-(H7) below are this module's; the sources'
own numbering is not reproduced.

Pairing on the 5-DOF tower crane.  Linearized at rest (theta = 0), the input matrix B has
``d(theta2_ddot)/dT != 0`` and ``d(theta1_ddot)/dT = 0``, ``d(theta1_ddot)/dFx != 0`` and
``d(theta2_ddot)/dFx = 0``, and the hoist moves no swing: the slew torque excites the
out-of-plane swing ``theta2`` (the payload lags across the jib), the trolley force the
in-plane swing ``theta1``.  :func:`pairing` derives this from the linearization and the
controller refuses an operating point where it does not hold.  So, with ``e = q - q_r``
(``q_r = [r, 0, 0]``; the swing errors as (H7) defines them) and ``c_i > 0``:

    (H1) first layer     s_i = e_dot_i + c_i e_i,                   i = alpha, x, l, th1, th2
    (H2) second layer    S_alpha = lam_alpha s_alpha + s_th2,   S_x = lam_x s_x + s_th1,
                         S_l = s_l;   written S = W s with W (3 x 5)
    (H3) model (12)      qdd = Gamma + Phi (U_a - G_c)   (nominal, friction unknown)
    (H4) reaching law    S_dot = -kappa S - eta tanh(S / phi)   (tanh: boundary layer)
    (H5) control         U_a = (W Phi)^-1 [-W (Gamma - qdd_r + C e_dot) - kappa S
                                           - eta tanh(S / phi)] + G_c,   C = diag(c)

(H5) is (H4) solved exactly: ``W Phi`` is 3 x 3, one surface per input, so no
pseudo-inverse is needed (this is the MIMO form of the sources' ``u = u_eq + u_sw`` with
``u_eq = -(alpha f1 + f2 + ...) / (alpha b1 + b2)``).  ``V = S^T S / 2`` gives
``V_dot = -kappa |S|^2 - eta S^T tanh(S / phi) <= 0`` on the nominal model.

Surfaces by pole placement (H6).  On the linearized pair ``e_dd = a1 th + b1 u``,
``th_dd = -w^2 th + b2 u``, the motion on ``S = 0`` is third order with the characteristic
polynomial (derived here: eliminate ``u`` between the two rows, and ``e`` with ``S = 0``)

    (H6) (b2 + lam b1) s^3 + (b2 c_th + lam b1 c_q) s^2 + lam K0 s + lam K0 c_q,
         K0 = b2 a1 + b1 w^2

Matching it to ``s^3 + p2 s^2 + p1 s + p0 = (s + omega)(s^2 + sqrt(2) omega s + omega^2)``
gives ``c_q = p0 / p1``, ``lam = p1 b2 / (K0 - p1 b1)`` and
``c_th = (p2 (b2 + lam b1) - lam b1 c_q) / b2``; the fourth pole is ``-kappa``.  On both
pairs ``K0 / b1 = g / l``, and ``lam < 0`` exactly when ``p1 < g / l``.  That is the robust
regime: ``b2 + lam b1`` then keeps its sign at every rope length (``b2 ~ -1 / l``), all
coefficients of (H6) share a sign, and Hurwitz's condition reduces to ``c_th > c_q``, so the
sliding motion stays stable however the rope is hoisted (a test checks 0.2-3 m).  With
``lam > 0`` the surface turns singular at some rope length.  The default ``omega`` puts
``p1`` at 90 % of ``g / l`` at the operating point (1.91 rad/s at 1 m), the fastest sliding
motion of the robust regime.

(H7) Swing reference.  With the swing error ``th`` itself (the sources' form,
``swing_reference = "zero"``), ``S = 0`` pins ``e = -c_th th / (lam c_q)``: while the crane
accelerates at ``a`` the payload must trail at ``-a / g``, and the surface turns that tilt
into a position lag of ``(p2 / p0 - 1 / g) a``, at least ``8 l a / g`` in the robust regime
(``p2 / p0 >= 9 / p1 > 9 l / g``): 0.1 m on the trolley during the fig2 move.  The default
``"tilt"`` measures the swing from the quasi-steady tilt that moving along the reference
demands, on the nominal model: from the swing rows of (8) with ``qdd_a = r_ddot`` and
``th_ddot = 0``,

    (H7) e_th = (h_th + M_th,a r_ddot) / (m g l),   h = C qd + G,

which is ``sin th`` at rest and ``th + r_ddot / g`` for the trolley, and includes the
Coriolis and centripetal tilt of a slewing jib.  Its rate is taken as ``th_dot`` (the
reference's jerk is not available): the rest, ``c_th d(th_r)/dt``, is a bounded term in
``S_dot`` that the reaching law (H4) absorbs.

The other gains.  ``eta_j = |(W Phi)_jj| friction_bound_j`` (``W Phi`` is diagonal at rest),
so that the switching term dominates a friction of 1.5 times the plant's default Coulomb
levels (3 N m, 6 N, 3 N), the condition of a sliding mode against a matched load; the
nominal model knows no friction.  ``phi`` follows from ``boundary_rate = 150 1/s``, the
linear rate of (H4) inside the boundary layer: the stiffness with which ``S`` is held
against friction (a friction that ``eta`` only just dominates settles ``S`` at about
``phi``), kept at rate * dt = 0.15 for RK4 at 1 ms.  ``kappa = 5 1/s`` reaches the layer
from far in about 0.2 s, and the hoist's ``c_l = 4 1/s`` is twice the pairs' bandwidth (it
moves no swing).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._jit import kernel
from .._validate import choice, entries, positive
from ..errors import InputError
from ..model.affine import affine_terms
from ..model.kernels import SHARED
from ..model.linearize import linearize
from . import kinds
from .base import Controller
from .layout import (
    IO_Q,
    IO_QD,
    IO_U,
    NOMINAL,
    P_NOM,
    P_NOM_END,
    P_NOM_G,
    P_NOM_M,
    KernelIo,
    ParamLayout,
)
from .sliding import (
    N_SCRATCH,
    SC_CS,
    SC_E,
    SC_ED,
    SC_GAMMA,
    SC_H,
    SC_MINV,
    SC_RDD,
    SCRATCH_FIELDS,
    tracking_errors,
)

PAPER_TARGET = (math.radians(45.0), 0.8, 1.0)
KERNEL_IO = KernelIo(
    "hsmc", signals=[("S", 3, "second-layer surfaces (alpha, x, l)")], scratch=SCRATCH_FIELDS
)
SIG_S = KERNEL_IO.sig["S"]
SCR = KERNEL_IO.scratch.start
LAYOUT = ParamLayout(
    NOMINAL,  # nominal m, Mt, J0, g
    ("c", 5, "first-layer slopes (alpha, x, l, theta1, theta2) (H1)"),
    ("lam", 2, "second-layer weights lam_alpha, lam_x (H2)"),
    ("kappa", 3, "reaching rates (H4) [1/s]"),
    ("eta", 3, "switching gains (H4)"),
    ("phi", 3, "boundary-layer widths (H4)"),
    ("tilt", 1, '1.0: swing_reference "tilt", 0.0: "zero" (H7)'),
    owner="hsmc.cp",
)
P_C = LAYOUT["c"]
P_LAM = LAYOUT["lam"]
P_KAPPA = LAYOUT["kappa"]
P_ETA = LAYOUT["eta"]
P_PHI = LAYOUT["phi"]
P_TILT = LAYOUT["tilt"]
N_PARAMS = LAYOUT.size
SWING_REFERENCES = ("tilt", "zero")
SQRT2 = math.sqrt(2.0)
OMEGA_SHARE = 0.9  # the default omega puts p1 at this share of its bound K0 / b1


def pairing(B: np.ndarray, tol: float = 1e-9) -> dict[int, int]:
    """Which swing DOF each actuated axis excites, from ``B`` of the linearization at rest.

    ``B`` is (10, 3) in the state order ``[q, qd]``.  Returns ``{0: 4, 1: 3}`` (slew ->
    theta2, trolley -> theta1) and raises :class:`InputError` if the swing rows of ``B`` do
    not pair each of slew and trolley with exactly one swing angle and the hoist with none.
    """
    swing = np.abs(B[8:10, :])  # theta1_ddot, theta2_ddot rows
    scale = float(np.max(swing))
    out: dict[int, int] = {}
    for axis in (0, 1):
        hit = [3 + j for j in range(2) if swing[j, axis] > tol * scale]
        if len(hit) != 1:
            raise InputError("operating_point", "the swing is not paired one to one with the axes")
        out[axis] = hit[0]
    if np.any(swing[:, 2] > tol * scale) or out[0] == out[1]:
        raise InputError("operating_point", "the swing is not paired one to one with the axes")
    return out


def manifold_design(
    a1: float, b1: float, w2: float, b2: float, omega: float
) -> tuple[float, float, float]:
    """``(c_q, c_th, lam)`` placing the sliding motion (H6) at ``(s+w)(s^2+sqrt2 w s+w^2)``."""
    r2 = math.sqrt(2.0)
    p2 = omega * (1.0 + r2)
    p1 = omega * omega * (1.0 + r2)
    p0 = omega**3
    k0 = b2 * a1 + b1 * w2
    if abs(k0 - p1 * b1) < 1e-9 * abs(k0):
        raise InputError("omega", f"{omega:g} rad/s makes the surface singular (p1 b1 = K0)")
    c_q = p0 / p1
    lam = p1 * b2 / (k0 - p1 * b1)
    c_th = (p2 * (b2 + lam * b1) - lam * b1 * c_q) / b2
    return c_q, c_th, lam


@dataclass(frozen=True)
class HSMC(Controller):
    """Hierarchical sliding-mode control (H1)-(H5) with surfaces placed by (H6).

    Parameters
    ----------
    omega
        Bandwidth of the sliding motion of the (slew, theta2) and (trolley, theta1) pairs
        [rad/s]: the poles of (H6) sit at ``-omega`` and ``omega (-1 +- j) / sqrt 2``.
        Default (empty): ``p1 = (1 + sqrt 2) omega^2`` at 90 % of its bound ``g / l`` at the
        operating point, the fastest sliding motion of the robust regime ``lam < 0``.
    c_l
        Slope of the hoist's surface ``s_l`` [1/s].
    kappa
        Reaching rates of (H4) per surface (alpha, x, l) [1/s].
    friction_bound
        The friction (or other matched load) the switching term of (H4) is to dominate on
        each axis [N m, N, N]: ``eta_j = |(W Phi)_jj| friction_bound_j`` at rest.
    boundary_rate
        The rate [1/s] of (H4) inside the boundary layer, ``kappa + eta / phi``: sets the
        widths ``phi_j = eta_j / (boundary_rate - kappa_j)`` of ``tanh(S / phi)``.
    swing_reference
        ``"tilt"``: the swing error of (H1) is (H7), measured from the quasi-steady tilt
        that moving along the reference demands; ``"zero"``: ``theta`` (the sources' form,
        which makes the axes lag the reference; see the module docstring).
    operating_point
        ``(alpha, x, l)`` of the linearization that places the surfaces; default: the
        scenario's target.
    """

    kind = "hsmc"
    kind_id = kinds.HSMC
    kernel = "hsmc_eval"
    computed = ("c", "lam", "eta", "phi")
    computed_from = "omega, friction_bound, boundary_rate and the model"
    at_target = "operating_point"
    omega: tuple[float, ...] = ()
    c_l: float = 4.0
    kappa: tuple[float, ...] = (5.0, 5.0, 5.0)
    friction_bound: tuple[float, ...] = (3.0, 6.0, 3.0)
    boundary_rate: float = 150.0
    swing_reference: str = "tilt"
    operating_point: tuple[float, ...] = PAPER_TARGET
    c: tuple[float, ...] = field(default=(), repr=False, compare=False)
    lam: tuple[float, ...] = field(default=(), repr=False, compare=False)
    eta: tuple[float, ...] = field(default=(), repr=False, compare=False)
    phi: tuple[float, ...] = field(default=(), repr=False, compare=False)

    def __post_init__(self) -> None:
        choice("swing_reference", self.swing_reference, SWING_REFERENCES)
        for name, n in (("omega", 2 if self.omega else 0), ("kappa", 3), ("friction_bound", 3)):
            object.__setattr__(
                self, name, entries(name, getattr(self, name), n, positive_only=True)
            )
        object.__setattr__(
            self, "operating_point", entries("operating_point", self.operating_point, 3)
        )
        positive("c_l", self.c_l)
        positive("boundary_rate", self.boundary_rate)
        if not self.boundary_rate > max(self.kappa):
            raise InputError(
                "boundary_rate",
                f"must be > every kappa ({max(self.kappa):g} 1/s), got {self.boundary_rate:g}",
            )
        alpha, x, length = (float(v) for v in self.operating_point)
        if not length > 0:
            raise InputError("operating_point", "rope length must be > 0")
        lin = linearize(np.array([alpha, x, length, 0.0, 0.0]), self.nominal)
        pair = pairing(lin.B)
        c = [0.0] * 5
        lam = [0.0, 0.0]
        omega = list(self.omega)
        for axis in (0, 1):
            th = pair[axis]
            a1 = lin.A[5 + axis, th]
            b1 = lin.B[5 + axis, axis]
            w2 = -lin.A[5 + th, th]
            b2 = lin.B[5 + th, axis]
            if not self.omega:  # the design rule (H6): p1 at 90 % of K0 / b1 (= g / l)
                omega.append(math.sqrt(OMEGA_SHARE * (b2 * a1 + b1 * w2) / (b1 * (1 + SQRT2))))
            try:
                c[axis], c[th], lam[axis] = manifold_design(a1, b1, w2, b2, omega[axis])
            except InputError as err:
                raise InputError(f"omega[{axis}]", err.allowed) from None
        object.__setattr__(self, "omega", tuple(float(w) for w in omega))
        c[2] = float(self.c_l)
        object.__setattr__(self, "c", tuple(float(v) for v in c))
        object.__setattr__(self, "lam", tuple(float(v) for v in lam))
        # eta: the switching term dominates a friction of friction_bound on each surface,
        # whose gain is the diagonal of W Phi at rest (W Phi is diagonal there)
        gain = [abs(lam[0] * lin.B[5, 0] + lin.B[5 + pair[0], 0])]
        gain.append(abs(lam[1] * lin.B[6, 1] + lin.B[5 + pair[1], 1]))
        gain.append(abs(lin.B[7, 2]))
        eta = tuple(float(g * f) for g, f in zip(gain, self.friction_bound, strict=True))
        object.__setattr__(self, "eta", eta)
        # phi: inside the boundary layer (H4) is linear with the rate kappa + eta / phi
        phi = tuple(e / (self.boundary_rate - k) for e, k in zip(eta, self.kappa, strict=True))
        object.__setattr__(self, "phi", phi)

    def describe(self) -> dict[str, Any]:
        d = super().describe()
        d["c_order"] = ["alpha", "x", "l", "theta1", "theta2"]
        d["pairs"] = {"alpha": "theta2", "x": "theta1", "l": "none"}
        r = 1.0 / math.sqrt(2.0)
        d["sliding_poles"] = {  # (H6): [real, imaginary] per pole, then -kappa
            axis: [[-w, 0.0], [-w * r, w * r], [-w * r, -w * r], [-k, 0.0]]
            for axis, w, k in zip(("alpha", "x"), self.omega, self.kappa, strict=False)
        }
        return d

    @property
    def signal_names(self) -> tuple[str, ...]:
        return ("S_alpha", "S_x", "S_l")

    @property
    def n_scratch(self) -> int:
        return N_SCRATCH

    def fastest_rate(self) -> float:
        return float(self.boundary_rate)  # (H4) inside the boundary layer

    def params_array(self) -> np.ndarray:
        return LAYOUT.pack(
            nominal=self.nominal.to_array(),
            c=self.c,
            lam=self.lam,
            kappa=self.kappa,
            eta=self.eta,
            phi=self.phi,
            tilt=float(self.swing_reference == "tilt"),
        )


@kernel
def hsmc_eval(cp: np.ndarray, io: np.ndarray, cm: np.ndarray) -> None:
    """Evaluate on ``io``; ``cm`` (3, 5, 5) is matrix scratch (no reshape of ``io`` per call)."""
    sc = io[SCR : SCR + N_SCRATCH]
    M = cm[0]
    Minv = sc[SC_MINV : SC_MINV + 25]
    gam = sc[SC_GAMMA : SC_GAMMA + 5]
    e = sc[SC_E : SC_E + 5]
    ed = sc[SC_ED : SC_ED + 5]
    rdd = sc[SC_RDD : SC_RDD + 5]
    tracking_errors(io, e, ed, rdd)
    affine_terms(
        io[IO_Q : IO_Q + 5],
        io[IO_QD : IO_QD + 5],
        cp[P_NOM:P_NOM_END],
        M,
        Minv,
        sc[SC_H : SC_H + 5],
        gam,
        sc[SC_CS : SC_CS + 2],
        cm[SHARED],
    )
    if cp[P_TILT] != 0.0:
        # (H7) the swing measured from its quasi-steady tilt along the reference: with
        # h = C qd + G (the swing rows of affine_terms' bias), e_th = (h_th + M_th,a r_ddot)
        # / (m g l), which is sin(theta) at rest and theta + r_ddot / g on the trolley
        h = sc[SC_H : SC_H + 5]
        mgl = cp[P_NOM_M] * cp[P_NOM_G] * io[IO_Q + 2]
        for j in range(3, 5):
            acc = h[j]
            for a in range(3):
                acc += M[j, a] * rdd[a]
            e[j] = acc / mgl
    # rows of W (H2): (alpha, th2), (x, th1), (l); A = W Phi (3 x 3), b the bracket of (H5)
    a00 = a01 = a02 = a10 = a11 = a12 = a20 = a21 = a22 = 0.0
    b0 = b1 = b2 = 0.0
    for j in range(3):
        if j < 2:
            i_q = j
            i_th = 4 if j == 0 else 3
            lam = cp[P_LAM + j]
            s = lam * (ed[i_q] + cp[P_C + i_q] * e[i_q]) + ed[i_th] + cp[P_C + i_th] * e[i_th]
            w = lam * (gam[i_q] - rdd[i_q] + cp[P_C + i_q] * ed[i_q])
            w += gam[i_th] - rdd[i_th] + cp[P_C + i_th] * ed[i_th]
            r0 = lam * Minv[5 * i_q] + Minv[5 * i_th]
            r1 = lam * Minv[5 * i_q + 1] + Minv[5 * i_th + 1]
            r2 = lam * Minv[5 * i_q + 2] + Minv[5 * i_th + 2]
        else:
            s = ed[2] + cp[P_C + 2] * e[2]
            w = gam[2] - rdd[2] + cp[P_C + 2] * ed[2]
            r0 = Minv[10]
            r1 = Minv[11]
            r2 = Minv[12]
        io[SIG_S + j] = s
        # (H4)-(H5)
        rhs = -w - cp[P_KAPPA + j] * s - cp[P_ETA + j] * math.tanh(s / cp[P_PHI + j])
        if j == 0:
            a00, a01, a02, b0 = r0, r1, r2, rhs
        elif j == 1:
            a10, a11, a12, b1 = r0, r1, r2, rhs
        else:
            a20, a21, a22, b2 = r0, r1, r2, rhs
    # Cramer's rule on the 3 x 3 system A u = b
    det = (
        a00 * (a11 * a22 - a12 * a21)
        - a01 * (a10 * a22 - a12 * a20)
        + a02 * (a10 * a21 - a11 * a20)
    )
    u0 = (
        b0 * (a11 * a22 - a12 * a21) - a01 * (b1 * a22 - a12 * b2) + a02 * (b1 * a21 - a11 * b2)
    ) / det
    u1 = (
        a00 * (b1 * a22 - a12 * b2) - b0 * (a10 * a22 - a12 * a20) + a02 * (a10 * b2 - b1 * a20)
    ) / det
    u2 = (
        a00 * (a11 * b2 - b1 * a21) - a01 * (a10 * b2 - b1 * a20) + b0 * (a10 * a21 - a11 * a20)
    ) / det
    io[IO_U] = u0
    io[IO_U + 1] = u1
    # (H3)/(H5): + G_c, the hoist's share of gravity with the nominal mass
    c1, c2 = sc[SC_CS], sc[SC_CS + 1]  # cos theta1, cos theta2, from affine_terms
    io[IO_U + 2] = u2 - cp[P_NOM_M] * cp[P_NOM_G] * c1 * c2
