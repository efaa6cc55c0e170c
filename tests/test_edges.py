"""The edges a new user hits, each checked by what the user sees: help
texts, one warning spelling, simulate's times and file list, metrics.json, plot overlays,
specs copied away from their base scenario, MP4 without a system ffmpeg, progress bars,
the compile cache folder, and what the figures say where they have nothing to show."""

from __future__ import annotations

import io
import json
import math
import os
import re
import shutil
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from jibsway.cli import main, make_parser

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src" / "jibsway"
SCEN = ROOT / "scenarios"
QUICK = ROOT / "examples" / "quickstart.toml"


def write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def run_cli(*args: str, **env: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "jibsway.cli", *args],
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ, "PYTHONWARNINGS": "ignore", **env},
    )


# ----------------------------------------------------------------------------- help


def _subparsers() -> dict:
    parser = make_parser()
    (action,) = [a for a in parser._actions if a.dest == "command"]
    return action.choices


def test_top_level_help_is_plain_text_with_examples():
    text = make_parser().format_help()
    assert "``" not in text and ":class:" not in text and ":func:" not in text
    assert "examples:" in text and "jibsway SUBCOMMAND --help" in text
    assert "Exit status" in text


def test_every_subcommand_has_a_description_and_examples():
    subs = _subparsers()
    assert {"simulate", "plot", "sweep", "league", "tune", "identify"} <= set(subs)
    for name, parser in subs.items():
        assert parser.description and len(parser.description) > 20, name
        assert (parser.epilog or "").startswith("examples:"), name
        help_text = parser.format_help()
        # the examples are printed as written, each a jibsway command of this subcommand
        lines = [ln.strip() for ln in help_text.split("examples:")[1].splitlines() if ln.strip()]
        assert lines and all(ln.startswith(f"jibsway {name} ") for ln in lines), (name, lines)
        assert "``" not in help_text, name


def test_subcommand_errors_point_at_the_subcommands_help(capsys):
    for argv, name in ((["simulate"], "simulate"), (["sweep", "--workers", "x"], "sweep")):
        with pytest.raises(SystemExit) as stop:
            main(argv)
        assert stop.value.code == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and f"(see jibsway {name} --help)" in err, err
    with pytest.raises(SystemExit):
        main(["nonsense"])
    assert "(see jibsway --help)" in capsys.readouterr().err


# ----------------------------------------------------------------------------- warnings


def test_warnings_have_one_spelling_in_the_source():
    """Every warning line is written ``jibsway: warning: ...``; no ``warn:`` anywhere."""
    bad = []
    for path in SRC.rglob("*.py"):
        for i, line in enumerate(path.read_text().splitlines(), 1):
            code = line.split("#")[0]
            if re.search(r"""["'][^"']*\bwarn:""", code):
                bad.append(f"{path.name}:{i}: {line.strip()}")
            # a warning written to stderr by hand must carry the one prefix
            for m in re.finditer(r"""stderr\.write\(\s*f?["']([^"']*)""", code):
                if "warning" in m.group(1) and not m.group(1).startswith("jibsway: warning: "):
                    bad.append(f"{path.name}:{i}: {line.strip()}")
    assert not bad, bad


def test_a_crossed_limit_is_a_warning_line(tmp_path):
    # quickstart's trolley passes 0.5 m at about 2.5 s: a limit there is crossed (warn)
    proc = run_cli(
        "simulate",
        str(QUICK),
        "--out",
        str(tmp_path / "o"),
        "--no-view",
        "--set",
        "duration=3.0",
        "--set",
        "limits.x_max=0.5",
    )
    assert proc.returncode == 0, proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if "trolley_range" in ln]
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("jibsway: warning: limit 'trolley_range' crossed at t = ")
    assert "the run went on" in lines[0]
    assert "warn:" not in proc.stderr


# ----------------------------------------------------------------------------- simulate


def _times(line: str) -> dict[str, float]:
    return {k: float(v) for k, v in re.findall(r"(load|kernels|run|write) ([0-9.]+) s", line)}


def test_simulate_reports_load_kernels_run_and_write_apart(tmp_path):
    out = tmp_path / "run"
    started = time.monotonic()
    proc = run_cli("simulate", str(QUICK), "--out", str(out), "--no-view", "--set", "duration=1.0")
    whole = time.monotonic() - started
    assert proc.returncode == 0, proc.stderr
    line = proc.stdout.strip().splitlines()[-1]
    times = _times(line)
    assert set(times) == {"load", "kernels", "run", "write"}, line
    # four disjoint parts of one process: none negative, together no longer than the process
    # (which also starts the interpreter).  How the parts compare with each other depends on
    # the machine's load and on whether the kernels are cached, so that is not asserted.
    assert min(times.values()) >= 0 and sum(times.values()) <= whole, (line, whole)
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["wall_time_s"] == pytest.approx(times["run"], abs=0.0015)


