"""Benchmark of the ``trajectory.csv`` writer: pyarrow's CSV writer against ``%.17g``.

Run from the repository root::

    python benchmarks/bench_csv.py              # 7 repeats of each (about a minute warm)
    python benchmarks/bench_csv.py --repeats 3 --json out.json

What is measured (medians over repeats; wall time with ``time.perf_counter`` and the
process's CPU time with ``time.process_time``, which a loaded machine disturbs less):

1. The trajectory of ``paper/fig2`` (15 s at dt = 1 ms: 15,001 rows of 36 columns, the
   RASMC's signals included), formatted in memory by the writer of
   :func:`jibsway.trajectory.csv_bytes` (shortest round-trip digits, pyarrow) and by the
   former writer, ``"%.17g"`` per value in Python (:func:`jibsway.output.csv_text`,
   which the other, small tables still use).  Both texts are read back and compared with
   the table bit for bit.
2. A fresh ``jibsway simulate paper/fig2 --no-view`` process (compile cache warm): the
   "write" time it prints, which is everything after the run (metrics, the resolved
   scenario, the trajectory, the folder swap).  ``--src`` runs another source tree's
   ``src/`` the same way, for a before/after comparison.
"""

from __future__ import annotations

import argparse
import io
import json
import os
import platform
import re
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def median_times(fn: Callable[[], Any], repeats: int) -> tuple[float, float]:
    """(wall, CPU) medians of ``repeats`` calls of ``fn`` [s]."""
    wall, cpu = [], []
    for _ in range(repeats):
        w, c = time.perf_counter(), time.process_time()
        fn()
        cpu.append(time.process_time() - c)
        wall.append(time.perf_counter() - w)
    return statistics.median(wall), statistics.median(cpu)


def same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    nan = np.isnan(a)
    return bool(
        a.shape == b.shape
        and np.array_equal(nan, np.isnan(b))
        and np.array_equal(a[~nan].view(np.int64), b[~nan].view(np.int64))
    )


def simulate_write(src: Path, repeats: int) -> dict[str, float]:
    """Medians of the load / run / write times a ``jibsway simulate`` process prints."""
    env = {**os.environ, "PYTHONPATH": str(src)}
    entry = "import sys; from jibsway.cli import main; sys.exit(main())"
    cmd = [sys.executable, "-c", entry, "simulate", "paper/fig2", "--no-view"]
    got: dict[str, list[float]] = {"run": [], "write": [], "process": []}
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(repeats + 1):  # the first call loads (or compiles) the kernels
            started = time.perf_counter()
            line = subprocess.run(
                [*cmd, "--out", str(Path(tmp) / f"r{i}")],
                env=env,
                capture_output=True,
                text=True,
                check=True,
            ).stdout
            took = time.perf_counter() - started
            if i == 0:
                continue
            got["process"].append(took)
            for key in ("run", "write"):
                m = re.search(rf"{key} ([0-9.]+) s", line)
                assert m, line
                got[key].append(float(m.group(1)))
    return {k: statistics.median(v) for k, v in got.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument(
        "--src",
        type=Path,
        action="append",
        default=[],
        help="another tree's src/ to time `simulate` with (repeatable)",
    )
    parser.add_argument("--json", type=Path, help="also write the numbers here")
    args = parser.parse_args()

    import jibsway
    from jibsway.engine import simulate
    from jibsway.output import csv_text
    from jibsway.scenario import load
    from jibsway.trajectory import csv_bytes

    scenario = load("paper/fig2")
    result = simulate(scenario.system, scenario.options)
    columns, table = result.columns(), result.table()
    new = csv_bytes(columns, table)
    old = csv_text(columns, table).encode()
    for text in (new, old):
        back = np.loadtxt(io.BytesIO(text), delimiter=",", skiprows=1, ndmin=2)
        assert same_bits(back, table), "a writer lost bits"
    rows = {
        "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, "
        f"{platform.system()} {platform.release()}",
        "python": platform.python_version(),
        "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
        "load_average": os.getloadavg()[0],
        "table": list(table.shape),
        "bytes_new": len(new),
        "bytes_old": len(old),
    }
    rows["pyarrow_wall_s"], rows["pyarrow_cpu_s"] = median_times(
        lambda: csv_bytes(columns, table), args.repeats
    )
    rows["printf_wall_s"], rows["printf_cpu_s"] = median_times(
        lambda: csv_text(columns, table), args.repeats
    )
    rows["simulate"] = {
        "this tree": simulate_write(Path(jibsway.__file__).parents[1], args.repeats)
    }
    for src in args.src:
        rows["simulate"][str(src)] = simulate_write(src.resolve(), args.repeats)
    print(json.dumps(rows, indent=1))
    print(
        f"\ntrajectory.csv of paper/fig2 ({table.shape[0]:,} rows x {table.shape[1]} columns), "
        f"medians of {args.repeats}:\n"
    )
    print("| writer | wall [s] | CPU [s] | file [MB] |")
    print("|---|---|---|---|")
    print(
        f"| pyarrow, shortest digits | {rows['pyarrow_wall_s']:.3f} | "
        f"{rows['pyarrow_cpu_s']:.3f} | {len(new) / 1e6:.1f} |"
    )
    print(
        f"| %.17g in Python | {rows['printf_wall_s']:.3f} | {rows['printf_cpu_s']:.3f} | "
        f"{len(old) / 1e6:.1f} |"
    )
    print("\n| `jibsway simulate paper/fig2 --no-view` | run [s] | write [s] | process [s] |")
    print("|---|---|---|---|")
    for name, r in rows["simulate"].items():
        print(f"| {name} | {r['run']:.3f} | {r['write']:.2f} | {r['process']:.1f} |")
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1) + "\n")


if __name__ == "__main__":
    main()
