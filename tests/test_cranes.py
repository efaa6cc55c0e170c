"""Real-scale cranes: Froude similarity (``jibsway.scenario.similarity``) and the shipped
``cranes/`` scenarios."""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from jibsway.cli import main
from jibsway.engine.simulate import simulate
from jibsway.errors import InputError
from jibsway.scenario.loader import build, load
from jibsway.scenario.shipped import names
from jibsway.scenario.similarity import rescale_controller, rescale_scenario

LAM, MU = 60.0, 1500.0  # the flat-top's scales
SHORT = "duration=4.0"
# Tolerances of the similarity check, measured (2026-12-24) at 1e-15 (pd), 2e-12 (lqr),
# 3e-12 (gslqi), 1e-11 (lqi, whose Riccati solve sees numbers 1e12 apart) on theta [rad],
# and relative errors of the states up to 2e-9 of each column's largest value.
THETA_TOL = 1e-9  # rad
STATE_RTOL = 1e-7  # of each column's largest |value|


def _runs(kind: str, lam: float, mu: float, given: dict | None = None, edit=None, sets=()):
    lab = load("paper/fig2", [f'controller.kind="{kind}"', SHORT, *sets])
    scaled = rescale_scenario(lab.resolved, lam, mu, given)
    if edit is not None:
        edit(scaled.data)
    big = build(scaled.data)
    return scaled, simulate(lab.system, lab.options), simulate(big.system, big.options)


def _dimensionless_error(a, b, lam: float) -> tuple[float, float, float]:
    """Largest |t_b / tau - t_a| [s], |theta_b - theta_a| [rad] and relative state error."""
    tau = math.sqrt(lam)
    # alpha, x, l, theta1, theta2 and their rates: rad, m, m, rad, rad; rad/s, m/s, ...
    scale = np.array([1, lam, lam, 1, 1, 1 / tau, lam / tau, lam / tau, 1 / tau, 1 / tau])
    assert a.t.shape == b.t.shape
    d = b.x / scale - a.x
    dt = float(np.max(np.abs(b.t / tau - a.t)))
    theta = float(np.max(np.abs(d[:, 3:5])))
    rel = float(np.max(np.max(np.abs(d), axis=0) / np.max(np.abs(a.x), axis=0).clip(1e-12)))
    return dt, theta, rel


@pytest.mark.parametrize("kind", ["pd", "lqr", "lqi", "gslqi"])
def test_fig2_rescaled_gives_the_same_dimensionless_trajectory(kind):
    scaled, a, b = _runs(kind, LAM, MU)
    assert scaled.exact and a.status == b.status and a.ok
    assert np.max(np.abs(a.x[:, 3:5])) > 0.01  # the check sees a real swing (rad)
    dt, theta, rel = _dimensionless_error(a, b, LAM)
    assert dt < 1e-12
    assert theta < THETA_TOL
    assert rel < STATE_RTOL


def test_rasmc_is_exactly_similar_under_a_mass_scaling():
    scaled, a, b = _runs("rasmc", 1.0, MU)
    assert scaled.exact
    _, theta, rel = _dimensionless_error(a, b, 1.0)
    assert theta < THETA_TOL and rel < STATE_RTOL


def test_the_check_sees_a_wrong_rule():
    """A gain scaled by the mass alone (kp of the trolley as if N/m were N) breaks it."""

    def naive(data):
        data["controller"]["kp"][1] *= LAM  # undo the rule's 1 / lam

    _, a, b = _runs("pd", LAM, MU, edit=naive)
    _, theta, rel = _dimensionless_error(a, b, LAM)
    assert rel > 1e-3 and theta > 1e3 * THETA_TOL


