"""``league.md``: the ranking, the medians with their intervals, and how they are formed."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .. import __version__
from ..analysis.verdict import CAUSE_LABELS, CAUSES, cause_columns
from ..sweep.report import _fmt
from .compute import League
from .spec import COST, is_settling_time

LABELS = {
    "reaching_time_s": "reaching time [s]",
    "largest_swing_deg": "largest swing [deg]",
    "residual_swing_deg": "residual swing [deg]",
    "e_s_alpha_deg": "final slew error [deg]",
    "e_s_x_m": "final trolley error [m]",
    "e_s_l_m": "final rope error [m]",
    "T_effort": "effort T [N^2 m^2 s]",
    "Fx_effort": "effort Fx [N^2 s]",
    "Fl_effort": "effort Fl [N^2 s]",
    COST: "composite cost",
}


def label(metric: str) -> str:
    """A metric's name for tables and axes."""
    return LABELS.get(metric, metric)


def _ci(row: Any) -> str:
    if not math.isfinite(row["median"]):
        return "n/a"
    return f"{_fmt(row['median'])} [{_fmt(row['ci_low'])}, {_fmt(row['ci_high'])}]"


def _p(p: float) -> str:
    if not math.isfinite(p):
        return "n/a"
    return f"{p:.2g}" if p >= 1e-4 else "<1e-4"


