"""The control-affine form (12) of the model: ``qdd = Gamma + Phi (U_a - F_sa - G_c) + M^-1 D``.

With ``G = G'_c + G'`` split as in (11) (``G'_c`` the hoist component ``-m g C1 C2``),

    Gamma = -M^-1 (C qd + G'),     Phi = M^-1 [:, :3],     G_c = [0, 0, -m g C1 C2],

which is exactly (8) rearranged; a test checks it against the forward dynamics.  The paper's
Appendix B prints other expressions for Gamma (its ``a_1`` is the value of
``-M^-1 (C qd + G)`` with the *full* G, which differs from (11)); the controllers use the
consistent definition above.
"""

from __future__ import annotations

import numpy as np

from .._jit import kernel
from .kernels import SHARED, crane_inverse, mass_and_bias_shared, matrix_scratch, shared_sincos
from .params import PlantParams


@kernel(force_inline=True)
def affine_terms(
    q: np.ndarray,
    qd: np.ndarray,
    p: np.ndarray,
    M: np.ndarray,
    Minv: np.ndarray,
    h: np.ndarray,
    gamma: np.ndarray,
    cs: np.ndarray,
    table: np.ndarray,
) -> bool:
    """Fill ``M`` (5, 5), flat ``Minv`` (25,) and ``gamma`` (5,) at ``(q, qd)``; ``cs`` (2,)
    receives ``[cos theta1, cos theta2]``, for the caller's ``G_c`` terms (computed once).

    ``Minv[5 i + j]`` is entry ``(i, j)`` of ``M^-1``; ``Phi`` is its first three columns.
    Flat, because a (5, 5) view of the controllers' 1-D scratch costs a runtime reshape on
    every evaluation.  ``h`` is (5,) scratch.  ``table`` is the stage's shared values
    (:data:`jibsway.model.kernels.SHARED`: the sines and cosines the plant takes too).
    Returns False if M is not positive definite.
    """
    mass_and_bias_shared(q, qd, p, table, M, h)
    # (11): take the hoist's gravity -m g C1 C2 out of the bias; it is G_c, compensated apart
    c1 = shared_sincos(q[3], table, 0)[1]
    c2 = shared_sincos(q[4], table, 1)[1]
    cs[0] = c1
    cs[1] = c2
    h[2] += p[0] * p[3] * c1 * c2
    ok = crane_inverse(M, Minv)
    for i in range(5):
        s = 0.0
        for j in range(5):
            s += Minv[5 * i + j] * h[j]
        gamma[i] = -s
    return ok


def affine_form(
    q: np.ndarray, qd: np.ndarray, params: PlantParams | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """``(Gamma (5,), Phi (5, 3))`` of (12) at one state."""
    params = params or PlantParams()
    M = np.empty((5, 5))
    Minv = np.empty(25)
    gamma = np.empty(5)
    q = np.ascontiguousarray(q, dtype=np.float64)
    qd = np.ascontiguousarray(qd, dtype=np.float64)
    table = matrix_scratch()[SHARED]
    if not affine_terms(q, qd, params.to_array(), M, Minv, np.empty(5), gamma, np.empty(2), table):
        raise ValueError("mass matrix not positive definite at this state")
    return gamma, Minv.reshape(5, 5)[:, :3].copy()