def test_rasmc_at_scale_needs_its_mixed_keys_and_is_marked_inexact():
    table = load("paper/fig2").resolved["controller"]
    with pytest.raises(InputError) as err:
        rescale_controller(table, LAM, MU)
    line = err.value.line()
    assert line.startswith("similarity: controller.epsilon: has no similarity rule at lam != 1")
    assert "\n" not in line
    r = rescale_controller(table, LAM, MU, {"epsilon": 0.5, "friction_epsilon": 0.02})
    assert not r.exact and any("not exactly similar" in n for n in r.notes)
    assert r.data["epsilon"] == 0.5 and r.data["m_bar"] == 0.5 * MU
    # k [1/s] scales by 1 / sqrt(lam), f1_bar of the slew [N m] by mu lam
    assert r.data["k"][0] == pytest.approx(0.19 / math.sqrt(LAM), rel=1e-15)
    assert r.data["f1_bar"][0] == pytest.approx(1.0 * MU * LAM, rel=1e-15)


@pytest.mark.parametrize(
    ("call", "start"),
    [
        (lambda t: rescale_controller(t, 0.0, 1.0), "similarity: lam: must be a finite number > 0"),
        (
            lambda t: rescale_controller(t, -2.0, 1.0),
            "similarity: lam: must be a finite number > 0",
        ),
        (lambda t: rescale_controller(t, 2.0, 0.0), "similarity: mu: must be a finite number > 0"),
        (lambda t: rescale_controller(t, math.nan, 1.0), "similarity: lam: must be"),
        (lambda t: rescale_controller(t, math.inf, 1.0), "similarity: lam: must be"),
        (
            lambda t: rescale_controller({**t, "foo": 1.0}, 2.0, 1.0),
            "similarity: controller.foo: has no similarity rule for kind 'pd'",
        ),
        (
            lambda t: rescale_controller({"kind": "smc"}, 2.0, 1.0),
            "similarity: controller.kind: 'smc' has no similarity rule",
        ),
        (
            lambda t: rescale_controller({"kind": "rasmc", "variant": "consistent"}, 2.0, 1.0),
            "similarity: controller.variant: no similarity rule",
        ),
        (
            lambda t: rescale_controller(t, 2.0, 1.0, {"nope": 1.0}),
            "similarity: given: names keys the table does not hold: nope",
        ),
    ],
)
def test_bad_similarity_input_is_refused_in_one_line(call, start):
    table = load("paper/fig2", ['controller.kind="pd"']).resolved["controller"]
    with pytest.raises(InputError) as err:
        call(table)
    assert start in err.value.line() and "\n" not in err.value.line()


def test_a_scenario_part_without_a_rule_is_refused():
    resolved = load("paper/fig2", ['controller.kind="pd"']).resolved
    turbulent = {**resolved, "wind": {"enabled": True, "model": "turbulent", "speed": 10.0}}
    with pytest.raises(InputError, match=r"^similarity: wind.model: only \"force\" wind"):
        rescale_scenario(turbulent, LAM, MU)
    with pytest.raises(InputError, match=r"^similarity: atol: has no similarity rule"):
        rescale_scenario({**resolved, "method": "dop853"}, LAM, MU)
    with pytest.raises(InputError, match=r"^similarity: plant.rope: has no similarity rule"):
        rescale_scenario({**resolved, "plant": {**resolved["plant"], "rope": 1.0}}, LAM, MU)


# The shipped cranes: what their files cite ([D] datasheet, [C] the class' datasheets).
CRANES = {
    "potain_mdt178": {
        "jib": 60.0,  # [D] m
        "max_load": 8000.0,  # [D] kg
        "tip_load": 1500.0,  # [D] kg at the jib's end
        "hook_height": 67.0,  # [D] m, the tall configuration
        "trolley_speed": 100.0 / 60,  # [C] m/s
        "hoist_speed": 100.0 / 60,  # [C] m/s, light load
        "slew_speed": 0.8 * 2 * math.pi / 60,  # [C] rad/s
        "scales": (60.0, 1500.0),
    },
    "potain_md560b": {
        "jib": 80.0,  # [C] m
        "max_load": 25000.0,  # [D] kg, the 25 t version
        "tip_load": 550e3 / 80.0,  # [D] 550 t m over the jib: an upper bound at the tip
        "hook_height": 77.0,  # [E] m
        "trolley_speed": 100.0 / 60,
        "hoist_speed": 100.0 / 60,
        "slew_speed": 0.6 * 2 * math.pi / 60,
        "scales": (50.0, 6000.0),
    },
}
SCENARIOS = [f"cranes/{c}_{k}" for c in CRANES for k in ("rasmc", "gslqi")]


