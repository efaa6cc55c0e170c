"""Sweeps: the [vary] table, the batched engine against single runs, the folder that loses
nothing (kill -9, Ctrl-C, a killed Dask worker), the Dask path against the local one, and
the summary."""

from __future__ import annotations

import json
import math
import os
import re
import shlex
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from jibsway.analysis.metrics import METRIC_NAMES, table2_row
from jibsway.campaign.report import derived
from jibsway.campaign.runner import run_sweep
from jibsway.campaign.spec import load_spec
from jibsway.cli import main
from jibsway.engine import simulate
from jibsway.engine.batch import run_many
from jibsway.errors import InputError
from jibsway.scenario import build, load, read_toml
from jibsway.scenario.vary import Vary

ROOT = Path(__file__).resolve().parents[1]
SCEN = ROOT / "scenarios"


def write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def small_sweep(tmp: Path, samples: int = 6, duration: float = 2.0, chunk: int = 2) -> Path:
    write(
        tmp / "base.toml",
        f"""
duration = {duration}
[friction]
enabled = true
[controller]
kind = "rasmc"
[sensor.noise]
theta1 = 0.001
[events]
slack_rope = "warn"  # lqr starts from Fl = 0: the noise would make it push at t = 0 and stop
""",
    )
    return write(
        tmp / "spec.toml",
        f"""
scenario = "base.toml"
controllers = ["rasmc", "lqr", {{ name = "pd-soft", kind = "pd" }}]
samples = {samples}
seed = 11
chunk = {chunk}
[vary]
"plant.m" = {{ uniform = [0.3, 2.5] }}
"reference.l.target" = {{ grid = [0.7, 1.2] }}
"friction.x.f1" = {{ uniform = [0.5, 1.5], scale = true }}
""",
    )


# ----------------------------------------------------------------------------------------
# [vary]


def test_grid_is_a_product_in_order_and_draws_are_per_sample():
    v = Vary.from_table({"a.b": {"grid": [1, 2]}, "c": {"grid": ["x", "y", "z"]}})
    pts = list(v.points())
    assert v.n_grid == 6 and len(pts) == 6
    assert pts[0] == {"a.b": 1, "c": "x"} and pts[1] == {"a.b": 1, "c": "y"}
    assert pts[-1] == {"a.b": 2, "c": "z"}


def test_truncated_normal_stays_in_bounds_and_keeps_its_centre():
    v = Vary.from_table({"plant": {"m": {"normal": [1.0, 0.5], "min": 0.8, "max": 1.5}}})
    rng = np.random.default_rng(0)
    draws = np.array([v.draw(rng)["plant.m"] for _ in range(4000)])
    assert draws.min() >= 0.8 and draws.max() <= 1.5
    # the shape is the normal's, cut: compare the CDF with scipy's truncated normal
    from scipy.stats import kstest, truncnorm

    dist = truncnorm((0.8 - 1.0) / 0.5, (1.5 - 1.0) / 0.5, loc=1.0, scale=0.5)
    assert kstest(draws, dist.cdf).pvalue > 0.01
    assert kstest(draws, "uniform", args=(0.8, 0.7)).pvalue < 1e-6


def test_scale_multiplies_the_resolved_base_value():
    base = read_toml(SCEN / "paper" / "fig2.toml")
    resolved = load(SCEN / "paper" / "fig2.toml").resolved
    v = Vary.from_table({"friction.x.f1": {"uniform": [0.5, 1.5], "scale": True}})
    doc = v.apply(base, {"friction.x.f1": 1.25}, resolved)
    assert doc["friction"]["x"]["f1"] == pytest.approx(1.25 * resolved["friction"]["x"]["f1"])


