"""Benchmark of ``mpc`` and of the host-controller path (a Python controller, sampled).

Run from the repository root::

    python benchmarks/bench_mpc.py            # 5 repeats of each fig2 run (about a minute)
    python benchmarks/bench_mpc.py --quick    # 2 repeats
    python benchmarks/bench_mpc.py --json out.json

Measured in one process, after a warm-up run that loads the compile cache, medians over
repeats, wall time with ``time.perf_counter``, on the paper's fig2 task (15 s, dt = 1 ms,
friction):

1. ``mpc`` as shipped (period 40 ms, horizon 25, the model linearized along the reference):
   the whole ``simulate`` wall time, the per-sample QP solve (Clarabel; updating the
   sample's matrices included) and ``step`` time (medians of each run's medians), and what
   the host path costs around them (wall time minus the run's total step time: the reset,
   the compiled integration and the per-sample calls); the stage models' cache is cleared
   before each run, so every reset linearizes along the reference (a sweep's later runs
   find them cached);
2. ``mpc`` with ``model = "target"`` (one model);
3. the host path without a solver: a host controller that returns the compiled LQR
   kernel's command every 40 ms, against the compiled sampled mode of that LQR (the same
   run bit for bit; the difference is the host path's overhead);
4. the compiled ``lqi`` (continuous, the same weights as the MPC);
5. the usual way of running a Python MPC in simulation: the same MPC stepper called every
   40 ms from a Python loop that integrates the plant over each period with
   ``scipy.integrate.solve_ivp`` (RK45, rtol 1e-6, atol 1e-9) on the package's compiled
   right-hand side called from Python, the input held.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import sys
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
FIG2 = ROOT / "scenarios" / "paper" / "fig2.toml"


def median_ms(values: list[float]) -> float:
    return 1e3 * statistics.median(values)


def run_mpc(repeats: int, sets: list[str]) -> dict[str, Any]:
    """``simulate`` of fig2 with ``mpc``: wall times and the per-sample statistics."""
    from jibsway.controllers import mpc
    from jibsway.engine import simulate
    from jibsway.scenario import load

    sc = load(FIG2, ['controller.kind="mpc"', *sets])
    walls, hosts = [], []
    for _ in range(repeats):
        mpc._stage_model.cache_clear()  # every run linearizes along the reference itself
        t0 = time.perf_counter()
        r = simulate(sc.system, sc.options)
        walls.append(time.perf_counter() - t0)
        if not r.ok:
            raise RuntimeError(r.message)
        hosts.append(r.host)
    wall = statistics.median(walls)
    samples = int(hosts[0]["samples"])

    def med(key: str) -> float:
        return statistics.median(h[key] for h in hosts)

    return {
        "wall_ms_median": 1e3 * wall,
        "wall_ms_each": [1e3 * w for w in walls],
        "samples_per_run": samples,
        "qp_solve_ms_median": med("qp_solve_ms_median"),
        "qp_solve_ms_max": max(h["qp_solve_ms_max"] for h in hosts),
        "qp_iterations_median": med("qp_iterations_median"),
        "step_ms_median": med("step_ms_median"),
        "step_ms_total_median": med("step_ms_total"),
        "reset_ms_median": med("reset_ms"),
        "host_path_ms_per_run_besides_steps": 1e3 * wall - med("step_ms_total"),
        "repeats": repeats,
    }


def run_host_overhead(repeats: int) -> dict[str, Any]:
    """The compiled sampled LQR against its kernel run from Python every 40 ms."""
    from jibsway.controllers import LQR, HostController, HostRun
    from jibsway.engine import simulate
    from jibsway.scenario import load

    class Stepper:
        def __init__(self, inner: Any) -> None:
            self.inner = inner

        def reset(self, run: HostRun) -> None:
            pass

        def step(self, t: float, y: np.ndarray, ref: np.ndarray) -> np.ndarray:
            return self.inner.evaluate(t, y, ref, np.zeros(0)).u

    @dataclass(frozen=True)
    class OnHost(HostController):
        kind = "lqr-on-host"
        kind_id = 10
        inner: Any = None

        def stepper(self) -> Stepper:
            return Stepper(self.inner)

    sc = load(FIG2, ['controller.kind="lqr"', 'mode="sampled"', "control_dt=0.04"])
    compiled = sc.system
    host = replace(sc.system, controller=OnHost(inner=sc.system.controller))
    out: dict[str, Any] = {}
    results = {}
    for name, system in (("compiled_sampled", compiled), ("host_path", host)):
        simulate(system, sc.options)
        walls = []
        for _ in range(repeats * 2):
            t0 = time.perf_counter()
            results[name] = simulate(system, sc.options)
            walls.append(time.perf_counter() - t0)
        out[f"{name}_ms_median"] = median_ms(walls)
    same = np.array_equal(results["compiled_sampled"].x, results["host_path"].x)
    samples = results["host_path"].host["samples"]
    out["identical_trajectories"] = bool(same)
    out["samples"] = samples
    out["overhead_us_per_sample"] = (
        1e3 * (out["host_path_ms_median"] - out["compiled_sampled_ms_median"]) / samples
    )
    assert isinstance(sc.system.controller, LQR)
    return out


def run_lqi(repeats: int) -> dict[str, Any]:
    from jibsway.engine import simulate
    from jibsway.scenario import load

    sc = load(FIG2, ['controller.kind="lqi"'])
    simulate(sc.system, sc.options)
    walls = []
    for _ in range(repeats * 2):
        t0 = time.perf_counter()
        simulate(sc.system, sc.options)
        walls.append(time.perf_counter() - t0)
    return {"wall_ms_median": median_ms(walls), "repeats": repeats * 2}


def run_usual_way(repeats: int) -> dict[str, Any]:
    """The MPC stepper in a Python loop over samples, the plant by solve_ivp in between."""
    from scipy.integrate import solve_ivp

    from jibsway.controllers import HostRun
    from jibsway.model import kernels
    from jibsway.scenario import load

    sc = load(FIG2, ['controller.kind="mpc"'])
    ctrl = sc.system.controller
    p = sc.system.plant.to_array()
    fr = sc.system.friction.to_array()
    ref_obj = sc.system.reference
    Ts = ctrl.period
    n = round(sc.options.duration / Ts)
    M, L, rhs_buf, qdd, fric = (
        np.empty((5, 5)),
        np.empty((5, 5)),
        np.empty(5),
        np.empty(5),
        np.empty(3),
    )

    def plant(t: float, X: np.ndarray, u: np.ndarray) -> np.ndarray:
        q = np.ascontiguousarray(X[:5])
        qd = np.ascontiguousarray(X[5:])
        kernels.friction(qd, fr, fric)
        tau = np.zeros(5)
        tau[:3] = u - fric
        kernels.accelerations(q, qd, tau, p, M, L, rhs_buf, qdd)
        return np.concatenate([qd, qdd])

    from jibsway.controllers import mpc

    def once() -> tuple[float, int, np.ndarray]:
        mpc._stage_model.cache_clear()  # as in run_mpc: the reset linearizes
        st = ctrl.stepper()
        st.reset(
            HostRun(dt=sc.options.dt, period=Ts, duration=sc.options.duration, reference=ref_obj)
        )
        X = sc.system.initial.to_array()
        nfev = 0
        for k in range(n):
            t = k * Ts
            u = st.step(t, X.copy(), ref_obj.evaluate(t)[0])
            sol = solve_ivp(plant, (t, t + Ts), X, args=(u,), method="RK45", rtol=1e-6, atol=1e-9)
            nfev += sol.nfev
            X = sol.y[:, -1]
        return 0.0, nfev, X

    once()
    walls = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        _, nfev, X = once()
        walls.append(time.perf_counter() - t0)
    return {
        "wall_ms_median": median_ms(walls),
        "rhs_calls": nfev,
        "final_state": X.tolist(),
        "repeats": repeats,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="2 repeats instead of 5")
    parser.add_argument("--json", help="write the numbers to this file")
    args = parser.parse_args(argv)
    repeats = 2 if args.quick else 5
    from jibsway.engine import simulate
    from jibsway.scenario import load

    sc = load(FIG2, ['controller.kind="mpc"', "duration=0.2"])
    simulate(sc.system, sc.options)  # warm-up: the compile cache
    out = {
        "machine": {"python": platform.python_version(), "processor": platform.processor()},
        "mpc": run_mpc(repeats, []),
        "mpc_target_model": run_mpc(repeats, ['controller.model="target"']),
        "host_path_overhead": run_host_overhead(repeats),
        "lqi_compiled": run_lqi(repeats),
        "usual_way_solve_ivp_loop": run_usual_way(max(1, repeats // 2)),
    }
    m = out["mpc"]
    print(
        f"mpc, fig2 (15 s, {m['samples_per_run']} samples of 40 ms): "
        f"{m['wall_ms_median']:.0f} ms per run; QP solve median {m['qp_solve_ms_median']:.2f} ms "
        f"(max {m['qp_solve_ms_max']:.2f}, {m['qp_iterations_median']:.0f} iterations); "
        f"step median {m['step_ms_median']:.2f} ms, {m['step_ms_total_median']:.0f} ms per run; "
        f"the rest {m['host_path_ms_per_run_besides_steps']:.0f} ms, of which the reset "
        f"{m['reset_ms_median']:.0f} ms"
    )
    t = out["mpc_target_model"]
    print(
        f"mpc, model = target: {t['wall_ms_median']:.0f} ms per run; QP solve median "
        f"{t['qp_solve_ms_median']:.2f} ms"
    )
    h = out["host_path_overhead"]
    print(
        f"host path without a solver (LQR kernel from Python every 40 ms): "
        f"{h['host_path_ms_median']:.1f} ms against {h['compiled_sampled_ms_median']:.1f} ms "
        f"compiled sampled ({h['overhead_us_per_sample']:.0f} us per sample; trajectories "
        f"identical: {h['identical_trajectories']})"
    )
    print(f"lqi compiled (continuous): {out['lqi_compiled']['wall_ms_median']:.1f} ms per run")
    u = out["usual_way_solve_ivp_loop"]
    print(
        f"the usual way (MPC in a Python loop, solve_ivp RK45 between samples): "
        f"{u['wall_ms_median']:.0f} ms per run ({u['rhs_calls']} right-hand-side calls)"
    )
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
