"""Benchmark: a real-scale crane's move against the laboratory's fig2, per simulated second.

Run from the repository root::

    python benchmarks/bench_scale.py [--repeats N]

The workloads, each a chunk of 16 runs whose payloads differ a little (as a sweep's do),
through :func:`jibsway.engine.batch.run_many` on one thread after a warm-up that compiles or
loads the compile cache; printed as CPU milliseconds per simulated second of one run (the
median of ``--repeats`` chunks), in the lanes (``policy="auto"``) and one run at a time
(``policy="never"``, the single-run loop, the usual way):

- ``paper/fig2`` with RASMC: 15 s at dt = 1 ms, the laboratory crane;
- ``cranes/potain_mdt178_gslqi``: fig2's task at the scale of the 60 m flat-top, 120 s at
  dt = 5 ms, rigid rope; and on the elastic rope of ``scenarios/league/mdt178_elastic.toml``
  (the lanes refuse that rope: one run at a time only);
- ``cranes/potain_mdt178_rasmc``: the same with RASMC at dt = 1 ms, rigid and elastic.
"""

from __future__ import annotations

import argparse
import statistics
import time

ELASTIC = (
    'rope.model="elastic"',
    "rope.stiffness_EA=8.0e6",
    "rope.damping_ratio=0.02",
    "rope.drum_mass=1000.0",
)
CASES = (
    ("paper/fig2 rasmc", "paper/fig2", ('controller.kind="rasmc"',), 1.0),
    ("mdt178 gslqi rigid", "cranes/potain_mdt178_gslqi", (), 1500.0),
    ("mdt178 gslqi elastic", "cranes/potain_mdt178_gslqi", ELASTIC, 1500.0),
    ("mdt178 rasmc rigid", "cranes/potain_mdt178_rasmc", (), 1500.0),
    ("mdt178 rasmc elastic", "cranes/potain_mdt178_rasmc", ELASTIC, 1500.0),
)


def per_second_ms(name: str, sets: tuple[str, ...], mass: float, policy: str, repeats: int):
    """CPU ms per simulated second of one run (median of chunks), or None off the lanes."""
    from jibsway.engine import batch
    from jibsway.scenario import load

    scs = [load(name, [*sets, f"plant.m={mass * (1.0 + 0.01 * i)}"]) for i in range(16)]
    systems = [s.system for s in scs]
    options = [s.options for s in scs]
    duration = float(scs[0].resolved["duration"])
    first = batch.run_many(systems[:1], options[:1], policy=policy)  # warm-up
    if policy == "auto" and first[0].engine != "lanes":
        return None
    times = []
    for _ in range(repeats):
        t0 = time.thread_time()
        out = batch.run_many(systems, options, policy=policy)
        times.append(1e3 * (time.thread_time() - t0) / (len(systems) * duration))
        assert {o.engine for o in out} == {"lanes" if policy == "auto" else "single"}
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    print("CPU ms per simulated second of one run, median of chunks of 16 runs")
    print("| workload | lanes | one at a time |")
    print("| --- | --- | --- |")
    for label, name, sets, mass in CASES:
        lanes = per_second_ms(name, sets, mass, "auto", args.repeats)
        single = per_second_ms(name, sets, mass, "never", args.repeats)
        shown = "refused" if lanes is None else f"{lanes:.3f}"
        print(f"| {label} | {shown} | {single:.3f} |", flush=True)


if __name__ == "__main__":
    main()
