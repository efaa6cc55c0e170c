"""jibsway tune: a problem with a known optimum, resume after kill -9 (a real process), the
study opened with optuna's own API, disjoint held-out draws, penalties, and bad input."""

from __future__ import annotations

import json
import math
import os
import signal
import sqlite3
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import numpy as np
import pytest

optuna = pytest.importorskip("optuna")

from jibsway.analysis.metrics import table2_row  # noqa: E402
from jibsway.campaign.spec import load_spec as load_sweep  # noqa: E402
from jibsway.cli import main  # noqa: E402
from jibsway.engine import simulate  # noqa: E402
from jibsway.scenario import build  # noqa: E402
from jibsway.tune.spec import load_spec  # noqa: E402
from jibsway.tune.study import Evaluator, run_tune  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]

# a frictionless 1 s trolley move: too little damping swings the payload and the force
# with it, too much fights the motion; the trolley's effort has one interior minimum
# a fast move: its swing (up to about 38 deg over the gains tried) gives the effort an
# interior optimum in the damping; the swing limit is set above it, since a run past the
# limit fails and tune scores it the penalty
BASE = """
duration = 4.0
[friction]
enabled = false
[reference.x]
target = 0.8
t_d = 1.0
[reference.alpha]
target = 15.0
[reference.l]
target = 0.5
[controller]
kind = "pd"
[limits]
swing_warn = 60.0
"""


def write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def spec_file(tmp: Path, body: str, trials: int = 25, **top: object) -> Path:
    write(tmp / "base.toml", BASE)
    head = ['scenario = "base.toml"', 'controller = "pd"', f"trials = {trials}"]
    head += [f"{k} = {v!r}" if isinstance(v, str) else f"{k} = {v}" for k, v in top.items()]
    defaults = {"samples": 1, "validation": 2, "seed": 7}
    head += [f"{k} = {v}" for k, v in defaults.items() if k not in top]
    return write(tmp / "tune.toml", "\n".join(head) + "\n" + body)


KD1 = """
[tune]
"controller.kd.1" = { min = 1.0, max = 100.0, log = true }
[objective]
statistic = "mean"
metrics = { Fx_effort = 1.0, T_effort = 1.0 }
"""


def _effort(kd0: float, kd1: float, base: str = BASE) -> float:
    """Slew plus trolley effort with the slew and trolley damping ``kd0``, ``kd1``, from a
    plain ``simulate`` and the numpy metrics."""
    doc = tomllib.loads(base)
    doc["controller"]["kd"] = [float(kd0), float(kd1), 10.0]
    sc = build(doc)
    m = table2_row(simulate(sc.system, sc.options), sc.system.reference)
    return m["Fx_effort"] + m["T_effort"]


@pytest.mark.slow
def test_tpe_finds_a_known_optimum(tmp_path):
    from scipy.optimize import minimize_scalar

    # the optimum, found without optuna: golden section on log(kd) over plain simulations
    ref = minimize_scalar(
        lambda u: _effort(30.0, math.exp(u)),
        bounds=(0.0, math.log(100.0)),
        method="bounded",
        options={"xatol": 1e-4},
    )
    kd_star, best = math.exp(ref.x), ref.fun
    assert 5 < kd_star < 50  # an interior minimum
    spec = spec_file(tmp_path, KD1, trials=30)
    out = tmp_path / "out"
    assert main(["tune", str(spec), "--out", str(out), "-q"]) == 0
    doc = json.loads((out / "tune.json").read_text())
    got = doc["best"]["params"]["controller.kd.1"]
    assert doc["best"]["train"] <= best * 1.005
    assert got == pytest.approx(kd_star, rel=0.15)
    assert doc["default"]["train"] == pytest.approx(_effort(30.0, 20.0), rel=1e-9)
    assert doc["trials"][0]["default"] and doc["trials"][0]["params"] == {"controller.kd.1": 20.0}
    assert len(doc["trials"]) == 30 and all(t["state"] == "complete" for t in doc["trials"])
    for name in ("tuned.toml", "summary.md", "history.png", "study.db"):
        assert (out / name).stat().st_size > 0
    from jibsway.scenario import load

    assert load(out / "tuned.toml").controller.kd[1] == got
    # the storage opens with optuna's own API, and says the same
    study = optuna.load_study(study_name="tune", storage=f"sqlite:///{out / 'study.db'}")
    assert len(study.trials) == 30
    assert study.best_trial.params == doc["best"]["params"]
    assert study.best_value == doc["best"]["train"]


