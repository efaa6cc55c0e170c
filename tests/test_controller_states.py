"""Controllers with internal states (RASMC: 17) through every engine path."""

from __future__ import annotations

import numpy as np
import pytest

from jibsway.controllers import RASMC
from jibsway.engine import CraneSystem, SimulationOptions, simulate


@pytest.fixture(scope="module")
def system() -> CraneSystem:
    return CraneSystem(controller=RASMC())


def test_states_are_integrated_and_logged(system):
    result = simulate(system, SimulationOptions(duration=3.0))
    assert result.ok and result.z.shape == (3001, 17)
    ctrl = system.controller
    np.testing.assert_array_equal(result.z[0], ctrl.init())
    assert np.abs(result.z[-1] - result.z[0]).max() > 1e-3  # the adaptation moved
    for j, name in enumerate(ctrl.state_names):  # logged signals are the states themselves
        np.testing.assert_array_equal(result.column(name), result.z[:, j])


def test_continuous_states_match_the_reference_solver(system):
    rk = simulate(system, SimulationOptions(duration=2.0))
    ref = simulate(system, SimulationOptions(duration=2.0, method="dop853", rtol=1e-10))
    # the reaching law's 280 1/s makes this the stiffest closed loop here: RK4 at 1 ms is ~1e-6
    assert np.abs(rk.x - ref.x).max() < 1e-5
    assert np.abs(rk.z - ref.z).max() < 1e-5 * max(1.0, np.abs(ref.z).max())


def test_sampled_states_advance_once_per_sample(system):
    opts = SimulationOptions(duration=2.0, control_dt=0.002, mode="sampled")
    result = simulate(system, opts)
    assert result.ok, result.message  # at 10 ms the reaching law (280 1/s) is unstable
    z = result.z[1:].reshape(-1, 2, 17)  # samples 2j+1, 2j+2 hold sample 2j's update
    assert np.all(z[:, 1:, :] == z[:, :1, :])
    # the update is one forward-Euler step of the state derivative at the sample
    ref = system.reference.evaluate(result.t[:1])[0]
    out = system.controller.evaluate(0.0, result.x[0], ref, result.z[0])
    np.testing.assert_allclose(result.z[1], result.z[0] + 0.002 * out.state_dot, rtol=1e-12)
    dop = simulate(
        system,
        SimulationOptions(
            duration=2.0, control_dt=0.002, mode="sampled", method="dop853", rtol=1e-11
        ),
    )
    assert np.abs(dop.x - result.x).max() < 1e-6
