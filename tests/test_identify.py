"""jibsway identify: recovery of known parameters from noisy synthetic records, flags for
what a record cannot determine, targets, failed runs inside a fit, and bad input refused
before anything runs."""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from jibsway.analysis.metrics import table2_row
from jibsway.cli import main
from jibsway.engine import simulate
from jibsway.errors import InputError
from jibsway.identify.data import estimate_noise, read_record
from jibsway.identify.fit import _Problem, fit, sampled, simulate_record
from jibsway.identify.record import synthetic_record
from jibsway.identify.spec import load_spec
from jibsway.output import csv_text
from jibsway.scenario import apply_overrides, build, load

ROOT = Path(__file__).resolve().parents[1]

TRUTH = {"plant.m": 1.3, "friction.alpha.f1": 2.5, "friction.x.f1": 3.2, "friction.l.f1": 1.6}

BASE = """
duration = {duration}
mode = "sampled"
control_dt = 0.01
[controller]
kind = "pd"
{extra}
"""


def write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def make_record(
    tmp: Path,
    seed: int,
    duration: float = 8.0,
    noise: float = 2e-4,
    extra: str = "",
    **truth: float,
) -> Path:
    """A record of the base scenario with the true values ``truth`` (dotted keys)."""
    doc = tomllib.loads(BASE.format(duration=duration, extra=extra))
    sc = build(apply_overrides(doc, [f"{k}={v}" for k, v in (truth or TRUTH).items()]), "<truth>")
    cols, table, result = synthetic_record(sc, every=0.01, noise=noise, seed=seed)
    assert result.ok
    path = tmp / f"record{seed}.csv"
    path.write_text(csv_text(cols, table))
    return path


def spec_for(tmp: Path, record: Path, fit_table: str, duration: float = 8.0, **top: object) -> Path:
    write(tmp / "base.toml", BASE.format(duration=duration, extra=top.pop("extra", "")))
    lines = ['scenario = "base.toml"'] + [f"{k} = {v}" for k, v in top.items()]
    lines += ["[fit]", fit_table, "[data]", f'files = ["{record.name}"]']
    return write(tmp / "spec.toml", "\n".join(lines) + "\n")


FIT4 = """
"friction.alpha.f1" = [0.5, 6.0]
"friction.x.f1" = [1.0, 10.0]
"friction.l.f1" = [0.5, 6.0]
"plant.m" = [0.3, 3.0]
"""


# --------------------------------------------------------------------------- recovery


@pytest.mark.slow
@pytest.mark.parametrize("seed", [11, 12, 13])
def test_recovers_friction_and_mass_from_a_noisy_8s_record(tmp_path, seed):
    record = make_record(tmp_path, seed)
    result = fit(load_spec(spec_for(tmp_path, record, FIT4, starts=2, seed=seed)), workers=2)
    assert result.status == "converged"
    for e in result.estimates:
        true = TRUTH[e.key]
        assert abs(e.value - true) <= 0.05 * true, e
        assert abs(e.value - true) <= 3 * e.stderr, e
        assert 0 < e.stderr < 0.01 * true  # a real standard error, small for this record
        assert e.identifiable and not e.at_bound
    assert not result.unidentifiable
    # the noise levels are estimated from the record: 2e-4 on every signal
    for s in result.signals:
        assert s.estimated and s.noise == pytest.approx(2e-4, rel=0.15)
        assert s.rms_residual == pytest.approx(1.0, abs=0.15)
    assert result.residual_variance == pytest.approx(1.0, abs=0.15)
    corr = result.correlation
    np.testing.assert_allclose(corr, corr.T, atol=1e-12)
    np.testing.assert_allclose(np.diag(corr), 1.0)
    assert np.all(np.abs(corr) <= 1 + 1e-9)


def test_a_short_record_recovers_the_mass_and_the_hoist_friction(tmp_path):
    record = make_record(tmp_path, 3, duration=3.0, **{"plant.m": 1.3, "friction.l.f1": 1.6})
    fit_table = '"friction.l.f1" = [0.5, 6.0]\n"plant.m" = [0.3, 3.0]'
    spec = load_spec(spec_for(tmp_path, record, fit_table, duration=3.0, starts=1))
    result = fit(spec, workers=2)
    got = result.values
    for key in ("plant.m", "friction.l.f1"):
        e = next(e for e in result.estimates if e.key == key)
        assert abs(got[key] - TRUTH[key]) <= 0.05 * TRUTH[key]
        assert abs(got[key] - TRUTH[key]) <= 3 * e.stderr
    # the two enter the hoist almost only as m g - f1 while the rope pays out: a strong,
    # correctly signed correlation, and yet both identifiable
    k = list(spec.keys)
    assert result.correlation[k.index("plant.m"), k.index("friction.l.f1")] > 0.9
    assert all(e.identifiable for e in result.estimates)


