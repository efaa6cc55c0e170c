"""``rasmc`` with ``variant = "consistent"``: RASMC re-derived so that Theorem 1's V-dot <= 0 holds.

The published proof (35)-(37) takes ``P = Phi (Phi^T Phi)^-1 Phi^T`` to be the identity.
With three inputs and five sliding variables it is a rank-3 projection, and no input can
make ``V = 1/2 S^T S + ...`` (34) non-increasing: where ``Phi^T S = 0`` and ``S != 0``,
``V-dot`` does not depend on the input at all.  This variant keeps the surface (15), the
gain law (26), the estimated friction (22)-(23) and the gains (46), and applies the
reaching law and the adaptation laws to the three-vector

    sigma = Phi^+ S,        Phi^+ = (Phi^T Phi)^-1 Phi^T,        Phi^+ Phi = I_3,

the coordinates of the projection ``P S = Phi sigma``.  With ``V = 1/2 sigma^T sigma`` plus
the estimation terms of (34), the input enters ``sigma-dot`` through the identity, and the
laws below give ``V-dot = -sigma^T I sigma - sigma^T H tanh(sigma) <= 0`` exactly (the
derivation, step by step, is ``docs/rasmc-consistent.md``):

    U_a = Phi^+ (-Gamma + q_r_ddot - Lambda Lambda_hat_dot e - Lambda Lambda_hat e_dot
                 - M^-1 D_hat - M^-1 Mdot Phi sigma + Mdot M^-1 (S - Phi sigma))
          - I sigma - H tanh(sigma) + v_1 Y1_hat + v_2 Y2_hat + m_hat G_c*        (C1)
    Y1_hat_dot = -Pi_1^-1 v_1 sigma,   Y2_hat_dot = -Pi_2^-1 v_2 sigma             (C2), (C3)
    D_hat_dot = Pi_d^-1 (Phi^+ M^-1)^T sigma = Pi_d^-1 M^-1 Phi (Phi^T Phi)^-1 sigma   (C4)
    m_hat_dot = -sigma^T G_c* / phi_m                                              (C5)

The two ``Mdot`` terms are ``-(d/dt Phi^+) S``, with ``Mdot = C + C^T`` (the model's
Christoffel ``C``; ``Mdot - 2 C`` is skew).  ``I = diag(mu_1..3)``, ``H = diag(gamma_1..3)``:
sigma has three entries, one per input, so (46)'s ``mu_4,5`` and ``gamma_4,5`` have no role.

``(Phi^T Phi)^-1`` is never formed: every product with it is a left pseudo-inverse applied
to a vector (:func:`~jibsway.controllers.sliding.pinv_apply`), and
``(Phi^T Phi)^-1 sigma = Phi^+ (M[:, :3] sigma)`` because ``Phi^T M[:, :3] = I_3``.
"""

from __future__ import annotations

import numpy as np

