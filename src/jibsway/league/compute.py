"""The league's statistics, from a sweep's table: paired by draw, reproducible bit for bit.

**Draws.**  A draw is one (grid point, sample) of the sweep; every controller ran on it
(:func:`paired_units` checks that the table really is paired: one run per controller per
draw, the same seed and the same drawn values).  A draw that the scenario refused for any
controller (status ``invalid_input``) is left out for every controller and counted.

**Failed runs** are the runs that did not complete (a stop event, a model-domain failure),
and the completed runs in which a limit event set to ``warn`` fired (the rope pushed, the
swing passed its limit, ...): :func:`jibsway.analysis.verdict.failed`.  Their metrics do
not describe a physical lift, so they are left out of every metric's statistics
(``n_excluded`` in ``league.csv``, ``n_failed`` counts them), and enter the composite cost
with the penalty ``[cost] failed``.  ``causes`` gives each run's cause
(:mod:`jibsway.analysis.verdict`).

**Runs that did not settle.**  A settling time (``t_r_*``, ``t_c_*``, ``reaching_time_s``)
is NaN in a completed run that never settled; it enters as the run's length, a censored
value ("at least the whole run"), counted in ``n_censored``.  A median at the run's length
therefore means at least half the runs did not settle.  Any other metric that is not a
number in a completed run is left out (``n_excluded``).

**Composite cost**, per run::

    cost = sum_m w_m min(x_m / s_m, cap) / sum_m w_m          (a completed run)
    cost = failed                                               (a failed run)

over the metrics with a weight ``w_m > 0``; ``s_m`` is ``[cost.scale]``'s value or else
the pooled median of ``x_m`` over every completed run of every controller (the pooled mean
if that median is 0, and 1 if both are).  Each term is at most ``cap`` (an infinite value
is ``cap``), so no metric can outweigh the others by more than its weight times ``cap``,
and a failure (``failed``, default ``cap``) costs as much as a completed run that is
``cap`` times worse than the scale on every metric.  A weighted metric that is not defined
in a completed run (the residual swing of a run that ends before the reference does) is
left out of that run's sums; a run with none defined has no cost.
The ranking is by the mean cost over the draws (bounded terms keep the mean robust, and it
counts failures at their rate), ties broken by the median cost and then the name.

**Reaching the target** (a binary outcome per run, :data:`~jibsway.analysis.verdict.REACHED`:
completed, every axis in its band at the end, no limit event): each controller's share
with its exact Clopper-Pearson interval, and per pair of controllers the exact McNemar test
on the draws where one reached and the other did not (Holm-adjusted over the pairs):
``reached.csv`` and ``mcnemar.csv``.

**Reaching time as a censored time.**  A run that did not reach (failed, stopped, not
settled) is censored at the horizon, the run's planned length (per draw, the longest
``t_end`` of its runs): it had not reached by then.  Each controller's Kaplan-Meier
restricted mean reaching time to the horizon (the smallest of the draws' horizons) is the
mean reaching time with every unreached run counted at the horizon, with its
Klein-Moeschberger interval (``rmst_s`` in ``reached.csv``).

**Effect sizes** of every paired comparison (``pairs.csv``): the matched-pairs
rank-biserial correlation and Cohen's d_z of the differences a - b, and the draws each
controller wins (lower is better) or ties.

**Bootstrap seeds.**  Every interval has its own stream,
``SeedSequence(bootstrap.seed, spawn_key=words(sha256(tag)))`` with the tag naming the
controller(s) and the metric, so a controller's interval does not change when another
controller joins the league.  The statistics are those of :mod:`jibsway.analysis.stats`.
"""

from __future__ import annotations

import hashlib
import math
import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ..analysis.stats import (
    BootstrapCI,
    EffectSizes,
    PairedComparison,
    bootstrap_ci,
    bootstrap_median_ci,
    clopper_pearson,
    effect_sizes,
    holm,
    mcnemar_exact,
    paired_bootstrap,
    restricted_mean,
)
from ..analysis.verdict import REACHED
from ..analysis.verdict import failed as is_failed
from ..campaign.report import INVALID, derived
from .spec import COST, LeagueSpec, is_settling_time

if TYPE_CHECKING:
    import pandas as pd