@pytest.mark.slow
def test_cmaes_improves_a_two_gain_problem(tmp_path):
    from scipy.optimize import minimize

    # the slew moves too: its damping and the trolley's have one joint minimum
    base = BASE.replace("target = 15.0", "target = 45.0\nt_d = 1.0")
    ref = minimize(
        lambda u: _effort(*np.exp(u), base=base),
        np.log([30.0, 20.0]),
        method="Nelder-Mead",
        options={"xatol": 1e-3, "fatol": 1e-6},
    )
    best = ref.fun
    body = """
sampler = "cmaes"
[tune]
"controller.kd.0" = { min = 1.0, max = 300.0, log = true }
"controller.kd.1" = { min = 1.0, max = 100.0, log = true }
[objective]
metrics = { Fx_effort = 1.0, T_effort = 1.0 }
"""
    spec = spec_file(tmp_path, body, trials=60)
    write(tmp_path / "base.toml", base)
    outcome = run_tune(load_spec(spec), tmp_path / "out", workers=1)
    default = float(np.mean(outcome.default_train))
    tuned = float(np.mean(outcome.best_train))
    assert tuned < default
    assert tuned <= best * 1.02  # within 2 % of the optimum in 60 trials


def _spawn(spec: Path, out: Path) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "jibsway.cli", "tune", str(spec), "--out", str(out), "-q"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _complete(db: Path) -> int:
    """Complete trials in ``db``, read while another process writes it (0 until it can)."""
    if not db.exists():
        return 0
    try:
        con = sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=0.1)
        try:
            row = con.execute("select count(*) from trials where state = 'COMPLETE'").fetchone()
        finally:
            con.close()
    except sqlite3.Error:
        return 0
    return int(row[0])


def _trials(out: Path) -> list[tuple]:
    study = optuna.load_study(study_name="tune", storage=f"sqlite:///{out / 'study.db'}")
    return [
        (t.number, t.state.name, t.value, t.params, t.user_attrs.get("train_values"))
        for t in study.get_trials()
    ]


def _complete_sequence(out: Path) -> list[tuple]:
    """The complete trials in order, without their numbers (a kill inside optuna's ask
    leaves a failed trial that shifts the numbers of the later ones, nothing else)."""
    return [t[2:] for t in _trials(out) if t[1] == "COMPLETE"]


KILL = """
[vary]
"plant.m" = { uniform = [0.5, 2.0] }
[tune]
"controller.kd.1" = { min = 1.0, max = 100.0, log = true }
"controller.kp.1" = { min = 5.0, max = 200.0, log = true }
[objective]
statistic = "p90"
metrics = { Fx_effort = 1.0, largest_swing_deg = 1.0 }
"""


