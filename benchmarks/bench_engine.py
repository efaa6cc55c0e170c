"""Benchmark of jibsway's compiled RK4 engine against a plain numpy + scipy baseline.

Run from the repository root::

    python benchmarks/bench_engine.py            # full run (about a minute or two)
    python benchmarks/bench_engine.py --quick    # fewer repeats, for smoke testing
    python benchmarks/bench_engine.py --json out.json

What is measured (all medians over repeats, wall time with ``time.perf_counter``):

1. ``jibsway.engine.simulate`` of the default system (the paper's positioning task,
   default friction, PD controller): 15 s at dt = 1 ms, continuous mode and sampled mode
   (control_dt = 10 ms), after a warm-up call that compiles or loads the compile cache.
2. The usual way the same model is written: a plain-numpy right-hand side (M(q) and
   h(q, qd) = C(q, qd) qd + G(q) lambdified once from ``jibsway.model.derive.derive()``,
   ``np.linalg.solve`` per call) integrated by ``scipy.integrate.solve_ivp`` (RK45,
   rtol = 1e-6, atol = 1e-9) over the same 15 s closed loop: plant + friction + PD +
   cycloidal reference.  Its final state is compared with jibsway's.
3. The ratio baseline / jibsway.
4. A fresh ``jibsway simulate examples/quickstart.toml`` process, compile cache warm.
5. The engine's cost per RK4 stage.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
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
QUICKSTART = ROOT / "examples" / "quickstart.toml"

DURATION = 15.0
DT = 1e-3
CONTROL_DT = 0.01
RTOL = 1e-6
ATOL = 1e-9


# --------------------------------------------------------------------------------------
# timing helpers


def time_repeats(fn: Callable[[], Any], repeats: int) -> list[float]:
    """Wall times [s] of ``repeats`` calls of ``fn``."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return times


def summary(times: list[float]) -> dict[str, Any]:
    """Median, min, max [s] and the number of repeats."""
    return {
        "median_s": statistics.median(times),
        "min_s": min(times),
        "max_s": max(times),
        "n": len(times),
    }


# --------------------------------------------------------------------------------------
# 1. jibsway's compiled engine


def bench_rasmc(repeats: int) -> dict[str, Any]:
    """The paper's RASMC (17 adaptive states, five linear solves per evaluation), fig2 task."""
    from jibsway.controllers import RASMC
    from jibsway.engine import CraneSystem, SimulationOptions, simulate

    system = CraneSystem(controller=RASMC())
    options = SimulationOptions(duration=DURATION, dt=DT)
    if not simulate(system, options).ok:  # warm-up
        raise RuntimeError("rasmc run failed")
    return summary(time_repeats(lambda: simulate(system, options), repeats))


def bench_reproduce(repeats: int) -> dict[str, Any]:
    """A fresh `jibsway reproduce` process (21 runs, report, figures), cache warm."""
    exe = str(Path(sys.executable).parent / "jibsway")
    with tempfile.TemporaryDirectory() as tmp:
        subprocess.run([exe, "reproduce", "--out", f"{tmp}/warm", "-q"], check=True)
        times = []
        for i in range(repeats):
            t0 = time.perf_counter()
            subprocess.run([exe, "reproduce", "--out", f"{tmp}/r{i}", "-q"], check=True)
            times.append(time.perf_counter() - t0)
    return summary(times)