def test_parameters_the_record_cannot_see_are_flagged_and_named(tmp_path):
    record = make_record(tmp_path, 4, duration=3.0, **{"plant.m": 1.3})
    fit_table = (
        '"plant.m" = [0.3, 3.0]\n'
        '"friction.alpha.vs" = [0.01, 0.5]\n'  # Stribeck speed, but no breakaway (fs = f1)
        '"nominal.Mt" = [1.0, 10.0]\n'  # the controller's model: the commands are replayed
    )
    result = fit(load_spec(spec_for(tmp_path, record, fit_table, duration=3.0, starts=1)), 2)
    flags = {e.key: e.identifiable for e in result.estimates}
    assert flags == {"plant.m": True, "friction.alpha.vs": False, "nominal.Mt": False}
    named = {d.text for d in result.unidentifiable}
    assert named == {"friction.alpha.vs", "nominal.Mt"}
    stderr = {e.key: e.stderr for e in result.estimates}
    assert math.isinf(stderr["nominal.Mt"]) and math.isinf(stderr["friction.alpha.vs"])
    assert abs(result.values["plant.m"] - 1.3) < 0.01


def test_two_loads_that_only_act_as_their_sum_are_flagged_as_a_combination(tmp_path):
    loads = """
[[disturbance.parts]]
dof = "x"
kind = "constant"
value = 0.3
[[disturbance.parts]]
dof = "x"
kind = "constant"
value = 0.3
"""
    record = make_record(
        tmp_path,
        5,
        duration=3.0,
        extra=loads,
        **{"disturbance.parts.0.value": 0.5, "disturbance.parts.1.value": 0.4},
    )
    fit_table = (
        '"disturbance.parts.0.value" = [-2.0, 2.0]\n"disturbance.parts.1.value" = [-2.0, 2.0]'
    )
    spec = load_spec(spec_for(tmp_path, record, fit_table, duration=3.0, starts=1, extra=loads))
    result = fit(spec, workers=2)
    assert not any(e.identifiable for e in result.estimates)
    (d,) = result.unidentifiable
    c = d.coefficients
    # equal relative changes of opposite sign leave the sum (0.3 + 0.3) unchanged
    assert c["disturbance.parts.0.value"] == pytest.approx(1.0)
    assert c["disturbance.parts.1.value"] == pytest.approx(-1.0, abs=1e-3)
    assert d.text == "disturbance.parts.0.value - disturbance.parts.1.value"
    # while the sum, which the record does determine, is recovered
    total = result.values["disturbance.parts.0.value"] + result.values["disturbance.parts.1.value"]
    assert total == pytest.approx(0.9, abs=0.01)


def test_a_run_that_fails_inside_a_fit_scores_the_penalty_and_the_fit_goes_on(tmp_path):
    record = make_record(tmp_path, 6, duration=3.0, **{"plant.m": 1.3})
    spec = load_spec(spec_for(tmp_path, record, '"plant.m" = [0.3, 3.0]', duration=3.0, starts=1))
    problem = _Problem(spec, 1)
    try:
        r = problem(np.array([0.3]))  # a 0.3 kg payload under a 1.3 kg hold force: it flies
    finally:
        problem.close()
    assert np.count_nonzero(r == spec.penalty) > 0.5 * r.size
    # from the base's 1 kg the whole record fails the same way; the fit still finds 1.3 kg
    result = fit(spec, workers=1)
    assert result.values["plant.m"] == pytest.approx(1.3, rel=0.01)


def test_noise_estimate_of_a_smooth_signal(tmp_path):
    t = np.linspace(0, 8, 801)
    rng = np.random.default_rng(0)
    y = 0.3 + 0.5 * (t - np.sin(2 * np.pi * t / 8) * 8 / (2 * np.pi)) / 8
    for sigma in (2e-4, 1e-3):
        # one estimate scatters by about 5 %; 40 of them average out to the truth
        e = np.array([estimate_noise(y + rng.normal(0, sigma, t.size)) for _ in range(40)])
        assert np.mean(e) == pytest.approx(sigma, rel=0.03)
        assert np.std(e) < 0.1 * sigma
    # the signal itself (a 0.5 m cycloidal move sampled at 100 Hz) passes for a noise of
    # only 2 % of the smaller level above
    assert estimate_noise(y) < 0.02 * 2e-4


