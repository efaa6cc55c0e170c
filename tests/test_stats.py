"""The league's statistics: bootstrap intervals that cover at their nominal rate, the
Wilcoxon p of scipy on the same pairs, uniform under the null, Holm's adjustment, and the
effect sizes, exact McNemar, Clopper-Pearson and Kaplan-Meier against hand computations and
a textbook example."""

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
    clopper_pearson,
    effect_sizes,
    holm,
    kaplan_meier,
    mcnemar_exact,
    paired_bootstrap,
    restricted_mean,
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


def _hand_bootstrap(x: np.ndarray, n_boot: int, seed: int, fn: object) -> np.ndarray:
    """The resampling written out: blocks of integers(0, n, (m, n)) from default_rng."""
    rng = np.random.default_rng(seed)
    block = max(1, (1 << 21) // x.size)
    out = []
    for start in range(0, n_boot, block):
        idx = rng.integers(0, x.size, size=(min(block, n_boot - start), x.size))
        out.append(fn(x[idx], axis=1))  # type: ignore[operator]
    return np.concatenate(out)


@pytest.mark.parametrize("n", [2, 7, 40, 401, 6000])
@pytest.mark.parametrize("statistic", ["median", "mean"])
def test_scipys_bootstrap_equals_the_hand_written_one(n, statistic):
    # the league's intervals come from scipy.stats.bootstrap; a hand-written resampling on
    # the same stream gives the same resampled statistics bit for bit (6000 values: more
    # than one block), and numpy's quantile of them the same interval to one ulp
    x = np.random.default_rng(n).lognormal(size=n)
    fn = np.median if statistic == "median" else np.mean
    hand = _hand_bootstrap(x, 5000, 123, fn)
    assert np.array_equal(bootstrap_stats(x, n_boot=5000, seed=123, statistic=statistic), hand)
    ours = bootstrap_ci(x, statistic=statistic, n_boot=5000, level=0.9, seed=123)
    low, high = np.quantile(hand, [0.05, 0.95])
    assert abs(ours.low - low) <= np.spacing(abs(low))
    assert abs(ours.high - high) <= np.spacing(abs(high))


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


def _mcnemar_by_hand(b: int, c: int) -> float:
    """Two-sided exact McNemar p from the discordant counts: twice the smaller binomial tail."""
    n = b + c
    if n == 0:
        return 1.0
    tail = sum(math.comb(n, i) for i in range(min(b, c) + 1)) / 2**n
    return min(1.0, 2.0 * tail)


@pytest.mark.parametrize(
    ("both", "a_only", "b_only", "neither"),
    [(10, 7, 1, 2), (3, 0, 9, 8), (5, 4, 4, 0), (0, 0, 0, 6), (20, 1, 0, 0), (2, 12, 5, 1)],
)
def test_mcnemar_is_the_exact_binomial_p_of_the_discordant_pairs(both, a_only, b_only, neither):
    a = np.array([True] * both + [True] * a_only + [False] * b_only + [False] * neither)
    b = np.array([True] * both + [False] * a_only + [True] * b_only + [False] * neither)
    order = np.random.default_rng(both + 7 * a_only).permutation(a.size)  # pairs, shuffled
    res = mcnemar_exact(a[order], b[order])
    assert (res.both, res.a_only, res.b_only, res.neither) == (both, a_only, b_only, neither)
    assert res.p_value == pytest.approx(_mcnemar_by_hand(a_only, b_only), rel=1e-12)
    # a textbook value: 7 against 1 discordant pairs, p = 2 (1 + 8) / 256 = 0.0703125
    if (a_only, b_only) == (7, 1):
        assert res.p_value == pytest.approx(0.0703125, rel=1e-12)
    assert math.isnan(mcnemar_exact([], []).p_value)
    with pytest.raises(ValueError):
        mcnemar_exact([True, False], [True])


@pytest.mark.parametrize(("k", "n"), [(0, 10), (3, 10), (10, 10), (37, 40), (1, 400), (200, 400)])
@pytest.mark.parametrize("level", [0.95, 0.9])
def test_clopper_pearson_is_the_beta_quantiles(k, n, level):
    alpha = 1.0 - level
    low, high = clopper_pearson(k, n, level)
    want_low = 0.0 if k == 0 else stats.beta.ppf(alpha / 2, k, n - k + 1)
    want_high = 1.0 if k == n else stats.beta.ppf(1 - alpha / 2, k + 1, n - k)
    # scipy finds the ends by root finding (xtol about 1e-12), the beta quantiles directly
    assert low == pytest.approx(want_low, rel=1e-8, abs=1e-11)
    assert high == pytest.approx(want_high, rel=1e-8, abs=1e-11)
    assert clopper_pearson(0, 0) == pytest.approx((math.nan, math.nan), nan_ok=True)


# Freireich et al. (1963), the 6-MP group: weeks in remission, "+" censored.  Its
# Kaplan-Meier table is the textbook example (Klein & Moeschberger 2003, Table 4.1A):
# S = 0.857, 0.807, 0.753, 0.690, 0.627, 0.538, 0.448 at 6, 7, 10, 13, 16, 22, 23 weeks.
SIX_MP = "6 6 6 6+ 7 9+ 10 10+ 11+ 13 16 17+ 19+ 20+ 22 23 25+ 32+ 32+ 34+ 35+"


def _six_mp() -> tuple[np.ndarray, np.ndarray]:
    words = SIX_MP.split()
    return (
        np.array([float(w.rstrip("+")) for w in words]),
        np.array([not w.endswith("+") for w in words]),
    )


def test_kaplan_meier_on_the_textbook_example():
    t, e = _six_mp()
    km = kaplan_meier(t, e)
    assert km.time.tolist() == [6, 7, 10, 13, 16, 22, 23]
    assert km.at_risk.tolist() == [21, 17, 15, 12, 11, 7, 6]
    assert km.events.tolist() == [3, 1, 1, 1, 1, 1, 1]
    assert km.survival == pytest.approx([0.857, 0.807, 0.753, 0.690, 0.627, 0.538, 0.448], abs=6e-4)
    # restricted to 35 weeks: the area under the steps, 6 + 1 (18/21) + 3 (16/17)(18/21)
    # + ... = 23.287 weeks (R's survival package prints 23.3 and se 2.83 for this group)
    rm = restricted_mean(t, e, 35.0)
    steps = np.diff([0, 6, 7, 10, 13, 16, 22, 23, 35])
    levels = np.cumprod([1.0, 18 / 21, 16 / 17, 14 / 15, 11 / 12, 10 / 11, 6 / 7, 5 / 6])
    assert rm.estimate == pytest.approx(float(steps @ levels), rel=1e-12)
    assert rm.estimate == pytest.approx(23.287, abs=5e-4)
    assert rm.se == pytest.approx(2.83, abs=5e-3)
    assert rm.low == pytest.approx(rm.estimate - 1.959964 * rm.se, rel=1e-6)
    assert (rm.n, rm.events) == (21, 9)


def test_restricted_mean_with_censoring_at_the_horizon_is_the_plain_mean():
    # every unreached run censored at the horizon: the KM area is then the mean of
    # min(T, horizon), each unreached run counted at the horizon
    rng = np.random.default_rng(4)
    t = rng.uniform(2.0, 12.0, 60)
    e = t < 10.0
    t = np.where(e, t, 10.0)
    rm = restricted_mean(t, e, 10.0)
    assert rm.estimate == pytest.approx(float(np.mean(t)), rel=1e-12)
    # nothing reached: the restricted mean is the horizon, with no spread
    none = restricted_mean(np.full(5, 10.0), np.zeros(5, bool), 10.0)
    assert (none.estimate, none.se, none.low, none.high) == (10.0, 0.0, 10.0, 10.0)
    with pytest.raises(ValueError):
        restricted_mean(t, e, 11.0)  # past every time observed


def test_effect_sizes_by_hand():
    # |d| of the non-zero differences 1, 2, 3, 4 rank 1..4; R+ = 1 + 3 + 4, R- = 2
    d = np.array([1.0, -2.0, 3.0, 0.0, 4.0])
    eff = effect_sizes(d)
    assert eff.rank_biserial == pytest.approx((8 - 2) / 10)
    assert eff.cohen_dz == pytest.approx(1.2 / math.sqrt(np.sum((d - 1.2) ** 2) / 4))
    assert (eff.wins_a, eff.wins_b, eff.ties) == (1, 3, 1)
    # ties share their mean rank: |d| = 1, 1, 2 rank 1.5, 1.5, 3
    assert effect_sizes([1.0, -1.0, 2.0]).rank_biserial == pytest.approx((4.5 - 1.5) / 6)
    # a lower on every draw: r = -1; no difference: r = 0 and d_z undefined
    assert effect_sizes([-0.1, -3.0, -2.0]).rank_biserial == -1.0
    same = effect_sizes([0.0, 0.0])
    assert same.rank_biserial == 0.0 and math.isnan(same.cohen_dz) and same.ties == 2
    # r is 1 - 2 T / (n (n + 1) / 2) with T scipy's signed-rank statistic (the smaller sum)
    d = np.random.default_rng(2).normal(0.3, 1.0, 25)
    t_stat = stats.wilcoxon(d).statistic
    r = effect_sizes(d).rank_biserial
    assert abs(r) == pytest.approx(1.0 - 2.0 * t_stat / (25 * 26 / 2), rel=1e-12)


def test_restricted_mean_past_the_last_event_when_every_run_had_it():
    # every run had its event before the horizon: S is 0 after the last, the area the mean
    t = np.array([1.0, 2.0, 4.0])
    assert restricted_mean(t, np.ones(3, bool), 10.0).estimate == pytest.approx(7.0 / 3.0)
    with pytest.raises(ValueError):  # the last run censored: S past 4 is not known
        restricted_mean(t, np.array([True, True, False]), 10.0)
