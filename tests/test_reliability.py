"""Reliability: no write outside --out, one command per folder, whole outputs after a kill,
bounded reads, a scheduler that cannot hang a sweep, parts that are not this sweep's, and a
compile cache that cannot stop a run.  Memory has its own file (test_memory.py)."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from http.server import BaseHTTPRequestHandler, HTTPServer
from pathlib import Path

import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from jibsway.cli import main
from jibsway.errors import InputError
from jibsway.output import (
    COMPLETE_MARKER,
    LOCK_FILE,
    RUN_FILES,
    STAGE_TAG,
    check_name,
    inside,
    output_folder,
    write_files,
)

ROOT = Path(__file__).resolve().parents[1]
QUICK = str(ROOT / "examples" / "quickstart.toml")


def write(path: Path, text: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def one_error_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("jibsway: error:"), err
    assert "Traceback" not in err
    return lines[0]


def tree(root: Path) -> set[str]:
    """Every path under ``root`` (relative), to show nothing appeared outside --out."""
    return {str(p.relative_to(root)) for p in root.rglob("*")}


def spawn(*args: str, env: dict[str, str] | None = None) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "jibsway.cli", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONWARNINGS": "ignore", **(env or {})},
    )


# ---------------------------------------- 1. containment

HOSTILE_NAMES = [
    "..",
    ".",
    "../x",
    "../../../escaped/x",
    "/etc/x",
    "a/b",
    "a\\b",
    "nul",
    "CON.txt",
    "x\x00y",
    "tab\there",
    "dot.",
    "space ",
    ".hidden",
    "c:x",
    "x" * 256,
    "é" * 128,
]


@pytest.mark.parametrize("name", HOSTILE_NAMES, ids=range(len(HOSTILE_NAMES)))
def test_hostile_names_are_refused(name):
    with pytest.raises(InputError):
        check_name(name)


@settings(max_examples=300, derandomize=True, deadline=None)
@given(name=st.text(min_size=0, max_size=40))
def test_any_accepted_name_stays_inside_the_folder(tmp_path_factory, name):
    """The property, over arbitrary text: an accepted path is its own components under out."""
    out = tmp_path_factory.getbasetemp() / "contain" / "out"
    try:
        path = inside(out, name)
    except InputError:
        return
    assert path.relative_to(out).parts == tuple(name.split("/"))
    assert os.path.normpath(path) == str(path)  # no component normalizes away
    assert os.path.realpath(path).startswith(os.path.realpath(out) + os.sep)


@settings(max_examples=200, derandomize=True, deadline=None)
@given(parts=st.lists(st.sampled_from([*HOSTILE_NAMES, "ok", "figures", "a.png"]), min_size=1))
def test_write_files_never_leaves_the_folder(tmp_path_factory, parts):
    base = tmp_path_factory.mktemp("wf")
    out = base / "a" / "b" / "out"
    before = tree(base)
    name = "/".join(parts)
    try:
        write_files(out, {name: "x"}, "test")
    except InputError:
        assert tree(base) == before  # refused before anything was created
        return
    assert (out / name).read_text() == "x"
    assert {p for p in tree(base) - before if not p.startswith("a/b/out")} <= {"a", "a/b"}


def test_the_reported_sweep_escape_is_refused(tmp_path, capsys):
    write(tmp_path / "base.toml", "duration = 0.05\n")
    spec = write(
        tmp_path / "spec.toml",
        'scenario="base.toml"\ncontrollers=[{name="../../../escaped/x",kind="pd"}]\nsamples=1\n',
    )
    before = tree(tmp_path)
    assert main(["sweep", str(spec), "--out", str(tmp_path / "out" / "sw"), "-q"]) == 2
    line = one_error_line(capsys.readouterr().err)
    assert "controllers[0].name" in line and str(spec) in line
    assert tree(tmp_path) == before


def test_a_link_inside_the_folder_is_not_followed(tmp_path, capsys):
    """A sweep folder whose kept/ is a link to elsewhere: refused before the sweep runs."""
    write(tmp_path / "base.toml", "duration = 0.05\n")
    spec = write(tmp_path / "spec.toml", 'scenario="base.toml"\ncontrollers=["pd"]\nsamples=1\n')
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    out = tmp_path / "sw"
    out.mkdir()
    (out / "kept").symlink_to(elsewhere)
    assert main(["sweep", str(spec), "--out", str(out), "-q"]) == 2
    assert "kept" in one_error_line(capsys.readouterr().err)
    assert list(elsewhere.iterdir()) == []


def test_files_in_the_folder_that_a_run_does_not_write_are_kept(tmp_path):
    out = tmp_path / "run"
    write(out / "notes.txt", "mine")
    write(out / "sub" / "deep.txt", "mine too")
    args = ["simulate", QUICK, "--out", str(out), "-q", "--no-view", "--set", "duration=0.2"]
    assert main(args) == 0
    assert main(args) == 0
    assert (out / "notes.txt").read_text() == "mine"
    assert (out / "sub" / "deep.txt").read_text() == "mine too"
    assert not list(tmp_path.glob(f".run{STAGE_TAG}*"))


# ---------------------------------------- 5. one command per folder


def test_a_folder_of_another_command_is_refused(tmp_path, capsys):
    write(tmp_path / "base.toml", "duration = 0.05\n")
    spec = write(tmp_path / "spec.toml", 'scenario="base.toml"\ncontrollers=["pd"]\nsamples=1\n')
    sw, run = tmp_path / "sw", tmp_path / "run"
    assert main(["sweep", str(spec), "--out", str(sw), "-q", "--no-view"]) == 0
    sim = ["simulate", str(tmp_path / "base.toml"), "-q", "--no-view"]
    assert main([*sim, "--out", str(sw)]) == 2
    assert "holds the output of `jibsway sweep`" in one_error_line(capsys.readouterr().err)
    assert main([*sim, "--out", str(run)]) == 0
    assert main(["sweep", str(spec), "--out", str(run), "-q"]) == 2
    assert "holds the output of `jibsway simulate`" in one_error_line(capsys.readouterr().err)
    lin = ["linearize", str(tmp_path / "base.toml"), "-q", "--out", str(run)]
    assert main(lin) == 2
    capsys.readouterr()
    # a folder inside another command's output, and a file that is part of it
    assert main([*sim, "--out", str(sw / "kept")]) == 0  # kept/ was not written (--no-view)
    assert main([*sim, "--out", str(sw / "figures")]) == 2
    assert "part of the output of `jibsway sweep`" in capsys.readouterr().err
    assert main(["view", str(run), "--out", str(tmp_path / "v.html"), "-q"]) == 0
    write(run / "x", "")
    assert main(["view", str(run), "--out", str(run / "view.html"), "-q"]) == 0  # --no-view
    assert main(["view", str(run), "--out", str(run / "metrics.json.html"), "-q"]) == 0


def test_a_locked_folder_is_refused_in_one_line(tmp_path, capsys):
    out = tmp_path / "run"
    with output_folder(out, "simulate"):
        args = ["simulate", QUICK, "--out", str(out), "-q", "--set", "duration=0.1"]
        proc = subprocess.run(
            [sys.executable, "-m", "jibsway.cli", *args], capture_output=True, text=True
        )
    assert proc.returncode == 2
    line = one_error_line(proc.stderr)
    assert "being written by another jibsway command (`jibsway simulate`" in line


def test_a_refused_run_leaves_no_folder(tmp_path, capsys):
    out = tmp_path / "new" / "deeper"
    bad = write(tmp_path / "bad.toml", "[plant]\nm = -1\n")
    assert main(["simulate", str(bad), "--out", str(out)]) == 2
    assert not (tmp_path / "new").exists()
    with pytest.raises(KeyboardInterrupt), output_folder(out, "simulate"):
        raise KeyboardInterrupt  # interrupted before writing: the folders it made go
    assert not (tmp_path / "new").exists()


@pytest.mark.slow
def test_two_simulate_processes_never_mix_their_files(tmp_path):
    """Slowed writes: the second process is refused while the first holds the folder."""
    out = tmp_path / "run"
    slow = {"JIBSWAY_TEST_WRITE_DELAY": "0.4"}
    a = spawn("simulate", QUICK, "--out", str(out), "-q", "--set", "plant.m=1.0", env=slow)
    while not (out / LOCK_FILE).exists():
        time.sleep(0.01)
    b = spawn("simulate", QUICK, "--out", str(out), "-q", "--set", "plant.m=2.0", env=slow)
    _, err_b = b.communicate(timeout=120)
    _, err_a = a.communicate(timeout=120)
    assert a.returncode == 0, err_a
    assert b.returncode == 2 and "being written by another" in one_error_line(err_b)
    assert "m = 1.0" in (out / "scenario.resolved.toml").read_text()
    assert json.loads((out / "controller.json").read_text())["kind"] == "pd"
    marker = json.loads((out / COMPLETE_MARKER).read_text())
    assert marker["command"] == "simulate" and set(RUN_FILES) <= set(marker["files"])


# ---------------------------------------- 2. whole outputs after a kill


def _kill_mid_write(args: list[str], out: Path, how: signal.Signals, delay: str) -> None:
    proc = spawn(*args, env={"JIBSWAY_TEST_WRITE_DELAY": delay})
    stages = f".{out.name}{STAGE_TAG}*"
    deadline = time.monotonic() + 300
    while not any(p.is_dir() and any(p.iterdir()) for p in out.parent.glob(stages)):
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline
        time.sleep(0.02)
    time.sleep(float(delay) * 1.5)  # a few files are staged
    proc.send_signal(how)
    _, err = proc.communicate(timeout=60)
    if how == signal.SIGKILL:
        assert proc.returncode == -signal.SIGKILL
    else:
        assert proc.returncode == 143 and err.strip().splitlines()[-1] == "jibsway: terminated"


def _snapshot(out: Path) -> dict[str, bytes]:
    return {
        str(p.relative_to(out)): p.read_bytes()
        for p in out.rglob("*")
        if p.is_file() and p.name != LOCK_FILE
    }


@pytest.mark.slow
@pytest.mark.parametrize("how", [signal.SIGKILL, signal.SIGTERM], ids=["kill9", "term"])
def test_simulate_killed_while_writing_keeps_the_old_output(tmp_path, how):
    out = tmp_path / "run"
    old = ["simulate", QUICK, "--out", str(out), "-q", "--set", "duration=1.0"]
    assert main(old) == 0
    before = _snapshot(out)
    new = ["simulate", QUICK, "--out", str(out), "-q", "--set", "duration=2.0"]
    _kill_mid_write(new, out, how, "0.3")
    assert _snapshot(out) == before  # the old output, whole
    stale = list(tmp_path.glob(f".run{STAGE_TAG}*"))
    assert bool(stale) == (how == signal.SIGKILL)  # SIGTERM cleans up at once
    assert main(new) == 0  # the next run removes what a kill -9 left
    assert not list(tmp_path.glob(f".run{STAGE_TAG}*"))
    assert "duration = 2.0" in (out / "scenario.resolved.toml").read_text()


@pytest.mark.slow
@pytest.mark.parametrize("how", [signal.SIGKILL, signal.SIGTERM], ids=["kill9", "term"])
def test_reproduce_twice_and_killed_while_writing(tmp_path, how):
    out = tmp_path / "R"
    args = ["reproduce", "--out", str(out), "-q", "--duration", "0.3"]
    assert main(args) == 0
    assert main(args) == 0  # the reported "R/figures is a folder" is gone
    before = _snapshot(out)
    assert any(k.startswith("figures/") for k in before) and "REPORT.md" in before
    _kill_mid_write(args, out, how, "0.05")
    assert _snapshot(out) == before
    assert main(args) == 0
    assert not list(tmp_path.glob(f".R{STAGE_TAG}*"))
    assert set(_snapshot(out)) == set(before)


# ---------------------------------------- 7. bounded reads


def test_special_files_and_link_loops_are_one_line(tmp_path, capsys):
    loop = tmp_path / "loop.toml"
    loop.symlink_to(loop)
    fifo = tmp_path / "fifo.toml"
    os.mkfifo(fifo)
    cases = {
        str(loop): "symbolic link loop",
        "/dev/zero": "more than",
        str(fifo): "FIFO",
        str(tmp_path): "is a directory",
    }
    for scenario, message in cases.items():
        started = time.monotonic()
        assert main(["simulate", scenario, "--out", str(tmp_path / "o"), "-q"]) == 2
        # a bound for a hang (reading /dev/zero or a FIFO forever), not a speed check
        assert time.monotonic() - started < 120, scenario
        line = one_error_line(capsys.readouterr().err)
        assert message in line and scenario in line, line
    sub = tmp_path / "case"
    (sub / "d.csv").parent.mkdir()
    (sub / "d.csv").symlink_to(sub / "d.csv")
    write(sub / "s.toml", '[controller]\nkind = "replay"\nfile = "d.csv"\n')
    assert main(["simulate", str(sub / "s.toml"), "--out", str(tmp_path / "o"), "-q"]) == 2
    assert "controller.file" in one_error_line(capsys.readouterr().err)
    os.unlink(sub / "d.csv")
    (sub / "d.csv").symlink_to("/dev/zero")
    assert main(["simulate", str(sub / "s.toml"), "--out", str(tmp_path / "o"), "-q"]) == 2
    assert "controller.file" in one_error_line(capsys.readouterr().err)
    assert not (tmp_path / "o").exists()


def _sweep_spec(tmp: Path, samples: int = 4) -> Path:
    write(tmp / "base.toml", "duration = 0.1\n")
    return write(
        tmp / "spec.toml",
        f'scenario="base.toml"\ncontrollers=["pd","none"]\nsamples={samples}\nchunk=2\n'
        '[vary]\n"plant.m" = { uniform = [0.5, 1.5] }\n',
    )


def test_parts_of_another_schema_or_outside_the_sweep_do_not_break_resume(tmp_path, capsys):
    spec = _sweep_spec(tmp_path)
    out = tmp_path / "sw"
    assert main(["sweep", str(spec), "--out", str(out), "-q", "--no-view"]) == 0
    expected = pd.read_parquet(out / "runs.parquet")
    parts = sorted((out / "parts").glob("part-*.parquet"))
    # a part whose ids run past the sweep (and clash), and one of another schema
    shifted = pd.read_parquet(parts[0])
    shifted["run_id"] += 6
    shifted.to_parquet(out / "parts" / "part-0000000100-2.parquet")
    pd.DataFrame({"x": [1, 2]}).to_parquet(out / "parts" / "part-0000000200-2.parquet")
    pd.DataFrame({"run_id": ["a"]}).to_parquet(out / "parts" / "part-0000000300-1.parquet")
    parts[1].unlink()  # and one chunk really missing
    for _ in range(2):  # a resume converges: the same answer twice
        assert main(["sweep", str(spec), "--out", str(out), "-q", "--no-view"]) == 0
        err = capsys.readouterr().err
        assert "Traceback" not in err and "incomplete" not in err
        pd.testing.assert_frame_equal(pd.read_parquet(out / "runs.parquet"), expected)
    assert not (out / "parts" / "part-0000000200-2.parquet").exists()


# ---------------------------------------- 3. schedulers


class _Quiet(BaseHTTPRequestHandler):
    def do_GET(self) -> None:
        self.send_response(200)
        self.end_headers()
        self.wfile.write(b"dashboard")

    def log_message(self, *args: object) -> None:
        pass


class _QuietServer(HTTPServer):
    """A client that hangs up mid-answer (the command giving up) is not the test's error:
    socketserver would print its traceback to the stderr the test reads."""

    def handle_error(self, request: object, client_address: object) -> None:
        pass


def _listener(kind: str) -> tuple[str, threading.Thread, socket.socket | HTTPServer]:
    if kind == "http":
        server = _QuietServer(("127.0.0.1", 0), _Quiet)
        thread = threading.Thread(target=server.serve_forever, daemon=True)
        thread.start()
        return f"tcp://127.0.0.1:{server.server_address[1]}", thread, server
    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))
    sock.listen(8)
    held: list[socket.socket] = []

    def serve() -> None:
        while True:
            try:
                conn, _ = sock.accept()
            except OSError:
                return
            held.append(conn)
            if kind == "banner":
                conn.sendall(b"SSH-2.0-OpenSSH_9.2\r\n")

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    return f"tcp://127.0.0.1:{sock.getsockname()[1]}", thread, sock


@pytest.mark.parametrize(
    ("kind", "message"),
    [
        ("http", "an HTTP server answered"),
        ("silent", "sent nothing"),
        ("banner", "is not a Dask scheduler (it sent 'SSH-2.0"),
    ],
)
def test_a_scheduler_address_that_is_not_dask_is_one_line_within_its_bound(
    tmp_path, capsys, kind, message
):
    pytest.importorskip("distributed")
    spec = _sweep_spec(tmp_path, samples=1)
    address, _, server = _listener(kind)
    try:
        started = time.monotonic()
        code = main(
            ["sweep", str(spec), "--out", str(tmp_path / "s"), "-q", "--scheduler", address]
        )
        took = time.monotonic() - started
    finally:
        if isinstance(server, HTTPServer):
            server.shutdown()
        server.close() if isinstance(server, socket.socket) else server.server_close()
    # without its connect timeout a silent listener would hold the sweep forever: a hang
    # bound well above the timeout (10 s) plus a loaded machine's imports, not a speed check
    assert code == 2 and took < 300
    assert message in one_error_line(capsys.readouterr().err)
    assert not (tmp_path / "s").exists()


@pytest.mark.parametrize(
    ("address", "message"),
    [
        ("ucx://127.0.0.1:8786", "ucx:// is not supported"),
        ("inproc://x", "inproc:// is not supported"),
        ("tcp://127.0.0.1:99999", "port 1-65535"),
        ("tcp://127.0.0.1", "give tcp://HOST:PORT"),
        ("tcp://no-such-host.invalid:8786", "unknown host"),
    ],
)
def test_unsupported_scheduler_addresses_are_one_line(tmp_path, capsys, address, message):
    pytest.importorskip("distributed")
    spec = _sweep_spec(tmp_path, samples=1)
    assert (
        main(["sweep", str(spec), "--out", str(tmp_path / "s"), "-q", "--scheduler", address]) == 2
    )
    assert message in one_error_line(capsys.readouterr().err)


CLUSTER = """
import sys, time
from distributed import LocalCluster
cluster = LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                       dashboard_address=None, scheduler_port=0, protocol="tcp://")
print(cluster.scheduler_address, flush=True)
time.sleep(600)
"""


@pytest.mark.slow
def test_a_scheduler_that_dies_mid_sweep_is_one_line_and_keeps_the_parts(tmp_path):
    pytest.importorskip("distributed")
    write(tmp_path / "base.toml", "duration = 2.0\n")
    spec = write(
        tmp_path / "spec.toml",
        'scenario="base.toml"\ncontrollers=["pd"]\nsamples=400\nchunk=1\n'
        '[vary]\n"plant.m" = { uniform = [0.5, 1.5] }\n',
    )
    cluster = subprocess.Popen(
        [sys.executable, "-c", CLUSTER],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    try:
        address = cluster.stdout.readline().strip()  # type: ignore[union-attr]
        out = tmp_path / "sw"
        sweep = spawn("sweep", str(spec), "--out", str(out), "-q", "--scheduler", address)
        deadline = time.monotonic() + 240
        while len(list((out / "parts").glob("part-*"))) < 3 if (out / "parts").exists() else True:
            assert sweep.poll() is None, sweep.communicate()
            assert time.monotonic() < deadline
            time.sleep(0.05)
        cluster.kill()
        _, err = sweep.communicate(timeout=300)  # the hang bound
    finally:
        cluster.kill()
        cluster.wait()
    assert sweep.returncode == 2
    line = one_error_line(err)
    assert "run the same command again" in line and str(out / "parts") in line
    assert len(list((out / "parts").glob("part-*"))) >= 3
    assert not (out / COMPLETE_MARKER).exists()


# ---------------------------------------- 6. the compile cache

CACHE_SCRIPT = """
import warnings, sys
warnings.simplefilter("always")
from jibsway._jit import kernel, cache_dir
sys.path.insert(0, sys.argv[1])
import tiny
print(tiny.twice(21.0), cache_dir(), flush=True)
"""
TINY = """
from jibsway._jit import kernel

