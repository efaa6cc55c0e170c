"""Benchmark of ``jibsway sweep``'s batched engine against the usual loop of single runs.

Run from the repository root::

    python benchmarks/bench_sweep.py              # 10,000 runs (about two minutes)
    python benchmarks/bench_sweep.py --quick      # 400 runs
    python benchmarks/bench_sweep.py --runs 2000 --json out.json

The workload: the paper's fig2 task with RASMC (15 s, dt = 1 ms, continuous
mode), repeated as a sweep of replicates (every run its own seed).  Measured, in one process
and after a warm-up that loads the compile cache:

1. the whole sweep through :func:`jibsway.campaign.runner.run_sweep` on every core (local
   threads), parts and ``runs.parquet`` written as in real use; wall time, runs per
   second, and runs per second per core;
2. the same batched engine on one thread (median ms per run over chunks);
3. the usual way: a Python loop of ``load`` + ``simulate`` + ``table2_row`` per run
   (median ms per run over repeats);
4. an estimate of the floating-point floor of one run: the arithmetic of the per-stage
   kernels counted from their source (loops multiplied out), times 60,000 stages, at
   this core's scalar FMA peak (2 FMA units x 2 flops per cycle at the clock in
   /proc/cpuinfo), with the transcendental calls counted apart.
"""

from __future__ import annotations

import argparse
import ast
import inspect
import json
import os
import statistics
import sys
import tempfile
import textwrap
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
FIG2 = ROOT / "scenarios" / "paper" / "fig2.toml"
MATH_CALLS = {"sin", "cos", "tanh", "exp", "sqrt", "atan2"}


def _spec(folder: Path, runs: int, chunk: int = 16) -> Path:
    path = folder / "bench.toml"
    path.write_text(
        f'scenario = "{FIG2}"\ncontrollers = ["rasmc"]\nsamples = {runs}\nseed = 1\n'
        f"chunk = {chunk}\n"
    )
    return path


def bench_sweep(runs: int) -> dict[str, Any]:
    """Wall time of a whole sweep on every core."""
    from jibsway.campaign.runner import run_sweep
    from jibsway.campaign.spec import load_spec

    cores = os.cpu_count() or 1
    with tempfile.TemporaryDirectory() as tmp:
        spec = load_spec(_spec(Path(tmp), runs))
        t0 = time.perf_counter()
        outcome = run_sweep(spec, Path(tmp) / "out", workers=cores)
        wall = time.perf_counter() - t0
    if not outcome.complete or not (outcome.table["status"] == "completed").all():
        raise RuntimeError("benchmark sweep did not complete every run")
    return {
        "runs": runs,
        "cores": cores,
        "wall_s": wall,
        "runs_per_s": runs / wall,
        "runs_per_s_per_core": runs / wall / cores,
        "ms_per_run_per_core": 1e3 * wall * cores / runs,
    }


def bench_batch_one_thread(chunks: int) -> dict[str, Any]:
    """The batched engine on one thread, chunks of 16 runs (load included)."""
    from jibsway.campaign.runner import run_chunk
    from jibsway.campaign.spec import load_spec

    with tempfile.TemporaryDirectory() as tmp:
        spec = load_spec(_spec(Path(tmp), 16 * chunks))
    runs = list(spec.runs())
    run_chunk(spec, runs[:1])
    per_run = []
    for i in range(chunks):
        part = runs[16 * i : 16 * (i + 1)]
        t0 = time.perf_counter()
        run_chunk(spec, part)
        per_run.append((time.perf_counter() - t0) / len(part))
    return {"median_ms_per_run": 1e3 * statistics.median(per_run), "chunks": chunks}


def bench_loop(repeats: int) -> dict[str, Any]:
    """The usual way: one scenario at a time through simulate() and the numpy metrics."""
    from jibsway.analysis.metrics import table2_row
    from jibsway.engine import simulate
    from jibsway.scenario import load

    def once(seed: int) -> None:
        sc = load(FIG2, [f"seed={seed}"])
        res = simulate(sc.system, sc.options)
        table2_row(res, sc.system.reference)

    once(0)
    times = []
    for i in range(repeats):
        t0 = time.perf_counter()
        once(i)
        times.append(time.perf_counter() - t0)
    return {"median_ms_per_run": 1e3 * statistics.median(times), "repeats": repeats}


