"""The hook and its payload: a double pendulum below the trolley, written once for every path.

A hook of mass ``hook_mass`` hangs on the hoist rope (length ``l``, direction
``theta1, theta2`` from the trolley, as the rigid model's payload does) and the payload
(the plant's ``m``) hangs on a sling of length ``sling_length`` below it, the sling's
direction ``phi1, phi2`` absolute in the jib frame and in the rope angles' convention::

    hook     = Rz(alpha) [x + l S1 C2,  l S2,  -l C1 C2]
    payload  = hook + Rz(alpha) s [sin(phi1) cos(phi2),  sin(phi2),  -cos(phi1) cos(phi2)]

Coordinates ``q = [alpha, x, l, theta1, theta2, phi1, phi2]``, parameters
``p = [m, Mt, J0, g, m_hook, s]``; M, C qd + G, the energy and the positions are derived
by :func:`jibsway.model.derive.derive_rigging` into ``_generated_rigging.py``.

:func:`rigging_rhs` is the right-hand side: friction (9) and the drives' inputs on alpha,
x, l; the disturbance on the first five coordinates (the rope's angles, as in the rigid
model); the end stops' buffers; the wind force on the payload through its Jacobian
``J_p(q)^T F``; the turbulent wind's drag on the payload (through ``J_p``) and on the
hoist rope (its midpoint, between the trolley and the hook; the sling's own drag is
neglected); then ``qdd = M(q)^-1 (tau - C qd - G)`` by
:func:`~jibsway.model.kernels.cholesky_solve`.

The rope tension at the hook is ``T = -(Fl - F_l + D_l + B_l)``, the same expression as
the rigid model's (:mod:`jibsway.engine.derived`): ``dp/dl = e`` for both hook and
payload (the sling's angles are absolute), so Lagrange's ``l`` equation is the two
masses' Newton equation along the rope, in which only the rope's pull ``-T e``, gravity
and the loads on the payload appear.  :func:`rope_tension` evaluates it.

Drive trains (:mod:`jibsway.model.drives`) run with the hook plant as with the rigid
model: :func:`rigging_rhs_driven` adds the rigid model's drive block
(:func:`jibsway.model.drives.drive_block`: the gear's loss and the brake in ``tau``, the
reflected inertia ``J_m k^2`` on the 7x7 mass matrix's first three diagonal entries).
With a hoist train the logged ``rope_tension`` is, as on the rigid rope, minus the hoist
side's ``Q_l`` as the engine applied it, with the drum's pull
``eta^(+-1) Fl + F_brake - J_r l_ddot`` for ``Fl``
(:func:`jibsway.engine.rk4.rope_side_input`; the mean of the two steps around a sample,
:mod:`jibsway.engine.derived`): the rope's pull at the hook, what the slack-rope check
sees.

Written in the subset of Python that numba compiles and that CPython runs on numpy arrays
alike; the kernel allocates nothing (its matrices are views of ``scratch``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._jit import kernel
from .._validate import nonnegative
from ..errors import InputError
from . import _generated_rigging as _gen
from .drives import drive_block
from .endstops import ACTION_BUFFER, COL_ACTION, ROW_ROPE, ROW_TROLLEY, buffer_force
from .kernels import _friction_of, cholesky_solve, friction
from .kernels import payload_jacobian as hook_jacobian  # the rigid payload's, at the hook
from .plants import HOOK_SCRATCH, HOOK_STATES, P_PHI1, R_HOOK, R_SLING
from .turbulence import payload_drag, rope_drag

mass_matrix = kernel(_gen.mass_matrix)
bias = kernel(_gen.bias)
mass_and_bias = kernel(_gen.mass_and_bias, force_inline=True)
energy = kernel(_gen.energy)
hook_position = kernel(_gen.hook_position)
payload_position = kernel(_gen.payload_position)
payload_jacobian = kernel(_gen.payload_jacobian, force_inline=True)

N_DOF = 7
N_P = HOOK_STATES.size
"""The model's extra states after the hook's ten: ``[phi1, phi2, phi1_dot, phi2_dot]``
(:data:`jibsway.model.plants.HOOK_STATES`)."""

N_SCRATCH = HOOK_SCRATCH.size
"""Floats of :func:`rigging_rhs`'s scratch (:data:`jibsway.model.plants.HOOK_SCRATCH`)."""
S_P = HOOK_SCRATCH["p"]
S_Q = HOOK_SCRATCH["q"]
S_QD = HOOK_SCRATCH["qd"]
S_TAU = HOOK_SCRATCH["tau"]
S_RHS = HOOK_SCRATCH["rhs"]
S_QDD = HOOK_SCRATCH["qdd"]
S_M = HOOK_SCRATCH["M"]
S_L = HOOK_SCRATCH["L"]
S_J = HOOK_SCRATCH["J"]
S_JH = HOOK_SCRATCH["Jh"]
S_FRIC = HOOK_SCRATCH["fric"]


