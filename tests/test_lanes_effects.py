"""End-stop buffers and drive trains in the lanes (engine/lanes.py's generic path, its
per-lane loads and drive steps) against the single-run path: 1e-9 relative on every metric
and the final states, the same events (first time, value, count) and status; a block that
mixes buffered and unbuffered runs; the router keeps buffered and driven runs in groups of
their own; drive trains in force mode and in speed mode (speed loops, ramps, brakes).

In the exact build the lanes repeat the single path to the bit; that build is a process of
its own (tests/lanes_exact.py says why), not run by the suite:

    JIBSWAY_LANES_EXACT=1 python tests/test_lanes_effects.py
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

from test_lanes_kinds import _runs

from jibsway.analysis.metrics import table2_row
from jibsway.engine import batch, lanes, simulate
from jibsway.engine.contract import make_model
from jibsway.engine.events import EVENTS
from jibsway.engine.plan import route_batch
from jibsway.scenario import load

# the lanes' bound against the single path; measured here (2026-12-25): at most 1.3e-13
# relative on the metrics and 1.1e-14 on the final states (the buffered rasmc group), 5e-16
# with drive trains (vmath's sin, cos, tanh against the C library's)
REL = 1e-9
ABS = 1e-12  # for a value that is 0 on one path: metrics in SI units, states in m and rad
# fig2's task (x 0.3 -> 0.6.. m, l 0.5.. -> 1.0 m) with the trolley's and the rope's far
# limits inside it, both buffers: within the first 3 s the trolley runs into its buffer at
# 0.31 m and the payload, lowered towards 1.0 m, into the rope's at 0.75 m
X_MAX = 0.31
L_MAX = 0.75
BUFFERS = [
    "events.trolley_range='buffer'",
    "events.rope_length='buffer'",
    f"limits.x_max={X_MAX}",
    f"limits.l_max={L_MAX}",
]
DURATION = 3.0
# force-mode drive trains on fig2's slew and trolley (motor inertia, gear, efficiency,
# torque limit), and on the hoist as well
FORCE_DRIVES = [
    "drives.alpha.rotor_inertia=2e-4",
    "drives.alpha.gear_ratio=20.0",
    "drives.alpha.efficiency=0.85",
    "drives.alpha.torque_max=0.2",
    "drives.x.rotor_inertia=1e-5",
    "drives.x.gear_ratio=10.0",
    "drives.x.radius=0.02",
    "drives.x.efficiency=0.9",
]
HOIST_DRIVE = ["drives.l.rotor_inertia=1e-5", "drives.l.gear_ratio=10.0", "drives.l.radius=0.02"]


def _batch_agrees(scs: list) -> list:
    """The batched engine in lanes against :func:`simulate` on every run: engine, status,
    events and every metric; returns the single runs."""
    systems = [s.system for s in scs]
    options = [s.options for s in scs]
    out = batch.run_many(systems, options)
    alone = [simulate(s, o) for s, o in zip(systems, options, strict=True)]
    for o, r, sc in zip(out, alone, scs, strict=True):
        assert o.engine == "lanes"
        assert (o.status, o.events) == (r.status, tuple(e.name for e in r.events))
        assert o.t_end == pytest.approx(float(r.t[-1]), abs=1e-12)
        row = table2_row(r, sc.system.reference)
        bad = {k: (o.metrics[k], v) for k, v in row.items() if not _close(o.metrics[k], v)}
        assert bad == {}
    return alone


def _group(scs: list) -> tuple[lanes.GroupOutcome, dict[int, np.ndarray]]:
    """:func:`lanes.run_group` on ``scs`` in one group (the generic path), with each run's
    last state."""
    finals: dict[int, np.ndarray] = {}

    def keep(run: int, last: int, x: np.ndarray, u: np.ndarray) -> None:
        finals[run] = x[last].copy()

    opt = scs[0].options
    out = lanes.run_group(
        [make_model(s.system, s.options) for s in scs],
        np.stack([s.system.limits.table() for s in scs]),
        opt.n_steps,
        opt.dt,
        opt.theta2_limit,
        finish=keep,
        form=lanes.CTL_GENERIC,
    )
    return out, finals


def _agree(scs: list) -> list:
    """Each run of ``scs`` in one lane group against :func:`simulate`: status, stop, every
    event's record, the final state and every metric; returns the single runs."""
    out, finals = _group(scs)
    alone = [simulate(s.system, s.options) for s in scs]
    for i, r in enumerate(alone):
        assert out.last[i] == r.x.shape[0] - 1
        records = {e.name: (e.time, e.value, e.steps) for e in r.events}
        names = [name for j, name in enumerate(EVENTS) if out.ev_rec[i, j, 2] > 0]
        assert sorted(names) == sorted(records)
        for j, name in enumerate(EVENTS):
            if name in records:
                t, v, steps = records[name]
                assert out.ev_rec[i, j, 0] == pytest.approx(t, abs=1e-12)
                assert out.ev_rec[i, j, 1] == pytest.approx(v, rel=REL, abs=ABS)
                assert out.ev_rec[i, j, 2] == steps
        np.testing.assert_allclose(finals[i], r.x[-1], rtol=REL, atol=ABS)
    return alone


