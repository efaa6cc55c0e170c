"""The engine against physics: energy, power balance, pendulum periods, convergence order."""

from __future__ import annotations

import math

import numpy as np
import pytest

from jibsway.controllers import NoController, PDController
from jibsway.engine import CraneSystem, SimulationOptions, simulate
from jibsway.model import kernels
from jibsway.model.disturbance import Disturbance, DisturbancePart
from jibsway.model.friction import Friction
from jibsway.model.params import PlantParams
from jibsway.model.reference import AxisReference, Reference
from jibsway.model.state import CraneState

NO_FRICTION = Friction(enabled=False)


def energies(result, params: PlantParams) -> np.ndarray:
    p = params.to_array()
    return np.array([kernels.energy(x[:5].copy(), x[5:].copy(), p) for x in result.x])


def hold(state: CraneState) -> Reference:
    """References that stay where the crane starts."""
    return Reference(AxisReference(state.alpha), AxisReference(state.x), AxisReference(state.l))


def test_energy_is_conserved_without_friction_input_or_disturbance():
    initial = CraneState(
        alpha=0.2,
        x=0.6,
        l=0.8,
        theta1=0.3,
        theta2=-0.2,
        alpha_dot=0.4,
        x_dot=-0.3,
        l_dot=0.2,
        theta1_dot=0.5,
        theta2_dot=-0.4,
    )
    system = CraneSystem(
        controller=NoController(), initial=initial, friction=NO_FRICTION, reference=hold(initial)
    )
    result = simulate(system, SimulationOptions(duration=10.0, dt=1e-3))
    assert result.ok
    E = energies(result, system.plant)
    scale = max(abs(E[0]), np.abs(np.diff(E)).max(), 1.0)
    # the payload falls freely (Fl = 0): kinetic and potential energy trade tens of joules
    kin = np.array([0.5 * x[5:] @ _M(x, system.plant) @ x[5:] for x in result.x[::1000]])
    assert kin.max() - kin.min() > 10.0
    assert np.abs(E - E[0]).max() / scale < 1e-7


def _M(x: np.ndarray, params: PlantParams) -> np.ndarray:
    out = np.empty((5, 5))
    kernels.mass_matrix(x[:5].copy(), params.to_array(), out)
    return out


def test_power_balance_dE_dt_equals_qd_dot_generalized_forces():
    dist = Disturbance(
        (
            DisturbancePart(dof="alpha", kind="sine", amplitude=0.5, frequency=0.7),
            DisturbancePart(dof="theta1", kind="sine", amplitude=0.05, frequency=0.3, phase=1.0),
            DisturbancePart(dof="l", kind="sine", amplitude=0.3, frequency=1.1),
        )
    )
    system = CraneSystem(disturbance=dist)  # friction on, PD controller in the loop
    dt = 1e-3
    result = simulate(system, SimulationOptions(duration=6.0, dt=dt))
    assert result.ok
    E = energies(result, system.plant)
    dEdt = (E[2:] - E[:-2]) / (2 * dt)
    fr = system.friction.to_array()
    D = dist.evaluate(result.t)
    power = np.empty(result.t.size)
    for k, x in enumerate(result.x):
        f = np.empty(3)
        kernels.friction(x[5:].copy(), fr, f)
        tau = D[k].copy()
        tau[:3] += result.u[k] - f
        power[k] = x[5:] @ tau
    err = np.abs(dEdt - power[1:-1])
    assert np.abs(power).max() > 0.5  # the check is not vacuous
    assert err.max() < 1e-4 * np.abs(power).max()


def small_swing_period(result, coordinate: int) -> float:
    """Mean period from upward zero crossings of a swing angle (linear interpolation)."""
    y = result.x[:, coordinate]
    t = result.t
    idx = np.where((y[:-1] < 0) & (y[1:] >= 0))[0]
    crossings = t[idx] - y[idx] * (t[idx + 1] - t[idx]) / (y[idx + 1] - y[idx])
    assert crossings.size >= 5
    return float(np.mean(np.diff(crossings)))


