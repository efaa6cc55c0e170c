"""Drive trains and the speed-controlled inverter (model/drives.py): the ideal limit, the
reflected inertia, the gear losses' energy balance, the speed loop, the brake, bad input."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from jibsway.cli import main
from jibsway.controllers import NoController, PDController
from jibsway.controllers.python import PythonController
from jibsway.engine import CraneSystem, SimulationOptions, simulate
from jibsway.engine.contract import make_model
from jibsway.engine.lanes import why_not
from jibsway.errors import InputError
from jibsway.model import kernels
from jibsway.model.devices import Actuator
from jibsway.model.drives import Drive
from jibsway.model.friction import Friction
from jibsway.model.params import PlantParams
from jibsway.model.reference import AxisReference, Reference
from jibsway.model.state import CraneState

NO_FRICTION = Friction(enabled=False)
HOLD = 1.0 * 9.8  # the hoist force that holds the paper's 1 kg payload [N]


class Const:
    """A host controller that commands fixed values (speed set-points in speed mode)."""

    def __init__(self, u: tuple[float, float, float]) -> None:
        self.u = list(u)

    def reset(self, run: object) -> None:
        pass

    def step(self, t: float, y: np.ndarray, ref: np.ndarray) -> list[float]:
        return list(self.u)


def speed_drive(**kw: float) -> Drive:
    """A trolley drive in speed mode: 10:1, 2 cm pinion (k = 500 rad/m, 2.5 kg reflected)."""
    base = {
        "mode": "speed",
        "rotor_inertia": 1e-5,
        "gear_ratio": 10.0,
        "radius": 0.02,
        "kp": 6e-4,
        "ki": 3e-3,
    }
    base.update(kw)
    return Drive("x", **base)  # type: ignore[arg-type]


def trolley_run(drive: Drive, setpoint: float, duration: float = 4.0, **system: object):
    """Only the trolley driven (speed mode); the hoist holds the payload's weight."""
    act = Actuator(drives=(None, drive, None))
    ctrl = PythonController.wrap(Const((0.0, setpoint, -HOLD)))
    sys_ = CraneSystem(actuator=act, controller=ctrl, **system)  # type: ignore[arg-type]
    return simulate(sys_, SimulationOptions(duration=duration, dt=1e-3))


def test_ideal_drives_recover_the_ideal_source_plant_bit_for_bit():
    opts = SimulationOptions(duration=3.0, dt=1e-3)
    ideal = simulate(CraneSystem(), opts)
    drives = Actuator(drives=(Drive("alpha"), Drive("x"), Drive("l")))
    driven = simulate(CraneSystem(actuator=drives), opts)
    assert ideal.ok and driven.ok
    assert np.array_equal(ideal.x, driven.x)
    assert np.array_equal(ideal.u, driven.u)
    assert np.array_equal(driven.u, driven.u_cmd)  # nothing between command and axis


def test_slew_reflected_inertia_is_jib_inertia():
    """J_m n^2 on the slew is exactly a larger J0 (J0 enters only M[0, 0], as the drive)."""
    jm, n = 2e-4, 120.0
    opts = SimulationOptions(duration=3.0, dt=1e-3)
    act = Actuator(drives=(Drive("alpha", rotor_inertia=jm, gear_ratio=n), None, None))
    driven = simulate(CraneSystem(actuator=act), opts)
    heavier = replace(CraneSystem(), plant=PlantParams(J0=6.8 + jm * n * n))
    ref = simulate(heavier, opts)
    assert driven.ok and ref.ok
    # the jib is 2.9 kg m^2 heavier: the two runs differ visibly from the unloaded one
    light = simulate(CraneSystem(), opts)
    assert np.abs(light.x[:, 0] - ref.x[:, 0]).max() > 1e-3
    # the torque goes through T / n to the motor and back (n T / n): rounding only
    np.testing.assert_allclose(driven.x, ref.x, rtol=0, atol=1e-10)


def _drive_kinetic(result, act: Actuator) -> np.ndarray:
    j = act.to_array()[:, 3]
    return 0.5 * (j * result.x[:, 5:8] ** 2).sum(axis=1)


