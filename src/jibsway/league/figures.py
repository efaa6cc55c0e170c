"""Figures of a league (PNG); matplotlib is imported here only.

- ``league.png``: per metric (and the cost), each controller's median with its 95 %
  bootstrap interval;
- ``pairs.png``: per metric, the paired-difference matrix: cell (row a, column b) is
  coloured by ``sign(median(a - b)) * min(-log10 p, 10)`` (blue: the row is lower, so
  better; red: higher) and shows the median difference.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..figstyle import note_in_panel
from .compute import League
from .report import label
from .spec import COST, is_settling_time

_P_CAP = 10.0


def _grid(n: int) -> tuple[int, int]:
    cols = min(n, 4)
    return math.ceil(n / cols), cols


def plot_league(league: League, out_dir: Path) -> list[Path]:
    """Write ``league.png`` and ``pairs.png`` into ``out_dir``; return their paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir.mkdir(parents=True, exist_ok=True)
    spec = league.spec
    names = list(spec.names)
    metrics = [*spec.metrics, COST]
    k = len(names)
    table = league.table
    rows, cols = _grid(len(metrics))

    fig, axes = plt.subplots(
        rows, cols, figsize=(4.2 * cols, 0.35 * k * rows + 1.6 * rows), squeeze=False
    )
    for ax, m in zip(axes.flat, metrics, strict=False):
        sub = table[table["metric"] == m].set_index("controller").loc[names]
        med = sub["median"].to_numpy(dtype=float)
        low = sub["ci_low"].to_numpy(dtype=float)
        high = sub["ci_high"].to_numpy(dtype=float)
        y = np.arange(k)
        ok = np.isfinite(med)
        ax.errorbar(
            med[ok],
            y[ok],
            xerr=np.vstack([med[ok] - low[ok], high[ok] - med[ok]]),
            fmt="o",
            color="C0" if m != COST else "C3",
            capsize=3,
        )
        ax.set_yticks(y, names)
        ax.invert_yaxis()
        ax.set_title(label(m), fontsize="medium")
        if is_settling_time(m):  # a median at the run's length is a censored one: say so
            n = sub["n"].to_numpy(dtype=float)
            cut = sub["n_censored"].to_numpy(dtype=float)
            for i in np.flatnonzero(ok & (2 * cut >= n) & (n > 0)).tolist():
                ax.annotate(
                    f"{int(cut[i])} of {int(n[i])} never settled",
                    (med[i], y[i]),
                    xytext=(-6, 7),
                    textcoords="offset points",
                    ha="right",
                    fontsize="x-small",
                    color="0.35",
                )
        if not ok.any():
            note_in_panel(ax, "no controller has a value")
        pos = np.concatenate([low[ok], high[ok]])
        pos = pos[pos > 0]
        if pos.size and ok.all() and np.all(low[ok] > 0) and pos.max() / pos.min() > 100:
            ax.set_xscale("log")
        ax.grid(axis="x", alpha=0.3)
    for ax in list(axes.flat)[len(metrics) :]:
        ax.set_visible(False)
    fig.suptitle(f"{spec.path.name}: median and 95 % bootstrap CI over {league.draws} shared draws")
    fig.tight_layout()
    written = [_save(fig, out_dir / "league.png", plt)]

    pairs = league.pairs
    side = 0.5 * k + 1.6
    fig, axes = plt.subplots(
        rows,
        cols,
        figsize=(side * cols + 1.0, side * rows + 0.6),
        squeeze=False,
        constrained_layout=True,
    )
    mesh = None
    for ax, m in zip(axes.flat, metrics, strict=False):
        sub = pairs[pairs["metric"] == m]
        value = np.full((k, k), np.nan)
        text = [["" for _ in range(k)] for _ in range(k)]
        for r in sub.to_dict("records"):
            i, j = names.index(r["controller_a"]), names.index(r["controller_b"])
            p, d = r["p_value"], r["median_diff"]
            if not (math.isfinite(p) and math.isfinite(d)):
                continue
            strength = min(-math.log10(max(p, 1e-300)), _P_CAP)
            value[i, j] = math.copysign(strength, d) if d != 0 else 0.0
            value[j, i] = -value[i, j]
            text[i][j], text[j][i] = f"{d + 0.0:.2g}", f"{0.0 - d:.2g}"  # no "-0"
        mesh = ax.imshow(value, cmap="RdBu_r", vmin=-_P_CAP, vmax=_P_CAP)
        for i in range(k):
            for j in range(k):
                if text[i][j]:
                    dark = abs(value[i, j]) > 0.6 * _P_CAP
                    ax.text(
                        j,
                        i,
                        text[i][j],
                        ha="center",
                        va="center",
                        fontsize=6,
                        color="white" if dark else "black",
                    )
        ax.set_xticks(range(k), names, rotation=60, ha="right", fontsize="small")
        ax.set_yticks(range(k), names, fontsize="small")
        ax.set_title(label(m), fontsize="medium")
        diffs = sub["median_diff"].to_numpy(dtype=float)
        if is_settling_time(m) and diffs.size and np.all(diffs[np.isfinite(diffs)] == 0):
            ax.set_title(
                f"{label(m)}\nall 0: most runs never settled (counted at the run's length)",
                fontsize="small",
            )
    for ax in list(axes.flat)[len(metrics) :]:
        ax.set_visible(False)
    fig.suptitle(
        "paired differences, row minus column: median over the draws (text); "
        "colour: sign x -log10 Wilcoxon p (blue: row lower)"
    )
    if mesh is not None:
        fig.colorbar(mesh, ax=axes.ravel().tolist(), shrink=0.5, label="sign x -log10 p")
    written.append(_save(fig, out_dir / "pairs.png", plt))
    return written


def _save(fig: object, path: Path, plt: object) -> Path:
    fig.savefig(path, dpi=110)  # type: ignore[attr-defined]
    plt.close(fig)  # type: ignore[attr-defined]
    return path