def test_record_command_is_reproducible_and_replays_exactly(tmp_path):
    scen = write(tmp_path / "s.toml", BASE.format(duration=2.0, extra=""))
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    for out in (a, b):
        assert main(["record", str(scen), "--out", str(out), "--seed", "3", "-q"]) == 0
    assert a.read_bytes() == b.read_bytes()
    rec = read_record(a, noise={s: 2e-4 for s in ("alpha", "x", "l", "theta1", "theta2")})
    truth = simulate(load(scen).system, load(scen).options)
    rows = np.arange(0, truth.t.size, 10)
    noise = rec.values - truth.x[rows][:, :5]
    assert np.std(noise) == pytest.approx(2e-4, rel=0.1)
    # noise-free, the replay of the recorded commands is the run itself, bit for bit
    assert main(["record", str(scen), "--out", str(a), "--noise", "0", "-q"]) == 0
    write(
        tmp_path / "sp.toml",
        'scenario = "s.toml"\n[fit]\n"plant.m" = [0.5, 2]\n[data]\nfiles = ["a.csv"]\n',
    )
    spec = load_spec(tmp_path / "sp.toml")
    rec = spec.records[0]
    replayed = sampled(simulate_record(spec, [1.0], rec), rec)
    np.testing.assert_array_equal(replayed, rec.values)


# --------------------------------------------------------------------------- targets


def test_targets_recover_a_friction_from_a_metric_of_two_controllers(tmp_path):
    base = write(
        tmp_path / "base.toml",
        "duration = 3.0\n[reference.alpha]\ntarget = 30.0\nt_d = 2.0\n"
        "[reference.x]\ntarget = 0.6\nt_d = 2.0\n[reference.l]\ntarget = 0.5\n",
    )
    # the targets: what the plant with f1 = 3 N on the trolley gives, by plain simulation
    truth = load(base, ["friction.x.f1=3.0", 'controller.kind="pd"'])
    res = simulate(truth.system, truth.options)
    fx = table2_row(res, truth.system.reference)["Fx_rms"]
    soft = load(base, ["friction.x.f1=3.0", "controller={kind='pd', kp=[40.0, 20.0, 40.0]}"])
    fx_soft = table2_row(simulate(soft.system, soft.options), soft.system.reference)["Fx_rms"]
    write(
        tmp_path / "spec.toml",
        f"""
scenario = "base.toml"
controllers = ["pd", {{ name = "soft", kind = "pd", kp = [40.0, 20.0, 40.0] }}]
starts = 1
[fit]
"friction.x.f1" = [0.5, 8.0]
[[targets]]
controller = "pd"
metric = "Fx_rms"
value = {fx!r}
sigma = 0.01
[[targets]]
ratio = ["soft", "pd"]
metric = "Fx_rms"
value = {fx_soft / fx!r}
sigma = 0.01
""",
    )
    out = tmp_path / "out"
    assert main(["identify", str(tmp_path / "spec.toml"), "--out", str(out), "-q"]) == 0
    doc = json.loads((out / "identify.json").read_text())
    assert doc["parameters"]["friction.x.f1"]["value"] == pytest.approx(3.0, rel=0.01)
    assert [t["label"] for t in doc["targets"]] == ["pd Fx_rms", "soft/pd Fx_rms"]
    assert doc["targets"][0]["fitted"] == pytest.approx(fx, rel=1e-3)
    assert (out / "fit_targets.png").stat().st_size > 0


def test_identified_toml_runs_with_simulate_and_has_the_fitted_values(tmp_path):
    record = make_record(tmp_path, 7, duration=2.0, **{"plant.m": 1.3})
    spec = spec_for(tmp_path, record, '"plant.m" = [0.3, 3.0]', duration=2.0, starts=1)
    out = tmp_path / "out"
    assert main(["identify", str(spec), "--out", str(out), "-q"]) == 0
    doc = json.loads((out / "identify.json").read_text())
    m = doc["parameters"]["plant.m"]
    assert set(m) >= {"value", "stderr", "identifiable"} and doc["status"] == "converged"
    assert load(out / "identified.toml").system.plant.m == m["value"]
    assert (
        main(
            [
                "simulate",
                str(out / "identified.toml"),
                "--out",
                str(tmp_path / "r"),
                "-q",
                "--no-view",
            ]
        )
        == 0
    )
    assert (out / "fit_record7.png").stat().st_size > 0
    sim = np.loadtxt(out / "simulated_record7.csv", delimiter=",", skiprows=1)
    assert sim.shape == (201, 6)


