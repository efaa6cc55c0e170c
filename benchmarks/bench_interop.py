"""Benchmark of the interop paths: the FMU through fmpy and the python-control system.

Run from the repository root::

    python benchmarks/bench_interop.py            # 5 repeats
    python benchmarks/bench_interop.py --quick    # 2 repeats
    python benchmarks/bench_interop.py --json out.json

One process, medians over repeats after a warm-up, wall time with ``time.perf_counter``.
The task: 3 s of the tests' plant (Stribeck friction, sine disturbances, a gusty wind)
driven by a replay of commands held for 50 ms each, at dt = 1 ms:

1. ``jibsway simulate`` of the replay (the compiled RK4; the usual way in jibsway);
2. the exported FMU through ``fmpy.simulate_fmu``, one communication step per replay row
   (the same RK4, in plain Python inside the FMU); export time measured apart;
3. ``plant_iosystem`` through ``control.input_output_response`` per replay row with
   scipy's DOP853 (rtol 1e-11), against ``simulate`` with ``method = "dop853"``.

Each path's largest state difference to ``simulate`` is printed with its time.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from interop_cases import FORCE_WIND, ROW_DT, SCENARIO, write_replay  # noqa: E402


def median_time(fn, repeats: int) -> tuple[float, object]:
    out = fn()  # warm-up
    times = []
    for _ in range(repeats):
        started = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - started)
    return statistics.median(times), out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    repeats = 2 if args.quick else 5

    import control
    import fmpy

    from jibsway.engine import simulate
    from jibsway.interop.control import initial_state, plant_iosystem
    from jibsway.interop.fmu import export_fmu
    from jibsway.model.devices import STATE_NAMES
    from jibsway.scenario import load

    duration = 3.0
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        write_replay(folder, duration)
        (folder / "s.toml").write_text(SCENARIO.format(duration=duration, extra=FORCE_WIND))
        sc = load(folder / "s.toml")
        table = sc.controller.table
        rows = np.round(np.r_[table[:, 0], duration] / sc.options.dt).astype(int)

        t_sim, ref = median_time(lambda: simulate(sc.system, sc.options), repeats)
        dop_options = replace(sc.options, method="dop853")
        t_dop, dop = median_time(lambda: simulate(sc.system, dop_options), repeats)

        fmu = folder / "crane.fmu"
        t_export, _ = median_time(lambda: export_fmu(sc, fmu), repeats)
        signal = np.array(
            [tuple(r) for r in table], dtype=[(n, float) for n in ("time", "T", "Fx", "Fl")]
        )

        def run_fmu():
            return fmpy.simulate_fmu(
                str(fmu),
                stop_time=duration,
                step_size=ROW_DT,
                output_interval=ROW_DT,
                input=signal,
                output=list(STATE_NAMES),
            )

        t_fmu, res = median_time(run_fmu, repeats)
        X = np.array([res[n] for n in STATE_NAMES]).T
        fmu_diff = float(np.max(np.abs(X - ref.x[rows])))

        sys_io = plant_iosystem(sc)

        def run_io():
            x = initial_state(sc)
            out = [x]
            for k in range(table.shape[0]):
                tb = table[k + 1, 0] if k + 1 < table.shape[0] else duration
                r = control.input_output_response(
                    sys_io,
                    [table[k, 0], tb],
                    U=np.tile(table[k, 1:], (2, 1)).T,
                    X0=x,
                    solve_ivp_method="DOP853",
                    solve_ivp_kwargs={"rtol": 1e-11, "atol": 1e-12},
                )
                x = r.states[:, -1]
                out.append(x)
            return np.array(out)

        t_io, states = median_time(run_io, repeats)
        io_diff_dop = float(np.max(np.abs(states - dop.x[rows])))
        io_diff_rk4 = float(np.max(np.abs(states - ref.x[rows])))

    numbers = {
        "simulate_rk4_s": t_sim,
        "simulate_dop853_s": t_dop,
        "export_fmu_s": t_export,
        "fmu_fmpy_s": t_fmu,
        "fmu_max_diff_to_simulate": fmu_diff,
        "iosystem_dop853_s": t_io,
        "iosystem_max_diff_to_simulate_dop853": io_diff_dop,
        "iosystem_max_diff_to_simulate_rk4": io_diff_rk4,
        "repeats": repeats,
    }
    for key, value in numbers.items():
        print(f"{key:40s} {value:.4g}" if isinstance(value, float) else f"{key:40s} {value}")
    if args.json:
        args.json.write_text(json.dumps(numbers, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
