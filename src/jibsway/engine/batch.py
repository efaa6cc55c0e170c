"""The batched engine: many runs per call, one compiled loop over runs and time.

Runs that share their array shapes (controller kind, number of disturbance parts, noise or
not, the step and duration, ...) are stacked along a leading axis and handed to
:func:`run_batch` in one call.  For each run it calls the single-run kernel
:func:`jibsway.engine.rk4.run_rk4` over the whole horizon into buffers it reuses, then
computes the run's metrics in compiled code (:mod:`jibsway.engine.metrics_kernel`),
so no trajectory leaves the loop.  Which runs go where is :func:`jibsway.engine.plan.route_batch`'s
decision: groups the lanes cover run in blocks of SIMD lanes (:mod:`jibsway.engine.lanes`),
``numba`` controllers' included, the others on the single-run loop, and host controllers
(and ``numba`` runs the lanes do not take) alone through :func:`jibsway.engine.simulate`.
On the single-run loop a run's numbers are those of
:func:`jibsway.engine.simulate` on the same system, bit for bit (a test checks it); in lanes
they differ from them only by the lanes' sin, cos and tanh (1e-9 relative at most; none in
the exact build).  The kernel releases the GIL, so threads run batches on all cores.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .._jit import kernel
from ..model.reference import Reference
from .contract import (
    CraneData,
    CraneModel,
    make_data,
    make_model,
    model_row,
    reset_data,
    stack_models,
)
from .events import EVENTS, collect
from .lanes import RAISED
from .lanes import run_group as run_lane_group
from .metrics_kernel import N_METRICS, table2_metrics, to_row
from .plan import route_batch
from .result import SimulationResult, Status
from .rk4 import log_final, run_rk4
from .simulate import simulate
from .status import STATUS_EVENT, STATUS_OF_CODE, STATUS_OK, refine, status_message
from .stepcheck import step_warnings
from .system import CraneSystem, SimulationOptions

Metrics = Callable[[SimulationResult, Reference], dict[str, float]]
"""The metrics of a run that runs alone, from its result and reference (e.g.
:func:`jibsway.analysis.metrics.table2_row`), :data:`~jibsway.engine.metrics_kernel.METRIC_NAMES`
to values."""


class BatchRecord(NamedTuple):
    """What :func:`run_batch` keeps of each run ``r`` of a batch (leading axis: runs)."""

    status: np.ndarray  # kernel status code (int64)
    last: np.ndarray  # last valid sample (int64)
    fail: np.ndarray  # the kernel's failure record [t, quantity, value] (runs, 3)
    events: np.ndarray  # limits crossed (runs, events, 3)
    metrics: np.ndarray  # METRIC_NAMES (runs, N_METRICS)
    targets: np.ndarray  # the metrics' inputs: final reference [alpha, x, l] (runs, 3)
    starts: np.ndarray  # reference starts (runs, 3)
    ref_end: np.ndarray  # reference end times (runs,)


def make_record(systems: Sequence[CraneSystem]) -> BatchRecord:
    """A fresh :class:`BatchRecord` for the runs of ``systems``."""
    count = len(systems)
    refs = [s.reference for s in systems]
    return BatchRecord(
        status=np.zeros(count, dtype=np.int64),
        last=np.zeros(count, dtype=np.int64),
        fail=np.zeros((count, 3)),
        events=np.zeros((count, len(EVENTS), 3)),
        metrics=np.zeros((count, N_METRICS)),
        targets=np.stack([r.targets() for r in refs]),
        starts=np.stack([r.starts() for r in refs]),
        ref_end=np.array([r.end_time for r in refs], dtype=np.float64),
    )


@kernel
def run_batch(n: int, batch: CraneModel, data: CraneData, rec: BatchRecord) -> None:
    """Simulate every run ``r`` of the batch model ``batch`` (:func:`stack_models`) over
    ``n`` steps and record its outcome and metrics in ``rec``.

    ``data`` (:func:`make_data` of ``batch``) is shared by the runs: it is reset for each
    run and holds the last run's trajectory afterwards.
    """
    for r in range(batch.init_x.shape[0]):
        m = model_row(batch, r)
        reset_data(m, data)
        status, last = run_rk4(0, n, m, data)
        hit = log_final(last, m, data)
        fail = data.fail
        if hit >= 0 and status == STATUS_OK:
            status = STATUS_EVENT
            fail[0] = last * m.opt_dt
            fail[1] = float(hit)
            fail[2] = data.ev_out[hit, 1]
        rec.status[r] = status
        rec.last[r] = last
        for i in range(3):
            rec.fail[r, i] = fail[i]
        for e in range(data.ev_out.shape[0]):
            for j in range(3):
                rec.events[r, e, j] = data.ev_out[e, j]
        table2_metrics(
            m.opt_dt,
            last + 1,
            data.out_x,
            data.out_u,
            rec.targets[r],
            rec.starts[r],
            rec.ref_end[r],
            rec.metrics[r],
        )


@dataclass(frozen=True)
class RunOutcome:
    """What a sweep keeps of one run.

    Attributes
    ----------
    status, message
        As :class:`~jibsway.engine.result.SimulationResult` has them.
    t_end
        Time of the last valid sample [s].
    events
        Names of the limits crossed, in :data:`~jibsway.engine.events.EVENTS` order.
    warnings
        The step checks' sentences.
    metrics
        :data:`~jibsway.engine.metrics_kernel.METRIC_NAMES` to values.
    engine
        What ran it: ``"lanes"`` (:mod:`jibsway.engine.lanes`), ``"single"`` (one run at
        a time through the single-run kernel) or ``"host"`` (a Python controller).
    """

    status: Status
    message: str
    t_end: float
    events: tuple[str, ...]
    warnings: tuple[str, ...]
    metrics: dict[str, float]
    engine: str = "single"


def _run_alone(
    system: CraneSystem, options: SimulationOptions, path: str, metrics: Metrics | None
) -> RunOutcome:
    """A host or ``numba`` controller's run: :func:`~jibsway.engine.simulate`, and the
    metrics of ``metrics`` (None: the compiled kernel's, as for the batched runs)."""
    result = simulate(system, options)
    if metrics is not None:
        row = metrics(result, system.reference)
    else:
        ref = system.reference
        values = np.zeros(N_METRICS)
        m = result.t.size
        table2_metrics(
            options.dt, m, result.x, result.u, ref.targets(), ref.starts(), ref.end_time, values
        )
        row = to_row(values)
    return RunOutcome(
        status=result.status,
        message=result.message,
        t_end=float(result.t[-1]),
        events=tuple(e.name for e in result.events),
        warnings=result.warnings,
        metrics=row,
        engine="host" if path == "host" else "single",  # numba: its own loop
    )


def run_many(
    systems: Sequence[CraneSystem],
    options: Sequence[SimulationOptions],
    metrics: Metrics | None = None,
    policy: str = "auto",
) -> list[RunOutcome]:
    """Simulate each ``systems[i]`` with ``options[i]``, in the groups of
    :func:`~jibsway.engine.plan.route_batch`.

    Only the RK4 method is batched; pass ``method = "rk4"`` options.  A run whose
    controller runs in Python (:mod:`jibsway.engine.host`) or is a ``numba`` kernel cannot
    enter the compiled batch loop: it runs alone through :func:`~jibsway.engine.simulate`,
    with the metrics of ``metrics`` (a campaign passes the numpy ones,
    :func:`jibsway.analysis.metrics.table2_row`; None: the compiled kernel's).
    ``policy``: how the lanes are used, one of :data:`~jibsway.engine.plan.LANE_POLICIES`
    (``"never"``: every group on the single-run loop, for comparisons).

    ``numba`` runs go through the lanes, sampled, when the plan puts them there; the runs
    of a lane block in which the user's function raised run again alone through
    :func:`~jibsway.engine.simulate`, which gives the failing run its ``controller_failed``
    (the lanes cannot stop one lane for it; see :data:`~jibsway.engine.lanes.RAISED`).
    """
    if len(systems) != len(options):
        raise ValueError("one options object per system")
    models = [make_model(s, o) for s, o in zip(systems, options, strict=True)]
    plan = route_batch(systems, options, models, policy)
    for i, (given, routed) in enumerate(zip(options, plan.plans, strict=True)):
        if routed.options is not given:  # a numba run's: sampled
            models[i] = make_model(systems[i], routed.options)
    options = [p.options for p in plan.plans]
    out: list[RunOutcome | None] = [None] * len(systems)
    for i in plan.alone:  # Python controllers (and numba off the lanes): alone, through simulate
        out[i] = _run_alone(systems[i], plan.plans[i].options, plan.plans[i].path, metrics)
    for members in plan.single:
        for i, outcome in zip(
            members, _run_group(systems, options, models, list(members)), strict=True
        ):
            out[i] = outcome
    for members, form, user in zip(plan.lanes, plan.lane_forms, plan.lane_users, strict=True):
        group = list(members)
        laned = _run_group_lanes(systems, options, models, group, (form, user))
        for i, got in zip(members, laned, strict=True):
            out[i] = got or _run_alone(systems[i], options[i], plan.plans[i].path, metrics)
    return [o for o in out if o is not None]


def _run_group(
    systems: Sequence[CraneSystem],
    options: Sequence[SimulationOptions],
    models: list[CraneModel],
    members: list[int],
) -> list[RunOutcome]:
    n = options[members[0]].n_steps
    batch = stack_models([models[i] for i in members])
    rec = make_record([systems[i] for i in members])
    run_batch(n, batch, make_data(batch, n + 1), rec)
    outcomes = []
    for j, i in enumerate(members):
        system = systems[i]
        fail = rec.fail[j]
        st = refine(STATUS_OF_CODE[int(rec.status[j])], int(fail[1]))
        names = system.controller.state_names
        message = status_message(st, float(fail[0]), int(fail[1]), float(fail[2]), names)
        events = tuple(e.name for e in collect(system.limits, rec.events[j]))
        outcomes.append(
            RunOutcome(
                status=st,
                message=message,
                t_end=float(rec.last[j]) * options[i].dt,
                events=events,
                warnings=tuple(step_warnings(system, options[i])),
                metrics=to_row(rec.metrics[j]),
            )
        )
    return outcomes


def _run_group_lanes(
    systems: Sequence[CraneSystem],
    options: Sequence[SimulationOptions],
    models: list[CraneModel],
    members: list[int],
    how: tuple[int, object],
) -> list[RunOutcome | None]:
    """A group through the lane engine in its lane form, with the metrics and outcomes
    of :func:`_run_group` (the metrics accumulated in the lane loop: no trajectory is
    kept).  ``how`` is ``(form, user)``: the form, and the runs' ``numba`` function or
    None.  A run of a block in which that function raised is None: it runs again alone."""
    form, user = how
    opt = options[members[0]]
    refs = [systems[i].reference for i in members]
    goals = np.array([[*r.targets(), *r.starts(), r.end_time] for r in refs], dtype=np.float64)
    status, last, fail, ev_rec, metrics = run_lane_group(
        [models[i] for i in members],
        np.stack([models[i].event_table for i in members]),  # the buffers on each plant
        opt.n_steps,
        opt.dt,
        opt.theta2_limit,
        form=form,
        goals=goals,
        user=user,
    )
    outcomes: list[RunOutcome | None] = []
    for j, i in enumerate(members):
        system = systems[i]
        if status[j] == RAISED:
            outcomes.append(None)
            continue
        st = refine(STATUS_OF_CODE[int(status[j])], int(fail[j, 1]))
        names = system.controller.state_names
        message = status_message(st, float(fail[j, 0]), int(fail[j, 1]), float(fail[j, 2]), names)
        outcomes.append(
            RunOutcome(
                status=st,
                message=message,
                t_end=float(last[j]) * options[i].dt,
                events=tuple(e.name for e in collect(system.limits, ev_rec[j])),
                warnings=tuple(step_warnings(system, options[i])),
                metrics=to_row(metrics[j]),
                engine="lanes",
            )
        )
    return outcomes
