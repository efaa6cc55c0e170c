"""The hook and sling with drive trains (model/rigging.py rigging_rhs_driven, the drive
block of model/drives.py): the ideal-source limit, the vanishing sling, the energy with the
rotors' kinetic energy, and a speed-mode move."""

from __future__ import annotations

import itertools
import tomllib
from pathlib import Path

import numpy as np
import pytest

from jibsway.cli import main
from jibsway.engine.derived import Derived
from jibsway.engine.result import SimulationResult, Status
from jibsway.engine.simulate import simulate
from jibsway.errors import InputError
from jibsway.model import rigging
from jibsway.scenario import build
from jibsway.trajectory import TrajectoryWriter, columns_of, read_table

ROOT = Path(__file__).resolve().parent.parent
M_PAYLOAD = 1.0
M_HOOK = 0.3
G = 9.8
IDEAL_TRAINS = {"alpha": {}, "x": {}, "l": {}}
"""Drive trains of zero rotor inertia, ratio 1, radius 1, efficiency 1: ideal sources."""
TRAINS = {
    # 1e-4 kg m^2 behind 50:1: 0.25 kg m^2 on the slew (the jib's J0 is 6.8)
    "alpha": {"rotor_inertia": 1e-4, "gear_ratio": 50.0},
    # 1e-5 kg m^2, 10:1 on a 5 cm pinion and drum: k = 200 rad/m, 0.4 kg reflected
    "x": {"rotor_inertia": 1e-5, "gear_ratio": 10.0, "radius": 0.05},
    "l": {"rotor_inertia": 1e-5, "gear_ratio": 10.0, "radius": 0.05},
}


def run(doc: dict) -> SimulationResult:
    """A 6 s run of the paper's task under RASMC (nominal payload 1 kg) with ``doc``'s keys."""
    base = {"duration": 6.0, "controller": {"kind": "rasmc"}, "nominal": {"m": M_PAYLOAD}}
    sc = build({**base, **doc})
    return simulate(sc.system, sc.options)


def sling(s: float) -> dict:
    return {"rigging": {"hook_mass": M_HOOK, "sling_length": s}}


def column(r: SimulationResult, name: str) -> np.ndarray:
    return r.table()[:, r.columns().index(name)]


def test_ideal_drive_trains_with_a_sling_are_the_ideal_sling_run_bit_for_bit() -> None:
    ideal = run(sling(0.4))
    driven = run({**sling(0.4), "drives": IDEAL_TRAINS})
    assert ideal.status == driven.status == Status.COMPLETED, driven.message
    # every added term is an exact zero: the states, the sling's and the inputs to the bit
    assert np.array_equal(ideal.x, driven.x)
    assert np.array_equal(ideal.p, driven.p)
    assert np.array_equal(ideal.u, driven.u)
    for name in ("phi1", "phi2", "payload_x", "payload_y", "payload_z"):
        assert np.array_equal(column(ideal, name), column(driven, name)), name
    # The tension is not: with a hoist train the engine logs the mean of the two steps
    # around a sample (each its four stages' mean with RK4's weights, engine/derived.py),
    # the ideal run the value at the sample.  The two steps' mean is the sample's value
    # plus dt^2 T'' / 6 to the next order, T'' the tension's second difference / dt^2.
    t_ideal = column(ideal, "rope_tension")
    t_driven = column(driven, "rope_tension")
    second = t_ideal[2:] - 2.0 * t_ideal[1:-1] + t_ideal[:-2]
    off = t_driven[1:-1] - t_ideal[1:-1]
    assert np.abs(off).max() > 0.1  # not the same column (N): the start's transient
    # measured: off - second / 6 is 1.3 % of off in the start's transient (1.0e-3 N of
    # 0.078 N), at most 2.2e-7 N after it (the next order, dt^4 d4T/dt4)
    np.testing.assert_allclose(off, second / 6.0, rtol=0.02, atol=5e-7)


