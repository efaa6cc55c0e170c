"""Benchmark of ``jibsway identify`` on the shipped example.

The task: fit the Coulomb friction of the three drives and the payload mass to
``examples/identify/record.csv`` (8 s at 100 Hz, noise 2e-4 on the positions and angles).
The target is to recover them within 5 % and within 3 standard errors in under 60 s.

Measured in the same process, as medians over repeats (wall and CPU time, since the machine
is shared):

- ``fit``: the command's fit as shipped (4 starts, growing horizon, the Jacobian's runs in
  one batch over 2 threads);
- one start of it, against the usual way of the same fit: ``least_squares`` with scipy's
  own serial finite differences (``jac="2-point"``) over the same residuals and horizon
  stages.

Run ``python benchmarks/bench_identify.py`` (``--quick``: one repeat; ``--json PATH``).
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

from jibsway.identify.fit import _Problem, fit
from jibsway.identify.spec import load_spec

ROOT = Path(__file__).resolve().parents[1]
SPEC = ROOT / "examples" / "identify" / "friction_mass.toml"
TRUTH = {"friction.alpha.f1": 2.5, "friction.x.f1": 3.2, "friction.l.f1": 1.6, "plant.m": 1.3}


def timed(fn):  # type: ignore[no-untyped-def]
    w, c = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.perf_counter() - w, time.process_time() - c


def scipy_fd(spec):  # type: ignore[no-untyped-def]
    """One start fitted with scipy's own finite differences (serial residual calls)."""
    problem = _Problem(spec, 1)
    low = np.array([p.low for p in spec.parameters])
    high = np.array([p.high for p in spec.parameters])
    x = np.array([p.start for p in spec.parameters])
    try:
        for share in spec.horizons:
            problem.set_horizon(share)
            res = least_squares(
                problem,
                x,
                jac="2-point",
                bounds=(low, high),
                method="trf",
                x_scale="jac",
                max_nfev=spec.max_nfev,
            )
            x = res.x
    finally:
        problem.close()
    return x, res.cost, problem.runs


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    repeats = 1 if args.quick else 3
    spec = load_spec(SPEC)
    one = replace(spec, starts=1)
    fit(one, workers=2)  # warm: kernels loaded, first-call overheads paid
    rows = {}
    for name, job in (
        ("fit, 4 starts, batched Jacobian on 2 threads", lambda: fit(spec, workers=2)),
        ("fit, 1 start, batched Jacobian on 2 threads", lambda: fit(one, workers=2)),
        ("1 start, scipy 2-point finite differences, serial", lambda: scipy_fd(one)),
    ):
        walls, cpus = [], []
        for _ in range(repeats):
            out, wall, cpu = timed(job)
            walls.append(wall)
            cpus.append(cpu)
        rows[name] = {"wall_s": statistics.median(walls), "cpu_s": statistics.median(cpus)}
        if isinstance(out, tuple):
            x, cost, runs = out
            rows[name].update(
                cost=float(cost), runs=runs, values=dict(zip(spec.keys, x.tolist(), strict=True))
            )
        else:
            rows[name].update(cost=out.cost, runs=out.runs, values=out.values)
            rows[name]["stderr"] = {e.key: e.stderr for e in out.estimates}
            rows[name]["within_5_percent_and_3_stderr"] = all(
                abs(e.value - TRUTH[e.key]) <= min(0.05 * TRUTH[e.key], 3 * e.stderr)
                for e in out.estimates
            )
    for name, r in rows.items():
        print(
            f"{name}: wall {r['wall_s']:.2f} s, CPU {r['cpu_s']:.2f} s, {r['runs']} runs, "
            f"cost {r['cost']:.6g}"
        )
        for k, v in r["values"].items():
            se = r.get("stderr", {}).get(k)
            print(
                f"    {k} = {v:.6g}"
                + (f" +- {se:.3g}" if se is not None else "")
                + f" (true {TRUTH[k]:g})"
            )
    if args.json:
        args.json.write_text(json.dumps(rows, indent=2))


if __name__ == "__main__":
    main()
