"""Benchmark of the league's statistics against the usual way of computing them.

Run from the repository root::

    python benchmarks/bench_league.py                # n = 400 draws, 10,000 resamples
    python benchmarks/bench_league.py --quick        # n = 100, 2,000 resamples
    python benchmarks/bench_league.py --json out.json
    python benchmarks/bench_league.py --runs 40      # the shipped league's runs, 40 draws
    python benchmarks/bench_league.py --controllers  # per entry, 16 draws: lanes vs single

Measured in one process, medians over repeats, on the same synthetic paired data:

1. :func:`jibsway.analysis.stats.paired_bootstrap` (percentile interval of the median
   difference and the Wilcoxon p);
2. the usual way: ``scipy.stats.bootstrap((d,), np.median, method="percentile",
   vectorized=True)`` on the same differences plus ``scipy.stats.wilcoxon``;
3. the whole league's statistics, :func:`jibsway.league.compute.compute_league`, on a
   synthetic table the size of the shipped league (6 controllers, 9 metrics).

With ``--runs DRAWS``, instead: the runs of the shipped league
(``scenarios/league/paper.toml``, every one of its controllers) on DRAWS draws through the campaign
runner on every core (threads), after a warm-up league of 2 draws (the compile): wall and
CPU seconds of the process (every thread), and with ``--table PATH`` the runs' table, to
compare two versions' results.  Run two versions interleaved (each with its own
``PYTHONPATH``) for a before/after.

paired_bootstrap draws scipy.stats.bootstrap's resamples itself (the same stream and
batches, scipy's intervals bit for bit on the same seed) and finds each resample's median
by counting ranks; the usual way here runs on a fresh generator and scipy's default
batches, so the two intervals agree only to the bootstrap's own Monte Carlo error. The
benchmark prints both.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _median_time(fn: Any, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        started = time.perf_counter()
        fn()
        times.append(time.perf_counter() - started)
    return statistics.median(times)


def bench_pair(n: int, n_boot: int, repeats: int) -> dict[str, Any]:
    """One paired comparison, ours against scipy's bootstrap + wilcoxon."""
    from scipy import stats

    from jibsway.analysis.stats import paired_bootstrap

    rng = np.random.default_rng(0)
    a = rng.lognormal(size=n)
    b = a + 0.1 + rng.normal(scale=0.3, size=n)

    def ours() -> Any:
        return paired_bootstrap(a, b, n_boot=n_boot, seed=1)

    def usual() -> Any:
        d = a - b
        ci = stats.bootstrap(
            (d,),
            np.median,
            n_resamples=n_boot,
            method="percentile",
            vectorized=True,
            rng=np.random.default_rng(1),
        ).confidence_interval
        return ci, stats.wilcoxon(d, zero_method="pratt").pvalue

    mine, theirs = ours(), usual()
    return {
        "n": n,
        "n_boot": n_boot,
        "ours_s": _median_time(ours, repeats),
        "scipy_s": _median_time(usual, repeats),
        "ours_ci": [mine.low, mine.high],
        "scipy_ci": [float(theirs[0].low), float(theirs[0].high)],
        "same_p": bool(mine.p_value == theirs[1]),
    }


_SPEC = """
scenario = "base.toml"
controllers = ["pd", "lqr", "asrc", "smc", "rasmc", {{ name = "pd2", kind = "pd" }}]
samples = {n}
seed = 1
metrics = ["reaching_time_s", "largest_swing_deg", "residual_swing_deg", "e_s_alpha_deg",
           "e_s_x_m", "e_s_l_m", "T_effort", "Fx_effort", "Fl_effort"]
[vary]
"plant.m" = {{ uniform = [0.5, 2.0] }}
[bootstrap]
resamples = {n_boot}
"""


def bench_league(n: int, n_boot: int, repeats: int) -> dict[str, Any]:
    """The whole league's statistics on a synthetic table of the shipped size."""
    sys.path.insert(0, str(ROOT / "tests"))
    from test_league import _fake_table

    from jibsway.analysis.metrics import METRIC_NAMES
    from jibsway.league.compute import compute_league
    from jibsway.league.spec import load_league

    with tempfile.TemporaryDirectory() as tmp:
        (Path(tmp) / "base.toml").write_text("duration = 15.0\n")
        path = Path(tmp) / "league.toml"
        path.write_text(_SPEC.format(n=n, n_boot=n_boot))
        league = load_league(path)
        noise = np.random.default_rng(2).lognormal(size=(len(league.names), n, len(METRIC_NAMES)))

        def value(name: str, c: int, s: int) -> float:
            return float(noise[c, s, METRIC_NAMES.index(name)])

        table = _fake_table(league, value)
        wall = _median_time(lambda: compute_league(league, table), repeats)
    return {"draws": n, "controllers": 6, "metrics": 9, "n_boot": n_boot, "wall_s": wall}


def _run_sweep() -> Any:
    try:
        from jibsway.campaign.runner import run_sweep
    except ImportError:  # a version before campaign/
        from jibsway.sweep.runner import run_sweep  # type: ignore[no-redef]
    return run_sweep