# --------------------------------------------------------------------------- bad input


def _bad(tmp: Path, capsys, spec: Path) -> str:
    out = tmp / "never"
    code = main(["identify", str(spec), "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1, err
    assert not out.exists()  # refused before anything ran or was written
    return err[0]


@pytest.mark.parametrize(
    ("fit_table", "key", "words"),
    [
        ('"plant.mass" = [0.3, 3.0]', "fit.plant.mass", "unknown key"),
        ('"controller.kind" = [0.3, 3.0]', "fit.controller.kind", "not the controller"),
        ('"mode" = [0.0, 1.0]', "fit.mode", "not a number"),
        ('"seed" = [0, 10]', "fit.seed", "integer"),
        ('"wind.components" = [1, 60]', "fit.wind.components", "integer"),
        ('"plant.m" = [1.5, 3.0]', "fit.plant.m", "exclude"),
        ('"plant.m" = [3.0, 0.3]', "fit.plant.m", "min < max"),
        ('"plant.m" = ["a", 3.0]', "fit.plant.m", "two finite numbers"),
        ('"plant.m" = [0.0, 3.0]', "fit.plant.m", "refuses the bound 0"),
    ],
)
def test_bad_fit_keys_are_refused_in_one_line(tmp_path, capsys, fit_table, key, words):
    record = make_record(tmp_path, 1, duration=1.0)
    line = _bad(tmp_path, capsys, spec_for(tmp_path, record, fit_table, duration=1.0))
    assert str(tmp_path / "spec.toml") in line and f"{key}:" in line and words in line


GOOD = "0,0,0,-9.8,0.26,0.3\n0.01,0,0,-9.8,0.26,0.3\n0.02,0,0,-9.8,0.26,0.3\n"


@pytest.mark.parametrize(
    ("text", "key", "words"),
    [
        ("t,T,Fx,alpha\n0,0,0,0.26\n0.01,0,0,0.26\n0.02,0,0,0.26\n", "Fl", "missing column"),
        ("t,T,Fx,Fl\n0,0,0,0\n0.01,0,0,0\n0.02,0,0,0\n", "(header)", "no measured state"),
        ("t,T,Fx,Fl,alpha,x\n" + GOOD.replace("0.01,", "0.03,", 1), "t", "out of order"),
        ("t,T,Fx,Fl,alpha,x\n" + GOOD.replace("0.02,", "0.01,", 1), "t", "duplicate time"),
        ("t,T,Fx,Fl,alpha,x\n" + GOOD.replace("0.01,", "nan,", 1), "t", "line 3"),
        ("t,T,Fx,Fl,alpha,x\n" + GOOD.replace("0.01,", ",", 1), "t", "required"),
        ("t,T,Fx,Fl,alpha,x\n" + GOOD.replace("-9.8", "inf", 1), "Fl", "finite"),
        ("t,T,Fx,Fl,alpha,x\n" + GOOD.replace("0.26", "abc", 1), "alpha", "not a number"),
        ("t,T,Fx,Fl,alpha,x\n" + GOOD.replace("0,0,0", "-1,0,0", 1), "t", ">= 0"),
        ("t,T,Fx,Fl,alpha,alpha\n" + GOOD, "alpha", "more than once"),
    ],
)
def test_bad_records_are_refused_in_one_line(tmp_path, capsys, text, key, words):
    record = write(tmp_path / "rec.csv", text)
    line = _bad(tmp_path, capsys, spec_for(tmp_path, record, '"plant.m" = [0.3, 3.0]', 1.0))
    assert str(record) in line and f"{key}:" in line and words in line


def test_a_signal_the_record_lacks_is_refused(tmp_path, capsys):
    record = write(tmp_path / "rec.csv", "t,T,Fx,Fl,alpha,x\n" + GOOD)
    spec = spec_for(tmp_path, record, '"plant.m" = [0.3, 3.0]', 1.0)
    write(spec, spec.read_text() + 'signals = ["alpha", "theta1"]\n')
    line = _bad(tmp_path, capsys, spec)
    assert str(record) in line and "theta1: missing column" in line


TARGETS = """
scenario = "base.toml"
controllers = ["pd", "lqr"]
[fit]
"friction.x.f1" = [0.5, 8.0]
[[targets]]
{target}
"""


@pytest.mark.parametrize(
    ("target", "key", "words"),
    [
        ('controller = "pd"\nmetric = "t_r_z"\nvalue = 1.0', "targets[0].metric", "unknown metric"),
        ('controller = "smc"\nmetric = "t_r_x"\nvalue = 1.0', "targets[0].controller", "unknown"),
        ('ratio = ["pd", "asrc"]\nmetric = "t_r_x"\nvalue = 1.0', "targets[0].ratio", "unknown"),
        ('controller = "pd"\nmetric = "t_r_x"', "targets[0].value", "required"),
        ('controller = "pd"\nmetric = "t_r_x"\nvalue = 1.0\nsigma = 0', "targets[0].sigma", "> 0"),
        (
            'controller = "pd"\nmetric = "t_r_x"\nvalue = 1\nweight = 1',
            "targets[0].weight",
            "unknown",
        ),
    ],
)
def test_bad_targets_are_refused_in_one_line(tmp_path, capsys, target, key, words):
    write(tmp_path / "base.toml", "duration = 1.0\n")
    spec = write(tmp_path / "spec.toml", TARGETS.format(target=target))
    line = _bad(tmp_path, capsys, spec)
    assert str(spec) in line and f"{key}:" in line and words in line


def test_spec_level_mistakes(tmp_path, capsys):
    write(tmp_path / "base.toml", "duration = 1.0\n")
    cases = {
        'scenario = "base.toml"\nstart = 3\n[fit]\n"plant.m" = [0.3, 3.0]\n': "start: unknown key",
        'scenario = "base.toml"\n[fit]\n"plant.m" = [0.3, 3.0]\n': "data: give either",
        'scenario = "base.toml"\nstarts = 0\n[fit]\n"plant.m" = [0.3, 3]\n[data]\nfiles=["a"]\n': (
            "starts: must be in [1, 100]"
        ),
    }
    for text, words in cases.items():
        spec = write(tmp_path / "spec.toml", text)
        assert words in _bad(tmp_path, capsys, spec)


def test_shipped_example_spec_loads(tmp_path):
    spec = load_spec(ROOT / "examples" / "identify" / "friction_mass.toml")
    assert spec.keys == ("friction.alpha.f1", "friction.x.f1", "friction.l.f1", "plant.m")
    (rec,) = spec.records
    assert rec.signals == ("alpha", "x", "l", "theta1", "theta2") and rec.t[-1] == 8.0
    with pytest.raises(InputError):
        load_spec(tmp_path / "missing.toml")


# --------------------------------------------------------------------------- calibration


def test_the_calibration_spec_targets_are_the_papers_numbers():
    from jibsway.identify.calibration import spec_path
    from jibsway.reproduce.claims import (
        PAPER_TH1_REDUCTION,
        PAPER_TH2_REDUCTION,
        PAPER_TR_MAX,
    )

    spec = load_spec(spec_path())
    got = {t.label: t.value for t in spec.targets}
    for name in ("smc", "lqr", "asrc"):
        assert got[f"{name} positioning_time_s"] == PAPER_TR_MAX[name]
    # RASMC's swing is (1 - r_c) times controller c's, so c / smc = (1 - r_smc) / (1 - r_c)
    for metric, reductions in (
        ("theta1m_deg", PAPER_TH1_REDUCTION),
        ("theta2m_deg", PAPER_TH2_REDUCTION),
    ):
        smc, lqr, asrc = (1 - r / 100 for r in reductions)
        assert got[f"lqr/smc {metric}"] == pytest.approx(smc / lqr, abs=1e-6)
        assert got[f"asrc/smc {metric}"] == pytest.approx(smc / asrc, abs=1e-6)
    assert spec.base["duration"] > PAPER_TR_MAX["lqr"]


@pytest.mark.slow
def test_the_shipped_calibration_equals_a_fresh_fit():
    from jibsway.identify.calibration import fit_paper_baselines, shipped

    cal = shipped()
    result = fit_paper_baselines(workers=2)
    # the fit is deterministic; the tolerance only allows for another BLAS's last bits
    assert result.values == pytest.approx(cal.values, rel=1e-6, abs=1e-9)
    assert result.cost == pytest.approx(cal.cost, rel=1e-6)
    assert [t.fitted for t in result.targets] == pytest.approx(
        [t["fitted"] for t in cal.targets], rel=1e-6
    )


FRICTION_KEYS = tuple(f"friction.{a}.{c}" for c in ("f1", "f2") for a in ("alpha", "x", "l"))


@pytest.mark.slow
def test_the_calibrated_section_of_the_report_is_computed_from_runs():
    from jibsway.identify.calibration import shipped
    from jibsway.reproduce import evaluate_claims, report_md, run_all, scenario_dir
    from jibsway.reproduce.runs import CALIBRATION_PLANTS

    rep = run_all(duration=3.0)
    c = rep.calibrated
    assert c is not None
    cal = shipped()
    # every calibrated run has the shipped friction
    for run in [*c.rep.fig2.values(), *c.rep.fig6.values(), *c.rep.fig7.values()]:
        fr = run.scenario.system.friction
        got = (fr.alpha.f1, fr.x.f1, fr.l.f1, fr.alpha.f2, fr.x.f2, fr.l.f2)
        assert got == tuple(cal.values[k] for k in FRICTION_KEYS)
    assert {r.scenario.options.duration for r in c.rep.fig2.values()} == {3.0}

    # the targets' values, against plain simulations of fig2 with the friction set
    def row(kind: str) -> dict:
        sets = [f"duration={cal.duration}", f'controller.kind="{kind}"', *cal.overrides()]
        sc = load(scenario_dir() / "fig2.toml", sets)
        return table2_row(simulate(sc.system, sc.options), sc.system.reference)

    lqr, smc = row("lqr"), row("smc")
    values = dict(zip([t.label for t in c.targets], c.values(CALIBRATION_PLANTS[1]), strict=True))
    assert values["lqr positioning_time_s"] == max(lqr["t_r_alpha"], lqr["t_r_x"])
    ratio = lqr["theta1m_deg"] / smc["theta1m_deg"]
    assert values["lqr/smc theta1m_deg"] == pytest.approx(ratio, rel=1e-12)
    # and they are what the fit found, at its start and at its end
    fitted = [t["fitted"] for t in cal.targets]
    assert c.values(CALIBRATION_PLANTS[1]) == pytest.approx(fitted, rel=1e-9)
    assert c.values(CALIBRATION_PLANTS[0]) == pytest.approx(
        [t["start"] for t in cal.targets], rel=1e-9
    )
    # the report's section shows these numbers and both sets of verdicts
    report = report_md(rep)
    section = report.split("## Plant friction calibrated to the paper's baselines\n", 1)[1]
    section = section.split("\n## ", 1)[0]
    assert f"| {max(lqr['t_r_alpha'], lqr['t_r_x']):.4g} s |" in section
    for default, calibrated in zip(evaluate_claims(rep), evaluate_claims(c.rep), strict=True):
        assert f"| {default.key}: {default.text} | {default.verdict} | {calibrated.verdict} |" in (
            section
        )


def test_a_record_with_irregular_sample_times_and_missing_values(tmp_path):
    # commands every 10 ms (the drive's rows), and measurements at other times too: rows at
    # 10 ms + 4 ms carry the held command and a measurement; some cells are not measured
    doc = tomllib.loads(BASE.format(duration=3.0, extra=""))
    sc = build(apply_overrides(doc, ["plant.m=1.3"]), "<truth>")
    truth = simulate(sc.system, sc.options)
    rng = np.random.default_rng(8)
    lines = ["t,T,Fx,Fl,alpha,theta1"]
    for k in range(0, truth.t.size - 10, 10):
        for j in (k, k + 4):
            cmd = truth.u[k]
            y = truth.x[j, [0, 3]] + rng.normal(0, 2e-4, 2)
            cells = [repr(float(v)) for v in (truth.t[j], *cmd, *y)]
            if j == k and (k // 10) % 3 == 0:
                cells[5] = ""  # theta1 not measured on every third drive row
            lines.append(",".join(cells))
    record = write(tmp_path / "irregular.csv", "\n".join(lines) + "\n")
    spec = load_spec(spec_for(tmp_path, record, '"plant.m" = [0.3, 3.0]', duration=3.0, starts=1))
    (rec,) = spec.records
    assert rec.signals == ("alpha", "theta1")
    assert np.count_nonzero(np.isnan(rec.values[:, 1])) == 100
    result = fit(spec, workers=1)
    (e,) = result.estimates
    assert abs(e.value - 1.3) <= min(0.05 * 1.3, 3 * e.stderr)
