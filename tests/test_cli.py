"""The command line: run folders, reproducibility, overrides, and refusing bad input."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from jibsway.cli import main

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
COLUMNS = "t,alpha,x,l,theta1,theta2,alpha_dot,x_dot,l_dot,theta1_dot,theta2_dot,T,Fx,Fl"


def run_cli(*args: str) -> subprocess.CompletedProcess[str]:
    """The real console entry point in a fresh process, as a user would run it."""
    return subprocess.run(
        [sys.executable, "-m", "jibsway.cli", *args],
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ, "PYTHONWARNINGS": "ignore"},
    )


def write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def test_simulate_writes_the_run_folder(tmp_path):
    out = tmp_path / "run"
    assert main(["simulate", str(EXAMPLES / "quickstart.toml"), "--out", str(out), "-q"]) == 0
    names = {"trajectory.csv", "scenario.resolved.toml", "controller.json", "metrics.json"}
    assert names <= {p.name for p in out.iterdir()}
    header = (out / "trajectory.csv").read_text().splitlines()[0]
    assert header.startswith(COLUMNS)
    data = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)
    assert data.shape == (15001, len(header.split(",")))
    assert data[0, 1] == pytest.approx(np.radians(15.0))  # radians in the CSV
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["status"] == "completed" and metrics["jibsway_version"]
    ctrl = json.loads((out / "controller.json").read_text())
    assert ctrl["kind"] == "pd" and ctrl["nominal"]["m"] == 1.0


def test_resolved_scenario_reruns_bit_for_bit(tmp_path):
    scen = write(
        tmp_path / "s.toml",
        """