def bench_runs(draws: int, workers: int | None, table: str | None) -> dict[str, Any]:
    """The shipped league's runs on ``draws`` draws: wall and process CPU seconds."""
    import os

    from jibsway.league.spec import load_league

    try:
        from jibsway.campaign.spec import CommandLine
    except ImportError:
        from jibsway.sweep.spec import CommandLine  # type: ignore[no-redef]

    run_sweep = _run_sweep()
    path = ROOT / "src" / "jibsway" / "scenarios" / "league" / "paper.toml"
    with tempfile.TemporaryDirectory() as tmp:
        run_sweep(load_league(path, CommandLine(samples=2)).sweep, Path(tmp) / "warm", workers)
        spec = load_league(path, CommandLine(samples=draws)).sweep
        wall, cpu = time.perf_counter(), time.process_time()
        outcome = run_sweep(spec, Path(tmp) / "runs", workers)
        wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    if table:
        outcome.table.to_parquet(table, index=False)
    engines = outcome.table["engine"].value_counts().to_dict()
    return {
        "draws": draws,
        "runs": len(outcome.table),
        "workers": workers or os.cpu_count(),
        "wall_s": wall,
        "cpu_s": cpu,
        "engines": {str(k): int(v) for k, v in engines.items()},
    }


def bench_controllers(repeats: int) -> list[dict[str, Any]]:
    """Per entry of the shipped league: its first 16 draws (one lane block) through the
    batched engine, in lanes and on the single-run loop (``policy="never"``, the usual
    way: one run after another), CPU ms per run of one thread, medians of ``repeats``; and
    the scenario build per run (the campaign does it for every run)."""
    import statistics

    from jibsway.analysis.metrics import table2_row
    from jibsway.engine.batch import run_many
    from jibsway.league.spec import load_league
    from jibsway.scenario.loader import build

    path = ROOT / "src" / "jibsway" / "scenarios" / "league" / "paper.toml"
    spec = load_league(path).sweep
    by: dict[str, list[Any]] = {}
    for run in spec.runs():
        by.setdefault(run.controller, []).append(run)
    rows = []
    for name, runs in by.items():
        runs = runs[:16]
        t0 = time.thread_time()
        scs = [
            build(spec.document(r), str(spec.scenario_path), spec.scenario_path.parent)
            for r in runs
        ]
        built = 1e3 * (time.thread_time() - t0) / len(runs)
        systems = [s.system for s in scs]
        options = [s.options for s in scs]
        times: dict[str, list[float]] = {"auto": [], "never": []}
        for policy in times:
            run_many(systems, options, table2_row, policy=policy)  # warm-up: compile or load
        for _ in range(repeats):
            for policy in times:
                t0 = time.thread_time()
                run_many(systems, options, table2_row, policy=policy)
                times[policy].append(1e3 * (time.thread_time() - t0) / len(runs))
        lane, single = (statistics.median(times[p]) for p in ("auto", "never"))
        rows.append({"controller": name, "build_ms": built, "lanes_ms": lane, "single_ms": single})
        print(
            f"{name:18s} build {built:6.2f}  lanes {lane:7.2f}  single {single:7.2f} ms/run: "
            f"{single / lane:5.1f}x",
            flush=True,
        )
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--json", default=None)
    parser.add_argument("--runs", type=int, default=None, metavar="DRAWS")
    parser.add_argument("--workers", type=int, default=None)
    parser.add_argument("--table", default=None)
    parser.add_argument("--controllers", action="store_true", help="per entry: lanes vs single")
    args = parser.parse_args()
    if args.controllers:
        rows = bench_controllers(3)
        if args.json:
            Path(args.json).write_text(json.dumps(rows, indent=2))
        return
    if args.runs is not None:
        runs = bench_runs(args.runs, args.workers, args.table)
        print(
            f"the shipped league, {runs['draws']} draws ({runs['runs']} runs) on "
            f"{runs['workers']} threads: {runs['wall_s']:.1f} s wall, {runs['cpu_s']:.1f} s "
            f"CPU; engines {runs['engines']}"
        )
        if args.json:
            Path(args.json).write_text(json.dumps(runs, indent=2))
        return
    n, n_boot, repeats = (100, 2000, 3) if args.quick else (400, 10_000, 7)
    pair = bench_pair(n, n_boot, repeats)
    league = bench_league(n, n_boot, 3)
    print(
        f"one paired comparison, n = {n}, {n_boot} resamples (median of {repeats}):\n"
        f"  jibsway paired_bootstrap       {1e3 * pair['ours_s']:8.1f} ms  "
        f"CI [{pair['ours_ci'][0]:.4f}, {pair['ours_ci'][1]:.4f}]\n"
        f"  scipy bootstrap + wilcoxon        {1e3 * pair['scipy_s']:8.1f} ms  "
        f"CI [{pair['scipy_ci'][0]:.4f}, {pair['scipy_ci'][1]:.4f}]\n"
        f"  same Wilcoxon p: {pair['same_p']}\n"
        f"the league's statistics, {league['controllers']} controllers x {league['metrics']} "
        f"metrics + cost, {n} draws: {league['wall_s']:.2f} s (median of 3)"
    )
    if args.json:
        Path(args.json).write_text(json.dumps({"pair": pair, "league": league}, indent=2))


if __name__ == "__main__":
    main()
