"""Long runs through ``jibsway simulate``: peak memory and wall time, streamed and kept whole.

Run from the repository root::

    python benchmarks/bench_stream.py                 # 600 s and 3600 s at dt = 1 ms
    python benchmarks/bench_stream.py --durations 600 --repeats 3

Each measurement is one fresh process running the command as a user would (``python -m
jibsway.cli simulate scenarios/paper/fig2.toml --out DIR --set duration=D``, with its
default outputs: the trajectory, metrics, resolved scenario and ``view.html``).  Reported:
the process's peak resident memory (``ru_maxrss`` of the child, from ``os.wait4``: imports,
kernels and all) and its wall time, medians over ``--repeats``.  Two ways:

``streamed``
    The command as shipped: a run longer than 100,000 samples streams to
    ``trajectory.parquet`` (see docs/guide/outputs.md).
``in memory``
    The way before streaming, in the same run of the benchmark: the whole run kept, then
    written as ``trajectory.csv`` (the child raises ``LONG_RUN_SAMPLES`` so nothing
    streams).  Measured only up to ``--memory-max`` seconds of simulated time (default 600):
    an hour kept whole needs more than 5 GB and several minutes.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "paper" / "fig2.toml"
CHILD = r"""
import sys
import jibsway.trajectory as tj
if sys.argv[1] == "memory":
    tj.LONG_RUN_SAMPLES = 10**12
from jibsway.cli import main
raise SystemExit(main(sys.argv[2:]))
"""


def measure(way: str, duration: float, out: Path) -> dict[str, float]:
    """Peak RSS [bytes] and wall time [s] of one ``simulate`` command in a fresh process."""
    args = [sys.executable, "-c", CHILD, way, "simulate", str(SCENARIO), "--out", str(out)]
    args += ["-q", "--set", f"duration={duration:g}"]
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    started = time.perf_counter()
    proc = subprocess.Popen(args, env=env)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - started
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode != 0:
        raise SystemExit(f"{way} {duration} s failed with status {proc.returncode}")
    size = sum(p.stat().st_size for p in out.iterdir() if p.name.startswith("trajectory"))
    return {"peak": usage.ru_maxrss * 1024.0, "wall": wall, "file": float(size)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--durations", type=float, nargs="+", default=[600.0, 3600.0])
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--memory-max", type=float, default=600.0)
    args = parser.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        # compile or load the kernels once, so that no measurement pays the compilation
        measure("streamed", 1.0, Path(tmp) / "warm")
        for duration in args.durations:
            ways = ["streamed"] + (["in memory"] if duration <= args.memory_max else [])
            for way in ways:
                got = [
                    measure(way.split()[-1], duration, Path(tmp) / f"{way[0]}{duration}-{i}")
                    for i in range(args.repeats)
                ]
                rows.append(
                    {
                        "duration_s": duration,
                        "way": way,
                        "peak_MiB": statistics.median(g["peak"] for g in got) / 2**20,
                        "wall_s": statistics.median(g["wall"] for g in got),
                        "file_MiB": got[0]["file"] / 2**20,
                        "repeats": args.repeats,
                    }
                )
                print(json.dumps(rows[-1]), flush=True)
    print("\n| run | way | peak RSS [MiB] | wall [s] | trajectory file [MiB] |")
    print("|---|---|---|---|---|")
    for r in rows:
        print(
            f"| {r['duration_s']:g} s | {r['way']} | {r['peak_MiB']:.0f} | {r['wall_s']:.1f} "
            f"| {r['file_MiB']:.0f} |"
        )


if __name__ == "__main__":
    main()