from .._jit import kernel
from ..model.affine import affine_terms
from ..model.kernels import SHARED, coriolis_matrix, shared_tanh
from .layout import IO_Q, IO_QD, IO_U, P_NOM, P_NOM_END, Field, KernelIo
from .sliding import (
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

P_K = RASMC_CP["k"]
P_MU = RASMC_CP["mu"]
P_GAM = RASMC_CP["gamma"]
P_PHI1 = RASMC_CP["phi1"]
P_PHI2 = RASMC_CP["phi2"]
P_PHID = RASMC_CP["phid"]
P_PHIM = RASMC_CP["phim"]
P_EPS = RASMC_CP["epsilon"]
P_EPSF = RASMC_CP["friction_epsilon"]
P_SIGN = RASMC_CP["sign"]
P_ADAPT = RASMC_CP["adapt"]
P_ADAPT_GAIN = RASMC_ADAPT["gain"]
P_ADAPT_FRICTION = RASMC_ADAPT["friction"]
P_ADAPT_DISTURBANCE = RASMC_ADAPT["disturbance"]
P_ADAPT_MASS = RASMC_ADAPT["mass"]

SIGNALS: tuple[Field, ...] = (
    ("S", 5, "sliding surface (15)"),
    ("sigma", 3, "Phi^+ S"),
    ("V_sigma", 1, "1/2 sigma^T sigma, the part of V the controller can compute"),
    ("V_dot", 1, "-sigma^T I sigma - sigma^T H tanh(sigma): what (C1)-(C5) make V-dot equal"),
    ("z", RASMC_NZ, "the internal state, as the published law logs it"),
)
SIGNAL_NAMES: tuple[str, ...] = (
    "S_alpha",
    "S_x",
    "S_l",
    "S_theta1",
    "S_theta2",
    "sigma_alpha",
    "sigma_x",
    "sigma_l",
    "V_sigma",
    "V_dot",
)
"""Names of the signals before the internal states."""
KERNEL_IO = KernelIo(
    "rasmc_consistent",
    state=RASMC_STATE,
    signals=SIGNALS,
    scratch=(
        *SCRATCH_FIELDS,  # the sliding-mode scratch, then this law's
        ("C", (5, 5), "Christoffel matrix C"),
        ("sigma", 3, "sigma"),
        ("Phi_sigma", 5, "Phi sigma"),
        ("r", 5, "S - Phi sigma"),
        ("t1", 5, "temporary"),
        ("t2", 5, "temporary"),
        ("t3", 5, "temporary"),
        ("rho", 3, "(Phi^T Phi)^-1 sigma"),
    ),
)
NZ = KERNEL_IO.nz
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
SIG_SIGMA = KERNEL_IO.sig["sigma"]
SIG_V = KERNEL_IO.sig["V_sigma"]
SIG_VDOT = KERNEL_IO.sig["V_dot"]
SIG_Z = KERNEL_IO.sig["z"]
SCR = KERNEL_IO.scratch.start
SC_C = KERNEL_IO.local_scratch["C"]  # scratch addresses are relative to its start
SC_SIG = KERNEL_IO.local_scratch["sigma"]
SC_PS = KERNEL_IO.local_scratch["Phi_sigma"]
SC_R = KERNEL_IO.local_scratch["r"]
SC_T1 = KERNEL_IO.local_scratch["t1"]
SC_T2 = KERNEL_IO.local_scratch["t2"]
SC_T3 = KERNEL_IO.local_scratch["t3"]
SC_RHO = KERNEL_IO.local_scratch["rho"]
N_SCRATCH_CONSISTENT = KERNEL_IO.n_scratch


@kernel(force_inline=True)
def minv_apply(Minv: np.ndarray, x: np.ndarray, out: np.ndarray) -> None:
    """``out = M^-1 x`` with flat ``Minv`` (25,)."""
    for i in range(5):
        s = 0.0
        for j in range(5):
            s += Minv[5 * i + j] * x[j]
        out[i] = s


@kernel(force_inline=True)
def mdot_apply(C: np.ndarray, x: np.ndarray, out: np.ndarray) -> None:
    """``out = Mdot x = (C + C^T) x``: ``Mdot - 2 C`` is skew, so ``Mdot = C + C^T``."""
    for i in range(5):
        s = 0.0
        for j in range(5):
            s += (C[i, j] + C[j, i]) * x[j]
        out[i] = s


@kernel
def rasmc_consistent_eval(cp: np.ndarray, io: np.ndarray, cm: np.ndarray) -> None:
    """Evaluate on ``io``; ``cm`` (3, 5, 5) is matrix scratch (no reshape of ``io`` per call)."""
    sc = io[SCR : SCR + N_SCRATCH_CONSISTENT]
    M = cm[0]
    Minv = sc[SC_MINV : SC_MINV + 25]
    h = sc[SC_H : SC_H + 5]
    gam = sc[SC_GAMMA : SC_GAMMA + 5]
    e = sc[SC_E : SC_E + 5]
    ed = sc[SC_ED : SC_ED + 5]
    S = sc[SC_S : SC_S + 5]
    v = sc[SC_V : SC_V + 5]
    x = sc[SC_X : SC_X + 3]
    rdd = sc[SC_RDD : SC_RDD + 5]
    C = cm[1]
    sig = sc[SC_SIG : SC_SIG + 3]
    ps = sc[SC_PS : SC_PS + 5]
    r = sc[SC_R : SC_R + 5]
    t1 = sc[SC_T1 : SC_T1 + 5]
    t2 = sc[SC_T2 : SC_T2 + 5]
    t3 = sc[SC_T3 : SC_T3 + 5]
    rho = sc[SC_RHO : SC_RHO + 3]
    q = io[IO_Q : IO_Q + 5]
    qd = io[IO_QD : IO_QD + 5]
    nom = cp[P_NOM:P_NOM_END]
    sign = cp[P_SIGN] != 0.0
    eps = cp[P_EPS]
    tracking_errors(io, e, ed, rdd)
    cs = sc[SC_CS : SC_CS + 2]
    table = cm[SHARED]
    affine_terms(q, qd, nom, M, Minv, h, gam, cs, table)
    coriolis_matrix(q, qd, nom, C)
    for i in range(5):
        k = cp[P_K + i]
        lam = io[Z_LAM + i]
        S[i] = ed[i] + k * lam * e[i]  # (15) adaptive sliding surface
        # (26) adaptive gain law, as published
        lam_dot = e[i] * (rdd[i] - gam[i] - k * lam * ed[i]) / ((e[i] * e[i] + eps) * k)
        io[ZD_LAM + i] = lam_dot if cp[P_ADAPT_GAIN] != 0.0 else 0.0
    pinv_apply(Minv, S, sig)  # sigma = Phi^+ S
    for i in range(5):
        s = 0.0
        for j in range(3):
            s += Minv[5 * i + j] * sig[j]
        ps[i] = s  # P S = Phi sigma
        r[i] = S[i] - s  # the part of S no input reaches
    # -(d/dt Phi^+) S = Phi^+ (Mdot M^-1 (S - Phi sigma) - M^-1 Mdot Phi sigma)
    minv_apply(Minv, r, t1)
    mdot_apply(C, t1, t2)  # Mdot M^-1 r
    mdot_apply(C, ps, t3)
    minv_apply(Minv, t3, t1)  # M^-1 Mdot Phi sigma
    minv_apply(Minv, io[Z_D : Z_D + 5], t3)  # M^-1 D_hat
    for i in range(5):
        k = cp[P_K + i]
        # (C1): cancel what sigma-dot gets from the drift (24), the disturbance estimate
        # and the motion of Phi^+
        v[i] = (
            -gam[i]
            + rdd[i]
            - k * io[ZD_LAM + i] * e[i]
            - k * io[Z_LAM + i] * ed[i]
            - t3[i]
            - t1[i]
            + t2[i]
        )
    pinv_apply(Minv, v, x)
    c12 = cs[0] * cs[1]  # cos theta1 cos theta2, from affine_terms
    g = nom[3]
    epsf = cp[P_EPSF]
    adapt_f = cp[P_ADAPT_FRICTION] != 0.0
    vdot = 0.0
    for j in range(3):
        sw = switch(sig[j], sign)
        vdot -= cp[P_MU + j] * sig[j] * sig[j] + cp[P_GAM + j] * sig[j] * sw
        v1 = shared_tanh(qd[j] / epsf, table, j)  # (23) v_1(qd)
        v2 = abs(qd[j]) * qd[j]  # (23) v_2(qd)
        # (C1): reaching law on sigma, friction compensation
        u = x[j] - cp[P_MU + j] * sig[j] - cp[P_GAM + j] * sw
        u += v1 * io[Z_F1 + j] + v2 * io[Z_F2 + j]
        if j == 2:
            u += io[Z_M] * (-c12 * g)  # m_hat G_c*
            # (C5): -sigma^T G_c* / phi_m, G_c* = [0, 0, -C1 C2 g]
            mdot = sig[2] * c12 * g / cp[P_PHIM]
            io[ZD_M] = mdot if cp[P_ADAPT_MASS] != 0.0 else 0.0
        io[IO_U + j] = u
        io[ZD_F1 + j] = -v1 * sig[j] / cp[P_PHI1 + j] if adapt_f else 0.0  # (C2)
        io[ZD_F2 + j] = -v2 * sig[j] / cp[P_PHI2 + j] if adapt_f else 0.0  # (C3)
    # (C4): D_hat_dot = Pi_d^-1 M^-1 Phi rho with rho = (Phi^T Phi)^-1 sigma = Phi^+ M[:, :3] sigma
    for i in range(5):
        t1[i] = M[i, 0] * sig[0] + M[i, 1] * sig[1] + M[i, 2] * sig[2]
    pinv_apply(Minv, t1, rho)
    for i in range(5):
        t2[i] = Minv[5 * i] * rho[0] + Minv[5 * i + 1] * rho[1] + Minv[5 * i + 2] * rho[2]
    minv_apply(Minv, t2, t3)
    adapt_d = cp[P_ADAPT_DISTURBANCE] != 0.0
    for i in range(5):
        io[ZD_D + i] = t3[i] / cp[P_PHID + i] if adapt_d else 0.0
    for i in range(5):
        io[SIG_S + i] = S[i]
    for j in range(3):
        io[SIG_SIGMA + j] = sig[j]
    io[SIG_V] = 0.5 * (sig[0] * sig[0] + sig[1] * sig[1] + sig[2] * sig[2])
    io[SIG_VDOT] = vdot
    for i in range(NZ):
        io[SIG_Z + i] = io[Z0 + i]