@pytest.mark.parametrize(
    ("table", "key"),
    [
        ({"plant.m": {"uniform": [2.0, 1.0]}}, "vary.plant.m.uniform"),
        ({"plant.m": {"uniform": [1.0]}}, "vary.plant.m.uniform"),
        ({"plant.m": {"normal": [1.0, -1.0]}}, "vary.plant.m.normal"),
        ({"plant.m": {"uniform": [0, 1], "grid": [1]}}, "vary.plant.m"),
        ({"plant.m": {"uniform": [0, 1], "min": 0}}, "vary.plant.m.min"),
        ({"plant.m": {"choice": []}}, "vary.plant.m.choice"),
        ({"plant.m": {"uniform": [0, 1], "spread": 2}}, "vary.plant.m.spread"),
        ({"plant.m": 3}, "vary.plant.m"),
    ],
)
def test_bad_vary_entries_name_the_key(table, key):
    with pytest.raises(InputError) as err:
        Vary.from_table(table, "s.toml")
    assert err.value.key == key and err.value.source == "s.toml"


# ----------------------------------------------------------------------------------------
# the batched engine


def _scenarios() -> list:
    return [
        load(SCEN / "paper" / "fig2.toml", ["duration=4.0", "plant.m=0.6"]),
        load(SCEN / "paper" / "fig2.toml", ["duration=4.0", "controller.kind='lqr'"]),
        load(SCEN / "paper" / "fig6.toml", ["duration=4.0"]),  # disturbance parts
        load(SCEN / "effects" / "sensor_noise.toml", ["duration=3.0"]),
        load(SCEN / "effects" / "delay.toml", ["duration=3.0"]),
        load(SCEN / "effects" / "sampled.toml", ["duration=3.0"]),
        load(SCEN / "effects" / "wind.toml", ["duration=3.0"]),
        load(SCEN / "effects" / "turbulence.toml", ["duration=3.0"]),
        load(SCEN / "paper" / "fig2.toml", ["duration=4.0", "reference.shaper='ei'"]),
        load(SCEN / "paper" / "fig2.toml", ["duration=4.0", "controller.variant='consistent'"]),
        # a run that a limit stops early
        load(
            SCEN / "paper" / "fig2.toml",
            ["duration=4.0", "events.trolley_range='stop'", "limits.x_max=0.35"],
        ),
    ]


def test_batched_runs_equal_single_runs_bit_for_bit():
    # the single-run loop of the batched engine; the lane engine has tests/test_lanes.py
    scs = _scenarios()
    outcomes = run_many([s.system for s in scs], [s.options for s in scs], policy="never")
    for sc, out in zip(scs, outcomes, strict=True):
        res = simulate(sc.system, sc.options)
        assert out.status == res.status and out.message == res.message
        assert out.t_end == res.t[-1]
        assert out.events == tuple(e.name for e in res.events)
        assert out.warnings == res.warnings
        row = table2_row(res, sc.system.reference)
        assert list(row) == list(METRIC_NAMES) == list(out.metrics)
        # the final errors and extremes come straight from the trajectory: identical bits
        for k in ("e_s_alpha_deg", "e_s_x_m", "e_s_l_m", "theta1m_deg", "theta2m_deg"):
            assert out.metrics[k] == row[k], k
        for k, v in row.items():  # sums: numpy adds pairwise, the kernel in order
            if math.isnan(v):
                assert math.isnan(out.metrics[k]), k
            else:
                assert out.metrics[k] == pytest.approx(v, rel=1e-9, abs=1e-12), k
    assert outcomes[-1].status.value == "stopped_by_event"


def test_a_run_does_not_depend_on_its_batch():
    scs = _scenarios()[:3]
    together = run_many([s.system for s in scs], [s.options for s in scs])
    alone = run_many([scs[2].system], [scs[2].options])[0]
    a, b = together[2], alone
    assert (a.status, a.message, a.t_end, a.events) == (b.status, b.message, b.t_end, b.events)
    np.testing.assert_array_equal(list(a.metrics.values()), list(b.metrics.values()))


# ----------------------------------------------------------------------------------------
# the sweep command


