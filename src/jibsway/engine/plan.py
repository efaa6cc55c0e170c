"""How a run runs: the one place that decides its path, its memory and its streaming.

:func:`route` takes a system and its options and returns a :class:`Plan`; :func:`route_batch`
groups many runs for the batched engine (:mod:`jibsway.engine.batch`).  Every caller
(``simulate``, the batched engine, the CLI, the API, the gym environment, the FMU export,
the sweep) asks here and none works it out for itself: this module is the only reader of a
controller's host-ness, of the ``numba`` kind, of the method and of the lanes' eligibility.

The rules, in order:

1. a controller that runs in Python (``python``, ``mpc``) takes the host path
   (:mod:`jibsway.engine.host`), which steps with RK4 only;
2. a ``numba`` controller takes the loop with the user's kernel compiled in
   (:mod:`jibsway.engine.userloop`), sampled every ``control_dt``, with RK4 only;
3. every other kind takes ``method``: the compiled RK4 loop (:mod:`jibsway.engine.rk4`) or
   the adaptive reference (:mod:`jibsway.engine.reference_solver`, ``dop853``), which
   refuses what it does not model before anything runs;
4. only the compiled loops (``rk4``, ``userloop``) stream; the host and ``dop853`` paths
   keep the run and hand it over whole;
5. in a batch, runs on the ``rk4`` path that share their array shapes and their lane form
   form a group; a group the lanes cover (:mod:`jibsway.engine.lanes`) runs in blocks of
   ``LANES`` lanes, however few its runs (:data:`LANE_POLICIES` says why), the others on
   the single-run loop; ``userloop`` runs of one function that the lanes cover form a lane
   group too, sampled, the function compiled into the lane loop as into its own (a block
   in which it raises runs again on the ``userloop`` path, one run at a time); host runs,
   and ``userloop`` runs the lanes do not take, run alone.
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from ..controllers.hosted import HostController, is_host
from ..controllers.njit import NUMBA_KIND_ID, NumbaController, sampled_options
from ..errors import InputError
from ..model.plants import PLANT_RIGID
from .memory import check_fits, run_bytes
from .system import CraneSystem, SimulationOptions

if TYPE_CHECKING:
    from .contract import CraneModel

PATHS = ("rk4", "userloop", "host", "dop853", "lanes")
"""The run paths: the compiled RK4 loop, the loop with a ``numba`` controller compiled in,
the host path of a Python controller, the adaptive DOP853 reference, and the SIMD lanes
(a batch only)."""

FIXED_STEP = "rk4"
"""The method of every path but ``dop853``."""

LANE_POLICIES = ("auto", "generic", "never")
"""How a batch uses the lanes: every group they cover goes to them (``"auto"``), through the
generic path even where the law has a SIMD form (``"generic"``), or none does (``"never"``:
the single-run loop for every group); the last two are for comparing the paths.

A covered group runs in the lanes however few its runs, its last block padded: a block
costs about the same whatever number of its lanes is live (measured, CPU time, fig2 15 s
at dt = 1 ms, 2026-12-24, the project's 2-core AVX-512 machine shared with other jobs: a
RASMC block 72-82 ms against about 20 ms for one run on the single-run loop, a PD block
38-44 ms against about 10 ms), so a block of one to three live runs costs more than those
runs one at a time.  The lanes are kept anyway: in the usual build a lane's numbers differ
from the single-run loop's in their last bits (:mod:`jibsway.engine.lanes`), and a run's
numbers must not depend on how many runs of its shape share its batch.  The campaign
runner (:func:`jibsway.campaign.runner.block_chunks`) fills whole blocks instead, so a
padded block is one per controller at most.

