"""Analysis of trajectories: metrics are pure functions of a result."""

from __future__ import annotations

from typing import Any

__all__ = ["basic_metrics"]


def __getattr__(name: str) -> Any:
    # lazy, so that importing a submodule (a CLI module at parser build) stays light
    if name == "basic_metrics":
        from .metrics import basic_metrics

        return basic_metrics
    raise AttributeError(name)
