"""What every jibsway figure does the same way: legends outside the data, notes in
panels that have no data.  matplotlib objects are passed in; nothing here imports it.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any


def legend_outside(
    fig: Any,
    axes: Iterable[Any] | None = None,
    ncol: int | None = None,
    single: bool = False,
) -> Any:
    """One legend for the whole figure, below the panels.

    The handles of ``axes`` (default: every axes of ``fig``) are merged by label, so a
    curve drawn in several panels appears once.  The figure must use the constrained
    layout, which makes room for a legend placed ``outside``; it then never hides a curve,
    the title or another legend.  A legend of one entry is left out unless ``single``.
    """
    seen: dict[str, Any] = {}
    for ax in axes if axes is not None else fig.axes:
        for handle, label in zip(*ax.get_legend_handles_labels(), strict=True):
            if label and not label.startswith("_") and label not in seen:
                seen[label] = handle
    if not seen or (len(seen) == 1 and not single):
        return None
    n = len(seen)
    cols = ncol or min(n, 4 if max(len(s) for s in seen) > 22 else 6)
    return fig.legend(
        list(seen.values()),
        list(seen),
        loc="outside lower center",
        ncol=cols,
        fontsize="small",
        frameon=False,
    )


def note_in_panel(ax: Any, text: str) -> None:
    """Write ``text`` in the middle of a panel that has nothing to show, and why."""
    ax.text(
        0.5,
        0.5,
        text,
        transform=ax.transAxes,
        ha="center",
        va="center",
        fontsize="small",
        color="0.35",
        wrap=True,
    )
