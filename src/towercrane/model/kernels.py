"""Compiled model kernels: the generated M, C, G and energy, a 5x5 solver, friction (9).

Every kernel takes and fills plain float64 arrays (no Python objects), so the single-run
engine and any batched engine share them.  Parameter vector ``p = [m, Mt, J0, g]``.
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import kernel
from . import _generated

mass_matrix = kernel(_generated.mass_matrix)
coriolis_matrix = kernel(_generated.coriolis_matrix)
gravity = kernel(_generated.gravity)
bias = kernel(_generated.bias)
energy = kernel(_generated.energy)
mass_and_bias = kernel(_generated.mass_and_bias, inline=True)
payload_position = kernel(_generated.payload_position)
payload_jacobian = kernel(_generated.payload_jacobian, inline=True)

N_DOF = 5
N_ACTUATED = 3
N_FRICTION = 15  # f1 (3), f2 (3), epsilon (3), fs (3), vs (3)


@kernel
def cholesky_solve(A: np.ndarray, b: np.ndarray, L: np.ndarray, out: np.ndarray) -> bool:
    """Solve ``A out = b`` for symmetric positive definite ``A`` (n x n), no allocation.

    ``L`` is scratch of A's shape.  Returns False (and leaves ``out`` undefined) when ``A``
    is not numerically positive definite.
    """
    n = A.shape[0]
    for j in range(n):
        s = A[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if not s > 0.0:
            return False
        d = math.sqrt(s)
        L[j, j] = d
        for i in range(j + 1, n):
            s = A[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            L[i, j] = s / d
    for i in range(n):
        s = b[i]
        for k in range(i):
            s -= L[i, k] * out[k]
        out[i] = s / L[i, i]
    for i in range(n - 1, -1, -1):
        s = out[i]
        for k in range(i + 1, n):
            s -= L[k, i] * out[k]
        out[i] = s / L[i, i]
    return True


@kernel(inline=True)
def _schur(M: np.ndarray) -> tuple[bool, float, float, float, float, float, float]:
    """``(ok, 1/M22, 1/M33, 1/M44, S00, S01, S11)``: the diagonal block's inverse and the
    2x2 Schur complement ``S = A - B D^-1 B^T`` onto (alpha, x); ``ok`` is False unless M
    is numerically positive definite."""
    d2 = M[2, 2]
    d3 = M[3, 3]
    d4 = M[4, 4]
    if not (d2 > 0.0 and d3 > 0.0 and d4 > 0.0):
        return False, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    i2 = 1.0 / d2
    i3 = 1.0 / d3
    i4 = 1.0 / d4
    s00 = M[0, 0] - M[0, 2] * M[0, 2] * i2 - M[0, 3] * M[0, 3] * i3 - M[0, 4] * M[0, 4] * i4
    s01 = M[0, 1] - M[0, 2] * M[1, 2] * i2 - M[0, 3] * M[1, 3] * i3 - M[0, 4] * M[1, 4] * i4
    s11 = M[1, 1] - M[1, 2] * M[1, 2] * i2 - M[1, 3] * M[1, 3] * i3 - M[1, 4] * M[1, 4] * i4
    ok = s00 > 0.0 and s00 * s11 - s01 * s01 > 0.0
    return ok, i2, i3, i4, s00, s01, s11


@kernel(inline=True)
def crane_solve(M: np.ndarray, b: np.ndarray, out: np.ndarray) -> bool:
    """Solve ``M out = b`` for the crane's mass matrix by block elimination.

    M's lower-right (l, theta1, theta2) block is diagonal (m34 = m35 = m45 = 0 for this
    model; a test checks it), so the Schur complement onto (alpha, x) is a 2x2 system.
    About a third of the cost of :func:`cholesky_solve`.  Returns False unless M is
    numerically positive definite.
    """
    ok, i2, i3, i4, s00, s01, s11 = _schur(M)
    if not ok:
        return False
    w2 = b[2] * i2
    w3 = b[3] * i3
    w4 = b[4] * i4
    r0 = b[0] - M[0, 2] * w2 - M[0, 3] * w3 - M[0, 4] * w4
    r1 = b[1] - M[1, 2] * w2 - M[1, 3] * w3 - M[1, 4] * w4
    idet = 1.0 / (s00 * s11 - s01 * s01)
    a0 = (s11 * r0 - s01 * r1) * idet
    a1 = (s00 * r1 - s01 * r0) * idet
    out[0] = a0
    out[1] = a1
    out[2] = w2 - (M[0, 2] * a0 + M[1, 2] * a1) * i2
    out[3] = w3 - (M[0, 3] * a0 + M[1, 3] * a1) * i3
    out[4] = w4 - (M[0, 4] * a0 + M[1, 4] * a1) * i4
    return True


@kernel(inline=True)
def crane_inverse(M: np.ndarray, out: np.ndarray) -> bool:
    """``M^-1`` by the same block elimination as :func:`crane_solve`, into flat ``out`` (25,).

    With ``A = M[:2, :2]``, ``B = M[:2, 2:]``, diagonal ``D = M[2:, 2:]`` and the Schur
    complement ``S = A - B D^-1 B^T``::

        M^-1 = [[ S^-1,              -S^-1 B D^-1                 ],
                [ -D^-1 B^T S^-1,    D^-1 + D^-1 B^T S^-1 B D^-1  ]]

    ``out[5 i + j]`` is entry ``(i, j)``.  About a fifth of the cost of five solves with unit
    vectors.  Returns False unless M is numerically positive definite.
    """
    ok, i2, i3, i4, s00, s01, s11 = _schur(M)
    if not ok:
        return False
    idet = 1.0 / (s00 * s11 - s01 * s01)
    t00 = s11 * idet  # S^-1
    t01 = -s01 * idet
    t11 = s00 * idet
    out[0] = t00
    out[1] = t01
    out[5] = t01
    out[6] = t11
    # W = B D^-1 (2 x 3): row a, column c is M[a, 2 + c] / M[2 + c, 2 + c]
    w00 = M[0, 2] * i2
    w01 = M[0, 3] * i3
    w02 = M[0, 4] * i4
    w10 = M[1, 2] * i2
    w11 = M[1, 3] * i3
    w12 = M[1, 4] * i4
    # upper right block -S^-1 W, and its transpose below
    for c in range(3):
        wa = w00 if c == 0 else (w01 if c == 1 else w02)
        wb = w10 if c == 0 else (w11 if c == 1 else w12)
        u0 = -(t00 * wa + t01 * wb)
        u1 = -(t01 * wa + t11 * wb)
        out[2 + c] = u0
        out[7 + c] = u1
        out[5 * (2 + c)] = u0
        out[5 * (2 + c) + 1] = u1
    # lower right block D^-1 + W^T S^-1 W
    for c in range(3):
        wa = w00 if c == 0 else (w01 if c == 1 else w02)
        wb = w10 if c == 0 else (w11 if c == 1 else w12)
        for e in range(c, 3):
            xa = w00 if e == 0 else (w01 if e == 1 else w02)
            xb = w10 if e == 0 else (w11 if e == 1 else w12)
            v = wa * (t00 * xa + t01 * xb) + wb * (t01 * xa + t11 * xb)
            if e == c:
                v += i2 if c == 0 else (i3 if c == 1 else i4)
            out[5 * (2 + c) + 2 + e] = v
            out[5 * (2 + e) + 2 + c] = v
    return True


@kernel(inline=True)
def friction(qd: np.ndarray, fr: np.ndarray, out: np.ndarray) -> None:
    """Friction on the actuated axes: (9) with an optional Stribeck breakaway peak.

    ``F_i = (f_i1 + (fs_i - f_i1) exp(-(qd_i / vs_i)^2)) tanh(qd_i / eps_i) + f_i2 |qd_i| qd_i``

    ``fr = [f1 (3), f2 (3), eps (3), fs (3), vs (3)]``; ``out`` has 3 entries.  With
    ``fs = f1`` (the default) the bracket is exactly ``f_i1`` and this is the paper's (9).
    """
    for i in range(N_ACTUATED):
        v = qd[i]
        level = fr[i]
        if fr[9 + i] != fr[i]:
            w = v / fr[12 + i]
            level += (fr[9 + i] - fr[i]) * math.exp(-w * w)
        out[i] = level * math.tanh(v / fr[6 + i]) + fr[3 + i] * abs(v) * v


@kernel(inline=True)
def accelerations(
    q: np.ndarray,
    qd: np.ndarray,
    tau: np.ndarray,
    p: np.ndarray,
    M: np.ndarray,
    L: np.ndarray,
    rhs: np.ndarray,
    out: np.ndarray,
) -> bool:
    """(10) ``qdd = M(q)^-1 (tau - C(q, qd) qd - G(q))`` for a generalized force ``tau`` (5,).

    ``M`` is (5, 5) scratch, ``L`` unused (kept for kernels that solve by Cholesky), ``rhs``
    (5,) scratch.  Returns False if M is not positive definite.
    """
    mass_and_bias(q, qd, p, M, rhs)
    for i in range(N_DOF):
        rhs[i] = tau[i] - rhs[i]
    return crane_solve(M, rhs, out)
