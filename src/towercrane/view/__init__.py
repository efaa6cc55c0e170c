"""Seeing runs: the 3-D browser view (``towercrane view``) and animations (``animate``).

Importing this package loads numpy only; plotly and matplotlib are imported by the
functions that draw.
"""

from __future__ import annotations

from .data import ViewRun, load_view_run, payload_positions
from .html import view_html

__all__ = ["ViewRun", "load_view_run", "payload_positions", "view_html"]
