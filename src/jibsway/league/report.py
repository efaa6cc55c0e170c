"""``league.md``: the ranking, the medians with their intervals, and how they are formed."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .. import __version__
from ..analysis.verdict import CAUSE_LABELS, CAUSES, cause_columns
from ..campaign.report import fmt
from ..scenario.shipped import command_name
from .compute import ALPHA, League, pair_matrices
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
    return f"{fmt(row['median'])} [{fmt(row['ci_low'])}, {fmt(row['ci_high'])}]"


def p_text(p: float) -> str:
    """A p-value for a table or a figure's cell: two digits, ``<1e-4`` below that."""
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
        f"jibsway {__version__}. Base scenario `{command_name(sweep.scenario_path)}`, "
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
    outcomes = league.outcomes.set_index("controller")
    pct = f"{100 * spec.level:g} %"
    lines += [
        "## Ranking",
        "",
        "By the mean composite cost over the draws (lower is better; defined below), the "
        "statistic `figures/league.png` shows too. The last column compares each controller "
        "with the next one down, draw by draw.",
        "",
        f"| rank | controller | mean cost [{pct} CI] | failed | reached [{pct} CI] "
        f"| restricted mean reaching time [{pct} CI] "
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
        o = outcomes.loc[r["controller"]]
        lines.append(
            f"| {r['rank']} | {r['controller']} | {fmt(r['mean_cost'])} "
            f"[{fmt(r['mean_ci_low'])}, {fmt(r['mean_ci_high'])}] | {r['failed']} "
            f"| {_rate(o)} | {_rmst(o)} | {vs} |"
        )
    lines += [
        "",
        f"Reached: runs that reached the target of {league.draws}, with the exact "
        "(Clopper-Pearson) interval of the share. Restricted mean reaching time: the "
        "Kaplan-Meier mean time to reach, every run that did not reach counted at the "
        "horizon of "
        + (f"{fmt(float(outcomes['horizon_s'].iloc[0]))} s" if len(outcomes) else "n/a")
        + " (censored there), with its Klein-Moeschberger interval.",
        "",
    ]
    shown = cause_columns(league.causes.ravel())
    lines += [
        "",
        "## Outcome per controller",
        "",
        "In rank order, as every table and figure below. Every run by its cause "
        "(`analysis/verdict.py`): reached, not settled (completed, "
        "no limit crossed, an axis outside its band at the end), or the first reason it "
        "failed.",
        "",
        "| controller | " + " | ".join(CAUSE_LABELS[c] for c in shown) + " |",
        "| --- |" + " --- |" * len(shown),
    ]
    for name in league.order:
        i = names.index(name)
        cells = [str(int(np.sum(league.causes[i] == c))) for c in shown]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "## Medians (95 % bootstrap CI)",
        "",
        "| metric | " + " | ".join(league.order) + " |",
        "| --- |" + " --- |" * len(names),
    ]
    table = league.table
    for m in (*spec.metrics, COST):
        cells = []
        for name in league.order:
            row = table[(table["controller"] == name) & (table["metric"] == m)].iloc[0]
            cell = _ci(row)
            notes = []
            if row["n_excluded"]:
                notes.append(f"n={row['n']}")
            if row["n_censored"]:
                notes.append(f"{row['n_censored']} not settled")
            cells.append(cell + (f" ({', '.join(notes)})" if notes else ""))
        lines.append(f"| {label(m)} | " + " | ".join(cells) + " |")
    lines += ["", *_pair_sections(league)]
    lines += ["", *_definitions(league)]
    return "\n".join(lines) + "\n"


def _rate(o: Any) -> str:
    if not o["runs"]:
        return "n/a"
    return (
        f"{int(o['reached'])} ({100 * o['rate']:.1f} %) "
        f"[{100 * o['rate_low']:.1f}, {100 * o['rate_high']:.1f} %]"
    )


def _rmst(o: Any) -> str:
    if not math.isfinite(o["rmst_s"]):
        return "n/a"
    return f"{fmt(o['rmst_s'])} s [{fmt(o['rmst_low'])}, {fmt(o['rmst_high'])}]"


def _matrix(names: list[str], cell: Any) -> list[str]:
    """A markdown matrix, row against column, ``cell(i, j)`` off the diagonal."""
    out = [
        "| row vs column | " + " | ".join(names) + " |",
        "| --- |" + " --- |" * len(names),
    ]
    for i, a in enumerate(names):
        cells = ["" if i == j else cell(i, j) for j in range(len(names))]
        out.append(f"| **{a}** | " + " | ".join(cells) + " |")
    return out