def test_the_crane_scenarios_are_shipped():
    assert set(SCENARIOS) <= set(names())


@pytest.mark.parametrize("name", SCENARIOS)
def test_a_crane_scenario_is_within_its_datasheet(name):
    crane = CRANES[name.split("/")[1].rsplit("_", 1)[0]]
    sc = load(name)
    r = sc.resolved
    plant, lim, act = r["plant"], r["limits"], r["actuator"]
    g = plant["g"]
    assert plant["m"] <= crane["max_load"]
    assert lim["x_max"] <= crane["jib"] and lim["l_max"] < crane["hook_height"]
    ref = {axis: r["reference"][axis] for axis in ("alpha", "x", "l")}
    x_end = ref["x"]["moves"][-1]["target"]
    # the payload at the move's end within the load chart's straight line through the tip
    assert plant["m"] * x_end <= crane["tip_load"] * crane["jib"] + 1e-9
    assert lim["x_min"] <= r["initial"]["x"] and x_end <= lim["x_max"]
    for axis, top in (("x", "trolley_speed"), ("l", "hoist_speed"), ("alpha", "slew_speed")):
        move = ref[axis]["moves"][0]
        dist = abs(move["target"] - ref[axis]["start"])
        dist = math.radians(dist) if axis == "alpha" else dist
        assert 2 * dist / move["t_d"] <= crane[top]  # the cycloid's peak speed
    for rope in (r["initial"]["l"], ref["l"]["moves"][-1]["target"]):
        assert 10.0 <= 2 * math.pi * math.sqrt(rope / g) <= 20.0  # swing periods [s]
    assert act["Fl_max"] >= 1.05 * crane["max_load"] * g  # the hoist holds its rated load
    assert plant["m"] + plant["Mt"] < crane["max_load"]  # a hook block lighter than a load


@pytest.mark.parametrize("name", SCENARIOS)
def test_a_crane_scenarios_controller_is_the_rescaled_fig2_table(name):
    crane = CRANES[name.split("/")[1].rsplit("_", 1)[0]]
    sc = load(name)
    kind = sc.resolved["controller"]["kind"]
    lab = load("paper/fig2", [f'controller.kind="{kind}"']).resolved["controller"]
    given = None
    if kind == "rasmc":  # the two keys without a rule, as the file gives them
        given = {k: sc.resolved["controller"][k] for k in ("epsilon", "friction_epsilon")}
    r = rescale_controller(lab, *crane["scales"], given)
    assert r.data == sc.resolved["controller"]
    # the task is fig2's at the length scale
    lam = crane["scales"][0]
    for axis, lab_target in (("x", 0.8), ("l", 1.0)):
        target = sc.resolved["reference"][axis]["moves"][-1]["target"]
        assert target == pytest.approx(lam * lab_target)


