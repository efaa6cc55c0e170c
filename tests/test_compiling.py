"""The notice of numba compiles (jibsway.compiling) and progress ETAs without the compile."""

from __future__ import annotations

import io
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from jibsway import compiling, progress


class _Stream(io.StringIO):
    def __init__(self, tty: bool) -> None:
        super().__init__()
        self._tty = tty

    def isatty(self) -> bool:
        return self._tty


# A kernel of its own, in a file (numba caches only functions defined in files), compiled
# through jibsway's cache: cold in a fresh NUMBA_CACHE_DIR, warm the second time.
_KERNEL = """
from jibsway._jit import kernel

@kernel
def twice(x):
    return 2.0 * x
"""

_RUN = """
import io, sys
sys.path.insert(0, {folder!r})

class Tty(io.StringIO):
    def isatty(self):
        return True

out = Tty()
from jibsway.compiling import watching
with watching("simulate", show={show}, stream=out, draw_after=0.0):
    import tinykernel
    assert tinykernel.twice(1.5) == 3.0
sys.stdout.write(out.getvalue())
"""


def _run(tmp_path: Path, cache: Path, show: bool = True, tty: bool = True) -> str:
    (tmp_path / "tinykernel.py").write_text(_KERNEL)
    code = _RUN.format(folder=str(tmp_path), show=show)
    if not tty:
        code = code.replace("return True", "return False")
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache), "COLUMNS": "100"}
    proc = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300
    )
    assert proc.returncode == 0, proc.stderr
    return proc.stdout


def test_a_cold_compile_is_announced_and_a_warm_run_is_silent(tmp_path):
    cache = tmp_path / "cache"
    cold = _run(tmp_path, cache)
    assert "jibsway: compiling kernels (once, about " in cold
    assert " s, as measured on a 2-core machine)" in cold  # no record yet: the table
    assert "0 s, kernel 1 of ~" in cold and ": twice " in cold  # the kernel being compiled
    assert "  compiled 1 kernel in " in cold
    assert cold.endswith("(kept in the cache for later runs)\n")  # and nothing after it
    # the compile was recorded beside the cache folder, for the next estimate
    record = json.loads(next(cache.rglob(compiling.RECORD_FILE)).read_text())
    assert record["simulate"]["kernels"] == 1 and record["simulate"]["seconds"] > 0
    assert record["simulate"]["cpu_seconds"] > 0
    warm = _run(tmp_path, cache)
    assert warm == ""


def test_quiet_and_a_pipe_stay_quiet_on_a_cold_compile(tmp_path):
    assert _run(tmp_path, tmp_path / "c1", show=False) == ""
    assert _run(tmp_path, tmp_path / "c2", tty=False) == ""


def test_the_estimate_is_the_last_recorded_compile_else_the_measured_table():
    last = compiling.estimate("sweep", {"sweep": {"seconds": 42.4, "kernels": 17}})
    assert (last.seconds, last.kernels) == (42.4, 17)
    assert last.text() == "once, about 40 s, as the last compile took"
    table = compiling.estimate("sweep", {"simulate": {"seconds": 3.0, "kernels": 2}})
    assert (table.seconds, table.kernels) == compiling.MEASURED["sweep"]
    assert "as measured on a 2-core machine" in table.text()
    unknown = compiling.estimate("identify", {"identify": {"seconds": "x"}})
    assert unknown.text() == "once; this can take a minute"


def test_a_partial_compile_leaves_the_record_of_a_full_one(tmp_path):
    path = tmp_path / compiling.RECORD_FILE
    full = compiling.CompileWatch()
    full.kernels, full.total, full.cpu_total = 30, 50.0, 45.0
    compiling.write_record(path, "simulate", full)
    part = compiling.CompileWatch()
    part.kernels, part.total = 3, 4.0  # a turbulent run after a plain one: 3 more kernels
    compiling.write_record(path, "simulate", part)
    assert compiling.read_record(path)["simulate"]["seconds"] == 50.0
    again = compiling.CompileWatch()
    again.kernels, again.total = 29, 61.0  # the next cold compile, on a busier machine
    compiling.write_record(path, "simulate", again)
    assert compiling.read_record(path)["simulate"] == {
        "seconds": 61.0,
        "cpu_seconds": 0.0,
        "kernels": 29,
    }


def _notice(clock: list[float]) -> tuple[compiling.CompileWatch, compiling.Notice, _Stream]:
    watch = compiling.CompileWatch(clock=lambda: clock[0])
    out = _Stream(tty=True)
    notice = compiling.Notice(watch, out, compiling.Estimate(60.0, 23, "as measured"))
    watch.on_begin, watch.on_end = notice.begin, notice.end
    notice._loop = lambda: None  # no redrawing thread: the test calls tick()
    return watch, notice, out


