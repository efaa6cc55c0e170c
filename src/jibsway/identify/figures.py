"""Figures of a fit: measured against simulated signals, or targets against the model.

matplotlib is imported here only, and nothing here runs a simulation: the fit carries the
simulated curves.  Angles are shown in degrees (a documented boundary).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from ..campaign.figures import save_figure
from ..figstyle import legend_outside
from ..labels import metric_label
from ..scenario.sections import ANGLE_STATES
from .fit import FitResult

_NAMES = {
    "alpha": r"slew $\alpha$",
    "x": "trolley $x$",
    "l": "rope $l$",
    "theta1": r"$\theta_1$",
    "theta2": r"$\theta_2$",
    "alpha_dot": r"$\dot\alpha$",
    "x_dot": r"$\dot x$",
    "l_dot": r"$\dot l$",
    "theta1_dot": r"$\dot\theta_1$",
    "theta2_dot": r"$\dot\theta_2$",
}

_UNITS = {
    "alpha": "deg",
    "x": "m",
    "l": "m",
    "theta1": "deg",
    "theta2": "deg",
    "alpha_dot": "deg/s",
    "x_dot": "m/s",
    "l_dot": "m/s",
    "theta1_dot": "deg/s",
    "theta2_dot": "deg/s",
}


def plot_fit(result: FitResult, out_dir: Path) -> list[Path]:
    """Write ``fit_<record>.png`` per record, or ``fit_targets.png``; return the paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    if result.spec.kind == "targets":
        # one panel per target: targets have units of their own (times, ratios)
        targets = result.targets
        cols = min(len(targets), 4)
        rows = math.ceil(len(targets) / cols)
        fig, axes = plt.subplots(
            rows, cols, figsize=(3.3 * cols + 0.6, 3.1 * rows + 0.8), squeeze=False,
            layout="constrained",
        )  # fmt: skip
        for ax, t in zip(axes.flat, targets, strict=False):
            ax.bar(0, t.value, 0.7, yerr=t.sigma, capsize=4, color="C0", label="target ± sigma")
            ax.bar(1, t.start, 0.7, color="C1", label="model at the start")
            ax.bar(2, t.fitted, 0.7, color="C2", label="model at the fit")
            for i, v in enumerate((t.value, t.start, t.fitted)):
                if not math.isfinite(v):
                    ax.text(i, 0.0, "no value", ha="center", va="bottom", fontsize="x-small",
                            rotation=90, color="0.35")  # fmt: skip
            ax.set_xticks([])
            unit = "ratio [-]" if t.other else metric_label(t.metric)
            ax.set_ylabel(unit, fontsize="small")
            ax.set_title(t.label, fontsize="small", wrap=True)
        for ax in list(axes.flat)[len(targets) :]:
            ax.set_visible(False)
        fig.suptitle("targets against the model")
        legend_outside(fig, [axes.flat[0]])
        written.append(save_figure(fig, out_dir / "fit_targets.png", plt))
        return written
    for curves in result.curves:
        rec = curves.record
        n = len(rec.signals)
        fig, axes = plt.subplots(
            n, 1, figsize=(9, 1.9 * n + 1.2), sharex=True, squeeze=False, layout="constrained"
        )
        for j, name in enumerate(rec.signals):
            ax = axes[j, 0]
            conv = math.degrees(1.0) if name in ANGLE_STATES else 1.0
            mask = np.isfinite(rec.values[:, j])
            ax.plot(
                rec.t[mask], conv * rec.values[mask, j], ".", ms=2, color="0.55", label="measured"
            )
            ax.plot(rec.t, conv * curves.start[:, j], "--", lw=1, color="C1", label="start")
            ax.plot(rec.t, conv * curves.fitted[:, j], lw=1.3, color="C0", label="fitted")
            ax.set_ylabel(f"{_NAMES.get(name, name)} [{_UNITS[name]}]")
            for what, sim in (("start", curves.start[:, j]), ("fit", curves.fitted[:, j])):
                _note_stop(ax, rec.t, sim, what)
        title = f"{rec.path.name}: measured against simulated"
        if result.fit.adequate is False:
            title += " (the fitted model does not explain the data)"
        axes[0, 0].set_title(title)
        axes[-1, 0].set_xlabel("time $t$ [s]")
        legend_outside(fig)
        written.append(save_figure(fig, out_dir / f"fit_{rec.path.stem}.png", plt))
    return written


def _note_stop(ax: Any, t: np.ndarray, sim: np.ndarray, what: str) -> None:
    """Say where a simulated curve ends early: its run stopped (a limit, the rope's domain)."""
    finite = np.flatnonzero(np.isfinite(sim))
    if finite.size == len(sim) or len(t) == 0:
        return
    end = float(t[finite[-1]]) if finite.size else float(t[0])
    text = f"the {what}'s run stopped at {end:.3g} s" if finite.size else f"no {what} run"
    ax.text(
        0.99, 0.04, text, transform=ax.transAxes, ha="right", va="bottom", fontsize="x-small",
        color="0.35",
    )  # fmt: skip