def _gear_loss(force: np.ndarray, velocity: np.ndarray, eta: float) -> np.ndarray:
    """Loss power of the gear, written from its definition: motoring (F v >= 0) a share
    1 - eta of the motor's power, generating the load's power times 1 - eta."""
    p = force * velocity
    load_power = np.where(p >= 0.0, eta * p, p / eta)
    return p - load_power


@pytest.mark.parametrize("eta", [1.0, 0.8])
def test_energy_balance_with_drive_losses(eta: float):
    """d/dt (E_plant + J_m k^2 v^2 / 2) = F v - loss, on a move with motoring and
    generating phases (speed mode, the torque held over each step)."""
    initial = CraneState(x=0.4, l=0.8, theta1=0.2, x_dot=0.0)
    drive = speed_drive(efficiency=eta, torque_max=0.02, ramp=0.6)
    act = Actuator(drives=(None, drive, None))

    class Profile:
        def reset(self, run: object) -> None:
            pass

        def step(self, t: float, y: np.ndarray, ref: np.ndarray) -> list[float]:
            return [0.0, 0.3 if t < 1.5 else -0.2, -HOLD]

    hold = Reference(AxisReference(0.0), AxisReference(0.4), AxisReference(0.8))
    system = CraneSystem(
        actuator=act,
        controller=PythonController.wrap(Profile()),
        initial=initial,
        friction=NO_FRICTION,
        reference=hold,
    )
    dt = 1e-3
    r = simulate(system, SimulationOptions(duration=3.0, dt=dt))
    assert r.ok
    p = system.plant.to_array()
    E = np.array([kernels.energy(x[:5].copy(), x[5:].copy(), p) for x in r.x])
    E = E + _drive_kinetic(r, act)
    F = r.u[:-1, 1]  # k tau_m, held over each step
    v = r.x[:, 6]
    work = np.sum(F * 0.5 * (v[:-1] + v[1:])) * dt
    work += -HOLD * (r.x[-1, 2] - r.x[0, 2])  # the constant hoist force's work
    # the loss at each step's two ends (the sign of F v may flip inside a step)
    loss = np.sum(0.5 * (_gear_loss(F, v[:-1], eta) + _gear_loss(F, v[1:], eta))) * dt
    gained = E[-1] - E[0]
    scale = np.abs(E - E[0]).max()
    assert scale > 0.05
    assert abs(gained - (work - loss)) < 2e-4 * scale
    if eta < 1.0:
        assert loss > 50 * 2e-4 * scale  # the balance would not close without the loss
        assert (F * v[:-1] < 0).any() and (F * v[:-1] > 0).any()  # both directions
    else:
        assert loss == 0.0


def test_speed_loop_step_settles_within_its_limits():
    v_set, ramp, tmax = 0.3, 0.5, 0.03
    drive = speed_drive(torque_max=tmax, ramp=ramp)
    r = trolley_run(drive, v_set)
    assert r.ok
    t, v = r.t, r.x[:, 6]
    k = drive.k
    # the torque limit: |F| = k |tau_m| <= k tau_max
    assert np.abs(r.u[:, 1]).max() <= k * tmax * (1 + 1e-12)
    # the ramp: the speed never runs ahead of the ramped set-point by more than the loop's
    # tracking error, and it reaches the set-point no sooner than the ramp allows
    assert (v <= ramp * t + 0.01).all()
    reach = t[np.argmax(v >= 0.99 * v_set)]
    assert reach >= 0.99 * v_set / ramp
    # settles to the set-point (the PI's integral takes the trolley's friction); the
    # swinging payload's pull on the trolley (+-1 N) leaves a ripple of about 1.5 %
    late = t > 2.0
    assert abs(v[late].mean() - v_set) < 0.003 * v_set
    assert np.abs(v[late] - v_set).max() < 0.03 * v_set
    assert np.array_equal(r.u_cmd[:, 1], np.full(t.size, v_set))  # the command: the speed