def bench_jibsway(repeats: int) -> tuple[dict[str, Any], dict[str, Any], Any]:
    """Continuous and sampled runs of the default system; also the continuous result."""
    from jibsway.engine import CraneSystem, SimulationOptions, simulate

    system = CraneSystem()
    continuous = SimulationOptions(duration=DURATION, dt=DT)
    sampled = SimulationOptions(duration=DURATION, dt=DT, mode="sampled", control_dt=CONTROL_DT)

    t0 = time.perf_counter()
    result = simulate(system, continuous)  # warm-up: compiles or loads the compile cache
    warmup_s = time.perf_counter() - t0
    if not result.ok:
        raise RuntimeError(f"jibsway run failed: {result.message}")
    if abs(result.t[-1] - DURATION) > 1e-9:
        raise RuntimeError(f"jibsway run ended at t = {result.t[-1]}")
    simulate(system, sampled)

    cont = summary(time_repeats(lambda: simulate(system, continuous), repeats))
    cont["warmup_s"] = warmup_s
    samp = summary(time_repeats(lambda: simulate(system, sampled), repeats))
    return cont, samp, result


# --------------------------------------------------------------------------------------
# 2. the plain numpy + scipy baseline, written the way such a model usually is

# plant (Table 1)
M_PAYLOAD, M_TROLLEY, J0, G = 1.0, 3.6, 6.8, 9.8
PARAMS = (M_PAYLOAD, M_TROLLEY, J0, G)
# friction (9) per axis (alpha, x, l)
F1 = np.array([2.0, 4.0, 2.0])
F2 = np.array([0.5, 0.5, 0.5])
EPS = np.array([0.01, 0.01, 0.01])
# cycloidal reference (7), t_d = 5 s
TD = 5.0
Q_START = np.array([math.radians(15.0), 0.3, 0.5])
Q_END = np.array([math.radians(45.0), 0.8, 1.0])
# PD gains and the nominal model of the gravity compensation
KP = np.array([40.0, 40.0, 40.0])
KD = np.array([30.0, 20.0, 10.0])
M_HAT, G_HAT = 1.0, 9.8


def lambdify_model() -> tuple[Callable[..., Any], Callable[..., Any]]:
    """``M(q, qd, params)`` and ``h(q, qd, params)`` as numpy functions, from the derivation."""
    import sympy as sp

    from jibsway.model.derive import derive

    d = derive()
    args = (d["q"], d["qd"], d["params"])
    M_fn = sp.lambdify(args, d["M"], modules="numpy", cse=True)
    h_fn = sp.lambdify(args, d["h"], modules="numpy", cse=True)
    return M_fn, h_fn


def make_rhs(M_fn: Callable[..., Any], h_fn: Callable[..., Any]) -> Callable[..., np.ndarray]:
    """Closed-loop right-hand side ``f(t, X)`` with ``X = [q (5), qd (5)]``."""

    def reference(t: float) -> tuple[np.ndarray, np.ndarray]:
        if t >= TD:
            return Q_END.copy(), np.zeros(3)
        w = 2.0 * np.pi * t / TD
        dq = Q_END - Q_START
        r = dq * (t / TD - np.sin(w) / (2.0 * np.pi)) + Q_START
        rd = dq * (1.0 - np.cos(w)) / TD
        return r, rd

    def rhs(t: float, X: np.ndarray) -> np.ndarray:
        q = X[:5]
        qd = X[5:]
        r, rd = reference(t)
        u = -KP * (q[:3] - r) - KD * (qd[:3] - rd)
        u[2] -= M_HAT * G_HAT * np.cos(q[3]) * np.cos(q[4])
        fric = F1 * np.tanh(qd[:3] / EPS) + F2 * np.abs(qd[:3]) * qd[:3]
        tau = np.zeros(5)
        tau[:3] = u - fric
        M = np.asarray(M_fn(q, qd, PARAMS), dtype=float)
        h = np.asarray(h_fn(q, qd, PARAMS), dtype=float).ravel()
        qdd = np.linalg.solve(M, tau - h)
        return np.concatenate([qd, qdd])

    return rhs


def run_baseline(rhs: Callable[..., np.ndarray], dense: bool = False) -> Any:
    """One 15 s closed-loop run with solve_ivp RK45 (``dense``: also its interpolant)."""
    from scipy.integrate import solve_ivp

    x0 = np.zeros(10)
    x0[:3] = Q_START
    sol = solve_ivp(
        rhs, (0.0, DURATION), x0, method="RK45", rtol=RTOL, atol=ATOL, dense_output=dense
    )
    if not sol.success:
        raise RuntimeError(f"solve_ivp failed: {sol.message}")
    return sol