@pytest.mark.parametrize("name", SCENARIOS)
def test_a_crane_scenario_runs(name, tmp_path):
    out = tmp_path / "o"
    assert main(["simulate", name, "--out", str(out), "-q", "--set", "duration=2.0"]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["status"] == "completed" and metrics["events"] == []


def test_the_rescaled_rasmc_at_a_coarse_step_is_a_failure_never_reached():
    """At 5 ms the rescaled RASMC's loop diverges on the crane (its files use 1 ms): the run
    must end as a failure, whatever the step check said of the step."""
    sets = ["dt=0.005", "duration=5.0", *(f"actuator.{k}_max=inf" for k in ("T", "Fx", "Fl"))]
    sc = load("cranes/potain_mdt178_rasmc", sets)
    result = simulate(sc.system, sc.options)
    assert result.status.value != "completed" or result.events, result.message


def test_disturbances_drives_sensor_and_sampling_rescale_exactly():
    """Every section's rules at once: force disturbances, drive saturation and rate limits,
    a sensor delay with noise, sampled control and the Stribeck speed."""
    sets = [
        'mode="sampled"',
        "control_dt=0.005",
        "sensor.delay=0.002",
        "sensor.noise.theta1=0.01",
        "sensor.noise.x=0.0001",
        "actuator.T_max=2.5",
        "actuator.Fx_max=4.5",
        "actuator.Fl_rate=200.0",
        "friction.x.fs=5.0",
        'disturbance.parts=[{dof="x", kind="sine", amplitude=0.5, frequency=0.5, start=1.0, '
        'end=3.0}, {dof="theta1", kind="pulse", amplitude=0.2, period=1.0, width=0.1}]',
    ]
    _, a, b = _runs("pd", LAM, MU, edit=None, sets=sets)
    assert a.ok and b.ok
    assert np.max(np.abs(a.u[:, 1])) == pytest.approx(4.5)  # the trolley drive saturates
    np.testing.assert_allclose(b.u / [LAM * MU, MU, MU], a.u, rtol=1e-9, atol=1e-9)
    _, theta, rel = _dimensionless_error(a, b, LAM)
    assert theta < THETA_TOL and rel < STATE_RTOL


# ------------------------------------------------ a campaign at scale: `similarity = {...}`

LEAGUE = "scenarios/league/mdt178.toml"
LEAGUE_KEYS = frozenset({"cost", "bootstrap", "metrics"})


def _spec_text(tmp_path, body: str):
    from jibsway.scenario.shipped import locate

    base = locate("cranes/potain_mdt178_gslqi", "scenario")
    p = tmp_path / "spec.toml"
    p.write_text(f'scenario = "{base}"\nsamples = 1\n' + body)
    return p


def test_a_league_at_scale_runs_the_cranes_own_controllers():
    """The league's gslqi and rasmc are the crane files' controllers: the same lab defaults
    rescaled, resolved against the lab's task (an LQI's operating point is the crane's
    targets, 48 m and 60 m, not the lab's default scaled twice)."""
    from jibsway.campaign.spec import load_spec

    spec = load_spec(LEAGUE, extra_keys=LEAGUE_KEYS)
    for name in ("gslqi", "rasmc"):
        own = load(f"cranes/potain_mdt178_{name}").resolved["controller"]
        got = spec.controller(name).table()
        assert got == own, name
    for name in ("lqr", "lqi", "gslqi"):
        assert spec.controller(name).options["operating_point"][1:] == [48.0, 60.0]


def test_a_pd_rescales_by_the_dimensions_of_its_gains(tmp_path):
    """kp [N m/rad, N/m, N/m] and kd [N m s/rad, N s/m, N s/m] under Froude similarity
    (force ~ mu, length ~ lam, time ~ sqrt(lam)): kp ~ (mu lam, mu / lam, mu / lam),
    kd ~ (mu lam^1.5, mu / sqrt(lam), mu / sqrt(lam)); an entry's own option scales too."""
    from jibsway.campaign.spec import load_spec
    from jibsway.controllers import PDController

    lam, mu = 4.0, 9.0
    p = _spec_text(
        tmp_path,
        f"similarity = {{ length = {lam}, mass = {mu} }}\n"
        'controllers = ["pd", { name = "stiff", kind = "pd", kp = [2.0, 3.0, 5.0] }]\n',
    )
    spec = load_spec(p)
    lab = PDController()
    kp_f = np.array([mu * lam, mu / lam, mu / lam])
    kd_f = np.array([mu * lam**1.5, mu / lam**0.5, mu / lam**0.5])
    got = spec.controller("pd").options
    np.testing.assert_allclose(got["kp"], np.asarray(lab.kp) * kp_f, rtol=1e-14)
    np.testing.assert_allclose(got["kd"], np.asarray(lab.kd) * kd_f, rtol=1e-14)
    np.testing.assert_allclose(spec.controller("stiff").options["kp"], [2.0, 3.0, 5.0] * kp_f)


@pytest.mark.parametrize(
    ("body", "start"),
    [
        ('controllers = [{ kind = "pd", given = { kp = [1, 1, 1] } }]\n', "controllers[0].given"),
        ('similarity = { length = 0.0, mass = 1.0 }\ncontrollers = ["pd"]\n', "similarity.length"),
        ('similarity = { length = 2.0 }\ncontrollers = ["pd"]\n', "similarity"),
        ('similarity = { length = 2.0, mass = 1.0 }\ncontrollers = ["smc"]\n', "controller.kind"),
        (
            'similarity = { length = 2.0, mass = 1.0 }\ncontrollers = ["pd"]\n'
            '[vary]\n"controller.kp" = { uniform = [1.0, 2.0] }\n',
            "similarity",
        ),
    ],
)
def test_a_bad_similarity_table_is_refused_in_one_line(tmp_path, body, start):
    from jibsway.campaign.spec import load_spec

    p = _spec_text(tmp_path, body)
    with pytest.raises(InputError) as err:
        load_spec(p)
    line = err.value.line()
    assert f"{p}: {start}" in line and "\n" not in line, line


def test_a_sweep_at_scale_refuses_bad_similarity_with_status_2(tmp_path, capsys):
    p = _spec_text(tmp_path, 'similarity = { length = -1.0, mass = 1.0 }\ncontrollers = ["pd"]\n')
    assert main(["sweep", str(p), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "similarity.length" in err[0]
    assert not (tmp_path / "o").exists()


ELASTIC_LEAGUE = "scenarios/league/mdt178_elastic.toml"
ROPE_KEYS = ("rope.model", "rope.stiffness_EA", "rope.damping_ratio", "rope.drum_mass")


def test_the_elastic_league_is_the_league_at_scale_on_an_elastic_rope():
    """Paired with ./mdt178.toml draw by draw: the same controllers, draws, seed and cost;
    only the rope differs (so the two leagues' tables compare the rope, nothing else)."""
    from jibsway.campaign.spec import load_spec

    rigid = load_spec(LEAGUE, extra_keys=LEAGUE_KEYS)
    elastic = load_spec(ELASTIC_LEAGUE, extra_keys=LEAGUE_KEYS)
    assert [(c.name, c.table(), c.settings) for c in elastic.controllers] == [
        (c.name, c.table(), c.settings) for c in rigid.controllers
    ]
    files = [tomllib.loads(Path(f).read_text(encoding="utf-8")) for f in (LEAGUE, ELASTIC_LEAGUE)]
    for key in ("scenario", "similarity", "samples", "seed", "metrics", "vary", "cost"):
        assert files[1][key] == files[0][key], key
    assert [elastic.draw(s) for s in range(3)] == [rigid.draw(s) for s in range(3)]
    assert {k: v for k, v in elastic.fixed.items() if k not in ROPE_KEYS} == rigid.fixed
    assert elastic.fixed["rope.model"] == "elastic"


def test_the_elastic_leagues_payload_starts_hanging_on_its_rope():
    """The first draw's run starts at rest with the payload's weight on the rope: the
    tension at t = 0 is m g (m the draw's payload, 2040 kg, which the controllers' 1500 kg
    model does not know), not a snatch or a slack start; tolerance 1e-6 relative.  After
    it, the hoist's force (the controller's gravity compensation for its 1500 kg) lets the
    payload down: the tension falls towards that force but the rope stays taut."""
    from jibsway.campaign.spec import load_spec

    spec = load_spec(ELASTIC_LEAGUE, extra_keys=LEAGUE_KEYS)
    run = next(r for r in spec.runs() if r.controller == "pd")
    doc = spec.document(run)
    doc["duration"] = 0.2
    sc = build(doc)
    assert sc.system.rope.elastic
    result = simulate(sc.system, sc.options)
    m, g = doc["plant"]["m"], doc["plant"]["g"]
    assert result.status.value == "completed", result.message
    np.testing.assert_allclose(result.column("rope_tension")[0], m * g, rtol=1e-6)
    assert np.all(result.column("rope_tension") > 0.0)
