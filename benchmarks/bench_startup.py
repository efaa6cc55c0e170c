"""Benchmark of a warm ``jibsway simulate paper/fig2`` process: the whole command, old and new.

Run from the repository root::

    python benchmarks/bench_startup.py                    # 7 rounds (about a minute warm)
    python benchmarks/bench_startup.py --repeats 11 --json out.json
    python benchmarks/bench_startup.py --src ../old-checkout/src    # against another tree

Every figure is a fresh process (``--out`` a new folder each time, the compile cache warm:
one uncounted round first loads or compiles the kernels), the commands in turn round by
round (A B C A B C ...), so that a machine whose speed drifts disturbs them alike.  Medians
of the wall time (``time.perf_counter`` around the process) and of its CPU time (user +
system, from ``getrusage`` of the reaped child, which a loaded machine disturbs less):

``new``
    ``jibsway simulate paper/fig2 --out DIR -q`` as the console script runs it
    (``main()``: the process's entry, whose garbage collector waits while the command loads
    its modules and kernels and which freezes its objects before the exit).
``collector as before``
    The same command through ``main(argv)``, which leaves the collector as Python has it:
    collections while the modules import and a full one at exit, as before.
``floor``
    What any run of fig2 costs, with no command around it: import the scenario loader and
    the engine (numpy, numba), load fig2, run it for one step (the kernels load from the
    cache), exit; no collections (as ``new`` while it loads), none at exit.
``--src DIR``
    Another source tree's ``src/`` (a checkout of an older commit) the way ``new`` runs.

``--check`` (on by default) then compares the run folders that ``new``, ``collector as
before`` and ``--src`` wrote: every file byte for byte, but ``metrics.json``'s wall time
of the run and the marker's source hash of the package (another tree has another).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = str(ROOT / "scenarios" / "paper" / "fig2.toml")  # one path for every tree

ENTRY = "import sys; from jibsway.cli import main; sys.argv[0] = 'jibsway'; sys.exit(main())"
WITH_ARGV = "import sys; from jibsway.cli import main; sys.exit(main(sys.argv[1:]))"
FLOOR = (
    "import gc\n"
    "gc.disable()\n"
    "from dataclasses import replace\n"
    "from jibsway.scenario import load\n"
    "from jibsway.engine import simulate\n"
    f"sc = load({SCENARIO!r})\n"
    "simulate(sc.system, replace(sc.options, duration=sc.options.dt))\n"
    "gc.freeze()\n"
)


def timed(cmd: list[str], env: dict[str, str]) -> tuple[float, float]:
    """(wall, CPU) seconds of one process running ``cmd``; it must exit with 0."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, check=False)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(cmd[:3])} ... exited {proc.returncode}:\n{proc.stderr}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def env_with(src: Path) -> dict[str, str]:
    """The environment of a process running ``src``: as an installation runs, with the
    bytecode of each module kept (without, every process compiles the package's modules
    again: about 0.2 s more)."""
    env = dict(os.environ)
    env["PYTHONPATH"] = str(src)
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    return env


def comparable(folder: Path) -> dict[str, Any]:
    """The files of a run folder as compared: bytes, but the run's wall time and the
    package's source hash."""
    out: dict[str, Any] = {}
    for path in sorted(folder.iterdir()):
        if path.name == ".jibsway.lock":  # holds the process id of its command
            continue
        if path.name == "metrics.json":
            data = json.loads(path.read_text())
            data.pop("wall_time_s", None)
            out[path.name] = data
        elif path.name == "jibsway-complete.json":
            data = json.loads(path.read_text())
            data.get("provenance", {}).pop("source", None)
            out[path.name] = data
        else:
            out[path.name] = path.read_bytes()
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=7, help="counted rounds (default 7)")
    ap.add_argument("--src", type=Path, help="another source tree's src/ to compare with")
    ap.add_argument("--no-check", action="store_true", help="do not compare the run folders")
    ap.add_argument("--json", type=Path, help="also write the results there")
    args = ap.parse_args()
    here = ROOT / "src"
    tmp = Path(tempfile.mkdtemp(prefix="bench-startup-"))
    commands: dict[str, tuple[list[str], dict[str, str]]] = {}

    def simulate_cmd(code: str, name: str) -> list[str]:
        return [sys.executable, "-c", code, "simulate", SCENARIO, "--out", str(tmp / name), "-q"]

    commands["new"] = (simulate_cmd(ENTRY, "new"), env_with(here))
    commands["collector as before"] = (simulate_cmd(WITH_ARGV, "before"), env_with(here))
    commands["floor"] = ([sys.executable, "-c", FLOOR], env_with(here))
    if args.src is not None:
        commands[f"--src {args.src}"] = (simulate_cmd(ENTRY, "src"), env_with(args.src.resolve()))
    for cmd, env in commands.values():  # the warm-up: loads (or compiles) the kernels
        timed(cmd, env)
    figures: dict[str, list[tuple[float, float]]] = {name: [] for name in commands}
    for _ in range(args.repeats):
        for name, (cmd, env) in commands.items():
            figures[name].append(timed(cmd, env))
    load = os.getloadavg()
    result: dict[str, Any] = {
        "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
        "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs",
        "load_average_1_5_15": [round(v, 2) for v in load],
        "repeats": args.repeats,
        "medians_s": {},
    }
    print(f"{result['date']}, {result['machine']}, load {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")
    print(f"{'':>24} {'wall median':>12} {'CPU median':>11}  (min wall, min CPU; s)")
    for name, rows in figures.items():
        wall = statistics.median(r[0] for r in rows)
        cpu = statistics.median(r[1] for r in rows)
        result["medians_s"][name] = {"wall": round(wall, 3), "cpu": round(cpu, 3)}
        low = (min(r[0] for r in rows), min(r[1] for r in rows))
        print(f"{name:>24} {wall:12.3f} {cpu:11.3f}  ({low[0]:.3f}, {low[1]:.3f})")
    if not args.no_check:
        new = comparable(tmp / "new")
        others = {"collector as before": tmp / "before"}
        if args.src is not None:
            others[f"--src {args.src}"] = tmp / "src"
        for name, folder in others.items():
            old = comparable(folder)
            differ = sorted(k for k in {*new, *old} if new.get(k) != old.get(k))
            result[f"differs from {name}"] = differ
            print(f"files that differ from {name}: {', '.join(differ) or 'none'}")
    if args.json:
        args.json.write_text(json.dumps(result, indent=2) + "\n")
    shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