def test_sweep_writes_every_run_once_and_is_reproducible(tmp_path):
    spec = small_sweep(tmp_path)
    a, b = tmp_path / "a", tmp_path / "b"
    assert main(["sweep", str(spec), "--out", str(a), "-q", "--workers", "2"]) == 0
    assert main(["sweep", str(spec), "--out", str(b), "-q", "--workers", "1"]) == 0
    ta = pd.read_parquet(a / "runs.parquet")
    tb = pd.read_parquet(b / "runs.parquet")
    assert len(ta) == 2 * 6 * 3 and list(ta["run_id"]) == list(range(36))
    pd.testing.assert_frame_equal(ta, tb)
    # every controller saw the same draws
    by = ta.groupby("sample")["plant.m"].nunique()
    assert (by == 1).all() and ta["plant.m"].nunique() == 6
    assert set(ta["reference.l.target"]) == {0.7, 1.2}
    for name in ("summary.md", "sweep.json", "spec.toml", "scenario.resolved.toml"):
        assert (a / name).is_file()
    assert json.loads((a / "jibsway-complete.json").read_text())["jibsway_version"]
    # the largest-swing run of each controller is kept, simulated again from its row
    kept = sorted(p.name for p in (a / "kept").iterdir() if p.is_dir())
    assert len(kept) == 3 and (a / "kept" / "view.html").is_file()
    for name in kept:
        rid = int(name.rsplit("run", 1)[1])
        m = json.loads((a / "kept" / name / "metrics.json").read_text())
        # rows of the lane engine agree with a re-created run to 1e-9 (engine/lanes.py)
        assert m["theta1m_deg"] == pytest.approx(
            ta.loc[ta["run_id"] == rid, "theta1m_deg"].item(), rel=1e-9
        )
    figs = sorted(p.name for p in (a / "figures").iterdir())
    assert "compare.png" in figs and "vs_plant_m.png" in figs
    assert any(f.startswith("heat_plant_m__") for f in figs)


def test_a_row_recreates_its_run(tmp_path):
    spec = small_sweep(tmp_path, samples=2)
    out = tmp_path / "s"
    assert main(["sweep", str(spec), "--out", str(out), "-q"]) == 0
    table = pd.read_parquet(out / "runs.parquet")
    row = table.iloc[4]
    run = tmp_path / "one"
    args = ["simulate", str(tmp_path / "base.toml"), "--out", str(run), "-q"]
    assert main(args + shlex.split(row["set"])) == 0
    metrics = json.loads((run / "metrics.json").read_text())
    # rows of the lane engine agree with a re-created run to 1e-9 (engine/lanes.py)
    assert abs(metrics["final_error_x_m"]) == pytest.approx(row["e_s_x_m"], rel=1e-9)
    assert math.degrees(abs(math.radians(metrics["final_error_alpha_deg"]))) == pytest.approx(
        row["e_s_alpha_deg"], rel=1e-9
    )
    assert metrics["theta1m_deg"] == pytest.approx(row["theta1m_deg"], rel=1e-9)


def _printed_instruction(out: Path) -> list[str]:
    """The command that summary.md says re-creates a run, as words (``DIR`` left in)."""
    text = (out / "summary.md").read_text()
    m = re.search(
        r"Re-create any run from its row, from any folder: `(jibsway simulate [^`]+)`", text
    )
    assert m, text
    return shlex.split(m.group(1))