@pytest.mark.slow
def test_kill_9_then_the_same_command_loses_no_trial_and_runs_none_twice(tmp_path):
    spec = spec_file(tmp_path, KILL, trials=40, samples=3)
    out = tmp_path / "killed"
    proc = _spawn(spec, out)
    deadline = time.monotonic() + 180
    while _complete(out / "study.db") < 4:
        if proc.poll() is not None:
            pytest.fail(f"tune ended before it was killed: {proc.stderr.read()}")  # type: ignore[union-attr]
        if time.monotonic() > deadline:
            proc.kill()
            pytest.fail("no trial finished within 180 s")
        time.sleep(0.005)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    before = [t for t in _trials(out) if t[1] == "COMPLETE"]
    assert 4 <= len(before) < 40
    again = _spawn(spec, out)
    _, err = again.communicate(timeout=300)
    assert again.returncode == 0, err
    after = _trials(out)
    # every trial finished before the kill is still there, unchanged, under its number
    assert [t for t in after if t[0] <= before[-1][0] and t[1] == "COMPLETE"] == before
    # none ran twice: 40 complete trials, all different
    done = [t for t in after if t[1] == "COMPLETE"]
    assert len(done) == 40 and len({json.dumps(t[3], sort_keys=True) for t in done}) == 40
    assert len(after) <= 41  # at most one trial left half-asked by the kill, marked failed
    # and the whole study equals an uninterrupted one, trial by trial, bit for bit
    fresh = tmp_path / "fresh"
    assert main(["tune", str(spec), "--out", str(fresh), "-q"]) == 0
    assert _complete_sequence(out) == _complete_sequence(fresh)
    a = json.loads((out / "tune.json").read_text())
    b = json.loads((fresh / "tune.json").read_text())
    # a trial the kill left half-asked keeps its number (marked failed), so the resumed
    # study's later trials are numbered one higher than the fresh study's
    failed = len(after) - len(done)
    for key in ("best", "default"):
        got, want = dict(a[key]), dict(b[key])
        n_got, n_want = got.pop("number", None), want.pop("number", None)
        assert (n_got is None) == (n_want is None)
        if n_want is not None:
            assert n_want <= n_got <= n_want + failed
        assert got == want


def test_raising_trials_adds_trials_and_never_starts_over(tmp_path):
    spec = spec_file(tmp_path, KD1, trials=5)
    out = tmp_path / "out"
    assert main(["tune", str(spec), "--out", str(out), "-q"]) == 0
    first = _trials(out)
    study = optuna.load_study(study_name="tune", storage=f"sqlite:///{out / 'study.db'}")
    stamps = [t.datetime_complete for t in study.trials]
    write(spec, spec.read_text().replace("trials = 5", "trials = 8"))
    assert main(["tune", str(spec), "--out", str(out), "-q"]) == 0
    study = optuna.load_study(study_name="tune", storage=f"sqlite:///{out / 'study.db'}")
    assert len(study.trials) == 8
    assert _trials(out)[:5] == first
    assert [t.datetime_complete for t in study.trials[:5]] == stamps  # not run again
    # the same command once more runs nothing
    assert main(["tune", str(spec), "--out", str(out), "-q"]) == 0
    assert len(_trials(out)) == 8


def test_another_spec_in_the_same_folder_is_refused(tmp_path, capsys):
    spec = spec_file(tmp_path, KD1, trials=2)
    out = tmp_path / "out"
    assert main(["tune", str(spec), "--out", str(out), "-q"]) == 0
    write(spec, spec.read_text().replace("seed = 7", "seed = 8"))
    assert main(["tune", str(spec), "--out", str(out), "-q"]) == 2
    assert "another spec" in capsys.readouterr().err
    assert main(["tune", str(spec), "--out", str(out), "-q", "--fresh"]) == 0


def test_training_and_validation_draws_are_disjoint_and_are_the_sweep_draws(tmp_path):
    spec = load_spec(spec_file(tmp_path, KILL, samples=5, validation=7))
    ev = Evaluator(spec, 1)
    assert len(ev.train) == 5 and len(ev.validation) == 7
    train = {r.values["plant.m"] for r in ev.train}
    held = {r.values["plant.m"] for r in ev.validation}
    assert len(train) == 5 and len(held) == 7 and not train & held
    # the same draws as a sweep of the same spec with samples + validation samples
    write(
        tmp_path / "sweep.toml",
        'scenario = "base.toml"\ncontrollers = ["pd"]\nsamples = 12\nseed = 7\n'
        '[vary]\n"plant.m" = { uniform = [0.5, 2.0] }\n',
    )
    sweep = load_sweep(tmp_path / "sweep.toml")
    assert [r.values["plant.m"] for r in sweep.runs()] == [
        r.values["plant.m"] for r in ev.train + ev.validation
    ]