def test_a_vanishing_sling_with_drive_trains_is_the_rigid_run_of_both_masses() -> None:
    trains = {"drives": TRAINS}
    rigid = run({"plant": {"m": M_PAYLOAD + M_HOOK}, **trains})
    assert rigid.status == Status.COMPLETED, rigid.message
    errors = []
    for s in (4e-3, 2e-3, 1e-3):
        r = run({**sling(s), **trains})
        assert r.status == Status.COMPLETED, r.message
        errors.append(float(np.max(np.abs(r.x - rigid.x))))
    ratios = [a / b for a, b in itertools.pairwise(errors)]
    # the difference falls in proportion to the sling: measured 1.76e-5, 8.8e-6 and
    # 4.4e-6 (rad, m; ratios 2.000), so 1e-5 at 1 mm is the first-order term with room
    assert all(q > 1.8 for q in ratios), (errors, ratios)
    assert errors[-1] < 1e-5, errors


def reflected(doc: dict) -> np.ndarray:
    """Each axis's reflected inertia ``J_m (n / r)^2`` [kg m^2, kg, kg], from the keys."""
    out = np.zeros(3)
    for i, axis in enumerate(("alpha", "x", "l")):
        keys = doc.get(axis)
        if keys is not None:
            k = keys.get("gear_ratio", 1.0) / keys.get("radius", 1.0)
            out[i] = keys.get("rotor_inertia", 0.0) * k * k
    return out


def test_a_free_swing_with_drive_trains_conserves_the_energy_with_the_rotors() -> None:
    """No input, no friction: the hook and payload fall and swing, slewing the jib and
    running the trolley and the drum; the plant's energy plus the rotors' ``J_m k^2 v^2 / 2``
    is constant (the gear passes no torque, so its efficiency takes nothing)."""
    trains = {axis: {**keys, "efficiency": 0.8} for axis, keys in TRAINS.items()}
    doc = {
        "duration": 0.5,
        "controller": {"kind": "none"},
        "friction": {"enabled": False},
        "initial": {"alpha": 0.0, "x": 0.5, "l": 0.4, "theta1": 12.0, "theta2": -6.0},
        "drives": trains,
        **sling(0.5),
    }
    sc = build(doc)
    r = simulate(sc.system, sc.options)
    assert r.status == Status.COMPLETED, r.message
    p = rigging.parameters(sc.system.plant.to_array(), np.array([M_HOOK, 0.5]))
    q = np.concatenate([r.x[:, :5], r.p[:, :2]], axis=1)
    qd = np.concatenate([r.x[:, 5:10], r.p[:, 2:4]], axis=1)
    plant = np.array([rigging.energy(a.copy(), b.copy(), p) for a, b in zip(q, qd, strict=True)])
    rotors = 0.5 * (reflected(trains) * r.x[:, 5:8] ** 2).sum(axis=1)
    total = plant + rotors
    scale = np.ptp(rotors)
    assert scale > 1.0  # J: the rotors took a visible share
    # RK4 at 1 ms: measured 1.9e-12 J of the 2.8 J that moved between plant and rotors
    assert np.abs(total - total[0]).max() < 1e-10 * scale
    assert r.x[:, 2].max() < sc.system.limits.l_max  # the fall stayed on the rope's range
    assert np.ptp(r.p[:, 0] - r.x[:, 3]) > 1e-2  # the sling swung on its own (rad)