def _pair_sections(league: League) -> list[str]:
    """The pairwise comparisons of the cost and of reaching, as matrices in rank order."""
    names = league.order
    mats = pair_matrices(league)

    def cell(key: str, digits: str) -> Any:
        effect, p = mats[key]

        def one(i: int, j: int) -> str:
            if not math.isfinite(p[i, j]):
                return "n/a"
            text = f"{effect[i, j] + 0.0:{digits}} ({p_text(p[i, j])})"
            return f"**{text}**" if p[i, j] < ALPHA else text

        return one

    return [
        "## Pairwise comparisons",
        "",
        "![pairwise comparisons](figures/pairs.png)",
        "",
        "Controllers in rank order. **Composite cost**: each cell is the matched-pairs "
        "rank-biserial correlation r of cost(row) - cost(column) over the draws (-1: the "
        "row costs less on every draw, +1: more; 0: no tendency) and, in brackets, the "
        "Holm-adjusted Wilcoxon signed-rank p; bold where that p is below "
        f"{ALPHA:g}. Every metric's paired differences, with Cohen's d_z and the wins, "
        "are in `pairs.csv`.",
        "",
        *_matrix(names, cell("cost", "+.2f")),
        "",
        "**Reaching the target**: each cell is the share of draws the row reached minus the "
        "share the column reached (positive: the row reached more often) and, in brackets, "
        "the Holm-adjusted exact McNemar p of the draws where exactly one of the two reached "
        "(`mcnemar.csv` holds the 2 x 2 counts).",
        "",
        *_matrix(names, cell("reached", "+.2f")),
        "",
        "![medians, intervals and the ranking](figures/league.png)",
    ]


def _versus(cost_pairs: Any, a: str, b: str) -> str:
    row = cost_pairs[(cost_pairs["controller_a"] == a) & (cost_pairs["controller_b"] == b)]
    sign = 1.0
    if row.empty:
        row = cost_pairs[(cost_pairs["controller_a"] == b) & (cost_pairs["controller_b"] == a)]
        sign = -1.0
    r = row.iloc[0]
    d, lo, hi = sign * r["median_diff"], sign * r["ci_low"], sign * r["ci_high"]
    lo, hi = min(lo, hi), max(lo, hi)
    p, holm = p_text(r["p_value"]), p_text(r["p_holm"])
    return f"{fmt(d)} [{fmt(lo)}, {fmt(hi)}] vs {b}, p {p} ({holm})"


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
        f"of a failed run: {fmt(spec.failed)}. cap = {fmt(spec.cap)}. A scale that is not "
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
        out.append(f"| {label(m)} | {fmt(spec.weights[m])} | {fmt(s)} | {source} |")
    censored = [m for m in spec.metrics if is_settling_time(m)]
    out += [
        "",
        f"- **Bootstrap.** Percentile intervals at {100 * spec.level:g} % from "
        f"{spec.resamples:,} resamples of the draws (pairs resampled together) by "
        '`scipy.stats.bootstrap(method="percentile")`, numpy `default_rng` seeded per '
        "interval from `SeedSequence("
        f"{spec.boot_seed}, spawn_key=sha256(controllers, metric))`; linear "
        "quantiles. The ranking's interval is that of the mean cost.",
        "- **Effect sizes** (`pairs.csv`) of the differences d = a - b: the matched-pairs "
        "rank-biserial correlation r = (R+ - R-) / (R+ + R-) (sums of the ranks of |d| over "
        "the positive and the negative differences, zeros dropped; -1 means a is lower on "
        "every draw), Cohen's d_z = mean(d) / sd(d), and the draws a wins (a < b), b wins "
        "and ties.",
        "- **Reached** is a yes/no outcome per run. Its share has the exact Clopper-Pearson "
        'interval (`scipy.stats.binomtest(...).proportion_ci(method="exact")`); two '
        "controllers are compared by the exact McNemar test, the two-sided binomial p "
        "(p = 1/2) of the draws where exactly one of them reached (1 when there are none), "
        "Holm-adjusted over every pair (`mcnemar.csv`).",
        "- **Restricted mean reaching time** (`reached.csv`): the reaching time is censored "
        "for a run that did not reach, at the horizon (the draw's longest run: it had not "
        "reached by then). The Kaplan-Meier estimate S(t) of the share not yet reached "
        "(`scipy.stats.ecdf` on the censored data), integrated from 0 to the horizon, is the "
        "mean reaching time with every unreached run counted at the horizon; its interval "
        "is normal with the Klein-Moeschberger standard error. Unlike the median "
        "of `reaching_time_s` above (completed runs only), it counts every run.",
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
        "`pairs.csv` (per pair and metric: median difference a - b, interval, p, Holm's p, "
        "effect sizes, wins), `reached.csv` (per controller in rank order: reached, its "
        "interval, the restricted mean reaching time), `mcnemar.csv` (per pair: the 2 x 2 "
        "table of reached, p, Holm's p), "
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
        "reached_rate": {
            str(r["controller"]): {"rate": r["rate"], "low": r["rate_low"], "high": r["rate_high"]}
            for r in league.outcomes.to_dict("records")
        },
        "restricted_mean_reaching_time_s": {
            str(r["controller"]): {
                "estimate": r["rmst_s"],
                "low": r["rmst_low"],
                "high": r["rmst_high"],
                "horizon": r["horizon_s"],
            }
            for r in league.outcomes.to_dict("records")
        },
        "ranking": [str(x) for x in league.ranking["controller"]],
        "mean_cost": [float(x) for x in np.asarray(league.ranking["mean_cost"], dtype=float)],
    }
