"""The rope in the MDT 178 leagues: what the elastic rope carries, and where it goes slack.

Run from the repository root (a few minutes of one core)::

    python docs/rope_study.py [SAMPLES]

Every run of ``scenarios/league/mdt178.toml`` (rigid rope) and of
``scenarios/league/mdt178_elastic.toml`` (the same draws on an elastic rope) over the first
``SAMPLES`` draws (all 100 by default), simulated alone with its trajectory, gives per
controller: the largest rope tension over the payload's weight (the dynamic factor a crane's
rope and hoist are rated with), the smallest tension over the weight (below 0 the rigid rope
pushes; the elastic one is slack at 0), the runs with a slack or pushing sample, and the
elastic rope's time slack.  The run's own samples are used up to its end (a failed run's
last sample is where it stopped).  It prints the table of ``docs/guide/cranes.md``.
"""

from __future__ import annotations

import sys
from collections import defaultdict

import numpy as np

from jibsway.campaign.spec import load_spec
from jibsway.engine import simulate
from jibsway.scenario.loader import build

LEAGUES = {
    "rigid": "scenarios/league/mdt178.toml",
    "elastic": "scenarios/league/mdt178_elastic.toml",
}
EXTRA = frozenset({"cost", "bootstrap", "metrics"})


def rope_rows(path: str, samples: int) -> dict[str, list[tuple[float, float, float]]]:
    """Per controller, per run: (largest T / (m g), smallest T / (m g), time slack [s])."""
    spec = load_spec(path, extra_keys=EXTRA)
    out: dict[str, list[tuple[float, float, float]]] = defaultdict(list)
    for run in spec.runs():
        if run.sample >= samples:
            break
        doc = spec.document(run)
        sc = build(doc)
        result = simulate(sc.system, sc.options)
        weight = doc["plant"]["m"] * doc["plant"]["g"]
        T = result.column("rope_tension")
        dt = float(result.t[1] - result.t[0])
        out[run.controller].append(
            (float(T.max() / weight), float(T.min() / weight), float(np.sum(T <= 0.0) * dt))
        )
    return out


def main(samples: int) -> None:
    print(f"first {samples} draws of each league; T / (m g): median [largest] of the runs")
    print()
    print(
        "| controller | rigid: peak | rigid: least | pushing runs "
        "| elastic: peak | elastic: least | slack runs | time slack [s] |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    rows = {name: rope_rows(path, samples) for name, path in LEAGUES.items()}
    for ctrl, rigid in rows["rigid"].items():
        r = np.array(rigid)
        e = np.array(rows["elastic"][ctrl])
        print(
            f"| {ctrl} | {np.median(r[:, 0]):.3f} [{r[:, 0].max():.3f}] "
            f"| {np.median(r[:, 1]):.3f} [{r[:, 1].min():.3f}] | {int(np.sum(r[:, 1] < 0))} "
            f"| {np.median(e[:, 0]):.3f} [{e[:, 0].max():.3f}] "
            f"| {np.median(e[:, 1]):.3f} [{e[:, 1].min():.3f}] | {int(np.sum(e[:, 2] > 0))} "
            f"| {e[:, 2].sum():.3f} |"
        )


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 100)
