"""The checks after and before each step, written once: the model's domain and the limits.

:func:`step_status`
    After a step: is the new state inside the model's valid range?  Non-finite states, a
    mass matrix that was not positive definite at a stage, a rope length ``l <= 0`` and a
    swing ``|theta2| >= theta2_max`` (the model's singularity at 90 deg) end the run, in
    that order of precedence.  The compiled engine (:func:`jibsway.engine.rk4.run_rk4`,
    and the copies of :mod:`jibsway.engine.userloop`) and the FMU (which carries this
    source, :mod:`jibsway.interop.codegen`) call it; a lane engine calls it for one lane
    whose step failed, with that lane's state gathered into an array.
:func:`check_events`
    At the start of a step: which of the scenario's limits (:mod:`jibsway.engine.events`)
    the state crosses, recorded, and the first that stops the run (with a sling, the
    swing limit holds for the sling's angles too).

Both are in the subset of Python that numba compiles and CPython runs alike.
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import kernel
from ..model.endstops import ACTION_BUFFER, COL_ACTION, COL_HIGH, COL_LOW, ROW_ROPE, buffer_force
from ..model.plants import (
    N_ELASTIC_STATES,
    N_HOOK_STATES,
    P_PHI1,
    P_PHI2,
    P_R,
    PLANT_ELASTIC,
    PLANT_HOOK,
    R_RMIN,
)
from .events import (
    ACTION_STOP,
    EV_DIVERGED,
    EV_ROPE_LENGTH,
    EV_SLACK_ROPE,
    EV_SWING,
    EV_TROLLEY_RANGE,
)
from .status import (
    STATUS_ABOVE_JIB,
    STATUS_AT_TROLLEY,
    STATUS_NONFINITE,
    STATUS_OK,
    STATUS_ROPE,
    STATUS_SINGULAR,
    STATUS_SWING,
)

__all__ = ["check_events", "plant_status", "step_status"]


@kernel(force_inline=True)
def step_status(
    X: np.ndarray, n: int, ok: bool, theta2_max: float, t: float, fail: np.ndarray
) -> int:
    """The status (:mod:`jibsway.engine.status`) of the state ``X[:n]`` reached at time
    ``t`` [s]; ``ok`` is False when a stage's mass matrix was not positive definite.

    On a failure ``fail`` (3) receives ``[t, quantity index, value]``: the first
    non-finite entry of ``X``, or ``theta2`` (index 4) for a singular mass matrix and the
    swing limit [rad], or ``l`` (index 2) for the rope.  ``STATUS_OK`` leaves ``fail`` as it is.
    """
    status = STATUS_OK
    for i in range(n):
        if not math.isfinite(X[i]):
            status = STATUS_NONFINITE
            fail[1] = float(i)
            fail[2] = X[i]
            break
    if status == STATUS_OK and not ok:
        status = STATUS_SINGULAR
        fail[1] = 4.0
        fail[2] = X[4]
    if status == STATUS_OK and not X[2] > 0.0:
        status = STATUS_ROPE
        fail[1] = 2.0
        fail[2] = X[2]
    if status == STATUS_OK and not abs(X[4]) < theta2_max:
        status = STATUS_SWING
        fail[1] = 4.0
        fail[2] = X[4]
    if status != STATUS_OK:
        fail[0] = t
    return status


@kernel(force_inline=True)
def plant_status(
    plant_model: int, rp: np.ndarray, X: np.ndarray, n: int, t: float, fail: np.ndarray
) -> int:
    """The status of a plant's own part of the state ``X[:n]`` reached at time ``t`` [s],
    after :func:`step_status` found the rest valid (``plant_model``: an id of
    :mod:`jibsway.model.plants`, ``rp`` its ``rope_params``).

    The elastic rope cannot push, so the slack-rope status does not apply to it; what
    leaves its model is the payload reaching the trolley (``r`` at or below ``r_min``:
    ``fail`` gets ``r``'s index and value) or rising to the jib's height or above it
    (``cos theta1 cos theta2 <= 0``: ``fail`` gets theta1, index 3).
    """
    if plant_model != PLANT_ELASTIC:
        return STATUS_OK
    ip = n - N_ELASTIC_STATES + P_R
    status = STATUS_OK
    if not X[ip] > rp[R_RMIN]:
        status = STATUS_AT_TROLLEY
        fail[1] = float(ip)
        fail[2] = X[ip]
    elif not math.cos(X[3]) * math.cos(X[4]) > 0.0:
        status = STATUS_ABOVE_JIB
        fail[1] = 3.0
        fail[2] = X[3]
    if status != STATUS_OK:
        fail[0] = t
    return status


@kernel(force_inline=True)
def check_events(
    t: float,
    X: np.ndarray,
    u_app: np.ndarray,
    fric: np.ndarray,
    dists: np.ndarray,
    ev_def: np.ndarray,
    ev_out: np.ndarray,
    plant_model: int,
) -> int:
    """Record the limits crossed at the start of a step; the index of one that stops, or -1.

    ``X`` is the state (``nx``: ``[q, qd, z, p]``), ``u_app`` the applied input (3),
    ``fric`` the friction (3) and ``dists[0]`` the loads
    (:data:`jibsway.model.rhs.N_LOADS`) at time ``t`` [s].  ``ev_def`` rows are the events
    of :data:`~jibsway.engine.events.EVENTS` (``EV_*``): ``[action, low, high]``;
    ``ev_out`` rows receive ``[first time, value there, count]``.  ``plant_model`` (an id
    of :mod:`jibsway.model.plants`) says what swings: with a hook and sling the swing is
    the larger of the rope's and the sling's angles (the payload's own direction,
    ``p = [phi1, phi2, ...]`` at the end of ``X``), so a payload that swings out under a
    calm hook is a failed lift too.
    """
    stop = -1
    for e in range(ev_def.shape[0]):
        if ev_def[e, COL_ACTION] == 0.0:
            continue
        if e == EV_SLACK_ROPE:
            v = -(u_app[2] - fric[2] + dists[0, 2])  # rope tension: what the hoist pulls
            # and the drum's end buffer, as in (9)'s Q_l
            if ev_def[ROW_ROPE, COL_ACTION] == ACTION_BUFFER:
                v -= buffer_force(X[2], X[7], ev_def, ROW_ROPE)
        elif e == EV_ROPE_LENGTH:
            v = X[2]
        elif e == EV_TROLLEY_RANGE:
            v = X[1]
        elif e == EV_SWING:
            v = max(abs(X[3]), abs(X[4]))
            if plant_model == PLANT_HOOK:
                ip = X.shape[0] - N_HOOK_STATES
                v = max(v, abs(X[ip + P_PHI1]), abs(X[ip + P_PHI2]))
        elif e == EV_DIVERGED:
            v = 0.0
            for i in range(5, 10):
                v = max(v, abs(X[i]))
        else:
            continue
        if v < ev_def[e, COL_LOW] or v > ev_def[e, COL_HIGH]:
            if ev_out[e, 2] == 0.0:
                ev_out[e, 0] = t
                ev_out[e, 1] = v
            ev_out[e, 2] += 1.0
            if ev_def[e, COL_ACTION] == ACTION_STOP and stop < 0:
                stop = e
    return stop