One cost rule: under ``"auto"`` the plants with states of their own (the elastic rope and
the hook and sling, :mod:`jibsway.model.plants`) stay on the single-run loop although the
lanes cover them (:data:`PLANT_SLOWER`): their lane stage calls the plant's scalar kernel
lane by lane, and a lane run costs as much as a single one or more.  ``"generic"`` runs them in the
lanes (for comparisons; with a lane-by-lane controller the numbers are the single run's to
the bit, tests/test_lanes_plants.py)."""

PLANT_SLOWER = (
    "the elastic rope and the hook and sling run no faster in the lanes than on the single-run "
    "loop (their plant's kernel is called lane by lane; measured, fig2, CPU ms per run in "
    "lanes / single: elastic rasmc 35 / 22, pd 19 / 10; hook rasmc 42 / 42, and under load "
    "hook pd 46-49 / 39): policy 'generic' runs them there"
)
"""Why :func:`route_batch` keeps a covered run of a plant with states of its own off the
lanes under the ``"auto"`` policy (:data:`LANE_POLICIES`; benchmarks/bench_lanes.py
``--plants``, 2026-12-25, the project's 2-core AVX-512 machine at load 0.5, and at load 3
to 5 with a test run and a CI run: elastic rasmc 66-80 / 51-67, pd 44 / 29)."""


@dataclass(frozen=True)
class Plan:
    """How one run runs, as :func:`route` decided it.

    Attributes
    ----------
    path
        One of :data:`PATHS` but ``"lanes"`` (a batch's groups are :class:`BatchPlan`'s).
    options
        The options the path runs with: those given, except that a ``numba`` controller
        runs in sampled mode.
    streamed
        The run hands its samples to a sink as it goes and keeps a window of them: asked
        for, and on a compiled loop (``rk4``, ``userloop``).  Otherwise the run is kept whole.
    memory
        Upper bound of the memory the run adds [bytes] (:func:`~jibsway.engine.memory.run_bytes`).
    reasons
        Why this path, and why not the others, one sentence each.
    control_step
        The period the controller is sampled at [s]: ``dt`` in continuous mode,
        ``control_dt`` in sampled mode, a host controller's own period.
    control_key
        The scenario key that sets ``control_step`` (for messages).
    """

    path: str
    options: SimulationOptions
    streamed: bool
    memory: int
    reasons: tuple[str, ...]
    control_step: float
    control_key: str

    @property
    def fixed_step(self) -> bool:
        """The run steps with the fixed-step RK4 (every path but ``dop853``)."""
        return self.path != "dop853"

    def check_memory(
        self, source: str | None = None, copies: int = 1, room: tuple[int, str] | None = None
    ) -> None:
        """Refuse (``InputError`` on ``duration``) a run, ``copies`` of it at once, that
        would not fit in the memory it may use; ``room``: see
        :func:`~jibsway.engine.memory.check_fits`."""
        samples = self.options.n_steps + 1
        what = f"a run of {samples:,} samples"
        if copies > 1:
            what = f"{copies} runs of {samples:,} samples at once"
        check_fits(copies * self.memory, what, "duration", source, room)


def fixed_step(options: SimulationOptions) -> bool:
    """Whether ``options`` ask for the fixed-step RK4 that every path but ``dop853`` uses
    (what a sweep, the gym environment and the FMU step with)."""
    return options.method == FIXED_STEP


def check_reference_solver_support(system: CraneSystem) -> None:
    """Refuse what the adaptive reference solver (``dop853``) does not model: sensor
    effects, rate limits, and controllers outside the compiled dispatch (host, ``numba``)."""
    if system.sensor.noisy or system.sensor.delay_steps or system.sensor.quantized:
        raise InputError(
            "method", '"dop853" does not model sensor noise, quantization or delay; use "rk4"'
        )
    if any(math.isfinite(r) for r in system.actuator.max_rate):
        raise InputError("method", '"dop853" does not model rate limits; use "rk4"')
    if system.actuator.driven:
        raise InputError("method", '"dop853" does not model drive trains; use "rk4"')
    if system.rope.elastic:
        raise InputError("method", '"dop853" does not model the elastic rope; use "rk4"')
    if system.rigging.active:
        raise InputError("method", '"dop853" does not model a hook and sling; use "rk4"')
    if is_host(system.controller):
        raise InputError("method", '"dop853" does not run host (Python) controllers; use "rk4"')
    if system.controller.kind_id == NUMBA_KIND_ID:
        raise InputError("method", '"dop853" does not run kind "numba" controllers; use "rk4"')


def route(
    system: CraneSystem,
    options: SimulationOptions | None = None,
    stream: bool = False,
    files: bool = False,
    kept_rows: int = 0,
) -> Plan:
    """The :class:`Plan` of one run of ``system`` with ``options`` (see the module's rules).

    Parameters
    ----------
    stream
        The caller would stream the run (it passes a sink); the plan says whether it does.
    files, kept_rows
        The memory estimate counts the run folder's files (``jibsway simulate``), and
        ``kept_rows`` rows a streamed run keeps (a preview, a MATLAB file's rows).

    Raises
    ------
    InputError
        ``method = "dop853"`` with what the reference solver does not model.
    """
    options = options or SimulationOptions()
    ctrl = system.controller
    reasons: list[str] = []
    if isinstance(ctrl, HostController):  # what is_host tells, with the type for mypy
        path = "host"
        reasons.append(f"controller {ctrl.label()} runs in Python: the host path samples it")
    elif ctrl.kind_id == NUMBA_KIND_ID:
        path = "userloop"
        options = sampled_options(options)
        reasons.append("a numba controller is compiled into its own copy of the loop, sampled")
    elif not fixed_step(options):
        path = "dop853"
        reasons.append('method = "dop853": the adaptive reference solver')
    else:
        path = "rk4"
        reasons.append("the compiled RK4 loop")
    if system.rigging.active and path != "rk4":
        raise InputError(
            "rigging.sling_length",
            f"a sling runs in the compiled RK4 loop only, not here: {reasons[0]}",
        )
    if not fixed_step(options):
        check_reference_solver_support(system)  # refuses the host and numba kinds too
    streamed = stream and path in ("rk4", "userloop")
    if stream and not streamed:
        reasons.append(f"the {path} path keeps the run and hands it over whole")
    if isinstance(ctrl, HostController):
        step, key = ctrl.control_period(options.control_dt or options.dt), ctrl.period_key
    elif options.mode == "sampled":
        step, key = options.control_dt or options.dt, "control_dt"
    else:
        step, key = options.dt, "dt"
    memory = run_bytes(system, options, files, streamed, kept_rows)
    return Plan(path, options, streamed, memory, tuple(reasons), step, key)


@dataclass(frozen=True)
class BatchPlan:
    """How :func:`jibsway.engine.batch.run_many` runs a batch: indices into its runs.

    Attributes
    ----------
    plans
        Each run's :class:`Plan`.
    alone
        Runs that run one at a time through :func:`~jibsway.engine.simulate` (the host
        path, and ``userloop`` runs the lanes do not take: they cannot enter the compiled
        batch loop).
    lanes
        Groups that run in blocks of SIMD lanes (:func:`jibsway.engine.lanes.run_group`).
    single
        Groups that run on the compiled single-run batch loop
        (:func:`jibsway.engine.batch.run_batch`).
    reasons
        One sentence per group and per run of ``alone``: why it runs where it does.
    """

    plans: tuple[Plan, ...]
    alone: tuple[int, ...]
    lanes: tuple[tuple[int, ...], ...]
    single: tuple[tuple[int, ...], ...]
    reasons: tuple[str, ...]
    lane_forms: tuple[int, ...] = ()
    """The lane form of each group of ``lanes`` (:func:`jibsway.engine.lanes.lane_key`)."""
    lane_users: tuple[Any, ...] = ()
    """Per group of ``lanes``, the user's ``@njit`` function its runs share (``userloop``
    runs: :func:`jibsway.engine.lanes.run_group`'s ``user``), or None."""


def _signature(options: SimulationOptions, a: CraneModel, key: tuple | None) -> tuple:
    """What runs must share to be stacked in one group: their array shapes and steps, and
    how the lanes run each one (``key``, :func:`jibsway.engine.lanes.lane_key`; None off
    the lanes), so that a run's form, and with it its last bits, depends on the run alone,
    never on its group."""
    return (
        key,
        a.ctrl_kind,
        a.plant_model,  # the plant's own states and right-hand side (model/plants.py)
        a.init_z.size,
        a.ctrl_nsig,
        a.ctrl_nio,
        a.ctrl_params.size,
        options.n_steps,
        options.dt,
        options.control_every,
        options.mode,
        options.theta2_limit,
        a.dist_parts.shape,
        a.dist_comps.shape,
        a.wind_parts.shape,
        a.wind_comps.shape,
        a.wind_table.shape,
        a.ref_moves.shape,
        a.sensor_noise.shape,
        a.plant_np,
    )


LANE_PATHS = (FIXED_STEP, "userloop")
"""The paths whose runs a batch may run in lanes (the compiled kinds, and a ``numba``
function, which the lanes compile in as :mod:`jibsway.engine.userloop` does)."""


def covered_by_lanes(system: CraneSystem, options: SimulationOptions, model: CraneModel) -> bool:
    """Whether the lanes can run this run: its plan is the fixed-step loop, or the loop of
    a ``numba`` function, and the lane engine covers its model (a batch then runs it in a
    block of lanes)."""
    plan = route(system, options)
    return plan.path in LANE_PATHS and not lanes_refuse(model, plan.options.mode == "sampled")


def _user_function(system: CraneSystem) -> Any:
    """The user's ``@njit`` function of a ``numba`` controller, else None."""
    ctrl = system.controller
    return ctrl.fn if isinstance(ctrl, NumbaController) else None


def lanes_refuse(model: CraneModel, sampled: bool) -> str:
    """Why the lanes cannot run ``model`` (:func:`jibsway.engine.lanes.why_not`: the
    elastic rope and the hook plant run there, their own kernels per lane, without drive
    trains), or ``""`` when they can."""
    from .lanes import why_not  # its kernels load only for a batch

    return why_not(model, sampled)


def route_batch(
    systems: Sequence[CraneSystem],
    options: Sequence[SimulationOptions],
    models: Sequence[CraneModel],
    policy: str = "auto",
) -> BatchPlan:
    """Group runs ``i`` (``systems[i]``, ``options[i]`` and their ``models[i]``,
    :func:`~jibsway.engine.contract.make_model`) for the batched engine.

    ``policy``: one of :data:`LANE_POLICIES`.  A run's group follows its plan's options
    (``plans[i].options``; a ``numba`` run's are sampled), which the caller then runs it
    with.  ``models[i]`` may be made with the options given: of a model the grouping reads
    its shapes, kind and tables, not its mode (a ``numba`` run's lane form is the generic
    one in either mode), and :func:`~jibsway.engine.batch.run_many` makes a run's model
    again when its plan changed the options.

    Raises
    ------
    ValueError
        A run that does not step with RK4 (the batched engine runs that method only).
    """
    from .lanes import lane_key  # its kernels load only for a batch

    if policy not in LANE_POLICIES:
        raise ValueError(f"policy must be one of {LANE_POLICIES}, got {policy!r}")
    if any(not fixed_step(o) for o in options):
        raise ValueError("the batched engine runs the rk4 method only")
    plans = tuple(route(s, o) for s, o in zip(systems, options, strict=True))
    alone: list[int] = []
    reasons: list[str] = []
    groups: dict[tuple, list[int]] = defaultdict(list)
    refused: dict[int, str] = {}
    users: dict[tuple, Any] = {}
    for i, plan in enumerate(plans):
        if plan.path not in LANE_PATHS:
            alone.append(i)
            reasons.append(f"run {i} alone: {plan.reasons[0]}")
            continue
        # covered_by_lanes with the plan at hand
        refused[i] = lanes_refuse(models[i], plan.options.mode == "sampled")
        if not refused[i] and policy == "auto" and models[i].plant_model != PLANT_RIGID:
            refused[i] = PLANT_SLOWER  # covered, but no faster there: the cost rule
        user = _user_function(systems[i])
        if user is not None and (policy == "never" or refused[i]):  # its own loop, alone
            alone.append(i)
            why = "lanes switched off" if policy == "never" else refused[i]
            reasons.append(f"run {i} alone: {plan.reasons[0]} (not in lanes: {why})")
            continue
        covered = policy != "never" and not refused[i]
        # a user's function has no SIMD form: the generic path, in a group of its own
        key = lane_key(models[i], policy == "generic" or user is not None) if covered else None
        signature = (*_signature(plan.options, models[i], key), id(user))
        groups[signature].append(i)
        users[signature] = user
    single: list[tuple[int, ...]] = []
    lane_groups: list[tuple[int, ...]] = []
    lane_reasons: list[str] = []
    forms: list[int] = []
    lane_users: list[Any] = []
    for signature, members in groups.items():
        lane = signature[0]  # the runs' lane_key, or None off the lanes
        if lane is None:
            single.append(tuple(members))
            whys = sorted({refused[i] for i in members})
            why = (
                "lanes switched off"
                if policy == "never"
                else "not in the lanes (" + "; ".join(whys) + ")"
            )
            reasons.append(f"{len(members)} runs on the single-run loop: {why}")
        else:
            lane_groups.append(tuple(members))
            forms.append(int(lane[0]))
            lane_users.append(users[signature])
            lane_reasons.append(f"{len(members)} runs in lanes")
    return BatchPlan(
        plans,
        tuple(alone),
        tuple(lane_groups),
        tuple(single),
        (*reasons, *lane_reasons),
        tuple(forms),
        tuple(lane_users),
    )


__all__ = [
    "FIXED_STEP",
    "LANE_PATHS",
    "LANE_POLICIES",
    "PATHS",
    "PLANT_SLOWER",
    "BatchPlan",
    "Plan",
    "check_reference_solver_support",
    "fixed_step",
    "lanes_refuse",
    "route",
    "route_batch",
]
