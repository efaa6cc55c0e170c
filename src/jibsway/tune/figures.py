"""``history.png`` of a tune: each trial's objective, the best so far and the default.

matplotlib is imported here only; nothing here runs a simulation.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..campaign.figures import save_figure
from ..figstyle import legend_outside
from .spec import TuneSpec
from .study import TuneOutcome, statistic


def plot_history(spec: TuneSpec, outcome: TuneOutcome, out_dir: Path) -> Path:
    """Write ``history.png`` into ``out_dir``; return its path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir.mkdir(parents=True, exist_ok=True)
    done = [t for t in outcome.study.get_trials(deepcopy=False) if t.value is not None]
    done.sort(key=lambda t: t.number)
    n = np.array([t.number for t in done])
    v = np.array([t.value for t in done])
    fig, ax = plt.subplots(figsize=(8, 4.8), layout="constrained")
    ax.plot(n, v, "o", ms=3.5, color="C0", alpha=0.7, label="trial (training draws)")
    ax.step(n, np.minimum.accumulate(v), where="post", color="C1", label="best so far")
    ax.axhline(statistic(spec, outcome.default_train), color="0.4", ls="--", label="default")
    if v.size and np.all(v > 0) and v.max() / v.min() > 30:
        ax.set_yscale("log")
    ax.set_xlabel("trial")
    ax.set_ylabel(f"objective ({spec.objective.statistic} over {spec.samples} draws)")
    ax.set_title(f"tune of {spec.controller.name}: {spec.sampler.upper()}")
    legend_outside(fig)
    return save_figure(fig, out_dir / "history.png", plt)
