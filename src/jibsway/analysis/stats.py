"""Paired statistics for comparing controllers: bootstrap confidence intervals, the
Wilcoxon signed-rank test, effect sizes, exact McNemar, Clopper-Pearson intervals and the
Kaplan-Meier restricted mean.  Numpy arrays in, small frozen results out.

**Bootstrap.**  The percentile bootstrap (Efron & Tibshirani 1993, ch. 13) of
:func:`scipy.stats.bootstrap` (``method="percentile"``): ``n_boot`` resamples of the
``n`` values, drawn with replacement as ``integers(0, n, (batch, n))`` from
``numpy.random.default_rng(seed)``, the statistic of each, and the interval between the
``(1 - level) / 2`` and ``(1 + level) / 2`` quantiles of those statistics (linear
interpolation).  Percentile rather than BCa: BCa's acceleration comes from the jackknife,
which is inconsistent for the median.  The resamples are drawn in batches whose size
depends only on ``n``, so the result is a function of ``(x, n_boot, level, seed)`` alone
and repeats bit for bit.  (A hand-written resampling on the same stream gives the same
resampled statistics bit for bit, and the same interval to within one unit in the last
place: scipy's quantile rounds differently from numpy's.  ``tests/test_stats.py`` checks
both.)

The resampling is done here rather than by :func:`scipy.stats.bootstrap`, on the same
stream and with the same quantile call, so the intervals are scipy's bit for bit (a test
compares them): a resample's median is an order statistic of the resampled *ranks* of
``x``, found by counting them (``O(n)`` in a compiled kernel, :func:`_median_kernel`),
where scipy gathers the values and partitions each resample (``O(n)`` too, but about
five times as long, measured on the league's 400 values, 10,000 resamples).  The kernel
releases the GIL, so intervals computed in threads run in parallel.

**Paired comparisons** (:func:`paired_bootstrap`) work on the per-pair differences
``d = a - b``: the median of ``d`` (not the difference of the medians), its percentile
bootstrap interval (resampling pairs), and the two-sided Wilcoxon signed-rank p of
:func:`scipy.stats.wilcoxon` on the same ``d``.  Zero differences follow Pratt (1959):
they take part in the ranking and their ranks are dropped (``zero_method="pratt"``);
scipy's ``method="auto"`` then computes the exact p for ``n <= 50`` without ties or zeros,
an exhaustive permutation p for ``n <= 13`` with them, and the tie-corrected normal
approximation otherwise.  When every difference is zero there is no evidence either way,
and p is 1.

**Effect sizes** of the same differences (:func:`effect_sizes`): the matched-pairs
rank-biserial correlation (Kerby 2014), ``r = (R+ - R-) / (R+ + R-)`` with ``R+`` and
``R-`` the sums of the ranks of ``|d|`` over the positive and the negative differences
(zeros dropped, ties at their mean rank), in [-1, 1]; Cohen's ``d_z = mean(d) / sd(d)``
(``ddof = 1``); and the win counts (``a < b``, ``a > b``, ``a == b``: lower is better).

**Binary outcomes.**  :func:`mcnemar_exact`: the exact (conditional) McNemar test of
paired yes/no outcomes, the two-sided binomial p of the discordant pairs
(:func:`scipy.stats.binomtest` with p = 1/2); 1 without discordant pairs.
:func:`clopper_pearson`: the exact interval of a success rate from the beta quantiles
(:meth:`scipy.stats.binomtest` ``.proportion_ci(method="exact")``).

**Censored times.**  :func:`kaplan_meier` and :func:`restricted_mean`: the product-limit
estimate (:func:`scipy.stats.ecdf` on right-censored data) of the survival function
``S(t) = P(T > t)`` and its integral from 0 to the horizon ``tau``, the restricted mean
time (RMST, Royston & Parmar 2013), with the standard error of Klein & Moeschberger
(2003, sec. 4.5),
``Var = sum_{t_i <= tau} A_i^2 d_i / (Y_i (Y_i - d_i))`` with ``A_i`` the integral of
``S`` from ``t_i`` to ``tau`` (a term with ``Y_i = d_i`` is 0), and a normal interval
clipped to ``[0, tau]``.

:func:`holm` adjusts a family of p-values for multiple comparisons (Holm 1979).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Any, Literal

import numpy as np

Statistic = Literal["median", "mean"]
SeedLike = int | np.random.SeedSequence
_BLOCK_VALUES = 1 << 21  # values drawn per block of resamples (16 MiB of float64)


@dataclass(frozen=True)
class BootstrapCI:
    """A statistic of a sample and its percentile bootstrap interval.

    Attributes
    ----------
    estimate
        The statistic of the sample itself (NaN when ``n == 0``).
    low, high
        The interval's ends (NaN when ``n == 0``).
    n
        Values in the sample.
    statistic, level, n_boot
        What was computed, the interval's nominal coverage and the number of resamples.
    """

    estimate: float
    low: float
    high: float
    n: int
    statistic: str
    level: float
    n_boot: int

    @property
    def median(self) -> float:
        """The estimate, under the name it has when ``statistic == "median"``."""
        return self.estimate


@dataclass(frozen=True)
class PairedComparison:
    """Paired differences ``a - b``: their median, its bootstrap interval, the Wilcoxon p.

    Attributes
    ----------
    median_diff
        Median of the per-pair differences ``a_i - b_i`` (negative: ``a`` lower).
    low, high
        Percentile bootstrap interval of ``median_diff``.
    p_value
        Two-sided Wilcoxon signed-rank p (Pratt's zeros); 1 when every difference is 0,
        NaN without pairs.
    n
        Pairs.
    n_zero
        Pairs whose difference is exactly 0.
    level, n_boot
        The interval's nominal coverage and the number of resamples.
    """

    median_diff: float
    low: float
    high: float
    p_value: float
    n: int
    n_zero: int
    level: float
    n_boot: int


def _sample(x: np.ndarray | list[float], name: str) -> np.ndarray:
    v = np.asarray(x, dtype=np.float64)
    if v.ndim != 1:
        raise ValueError(f"{name} must be one-dimensional, got shape {v.shape}")
    if not np.all(np.isfinite(v)):
        raise ValueError(f"{name} must be finite; leave out missing values before calling")
    return v


def _check(n_boot: int, level: float) -> None:
    if isinstance(n_boot, bool) or not isinstance(n_boot, int | np.integer) or n_boot < 1:
        raise ValueError(f"n_boot must be a positive integer, got {n_boot!r}")
    if not 0.0 < level < 1.0:
        raise ValueError(f"level must be in (0, 1), got {level!r}")


def _batch(n: int) -> int:
    return max(1, _BLOCK_VALUES // n)


def _resample_medians(
    rank: np.ndarray, ordered: np.ndarray, idx: np.ndarray, counts: np.ndarray, out: np.ndarray
) -> None:
    """``out[r]`` = ``numpy.median(x[idx[r]])`` for each row ``r`` of ``idx (m, n)``.

    ``ordered`` is ``x`` sorted, ``rank[i]`` the place of ``x[i]`` in it (a permutation of
    ``0..n-1``), ``counts`` an ``(n,)`` scratch.  Sorting ``x[idx[r]]`` gives
    ``ordered[sorted(rank[idx[r]])]`` (``ordered`` is non-decreasing), so the middle values
    are ``ordered`` at the middle order statistics of the ranks, which counting finds.
    numpy's median is the mean of the one or two middle values: ``(a + b) / 2`` for an
    even ``n``, the same operations, hence the same bits.
    """
    m, n = idx.shape
    lo = (n - 1) // 2
    hi = n // 2
    for r in range(m):
        for j in range(n):
            counts[j] = 0
        for j in range(n):
            counts[rank[idx[r, j]]] += 1
        seen = 0
        a = -1
        b = n - 1
        for v in range(n):
            seen += counts[v]
            if a < 0 and seen > lo:
                a = v
            if seen > hi:
                b = v
                break
        if n % 2 == 1:
            out[r] = ordered[a]
        else:
            out[r] = (ordered[a] + ordered[b]) / 2.0


@lru_cache(maxsize=1)
def _median_kernel() -> Any:
    """:func:`_resample_medians` compiled (on first use: importing this module stays light)."""
    from .._jit import kernel

    return kernel(_resample_medians)


def bootstrap_stats(
    x: np.ndarray, *, n_boot: int, seed: SeedLike, statistic: Statistic = "median"
) -> np.ndarray:
    """The statistic of each of ``n_boot`` resamples of ``x`` (finite, 1-D, ``n >= 2``).

    The bootstrap distribution behind :func:`bootstrap_ci`'s interval, shape ``(n_boot,)``:
    scipy's resampling (``integers(0, n, (batch, n))`` from ``default_rng(seed)``, batches
    of :func:`_batch` resamples), its statistics bit for bit (module docstring).
    """
    rng = np.random.default_rng(seed)
    n = x.size
    batch = _batch(n)
    out = np.empty(n_boot)
    if statistic == "median":
        order = np.argsort(x, kind="stable")
        ordered = np.ascontiguousarray(x[order])
        rank = np.empty(n, dtype=np.int64)
        rank[order] = np.arange(n)
        counts = np.empty(n, dtype=np.int64)
        medians = _median_kernel()
    for start in range(0, n_boot, batch):
        stop = min(start + batch, n_boot)
        idx = rng.integers(0, n, (stop - start, n), dtype=np.int64)
        if statistic == "median":
            medians(rank, ordered, idx, counts, out[start:stop])
        else:
            out[start:stop] = np.mean(x[idx], axis=-1)
    return out


def _percentile_interval(boot: np.ndarray, level: float) -> tuple[float, float]:
    """The percentile interval of the bootstrap distribution ``boot``, as
    :func:`scipy.stats.bootstrap` computes it (the same quantile call, the same bits)."""
    from scipy.stats import quantile

    alpha = np.asarray((1 - level) / 2, dtype=boot.dtype)
    ci = quantile(boot, np.stack((alpha, 1 - alpha), axis=-1), axis=-1)
    return float(ci[0]), float(ci[1])


def bootstrap_ci(
    x: np.ndarray | list[float],
    *,
    statistic: Statistic = "median",
    n_boot: int = 10_000,
    level: float = 0.95,
    seed: SeedLike = 0,
) -> BootstrapCI:
    """The median (or mean) of ``x`` with its percentile bootstrap interval.

    Parameters
    ----------
    x
        Finite values, one-dimensional (leave out missing values first).
    statistic
        ``"median"`` or ``"mean"``.
    n_boot, level, seed
        Resamples, nominal coverage of the interval, and the seed of the resampling.
    """
    if statistic not in ("median", "mean"):
        raise ValueError(f'statistic must be "median" or "mean", got {statistic!r}')
    v = _sample(x, "x")
    _check(n_boot, level)
    if v.size == 0:
        return BootstrapCI(math.nan, math.nan, math.nan, 0, statistic, level, int(n_boot))
    estimate = float(np.median(v) if statistic == "median" else np.mean(v))
    if v.size == 1:  # every resample is the value itself (scipy refuses one value)
        return BootstrapCI(estimate, estimate, estimate, 1, statistic, level, int(n_boot))
    low, high = _percentile_interval(
        bootstrap_stats(v, n_boot=int(n_boot), seed=seed, statistic=statistic), level
    )
    return BootstrapCI(estimate, low, high, int(v.size), statistic, level, int(n_boot))


def bootstrap_median_ci(
    x: np.ndarray | list[float],
    *,
    n_boot: int = 10_000,
    level: float = 0.95,
    seed: SeedLike = 0,
) -> BootstrapCI:
    """The median of ``x`` and its percentile bootstrap interval (see the module docstring)."""
    return bootstrap_ci(x, statistic="median", n_boot=n_boot, level=level, seed=seed)


def wilcoxon_p(d: np.ndarray) -> float:
    """Two-sided Wilcoxon signed-rank p of the differences ``d`` (Pratt's zeros).

    1 when every difference is zero, NaN when there are none.
    """
    if d.size == 0:
        return math.nan
    if not np.any(d != 0.0):
        return 1.0
    from scipy.stats import wilcoxon

    return float(wilcoxon(d, zero_method="pratt", alternative="two-sided").pvalue)


def paired_bootstrap(
    a: np.ndarray | list[float],
    b: np.ndarray | list[float],
    *,
    n_boot: int = 10_000,
    level: float = 0.95,
    seed: SeedLike = 0,
) -> PairedComparison:
    """Compare paired samples: ``a[i]`` and ``b[i]`` were measured on the same draw ``i``.

    Returns the median of ``a - b``, its percentile bootstrap interval (pairs resampled
    together) and the Wilcoxon signed-rank p on the same differences.
    """
    va, vb = _sample(a, "a"), _sample(b, "b")
    if va.shape != vb.shape:
        raise ValueError(f"a and b must pair up, got {va.size} and {vb.size} values")
    _check(n_boot, level)
    d = va - vb
    ci = bootstrap_ci(d, n_boot=n_boot, level=level, seed=seed)
    return PairedComparison(
        ci.estimate,
        ci.low,
        ci.high,
        wilcoxon_p(d),
        int(d.size),
        int(np.count_nonzero(d == 0.0)),
        level,
        int(n_boot),
    )


def holm(p: np.ndarray | list[float]) -> np.ndarray:
    """Holm's step-down adjustment of a family of p-values (NaN entries stay NaN).

    The ``k``-th smallest of ``m`` p-values becomes ``max_{j <= k} (m - j + 1) p_(j)``,
    capped at 1; rejecting where the adjusted p is below ``alpha`` controls the
    family-wise error rate at ``alpha``.
    """
    v = np.asarray(p, dtype=np.float64)
    out = np.full(v.shape, math.nan)
    ok = np.flatnonzero(np.isfinite(v))
    if ok.size == 0:
        return out
    order = ok[np.argsort(v[ok], kind="stable")]
    m = order.size
    scaled = (m - np.arange(m)) * v[order]
    out[order] = np.minimum(np.maximum.accumulate(scaled), 1.0)
    return out


@dataclass(frozen=True)
class EffectSizes:
    """Effect sizes of paired differences ``d = a - b`` (lower is better).

    Attributes
    ----------
    rank_biserial
        Matched-pairs rank-biserial correlation in [-1, 1] (negative: ``a`` lower); 0 when
        every difference is 0, NaN without pairs.
    cohen_dz
        ``mean(d) / sd(d)`` (``ddof = 1``); NaN with fewer than 2 pairs or ``sd(d) == 0``.
    wins_a, wins_b, ties
        Pairs with ``a < b``, ``a > b`` and ``a == b``.
    """

    rank_biserial: float
    cohen_dz: float
    wins_a: int
    wins_b: int
    ties: int


def effect_sizes(d: np.ndarray | list[float]) -> EffectSizes:
    """The effect sizes of the paired differences ``d = a - b`` (see the module docstring)."""
    from scipy.stats import rankdata

    v = _sample(d, "d")
    wins_a, wins_b = int(np.sum(v < 0)), int(np.sum(v > 0))
    ties = int(v.size - wins_a - wins_b)
    nz = v[v != 0.0]
    if v.size == 0:
        r = math.nan
    elif nz.size == 0:
        r = 0.0
    else:
        ranks = rankdata(np.abs(nz))
        r = float((ranks[nz > 0].sum() - ranks[nz < 0].sum()) / ranks.sum())
    sd = float(np.std(v, ddof=1)) if v.size >= 2 else 0.0
    dz = float(np.mean(v)) / sd if sd > 0 else math.nan
    return EffectSizes(r, dz, wins_a, wins_b, ties)


@dataclass(frozen=True)
class McNemar:
    """The exact McNemar test of paired yes/no outcomes ``a[i]``, ``b[i]``.

    Attributes
    ----------
    both, a_only, b_only, neither
        The 2 x 2 table: pairs with yes for both, for ``a`` only, for ``b`` only, for none.
    p_value
        Two-sided exact p (binomial on the ``a_only + b_only`` discordant pairs, p = 1/2);
        1 without discordant pairs, NaN without pairs.
    """

    both: int
    a_only: int
    b_only: int
    neither: int
    p_value: float


def mcnemar_exact(a: np.ndarray | list[bool], b: np.ndarray | list[bool]) -> McNemar:
    """The exact McNemar test of the paired outcomes ``a`` and ``b`` (boolean, same shape)."""
    from scipy.stats import binomtest

    va, vb = np.asarray(a, dtype=bool), np.asarray(b, dtype=bool)
    if va.ndim != 1 or va.shape != vb.shape:
        raise ValueError(f"a and b must pair up, got shapes {va.shape} and {vb.shape}")
    both = int(np.sum(va & vb))
    a_only, b_only = int(np.sum(va & ~vb)), int(np.sum(~va & vb))
    neither = int(va.size - both - a_only - b_only)
    if va.size == 0:
        p = math.nan
    elif a_only + b_only == 0:
        p = 1.0
    else:
        p = float(binomtest(a_only, a_only + b_only, 0.5).pvalue)
    return McNemar(both, a_only, b_only, neither, p)


def clopper_pearson(k: int, n: int, level: float = 0.95) -> tuple[float, float]:
    """The exact (Clopper-Pearson) interval of a success rate: ``k`` successes of ``n``.

    ``(nan, nan)`` when ``n == 0``.
    """
    if not 0.0 < level < 1.0:
        raise ValueError(f"level must be in (0, 1), got {level!r}")
    if not 0 <= k <= n:
        raise ValueError(f"need 0 <= k <= n, got k={k!r}, n={n!r}")
    if n == 0:
        return math.nan, math.nan
    from scipy.stats import binomtest

    ci = binomtest(int(k), int(n)).proportion_ci(confidence_level=level, method="exact")
    return float(ci.low), float(ci.high)


@dataclass(frozen=True)
class KaplanMeier:
    """A Kaplan-Meier table, one row per distinct event time (ascending).

    Attributes
    ----------
    time
        ``(m,)`` distinct times at which an event happened.
    at_risk, events
        ``(m,)`` runs still at risk just before each time (time >= t), and events at it.
    survival
        ``(m,)`` the estimate of ``S(t) = P(T > t)`` from each time to the next.
    """

    time: np.ndarray
    at_risk: np.ndarray
    events: np.ndarray
    survival: np.ndarray


def kaplan_meier(time: np.ndarray | list[float], event: np.ndarray | list[bool]) -> KaplanMeier:
    """The product-limit estimate from ``time`` (finite, >= 0) and ``event`` (False: censored).

    The survival is :func:`scipy.stats.ecdf`'s on :class:`scipy.stats.CensoredData`; a
    censored time at an event time counts as at risk at it (the usual convention).
    """
    t = _sample(time, "time")
    e = np.asarray(event, dtype=bool)
    if e.shape != t.shape:
        raise ValueError(f"time and event must pair up, got {t.size} and {e.size} values")
    if np.any(t < 0):
        raise ValueError("times must be >= 0")
    from scipy.stats import CensoredData, ecdf

    times = np.unique(t[e])
    # the counts are the standard error's (scipy's result does not expose them)
    at_risk = np.array([np.sum(t >= u) for u in times], dtype=np.int64)
    events = np.array([np.sum((t == u) & e) for u in times], dtype=np.int64)
    survival = np.empty(0)
    if times.size:
        sf = ecdf(CensoredData(uncensored=t[e], right=t[~e])).sf
        survival = np.asarray(sf.evaluate(times), dtype=np.float64)
    return KaplanMeier(times, at_risk, events, survival)


@dataclass(frozen=True)
class RestrictedMean:
    """The restricted mean time to ``horizon`` of a Kaplan-Meier estimate.

    Attributes
    ----------
    estimate
        ``integral_0^horizon S(t) dt`` [the unit of the times]; NaN without runs.
    se
        Its standard error (Klein & Moeschberger); 0 when no event falls before the horizon.
    low, high
        The normal interval at ``level``, clipped to ``[0, horizon]``.
    horizon, level
        The restriction time and the interval's nominal coverage.
    n, events
        Runs, and runs whose event was observed (not censored).
    """

    estimate: float
    se: float
    low: float
    high: float
    horizon: float
    level: float
    n: int
    events: int


def restricted_mean(
    time: np.ndarray | list[float],
    event: np.ndarray | list[bool],
    horizon: float,
    level: float = 0.95,
) -> RestrictedMean:
    """The Kaplan-Meier restricted mean of ``time`` to ``horizon`` (see the module docstring).

    ``event[i]`` False means run ``i`` is censored at ``time[i]`` (its event, if any, comes
    later).  ``horizon`` must be > 0 and at most the largest time given, unless every run
    had its event (``S`` is then 0 after the last).
    """
    from scipy.stats import norm

    t = _sample(time, "time")
    if not 0.0 < level < 1.0:
        raise ValueError(f"level must be in (0, 1), got {level!r}")
    e = np.asarray(event, dtype=bool)
    if t.size == 0:
        return RestrictedMean(math.nan, math.nan, math.nan, math.nan, horizon, level, 0, 0)
    km = kaplan_meier(t, e)
    # past the last time S is known only when it has fallen to 0 (every run had its event)
    known = math.inf if km.survival.size and km.survival[-1] == 0.0 else float(t.max())
    if not (math.isfinite(horizon) and 0.0 < horizon <= known):
        raise ValueError(f"horizon must be in (0, {known!r}], got {horizon!r}")
    inside = km.time <= horizon
    ti, si = km.time[inside], km.survival[inside]
    edges = np.r_[0.0, ti, horizon]  # S is 1 before the first event, si[k] after ti[k]
    levels = np.r_[1.0, si]
    areas = levels * np.diff(edges)
    estimate = float(areas.sum())
    # A_i: the area from t_i to the horizon
    tail = np.cumsum(areas[::-1])[::-1][1:]
    y, d = km.at_risk[inside].astype(float), km.events[inside].astype(float)
    with np.errstate(divide="ignore", invalid="ignore"):
        terms = np.where(y > d, tail**2 * d / (y * (y - d)), 0.0)
    se = float(math.sqrt(terms.sum()))
    z = float(norm.ppf(0.5 + level / 2.0))
    low, high = max(0.0, estimate - z * se), min(horizon, estimate + z * se)
    return RestrictedMean(estimate, se, low, high, horizon, level, int(t.size), int(e.sum()))
