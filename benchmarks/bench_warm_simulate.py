"""Benchmark of a warm ``jibsway simulate`` process and where its time goes.

Run from the repository root::

    python benchmarks/bench_warm_simulate.py                  # 9 runs of each kind
    python benchmarks/bench_warm_simulate.py --runs 15 --json out.json
    python benchmarks/bench_warm_simulate.py --scenario examples/quickstart.toml
    python benchmarks/bench_warm_simulate.py --against ../old-checkout/src   # in turn

Every figure is a fresh process with the compile cache warm (one uncounted run first loads
or compiles the kernels), ``--out`` a new folder each time, stdout and stderr captured.
With ``--against SRC`` another source tree (a checkout of an older commit) runs the same way,
in turn with this one, run by run, and the files of the two run folders are compared (every
byte but the run's wall time, the lock file and the marker's source hash).  Wall time is
``time.perf_counter`` around the process, CPU time (user + system, every
thread) ``getrusage`` of the reaped child: on a loaded machine the CPU time is the steadier
figure.

``command``
    ``jibsway simulate SCENARIO --out DIR -q``, the console script next to this Python
    (``python -c 'from jibsway.cli import main; main()'`` where there is none).
``breakdown``
    The same command through a small driver that wraps the phases of
    :func:`jibsway.cli.cmd_simulate` with timers (the code that runs is the command's):

    - ``python start``: the interpreter's own start, up to the driver's first line;
    - ``imports, parser``: up to the subcommand (numpy, numba, the scenario's modules,
      the argument parser);
    - ``scenario``: loading and checking the scenario, the output folder's checks;
    - ``kernels``: loading the run's kernels from the compile cache (numba's first use of
      its CPU target included), by running the first period of the run; the number of
      kernels loaded from the disk cache is counted;
    - ``run``: the run itself;
    - ``outputs``: metrics, trajectory.csv, view.html, the other files and the folder's swap;
    - ``exit``: from the command's return to the process reaped.

The wall time of each part is ``time.monotonic`` (one clock for both processes); its CPU
time ``time.process_time`` in the child, the exit's from the child's ``getrusage``.
Speed is a benchmark, never a test.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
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

DRIVER = r"""
import json, os, sys, time
marks = {"start": (time.monotonic(), time.process_time())}
def mark(name):
    marks[name] = (time.monotonic(), time.process_time())
import jibsway._jit as jit
import jibsway.cli as cli
loads = [0]
inner_load = jit._SafeCache.load_overload
def load_overload(self, sig, target_context):
    found = inner_load(self, sig, target_context)
    loads[0] += found is not None
    return found
jit._SafeCache.load_overload = load_overload
def wrap(name, before, after):
    inner = getattr(cli, name)
    def wrapped(*args, **kwargs):
        mark(before)
        try:
            return inner(*args, **kwargs)
        finally:
            mark(after)
    setattr(cli, name, wrapped)
wrap("cmd_simulate", "command", "command done")
wrap("_warm_kernels", "kernels", "kernels done")
wrap("_simulate_in_memory", "run", "run done")
wrap("_simulate_streamed", "run", "run done")
def save():
    mark("main done")
    with open(os.environ["BENCH_MARKS"], "w") as fh:
        json.dump({"marks": marks, "kernels_loaded": loads[0]}, fh)
exit_now = getattr(cli, "_exit_now", None)
if exit_now is not None:  # the command ends its process itself
    def ending(status):
        save()
        exit_now(status)
    cli._exit_now = ending
sys.argv[0] = "jibsway"
status = cli.main()
save()
sys.exit(status)
"""

PARTS = (
    ("python start", "spawn", "start"),
    ("imports, parser", "start", "command"),
    ("scenario", "command", "kernels"),
    ("kernels", "kernels", "kernels done"),
    ("run", "run", "run done"),
    ("outputs", "run done", "command done"),
    ("exit", "main done", "reaped"),
)


def command() -> list[str]:
    """The console script ``jibsway`` of this Python, or its entry point through ``-c``."""
    script = Path(sys.executable).with_name("jibsway")
    if script.is_file():
        return [sys.executable, str(script)]
    return [sys.executable, "-c", "import sys; from jibsway.cli import main; sys.exit(main())"]


def run_child(cmd: list[str], env: dict[str, str]) -> tuple[float, float, float]:
    """(spawned, reaped) as ``time.monotonic`` and the wall seconds of one process, which
    must exit with 0."""
    spawned = time.monotonic()
    start = time.perf_counter()
    proc = subprocess.run(cmd, env=env, capture_output=True, check=False)
    wall = time.perf_counter() - start
    reaped = time.monotonic()
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(cmd[:4])} ... exited {proc.returncode}:\n{proc.stderr!r}")
    return spawned, reaped, wall


def timed(cmd: list[str], env: dict[str, str]) -> tuple[float, float]:
    """(wall, CPU) seconds of one process running ``cmd``; it must exit with 0."""
    import resource

    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    _, _, wall = run_child(cmd, env)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def breakdown(cmd: list[str], env: dict[str, str], marks_path: Path) -> dict[str, Any]:
    """One driver run: each part's (wall, CPU) seconds and the kernels loaded."""
    import resource

    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    spawned, reaped, wall = run_child(cmd, {**env, "BENCH_MARKS": str(marks_path)})
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    data = json.loads(marks_path.read_text())
    marks = {k: tuple(v) for k, v in data["marks"].items()}
    marks["spawn"] = (spawned, 0.0)
    marks["reaped"] = (reaped, cpu)
    parts = {name: (marks[b][0] - marks[a][0], marks[b][1] - marks[a][1]) for name, a, b in PARTS}
    return {"parts": parts, "wall": wall, "cpu": cpu, "kernels_loaded": data["kernels_loaded"]}