LEAGUE_COLUMNS = (
    "controller",
    "metric",
    "median",
    "ci_low",
    "ci_high",
    "n",
    "n_excluded",
    "n_failed",
    "n_censored",
)
PAIR_COLUMNS = (
    "controller_a",
    "controller_b",
    "metric",
    "median_diff",
    "ci_low",
    "ci_high",
    "p_value",
    "p_holm",
    "n_pairs",
    "n_zero",
    "rank_biserial",
    "cohen_dz",
    "wins_a",
    "wins_b",
    "ties",
)
REACHED_COLUMNS = (
    "controller",
    "runs",
    "reached",
    "rate",
    "rate_low",
    "rate_high",
    "rmst_s",
    "rmst_low",
    "rmst_high",
    "rmst_se",
    "horizon_s",
    "censored",
)
MCNEMAR_COLUMNS = (
    "controller_a",
    "controller_b",
    "both",
    "a_only",
    "b_only",
    "neither",
    "p_value",
    "p_holm",
)
RANK_COLUMNS = (
    "rank",
    "controller",
    "mean_cost",
    "mean_ci_low",
    "mean_ci_high",
    "median_cost",
    "runs",
    "failed",
    "reached",
)


class UnpairedError(ValueError):
    """The table is not one run per controller on shared draws (a bug or a tampered folder)."""


