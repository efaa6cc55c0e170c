"""The plant's right-hand side ``dx/dt``, written once for every path that integrates it.

:func:`plant_rhs` turns a state, an applied drive input and the external loads of one
instant into ``[qd, qdd]``: friction (9), the generalized force (drive input minus friction
plus disturbance, plus the end stops' buffers), the wind force on the payload
``J_p(q)^T F``, the turbulent wind's drag on payload and rope, then (10)
``qdd = M(q)^-1 (tau - C qd - G)``.  The compiled RK4 engine
(:func:`jibsway.engine.rk4.plant_derivative`, and through it the DOP853 reference path),
the python-control system (:mod:`jibsway.interop.plant`) and the FMU (which carries this
function's source, copied by :func:`jibsway.interop.codegen.closure_source`) all call it.

:func:`plant_loads` evaluates the time functions that make a row of those loads (the
disturbance parts, the wind force's magnitude, the turbulent air velocity), for the same
callers.

Both read their inputs by attribute, so each caller passes the records it already has:

``m``
    the plant's constant arrays: ``plant_params`` ``[m, Mt, J0, g]``, ``dist_parts``,
    ``dist_comps`` the disturbance tables, ``wind_parts``, ``wind_comps`` the wind force's
    magnitude tables (:meth:`~jibsway.model.disturbance.Disturbance.tables`),
    ``friction_params`` friction (15, :meth:`~jibsway.model.friction.Friction.to_array`),
    ``wind_dir`` the wind's unit world direction (3), ``wind_table`` the turbulent wind's
    table (:meth:`~jibsway.model.wind.Wind.table`) and ``event_table`` the events table
    (:meth:`~jibsway.engine.events.Limits.table`), whose
    rows set to ``buffer`` add the end stops' forces (:mod:`jibsway.model.endstops`);
    the engine's :class:`~jibsway.engine.contract.CraneModel` is one.
``w``
    scratch arrays ``q``, ``qd`` (5), ``fric`` (3), ``tau``, ``rhs``, ``qdd`` (5), ``M``
    (5, 5) and ``J`` (3, 5); the engine's :class:`~jibsway.engine.contract.Workspace` is one.

Written in the subset of Python that numba compiles and that CPython runs on numpy arrays
alike.  Rows of ``loads`` are addressed by index, not sliced: in the engine's innermost
loop every view, and every array handed across a branch, costs reference counting.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .._jit import kernel
from .disturbance import disturbance_eval
from .drives import drive_block
from .endstops import ACTION_BUFFER, COL_ACTION, ROW_ROPE, ROW_TROLLEY, buffer_force
from .kernels import (
    accelerations_shared,
    crane_solve,
    friction_shared,
    mass_and_bias_shared,
    payload_jacobian,
)
from .turbulence import add_drag, wind_velocity

N_LOADS = 9
"""Entries of a row of ``loads``: the disturbance (5) on ``[alpha, x, l, theta1, theta2]``
[N m, N, N, N m, N m], the wind force's magnitude [N] and the air velocity (3) [m/s]."""


@kernel(force_inline=True)
def plant_rhs(
    m: Any,
    w: Any,
    X: np.ndarray,
    u: np.ndarray,
    loads: np.ndarray,
    r: int,
    table: np.ndarray,
    dX: np.ndarray,
) -> bool:
    """``dX[:10] = [qd, qdd]`` of the plant at state ``X`` (>= 10) under the applied input
    ``u`` ``[T, Fx, Fl]`` (3) and the loads ``loads[r]`` (see :data:`N_LOADS`).

    ``m`` and ``w`` are the plant's arrays and scratch (see the module).  ``table`` is the
    shared table of sines, cosines and tanh (:data:`jibsway.model.kernels.SHARED`; NaN
    for a fresh one): what a controller computed of this state is reused, to the bit.
    The wind force ``loads[r, 5]`` acts along ``m.wind_dir``; the turbulent air velocity
    ``loads[r, 6:9]`` drags only when ``m.wind_table`` has a drag coefficient.  Returns False when
    M is not positive definite (``dX[5:10]`` is then undefined).
    """
    generalized_force(m, w, X, u, loads, r, table)
    ok = accelerations_shared(w.q, w.qd, w.tau, m.plant_params, table, w.M, w.rhs, w.qdd)
    for i in range(5):
        dX[i] = w.qd[i]
        dX[5 + i] = w.qdd[i]
    return ok


@kernel(force_inline=True)
def generalized_force(
    m: Any, w: Any, X: np.ndarray, u: np.ndarray, loads: np.ndarray, r: int, table: np.ndarray
) -> None:
    """``w.q``, ``w.qd`` (5) from ``X`` and the generalized force ``w.tau`` (5) of
    :func:`plant_rhs` (drive input minus friction plus the loads)."""
    q = w.q
    qd = w.qd
    fric = w.fric
    tau = w.tau
    J = w.J
    for i in range(5):
        q[i] = X[i]
        qd[i] = X[5 + i]
    friction_shared(qd, m.friction_params, table, fric)
    for i in range(3):
        tau[i] = u[i] - fric[i] + loads[r, i]
    tau[3] = loads[r, 3]
    tau[4] = loads[r, 4]
    stop_and_wind_loads(
        m.event_table,
        m.wind_dir,
        m.wind_table,
        q,
        qd,
        loads[r, 5],
        loads[r, 6],
        loads[r, 7],
        loads[r, 8],
        J,
        tau,
    )


