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
from .base import IO_REF, IO_Y

# scratch layout shared by the sliding-mode kernels (offsets into the scratch region)
SC_CS = 0  # cos theta1, cos theta2 (2); the rest of the first 25 is free (M is in cm[0])
SC_MINV = 25  # (5, 5), flat
SC_H = 50
SC_GAMMA = 55
SC_E = 60
SC_ED = 65
SC_S = 70
SC_V = 75
SC_X = 80
SC_RDD = 83
N_SCRATCH = 88


@kernel(inline=True)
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
        e[i] = io[IO_Y + i] - io[IO_REF + i]
        ed[i] = io[IO_Y + 5 + i] - io[IO_REF + 3 + i]
        rdd[i] = io[IO_REF + 6 + i]
    for i in range(3, 5):
        e[i] = io[IO_Y + i]
        ed[i] = io[IO_Y + 5 + i]
        rdd[i] = 0.0


@kernel
def switch(s: float, sign: bool) -> float:
    """``sgn(s)`` (16) or its smooth replacement ``tanh(s)`` (28)."""
    if sign:
        return 1.0 if s > 0.0 else (-1.0 if s < 0.0 else 0.0)
    return math.tanh(s)
