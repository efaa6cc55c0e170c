"""Froude similarity of drive trains and of an operator's speed reference
(``jibsway.scenario.similarity``): every ``[drives.*]`` key's rule, checked on the
dimensionless trajectory of a speed-mode run, and the refusals."""

from __future__ import annotations

import math

import numpy as np
import pytest

from jibsway.engine.simulate import simulate
from jibsway.errors import InputError
from jibsway.scenario.loader import build, load
from jibsway.scenario.similarity import rescale_controller, rescale_scenario
from jibsway.scenario.toml_out import dumps

LAM, MU = 25.0, 200.0  # times scale by 5
# The operator's move with the assist, plus a slew on speed knots (deg/s) and a hoist that
# lowers and stops (m/s): every drive's speed loop, ramp and limits act, the hoist's brake
# opens and closes, and the slew has a brake too.
SETS = [
    "duration=6.0",
    "reference.alpha.speeds=[[0.0, 0.0], [1.0, 0.0], [1.5, 5.0], [3.0, 5.0], [3.5, 0.0]]",
    "reference.l.speeds=[[0.0, 0.0], [2.0, 0.0], [2.5, 0.05], [3.5, 0.05], [4.0, 0.0]]",
    "drives.alpha.brake_torque=0.05",
    "drives.alpha.brake_speed=1.0",
    "drives.alpha.brake_stiffness=1.0",
    "drives.alpha.brake_damping=1e-3",
]
# Measured (2026-12-25): theta differs by 5e-17 rad, each state by at most 2e-12 of its
# column's largest value (l_dot, through the brake's stiff spring), the inputs by 2e-12 N.
THETA_TOL = 1e-12  # rad
STATE_RTOL = 1e-9


@pytest.fixture(scope="module")
def lab():
    sc = load("operator/operator_assist", SETS)
    return sc, simulate(sc.system, sc.options)


def _dimensionless_error(a, b, lam: float) -> tuple[float, float, float]:
    """Largest |t_b / tau - t_a| [s], |theta_b - theta_a| [rad] and relative state error."""
    tau = math.sqrt(lam)
    scale = np.array([1, lam, lam, 1, 1, 1 / tau, lam / tau, lam / tau, 1 / tau, 1 / tau])
    assert a.t.shape == b.t.shape
    d = b.x[:, :10] / scale - a.x[:, :10]
    dt = float(np.max(np.abs(b.t / tau - a.t)))
    theta = float(np.max(np.abs(d[:, 3:5])))
    peak = np.max(np.abs(a.x[:, :10]), axis=0).clip(1e-12)
    return dt, theta, float(np.max(np.max(np.abs(d), axis=0) / peak))


def _scaled_run(lab_scenario, edit=None):
    scaled = rescale_scenario(lab_scenario.resolved, LAM, MU)
    if edit is not None:
        edit(scaled.data)
    big = build(scaled.data)
    return scaled, simulate(big.system, big.options)


def test_a_speed_mode_run_rescaled_gives_the_same_dimensionless_trajectory(lab):
    sc, a = lab
    scaled, b = _scaled_run(sc)
    assert scaled.exact and a.ok and b.ok
    # the check sees real motion: a swing, a slew, a lowering
    assert np.max(np.abs(a.x[:, 3])) > 0.02
    assert a.x[-1, 0] > math.radians(5.0)
    assert a.x[-1, 2] - a.x[0, 2] > 0.05
    dt, theta, rel = _dimensionless_error(a, b, LAM)
    assert dt < 1e-12
    assert theta < THETA_TOL
    assert rel < STATE_RTOL
    # the drives' forces at the axis: torque mu lam, forces mu
    np.testing.assert_allclose(b.u / [LAM * MU, MU, MU], a.u, rtol=0, atol=1e-9)


def test_the_rules_of_every_drive_key():
    """Each key's factor, from its unit at the motor (or at the axis for the ramp)."""
    doc = load("operator/operator_assist").resolved
    drives = rescale_scenario(doc, LAM, MU).data["drives"]
    tau = math.sqrt(LAM)
    factors = {
        "rotor_inertia": MU * LAM**2,  # kg m^2
        "gear_ratio": 1.0,
        "radius": LAM,
        "efficiency": 1.0,
        "torque_max": MU * LAM,  # N m
        "speed_max": 1 / tau,  # rad/s at the motor
        "kp": MU * LAM * tau,  # N m s/rad
        "ki": MU * LAM,  # N m/rad
        "brake_torque": MU * LAM,
        "brake_speed": 1 / tau,
        "brake_stiffness": MU * LAM,  # N m/rad
        "brake_damping": MU * LAM * tau,  # N m s/rad
    }
    for axis in ("alpha", "x", "l"):
        lab_drive, big = doc["drives"][axis], drives[axis]
        assert big["mode"] == "speed"
        for key, f in factors.items():
            if key in lab_drive:
                assert big[key] == pytest.approx(lab_drive[key] * f, rel=1e-14), (axis, key)
        # the ramp is an acceleration at the axis: m/s^2 unchanged, deg/s^2 over lam
        ramp_f = 1 / LAM if axis == "alpha" else 1.0
        assert big["ramp"] == pytest.approx(lab_drive["ramp"] * ramp_f, rel=1e-14)
        # the reflected inertia J_m (n / r)^2 scales as the axis's mass or inertia
        k_lab = lab_drive["gear_ratio"] / lab_drive.get("radius", 1.0)
        k_big = big["gear_ratio"] / big.get("radius", 1.0)
        reflected = big["rotor_inertia"] * k_big**2 / (lab_drive["rotor_inertia"] * k_lab**2)
        assert reflected == pytest.approx(MU * LAM**2 if axis == "alpha" else MU, rel=1e-13)
    assert "radius" not in drives["alpha"]


