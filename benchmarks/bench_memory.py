"""Memory of ``jibsway simulate``: the measured peak against the estimate that caps it.

Run from the repository root::

    python benchmarks/bench_memory.py            # 60, 300, 900 and 1800 s at dt = 1 ms
    python benchmarks/bench_memory.py --quick    # 60 and 300 s

What is measured, each in a fresh process (median over ``--repeats``):

1. The peak resident memory a ``simulate`` run kept whole adds (Linux ``VmHWM`` after
   resetting it through ``/proc/self/clear_refs``, minus the resident memory before the
   run; kernels loaded first), against :func:`jibsway.engine.memory.run_bytes`
   (``files=True``), the estimate the command refuses with.  The estimate must bound the
   peak.  (Runs this long stream; the child keeps them whole, and
   ``tests/test_stream.py`` checks the streamed estimate; ``bench_stream.py`` compares.)
2. The usual way of writing the CSV, the whole table formatted in one ``tolist()`` and one
   join (what ``csv_text`` did before this change), against the block-wise ``csv_text``:
   the peak memory and wall time of turning the same trajectory into text.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

RUN = r"""
import json, sys, time
from pathlib import Path
from jibsway.cli import main
from jibsway.engine.memory import run_bytes
from jibsway.scenario import load

def status(key):
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(key + ":"):
            return int(line.split()[1]) * 1024

scen, out, duration = sys.argv[1], sys.argv[2], sys.argv[3]
streamed = len(sys.argv) > 4 and sys.argv[4] == "streamed"
if not streamed:  # the run kept whole, however long (what this benchmark measured first)
    import jibsway.trajectory as tj
    tj.LONG_RUN_SAMPLES = 10**12
args = ["simulate", scen, "--out", out, "-q", "--no-view", "--set", f"duration={duration}"]
# the warm-up loads no pyarrow before a streamed run: its peak includes the Parquet library,
# as engine.memory.STREAM_FIXED_BYTES counts it (a CSV file is written by pyarrow too)
warm = ["--format", "mat"] if streamed else []
assert main(args[:-1] + ["duration=0.1", *warm]) == 0
Path("/proc/self/clear_refs").write_text("5")
base = status("VmRSS")
t = time.perf_counter()
assert main(args) == 0
wall = time.perf_counter() - t
sc = load(scen, [f"duration={duration}"])
kept = min(sc.options.n_steps + 1, 30_000)  # the preview (jibsway.trajectory.PREVIEW_ROWS)
print(json.dumps({"peak": status("VmHWM") - base, "wall": wall,
                  "estimate": run_bytes(sc.system, sc.options, files=True, streamed=streamed,
                                        kept_rows=kept if streamed else 0)}))
"""

CSV = r"""
import json, sys, time
from pathlib import Path
import numpy as np
from jibsway.output import csv_text

def status(key):
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(key + ":"):
            return int(line.split()[1]) * 1024

def one_shot(columns, table):  # the usual way: one tolist() and one join of every row
    fmt = ",".join(["%.17g"] * table.shape[1])
    return "\n".join([",".join(columns), *(fmt % tuple(r) for r in table.tolist())]) + "\n"

rows, how = int(sys.argv[1]), sys.argv[2]
table = np.random.default_rng(0).standard_normal((rows, 14))
cols = [f"c{i}" for i in range(14)]
Path("/proc/self/clear_refs").write_text("5")
base = status("VmRSS")
t = time.perf_counter()
text = (csv_text if how == "blocks" else one_shot)(cols, table)
wall = time.perf_counter() - t
print(json.dumps({"peak": status("VmHWM") - base, "wall": wall, "bytes": len(text)}))
"""


def _child(code: str, *args: str) -> dict[str, float]:
    proc = subprocess.run(
        [sys.executable, "-c", code, *args], capture_output=True, text=True, check=True
    )
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--json", type=Path)
    opts = parser.parse_args()
    durations = [60.0, 300.0] if opts.quick else [60.0, 300.0, 900.0, 1800.0]
    results: dict[str, list[dict[str, float]]] = {"simulate": [], "csv": []}
    with tempfile.TemporaryDirectory() as tmp:
        scen = Path(tmp) / "s.toml"
        scen.write_text("")
        print("simulate, dt = 1 ms, PD: peak added resident memory vs the estimate")
        head = ("duration", "samples", "peak MiB", "estimate MiB", "ratio")
        print("{:>10} {:>10} {:>10} {:>13} {:>6}".format(*head))
        for d in durations:
            out = str(Path(tmp) / "o")
            runs = [_child(RUN, str(scen), out, str(d)) for _ in range(opts.repeats)]
            peak = statistics.median(r["peak"] for r in runs)
            est = runs[0]["estimate"]
            results["simulate"].append({"duration": d, "peak": peak, "estimate": est})
            print(f"{d:>10.0f} {int(d * 1000) + 1:>10,} {peak / 2**20:>10.0f} "
                  f"{est / 2**20:>13.0f} {est / peak:>6.2f}")  # fmt: skip
        print("\nCSV text of a (rows x 14) table: one-shot join vs blocks (csv_text)")
        head = ("rows", "one-shot MiB", "blocks MiB", "one-shot s", "blocks s")
        print("{:>10} {:>13} {:>11} {:>11} {:>9}".format(*head))
        for rows in (300_000, 1_800_000):
            got = {}
            for how in ("one-shot", "blocks"):
                runs = [_child(CSV, str(rows), how) for _ in range(opts.repeats)]
                got[how] = (
                    statistics.median(r["peak"] for r in runs),
                    statistics.median(r["wall"] for r in runs),
                )
            results["csv"].append({"rows": rows, **{k: list(v) for k, v in got.items()}})
            (p1, w1), (p2, w2) = got["one-shot"], got["blocks"]
            print(f"{rows:>10,} {p1 / 2**20:>13.0f} {p2 / 2**20:>11.0f} {w1:>11.2f} {w2:>9.2f}")
    if opts.json:
        opts.json.write_text(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