def scratch() -> np.ndarray:
    """A fresh scratch array for :func:`rigging_rhs` (``N_SCRATCH``,)."""
    return np.zeros(N_SCRATCH)


@dataclass(frozen=True)
class Rigging:
    """A hook on the hoist rope and the payload on a sling below it (scenario ``[rigging]``).

    Parameters
    ----------
    hook_mass
        The hook's (hook block's) mass [kg]: > 0 with a sling; 0 without one.
    sling_length
        The sling's length from the hook to the payload's centre [m], >= 0; 0 (the
        default) is no rigging: the payload hangs on the rope itself, the paper's single
        pendulum, and ``hook_mass`` must be 0 too (a hook without a sling is part of the
        payload: its mass belongs in ``plant.m``).
    """

    hook_mass: float = 0.0
    sling_length: float = 0.0

    def __post_init__(self) -> None:
        s = nonnegative("rigging.sling_length", self.sling_length)
        mh = nonnegative("rigging.hook_mass", self.hook_mass)
        if s > 0.0 and not mh > 0.0:
            raise InputError("rigging.hook_mass", "must be > 0 kg with a sling (sling_length > 0)")
        if s == 0.0 and mh > 0.0:
            raise InputError(
                "rigging.hook_mass",
                f"must be 0 without a sling (sling_length = 0), got {mh:g} kg: "
                "a hook on the rope itself is part of the payload (add it to plant.m)",
            )
        object.__setattr__(self, "sling_length", s)
        object.__setattr__(self, "hook_mass", mh)

    @property
    def active(self) -> bool:
        """Whether there is a sling (else the plant is the single pendulum)."""
        return self.sling_length > 0.0

    def to_array(self) -> np.ndarray:
        """``[hook_mass, sling_length]``, the ``rig`` argument of :func:`rigging_rhs`."""
        return np.array([self.hook_mass, self.sling_length], dtype=np.float64)

    def write_params(self, rope_params: np.ndarray) -> np.ndarray:
        """``rope_params`` (:data:`jibsway.model.plants.ROPE_PARAMS`) with the hook's
        fields set (a copy)."""
        out = np.array(rope_params, dtype=np.float64)
        out[R_HOOK] = self.hook_mass
        out[R_SLING] = self.sling_length
        return out

    @staticmethod
    def initial(theta1: float, theta2: float, theta1_dot: float, theta2_dot: float) -> np.ndarray:
        """The hook plant's initial states ``p`` (4): the sling on the rope's line, turning
        with it (``phi = theta``, ``phi_dot = theta_dot``) [rad], [rad/s]."""
        return np.array([theta1, theta2, theta1_dot, theta2_dot], dtype=np.float64)

    def to_dict(self) -> dict[str, float]:
        """The section as a scenario writes it."""
        return {"hook_mass": self.hook_mass, "sling_length": self.sling_length}


