"""The host-controller path (engine/host.py): a Python controller sampled while RK4 runs.

The reference for "the same run" is the compiled sampled mode: a host controller whose
``step`` returns what a built-in controller's kernel returns (and advances that kernel's
state as the sampled mode does, ``z += control_dt z_dot``) must give the compiled sampled
run of that controller bit for bit, through every device of the engine (sensor noise,
delay, quantization, rate limits, saturation), with the same events, status, message and
step warnings.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import pytest

from jibsway.analysis.metrics import table2_row
from jibsway.cli import main
from jibsway.controllers import LQR, RASMC, Controller, HostController, HostRun
from jibsway.controllers.hosted import HostControlError
from jibsway.controllers.residual import ResidualController
from jibsway.engine import Status, simulate
from jibsway.engine.batch import run_many
from jibsway.errors import InputError
from jibsway.scenario import build

DEVICES = {
    "mode": "sampled",
    "control_dt": 0.01,
    "seed": 5,
    "actuator": {"T_max": 3.0, "Fx_max": 6.0, "T_rate": 40.0, "Fx_rate": 60.0},
    "sensor": {
        "delay": 0.003,
        "noise": {"alpha": 0.01, "x": 0.0005, "theta1": 0.02, "x_dot": 0.001},
        "quantization": {"alpha": 0.001, "x": 1e-5},
    },
}


class KernelStepper:
    """Runs a compiled controller's kernel from Python, as the sampled mode would."""

    def __init__(self, inner: Controller, log: list[float] | None = None) -> None:
        self.inner = inner
        self.log = log
        self.period = math.nan
        self.z = inner.init()
        self._sig = np.zeros(0)

    def reset(self, run: HostRun) -> None:
        self.period = run.period
        self.z = self.inner.init()

    def step(self, t: float, y: np.ndarray, ref: np.ndarray) -> np.ndarray:
        if self.log is not None:
            self.log.append(t)
        out = self.inner.evaluate(t, y, ref, self.z)
        self.z = self.z + self.period * out.state_dot  # the sampled mode's update
        self._sig = out.signals
        return out.u

    def signals(self) -> np.ndarray:
        return self._sig


@dataclass(frozen=True)
class KernelOnHost(HostController):
    """A built-in controller's kernel, run on the host path (kind id 10: a Python kind)."""

    kind = "kernel-on-host"
    kind_id = 10
    inner: Controller = field(default_factory=LQR)
    log: list[float] | None = field(default=None, compare=False)

    @property
    def signal_names(self) -> tuple[str, ...]:
        return self.inner.signal_names

    def fastest_rate(self) -> float:
        return self.inner.fastest_rate()

    def stepper(self) -> KernelStepper:
        return KernelStepper(self.inner, self.log)


def both(doc: dict[str, Any], inner: Controller) -> tuple[Any, Any, Any]:
    """The compiled sampled run of ``inner`` and the host run of its kernel."""
    sc = build({**doc, "mode": "sampled"})
    compiled = simulate(replace(sc.system, controller=inner), sc.options)
    host = simulate(replace(sc.system, controller=KernelOnHost(inner=inner)), sc.options)
    return sc, compiled, host


def assert_same_run(a, b) -> None:
    assert a.status is b.status and a.message == b.message
    np.testing.assert_array_equal(a.t, b.t)
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.u, b.u)
    np.testing.assert_array_equal(a.u_cmd, b.u_cmd)
    np.testing.assert_array_equal(a.signals, b.signals)
    assert a.events == b.events
    assert a.warnings == b.warnings


@pytest.mark.parametrize(
    ("inner", "control_dt"),
    [(LQR(gravity_feedforward=True), 0.01), (RASMC(phid=(0.5, 0.5, 0.5, 5.0, 5.0)), 0.001)],
    ids=["lqr-10ms", "rasmc-1ms"],
)
def test_host_path_equals_the_compiled_sampled_mode_bit_for_bit(inner, control_dt):
    _, compiled, host = both({**DEVICES, "duration": 4.0, "control_dt": control_dt}, inner)
    assert compiled.ok, compiled.message
    assert_same_run(compiled, host)
    assert host.host["control_period_s"] == pytest.approx(control_dt)
    assert host.host["samples"] == round(4.0 / control_dt) + 1  # t = 0 .. 4.0
    # the host path is not trivially the compiled one: its kernel holds no state
    assert host.z.shape[1] == 0 and compiled.z.shape[1] == len(inner.state_names)


def test_host_controller_is_called_at_every_sample_and_the_final_one():
    log: list[float] = []
    sc = build({"duration": 0.05, "control_dt": 0.01})
    r = simulate(replace(sc.system, controller=KernelOnHost(inner=LQR(), log=log)), sc.options)
    assert r.ok
    assert log == [0.0 + (10 * k) * 0.001 for k in range(6)]  # the compiled loop's times


def test_host_path_stops_on_events_as_the_compiled_path_does():
    doc = {
        **DEVICES,
        "duration": 6.0,
        "limits": {"x_max": 0.5},
        "events": {"trolley_range": "stop"},
    }
    _, compiled, host = both(doc, LQR(gravity_feedforward=True))
    assert compiled.status is Status.EVENT_STOP
    assert "trolley_range" in compiled.message
    assert_same_run(compiled, host)


