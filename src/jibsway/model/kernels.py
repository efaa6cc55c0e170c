"""Compiled model kernels: the generated M, C, G and energy, a 5x5 solver, friction (9).

Every kernel takes and fills plain float64 arrays (no Python objects), so the single-run
engine and any batched engine share them.  Parameter vector ``p = [m, Mt, J0, g]``.
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import kernel
from . import _generated
from ._terms import mass_and_bias as mass_and_bias_terms

mass_matrix = kernel(_generated.mass_matrix)
coriolis_matrix = kernel(_generated.coriolis_matrix)
gravity = kernel(_generated.gravity)
bias = kernel(_generated.bias)
energy = kernel(_generated.energy)
mass_and_bias = kernel(_generated.mass_and_bias, force_inline=True)
payload_position = kernel(_generated.payload_position)
payload_jacobian = kernel(_generated.payload_jacobian, force_inline=True)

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


@kernel(force_inline=True)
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


@kernel(force_inline=True)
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


@kernel(force_inline=True)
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


@kernel(force_inline=True)
def friction(qd: np.ndarray, fr: np.ndarray, out: np.ndarray) -> None:
    """Friction on the actuated axes: (9) with an optional Stribeck breakaway peak.

    ``F_i = (f_i1 + (fs_i - f_i1) exp(-(qd_i / vs_i)^2)) tanh(qd_i / eps_i) + f_i2 |qd_i| qd_i``

    ``fr = [f1 (3), f2 (3), eps (3), fs (3), vs (3)]``; ``out`` has 3 entries.  With
    ``fs = f1`` (the default) the bracket is exactly ``f_i1`` and this is the paper's (9).
    """
    for i in range(N_ACTUATED):
        v = qd[i]
        out[i] = _friction_of(v, fr, i, math.tanh(v / fr[6 + i]))


@kernel(force_inline=True)
def _friction_of(v: float, fr: np.ndarray, i: int, t: float) -> float:
    """Axis ``i``'s friction at speed ``v``, given ``t = tanh(v / eps_i)``."""
    level = fr[i]
    if fr[9 + i] != fr[i]:
        w = v / fr[12 + i]
        level += (fr[9 + i] - fr[i]) * math.exp(-w * w)
    return level * t + fr[3 + i] * abs(v) * v


@kernel(force_inline=True)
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


# --------------------------------------------------------------------------------------
# values the plant and the controller share within a stage
#
# In continuous mode without sensor effects the controller measures exactly the stage
# state, so both take the sines and cosines of the same swing angles, and a controller's
# tanh(qd_j / epsilon) often has the plant friction's argument (both default to 0.01).
# A small table keyed by the argument's bits hands the second caller the first one's
# value: the same function of the same argument, so the numbers do not change by one bit,
# and a stage calls the C library half as often.  The table is ``cm[SHARED]`` of the
# controllers' matrix scratch (engine/contract.py Workspace.cm), so the controllers reach
# it through the argument they already take; it starts as NaN, which matches no argument.

SHARED = 2  # cm[SHARED] (5, 5): rows 0, 1 [theta, sin, cos]; rows 2..4 [arg, tanh(arg)]
ROW_TANH = 2  # the first tanh row (one per actuated axis)


def matrix_scratch() -> np.ndarray:
    """The controllers' matrix scratch ``cm`` (3, 5, 5): two matrices and the shared table."""
    cm = np.zeros((3, 5, 5))
    cm[SHARED] = math.nan
    return cm


@kernel(force_inline=True)
def _same(key: float, x: float) -> bool:
    """Whether ``x`` has the bits of ``key`` (``==`` alone takes -0.0 for 0.0)."""
    return key == x and math.copysign(1.0, key) == math.copysign(1.0, x)


@kernel(force_inline=True)
def shared_sincos(x: float, table: np.ndarray, row: int) -> tuple[float, float]:
    """``(sin x, cos x)``, from row ``row`` of the shared table when it holds ``x``."""
    if not _same(table[row, 0], x):
        table[row, 0] = x
        table[row, 1] = math.sin(x)
        table[row, 2] = math.cos(x)
    return table[row, 1], table[row, 2]


@kernel(force_inline=True)
def shared_tanh(x: float, table: np.ndarray, axis: int) -> float:
    """``tanh x``, from the shared table's row of ``axis`` when it holds ``x``."""
    row = ROW_TANH + axis
    if not _same(table[row, 0], x):
        table[row, 0] = x
        table[row, 1] = math.tanh(x)
    return table[row, 1]


@kernel(force_inline=True)
def mass_and_bias_shared(
    q: np.ndarray, qd: np.ndarray, p: np.ndarray, table: np.ndarray, M: np.ndarray, h: np.ndarray
) -> None:
    """:func:`jibsway.model._generated.mass_and_bias` with the swing angles' sines and
    cosines from the shared table (the same expressions, :mod:`jibsway.model._terms`)."""
    s1, c1 = shared_sincos(q[3], table, 0)
    s2, c2 = shared_sincos(q[4], table, 1)
    M00, M01, M02, M03, M04, M11, M12, M13, M14, M22, M33, M44, h0, h1, h2, h3, h4 = (
        mass_and_bias_terms(
            q[1], q[2], s1, c1, s2, c2, qd[0], qd[1], qd[2], qd[3], qd[4], p[0], p[1], p[2], p[3]
        )
    )
    M[0, 0] = M00
    M[0, 1] = M01
    M[0, 2] = M02
    M[0, 3] = M03
    M[0, 4] = M04
    M[1, 1] = M11
    M[1, 2] = M12
    M[1, 3] = M13
    M[1, 4] = M14
    M[2, 2] = M22
    M[3, 3] = M33
    M[4, 4] = M44
    M[2, 3] = 0.0
    M[2, 4] = 0.0
    M[3, 4] = 0.0
    for i in range(5):
        for j in range(i):
            M[i, j] = M[j, i]
    h[0] = h0
    h[1] = h1
    h[2] = h2
    h[3] = h3
    h[4] = h4


@kernel(force_inline=True)
def accelerations_shared(
    q: np.ndarray,
    qd: np.ndarray,
    tau: np.ndarray,
    p: np.ndarray,
    table: np.ndarray,
    M: np.ndarray,
    rhs: np.ndarray,
    out: np.ndarray,
) -> bool:
    """:func:`accelerations` with the sines and cosines from the shared table."""
    mass_and_bias_shared(q, qd, p, table, M, rhs)
    for i in range(N_DOF):
        rhs[i] = tau[i] - rhs[i]
    return crane_solve(M, rhs, out)


@kernel(force_inline=True)
def friction_shared(qd: np.ndarray, fr: np.ndarray, table: np.ndarray, out: np.ndarray) -> None:
    """:func:`friction` with its tanh from the shared table."""
    for i in range(N_ACTUATED):
        v = qd[i]
        out[i] = _friction_of(v, fr, i, shared_tanh(v / fr[6 + i], table, i))
