"""Long runs stream: chunks go to sinks as the run goes, and nothing changes in the numbers.

A streamed run equals the run kept in memory bit for bit (states, inputs, commands,
signals, status, message), whatever the chunk size and with the sensor's delay reaching
back across chunks; its metrics equal ``basic_metrics``'s; each trajectory format reads
back what was simulated; the long-run default, ``log_dt`` and the loaders of view, plot
and animate work on every format; a run that dies mid-stream leaves no output.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from jibsway import trajectory as tj
from jibsway.analysis.metrics import basic_metrics
from jibsway.analysis.streaming import RunningMetrics
from jibsway.cli import main
from jibsway.engine import simulate, stream
from jibsway.engine.memory import LIMIT_ENV, check_run
from jibsway.engine.stream import Collect, NoiseRows, Tee
from jibsway.errors import InputError
from jibsway.output import COMPLETE_MARKER
from jibsway.scenario import build, load

ROOT = Path(__file__).resolve().parents[1]
DEVICES = ROOT / "examples" / "sampled_with_devices.toml"  # sampled, limits, delay, noise
FIG2 = ROOT / "scenarios" / "paper" / "fig2.toml"  # RASMC, continuous

CASES = {
    "fig2-rasmc": (FIG2, ["duration=8.0"]),  # l settles (by 6 s it is in its band, still moving)
    "sampled-devices": (DEVICES, ["duration=4.0"]),
    # continuous, the delay (35 steps) longer than the smallest chunk, noise, encoder counts
    "continuous-delay-noise": (
        FIG2,
        [
            "duration=3.0",
            "controller.kind='pd'",
            "sensor.delay=0.035",
            "sensor.noise.theta1=0.02",
            "sensor.noise.x=0.0002",
            "sensor.quantization.alpha=0.01",
        ],
    ),
    # stops early on a limit: the last sample is the stop's
    "event-stop": (FIG2, ["duration=4.0", "limits.x_max=0.4", "events.trolley_range='stop'"]),
}


def same(a: object, b: object) -> bool:
    """Equal, NaN equal to NaN."""
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b


def streamed(sc, chunk: int, monkeypatch, *sinks):
    monkeypatch.setattr(stream, "STREAM_CHUNK", chunk)
    keep = Collect(1)
    metrics = RunningMetrics(sc.system.reference, sc.options.dt)
    result = simulate(sc.system, sc.options, sink=Tee(keep, metrics, *sinks))
    return result, keep, metrics


@pytest.fixture(scope="module")
def in_memory():
    out = {}
    for name, (path, sets) in CASES.items():
        sc = load(path, sets)
        out[name] = (sc, simulate(sc.system, sc.options))
    return out


@pytest.mark.parametrize("name", sorted(CASES))
@pytest.mark.parametrize("chunk", [7, 1000, 20_000])
def test_a_streamed_run_equals_the_run_in_memory_bit_for_bit(in_memory, name, chunk, monkeypatch):
    sc, full = in_memory[name]
    result, keep, metrics = streamed(sc, chunk, monkeypatch)
    got = keep.arrays
    assert got is not None
    np.testing.assert_array_equal(keep.k, np.arange(full.t.size))
    for a, b in [
        (got.x, full.x),
        (got.z, full.z),
        (got.u, full.u),
        (got.u_cmd, full.u_cmd),
        (got.signals, full.signals),
    ]:
        assert a.shape == b.shape and np.array_equal(a, b)
    assert (result.status, result.message) == (full.status, full.message)
    assert result.events == full.events and result.warnings == full.warnings
    # the result keeps only the last sample, and says which it is
    assert result.first == full.t.size - 1 and result.t[0] == full.t[-1]
    assert np.array_equal(result.x[0], full.x[-1])
    assert result.summary() == full.summary()
    # every metric equals basic_metrics of the whole trajectory, bit for bit
    want = basic_metrics(full, sc.system.reference)
    have = metrics.metrics(result)
    assert list(have) == list(want)
    bad = {k: (want[k], have[k]) for k in want if not same(want[k], have[k])}
    assert not bad


def test_the_cases_cover_what_they_claim(in_memory):
    assert in_memory["event-stop"][1].status.value == "stopped_by_event"
    sc = in_memory["continuous-delay-noise"][0]
    assert sc.system.sensor.delay_steps == 35 > 7 and sc.system.sensor.noisy
    assert in_memory["sampled-devices"][1].include_commanded
    # metrics of runs that settle and runs that do not: both kinds are compared above
    flags = set()
    for sc, full in in_memory.values():
        m = basic_metrics(full, sc.system.reference)
        flags |= {m[f"settled_{axis}"] for axis in ("alpha", "x", "l")}
    assert flags == {True, False}


def test_metrics_of_a_run_that_never_settles_and_of_one_sample():
    sc = build({"duration": 2.0, "controller": {"kind": "pd"}})  # still moving at 2 s
    full = simulate(sc.system, sc.options)
    for chunk_sizes in ([1] * 5 + [full.t.size - 5], [full.t.size]):
        running = RunningMetrics(sc.system.reference, sc.options.dt)
        k = 0
        for m in chunk_sizes:
            running.write(k, stream.Block(*(a[k : k + m] for a in _arrays(full))))
            k += m
        want = basic_metrics(full, sc.system.reference)
        got = running.metrics(simulate_last(full))
        assert all(same(want[key], got[key]) for key in want), (want, got)
    assert math.isnan(want["t_r_x"])
    one = RunningMetrics(sc.system.reference, sc.options.dt)
    one.write(0, stream.Block(*(a[:1] for a in _arrays(full))))
    head = _head(full, 1)
    want = basic_metrics(head, sc.system.reference)
    got = one.metrics(head)
    assert all(same(want[key], got[key]) for key in want), (want, got)


def _fed(full, u, chunks):
    """RunningMetrics of ``full`` with inputs ``u``, fed in blocks of the sizes ``chunks``
    (repeated), and basic_metrics of the same run kept whole."""
    from dataclasses import replace

    run = replace(full, u=u)
    ref = build({"duration": 2.0, "controller": {"kind": "pd"}}).system.reference
    running = RunningMetrics(ref, 0.001)
    k = 0
    i = 0
    while k < u.shape[0]:
        m = chunks[i % len(chunks)]
        running.write(k, stream.Block(*(a[k : k + m] for a in _arrays(run))))
        k += m
        i += 1
    return basic_metrics(run, ref), running.metrics(simulate_last(run))


@pytest.fixture(scope="module")
def unsettled_run():
    sc = build({"duration": 2.0, "controller": {"kind": "pd"}})
    return simulate(sc.system, sc.options)


def test_input_settling_of_a_step_is_the_step_time(unsettled_run):
    # each input sits at its level, then steps to a band's width (2 %) below: t_c is the
    # step's time, from the last sample before it, whichever chunk it falls in
    t = unsettled_run.t
    u = np.empty((t.size, 3))
    for i, (level, when) in enumerate([(5.0, 0.25), (-3.0, 0.5), (1.0, 0.9)]):
        u[:, i] = np.where(t < when - 1e-9, level, level * 0.5)
    u[-1] = u[-2]
    for chunks in ([7], [1000], [t.size], [1, 3, 250]):
        want, got = _fed(unsettled_run, u, chunks)
        assert [got[f"t_c_{a}"] for a in ("alpha", "x", "l")] == [0.25, 0.5, 0.9]
        assert got["input_settling_time_s"] == 0.9 == want["input_settling_time_s"]
    # the step 1 s before the end: still settling (NaN), as basic_metrics has it
    u[:, 2] = np.where(t < 1.2, 1.0, 0.5)
    want, got = _fed(unsettled_run, u, [333])
    assert math.isnan(got["t_c_l"]) and math.isnan(want["t_c_l"])


@pytest.mark.parametrize("kind", ["random-levels", "monotone", "decaying", "ramp-back", "nan"])
def test_input_settling_equals_basic_metrics_for_any_input(unsettled_run, kind):
    # t_c from the record staircases equals the whole run's, bit for bit: inputs with ties
    # (a few levels), that fall at every step (every sample a record), that oscillate and
    # die out, that come back to an early value, and a run with NaN inputs
    t = unsettled_run.t
    rng = np.random.default_rng(7)
    n = t.size
    if kind == "random-levels":
        u = rng.integers(-3, 4, size=(n, 3)).astype(float)
        u[n // 3 :] = np.where(rng.random((n - n // 3, 3)) < 0.999, 1.0, 1.05)
    elif kind == "monotone":
        u = np.stack([10.0 - t, -(t**2), np.exp(-8.0 * t)], axis=1)
    elif kind == "decaying":
        u = np.exp(-6.0 * t)[:, None] * np.sin(40.0 * t[:, None] + np.array([0.0, 1.0, 2.0]))
        u += np.array([0.0, 0.3, -0.1])
    elif kind == "ramp-back":
        bump = np.where(t < 0.8, np.sin(np.pi * t / 0.8), 0.0)  # out and back to u(0)
        u = np.stack([bump, 0.3 - 2.0 * bump, bump**2], axis=1)
    else:
        u = rng.standard_normal((n, 3)) * np.exp(-4.0 * t)[:, None]
        u[rng.random((n, 3)) < 0.01] = np.nan
    for chunks in ([7], [1000], [n], [1, 2, 500, 3]):
        want, got = _fed(unsettled_run, u, chunks)
        assert list(got) == list(want)
        bad = {k: (want[k], got[k]) for k in want if not same(want[k], got[k])}
        assert not bad, (kind, chunks, bad)
    if kind != "nan":
        assert any(not math.isnan(want[f"t_c_{a}"]) for a in ("alpha", "x", "l")), want


def _arrays(r):
    return (r.x, r.z, r.u, r.u_cmd, r.signals)


def _head(r, m):
    from dataclasses import replace

    return replace(
        r, t=r.t[:m], x=r.x[:m], z=r.z[:m], u=r.u[:m], u_cmd=r.u_cmd[:m], signals=r.signals[:m]
    )


def simulate_last(full):
    from jibsway.engine.simulate import _last_only

    return _last_only(full)


def test_noise_drawn_in_pieces_equals_the_noise_table():
    sc = load(DEVICES)
    sensor = sc.system.sensor
    rows = NoiseRows(sensor.seed, sensor.noise_std)
    pieces = np.concatenate([rows.draw(1), rows.draw(7), rows.draw(992)])
    assert np.array_equal(pieces, sensor.noise_table(1000)) and np.any(pieces != 0)


def test_thinning_keeps_every_nth_sample_and_the_last(monkeypatch):
    sc = load(DEVICES, ["duration=1.0", "dt=0.001"])
    full = simulate(sc.system, sc.options)
    monkeypatch.setattr(stream, "STREAM_CHUNK", 333)
    keep = Collect(7)
    simulate(sc.system, sc.options, sink=keep)
    want = np.unique(np.append(np.arange(0, full.t.size, 7), full.t.size - 1))
    np.testing.assert_array_equal(keep.k, want)
    assert keep.arrays is not None and np.array_equal(keep.arrays.x, full.x[want])


# ------------------------------------------------------------------ formats


@pytest.mark.parametrize("fmt", tj.FORMATS)
def test_each_format_reads_back_the_run(tmp_path, fmt):
    sc = load(DEVICES, ["duration=2.0"])
    full = simulate(sc.system, sc.options)
    out = tmp_path / fmt
    assert main(["simulate", str(DEVICES), "--out", str(out), "-q", "--no-view",
                 "--set", "duration=2.0", "--format", fmt]) == 0  # fmt: skip
    marker = json.loads((out / COMPLETE_MARKER).read_text())
    assert tj.file_name(fmt) in marker["files"]
    assert not any((out / n).exists() for n in tj.TRAJECTORY_NAMES if n != tj.file_name(fmt))
    header, table = tj.read_table(out / tj.file_name(fmt))
    assert header == full.columns() == tj.columns_of(sc.system)
    assert np.array_equal(table, full.table())  # bit for bit, CSV's 17 digits included


def test_the_mat_file_is_a_struct_of_matlab_names(tmp_path):
    import scipy.io

    cols = ["t", "alpha", "x", "T_cmd", "f11_hat", "2nd", "a.b", "a-b", "end", "a.b"]
    names = tj.matlab_names(cols)
    assert names[:5] == cols[:5]  # the built-in names are identifiers already
    assert names[5:] == ["x2nd", "a_b", "a_b_2", "end_", "a_b_3"]
    assert all(len(n) <= 63 for n in tj.matlab_names(["s" * 80, "s" * 80]))
    table = np.arange(30.0).reshape(3, 10)
    path = tmp_path / "trajectory.mat"
    path.write_bytes(tj.table_bytes("mat", cols, table))  # type: ignore[arg-type]
    raw = scipy.io.loadmat(path)
    assert raw["trajectory"].dtype.names == tuple(names)
    assert raw["trajectory"]["a_b_2"][0, 0].shape == (3, 1)  # column vectors
    header, back = tj.read_table(path)
    assert header == cols and np.array_equal(back, table)


# ------------------------------------------------------------------ the command line


def _run(tmp_path, name, *extra, scen=DEVICES, duration="2.0"):
    out = tmp_path / name
    code = main(["simulate", str(scen), "--out", str(out), "-q",
                 "--set", f"duration={duration}", *extra])  # fmt: skip
    return code, out


def test_long_runs_stream_to_parquet_and_give_the_same_files(tmp_path, monkeypatch):
    code, short = _run(tmp_path, "short", "--plot")
    assert code == 0 and (short / "trajectory.csv").is_file()
    monkeypatch.setattr(tj, "LONG_RUN_SAMPLES", 1000)  # so that a 2 s run is a long one
    monkeypatch.setattr(stream, "STREAM_CHUNK", 450)
    code, long = _run(tmp_path, "long", "--plot")
    assert code == 0
    files = json.loads((long / COMPLETE_MARKER).read_text())["files"]
    assert "trajectory.parquet" in files and "trajectory.csv" not in files
    assert {"view.html", "states.png", "metrics.json"} <= set(files)
    assert sorted(p.name for p in long.iterdir() if not p.name.startswith(".")) == sorted(
        [*files, COMPLETE_MARKER]
    )
    assert not list(long.glob(".jibsway-*"))  # the scratch folder went with the command
    header, table = tj.read_table(long / "trajectory.parquet")
    h2, t2 = tj.read_table(short / "trajectory.csv")
    assert header == h2 and np.array_equal(table, t2)
    m_long = json.loads((long / "metrics.json").read_text())
    m_short = json.loads((short / "metrics.json").read_text())
    m_long.pop("wall_time_s"), m_short.pop("wall_time_s")
    assert m_long == m_short
    # --format csv streams the same bytes as the run kept in memory
    code, csv = _run(tmp_path, "csv", "--format", "csv", "--no-view")
    assert (csv / "trajectory.csv").read_bytes() == (short / "trajectory.csv").read_bytes()
    # a second run into the folder in another format replaces the trajectory file
    _run(tmp_path, "long", "--format", "mat", "--no-view")
    assert (long / "trajectory.mat").is_file() and not (long / "trajectory.parquet").exists()


def test_the_preview_of_a_long_run_is_thinned_and_drawn(tmp_path, monkeypatch):
    monkeypatch.setattr(tj, "LONG_RUN_SAMPLES", 1000)
    monkeypatch.setattr(tj, "PREVIEW_ROWS", 300)
    code, out = _run(tmp_path, "p", "--plot")
    assert code == 0 and (out / "inputs.png").is_file()
    from jibsway.view import load_view_run

    run = load_view_run(out)  # from the Parquet file: every sample
    assert run.t.size == 2001
    page = (out / "view.html").read_text()
    assert "jibsway" in page


def test_log_dt_thins_the_file_and_not_the_metrics(tmp_path):
    code, full = _run(tmp_path, "full", "--no-view")
    code, thin = _run(tmp_path, "thin", "--no-view", "--set", "log_dt=0.03")
    assert code == 0 and (thin / "trajectory.csv").is_file()  # a short run: CSV still
    _, every = tj.read_table(full / "trajectory.csv")
    _, table = tj.read_table(thin / "trajectory.csv")
    want = np.unique(np.append(np.arange(0, every.shape[0], 30), every.shape[0] - 1))
    assert np.array_equal(table, every[want])  # t = 0, 0.03, ..., 1.98 and the last, 2.0
    m_full = json.loads((full / "metrics.json").read_text())
    m_thin = json.loads((thin / "metrics.json").read_text())
    m_full.pop("wall_time_s"), m_thin.pop("wall_time_s")
    assert m_full == m_thin
    assert "log_dt = 0.03" in (thin / "scenario.resolved.toml").read_text()
    assert "log_dt" not in (full / "scenario.resolved.toml").read_text()


@pytest.mark.parametrize(
    ("value", "message"),
    [
        ("0.0015", "log_dt: must be a whole multiple of dt (0.001 s), got 0.0015 s"),
        ("-1.0", "log_dt: must be"),
        ("'fast'", "log_dt"),
    ],
)
def test_a_bad_log_dt_is_one_line(tmp_path, capsys, value, message):
    code, out = _run(tmp_path, "bad", "--set", f"log_dt={value}")
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and message in err, err
    assert str(DEVICES) in err and not out.exists()


def test_a_bad_format_is_one_line(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        _run(tmp_path, "bad", "--format", "xlsx")
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--format" in err


def test_a_run_killed_mid_stream_leaves_no_output(tmp_path, monkeypatch):
    monkeypatch.setattr(tj, "LONG_RUN_SAMPLES", 1000)
    monkeypatch.setattr(stream, "STREAM_CHUNK", 300)
    calls = []

    def interrupt(self, k0, block):
        calls.append(k0)
        if len(calls) == 3:
            raise KeyboardInterrupt  # as Ctrl-C or SIGTERM between two chunks

    monkeypatch.setattr(tj.TrajectoryWriter, "write", interrupt)
    code, out = _run(tmp_path, "killed")
    assert code == 130 and len(calls) == 3
    assert not out.exists()  # nothing was written: no folder, no scratch, no half file
    # and into a folder that holds a finished run, the old run stays whole
    monkeypatch.undo()
    code, out = _run(tmp_path, "kept", "--no-view")
    before = (out / "trajectory.csv").read_bytes()
    monkeypatch.setattr(tj, "LONG_RUN_SAMPLES", 1000)
    monkeypatch.setattr(stream, "STREAM_CHUNK", 300)
    calls.clear()
    monkeypatch.setattr(tj.TrajectoryWriter, "write", interrupt)
    code, _ = _run(tmp_path, "kept", "--no-view")
    assert code == 130
    assert (out / "trajectory.csv").read_bytes() == before
    assert not (out / "trajectory.parquet").exists() and not list(out.glob(".jibsway-*"))


# ------------------------------------------------------------------ loaders


@pytest.fixture(scope="module")
def folders(tmp_path_factory):
    base = tmp_path_factory.mktemp("fmt")
    out = {}
    for fmt in tj.FORMATS:
        out[fmt] = base / fmt
        assert main(["simulate", str(DEVICES), "--out", str(out[fmt]), "-q", "--no-view",
                     "--set", "duration=1.5", "--format", fmt]) == 0  # fmt: skip
    return out


def test_view_plot_and_animate_read_every_format_alike(folders, tmp_path):
    from jibsway.plotting import read_trajectory
    from jibsway.view import load_view_run

    ref = load_view_run(folders["csv"])
    cols = read_trajectory(folders["csv"])
    for fmt in ("parquet", "mat"):
        run = load_view_run(folders[fmt])
        for a, b in [(run.t, ref.t), (run.q, ref.q), (run.u, ref.u), (run.target, ref.target)]:
            assert np.array_equal(a, b)
        assert np.array_equal(run.reference, ref.reference)
        got = read_trajectory(folders[fmt])
        for key in ("t", "alpha", "theta2", "Fx", "Fx_cmd"):
            assert np.array_equal(got[key], cols[key])
    for fmt in ("parquet", "mat"):
        assert main(["view", str(folders[fmt]), "--out", str(tmp_path / f"{fmt}.html"), "-q"]) == 0
        assert main(["plot", str(folders[fmt]), "--out", str(tmp_path / fmt), "-q"]) == 0
        assert (tmp_path / fmt / "swing.png").is_file()
    gif = tmp_path / "a.gif"
    assert main(["animate", str(folders["parquet"]), "--out", str(gif), "-q"]) == 0
    assert gif.stat().st_size > 1000


def test_a_malformed_parquet_or_mat_file_is_one_input_error(tmp_path, capsys):
    for name in ("trajectory.parquet", "trajectory.mat"):
        folder = tmp_path / name.split(".")[1]
        folder.mkdir()
        (folder / name).write_bytes(b"not a table")
        with pytest.raises(InputError, match="not a trajectory written by simulate"):
            from jibsway.view import load_view_run

            load_view_run(folder)
        assert main(["plot", str(folder), "--out", str(tmp_path / "p"), "-q"]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and name in err


# ------------------------------------------------------------------ memory


def test_a_streamed_run_is_not_refused_where_the_whole_run_would_be(monkeypatch):
    monkeypatch.setenv(LIMIT_ENV, "400M")
    sc = build({"duration": 3600.0})
    with pytest.raises(InputError, match="would need about"):
        check_run(sc.system, sc.options, files=True)  # kept whole: gigabytes
    check_run(sc.system, sc.options, files=True, streamed=True, kept_rows=tj.PREVIEW_ROWS)
    with pytest.raises(InputError, match="would need about"):  # a MATLAB file of every row
        check_run(sc.system, sc.options, files=True, streamed=True, kept_rows=3_600_001)


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc/self/clear_refs").exists(), reason="needs Linux /proc")
def test_the_streamed_estimate_bounds_the_measured_peak(tmp_path):
    import importlib.util

    spec = importlib.util.spec_from_file_location(
        "bench_memory", ROOT / "benchmarks" / "bench_memory.py"
    )
    assert spec is not None and spec.loader is not None
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    scen = tmp_path / "s.toml"
    scen.write_text('[controller]\nkind = "rasmc"\n')
    got = [
        bench._child(bench.RUN, str(scen), str(tmp_path / f"o{d}"), str(d), "streamed")
        for d in (240.0, 960.0)
    ]
    for g in got:
        assert g["peak"] <= g["estimate"] <= 3 * g["peak"], got
    assert got[1]["peak"] < got[0]["peak"] + 40 * 2**20, got  # flat: 4x the run, not 4x the memory
