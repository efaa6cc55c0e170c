"""Benchmark of ``jibsway tune``: the shipped PD study, its storage in both SQLite modes.

Run from the repository root::

    python benchmarks/bench_tune.py                  # the shipped 60 trials, once per mode
    python benchmarks/bench_tune.py --trials 20 --repeats 3
    python benchmarks/bench_tune.py --json out.json

Measured in one process, after a warm-up tune of 2 trials (the compile), the modes
interleaved, medians over repeats: wall and CPU seconds (every thread) of
:func:`jibsway.tune.study.run_tune` on ``scenarios/tune/pd_payload_rope.toml``:

1. ``fsync``: SQLite's default rollback journal with ``synchronous = FULL``, as optuna
   opens it (every commit waits for the disk);
2. ``wal``: the study's own connection (:class:`jibsway.tune.study.StudyConnection`:
   write-ahead log, ``synchronous = NORMAL``).

The two must give the same trials (parameters and values, bit for bit); the benchmark
checks it.  On a version without ``StudyConnection`` only the first mode runs, so two
versions can be timed in turn (each with its own ``PYTHONPATH``).
"""

from __future__ import annotations

import argparse
import json
import sqlite3
import statistics
import tempfile
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
SPEC = ROOT / "scenarios" / "tune" / "pd_payload_rope.toml"


class _Default(sqlite3.Connection):
    """SQLite as optuna opens it: no pragmas."""


def _tune(trials: int, mode: str, tmp: Path) -> tuple[float, float, list[Any]]:
    from jibsway.tune import study as study_mod
    from jibsway.tune.spec import load_spec

    spec = replace(load_spec(SPEC), trials=trials)
    own = getattr(study_mod, "StudyConnection", None)
    if own is not None and mode == "fsync":
        study_mod.StudyConnection = _Default  # type: ignore[misc]
    try:
        wall, cpu = time.perf_counter(), time.process_time()
        out = study_mod.run_tune(spec, tmp / f"{mode}-{time.monotonic_ns()}")
        wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    finally:
        if own is not None:
            study_mod.StudyConnection = own  # type: ignore[misc]
    trials_seen = [(t.number, t.value, dict(t.params)) for t in out.study.get_trials()]
    return wall, cpu, trials_seen


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=60)
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--json", default=None)
    args = parser.parse_args()
    from jibsway.tune import study as study_mod

    modes = ["fsync", "wal"] if hasattr(study_mod, "StudyConnection") else ["fsync"]
    times: dict[str, list[tuple[float, float]]] = {m: [] for m in modes}
    with tempfile.TemporaryDirectory() as name:
        tmp = Path(name)
        _tune(2, modes[-1], tmp)  # the compile, and optuna's imports
        reference = None
        for _ in range(args.repeats):
            for mode in modes:
                wall, cpu, seen = _tune(args.trials, mode, tmp)
                times[mode].append((wall, cpu))
                if reference is None:
                    reference = seen
                elif seen != reference:
                    raise SystemExit(f"the {mode} study differs from the first one")
    result = {
        m: {
            "wall_s_median": statistics.median(w for w, _ in v),
            "cpu_s_median": statistics.median(c for _, c in v),
            "each": v,
        }
        for m, v in times.items()
    }
    for m, r in result.items():
        print(
            f"{m:6s} {args.trials} trials: {r['wall_s_median']:.1f} s wall, "
            f"{r['cpu_s_median']:.1f} s CPU (median of {args.repeats})"
        )
    if len(modes) == 2:
        print("the same trials in both modes, bit for bit")
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
