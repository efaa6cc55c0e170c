"""Pieces shared by the sliding-mode controllers (RASMC and SMC).

Both map a desired ``S``-dynamics vector ``v`` in R^5 to the three inputs with the
left pseudo-inverse of ``Phi = M^-1[:, :3]``: ``U = (Phi^T Phi)^-1 Phi^T v``.  With three
inputs and five sliding variables this is a least-squares fit, not an exact inverse:
``Phi (Phi^T Phi)^-1 Phi^T`` is a rank-3 projection, not the identity the paper's proof
of Theorem 1 treats it as.
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import kernel
from .layout import IO_Q, IO_QD, IO_R, IO_RD, IO_RDD, NOMINAL, Field, Layout, ParamLayout

SCRATCH_FIELDS: tuple[Field, ...] = (
    ("cs", 2, "cos theta1, cos theta2 (from affine_terms)"),
    ("spare", 23, "unused: the matrix M is in cm[0]"),
    ("Minv", (5, 5), "M^-1 of the nominal model, row-major"),
    ("h", 5, "bias C qd + G"),
    ("Gamma", 5, "drift M^-1 (-h) of the model (12)"),
    ("e", 5, "tracking error q - q_r"),
    ("ed", 5, "its rate qd - qd_r"),
    ("S", 5, "sliding surface"),
    ("v", 5, "the desired S-dynamics"),
    ("x", 3, "the least-squares input (Phi^T Phi)^-1 Phi^T v"),
    ("rdd", 5, "q_r's acceleration"),
)
"""The scratch the sliding-mode kernels share, from the start of their scratch region."""
SCRATCH = Layout("sliding.scratch", *SCRATCH_FIELDS)
"""Addresses relative to the scratch region (``sc = io[SCR : SCR + N_SCRATCH]``)."""
SC_CS = SCRATCH["cs"]
SC_MINV = SCRATCH["Minv"]
SC_H = SCRATCH["h"]
SC_GAMMA = SCRATCH["Gamma"]
SC_E = SCRATCH["e"]
SC_ED = SCRATCH["ed"]
SC_S = SCRATCH["S"]
SC_V = SCRATCH["v"]
SC_X = SCRATCH["x"]
SC_RDD = SCRATCH["rdd"]
N_SCRATCH = SCRATCH.size


@kernel(force_inline=True)
def pinv_apply(Minv: np.ndarray, v: np.ndarray, out: np.ndarray) -> bool:
    """``out = (Phi^T Phi)^-1 Phi^T v`` with ``Phi`` the first three columns of flat ``Minv``.

    The 3x3 normal equations are solved by a Cholesky factorization in scalars.  Returns
    False when ``Phi^T Phi`` is not numerically positive definite.
    """
    b0 = 0.0
    b1 = 0.0
    b2 = 0.0
    a00 = 0.0
    a01 = 0.0
    a02 = 0.0
    a11 = 0.0
    a12 = 0.0
    a22 = 0.0
    for i in range(5):
        p0 = Minv[5 * i]
        p1 = Minv[5 * i + 1]
        p2 = Minv[5 * i + 2]
        b0 += p0 * v[i]
        b1 += p1 * v[i]
        b2 += p2 * v[i]
        a00 += p0 * p0
        a01 += p0 * p1
        a02 += p0 * p2
        a11 += p1 * p1
        a12 += p1 * p2
        a22 += p2 * p2
    if not a00 > 0.0:
        return False
    l00 = math.sqrt(a00)
    l10 = a01 / l00
    l20 = a02 / l00
    d1 = a11 - l10 * l10
    if not d1 > 0.0:
        return False
    l11 = math.sqrt(d1)
    l21 = (a12 - l20 * l10) / l11
    d2 = a22 - l20 * l20 - l21 * l21
    if not d2 > 0.0:
        return False
    l22 = math.sqrt(d2)
    y0 = b0 / l00
    y1 = (b1 - l10 * y0) / l11
    y2 = (b2 - l20 * y0 - l21 * y1) / l22
    x2 = y2 / l22
    x1 = (y1 - l21 * x2) / l11
    x0 = (y0 - l10 * x1 - l20 * x2) / l00
    out[0] = x0
    out[1] = x1
    out[2] = x2
    return True


@kernel
def tracking_errors(io: np.ndarray, e: np.ndarray, ed: np.ndarray, rdd: np.ndarray) -> None:
    """``e = q - q_r``, ``ed = qd - qd_r`` and ``q_r``'s acceleration, with ``q_r = [r, 0, 0]``."""
    for i in range(3):
        e[i] = io[IO_Q + i] - io[IO_R + i]
        ed[i] = io[IO_QD + i] - io[IO_RD + i]
        rdd[i] = io[IO_RDD + i]
    for i in range(3, 5):
        e[i] = io[IO_Q + i]
        ed[i] = io[IO_QD + i]
        rdd[i] = 0.0


@kernel
def switch(s: float, sign: bool) -> float:
    """``sgn(s)`` (16) or its smooth replacement ``tanh(s)`` (28)."""
    if sign:
        return 1.0 if s > 0.0 else (-1.0 if s < 0.0 else 0.0)
    return math.tanh(s)


RASMC_ADAPT_FIELDS: tuple[Field, ...] = (
    ("gain", 1, "1.0: the gain law (26) on"),
    ("friction", 1, "1.0: the friction laws (29), (30) on"),
    ("disturbance", 1, "1.0: the disturbance law (31) on"),
    ("mass", 1, "1.0: the mass law (32) on"),
)
RASMC_CP = ParamLayout(
    NOMINAL,  # m, Mt, J0, g
    ("k", 5, "surface slopes k_1..k_5 of Lambda (46)"),
    ("mu", 5, "reaching-law gains I = diag(mu)"),
    ("gamma", 5, "reaching-law gains H = diag(gamma)"),
    ("phi1", 3, "friction adaptation gains Pi_1"),
    ("phi2", 3, "friction adaptation gains Pi_2"),
    ("phid", 5, "disturbance adaptation gains Pi_d"),
    ("phim", 1, "mass adaptation gain phi_m"),
    ("epsilon", 1, "the constant of (26)'s denominator"),
    ("friction_epsilon", 1, "epsilon of the estimated friction (22)"),
    ("sign", 1, "1.0: sgn (16), 0.0: tanh (28)"),
    ("full", 1, "1.0: the un-reduced law (24)-(25)"),
    ("adapt", len(RASMC_ADAPT_FIELDS), "the adaptation switches (RASMC_ADAPT)"),
    ("variant", 1, "0: published (28)-(32); 1: consistent (rasmc_consistent.py)"),
    owner="rasmc.cp",
)
"""``cp`` of kind ``rasmc``, both variants (:mod:`.rasmc`, :mod:`.rasmc_consistent`)."""
RASMC_ADAPT = Layout("rasmc.cp.adapt", *RASMC_ADAPT_FIELDS, start=RASMC_CP["adapt"])
"""The block ``adapt`` of :data:`RASMC_CP`, one switch per adaptation law."""
RASMC_STATE: tuple[Field, ...] = (
    ("lambda_hat", 5, "adaptive surface gains (26)"),
    ("f1_hat", 3, "Coulomb friction estimates (29)"),
    ("f2_hat", 3, "quadratic friction estimates (30)"),
    ("D_hat", 5, "disturbance estimate (31)"),
    ("m_hat", 1, "payload mass estimate (32) [kg]"),
)
"""The internal state of kind ``rasmc``, both variants."""
RASMC_NZ = Layout("rasmc.z", *RASMC_STATE).size
"""Its size."""