@kernel
def twice(x: float) -> float:
    return 2.0 * x
"""


def _run_tiny(tmp: Path, cache: Path) -> subprocess.CompletedProcess[str]:
    write(tmp / "mod" / "tiny.py", TINY)
    return subprocess.run(
        [sys.executable, "-c", CACHE_SCRIPT, str(tmp / "mod")],
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, "NUMBA_CACHE_DIR": str(cache)},
    )


def _one_cache_warning(proc: subprocess.CompletedProcess[str], cache: Path) -> None:
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split()[0] == "42.0"
    warned = [ln for ln in proc.stderr.splitlines() if "JibswayWarning" in ln]
    assert len(warned) == 1 and f"compile cache {cache}" in warned[0], proc.stderr
    assert "Traceback" not in proc.stderr


def _entries(cache: Path, suffix: str) -> list[Path]:
    return sorted(cache.rglob(f"*{suffix}"))


@pytest.mark.slow
def test_a_cache_that_is_a_file_or_corrupt_does_not_stop_a_run(tmp_path):
    # a file where the cache folder should be
    blocker = tmp_path / "blocker"
    blocker.write_text("not a folder")
    _one_cache_warning(_run_tiny(tmp_path, blocker), blocker)
    # a healthy cache, then its index and its data corrupted
    cache = tmp_path / "cache"
    first = _run_tiny(tmp_path, cache)
    assert first.returncode == 0 and "Warning" not in first.stderr, first.stderr
    root = Path(first.stdout.split()[1])
    for suffix in (".nbi", ".nbc"):
        files = _entries(cache, suffix)
        assert files, list(cache.rglob("*"))
        for f in files:
            f.write_bytes(b"\x80\x04garbage" + os.urandom(64))
        _one_cache_warning(_run_tiny(tmp_path, cache), root)
        # the corrupt entry was written again: the next run loads it without a warning
        healed = _run_tiny(tmp_path, cache)
        assert healed.returncode == 0 and "Warning" not in healed.stderr, healed.stderr


def _mount_tmpfs(where: Path, options: str) -> bool:
    where.mkdir(parents=True, exist_ok=True)
    proc = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(where)], capture_output=True
    )
    return proc.returncode == 0


@pytest.mark.slow
@pytest.mark.parametrize("options", ["size=16k", "ro"], ids=["full", "read-only"])
def test_a_full_or_read_only_cache_does_not_stop_a_run(tmp_path, options):
    mnt = tmp_path / "mnt"
    if os.geteuid() != 0 or not _mount_tmpfs(mnt, options):
        pytest.skip("needs root and tmpfs mounts")
    try:
        if options.startswith("size"):
            (mnt / "filler").write_bytes(b"x" * 12000)  # nearly full: the data file cannot fit
        proc = _run_tiny(tmp_path, mnt / "c" if options != "ro" else mnt)
        assert proc.returncode == 0 and proc.stdout.split()[0] == "42.0", proc.stderr
        warned = [ln for ln in proc.stderr.splitlines() if "JibswayWarning" in ln]
        assert len(warned) == 1 and "compile cache" in warned[0], proc.stderr
        assert "Traceback" not in proc.stderr
    finally:
        subprocess.run(["umount", str(mnt)], check=False)


def test_a_failing_cache_write_or_read_is_a_warning(monkeypatch):
    """ENOSPC and a broken pickle at the cache's two doors, without a real disk."""
    import errno
    import warnings

    from jibsway import _jit

    class Broken:
        cache_path = "/x"

        def load_overload(self, sig, ctx):
            raise EOFError("truncated index")

        def save_overload(self, sig, data):
            raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(_jit, "_WARNED", set())
    safe = _jit._SafeCache(Broken(), "/x/cache")  # type: ignore[arg-type]
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        assert safe.load_overload(None, None) is None
        safe.save_overload(None, None)
        safe.save_overload(None, None)
    assert len(seen) == 1 and "compile cache /x/cache" in str(seen[0].message)
    assert not safe._writable