def test_a_run_that_fails_scores_the_penalty(tmp_path):
    body = """
[tune]
"controller.kd.2" = { min = 1.0, max = 1e6, log = true }
[objective]
metrics = { Fx_effort = 1.0 }
penalty = 5000.0
"""
    spec = load_spec(spec_file(tmp_path, body, samples=3))
    ev = Evaluator(spec, 1)
    # a hoist damping of 1e6 N s/m is far outside RK4's stability at 1 ms: the run diverges
    values = ev.values({"controller.kd.2": 1e6}, "train")
    assert values.tolist() == [5000.0, 5000.0, 5000.0]
    assert np.all(ev.values({"controller.kd.2": 10.0}, "train") < 5000.0)


def test_lane_widths_are_worked_out_once_per_study(tmp_path, monkeypatch):
    import jibsway.tune.study as study

    calls: list[str] = []
    real = study.lane_widths

    def counted(sweep):  # type: ignore[no-untyped-def]
        calls.append(sweep.controllers[0].name)
        return real(sweep)

    monkeypatch.setattr(study, "lane_widths", counted)
    spec = load_spec(spec_file(tmp_path, KD1, samples=2))
    ev = Evaluator(spec, 1)
    first = ev.values({"controller.kd.1": 3.0}, "train")
    again = ev.values({"controller.kd.1": 30.0}, "train")
    assert calls == ["pd"] and ev.widths == real(spec.sweep)
    assert first.shape == again.shape == (2,) and not np.array_equal(first, again)


def _bad(tmp: Path, capsys, spec: Path) -> str:
    out = tmp / "never"
    code = main(["tune", str(spec), "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1, err
    assert not out.exists()
    return err[0]


@pytest.mark.parametrize(
    ("old", "new", "key", "words"),
    [
        ('"controller.kd.1"', '"controller.kdd.1"', "tune.controller.kdd.1", "unknown option"),
        ('"controller.kd.1"', '"controller.kd.7"', "tune.controller.kd.7", "unknown option"),
        (
            '"controller.kd.1"',
            '"controller.gravity_compensation"',
            "tune.controller.gravity",
            "not a real",
        ),
        ('"controller.kd.1"', '"plant.m"', "tune.plant.m", "controller option"),
        ("min = 1.0, max = 100.0", "min = 100.0, max = 1.0", "tune.controller.kd.1", "min < max"),
        ("min = 1.0, max = 100.0", "min = 0.0, max = 100.0", "tune.controller.kd.1.min", "> 0"),
        ("log = true", "log = 1", "tune.controller.kd.1.log", "true or false"),
        ("log = true }", "log = true, step = 1 }", "tune.controller.kd.1.step", "unknown key"),
        ("Fx_effort = 1.0", "Fx_effrot = 1.0", "objective.metrics.Fx_effrot", "unknown metric"),
        ('statistic = "mean"', 'statistic = "p101"', "objective.statistic", "pNN"),
        ('statistic = "mean"', 'statistic = "max"', "objective.statistic", "pNN"),
        ("Fx_effort = 1.0", 'Fx_effort = "a"', "objective.metrics.Fx_effort", "must be a number"),
    ],
)
def test_bad_tune_specs_are_refused_in_one_line(tmp_path, capsys, old, new, key, words):
    spec = spec_file(tmp_path, KD1.replace(old, new))
    line = _bad(tmp_path, capsys, spec)
    assert str(spec) in line and f"{key}" in line and words in line


def test_bad_top_level_keys(tmp_path, capsys):
    cases = [
        ('controller = "pd"', 'controller = "pid"', "controller.kind", "must be one of"),
        ("trials = 25", "trials = 0", "trials", "must be in [1,"),
        ("trials = 25", "trails = 25", "trails", "unknown key"),
        ('scenario = "base.toml"', 'scenario = "nope.toml"', "scenario", "no such file"),
    ]
    for old, new, key, words in cases:
        spec = spec_file(tmp_path, KD1)
        write(spec, spec.read_text().replace(old, new))
        line = _bad(tmp_path, capsys, spec)
        assert f"{key}:" in line and words in line, line
    spec = spec_file(tmp_path, KD1)
    write(spec, spec.read_text() + '[vary]\n"controller.kd" = { choice = [[1.0, 2.0, 3.0]] }\n')
    assert "is varied by [vary]" in _bad(tmp_path, capsys, spec)


def test_shipped_tune_specs_load():
    for name in ("pd_payload_rope.toml", "rasmc_payload_rope.toml"):
        spec = load_spec(ROOT / "scenarios" / "tune" / name)
        assert spec.sweep.vary.keys == ("plant.m", "reference.l.target")
        assert all(r.inside for r in spec.ranges)


@pytest.mark.slow
def test_dask_scheduler_gives_the_local_trials(tmp_path):
    distributed = pytest.importorskip("distributed")
    spec = spec_file(tmp_path, KILL, trials=6, samples=3)
    assert main(["tune", str(spec), "--out", str(tmp_path / "local"), "-q"]) == 0
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster),
    ):
        address = cluster.scheduler_address
        out = tmp_path / "dask"
        assert main(["tune", str(spec), "--out", str(out), "-q", "--scheduler", address]) == 0
    assert _trials(out) == _trials(tmp_path / "local")


