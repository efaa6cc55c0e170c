"""Metrics derived from a run's Table 2 metrics, and the numbers fits and tuning score.

The derived metrics combine columns of :data:`~jibsway.analysis.metrics.METRIC_NAMES`:

- ``reaching_time_s``: the largest ``t_r`` of the three actuated axes (NaN if one never
  settles), the paper's "maximum of reaching time";
- ``positioning_time_s``: the larger ``t_r`` of the jib and the trolley (NaN if one never
  settles), what C5 means by LQR "barely positions";
- ``input_settling_time_s``: the largest ``t_c`` of the three inputs;
- ``largest_swing_deg``: ``max(theta1m, theta2m)``;
- ``residual_swing_deg``: the largest swing after the reference ends.

:func:`score` is the value ``jibsway identify`` and ``jibsway tune`` use: a time that
is never reached within the run (NaN) counts as the run's duration, the latest it could
have been, so a run that does not settle scores worse than one that settles at the end.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

from .metrics import METRIC_NAMES

# name -> (the columns it combines, whether one NaN column makes it NaN)
DERIVED_METRICS: dict[str, tuple[tuple[str, ...], bool]] = {
    "reaching_time_s": (("t_r_alpha", "t_r_x", "t_r_l"), True),
    "positioning_time_s": (("t_r_alpha", "t_r_x"), True),
    "input_settling_time_s": (("t_c_alpha", "t_c_x", "t_c_l"), True),
    "largest_swing_deg": (("theta1m_deg", "theta2m_deg"), False),
    "residual_swing_deg": (("theta1_residual_deg", "theta2_residual_deg"), False),
}

SCORE_NAMES: tuple[str, ...] = (*METRIC_NAMES, *DERIVED_METRICS)
"""Every metric name a fit target or a tuning objective may use."""

TIME_NAMES: frozenset[str] = frozenset(
    n for n in SCORE_NAMES if n.startswith(("t_r_", "t_c_")) or n.endswith("_time_s")
)
"""The metrics that are times, NaN when never reached."""


def metric(metrics: Mapping[str, float], name: str) -> float:
    """The metric ``name`` of a run (Table 2 or derived); NaN where it is undefined."""
    if name in DERIVED_METRICS:
        columns, strict = DERIVED_METRICS[name]
        values = [float(metrics.get(c, math.nan)) for c in columns]
        if strict and any(math.isnan(v) for v in values):
            return math.nan
        finite = [v for v in values if not math.isnan(v)]
        return max(finite) if finite else math.nan
    return float(metrics.get(name, math.nan))


def score(metrics: Mapping[str, float], name: str, duration: float) -> float:
    """:func:`metric`, with a time never reached within the run counted as ``duration``."""
    value = metric(metrics, name)
    if math.isnan(value) and name in TIME_NAMES:
        return float(duration)
    return value
