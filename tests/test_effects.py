"""Each shipped real-equipment effect acts, and `jibsway robustness` tabulates them."""

from __future__ import annotations

import math

import numpy as np
import pytest

from jibsway.analysis.metrics import table2_row
from jibsway.cli import main
from jibsway.engine import simulate
from jibsway.reproduce import scenario_dir
from jibsway.reproduce.robustness import effects_dir
from jibsway.scenario import load

EFFECTS = (
    "delay",
    "quantization",
    "rate_limit",
    "sampled",
    "saturation",
    "sensor_noise",
    "stribeck",
    "turbulence",
    "wind",
)


def run(file, kind: str, *sets: str):
    scen = load(file, [f'controller.kind="{kind}"', *sets])
    result = simulate(scen.system, scen.options)
    return scen, result, table2_row(result, scen.system.reference)


def fig2(kind: str):
    return run(scenario_dir() / "fig2.toml", kind)


def effect(name: str, kind: str, *sets: str):
    return run(effects_dir() / f"{name}.toml", kind, *sets)


def test_every_effect_has_a_shipped_scenario():
    assert sorted(p.stem for p in effects_dir().glob("*.toml")) == sorted(EFFECTS)


def test_saturation_bounds_the_applied_input_and_slows_positioning():
    scen, result, m = effect("saturation", "smc")
    limits = np.array(scen.system.actuator.max_abs)
    assert np.all(np.abs(result.u) <= limits + 1e-12)
    assert np.any(np.abs(result.u_cmd) > limits)
    _, _, base = fig2("smc")
    assert math.isnan(m["t_r_alpha"]) or m["t_r_alpha"] > base["t_r_alpha"]


def test_rate_limit_bounds_the_slope_and_lets_the_swing_grow():
    scen, result, m = effect("rate_limit", "smc")
    rates = np.array(scen.system.actuator.max_rate)
    slope = np.abs(np.diff(result.u, axis=0)) / scen.options.dt
    assert np.all(slope <= rates * (1 + 1e-9))
    _, _, base = fig2("smc")
    assert m["theta1m_deg"] > base["theta1m_deg"]


def test_sensor_noise_raises_rasmc_chattering():
    _, _, m = effect("sensor_noise", "rasmc")
    _, _, base = fig2("rasmc")
    assert m["T_chattering"] > 100 * base["T_chattering"]


def test_quantization_makes_the_controller_see_encoder_counts():
    scen, result, _ = effect("quantization", "pd")
    step = scen.system.sensor.quantization[1]  # trolley position resolution [m]
    ref = scen.system.reference.evaluate(result.t)
    measured_x = result.column("e_x") + ref[:, 1]  # pd logs e = y - r
    counts = measured_x / step
    assert np.abs(counts - np.round(counts)).max() < 1e-6
    assert np.abs(result.x[:, 1] / step - np.round(result.x[:, 1] / step)).max() > 0.1


def test_a_20_ms_delay_destabilizes_the_fast_sliding_mode_laws_but_not_lqr():
    for kind in ("smc", "rasmc"):
        _, result, _ = effect("delay", kind)
        assert not result.ok
    _, lqr, _ = effect("delay", "lqr")
    assert lqr.ok


def test_sampled_control_holds_inputs_and_is_flagged_for_the_fast_laws():
    scen, result, _ = effect("sampled", "rasmc")
    every = scen.options.control_every
    u = result.u[: (result.t.size - 1) // every * every].reshape(-1, every, 3)
    assert np.all(u == u[:, :1, :])
    assert any("control_dt" in w for w in result.warnings)


def test_static_friction_costs_lqr_positioning():
    _, _, m = effect("stribeck", "lqr")
    _, _, base = fig2("lqr")
    assert m["e_s_alpha_deg"] > base["e_s_alpha_deg"] + 0.1


@pytest.mark.parametrize("kind", ["rasmc", "smc", "lqr", "asrc"])
def test_wind_makes_every_controller_swing_more(kind):
    _, _, m = effect("wind", kind)
    _, _, base = fig2(kind)
    assert m["theta1m_deg"] > base["theta1m_deg"] + 0.5


@pytest.mark.parametrize("kind", ["pd", "rasmc", "smc", "lqr", "asrc"])
def test_turbulent_wind_makes_every_controller_swing_more(kind):
    _, result, m = effect("turbulence", kind)
    _, _, base = fig2(kind)
    assert result.ok
    assert m["theta1m_deg"] > base["theta1m_deg"] + 0.5


@pytest.mark.slow
def test_robustness_command_tabulates_every_effect_and_controller(tmp_path):
    out = tmp_path / "rob"
    assert main(["robustness", "--out", str(out), "--duration", "2.0", "-q"]) == 0
    rows = (out / "robustness.csv").read_text().splitlines()
    # the four controllers, the two variants of reproduce (rasmc-tuned, rasmc-consistent)
    # and the three baselines
    assert len(rows) == 1 + (len(EFFECTS) + 1) * 9
    text = (out / "ROBUSTNESS.md").read_text()
    for name in EFFECTS:
        assert f"**{name}**" in text
