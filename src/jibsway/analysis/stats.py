"""Paired statistics for comparing controllers: bootstrap confidence intervals and the
Wilcoxon signed-rank test.  Numpy arrays in, small frozen results out.

**Bootstrap.**  The percentile bootstrap (Efron & Tibshirani 1993, ch. 13): ``n_boot``
resamples of the ``n`` values, drawn with replacement by ``numpy.random.default_rng(seed)``
(``integers(0, n)``), the statistic of each, and the interval between the
``(1 - level) / 2`` and ``(1 + level) / 2`` quantiles of those statistics (numpy's default,
linear interpolation).  Percentile rather than BCa: BCa's acceleration comes from the
jackknife, which is inconsistent for the median.  The resamples are drawn in blocks whose
size depends only on ``n``, so the result is a function of ``(x, n_boot, level, seed)``
alone and repeats bit for bit.

**Paired comparisons** (:func:`paired_bootstrap`) work on the per-pair differences
``d = a - b``: the median of ``d`` (not the difference of the medians), its percentile
bootstrap interval (resampling pairs), and the two-sided Wilcoxon signed-rank p of
:func:`scipy.stats.wilcoxon` on the same ``d``.  Zero differences follow Pratt (1959):
they take part in the ranking and their ranks are dropped (``zero_method="pratt"``);
scipy's ``method="auto"`` then computes the exact p for ``n <= 50`` without ties or zeros,
an exhaustive permutation p for ``n <= 13`` with them, and the tie-corrected normal
approximation otherwise.  When every difference is zero there is no evidence either way,
and p is 1.

:func:`holm` adjusts a family of p-values for multiple comparisons (Holm 1979).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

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


def bootstrap_stats(
    x: np.ndarray, *, n_boot: int, seed: SeedLike, statistic: Statistic = "median"
) -> np.ndarray:
    """The statistic of each of ``n_boot`` resamples of ``x`` (finite, 1-D, non-empty)."""
    n = x.size
    rng = np.random.default_rng(seed)
    fn = np.median if statistic == "median" else np.mean
    out = np.empty(n_boot)
    block = max(1, _BLOCK_VALUES // n)
    for start in range(0, n_boot, block):
        m = min(block, n_boot - start)
        idx = rng.integers(0, n, size=(m, n))
        out[start : start + m] = fn(x[idx], axis=1)
    return out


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
    boot = bootstrap_stats(v, n_boot=int(n_boot), seed=seed, statistic=statistic)
    low, high = np.quantile(boot, [(1.0 - level) / 2.0, (1.0 + level) / 2.0])
    return BootstrapCI(estimate, float(low), float(high), int(v.size), statistic, level, n_boot)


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
