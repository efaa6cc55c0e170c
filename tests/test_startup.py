"""A ``jibsway`` process's start and end: the cyclic garbage collector waits while the command
loads its modules and the process's objects are frozen before it exits
(:func:`jibsway.cli._hold_collector`), and a ``simulate`` process ends as its command returns
(:func:`jibsway.cli._exit_now`); ``main`` called with arguments leaves it alone."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def run_child(code: str) -> str:
    proc = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr
    return proc.stdout.strip()


def test_the_command_process_freezes_what_it_holds_before_it_exits():
    out = run_child(
        """
        import gc, sys
        from jibsway.cli import main
        sys.argv = ["jibsway", "defaults"]
        rc = main()  # as the console script calls it
        print(rc, gc.isenabled(), gc.get_freeze_count() > 10_000)
        """
    )
    assert out.splitlines()[-1] == "0 True True"


def test_main_with_arguments_leaves_the_collector_as_it_was():
    out = run_child(
        """
        import gc
        from jibsway.cli import main
        rc = main(["defaults"])
        print("collector:", rc, gc.isenabled(), gc.get_freeze_count())
        gc.disable()
        rc = main(["defaults"])
        print("collector:", rc, gc.isenabled(), gc.get_freeze_count())
        """
    )
    seen = [line for line in out.splitlines() if line.startswith("collector:")]
    assert seen == ["collector: 0 True 0", "collector: 0 False 0"]


def test_simulate_holds_the_collector_until_its_kernels_are_loaded(tmp_path):
    out = run_child(
        f"""
        import gc, sys
        from jibsway import cli
        seen = []
        warm = cli._warm_kernels
        def watched(*args):
            seen.append(gc.isenabled())
            took = warm(*args)
            seen.append(gc.isenabled())
            return took
        cli._warm_kernels = watched
        run = cli._simulate_in_memory
        def running(*args):
            seen.append((gc.isenabled(), gc.get_freeze_count() > 10_000))
            return run(*args)
        cli._simulate_in_memory = running
        ends = []
        cli._exit_now = ends.append  # simulate's process ends there: recorded instead
        sys.argv = ["jibsway", "simulate", "paper/fig2", "--out", {str(tmp_path / "o")!r},
                    "-q", "--no-view", "--set", "duration=0.2"]
        rc = cli.main()
        print(rc, seen, ends)
        """
    )
    assert out.splitlines()[-1] == "0 [False, False, (True, True)] [0]"


def test_a_run_folder_is_the_same_written_by_the_command_process(tmp_path):
    """The entry's collector changes no byte of a run folder (but the run's wall time and
    the marker's provenance, the same here)."""
    from jibsway.cli import main

    args = ["simulate", "paper/fig2", "-q", "--set", "duration=0.5"]
    assert main([*args, "--out", str(tmp_path / "a")]) == 0
    proc = subprocess.run(
        [sys.executable, "-m", "jibsway.cli", *args, "--out", str(tmp_path / "b")],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr
    a, b = tmp_path / "a", tmp_path / "b"

    def listed(folder: Path) -> list[str]:  # the lock file holds its command's process id
        return sorted(p.name for p in folder.iterdir() if p.name != ".jibsway.lock")

    names = listed(a)
    assert names == listed(b) and "view.html" in names
    for name in names:
        if name == "metrics.json":
            ma, mb = (json.loads((d / name).read_text()) for d in (a, b))
            assert ma.pop("wall_time_s") > 0 and mb.pop("wall_time_s") > 0
            assert ma == mb
        else:
            assert (a / name).read_bytes() == (b / name).read_bytes(), name


def test_a_compile_resumes_the_collector():
    """A compile makes garbage cycles by the million: the entry's collector, held while the
    command loads, runs again once a compile begins (here a kernel of numba's, uncached)."""
    out = run_child(
        """
        import gc, sys
        from jibsway import cli
        seen = []
        def compiling(args):
            import numba
            seen.append(gc.isenabled())
            numba.njit(lambda x: x + 1)(1)
            seen.append(gc.isenabled())
            return 0
        cli.cmd_simulate = compiling  # the command's own: the collector held as it starts
        cli._exit_now = lambda status: None  # and its process goes on, to print
        sys.argv = ["jibsway", "simulate", "paper/fig2", "--out", "unused", "-q"]
        print(cli.main(), seen)
        """
    )
    assert out.splitlines()[-1] == "0 [False, True]"
