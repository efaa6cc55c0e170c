"""Engine behaviour: hold semantics, sampling, devices, stop events, determinism."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from jibsway.controllers import PDController, ReplayController
from jibsway.engine import CraneSystem, SimulationOptions, Status, simulate
from jibsway.model.devices import Actuator, Sensor
from jibsway.model.disturbance import Disturbance, DisturbancePart
from jibsway.model.friction import Friction
from jibsway.model.state import CraneState


def write_replay(path: Path, rows: list[tuple[float, float, float, float]]) -> Path:
    path.write_text("t,T,Fx,Fl\n" + "".join(f"{a},{b},{c},{d}\n" for a, b, c, d in rows))
    return path


@pytest.fixture
def step_replay(tmp_path: Path) -> ReplayController:
    rows = [
        (0.0, 0.0, 0.0, -9.8),
        (0.5, 1.5, 0.0, -9.8),
        (0.75, 1.5, -2.0, -9.8),
        (1.2, 0.0, 0.0, -9.8),
    ]
    return ReplayController(file=str(write_replay(tmp_path / "r.csv", rows)))


def test_replay_step_takes_effect_at_its_own_time(step_replay):
    result = simulate(CraneSystem(controller=step_replay), SimulationOptions(duration=2.0))
    t, T, Fx = result.t, result.u[:, 0], result.u[:, 1]
    k_t = round(0.5 / 1e-3)
    assert T[k_t - 1] == 0.0 and T[k_t] == 1.5
    k_f = round(0.75 / 1e-3)
    assert Fx[k_f - 1] == 0.0 and Fx[k_f] == -2.0
    assert np.all(T[(t >= 1.2 - 1e-12)] == 0.0)
    # the jib is pushed from t = 0.5 s on, not one stage earlier: at rest up to that sample
    alpha_dot = result.x[:, 5]
    assert np.all(alpha_dot[: k_t + 1] == 0.0) and alpha_dot[k_t + 1] > 0.0


def test_replay_zoh_is_exact_against_the_piecewise_reference_solver(step_replay):
    system = CraneSystem(controller=step_replay)
    rk = simulate(system, SimulationOptions(duration=2.0, dt=1e-3))
    ref = simulate(system, SimulationOptions(duration=2.0, dt=1e-3, method="dop853", rtol=1e-11))
    # RK4 error at 1 ms is ~1e-10 here; an input applied one step late would be ~1e-4
    assert np.abs(rk.x - ref.x).max() < 1e-8


def test_replay_before_first_row_is_zero_and_last_row_holds(tmp_path):
    ctrl = ReplayController(file=str(write_replay(tmp_path / "r.csv", [(0.3, 1.0, 2.0, -3.0)])))
    result = simulate(CraneSystem(controller=ctrl), SimulationOptions(duration=1.0))
    assert np.all(result.u[result.t < 0.3 - 1e-9] == 0.0)
    assert np.all(result.u[result.t >= 0.3 - 1e-9] == [1.0, 2.0, -3.0])


def test_sampled_mode_holds_the_input_between_samples():
    opts = SimulationOptions(duration=3.0, dt=1e-3, control_dt=0.02, mode="sampled")
    result = simulate(CraneSystem(), opts)
    u = result.u[:-1].reshape(-1, 20, 3)
    assert np.all(u == u[:, :1, :])
    assert np.any(np.diff(u[:, 0, :], axis=0) != 0)


def test_sampled_mode_converges_to_continuous_as_control_dt_shrinks():
    cont = simulate(CraneSystem(), SimulationOptions(duration=6.0))
    errs = []
    for cdt in (0.04, 0.01):
        s = simulate(CraneSystem(), SimulationOptions(duration=6.0, control_dt=cdt, mode="sampled"))
        errs.append(np.abs(s.x - cont.x).max())
    assert errs[1] < errs[0] / 2


def test_measurement_delay_feeds_the_controller_the_old_state():
    delay = 0.05
    steps = round(delay / 1e-3)
    system = CraneSystem(sensor=Sensor(delay_steps=steps))
    result = simulate(system, SimulationOptions(duration=2.0))
    ctrl = system.controller
    ref = system.reference.evaluate(result.t)
    for k in (100, 700, 1500):
        out = ctrl.evaluate(result.t[k], result.x[k - steps], ref[k], np.zeros(0))
        np.testing.assert_array_equal(result.u[k], out.u)


def test_saturation_bounds_the_applied_input_and_logs_the_command():
    system = CraneSystem(actuator=Actuator(max_abs=(0.5, 0.5, 20.0)))
    result = simulate(system, SimulationOptions(duration=6.0))
    assert np.abs(result.u[:, :2]).max() <= 0.5
    assert np.abs(result.u_cmd[:, :2]).max() > 0.6
    assert "T_cmd" in result.columns()


def test_rate_limit_bounds_the_slope_of_the_applied_input():
    rate = 2.0
    system = CraneSystem(actuator=Actuator(max_rate=(rate, rate, math.inf)))
    result = simulate(system, SimulationOptions(duration=6.0))
    slope = np.abs(np.diff(result.u[:, :2], axis=0)) / 1e-3
    assert slope.max() <= rate * (1 + 1e-9)
    free = simulate(CraneSystem(), SimulationOptions(duration=6.0))
    assert (np.abs(np.diff(free.u[:, :2], axis=0)) / 1e-3).max() > rate


def test_sensor_noise_is_seeded_and_reproducible():
    def run(seed: int):
        sensor = Sensor(noise_std=(1e-3,) * 5 + (1e-2,) * 5, seed=seed)
        return simulate(CraneSystem(sensor=sensor), SimulationOptions(duration=2.0))

    a, b, c = run(1), run(1), run(2)
    assert np.array_equal(a.x, b.x) and np.array_equal(a.u, b.u)
    assert not np.array_equal(a.u, c.u)


def test_same_system_gives_bit_identical_runs_and_chunking_does_not_matter():
    dist = Disturbance((DisturbancePart(dof="x", kind="noise", rms=0.3, seed=5),))
    system = CraneSystem(disturbance=dist)
    a = simulate(system)
    b = simulate(system)
    seen = []
    c = simulate(system, progress=lambda done, total: seen.append(done))
    for other in (b, c):
        assert np.array_equal(a.x, other.x)
        assert np.array_equal(a.u, other.u)
        assert np.array_equal(a.signals, other.signals)


def test_rope_length_leaving_the_domain_stops_the_run(tmp_path):
    ctrl = ReplayController(file=str(write_replay(tmp_path / "r.csv", [(0.0, 0.0, 0.0, -40.0)])))
    result = simulate(CraneSystem(controller=ctrl), SimulationOptions(duration=5.0))
    assert result.status is Status.ROPE_LENGTH
    assert "rope length" in result.message
    # the message names the time of the step that left the domain: the sample after the last kept
    assert f"t = {result.t[-1] + 1e-3:.4f} s" in result.message
    assert np.all(result.x[:, 2] > 0) and np.all(np.isfinite(result.x))
    assert result.t[-1] < 0.3


def test_swing_reaching_89_deg_stops_the_run():
    from jibsway.engine.events import Limits

    dist = Disturbance((DisturbancePart(dof="theta2", kind="constant", value=30.0),))
    quiet = Limits(actions=("off",) * 5)  # the model's own domain, not a configured limit
    result = simulate(CraneSystem(disturbance=dist, limits=quiet), SimulationOptions(duration=5.0))
    assert result.status is Status.SWING_LIMIT
    assert "theta2" in result.message
    assert np.abs(np.degrees(result.x[:, 4])).max() < 89.0


def test_non_finite_state_stops_the_run_with_the_quantity_named():
    dist = Disturbance((DisturbancePart(dof="x", kind="step", amplitude=1e308, start=0.5),))
    system = CraneSystem(disturbance=dist, friction=Friction(enabled=False))
    result = simulate(system, SimulationOptions(duration=2.0))
    assert result.status is Status.NONFINITE
    assert "t = 0.50" in result.message and "non-finite" in result.message
    assert np.all(np.isfinite(result.x))
    assert result.t[-1] == pytest.approx(0.5)


def test_dop853_stops_on_the_same_events(tmp_path):
    ctrl = ReplayController(file=str(write_replay(tmp_path / "r.csv", [(0.0, 0.0, 0.0, -40.0)])))
    system = CraneSystem(controller=ctrl)
    ref = simulate(system, SimulationOptions(duration=5.0, method="dop853"))
    rk = simulate(system, SimulationOptions(duration=5.0))
    assert ref.status is rk.status is Status.ROPE_LENGTH
    assert ref.t[-1] == rk.t[-1]  # both keep the samples up to the last one inside the domain
    assert np.abs(ref.x - rk.x).max() < 1e-5  # the rope is nearly slack: fast dynamics


def test_disturbance_edge_at_a_decimal_time_acts_from_that_sample_on():
    """9 * 0.001 is 0.009000000000000001: the edge must still be on the grid, not an ulp off."""
    from jibsway.controllers import NoController
    from jibsway.model.disturbance import disturbance_eval

    step = DisturbancePart(dof="x", kind="step", amplitude=10.0, start=0.009)
    system = CraneSystem(
        controller=NoController(),
        friction=Friction(enabled=False),
        disturbance=Disturbance((step,)),
    )
    result = simulate(system, SimulationOptions(duration=0.05))
    x_dot = result.x[:, 6]
    assert np.all(x_dot[:10] == 0.0) and x_dot[10] > 0.0
    parts, comps = Disturbance((step,)).tables()
    out = np.empty(5)
    disturbance_eval(9 * 1e-3, parts, comps, out, True)  # the limit from below: not yet
    assert out[1] == 0.0
    disturbance_eval(9 * 1e-3, parts, comps, out, False)  # from above: on
    assert out[1] == 10.0


def test_disturbance_with_the_noise_sums_given_is_disturbance_eval_to_the_bit():
    """The lanes sum the noise of all their runs together and hand each run its noise
    parts' values: summed in the same order with the sines libm gives (what the exact lane
    build uses), the disturbance is disturbance_eval's to the bit, at the nodes and left
    limits an RK4 step asks for, noise windows and other parts included."""
    from jibsway.model.disturbance import D_NOISE, disturbance_eval, disturbance_sum

    dist = Disturbance(
        (
            DisturbancePart(dof="theta1", kind="noise", rms=0.1, seed=9),
            DisturbancePart(dof="x", kind="sine", amplitude=2.0, frequency=0.4),
            DisturbancePart(dof="theta1", kind="noise", rms=0.05, start=1.0, seed=4),
            DisturbancePart(dof="alpha", kind="step", amplitude=0.7, start=1.0),
        )
    )
    tab, comps = dist.tables()
    rng = np.random.default_rng(5)
    sums = np.zeros((tab.shape[0], 3))[:, 1:2]  # a strided view, as the lanes pass one
    for t in np.concatenate([[0.0, 1.0], rng.uniform(0.0, 15.0, 300)]):
        for j in np.flatnonzero(tab[:, 1] == D_NOISE):
            v = 0.0
            for k in range(int(tab[j, 4]), int(tab[j, 4] + tab[j, 5])):
                v += comps[k, 0] * math.sin(comps[k, 1] * t + comps[k, 2])
            sums[j, 0] = v
        for left in (False, True):
            want, got = np.empty(5), np.empty(5)
            disturbance_eval(t, tab, comps, want, left)
            disturbance_sum(t, tab, comps, sums, True, got, left)
            assert np.array_equal(got, want), (t, left)
            assert t < 1e-12 or (want[3] != 0.0 and want[1] != 0.0)  # noise and sine on
        if t > 0.0:  # wrong sums: the noise changes (it reads them), the sine part not
            sums[:, 0] += 1.0
            disturbance_sum(t, tab, comps, sums, True, got, True)
            assert got[3] != want[3] and got[1] == want[1]


def test_rk4_matches_dop853_with_steps_pulses_and_sines():
    parts = (
        DisturbancePart(dof="alpha", kind="step", amplitude=0.8, start=0.7, end=1.9),
        DisturbancePart(dof="x", kind="pulse", amplitude=1.0, period=0.6, width=0.13, start=0.2),
        DisturbancePart(dof="l", kind="sine", amplitude=0.5, frequency=0.9, start=0.31),
    )
    system = CraneSystem(disturbance=Disturbance(parts))
    rk = simulate(system, SimulationOptions(duration=3.0))
    ref = simulate(system, SimulationOptions(duration=3.0, method="dop853", rtol=1e-11, atol=1e-13))
    assert rk.ok and ref.ok
    assert np.abs(rk.x - ref.x).max() < 1e-8


def test_controller_interface_is_pure():
    ctrl = PDController()
    y = CraneState(x=0.5).to_array()
    ref = np.zeros(9)
    ref[:3] = [0.3, 0.4, 0.5]
    state = ctrl.init()
    u1, s1 = ctrl.step(0.0, y, ref, state, 0.01)
    u2, s2 = ctrl.step(0.0, y, ref, state, 0.01)
    assert np.array_equal(u1, u2) and np.array_equal(s1, s2)
    e = y[:3] - ref[:3]
    expected = -np.array(ctrl.kp) * e
    expected[2] -= ctrl.nominal.m * ctrl.nominal.g
    np.testing.assert_allclose(u1, expected)
    with pytest.raises(AttributeError):
        ctrl.kp = (1.0, 1.0, 1.0)  # type: ignore[misc]
