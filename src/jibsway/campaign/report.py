"""``summary.md`` of a sweep: per controller, how often it reached the target, and the spread.

Derived quantities (from the columns of ``runs.parquet``):

- *reached* and the *cause* of a run that did not: :mod:`jibsway.analysis.verdict` (the
  run completed, every actuated axis is inside its 2 % band at the end, and no limit event
  fired on the way);
- *reaching time*: the largest ``t_r`` of the three axes [s];
- *largest swing*: ``max(theta1m, theta2m)`` [deg];
- *residual swing*: the largest swing after the reference ends [deg];
- *effort*: ``integral of u^2 dt`` per input.

Percentiles are over the runs where the quantity is defined (a run that never reached has
no reaching time), and the count they are taken over is given.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from .. import __version__
from ..analysis.metrics import DERIVED_METRICS
from ..analysis.verdict import CAUSE_LABELS, REACHED, cause_columns, cause_of_row
from ..scenario.shipped import command_name
from .spec import SweepSpec

INVALID = "invalid_input"

if TYPE_CHECKING:
    import pandas as pd

PERCENTILES = (5, 50, 95)


def derived(table: pd.DataFrame) -> pd.DataFrame:
    """``table`` with the derived columns of the module docstring added (and ``cause``)."""
    out = table.copy()
    for name in ("reaching_time_s", "largest_swing_deg", "residual_swing_deg"):
        columns, strict = DERIVED_METRICS[name]
        out[name] = out[list(columns)].max(axis=1, skipna=not strict)
    out["cause"] = [cause_of_row(r) for r in table[["status", "events", *T_R]].to_dict("records")]
    return out


T_R = ("t_r_alpha", "t_r_x", "t_r_l")


def cause_cells(causes: pd.Series, shown: list[str]) -> list[str]:
    """Per cause of ``shown``: its count in ``causes`` (reached also as a percentage)."""
    n = max(len(causes), 1)
    out = []
    for c in shown:
        k = int((causes == c).sum())
        out.append(f"{k} ({100 * k / n:.1f} %)" if c == REACHED else str(k))
    return out


SUMMARY_QUANTITIES: tuple[tuple[str, str], ...] = (
    ("reaching_time_s", "reaching time [s]"),
    ("largest_swing_deg", "largest swing [deg]"),
    ("residual_swing_deg", "residual swing [deg]"),
    ("e_s_alpha_deg", "e_s alpha [deg]"),
    ("e_s_x_m", "e_s x [m]"),
    ("e_s_l_m", "e_s l [m]"),
    ("T_effort", "effort T [N^2 m^2 s]"),
    ("Fx_effort", "effort Fx [N^2 s]"),
    ("Fl_effort", "effort Fl [N^2 s]"),
)


def fmt(x: float) -> str:
    if not math.isfinite(x):
        return "n/a"
    if x == 0:
        return "0"
    a = abs(x)
    if a >= 1000 or a < 1e-3:
        return f"{x:.3g}"
    return f"{x:.4g}"


def percentiles(values: np.ndarray) -> tuple[float, ...]:
    """The :data:`PERCENTILES` of the finite ``values`` (NaN when there are none)."""
    v = values[np.isfinite(values)]
    if v.size == 0:
        return tuple(math.nan for _ in PERCENTILES)
    return tuple(float(x) for x in np.percentile(v, PERCENTILES))


def summary_md(spec: SweepSpec, table: pd.DataFrame, wall: float | None = None) -> str:
    """The sweep's ``summary.md``."""
    d = derived(table)
    lines = [
        f"# Sweep summary: {spec.path.name}",
        "",
        f"jibsway {__version__}. Base scenario `{command_name(spec.scenario_path)}`, "
        f"{spec.n_runs} runs: {spec.n_points} samples"
        + (f" ({spec.vary.n_grid} grid points x {spec.samples} draws)" if spec.vary.grid else "")
        + f" x {len(spec.controllers)} controllers, seed {spec.seed}"
        + (", drawn as a Latin hypercube." if spec.design == "lhs" else ".")
        + (f" {len(table)} of them are in `runs.parquet`." if len(table) != spec.n_runs else ""),
        "",
    ]
    if spec.vary.distributions:
        lines += ["Varied:", ""]
        for dist in spec.vary.distributions:
            args = ", ".join(str(a) for a in dist.args)
            extra = " (times the base value)" if dist.scale else ""
            trunc = ""
            if dist.kind == "normal" and (dist.low > -math.inf or dist.high < math.inf):
                trunc = f", truncated to [{dist.low:g}, {dist.high:g}]"
            lines.append(f"- `{dist.key}`: {dist.kind} [{args}]{trunc}{extra}")
        lines.append("")
    shown = cause_columns(d["cause"])
    lines += [
        "## Outcome per controller",
        "",
        "Every run by its cause (`analysis/verdict.py`): reached, or the first reason it did not.",
        "",
        "| controller | runs | " + " | ".join(CAUSE_LABELS[c] for c in shown) + " |",
        "| --- | --- |" + " --- |" * len(shown),
    ]
    for ctrl in spec.controllers:
        rows = d[d["controller"] == ctrl.name]
        cells = cause_cells(rows["cause"], shown)
        lines.append(f"| {ctrl.name} | {len(rows)} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "## Spread (5th / 50th / 95th percentile)",
        "",
        "| quantity | " + " | ".join(c.name for c in spec.controllers) + " |",
        "| --- |" + " --- |" * len(spec.controllers),
    ]
    for col, label in SUMMARY_QUANTITIES:
        cells = []
        for ctrl in spec.controllers:
            v = d.loc[d["controller"] == ctrl.name, col].to_numpy(dtype=float)
            p = percentiles(v)
            k = int(np.isfinite(v).sum())
            cells.append(" / ".join(fmt(x) for x in p) + (f" (n={k})" if k != v.size else ""))
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    lines += ["", *_worst(spec, d)]
    lines += [
        "",
        "Definitions: a run *reached* when it completed, all three actuated axes ended "
        "inside 2 % of their move around the target (every `t_r` finite), and no limit "
        "event fired on the way (slack rope, swing, rope length, trolley range, diverged; "
        "`warn` included); reaching time is the largest `t_r`; "
        "largest swing is `max(theta1m, theta2m)`; residual swing is the largest swing after "
        "the reference ends. `(n=...)` counts the runs where a quantity is defined when that "
        "is fewer than all.",
        "",
        "Re-create any run from its row, from any folder: `jibsway simulate "
        f"{command_name(spec.scenario_path)} --out DIR` followed by the row's `set` column "
        "(its `--set` options, quoted for a POSIX shell). The run with "
        "the largest swing of each controller is kept, simulated again that way, in `kept/` "
        "(run folders and `kept/view.html`, the 3-D view), unless `--no-view` was given.",
    ]
    if wall is not None:
        lines += ["", f"This call ran for {wall:.1f} s."]
    return "\n".join(lines) + "\n"


def _worst(spec: SweepSpec, d: pd.DataFrame) -> list[str]:
    """The run with the largest swing per controller, with the values that made it."""
    out = ["## Largest swing per controller", "", "| controller | run_id | largest swing [deg] |"]
    keys = list(spec.vary.keys)
    out[-1] += "".join(f" {k} |" for k in keys)
    out.append("| --- | --- | --- |" + " --- |" * len(keys))
    for ctrl in spec.controllers:
        rows = d[(d["controller"] == ctrl.name) & np.isfinite(d["largest_swing_deg"])]
        if rows.empty:
            continue
        r = rows.loc[rows["largest_swing_deg"].idxmax()]
        vals = "".join(f" {fmt(float(r[k])) if isinstance(r[k], float) else r[k]} |" for k in keys)
        out.append(f"| {ctrl.name} | {int(r['run_id'])} | {fmt(r['largest_swing_deg'])} |{vals}")
    return out
