"""The one compiled-run contract: a run's constants and its mutable data, as two records.

In the spirit of MuJoCo's ``mjModel`` / ``mjData``:

:class:`CraneModel`
    Everything constant over a run, as arrays and scalars: the step, the mode, the plant,
    friction, disturbance, wind and reference tables, the controller's kind and parameters,
    the drives, the sensor, the limits and the events table.
:class:`CraneData`
    Everything the kernels write: the carry between steps, a workspace of named scratch
    arrays (:class:`Workspace`), the output arrays, the failure record and the events record.

Both are ``NamedTuple`` s of arrays and scalars, which numba takes as kernel arguments, so the
kernels (:func:`jibsway.engine.rk4.run_rk4`, :func:`~jibsway.engine.rk4.log_final`,
the batched engine, the environment's kernels) take ``(model, data)`` and a few scalars.
They are made once per run by :func:`make_model` and :func:`make_data`; every path that
runs the kernels (``simulate``, the batched engine, the gym environment, the host and
DOP853 paths) goes through these two functions.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from .._jit import kernel
from ..model.drives import A_INERTIA, A_MODE, MODE_IDEAL, N_DRIVE_CARRY
from ..model.endstops import COL_ACTION
from ..model.kernels import matrix_scratch
from ..model.layout import Layout
from ..model.plants import PLANT_ELASTIC, scratch_size, state_names
from .derived import Derived
from .events import EV_SLACK_ROPE
from .result import SimulationResult, Status
from .status import refine, status_message
from .system import CraneSystem, SimulationOptions

CARRY = Layout(
    "carry",
    ("u_prev", 3, "the applied input at the last step (rate limits)"),
    ("t_prev", 1, "the time of the last control sample [s]"),
    ("u_hold", 3, "the input held between samples"),
    ("u_cmd", 3, "the controller's command held with it"),
)
"""The engine's carry from step to step; after it the held signals (``ctrl_nsig``), then
the drive trains' state (``N_DRIVE_CARRY`` from :func:`drive_offset`)."""
C_UPREV = CARRY["u_prev"]
C_TPREV = CARRY["t_prev"]
C_UHOLD = CARRY["u_hold"]
C_UCMD = CARRY["u_cmd"]
C_SIG = CARRY.end


class CraneModel(NamedTuple):
    """The constants of one run (see the module).  Arrays are float64 and C-contiguous.

    Each field's name starts with its owner, as in MuJoCo's ``mjModel``: ``opt_`` the
    simulation options, ``limit_`` and ``event_`` the model's limits, ``init_`` the initial
    state, ``plant_``, ``friction_``, ``dist_``, ``wind_`` and ``ref_`` the plant and its
    inputs, ``ctrl_`` the controller, ``drive_`` the drives, ``sensor_`` the sensor.  The
    comment after each field gives its unit or source and its shape (``nz`` controller
    states, ``n`` steps; a batch model, :func:`stack_models`, has a leading run axis on every
    field outside :data:`_SHARED`).
    """

    opt_dt: float  # step [s]
    opt_sampled: bool  # sampled mode (else continuous)
    opt_control_every: int  # steps per control sample (sampled mode)
    limit_theta2: float  # the model's swing limit |theta2| < limit_theta2 [rad]
    init_x: np.ndarray  # initial state [q, qd] (10)
    init_z: np.ndarray  # initial controller state (nz)
    plant_params: np.ndarray  # plant parameters, PlantParams.to_array (4)
    friction_params: np.ndarray  # friction, Friction.to_array (15)
    dist_parts: np.ndarray  # disturbance parts (parts, 8), Disturbance.tables
    dist_comps: np.ndarray  # disturbance components (components, 3)
    wind_parts: np.ndarray  # wind-force magnitude parts (parts, 8)
    wind_comps: np.ndarray  # wind-force magnitude components (components, 3)
    wind_dir: np.ndarray  # unit wind direction (3)
    wind_table: np.ndarray  # turbulent wind and drag table, Wind.table (2 + samples, 3)
    ref_moves: np.ndarray  # reference moves per axis (3, moves, 6), Reference.tables
    ref_count: np.ndarray  # moves per axis (3)
    ref_start: np.ndarray  # start of each axis's reference (3), Reference.starts
    ctrl_kind: int  # controller kind id (jibsway.controllers.kinds)
    ctrl_params: np.ndarray  # controller parameters, Controller.params_array (ncp)
    drive_table: np.ndarray  # drives, Actuator.to_array (3, N_ACT): [max_abs, max_rate], the train
    sensor_noise: np.ndarray  # sensor noise per sample (n + 1, 10), or (1, 10) for none
    sensor_delay: int  # sensor delay [steps]
    sensor_quant: np.ndarray  # sensor resolution (10), 0: none
    event_table: np.ndarray  # events table, Limits.table (5, 5): action, low, high, buffer k, c
    ctrl_nsig: int  # logged controller signals
    ctrl_nio: int  # length of the controller's io array
    plant_model: int  # which plant runs, an id of jibsway.model.plants (0: the rigid rope)
    plant_np: int  # the plant's own states at the end of X (np), plants.n_states
    plant_init: np.ndarray  # their initial values (np)
    rope_params: np.ndarray  # the rope's parameters, plants.ROPE_PARAMS (N_ROPE_PARAMS)