def test_torque_limit_holds_and_antiwindup_limits_overshoot():
    """A set-point step saturates the loop at its torque limit until the trolley is up to
    speed; conditional integration keeps the integrator from winding up meanwhile, so the
    speed does not overshoot (a wound-up integrator carries it past by about a fifth)."""
    # 15 N at the trolley: 4 N of friction, 11 N for its 7.1 kg (payload and reflected
    # inertia included); the step asks for more until 0.3 m/s is reached
    v_set, tmax = 0.3, 0.03
    drive = speed_drive(torque_max=tmax)
    r = trolley_run(drive, v_set, duration=6.0)
    assert r.ok
    F = r.u[:, 1]
    sat = np.abs(np.abs(F) - drive.k * tmax) < 1e-9
    assert sat.sum() * 1e-3 > 0.1  # saturated for more than 0.1 s
    assert np.abs(F).max() <= drive.k * tmax * (1 + 1e-12)
    v = r.x[:, 6]
    assert v.max() < 1.05 * v_set
    assert abs(v[r.t > 4.0].mean() - v_set) < 0.003 * v_set


def test_speed_limit_clips_the_set_point():
    drive = speed_drive(speed_max=100.0, torque_max=0.03, ramp=1.0)  # 0.2 m/s at k = 500
    r = trolley_run(drive, 0.5)
    assert r.ok
    assert abs(r.x[r.t > 2.0, 6].mean() - 0.2) < 0.001


def test_brake_holds_the_hoist_and_slips_when_too_weak():
    """Lower the payload at 0.2 m/s for 1 s, then stop: the brake closes and holds it
    (40 um of spring), and a brake under the payload's torque lets it slip."""

    class Lower:
        def reset(self, run: object) -> None:
            pass

        def step(self, t: float, y: np.ndarray, ref: np.ndarray) -> list[float]:
            return [0.0, 0.0, 0.2 if t < 1.0 else 0.0]

    def run(brake: float):
        hoist = Drive(
            "l",
            mode="speed",
            rotor_inertia=1e-5,
            gear_ratio=10.0,
            radius=0.02,
            kp=6e-4,
            ki=3e-3,
            torque_max=0.05,
            ramp=0.5,
            brake_torque=brake,
            brake_speed=1.0,
            brake_stiffness=1.0,
            brake_damping=5e-3,
        )
        act = Actuator(drives=(None, None, hoist))
        system = CraneSystem(
            actuator=act,
            controller=PythonController.wrap(Lower()),
            initial=CraneState(l=0.5),
        )
        return simulate(system, SimulationOptions(duration=4.0, dt=1e-3))

    held = run(0.1)
    assert held.ok
    t, l = held.t, held.x[:, 2]
    assert l.max() - l[0] > 0.15  # it did move
    settle = t >= 3.0
    assert np.abs(held.x[settle, 7]).max() < 1e-4  # at rest on the brake
    assert l[settle].max() - l[settle].min() < 1e-4
    assert (held.u[settle, 2] == 0.0).all()  # the inverter gives no torque while braked
    weak = run(0.01)  # the payload's torque at the motor is m g / k = 0.0196 N m
    assert weak.t[-1] < 4.0 or weak.x[-1, 7] > 0.1  # slipping: still falling (or stopped)


def test_drive_runs_go_to_the_lanes():
    """The lanes model drive trains (tests/test_lanes_effects.py compares them)."""
    act = Actuator(drives=(None, speed_drive(), None))
    system = CraneSystem(controller=NoController(), actuator=act)
    model = make_model(system, SimulationOptions(duration=1.0))
    assert why_not(model, False) == ""
    assert why_not(make_model(CraneSystem(), SimulationOptions(duration=1.0)), False) == ""


@pytest.mark.parametrize(
    ("kw", "key"),
    [
        ({"gear_ratio": 0.0}, "drives.x.gear_ratio"),
        ({"rotor_inertia": -1.0}, "drives.x.rotor_inertia"),
        ({"radius": -0.1}, "drives.x.radius"),
        ({"efficiency": 1.2}, "drives.x.efficiency"),
        ({"efficiency": 0.0}, "drives.x.efficiency"),
        ({"torque_max": 0.0}, "drives.x.torque_max"),
        ({"kp": 1.0}, "drives.x.kp"),  # a speed-mode key in force mode
        ({"mode": "torque"}, "drives.x.mode"),
        ({"axis": "alpha", "radius": 0.5}, "drives.alpha.radius"),
    ],
)
def test_bad_drive_parameters_are_refused(kw: dict, key: str):
    kw = {"axis": "x", **kw}
    with pytest.raises(InputError) as err:
        Drive(**kw)
    assert err.value.key == key