def with_holm(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """``rows`` (one family of tests, each with a ``p_value``) given ``p_holm``, Holm's
    adjustment over the family; the same list, changed in place."""
    for r, p in zip(rows, holm([r["p_value"] for r in rows]), strict=True):
        r["p_holm"] = float(p)
    return rows


def stream(seed: int, *tag: str) -> np.random.SeedSequence:
    """The bootstrap stream of one interval, named by ``tag`` (controllers and metric)."""
    digest = hashlib.sha256("\0".join(tag).encode()).digest()
    words = tuple(int.from_bytes(digest[i : i + 4], "little") for i in range(0, 16, 4))
    return np.random.SeedSequence(seed, spawn_key=words)


def paired_units(spec: LeagueSpec, table: pd.DataFrame) -> pd.DataFrame:
    """``table`` in draw-major order, checked to be paired; raise :class:`UnpairedError`.

    Paired means: every run of the sweep is there once, in the order (grid point, sample,
    controller); the controllers of a draw agree on the grid point, the sample, the seed
    and every drawn value (bit for bit).
    """
    names = spec.names
    k = len(names)
    t = table.sort_values("run_id", kind="stable").reset_index(drop=True)
    n_runs = spec.sweep.n_runs
    if len(t) != n_runs or not np.array_equal(t["run_id"].to_numpy(), np.arange(n_runs)):
        raise UnpairedError(f"the table has {len(t)} runs; the league has {n_runs}, once each")
    expected = np.tile(np.array(names, dtype=object), n_runs // k)
    if not np.array_equal(t["controller"].to_numpy(dtype=object), expected):
        raise UnpairedError("the runs are not ordered draw by draw, one per controller")
    for col in ("point", "sample", "seed", *spec.sweep.vary.keys):
        values = t[col].to_numpy().reshape(-1, k)
        first = values[:, :1]
        same = values == first
        if values.dtype.kind == "f":
            same |= np.isnan(values) & np.isnan(first)
        if not np.all(same):
            draw = int(np.flatnonzero(~np.all(same, axis=1))[0])
            raise UnpairedError(f"draw {draw}: the controllers differ in {col!r}")
    return t


@dataclass(frozen=True)
class League:
    """The statistics of a league.

    Attributes
    ----------
    spec
        The league spec.
    draws, dropped
        Draws in the statistics, and draws left out (invalid input for some controller).
    values
        Per reported metric, a ``(controllers, draws)`` array: censored settling times
        filled in, NaN where the run is left out.
    failed, reached, censored
        ``(controllers, draws)`` masks (``censored`` per settling-time metric).
    causes
        ``(controllers, draws)``: each run's cause (:data:`~jibsway.analysis.verdict.CAUSES`).
    cost
        ``(controllers, draws)``: the composite cost, NaN where it is not defined.
    scales
        Per reported metric: ``(scale, "given" | "pooled median" | ...)``.
    table, pairs, ranking, outcomes, mcnemar
        ``league.csv``, ``pairs.csv``, the ranking, ``reached.csv`` and ``mcnemar.csv``,
        as frames (the ranking, ``reached.csv``, in rank order).
    """

    spec: LeagueSpec
    draws: int
    dropped: int
    values: dict[str, np.ndarray]
    failed: np.ndarray
    reached: np.ndarray
    causes: np.ndarray
    censored: dict[str, np.ndarray]
    cost: np.ndarray
    scales: dict[str, tuple[float, str]]
    table: pd.DataFrame
    pairs: pd.DataFrame
    ranking: pd.DataFrame
    outcomes: pd.DataFrame
    mcnemar: pd.DataFrame

    @property
    def order(self) -> list[str]:
        """The controllers from best to worst (the ranking's order)."""
        return [str(x) for x in self.ranking["controller"]]


def _scale(pooled: np.ndarray) -> tuple[float, str]:
    v = pooled[np.isfinite(pooled)]
    if v.size:
        med = float(np.median(v))
        if med > 0:
            return med, "pooled median"
        mean = float(np.mean(v))
        if mean > 0:
            return mean, "pooled mean (the median is 0)"
    return 1.0, "1 (every value is 0)"


def composite_cost(
    values: dict[str, np.ndarray],
    failed: np.ndarray,
    weights: dict[str, float],
    scales: dict[str, float],
    cap: float,
    penalty: float,
) -> np.ndarray:
    """The composite cost of each run (see the module docstring); arrays of equal shape."""
    acc = np.zeros(failed.shape)
    total = np.zeros(failed.shape)
    for m, w in weights.items():
        if w <= 0:
            continue
        with np.errstate(invalid="ignore"):
            term = np.minimum(values[m] / scales[m], cap)
        defined = ~np.isnan(term)
        acc += np.where(defined, w * term, 0.0)
        total += np.where(defined, w, 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        cost = np.where(total > 0, acc / total, np.nan)
    return np.where(failed, penalty, cost)


def rank(names: tuple[str, ...], cost: np.ndarray) -> list[int]:
    """Indices of ``names`` from best to worst: mean cost, then median cost, then name.

    ``cost`` is ``(controllers, draws)``; NaN entries are left out of a controller's mean.
    """

    def key(i: int) -> tuple[float, float, str]:
        v = cost[i][np.isfinite(cost[i])]
        if v.size == 0:
            return (math.inf, math.inf, names[i])
        return (float(np.mean(v)), float(np.median(v)), names[i])

    return sorted(range(len(names)), key=key)


def compute_league(spec: LeagueSpec, table: pd.DataFrame, workers: int | None = None) -> League:
    """Every statistic of the league from the sweep's ``table`` (see the module docstring),
    the bootstraps on ``workers`` threads (default: every core; the results are the same)."""
    t = derived(paired_units(spec, table))
    names = spec.names
    k = len(names)

    def grid(col: str) -> np.ndarray:
        return t[col].to_numpy().reshape(-1, k).T  # (controllers, draws)

    status = grid("status")
    keep = ~np.any(status == INVALID, axis=0)
    causes = grid("cause")[:, keep].astype(str)
    failed = np.vectorize(is_failed, otypes=[bool])(causes)
    completed = ~failed  # completed as a physical lift: the runs the statistics describe
    reached = causes == REACHED
    t_end = grid("t_end")[:, keep].astype(np.float64)
    values: dict[str, np.ndarray] = {}
    for_cost: dict[str, np.ndarray] = {}  # as values, but an infinite value stays
    censored: dict[str, np.ndarray] = {}
    for m in spec.metrics:
        v = grid(m)[:, keep].astype(np.float64)
        if is_settling_time(m):
            cens = completed & np.isnan(v)
            v = np.where(cens, t_end, v)
            censored[m] = cens
        for_cost[m] = np.where(completed, v, np.nan)
        values[m] = np.where(completed & np.isfinite(v), v, np.nan)
    scales = {
        m: (spec.scales[m], "given") if m in spec.scales else _scale(values[m].ravel())
        for m in spec.metrics
    }
    cost = composite_cost(
        for_cost,
        failed,
        spec.weights,
        {m: s for m, (s, _) in scales.items()},
        spec.cap,
        spec.failed,
    )
    threads = workers or os.cpu_count() or 1
    with ThreadPoolExecutor(threads, thread_name_prefix="jibsway-league") as pool:
        masks = (failed, reached, causes)
        return _statistics(spec, pool, t, keep, values, masks, censored, cost, scales)


def _statistics(
    spec: LeagueSpec,
    pool: ThreadPoolExecutor,
    t: pd.DataFrame,
    keep: np.ndarray,
    values: dict[str, np.ndarray],
    masks: tuple[np.ndarray, np.ndarray, np.ndarray],
    censored: dict[str, np.ndarray],
    cost: np.ndarray,
    scales: dict[str, tuple[float, str]],
) -> League:
    """The intervals and tests of :func:`compute_league`, the bootstraps on ``pool``'s
    threads (each has its own stream, so the results do not depend on the threads).
    ``masks`` are ``failed, reached, causes``."""
    import pandas as pd

    failed, reached, causes = masks
    names = spec.names
    k = len(names)

    def grid(col: str) -> np.ndarray:
        return t[col].to_numpy().reshape(-1, k).T  # (controllers, draws)

    def row_of(m: str, i: int) -> np.ndarray:
        return cost[i] if m == COST else values[m][i]

    cells = [(i, m) for i in range(k) for m in (*spec.metrics, COST)]

    def median_ci(cell: tuple[int, str]) -> BootstrapCI:
        i, m = cell
        v = row_of(m, i)
        return bootstrap_median_ci(
            v[np.isfinite(v)],
            n_boot=spec.resamples,
            level=spec.level,
            seed=stream(spec.boot_seed, names[i], m),
        )

    cis = pool.map(median_ci, cells)
    rows: list[dict[str, Any]] = []
    for (i, m), ci in zip(cells, cis, strict=True):
        cens = censored.get(m)
        rows.append(
            {
                "controller": names[i],
                "metric": m,
                "median": ci.estimate,
                "ci_low": ci.low,
                "ci_high": ci.high,
                "n": ci.n,
                "n_excluded": int(row_of(m, i).size - ci.n),
                "n_failed": int(failed[i].sum()),
                "n_censored": int(cens[i].sum()) if cens is not None else 0,
            }
        )
    pairs = [(m, i, j) for m in (*spec.metrics, COST) for i in range(k) for j in range(i + 1, k)]

    def compare(pair: tuple[str, int, int]) -> tuple[PairedComparison, EffectSizes]:
        m, i, j = pair
        a, b = row_of(m, i), row_of(m, j)
        both = np.isfinite(a) & np.isfinite(b)
        res = paired_bootstrap(
            a[both],
            b[both],
            n_boot=spec.resamples,
            level=spec.level,
            seed=stream(spec.boot_seed, names[i], names[j], m),
        )
        return res, effect_sizes(a[both] - b[both])

    compared = dict(zip(pairs, pool.map(compare, pairs), strict=True))
    pair_rows: list[dict[str, Any]] = []
    for m in (*spec.metrics, COST):
        family: list[dict[str, Any]] = []
        for i in range(k):
            for j in range(i + 1, k):
                res, eff = compared[(m, i, j)]
                family.append(
                    {
                        "controller_a": names[i],
                        "controller_b": names[j],
                        "metric": m,
                        "median_diff": res.median_diff,
                        "ci_low": res.low,
                        "ci_high": res.high,
                        "p_value": res.p_value,
                        "n_pairs": res.n,
                        "n_zero": res.n_zero,
                        "rank_biserial": eff.rank_biserial,
                        "cohen_dz": eff.cohen_dz,
                        "wins_a": eff.wins_a,
                        "wins_b": eff.wins_b,
                        "ties": eff.ties,
                    }
                )
        pair_rows += with_holm(family)
    order = rank(names, cost)
    finite = [cost[i][np.isfinite(cost[i])] for i in order]
    means = pool.map(
        lambda iv: bootstrap_ci(
            iv[1],
            statistic="mean",
            n_boot=spec.resamples,
            level=spec.level,
            seed=stream(spec.boot_seed, names[iv[0]]),
        ),
        zip(order, finite, strict=True),
    )
    rank_rows = []
    for place, (i, v, mean) in enumerate(zip(order, finite, means, strict=True), start=1):
        rank_rows.append(
            {
                "rank": place,
                "controller": names[i],
                "mean_cost": mean.estimate,
                "mean_ci_low": mean.low,
                "mean_ci_high": mean.high,
                "median_cost": float(np.median(v)) if v.size else math.nan,
                "runs": int(failed.shape[1]),
                "failed": int(failed[i].sum()),
                "reached": int(reached[i].sum()),
            }
        )
    outcomes, mcnemar = _reached_statistics(spec, [names[i] for i in order], grid, keep, reached)
    return League(
        spec=spec,
        draws=int(keep.sum()),
        dropped=int((~keep).sum()),
        values=values,
        failed=failed,
        reached=reached,
        causes=causes,
        censored=censored,
        cost=cost,
        scales=scales,
        table=pd.DataFrame(rows, columns=list(LEAGUE_COLUMNS)),
        pairs=pd.DataFrame(pair_rows, columns=list(PAIR_COLUMNS)),
        ranking=pd.DataFrame(rank_rows, columns=list(RANK_COLUMNS)),
        outcomes=outcomes,
        mcnemar=mcnemar,
    )


def _reached_statistics(
    spec: LeagueSpec,
    order: list[str],
    grid: Any,
    keep: np.ndarray,
    reached: np.ndarray,
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """``reached.csv`` (in rank order) and ``mcnemar.csv`` (see the module docstring)."""
    import pandas as pd

    names = list(spec.names)
    t_end = grid("t_end")[:, keep].astype(np.float64)
    reach_t = grid("reaching_time_s")[:, keep].astype(np.float64)
    event = reached & np.isfinite(reach_t)
    horizon_d = np.max(t_end, axis=0) if t_end.size else np.empty(0)  # per draw
    horizon = float(np.min(horizon_d)) if horizon_d.size else math.nan
    rows = []
    for name in order:
        i = names.index(name)
        time = np.where(event[i], reach_t[i], horizon_d)
        k, n = int(reached[i].sum()), int(reached.shape[1])
        low, high = clopper_pearson(k, n, spec.level)
        rm = (
            restricted_mean(time, event[i], horizon, spec.level)
            if n
            else restricted_mean([], [], 1.0, spec.level)
        )
        rows.append(
            {
                "controller": name,
                "runs": n,
                "reached": k,
                "rate": k / n if n else math.nan,
                "rate_low": low,
                "rate_high": high,
                "rmst_s": rm.estimate,
                "rmst_low": rm.low,
                "rmst_high": rm.high,
                "rmst_se": rm.se,
                "horizon_s": horizon,
                "censored": int(n - event[i].sum()),
            }
        )
    pair_rows: list[dict[str, Any]] = []
    for i in range(len(names)):
        for j in range(i + 1, len(names)):
            res = mcnemar_exact(reached[i], reached[j])
            pair_rows.append(
                {
                    "controller_a": names[i],
                    "controller_b": names[j],
                    "both": res.both,
                    "a_only": res.a_only,
                    "b_only": res.b_only,
                    "neither": res.neither,
                    "p_value": res.p_value,
                }
            )
    with_holm(pair_rows)
    return (
        pd.DataFrame(rows, columns=list(REACHED_COLUMNS)),
        pd.DataFrame(pair_rows, columns=list(MCNEMAR_COLUMNS)),
    )


def csv_bytes(frame: pd.DataFrame) -> bytes:
    """A frame as CSV; floats as ``repr`` (they read back bit for bit), NaN as empty."""
    return frame.to_csv(index=False, lineterminator="\n").encode()


ALPHA = 0.05
"""The Holm-adjusted p below which a pair's difference is marked (bold in pairs.png and
league.md)."""


def pair_matrices(league: League) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per heat map (``"cost"``, ``"reached"``): ``(effect, p_holm)``, ``(k, k)`` arrays in
    rank order, row against column; NaN on the diagonal and where there is no value.

    ``cost``'s effect is the rank-biserial correlation of cost(row) - cost(column);
    ``reached``'s is the share of draws reached by the row minus that of the column.
    """
    names = league.order
    k = len(names)
    out: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    cost = league.pairs[league.pairs["metric"] == COST]
    effect, p = np.full((k, k), math.nan), np.full((k, k), math.nan)
    for r in cost.to_dict("records"):
        i, j = names.index(r["controller_a"]), names.index(r["controller_b"])
        effect[i, j], effect[j, i] = r["rank_biserial"], -r["rank_biserial"]
        p[i, j] = p[j, i] = r["p_holm"]
    out["cost"] = (effect, p)
    effect, p = np.full((k, k), math.nan), np.full((k, k), math.nan)
    for r in league.mcnemar.to_dict("records"):
        i, j = names.index(r["controller_a"]), names.index(r["controller_b"])
        n = r["both"] + r["a_only"] + r["b_only"] + r["neither"]
        share = (r["a_only"] - r["b_only"]) / n if n else math.nan
        effect[i, j], effect[j, i] = share, -share
        p[i, j] = p[j, i] = r["p_holm"]
    out["reached"] = (effect, p)
    return out