class Workspace(NamedTuple):
    """Scratch arrays of the kernels, allocated once per run (the kernels cannot allocate:
    they are compiled without numba's reference-counted runtime, see :mod:`jibsway._jit`)."""

    X: np.ndarray  # state [q, qd, z, p] (nx = 10 + nz + np)
    Xs: np.ndarray  # stage state (nx)
    kd: np.ndarray  # stage derivative (nx)
    K: np.ndarray  # the four stage derivatives (4, nx)
    y: np.ndarray  # measured state (10)
    u_app: np.ndarray  # applied input (3)
    io: np.ndarray  # controller input/output and scratch (nio)
    q: np.ndarray  # (5)
    qd: np.ndarray  # (5)
    fric: np.ndarray  # friction force (3)
    tau: np.ndarray  # generalized force (5)
    rhs: np.ndarray  # (5)
    qdd: np.ndarray  # (5)
    M: np.ndarray  # mass matrix (5, 5)
    refs: np.ndarray  # references at t, t + dt/2, t + dt (3, 9)
    dists: np.ndarray  # disturbances (5), wind force, air velocity (3) at the three (3, 9)
    buf9: np.ndarray  # (9)
    buf5: np.ndarray  # (5)
    J: np.ndarray  # payload Jacobian (3, 5)
    cm: np.ndarray  # the controllers' matrix scratch and the shared table (3, 5, 5)
    plant_scratch: np.ndarray  # the plant model's own scratch (plants.scratch_size)


class CraneData(NamedTuple):
    """What the kernels write during one run."""

    carry: np.ndarray  # held inputs and signals between steps (C_* layout)
    out_x: np.ndarray  # logged state (n + 1, 10)
    out_z: np.ndarray  # logged controller state (n + 1, nz)
    out_u: np.ndarray  # applied input (n + 1, 3)
    out_ucmd: np.ndarray  # commanded input (n + 1, 3)
    out_sig: np.ndarray  # controller signals (n + 1, nsig)
    out_p: np.ndarray  # the plant's own states (n + 1, np): zero columns for the rigid rope
    out_hoist: np.ndarray  # the hoist side's force on l [N] (n + 1, 2) with a hoist drive
    # train on the rigid rope (rk4.run_rk4: at the sample, over the step into it), else (n + 1, 0)
    fail: np.ndarray  # failure record [t, quantity index, value]
    ev_out: np.ndarray  # per event: [first time, value there, count]
    ws: Workspace


