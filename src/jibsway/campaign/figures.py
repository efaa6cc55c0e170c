"""Figure saving shared by the campaign commands' figures."""

from __future__ import annotations

from pathlib import Path


def save_figure(fig: object, path: Path, plt: object) -> Path:
    """Write ``fig`` to ``path`` (110 dpi), close it and return ``path``."""
    fig.savefig(path, dpi=110)  # type: ignore[attr-defined]
    plt.close(fig)  # type: ignore[attr-defined]
    return path