def _run_tiny_env(tmp: Path, env: dict[str, str]) -> subprocess.CompletedProcess[str]:
    write(tmp / "mod" / "tiny.py", TINY)
    base = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "XDG_CACHE_HOME")}
    return subprocess.run(
        [sys.executable, "-c", CACHE_SCRIPT, str(tmp / "mod")],
        capture_output=True,
        text=True,
        timeout=120,
        env={**base, **env},
    )


def _planted(where: Path, how: str) -> Path:
    """A cache folder another user could have put files in: world-writable, or theirs."""
    where.mkdir(parents=True)
    if how == "world-writable":
        os.chmod(where, 0o777)
    else:
        os.chown(where, 65534, 65534)
    (where / "planted.nbi").write_bytes(b"not numba's")
    return where


@pytest.mark.parametrize("how", ["world-writable", "another owner"])
def test_a_cache_folder_others_can_write_is_not_used(tmp_path, how):
    if how == "another owner" and os.geteuid() != 0:
        pytest.skip("giving a folder to another user needs root")
    top = _planted(tmp_path / "base" / "jibsway", how)
    proc = _run_tiny(tmp_path, tmp_path / "base")
    _one_cache_warning(proc, tmp_path / "base")
    assert "compiling in memory" in proc.stderr
    assert sorted(p.name for p in top.iterdir()) == ["planted.nbi"]  # nothing written there
    # the same for a folder above the cache that jibsway would otherwise use
    tmp2 = tmp_path / "second"
    top2 = _planted(tmp2 / "xdg" / "jibsway", how)
    proc = _run_tiny_env(tmp2, {"XDG_CACHE_HOME": str(tmp2 / "xdg")})
    assert proc.returncode == 0 and proc.stdout.split()[0] == "42.0", proc.stderr
    warned = [ln for ln in proc.stderr.splitlines() if "JibswayWarning" in ln]
    assert len(warned) == 1 and f"is inside {top2}" in warned[0], proc.stderr
    assert sorted(p.name for p in top2.iterdir()) == ["planted.nbi"]