def test_unreachable_scheduler_is_one_line(tmp_path, capsys):
    spec = spec_file(tmp_path, KD1, trials=2)
    code = main(
        ["tune", str(spec), "--out", str(tmp_path / "t"), "--scheduler", "tcp://127.0.0.1:9"]
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "--scheduler" in err[0]
    assert not (tmp_path / "t" / "study.db").exists()


@pytest.mark.slow
def test_a_trial_killed_inside_ask_is_failed_and_drawn_again(tmp_path):
    spec = spec_file(tmp_path, KILL, trials=3, samples=2)
    out = tmp_path / "out"
    assert main(["tune", str(spec), "--out", str(out), "-q"]) == 0
    # what a process killed inside optuna's ask leaves: a running trial with one of the
    # two parameters stored
    study = optuna.load_study(study_name="tune", storage=f"sqlite:///{out / 'study.db'}")
    tid = study._storage.create_new_trial(study._study_id)
    dist = optuna.distributions.FloatDistribution(1.0, 100.0, log=True)
    study._storage.set_trial_param(tid, "controller.kd.1", 3.0, dist)
    write(spec, spec.read_text().replace("trials = 3", "trials = 6"))
    assert main(["tune", str(spec), "--out", str(out), "-q"]) == 0
    states = [t[1] for t in _trials(out)]
    assert states == ["COMPLETE"] * 3 + ["FAIL"] + ["COMPLETE"] * 3
    fresh = tmp_path / "fresh"
    assert main(["tune", str(spec), "--out", str(fresh), "-q"]) == 0
    assert _complete_sequence(out) == _complete_sequence(fresh)


@pytest.mark.slow
def test_the_default_trial_killed_inside_ask_is_enqueued_again(tmp_path):
    from optuna.trial import TrialState

    from jibsway.tune.study import open_study

    spec = spec_file(tmp_path, KILL, trials=3, samples=2)
    out = tmp_path / "out"
    tspec = load_spec(spec)
    out.mkdir()
    study, new = open_study(tspec, out, fresh=False)
    assert new
    study.enqueue_trial(tspec.defaults, user_attrs={"default": True})
    (waiting,) = study.get_trials(states=(TrialState.WAITING,))
    study._storage.set_trial_state_values(waiting._trial_id, TrialState.RUNNING)
    dist = optuna.distributions.FloatDistribution(1.0, 100.0, log=True)
    study._storage.set_trial_param(waiting._trial_id, "controller.kd.1", 20.0, dist)
    assert main(["tune", str(spec), "--out", str(out), "-q"]) == 0
    got = _trials(out)
    assert [t[1] for t in got] == ["FAIL", "COMPLETE", "COMPLETE", "COMPLETE"]
    assert got[1][3] == tspec.defaults  # the default, drawn again first
    fresh = tmp_path / "fresh"
    assert main(["tune", str(spec), "--out", str(fresh), "-q"]) == 0
    assert _complete_sequence(out) == _complete_sequence(fresh)


# ---------------------------------------- what a folder holds is data, never code


class _Planted:
    """Unpickled, it creates the file ``path``: what a hostile study.db could carry."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def __reduce__(self):  # type: ignore[no-untyped-def]
        return (open, (str(self.path), "w"))


CMA1 = KD1.replace("[tune]", 'sampler = "cmaes"\n[tune]', 1)


def _plant(db: Path, trial_number: int, key: str, value: object) -> None:
    """Write a trial system attribute straight into the SQLite file, as an attacker could."""
    con = sqlite3.connect(db)
    try:
        (trial_id,) = con.execute(
            "select trial_id from trials where number = ?", (trial_number,)
        ).fetchone()
        con.execute(
            "delete from trial_system_attributes where trial_id = ? and key like 'cma:%'",
            (trial_id,),
        )
        con.execute(
            "insert into trial_system_attributes (trial_id, key, value_json) values (?, ?, ?)",
            (trial_id, key, json.dumps(value)),
        )
        con.commit()
    finally:
        con.close()


def test_a_pickle_planted_in_the_cma_state_is_never_unpickled(tmp_path):
    import pickle

    # one gain: a CMA-ES generation is 4 trials (1-4, after the default), told at trial 5
    spec = spec_file(tmp_path, CMA1, trials=6)
    out = tmp_path / "out"
    assert main(["tune", str(spec), "--out", str(out), "-q"]) == 0
    con = sqlite3.connect(out / "study.db")
    stored = con.execute("select key from trial_system_attributes").fetchall()
    con.close()
    assert "cma:generation" in {k for (k,) in stored}
    assert not [k for (k,) in stored if "optimizer" in k]  # no state is stored to read back
    pwned = tmp_path / "pwned"
    # optuna's CmaEsSampler unpickles the hex chunks "cma:optimizer:<i>" of the latest
    # complete trial that has them
    _plant(out / "study.db", 5, "cma:optimizer:0", pickle.dumps(_Planted(pwned)).hex())
    write(spec, spec.read_text().replace("trials = 6", "trials = 8"))
    assert main(["tune", str(spec), "--out", str(out), "-q"]) == 0
    assert not pwned.exists()
    assert len(_trials(out)) == 8


def test_cmaes_rebuilt_from_the_trials_equals_optunas_pickled_state():
    """The replayed sampler against optuna's own, on an objective without simulations: the
    same seeds give the same trials, bit for bit, across several CMA-ES generations."""
    from jibsway.tune.study import CmaReplay, _replayed_cmaes

    dists = {
        f"x{i}": optuna.distributions.FloatDistribution(0.1, 10.0, log=i == 1) for i in range(3)
    }

    def objective(p: dict[str, float]) -> float:
        return (p["x0"] - 3.0) ** 2 + (math.log(p["x1"]) - 0.5) ** 2 + p["x0"] * p["x2"] / 7

    def run(make) -> list[tuple]:  # type: ignore[no-untyped-def]
        study = optuna.create_study(direction="minimize")
        study.enqueue_trial({"x0": 1.0, "x1": 1.0, "x2": 1.0})
        for k in range(60):
            study.sampler = make(int(np.random.SeedSequence([5, k]).generate_state(1)[0]))
            trial = study.ask(dists)
            study.tell(trial, objective(trial.params))
        return [(t.params, t.value) for t in study.trials]

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    theirs = run(lambda s: optuna.samplers.CmaEsSampler(seed=s, warn_independent_sampling=False))
    replay = CmaReplay()
    ours = run(lambda s: _replayed_cmaes()(replay, seed=s, warn_independent_sampling=False))
    assert ours == theirs
    assert len(replay.told) >= 5  # the comparison spans that many generations told
    cold = run(lambda s: _replayed_cmaes()(CmaReplay(), seed=s, warn_independent_sampling=False))
    assert cold == theirs  # and without the shortcut


@pytest.mark.slow
def test_cmaes_resumed_equals_uninterrupted(tmp_path):
    spec = spec_file(tmp_path, KILL, trials=9, samples=2, sampler="cmaes")
    out = tmp_path / "resumed"
    assert main(["tune", str(spec), "--out", str(out), "-q"]) == 0  # one generation told
    write(spec, spec.read_text().replace("trials = 9", "trials = 22"))
    assert main(["tune", str(spec), "--out", str(out), "-q"]) == 0
    fresh = tmp_path / "fresh"
    assert main(["tune", str(spec), "--out", str(fresh), "-q"]) == 0
    assert _complete_sequence(out) == _complete_sequence(fresh)
    assert len(_complete_sequence(out)) == 22


def test_an_optuna_whose_cma_hooks_differ_is_refused(tmp_path, capsys, monkeypatch):
    from jibsway.tune import study as study_module

    monkeypatch.setattr(study_module, "_CMA_CLASS", [])
    monkeypatch.setattr(
        optuna.samplers.CmaEsSampler,
        "_restore_optimizer",
        lambda self, completed_trials, n_restarts: None,
    )
    spec = spec_file(tmp_path, CMA1, trials=2)
    line = _bad(tmp_path, capsys, spec)
    assert "sampler:" in line and "optuna 4.4" in line and str(spec) in line


def test_a_study_with_planted_values_is_refused_in_one_line(tmp_path, capsys):
    spec = spec_file(tmp_path, KD1, trials=2)
    out = tmp_path / "out"
    assert main(["tune", str(spec), "--out", str(out), "-q"]) == 0
    before = _trials(out)
    con = sqlite3.connect(out / "study.db")
    con.execute(
        "update trial_user_attributes set value_json = ? where key = 'train_values'",
        (json.dumps("not numbers"),),
    )
    con.commit()
    con.close()
    write(spec, spec.read_text().replace("trials = 2", "trials = 3"))
    assert main(["tune", str(spec), "--out", str(out), "-q"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "is not a study this spec wrote" in err[0], err
    assert [t[:4] for t in _trials(out)] == [t[:4] for t in before]  # nothing was added


# ---------------------------------------- one command per folder, refused before any trial


def test_a_tune_into_another_commands_folder_is_refused_before_any_trial(tmp_path, capsys):
    from jibsway.output import write_files

    out = tmp_path / "sim"
    write_files(out, {"trajectory.csv": "t\n0\n"}, command="simulate")
    spec = spec_file(tmp_path, KD1, trials=2)
    assert main(["tune", str(spec), "--out", str(out), "-q"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "holds the output of `jibsway simulate`" in err[0], err
    assert not (out / "study.db").exists()


HOLD = """
import fcntl, json, os, sys, time
fd = os.open(sys.argv[1], os.O_RDWR | os.O_CREAT)
fcntl.flock(fd, fcntl.LOCK_EX)
os.write(fd, json.dumps({"command": "simulate", "pid": os.getpid()}).encode())
print("held", flush=True)
time.sleep(120)
"""


def test_a_tune_into_a_locked_folder_is_refused_at_once(tmp_path, capsys):
    from jibsway.output import LOCK_FILE

    out = tmp_path / "busy"
    out.mkdir()
    holder = subprocess.Popen(
        [sys.executable, "-c", HOLD, str(out / LOCK_FILE)], stdout=subprocess.PIPE, text=True
    )
    try:
        assert holder.stdout is not None and holder.stdout.readline().strip() == "held"
        spec = spec_file(tmp_path, KD1, trials=2)
        assert main(["tune", str(spec), "--out", str(out), "-q"]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "is being written by another jibsway command" in err[0], err
        assert f"process {holder.pid}" in err[0]
        assert not (out / "study.db").exists()
    finally:
        holder.kill()
        holder.wait()


@pytest.mark.slow
def test_a_running_tune_holds_its_folder(tmp_path, capsys):
    spec = spec_file(tmp_path, KD1, trials=400)
    out = tmp_path / "out"
    proc = _spawn(spec, out)
    try:
        deadline = time.monotonic() + 180
        while _complete(out / "study.db") < 1:
            assert proc.poll() is None, proc.stderr.read()  # type: ignore[union-attr]
            assert time.monotonic() < deadline, "no trial finished within 180 s"
            time.sleep(0.01)
        code = main(["simulate", str(tmp_path / "base.toml"), "--out", str(out)])
        err = capsys.readouterr().err.strip().splitlines()
        assert code == 2 and len(err) == 1, err
        assert "being written by another jibsway command (`jibsway tune`" in err[0]
        assert not (out / "trajectory.csv").exists()
    finally:
        proc.kill()
        proc.wait()


# ---------------------------------------- a study of another spec


@pytest.mark.parametrize(
    ("old", "new"),
    [
        ("seed = 7", "seed = 8"),
        ("max = 100.0", "max = 90.0"),
        ("T_effort = 1.0", "T_effort = 2.0"),
        ('statistic = "mean"', 'statistic = "median"'),
        ("[tune]", 'sampler = "cmaes"\n[tune]'),
        ("validation = 2", "validation = 3"),
    ],
)
def test_a_study_of_another_spec_is_refused_by_digest(tmp_path, capsys, old, new):
    spec = spec_file(tmp_path, KD1, trials=2)
    out = tmp_path / "out"
    assert main(["tune", str(spec), "--out", str(out), "-q"]) == 0
    held = json.loads((out / "tune.json").read_text())
    before = _trials(out)
    text = spec.read_text()
    assert old in text
    write(spec, text.replace(old, new, 1))
    assert main(["tune", str(spec), "--out", str(out), "-q"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "another spec" in err[0], err
    mine = load_spec(spec).digest()
    study = optuna.load_study(study_name="tune", storage=f"sqlite:///{out / 'study.db'}")
    assert f"spec digest {study.user_attrs['digest']}" in err[0] and mine in err[0]
    assert study.user_attrs["digest"] != mine
    assert _trials(out) == before  # nothing merged
    assert json.loads((out / "tune.json").read_text()) == held


# ---------------------------------------- other inputs


def test_numbers_beyond_the_float_range_and_deep_nesting_are_one_line(tmp_path, capsys):
    huge = "1" + "0" * 400
    dotted_a = ".".join(["a"] * 200) + " = 1\n"
    dotted_b = ".".join(["b"] * 100) + " = { uniform = [0, 1] }\n"
    fr, deep = "float range", "nested more than"
    cases = [
        (KD1.replace("max = 100.0", f"max = {huge}"), "tune.controller.kd.1.max", fr),
        (KD1.replace("T_effort = 1.0", f"T_effort = -{huge}"), "objective.metrics.T_effort", fr),
        (KD1 + f'[set]\n"plant.m" = {huge}\n', "set.plant.m", fr),
        (KD1.replace("max = 100.0", "max = " + "9" * 5000), "(syntax)", fr),
        (KD1 + '[set]\n"x" = ' + "[" * 3000 + "]" * 3000 + "\n", "(syntax)", deep),
        (KD1.replace("[objective]", dotted_a + "[objective]"), "tune.a.a", deep),
        (KD1 + "[vary]\n" + dotted_b, "vary.b.b", deep),
    ]
    for body, key, words in cases:
        line = _bad(tmp_path, capsys, spec_file(tmp_path, body))
        # a key the TOML reader names is quoted where its part holds dots
        assert f": {key}" in line.replace('"', "") and words in line, line


def test_an_empty_out_is_refused_in_one_line(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    spec = spec_file(tmp_path, KD1, trials=2)
    for out in ("", "  "):
        assert main(["tune", str(spec), "--out", out, "-q"]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "--out: is empty" in err[0], err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["base.toml", "tune.toml"]
