"""The plants with states of their own in the lanes (engine/lanes.py's plant stage): the
elastic rope (``[rope] model = "elastic"``) and the hook and sling (``[rigging]``) against
the single-run path: the same status, limits and stop, every metric within 1e-9
relative, and with a controller of the lane-by-lane kinds every state, input and plant
state sample equal to simulate's."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from test_lanes import _samples_are_simulates
from test_lanes_kinds import EFFECTS

from jibsway.engine import batch, lanes
from jibsway.engine.contract import make_model
from jibsway.engine.plan import PLANT_SLOWER, route_batch
from jibsway.engine.simulate import simulate
from jibsway.model.plants import PLANT_ELASTIC, PLANT_HOOK, PLANT_RIGID
from jibsway.scenario import load

FIG2 = Path(__file__).resolve().parents[1] / "scenarios" / "paper" / "fig2.toml"
REL = 1e-9  # the generic tolerance of tests/test_lanes_kinds.py

ELASTIC = ["rope.model='elastic'", "rope.damping_ratio=0.05"]
# fig2 at dt = 1 ms allows |lambda| dt <= 0.5 (model/rope.py): EA up to about 6e4 N on the
# 0.5 m rope with a 1 kg payload and drum; the draws stay below it
HOOK = ["rigging.hook_mass=0.3", "rigging.sling_length=0.25"]
# a payload swung out (the rope angles' 50 deg and 10 deg) that the trolley pushes towards,
# no friction: the rope goes slack and snatches (tests/test_rope.py's slack case, on fig2)
PUSH = (
    "disturbance.parts=[{dof='x', kind='sine', amplitude=40.0, frequency=3.3333333333333335,"
    " start=0.1, end=0.4}]"
)
SLACK = [
    "initial.theta1=50.0",
    "initial.theta2=10.0",
    "friction.enabled=false",
    "events.swing='off'",
    "rope.stiffness_EA=2e4",
    "rope.drum_mass=20.0",
    PUSH,
]


def _draws(sets: list[str], count: int, duration: float = 2.0, seed: int = 7) -> list:
    """``count`` fig2 runs that differ in payload mass, rope stiffness, friction and target."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(count):
        vary = [
            f"duration={duration}",
            f"plant.m={rng.uniform(0.7, 1.3):.6f}",
            f"rope.stiffness_EA={rng.uniform(1.5e4, 4e4):.1f}",
            f"rope.drum_mass={rng.uniform(1.0, 3.0):.4f}",
            f"friction.x.f1={rng.uniform(2.0, 6.0):.4f}",
            f"reference.x.target={0.6 + 0.05 * i}",
        ]
        out.append(load(FIG2, [*vary, *sets]))
    return out


def _compare(scs: list) -> list:
    """The batched engine with the lanes against it without, on every run of ``scs``
    (the lanes by ``policy="generic"``: ``"auto"`` keeps these plants off them, slower
    there, engine/plan.py's PLANT_SLOWER)."""
    systems = [s.system for s in scs]
    options = [s.options for s in scs]
    for s, o in zip(systems, options, strict=True):
        assert lanes.why_not(make_model(s, o), o.mode == "sampled") == ""
    lane = batch.run_many(systems, options, policy="generic")
    single = batch.run_many(systems, options, policy="never")
    for a, b in zip(lane, single, strict=True):
        assert a.engine == "lanes" and b.engine == "single"
        assert (a.status, a.events, a.message, a.t_end) == (b.status, b.events, b.message, b.t_end)
        for k, v in b.metrics.items():
            if math.isnan(v):
                assert math.isnan(a.metrics[k]), k
            else:
                assert a.metrics[k] == pytest.approx(v, rel=REL, abs=1e-12), k
    return lane


@pytest.mark.parametrize("kind", ["rasmc", "pd"])
def test_elastic_rope_runs_in_lanes_agree_with_single_runs(kind: str) -> None:
    """Three draws of payload, rope and friction (a padded block), with rasmc (lane by
    lane) and pd (its generated lane form)."""
    scs = _draws([*ELASTIC, f"controller.kind='{kind}'"], 3)
    out = _compare(scs)
    assert all(o.status.value == "completed" for o in out)


PLANT_EFFECTS = ("sampled", "noise", "force_wind", "turbulent_wind", "saturation")


@pytest.mark.parametrize("effect", PLANT_EFFECTS)
def test_elastic_rope_with_an_effect_in_lanes_agrees_with_single_runs(effect: str) -> None:
    """The effects the lanes add around the plant (tests/test_lanes_kinds.py's settings):
    the sampled controller, the sensor, the wind the plant's kernel takes as its loads."""
    _compare(_draws([*ELASTIC, *EFFECTS[effect]], 2, duration=1.5))


def test_buffers_on_the_elastic_rope_in_lanes_agree_with_single_runs() -> None:
    """Both end stops set to buffer inside the move (the draws' trolley passes 0.47 m by
    6 s, measured on the single path; fig2's rope reaches 1.0 m): the elastic rope's
    kernel adds them, the trolley's and the drum's."""
    buffers = [
        "events.trolley_range='buffer'",
        "events.rope_length='buffer'",
        "limits.x_max=0.4",
        "limits.l_max=0.9",
    ]
    out = _compare(_draws([*ELASTIC, *buffers], 2, duration=6.0))
    assert all("trolley_range" in o.events and "rope_length" in o.events for o in out)