def bench_baseline(repeats: int) -> tuple[dict[str, Any], np.ndarray, Any]:
    """Median wall time of the baseline; its final state at t = 15 s and a dense solution."""
    t0 = time.perf_counter()
    M_fn, h_fn = lambdify_model()
    setup_s = time.perf_counter() - t0
    rhs = make_rhs(M_fn, h_fn)
    # untimed warm-up, with dense output for the trajectory check (the first call of the
    # lambdified functions and of solve_ivp is markedly slower than the following ones)
    traj = run_baseline(rhs, dense=True).sol
    sols = []
    times = time_repeats(lambda: sols.append(run_baseline(rhs)), repeats)
    sol = sols[-1]
    if abs(sol.t[-1] - DURATION) > 1e-12:
        raise RuntimeError(f"baseline ended at t = {sol.t[-1]}")
    out = summary(times)
    out.update(
        setup_s=setup_s,
        nfev=int(sol.nfev),
        steps=len(sol.t) - 1,
        rhs_us=statistics.median(times) / sol.nfev * 1e6,
    )
    return out, sol.y[:, -1].copy(), traj


# --------------------------------------------------------------------------------------
# 4. a fresh `jibsway simulate` process


def bench_cli(repeats: int) -> dict[str, Any]:
    """Wall time of ``jibsway simulate quickstart.toml -q`` with the compile cache warm."""
    exe = Path(sys.executable).parent / "jibsway"
    if not exe.exists():
        raise FileNotFoundError(f"console script not found: {exe}")
    times = []
    with tempfile.TemporaryDirectory(prefix="jibsway-bench-") as tmp:
        for i in range(repeats + 1):  # the first run warms the cache and the OS file cache
            out = Path(tmp) / f"run{i}"
            cmd = [str(exe), "simulate", str(QUICKSTART), "--out", str(out), "-q"]
            t0 = time.perf_counter()
            subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
            if i > 0:
                times.append(time.perf_counter() - t0)
    return summary(times)


# --------------------------------------------------------------------------------------
# report