def test_speed_mode_drives_with_a_sling_reach_their_set_points() -> None:
    """The shipped operator move (speed-mode drives on all three axes, the hoist on its
    brake) with a hook and sling: the trolley runs at the joystick's 0.2 m/s and stops
    0.56 m on, the hoist holds hook and payload."""
    doc = tomllib.loads((ROOT / "scenarios/operator/operator.toml").read_text())
    doc["rigging"] = {"hook_mass": M_HOOK, "sling_length": 0.4}
    sc = build(doc)
    r = simulate(sc.system, sc.options)
    assert r.status == Status.COMPLETED, r.message
    t = r.t
    hold = (t > 2.3) & (t < 3.6)
    v = r.x[hold, 6]
    # measured on the hold: mean 1.5e-3 m/s over the set-point, at most 2.5e-3 off (the
    # double pendulum's sway through the speed loop)
    assert abs(v.mean() - 0.2) < 5e-3
    assert np.abs(v - 0.2).max() < 1e-2
    # the move's end: 0.12 mm short of 0.86 m, 1.1 mm/s left of the sway's coupling
    assert abs(r.x[-1, 1] - 0.86) < 1e-3
    assert abs(r.x[-1, 6]) < 5e-3
    # the brake holds the hoist: 53 um at most, as the brake's spring under 12.7 N
    assert np.abs(r.x[:, 2] - 1.0).max() < 1e-3
    # and the rope carries hook and payload: measured 12.746 N for 12.74 N
    weight = (M_PAYLOAD + M_HOOK) * G
    assert abs(column(r, "rope_tension")[-1] - weight) < 0.01 * weight


def test_the_tension_with_a_hoist_train_is_the_newton_equation_of_hook_and_payload() -> None:
    """With a hoist train (reflected drum inertia, a lossy gear) the logged tension is the
    rope's pull at the hook: Newton's equation along the rope of the two masses, from the
    finite differences of their logged positions, ``-e . (m_h (a_h - g) + m (a_p - g))``."""
    hoist = {**TRAINS["l"], "efficiency": 0.9}
    s = 0.4
    r = run({**sling(s), "drives": {"l": hoist}, "friction": {"enabled": False}})
    assert r.status == Status.COMPLETED, r.message
    dt = float(r.t[1] - r.t[0])
    q = np.concatenate([r.x[:, :5], r.p[:, :2]], axis=1)
    hook = np.zeros((q.shape[0], 3))
    for i in range(q.shape[0]):
        rigging.hook_position(q[i].copy(), hook[i])
    pay = np.stack([column(r, f"payload_{c}") for c in "xyz"], axis=1)
    trolley = np.stack([q[:, 1] * np.cos(q[:, 0]), q[:, 1] * np.sin(q[:, 0]), 0 * q[:, 0]], 1)
    e = (hook - trolley) / q[:, 2:3]  # down the rope
    a_h = (hook[2:] - 2 * hook[1:-1] + hook[:-2]) / dt**2
    a_p = (pay[2:] - 2 * pay[1:-1] + pay[:-2]) / dt**2
    g = np.array([0.0, 0.0, -G])
    newton = -np.einsum("ij,ij->i", e[1:-1], M_HOOK * (a_h - g) + M_PAYLOAD * (a_p - g))
    got = column(r, "rope_tension")[1:-1]
    err = np.abs(got - newton)
    # after the first 50 ms (RASMC's command rises over the first steps, where the second
    # differences do not resolve it: 0.073 N at the first sample) the finite differences'
    # and the two steps' mean's O(dt^2): measured 3.5e-6 N, on a tension that spans 5 N
    assert err[50:].max() < 1e-5
    assert err.max() < 0.1
    # the hoist's command alone is not the pull: the gear's loss and the drum's
    # J_r l_ddot make 1.3 N of difference (measured)
    assert np.abs(-r.u[1:-1, 2] - newton)[50:].max() > 0.5


def _gear_loss(force: np.ndarray, velocity: np.ndarray, eta: float) -> np.ndarray:
    """Loss power of a gear, from its definition: motoring (F v >= 0) a share 1 - eta of
    the motor's power, generating the load's power times 1 - eta."""
    p = force * velocity
    return p - np.where(p >= 0.0, eta * p, p / eta)