def test_plot_figures_are_listed_in_the_summary_and_the_marker(tmp_path):
    out = tmp_path / "run"
    proc = run_cli("simulate", str(QUICK), "--out", str(out), "--plot", "--set", "duration=2.0")
    assert proc.returncode == 0, proc.stderr
    marker = json.loads((out / "jibsway-complete.json").read_text())
    for name in ("states.png", "swing.png", "inputs.png"):
        assert name in marker["files"] and name in proc.stdout
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "view.html" in marker["files"] and "view.html" in proc.stdout


def test_metrics_json_has_settling_time_and_overshoot_as_reproduce_computes(tmp_path):
    from jibsway.analysis.metrics import table2_row
    from jibsway.engine import simulate
    from jibsway.scenario import load

    fig2 = SCEN / "paper" / "fig2.toml"
    out = tmp_path / "smc"
    assert (
        main(
            [
                "simulate",
                str(fig2),
                "--out",
                str(out),
                "-q",
                "--no-view",
                "--set",
                'controller.kind="smc"',
            ]
        )
        == 0
    )
    metrics = json.loads((out / "metrics.json").read_text())
    sc = load(fig2, ['controller.kind="smc"'])
    row = table2_row(simulate(sc.system, sc.options), sc.system.reference)
    for key in (
        "t_r_alpha",
        "t_r_x",
        "t_r_l",
        "overshoot_alpha_deg",
        "overshoot_x_m",
        "overshoot_l_m",
    ):
        expected = None if math.isnan(row[key]) else row[key]  # JSON: null for "never"
        assert metrics[key] == expected, key  # the same names, the same numbers
    # physics: SMC overshoots the trolley target (0.8 m) visibly and settles after t_d = 5 s
    x = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1, usecols=2)
    assert metrics["overshoot_x_m"] == pytest.approx(x.max() - 0.8, abs=1e-9)
    assert metrics["overshoot_x_m"] > 0.01
    assert 5.0 < metrics["t_r_x"] < 15.0


def test_a_run_that_never_settles_has_a_null_settling_time(tmp_path):
    out = tmp_path / "short"
    assert (
        main(
            ["simulate", str(QUICK), "--out", str(out), "-q", "--no-view", "--set", "duration=2.0"]
        )
        == 0
    )
    metrics = json.loads((out / "metrics.json").read_text())
    # a 2 s run of a 5 s move is still moving: no settling time, JSON null (not NaN)
    assert metrics["t_r_alpha"] is None and metrics["t_r_x"] is None


# ----------------------------------------------------------------------------- plot


@pytest.fixture(scope="module")
def two_runs(tmp_path_factory):
    base = tmp_path_factory.mktemp("runs")
    for name, kind in (("pd", "pd"), ("smc", "smc")):
        argv = [
            "simulate",
            str(SCEN / "paper" / "fig2.toml"),
            "--out",
            str(base / name),
            "-q",
            "--no-view",
            "--set",
            "duration=3.0",
            "--set",
            f'controller.kind="{kind}"',
        ]
        assert main(argv) == 0
    return base


def test_plot_overlays_several_runs(two_runs, tmp_path, capsys):
    from PIL import Image

    one, both = tmp_path / "one", tmp_path / "both"
    assert main(["plot", str(two_runs / "pd"), "--out", str(one), "-q"]) == 0
    assert main(["plot", str(two_runs / "pd"), str(two_runs / "smc"), "--out", str(both)]) == 0
    printed = capsys.readouterr().out.split()
    assert sorted(Path(p).name for p in printed) == ["inputs.png", "states.png", "swing.png"]
    for name in ("states.png", "swing.png", "inputs.png"):
        a = np.asarray(Image.open(one / name).convert("RGB"), dtype=int)
        b = np.asarray(Image.open(both / name).convert("RGB"), dtype=int)
        # the overlay draws the second run in the second colour (matplotlib's C1, orange)
        orange = np.array([255, 127, 14])
        assert (np.abs(b - orange).sum(axis=2) < 40).sum() > 200, name
        assert (np.abs(a - orange).sum(axis=2) < 40).sum() < (
            np.abs(b - orange).sum(axis=2) < 40
        ).sum()
    # a folder of run folders is several runs, as for view and animate
    assert main(["plot", str(two_runs), "--out", str(tmp_path / "folder"), "-q"]) == 0
    assert (tmp_path / "folder" / "states.png").is_file()


