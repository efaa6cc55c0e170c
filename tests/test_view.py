"""The 3-D browser view and the animations: the page's content, the loader, and a real browser.

Run folders come from real ``jibsway simulate`` runs.  The browser tests drive Debian's
Chromium with Playwright (never a downloaded browser): without it they are skipped on a
workstation and fail in CI (the environment variable CI set).
"""

from __future__ import annotations

import csv
import html
import json
import math
import re
import shutil
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from chromium import chromium

from jibsway import cli
from jibsway.errors import InputError
from jibsway.view import ViewRun, load_view_run, payload_positions, view_html
from jibsway.view.data import COLORS, TOWER_TOP
from jibsway.view.html import PLOTS, TOP_MARGIN

ROOT = Path(__file__).resolve().parents[1]
QUICKSTART = ROOT / "examples" / "quickstart.toml"


def tc(*argv: str) -> int:
    """``jibsway ARGV`` through the real entry point, with the view's subcommands."""
    modules = cli._COMMAND_MODULES
    if "jibsway.view.cli" not in modules:
        modules = (*modules, "jibsway.view.cli")
    saved = cli._COMMAND_MODULES
    cli._COMMAND_MODULES = modules
    try:
        return cli.main(list(argv))
    finally:
        cli._COMMAND_MODULES = saved


@pytest.fixture(scope="module")
def runs_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Two short real runs: the quickstart, and the same with softer gains."""
    root = tmp_path_factory.mktemp("runs")
    common = ["--set", "duration=3", "-q"]
    assert tc("simulate", str(QUICKSTART), "--out", str(root / "pd"), *common) == 0
    soft = ["--set", "controller.kp=[10.0, 10.0, 10.0]"]
    assert tc("simulate", str(QUICKSTART), "--out", str(root / "soft"), *soft, *common) == 0
    return root


def read_csv(path: Path) -> dict[str, np.ndarray]:
    """The trajectory's columns, read independently of the package (csv module)."""
    with path.open(newline="") as fh:
        rows = list(csv.reader(fh))
    data = np.array([[float(v) for v in r] for r in rows[1:]])
    return {name: data[:, i] for i, name in enumerate(rows[0])}


def expected_payload(cols: dict[str, np.ndarray], t: float) -> np.ndarray:
    """p = Rz(alpha) [x + l S1 C2, l S2, -l C1 C2] at the CSV row nearest to ``t``."""
    i = int(np.argmin(np.abs(cols["t"] - t)))
    a, x, l, th1, th2 = (cols[k][i] for k in ("alpha", "x", "l", "theta1", "theta2"))
    v = np.array(
        [
            x + l * math.sin(th1) * math.cos(th2),
            l * math.sin(th2),
            -l * math.cos(th1) * math.cos(th2),
        ]
    )
    rz = np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])
    return rz @ v


def page_data(page: str) -> dict:
    """The JSON the page embeds."""
    m = re.search(r'<script type="application/json" id="jibsway-data">(.*?)</script>', page, re.S)
    assert m
    return json.loads(m.group(1))


# --- the page and the loader ---------------------------------------------------------------


def test_page_is_self_contained_and_holds_every_run(runs_dir):
    runs = [load_view_run(runs_dir / "pd"), load_view_run(runs_dir / "soft")]
    page = view_html(runs, "two runs")
    # nothing is fetched: no external scripts, styles or images
    assert not re.search(r"<(script|link|img|iframe)[^>]*(src|href)\s*=", page, re.I)
    assert "Plotly.newPlot" in page and "<title>two runs</title>" in page
    data = page_data(page)
    assert [r["name"] for r in data["runs"]] == ["pd", "soft"]
    for r in data["runs"]:
        assert len(r["t"]) == 151  # 3 s at 50 frames/s, both ends kept
        assert all(len(r[k]) == 151 for k in ("px", "py", "pz", "tx", "ty", "jx", "jy"))
    assert data["duration"] == pytest.approx(3.0)
    # a 15 s run is well under plotly.js's own size on top
    assert len(page) < len(__import__("plotly.offline").offline.get_plotlyjs()) + 400_000


def test_loader_reads_the_folder_in_si_units(runs_dir):
    run = load_view_run(runs_dir / "pd")
    cols = read_csv(runs_dir / "pd" / "trajectory.csv")
    np.testing.assert_array_equal(run.t, cols["t"])
    np.testing.assert_array_equal(run.q[:, 0], cols["alpha"])  # radians, as in the file
    np.testing.assert_array_equal(run.u[:, 1], cols["Fx"])
    assert run.name == "pd"
    # quickstart: alpha 15 -> 45 deg, x 0.3 -> 0.8 m, l 0.5 -> 1.0 m
    np.testing.assert_allclose(run.target, [math.radians(45), 0.8, 1.0])
    assert run.reference is not None
    np.testing.assert_allclose(run.reference[0], [math.radians(15), 0.3, 0.5])
    assert run.x_max == 1.5


def test_frames_are_rows_of_the_trajectory(runs_dir):
    run = load_view_run(runs_dir / "pd")
    small = run.downsample(50.0)
    assert small.t.size == 151
    rows = np.searchsorted(run.t, small.t)
    np.testing.assert_array_equal(run.t[rows], small.t)
    np.testing.assert_array_equal(run.q[rows], small.q)
    np.testing.assert_allclose(np.diff(small.t), 0.02, atol=1e-9)


def test_from_result_equals_the_folder(runs_dir):
    from jibsway.engine import simulate
    from jibsway.scenario import load

    scenario = load(QUICKSTART, ["duration=3"])
    result = simulate(scenario.system, scenario.options)
    mem = ViewRun.from_result("pd", result, scenario.resolved)
    disk = load_view_run(runs_dir / "pd")
    np.testing.assert_array_equal(mem.t, disk.t)
    np.testing.assert_array_equal(mem.q, disk.q)  # the CSV keeps every bit
    np.testing.assert_array_equal(mem.target, disk.target)
    assert page_data(view_html([mem]))["runs"] == page_data(view_html([disk]))["runs"]


