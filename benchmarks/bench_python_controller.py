"""Benchmark of your own controllers: ``kind = "python"`` and ``kind = "numba"``.

Run from the repository root::

    python benchmarks/bench_python_controller.py            # 5 repeats (under a minute)
    python benchmarks/bench_python_controller.py --quick    # 2 repeats
    python benchmarks/bench_python_controller.py --json out.json

Measured in one process, after a warm-up run of each (which loads or compiles the
kernels), medians over repeats, wall time with ``time.perf_counter``, on the paper's fig2
task (15 s, dt = 1 ms, friction), sampled every ``control_dt`` = 1 ms (15,001 controller
calls per run):

1. the built-in ``pd``, compiled, sampled: the usual way, and the reference;
2. ``python``, a class that returns a constant: the per-call cost of the host path itself
   (the ``step`` call as ``result.host`` times it, and the run's wall time minus the
   built-in run's, per call);
3. ``python``, a PD law with an integral state written in Python (the law of
   ``tests/test_python_controller.py``);
4. ``numba``, the same law as an ``@njit`` function compiled into the loop, against the
   built-in ``pd`` (its trajectory is the Python law's, bit for bit: checked here too).
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import sys
import tempfile
import textwrap
import time
from pathlib import Path
from typing import Any

import numpy as np

LAW = textwrap.dedent(
    """
    import numba


    def pi_law(t, y, ref, p, s, u):
        e_x = ref[1] - y[1]
        s[0] = s[0] + p[6] * e_x
        u[0] = p[0] * (ref[0] - y[0]) + p[1] * (ref[3] - y[5])
        u[1] = p[2] * e_x + p[3] * (ref[4] - y[6]) + s[0]
        u[2] = -9.8 + p[4] * (ref[2] - y[2]) + p[5] * (ref[5] - y[7])


    pi_njit = numba.njit(pi_law)


    class PIPython:
        def __init__(self, p, s0):
            self.p, self.s0 = list(p), list(s0)

        def reset(self, run):
            self.s = list(self.s0)

        def step(self, t, y, ref):
            u = [0.0, 0.0, 0.0]
            pi_law(t, y, ref, self.p, self.s, u)
            return u


    class Hold:
        def reset(self, run):
            pass

        def step(self, t, y, ref):
            return (0.0, 0.0, -9.8)
    """
)
GAINS = [8.0, 4.0, 20.0, 6.0, 30.0, 8.0, 0.01]
SAMPLED = {"mode": "sampled", "control_dt": 0.001}


def timed(fn: Any, repeats: int) -> tuple[list[float], Any]:
    fn()  # warm-up: kernels loaded or compiled
    walls, last = [], None
    for _ in range(repeats):
        began = time.perf_counter()
        last = fn()
        walls.append(time.perf_counter() - began)
    return walls, last


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="2 repeats instead of 5")
    parser.add_argument("--json", type=Path, help="also write the numbers here")
    args = parser.parse_args()
    repeats = 2 if args.quick else 5

    import jibsway

    folder = Path(tempfile.mkdtemp(prefix="tc-bench-py-"))
    (folder / "law.py").write_text(LAW)
    sys.path.insert(0, str(folder))
    import law  # type: ignore[import-not-found]

    base = jibsway.load("paper/fig2", overrides=SAMPLED)
    numba_sc = jibsway.load(
        "paper/fig2",
        overrides={
            **SAMPLED,
            "controller": {
                "kind": "numba",
                "entry": f"{folder / 'law.py'}:pi_njit",
                "params": GAINS,
                "state": [0.0],
            },
        },
    )
    n_calls = round(15.0 / 0.001) + 1

    pd_walls, pd_run = timed(lambda: jibsway.simulate(base), repeats)
    hold_walls, hold_run = timed(lambda: jibsway.simulate(base, controller=law.Hold()), repeats)
    law_walls, law_run = timed(
        lambda: jibsway.simulate(base, controller=law.PIPython(GAINS, [0.0])), repeats
    )
    nb_walls, nb_run = timed(lambda: jibsway.simulate(numba_sc), repeats)
    same = bool(np.array_equal(nb_run.x, law_run.x) and np.array_equal(nb_run.u, law_run.u))

    pd_ms = 1e3 * statistics.median(pd_walls)
    out = {
        "python": sys.version.split()[0],
        "machine": platform.machine(),
        "repeats": repeats,
        "calls_per_run": n_calls,
        "pd_builtin_ms": pd_ms,
        "python_const_ms": 1e3 * statistics.median(hold_walls),
        "python_const_step_us_median": 1e3 * hold_run.host["step_ms_median"],
        "python_const_overhead_us_per_call": 1e6
        * (statistics.median(hold_walls) - statistics.median(pd_walls))
        / n_calls,
        "python_law_ms": 1e3 * statistics.median(law_walls),
        "python_law_step_us_median": 1e3 * law_run.host["step_ms_median"],
        "python_law_overhead_us_per_call": 1e6
        * (statistics.median(law_walls) - statistics.median(pd_walls))
        / n_calls,
        "numba_law_ms": 1e3 * statistics.median(nb_walls),
        "numba_over_pd": statistics.median(nb_walls) / statistics.median(pd_walls),
        "numba_equals_python_law": same,
        "statuses": [r.status.value for r in (pd_run, hold_run, law_run, nb_run)],
    }
    rows = [
        ("built-in pd, compiled, sampled 1 ms (15 s)", f"{pd_ms:.1f} ms"),
        (
            "python, constant: run / step call / extra per call",
            f"{out['python_const_ms']:.1f} ms / {out['python_const_step_us_median']:.2f} us / "
            f"{out['python_const_overhead_us_per_call']:.2f} us",
        ),
        (
            "python, PI law: run / step call / extra per call",
            f"{out['python_law_ms']:.1f} ms / {out['python_law_step_us_median']:.2f} us / "
            f"{out['python_law_overhead_us_per_call']:.2f} us",
        ),
        (
            "numba, the same PI law, compiled into the loop",
            f"{out['numba_law_ms']:.1f} ms ({out['numba_over_pd']:.2f} x pd); "
            f"equals the python law bit for bit: {same}",
        ),
    ]
    print(f"fig2, {n_calls} controller calls per run, medians of {repeats} repeats")
    for what, value in rows:
        print(f"  {what:<55} {value}")
    if args.json:
        args.json.write_text(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
