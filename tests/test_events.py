"""Physical limits as named events: slack rope, rope and trolley limits, swing, divergence."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from jibsway.controllers import NoController, ReplayController
from jibsway.engine import CraneSystem, SimulationOptions, Status, simulate
from jibsway.engine.events import Limits
from jibsway.model.disturbance import Disturbance, DisturbancePart
from jibsway.model.friction import Friction

WARN = ("warn",) * 5


def replay(tmp_path: Path, T: float, Fx: float, Fl: float) -> ReplayController:
    path = tmp_path / "r.csv"
    path.write_text(f"t,T,Fx,Fl\n0,{T},{Fx},{Fl}\n")
    return ReplayController(file=str(path))


def names(result) -> list[str]:
    return [e.name for e in result.events]


def test_the_paper_task_crosses_no_limit():
    result = simulate(CraneSystem())
    assert result.ok and result.events == ()


def test_slack_rope_is_when_the_hoist_pushes(tmp_path):
    """Fl > 0 pushes the payload down: a rope cannot do that."""
    system = CraneSystem(
        controller=replay(tmp_path, 0.0, 0.0, 3.0),
        friction=Friction(enabled=False),
        limits=Limits(actions=WARN),
    )
    result = simulate(system, SimulationOptions(duration=0.05))
    (ev,) = [e for e in result.events if e.name == "slack_rope"]
    assert ev.time == 0.0 and ev.value == pytest.approx(-3.0) and ev.steps == 51  # samples 0-50
    held = simulate(
        CraneSystem(controller=replay(tmp_path, 0.0, 0.0, -9.8)), SimulationOptions(duration=0.05)
    )
    assert "slack_rope" not in names(held)


def test_rope_limit_warns_with_the_crossing_time_and_can_stop():
    """Free fall from l = 0.5 m reaches l_max = 2 m at t = sqrt(2 * 1.5 / g)."""
    free = CraneSystem(controller=NoController(), friction=Friction(enabled=False))
    result = simulate(free, SimulationOptions(duration=1.0))
    (ev,) = result.events
    assert ev.name == "rope_length" and ev.action == "warn"
    assert ev.time == pytest.approx(math.sqrt(2 * 1.5 / 9.8), abs=1.5e-3)
    assert result.ok and result.t[-1] == 1.0
    stop = CraneSystem(
        controller=NoController(),
        friction=Friction(enabled=False),
        limits=Limits(actions=("warn", "stop", "warn", "warn", "stop")),
    )
    stopped = simulate(stop, SimulationOptions(duration=1.0))
    assert stopped.status is Status.EVENT_STOP and "rope_length" in stopped.message
    assert stopped.t[-1] == pytest.approx(ev.time) and stopped.x[-1, 2] > 2.0


def test_trolley_range_and_swing_and_divergence(tmp_path):
    push = CraneSystem(  # the swing passes 30 deg first: warn, to see the trolley leave
        controller=replay(tmp_path, 0.0, 20.0, -9.8),
        friction=Friction(enabled=False),
        limits=Limits(actions=("stop", "warn", "warn", "warn", "stop")),
    )
    result = simulate(push, SimulationOptions(duration=2.0))
    assert "trolley_range" in names(result)
    ev = next(e for e in result.events if e.name == "trolley_range")
    assert ev.value > 1.5 and result.x[round(ev.time / 1e-3) - 1, 1] <= 1.5

    gust = Disturbance(
        (DisturbancePart(dof="theta2", kind="step", amplitude=2.0, start=1.0, end=1.5),)
    )
    swing = simulate(
        CraneSystem(disturbance=gust, limits=Limits(swing_warn=math.radians(10))),
        SimulationOptions(duration=3.0),
    )
    ev = next(e for e in swing.events if e.name == "swing")
    assert ev.value > math.radians(10) and ev.time > 1.0

    blow = Disturbance((DisturbancePart(dof="x", kind="step", amplitude=1e6, start=0.5),))
    gone = simulate(CraneSystem(disturbance=blow), SimulationOptions(duration=2.0))
    assert gone.status is Status.EVENT_STOP and "diverged" in gone.message
    assert np.all(np.isfinite(gone.x)) and gone.t[-1] < 0.6


def test_reference_solver_reports_the_same_events():
    free = CraneSystem(controller=NoController(), friction=Friction(enabled=False))
    rk = simulate(free, SimulationOptions(duration=1.0))
    ref = simulate(free, SimulationOptions(duration=1.0, method="dop853"))
    assert names(rk) == names(ref) and rk.events[0].time == ref.events[0].time


def test_limits_are_validated():
    from jibsway.errors import InputError
    from jibsway.scenario import build

    with pytest.raises(InputError, match=r"limits\.l_max: must be > l_min"):
        build({"limits": {"l_min": 1.0, "l_max": 0.5}}, "s.toml")
    with pytest.raises(InputError, match=r'events\.swing: must be one of "off", "warn", "stop"'):
        build({"events": {"swing": "explode"}}, "s.toml")
    quiet = build(
        {
            "events": {
                k: "off"
                for k in ("slack_rope", "rope_length", "trolley_range", "swing", "diverged")
            },
            "controller": {"kind": "none"},
            "duration": 1.0,
        }
    )
    assert simulate(quiet.system, quiet.options).events == ()


def test_step_check_warns_when_the_step_cannot_follow_the_fastest_dynamics():
    from jibsway.controllers import RASMC

    assert simulate(CraneSystem(), SimulationOptions(duration=0.1)).warnings == ()
    coarse = simulate(CraneSystem(), SimulationOptions(duration=0.1, dt=0.01))
    assert any("friction l" in w and "dt = 0.01 s" in w for w in coarse.warnings)
    sampled = simulate(
        CraneSystem(controller=RASMC()),
        SimulationOptions(duration=0.1, mode="sampled", control_dt=0.01),
    )
    (w,) = sampled.warnings
    assert "control_dt = 0.01 s" in w and "rate 280" in w
    # and the warning is right: at 10 ms the published RASMC does not survive the task
    run = simulate(
        CraneSystem(controller=RASMC()),
        SimulationOptions(duration=15.0, mode="sampled", control_dt=0.01),
    )
    assert not run.ok