def _close(a: float, b: float) -> bool:
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    return a == pytest.approx(b, rel=REL, abs=ABS)


def test_a_buffered_block_agrees_with_single_runs_on_every_metric() -> None:
    """Both buffers hit in every run (the event recorded, the run completed); the batched
    engine runs them in lanes, with the single path's metrics."""
    scs = _runs(["controller.kind='rasmc'", *BUFFERS], 3, DURATION)
    alone = _agree(scs)
    for r in alone:
        assert r.status.value == "completed"
        assert {"trolley_range", "rope_length"} <= {e.name for e in r.events}
        assert all(e.action == "buffer" for e in r.events)
        # the buffers held the coordinates near their limits: past them by their stroke
        # (rasmc pushing into them; 0.3 mm and 3 cm measured at l_max = 0.8 m), far short
        # of where the move goes (0.6 m, 1.0 m)
        assert X_MAX < r.x[:, 1].max() < X_MAX + 0.05
        assert L_MAX < r.x[:, 2].max() < L_MAX + 0.1
    systems = [s.system for s in scs]
    options = [s.options for s in scs]
    out = batch.run_many(systems, options)
    for o, r, sc in zip(out, alone, scs, strict=True):
        assert o.engine == "lanes"
        assert (o.status, o.events) == (r.status, tuple(e.name for e in r.events))
        row = table2_row(r, sc.system.reference)
        bad = {k: (o.metrics[k], v) for k, v in row.items() if not _close(o.metrics[k], v)}
        assert bad == {}


def test_a_block_mixing_buffered_and_unbuffered_runs() -> None:
    """Unbuffered lanes next to buffered ones (the trolley's buffer only, the rope's only,
    none; a padded block) each give their own single run's numbers, and the unbuffered run
    passes its limits as a warning."""
    sets = [
        ["events.trolley_range='buffer'", f"limits.x_max={X_MAX}"],
        ["events.rope_length='buffer'", f"limits.l_max={L_MAX}"],
        [f"limits.x_max={X_MAX}", f"limits.l_max={L_MAX}"],
    ]
    scs = [_runs(["controller.kind='pd'", *s], 3, DURATION)[i] for i, s in enumerate(sets)]
    alone = _agree(scs)
    actions = [{e.name: e.action for e in r.events} for r in alone]
    assert actions[0]["trolley_range"] == "buffer"
    assert actions[1]["rope_length"] == "buffer"
    assert actions[2]["trolley_range"] == "warn"
    # the buffer stopped the trolley; the unbuffered trolley ran on past the same limit
    # (pd: at 0.40 m at 3 s)
    assert alone[0].x[:, 1].max() < X_MAX + 0.02 < alone[2].x[:, 1].max()


def test_the_router_keeps_buffered_and_unbuffered_runs_apart() -> None:
    buffered = _runs(["controller.kind='pd'", *BUFFERS], 2, 0.5)
    plain = _runs(["controller.kind='pd'"], 2, 0.5)
    scs = [buffered[0], plain[0], buffered[1], plain[1]]
    systems = [s.system for s in scs]
    options = [s.options for s in scs]
    models = [make_model(s, o) for s, o in zip(systems, options, strict=True)]
    assert all(lanes.why_not(m, False) == "" for m in models)
    plan = route_batch(systems, options, models)
    assert sorted(plan.lanes) == [(0, 2), (1, 3)] and plan.alone == ()
    driven = _runs(["controller.kind='pd'", *FORCE_DRIVES], 1, 0.5)[0]
    mixed = route_batch(
        [*systems, driven.system],
        [*options, driven.options],
        [*models, make_model(driven.system, driven.options)],
    )
    assert sorted(mixed.lanes) == [(0, 2), (1, 3), (4,)]
    # the buffered group takes the generic path, the plain one pd's SIMD form
    forms = dict(zip(plan.lanes, plan.lane_forms, strict=True))
    assert forms[(0, 2)] == lanes.CTL_GENERIC and forms[(1, 3)] == lanes.CTL_PD


