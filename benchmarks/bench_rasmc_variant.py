"""Benchmark: what the consistent RASMC variant costs against the published law.

Run from the repository root::

    python benchmarks/bench_rasmc_variant.py            # 15 repeats each
    python benchmarks/bench_rasmc_variant.py --quick    # 3 repeats, for smoke testing
    python benchmarks/bench_rasmc_variant.py --json out.json

Measured in the same process, as medians of wall time (``time.perf_counter``), after a
warm-up call that compiles or loads the compile cache:

1. ``simulate`` of fig2 (15 s at dt = 1 ms, continuous RK4) with ``controller.variant``
   ``"published"`` (the usual way: the law as printed) and ``"consistent"``.  The variant
   also needs the Christoffel matrix ``C`` (for ``Mdot = C + C^T``) and three more
   pseudo-inverse products per evaluation.
2. One controller evaluation through ``Controller.evaluate`` (Python entry, includes the
   call overhead) at a fixed state, for both.
3. A fresh ``jibsway reproduce`` process (compile cache warm), which now also runs the
   variant on fig2/fig6/fig7 and two 40 s runs.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from jibsway.engine import simulate
from jibsway.reproduce import scenario_dir
from jibsway.scenario import load


def median_time(fn: Callable[[], Any], repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--json", type=Path)
    parser.add_argument("--no-reproduce", action="store_true", help="skip the process timing")
    args = parser.parse_args()
    repeats = 3 if args.quick else 15
    out: dict[str, Any] = {"repeats": repeats}
    y = np.array([0.5, 0.6, 0.8, 0.05, -0.03, 0.1, 0.05, 0.02, 0.1, -0.1])
    ref = np.array([0.52, 0.61, 0.81, 0.1, 0.05, 0.0, 0.1, 0.0, 0.0])
    n = 2000
    for variant in ("published", "consistent"):
        sc = load(scenario_dir() / "fig2.toml", [f'controller.variant="{variant}"'])
        simulate(sc.system, sc.options)  # warm-up
        run = median_time(lambda sc=sc: simulate(sc.system, sc.options), repeats)
        ctrl = sc.controller
        z = ctrl.init()
        ctrl.evaluate(0.0, y, ref, z)

        def evaluations(c: Any = ctrl, z: np.ndarray = z) -> None:
            for _ in range(n):
                c.evaluate(0.0, y, ref, z)

        per = median_time(evaluations, 5) / n
        out[variant] = {"fig2_run_s": run, "evaluate_s": per}
        print(f"{variant:>10}: fig2 15 s run {1e3 * run:7.1f} ms; evaluate() {1e6 * per:6.1f} us")
    ratio = out["consistent"]["fig2_run_s"] / out["published"]["fig2_run_s"]
    out["run_ratio"] = ratio
    print(f"consistent / published, per run: {ratio:.2f}x")
    if not args.no_reproduce:
        reps = 1 if args.quick else 3
        with tempfile.TemporaryDirectory() as tmp:
            cmd = [sys.executable, "-m", "jibsway.cli", "reproduce", "-q", "--out"]

            count = iter(range(1000))

            def one() -> None:
                subprocess.run([*cmd, f"{tmp}/rep{next(count)}"], check=True)

            wall = median_time(one, reps)
        out["reproduce_process_s"] = wall
        print(f"fresh `jibsway reproduce` process (n = {reps}): {wall:.2f} s")
    if args.json:
        args.json.write_text(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