@pytest.mark.parametrize("shipped", [False, True])
def test_the_printed_instruction_recreates_a_run_from_another_folder(
    tmp_path, monkeypatch, shipped
):
    """The summary named the base scenario by its file name (fig2.toml), which runs from
    nowhere but the base scenario's own folder: a shipped base is named by its name, any
    other by its absolute path."""
    from jibsway.scenario.shipped import path_of

    (tmp_path / "here").mkdir()
    (tmp_path / "elsewhere").mkdir()
    monkeypatch.chdir(tmp_path / "here")
    spec = small_sweep(tmp_path / "here", samples=1, duration=0.5)
    if shipped:  # the same sweep over the shipped paper/fig2 (the same kernels)
        text = spec.read_text().replace(
            'scenario = "base.toml"', f'scenario = "{path_of("paper/fig2")}"'
        )
        spec.write_text(text + '[set]\n"duration" = 0.5\n')
    assert main(["sweep", spec.name, "--out", "s", "-q", "--no-view"]) == 0
    words = _printed_instruction(tmp_path / "here" / "s")
    assert words[:2] == ["jibsway", "simulate"] and words[3:] == ["--out", "DIR"]
    if shipped:
        assert words[2] == "paper/fig2"
    else:
        assert words[2] == str((tmp_path / "here" / "base.toml").resolve())
    table = pd.read_parquet(tmp_path / "here" / "s" / "runs.parquet")
    row = table.iloc[-1]
    monkeypatch.chdir(tmp_path / "elsewhere")
    args = [*words[2:3], "--out", "one", "-q", "--no-view", *shlex.split(row["set"])]
    assert main(["simulate", *args]) == 0
    metrics = json.loads((tmp_path / "elsewhere" / "one" / "metrics.json").read_text())
    # rows of the lane engine agree with a re-created run to 1e-9 (engine/lanes.py)
    assert metrics["theta1m_deg"] == pytest.approx(row["theta1m_deg"], rel=1e-9)


def test_summary_counts_match_the_table(tmp_path):
    spec = small_sweep(tmp_path, samples=3)
    out = tmp_path / "s"
    assert main(["sweep", str(spec), "--out", str(out), "-q"]) == 0
    table = derived(pd.read_parquet(out / "runs.parquet"))
    text = (out / "summary.md").read_text()
    for name in ("rasmc", "lqr", "pd-soft"):
        rows = table[table["controller"] == name]
        reached = int(rows["reached"].sum())
        assert f"| {name} | {len(rows)} | {reached} (" in text
        med = float(np.median(rows["largest_swing_deg"]))
        assert f"{med:.4g}" in text


def test_a_bad_draw_is_a_row_not_the_end_of_the_sweep(tmp_path):
    write(tmp_path / "base.toml", "duration = 1.0\n")
    spec = write(
        tmp_path / "spec.toml",
        """
scenario = "base.toml"
controllers = ["pd"]
samples = 40
seed = 5
[vary]
"plant.m" = { normal = [0.3, 0.3] }
""",
    )
    out = tmp_path / "s"
    assert main(["sweep", str(spec), "--out", str(out), "-q"]) == 0
    table = pd.read_parquet(out / "runs.parquet")
    bad = table[table["status"] == "invalid_input"]
    assert len(table) == 40 and len(bad) > 0
    assert (bad["plant.m"] <= 0).all() and (
        table.loc[table["status"] != "invalid_input", "plant.m"] > 0
    ).all()
    assert bad["message"].str.contains("plant.m").all()


