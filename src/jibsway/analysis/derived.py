"""The derived metrics and the fit and tune score, under the names the campaign modules
import (:mod:`jibsway.identify`, :mod:`jibsway.tune`, :mod:`jibsway.sweep`).

They are defined in :mod:`jibsway.analysis.metrics` (:data:`DERIVED_METRICS`,
:data:`SCORE_NAMES`, :data:`TIME_NAMES`, :func:`metric`, :func:`score`), beside the
metrics they combine; this module imports them from there and defines nothing.
"""

from __future__ import annotations

from .metrics import DERIVED_METRICS, SCORE_NAMES, TIME_NAMES, metric, score

__all__ = ["DERIVED_METRICS", "SCORE_NAMES", "TIME_NAMES", "metric", "score"]
