"""``jibsway robustness``: how each controller degrades under each effect.

Each shipped file of ``scenarios/effects/`` is fig2 with one effect a real drive or sensor
has (saturation, rate limits, noise, quantization, delay, sampling, static friction, wind).
Every controller runs every file with its defaults (the paper's gains for the paper's four;
the baselines of :data:`BASELINES` with their documented designs); the table compares each
run with the same controller on fig2.  All numbers come from the runs.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .. import __version__
from ..analysis.verdict import CAUSE_LABELS, cause_of_result
from .runs import CONTROLLERS, VARIANTS, Run, run_one, scenario_dir
from .text import fmt, fmt_time, max_tr

BASELINES = ("hsmc", "lqi", "mpc")  # the baseline controllers, beside the paper's


def effects_dir() -> Path:
    """The folder of the shipped effect scenarios."""
    return scenario_dir().parent / "effects"


@dataclass
class Robustness:
    """Runs by effect, then controller; ``baseline`` is fig2."""

    runs: dict[str, dict[str, Run]]
    duration: float | None


def run_robustness(
    duration: float | None = None, progress: Callable[[str], None] | None = None
) -> Robustness:
    """Run every controller (and the variants of reproduce.VARIANTS) on fig2 and every effect."""
    say = progress or (lambda _: None)
    common = [f"duration={duration}"] if duration is not None else []
    files = {"baseline": scenario_dir() / "fig2.toml"}
    files.update({p.stem: p for p in sorted(effects_dir().glob("*.toml"))})
    runs: dict[str, dict[str, Run]] = {}
    for effect, path in files.items():
        runs[effect] = {}
        for name in (*CONTROLLERS, *VARIANTS, *BASELINES):
            kind, sets, _ = VARIANTS.get(name, (name, [], ""))
            say(f"{effect} {name}")
            runs[effect][name] = run_one(name, path, [*common, f'controller.kind="{kind}"', *sets])
    return Robustness(runs, duration)


COLUMNS = (
    "verdict",
    "max t_r [s]",
    "e_s alpha [deg]",
    "e_s x [m]",
    "e_s l [m]",
    "theta1m [deg]",
    "theta2m [deg]",
    "T chattering [N m]",
    "Fx chattering [N]",
    "events",
)


def stopped(run: Run) -> str:
    """ "" for a run that completed; else what stopped it and when, for the report.

    A run that stopped (a limit set to ``stop``, ``diverged``, the model's domain) has no
    result: its final errors and largest swings are those of the moment it was stopped
    (a 416 deg swing of a run that diverged), so the report shows this instead of them.
    """
    if run.result.ok:
        return ""
    stops = [e.name for e in run.result.events if e.action == "stop"]
    why = stops[0] if stops else run.result.status.value
    return f"stopped at {float(run.result.t[-1]):.3g} s ({why})"


def _row(effect: str, name: str, run: Run) -> list[str]:
    m = run.metrics
    events = ", ".join(e.name for e in run.result.events) or "-"
    why = stopped(run)
    if why:  # no numbers for a run that did not complete: they are not results
        return [effect, name, f"**{why}**", *("-" for _ in COLUMNS[1:-1]), events]
    verdict = cause_of_result(run.result.status, (e.name for e in run.result.events), m)
    return [
        effect,
        name,
        CAUSE_LABELS[verdict],
        fmt_time(max_tr(m), ""),
        fmt(m["e_s_alpha_deg"]),
        fmt(m["e_s_x_m"]),
        fmt(m["e_s_l_m"]),
        fmt(m["theta1m_deg"]),
        fmt(m["theta2m_deg"]),
        fmt(m["T_chattering"]),
        fmt(m["Fx_chattering"]),
        events,
    ]


def robustness_csv(rob: Robustness) -> str:
    """One row per (effect, controller) with every metric."""
    first = next(iter(next(iter(rob.runs.values())).values()))
    keys = list(first.metrics)
    # t_end: where a run that did not complete stopped (its numbers are of that moment)
    lines = [",".join(["effect", "controller", "status", "t_end", *keys])]
    for effect, runs in rob.runs.items():
        for name, run in runs.items():
            vals = [repr(float(run.metrics[k])) for k in keys]
            t_end = repr(float(run.result.t[-1]))
            lines.append(",".join([effect, name, run.result.status.value, t_end, *vals]))
    return "\n".join(lines) + "\n"


def robustness_md(rob: Robustness) -> str:
    """ROBUSTNESS.md: the table, and per effect which controller changed most."""
    header = ["effect", "controller", *COLUMNS]
    lines = [
        "# Robustness of the controllers to real-equipment effects",
        "",
        f"jibsway {__version__}.  Each effect is one file of `scenarios/effects/` (fig2 plus "
        "that effect); each controller runs with its defaults (the paper's gains for the "
        "paper's four) and is told nothing about the effect.  `baseline` is fig2 itself.  "
        "Every number comes from the runs of this command.  A run that was stopped (a limit "
        "set to stop, `diverged`) has no numbers: they would be those of the moment it "
        "stopped, not a result; its row says when and why.  The verdict of a run that "
        "completed is `reached` or why not (`analysis/verdict.py`: an axis not settled, a "
        "limit crossed with `warn`).  `robustness.png` shows the table.",
        "",
        "| " + " | ".join(header) + " |",
        "|" + "---|" * len(header),
    ]
    for effect, runs in rob.runs.items():
        for name, run in runs.items():
            lines.append("| " + " | ".join(_row(effect, name, run)) + " |")
    lines += ["", "## What each effect changes", ""]
    base = rob.runs["baseline"]
    for effect, runs in rob.runs.items():
        if effect == "baseline":
            continue
        parts = []
        for name, run in runs.items():
            b, m = base[name].metrics, run.metrics
            if stopped(run):
                parts.append(f"{name}: **{stopped(run)}**")
                continue
            if stopped(base[name]):
                parts.append(f"{name}: completed (its fig2 run {stopped(base[name])})")
                continue
            d_alpha = m["e_s_alpha_deg"] - b["e_s_alpha_deg"]
            d_swing = m["theta1m_deg"] - b["theta1m_deg"]
            d_chat = m["T_chattering"] - b["T_chattering"]
            parts.append(
                f"{name}: slew error {d_alpha:+.3g} deg, largest theta1 "
                f"{d_swing:+.3g} deg, T chattering {d_chat:+.3g} N m"
            )
        warn = sorted(
            {w.split(" is too large")[0] for r in runs.values() for w in r.result.warnings}
        )
        note = f"  Step check: {'; '.join(warn)} flagged." if warn else ""
        lines.append(f"- **{effect}** (change from baseline): " + "; ".join(parts) + "." + note)
    lines.append("")
    return "\n".join(lines)


FIGURE = "robustness.png"


def log_ticks(low: float, high: float, want: int = 4, most: int = 9) -> list[float]:
    """Ticks for a log colour scale from ``low`` to ``high`` (both > 0): at least ``want``.

    Powers of ten when they give enough, else 1-2-5 per decade, else every 1..9 per
    decade (a range under a decade: 4.3 to 13 s gives 5, 6, 7, 8, 9, 10), else ``want``
    values spaced geometrically and rounded to two digits.  At most ``most`` (every
    second, third, ... one is kept).
    """
    first, last = math.floor(math.log10(low)), math.ceil(math.log10(high))
    for subs in ((1,), (1, 2, 5), tuple(range(1, 10))):
        ticks = [
            m * 10.0**e
            for e in range(first, last + 1)
            for m in subs
            if low * (1 - 1e-9) <= m * 10.0**e <= high * (1 + 1e-9)
        ]
        if len(ticks) >= want:
            step = math.ceil(len(ticks) / most)
            return ticks[::step]
    values = np.geomspace(low, high, want)
    for digits in range(2, 17):  # as few digits as keep the labels apart
        ticks = [float(f"{v:.{digits}g}") for v in values]
        if len({f"{t:g}" for t in ticks}) == want:
            break
    return ticks


def label_log_colorbar(colorbar: Any, low: float, high: float) -> None:
    """Label a log colour bar at :func:`log_ticks` (plain numbers, no minor labels): the
    default labels only the powers of ten, two labels on a bar under two decades."""
    from matplotlib.ticker import FixedLocator, FuncFormatter, NullFormatter, NullLocator

    axis = colorbar.ax.yaxis
    axis.set_major_locator(FixedLocator(log_ticks(low, high)))
    axis.set_major_formatter(FuncFormatter(lambda v, _pos: f"{v:g}"))
    axis.set_minor_locator(NullLocator())
    axis.set_minor_formatter(NullFormatter())


def plot_robustness(rob: Robustness, out_dir: Path) -> Path:
    """``robustness.png``: per effect (row) and controller (column), the largest swing, the
    final slew error and the reaching time, as coloured cells with their values.

    A cell of a run that was stopped is grey and says ``stopped``: it has no result.
    matplotlib is imported here only.
    """
    import math

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    from matplotlib.colors import LogNorm

    effects = list(rob.runs)
    names = list(next(iter(rob.runs.values())))
    panels = (
        ("largest swing [deg]", lambda m: max(m["theta1m_deg"], m["theta2m_deg"])),
        ("final slew error [deg]", lambda m: m["e_s_alpha_deg"]),
        ("slowest reaching time [s]", max_tr),
    )
    fig, axes = plt.subplots(
        1, len(panels), figsize=(6.2 * len(panels), 0.42 * len(effects) + 2.4),
        layout="constrained",
    )  # fmt: skip
    for ax, (title, value) in zip(axes, panels, strict=True):
        grid = np.full((len(effects), len(names)), math.nan)
        text = [["" for _ in names] for _ in effects]
        for i, effect in enumerate(effects):
            for j, name in enumerate(names):
                run = rob.runs[effect][name]
                if stopped(run):
                    text[i][j] = "stopped"
                    continue
                v = float(value(run.metrics))
                grid[i, j] = v if math.isfinite(v) else math.nan
                text[i][j] = fmt(v) if math.isfinite(v) else "never"
        finite = grid[np.isfinite(grid) & (grid > 0)]
        norm = LogNorm(finite.min(), finite.max()) if finite.size > 1 else None
        cmap = plt.get_cmap("viridis").with_extremes(bad="0.85")  # stopped, never: grey
        masked = np.ma.masked_invalid(np.where(grid > 0, grid, math.nan))
        image = ax.imshow(masked, cmap=cmap, norm=norm, aspect="auto")
        for i in range(len(effects)):
            for j in range(len(names)):
                dark = math.isfinite(grid[i, j]) and norm is not None and norm(grid[i, j]) < 0.45
                halted = text[i][j] == "stopped"
                ax.text(
                    j, i, text[i][j], ha="center", va="center", fontsize=6.5,
                    color="white" if dark else ("#a00000" if halted else "black"),
                    fontweight="bold" if halted else "normal",
                )  # fmt: skip
        ax.set_xticks(range(len(names)), names, rotation=45, ha="right", fontsize="small")
        ax.set_yticks(range(len(effects)), effects, fontsize="small")
        ax.set_title(title, fontsize="medium")
        if finite.size:  # a panel of only "stopped" and "never" has no scale to show
            colorbar = fig.colorbar(image, ax=ax, shrink=0.8)
            if norm is not None and finite.max() > finite.min():
                label_log_colorbar(colorbar, float(finite.min()), float(finite.max()))
    fig.suptitle(
        "Controllers (columns) under each effect (rows); grey: stopped (no result) or never reached"
    )
    path = out_dir / FIGURE
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
