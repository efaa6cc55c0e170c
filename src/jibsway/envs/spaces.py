"""Finite observation bounds of the environment, where the engine guarantees them.

The observation is the measured state (through the sensor model) and the reference.  A
bound is given only where it holds for every observation an episode can return; every
other entry keeps float32's range (finite, so that ``Box.sample`` works and ``check_env``
does not warn).

- ``theta2``: the engine ends a run before ``|theta2|`` reaches ``theta2_limit`` (89 deg
  by default), so ``|theta2| < theta2_limit`` at every sample.
- ``l``: the engine ends a run before the rope length reaches 0, so ``l > 0``.
- Limits of ``[events]`` set to ``"stop"`` (``rope_length``: ``l_min``, ``l_max``;
  ``trolley_range``: ``x_min``, ``x_max``; ``swing``: ``swing_warn`` on both angles): a run
  stops at the first sample past the limit, so the last observation lies past it by one
  integration step's motion at most.  That motion is bounded by ``max_rate * dt`` when
  ``diverged`` stops too (every earlier sample moved slower than ``max_rate``); the bound
  is the limit widened by twice that.  Without ``diverged = "stop"`` no such bound holds.
- The reference ``[r, r_dot, r_ddot]``: its extremes over the samples of the episode,
  when ``[vary]`` draws nothing (a drawn reference moves them).

Measured values carry the sensor model: with noise (unbounded) the state's bounds are
dropped; quantization widens them by half a count; a delay shows earlier samples, which
lie within the same bounds.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from ..scenario import Scenario

OBS_BOUND = float(np.finfo(np.float32).max)
"""The bound of an entry whose range is not known."""

_ALPHA, _X, _L, _TH1, _TH2 = range(5)


def observation_bounds(
    scenario: Scenario, n_obs: int, varied: bool
) -> tuple[np.ndarray, np.ndarray]:
    """``(low, high)`` of the observation of ``scenario``'s episodes (see the module).

    ``varied``: ``[vary]`` draws keys per episode, so the reference's bounds are not known.
    """
    system, options = scenario.system, scenario.options
    low = np.full(n_obs, -OBS_BOUND)
    high = np.full(n_obs, OBS_BOUND)
    if not varied:
        t = np.arange(options.n_steps + 1) * options.dt
        ref = system.reference.evaluate(t)  # (n, 9): what the observation shows at sample k
        span = np.maximum(np.abs(ref).max(axis=0), 1.0)
        slack = 1e-9 * span  # the kernel's arithmetic may differ from numpy's by an ulp or so
        low[10:19] = ref.min(axis=0) - slack
        high[10:19] = ref.max(axis=0) + slack
    if varied or system.sensor.noisy:
        return low, high
    limits = system.limits
    stops = dict(zip(("slack_rope", "rope_length", "trolley_range", "swing", "diverged"),
                     (a == "stop" for a in limits.actions), strict=True))  # fmt: skip
    quant = np.asarray(system.sensor.quantization, dtype=np.float64)[:5] / 2.0
    step = 2.0 * limits.max_rate * options.dt if stops["diverged"] else math.inf
    lo = np.full(5, -math.inf)
    hi = np.full(5, math.inf)
    lo[_L] = 0.0
    hi[_TH2] = options.theta2_limit
    lo[_TH2] = -options.theta2_limit
    if math.isfinite(step):
        if stops["rope_length"]:
            lo[_L] = max(lo[_L], limits.l_min - step)
            hi[_L] = limits.l_max + step
        if stops["trolley_range"]:
            lo[_X] = limits.x_min - step
            hi[_X] = limits.x_max + step
        if stops["swing"]:
            for i in (_TH1, _TH2):
                lo[i] = max(lo[i], -(limits.swing_warn + step))
                hi[i] = min(hi[i], limits.swing_warn + step)
    for i in range(5):
        if math.isfinite(lo[i]):
            low[i] = lo[i] - quant[i]
        if math.isfinite(hi[i]):
            high[i] = hi[i] + quant[i]
    return low, high