def test_from_result_with_fps_is_the_run_downsampled_first():
    # simulate draws its page from the run downsampled before its reference is evaluated:
    # the same frames, reference and page as the whole run downsampled afterwards
    from jibsway.engine import simulate
    from jibsway.scenario import load

    scenario = load(QUICKSTART, ["duration=3"])
    result = simulate(scenario.system, scenario.options)
    whole = ViewRun.from_result("pd", result, scenario.resolved)
    first = ViewRun.from_result("pd", result, scenario.resolved, fps=50.0)
    after = whole.downsample(50.0)
    assert first.t.size == 151 < whole.t.size  # 3 s at 50 frames/s, both ends kept
    for key in ("t", "q", "u", "reference", "payload_xyz", "tension", "target"):
        np.testing.assert_array_equal(getattr(first, key), getattr(after, key), err_msg=key)
    assert view_html([first]) == view_html([whole])


def test_payload_positions_match_the_compiled_kernel():
    from jibsway.model.kernels import payload_position

    rng = np.random.default_rng(1)
    q = np.column_stack(
        [
            rng.uniform(-3, 3, 50),
            rng.uniform(0.1, 1.5, 50),
            rng.uniform(0.1, 2.0, 50),
            rng.uniform(-1, 1, 50),
            rng.uniform(-1, 1, 50),
        ]
    )
    out = np.empty(3)
    for row, p in zip(q, payload_positions(q), strict=True):
        payload_position(np.ascontiguousarray(row), out)
        np.testing.assert_allclose(p, out, atol=1e-14)


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (None, "no trajectory.csv, trajectory.parquet, trajectory.mat or trajectory_10ms.csv here"),
        ("", "not a trajectory written by simulate"),
        ("t,alpha,x\n0,0,0\n", "missing columns l, theta1, theta2, T, Fx, Fl"),
        ("t,alpha,x,l,theta1,theta2,T,Fx,Fl\n", "no data rows"),
        ("t,alpha,x,l,theta1,theta2,T,Fx,Fl\n0,a,0,1,0,0,0,0,0\n", "not a trajectory"),
        ("t,alpha,x,l,theta1,theta2,T,Fx,Fl\n1,0,0,1,0,0,0,0,0\n0,0,0,1,0,0,0,0,0\n", "times"),
        ("t,alpha,x,l,theta1,theta2,T,Fx,Fl\n0,0,0,1,0,0,0,0,0\n1,0,inf,1,0,0,0,0,0\n", "x: must"),
        ("t,alpha,x,l,theta1,theta2,T,Fx,Fl\n0,0,0,1,0,0,0,0,0\n1,0,0,1,0,0,0,nan,0\n", "Fx: must"),
    ],
)
def test_malformed_folders_are_one_input_error(tmp_path, capsys, content, message):
    if content is not None:
        (tmp_path / "trajectory.csv").write_text(content)
    with pytest.raises(InputError, match=re.escape(message)):
        load_view_run(tmp_path)
    assert tc("view", str(tmp_path), "--out", str(tmp_path / "v.html")) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]
    assert not (tmp_path / "v.html").exists()


def test_bad_scenario_file_and_missing_folder(tmp_path, runs_dir):
    run = tmp_path / "run"
    shutil.copytree(runs_dir / "pd", run)
    (run / "scenario.resolved.toml").write_text("[reference\n")
    with pytest.raises(InputError, match="not a readable scenario"):
        load_view_run(run)
    (run / "scenario.resolved.toml").write_text("[reference.alpha]\nstart = 1.0\n")
    with pytest.raises(InputError, match=r"reference\.x"):
        load_view_run(run)
    (run / "scenario.resolved.toml").unlink()
    assert load_view_run(run).target is None  # still drawn, without a target
    with pytest.raises(InputError, match="no such folder"):
        load_view_run(tmp_path / "nowhere")


def test_view_command(runs_dir, tmp_path, capsys):
    out = tmp_path / "deep" / "view.html"
    assert tc("view", str(runs_dir / "pd"), str(runs_dir / "soft"), "--out", str(out), "-q") == 0
    assert capsys.readouterr().out == ""
    assert [r["name"] for r in page_data(out.read_text())["runs"]] == ["pd", "soft"]
    # a folder of run folders (like reproduce's runs/fig2) means all of them
    both = tmp_path / "both.html"
    assert tc("view", str(runs_dir), "--out", str(both)) == 0
    assert [r["name"] for r in page_data(both.read_text())["runs"]] == ["pd", "soft"]
    assert tc("view", str(runs_dir / "pd"), "--out", str(tmp_path / "v.png")) == 2
    assert "must end in .html" in capsys.readouterr().err
    assert tc("view", str(tmp_path / "deep"), "--out", str(tmp_path / "x.html")) == 2
    assert "no trajectory.csv" in capsys.readouterr().err
    assert not [p for p in tmp_path.rglob(".*") if p.is_file()]  # no temporary left behind


