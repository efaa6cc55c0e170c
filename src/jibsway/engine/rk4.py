"""Compiled fixed-step RK4 (Simulink's ode4) with the controller in the loop.

Modes
-----
continuous (``sampled = False``)
    The controller is evaluated at every RK4 stage and its internal states are integrated
    together with the plant, as a continuous-time Simulink controller.
sampled (``sampled = True``)
    Every ``control_every`` steps the controller sees the measured state, its input is
    held (zero-order hold) until the next sample, and its states advance once per sample
    by ``control_dt * state_dot``.

The kernels take the run contract of :mod:`jibsway.engine.contract`:
``run_rk4(k_begin, k_end, model, data)`` works on a range of steps and keeps what it needs
between calls in ``data.carry``, so the Python driver can report progress on long runs;
calling it once over all steps or in chunks gives identical numbers.
``log_final(k, model, data)`` logs the last sample.

What a step is made of has one source each, shared with the FMU and the other paths: the
plant's right-hand side and its loads (:mod:`jibsway.model.rhs`), the RK4 tableau and its
step kernels (:mod:`jibsway.engine.tableau`) and the checks before and after a step
(:mod:`jibsway.engine.checks`).
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import kernel
from ..controllers.base import IO_REF, IO_T, IO_TS, IO_U, IO_Y, IO_Z
from ..controllers.dispatch import controller_eval
from ..model.disturbance import disturbance_eval
from ..model.drives import drive_input, has_drives, hoist_pull
from ..model.endstops import ACTION_BUFFER, COL_ACTION, ROW_ROPE, buffer_force
from ..model.kernels import SHARED, friction_shared
from ..model.plants import PLANT_ELASTIC, PLANT_HOOK, PLANT_RIGID
from ..model.reference import reference_eval
from ..model.rhs import plant_loads, plant_rhs, plant_rhs_driven
from ..model.rigging import hook_rhs
from ..model.rope import elastic_rhs
from .checks import check_events, plant_status, step_status
from .contract import (
    C_SIG,
    C_TPREV,
    C_UCMD,
    C_UHOLD,
    C_UPREV,
    CraneData,
    CraneModel,
    Workspace,
    drive_offset,
)
from .status import (
    STATUS_EVENT,
    STATUS_NONFINITE,
    STATUS_OK,
    STATUS_ROPE,
    STATUS_SINGULAR,
    STATUS_SWING,
)
from .tableau import DENOMINATOR, WEIGHTS, combine, stage_state, stage_time

__all__ = [
    "C_SIG",
    "C_TPREV",
    "C_UCMD",
    "C_UHOLD",
    "C_UPREV",
    "STATUS_EVENT",
    "STATUS_NONFINITE",
    "STATUS_OK",
    "STATUS_ROPE",
    "STATUS_SINGULAR",
    "STATUS_SWING",
    "actuate",
    "check_events",
    "control",
    "driven_derivative",
    "log_final",
    "measure",
    "plant_derivative",
    "run_rk4",
    "stage_input",
]


@kernel(force_inline=True)
def actuate(
    io: np.ndarray,
    carry: np.ndarray,
    elapsed: float,
    act: np.ndarray,
    out: np.ndarray,
) -> None:
    """Applied input from the command ``io[IO_U:]``: rate limit relative to the previous
    applied input (kept in ``carry``) over ``elapsed`` seconds, then saturation.  A drive
    train (``act``'s further columns) acts after this, in :func:`stage_input`: the
    limits here are the command's (a speed-mode axis has none)."""
    for i in range(3):
        v = io[IO_U + i]
        rate = act[i, 1]
        if rate < math.inf and elapsed < math.inf:
            dmax = rate * elapsed
            prev = carry[C_UPREV + i]
            v = min(max(v, prev - dmax), prev + dmax)
        lim = act[i, 0]
        out[i] = min(max(v, -lim), lim)


@kernel(force_inline=True)
def control(m: CraneModel, w: Workspace, t: float, t_sample: float, r: int, X: np.ndarray) -> None:
    """Fill ``w.io`` with time, measurement ``w.y``, reference ``w.refs[r]`` and the controller
    state ``X[10 : 10 + nz]`` (the plant's own ``m.plant_np`` states follow it); evaluate the
    controller."""
    io = w.io
    nz = X.shape[0] - 10 - m.plant_np
    io[IO_T] = t
    io[IO_TS] = t_sample
    for i in range(10):
        io[IO_Y + i] = w.y[i]
    for i in range(9):
        io[IO_REF + i] = w.refs[r, i]
    for i in range(nz):
        io[IO_Z + i] = X[10 + i]
    controller_eval(m.ctrl_kind, m.ctrl_params, io, w.cm)


@kernel(force_inline=True)
def plant_derivative(m: CraneModel, w: Workspace, X: np.ndarray, r: int, dX: np.ndarray) -> bool:
    """Plant part of dX: ``[qd, qdd]`` under the applied input ``w.u_app`` and the loads
    ``w.dists[r]`` (:func:`jibsway.model.rhs.plant_rhs`), with the table the controller
    shares (``w.cm[SHARED]``, :mod:`jibsway.model.kernels`).  Returns False when M is not
    positive definite.

    The plant is ``m.plant_model`` (:mod:`jibsway.model.plants`): the elastic rope's
    right-hand side (:func:`jibsway.model.rope.elastic_rhs`) and the hook plant's
    (:func:`jibsway.model.rigging.hook_rhs`) also write their own states' part of dX, at
    the end.
    """
    if m.plant_model == PLANT_ELASTIC:
        return elastic_rhs(m, w, X, w.u_app, w.dists, r, w.cm[SHARED], w.buf5, 0, False, dX)
    if m.plant_model == PLANT_HOOK:
        return hook_rhs(m, w, X, w.u_app, w.dists, r, w.buf5, 0, False, dX)
    return plant_rhs(m, w, X, w.u_app, w.dists, r, w.cm[SHARED], dX)


@kernel(force_inline=True)
def driven_derivative(m: CraneModel, d: CraneData, X: np.ndarray, r: int, dX: np.ndarray) -> bool:
    """:func:`plant_derivative` of a run with drive trains
    (:func:`jibsway.model.rhs.plant_rhs_driven`, their brakes' state in ``d.carry``; the
    elastic rope's and the hook plant's right-hand sides with their ``driven`` flag)."""
    w = d.ws
    off = drive_offset(m)
    if m.plant_model == PLANT_ELASTIC:
        return elastic_rhs(m, w, X, w.u_app, w.dists, r, w.cm[SHARED], d.carry, off, True, dX)
    if m.plant_model == PLANT_HOOK:
        return hook_rhs(m, w, X, w.u_app, w.dists, r, d.carry, off, True, dX)
    return plant_rhs_driven(m, w, X, w.u_app, w.dists, r, w.cm[SHARED], d.carry, off, dX)


@kernel(force_inline=True)
def stage_input(
    m: CraneModel,
    d: CraneData,
    t: float,
    t_sample: float,
    r: int,
    X: np.ndarray,
    dX: np.ndarray,
) -> None:
    """Applied input ``d.ws.u_app`` of one stage at state ``X`` and the controller's part of dX.

    Continuous: evaluate the controller (on ``d.ws.y``) and integrate its state.  Sampled:
    hold the input of the last sample, and the controller state does not move between samples.
    Drive trains then turn the command into their forces
    (:func:`jibsway.model.drives.drive_input`; a speed loop advances at the step's first
    stage, ``r == 0``).
    """
    w = d.ws
    carry = d.carry
    nz = X.shape[0] - 10 - m.plant_np
    if not m.opt_sampled:
        control(m, w, t, t_sample, r, X)
        actuate(w.io, carry, t - carry[C_TPREV], m.drive_table, w.u_app)
        for i in range(nz):
            dX[10 + i] = w.io[IO_Z + nz + i]
    else:
        for i in range(3):
            w.u_app[i] = carry[C_UHOLD + i]
        for i in range(nz):
            dX[10 + i] = 0.0
    if has_drives(m.drive_table):
        drive_input(m.drive_table, carry, drive_offset(m), X, r == 0, m.opt_dt, w.u_app)


@kernel(force_inline=True)
def measure(
    k: int,
    X: np.ndarray,
    out_x: np.ndarray,
    noise: np.ndarray,
    delay: int,
    quant: np.ndarray,
    y: np.ndarray,
) -> None:
    """Measured state at step ``k``: delayed (from the logged trajectory), plus noise, then
    quantized to the resolution ``quant`` (0: none) as an encoder would."""
    if delay > 0:
        j = max(k - delay, 0)
        for i in range(10):
            y[i] = out_x[j, i]
    else:
        for i in range(10):
            y[i] = X[i]
    if noise.shape[0] > 1:
        for i in range(10):
            y[i] += noise[k, i]
    for i in range(10):
        # past 2^52 counts a float64 already has the resolution; floor would overflow int64
        if quant[i] > 0.0 and abs(y[i]) < quant[i] * 4.5e15:
            y[i] = quant[i] * math.floor(y[i] / quant[i] + 0.5)


@kernel
def run_rk4(k_begin: int, k_end: int, m: CraneModel, d: CraneData) -> tuple[int, int]:
    """Advance steps ``k_begin .. k_end - 1`` from sample ``k_begin`` (already logged).

    Writes samples ``k_begin + 1 .. k_end`` of the state and the inputs and signals of
    samples ``k_begin .. k_end - 1`` into ``d`` (the caller logs the last one with
    :func:`log_final`); with a hoist drive train also the hoist side's force on the rope
    (:func:`hoist_side`) into ``d.out_hoist``: column 1 of sample ``k + 1`` the mean over
    the step from ``k`` (the stages' values with RK4's weights), column 0 of sample ``k``
    the mean of the steps into and from it (the step from it alone at ``k = 0``).  Returns
    ``(status, last_valid_sample)``; on failure ``d.fail`` receives
    ``[t, quantity index, value]``.
    """
    w = d.ws
    carry = d.carry
    out_x = d.out_x
    out_z = d.out_z
    out_sig = d.out_sig
    out_p = d.out_p
    fail = d.fail
    dt = m.opt_dt
    noise = m.sensor_noise
    quant = m.sensor_quant
    nz = out_z.shape[1]
    n_p = out_p.shape[1]
    p0 = 10 + nz  # the plant's own states, integrated with it (model/plants.py)
    nx = p0 + n_p
    nsig = out_sig.shape[1]
    sig0 = IO_Z + 2 * nz
    X = w.X
    Xs = w.Xs
    kd = w.kd
    K = w.K
    y = w.y
    u_app = w.u_app
    io = w.io
    refs = w.refs
    dists = w.dists
    buf9 = w.buf9
    buf5 = w.buf5
    t_cached = math.nan
    sampled = m.opt_sampled
    continuous = not sampled
    control_every = m.opt_control_every
    quantized = False
    for i in range(10):
        quantized = quantized or quant[i] > 0.0
    exact = continuous and m.sensor_delay == 0 and noise.shape[0] <= 1 and not quantized
    control_dt = dt * control_every
    driven = has_drives(m.drive_table)
    out_hoist = d.out_hoist
    log_hoist = out_hoist.shape[1] > 0
    for k in range(k_begin, k_end):
        q_hoist = 0.0
        t = k * dt
        t_next = (k + 1) * dt
        for r in range(3):
            tr = t if r == 0 else (t + 0.5 * dt if r == 1 else t_next)
            if r == 0 and t == t_cached:
                for i in range(9):
                    refs[0, i] = refs[2, i]
            else:
                reference_eval(tr, m.ref_moves, m.ref_count, m.ref_start, buf9)
                for i in range(9):
                    refs[r, i] = buf9[i]
            # the end of a step sees D(t-): a jump on the boundary belongs to the next step
            plant_loads(m, tr, r == 2, buf5, dists, r)
        t_cached = t_next
        for i in range(10):
            X[i] = out_x[k, i]
        for i in range(nz):
            X[10 + i] = out_z[k, i]
        for i in range(n_p):
            X[p0 + i] = out_p[k, i]
        measure(k, X, out_x, noise, m.sensor_delay, quant, y)
        if sampled and k % control_every == 0:
            control(m, w, t, t, 0, X)
            actuate(io, carry, t - carry[C_TPREV], m.drive_table, u_app)
            for i in range(3):
                carry[C_UHOLD + i] = u_app[i]
                carry[C_UPREV + i] = u_app[i]
                carry[C_UCMD + i] = io[IO_U + i]
            carry[C_TPREV] = t
            for i in range(nsig):
                carry[C_SIG + i] = io[sig0 + i]
            for i in range(nz):
                X[10 + i] += control_dt * io[IO_Z + nz + i]
        # classic RK4 (engine/tableau.py); its nodes t, t + dt/2, t + dt are rows 0, 1, 2
        ok = True
        for s in range(4):
            ts = stage_time(s, t, t_next, dt)
            r = 0 if s == 0 else (2 if s == 3 else 1)
            stage_state(X, K, s, dt, nx, Xs)
            if exact and s > 0:
                for i in range(10):
                    y[i] = Xs[i]
            stage_input(m, d, ts, t, r, Xs, kd)
            if s == 0:
                if continuous:
                    for i in range(3):
                        carry[C_UPREV + i] = u_app[i]
                        carry[C_UCMD + i] = io[IO_U + i]
                    carry[C_TPREV] = t
                    for i in range(nsig):
                        carry[C_SIG + i] = io[sig0 + i]
                for i in range(3):
                    d.out_u[k, i] = u_app[i]
                    d.out_ucmd[k, i] = carry[C_UCMD + i]
                for i in range(nsig):
                    out_sig[k, i] = carry[C_SIG + i]
            if driven:
                ok = driven_derivative(m, d, Xs, r, kd) and ok
            else:
                ok = plant_derivative(m, w, Xs, r, kd) and ok
            for i in range(nx):
                K[s, i] = kd[i]
            if driven and (s == 0 or log_hoist):  # the hoist's pull at the rope, after the train
                rope_side_input(m, d, kd)
                if log_hoist:
                    q_hoist += WEIGHTS[s] * hoist_side(m, w, r)
            if s == 0:
                seen = u_app
                if driven:
                    seen = w.buf5
                hit = check_events(
                    t, X, seen, w.fric, dists, m.event_table, d.ev_out, m.plant_model
                )
                if hit >= 0:
                    fail[0] = t
                    fail[1] = float(hit)
                    fail[2] = d.ev_out[hit, 1]
                    return STATUS_EVENT, k
        combine(X, K, dt, nx)
        status = step_status(X, nx, ok, m.limit_theta2, t_next, fail)
        if status == STATUS_OK and m.plant_model != PLANT_RIGID:
            status = plant_status(m.plant_model, m.rope_params, X, nx, t_next, fail)
        if status != STATUS_OK:
            return status, k
        if log_hoist:  # the step's mean, and the sample's: the two steps' around it averaged
            q_step = q_hoist / DENOMINATOR
            out_hoist[k, 0] = q_step if k == 0 else 0.5 * (out_hoist[k, 1] + q_step)
            out_hoist[k + 1, 1] = q_step
        for i in range(10):
            out_x[k + 1, i] = X[i]
        for i in range(nz):
            out_z[k + 1, i] = X[10 + i]
        for i in range(n_p):
            out_p[k + 1, i] = X[p0 + i]
    return STATUS_OK, k_end


@kernel
def log_final(k: int, m: CraneModel, d: CraneData) -> int:
    """Log the inputs and signals of the last valid sample ``k`` (no state update), and
    check the limits there as at every step.  With a hoist drive train the hoist side's
    force there is the mean over the step into it (:func:`run_rk4`), or at ``k = 0`` its
    value at that state.  Returns the index of a stopping event, or -1.
    """
    w = d.ws
    carry = d.carry
    X = w.X
    u_app = w.u_app
    io = w.io
    nz = d.out_z.shape[1]
    nsig = d.out_sig.shape[1]
    t = k * m.opt_dt
    if m.opt_sampled and k % m.opt_control_every != 0:
        for i in range(3):
            u_app[i] = carry[C_UHOLD + i]
            d.out_ucmd[k, i] = carry[C_UCMD + i]
        for i in range(10):
            X[i] = d.out_x[k, i]
        for i in range(d.out_p.shape[1]):
            X[10 + nz + i] = d.out_p[k, i]
        if has_drives(m.drive_table):
            drive_input(m.drive_table, carry, drive_offset(m), X, True, m.opt_dt, u_app)
        for i in range(3):
            d.out_u[k, i] = u_app[i]
        for i in range(nsig):
            d.out_sig[k, i] = carry[C_SIG + i]
        return _final_events(k, t, m, d)
    for i in range(10):
        X[i] = d.out_x[k, i]
    for i in range(nz):
        X[10 + i] = d.out_z[k, i]
    for i in range(d.out_p.shape[1]):
        X[10 + nz + i] = d.out_p[k, i]
    measure(k, X, d.out_x, m.sensor_noise, m.sensor_delay, m.sensor_quant, w.y)
    reference_eval(t, m.ref_moves, m.ref_count, m.ref_start, w.buf9)
    for i in range(9):
        w.refs[0, i] = w.buf9[i]
    control(m, w, t, t, 0, X)
    actuate(io, carry, t - carry[C_TPREV], m.drive_table, u_app)
    if has_drives(m.drive_table):  # the last sample's drive step: the run ends, the carry is spent
        drive_input(m.drive_table, carry, drive_offset(m), X, True, m.opt_dt, u_app)
    for i in range(3):
        d.out_u[k, i] = u_app[i]
        d.out_ucmd[k, i] = io[IO_U + i]
    for i in range(nsig):
        d.out_sig[k, i] = io[IO_Z + 2 * nz + i]
    return _final_events(k, t, m, d)


@kernel(force_inline=True)
def _final_events(k: int, t: float, m: CraneModel, d: CraneData) -> int:
    """The limits at the final sample ``k`` (time ``t``, state ``d.ws.X``, input
    ``d.ws.u_app``), and the hoist side's force logged there."""
    w = d.ws
    for i in range(5):
        w.qd[i] = w.X[5 + i]
    friction_shared(w.qd, m.friction_params, w.cm[SHARED], w.fric)
    disturbance_eval(t, m.dist_parts, m.dist_comps, w.buf5, False)
    for i in range(5):
        w.dists[0, i] = w.buf5[i]
    if has_drives(m.drive_table):
        plant_loads(m, t, False, w.buf5, w.dists, 0)
        driven_derivative(m, d, w.X, 0, w.kd)
        rope_side_input(m, d, w.kd)
        if d.out_hoist.shape[1] > 0:  # the last step's mean (no step starts here)
            d.out_hoist[k, 0] = d.out_hoist[k, 1] if k > 0 else hoist_side(m, w, 0)
        seen = w.buf5
    else:
        seen = w.u_app
    return check_events(t, w.X, seen, w.fric, w.dists, m.event_table, d.ev_out, m.plant_model)


@kernel  # called, not inlined: only runs with drive trains take it (see _jit.kernel)
def rope_side_input(m: CraneModel, d: CraneData, dX: np.ndarray) -> None:
    """``d.ws.buf5[:3]``: the applied input as the limit checks read it in a run with drive
    trains, from the stage just evaluated by :func:`driven_derivative` (its ``w.q``,
    ``w.qd``, ``w.u_app``, the brakes' state in ``d.carry`` and the derivative ``dX``).

    On the hoist that is the force the rope feels from the drum: the drive's force after
    its gear loss, plus the brake's, minus what the drum's reflected inertia takes,
    ``eta^(+-1) F_l + F_brake - J_r l_ddot`` (:func:`jibsway.model.drives.hoist_pull`),
    so that the slack-rope check's tension ``-(u_l - fric_l + D_l + B_l)`` is the rope's,
    and the trajectory's ``rope_tension`` (:mod:`jibsway.engine.derived`) the same from
    the logged ``d.out_hoist``.  What acts on the payload itself (wind, drag), which joins
    ``w.tau[2]`` through ``dp/dl``, is not the rope's pull and is not in it."""
    w = d.ws
    b = w.buf5
    pull = hoist_pull(m.drive_table, d.carry, drive_offset(m), w.q, w.qd, w.u_app, dX[7], b)
    b[0] = w.u_app[0]
    b[1] = w.u_app[1]
    b[2] = pull


@kernel  # called, not inlined: only runs with a hoist drive train take it
def hoist_side(m: CraneModel, w: Workspace, r: int) -> float:
    """The hoist side's generalized force on ``l`` [N] at the stage just evaluated, after
    :func:`rope_side_input`: the drum's pull ``w.buf5[2]`` minus friction (9), plus the
    disturbance on ``l`` (``w.dists[r]``) and the rope's end buffer, ``Q_l`` of
    :mod:`jibsway.engine.derived`, whose negative is the rope's tension (the slack-rope
    check's value)."""
    b = 0.0
    if m.event_table[ROW_ROPE, COL_ACTION] == ACTION_BUFFER:
        b = buffer_force(w.q[2], w.qd[2], m.event_table, ROW_ROPE)
    return w.buf5[2] - w.fric[2] + w.dists[r, 2] + b
