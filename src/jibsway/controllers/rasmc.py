"""``rasmc``: the paper's robust adaptive sliding mode controller, as published.

Sliding surface (15) ``S = e_dot + Lambda Lambda_hat(t) e`` with the adaptive gains (26);
control law (28) (the reaching law (16) with ``sgn`` replaced by ``tanh``; ``sgn`` is an
option); friction adaptation (29), (30) with the estimated friction (22), (23); disturbance
estimate (31); payload-mass estimate (32).  ``law = "full"`` uses the un-reduced law
(24)-(25) instead, with ``Gamma``, the reference acceleration and the ``Lambda_hat_dot``
terms that (28) drops.

``variant = "consistent"`` replaces (28)-(32) by laws re-derived so that the proof's
``V-dot <= 0`` holds without taking ``Phi (Phi^T Phi)^-1 Phi^T`` to be the identity
(:mod:`jibsway.controllers.rasmc_consistent`, ``docs/rasmc-consistent.md``).  The
published law (``variant = "published"``, the default) is unchanged.

Equation (31) is printed as ``D_hat = Pi_d^-1 (M^-1)^T S``; the Lyapunov derivation (35)-(37)
needs it as an update law, ``D_hat_dot = Pi_d^-1 (M^-1)^T S``, which is what is integrated.

Defaults are the gains of (46).  The paper leaves out ``phi_m``, ``lambda_i(0)``, the initial
friction estimates ``f_bar_ij`` and the initial mass estimate ``m_bar``; their defaults are
documented on :class:`RASMC`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._jit import kernel
from .._validate import boolean, choice, nonnegative, positive
from ..errors import InputError
from ..model.affine import affine_terms
from ..model.kernels import SHARED, shared_tanh
from . import kinds
from .base import Controller
from .layout import IO_Q, IO_QD, IO_U, P_NOM, P_NOM_END, P_NOM_G, KernelIo
from .rasmc_consistent import N_SCRATCH_CONSISTENT, SIGNAL_NAMES, rasmc_consistent_eval
from .sliding import (
    N_SCRATCH,
    RASMC_ADAPT,
    RASMC_CP,
    RASMC_NZ,
    RASMC_STATE,
    SC_CS,
    SC_E,
    SC_ED,
    SC_GAMMA,
    SC_H,
    SC_MINV,
    SC_RDD,
    SC_S,
    SC_V,
    SC_X,
    SCRATCH_FIELDS,
    pinv_apply,
    switch,
    tracking_errors,
)

LAYOUT = RASMC_CP
P_K = LAYOUT["k"]
P_MU = LAYOUT["mu"]
P_GAM = LAYOUT["gamma"]
P_PHI1 = LAYOUT["phi1"]
P_PHI2 = LAYOUT["phi2"]
P_PHID = LAYOUT["phid"]
P_PHIM = LAYOUT["phim"]
P_EPS = LAYOUT["epsilon"]
P_EPSF = LAYOUT["friction_epsilon"]
P_SIGN = LAYOUT["sign"]
P_FULL = LAYOUT["full"]
P_ADAPT = LAYOUT["adapt"]
P_VARIANT = LAYOUT["variant"]
P_ADAPT_GAIN = RASMC_ADAPT["gain"]
P_ADAPT_FRICTION = RASMC_ADAPT["friction"]
P_ADAPT_DISTURBANCE = RASMC_ADAPT["disturbance"]
P_ADAPT_MASS = RASMC_ADAPT["mass"]

KERNEL_IO = KernelIo(
    "rasmc",
    state=RASMC_STATE,
    signals=[("S", 5, "sliding surface (15)"), ("z", RASMC_NZ, "the internal state, as z")],
    scratch=SCRATCH_FIELDS,
)
"""``io`` of the published law (the consistent variant's: :mod:`.rasmc_consistent`)."""
NZ = KERNEL_IO.nz
NSIG = KERNEL_IO.nsig
Z0 = KERNEL_IO.z.start
Z_LAM = KERNEL_IO.z["lambda_hat"]
Z_F1 = KERNEL_IO.z["f1_hat"]
Z_F2 = KERNEL_IO.z["f2_hat"]
Z_D = KERNEL_IO.z["D_hat"]
Z_M = KERNEL_IO.z["m_hat"]
ZD_LAM = KERNEL_IO.dz["lambda_hat"]
ZD_F1 = KERNEL_IO.dz["f1_hat"]
ZD_F2 = KERNEL_IO.dz["f2_hat"]
ZD_D = KERNEL_IO.dz["D_hat"]
ZD_M = KERNEL_IO.dz["m_hat"]
SIG_S = KERNEL_IO.sig["S"]
SIG_Z = KERNEL_IO.sig["z"]
SCR = KERNEL_IO.scratch.start
VARIANT_NAMES = ("published", "consistent")


def _vec(name: str, value: tuple[float, ...], n: int, check: object = positive) -> tuple:
    v = tuple(value)
    if len(v) != n:
        raise InputError(name, f"must have {n} entries, got {len(v)}")
    return tuple(check(f"{name}[{i}]", x) for i, x in enumerate(v))  # type: ignore[operator]


@dataclass(frozen=True)
class RASMC(Controller):
    """Robust adaptive sliding mode control (the paper's (15), (26), (28)-(32)).

    Parameters
    ----------
    k
        Surface slopes ``k_1..k_5`` of ``Lambda`` (46).
    mu, gamma
        Reaching-law gains ``I = diag(mu)`` and ``H = diag(gamma)`` (46).
    phi1, phi2
        Friction adaptation gains ``Pi_1``, ``Pi_2`` (46); smaller adapts faster.
    phid
        Disturbance adaptation gains ``Pi_d`` (46).
    phim
        Mass adaptation gain ``phi_m`` (not given in the paper).  Default 0.05: of the
        order of (46)'s other gains, fast enough that the mass estimate settles within the
        run (Fig. 4 shows it converging).
    epsilon
        The positive constant in the denominator of (26); 0.5 as in (46).
    friction_epsilon
        ``epsilon`` of the estimated friction model (22); the structure of (9) is assumed
        known, so the default is the plant's default 0.01.
    lambda0
        ``lambda_i(0)``, not given in the paper.  Default 1: the surface starts as
        ``e_dot + Lambda e``, the plain sliding surface the adaptation then reshapes.
    f1_bar, f2_bar
        Initial friction estimates ``f_bar_i1``, ``f_bar_i2`` (23), not given in the paper,
        which asks for values "close to real friction through experience".  Defaults are
        half the plant's default coefficients.
    m_bar
        Initial payload-mass estimate (not given).  Default 0.5 kg, half the true mass, so
        that the estimate has something to converge from.
    switching
        ``"tanh"`` (28) or ``"sign"`` (16).
    law
        ``"reduced"``: (28) as published; ``"full"``: the un-reduced (24)-(25).  Only for
        ``variant = "published"``; the consistent variant has its own law.
    variant
        ``"published"``: the paper's (28)-(32).  ``"consistent"``: the reaching and
        adaptation laws re-derived on ``sigma = Phi^+ S`` so that ``V-dot <= 0`` holds with
        the same gains (``docs/rasmc-consistent.md``); it logs ``sigma``, ``V_sigma`` and
        ``V_dot`` besides ``S`` and the states.
    adapt_gain, adapt_friction, adapt_disturbance, adapt_mass
        Switch each adaptation law off (its estimate then stays at its initial value): for
        ablations.
    """

    kind = "rasmc"
    kind_id = kinds.RASMC
    kernel = "rasmc_variant_eval"
    k: tuple[float, ...] = (0.19, 0.1, 5.5, 7.8, 7.8)
    mu: tuple[float, ...] = (280.0,) * 5
    gamma: tuple[float, ...] = (80.0,) * 5
    phi1: tuple[float, ...] = (0.01, 0.01, 0.3)
    phi2: tuple[float, ...] = (0.1, 0.1, 0.5)
    phid: tuple[float, ...] = (0.5, 0.5, 0.5, 0.0005, 0.0005)
    phim: float = 0.05
    epsilon: float = 0.5
    friction_epsilon: float = 0.01
    lambda0: tuple[float, ...] = (1.0,) * 5
    f1_bar: tuple[float, ...] = (1.0, 2.0, 1.0)
    f2_bar: tuple[float, ...] = (0.25, 0.25, 0.25)
    m_bar: float = 0.5
    switching: str = "tanh"
    law: str = "reduced"
    variant: str = "published"
    adapt_gain: bool = True
    adapt_friction: bool = True
    adapt_disturbance: bool = True
    adapt_mass: bool = True

    def __post_init__(self) -> None:
        for name, n in (
            ("k", 5),
            ("mu", 5),
            ("gamma", 5),
            ("phi1", 3),
            ("phi2", 3),
            ("phid", 5),
            ("lambda0", 5),
        ):
            object.__setattr__(self, name, _vec(name, getattr(self, name), n))
        for name in ("f1_bar", "f2_bar"):
            object.__setattr__(self, name, _vec(name, getattr(self, name), 3, nonnegative))
        for name in ("phim", "epsilon", "friction_epsilon"):
            object.__setattr__(self, name, positive(name, getattr(self, name)))
        object.__setattr__(self, "m_bar", nonnegative("m_bar", self.m_bar))
        choice("switching", self.switching, ("tanh", "sign"))
        choice("law", self.law, ("reduced", "full"))
        choice("variant", self.variant, VARIANT_NAMES)
        if self.variant == "consistent" and self.law != "reduced":
            raise InputError(
                "law", 'applies to variant "published" only; variant "consistent" has its own law'
            )
        for name in ("adapt_gain", "adapt_friction", "adapt_disturbance", "adapt_mass"):
            boolean(name, getattr(self, name))

    @property
    def state_names(self) -> tuple[str, ...]:
        return (
            *(f"lambda_{i}" for i in range(1, 6)),
            "f11_hat",
            "f21_hat",
            "f31_hat",
            "f12_hat",
            "f22_hat",
            "f32_hat",
            *(f"d{i}_hat" for i in range(1, 6)),
            "m_hat",
        )

    @property
    def signal_names(self) -> tuple[str, ...]:
        if self.variant == "consistent":
            return (*SIGNAL_NAMES, *self.state_names)
        return ("S_alpha", "S_x", "S_l", "S_theta1", "S_theta2", *self.state_names)

    @property
    def n_scratch(self) -> int:
        if self.variant == "consistent":
            return N_SCRATCH_CONSISTENT
        return N_SCRATCH

    def fastest_rate(self) -> float:
        if self.variant == "consistent":
            # sigma-dot = -I sigma - H tanh(sigma) decays at mu_j + gamma_j near sigma = 0
            return max(m + g for m, g in zip(self.mu[:3], self.gamma[:3], strict=True))
        return max(self.mu)  # the reaching law -I S: S decays at rate mu_i

    def init(self) -> np.ndarray:
        return np.array(
            [*self.lambda0, *self.f1_bar, *self.f2_bar, 0.0, 0.0, 0.0, 0.0, 0.0, self.m_bar]
        )

    def params_array(self) -> np.ndarray:
        flags = (self.adapt_gain, self.adapt_friction, self.adapt_disturbance, self.adapt_mass)
        return LAYOUT.pack(
            nominal=self.nominal.to_array(),
            k=self.k,
            mu=self.mu,
            gamma=self.gamma,
            phi1=self.phi1,
            phi2=self.phi2,
            phid=self.phid,
            phim=self.phim,
            epsilon=self.epsilon,
            friction_epsilon=self.friction_epsilon,
            sign=float(self.switching == "sign"),
            full=float(self.law == "full"),
            adapt=[float(f) for f in flags],
            variant=float(VARIANT_NAMES.index(self.variant)),  # the published kernel ignores it
        )


@kernel
def rasmc_eval(cp: np.ndarray, io: np.ndarray, cm: np.ndarray) -> None:
    """Evaluate on ``io``; ``cm`` (3, 5, 5) is matrix scratch (no reshape of ``io`` per call)."""
    sc = io[SCR : SCR + N_SCRATCH]
    M = cm[0]
    Minv = sc[SC_MINV : SC_MINV + 25]
    h = sc[SC_H : SC_H + 5]
    gam = sc[SC_GAMMA : SC_GAMMA + 5]
    e = sc[SC_E : SC_E + 5]
    ed = sc[SC_ED : SC_ED + 5]
    S = sc[SC_S : SC_S + 5]
    v = sc[SC_V : SC_V + 5]
    rdd = sc[SC_RDD : SC_RDD + 5]
    x = sc[SC_X : SC_X + 3]
    q = io[IO_Q : IO_Q + 5]
    qd = io[IO_QD : IO_QD + 5]
    sign = cp[P_SIGN] != 0.0
    full = cp[P_FULL] != 0.0
    eps = cp[P_EPS]
    tracking_errors(io, e, ed, rdd)
    cs = sc[SC_CS : SC_CS + 2]
    table = cm[SHARED]
    affine_terms(q, qd, cp[P_NOM:P_NOM_END], M, Minv, h, gam, cs, table)
    for i in range(5):
        k = cp[P_K + i]
        lam = io[Z_LAM + i]
        S[i] = ed[i] + k * lam * e[i]  # (15) adaptive sliding surface
        # (26) adaptive gain law
        lam_dot = e[i] * (rdd[i] - gam[i] - k * lam * ed[i]) / ((e[i] * e[i] + eps) * k)
        io[ZD_LAM + i] = lam_dot if cp[P_ADAPT_GAIN] != 0.0 else 0.0
    for i in range(5):
        md = 0.0  # (M^-1 D_hat)_i
        for j in range(5):
            md += Minv[5 * i + j] * io[Z_D + j]
        # (28): reaching law -I S - H tanh(S), minus the disturbance estimate
        v[i] = -cp[P_MU + i] * S[i] - cp[P_GAM + i] * switch(S[i], sign) - md
        if full:  # (24): the terms (28) drops
            k = cp[P_K + i]
            v[i] += -gam[i] + rdd[i] - k * io[ZD_LAM + i] * e[i] - k * io[Z_LAM + i] * ed[i]
    pinv_apply(Minv, v, x)
    c12 = cs[0] * cs[1]  # cos theta1 cos theta2, from affine_terms
    g = cp[P_NOM_G]
    epsf = cp[P_EPSF]
    for j in range(3):
        v1 = shared_tanh(qd[j] / epsf, table, j)  # (23) v_1(qd)
        v2 = abs(qd[j]) * qd[j]  # (23) v_2(qd)
        u = x[j] + v1 * io[Z_F1 + j] + v2 * io[Z_F2 + j]  # (28) friction compensation
        if j == 2:
            u += io[Z_M] * (-c12 * g)  # (28) m_hat G_c*
        io[IO_U + j] = u
        phis = 0.0  # (Phi^T S)_j
        for i in range(5):
            phis += Minv[5 * i + j] * S[i]
        adapt_f = cp[P_ADAPT_FRICTION] != 0.0
        io[ZD_F1 + j] = -v1 * phis / cp[P_PHI1 + j] if adapt_f else 0.0  # (29)
        io[ZD_F2 + j] = -v2 * phis / cp[P_PHI2 + j] if adapt_f else 0.0  # (30)
        if j == 2:
            # (32) mass estimate: -S^T Phi G_c* / phi_m, G_c* = [0, 0, -C1 C2 g]
            mdot = phis * c12 * g / cp[P_PHIM]
            io[ZD_M] = mdot if cp[P_ADAPT_MASS] != 0.0 else 0.0
    for i in range(5):
        ms = 0.0  # ((M^-1)^T S)_i, M symmetric
        for j in range(5):
            ms += Minv[5 * j + i] * S[j]
        io[ZD_D + i] = ms / cp[P_PHID + i] if cp[P_ADAPT_DISTURBANCE] != 0.0 else 0.0  # (31)
    for i in range(5):
        io[SIG_S + i] = S[i]
    for i in range(NZ):
        io[SIG_Z + i] = io[Z0 + i]


@kernel
def rasmc_variant_eval(cp: np.ndarray, io: np.ndarray, cm: np.ndarray) -> None:
    """Kind ``rasmc``: the published law or, with ``cp[P_VARIANT] = 1``, the consistent one."""
    if cp[P_VARIANT] == 0.0:
        rasmc_eval(cp, io, cm)
    else:
        rasmc_consistent_eval(cp, io, cm)
