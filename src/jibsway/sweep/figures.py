"""Figures of a sweep (PNG), drawn from its table; matplotlib is imported here only.

- ``compare.png``: the controllers at a glance (share reached, and the spread of reaching
  time, largest and residual swing, final errors and effort);
- ``vs_<key>.png``: largest swing, reaching time and final trolley error against each
  varied number, one colour per controller;
- ``heat_<key1>__<key2>.png``: the median largest swing binned over the first two varied
  numbers (bins at the quantiles, as many as the runs fill; points when they are too few),
  one panel per controller, each with its own colour scale (e.g. payload mass against
  rope length).

Axes carry the display names and units of :mod:`jibsway.labels`; a panel with nothing
to show says so.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..campaign.figures import save_figure
from ..campaign.report import derived
from ..campaign.spec import SweepSpec
from ..figstyle import legend_outside, note_in_panel
from ..labels import metric_label, varied_label

if TYPE_CHECKING:
    import pandas as pd

_BINS = 8  # at most, per axis of the heat map
_PER_BIN = 5  # runs a bin should hold for its median to mean something
_PANELS_PER_ROW = 3


def _numeric_keys(spec: SweepSpec, table: pd.DataFrame) -> list[str]:
    out = []
    for key in spec.vary.keys:
        col = table[key]
        if col.dtype.kind == "f" and col.nunique() > 1:
            out.append(key)
    return out


def axis_label(spec: SweepSpec, key: str) -> str:
    """The display name and unit of a varied column (a factor when ``scale = true``)."""
    for d in spec.vary.distributions:
        if d.key == key:
            return varied_label(key, d.scale, d.targets)
    return varied_label(key)


def _safe(key: str) -> str:
    return key.replace(".", "_").replace("/", "_")


def _note_missing(ax: Any, names: list[str], data: list[np.ndarray], what: str) -> None:
    """Say in the panel which controllers have no value to show, instead of a blank."""
    missing = [n for n, v in zip(names, data, strict=True) if v.size == 0]
    if not missing:
        return
    if len(missing) == len(names):
        note_in_panel(ax, f"no run {what}")
        return
    for i, n in enumerate(names):
        if n in missing:
            ax.text(
                i + 1,
                0.5,
                f"no run {what}",
                rotation=90,
                transform=ax.get_xaxis_transform(),
                ha="center",
                va="center",
                fontsize="x-small",
                color="0.35",
            )


def plot_sweep(spec: SweepSpec, table: pd.DataFrame, out_dir: Path) -> list[Path]:
    """Write the figures of the module docstring into ``out_dir``; return their paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir.mkdir(parents=True, exist_ok=True)
    d = derived(table)
    names = [c.name for c in spec.controllers]
    colors = {n: f"C{i}" for i, n in enumerate(names)}
    written = []

    fig, axes = plt.subplots(2, 4, figsize=(15, 7), constrained_layout=True)
    share = [100 * d.loc[d["controller"] == n, "reached"].mean() for n in names]
    ax = axes[0, 0]
    ax.bar(names, share, color=[colors[n] for n in names])
    for i, v in enumerate(share):
        ax.text(i, min(v, 92.0) + 2.0, f"{v:.0f} %", ha="center", fontsize="small")
    ax.set_ylabel("runs that reached the target [%]")
    ax.set_ylim(0, 100)
    ax.set_title("reached (completed, every axis in its band, no limit event)")
    panels = (
        "reaching_time_s",
        "largest_swing_deg",
        "residual_swing_deg",
        "e_s_alpha_deg",
        "e_s_x_m",
        "e_s_l_m",
        "Fx_effort",
    )
    for ax, col in zip(axes.flat[1:], panels, strict=True):
        data = []
        for n in names:
            v = d.loc[d["controller"] == n, col].to_numpy(dtype=float)
            data.append(v[np.isfinite(v)])
        ax.boxplot(data, tick_labels=names, whis=(5, 95), showfliers=True)
        ax.set_title(metric_label(col))
        what = "reached" if col == "reaching_time_s" else "with a value"
        if col == "residual_swing_deg":
            what = "ran past the reference"
        _note_missing(ax, names, data, what)
        if col.startswith("e_s") or col.endswith("effort"):
            positive = [v[v > 0] for v in data if np.any(v > 0)]
            if positive and max(v.max() for v in positive) / min(v.min() for v in positive) > 100:
                ax.set_yscale("log")
    for ax in axes.flat:
        ax.tick_params(axis="x", labelrotation=30)
    fig.suptitle(f"{spec.path.name}: {len(table)} runs (whiskers: 5th-95th percentile)")
    written.append(save_figure(fig, out_dir / "compare.png", plt))

    keys = _numeric_keys(spec, table)
    for key in keys:
        fig, axes = plt.subplots(1, 3, figsize=(15, 4.6), layout="constrained")
        for ax, col in zip(axes, ("largest_swing_deg", "reaching_time_s", "e_s_x_m"), strict=True):
            empty = []
            for n in names:
                rows = d[d["controller"] == n]
                ok = np.isfinite(rows[col].to_numpy(dtype=float))
                if not ok.any():
                    empty.append(n)
                ax.scatter(rows[key], rows[col], s=8, alpha=0.6, color=colors[n], label=n)
            ax.set_xlabel(axis_label(spec, key))
            ax.set_ylabel(metric_label(col))
            if empty:
                verb = "reached the target" if col == "reaching_time_s" else "gave a value"
                text = "all runs" if len(empty) == len(names) else ", ".join(empty)
                ax.text(
                    0.02,
                    0.98,
                    f"not shown, no run {verb}: {text}",
                    transform=ax.transAxes,
                    ha="left",
                    va="top",
                    fontsize="x-small",
                    color="0.35",
                    wrap=True,
                )
        legend_outside(fig, [axes[0]], single=True)
        fig.suptitle(f"against {axis_label(spec, key)}")
        written.append(save_figure(fig, out_dir / f"vs_{_safe(key)}.png", plt))

    if len(keys) >= 2:
        labels = (axis_label(spec, keys[0]), axis_label(spec, keys[1]))
        written.append(_heat(plt, d, names, keys[0], keys[1], labels, out_dir))
    return written