def parameters(plant: np.ndarray, rig: np.ndarray) -> np.ndarray:
    """The generated code's parameter vector ``[m, Mt, J0, g, m_hook, s]`` (6) from the
    plant's ``[m, Mt, J0, g]`` and :meth:`Rigging.to_array`."""
    return np.concatenate([np.asarray(plant, dtype=np.float64)[:4], rig[:2]])


@kernel(inline=True)  # returns views: numba inlines it (a call cannot)
def _load(
    m: Any, X: np.ndarray, rig: np.ndarray, ip: int, sc: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The parameters and ``q``, ``qd`` (7) into ``sc`` from ``X`` (the hook's ten at 0,
    ``[phi1, phi2, phi1_dot, phi2_dot]`` at ``ip``); returns the views of ``sc``
    ``(p (6), q (7), qd (7), tau (7))``."""
    for i in range(4):
        sc[S_P + i] = m.plant_params[i]
    sc[S_P + 4] = rig[0]
    sc[S_P + 5] = rig[1]
    for i in range(5):
        sc[S_Q + i] = X[i]
        sc[S_QD + i] = X[5 + i]
    for i in range(2):
        sc[S_Q + 5 + i] = X[ip + i]
        sc[S_QD + 5 + i] = X[ip + 2 + i]
    p = sc[S_P : S_P + 6]
    q = sc[S_Q : S_Q + N_DOF]
    qd = sc[S_QD : S_QD + N_DOF]
    tau = sc[S_TAU : S_TAU + N_DOF]
    return p, q, qd, tau


@kernel(inline=True)  # returns views: numba inlines it (a call cannot)
def rigging_force(
    m: Any,
    X: np.ndarray,
    u: np.ndarray,
    loads: np.ndarray,
    r: int,
    rig: np.ndarray,
    ip: int,
    sc: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The generalized force ``tau`` (7) of :func:`rigging_rhs` into ``sc`` (with ``q``,
    ``qd`` and the parameters): drive input minus friction plus the loads.  Returns the
    views of ``sc`` ``(p (6), q (7), qd (7), tau (7))``."""
    views = _load(m, X, rig, ip, sc)
    p, q, qd, tau = views
    fric = sc[S_FRIC : S_FRIC + 3]
    friction(qd, m.friction_params, fric)
    for i in range(3):
        tau[i] = u[i] - fric[i] + loads[r, i]
    tau[3] = loads[r, 3]
    tau[4] = loads[r, 4]
    tau[5] = 0.0
    tau[6] = 0.0
    ev = m.event_table
    if ev[ROW_TROLLEY, COL_ACTION] == ACTION_BUFFER:
        tau[1] += buffer_force(q[1], qd[1], ev, ROW_TROLLEY)
    if ev[ROW_ROPE, COL_ACTION] == ACTION_BUFFER:
        tau[2] += buffer_force(q[2], qd[2], ev, ROW_ROPE)
    wf = loads[r, 5]
    wtab = m.wind_table
    kp = wtab[1, 0]
    kr = wtab[1, 1]
    if wf == 0.0 and kp == 0.0 and kr == 0.0:
        return views
    J = sc[S_J : S_J + 3 * N_DOF].reshape((3, N_DOF))
    payload_jacobian(q, p, J)
    if wf != 0.0:
        wdir = m.wind_dir
        for i in range(N_DOF):
            tau[i] += wf * (J[0, i] * wdir[0] + J[1, i] * wdir[1] + J[2, i] * wdir[2])
    if kp != 0.0:  # through the payload's own Jacobian (3, 7)
        payload_drag(qd, loads[r, 6], loads[r, 7], loads[r, 8], kp, J, tau)
    if kr != 0.0:
        # the hoist rope's drag is the rigid model's with the hook for the payload: on the
        # first five coordinates, through the hook's Jacobian (the sling's drag neglected)
        Jh = sc[S_JH : S_JH + 15].reshape((3, 5))
        hook_jacobian(q, Jh)
        rope_drag(q, qd, loads[r, 6], loads[r, 7], loads[r, 8], kr, Jh, tau)
    return views


@kernel(force_inline=True)
def rigging_rhs(
    m: Any,
    X: np.ndarray,
    u: np.ndarray,
    loads: np.ndarray,
    r: int,
    rig: np.ndarray,
    ip: int,
    sc: np.ndarray,
    dX: np.ndarray,
) -> bool:
    """``dX`` of the hook-and-payload plant at state ``X`` under the applied input ``u``
    ``[T, Fx, Fl]`` (3) and the loads ``loads[r]`` (see :data:`jibsway.model.rhs.N_LOADS`).

    ``X[:10]`` is the hook's ``[alpha, x, l, theta1, theta2]`` and their rates, and
    ``X[ip : ip + 4]`` the sling's ``[phi1, phi2, phi1_dot, phi2_dot]``; the same entries
    of ``dX`` receive their derivatives (nothing else is written).  ``m`` holds the
    plant's arrays (``plant_params``, ``friction_params``, ``event_table``, ``wind_dir``,
    ``wind_table``: see :mod:`jibsway.model.rhs`), ``rig`` is :meth:`Rigging.to_array`
    (with a sling longer than 0) and ``sc`` (:data:`N_SCRATCH`) the scratch.  Returns False
    when M is not positive definite (the accelerations are then undefined).
    """
    p, q, qd, _ = rigging_force(m, X, u, loads, r, rig, ip, sc)
    _mass_and_bias(p, q, qd, sc)
    return _solve(ip, sc, dX)


@kernel(force_inline=True)
def rigging_rhs_driven(
    m: Any,
    X: np.ndarray,
    u: np.ndarray,
    loads: np.ndarray,
    r: int,
    rig: np.ndarray,
    ip: int,
    sc: np.ndarray,
    carry: np.ndarray,
    off: int,
    dX: np.ndarray,
) -> bool:
    """:func:`rigging_rhs` with drive trains (:mod:`jibsway.model.drives`), as the rigid
    model's :func:`jibsway.model.rhs.plant_rhs_driven`: ``u`` holds each driven axis's
    force ``k tau_m`` before losses, ``m.drive_table`` (3, N_ACT) the drives and
    ``carry[off:]`` their brakes' state.  The drive block is the rigid model's,
    :func:`jibsway.model.drives.drive_block`, on the first three of the seven coordinates
    (alpha, x, l are the rigid model's: the gear's relation ``phi = k q_i`` does not see
    the sling).  With zero rotor inertia, ``k = 1`` and efficiency 1 every added term is
    an exact zero: :func:`rigging_rhs` to the bit."""
    p, q, qd, tau = rigging_force(m, X, u, loads, r, rig, ip, sc)
    M = _mass_and_bias(p, q, qd, sc)
    drive_block(m.drive_table, carry, off, q, qd, u, tau, M)
    return _solve(ip, sc, dX)


@kernel(inline=True)  # returns views: numba inlines it (a call cannot)
def _mass_and_bias(p: np.ndarray, q: np.ndarray, qd: np.ndarray, sc: np.ndarray) -> np.ndarray:
    """M (7, 7) and ``C qd + G`` (7) into ``sc`` at ``q``, ``qd`` (7) and the parameters
    ``p`` (6); returns the view of M."""
    M = sc[S_M : S_M + N_DOF * N_DOF].reshape((N_DOF, N_DOF))
    mass_and_bias(q, qd, p, M, sc[S_RHS : S_RHS + N_DOF])
    return M


@kernel(force_inline=True)
def _solve(ip: int, sc: np.ndarray, dX: np.ndarray) -> bool:
    """``qdd = M^-1 (tau - C qd - G)`` from ``sc`` (:func:`rigging_force`,
    :func:`_mass_and_bias`) into ``dX`` (the hook's ten and the sling's four at ``ip``);
    False when M is not positive definite."""
    qd = sc[S_QD : S_QD + N_DOF]
    tau = sc[S_TAU : S_TAU + N_DOF]
    rhs = sc[S_RHS : S_RHS + N_DOF]
    qdd = sc[S_QDD : S_QDD + N_DOF]
    M = sc[S_M : S_M + N_DOF * N_DOF].reshape((N_DOF, N_DOF))
    L = sc[S_L : S_L + N_DOF * N_DOF].reshape((N_DOF, N_DOF))
    for i in range(N_DOF):
        rhs[i] = tau[i] - rhs[i]
    ok = cholesky_solve(M, rhs, L, qdd)
    for i in range(5):
        dX[i] = qd[i]
        dX[5 + i] = qdd[i]
    dX[ip] = qd[5]
    dX[ip + 1] = qd[6]
    dX[ip + 2] = qdd[5]
    dX[ip + 3] = qdd[6]
    return ok


@kernel(force_inline=True)
def rope_tension(m: Any, X: np.ndarray, u: np.ndarray, loads: np.ndarray, r: int) -> float:
    """The hoist rope's pull on the hook [N], ``-(Fl - F_l(l_dot) + D_l + B_l)`` (see the
    module), at state ``X`` (the hook's ten first), input ``u`` and loads ``loads[r]``."""
    v = X[7]
    q_l = u[2] - _friction_of(v, m.friction_params, 2, math.tanh(v / m.friction_params[8]))
    q_l += loads[r, 2]
    ev = m.event_table
    if ev[ROW_ROPE, COL_ACTION] == ACTION_BUFFER:
        q_l += buffer_force(X[2], v, ev, ROW_ROPE)
    return -q_l


# called, not inlined: a plant the rigid run never takes (jibsway._jit.kernel)
@kernel
def hook_rhs(
    m: Any,
    w: Any,
    X: np.ndarray,
    u: np.ndarray,
    loads: np.ndarray,
    r: int,
    carry: np.ndarray,
    off: int,
    driven: bool,
    dX: np.ndarray,
) -> bool:
    """:func:`rigging_rhs` as the engine runs it, or with ``driven``
    :func:`rigging_rhs_driven` (the brakes' state in ``carry[off:]``; without, ``carry``
    and ``off`` are not read): ``m`` the run's
    :class:`~jibsway.engine.contract.CraneModel` (the hook's parameters in ``m.rope_params``,
    its states the last ``m.plant_np`` of ``X``), ``w`` its workspace (the scratch
    ``w.plant_scratch``; the friction is left in ``w.fric`` for the limit checks, and
    with ``driven`` the hook's ``q``, ``qd`` (5) in ``w.q``, ``w.qd``, which the hoist's
    logged pull reads, :func:`jibsway.engine.rk4.rope_side_input`).

    Returns False when M is not positive definite or the sling's ``|phi2|`` reaches the
    swing limit ``m.limit_theta2`` (the angles' chart, like the rope's, is singular at
    ``|phi2| = pi/2``): the run then stops as for the rope's own swing.
    """
    ip = X.shape[0] - m.plant_np + P_PHI1
    rig = m.rope_params[R_HOOK : R_SLING + 1]
    sc = w.plant_scratch
    # one copy of the 7-DOF mass matrix in this kernel (rigging_rhs, rigging_rhs_driven
    # inlined both: the generated code twice, minutes of a cold compile)
    p, q, qd, tau = rigging_force(m, X, u, loads, r, rig, ip, sc)
    M = _mass_and_bias(p, q, qd, sc)
    if driven:
        drive_block(m.drive_table, carry, off, q, qd, u, tau, M)
        for i in range(5):
            w.q[i] = X[i]
            w.qd[i] = X[5 + i]
    ok = _solve(ip, sc, dX)
    for i in range(3):
        w.fric[i] = sc[S_FRIC + i]
    return ok and abs(X[ip + 1]) < m.limit_theta2
