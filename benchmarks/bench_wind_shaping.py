"""Benchmark of the input shapers and the turbulent wind.

Run from the repository root::

    python benchmarks/bench_wind_shaping.py            # full run (about half a minute)
    python benchmarks/bench_wind_shaping.py --quick    # fewer repeats
    python benchmarks/bench_wind_shaping.py --json out.json

What is measured (medians over repeats, wall time, after a warm-up call):

1. ``simulate`` of fig2 with pd (15 s at 1 ms): unshaped, and with each shaper (the shaped
   reference sums two or three shifted evaluations of the cycloids per stage).
2. The same run with no wind, with the force-based wind (``effects/wind.toml``) and with
   the turbulent wind and drag (``effects/turbulence.toml``).
3. Building the turbulent wind's table for a 15 s run (a 10-minute Kaimal record at
   20 Hz: FFT synthesis and a periodic cubic spline), against the usual way of evaluating
   such a record: the same Fourier series summed as sinusoids (Shinozuka's superposition)
   at the run's evaluation times (the 30,001 step and half-step times of RK4 at 1 ms),
   in numpy, in blocks.  Both give the same wind at the knots.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SCEN = ROOT / "src" / "jibsway" / "scenarios"


def median_ms(fn: Callable[[], Any], repeats: int) -> dict[str, float]:
    fn()  # warm-up: compile or load the cache
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return {"median_ms": 1e3 * statistics.median(times), "n": repeats}


def runner(path: Path, *sets: str) -> Callable[[], Any]:
    from jibsway.engine import simulate
    from jibsway.scenario import load

    sc = load(path, ['controller.kind="pd"', *sets])

    def run() -> Any:
        result = simulate(sc.system, sc.options)
        assert result.ok
        return result

    return run


def sum_of_sinusoids(repeats: int) -> tuple[dict[str, float], float]:
    """The usual way: the record's Fourier series summed directly at the stage times."""
    from jibsway.model.turbulence import record_grid, spectra, synthesize
    from jibsway.scenario import load

    wind = load(SCEN / "effects" / "turbulence.toml").system.wind
    n, dt = record_grid(15.0, wind.f_max)
    comps = spectra(wind.speed, wind.sigma, wind.length_scale)
    rng = np.random.default_rng(wind.seed)
    draws = rng.standard_normal((3, 2, n // 2 - 1))
    f = np.arange(1, n // 2) / (n * dt)
    amps = [np.sqrt(c.psd(f) / (n * dt)) for c in comps]
    times = np.arange(0, 30001) * 0.5e-3

    def evaluate() -> np.ndarray:
        out = np.zeros((times.size, 3))
        for lo in range(0, times.size, 2000):
            arg = 2 * np.pi * np.outer(times[lo : lo + 2000], f)
            cos, sin = np.cos(arg), np.sin(arg)
            for c in range(3):
                out[lo : lo + 2000, c] = cos @ (amps[c] * draws[c, 0]) + sin @ (
                    amps[c] * draws[c, 1]
                )
        return out

    ref = synthesize(comps, n, dt, wind.seed)
    check = evaluate()
    agree = float(np.abs(check[::100] - ref[: check[::100].shape[0]]).max())
    return median_ms(evaluate, repeats), agree


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    reps = 5 if args.quick else 30
    fig2 = SCEN / "paper" / "fig2.toml"
    out: dict[str, Any] = {
        "python": sys.version.split()[0],
        "machine": platform.machine(),
        "numpy": np.__version__,
    }
    out["fig2 pd unshaped"] = median_ms(runner(fig2), reps)
    for kind in ("zv", "zvd", "ei"):
        out[f"fig2 pd {kind}"] = median_ms(runner(fig2, f'reference.shaper="{kind}"'), reps)
    out["fig2 pd, force wind"] = median_ms(runner(SCEN / "effects" / "wind.toml"), reps)
    out["fig2 pd, turbulent wind"] = median_ms(runner(SCEN / "effects" / "turbulence.toml"), reps)

    from jibsway.scenario import load

    wind = load(SCEN / "effects" / "turbulence.toml").system.wind
    out["turbulent table, FFT + spline (10 min record)"] = median_ms(lambda: wind.table(15.0), reps)
    usual, agree = sum_of_sinusoids(max(3, reps // 6))
    out["the same series as a sum of sinusoids at 30,001 times"] = usual
    out["largest difference at the knots [m/s]"] = agree
    for key, value in out.items():
        shown = (
            f"{value['median_ms']:.2f} ms (n = {value['n']})" if isinstance(value, dict) else value
        )
        print(f"{key:55s} {shown}")
    if args.json:
        args.json.write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
