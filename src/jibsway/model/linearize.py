"""Linearization of the plant about an operating point, and the continuous-time LQR gain.

The paper's LQR (48)-(50) is designed on the model linearized at the target
(x = 0.8 m, l = 1.0 m, theta = 0, held by Fl = -m g); reproducing its printed gains from
Q and R is a check of the model (PAPER-NOTES.md, claim C11).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .friction import Friction
from .kernels import accelerations, gravity
from .kernels import friction as friction_kernel
from .params import PlantParams

# The paper's LQR state order [e_a, de_a, e_x, de_x, e_l, de_l, th1, dth1, th2, dth2] as
# indices into our state [q (5), qd (5)].
PAPER_STATE_ORDER = (0, 5, 1, 6, 2, 7, 3, 8, 4, 9)
PAPER_STATE_NAMES = (
    "e_alpha",
    "de_alpha",
    "e_x",
    "de_x",
    "e_l",
    "de_l",
    "theta1",
    "dtheta1",
    "theta2",
    "dtheta2",
)
"""Names of the paper's LQR state order (48)-(50)."""


@dataclass(frozen=True)
class Linearization:
    """``dx/dt = A (x - x_op) + B (u - u_op)`` with ``x = [q, qd]``, ``u = [T, Fx, Fl]``."""

    A: np.ndarray
    B: np.ndarray
    x_op: np.ndarray
    u_op: np.ndarray

    def eigenvalues(self) -> np.ndarray:
        """Eigenvalues of A."""
        return np.linalg.eigvals(self.A)

    def reordered(self, order: tuple[int, ...] = PAPER_STATE_ORDER) -> Linearization:
        """The same system with the state permuted (default: the paper's LQR order)."""
        idx = np.asarray(order)
        return Linearization(self.A[np.ix_(idx, idx)], self.B[idx], self.x_op[idx], self.u_op)


def _xdot(x: np.ndarray, u: np.ndarray, p: np.ndarray, fr: np.ndarray | None) -> np.ndarray:
    q = np.ascontiguousarray(x[:5])
    qd = np.ascontiguousarray(x[5:])
    tau = np.zeros(5)
    tau[:3] = u
    if fr is not None:
        f = np.empty(3)
        friction_kernel(qd, fr, f)
        tau[:3] -= f
    M = np.empty((5, 5))
    rhs = np.empty(5)
    qdd = np.empty(5)
    if not accelerations(q, qd, tau, p, M, M, rhs, qdd):
        raise ValueError("mass matrix not positive definite at the operating point")
    return np.concatenate([qd, qdd])


def holding_input(q: np.ndarray, params: PlantParams) -> np.ndarray:
    """Inputs that hold the crane at rest at ``q``: the actuated part of G(q)."""
    g = np.empty(5)
    gravity(np.ascontiguousarray(q, dtype=np.float64), params.to_array(), g)
    return g[:3].copy()


def linearize(
    q_op: np.ndarray,
    params: PlantParams | None = None,
    u_op: np.ndarray | None = None,
    friction: Friction | None = None,
    step: float = 1e-6,
) -> Linearization:
    """Jacobians of the plant at rest at ``q_op`` by central differences.

    Parameters
    ----------
    q_op
        Operating configuration ``[alpha, x, l, theta1, theta2]`` (SI); velocities zero.
    params
        Plant parameters (default Table 1).
    u_op
        Operating input; default :func:`holding_input` (for the paper's target,
        ``Fl = -m g``).
    friction
        Include friction (9) in the linearization; default none, as for the paper's LQR.
    step
        Relative finite-difference step; the result is accurate to about ``step**2``.
    """
    params = params or PlantParams()
    q_op = np.asarray(q_op, dtype=np.float64)
    u_op = holding_input(q_op, params) if u_op is None else np.asarray(u_op, dtype=np.float64)
    p = params.to_array()
    fr = friction.to_array() if friction is not None and friction.enabled else None
    x_op = np.concatenate([q_op, np.zeros(5)])
    A = np.empty((10, 10))
    B = np.empty((10, 3))
    for j in range(10):
        h = step * max(1.0, abs(x_op[j]))
        e = np.zeros(10)
        e[j] = h
        A[:, j] = (_xdot(x_op + e, u_op, p, fr) - _xdot(x_op - e, u_op, p, fr)) / (2 * h)
    for j in range(3):
        h = step * max(1.0, abs(u_op[j]))
        e = np.zeros(3)
        e[j] = h
        B[:, j] = (_xdot(x_op, u_op + e, p, fr) - _xdot(x_op, u_op - e, p, fr)) / (2 * h)
    return Linearization(A, B, x_op, u_op)


def quasi_static(lin: Linearization) -> tuple[np.ndarray, np.ndarray]:
    """Input and swing per unit acceleration of the three actuated axes, swing at rest.

    Solves ``qdd_a = A_a,th th + B_a u`` and ``0 = A_th,th th + B_th u`` (the swing rows at
    their quasi-steady tilt) for ``u`` and ``th``: returns ``U (3, 3)`` and ``TH (2, 3)``
    with ``u = U qdd_a`` and ``th = TH qdd_a``.  On the trolley ``U = Mt + m`` and
    ``TH = -1 / g``: the payload trails a steadily accelerating trolley at ``-a / g``.
    ``lin`` must be in the state order ``[q, qd]`` (not :meth:`Linearization.reordered`).
    """
    act, sw, ang = [5, 6, 7], [8, 9], [3, 4]
    lhs = np.zeros((5, 5))
    lhs[:3, :3] = lin.B[act]
    lhs[:3, 3:] = lin.A[np.ix_(act, ang)]
    lhs[3:, :3] = lin.B[sw]
    lhs[3:, 3:] = lin.A[np.ix_(sw, ang)]
    rhs = np.zeros((5, 3))
    rhs[:3] = np.eye(3)
    sol = np.linalg.solve(lhs, rhs)
    return np.asarray(sol[:3]), np.asarray(sol[3:])


def lqr(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray) -> np.ndarray:
    """Continuous-time LQR gain ``K = R^-1 B^T P`` (``u = -K x``), P from the Riccati equation."""
    from scipy.linalg import solve_continuous_are

    P = solve_continuous_are(A, B, Q, R)
    return np.asarray(np.linalg.solve(R, B.T @ P))
