"""Figures of a sweep (PNG), drawn from its table; matplotlib is imported here only.

- ``compare.png``: the controllers at a glance (share reached, and the spread of reaching
  time, largest and residual swing, final errors and effort);
- ``vs_<key>.png``: largest swing, reaching time and final trolley error against each
  varied number, one colour per controller;
- ``heat_<key1>__<key2>.png``: the median largest swing binned over the first two varied
  numbers, one panel per controller (e.g. payload mass against rope length).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .report import derived
from .spec import SweepSpec

if TYPE_CHECKING:
    import pandas as pd

_BINS = 8


def _numeric_keys(spec: SweepSpec, table: pd.DataFrame) -> list[str]:
    out = []
    for key in spec.vary.keys:
        col = table[key]
        if col.dtype.kind == "f" and col.nunique() > 1:
            out.append(key)
    return out


def _safe(key: str) -> str:
    return key.replace(".", "_").replace("/", "_")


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
    ax.set_title("reached (no stop, all axes settled)")
    panels = (
        ("reaching_time_s", "reaching time [s]"),
        ("largest_swing_deg", "largest swing [deg]"),
        ("residual_swing_deg", "residual swing [deg]"),
        ("e_s_alpha_deg", "final slew error [deg]"),
        ("e_s_x_m", "final trolley error [m]"),
        ("e_s_l_m", "final rope error [m]"),
        ("Fx_effort", "trolley effort [N^2 s]"),
    )
    for ax, (col, label) in zip(axes.flat[1:], panels, strict=True):
        data = []
        for n in names:
            v = d.loc[d["controller"] == n, col].to_numpy(dtype=float)
            data.append(v[np.isfinite(v)])
        ax.boxplot(data, tick_labels=names, whis=(5, 95), showfliers=True)
        ax.set_title(label)
        if col.startswith("e_s") or col.endswith("effort"):
            positive = [v[v > 0] for v in data if np.any(v > 0)]
            if positive and max(v.max() for v in positive) / min(v.min() for v in positive) > 100:
                ax.set_yscale("log")
    for ax in axes.flat:
        ax.tick_params(axis="x", labelrotation=30)
    fig.suptitle(f"{spec.path.name}: {len(table)} runs (whiskers: 5th-95th percentile)")
    written.append(_save(fig, out_dir / "compare.png", plt))

    keys = _numeric_keys(spec, table)
    for key in keys:
        fig, axes = plt.subplots(1, 3, figsize=(15, 4.2), constrained_layout=True)
        for ax, (col, label) in zip(
            axes,
            (
                ("largest_swing_deg", "largest swing [deg]"),
                ("reaching_time_s", "reaching time [s]"),
                ("e_s_x_m", "final trolley error [m]"),
            ),
            strict=True,
        ):
            for n in names:
                rows = d[d["controller"] == n]
                ax.scatter(rows[key], rows[col], s=8, alpha=0.6, color=colors[n], label=n)
            ax.set_xlabel(key)
            ax.set_ylabel(label)
        axes[0].legend(loc="best", fontsize="small")
        fig.suptitle(f"against {key}")
        written.append(_save(fig, out_dir / f"vs_{_safe(key)}.png", plt))

    if len(keys) >= 2:
        kx, ky = keys[0], keys[1]
        xe = np.linspace(d[kx].min(), d[kx].max(), _BINS + 1)
        ye = np.linspace(d[ky].min(), d[ky].max(), _BINS + 1)
        fig, axes = plt.subplots(
            1, len(names), figsize=(4.2 * len(names), 3.8), constrained_layout=True, squeeze=False
        )
        grids = []
        for n in names:
            rows = d[d["controller"] == n]
            grids.append(_binned_median(rows[kx], rows[ky], rows["largest_swing_deg"], xe, ye))
        finite = [g[np.isfinite(g)] for g in grids if np.isfinite(g).any()]
        vmax = max((float(g.max()) for g in finite), default=1.0)
        for ax, n, grid in zip(axes[0], names, grids, strict=True):
            mesh = ax.pcolormesh(xe, ye, grid.T, vmin=0.0, vmax=vmax, cmap="viridis")
            ax.set_title(n)
            ax.set_xlabel(kx)
            ax.set_ylabel(ky)
        fig.colorbar(mesh, ax=axes[0].tolist(), label="median largest swing [deg]")
        written.append(_save(fig, out_dir / f"heat_{_safe(kx)}__{_safe(ky)}.png", plt))
    return written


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


def _save(fig: object, path: Path, plt: object) -> Path:
    fig.savefig(path, dpi=110)  # type: ignore[attr-defined]
    plt.close(fig)  # type: ignore[attr-defined]
    return path
