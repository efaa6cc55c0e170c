"""Seeing runs: the 3-D browser view (``jibsway view``) and animations (``animate``).

The names below are loaded on first use, so importing ``jibsway.view.cli`` (which
``jibsway --help`` does) loads argparse only; plotly and matplotlib are imported by the
functions that draw.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .animate import animate_runs
    from .data import ViewRun, load_view_run, payload_positions
    from .html import view_html

_WHERE = {
    "ViewRun": "data",
    "load_view_run": "data",
    "payload_positions": "data",
    "view_html": "html",
    "animate_runs": "animate",
}
__all__ = ["ViewRun", "animate_runs", "load_view_run", "payload_positions", "view_html"]


def __getattr__(name: str) -> Any:
    if name in _WHERE:
        return getattr(importlib.import_module(f".{_WHERE[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