duration = 3.0
seed = 7
[sensor.noise]
theta1 = 0.05
[[disturbance.parts]]
dof = "x"
kind = "noise"
rms = 0.2
[[disturbance.parts]]
dof = "theta2"
kind = "sine"
amplitude = 0.01
phase = 30.0
""",
    )
    a, b = tmp_path / "a", tmp_path / "b"
    assert main(["simulate", str(scen), "--out", str(a), "-q"]) == 0
    assert main(["simulate", str(a / "scenario.resolved.toml"), "--out", str(b), "-q"]) == 0
    assert (a / "trajectory.csv").read_bytes() == (b / "trajectory.csv").read_bytes()
    resolved = (a / "scenario.resolved.toml").read_text()
    assert "f1 = 4.0" in resolved and "[sensor.noise]" in resolved


def test_set_overrides_keys(tmp_path):
    out = tmp_path / "run"
    args = [
        "simulate",
        str(EXAMPLES / "quickstart.toml"),
        "--out",
        str(out),
        "-q",
        "--set",
        "duration=2.0",
        "--set",
        "plant.m=1.5",
        "--set",
        "controller.kind=none",
    ]
    assert main(args) == 0
    resolved = (out / "scenario.resolved.toml").read_text()
    assert "duration = 2.0" in resolved and "m = 1.5" in resolved and 'kind = "none"' in resolved


def test_replay_file_is_relative_to_the_scenario(tmp_path):
    sub = tmp_path / "case"
    sub.mkdir()
    write(sub / "drive.csv", "t,T,Fx,Fl\n0,0,0,-9.8\n0.5,1,0,-9.8\n")
    write(sub / "s.toml", 'duration = 1.0\n[controller]\nkind = "replay"\nfile = "drive.csv"\n')
    out = tmp_path / "out"
    assert main(["simulate", str(sub / "s.toml"), "--out", str(out), "-q"]) == 0
    data = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)
    assert data[499, 11] == 0.0 and data[500, 11] == 1.0
    # the resolved scenario names the CSV absolutely, so it reruns from the run folder
    again = tmp_path / "again"
    assert main(["simulate", str(out / "scenario.resolved.toml"), "--out", str(again), "-q"]) == 0


BAD = [
    ("unknown key", "durration = 3.0\n", "durration: unknown key"),
    (
        "unknown table key",
        "[plant]\nmass = 1.0\n",
        "plant.mass: unknown key; allowed here: m, Mt, J0, g",
    ),
    ("wrong type", '[plant]\nm = "heavy"\n', "plant.m: must be a number, got str"),
    ("negative mass", "[plant]\nm = -1.0\n", "plant.m: must be > 0"),
    ("zero trolley mass", "[plant]\nMt = 0.0\n", "plant.Mt: must be > 0"),
    ("zero inertia", "[nominal]\nJ0 = 0\n", "nominal.J0: must be > 0"),
    ("nan", "[plant]\nm = nan\n", "plant.m: must be a number, got NaN"),
    ("inf dt", "dt = inf\n", "dt: must be finite"),
    ("zero dt", "dt = 0.0\n", "dt: must be > 0"),
    ("negative duration", "duration = -1.0\n", "duration: must be > 0"),
    (
        "control_dt not a multiple",
        "control_dt = 0.0015\n",
        "control_dt: must be a whole multiple of dt",
    ),
    ("rope length", "[initial]\nl = 0.0\n", "initial.l: must be > 0"),
    (
        "swing outside domain",
        "[initial]\ntheta2 = 95.0\n",
        "initial.theta2: must be within (-89, 89) deg",
    ),
    ("friction epsilon", "[friction.x]\nepsilon = 0.0\n", "friction.x.epsilon: must be > 0"),
    ("bad mode", 'mode = "fast"\n', 'mode: must be one of "continuous", "sampled"'),
    ("bad controller", '[controller]\nkind = "magic"\n', "controller.kind: must be one of"),
    (
        "bad controller key",
        '[controller]\nkind = "pd"\nki = [1, 2, 3]\n',
        'controller.ki: unknown key for kind "pd"',
    ),
    (
        "missing replay",
        '[controller]\nkind = "replay"\nfile = "nope.csv"\n',
        "controller.file: file not found",
    ),
    (
        "bad dof",
        '[[disturbance.parts]]\ndof = "y"\nkind = "sine"\n',
        "disturbance.parts[0].dof: must be one of",
    ),
    ("syntax", "duration = \n", "(syntax): not valid TOML"),
    ("table expected", "plant = 3\n", "plant: must be a table"),
]


@pytest.mark.parametrize(("name", "text", "message"), BAD, ids=[b[0] for b in BAD])
def test_bad_input_is_refused_with_one_line(tmp_path, capsys, name, text, message):
    scen = write(tmp_path / "bad.toml", text)
    out = tmp_path / "out"
    out.mkdir()
    keep = write(out / "trajectory.csv", "precious\n")
    assert main(["simulate", str(scen), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    assert str(scen) in err and message in err, err
    assert "Traceback" not in err
    assert keep.read_text() == "precious\n"
    assert sorted(p.name for p in out.iterdir()) == ["trajectory.csv"]


def test_bad_override_and_missing_file_and_directory(tmp_path, capsys):
    quick = str(EXAMPLES / "quickstart.toml")
    assert main(["simulate", quick, "--out", str(tmp_path / "o"), "--set", "plant.m=abc"]) == 2
    assert "plant.m: must be a number" in capsys.readouterr().err
    assert main(["simulate", quick, "--out", str(tmp_path / "o"), "--set", "plant"]) == 2
    assert "--set KEY=VALUE" in capsys.readouterr().err
    assert main(["simulate", str(tmp_path / "none.toml"), "--out", str(tmp_path / "o")]) == 2
    assert "no such file" in capsys.readouterr().err
    assert main(["simulate", str(tmp_path), "--out", str(tmp_path / "o")]) == 2
    assert "is a directory" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_usage_errors_exit_2_in_one_line():
    proc = run_cli("simulate")
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr


def test_fresh_process_refuses_bad_input_without_traceback(tmp_path):
    scen = write(tmp_path / "bad.toml", "[plant]\nm = -3\n")
    proc = run_cli("simulate", str(scen), "--out", str(tmp_path / "o"))
    assert proc.returncode == 2
    assert proc.stderr.strip() == f"jibsway: error: {scen}: plant.m: must be > 0, got -3"


def test_every_example_loads_and_runs(tmp_path):
    examples = sorted(EXAMPLES.glob("*.toml"))
    assert len(examples) >= 3
    for i, path in enumerate(examples):
        out = tmp_path / f"run{i}"
        assert main(["simulate", str(path), "--out", str(out), "-q", "--set", "duration=1.0"]) == 0
        assert (out / "trajectory.csv").exists()


def test_plot_draws_three_pngs(tmp_path):
    out = tmp_path / "run"
    main(
        [
            "simulate",
            str(EXAMPLES / "quickstart.toml"),
            "--out",
            str(out),
            "-q",
            "--set",
            "duration=2.0",
        ]
    )
    assert main(["plot", str(out), "-q"]) == 0
    for name in ("states.png", "swing.png", "inputs.png"):
        png = (out / name).read_bytes()
        assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000


def test_import_is_light():
    heavy = "('matplotlib', 'numba', 'scipy', 'pandas', 'sympy')"
    code = f"import sys, jibsway; print(sorted(m for m in {heavy} if m in sys.modules))"
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert proc.stdout.strip() == "[]"


def test_defaults_prints_a_loadable_scenario(capsys, tmp_path):
    assert main(["defaults"]) == 0
    text = capsys.readouterr().out
    scen = write(tmp_path / "d.toml", text)
    assert (
        main(["simulate", str(scen), "--out", str(tmp_path / "o"), "-q", "--set", "duration=0.5"])
        == 0
    )


HOSTILE = [
    ("huge integer", "duration = 1" + "0" * 400 + "\n", "within the float range"),
    ("too many samples", "duration = 1e9\n", "dt: duration / dt must be at most"),
    ("denormal dt", "dt = 5e-324\n", "dt: duration / dt must be at most"),
    ("delay longer than the run", "[sensor]\ndelay = 1e30\n", "sensor.delay: must be <= duration"),
    ("control_dt longer than the run", "control_dt = 1e30\n", "control_dt: must be <= duration"),
    (
        "noise components",
        '[[disturbance.parts]]\ndof = "x"\nkind = "noise"\ncomponents = 10000000000000\n',
        "components: must be <= 10000",
    ),
    (
        "pulses",
        '[[disturbance.parts]]\ndof = "x"\nkind = "pulse"\nperiod = 1e-300\nwidth = 1e-301\n',
        "period: gives more than 100000 pulses",
    ),
    (
        "part not a table",
        "[disturbance]\nparts = [1, 2]\n",
        "disturbance.parts[0]: must be a table",
    ),
    ("moves not tables", "[reference.x]\nmoves = [0.5]\n", "reference.x.moves[0]: must be a table"),
    ("bool for a number", "[plant]\nm = true\n", "plant.m: must be a number, got bool"),
    ("not utf-8", b"duration = \xff\n", "is not UTF-8"),
    ("empty file", "", None),
]


@pytest.mark.slow
def test_hostile_input_in_a_fresh_process_never_gives_a_traceback(tmp_path):
    for i, (name, text, message) in enumerate(HOSTILE):
        scen = tmp_path / f"h{i}.toml"
        scen.write_bytes(text if isinstance(text, bytes) else text.encode())
        out = tmp_path / f"out{i}"
        proc = run_cli("simulate", str(scen), "--out", str(out), "-q")
        if message is None:  # an empty file is a valid scenario: every default
            assert proc.returncode == 0, (name, proc.stderr)
            continue
        assert proc.returncode == 2, (name, proc.stderr)
        assert "Traceback" not in proc.stderr and proc.stderr.count("\n") == 1, (name, proc.stderr)
        assert message in proc.stderr, (name, proc.stderr)
        assert not out.exists(), name


def test_out_paths_that_cannot_receive_the_run_are_refused_before_it(tmp_path, capsys):
    quick = str(EXAMPLES / "quickstart.toml")
    afile = write(tmp_path / "afile", "x")
    assert main(["simulate", quick, "--out", str(afile / "sub"), "-q"]) == 2
    assert "is a file" in capsys.readouterr().err
    (tmp_path / "d" / "trajectory.csv").mkdir(parents=True)
    assert main(["simulate", quick, "--out", str(tmp_path / "d"), "-q"]) == 2
    assert "is a folder" in capsys.readouterr().err


def test_plot_refuses_a_folder_that_is_not_a_run(tmp_path, capsys):
    write(tmp_path / "trajectory.csv", "")
    assert main(["plot", str(tmp_path)]) == 2
    assert "missing columns" in capsys.readouterr().err
    write(tmp_path / "trajectory.csv", "t,alpha\n0,zero\n")
    assert main(["plot", str(tmp_path)]) == 2


@pytest.mark.slow
def test_every_example_reruns_bit_for_bit_from_its_resolved_scenario(tmp_path):
    for i, path in enumerate(sorted(EXAMPLES.glob("*.toml"))):
        a, b = tmp_path / f"a{i}", tmp_path / f"b{i}"
        assert main(["simulate", str(path), "--out", str(a), "-q", "--set", "duration=4.0"]) == 0
        assert main(["simulate", str(a / "scenario.resolved.toml"), "--out", str(b), "-q"]) == 0
        assert (a / "trajectory.csv").read_bytes() == (b / "trajectory.csv").read_bytes(), path


def test_resolved_file_survives_control_characters_in_paths(tmp_path):
    odd = tmp_path / "we\x7fird"
    odd.mkdir()
    write(odd / "drive.csv", "t,T,Fx,Fl\n0,0,0,-9.8\n")
    write(odd / "s.toml", 'duration = 0.5\n[controller]\nkind = "replay"\nfile = "drive.csv"\n')
    a, b = tmp_path / "a", tmp_path / "b"
    assert main(["simulate", str(odd / "s.toml"), "--out", str(a), "-q"]) == 0
    assert main(["simulate", str(a / "scenario.resolved.toml"), "--out", str(b), "-q"]) == 0


def test_a_finished_folder_carries_its_marker_and_loading_runs_no_code(tmp_path):
    import importlib

    from jibsway.output import COMPLETE_MARKER

    # the loader is split into modules (jibsway.scenario.load is the function)
    parts = ("loader", "read", "keys", "table", "sections", "shipped")
    modules = [importlib.import_module(f"jibsway.scenario.{m}") for m in parts]
    out = tmp_path / "run"
    assert (
        main(
            [
                "simulate",
                str(EXAMPLES / "quickstart.toml"),
                "--out",
                str(out),
                "-q",
                "--set",
                "duration=0.2",
            ]
        )
        == 0
    )
    marker = json.loads((out / COMPLETE_MARKER).read_text())
    from jibsway.view.html import plotly_file_name  # the view's shared plotly.js

    run_files = ["trajectory.csv", "scenario.resolved.toml", "controller.json", "metrics.json"]
    assert sorted(marker["files"]) == sorted([*run_files, "view.html", plotly_file_name()])
    for module in modules:
        source = Path(module.__file__).read_text()
        # shipped.py finds the package's files with importlib.resources, which runs nothing
        source = source.replace("from importlib import resources", "")
        for forbidden in ("eval(", "exec(", "pickle", "__import__", "importlib"):
            assert forbidden not in source, (module.__name__, forbidden)


def _folder_bytes(folder: Path) -> dict[str, bytes]:
    """A run folder's files, but the lock (it holds the process id) and the run's wall
    time in metrics.json (it differs from run to run)."""
    out = {}
    for path in sorted(folder.iterdir()):
        if path.name == ".jibsway.lock":
            continue
        data = path.read_bytes()
        if path.name == "metrics.json":
            metrics = json.loads(data)
            assert metrics.pop("wall_time_s") > 0
            data = json.dumps(metrics).encode()
        out[path.name] = data
    return out


def test_a_fresh_simulate_process_ends_with_its_files_whole_and_its_status(tmp_path):
    # the console entry ends a simulate process at once when the command returns
    # (os._exit): its files, its summary line and its exit status are those of the command
    # run inside a process that goes on (main with argv)
    scen = str(EXAMPLES / "quickstart.toml")
    args = ["--set", "duration=2.0"]
    # stdout buffered, as in a terminal-less run: the summary line is in the buffer at the end
    env = {k: v for k, v in os.environ.items() if k != "PYTHONUNBUFFERED"}
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "jibsway.cli",
            "simulate",
            scen,
            "--out",
            str(tmp_path / "fresh"),
            *args,
        ],
        capture_output=True,
        text=True,
        timeout=300,
        env={**env, "PYTHONWARNINGS": "ignore"},
    )
    assert proc.returncode == 0, proc.stderr
    line = proc.stdout.splitlines()
    assert len(line) == 1 and line[0].startswith(f"completed: wrote {tmp_path / 'fresh'}/ (")
    assert line[0].endswith(" s") and "write " in line[0]
    assert main(["simulate", scen, "--out", str(tmp_path / "kept"), "-q", *args]) == 0
    fresh, kept = _folder_bytes(tmp_path / "fresh"), _folder_bytes(tmp_path / "kept")
    assert sorted(fresh) == sorted(kept) and "view.html" in fresh
    for name in fresh:
        assert fresh[name] == kept[name], name
    rows = fresh["trajectory.csv"].decode().splitlines()
    assert len(rows) == 1 + 2001  # the header, then every sample of 2 s at dt = 1 ms
    assert fresh["view.html"].endswith(b"</html>\n")


def test_a_fresh_simulate_process_that_stops_early_exits_0_and_says_so(tmp_path):
    # a run that stops on a limit is a completed command: exit status 0, the limit and the
    # stop on stderr, the status in metrics.json
    out = tmp_path / "stopped"
    proc = run_cli(
        "simulate", str(EXAMPLES / "quickstart.toml"), "--out", str(out), "--set",
        "limits.swing_warn=0.01", "-q",
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["status"] != "completed"
    assert "jibsway: warning: limit 'swing' crossed" in proc.stderr
    assert f"jibsway: run {metrics['status']}: " in proc.stderr
    assert proc.stdout == ""
