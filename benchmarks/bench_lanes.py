"""Benchmark of the lane engine (engine/lanes.py) against the single-run loop, same process.

Run from the repository root::

    python benchmarks/bench_lanes.py                 # 200 runs per engine, no sweep
    python benchmarks/bench_lanes.py --sweep 10000   # and a 10,000-run sweep on every core

The workload: the paper's fig2 task with RASMC (15 s, dt = 1 ms, continuous
mode).  Measured after a warm-up that loads the compile cache:

1. per-run CPU time on one thread of the batched engine (:func:`jibsway.engine.batch.run_many`)
   with the lane engine, and with it switched off (``policy="never"``: the scalar
   ``run_rk4`` one run at a time), each the median of ``--repeats`` chunks of 16 runs;
2. with ``--sweep N``: the wall time of an N-run sweep through
   :func:`jibsway.campaign.runner.run_sweep` on every core (threads), parts and
   ``runs.parquet`` written as in real use;
3. with ``--kinds``: the same per-run medians for every compiled controller kind (lanes
   against the single-run loop, one thread, 16 runs a chunk), ``pd`` and ``rasmc`` also
   through the generic path (``policy="generic"``: the lane form generated from the
   dispatch, engine/lanegen.py, against the hand-written SIMD forms), and RASMC in sampled
   mode (``control_dt`` = 10 ms) with sensor noise and saturation against continuous;
4. with ``--cold KIND``: the cold compile of a first batch (16 fig2 runs of kind ``KIND``
   through the lanes, then the same through the single-run loop) in a fresh process with
   an empty compile cache, for the package at ``--src`` (default this checkout's): run it
   once for this checkout and once for another to compare the two builds;
5. with ``--memory``: a group of 16 runs through :func:`jibsway.engine.lanes.run_group`
   with the metrics accumulated in the lane loop (no state trajectory kept), and the same
   group with the trajectories asked for (``finish``: the lanes log every state and input,
   as they did for every run before the metrics moved into the loop), interleaved in one
   process: CPU time per run and the peak of the memory numpy allocates (tracemalloc);
6. with ``--numba``: a block of 16 fig2 runs of a user's ``@njit`` law (``kind = "numba"``,
   :data:`LAW`, sampled every 1 ms) through the lanes, and the same runs one by one on
   their own loop (``policy="never"``: each through ``simulate``, engine/userloop.py, as
   campaigns ran them before), interleaved: CPU ms per run, medians;
7. with ``--buffers``: fig2's RASMC task with the trolley's and the rope's limits set to
   ``buffer`` inside the move (:data:`BUFFERS`: both buffers hit), 16 runs a chunk through
   the lanes (the generic path, which adds the buffers per lane) and through the single-run
   loop: CPU ms per run, medians;
8. with ``--plants``: fig2's task on the plants with states of their own, the elastic rope
   (:data:`ELASTIC`; RASMC, and PD, whose lane form is generated) and the hook and sling
   (:data:`HOOK`; RASMC), 16 runs a chunk through the lanes (``policy="generic"``: the
   router's ``auto`` keeps these plants on the single-run loop, engine/plan.py) and through
   the single-run loop: CPU ms per run, medians.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
FIG2 = ROOT / "scenarios" / "paper" / "fig2.toml"
FIG6 = ROOT / "scenarios" / "paper" / "fig6.toml"


def _chunk_ms(
    lanes_on: bool,
    chunk: int,
    repeats: int,
    sets: tuple[str, ...] = (),
    simd: bool = True,
    scenario: Path = FIG2,
) -> list[float]:
    from jibsway.engine import batch
    from jibsway.scenario import load

    # runs that differ a little (payload mass), as a sweep's do; "{i}" in a setting: the run
    scs = [
        load(scenario, [*(s.format(i=i) for s in sets), f"plant.m={1.0 + 0.01 * i}"])
        for i in range(chunk)
    ]
    systems = [s.system for s in scs]
    options = [s.options for s in scs]
    policy = ("auto" if simd else "generic") if lanes_on else "never"
    batch.run_many(systems[:1], options[:1], policy=policy)  # warm-up: compile or load
    times = []
    for _ in range(repeats):
        t0 = time.thread_time()  # CPU time: the machine is shared, the run is not
        out = batch.run_many(systems, options, policy=policy)
        times.append(1e3 * (time.thread_time() - t0) / chunk)
        engine = {o.engine for o in out}
        if engine != {"lanes" if lanes_on else "single"}:
            raise RuntimeError(f"expected one engine, got {engine}")
    return times


KINDS = ("none", "pd", "rasmc", "smc", "lqr", "asrc", "hsmc", "lqi", "gslqi")
SAMPLED_NOISY = (
    "mode='sampled'",
    "control_dt=0.01",
    "seed=11",
    "sensor.noise.alpha=0.05",
    "sensor.noise.x=0.0005",
    "sensor.noise.theta1=0.1",
    "sensor.noise.theta2=0.1",
    "actuator.T_max=2.5",
    "actuator.Fx_max=4.5",
    "actuator.Fl_max=11.0",
)


def bench_kinds(repeats: int) -> list[dict[str, Any]]:
    """Per kind (and the variants above): lane and single ms per run, medians."""
    cases: list[tuple[str, tuple[str, ...], bool]] = [
        (k, (f"controller.kind='{k}'",), True) for k in KINDS
    ]
    cases += [("rasmc fig6 (disturbances)", (), True)]
    # a league's draws: each run its own noise (seed) and strength
    league = ("seed={i}", "disturbance.parts.3.rms=0.0{i:02d}")
    cases += [("rasmc fig6, seed and noise per run", league, True)]
    cases += [(f"{k} (generic path)", (f"controller.kind='{k}'",), False) for k in ("pd", "rasmc")]
    cases += [("rasmc sampled 10 ms, noise, saturation", SAMPLED_NOISY, True)]
    rows = []
    for name, sets, simd in cases:
        where = FIG6 if "fig6" in name else FIG2
        lane = statistics.median(_chunk_ms(True, 16, repeats, sets, simd, where))
        single = statistics.median(_chunk_ms(False, 16, repeats, sets, scenario=where))
        rows.append({"case": name, "lanes_ms": lane, "single_ms": single})
        ratio = single / lane
        print(f"{name:40s} lanes {lane:7.2f} ms/run, single {single:7.2f} ms/run: {ratio:5.1f}x")
    return rows


BUFFERS = (
    "events.trolley_range='buffer'",
    "events.rope_length='buffer'",
    "limits.x_max=0.7",  # fig2 moves the trolley to 0.8 m and the rope to 1.0 m
    "limits.l_max=0.9",
)


def bench_buffers(repeats: int) -> dict[str, Any]:
    """fig2 RASMC with both end buffers hit: lane and single ms per run, medians."""
    lane = statistics.median(_chunk_ms(True, 16, repeats, BUFFERS))
    single = statistics.median(_chunk_ms(False, 16, repeats, BUFFERS))
    print(
        f"fig2 RASMC with end buffers: lanes {lane:.2f} ms/run, single {single:.2f} ms/run: "
        f"{single / lane:.1f}x"
    )
    return {"lanes_ms": lane, "single_ms": single, "repeats": repeats, "chunk": 16}


ELASTIC = (
    "rope.model='elastic'",
    "rope.stiffness_EA=3e4",  # |lambda| dt = 0.35 at fig2's 1 ms on its 0.5 m rope
    "rope.damping_ratio=0.05",
    "rope.drum_mass=1.0",
)


HOOK = ("rigging.hook_mass=0.3", "rigging.sling_length=0.25")


def bench_plants(repeats: int) -> list[dict[str, Any]]:
    """fig2 on the elastic rope and on the hook plant: lane and single ms per run, medians."""
    cases = [
        ("rasmc, elastic rope", ELASTIC),
        ("pd, elastic rope", (*ELASTIC, "controller.kind='pd'")),
        ("rasmc, hook and sling", HOOK),
    ]
    rows = []
    for name, sets in cases:
        lane = statistics.median(_chunk_ms(True, 16, repeats, sets, simd=False))
        single = statistics.median(_chunk_ms(False, 16, repeats, sets))
        rows.append({"case": name, "lanes_ms": lane, "single_ms": single})
        print(f"fig2 {name:24s} lanes {lane:7.2f} ms/run, single {single:7.2f} ms/run")
    return rows


def bench_numba(repeats: int) -> dict[str, Any]:
    """16 fig2 runs of a ``kind = "numba"`` law (``pi_njit`` of bench_python_controller.py's
    ``LAW``, the tests' law without its failure branches) in lanes against one by one: CPU
    ms per run, medians."""
    from bench_python_controller import LAW  # this script's folder is on sys.path

    from jibsway.engine import batch
    from jibsway.scenario import load

    with tempfile.TemporaryDirectory() as tmp:
        (Path(tmp) / "law.py").write_text(LAW)
        toml = Path(tmp) / "n.toml"
        head = FIG2.read_text().split("[controller]")[0]  # fig2's task, the law in its place
        toml.write_text(
            head + '[controller]\nkind = "numba"\nentry = "law:pi_njit"\n'
            "params = [8.0, 4.0, 20.0, 6.0, 30.0, 8.0, 0.01]\nstate = [0.5]\n"
        )
        scs = [load(toml, [f"plant.m={1.0 + 0.01 * i}"]) for i in range(16)]
        systems = [s.system for s in scs]
        options = [s.options for s in scs]
        times: dict[str, list[float]] = {"lanes": [], "single": []}
        for policy in ("auto", "never"):  # warm-up: compile or load
            batch.run_many(systems[:1], options[:1], policy=policy)
        for _ in range(repeats):
            for policy, engine in (("auto", "lanes"), ("never", "single")):
                t0 = time.thread_time()
                out = batch.run_many(systems, options, policy=policy)
                times[engine].append(1e3 * (time.thread_time() - t0) / len(systems))
                got = {o.engine for o in out}
                if got != {engine}:
                    raise RuntimeError(f"expected engine {engine}, got {got}")
    res = {k: statistics.median(v) for k, v in times.items()}
    ratio = res["single"] / res["lanes"]
    print(
        f"numba law, fig2 15 s, 16 runs: lanes {res['lanes']:.2f} ms/run, one by one "
        f"{res['single']:.2f} ms/run (medians of {repeats}): {ratio:.1f}x"
    )
    return {"lanes_ms_per_run": res["lanes"], "single_ms_per_run": res["single"]}


def bench_memory(repeats: int, duration: float = 15.0) -> dict[str, Any]:
    """Metrics in the loop against trajectories kept, interleaved, fig2 RASMC."""
    import tracemalloc

    import numpy as np

    from jibsway.engine import lanes
    from jibsway.engine.contract import make_model
    from jibsway.engine.metrics_kernel import N_METRICS, table2_metrics
    from jibsway.scenario import load

    scs = [load(FIG2, [f"duration={duration}", f"plant.m={1.0 + 0.01 * i}"]) for i in range(16)]
    opt = scs[0].options
    refs = [s.system.reference for s in scs]
    goals = np.array([[*r.targets(), *r.starts(), r.end_time] for r in refs])
    models = [make_model(s.system, s.options) for s in scs]
    ev = np.stack([s.system.limits.table() for s in scs])
    rows = np.zeros((16, N_METRICS))

    def kept(r: int, last: int, x: Any, u: Any) -> None:
        g = goals[r]
        table2_metrics(opt.dt, last + 1, x, u, g[:3], g[3:6], g[6], rows[r])

    def once(keep: bool) -> tuple[float, int]:
        tracemalloc.start()
        t0 = time.thread_time()
        lanes.run_group(
            models, ev, opt.n_steps, opt.dt, opt.theta2_limit, kept if keep else None, None, goals
        )
        ms = 1e3 * (time.thread_time() - t0) / 16
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        return ms, peak

    once(False), once(True)  # warm-up: compile or load
    out: dict[str, list[float]] = {"loop_ms": [], "kept_ms": [], "loop_mib": [], "kept_mib": []}
    for _ in range(repeats):
        for keep, name in ((False, "loop"), (True, "kept")):
            ms, peak = once(keep)
            out[f"{name}_ms"].append(ms)
            out[f"{name}_mib"].append(peak / 2**20)
    res = {k: statistics.median(v) for k, v in out.items()}
    print(
        f"fig2 RASMC {duration:g} s, 16 runs: metrics in the loop {res['loop_ms']:.2f} ms/run, "
        f"peak {res['loop_mib']:.1f} MiB; trajectories kept {res['kept_ms']:.2f} ms/run, "
        f"peak {res['kept_mib']:.1f} MiB (medians of {repeats}, interleaved)"
    )
    return res


def bench_sweep(runs: int) -> dict[str, Any]:
    from jibsway.campaign.runner import run_sweep
    from jibsway.campaign.spec import load_spec

    cores = os.cpu_count() or 1
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.toml"
        path.write_text(
            f'scenario = "{FIG2}"\ncontrollers = ["rasmc"]\nsamples = {runs}\nseed = 1\n'
            "chunk = 64\n"
        )
        t0 = time.perf_counter()
        c0 = time.process_time()  # every thread's CPU time: the machine may be shared
        outcome = run_sweep(load_spec(path), Path(tmp) / "out", workers=cores)
        wall = time.perf_counter() - t0
        cpu = time.process_time() - c0
        table = outcome.table
    if not outcome.complete or not (table["status"] == "completed").all():
        raise RuntimeError("benchmark sweep did not complete every run")
    return {
        "runs": runs,
        "cores": cores,
        "wall_s": wall,
        "ms_per_run_per_core": 1e3 * wall * cores / runs,
        "cpu_s": cpu,
        "cpu_ms_per_run": 1e3 * cpu / runs,
        "engines": sorted(set(table["engine"])),
    }


COLD = """
import sys, time
t0 = time.perf_counter()
from jibsway.engine import batch
from jibsway.scenario import load
scs = [load(sys.argv[1], [f"controller.kind='{sys.argv[2]}'", f"plant.m={1.0 + 0.01 * i}"])
       for i in range(16)]
t1 = time.perf_counter()
out = batch.run_many([s.system for s in scs], [s.options for s in scs], policy="auto")
t2 = time.perf_counter()
assert {o.engine for o in out} == {"lanes"}, {o.engine for o in out}
batch.run_many([s.system for s in scs[:2]], [s.options for s in scs[:2]], policy="never")
t3 = time.perf_counter()
print(f"{t1 - t0:.2f} {t2 - t1:.2f} {t3 - t2:.2f}")
"""


def bench_cold(kind: str, src: Path) -> dict[str, Any]:
    """Seconds of a fresh process with an empty cache: imports and loading, the first lane
    batch (its compile), the first single runs (theirs)."""
    import subprocess

    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache, "PYTHONPATH": str(src)}
        out = subprocess.run(
            [sys.executable, "-c", COLD, str(FIG2), kind],
            env=env,
            capture_output=True,
            text=True,
            check=True,
        ).stdout.split()
    load_s, lanes_s, single_s = (float(v) for v in out[-3:])
    print(
        f"cold, kind {kind}, {src}: load {load_s:.1f} s, first lane batch {lanes_s:.1f} s, "
        f"first single runs {single_s:.1f} s"
    )
    return {
        "kind": kind,
        "src": str(src),
        "load_s": load_s,
        "lanes_s": lanes_s,
        "single_s": single_s,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5, help="chunks of 16 runs per engine")
    ap.add_argument("--sweep", type=int, default=0, help="also time a sweep of this many runs")
    ap.add_argument("--kinds", action="store_true", help="also every kind and the variants")
    ap.add_argument("--memory", action="store_true", help="also metrics in the loop vs kept")
    ap.add_argument("--numba", action="store_true", help="also a numba law, lanes vs alone")
    ap.add_argument(
        "--buffers", action="store_true", help="time fig2 with end buffers hit (and nothing else)"
    )
    ap.add_argument(
        "--plants", action="store_true", help="time fig2 on the rope and hook plants (only)"
    )
    ap.add_argument("--json", type=Path, help="write the results here")
    ap.add_argument("--cold", help="time a cold first batch of this kind (and nothing else)")
    ap.add_argument("--src", type=Path, default=ROOT / "src", help="the package for --cold")
    args = ap.parse_args(argv)
    if args.cold:
        res_cold = bench_cold(args.cold, args.src)
        if args.json:
            args.json.write_text(json.dumps(res_cold, indent=2))
        return 0
    sys.path.insert(0, str(ROOT / "src"))
    if args.buffers or args.plants:
        res_one = (
            {"buffers": bench_buffers(args.repeats)}
            if args.buffers
            else {"plants": bench_plants(args.repeats)}
        )
        if args.json:
            args.json.write_text(json.dumps(res_one, indent=2))
        return 0
    lane = _chunk_ms(True, 16, args.repeats)
    single = _chunk_ms(False, 16, args.repeats)
    res: dict[str, Any] = {
        "lanes_ms_per_run": statistics.median(lane),
        "single_ms_per_run": statistics.median(single),
        "repeats": args.repeats,
        "chunk": 16,
    }
    res["speedup"] = res["single_ms_per_run"] / res["lanes_ms_per_run"]
    print(
        f"one thread, fig2 RASMC 15 s: lanes {res['lanes_ms_per_run']:.2f} ms/run, "
        f"single-run loop {res['single_ms_per_run']:.2f} ms/run "
        f"(medians of {args.repeats} x 16 runs): {res['speedup']:.1f}x"
    )
    if args.kinds:
        res["kinds"] = bench_kinds(args.repeats)
    if args.memory:
        res["memory"] = bench_memory(args.repeats)
    if args.numba:
        res["numba"] = bench_numba(args.repeats)
    if args.sweep:
        sw = bench_sweep(args.sweep)
        res["sweep"] = sw
        print(
            f"sweep of {sw['runs']} runs on {sw['cores']} cores: {sw['wall_s']:.1f} s wall "
            f"({sw['ms_per_run_per_core']:.2f} ms/run/core), {sw['cpu_s']:.1f} s CPU "
            f"({sw['cpu_ms_per_run']:.2f} ms/run), engines {sw['engines']}"
        )
    if args.json:
        args.json.write_text(json.dumps(res, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