def make_model(system: CraneSystem, options: SimulationOptions, noise: bool = True) -> CraneModel:
    """The :class:`CraneModel` of ``system`` run with ``options``; without ``noise`` the
    sensor's noise table is left out (a streamed run draws it a chunk at a time)."""
    ctrl = system.controller
    dparts, dcomp = system.disturbance.tables()
    wparts, wcomps = system.wind.magnitude().tables()
    rmoves, rcount = system.reference.tables()
    c = np.ascontiguousarray  # one array layout for every run: one compiled specialization
    return CraneModel(
        opt_dt=float(options.dt),
        opt_sampled=options.mode == "sampled",
        opt_control_every=int(options.control_every),
        limit_theta2=float(options.theta2_limit),
        init_x=c(system.initial.to_array()),
        init_z=np.asarray(ctrl.init(), dtype=np.float64).copy(),
        plant_params=c(system.plant.to_array()),
        friction_params=c(system.friction.to_array()),
        dist_parts=c(dparts),
        dist_comps=c(dcomp),
        wind_parts=c(wparts),
        wind_comps=c(wcomps),
        wind_dir=c(system.wind.unit()),
        wind_table=c(system.wind.table(options.duration)),
        ref_moves=c(rmoves),
        ref_count=c(rcount),
        ref_start=c(system.reference.starts()),
        ctrl_kind=int(ctrl.kind_id),
        ctrl_params=np.ascontiguousarray(ctrl.params_array(), dtype=np.float64),
        drive_table=c(system.actuator.to_array()),
        sensor_noise=c(system.sensor.noise_table(options.n_steps + 1))
        if noise
        else np.zeros((1, 10)),
        sensor_delay=int(system.sensor.delay_steps),
        sensor_quant=np.asarray(system.sensor.quantization, dtype=np.float64),
        event_table=c(_event_table(system, options)),
        ctrl_nsig=len(ctrl.signal_names),
        ctrl_nio=int(ctrl.io_length),
        plant_model=int(system.plant_model),
        plant_np=int(system.plant_states),
        plant_init=c(system.rope_initial()),
        rope_params=c(system.rope_params()),
    )


def _event_table(system: CraneSystem, options: SimulationOptions) -> np.ndarray:
    """The events table (refuses a buffer too stiff for ``dt``), and for the elastic rope
    the check of ``dt`` on its axial mode (:func:`check_rope_step`) and no ``slack_rope``
    event: that rope cannot push (its tension is 0 while slack)."""
    table = system.limits.table(system.plant, options.dt)
    if system.rope.elastic:
        check_rope_step(system, options)
        table[EV_SLACK_ROPE, COL_ACTION] = 0.0
    return table


def check_rope_step(system: CraneSystem, options: SimulationOptions) -> None:
    """Refuse (:class:`~jibsway.errors.InputError` on ``dt``) a step too long for the
    elastic rope's axial mode at the run's shortest paid-out length
    (:meth:`jibsway.model.rope.Rope.check_step`; the drum's inertia is the rope's
    ``drum_mass`` plus a ``[drives.l]`` train's reflected inertia).  With the hoist's drive
    in speed mode the shortest length is ``limits.l_min`` when that is shorter: speed
    set-points can take the rope past the reference's targets.  Nothing for the rigid
    rope."""
    rope = system.rope
    if not rope.elastic:
        return
    assert rope.drum_mass is not None
    drum = rope.drum_mass + float(system.actuator.to_array()[2, A_INERTIA])
    l_short = shortest_rope(system)
    why = ""
    hoist = system.actuator.drives[2]
    if hoist is not None and hoist.mode == "speed" and system.limits.l_min < l_short:
        # speed set-points, not the reference, say how far the hoist goes: any rope the
        # limits allow
        l_short = system.limits.l_min
        why = "limits.l_min, the shortest rope a speed-mode hoist may reach"
    rope.check_step(options.dt, l_short, system.plant.m, drum, why)


def shortest_rope(system: CraneSystem) -> float:
    """The shortest paid-out length [m] of ``system``'s run as planned: the least of the
    initial length and the hoist reference's start and targets."""
    ref = system.reference.l
    return min(system.initial.l, ref.start, *(mv.target for mv in ref.moves))


@kernel(force_inline=True)
def drive_offset(m: CraneModel) -> int:
    """Where the drive trains' state starts in the carry (after the held signals)."""
    return C_SIG + m.ctrl_nsig


