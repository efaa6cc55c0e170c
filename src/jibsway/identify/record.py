"""Synthetic records: a scenario run, logged as a crane's drives and sensors would log it.

``jibsway record SCENARIO --out FILE.csv`` simulates the scenario and writes, every
``every`` seconds, the time, the applied drive commands ``T, Fx, Fl`` and the chosen state
columns (SI, radians) with white Gaussian noise of standard deviation ``noise`` added
(seeded: the same arguments give the same file, bit for bit).  That is the record format of
``jibsway identify`` (:mod:`jibsway.identify.data`).

For the replay in a fit to reproduce the run exactly, record a scenario in sampled mode at
``control_dt = every``: its commands are then held between rows, as the replay holds them.
A continuous-mode controller changes its output within a row, which the record cannot show.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from ..engine import SimulationResult, simulate
from ..errors import InputError
from ..model.devices import STATE_NAMES
from ..scenario import Scenario

POSITIONS = ("alpha", "x", "l", "theta1", "theta2")


def synthetic_record(
    scenario: Scenario,
    *,
    duration: float | None = None,
    every: float = 0.01,
    noise: float = 2e-4,
    signals: tuple[str, ...] = POSITIONS,
    seed: int = 0,
) -> tuple[list[str], np.ndarray, SimulationResult]:
    """Simulate ``scenario`` and return the record's columns, rows and the noise-free run.

    Raises
    ------
    InputError
        For a sample period that is not a whole multiple of ``dt``, an unknown signal, or a
        negative noise level.
    """
    options = scenario.options
    if duration is not None:
        options = replace(options, duration=duration)
    dt = options.dt
    ratio = every / dt
    if (
        not (every > 0 and math.isfinite(ratio))
        or abs(ratio - round(ratio)) > 1e-9 * max(ratio, 1.0)
        or round(ratio) < 1
    ):
        raise InputError("--every", f"must be a whole multiple of dt ({dt:g} s), got {every:g}")
    if math.isfinite(options.duration) and every > options.duration:
        raise InputError(
            "--every", f"must be at most the duration ({options.duration:g} s), got {every:g}"
        )
    for s in signals:
        if s not in STATE_NAMES:
            raise InputError(
                "--signals", f"unknown signal {s!r}; allowed: {', '.join(STATE_NAMES)}"
            )
    if not (math.isfinite(noise) and noise >= 0):
        raise InputError("--noise", f"must be >= 0 (SI, rad), got {noise:g}")
    if not 0 <= seed <= 2**63 - 1:
        raise InputError("--seed", f"must be an integer in [0, 2**63 - 1], got {seed}")
    result = simulate(scenario.system, options)
    stride = round(ratio)
    rows = np.arange(0, result.t.size, stride)
    cols = np.array([STATE_NAMES.index(s) for s in signals], dtype=np.intp)
    rng = np.random.default_rng(np.random.SeedSequence(seed))
    measured = result.x[np.ix_(rows, cols)] + rng.normal(0.0, noise, (rows.size, cols.size))
    table = np.column_stack([result.t[rows], result.u[rows], measured])
    return ["t", "T", "Fx", "Fl", *signals], table, result