def test_a_slack_rope_in_lanes_agrees_with_single_runs() -> None:
    scs = _draws([*ELASTIC, *SLACK], 2, duration=1.5)
    # the case is what it claims: on the single path the rope's tension reaches 0
    res = simulate(scs[0].system, scs[0].options)
    tension = res.column("rope_tension")
    assert (tension == 0.0).sum() > 10 and tension.max() > 0.0
    _compare(scs)


def test_elastic_lanes_are_simulate_to_the_bit() -> None:
    """rasmc (a lane-by-lane kind) on the elastic rope: the lanes' every sample of the state,
    the input and the rope's states is simulate's, taut and slack."""
    for sets in (ELASTIC, [*ELASTIC, *SLACK]):
        got = _samples_are_simulates(_draws(sets, 2, duration=1.0))
        assert all(g[2].shape[1] == 2 for g in got.values())


def test_a_payload_that_flies_over_stops_its_lane_as_its_single_run() -> None:
    """A torque on theta1 (no swing limit) swings two payloads up to the jib's height, the
    elastic rope's own range (checks.plant_status: above_jib), at their own times; a
    third, pushed less, completes beside them (measured on the single path: 20 N m stops
    at 0.809 s, 60 N m at 0.473 s)."""
    push = "disturbance.parts=[{{dof='theta1', kind='constant', value={v}, start=0.2}}]"
    sets = [*ELASTIC, "events.swing='off'", "rope.stiffness_EA=2e4", "rope.drum_mass=2.0"]
    scs = [load(FIG2, ["duration=1.5", *sets, push.format(v=v)]) for v in (20.0, 60.0, 0.2)]
    out = _compare(scs)
    assert [o.status.value for o in out] == ["payload_above_jib"] * 2 + ["completed"]
    assert out[0].t_end != out[1].t_end
    got = _samples_are_simulates(scs)
    assert [g[0].shape[0] for g in got.values()][:2] == [round(o.t_end / 1e-3) + 1 for o in out[:2]]


def test_hook_plant_runs_in_lanes_agree_with_single_runs() -> None:
    scs = [
        load(
            FIG2, ["duration=2.0", *HOOK, f"plant.m={0.8 + 0.2 * i}", f"initial.l={0.5 + 0.05 * i}"]
        )
        for i in range(3)
    ]
    out = _compare(scs)
    assert all(o.status.value == "completed" for o in out)


@pytest.mark.parametrize("effect", ["sampled", "force_wind", "turbulent_wind"])
def test_hook_plant_with_an_effect_in_lanes_agrees_with_single_runs(effect: str) -> None:
    scs = [
        load(FIG2, ["duration=1.5", *HOOK, f"plant.m={0.8 + 0.2 * i}", *EFFECTS[effect]])
        for i in range(2)
    ]
    _compare(scs)


def test_hook_lanes_are_simulate_to_the_bit() -> None:
    group = [
        load(FIG2, ["duration=1.0", *HOOK, f"rigging.sling_length={0.2 + 0.1 * i}"])
        for i in range(2)
    ]
    got = _samples_are_simulates(group)
    assert all(g[2].shape[1] == 4 for g in got.values())


def test_lanes_group_runs_by_plant_and_refuse_drive_trains_on_them() -> None:
    rigid = load(FIG2, ["duration=1.0"])
    elastic = _draws(ELASTIC, 1, duration=1.0)[0]
    hook = load(FIG2, ["duration=1.0", *HOOK])
    scs = [rigid, elastic, hook]
    models = [make_model(s.system, s.options) for s in scs]
    assert [lanes.lane_key(m)[-1] for m in models] == [PLANT_RIGID, PLANT_ELASTIC, PLANT_HOOK]
    systems, options = [s.system for s in scs], [s.options for s in scs]
    plan = route_batch(systems, options, models, policy="generic")
    assert sorted(plan.lanes) == [(0,), (1,), (2,)]  # three groups: one plant each
    auto = route_batch(systems, options, models)  # the cost rule: the plants single
    assert auto.lanes == ((0,),) and sorted(auto.single) == [(1,), (2,)]
    assert all(PLANT_SLOWER in r for r in auto.reasons if "single-run loop" in r)
    driven = load(
        FIG2,
        [
            "duration=1.0",
            *ELASTIC,
            "rope.stiffness_EA=2e4",
            "rope.drum_mass=1.0",
            "drives.l.rotor_inertia=1.0",
        ],
    )
    why = lanes.why_not(make_model(driven.system, driven.options), False)
    assert "drive train" in why
    plan = route_batch(
        [driven.system], [driven.options], [make_model(driven.system, driven.options)]
    )
    assert plan.single == ((0,),) and why in plan.reasons[0]


def check_exact_plant_lanes_are_the_scalar_kernel_to_the_bit() -> None:
    """With the C library in the lanes (tests/lanes_exact.py), pd's generated lane form on
    the elastic rope (taut and slack) and on the hook plant: every sample of the state, the
    input and the plant's states is simulate's."""
    pd = "controller.kind='pd'"
    _samples_are_simulates(_draws([*ELASTIC, pd], 2, duration=1.0))
    _samples_are_simulates(_draws([*ELASTIC, *SLACK, pd], 2, duration=1.0))
    hook = [load(FIG2, ["duration=1.0", *HOOK, pd, f"plant.m={0.8 + 0.2 * i}"]) for i in range(2)]
    _samples_are_simulates(hook)