def check_exact_buffers_and_drives_in_lanes_are_the_single_path_to_the_bit() -> None:
    """With the C library in the lanes: every state and input sample of a buffered group
    (both buffers, and mixed with an unbuffered run) and of a group with force-mode drive
    trains equals simulate's; the metrics of the speed-mode group (with a hoist train: no
    trajectory from the lanes) equal the single-run loop's."""
    assert lanes.EXACT, "set JIBSWAY_LANES_EXACT=1"
    groups = [
        _runs(["controller.kind='rasmc'", *BUFFERS], 2, DURATION),
        [
            _runs(["controller.kind='pd'", *BUFFERS], 2, DURATION)[0],
            _runs(["controller.kind='pd'"], 2, DURATION)[1],
        ],
        _runs(["controller.kind='pd'", *FORCE_DRIVES], 2, DURATION),
    ]
    for scs in groups:
        got: dict[int, tuple[np.ndarray, np.ndarray]] = {}

        def keep(r: int, last: int, x: np.ndarray, u: np.ndarray) -> None:
            got[r] = (x.copy(), u.copy())  # noqa: B023

        opt = scs[0].options
        out = lanes.run_group(
            [make_model(s.system, s.options) for s in scs],
            np.stack([s.system.limits.table() for s in scs]),
            opt.n_steps,
            opt.dt,
            opt.theta2_limit,
            keep,
            lanes.CTL_GENERIC,
        )
        for r, sc in enumerate(scs):
            res = simulate(sc.system, sc.options)
            np.testing.assert_array_equal(got[r][0], res.x)
            np.testing.assert_array_equal(got[r][1], res.u)
            rec = {e.name: (e.time, e.value, e.steps) for e in res.events}
            for j, name in enumerate(EVENTS):
                if name in rec:
                    assert tuple(out.ev_rec[r, j]) == rec[name]
    scs = _operator_runs()
    systems = [s.system for s in scs]
    options = [s.options for s in scs]
    laned = batch.run_many(systems, options)
    own = batch.run_many(systems, options, policy="never")
    for a, b in zip(laned, own, strict=True):
        assert a.engine == "lanes" and b.engine == "single" and a.status is b.status
        bits = [np.float64(v).tobytes() for v in b.metrics.values()]
        assert [np.float64(a.metrics[k]).tobytes() for k in b.metrics] == bits


def test_force_mode_drive_trains_in_lanes_agree_with_single_runs() -> None:
    """Slew and trolley trains: the final states and events through the lane group, the
    metrics through the batched engine; a hoist train next: metrics and events (its
    trajectory the lanes refuse to hand out: they do not log the hoist side's force)."""
    scs = _runs(["controller.kind='pd'", *FORCE_DRIVES], 3, DURATION)
    alone = _agree(scs)
    assert all(r.status.value == "completed" for r in alone)
    _batch_agrees(scs)
    hoisted = _runs(["controller.kind='pd'", *FORCE_DRIVES, *HOIST_DRIVE], 2, DURATION)
    for r in _batch_agrees(hoisted):
        assert r.status.value == "completed"
    with pytest.raises(ValueError, match="hoist side"):
        _group(hoisted)


def _operator_runs(extra: tuple[str, ...] = ()) -> list:
    """scenarios/operator/operator.toml's move, 3 s, three payloads and operator speeds."""
    return [
        load(
            "operator/operator",
            [
                *extra,
                f"duration={DURATION}",
                f"plant.m={0.8 + 0.2 * i}",
                f"reference.x={{ operator = {{ speed = {0.15 + 0.03 * i}, t_start = 0.3, "
                "hold = 1.0 } }",
            ],
        )
        for i in range(3)
    ]


def test_speed_mode_drive_trains_in_lanes_agree_with_single_runs() -> None:
    """The operator's joystick move on speed-controlled drives (scenarios/operator: PI
    speed loops, torque limits, ramps, the hoist on its brake), payloads and pushes that
    differ: metrics and events as the single runs'."""
    scs = _operator_runs()
    models = [make_model(s.system, s.options) for s in scs]
    assert all(lanes.why_not(m, False) == "" for m in models)
    alone = _batch_agrees(scs)
    # the speed loops moved the trolley, each at its operator's speed
    moved = [float(r.x[-1, 1] - r.x[0, 1]) for r in alone]
    assert all(m > 0.05 for m in moved) and moved[0] < moved[1] < moved[2]
    # sampled every 10 ms: the held input through the drives at each stage
    sampled = _batch_agrees(_operator_runs(("mode='sampled'", "control_dt=0.01")))
    assert all(r.status.value == "completed" for r in sampled)
    # runs stopped by a limit: the last sample's input is the single path's final one (a
    # speed loop's second step there)
    stopped = _batch_agrees(_operator_runs(("events.trolley_range='stop'", "limits.x_max=0.34")))
    assert all(r.status.value == "stopped_by_event" for r in stopped)


if __name__ == "__main__":
    check_exact_buffers_and_drives_in_lanes_are_the_single_path_to_the_bit()
    print("exact-effects ok", flush=True)