def test_a_fresh_cache_folder_is_created_private(tmp_path):
    proc = _run_tiny_env(tmp_path, {"XDG_CACHE_HOME": str(tmp_path / "xdg" / "new")})
    assert proc.returncode == 0 and "Warning" not in proc.stderr, proc.stderr
    leaf = Path(proc.stdout.split()[1])
    made = [leaf, *(p for p in leaf.parents if tmp_path / "xdg" in p.parents)]
    assert tmp_path / "xdg" / "new" in made and len(made) == 4  # new/jibsway/numba/<hash>
    for folder in made:
        st = os.stat(folder)
        assert (st.st_mode & 0o777, st.st_uid) == (0o700, os.getuid()), folder
    assert _entries(leaf, ".nbi")  # and it was used


def test_without_a_home_the_cache_is_the_users_own_temporary_folder(tmp_path, monkeypatch):
    from jibsway import _jit

    monkeypatch.setenv("TMPDIR", str(tmp_path))
    import tempfile

    monkeypatch.setattr(tempfile, "tempdir", None)
    monkeypatch.delenv("HOME", raising=False)
    monkeypatch.delenv("XDG_CACHE_HOME", raising=False)
    import platformdirs

    monkeypatch.setattr(platformdirs, "user_cache_dir", lambda *a, **k: "~/.cache/jibsway")
    folder = _jit._user_cache()
    assert folder == tmp_path / f"jibsway-{os.getuid()}"
    # a folder of that name planted by another user is refused, not used
    _planted(folder, "world-writable")
    why = _jit.cache_problem(folder / "numba" / "x", folder)
    assert "is inside" in why and "writable by group or others" in why
    assert sorted(p.name for p in folder.iterdir()) == ["planted.nbi"]