def test_host_path_reports_the_same_step_warnings():
    # RASMC's reaching gain (280 1/s) at a 10 ms period is flagged, in both paths
    _, compiled, host = both({"duration": 0.5, "control_dt": 0.01}, RASMC())
    assert any("control_dt = 0.01 s is too large" in w for w in compiled.warnings)
    assert host.warnings == compiled.warnings


class Failing:
    """Returns a fixed command, then misbehaves from ``t_fail`` on."""

    def __init__(self, how: str, t_fail: float) -> None:
        self.how, self.t_fail = how, t_fail

    def reset(self, run: HostRun) -> None:
        pass

    def step(self, t: float, y: np.ndarray, ref: np.ndarray) -> Any:
        if t < self.t_fail - 1e-12:
            return [0.0, 0.0, -9.8]
        if self.how == "raise":
            raise ZeroDivisionError("division by zero in the user's law")
        if self.how == "own":
            raise HostControlError("the solver gave up")
        if self.how == "nan":
            return [0.0, math.nan, -9.8]
        return [1.0, 2.0]  # the wrong shape


@dataclass(frozen=True)
class FailingHost(HostController):
    kind = "failing"
    kind_id = 10
    how: str = "raise"
    t_fail: float = 0.5

    def stepper(self) -> Failing:
        return Failing(self.how, self.t_fail)


@pytest.mark.parametrize(
    ("how", "text"),
    [
        ("raise", "ZeroDivisionError: division by zero in the user's law"),
        ("own", "the solver gave up"),
        ("nan", "it must return 3 finite numbers"),
        ("shape", "it must return 3 finite numbers"),
    ],
)
def test_a_failing_host_controller_stops_the_run_with_a_status_and_the_time(how, text):
    sc = build({"duration": 2.0, "control_dt": 0.02})
    r = simulate(replace(sc.system, controller=FailingHost(how=how)), sc.options)
    assert r.status is Status.CONTROLLER_FAILED
    assert r.message.startswith("stopped at t = 0.5000 s: controller 'failing' failed: ")
    assert text in r.message
    assert r.t[-1] == pytest.approx(0.5)  # the trajectory is kept up to the failing sample
    assert np.all(np.isfinite(r.x))
    np.testing.assert_array_equal(r.u[-1], r.u[-2])  # its input: the previous command held


def test_host_controllers_cannot_use_dop853_or_be_a_residual_base():
    sc = build({"duration": 1.0})
    ctrl = KernelOnHost()
    with pytest.raises(InputError, match="dop853"):
        simulate(replace(sc.system, controller=ctrl), replace(sc.options, method="dop853"))
    with pytest.raises(InputError, match="runs in Python on the host"):
        ResidualController(base=ctrl)
    with pytest.raises(InputError, match="dop853"):
        build({"method": "dop853", "controller": {"kind": "mpc"}}, "d.toml")


def test_sweep_runs_host_controllers_alone_with_the_numpy_metrics():
    docs = [
        {"duration": 3.0, "controller": {"kind": "pd"}},
        {"duration": 3.0, "controller": {"kind": "lqr"}},
        {"duration": 3.0, "plant": {"m": 1.2}, "controller": {"kind": "pd"}},
    ]
    scs = [build(d) for d in docs]
    systems = [sc.system for sc in scs]
    systems[1] = replace(systems[1], controller=KernelOnHost(inner=systems[1].controller))
    outcomes = run_many(systems, [sc.options for sc in scs], table2_row)
    for system, sc, out in zip(systems, scs, outcomes, strict=True):
        r = simulate(system, sc.options)
        assert out.status is r.status and out.message == r.message
        assert out.t_end == r.t[-1] and out.warnings == r.warnings
        row = table2_row(r, system.reference)
        assert set(out.metrics) == set(row)
        if isinstance(system.controller, HostController):
            # the same numbers, bit for bit (NaN where an axis never settled)
            np.testing.assert_array_equal([out.metrics[k] for k in row], list(row.values()))
        else:  # the compiled metrics kernel sums in order, numpy pairwise: rounding only
            for k, v in row.items():
                assert out.metrics[k] == pytest.approx(v, rel=1e-9, abs=1e-12, nan_ok=True), k


@pytest.mark.slow
def test_cli_simulate_with_mpc_writes_its_period_and_solve_times(tmp_path):
    src = tmp_path / "s.toml"
    src.write_text('duration = 1.0\n[controller]\nkind = "mpc"\nperiod = 0.05\n')
    out = tmp_path / "run"
    assert main(["simulate", str(src), "--out", str(out), "-q", "--no-view"]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["status"] == "completed"
    host = metrics["host_controller"]
    assert host["control_period_s"] == pytest.approx(0.05) and host["samples"] == 21
    assert host["qp_solves"] == 21 and host["qp_solve_ms_median"] > 0
    ctrl = json.loads((out / "controller.json").read_text())
    assert ctrl["kind"] == "mpc" and ctrl["control_period_s"] == 0.05
    # the resolved scenario runs the same trajectory again, bit for bit
    again = tmp_path / "again"
    assert (
        main(
            [
                "simulate",
                str(out / "scenario.resolved.toml"),
                "--out",
                str(again),
                "-q",
                "--no-view",
            ]
        )
        == 0
    )
    assert (out / "trajectory.csv").read_bytes() == (again / "trajectory.csv").read_bytes()