@kernel(force_inline=True)
def stop_and_wind_loads(
    ev: np.ndarray,
    wdir: np.ndarray,
    wtab: np.ndarray,
    q: np.ndarray,
    qd: np.ndarray,
    wf: float,
    v0: float,
    v1: float,
    v2: float,
    J: np.ndarray,
    tau: np.ndarray,
) -> None:
    """Add to the generalized force ``tau`` (5) at ``q``, ``qd`` (5), in this order: the end
    stops set to ``buffer`` in the events table ``ev`` (a spring-damper on ``x`` or ``l``
    past its limit, :mod:`jibsway.model.endstops`), the wind force ``wf`` [N] along ``wdir``
    through the payload Jacobian ``J`` (3, 5; scratch), and the turbulent air's drag (air
    velocity ``v0, v1, v2`` [m/s]) when ``wtab`` has a drag coefficient.  The single
    run (:func:`generalized_force`) and the lanes (per lane) call it."""
    if ev[ROW_TROLLEY, COL_ACTION] == ACTION_BUFFER:
        tau[1] += buffer_force(q[1], qd[1], ev, ROW_TROLLEY)
    if ev[ROW_ROPE, COL_ACTION] == ACTION_BUFFER:
        tau[2] += buffer_force(q[2], qd[2], ev, ROW_ROPE)
    if wf != 0.0:
        payload_jacobian(q, J)
        for i in range(5):
            tau[i] += wf * (J[0, i] * wdir[0] + J[1, i] * wdir[1] + J[2, i] * wdir[2])
    if wtab[1, 0] != 0.0 or wtab[1, 1] != 0.0:
        add_drag(q, qd, v0, v1, v2, wtab, J, tau)


# called, not inlined: a plant the rigid run never takes (jibsway._jit.kernel)
@kernel
def plant_rhs_driven(
    m: Any,
    w: Any,
    X: np.ndarray,
    u: np.ndarray,
    loads: np.ndarray,
    r: int,
    table: np.ndarray,
    carry: np.ndarray,
    off: int,
    dX: np.ndarray,
) -> bool:
    """:func:`plant_rhs` with drive trains (:mod:`jibsway.model.drives`): ``u`` holds each
    driven axis's force ``k tau_m`` before losses, ``m.drive_table`` (3, N_ACT) the drives and
    ``carry[off:]`` their brakes' state.

    The drive block (:func:`jibsway.model.drives.drive_block`, which the hook plant's
    :func:`jibsway.model.rigging.rigging_rhs_driven` calls too): each driven axis's gear
    loss and brake force join the generalized force, and its reflected inertia
    ``J_m k^2`` joins the mass matrix's diagonal entry (exact for a rigid gear, see
    :mod:`jibsway.model.drives`).  With zero rotor inertia,
    ``k = 1`` and efficiency 1 every added term is an exact zero: :func:`plant_rhs` to the bit.
    """
    generalized_force(m, w, X, u, loads, r, table)
    mass_and_bias_shared(w.q, w.qd, m.plant_params, table, w.M, w.rhs)
    drive_block(m.drive_table, carry, off, w.q, w.qd, u, w.tau, w.M)
    for i in range(5):
        w.rhs[i] = w.tau[i] - w.rhs[i]
    ok = crane_solve(w.M, w.rhs, w.qdd)
    for i in range(5):
        dX[i] = w.qd[i]
        dX[5 + i] = w.qdd[i]
    return ok


@kernel(force_inline=True)
def plant_loads(m: Any, t: float, left: bool, buf: np.ndarray, loads: np.ndarray, r: int) -> None:
    """``loads[r]`` (:data:`N_LOADS`) at time ``t`` [s] from the tables of ``m`` (see the
    module); with ``left`` each time function's limit from below (the end of a step sees
    ``D(t-)``: a jump on the boundary belongs to the next step).  ``buf`` (5) is scratch.

    A part of the loads that ``m`` does not have is written as exact zeros without
    evaluating it: a still-air run costs no call for the wind.
    """
    if m.dist_parts.shape[0] > 0:
        disturbance_eval(t, m.dist_parts, m.dist_comps, buf, left)
        for i in range(5):
            loads[r, i] = buf[i]
    else:
        for i in range(5):
            loads[r, i] = 0.0
    if m.wind_parts.shape[0] > 0:
        disturbance_eval(t, m.wind_parts, m.wind_comps, buf, left)
        loads[r, 5] = buf[0]
    else:
        loads[r, 5] = 0.0
    if int(m.wind_table[0, 1]) != 0:
        wind_velocity(t, m.wind_table, left, buf)
        for i in range(3):
            loads[r, 6 + i] = buf[i]
    else:
        for i in range(3):
            loads[r, 6 + i] = 0.0