def make_workspace(nz: int, nio: int, n_p: int = 0, plant_model: int = 0) -> Workspace:
    """A fresh :class:`Workspace` for a controller with ``nz`` states and ``nio`` io entries,
    on the plant ``plant_model`` with ``n_p`` states of its own (:mod:`jibsway.model.plants`)."""
    nx = 10 + nz + n_p
    return Workspace(
        X=np.empty(nx),
        Xs=np.empty(nx),
        kd=np.empty(nx),
        K=np.empty((4, nx)),
        y=np.empty(10),
        u_app=np.empty(3),
        io=np.zeros(nio),
        q=np.empty(5),
        qd=np.empty(5),
        fric=np.empty(3),
        tau=np.empty(5),
        rhs=np.empty(5),
        qdd=np.empty(5),
        M=np.empty((5, 5)),
        refs=np.empty((3, 9)),
        dists=np.empty((3, 9)),
        buf9=np.empty(9),
        buf5=np.empty(5),
        J=np.empty((3, 5)),
        cm=matrix_scratch(),
        plant_scratch=np.zeros(scratch_size(plant_model)),
    )


def _one_block(rows: int, widths: Sequence[int]) -> list[np.ndarray]:
    """Zeroed ``(rows, w)`` arrays for each of ``widths``, as views of one allocation.

    Measured for a 15 s run at 1 ms: five separate arrays cost 2.3 ms to allocate and
    touch (each is mapped fresh and faulted in 4 KiB pages, a sixth of a RASMC run), one
    block of the same 6.6 MB 0.14 ms (numpy asks the kernel for huge pages from 4 MiB on).
    """
    block = np.zeros(rows * sum(widths))
    out, start = [], 0
    for w in widths:
        out.append(block[start : start + rows * w].reshape(rows, w))
        start += rows * w
    return out


def hoist_width(model: CraneModel) -> int:
    """Columns of ``out_hoist``: 2 when ``model`` is the rigid rope (with or without a hook
    and sling) and its hoist (of any run of a batch model) has a drive train, else 0 (such
    a run logs nothing more: its tension is formed from its logged input or, on the
    elastic rope, its states, :mod:`jibsway.engine.derived`)."""
    driven = bool(np.any(model.drive_table[..., 2, A_MODE] != MODE_IDEAL))
    return 2 if driven and model.plant_model != PLANT_ELASTIC else 0


def make_data(model: CraneModel, n_samples: int) -> CraneData:
    """A fresh :class:`CraneData` for ``n_samples`` samples (``n_steps + 1``), the first
    sample holding the model's initial state."""
    nz = model.init_z.shape[-1]
    n_p = model.plant_np
    widths = (10, nz, 3, 3, model.ctrl_nsig, n_p, hoist_width(model))
    out_x, out_z, out_u, out_ucmd, out_sig, out_p, out_hoist = _one_block(n_samples, widths)
    if model.init_x.ndim == 1:  # a batch's first sample is set per run (reset_data)
        out_x[0] = model.init_x
        out_z[0] = model.init_z
        out_p[0] = model.plant_init
    carry = np.zeros(C_SIG + model.ctrl_nsig + N_DRIVE_CARRY)
    carry[C_TPREV] = -math.inf
    return CraneData(
        carry=carry,
        out_x=out_x,
        out_z=out_z,
        out_u=out_u,
        out_ucmd=out_ucmd,
        out_sig=out_sig,
        out_p=out_p,
        out_hoist=out_hoist,
        fail=np.zeros(3),
        ev_out=np.zeros((model.event_table.shape[-2], 3)),
        ws=make_workspace(nz, model.ctrl_nio, n_p, model.plant_model),
    )


# ---------------------------------------------------------------------------------------
# batches: one model whose per-run fields have a leading run axis

_SHARED = (
    "opt_dt",
    "opt_sampled",
    "opt_control_every",
    "limit_theta2",
    "ctrl_kind",
    "ctrl_nsig",
    "ctrl_nio",
    "plant_model",
    "plant_np",
)
"""The fields that all runs of a batch share (the batch's shape); the others are stacked."""


def stack_models(models: Sequence[CraneModel]) -> CraneModel:
    """One batch model of ``models`` (which share :data:`_SHARED` and their array shapes):
    the per-run fields stacked along a leading axis (``sensor_delay`` as an int64 array)."""
    first = models[0]
    fields: dict[str, object] = {}
    for name in CraneModel._fields:
        if name in _SHARED:
            fields[name] = getattr(first, name)
        elif name == "sensor_delay":
            fields[name] = np.array([m.sensor_delay for m in models], dtype=np.int64)
        else:
            fields[name] = np.ascontiguousarray(np.stack([getattr(m, name) for m in models]))
    return CraneModel(**fields)  # type: ignore[arg-type]