def _heat(
    plt: Any,
    d: pd.DataFrame,
    names: list[str],
    kx: str,
    ky: str,
    labels: tuple[str, str],
    out_dir: Path,
) -> Path:
    """The median largest swing over the first two varied numbers, one panel per controller.

    Each panel has its own colour scale and bar, from the smallest to the largest value it
    shows: a shared scale let the controller that swings most flatten every other panel
    to one colour (how the controllers compare is ``compare.png``'s).  Bins follow the
    data: their edges are quantiles of each key (so every row and column of bins holds
    runs), and there are only as many as give about five runs a bin.  With fewer than four
    bins the runs are drawn as points coloured by their value instead.
    """
    per_controller = len(d) // max(1, len(names))
    bins = int(min(_BINS, math.floor(math.sqrt(per_controller / _PER_BIN))))
    rows_n = math.ceil(len(names) / _PANELS_PER_ROW)
    cols_n = min(len(names), _PANELS_PER_ROW)
    fig, axes = plt.subplots(
        rows_n, cols_n, figsize=(5.2 * cols_n + 0.4, 3.9 * rows_n), layout="constrained",
        squeeze=False,
    )  # fmt: skip
    label = "median largest swing [deg]" if bins >= 2 else "largest swing [deg]"
    if bins >= 2:
        xe = _quantile_edges(d[kx].to_numpy(dtype=float), bins)
        ye = _quantile_edges(d[ky].to_numpy(dtype=float), bins)
    for ax, n in zip(axes.flat, names, strict=False):
        rows = d[d["controller"] == n]
        if bins >= 2:
            grid = _binned_median(rows[kx], rows[ky], rows["largest_swing_deg"], xe, ye)
            vmin, vmax = _limits(grid)
            image = ax.pcolormesh(xe, ye, grid.T, vmin=vmin, vmax=vmax, cmap="viridis")
            shown = np.isfinite(grid).any()
        else:
            v = rows["largest_swing_deg"].to_numpy(dtype=float)
            ok = np.isfinite(v)
            vmin, vmax = _limits(v[ok])
            image = ax.scatter(
                rows[kx][ok], rows[ky][ok], c=v[ok], vmin=vmin, vmax=vmax, cmap="viridis", s=28
            )
            shown = ok.any()
        if shown:
            fig.colorbar(image, ax=ax, label=label)
        else:
            note_in_panel(ax, "no run gave a value")
        ax.set_title(n)
        ax.set_xlabel(labels[0])
        ax.set_ylabel(labels[1])
    for ax in list(axes.flat)[len(names) :]:
        ax.set_visible(False)
    how = f"{bins} x {bins} bins at the quantiles" if bins >= 2 else "too few runs to bin"
    fig.suptitle(
        f"largest swing over {labels[0]} and {labels[1]} ({how}); each panel its own "
        "colour scale (compare.png compares the controllers)"
    )
    return save_figure(fig, out_dir / f"heat_{_safe(kx)}__{_safe(ky)}.png", plt)


def _limits(values: np.ndarray) -> tuple[float, float]:
    """The colour limits of one panel: the range of what it shows (a flat one widened)."""
    v = values[np.isfinite(values)]
    if v.size == 0:
        return 0.0, 1.0
    lo, hi = float(v.min()), float(v.max())
    if hi > lo:
        return lo, hi
    pad = max(abs(lo) * 0.05, 1e-12)
    return lo - pad, hi + pad


def _quantile_edges(x: np.ndarray, bins: int) -> np.ndarray:
    """``bins + 1`` edges at the quantiles of ``x`` (duplicates removed: a grid key)."""
    x = x[np.isfinite(x)]
    edges = np.unique(np.quantile(x, np.linspace(0.0, 1.0, bins + 1)))
    if edges.size < 2:
        edges = np.array([x.min() - 0.5, x.max() + 0.5])
    return edges


def _binned_median(
    x: pd.Series, y: pd.Series, v: pd.Series, xe: np.ndarray, ye: np.ndarray
) -> np.ndarray:
    grid = np.full((len(xe) - 1, len(ye) - 1), math.nan)
    xi = np.clip(np.searchsorted(xe, x.to_numpy(), side="right") - 1, 0, len(xe) - 2)
    yi = np.clip(np.searchsorted(ye, y.to_numpy(), side="right") - 1, 0, len(ye) - 2)
    vals = v.to_numpy(dtype=float)
    for i in range(len(xe) - 1):
        for j in range(len(ye) - 1):
            sel = vals[(xi == i) & (yi == j)]
            sel = sel[np.isfinite(sel)]
            if sel.size:
                grid[i, j] = float(np.median(sel))
    return grid
