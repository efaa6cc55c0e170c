"""The portable paths of what Linux does its own way, each forced on Linux: the memory
psutil reports (no /proc/meminfo), the lock file (no flock), the lock's record (no pwrite)
and the files moved one by one (no renameat2)."""

from __future__ import annotations

import errno
import json
import os
import socket
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import psutil
import pytest

from jibsway import output
from jibsway.engine import memory
from jibsway.errors import InputError
from jibsway.output import COMPLETE_MARKER, HELD_FILE, LOCK_FILE, output_folder, write_files

# ---------------------------------------- memory without /proc/meminfo


def test_without_proc_meminfo_the_available_memory_is_psutil_s(monkeypatch):
    monkeypatch.setattr(memory, "_meminfo_available", lambda: None)
    monkeypatch.setattr(memory, "_cgroup_available", lambda: None)
    monkeypatch.delenv(memory.LIMIT_ENV, raising=False)
    fake = SimpleNamespace(available=3 * 2**30 + 12345)
    monkeypatch.setattr(psutil, "virtual_memory", lambda: fake)
    assert memory.available() == (3 * 2**30 + 12345, "available on this machine")


def test_psutil_s_figure_is_the_machine_s(monkeypatch):
    """The real psutil, not a fake: within 25 % of Linux's own MemAvailable (both move)."""
    linux = memory._meminfo_available()
    if linux is None:
        pytest.skip("no /proc/meminfo to compare with")
    monkeypatch.setattr(memory, "_meminfo_available", lambda: None)
    portable = memory._system_available()
    assert portable is not None and abs(portable - linux) < 0.25 * linux


def test_a_run_too_large_is_refused_by_psutil_s_figure(monkeypatch):
    monkeypatch.setattr(memory, "_meminfo_available", lambda: None)
    monkeypatch.setattr(memory, "_cgroup_available", lambda: None)
    monkeypatch.delenv(memory.LIMIT_ENV, raising=False)
    monkeypatch.setattr(psutil, "virtual_memory", lambda: SimpleNamespace(available=100 * 2**20))
    with pytest.raises(InputError, match="100 MiB is available on this machine"):
        memory.check_fits(2**30, "a run")


# ---------------------------------------- the lock without flock


@pytest.fixture
def no_flock(monkeypatch):
    """No fcntl module, as on Windows: ``import fcntl`` raises ImportError."""
    monkeypatch.setitem(sys.modules, "fcntl", None)


OTHER = """
import sys
sys.modules["fcntl"] = None
from jibsway.errors import InputError
from jibsway.output import write_files
try:
    write_files(sys.argv[1], {"b.txt": "2"}, "test")
except InputError as err:
    print(err.line())
    raise SystemExit(2)
"""


def other_command(out: Path) -> subprocess.CompletedProcess[str]:
    """Another process, also without flock, writing into ``out``."""
    return subprocess.run(
        [sys.executable, "-c", OTHER, str(out)], capture_output=True, text=True, timeout=120
    )


def test_without_flock_a_second_command_is_refused(tmp_path, no_flock):
    out = tmp_path / "o"
    with output_folder(out, "test") as folder:
        held = json.loads((out / HELD_FILE).read_text())
        assert held["pid"] == os.getpid()
        assert held["started"] == pytest.approx(psutil.Process().create_time())
        other = other_command(out)
        assert other.returncode == 2, other.stderr
        assert "is being written by another jibsway command (`jibsway test`" in other.stdout
        folder.write({"a.txt": "1"})
    assert (out / "a.txt").read_text() == "1" and not (out / "b.txt").exists()
    assert not (out / HELD_FILE).exists()  # released
    assert json.loads((out / COMPLETE_MARKER).read_text())["files"] == ["a.txt"]
    done = other_command(out)  # and once it is released, the other command may write
    assert done.returncode == 0, done.stdout + done.stderr
    assert (out / "b.txt").read_text() == "2" and not (out / HELD_FILE).exists()


def test_without_flock_a_killed_command_s_file_is_stale(tmp_path, no_flock):
    out = tmp_path / "o"
    out.mkdir()
    gone = subprocess.Popen([sys.executable, "-c", "pass"])
    gone.wait()
    (out / HELD_FILE).write_text(json.dumps({"pid": gone.pid, "started": time.time()}))
    write_files(out, {"a.txt": "1"}, "test")
    assert (out / "a.txt").read_text() == "1" and not (out / HELD_FILE).exists()


