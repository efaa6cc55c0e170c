"""The league's bootstrap: scipy's intervals bit for bit, whatever the threads."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from scipy import stats
from test_league import _fake_table, tiny_league

from jibsway.analysis.metrics import METRIC_NAMES
from jibsway.analysis.stats import _batch, bootstrap_ci, bootstrap_stats, paired_bootstrap
from jibsway.league.compute import compute_league
from jibsway.league.spec import load_league


def _scipy(x: np.ndarray, n_boot: int, level: float, seed: object, fn: object) -> object:
    return stats.bootstrap(
        (x,),
        fn,
        n_resamples=n_boot,
        batch=_batch(x.size),
        confidence_level=level,
        method="percentile",
        vectorized=True,
        rng=np.random.default_rng(seed),  # type: ignore[arg-type]
    )


def _sample(n: int, ties: bool) -> np.ndarray:
    x = np.random.default_rng(n).lognormal(size=n)
    # ties and negative values: the median of a resample with repeated middle values
    return np.round(3 * x) / 3 - 1.0 if ties else x


@pytest.mark.parametrize("n", [2, 3, 4, 7, 40, 399, 400, 6000])
@pytest.mark.parametrize("ties", [False, True])
@pytest.mark.parametrize("statistic", ["median", "mean"])
def test_the_interval_is_scipys_bit_for_bit(n, ties, statistic):
    x = _sample(n, ties)
    fn = np.median if statistic == "median" else np.mean
    seed = np.random.SeedSequence(5, spawn_key=(n, 2, 3, 4))
    theirs = _scipy(x, 3001, 0.9, seed, fn)
    ours = bootstrap_ci(x, statistic=statistic, n_boot=3001, level=0.9, seed=seed)
    ci = theirs.confidence_interval  # type: ignore[attr-defined]
    assert (ours.low, ours.high) == (ci.low, ci.high)
    dist = bootstrap_stats(x, n_boot=3001, seed=seed, statistic=statistic)
    assert np.array_equal(dist, theirs.bootstrap_distribution)  # type: ignore[attr-defined]


def test_a_huge_pair_of_middle_values_overflows_as_numpy_does():
    # numpy's median of an even sample is (a + b) / 2: inf when a + b overflows
    x = np.array([1.0, 1.7e308, 1.7e308, 2.0])
    dist = bootstrap_stats(x, n_boot=500, seed=1)
    with np.errstate(over="ignore", invalid="ignore"):  # scipy's quantile of inf values
        theirs = _scipy(x, 500, 0.95, 1, np.median).bootstrap_distribution
    assert np.array_equal(dist, theirs)
    assert np.isinf(dist).any()


def test_paired_bootstrap_is_scipys_on_the_differences():
    rng = np.random.default_rng(3)
    a = rng.lognormal(size=400)
    b = a + rng.normal(scale=0.3, size=400)
    res = paired_bootstrap(a, b, n_boot=2000, seed=7)
    ci = _scipy(a - b, 2000, 0.95, 7, np.median).confidence_interval
    assert (res.low, res.high) == (ci.low, ci.high)


def test_the_league_statistics_do_not_depend_on_the_threads(tmp_path):
    league = load_league(tiny_league(tmp_path, samples=25))
    noise = np.random.default_rng(2).lognormal(size=(len(league.names), 25, len(METRIC_NAMES)))

    def value(name: str, c: int, s: int) -> float:
        return float(noise[c, s, METRIC_NAMES.index(name)])

    table = _fake_table(league, value)
    one = compute_league(league, table, workers=1)
    two = compute_league(league, table, workers=2)
    for a, b in ((one.table, two.table), (one.pairs, two.pairs), (one.ranking, two.ranking)):
        pd.testing.assert_frame_equal(a, b)