def test_the_speed_knots_and_the_operator_table():
    doc = load("operator/operator_assist", SETS).resolved
    ref = rescale_scenario(doc, LAM, MU).data["reference"]
    tau = math.sqrt(LAM)
    # knots: [t, v] -> [t tau, v lam / tau] (m/s) or [t tau, v / tau] (deg/s)
    np.testing.assert_allclose(
        ref["l"]["speeds"], np.array(doc["reference"]["l"]["speeds"]) * [tau, LAM / tau]
    )
    np.testing.assert_allclose(
        ref["alpha"]["speeds"], np.array(doc["reference"]["alpha"]["speeds"]) * [tau, 1 / tau]
    )
    op, lab_op = ref["x"]["operator"], doc["reference"]["x"]["operator"]
    assert op["speed"] == pytest.approx(lab_op["speed"] * LAM / tau)
    for key in ("t_start", "hold", "push", "reaction"):
        assert op[key] == pytest.approx(lab_op[key] * tau)
    assert ref["x"]["start"] == pytest.approx(doc["reference"]["x"]["start"] * LAM)
    table = rescale_controller(doc["controller"], LAM, MU)
    assert table.exact and table.data == {"kind": "operator", "sway_damping": 0.5, "x_min": 2.5}


def test_the_check_sees_a_wrong_drive_rule(lab):
    """The speed loop's kp scaled as a torque (as if it were per radian, not per rad/s)."""
    sc, a = lab

    def naive(data):
        data["drives"]["x"]["kp"] /= math.sqrt(LAM)

    _, b = _scaled_run(sc, naive)
    _, theta, rel = _dimensionless_error(a, b, LAM)
    assert theta > 1e3 * THETA_TOL and rel > 1e3 * STATE_RTOL


@pytest.mark.parametrize(
    ("edit", "start"),
    [
        (lambda d: d["drives"]["x"].update(backlash=0.01), "similarity: drives.x.backlash: "),
        (lambda d: d["drives"]["alpha"].update(radius=1.0), "similarity: drives.alpha.radius: "),
        (lambda d: d["drives"].update(hook={}), "similarity: drives.hook: "),
        (
            lambda d: d["reference"]["x"]["operator"].update(jerk=1.0),
            "similarity: reference.x.operator.jerk: ",
        ),
        (
            lambda d: d["reference"]["l"].update(speeds=[[0.0, 0.0, 1.0]]),
            "similarity: reference.l.speeds: must be an array of [t, v] knots",
        ),
        (
            lambda d: d["controller"].update(gain=1.0),
            "similarity: controller.gain: has no similarity rule for kind 'operator'",
        ),
    ],
)
def test_a_key_without_a_rule_is_refused_in_one_line(edit, start):
    doc = load("operator/operator_assist").resolved
    edit(doc)
    with pytest.raises(InputError) as err:
        rescale_scenario(doc, LAM, MU)
    line = err.value.line()
    assert line.startswith(start) and "\n" not in line, line


def test_a_campaign_at_scale_rescales_the_operator_on_a_driven_crane(tmp_path):
    """A sweep's ``similarity`` resolves the controller on the crane scaled back to the lab,
    drives and speed knots included, then scales it up: ``x_min`` is a length."""
    from jibsway.campaign.spec import load_spec

    crane = rescale_scenario(load("operator/operator_assist").resolved, LAM, MU).data
    crane["controller"] = {"kind": "operator"}  # the sweep sets its own
    base = tmp_path / "crane.toml"
    base.write_text(dumps(crane))
    spec_file = tmp_path / "spec.toml"
    spec_file.write_text(
        f'scenario = "crane.toml"\nsamples = 1\nsimilarity = {{ length = {LAM}, mass = {MU} }}\n'
        'controllers = [{ name = "assist", kind = "operator", sway_damping = 0.5 }]\n'
    )
    spec = load_spec(spec_file)
    assert spec.controller("assist").options == {"sway_damping": 0.5, "x_min": 0.1 * LAM}
