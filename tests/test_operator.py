"""Operator commands: joystick speed references, the operator controller and its anti-sway
assists on speed-mode drives (scenarios/operator/)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from jibsway.api import load, simulate
from jibsway.cli import main
from jibsway.controllers import OperatorController
from jibsway.errors import InputError
from jibsway.model.reference import AxisReference, Reference, operator_profile
from jibsway.scenario.shipped import root

OPERATOR = root() / "operator"


def _axis(speeds: tuple[tuple[float, float], ...], start: float = 0.3) -> Reference:
    return Reference(AxisReference(0.0), AxisReference(start, speeds=speeds), AxisReference(1.0))


def test_operator_profile_is_accelerate_hold_stop_with_reaction_delays():
    knots = operator_profile(0.2, t_start=1.0, hold=2.5, push=0.5, reaction=0.3)
    assert knots == ((0.0, 0.0), (1.3, 0.0), (1.8, 0.2), (4.1, 0.2), (4.6, 0.0))


def test_speed_reference_is_the_exact_integral_of_its_speed():
    knots = ((0.0, 0.0), (1.0, 0.5), (2.5, 0.5), (3.0, -0.1), (4.0, 0.0))
    ref = _axis(knots)
    t = np.linspace(-0.5, 6.0, 130001)
    out = ref.evaluate(t)
    speed = np.interp(t, [k[0] for k in knots], [k[1] for k in knots], left=0.0, right=0.0)
    np.testing.assert_allclose(out[:, 4], speed, atol=1e-12)
    # r from the numerical integral of the speed (trapezoid on a fine grid: exact for a
    # piecewise-linear speed up to the kinks' cells)
    r = 0.3 + np.concatenate(([0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(t))))
    np.testing.assert_allclose(out[:, 1], r, atol=1e-9)
    assert out[-1, 1] == pytest.approx(ref.x.final)
    # the slope between knots
    mid = (t > 0.1) & (t < 0.9)
    np.testing.assert_allclose(out[mid, 7], 0.5, atol=1e-12)


def test_a_shaper_on_a_speed_reference_shapes_the_speed():
    knots = operator_profile(0.2, 0.0, 2.0)
    plain = _axis(knots)
    shaped = Reference(
        AxisReference(0.0),
        AxisReference(0.3, impulses=((0.0, 0.5), (1.0, 0.5)), speeds=knots),
        AxisReference(1.0),
    )
    t = np.linspace(0.0, 5.0, 501)
    a = plain.evaluate(t)[:, 4]
    b = shaped.evaluate(t)[:, 4]
    np.testing.assert_allclose(b, 0.5 * a + 0.5 * plain.evaluate(t - 1.0)[:, 4], atol=1e-15)


def test_operator_controller_adds_the_sway_feedback():
    """An independent transcription of the assist: v = r_dot + 2 zeta sqrt(g l) theta."""
    ctrl = OperatorController(sway_damping=0.4)
    y = np.array([0.1, 0.6, 1.5, 0.05, -0.03, 0, 0, 0, 0, 0])
    ref = np.array([0, 0, 0, 0.02, 0.2, -0.1, 0, 0, 0])
    u = ctrl.evaluate(0.0, y, ref, ctrl.init()).u
    c = 2 * 0.4 * math.sqrt(9.8 * 1.5)
    np.testing.assert_allclose(u, [0.02 + c * -0.03 / 0.6, 0.2 + c * 0.05, -0.1], rtol=1e-14)
    alone = OperatorController().evaluate(0.0, y, ref, ctrl.init()).u
    assert np.array_equal(alone, ref[3:6])


def _sway(result) -> tuple[float, float]:
    """Residual sway after the move (t >= 5 s) [deg], and the last time it exceeds 0.5 deg."""
    th = np.degrees(np.hypot(result.x[:, 3], result.x[:, 4]))
    above = np.nonzero(th > 0.5)[0]
    return float(th[result.t >= 5.0].max()), float(result.t[above[-1]]) if above.size else 0.0


@pytest.fixture(scope="module")
def runs() -> dict[str, object]:
    names = ("operator", "operator_assist", "operator_shaped")
    return {n: simulate(load(str(OPERATOR / f"{n}.toml"))) for n in names}


def test_the_assists_take_the_operators_residual_sway_away(runs):
    alone, _ = _sway(runs["operator"])
    assert all(r.ok for r in runs.values())  # type: ignore[attr-defined]
    assert alone > 1.0  # the operator alone leaves the payload swinging
    for name in ("operator_assist", "operator_shaped"):
        resid, _ = _sway(runs[name])
        assert resid < 0.3 * alone, name
    # the move itself is the operator's: the trolley ends near 0.3 + 0.56 m in all three
    for r in runs.values():
        assert abs(r.x[-1, 1] - 0.86) < 0.03  # type: ignore[attr-defined]


def test_the_hoist_brake_holds_the_payload(runs):
    r = runs["operator"]
    l = r.x[:, 2]  # type: ignore[attr-defined]
    assert np.abs(l - 1.0).max() < 1e-3


@pytest.mark.parametrize(
    ("axis", "key"),
    [
        ("speeds = [[0.0, 0.0], [0.0, 0.1]]", "reference.x.speeds[1].t"),
        ("speeds = [[0.0, 0.0]]\ntarget = 0.5", "reference.x.target"),
        ("operator = { speed = 0.2, hold = 0.1 }", "reference.x.operator.hold"),
        ("speeds = [[0.0]]", "reference.x.speeds[0]"),
    ],
)
def test_bad_operator_references_are_refused_in_one_line(
    tmp_path: Path, capsys, axis: str, key: str
):
    scen = tmp_path / "s.toml"
    scen.write_text(f"duration = 0.1\n[reference.x]\n{axis}\n")
    assert main(["simulate", str(scen), "--out", str(tmp_path / "o")]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("jibsway: error:"), lines
    assert str(scen) in lines[0] and key in lines[0]
    assert not (tmp_path / "o").exists()


def test_speed_knots_refuse_moves_on_the_same_axis():
    from jibsway.model.reference import Move

    with pytest.raises(InputError, match="not both"):
        AxisReference(0.0, (Move(1.0),), speeds=((0.0, 0.0),))