def fmt_time(s: float) -> str:
    """Seconds as a short string with a unit."""
    if s < 1e-3:
        return f"{s * 1e6:6.1f} us"
    if s < 1.0:
        return f"{s * 1e3:6.1f} ms"
    return f"{s:6.2f} s "


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark, print the table, optionally write JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="few repeats (smoke test)")
    parser.add_argument("--json", metavar="PATH", help="also write the numbers as JSON")
    args = parser.parse_args(argv)

    n_engine, n_base, n_cli = (3, 1, 1) if args.quick else (30, 10, 10)

    import numba
    import scipy
    import sympy

    import jibsway

    load_start = os.getloadavg()[0]
    print("jibsway engine ...", file=sys.stderr, flush=True)
    cont, samp, res_tc = bench_jibsway(n_engine)
    print("numpy + solve_ivp baseline ...", file=sys.stderr, flush=True)
    base, x_base, traj = bench_baseline(n_base)
    print("jibsway simulate (fresh process) ...", file=sys.stderr, flush=True)
    cli = bench_cli(n_cli)
    print("rasmc run and jibsway reproduce ...", file=sys.stderr, flush=True)
    rasmc = bench_rasmc(n_engine)
    repro = bench_reproduce(1 if args.quick else 3)

    load_end = os.getloadavg()[0]
    x_tc = res_tc.x[-1]
    diff = float(np.max(np.abs(x_base - x_tc)))
    grid = slice(None, None, 10)  # every 10 ms over the whole run
    diff_traj = float(np.max(np.abs(traj(res_tc.t[grid]).T - res_tc.x[grid])))
    ratio = base["median_s"] / cont["median_s"]
    ratio_sampled = base["median_s"] / samp["median_s"]
    n_stages = round(DURATION / DT) * 4
    stage_ns = cont["median_s"] / n_stages * 1e9

    py = platform.python_version()
    rows = [
        ("continuous RK4, 15 s @ 1 ms", fmt_time(cont["median_s"]), f"(n={cont['n']})"),
        (
            "sampled RK4, 15 s @ 1 ms, 10 ms ctrl",
            fmt_time(samp["median_s"]),
            f"(n={samp['n']})",
        ),
        (
            f"numpy + solve_ivp RK45 rtol {RTOL:g} atol {ATOL:g}",
            fmt_time(base["median_s"]),
            f"(n={base['n']}, {base['nfev']} RHS calls, {base['rhs_us']:.0f} us each)",
        ),
        ("ratio baseline / continuous", f"{ratio:7.0f}x", ""),
        ("ratio baseline / sampled", f"{ratio_sampled:7.0f}x", ""),
        (
            "max |x_final baseline - jibsway|",
            f"{diff:9.1e}",
            "(10 states at t = 15 s)",
        ),
        (
            "max |x(t) baseline - jibsway|",
            f"{diff_traj:9.1e}",
            "(10 states, every 10 ms over 0..15 s)",
        ),
        (
            "`jibsway simulate quickstart -q`",
            fmt_time(cli["median_s"]),
            f"(n={cli['n']}, fresh process, cache warm)",
        ),
        ("per RK4 stage (continuous)", f"{stage_ns:6.0f} ns", f"({n_stages} stages)"),
        ("RASMC, continuous RK4, 15 s @ 1 ms", fmt_time(rasmc["median_s"]), f"(n={rasmc['n']})"),
        (
            "`jibsway reproduce` (fresh process)",
            fmt_time(repro["median_s"]),
            f"(n={repro['n']}, cache warm)",
        ),
    ]
    print(
        f"jibsway benchmark (this machine: {os.cpu_count()} cores, python {py}, "
        f"numba {numba.__version__}, numpy {np.__version__}, scipy {scipy.__version__}; "
        f"1-min load {load_start:.2f} -> {load_end:.2f})"
    )
    width = max(len(r[0]) for r in rows)
    for label, value, note in rows:
        middle = "      " if label.startswith(("ratio", "max")) else "median"
        print(f"{label:<{width}}  {middle} {value}   {note}".rstrip())
    print(
        f"(engine warm-up call {fmt_time(cont['warmup_s']).strip()}; "
        f"baseline lambdify setup {fmt_time(base['setup_s']).strip()}, not timed)"
    )

    if args.json:
        data = {
            "rasmc_continuous": rasmc,
            "reproduce_process": repro,
            "machine": {
                "cores": os.cpu_count(),
                "python": py,
                "platform": platform.platform(),
                "numba": numba.__version__,
                "numpy": np.__version__,
                "scipy": scipy.__version__,
                "sympy": sympy.__version__,
                "jibsway": jibsway.__version__,
            },
            "load_average_1min": [load_start, load_end],
            "quick": args.quick,
            "problem": {"duration_s": DURATION, "dt_s": DT, "control_dt_s": CONTROL_DT},
            "jibsway_continuous": cont,
            "jibsway_sampled": samp,
            "baseline_solve_ivp_rk45": {**base, "rtol": RTOL, "atol": ATOL},
            "ratio_baseline_over_continuous": ratio,
            "ratio_baseline_over_sampled": ratio_sampled,
            "final_state_max_abs_diff": diff,
            "trajectory_max_abs_diff": diff_traj,
            "final_state_jibsway": x_tc.tolist(),
            "final_state_baseline": x_base.tolist(),
            "cli_simulate_quickstart": cli,
            "per_stage_ns": stage_ns,
        }
        Path(args.json).write_text(json.dumps(data, indent=2) + "\n")
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