@kernel(force_inline=True)
def model_row(b: CraneModel, r: int) -> CraneModel:
    """Run ``r`` of the batch model ``b`` (:func:`stack_models`), as a single-run model.

    Every field by name: ``tests/test_contract.py`` holds this to :data:`_SHARED` and
    ``CraneModel._fields`` (a field added to the model and not here fails it).
    """
    return CraneModel(
        opt_dt=b.opt_dt,
        opt_sampled=b.opt_sampled,
        opt_control_every=b.opt_control_every,
        limit_theta2=b.limit_theta2,
        init_x=b.init_x[r],
        init_z=b.init_z[r],
        plant_params=b.plant_params[r],
        friction_params=b.friction_params[r],
        dist_parts=b.dist_parts[r],
        dist_comps=b.dist_comps[r],
        wind_parts=b.wind_parts[r],
        wind_comps=b.wind_comps[r],
        wind_dir=b.wind_dir[r],
        wind_table=b.wind_table[r],
        ref_moves=b.ref_moves[r],
        ref_count=b.ref_count[r],
        ref_start=b.ref_start[r],
        ctrl_kind=b.ctrl_kind,
        ctrl_params=b.ctrl_params[r],
        drive_table=b.drive_table[r],
        sensor_noise=b.sensor_noise[r],
        sensor_delay=b.sensor_delay[r],  # type: ignore[index]  # a batch holds one delay per run
        sensor_quant=b.sensor_quant[r],
        event_table=b.event_table[r],
        ctrl_nsig=b.ctrl_nsig,
        ctrl_nio=b.ctrl_nio,
        plant_model=b.plant_model,
        plant_np=b.plant_np,
        plant_init=b.plant_init[r],
        rope_params=b.rope_params[r],
    )


@kernel(force_inline=True)
def reset_data(m: CraneModel, d: CraneData) -> None:
    """Put ``d`` back as :func:`make_data` leaves it for ``m`` (the batched engine reuses one
    data record for all its runs; the scratch arrays need no reset)."""
    for i in range(d.carry.shape[0]):
        d.carry[i] = 0.0
    d.carry[C_TPREV] = -math.inf
    io = d.ws.io
    for i in range(io.shape[0]):
        io[i] = 0.0
    for i in range(3):
        d.fail[i] = 0.0
    for e in range(d.ev_out.shape[0]):
        for j in range(3):
            d.ev_out[e, j] = 0.0
    for i in range(10):
        d.out_x[0, i] = m.init_x[i]
    for i in range(m.init_z.shape[0]):
        d.out_z[0, i] = m.init_z[i]
    for i in range(m.plant_init.shape[0]):
        d.out_p[0, i] = m.plant_init[i]


def make_result(
    system: CraneSystem,
    model: CraneModel,
    data: CraneData,
    m: int,
    status: Status,
    first: int = 0,
) -> SimulationResult:
    """The result of the first ``m`` samples of ``data`` (any method), whose failure record
    ``data.fail`` gives the message; they are samples ``first ..`` of the run."""
    ctrl = system.controller
    fail = data.fail
    status = refine(status, int(fail[1]))
    message = status_message(status, float(fail[0]), int(fail[1]), float(fail[2]), ctrl.state_names)
    return SimulationResult(
        t=np.arange(first, first + m) * model.opt_dt,
        x=data.out_x[:m],
        u=data.out_u[:m],
        u_cmd=data.out_ucmd[:m],
        z=data.out_z[:m],
        signals=data.out_sig[:m],
        p=data.out_p[:m],
        hoist=data.out_hoist[:m],
        p_names=state_names(model.plant_model),
        signal_names=ctrl.signal_names,
        state_names=ctrl.state_names,
        status=status,
        message=message,
        include_commanded=system.actuator.enabled,
        first=first,
        derive=Derived.of(system),
    )