def test_plotly_modes_shared_cdn_inline(runs_dir):
    import base64
    import hashlib

    import plotly.offline

    from jibsway.view.html import plotly_file_name, view_pages

    runs = [load_view_run(runs_dir / "pd")]
    js = plotly.offline.get_plotlyjs()
    version = plotly.offline.get_plotlyjs_version()
    inline = view_html(runs, "one", plotly="inline")
    assert js in inline and not re.search(r"<script[^>]*src=", inline)
    shared = view_html(runs, "one", plotly="shared")
    assert js not in shared and len(shared) < 1_000_000
    assert f'src="plotly-{version}.min.js"' in shared
    cdn = view_html(runs, "one", plotly="cdn")
    sri = base64.b64encode(hashlib.sha256(js.encode()).digest()).decode()
    assert f'src="https://cdn.plot.ly/plotly-{version}.min.js"' in cdn
    assert f'integrity="sha256-{sri}"' in cdn and js not in cdn
    # pages only differ in the script tag: the same figure and frames
    assert page_data(inline)["runs"] == page_data(shared)["runs"] == page_data(cdn)["runs"]
    with pytest.raises(InputError, match="--plotly: must be one of shared, cdn, inline"):
        view_html(runs, plotly="remote")
    # one copy for the pages of a folder, each referring to it from its depth
    files = view_pages({"runs/fig2/view.html": (runs, "a"), "kept/view.html": (runs, "b")})
    assert sorted(files) == sorted([plotly_file_name(), "runs/fig2/view.html", "kept/view.html"])
    assert files[plotly_file_name()] == js.encode("utf-8")  # the file's bytes, as they are
    assert f'src="../../plotly-{version}.min.js"' in files["runs/fig2/view.html"]
    assert f'src="../plotly-{version}.min.js"' in files["kept/view.html"]
    assert sorted(view_pages({"view.html": (runs, "c")}, "cdn")) == ["view.html"]


def test_simulate_writes_one_shared_copy_or_a_single_file(tmp_path):
    from jibsway.view.html import plotly_file_name

    out = tmp_path / "run"
    args = ["simulate", str(QUICKSTART), "--out", str(out), "--set", "duration=0.5", "-q"]
    assert tc(*args) == 0
    shared = out / plotly_file_name()
    assert shared.is_file() and (out / "view.html").stat().st_size < 1_000_000
    assert plotly_file_name() in json.loads((out / "jibsway-complete.json").read_text())["files"]
    # `view` into that folder, asked to share, serves its page from the copy there already
    again = ["view", str(out), "--out", str(out / "again.html"), "--plotly", "shared", "-q"]
    assert tc(*again) == 0
    assert sorted(p.name for p in out.glob("*.js")) == [plotly_file_name()]
    # by default `view` writes its one file only: the page carries plotly.js itself
    assert tc("view", str(out), "--out", str(tmp_path / "alone" / "v.html"), "-q") == 0
    assert [p.name for p in (tmp_path / "alone").iterdir()] == ["v.html"]
    assert (tmp_path / "alone" / "v.html").stat().st_size > 4_000_000
    assert tc(*args, "--plotly", "inline") == 0  # the copy goes with the swap
    assert not shared.exists() and (out / "view.html").stat().st_size > 4_000_000
    assert tc(*args, "--plotly", "cdn") == 0
    assert not shared.exists() and (out / "view.html").stat().st_size < 1_000_000
    assert tc(*args) == 0 and shared.is_file()
    assert tc(*args, "--no-view") == 0  # the earlier page stays, and so does what it loads
    assert shared.is_file() and (out / "view.html").is_file()


# --- end stops and a slack rope ------------------------------------------------------------

# A replayed command that pushes the rigid rope for 0.2 s (Fl = +6 N: the rope would push,
# rope_tension < 0, slack_rope set to warn), drives the trolley into its buffer at x_max and
# then hoists hard, so the rope's length reaches its buffer at l_min.
SLACK_COMMANDS = """t,T,Fx,Fl
0,0,12,-9.81
0.3,0,12,-9.81
0.31,0,12,6.0
0.5,0,12,6.0
0.51,0,-4,-14.0
1.5,0,-4,-14.0
"""
SLACK_SCENARIO = """duration = 1.5
[controller]
kind = "replay"
file = "u.csv"
[events]
slack_rope = "warn"
swing = "warn"
trolley_range = "buffer"
rope_length = "buffer"
[limits]
x_max = 0.5
l_max = 1.0
"""


@pytest.fixture(scope="module")
def slack_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("slack")
    (root / "u.csv").write_text(SLACK_COMMANDS)
    (root / "s.toml").write_text(SLACK_SCENARIO)
    assert tc("simulate", str(root / "s.toml"), "--out", str(root / "run"), "-q") == 0
    return root / "run"


def _curve_length(xyz: np.ndarray) -> float:
    return float(np.sum(np.linalg.norm(np.diff(xyz, axis=0), axis=1)))


def test_buffers_and_a_slack_rope_are_read_from_the_run(slack_dir):
    run = load_view_run(slack_dir)
    cols = read_csv(slack_dir / "trajectory.csv")
    # the scenario's buffers: x_min's default 0.05 m, l_min's 0.1 m, the file's maxima
    assert run.trolley_stops == (0.05, 0.5) and run.rope_stops == (0.1, 1.0)
    np.testing.assert_array_equal(run.tension, cols["rope_tension"])
    slack = cols["rope_tension"] <= 0.0
    np.testing.assert_array_equal(run.slack(), slack)
    # the run does what the test needs: slack for the 0.2 s of push, both buffers reached
    assert 150 < slack.sum() < 250
    assert cols["x"].max() > 0.5 and cols["l"].max() > 1.0


