"""The batched engine: many runs per call, one compiled loop over runs and time.

Runs that share their array shapes (controller kind, number of disturbance parts, noise or
not, the step and duration, ...) are stacked along a leading axis and handed to
:func:`run_batch` in one call.  For each run it calls the single-run kernel
:func:`jibsway.engine.rk4.run_rk4` over the whole horizon into buffers it reuses, then
computes the run's metrics in compiled code (:mod:`jibsway.analysis.metrics_kernel`),
so no trajectory leaves the loop.  A run's numbers do not depend on what else is in its
batch: they are those of :func:`jibsway.engine.simulate` on the same system (a test
checks it bit for bit).  The kernel releases the GIL, so threads run batches on all cores.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .._jit import kernel
from ..analysis.metrics import table2_row
from ..analysis.metrics_kernel import N_METRICS, table2_metrics, to_row
from ..controllers.hosted import is_host
from ..controllers.njit import NUMBA_KIND_ID
from ..engine import lanes
from ..engine.contract import (
    CraneData,
    CraneModel,
    make_data,
    make_model,
    model_row,
    reset_data,
    stack_models,
)
from ..engine.events import EVENTS, collect
from ..engine.result import Status
from ..engine.rk4 import log_final, run_rk4
from ..engine.simulate import simulate
from ..engine.status import STATUS_EVENT, STATUS_OF_CODE, STATUS_OK, refine, status_message
from ..engine.stepcheck import step_warnings
from ..engine.system import CraneSystem, SimulationOptions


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
    for r in range(batch.x0.shape[0]):
        m = model_row(batch, r)
        reset_data(m, data)
        status, last = run_rk4(0, n, m, data)
        hit = log_final(last, m, data)
        fail = data.fail
        if hit >= 0 and status == STATUS_OK:
            status = STATUS_EVENT
            fail[0] = last * m.dt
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
            m.dt,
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
        :data:`~jibsway.analysis.metrics_kernel.METRIC_NAMES` to values.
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


def _signature(options: SimulationOptions, a: CraneModel) -> tuple:
    return (
        a.kind,
        a.z0.size,
        a.nsig,
        a.nio,
        a.cp.size,
        options.n_steps,
        options.dt,
        options.control_every,
        options.mode,
        options.theta2_limit,
        a.dparts.shape,
        a.dcomp.shape,
        a.wparts.shape,
        a.wcomps.shape,
        a.wtab.shape,
        a.rmoves.shape,
        a.noise.shape,
    )


USE_LANES = True
"""Route eligible groups to :mod:`jibsway.engine.lanes` (False: the single-run loop,
for benchmarks and comparisons)."""

_HOST = ("host",)  # the group of runs whose controller runs in Python


def _run_host(system: CraneSystem, options: SimulationOptions) -> RunOutcome:
    """A host-controller run: :func:`~jibsway.engine.simulate` and the numpy metrics."""
    result = simulate(system, options)
    return RunOutcome(
        status=result.status,
        message=result.message,
        t_end=float(result.t[-1]),
        events=tuple(e.name for e in result.events),
        warnings=result.warnings,
        metrics=table2_row(result, system.reference),
        engine="host" if is_host(system.controller) else "single",  # numba: its own loop
    )


def run_many(
    systems: Sequence[CraneSystem], options: Sequence[SimulationOptions]
) -> list[RunOutcome]:
    """Simulate each ``systems[i]`` with ``options[i]`` through :func:`run_batch`.

    Only the RK4 method is batched; pass ``method = "rk4"`` options.  A run whose
    controller runs in Python (:mod:`jibsway.engine.host`) cannot enter the compiled
    loop: it runs alone through :func:`~jibsway.engine.simulate`, with the numpy metrics
    of :func:`~jibsway.analysis.metrics.table2_row`.
    """
    if len(systems) != len(options):
        raise ValueError("one options object per system")
    arrays: list[CraneModel] = []
    groups: dict[tuple, list[int]] = defaultdict(list)
    for i, (system, opt) in enumerate(zip(systems, options, strict=True)):
        if opt.method != "rk4":
            raise ValueError("the batched engine runs the rk4 method only")
        a = make_model(system, opt)
        arrays.append(a)
        alone = is_host(system.controller) or system.controller.kind_id == NUMBA_KIND_ID
        groups[_HOST if alone else _signature(opt, a)].append(i)
    out: list[RunOutcome | None] = [None] * len(systems)
    for i in groups.pop(_HOST, []):  # Python and numba controllers: alone, through simulate
        out[i] = _run_host(systems[i], options[i])
    for members in groups.values():
        for i, outcome in zip(members, _run_group(systems, options, arrays, members), strict=True):
            out[i] = outcome
    return [o for o in out if o is not None]


def _run_group(
    systems: Sequence[CraneSystem],
    options: Sequence[SimulationOptions],
    models: list[CraneModel],
    members: list[int],
) -> list[RunOutcome]:
    # --- lane engine hook: a group whose runs all fit the lane engine
    # runs LANES at a time through engine/lanes.py; any other group stays on the loop below
    if USE_LANES and all(lanes.eligible(systems[i], options[i], models[i]) for i in members):
        return _run_group_lanes(systems, options, models, members)
    # --- end of the lane engine hook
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
) -> list[RunOutcome]:
    """A group through the lane engine, with the metrics and outcomes of :func:`_run_group`."""
    opt = options[members[0]]
    refs = [systems[i].reference for i in members]
    metrics = np.zeros((len(members), N_METRICS))
    targets = [r.targets() for r in refs]
    starts = [r.starts() for r in refs]

    def finish(j: int, last: int, x: np.ndarray, u: np.ndarray) -> None:
        table2_metrics(opt.dt, last + 1, x, u, targets[j], starts[j], refs[j].end_time, metrics[j])

    status, last, fail, ev_rec = lanes.run_group(
        [models[i] for i in members],
        np.stack([systems[i].limits.table() for i in members]),
        opt.n_steps,
        opt.dt,
        opt.theta2_limit,
        finish,
    )
    outcomes = []
    for j, i in enumerate(members):
        system = systems[i]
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