def test_plot_of_several_runs_needs_out(two_runs, capsys):
    assert main(["plot", str(two_runs / "pd"), str(two_runs / "smc")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--out" in err


# ----------------------------------------------------------------------------- specs


def _small_base(folder: Path) -> Path:
    return write(folder / "base.toml", 'duration = 1.0\n[controller]\nkind = "pd"\n')


def _spec(folder: Path, scenario: str) -> Path:
    return write(
        folder / "spec.toml",
        f"""
scenario = "{scenario}"
controllers = ["pd", "lqr"]
samples = 3
seed = 5
[vary]
"plant.m" = {{ uniform = [0.5, 1.5] }}
""",
    )


def test_a_copied_spec_names_the_path_it_tried(tmp_path, capsys):
    home = tmp_path / "project" / "specs"
    home.mkdir(parents=True)
    _small_base(tmp_path / "project")
    spec = _spec(home, "../base.toml")
    copied = tmp_path / "elsewhere" / "spec.toml"
    copied.parent.mkdir()
    shutil.copy(spec, copied)
    assert main(["sweep", str(copied), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    tried = (tmp_path / "base.toml").resolve()
    assert f"{copied}: scenario: '../base.toml' is relative to the spec's folder" in err
    assert str(tried) in err and "--scenario" in err
    assert not (tmp_path / "out").exists()


def test_scenario_samples_and_set_on_the_command_line(tmp_path, capsys):
    base = _small_base(tmp_path)
    far = tmp_path / "far"
    far.mkdir()
    spec = _spec(far, "../missing.toml")
    out = tmp_path / "out"
    argv = [
        "sweep",
        str(spec),
        "--out",
        str(out),
        "--no-view",
        "-q",
        "--scenario",
        str(base),
        "--samples",
        "2",
        "--set",
        "plant.Mt=5.0",
        "--set",
        "friction.enabled=false",
    ]
    assert main(argv) == 0, capsys.readouterr().err
    table = pd.read_parquet(out / "runs.parquet")
    assert len(table) == 2 * 2  # two samples, two controllers
    resolved = tomllib.loads((out / "scenario.resolved.toml").read_text())
    assert resolved["plant"]["Mt"] == 5.0 and resolved["friction"]["enabled"] is False
    # the recorded spec is the effective one, and runs from any folder
    recorded = (out / "spec.toml").read_text()
    assert "--samples 2" in recorded and "--set plant.Mt=5.0" in recorded
    again = tmp_path / "again"
    assert main(["sweep", str(out / "spec.toml"), "--out", str(again), "--no-view", "-q"]) == 0
    pd.testing.assert_frame_equal(table, pd.read_parquet(again / "runs.parquet"))
    # a --set on a key that [vary] draws would be overwritten by the draw: refused
    assert main([*argv[:4], "--scenario", str(base), "--set", "plant.m=2.0"]) == 2
    assert "plant.m is varied by [vary]" in capsys.readouterr().err


def test_league_tune_and_identify_specs_name_their_relative_base(tmp_path, capsys):
    for shipped, command in (
        (SCEN / "league" / "paper.toml", "league"),
        (SCEN / "tune" / "pd_payload_rope.toml", "tune"),
        (ROOT / "examples" / "identify" / "friction_mass.toml", "identify"),
    ):
        copied = tmp_path / command / shipped.name
        copied.parent.mkdir()
        shutil.copy(shipped, copied)
        assert main([command, str(copied), "--out", str(tmp_path / f"{command}-out")]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1, err
        assert "is relative to the spec's folder" in err and "--scenario" in err, err


# ----------------------------------------------------------------------------- MP4


def test_mp4_without_a_system_ffmpeg(two_runs, tmp_path, monkeypatch, capsys):
    pytest.importorskip("imageio_ffmpeg")
    monkeypatch.setattr(shutil, "which", lambda name: None)  # no ffmpeg on PATH
    monkeypatch.setenv("PATH", str(Path(sys.executable).parent))
    out = tmp_path / "run.mp4"
    assert (
        main(["animate", str(two_runs / "pd"), "--out", str(out), "--max-frames", "8", "-q"]) == 0
    )
    assert out.stat().st_size > 1000 and out.read_bytes()[4:8] == b"ftyp"
    # neither imageio-ffmpeg nor a system ffmpeg: one line that says how to get one
    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)
    assert main(["animate", str(two_runs / "pd"), "--out", str(tmp_path / "b.mp4")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and 'pip install "imageio-ffmpeg>=0.5"' in err
    assert "apt install ffmpeg" in err and not (tmp_path / "b.mp4").exists()


# ----------------------------------------------------------------------------- progress


class _Stream(io.StringIO):
    def __init__(self, tty: bool) -> None:
        super().__init__()
        self._tty = tty

    def isatty(self) -> bool:
        return self._tty


def test_progress_is_plain_lines_every_few_seconds_off_a_terminal(monkeypatch):
    from jibsway import progress

    clock = [0.0]
    monkeypatch.setattr(progress.time, "perf_counter", lambda: clock[0])
    stream = _Stream(tty=False)
    show = progress.runs_progress("sweep", stream)
    for i in range(0, 101):
        clock[0] = 0.1 * i  # 10 s in all, a call every 0.1 s
        show(i, 100)
    lines = stream.getvalue().splitlines()
    assert "\r" not in stream.getvalue()
    # one at the first call, one every 5 s, and the last
    assert len(lines) == 3, lines
    assert lines[-1] == "sweep: 100/100 runs, 10.0 runs/s, ETA 0 s"


def test_progress_on_a_terminal_is_a_tqdm_bar():
    from jibsway import progress

    stream = _Stream(tty=True)
    show = progress.simulation_progress("quick.toml", stream)
    for t in np.linspace(0.0, 15.0, 31):
        show(float(t), 15.0)
    text = stream.getvalue()
    assert "\r" in text and "quick.toml" in text and "100%" in text
    assert show.bar is None  # closed at the end


def test_tqdm_is_imported_only_for_a_bar():
    code = (
        "import sys, io, jibsway.progress as p\n"
        "p.runs_progress('sweep', io.StringIO())(1, 2)\n"
        "print('tqdm' in sys.modules)"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert proc.stdout.strip() == "False"


# ----------------------------------------------------------------------------- cache folder


def _cache_dir(env: dict[str, str | None]) -> str:
    full = {k: v for k, v in os.environ.items() if k not in env}
    full.update({k: v for k, v in env.items() if v is not None})
    code = "from jibsway._jit import cache_dir, source_hash; print(cache_dir())"
    proc = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=full, check=True
    )
    return proc.stdout.strip()


def test_cache_folder_is_the_platforms_user_cache_with_the_source_hash(tmp_path):
    import numba

    from jibsway._jit import source_hash

    leaf = f"{numba.__version__}-{source_hash()}"
    xdg = tmp_path / "xdg"
    got = _cache_dir({"NUMBA_CACHE_DIR": None, "XDG_CACHE_HOME": str(xdg)})
    assert got == str(xdg / "jibsway" / "numba" / leaf)
    got = _cache_dir({"NUMBA_CACHE_DIR": str(tmp_path / "nb"), "XDG_CACHE_HOME": str(xdg)})
    assert got == str(tmp_path / "nb" / "jibsway" / leaf)
    home = tmp_path / "home"
    got = _cache_dir({"NUMBA_CACHE_DIR": None, "XDG_CACHE_HOME": None, "HOME": str(home)})
    assert got == str(home / ".cache" / "jibsway" / "numba" / leaf)


# ----------------------------------------------------------------------------- figures


def test_display_names_cover_every_key_the_shipped_specs_vary():
    from jibsway.analysis.metrics import METRIC_NAMES
    from jibsway.campaign.spec import load_spec
    from jibsway.labels import key_label, metric_label
    from jibsway.league.spec import DEFAULT_METRICS
    from jibsway.sweep.figures import axis_label

    seen = 0
    for path in (*SCEN.glob("sweeps/*.toml"), SCEN / "league" / "paper.toml"):
        spec = load_spec(path, extra_keys=frozenset(tomllib.loads(path.read_text())) - {"vary"})
        for d in spec.vary.distributions:
            label = axis_label(spec, d.key)
            seen += 1
            assert label != d.key and re.search(r"\[[^\]]+\]$", label), (d.key, label)
            if d.scale:  # the column is a factor on the base value: no physical unit
                assert label.endswith("(× base value) [-]"), label
    assert seen >= 10
    for metric in (*METRIC_NAMES, *DEFAULT_METRICS):
        assert metric_label(metric) != metric, metric
    assert key_label("plant.m") == "payload mass m [kg]"
    assert key_label("reference.l.target") == "target rope length [m]"
    assert metric_label("e_s_x_m") == "final trolley error [m]"
    assert key_label("no.such.key") == "no.such.key"


def test_curves_on_top_of_each_other_are_drawn_once_with_both_names():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from jibsway.plotting import _plot_merged

    t = np.linspace(0, 1, 50)
    fig, ax = plt.subplots()
    _plot_merged(
        ax,
        t,
        [
            ("a", np.sin(t), {}),
            ("b", np.ones_like(t), {}),
            ("c", np.ones_like(t), {}),
            ("d", np.ones_like(t) + 1e-9, {}),
        ],
    )
    labels = [line.get_label() for line in ax.lines]
    plt.close(fig)
    assert labels == ["a", "b = c ≈ d"]


def test_heat_map_bins_follow_the_data():
    from jibsway.sweep.figures import _binned_median, _quantile_edges

    rng = np.random.default_rng(3)
    # crowded near 0, a few far out: the usual shape of a log-spread parameter
    x = pd.Series(np.concatenate([rng.uniform(0.0, 0.1, 390), rng.uniform(0.9, 1.0, 10)]))
    y = pd.Series(rng.uniform(0, 1, 400))
    v = pd.Series(np.ones(400))
    even = _binned_median(x, y, v, np.linspace(x.min(), x.max(), 5), np.linspace(0, 1, 5))
    fitted = _binned_median(
        x, y, v, _quantile_edges(x.to_numpy(), 4), _quantile_edges(y.to_numpy(), 4)
    )
    assert np.isnan(even).sum() >= 4  # the even grid leaves the tail's cells empty
    assert not np.isnan(fitted).any()  # every quantile cell holds runs


def test_sweep_figures_say_which_controllers_never_reached(tmp_path, monkeypatch):
    from jibsway.campaign.spec import load_spec
    from jibsway.sweep import figures

    base = _small_base(tmp_path)
    spec_path = _spec(tmp_path, base.name)
    out = tmp_path / "out"
    # 1 s of a 5 s move: no run reaches its target
    assert main(["sweep", str(spec_path), "--out", str(out), "--no-view", "-q"]) == 0
    texts: dict[str, list[str]] = {}
    labels: dict[str, list[str]] = {}

    def keep(fig, path, plt):
        texts[path.name] = [t.get_text() for ax in fig.axes for t in ax.texts]
        labels[path.name] = [ax.get_xlabel() for ax in fig.axes]
        plt.close(fig)
        return path

    monkeypatch.setattr(figures, "save_figure", keep)
    figures.plot_sweep(load_spec(spec_path), pd.read_parquet(out / "runs.parquet"), tmp_path)
    assert "no run reached" in texts["compare.png"]
    assert any("no run reached the target: all runs" in t for t in texts["vs_plant_m.png"])
    assert "payload mass m [kg]" in labels["vs_plant_m.png"]


@pytest.mark.slow
def test_robustness_marks_stopped_runs_and_draws_its_table(tmp_path):
    out = tmp_path / "rob"
    assert main(["robustness", "--out", str(out), "--duration", "1.0", "-q"]) == 0
    md = (out / "ROBUSTNESS.md").read_text()
    csv = pd.read_csv(out / "robustness.csv")
    assert (out / "robustness.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    stopped = csv[csv["status"] != "completed"]
    assert len(stopped) > 0  # the 20 ms delay makes the sliding-mode laws diverge
    for row in stopped.itertuples():
        line = next(
            ln for ln in md.splitlines() if ln.startswith(f"| {row.effect} | {row.controller} |")
        )
        cells = [c.strip() for c in line.strip("|").split("|")]
        assert cells[2].startswith("**stopped at ") and math.isclose(
            float(cells[2].split()[2]), row.t_end, rel_tol=0.01
        )
        assert all(c == "-" for c in cells[3:-1])  # no numbers of a run that was stopped
        # and the summary names it as stopped instead of a change of its numbers
        assert f"{row.controller}: **stopped at" in md
    completed = csv[csv["status"] == "completed"]
    assert len(completed) > 0 and np.allclose(completed["t_end"], 1.0)


def test_league_figures_say_when_a_median_is_a_censored_one(tmp_path, monkeypatch):
    from jibsway.league import figures

    _small_base(tmp_path)
    spec = _spec(tmp_path, "base.toml")  # 1 s of a 5 s move: no run settles
    texts: dict[str, list[str]] = {}

    def keep(fig, path, plt):
        texts[path.name] = [t.get_text() for ax in fig.axes for t in ax.texts]
        texts[path.name] += [ax.get_title() for ax in fig.axes]
        fig.savefig(path, dpi=30)  # the command reads the file back
        plt.close(fig)
        return path

    monkeypatch.setattr(figures, "save_figure", keep)
    assert main(["league", str(spec), "--out", str(tmp_path / "league"), "-q"]) == 0
    assert texts["league.png"].count("3 of 3 never settled") == 2  # pd and lqr
    # nothing reached: the restricted mean counts every run at the 1 s horizon
    assert any("unreached at 1 s" in t for t in texts["league.png"])