@pytest.mark.parametrize(
    ("text", "key"),
    [
        ('scenario = "base.toml"\nsampels = 3\n', "sampels"),
        ('controllers = ["pd"]\n', "scenario"),
        ('scenario = "base.toml"\ncontrollers = ["pid"]\n', "controllers[0].kind"),
        ('scenario = "base.toml"\ncontrollers = []\n', "controllers"),
        ('scenario = "base.toml"\nsamples = 0\n', "samples"),
        ('scenario = "base.toml"\n[vary]\n"plant.mass" = { uniform = [1, 2] }\n', "plant.mass"),
        ('scenario = "missing.toml"\n', "scenario: 'missing.toml' is relative to the spec's"),
    ],
)
def test_bad_specs_are_one_line_and_exit_2(tmp_path, capsys, text, key):
    write(tmp_path / "base.toml", "duration = 1.0\n")
    spec = write(tmp_path / "spec.toml", text)
    out = tmp_path / "s"
    assert main(["sweep", str(spec), "--out", str(out), "-q"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and key in err[0]
    assert not out.exists()


def test_another_sweep_in_the_folder_is_refused_unless_fresh(tmp_path, capsys):
    spec = small_sweep(tmp_path, samples=1)
    out = tmp_path / "s"
    assert main(["sweep", str(spec), "--out", str(out), "-q"]) == 0
    spec.write_text(spec.read_text().replace("seed = 11", "seed = 12"))
    assert main(["sweep", str(spec), "--out", str(out), "-q"]) == 2
    assert "another sweep" in capsys.readouterr().err
    assert main(["sweep", str(spec), "--out", str(out), "-q", "--fresh"]) == 0
    assert set(pd.read_parquet(out / "runs.parquet")["seed"]) != set()


def _default_sigint() -> None:
    # a test run started in the background of a shell inherits SIGINT ignored, and Python
    # then leaves it ignored: the child must take Ctrl-C as a user's sweep does
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _spawn_sweep(spec: Path, out: Path, *extra: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "jibsway.cli", "sweep", str(spec), "--out", str(out), *extra],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=_default_sigint,
    )


def _wait_for_parts(out: Path, proc: subprocess.Popen[str], n: int = 1) -> int:
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        parts = list((out / "parts").glob("part-*.parquet")) if (out / "parts").exists() else []
        if len(parts) >= n:
            return len(parts)
        if proc.poll() is not None:
            pytest.fail(f"sweep ended before it was interrupted: {proc.stderr.read()}")  # type: ignore[union-attr]
        time.sleep(0.01)
    pytest.fail("no part written within 120 s")


@pytest.mark.slow
@pytest.mark.parametrize("how", ["kill9", "sigint"])
def test_an_interrupted_sweep_completes_only_the_missing_runs(tmp_path, how):
    # 30 parts: the signal after the second leaves a window of 28 parts, wide enough that a
    # loaded machine's late poll still interrupts the sweep before its end
    spec = small_sweep(tmp_path, samples=90, duration=3.0, chunk=3)
    ref = tmp_path / "ref"
    assert main(["sweep", str(spec), "--out", str(ref), "-q"]) == 0
    expected = pd.read_parquet(ref / "runs.parquet")
    out = tmp_path / "cut"
    proc = _spawn_sweep(spec, out, "--workers", "1", "-q")
    _wait_for_parts(out, proc, 2)
    proc.send_signal(signal.SIGKILL if how == "kill9" else signal.SIGINT)
    code = proc.wait(60)
    assert code == (-signal.SIGKILL if how == "kill9" else 130)
    done = len(pd.read_parquet(out / "runs.parquet")) if (out / "runs.parquet").exists() else 0
    assert done < len(expected), "the sweep finished before the interruption"
    assert not (out / "jibsway-complete.json").exists()
    again = _spawn_sweep(spec, out, "-q")
    _, err = again.communicate(timeout=300)
    assert again.returncode == 0, err
    got = pd.read_parquet(out / "runs.parquet")
    pd.testing.assert_frame_equal(got, expected)
    assert (out / "jibsway-complete.json").exists()


# ----------------------------------------------------------------------------------------
# Dask


@pytest.mark.slow
def test_dask_cluster_gives_the_local_result_even_when_a_worker_dies(tmp_path):
    distributed = pytest.importorskip("distributed")
    spec = small_sweep(tmp_path, samples=12, duration=3.0, chunk=2)
    local = run_sweep(load_spec(spec), tmp_path / "local", workers=2).table
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        address = cluster.scheduler_address
        plain = _spawn_sweep(spec, tmp_path / "dask", "--scheduler", address, "-q")
        _, err = plain.communicate(timeout=300)
        assert plain.returncode == 0, err
        pd.testing.assert_frame_equal(pd.read_parquet(tmp_path / "dask" / "runs.parquet"), local)
        # kill one worker process while the sweep runs; its tasks go to the other one
        pids = sorted(client.run(os.getpid).values())
        hurt = _spawn_sweep(spec, tmp_path / "hurt", "--scheduler", address, "-q")
        parts_before = _wait_for_parts(tmp_path / "hurt", hurt, 1)
        os.kill(pids[0], signal.SIGKILL)
        assert parts_before < 36, "the sweep was over before the worker died"
        _, err = hurt.communicate(timeout=300)
        assert hurt.returncode == 0, err
        got = pd.read_parquet(tmp_path / "hurt" / "runs.parquet")
        pd.testing.assert_frame_equal(got, local)
        assert pids[0] not in client.run(os.getpid).values()  # it really died


def test_unreachable_scheduler_is_one_line(tmp_path, capsys):
    spec = small_sweep(tmp_path, samples=1)
    code = main(
        ["sweep", str(spec), "--out", str(tmp_path / "s"), "-q", "--scheduler", "tcp://127.0.0.1:9"]
    )
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--scheduler" in err[0]


@pytest.mark.parametrize("name", ["payload_rope", "friction", "disturbance", "fig7_spread"])
def test_shipped_sweeps_load_and_build_their_first_runs(name):
    spec = load_spec(SCEN / "sweeps" / f"{name}.toml")
    assert spec.n_runs >= 1000 and len(spec.controllers) == 5


def test_one_draw_set_into_several_keys():
    spec = load_spec(SCEN / "sweeps" / "disturbance.toml")
    run = next(r for r in spec.runs() if r.sample == 3)
    factor = run.values["disturbance_scale"]
    doc = spec.document(run)
    base = spec.resolved["disturbance"]["parts"]
    got = doc["disturbance"]["parts"]
    assert got[0]["amplitude"] == pytest.approx(factor * base[0]["amplitude"])
    assert got[3]["rms"] == pytest.approx(factor * base[3]["rms"])
    assert got[4]["value"] == pytest.approx(factor * base[4]["value"])


# ----------------------------------------------------------------------------------------
# review findings: each was a traceback, a wrong result, or lost data


@pytest.mark.slow
@pytest.mark.parametrize("name", ["payload_rope", "friction", "disturbance", "fig7_spread"])
def test_shipped_sweeps_run_end_to_end(tmp_path, name):
    shipped = SCEN / "sweeps" / f"{name}.toml"
    text = shipped.read_text()
    doc = tomllib.loads(text)
    base = (shipped.parent / doc["scenario"]).resolve()
    text = text.replace(f'scenario = "{doc["scenario"]}"', f'scenario = "{base}"')
    text = text.replace(f"samples = {doc['samples']}", "samples = 1")
    if re.search(r"^\[set\]", text, re.M):
        text = re.sub(r"^\[set\].*$", '[set]\n"duration" = 1.0', text, count=1, flags=re.M)
    else:
        text = re.sub(r"^\[vary", '[set]\n"duration" = 1.0\n\n[vary', text, count=1, flags=re.M)
    spec = write(tmp_path / "spec.toml", text)
    out = tmp_path / "s"
    assert main(["sweep", str(spec), "--out", str(out), "-q", "--no-view"]) == 0
    table = pd.read_parquet(out / "runs.parquet")
    assert len(table) == 5 and (table["status"] != "invalid_input").all()
    # every row re-creates its run, whatever form its varied keys take
    row = table.iloc[-1]
    args = ["simulate", str(base), "--out", str(tmp_path / "one"), "-q", "--no-view"]
    assert main(args + shlex.split(row["set"])) == 0
    metrics = json.loads((tmp_path / "one" / "metrics.json").read_text())
    assert metrics["theta1m_deg"] == pytest.approx(row["theta1m_deg"], rel=1e-9)


def test_payload_sweep_keeps_the_nominal_model_fixed():
    spec = load_spec(SCEN / "sweeps" / "payload_rope.toml")
    run = next(r for r in spec.runs() if abs(r.values["plant.m"] - 1.0) > 0.3)
    sc = build(spec.document(run))
    assert sc.resolved["nominal"]["m"] == 1.0 and sc.resolved["plant"]["m"] != 1.0


def test_controller_options_can_be_varied_and_recreated(tmp_path):
    write(tmp_path / "base.toml", "duration = 1.0\n")
    spec = write(
        tmp_path / "spec.toml",
        """
scenario = "base.toml"
controllers = ["pd"]
[vary]
"controller.kp" = { grid = [[40.0, 40.0, 40.0], [90.0, 90.0, 90.0]] }
"gain" = { grid = [0.5, 1.0], scale = true, keys = ["controller.kd"] }
"initial.theta1" = { grid = [0.0, "bad"] }
""",
    )
    out = tmp_path / "s"
    assert main(["sweep", str(spec), "--out", str(out), "-q", "--no-view"]) == 0
    t = pd.read_parquet(out / "runs.parquet")
    assert len(t) == 8 and t["controller.kp"].dtype.kind in "OUT"  # lists as JSON text
    ok = t[t["status"] == "completed"]
    assert ok["Fx_peak"].nunique() == len(ok) > 1  # the options took effect
    for _, row in ok.iterrows():
        args = ["simulate", str(tmp_path / "base.toml"), "--out", str(tmp_path / "one"), "-q"]
        assert main([*args, "--no-view", *shlex.split(row["set"])]) == 0
        m = json.loads((tmp_path / "one" / "metrics.json").read_text())
        assert m["Fx_peak"] == pytest.approx(row["Fx_peak"], rel=1e-9)
    bad = t[t["status"] == "invalid_input"]
    assert bad["message"].str.contains("initial.theta1").all()


@pytest.mark.parametrize(
    ("spec_text", "base_text", "key"),
    [
        ('controllers = ["pd"]\n[vary]\n"controller.kind" = { choice = ["pd"] }\n', "", "kind"),
        ('controllers = ["pd"]\n[vary]\n"seed" = { grid = [1, 2] }\n', "", "vary.seed"),
        (
            'controllers = ["pd"]\n[vary.status]\nuniform = [0.5, 1]\nkeys = ["plant.m"]\n',
            "",
            "vary.status",
        ),
        ('controllers = [{ kind = ["pd"] }]\n', "", "controllers[0].kind"),
        ('controllers = ["pd"]\n', 'method = "dop853"\n', "method"),
        ('controllers = ["pd"]\n[set]\n"plant.mass" = 2\n', "", "plant.mass"),
        (
            'controllers = ["pd"]\n[vary]\n"plant.m" = { normal = [0, 1], min = 3.4, max = 3.41 }\n'
            "samples = 5000\n",
            "",
            "truncation",
        ),
    ],
)
def test_more_bad_specs_are_one_line(tmp_path, capsys, spec_text, base_text, key):
    write(tmp_path / "base.toml", "duration = 1.0\n" + base_text)
    head, _, tail = spec_text.partition("\n[")
    body = 'scenario = "base.toml"\n' + head + "\n" + ("[" + tail if tail else "")
    if "samples = 5000" in body:  # a top-level key must come before the tables
        body = 'scenario = "base.toml"\nsamples = 5000\n' + spec_text.replace(
            "samples = 5000\n", ""
        )
    spec = write(tmp_path / "spec.toml", body)
    out = tmp_path / "s"
    assert main(["sweep", str(spec), "--out", str(out), "-q"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and key in err[0], err
    assert not out.exists()


def test_fresh_never_deletes_the_spec_in_the_folder(tmp_path):
    folder = tmp_path / "proj"
    folder.mkdir()
    spec = small_sweep(folder, samples=1)
    spec = spec.rename(folder / "spec.toml")
    assert main(["sweep", str(spec), "--out", str(folder), "-q", "--no-view"]) == 0
    assert main(["sweep", str(spec), "--out", str(folder), "-q", "--no-view", "--fresh"]) == 0
    assert spec.is_file() and (folder / "base.toml").is_file()


def test_an_edited_replay_file_is_another_sweep(tmp_path, capsys):
    csv = write(tmp_path / "u.csv", "t,T,Fx,Fl\n0,0.5,0,0\n")
    write(tmp_path / "base.toml", "duration = 0.5\n")
    spec = write(
        tmp_path / "spec.toml",
        'scenario = "base.toml"\ncontrollers = [{ kind = "replay", file = "u.csv" }]\n',
    )
    out = tmp_path / "s"
    assert main(["sweep", str(spec), "--out", str(out), "-q", "--no-view"]) == 0
    csv.write_text("t,T,Fx,Fl\n0,1.5,0,0\n")
    assert main(["sweep", str(spec), "--out", str(out), "-q", "--no-view"]) == 2
    assert "another sweep" in capsys.readouterr().err