def test_the_energy_balance_of_a_move_with_lossy_gears() -> None:
    """The paper's task under RASMC through torque-mode trains of efficiency 0.8, no
    friction: ``d/dt (E + sum J_m k^2 v^2 / 2) = sum (F v - loss)``, ``F`` the logged
    force ``k tau_m`` before losses."""
    eta = 0.8
    trains = {axis: {**keys, "efficiency": eta} for axis, keys in TRAINS.items()}
    s = 0.4
    r = run({**sling(s), "drives": trains, "friction": {"enabled": False}})
    assert r.status == Status.COMPLETED, r.message
    dt = float(r.t[1] - r.t[0])
    p = rigging.parameters(np.array([M_PAYLOAD, 3.6, 6.8, G]), np.array([M_HOOK, s]))
    q = np.concatenate([r.x[:, :5], r.p[:, :2]], axis=1)
    qd = np.concatenate([r.x[:, 5:10], r.p[:, 2:4]], axis=1)
    plant = np.array([rigging.energy(a.copy(), b.copy(), p) for a, b in zip(q, qd, strict=True)])
    total = plant + 0.5 * (reflected(trains) * r.x[:, 5:8] ** 2).sum(axis=1)
    F = r.u[:, :3]
    v = r.x[:, 5:8]
    power = (F * v).sum(axis=1)
    loss = sum(_gear_loss(F[:, i], v[:, i], eta) for i in range(3))
    work = np.concatenate([[0.0], np.cumsum(0.5 * (power[1:] + power[:-1]) * dt)])
    lost = np.concatenate([[0.0], np.cumsum(0.5 * (loss[1:] + loss[:-1]) * dt)])
    gap = total - total[0] - (work - lost)
    # the trapezoid's O(dt^2) and the gear's direction flipping inside a step: measured
    # 2.9e-6 J at most, on an energy that spans 6.4 J
    assert np.abs(gap).max() < 2e-5
    # the balance would not close without the loss (1.29 J lost, measured), which takes
    # power both ways: motoring and generating
    assert lost[-1] > 0.5
    assert ((F * v) < 0.0).any() and ((F * v) > 0.0).any()


def test_what_a_sling_with_drive_trains_still_refuses_it_refuses_in_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The FMU's plant is the single pendulum on ideal sources, and a sling needs the rigid
    rope: each says so in one line, exit status 2 from the command."""
    scen = tmp_path / "rig.toml"
    scen.write_text(
        "[rigging]\nhook_mass = 0.3\nsling_length = 0.4\n[drives.x]\nrotor_inertia = 1e-5\n"
    )
    out = tmp_path / "crane.fmu"
    assert main(["export-fmu", str(scen), "--out", str(out)]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and "drives.x" in lines[0] and "the FMU" in lines[0], lines
    assert not out.exists()
    doc = {**sling(0.4), "drives": TRAINS}
    doc["rope"] = {"model": "elastic", "stiffness_EA": 1e5, "drum_mass": 1.0}
    with pytest.raises(InputError) as info:
        build(doc, "s.toml")
    line = info.value.line()
    assert line.startswith("s.toml: rigging.sling_length: ") and "rigid" in line, line
    assert "\n" not in line


def test_a_streamed_sling_run_with_a_hoist_train_logs_what_the_whole_run_does(
    tmp_path: Path,
) -> None:
    """The hoist's logged pull goes through the stream's blocks: the streamed file is the
    whole run's table, its rope tension included."""
    sc = build({"duration": 0.5, **sling(0.4), "drives": {"l": {**TRAINS["l"], "efficiency": 0.9}}})
    whole = simulate(sc.system, sc.options)
    assert whole.status == Status.COMPLETED, whole.message
    tension = column(whole, "rope_tension")
    assert np.isfinite(tension).all() and tension.min() > 0.0
    path = tmp_path / "streamed.csv"
    system, options = sc.system, sc.options
    writer = TrajectoryWriter(
        path,
        "csv",
        columns_of(system),
        options.dt,
        commanded=system.actuator.enabled,  # a drive train's command is logged beside it
        derive=Derived.of(system),
    )
    simulate(system, options, sink=writer)
    header, streamed = read_table(path)
    assert header == whole.columns()
    np.testing.assert_array_equal(streamed, whole.table())