def env_of(src: Path) -> dict[str, str]:
    """The environment of a process running the tree ``src``: as an installation runs, with
    each module's bytecode kept (else every process compiles the package's modules again)."""
    env = dict(os.environ)
    env["PYTHONPATH"] = str(src)
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    return env


def comparable(folder: Path) -> dict[str, Any]:
    """A run folder's files as compared: bytes, but the run's wall time, the lock file (it
    holds a process id) and the package's source hash in the marker."""
    out: dict[str, Any] = {}
    for path in sorted(folder.iterdir()):
        if path.name == ".jibsway.lock":
            continue
        if path.name in ("metrics.json", "jibsway-complete.json"):
            data = json.loads(path.read_text())
            data.pop("wall_time_s", None)
            data.get("provenance", {}).pop("source", None)
            out[path.name] = data
        else:
            out[path.name] = path.read_bytes()
    return out


def report(
    title: str, args: argparse.Namespace, rows: list[tuple[float, float]], parts: list[Any]
) -> dict[str, Any]:
    """Print and return one tree's medians: the command's, and the driver's by part."""
    out: dict[str, Any] = {}
    wall = statistics.median(r[0] for r in rows)
    cpu = statistics.median(r[1] for r in rows)
    out["command_median_s"] = {"wall": round(wall, 3), "cpu": round(cpu, 3)}
    print(f"{title}: jibsway simulate {args.scenario}, {args.runs} warm runs:")
    print(f"  median wall {wall:.3f} s, CPU {cpu:.3f} s (min wall {min(r[0] for r in rows):.3f} s)")
    print(f"{'part (driver runs, medians)':>30} {'wall [s]':>9} {'CPU [s]':>8}")
    out["parts_median_s"] = {}
    for name, _, _ in PARTS:
        w = statistics.median(p["parts"][name][0] for p in parts)
        c = statistics.median(p["parts"][name][1] for p in parts)
        out["parts_median_s"][name] = {"wall": round(w, 3), "cpu": round(c, 3)}
        print(f"{name:>30} {w:9.3f} {c:8.3f}")
    kernels = sorted({p["kernels_loaded"] for p in parts})
    out["kernels_loaded"] = kernels
    w = statistics.median(p["wall"] for p in parts)
    c = statistics.median(p["cpu"] for p in parts)
    print(f"{'driver, whole process':>30} {w:9.3f} {c:8.3f}")
    print(f"kernels loaded from the disk cache per run: {', '.join(map(str, kernels))}")
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=9, help="counted runs of each kind (default 9)")
    ap.add_argument("--scenario", default=SCENARIO, help="scenario (default paper/fig2's file)")
    ap.add_argument("--against", type=Path, help="another tree's src/, timed in turn")
    ap.add_argument("--json", type=Path, help="also write the results there")
    args = ap.parse_args()
    trees = {"this tree": ROOT / "src"}
    if args.against is not None:
        trees["--against"] = args.against.resolve()
    tmp = Path(tempfile.mkdtemp(prefix="bench-warm-"))
    rows: dict[str, list[tuple[float, float]]] = {name: [] for name in trees}
    parts: dict[str, list[dict[str, Any]]] = {name: [] for name in trees}
    differ: list[str] = []
    try:
        plain = [*command(), "simulate", args.scenario, "-q", "--out"]
        driven = [sys.executable, "-c", DRIVER, "simulate", args.scenario, "-q", "--out"]
        envs = {name: env_of(src) for name, src in trees.items()}
        for name, env in envs.items():  # loads or compiles the kernels
            timed([*plain, str(tmp / f"warm-up {name}")], env)
        for i in range(args.runs):  # in turn, so that a drifting machine disturbs all alike
            for k, (name, env) in enumerate(envs.items()):
                rows[name].append(timed([*plain, str(tmp / f"c{k}-{i}")], env))
                run = breakdown([*driven, str(tmp / f"b{k}-{i}")], env, tmp / "marks.json")
                parts[name].append(run)
        if len(trees) > 1:
            a, b = comparable(tmp / "c0-0"), comparable(tmp / "c1-0")
            differ = sorted(k for k in {*a, *b} if a.get(k) != b.get(k))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    load = os.getloadavg()
    result: dict[str, Any] = {
        "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
        "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs",
        "python": platform.python_version(),
        "load_average_1_5_15": [round(v, 2) for v in load],
        "runs": args.runs,
        "scenario": args.scenario,
    }
    print(f"{result['date']}, {result['machine']}, load {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")
    for tree, src in trees.items():
        result[tree] = report(f"{tree} ({src})", args, rows[tree], parts[tree])
    if len(trees) > 1:
        ratio = [a[1] / b[1] for a, b in zip(rows["this tree"], rows["--against"], strict=True)]
        wall = [a[0] / b[0] for a, b in zip(rows["this tree"], rows["--against"], strict=True)]
        result["ratio_median"] = {"wall": statistics.median(wall), "cpu": statistics.median(ratio)}
        result["files that differ"] = differ
        w, c = statistics.median(wall), statistics.median(ratio)
        print(f"this tree / --against, run by run, median: wall {w:.3f}, CPU {c:.3f}")
        print(f"files that differ: {', '.join(differ) or 'none'}")
    if args.json:
        args.json.write_text(json.dumps(result, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