def test_without_flock_a_reused_pid_is_stale_and_a_live_holder_is_not(tmp_path, no_flock):
    out = tmp_path / "o"
    out.mkdir()
    alive = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        started = psutil.Process(alive.pid).create_time()
        # the pid is alive but started long after the record: another process now
        (out / HELD_FILE).write_text(json.dumps({"pid": alive.pid, "started": started - 3600}))
        write_files(out, {"a.txt": "1"}, "test")
        assert (out / "a.txt").read_text() == "1" and not (out / HELD_FILE).exists()
        # the very process that recorded it: held
        (out / HELD_FILE).write_text(json.dumps({"pid": alive.pid, "started": started}))
        with pytest.raises(InputError, match="is being written by another jibsway command"):
            write_files(out, {"a.txt": "2"}, "test")
        assert (out / "a.txt").read_text() == "1" and (out / HELD_FILE).exists()
    finally:
        alive.kill()
        alive.wait()


def test_without_flock_another_host_s_lock_is_never_judged_stale(tmp_path, no_flock):
    out = tmp_path / "o"
    out.mkdir()
    gone = subprocess.Popen([sys.executable, "-c", "pass"])
    gone.wait()
    # a pid that is dead here says nothing of a command on the machine that wrote it
    record = {"pid": gone.pid, "started": time.time(), "host": "another-" + socket.gethostname()}
    (out / HELD_FILE).write_text(json.dumps(record))
    with pytest.raises(InputError, match="is being written by another jibsway command"):
        write_files(out, {"a.txt": "1"}, "test")
    assert not (out / "a.txt").exists() and (out / HELD_FILE).exists()
    # this host's own record of a dead pid is stale, and the new record names the host
    (out / HELD_FILE).write_text(json.dumps({**record, "host": socket.gethostname()}))
    write_files(out, {"a.txt": "1"}, "test")
    assert (out / "a.txt").read_text() == "1"


def test_a_holder_whose_start_time_psutil_may_not_read_is_alive(monkeypatch):
    def denied(pid):
        raise psutil.AccessDenied(pid)

    monkeypatch.setattr(psutil, "Process", denied)
    assert output._process_start(1) == 0.0  # alive, start unknown: never taken as stale


def test_a_file_system_that_refuses_flock_falls_back_to_the_lock_file(tmp_path, monkeypatch):
    import fcntl

    def refuse(fd: int, how: int) -> None:
        raise OSError(errno.ENOLCK, "No locks available")

    monkeypatch.setattr(fcntl, "flock", refuse)
    out = tmp_path / "o"
    with output_folder(out, "test") as folder:
        assert json.loads((out / HELD_FILE).read_text())["pid"] == os.getpid()
        folder.write({"a.txt": "1"})
    assert (out / "a.txt").read_text() == "1" and not (out / HELD_FILE).exists()


def test_without_pwrite_the_lock_records_its_command(tmp_path, monkeypatch):
    """Windows' os has no pwrite: the lock's record is written by seek and write."""
    monkeypatch.delattr(os, "pwrite")
    out = tmp_path / "o"
    write_files(out, {"a.txt": "old text, longer than the record that follows"}, "test")
    with output_folder(out, "test") as folder:
        record = json.loads((out / LOCK_FILE).read_text())
        assert record["command"] == "test" and record["pid"] == os.getpid()
        folder.write({"a.txt": "1"})
        assert json.loads((out / LOCK_FILE).read_text())["writing"] is True
    assert (out / "a.txt").read_text() == "1"


# ---------------------------------------- the exchange without renameat2


@pytest.mark.parametrize("os_", ["posix", "windows"])
def test_without_renameat2_the_files_move_one_by_one(tmp_path, monkeypatch, os_):
    """Another OS: the exchange is not tried; the in-place move gives the same output
    (on Windows without SIGHUP and without holding signals)."""
    import signal

    monkeypatch.setattr(output, "_LINUX", False)
    monkeypatch.setattr(output, "_renameat2", None)
    if os_ == "windows":
        monkeypatch.delattr(signal, "SIGHUP")
        monkeypatch.delattr(signal, "pthread_sigmask")
    moved = []
    in_place = output.OutputFolder._write_in_place

    def spy(self, *args):
        moved.append(self.out)
        return in_place(self, *args)

    monkeypatch.setattr(output.OutputFolder, "_write_in_place", spy)
    out = tmp_path / "o"
    write_files(out, {"a.txt": "1", "old.txt": "x"}, "test")
    with output_folder(out, "test") as folder:
        folder.write({"a.txt": "2", "sub/b.txt": "3"}, drop=("old.txt",))
    assert moved == [out, out]
    assert (out / "a.txt").read_text() == "2" and (out / "sub" / "b.txt").read_text() == "3"
    assert not (out / "old.txt").exists()
    assert json.loads((out / COMPLETE_MARKER).read_text())["files"] == ["a.txt", "sub/b.txt"]
