"""Benchmark: environment steps per second of jibsway/TowerCrane-v0 against CartPole-v1.

Run from the repository root::

    python benchmarks/bench_gym.py            # full run (about half a minute)
    python benchmarks/bench_gym.py --quick    # fewer steps and repeats, for smoke testing

What is measured, in one process: every environment is made with ``gymnasium.make`` (so
each carries gymnasium's default wrappers: order enforcing, the passive checker and, for
CartPole, the time limit), reset with a seed, then stepped ``--steps`` times with actions
drawn beforehand, resetting whenever an episode ends (resets are counted in the time).
The figure is steps / wall time, the median over ``--repeats`` repeats after a warm-up
repeat that compiles (or loads) jibsway's kernels.

* TowerCrane-v0, pure action: the packaged scenario (the paper's task, continuous RK4 at
  dt = 1 ms), control_dt = 10 ms, so one step is ten RK4 steps of the compiled engine;
  actions are small random commands around the hoist's holding force.
* TowerCrane-v0, residual on RASMC: the same with ``base_controller="rasmc"`` (RASMC
  evaluated at every RK4 stage) and a zero residual.
* CartPole-v1: gymnasium's own, random actions (its episodes are short, so it resets often).
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import time
from collections.abc import Callable
from typing import Any

import gymnasium
import numpy as np

import jibsway.envs  # noqa: F401  (registers jibsway/TowerCrane-v0)

CONTROL_DT = 0.01


def steps_per_second(
    make: Callable[[], gymnasium.Env], actions: np.ndarray, repeats: int
) -> list[float]:
    """Steps per second of ``repeats`` runs of ``len(actions)`` steps (after a warm-up)."""
    env = make()
    rates = []
    for rep in range(repeats + 1):
        env.reset(seed=rep)
        t0 = time.perf_counter()
        for a in actions:
            _, _, term, trunc, _ = env.step(a)
            if term or trunc:
                env.reset()
        elapsed = time.perf_counter() - t0
        if rep > 0:  # the first repeat compiles or loads the kernels
            rates.append(len(actions) / elapsed)
    env.close()
    return rates


def _episodes(make: Callable[[], gymnasium.Env], actions: np.ndarray) -> int:
    """Episodes begun in one pass over ``actions`` (each reset costs time too)."""
    env = make()
    env.reset(seed=0)
    n = 1
    for a in actions:
        _, _, term, trunc, _ = env.step(a)
        if term or trunc:
            env.reset()
            n += 1
    env.close()
    return n


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer steps and repeats")
    parser.add_argument("--steps", type=int, default=None, help="steps per repeat")
    parser.add_argument("--repeats", type=int, default=None, help="timed repeats")
    parser.add_argument("--json", help="also write the numbers to this JSON file")
    args = parser.parse_args()
    steps = args.steps or (2000 if args.quick else 20000)
    repeats = args.repeats or (3 if args.quick else 7)
    rng = np.random.default_rng(0)
    crane_actions = rng.uniform(-1.0, 1.0, (steps, 3)) * [1.0, 1.0, 1.0] + [0.0, 0.0, -9.8]
    cases: dict[str, tuple[Callable[[], gymnasium.Env], np.ndarray]] = {
        "TowerCrane-v0, action = [T, Fx, Fl]": (
            lambda: gymnasium.make("jibsway/TowerCrane-v0", control_dt=CONTROL_DT),
            crane_actions,
        ),
        "TowerCrane-v0, residual on rasmc": (
            lambda: gymnasium.make(
                "jibsway/TowerCrane-v0", base_controller="rasmc", control_dt=CONTROL_DT
            ),
            np.zeros((steps, 3)),
        ),
        "CartPole-v1": (
            lambda: gymnasium.make("CartPole-v1"),
            rng.integers(0, 2, steps),
        ),
    }
    results: dict[str, Any] = {}
    for name, (make, actions) in cases.items():
        rates = steps_per_second(make, actions, repeats)
        results[name] = {"median_steps_per_s": statistics.median(rates), "all": rates}
        results[name]["episodes"] = _episodes(make, actions)
    cart = results["CartPole-v1"]["median_steps_per_s"]
    print(f"env steps per second, control_dt = {CONTROL_DT * 1e3:g} ms for TowerCrane-v0 ")
    print(f"({steps} steps x {repeats} repeats, medians; {platform.processor() or 'cpu'})\n")
    head = f"| {'environment':<38} | {'steps/s':>9} | {'us/step':>8} | {'vs CartPole':>11} |"
    print(head + f" {'episodes':>8} |")
    print(f"|{'-' * 40}|{'-' * 10}:|{'-' * 9}:|{'-' * 12}:|{'-' * 9}:|")
    for name, r in results.items():
        rate = r["median_steps_per_s"]
        row = f"| {name:<38} | {rate:>9.0f} | {1e6 / rate:>8.1f} | {rate / cart:>10.2f}x |"
        print(row + f" {r['episodes']:>8} |")
    if args.json:
        meta = {"steps": steps, "repeats": repeats, "python": platform.python_version()}
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump({"meta": meta, "results": results}, fh, indent=2)


if __name__ == "__main__":
    main()