@pytest.mark.parametrize("coordinate", [3, 4])
@pytest.mark.parametrize("length", [0.5, 1.0, 2.0])
def test_small_swing_period_with_locked_axes_is_2pi_sqrt_l_over_g(coordinate, length):
    """Rope held by a stiff hoist, jib and trolley made immovable: a simple pendulum."""
    big = 1e9
    plant = PlantParams(Mt=big, J0=big)
    kwargs = {"theta1": 0.0, "theta2": 0.0}
    kwargs["theta1" if coordinate == 3 else "theta2"] = math.radians(0.5)
    initial = CraneState(alpha=0.0, x=0.8, l=length, **kwargs)
    ctrl = PDController(kp=(0.0, 0.0, 1e5), kd=(0.0, 0.0, 600.0), nominal=plant)
    system = CraneSystem(
        plant=plant, controller=ctrl, initial=initial, friction=NO_FRICTION, reference=hold(initial)
    )
    result = simulate(system, SimulationOptions(duration=16.0, dt=1e-3))
    assert result.ok
    expected = 2 * math.pi * math.sqrt(length / plant.g)
    assert small_swing_period(result, coordinate) == pytest.approx(expected, rel=1e-3)


def test_pendulum_on_a_free_trolley_swings_faster_by_sqrt_1_plus_m_over_Mt():
    """The classical cart-pendulum: omega^2 = g/l (1 + m/Mt), a check of the coupling terms."""
    plant = PlantParams(J0=1e9)
    initial = CraneState(alpha=0.0, x=0.8, l=1.0, theta1=math.radians(0.5))
    ctrl = PDController(kp=(0.0, 0.0, 1e5), kd=(0.0, 0.0, 600.0), nominal=plant)
    system = CraneSystem(
        plant=plant, controller=ctrl, initial=initial, friction=NO_FRICTION, reference=hold(initial)
    )
    result = simulate(system, SimulationOptions(duration=16.0, dt=1e-3))
    omega = math.sqrt(plant.g / 1.0 * (1 + plant.m / plant.Mt))
    assert small_swing_period(result, 3) == pytest.approx(2 * math.pi / omega, rel=1e-3)
    # and it is measurably different from the locked pendulum (the test can tell them apart)
    assert abs(small_swing_period(result, 3) - 2 * math.pi) > 0.05


@pytest.mark.slow
def test_rk4_converges_at_order_four_against_dop853():
    system = CraneSystem()  # PD, friction, cycloidal references: the whole closed loop
    duration = 2.0
    ref = simulate(
        system,
        SimulationOptions(duration=duration, dt=0.01, method="dop853", rtol=1e-12, atol=1e-14),
    )
    errors = []
    # coarse enough to see the error, fine enough to be asymptotic (friction: f1/eps ~ 400 N s/m)
    steps = (0.01, 0.005, 0.0025, 0.00125)
    for dt in steps:
        r = simulate(system, SimulationOptions(duration=duration, dt=dt))
        errors.append(np.abs(r.x[-1] - ref.x[-1]).max())
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(orders > 3.7) and np.all(orders < 4.4), (errors, orders)


def test_dop853_and_rk4_agree_on_the_paper_task():
    system = CraneSystem()
    a = simulate(system, SimulationOptions(duration=15.0, dt=1e-3))
    b = simulate(system, SimulationOptions(duration=15.0, dt=1e-3, method="dop853", rtol=1e-10))
    assert a.ok and b.ok
    assert np.abs(a.x - b.x).max() < 1e-7
    np.testing.assert_allclose(a.u, b.u, atol=1e-6)


def test_steady_wind_tilts_the_payload_by_atan_F_over_m_g():
    """A constant horizontal force F on a pendulum: it swings about tan(theta) = F / (m g)."""
    from jibsway.model.wind import Wind

    big = 1e9
    plant = PlantParams(Mt=big, J0=big)
    initial = CraneState(alpha=0.0, x=0.8, l=1.0)
    ctrl = PDController(kp=(0.0, 0.0, 1e5), kd=(0.0, 0.0, 600.0), nominal=plant)
    force = 0.5
    wind = Wind(enabled=True, mean=force, direction=math.pi / 2)  # across the jib: theta2
    system = CraneSystem(
        plant=plant,
        controller=ctrl,
        initial=initial,
        friction=NO_FRICTION,
        reference=hold(initial),
        wind=wind,
    )
    period = 2 * math.pi * math.sqrt(1.0 / plant.g)
    duration = 8 * round(period, 3)
    result = simulate(system, SimulationOptions(duration=duration))
    theta2 = result.x[:, 4]
    expected = math.atan(force / (plant.m * plant.g))
    assert np.mean(theta2) == pytest.approx(expected, rel=0.01)
    assert np.abs(result.x[:, 3]).max() < 1e-6 * expected  # only nonlinear coupling in-plane
    assert theta2.max() == pytest.approx(2 * expected, rel=0.01)  # released from rest
