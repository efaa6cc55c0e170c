"""The league's statistics: bootstrap intervals that cover at their nominal rate, the
Wilcoxon p of scipy on the same pairs, uniform under the null, and Holm's adjustment."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from scipy import stats

from jibsway.analysis.stats import (
    bootstrap_ci,
    bootstrap_median_ci,
    bootstrap_stats,
    holm,
    paired_bootstrap,
)

N_SETS = 400


def _binomial_band(p: float, n: int, z: float = 3.0) -> tuple[float, float]:
    sd = math.sqrt(p * (1 - p) / n)
    return p - z * sd, p + z * sd


def _coverage(level: float, seed: int) -> float:
    """Share of N_SETS synthetic paired data sets whose interval holds the true median
    difference.  The differences are skewed (a shifted lognormal), so a symmetric-noise
    shortcut would not pass: median(d) = delta exactly, mean(d) != delta."""
    rng = np.random.default_rng(seed)
    delta, n = 0.5, 40
    hits = 0
    for r in range(N_SETS):
        base = rng.normal(10.0, 3.0, n)  # what the two share on a draw (the pairing)
        noise = rng.lognormal(0.0, 0.75, n) - 1.0  # median 0, mean 0.32
        a, b = base + delta + noise, base
        res = paired_bootstrap(a, b, n_boot=1000, level=level, seed=r)
        hits += res.low <= delta <= res.high
    return hits / N_SETS


@pytest.mark.parametrize("level", [0.95, 0.80])
def test_paired_interval_covers_a_known_difference_at_its_nominal_rate(level):
    cover = _coverage(level, seed=11 if level == 0.95 else 12)
    low, high = _binomial_band(level, N_SETS)
    assert low <= cover <= high, f"coverage {cover:.4f} at nominal {level}"


def test_the_resampling_is_uniform_with_replacement():
    # n = 3: the 27 resamples are equally likely, so the median's bootstrap distribution
    # is known exactly; compare the frequencies of 60,000 resamples with it
    x = np.array([1.0, 2.0, 10.0])
    exact: dict[float, int] = {}
    for combo in itertools.product(x, repeat=3):
        m = float(np.median(combo))
        exact[m] = exact.get(m, 0) + 1
    boot = bootstrap_stats(x, n_boot=60_000, seed=5)
    values = sorted(exact)
    observed = np.array([np.sum(boot == v) for v in values])
    expected = np.array([exact[v] / 27 * boot.size for v in values])
    assert observed.sum() == boot.size
    assert stats.chisquare(observed, expected).pvalue > 1e-3


@pytest.mark.parametrize("n", [7, 40, 401])
def test_the_interval_is_scipys_percentile_bootstrap_on_the_same_stream(n):
    # an independent implementation: scipy.stats.bootstrap draws its resamples as
    # integers(0, n, (n_resamples, n)) from the generator it is given, as ours does
    x = np.random.default_rng(n).lognormal(size=n)
    ours = bootstrap_median_ci(x, n_boot=5000, level=0.9, seed=123)
    try:
        theirs = stats.bootstrap(
            (x,),
            np.median,
            n_resamples=5000,
            confidence_level=0.9,
            method="percentile",
            vectorized=True,
            rng=np.random.default_rng(123),
        ).confidence_interval
    except TypeError:  # scipy < 1.15 names the generator random_state
        pytest.skip("this scipy takes no rng=")
    assert (ours.low, ours.high) == (theirs.low, theirs.high)


def test_wilcoxon_p_is_scipys_on_the_same_pairs():
    rng = np.random.default_rng(3)
    cases = []
    a = rng.normal(size=30)
    cases.append((a, a - 0.3 + rng.normal(scale=0.5, size=30)))  # exact (n <= 50)
    a = rng.normal(size=200)
    cases.append((a, a + 0.1 + rng.normal(size=200)))  # normal approximation
    a = np.round(rng.normal(size=40), 1)
    b = a.copy()
    b[:10] += np.round(rng.normal(size=10), 1)
    cases.append((a, b))  # 30 zero differences and ties
    a = np.array([1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
    cases.append((a, a - np.array([0.0, 1.0, 1.0, -2.0, 3.0, 0.0])))  # n <= 13 with ties
    for a, b in cases:
        got = paired_bootstrap(a, b, n_boot=200, seed=0)
        want = stats.wilcoxon(a, b, zero_method="pratt").pvalue
        assert got.p_value == want
        assert got.n_zero == int(np.sum(a - b == 0))
        assert got.median_diff == float(np.median(a - b))


def test_wilcoxon_p_is_uniform_under_the_null():
    rng = np.random.default_rng(21)
    p = np.array(
        [
            paired_bootstrap(x, x + rng.standard_t(4, size=30), n_boot=100, seed=0).p_value
            for x in rng.normal(size=(N_SETS, 30))
        ]
    )
    assert stats.kstest(p, "uniform").pvalue > 1e-3
    for q in (0.05, 0.25, 0.5):
        low, high = _binomial_band(q, N_SETS)
        assert low <= float(np.mean(p <= q)) <= high, q


def test_degenerate_samples_give_results_not_errors():
    same = paired_bootstrap([1.0, 2.0, 3.0], [1.0, 2.0, 3.0], n_boot=100)
    assert same.p_value == 1.0 and same.median_diff == 0.0 and same.n_zero == 3
    assert (same.low, same.high) == (0.0, 0.0)
    empty = paired_bootstrap([], [], n_boot=100)
    assert empty.n == 0 and math.isnan(empty.median_diff) and math.isnan(empty.p_value)
    one = bootstrap_median_ci([4.0], n_boot=100)
    assert (one.median, one.low, one.high) == (4.0, 4.0, 4.0)


def test_bootstrap_repeats_bit_for_bit_and_follows_its_seed():
    x = np.random.default_rng(0).lognormal(size=101)
    r1 = bootstrap_median_ci(x, n_boot=3000, level=0.9, seed=7)
    r2 = bootstrap_median_ci(x, n_boot=3000, level=0.9, seed=7)
    r3 = bootstrap_median_ci(x, n_boot=3000, level=0.9, seed=8)
    assert r1 == r2 and (r1.low, r1.high) != (r3.low, r3.high)
    assert r1.low <= r1.median <= r1.high and r1.median == float(np.median(x))
    # a SeedSequence works like an int seed
    assert bootstrap_median_ci(x, n_boot=500, seed=np.random.SeedSequence(7)) == (
        bootstrap_median_ci(x, n_boot=500, seed=7)
    )
    # the mean's interval is the textbook one for a large sample: mean +- 1.96 s / sqrt(n)
    big = np.random.default_rng(1).normal(5.0, 2.0, 2000)
    m = bootstrap_ci(big, statistic="mean", n_boot=4000, seed=1)
    half = 1.96 * big.std(ddof=1) / math.sqrt(big.size)
    assert m.estimate == pytest.approx(big.mean())
    assert m.high - m.low == pytest.approx(2 * half, rel=0.08)


@pytest.mark.parametrize(
    ("args", "kwargs"),
    [
        (([1.0, math.nan],), {}),
        (([[1.0, 2.0]],), {}),
        (([1.0, 2.0],), {"level": 1.0}),
        (([1.0, 2.0],), {"n_boot": 0}),
    ],
)
def test_bad_arguments_are_refused(args, kwargs):
    with pytest.raises(ValueError):
        bootstrap_median_ci(*args, **kwargs)
    with pytest.raises(ValueError):
        paired_bootstrap([1.0, 2.0, 3.0], [1.0, 2.0], n_boot=10)


def test_holm_by_hand():
    got = holm([0.01, 0.04, 0.03, 0.005, math.nan])
    # sorted: 0.005 x 4 = 0.02, 0.01 x 3 = 0.03, 0.03 x 2 = 0.06, 0.04 x 1 -> max(0.06, 0.04)
    assert got[:4] == pytest.approx([0.03, 0.06, 0.06, 0.02])
    assert math.isnan(got[4])
    assert holm([0.6, 0.7]).tolist() == [1.0, 1.0]