def test_the_page_draws_the_stops_and_the_slack_rope(slack_dir):
    run = load_view_run(slack_dir)
    cols = read_csv(slack_dir / "trajectory.csv")
    data = page_data(view_html([run]))
    r = data["runs"][0]
    t = np.array(r["t"])
    rows = [int(np.argmin(np.abs(cols["t"] - ti))) for ti in t]
    slack_rows = {i for i, row in enumerate(rows) if cols["rope_tension"][row] <= 0.0}
    assert {int(k) for k in r["slack"]} == slack_rows and len(slack_rows) >= 8
    for key, (xs, ys, zs) in r["slack"].items():
        i = int(key)
        curve = np.column_stack([xs, ys, zs])
        trolley = np.array([r["tx"][i], r["ty"][i], 0.0])
        payload = np.array([r["px"][i], r["py"][i], r["pz"][i]])
        # from the trolley to the payload (to the page's rounding of 1 um) ...
        np.testing.assert_allclose(curve[0], trolley, atol=2e-6)
        np.testing.assert_allclose(curve[-1], payload, atol=2e-6)
        # ... sagging: longer than the chord, its middle off the chord's line (a hanging
        # rope's chord is near vertical: it bulges sideways) by 5 % of the chord at least
        chord_v = payload - trolley
        chord = float(np.linalg.norm(chord_v))
        assert _curve_length(curve) > 1.01 * chord
        off = np.linalg.norm(np.cross(curve[len(curve) // 2] - trolley, chord_v)) / chord
        assert off > 0.05 * chord
    # the trolley's buffers on the jib, turning with it: Rz(alpha) [x_min or x_max, 0, 0]
    alpha = cols["alpha"][rows]
    np.testing.assert_allclose(r["tbx"], [0.05 * np.cos(alpha), 0.5 * np.cos(alpha)], atol=2e-6)
    np.testing.assert_allclose(r["tby"], [0.05 * np.sin(alpha), 0.5 * np.sin(alpha)], atol=2e-6)
    # the rope's end stops on the rope's line, l_min and l_max from the trolley
    for j, length in enumerate((0.1, 1.0)):
        stop = np.column_stack([r["rbx"][j], r["rby"][j], r["rbz"][j]])
        trolley = np.column_stack([r["tx"], r["ty"], np.zeros(t.size)])
        rope = np.column_stack([r["px"], r["py"], r["pz"]]) - trolley
        along = stop - trolley
        np.testing.assert_allclose(np.linalg.norm(along, axis=1), length, atol=5e-6)
        cross = np.linalg.norm(np.cross(along, rope), axis=1) / np.linalg.norm(rope, axis=1)
        # on the line [m]: the page rounds each coordinate to 1 um, and the rope's direction
        # from a payload as near as 0.11 m carries that 9-fold to l_max (measured 5.3e-6)
        assert np.max(cross) < 2e-5
    names = [tr.get("name", "") for tr in data["figure"]["data"]]
    assert any("trolley buffers at 0.05 m, 0.5 m" in n for n in names)
    assert any("rope end stops at 0.1 m, 1 m" in n for n in names)


def test_a_run_without_buffers_or_slack_draws_neither(runs_dir):
    run = load_view_run(runs_dir / "pd")
    assert run.trolley_stops is None and run.rope_stops is None
    assert run.tension is not None and np.all(run.tension > 0)  # the quickstart's rope is taut
    data = page_data(view_html([run]))
    r = data["runs"][0]
    assert r["slack"] == {} and not {"tbx", "tby", "rbx", "rby", "rbz"} & set(r)
    names = [tr.get("name", "") for tr in data["figure"]["data"]]
    assert not any("buffers" in n or "end stops" in n for n in names)


def test_a_slack_rope_curve_has_the_ropes_length():
    from jibsway.view.data import ROPE_POINTS, slack_rope_curve

    trolley, payload = np.array([0.5, 0.0, 0.0]), np.array([0.9, 0.0, -0.3])
    radial = np.array([1.0, 0.0, 0.0])
    chord = 0.5
    for length in (0.52, 0.6, 1.0):
        curve = slack_rope_curve(trolley, payload, length, radial)
        assert curve.shape == (ROPE_POINTS, 3)
        assert np.array_equal(curve[0], trolley) and np.allclose(curve[-1], payload, atol=1e-15)
        # the parabola's arc drawn as 12 chords falls a little short of it: measured
        # 0.5199, 0.5995, 0.9982 m (0.2 % at most)
        assert _curve_length(curve) == pytest.approx(length, rel=5e-3)
        assert np.all(curve[1:-1, 1] == 0.0)  # in the vertical plane of the chord
    # a rope no longer than its chord (a rigid rope that would push) still sags, visibly
    curve = slack_rope_curve(trolley, payload, chord, radial)
    assert _curve_length(curve) > 1.01 * chord
    # a vertical chord bulges towards the jib's tip
    below = np.array([0.5, 0.0, -0.5])
    curve = slack_rope_curve(trolley, below, 0.6, radial)
    assert np.all(curve[1:-1, 0] > 0.5) and np.allclose(curve[:, 1], 0.0)


# --- animate -------------------------------------------------------------------------------


def test_animate_writes_a_gif_whose_frames_move(runs_dir, tmp_path):
    from PIL import Image, ImageChops

    out = tmp_path / "run.gif"
    assert tc("animate", str(runs_dir / "pd"), "--out", str(out), "--fps", "10", "-q") == 0
    with Image.open(out) as im:
        assert im.n_frames == 31  # 3 s at 10 frames/s, both ends
        im.seek(0)
        first = im.convert("RGB")
        im.seek(im.n_frames - 1)
        last = im.convert("RGB")
    assert ImageChops.difference(first, last).getbbox() is not None
    assert len(first.getcolors(1 << 20) or []) > 10  # a drawing, not a blank frame
    assert [p.name for p in tmp_path.iterdir()] == ["run.gif"]


def test_the_animation_draws_the_stops_and_the_slack_rope(slack_dir):
    from jibsway.view.animate import CraneFigure
    from jibsway.view.data import ROPE_POINTS

    run = load_view_run(slack_dir)
    cols = read_csv(slack_dir / "trajectory.csv")
    fig = CraneFigure([run], "slack", (0.0, run.duration))
    try:
        art = fig._artists[0]
        i = int(np.flatnonzero(cols["rope_tension"] <= 0.0)[100])  # inside the push
        fig.frame(float(cols["t"][i]))
        xs, ys, zs = art["rope"].get_data_3d()
        assert len(xs) == ROPE_POINTS and art["rope"].get_linestyle() == "--"
        trolley = [
            cols["x"][i] * math.cos(cols["alpha"][i]),
            cols["x"][i] * math.sin(cols["alpha"][i]),
            0.0,
        ]
        payload = [cols[f"payload_{c}"][i] for c in "xyz"]
        np.testing.assert_allclose([xs[0], ys[0], zs[0]], trolley, atol=1e-12)
        np.testing.assert_allclose([xs[-1], ys[-1], zs[-1]], payload, atol=1e-12)
        tx, ty, _ = art["trolley_stops"].get_data_3d()
        a = cols["alpha"][i]
        np.testing.assert_allclose(tx, [0.05 * math.cos(a), 0.5 * math.cos(a)], atol=1e-12)
        np.testing.assert_allclose(ty, [0.05 * math.sin(a), 0.5 * math.sin(a)], atol=1e-12)
        rx, ry, rz = art["rope_stops"].get_data_3d()
        along = np.column_stack([rx, ry, rz]) - np.array(trolley)
        np.testing.assert_allclose(np.linalg.norm(along, axis=1), [0.1, 1.0], atol=1e-12)
        fig.frame(0.0)  # taut: a straight line again
        assert len(art["rope"].get_data_3d()[0]) == 2 and art["rope"].get_linestyle() == "-"
    finally:
        fig.close()


def test_animate_refuses_bad_output(runs_dir, tmp_path, capsys, monkeypatch):
    assert tc("animate", str(runs_dir / "pd"), "--out", str(tmp_path / "run.avi")) == 2
    assert "must end in .gif or .mp4" in capsys.readouterr().err
    monkeypatch.setattr(shutil, "which", lambda name: None)
    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)  # nor imageio-ffmpeg's own
    assert tc("animate", str(runs_dir / "pd"), "--out", str(tmp_path / "run.mp4")) == 2
    assert "needs ffmpeg" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_animate_mp4(runs_dir, tmp_path):
    out = tmp_path / "run.mp4"
    args = ("--out", str(out), "--max-frames", "20", "-q")
    assert tc("animate", str(runs_dir / "pd"), str(runs_dir / "soft"), *args) == 0
    assert out.stat().st_size > 1000 and out.read_bytes()[4:8] == b"ftyp"


# --- a real browser ------------------------------------------------------------------------


@pytest.fixture(scope="module")
def browser():
    with chromium() as b:
        yield b


@pytest.mark.slow
def test_view_in_chromium(browser, runs_dir, tmp_path):
    from PIL import Image

    out = tmp_path / "view.html"
    assert tc("view", str(runs_dir / "pd"), str(runs_dir / "soft"), "--out", str(out), "-q") == 0
    page = browser.new_page(viewport={"width": 1280, "height": 760})
    problems: list[str] = []
    fetched: list[str] = []
    page.on("console", lambda m: problems.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: problems.append(str(e)))

    def only_the_file(route) -> None:  # the page must not need the network
        if route.request.url.startswith("file://"):
            route.continue_()
        else:
            fetched.append(route.request.url)
            route.abort()

    page.route("**/*", only_the_file)
    page.goto(out.as_uri())
    page.wait_for_function("() => window.jibswayView && window.jibswayView.ready", timeout=60_000)
    view = "window.jibswayView"
    assert page.evaluate(f"{view}.runs") == ["pd", "soft"]

    # scrubbing: the drawn payload is where the trajectory says, and moves between times
    drawn = {}
    for k, name in enumerate(("pd", "soft")):
        cols = read_csv(runs_dir / name / "trajectory.csv")
        for t in (0.5, 2.0):
            page.evaluate(f"{view}.setTime({t})")
            assert page.evaluate(f"{view}.time()") == pytest.approx(t)
            drawn[name, t] = np.array(page.evaluate(f"{view}.payload({k})"))
            np.testing.assert_allclose(drawn[name, t], expected_payload(cols, t), atol=2e-6)
        assert np.linalg.norm(drawn[name, 2.0] - drawn[name, 0.5]) > 0.02
    cursor = page.evaluate(f"{view}.cursor()")
    assert cursor["time"] == pytest.approx(2.0) and cursor["shown"] == "block"
    page.evaluate(f"{view}.setTime(0.5)")
    left_05 = page.evaluate(f"{view}.cursor()")["left"]
    page.evaluate(f"{view}.setTime(2.0)")
    assert page.evaluate(f"{view}.cursor()")["left"] - left_05 > 100  # it moved right [px]

    # the slider: a click three quarters along the track scrubs there
    box = page.locator("#time").bounding_box()
    page.mouse.click(box["x"] + 0.75 * box["width"], box["y"] + box["height"] / 2)
    now = page.evaluate(f"{view}.time()")
    assert now == pytest.approx(2.25, abs=0.15)
    assert page.evaluate(f"{view}.cursor()")["time"] == pytest.approx(now)
    assert f"t = {now:.2f} s" in page.inner_text("#readout")

    # the Play button: it starts and stops the clock (slowly, so the 3 s run does not end)
    page.select_option("#speed", "0.25")
    page.evaluate(f"{view}.setTime(0)")
    # force: a real click, without waiting for the animating page to look "stable"
    page.click("#play", force=True)
    assert page.evaluate(f"{view}.playing()") and page.inner_text("#play") == "Pause"
    # until the clock has moved, however slowly this machine draws frames (a hang bound)
    page.wait_for_function(f"{view}.time() > 0.05", timeout=60_000)
    page.click("#play", force=True)
    assert not page.evaluate(f"{view}.playing()") and page.inner_text("#play") == "Play"
    paused_at = page.evaluate(f"{view}.time()")
    assert paused_at > 0.05
    page.wait_for_timeout(300)
    assert page.evaluate(f"{view}.time()") == paused_at  # pause stops the clock

    def frames(speed: str) -> np.ndarray:
        """(frame time [ms], view time [s], playing 0/1) over six animation frames while
        playing at ``speed`` (set by its menu), the view set back to 0 s after each record
        (and played again if the run's end stopped it).  The probe runs in each frame after
        the view's own tick, with the same frame time, so each record is what that tick did
        since the last frame: a check of how the clock advances, whatever time this machine
        takes to draw a frame (on a loaded one a frame can take seconds)."""
        page.select_option("#speed", speed)
        assert page.evaluate(f"{view}.speed()") == float(speed)
        page.evaluate(f"{view}.setTime(0); {view}.play()")
        pairs = page.evaluate(
            """() => new Promise(done => {
                 const view = window.jibswayView, out = [];
                 function probe(now) {
                   out.push([now, view.time(), view.playing() ? 1 : 0]);
                   view.setTime(0);
                   if (!view.playing()) view.play();
                   if (out.length < 6) window.requestAnimationFrame(probe); else done(out);
                 }
                 window.requestAnimationFrame(probe);
               })"""
        )
        page.evaluate(f"{view}.pause()")
        return np.array(pairs)

    end = 3.0  # the run's duration [s]: the clock stops there
    for speed in ("0.25", "1"):
        f = frames(speed)
        wall, sim, playing = np.diff(f[:, 0]) / 1000.0, f[1:, 1], f[1:, 2] == 1
        replayed = f[:-1, 2] == 0  # the end stopped the last frame: play() starts afresh
        assert np.all(wall > 0), f
        # each frame advances the view by the speed times the wall time since the last one,
        # up to the run's end, where it stops; a frame after play() has no last one to count
        # from and does not move
        advance = float(speed) * wall
        want = np.where(replayed, 0.0, np.minimum(advance, end))
        np.testing.assert_allclose(sim, want, rtol=1e-9, err_msg=str(f))
        assert np.array_equal(playing, replayed | (advance < end)), f
    page.evaluate(f"{view}.setTime(0); {view}.play()")
    page.wait_for_function(f"{view}.time() > 0.5", timeout=60_000)
    page.evaluate(f"{view}.pause()")
    played = np.array(page.evaluate(f"{view}.payload(0)"))
    t_now = page.evaluate(f"{view}.time()")
    cols = read_csv(runs_dir / "pd" / "trajectory.csv")
    np.testing.assert_allclose(played, expected_payload(cols, t_now), atol=0.02)

    # playing to the end stops there; Play again starts over
    page.evaluate(f"{view}.setSpeed(4); {view}.setTime(2.9); {view}.play()")
    deadline = time.monotonic() + 10
    while page.evaluate(f"{view}.playing()") and time.monotonic() < deadline:
        page.wait_for_timeout(50)
    assert page.evaluate(f"{view}.time()") == pytest.approx(3.0)

    page.evaluate(f"{view}.setTime(1.5)")
    shot = tmp_path / "view.png"
    page.screenshot(path=str(shot))
    with Image.open(shot) as im:
        rgb = im.convert("RGB")
        w, h = rgb.size
        scene = rgb.crop((0, int(0.1 * h), int(0.55 * w), h))  # the 3-D scene (WebGL)
        assert len(rgb.getcolors(1 << 20) or []) > 200
        assert len(scene.getcolors(1 << 20) or []) > 50
        blue = np.array(scene)
        # the first run's payload, jib and trail are drawn in its colour, #0072B2
        near = np.abs(blue.astype(int) - [0x00, 0x72, 0xB2]).sum(axis=2) < 60
        assert near.sum() > 50
    assert problems == []
    assert fetched == []
    page.close()


_BOXES = """() => {
  const box = e => { const r = e.getBoundingClientRect();
                     return [r.left, r.top, r.right, r.bottom]; };
  return {modebar: box(document.querySelector(".modebar")),
          plots: [...document.querySelectorAll(".draglayer .nsewdrag, .gl-container > div, "
                                               + ".g-ytitle, .g-xtitle, .legend")].map(box)};
}"""


@pytest.mark.slow
@pytest.mark.parametrize("size", [(1280, 760), (900, 600)])
def test_the_mode_bar_covers_no_plot(browser, runs_dir, tmp_path, size):
    """plotly's mode bar sat over the top of the first time plot and its title."""
    out = tmp_path / "view.html"
    assert tc("view", str(runs_dir / "pd"), "--out", str(out), "--plotly", "shared", "-q") == 0
    page = browser.new_page(viewport={"width": size[0], "height": size[1]})
    page.goto(out.as_uri(), timeout=180_000)  # hang bounds: a loaded machine parses slowly
    page.wait_for_function("() => window.jibswayView && window.jibswayView.ready", timeout=180_000)
    page.mouse.move(size[0] * 0.8, size[1] * 0.3)  # the bar shows on hover
    boxes = page.evaluate(_BOXES)
    bar = boxes["modebar"]
    assert bar[2] - bar[0] > 100 and bar[3] - bar[1] > 10  # it is there
    assert len(boxes["plots"]) >= 7  # five time plots, the scene, a title or more
    for b in boxes["plots"]:
        overlap_x = min(bar[2], b[2]) - max(bar[0], b[0])
        overlap_y = min(bar[3], b[3]) - max(bar[1], b[1])
        assert overlap_x <= 0 or overlap_y <= 0, (bar, b)
    page.close()


@pytest.mark.slow
def test_a_shared_page_moved_alone_says_what_it_needs(browser, runs_dir, tmp_path):
    out = tmp_path / "views" / "view.html"
    assert tc("view", str(runs_dir / "pd"), "--out", str(out), "--plotly", "shared", "-q") == 0
    alone = tmp_path / "alone.html"
    alone.write_bytes(out.read_bytes())
    page = browser.new_page()
    page.goto(alone.as_uri(), timeout=180_000)
    page.wait_for_selector("#plot:has-text('--plotly inline')", timeout=30_000)
    assert "plotly-" in page.inner_text("#plot")
    page.close()


@pytest.mark.slow
def test_slack_rope_and_end_stops_in_chromium(browser, slack_dir, tmp_path):
    from jibsway.view.data import ROPE_POINTS

    out = tmp_path / "view.html"
    assert tc("view", str(slack_dir), "--out", str(out), "-q") == 0
    page = browser.new_page(viewport={"width": 1280, "height": 760})
    problems: list[str] = []
    page.on("console", lambda m: problems.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: problems.append(str(e)))
    page.goto(out.as_uri())
    page.wait_for_function("() => window.jibswayView && window.jibswayView.ready", timeout=60_000)
    view = "window.jibswayView"
    r = page_data(out.read_text())["runs"][0]
    slack = sorted(int(k) for k in r["slack"])
    mid = slack[len(slack) // 2]
    # a slack frame: the straight rope keeps its markers only, the dashed curve is drawn
    page.evaluate(f"{view}.setTime({r['t'][mid]!r})")
    rope = page.evaluate(f"{view}.rope(0)")
    assert rope == {"mode": "markers", "slackPoints": ROPE_POINTS, "slackDash": "dash"}
    # and the end stops are where the frame's data puts them
    got = np.array(page.evaluate(f"{view}.stops(0, 'trolley_stops')"))
    want = [[r["tbx"][j][mid], r["tby"][j][mid], 0.0] for j in (0, 1)]
    np.testing.assert_allclose(got, want, atol=1e-9)
    got = np.array(page.evaluate(f"{view}.stops(0, 'rope_stops')"))
    want = [[r["rbx"][j][mid], r["rby"][j][mid], r["rbz"][j][mid]] for j in (0, 1)]
    np.testing.assert_allclose(got, want, atol=1e-9)
    # a taut frame: the rope is a line again and the curve is empty
    page.evaluate(f"{view}.setTime(0)")
    rope = page.evaluate(f"{view}.rope(0)")
    assert rope["mode"] == "lines+markers" and rope["slackPoints"] == 0
    assert problems == []
    page.close()


# --- the figure's JSON against plotly's own objects ------------------------------------------


def plotly_figure(runs, geo):
    """The page's figure built with plotly's own ``make_subplots`` and graph objects (how
    the page was built before it wrote the JSON itself): its ``to_json``, the moving traces'
    indices and the cursor's axes."""
    import plotly.graph_objects as go
    from plotly.subplots import make_subplots

    rows = len(PLOTS)
    specs: list[list[dict[str, Any] | None]] = [[{"type": "scene", "rowspan": rows}, {}]]
    specs += [[None, {}] for _ in range(rows - 1)]
    fig = make_subplots(
        rows=rows,
        cols=2,
        specs=specs,
        column_widths=[0.6, 0.4],
        shared_xaxes=True,
        vertical_spacing=0.025,
        horizontal_spacing=0.07,
    )
    depth, top = geo["depth"], TOWER_TOP
    # the tower: a mast from the ground to the top, shared by every run (all slew about z)
    fig.add_trace(
        go.Scatter3d(
            x=[0, 0],
            y=[0, 0],
            z=[-depth, top],
            mode="lines",
            line={"color": "#555555", "width": 9},
            name="mast",
            showlegend=False,
            hoverinfo="skip",
        ),
        row=1,
        col=1,
    )
    targets: list[np.ndarray] = []
    for run in runs:
        tp = run.target_position()
        if tp is not None and not any(np.allclose(tp, o, atol=1e-6) for o in targets):
            targets.append(tp)
    for i, tp in enumerate(targets):
        fig.add_trace(
            go.Scatter3d(
                x=[tp[0]],
                y=[tp[1]],
                z=[tp[2]],
                mode="markers",
                marker={"symbol": "diamond-open", "size": 9, "color": "#000000"},
                name="target",
                legendgroup="target",
                showlegend=i == 0,
                hovertemplate="target<extra></extra>",
            ),
            row=1,
            col=1,
        )
    moving: list[dict[str, int]] = []
    for k, run in enumerate(runs):
        color = COLORS[k % len(COLORS)]
        group = f"run{k}"
        idx: dict[str, int] = {}
        p = run.payload()
        idx["trail"] = len(fig.data)
        fig.add_trace(
            go.Scatter3d(
                x=p[:1, 0],
                y=p[:1, 1],
                z=p[:1, 2],
                mode="lines",
                line={"color": color, "width": 2, "dash": "dot"},
                opacity=0.7,
                name=f"{run.name} payload path",
                legendgroup=group,
                showlegend=False,
                hoverinfo="skip",
            ),
            row=1,
            col=1,
        )
        idx["jib"] = len(fig.data)
        # counter-jib end -> jib tip -> tower top -> counter-jib end: the jib and its ties
        fig.add_trace(
            go.Scatter3d(
                x=[0.0] * 4,
                y=[0.0] * 4,
                z=[0.0, 0.0, top, 0.0],
                mode="lines",
                line={"color": color, "width": 5},
                name=f"{run.name} jib",
                legendgroup=group,
                showlegend=False,
                hoverinfo="skip",
            ),
            row=1,
            col=1,
        )
        idx["rope"] = len(fig.data)
        # trolley (small square) -> payload (big ball), joined by the hoisting rope
        fig.add_trace(
            go.Scatter3d(
                x=[0.0, p[0, 0]],
                y=[0.0, p[0, 1]],
                z=[0.0, p[0, 2]],
                mode="lines+markers",
                line={"color": "#333333", "width": 3},
                marker={"size": [5, 11], "color": color, "symbol": ["square", "circle"]},
                name=run.name,
                legendgroup=group,
                showlegend=True,
                hoverinfo="skip",
            ),
            row=1,
            col=1,
        )
        idx["slack"] = len(fig.data)
        # the rope where it is slack: a sagging dashed curve, empty while the rope is taut
        fig.add_trace(
            go.Scatter3d(
                x=[],
                y=[],
                z=[],
                mode="lines",
                line={"color": "#333333", "width": 3, "dash": "dash"},
                name=f"{run.name} slack rope",
                legendgroup=group,
                showlegend=False,
                hoverinfo="skip",
            ),
            row=1,
            col=1,
        )
        for key, stops, symbol, what in (
            ("trolley_stops", run.trolley_stops, "square-open", "trolley buffers"),
            ("rope_stops", run.rope_stops, "x", "rope end stops"),
        ):
            if stops is None:
                continue
            idx[key] = len(fig.data)
            fig.add_trace(
                go.Scatter3d(
                    x=[0.0, 0.0],
                    y=[0.0, 0.0],
                    z=[0.0, 0.0],
                    mode="markers",
                    marker={"size": 6, "color": "#000000", "symbol": symbol},
                    name=f"{run.name} {what} at {stops[0]:g} m, {stops[1]:g} m",
                    legendgroup=group,
                    showlegend=True,
                    hovertemplate=f"{what}<extra></extra>",
                ),
                row=1,
                col=1,
            )
        for row, (label, which, col, scale) in enumerate(PLOTS, start=1):
            series = (run.q if which == "q" else run.u)[:, col] * scale
            fig.add_trace(
                go.Scatter(
                    x=np.round(run.t, 6),
                    y=np.round(series, 6),
                    mode="lines",
                    line={"color": color, "width": 1.5},
                    name=run.name,
                    legendgroup=group,
                    showlegend=False,
                    hovertemplate=f"{html.escape(run.name)}: %{{y:.4g}} at t = %{{x:.2f}} s"
                    "<extra></extra>",
                ),
                row=row,
                col=2,
            )
            fig.update_yaxes(title_text=label, row=row, col=2)
        moving.append(idx)
    duration = max(r.duration for r in runs)
    t0 = min(float(r.t[0]) for r in runs)
    fig.update_xaxes(range=[t0, duration], col=2)
    fig.update_xaxes(title_text="time t [s]", row=rows, col=2)
    span = {k: geo[f"{k}1"] - geo[f"{k}0"] for k in "xyz"}
    big = max(span.values())
    mid = 0.5 * (geo["x0"] + geo["x1"]), 0.5 * (geo["y0"] + geo["y1"])
    view = math.atan2(mid[1], mid[0]) if math.hypot(*mid) > 1e-9 else 0.0
    # look from a quarter turn behind the jib's mean direction, from above, so slew is sideways
    eye_dir = view - 1.1
    axis = {"showspikes": False, "gridcolor": "#dddddd", "zerolinecolor": "#bbbbbb"}
    fig.update_layout(
        scene={
            "xaxis": {**axis, "title": {"text": "x [m]"}, "range": [geo["x0"], geo["x1"]]},
            "yaxis": {**axis, "title": {"text": "y [m]"}, "range": [geo["y0"], geo["y1"]]},
            "zaxis": {
                **axis,
                "title": {"text": "z [m] (0 at the jib)"},
                "range": [geo["z0"], geo["z1"]],
                "showbackground": True,
                "backgroundcolor": "#eef3e8",
            },
            "aspectmode": "manual",
            "aspectratio": {k: span[k] / big for k in "xyz"},
            "camera": {
                "eye": {"x": 1.9 * math.cos(eye_dir), "y": 1.9 * math.sin(eye_dir), "z": 0.6},
                "center": {"x": 0, "y": 0, "z": -0.12},
            },
            "uirevision": "keep",
        },
        legend={"x": 0.01, "y": 0.99, "bgcolor": "rgba(255,255,255,0.7)"},
        margin={"l": 10, "r": 20, "t": TOP_MARGIN, "b": 45},
        paper_bgcolor="white",
        plot_bgcolor="white",
        uirevision="keep",
        hovermode="closest",
    )
    top_plot = fig.get_subplot(row=1, col=2)
    bottom = fig.get_subplot(row=len(PLOTS), col=2)
    axes = {
        "x": top_plot.xaxis.plotly_name,
        "top": top_plot.yaxis.plotly_name,
        "bottom": bottom.yaxis.plotly_name,
    }
    return fig.to_json(), moving, axes


def figure_cases(runs_dir, slack_dir):
    """Run sets that take every branch of the figure: one run, two overlaid (one target),
    two targets, buffers and a slack rope, names that need escaping, NaN in a series."""
    import dataclasses

    pd_run, soft = load_view_run(runs_dir / "pd"), load_view_run(runs_dir / "soft")
    slack = load_view_run(slack_dir)
    moved = dataclasses.replace(soft, name="soft </script> & <b>", target=pd_run.target + 0.1)
    u = pd_run.u.copy()
    u[5:9, 1] = np.nan  # a series with gaps (a run that left its range)
    # "NaN" in a text makes plotly's encoder read its JSON back and write it again
    gaps = dataclasses.replace(pd_run, name="gaps NaN Infinity", u=u)
    return {
        "one": [pd_run],
        "two": [pd_run, soft],
        "two targets": [pd_run, moved],
        "buffers, slack": [slack],
        "all": [slack, pd_run, moved, gaps],
    }


def test_the_figure_is_plotlys_to_the_byte(runs_dir, slack_dir):
    from jibsway.view import html as view

    for case, runs in figure_cases(runs_dir, slack_dir).items():
        small = [r.downsample() for r in runs]
        geo = view.scene_geometry(small)
        text, moving = view._figure(small, geo)
        expected, expected_moving, axes = plotly_figure(small, geo)
        assert text == expected, case
        assert moving == expected_moving, case
        assert axes == view.CURSOR_AXES


@pytest.mark.parametrize("template", ["plotly_white", "none"])
def test_the_figure_follows_plotlys_default_template_when_a_program_sets_one(runs_dir, template):
    import plotly.io as pio

    from jibsway.view import html as view

    runs = [load_view_run(runs_dir / "pd").downsample()]
    geo = view.scene_geometry(runs)
    saved = pio.templates.default
    pio.templates.default = template
    try:
        text, _ = view._figure(runs, geo)
        expected, _, _ = plotly_figure(runs, geo)
    finally:
        pio.templates.default = saved
    assert text == expected
    # and back to plotly's default, read from its file again
    assert view._figure(runs, geo)[0] == plotly_figure(runs, geo)[0]
