"""Running a sweep: the campaign runner (:mod:`jibsway.campaign.runner`) on its spec."""

from __future__ import annotations

from ..campaign.runner import SweepOutcome, columns, run_sweep

__all__ = ["SweepOutcome", "columns", "run_sweep"]