def league_md(league: League) -> str:
    """The league's ``league.md``."""
    spec = league.spec
    sweep = spec.sweep
    names = spec.names
    lines = [
        f"# League: {spec.path.name}",
        "",
        f"jibsway {__version__}. Base scenario `{sweep.scenario_path.name}`, "
        f"{len(names)} controllers on the same {sweep.n_points} draws "
        f"({sweep.n_runs} runs), seed {sweep.seed}."
        + (
            f" {league.dropped} draws are left out because the scenario refused them "
            "(invalid input) for some controller."
            if league.dropped
            else ""
        ),
        "",
    ]
    if sweep.vary.distributions:
        lines += ["Varied per draw:", ""]
        for d in sweep.vary.distributions:
            args = ", ".join(str(a) for a in d.args)
            keys = f" into {', '.join(f'`{k}`' for k in d.targets)}" if d.targets else ""
            extra = " times the base value" if d.scale else ""
            lines.append(f"- `{d.key}`: {d.kind} [{args}]{extra}{keys}")
        lines.append("")
    lines += [
        "## Ranking",
        "",
        "By the mean composite cost over the draws (lower is better; defined below). "
        "The last column compares each controller with the next one down, draw by draw.",
        "",
        "| rank | controller | mean cost [95 % CI] | median cost | failed | reached "
        "| vs next: median cost difference [CI], p (Holm) |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    pairs = league.pairs
    cost_pairs = pairs[pairs["metric"] == COST]
    ranking = league.ranking.to_dict("records")
    for i, r in enumerate(ranking):
        vs = ""
        if i + 1 < len(ranking):
            other = ranking[i + 1]["controller"]
            vs = _versus(cost_pairs, r["controller"], other)
        runs = r["runs"]
        lines.append(
            f"| {r['rank']} | {r['controller']} | {_fmt(r['mean_cost'])} "
            f"[{_fmt(r['mean_ci_low'])}, {_fmt(r['mean_ci_high'])}] | {_fmt(r['median_cost'])} "
            f"| {r['failed']} | {r['reached']} ({100 * r['reached'] / max(runs, 1):.0f} %) "
            f"| {vs} |"
        )
    shown = cause_columns(league.causes.ravel())
    lines += [
        "",
        "## Outcome per controller",
        "",
        "Every run by its cause (`analysis/verdict.py`): reached, not settled (completed, "
        "no limit crossed, an axis outside its band at the end), or the first reason it "
        "failed.",
        "",
        "| controller | " + " | ".join(CAUSE_LABELS[c] for c in shown) + " |",
        "| --- |" + " --- |" * len(shown),
    ]
    for i, name in enumerate(names):
        cells = [str(int(np.sum(league.causes[i] == c))) for c in shown]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "## Medians (95 % bootstrap CI)",
        "",
        "| metric | " + " | ".join(names) + " |",
        "| --- |" + " --- |" * len(names),
    ]
    table = league.table
    for m in (*spec.metrics, COST):
        cells = []
        for name in names:
            row = table[(table["controller"] == name) & (table["metric"] == m)].iloc[0]
            cell = _ci(row)
            notes = []
            if row["n_excluded"]:
                notes.append(f"n={row['n']}")
            if row["n_censored"]:
                notes.append(f"{row['n_censored']} not settled")
            cells.append(cell + (f" ({', '.join(notes)})" if notes else ""))
        lines.append(f"| {label(m)} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "## Paired differences of the cost",
        "",
        "Median over the draws of cost(a) - cost(b): negative means a costs less. "
        "Every metric's paired differences are in `pairs.csv` and `figures/pairs.png`.",
        "",
        "| a | b | median difference [95 % CI] | p | p (Holm) | pairs | equal |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in cost_pairs.to_dict("records"):
        lines.append(
            f"| {r['controller_a']} | {r['controller_b']} | {_fmt(r['median_diff'])} "
            f"[{_fmt(r['ci_low'])}, {_fmt(r['ci_high'])}] | {_p(r['p_value'])} "
            f"| {_p(r['p_holm'])} | {r['n_pairs']} | {r['n_zero']} |"
        )
    lines += ["", *_definitions(league)]
    return "\n".join(lines) + "\n"


def _versus(cost_pairs: Any, a: str, b: str) -> str:
    row = cost_pairs[(cost_pairs["controller_a"] == a) & (cost_pairs["controller_b"] == b)]
    sign = 1.0
    if row.empty:
        row = cost_pairs[(cost_pairs["controller_a"] == b) & (cost_pairs["controller_b"] == a)]
        sign = -1.0
    r = row.iloc[0]
    d, lo, hi = sign * r["median_diff"], sign * r["ci_low"], sign * r["ci_high"]
    lo, hi = min(lo, hi), max(lo, hi)
    return f"{_fmt(d)} [{_fmt(lo)}, {_fmt(hi)}] vs {b}, p {_p(r['p_value'])} ({_p(r['p_holm'])})"


def _definitions(league: League) -> list[str]:
    spec = league.spec
    out = [
        "## How the numbers are formed",
        "",
        "- **Paired draws.** Every controller ran on the same draws: the same seed and drawn "
        "values per draw, checked in `runs.parquet` before any statistic. Differences are "
        "taken draw by draw.",
        "- **Failed runs** (a stop event or a model-domain failure: status other than "
        "`completed`; or a completed run in which a limit event set to `warn` fired) are "
        "left out of every metric's statistics, counted in `league.csv` "
        "(`n_failed`, and in `n_excluded`), and enter the composite cost at the penalty "
        "below. Failed runs per controller: "
        + ", ".join(f"{n} {int(league.failed[i].sum())}" for i, n in enumerate(spec.names))
        + ".",
        "- **Runs that did not settle.** A settling time that is not defined (the axis never "
        "settled into its 2 % band) enters as the run's length: a censored value, counted in "
        "`n_censored`. A median equal to the run's length means at least half of the runs "
        "did not settle. A run *reached* when it completed, all three axes ended inside their "
        "bands, and no limit event fired on the way.",
        "- **Composite cost** of a completed run: `sum_m w_m min(x_m / s_m, cap) / sum_m w_m`; "
        f"of a failed run: {_fmt(spec.failed)}. cap = {_fmt(spec.cap)}. A scale that is not "
        "given is the pooled median of the metric over every completed run of every "
        "controller (so it moves when controllers join the league). A weighted metric "
        "that a run does not define (the residual swing of a run that ends before the "
        "reference) is left out of that run's sums. Lower is better for every metric.",
        "",
        "| metric | weight w | scale s | scale from |",
        "| --- | --- | --- | --- |",
    ]
    for m in spec.metrics:
        s, source = league.scales[m]
        out.append(f"| {label(m)} | {_fmt(spec.weights[m])} | {_fmt(s)} | {source} |")
    censored = [m for m in spec.metrics if is_settling_time(m)]
    out += [
        "",
        f"- **Bootstrap.** Percentile intervals at {100 * spec.level:g} % from "
        f"{spec.resamples:,} resamples of the draws (pairs resampled together), numpy "
        "`default_rng` seeded per interval from `SeedSequence("
        f"{spec.boot_seed}, spawn_key=sha256(controllers, metric))`; numpy's linear "
        "quantiles. The ranking's interval is that of the mean cost.",
        "- **Wilcoxon signed-rank** p from `scipy.stats.wilcoxon` on the paired differences, "
        "two-sided, zero differences after Pratt (ranked, then dropped); p = 1 when every "
        "difference is 0. `p (Holm)` adjusts the p-values of one metric over every pair of "
        "controllers (Holm's step-down); the others are unadjusted.",
        f"- Draws in the statistics: {league.draws}"
        + (f" ({league.dropped} left out: invalid input)" if league.dropped else "")
        + "."
        + (f" Settling times: {', '.join(f'`{m}`' for m in censored)}." if censored else ""),
        "",
        "Files: `league.csv` (per controller and metric: median, interval, counts), "
        "`pairs.csv` (per pair and metric: median difference a - b, interval, p, Holm's p), "
        "`runs.parquet` (every run, as `jibsway sweep` writes it; its `set` column "
        "re-creates a run), `league.json` (the resolved league and the scales used), "
        "`figures/league.png` and `figures/pairs.png`.",
    ]
    return out


def league_json(league: League) -> dict[str, Any]:
    """What ``league.json`` records: the resolved spec, the scales used, the counts."""
    spec = league.spec
    sweep = spec.sweep
    return {
        "jibsway_version": __version__,
        "spec": str(spec.path),
        "scenario": str(sweep.scenario_path),
        "digest": sweep.digest(),
        "controllers": [
            {"name": c.name, "kind": c.kind, "options": c.options, "set": c.settings}
            for c in sweep.controllers
        ],
        "samples": sweep.samples,
        "seed": sweep.seed,
        "set": sweep.fixed,
        "vary": {
            d.key: {
                "kind": d.kind,
                "args": list(d.args),
                "scale": d.scale,
                "keys": list(d.keys),
                **({"min": d.low, "max": d.high} if d.kind == "normal" else {}),
            }
            for d in sweep.vary.distributions
        },
        **spec.settings(),
        "scales_used": {m: {"scale": s, "from": src} for m, (s, src) in league.scales.items()},
        "draws": league.draws,
        "draws_left_out": league.dropped,
        "runs": sweep.n_runs,
        "failed": {n: int(league.failed[i].sum()) for i, n in enumerate(spec.names)},
        "reached": {n: int(league.reached[i].sum()) for i, n in enumerate(spec.names)},
        "causes": {
            n: {c: int(k) for c in CAUSES if (k := np.sum(league.causes[i] == c))}
            for i, n in enumerate(spec.names)
        },
        "ranking": [str(x) for x in league.ranking["controller"]],
        "mean_cost": [float(x) for x in np.asarray(league.ranking["mean_cost"], dtype=float)],
    }
