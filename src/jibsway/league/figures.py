"""Figures of a league (PNG); matplotlib is imported here only.  Controllers appear in
rank order (best first) in every panel.

- ``league.png``: per metric, each controller's median with its 95 % bootstrap interval;
  the ranking's statistic, the mean composite cost, with its interval; the share of runs
  that reached the target with its Clopper-Pearson interval; and the Kaplan-Meier
  restricted mean reaching time with its interval;
- ``pairs.png``: two heat maps, row controller against column controller.  The composite
  cost: colour the matched-pairs rank-biserial correlation of cost(row) - cost(column)
  (blue: the row costs less), text the Holm-adjusted Wilcoxon p.  Reaching the target:
  colour the difference of the shares reached (row minus column; blue: the row reached
  more often), text the Holm-adjusted exact McNemar p.  A p below 0.05 is bold.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from ..campaign.figures import save_figure
from ..figstyle import note_in_panel
from .compute import ALPHA, League, pair_matrices
from .report import label, p_text
from .spec import is_settling_time


def _grid(n: int) -> tuple[int, int]:
    cols = min(n, 4)
    return math.ceil(n / cols), cols


def _interval_panel(
    ax: Any, names: list[str], est: np.ndarray, low: np.ndarray, high: np.ndarray, color: str
) -> np.ndarray:
    """Points with horizontal interval bars, one row per controller (the first on top)."""
    k = len(names)
    y = np.arange(k)
    ok = np.isfinite(est)
    ax.errorbar(
        est[ok],
        y[ok],
        xerr=np.vstack([est[ok] - low[ok], high[ok] - est[ok]]),
        fmt="o",
        color=color,
        capsize=3,
    )
    ax.set_yticks(y, names)
    ax.set_ylim(k - 0.5, -0.5)
    ax.grid(axis="x", alpha=0.3)
    if not ok.any():
        note_in_panel(ax, "no controller has a value")
    return ok


def plot_league(league: League, out_dir: Path) -> list[Path]:
    """Write ``league.png`` and ``pairs.png`` into ``out_dir``; return their paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir.mkdir(parents=True, exist_ok=True)
    spec = league.spec
    names = league.order
    k = len(names)
    table = league.table
    panels = [*spec.metrics, "mean cost", "reached", "rmst"]
    rows, cols = _grid(len(panels))
    pct = f"{100 * spec.level:g} %"

    fig, axes = plt.subplots(
        rows, cols, figsize=(4.2 * cols, 0.35 * k * rows + 1.6 * rows), squeeze=False
    )
    ranking = league.ranking.set_index("controller").loc[names]
    outcomes = league.outcomes.set_index("controller").loc[names]
    for ax, m in zip(axes.flat, panels, strict=False):
        if m == "mean cost":
            _interval_panel(
                ax,
                names,
                ranking["mean_cost"].to_numpy(dtype=float),
                ranking["mean_ci_low"].to_numpy(dtype=float),
                ranking["mean_ci_high"].to_numpy(dtype=float),
                "C3",
            )
            ax.set_title("mean composite cost (the ranking)", fontsize="medium")
            continue
        if m == "reached":
            _interval_panel(
                ax,
                names,
                100 * outcomes["rate"].to_numpy(dtype=float),
                100 * outcomes["rate_low"].to_numpy(dtype=float),
                100 * outcomes["rate_high"].to_numpy(dtype=float),
                "C2",
            )
            ax.set_xlim(-3, 103)
            ax.set_title(f"reached the target [%] ({pct} Clopper-Pearson)", fontsize="medium")
            continue
        if m == "rmst":
            _interval_panel(
                ax,
                names,
                outcomes["rmst_s"].to_numpy(dtype=float),
                outcomes["rmst_low"].to_numpy(dtype=float),
                outcomes["rmst_high"].to_numpy(dtype=float),
                "C4",
            )
            horizon = float(outcomes["horizon_s"].iloc[0]) if k else math.nan
            if math.isfinite(horizon):
                ax.axvline(horizon, color="0.5", ls=":", lw=1)
            ax.set_title(
                f"restricted mean reaching time [s]\n(Kaplan-Meier; unreached at {horizon:g} s)",
                fontsize="medium",
            )
            continue
        sub = table[table["metric"] == m].set_index("controller").loc[names]
        med = sub["median"].to_numpy(dtype=float)
        low = sub["ci_low"].to_numpy(dtype=float)
        high = sub["ci_high"].to_numpy(dtype=float)
        ok = _interval_panel(ax, names, med, low, high, "C0")
        ax.set_title(f"{label(m)} (median)", fontsize="medium")
        y = np.arange(k)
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
        pos = np.concatenate([low[ok], high[ok]])
        pos = pos[pos > 0]
        if pos.size and ok.all() and np.all(low[ok] > 0) and pos.max() / pos.min() > 100:
            ax.set_xscale("log")
    for ax in list(axes.flat)[len(panels) :]:
        ax.set_visible(False)
    fig.suptitle(
        f"{spec.path.name}: {league.draws} shared draws, controllers in rank order "
        f"(best on top); bars: {pct} intervals"
    )
    fig.tight_layout(rect=(0.0, 0.0, 1.0, 1.0 - 0.35 / fig.get_figheight()))  # the suptitle
    written = [save_figure(fig, out_dir / "league.png", plt)]
    written.append(save_figure(_pairs_figure(plt, league), out_dir / "pairs.png", plt))
    return written


def _pairs_figure(plt: Any, league: League) -> Any:
    names = league.order
    k = len(names)
    side = 0.55 * k + 2.2
    fig, axes = plt.subplots(
        1, 2, figsize=(2 * side + 1.6, side + 0.9), squeeze=False, layout="constrained"
    )
    matrices = pair_matrices(league)
    titles = {
        "cost": (
            "composite cost: rank-biserial r of row - column\n"
            "(blue: the row costs less); text: Wilcoxon p, Holm",
            "rank-biserial r (row - column)",
            "RdBu_r",
        ),
        "reached": (
            "reached the target: share of row - share of column\n"
            "(blue: the row reached more often); text: exact McNemar p, Holm",
            "difference of the shares reached",
            "RdBu",
        ),
    }
    for ax, (key, (effect, p)) in zip(axes.flat, matrices.items(), strict=True):
        title, bar, cmap = titles[key]
        image = ax.imshow(effect, cmap=cmap, vmin=-1.0, vmax=1.0)
        for i in range(k):
            for j in range(k):
                if i == j or not math.isfinite(p[i, j]):
                    continue
                dark = math.isfinite(effect[i, j]) and abs(effect[i, j]) > 0.6
                ax.text(
                    j,
                    i,
                    p_text(p[i, j]),
                    ha="center",
                    va="center",
                    fontsize=7,
                    fontweight="bold" if p[i, j] < ALPHA else "normal",
                    color="white" if dark else "black",
                )
        ax.set_xticks(range(k), names, rotation=60, ha="right", fontsize="small")
        ax.set_yticks(range(k), names, fontsize="small")
        ax.set_title(title, fontsize="medium")
        fig.colorbar(image, ax=ax, shrink=0.75, label=bar, ticks=np.linspace(-1, 1, 9))
    fig.suptitle(
        f"paired comparisons over {league.draws} draws, controllers in rank order; "
        f"bold: p (Holm) < {ALPHA:g}"
    )
    return fig