def test_speed_mode_needs_a_positive_gain_and_refuses_force_limits():
    with pytest.raises(InputError, match="kp"):
        Drive("x", mode="speed")
    with pytest.raises(InputError, match=r"actuator\.Fx_max"):
        Actuator(max_abs=(math.inf, 5.0, math.inf), drives=(None, speed_drive(), None))


def test_dop853_refuses_drive_trains():
    from jibsway.engine.simulate import check_reference_solver_support

    act = Actuator(drives=(None, Drive("x", rotor_inertia=1e-5), None))
    with pytest.raises(InputError, match="drive trains"):
        check_reference_solver_support(CraneSystem(actuator=act, controller=NoController()))


@pytest.mark.parametrize(
    ("section", "key"),
    [
        ("[drives.x]\ngear_ratio = 0.0", "drives.x.gear_ratio"),
        ("[drives.l]\nrotor_inertia = -1e-5", "drives.l.rotor_inertia"),
        ('[drives.x]\nmode = "speed"', "drives.x.kp"),
        ("[drives.alpha]\nradius = 0.5", "drives.alpha.radius"),
        ("[drives.x]\nefficiency = 1.5", "drives.x.efficiency"),
        ("[drives.y]\ngear_ratio = 2.0", "drives.y"),
        ('[drives.x]\nmode = "speed"\nkp = 1.0\n[actuator]\nFx_max = 3.0', "actuator.Fx_max"),
    ],
)
def test_cli_refuses_bad_drive_keys_in_one_line(tmp_path: Path, capsys, section: str, key: str):
    scen = tmp_path / "s.toml"
    scen.write_text(f"duration = 0.1\n{section}\n")
    assert main(["simulate", str(scen), "--out", str(tmp_path / "o")]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("jibsway: error:"), lines
    assert str(scen) in lines[0] and key in lines[0]
    assert not (tmp_path / "o").exists()
    assert not (tmp_path / "o").exists()


def test_pd_in_force_mode_through_a_geared_drive_sees_the_torque_limit():
    """Force mode: the command is the axis force, the motor's torque limit caps it."""
    drive = Drive("x", gear_ratio=10.0, radius=0.02, torque_max=0.004)  # 2 N at the trolley
    act = Actuator(drives=(None, drive, None))
    r = simulate(
        CraneSystem(actuator=act, controller=PDController()), SimulationOptions(duration=2.0)
    )
    assert r.ok
    assert np.abs(r.u[:, 1]).max() == pytest.approx(2.0, rel=1e-12)
    assert np.abs(r.u_cmd[:, 1]).max() > 4.0  # the PD asked for more


def test_the_fmu_and_the_control_plant_refuse_drive_trains(tmp_path, capsys):
    """Their plant is the ideal-source one: a drive train would be dropped without a word."""
    from jibsway.interop.control import plant_iosystem
    from jibsway.scenario.loader import load

    sc = load("operator/operator")
    with pytest.raises(InputError) as err:
        plant_iosystem(sc)
    assert err.value.line().startswith(f"{sc.source}: drives.alpha:")
    out = tmp_path / "crane.fmu"
    assert main(["export-fmu", "operator/operator", "--out", str(out)]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and "drives.alpha" in lines[0] and "the FMU" in lines[0], lines
    assert not out.exists()


@pytest.mark.parametrize(
    ("text", "key"),
    [
        ('[controller]\nkind = "operator"\n', "drives.alpha.mode"),
        (
            '[controller]\nkind = "pd"\n[drives.x]\nmode = "speed"\nkp = 1.0\n',
            "controller.kind",
        ),
    ],
)
def test_a_speed_command_meets_only_a_speed_drive(tmp_path: Path, capsys, text: str, key: str):
    """The operator's speeds on a force drive would act as newtons, a force law's newtons on
    a speed drive as a set-point: both refused in one line."""
    scen = tmp_path / "s.toml"
    scen.write_text("duration = 0.1\n" + text)
    assert main(["simulate", str(scen), "--out", str(tmp_path / "o")]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and f"{scen}: {key}:" in lines[0], lines