def test_the_command_line_says_a_broken_cache_in_one_line(tmp_path):
    # linearize compiles the plant's kernels (the mass matrix, gravity) in memory, as simulate
    # does the whole engine's: the same warning, at the same import, in a few seconds instead
    # of simulate's two minutes; the tiny kernel above proves the in-memory run's result
    blocker = tmp_path / "blocker"
    blocker.write_text("")
    args = ["linearize", QUICK, "--out", str(tmp_path / "o"), "-q"]
    proc = subprocess.run(
        [sys.executable, "-m", "jibsway.cli", *args],
        capture_output=True,
        text=True,
        timeout=600,
        env={**os.environ, "NUMBA_CACHE_DIR": str(blocker)},
    )
    assert proc.returncode == 0, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("jibsway: warning: compile cache"), lines
    assert str(blocker) in lines[0]
    assert (tmp_path / "o" / "A.csv").is_file()  # the command ran, on kernels built in memory


# ---------------------------------------- out-of-range arguments


@pytest.mark.parametrize(
    "args",
    [
        ["reproduce", "--duration", "nan"],
        ["reproduce", "--duration", "-1"],
        ["reproduce", "--duration", "1e300"],
        ["robustness", "--duration", "inf"],
        ["robustness", "--duration", "0"],
        ["sweep", "SPEC", "--workers", "100000000"],
    ],
)
def test_out_of_range_arguments_are_one_line(tmp_path, capsys, args):
    spec = _sweep_spec(tmp_path, samples=1)
    args = [str(spec) if a == "SPEC" else a for a in args]
    started = time.monotonic()
    assert main([*args, "--out", str(tmp_path / "o")]) == 2
    assert time.monotonic() - started < 120  # refused, not run: a hang bound only
    one_error_line(capsys.readouterr().err)
    assert not (tmp_path / "o").exists()