def test_the_notice_counts_kernels_with_a_fake_clock():
    clock = [100.0]
    watch, notice, out = _notice(clock)
    watch.start("run_lanes")
    watch.start("rk4_step")  # nested: compiled while the outer one is
    assert out.getvalue() == ""  # nothing before a second has passed
    clock[0] = 112.0
    notice.tick()
    assert out.getvalue().startswith("\rjibsway: compiling kernels (once, about 60 s, as measured)")
    assert notice.line().startswith("  12 s, kernel 2 of ~23: rk4_step ")
    watch.start("")  # one of numba's own implementations: named by the kernel that needs it
    assert notice.line().startswith("  12 s, kernel 3 of ~23: rk4_step ")
    watch.end()
    watch.end()
    assert watch.seconds() == pytest.approx(12.0)  # still under way: counted
    assert notice.line().startswith("  12 s, kernel 3 of ~23: run_lanes ")
    clock[0] = 130.0
    watch.end()
    assert watch.seconds() == pytest.approx(30.0) and watch.depth == 0
    last = "\r  compiled 3 kernels in 30.0 s (kept in the cache for later runs)\n"
    assert out.getvalue().endswith(last)
    clock[0] = 200.0
    assert watch.seconds() == pytest.approx(30.0)  # no compile: the count stands still


def test_short_compiles_show_nothing_and_later_ones_count_on():
    clock = [0.0]
    watch, notice, out = _notice(clock)
    watch.start("sensor_noise")
    clock[0] = 0.5
    notice.tick()
    watch.end()  # half a second: not worth a line
    assert out.getvalue() == ""
    clock[0] = 10.0
    watch.start("run_lanes")
    clock[0] = 40.0
    notice.tick()
    watch.end()
    clock[0] = 50.0
    watch.start("metrics")
    clock[0] = 52.0
    notice.tick()
    watch.end()
    lines = [ln.strip() for ln in out.getvalue().split("\n") if ln.strip()]
    # one header; the counts and times are the process's, the estimate's too
    assert lines[0] == "jibsway: compiling kernels (once, about 60 s, as measured)"
    assert lines[1].endswith("compiled 2 kernels in 30.5 s (kept in the cache for later runs)")
    assert lines[2].endswith("compiled 3 kernels in 32.5 s (kept in the cache for later runs)")
    assert len(lines) == 3


# ----------------------------------------------------------------------------- ETA


def _sweep_lines(compiled: float) -> list[str]:
    """A sweep of 100 runs whose first 50 s went to a compile, then 2 runs a second;
    the watch reports ``compiled`` seconds of compile once it ended."""
    clock = [0.0]
    paused = [0.0]
    stream = _Stream(tty=False)
    show = progress.runs_progress("sweep", stream, paused=lambda: paused[0], clock=lambda: clock[0])
    show(0, 100)
    paused[0] = compiled
    for i in range(1, 22):
        clock[0] = 50.0 + 0.5 * i
        show(i, 100)
    return stream.getvalue().splitlines()


def test_the_eta_leaves_the_compile_out():
    lines = _sweep_lines(50.0)
    # 21 runs in 10.5 s of running: 2 runs/s, 79 to go: 39.5 s
    assert lines[-1] == "sweep: 21/100 runs, 2.0 runs/s, ETA 40 s", lines


def test_without_the_correction_the_compile_would_count():
    # nothing reports the compile: its 50 s count as running time
    lines = _sweep_lines(0.0)
    assert lines[-1] == "sweep: 21/100 runs, 0.3 runs/s, ETA 228 s", lines


def test_the_bar_on_a_terminal_skips_the_compile_too():
    pytest.importorskip("tqdm")
    clock = [0.0]
    paused = [0.0]
    stream = _Stream(tty=True)
    show = progress.runs_progress("sweep", stream, paused=lambda: paused[0], clock=lambda: clock[0])
    show(0, 100)
    start = show.bar.start_t
    paused[0] = 50.0
    show(1, 100)
    assert show.bar.start_t - start == pytest.approx(50.0, abs=1.0)  # tqdm skips it
    show.close()


def test_the_command_line_watches_and_shows_unless_quiet(monkeypatch, tmp_path):
    import contextlib

    from jibsway import cli

    seen: list[tuple[str, bool]] = []
    real = compiling.watching

    @contextlib.contextmanager
    def recording(command, show, stream=None, **hooks):
        seen.append((command, show))
        with real(command, show, stream, **hooks) as watch:
            yield watch

    monkeypatch.setattr(compiling, "watching", recording)
    assert cli.main(["scenarios", "--paths"]) == 0
    assert cli.main(["plot", str(tmp_path / "missing"), "-q"]) == 2
    assert seen == [("scenarios", True), ("plot", False)]
