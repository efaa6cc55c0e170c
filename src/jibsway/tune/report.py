"""``tune.json`` and ``summary.md`` of a tune: the default and the tuned gains, side by side.

The comparison that counts is on the held-out (validation) draws, which no trial saw: per
draw, the tuned gains' objective minus the default's, with the median of those paired
differences, its 95 % percentile bootstrap interval (10,000 resamples of the draws, seeded
by the spec's seed) and the Wilcoxon signed-rank p-value
(:func:`jibsway.analysis.stats.paired_bootstrap`).  Negative is better: the objective is
minimized.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..analysis.stats import PairedComparison, paired_bootstrap
from .spec import TuneSpec
from .study import TuneOutcome, statistic, trial_rows

N_BOOT = 10_000
LEVEL = 0.95


def difference(spec: TuneSpec, outcome: TuneOutcome) -> PairedComparison:
    """Tuned minus default per validation draw (see the module docstring)."""
    return paired_bootstrap(
        outcome.best_validation,
        outcome.default_validation,
        n_boot=N_BOOT,
        level=LEVEL,
        seed=spec.seed,
    )


def tune_json(spec: TuneSpec, outcome: TuneOutcome) -> dict[str, Any]:
    """The content of ``tune.json``."""
    d = difference(spec, outcome)
    return {
        "spec": str(spec.path),
        "controller": {"name": spec.controller.name, "kind": spec.controller.kind},
        "sampler": spec.sampler,
        "seed": spec.seed,
        "samples": spec.samples,
        "validation_samples": spec.validation,
        "objective": {
            "statistic": spec.objective.statistic,
            "metrics": spec.objective.metrics,
            "penalty": spec.objective.penalty,
        },
        "default": {
            "train": statistic(spec, outcome.default_train),
            "validation": statistic(spec, outcome.default_validation),
            "params": outcome.default_params,
        },
        "best": {
            "number": outcome.best_number,
            "train": statistic(spec, outcome.best_train),
            "validation": statistic(spec, outcome.best_validation),
            "params": outcome.best_params,
        },
        "validation_difference": {
            "what": "tuned minus default per held-out draw (negative: better)",
            "median": d.median_diff,
            "low": d.low,
            "high": d.high,
            "level": d.level,
            "p_value": d.p_value,
            "n": d.n,
            "n_boot": d.n_boot,
        },
        "validation_values": {
            "default": outcome.default_validation.tolist(),
            "best": outcome.best_validation.tolist(),
        },
        "trials": list(trial_rows(outcome.study)),
    }


def _g(x: float) -> str:
    if not math.isfinite(x):
        return "n/a"
    return f"{x:.4g}"


def summary_md(spec: TuneSpec, outcome: TuneOutcome) -> str:
    """``summary.md``: the gains, the objective on both draw sets, the paired difference."""
    d = difference(spec, outcome)
    obj = spec.objective
    terms = " + ".join(f"{w:g} {name}" for name, w in obj.metrics.items())
    dv = statistic(spec, outcome.default_validation)
    bv = statistic(spec, outcome.best_validation)
    change = 100.0 * (bv - dv) / abs(dv) if dv != 0 else math.nan
    better = int(np.sum(outcome.best_validation < outcome.default_validation))
    worse = int(np.sum(outcome.best_validation > outcome.default_validation))
    pen = obj.penalty
    lines = [f"# Tune of {spec.controller.name} ({spec.path.name})", ""]
    if spec.description:
        lines += [spec.description, ""]
    lines += [
        f"- controller: `{spec.controller.kind}`; sampler: {spec.sampler.upper()} (optuna), "
        f"seed {spec.seed}; {spec.trials} trials",
        f"- objective: the {obj.statistic} over the draws of {terms}; a run that fails or stops "
        f"scores {pen:g}",
        f"- draws: {spec.samples} training draws per trial, {spec.validation} held-out "
        "validation draws (disjoint from the training draws)",
        "",
        "## Gains",
        "",
        "| option | range | default | tuned |",
        "|---|---|---|---|",
    ]
    for r in spec.ranges:
        rng = f"[{r.low:g}, {r.high:g}]{' (log)' if r.log else ''}"
        lines.append(f"| `{r.key}` | {rng} | {_g(r.default)} | {_g(outcome.best_params[r.key])} |")
    lines += [
        "",
        f"The tuned gains are trial {outcome.best_number}.",
        "",
        f"## Objective ({obj.statistic} over the draws)",
        "",
        "| draws | default | tuned | change |",
        "|---|---|---|---|",
    ]
    dt, bt = statistic(spec, outcome.default_train), statistic(spec, outcome.best_train)
    ct = 100.0 * (bt - dt) / abs(dt) if dt != 0 else math.nan
    lines.append(f"| training ({spec.samples}) | {_g(dt)} | {_g(bt)} | {_g(ct)} % |")
    lines.append(f"| held-out ({spec.validation}) | {_g(dv)} | {_g(bv)} | {_g(change)} % |")
    lines += [
        "",
        "## On the held-out draws, draw by draw",
        "",
        f"Tuned minus default, per draw (negative is better): median {_g(d.median_diff)}, "
        f"{100 * d.level:g} % bootstrap CI [{_g(d.low)}, {_g(d.high)}] ({d.n_boot:,} resamples), "
        f"Wilcoxon signed-rank p = {d.p_value:.3g}, over {d.n} draws.  The tuned gains do "
        f"better on {better} draws and worse on {worse}.",
        "",
        f"Runs that failed or stopped (scored {pen:g}): default "
        f"{int(np.sum(outcome.default_validation >= pen))}, tuned "
        f"{int(np.sum(outcome.best_validation >= pen))}.",
        "",
        "`tune.json` has every trial and the per-draw values; `study.db` is the optuna study "
        "(`optuna-dashboard sqlite:///study.db` from this folder); `tuned.toml` is the base "
        "scenario with the tuned gains.",
        "",
    ]
    return "\n".join(lines)