class _Counter(ast.NodeVisitor):
    """Arithmetic operations and math calls of a kernel's body, loops multiplied out.

    A loop bound that is a literal or a module-level integer is used as it is; any other
    bound counts as 5 (the DOF).  Both arms of a branch are counted: an upper estimate.
    """

    def __init__(self, names: dict[str, Any]) -> None:
        self.flops = 0.0
        self.calls = 0.0
        self.scale = 1.0
        self.names = names

    def integer_in(self, node: ast.expr) -> int | None:
        if isinstance(node, ast.Constant) and isinstance(node.value, int):
            return node.value
        if isinstance(node, ast.Name) and isinstance(self.names.get(node.id), int):
            return int(self.names[node.id])
        return None

    def visit_For(self, node: ast.For) -> None:
        n = 5.0
        it = node.iter
        if isinstance(it, ast.Call) and it.args:
            stop = self.integer_in(it.args[0] if len(it.args) == 1 else it.args[1])
            start = 0 if len(it.args) == 1 else self.integer_in(it.args[0])
            if stop is not None:
                n = float(stop - (start if start is not None else stop // 2))
        old = self.scale
        self.scale *= n
        self.generic_visit(node)
        self.scale = old

    def visit_BinOp(self, node: ast.BinOp) -> None:
        if isinstance(node.op, ast.Add | ast.Sub | ast.Mult | ast.Div | ast.Pow):
            self.flops += self.scale
        self.generic_visit(node)

    def visit_AugAssign(self, node: ast.AugAssign) -> None:
        self.flops += self.scale
        self.generic_visit(node)

    def visit_Call(self, node: ast.Call) -> None:
        f = node.func
        if isinstance(f, ast.Attribute) and f.attr in MATH_CALLS:
            self.calls += self.scale
        self.generic_visit(node)


def _count(fn: Any) -> tuple[float, float]:
    py = getattr(fn, "py_func", fn)
    src = textwrap.dedent(inspect.getsource(py))
    c = _Counter(py.__globals__)
    c.visit(ast.parse(src))
    return c.flops, c.calls


def floor_estimate() -> dict[str, Any]:
    """Flops per RK4 stage of the plant and RASMC, and the time they need at peak."""
    from jibsway.controllers import rasmc, sliding
    from jibsway.model import _generated, affine, kernels

    parts = {
        "mass_and_bias (plant)": _generated.mass_and_bias,
        "crane_solve (plant)": kernels.crane_solve,
        "friction (plant)": kernels.friction,
        "mass_and_bias (controller)": _generated.mass_and_bias,
        "affine_terms": affine.affine_terms,
        "crane_inverse": kernels.crane_inverse,
        "pinv_apply": sliding.pinv_apply,
        "rasmc_eval": rasmc.rasmc_eval,
    }
    flops = 0.0
    calls = 0.0
    detail = {}
    for name, fn in parts.items():
        f, c = _count(fn)
        detail[name] = {"flops": f, "math_calls": c}
        flops += f
        calls += c
    flops += 2 * 27 + 27  # the RK4 stage update and the final combination over 27 states
    stages = 4 * 15000
    ghz = 2.6
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("cpu MHz"):
                ghz = float(line.split(":")[1]) / 1000.0
                break
    except OSError:
        pass
    peak = 4.0 * ghz * 1e9  # 2 FMA units x 2 flops, scalar
    return {
        "flops_per_stage": flops,
        "math_calls_per_stage": calls,
        "flops_per_run": flops * stages,
        "floor_ms_per_run_scalar_peak": 1e3 * flops * stages / peak,
        "math_calls_ms_per_run_at_8ns": 1e3 * calls * stages * 8e-9,
        "clock_ghz": ghz,
        "parts": detail,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="400 runs, fewer repeats")
    parser.add_argument("--runs", type=int, default=None)
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args(argv)
    runs = args.runs or (400 if args.quick else 10_000)
    loop = bench_loop(5 if args.quick else 20)
    one = bench_batch_one_thread(3 if args.quick else 8)
    sweep = bench_sweep(runs)
    floor = floor_estimate()
    out = {"sweep": sweep, "batch_one_thread": one, "loop": loop, "floor": floor}
    print(f"jibsway sweep benchmark: fig2 RASMC, 15 s at 1 ms, continuous ({sys.platform})")
    print(
        f"  sweep of {runs} runs on {sweep['cores']} cores: {sweep['wall_s']:.1f} s wall, "
        f"{sweep['runs_per_s']:.1f} runs/s, {sweep['runs_per_s_per_core']:.1f} runs/s/core "
        f"({sweep['ms_per_run_per_core']:.1f} ms per run per core)"
    )
    print(f"  batched engine, one thread: {one['median_ms_per_run']:.1f} ms per run (median)")
    print(
        f"  loop of load + simulate + table2_row: {loop['median_ms_per_run']:.1f} ms per run "
        f"(median); the sweep is {loop['median_ms_per_run'] / (1e3 / sweep['runs_per_s']):.1f}x "
        "faster in wall time"
    )
    print(
        f"  floor estimate: {floor['flops_per_stage']:.0f} flops and "
        f"{floor['math_calls_per_stage']:.0f} math-library calls per stage; "
        f"{floor['floor_ms_per_run_scalar_peak']:.2f} ms per run at the scalar FMA peak "
        f"({floor['clock_ghz']:.1f} GHz), ~{floor['math_calls_ms_per_run_at_8ns']:.1f} ms "
        "in math calls at 8 ns each"
    )
    rate = 10_000 / sweep["runs_per_s"]
    print(f"  10,000 runs at this rate: {rate:.0f} s (target: 30 s)")
    if args.json:
        args.json.write_text(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