@settings(
    max_examples=50, derandomize=True, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
@given(text=st.text(st.characters(blacklist_characters="\x00"), max_size=30))
def test_memory_limit_variable_is_validated(text):
    from jibsway.engine.memory import LIMIT_ENV, available

    os.environ[LIMIT_ENV] = text
    try:
        available()
    except InputError as err:
        assert LIMIT_ENV in err.line()
    finally:
        del os.environ[LIMIT_ENV]


@pytest.mark.parametrize("how", ["exchange", "no-exchange", "no-stage"])
def test_without_the_exchange_files_move_one_by_one(tmp_path, monkeypatch, how):
    """Another OS or file system (no renameat2), or a parent folder that cannot hold the
    temporary one: the same result as the exchange, by renames inside the folder."""
    import errno

    from jibsway import output

    if how == "no-exchange":

        def refuse(a: Path, b: Path) -> None:
            raise OSError(errno.EINVAL, "Invalid argument")

        monkeypatch.setattr(output, "_exchange", refuse)
    elif how == "no-stage":
        monkeypatch.setattr(output.OutputFolder, "_new_stage", lambda self: None)
    out = tmp_path / "o"
    write_files(out, {"a.txt": "1", "sub/b.txt": "2", "old.txt": "x"}, "test")
    write(out / "mine.txt", "kept")
    with output_folder(out, "test") as folder:
        folder.write({"a.txt": "3", "sub/b.txt": "4"}, drop=("old.txt",))
    assert (out / "a.txt").read_text() == "3" and (out / "sub" / "b.txt").read_text() == "4"
    assert (out / "mine.txt").read_text() == "kept" and not (out / "old.txt").exists()
    marker = json.loads((out / COMPLETE_MARKER).read_text())
    assert marker == {**marker, "command": "test", "files": ["a.txt", "sub/b.txt"]}
    assert not list(tmp_path.glob(f".o{STAGE_TAG}*")) and not list(out.glob(".jibsway-*"))
