"""Latin-hypercube designs of [vary] (``design = "lhs"``) in sweep, league and tune specs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.stats import norm

from jibsway.campaign.spec import load_spec
from jibsway.cli import main

ROOT = Path(__file__).resolve().parents[1]
SCEN = ROOT / "scenarios"

VARY = """
[vary]
"plant.m" = { uniform = [0.3, 2.5] }
"reference.l.target" = { normal = [1.0, 0.1] }
"plant.Mt" = { normal = [3.6, 0.5], min = 3.0, max = 4.0 }
"initial.theta1" = { choice = [0.0, 1.0, 2.0, 3.0, 4.0] }
"""


def _spec(tmp: Path, samples: int = 50, seed: int = 7, design: str | None = "lhs") -> Path:
    (tmp / "base.toml").write_text("duration = 1.0\n")
    head = f'scenario = "base.toml"\nsamples = {samples}\nseed = {seed}\n'
    if design is not None:
        head += f'design = "{design}"\n'
    path = tmp / "spec.toml"
    path.write_text(head + VARY)
    return path


def _draws(path: Path) -> list[dict]:
    spec = load_spec(path)
    return [spec.draw(s)[0] for s in range(spec.samples)]


def _strata(p: np.ndarray, n: int) -> list[int]:
    return sorted(np.floor(p * n).astype(int).tolist())


def test_each_of_n_strata_is_hit_once_per_key(tmp_path):
    n = 50
    draws = _draws(_spec(tmp_path, n))
    m = np.array([d["plant.m"] for d in draws])
    length = np.array([d["reference.l.target"] for d in draws])
    mt = np.array([d["plant.Mt"] for d in draws])
    # every value's probability under its distribution (the CDF) falls in its own stratum
    assert _strata((m - 0.3) / 2.2, n) == list(range(n))
    assert _strata(norm.cdf(length, 1.0, 0.1), n) == list(range(n))
    lo, hi = norm.cdf([3.0, 4.0], 3.6, 0.5)
    assert mt.min() >= 3.0 and mt.max() <= 4.0
    assert _strata((norm.cdf(mt, 3.6, 0.5) - lo) / (hi - lo), n) == list(range(n))
    # a choice of 5 values over 50 samples: each value exactly 10 times
    values, counts = np.unique([d["initial.theta1"] for d in draws], return_counts=True)
    assert values.tolist() == [0.0, 1.0, 2.0, 3.0, 4.0] and counts.tolist() == [10] * 5


def test_the_random_design_would_not_stratify(tmp_path):
    # the same keys drawn at random: some stratum of 50 is empty, as ~(1 - 1/e) expects
    draws = _draws(_spec(tmp_path, 50, design=None))
    m = np.array([d["plant.m"] for d in draws])
    assert len(set(_strata((m - 0.3) / 2.2, 50))) < 50


def test_the_design_is_reproducible_and_follows_the_seed(tmp_path):
    a = _draws(_spec(tmp_path))
    b = _draws(_spec(tmp_path))
    assert a == b  # bit for bit: the floats compare equal
    other = _draws(_spec(tmp_path, seed=8))
    assert other != a
    # the scenario seeds of the samples are those of the random design
    lhs = load_spec(_spec(tmp_path))
    rnd = load_spec(_spec(tmp_path, design="random"))
    assert [lhs.draw(s)[1] for s in range(5)] == [rnd.draw(s)[1] for s in range(5)]


def test_the_default_design_is_the_random_one_bit_for_bit(tmp_path):
    spec = load_spec(_spec(tmp_path, 20, seed=7, design=None))
    explicit = load_spec(_spec(tmp_path, 20, seed=7, design="random"))
    assert spec.design == "random" and spec.design_points is None
    for s in range(20):
        values, seed = spec.draw(s)
        assert explicit.draw(s) == (values, seed)
        # the draws as written before designs existed: each sample from its own sequence,
        # the keys in table order from one generator
        draws, scen = np.random.SeedSequence(7, spawn_key=(s,)).spawn(2)
        rng = np.random.default_rng(draws)
        assert values["plant.m"] == float(rng.uniform(0.3, 2.5))
        assert values["reference.l.target"] == float(rng.normal(1.0, 0.1))
        assert seed == int(scen.generate_state(1)[0])


@pytest.mark.parametrize(
    ("design", "needle"),
    [
        ('"sobol"', 'design: must be "random" or "lhs", got \'sobol\''),
        ("1", 'design: must be "random" or "lhs", got 1'),
    ],
)
def test_a_bad_design_is_one_line_and_exit_2(tmp_path, capsys, design, needle):
    path = _spec(tmp_path)
    path.write_text(path.read_text().replace('design = "lhs"', f"design = {design}"))
    assert main(["sweep", str(path), "--out", str(tmp_path / "out"), "-q"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0] and "spec.toml" in err[0], err
    assert not (tmp_path / "out").exists()


def test_lhs_without_a_drawn_key_is_refused(tmp_path, capsys):
    (tmp_path / "base.toml").write_text("duration = 1.0\n")
    path = tmp_path / "spec.toml"
    path.write_text(
        'scenario = "base.toml"\ndesign = "lhs"\n[vary]\n"plant.m" = { grid = [1.0, 2.0] }\n'
    )
    assert main(["sweep", str(path), "--out", str(tmp_path / "out"), "-q"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and '"lhs" needs a key of [vary] drawn at random' in err[0]


def _shipped_with_lhs(tmp: Path, kind: str, name: str) -> Path:
    text = (SCEN / kind / f"{name}.toml").read_text()
    base = SCEN / "paper"
    text = text.replace('scenario = "../paper/', f'scenario = "{base.as_posix()}/')
    path = tmp / f"{name}.toml"
    path.write_text('design = "lhs"\n' + text)
    return path


def test_league_and_tune_take_the_design(tmp_path):
    from jibsway.league.spec import load_league
    from jibsway.tune.spec import load_spec as load_tune

    league = load_league(_shipped_with_lhs(tmp_path, "league", "paper")).sweep
    assert league.design == "lhs" and league.design_points is not None
    assert league.design_points.shape == (league.samples, len(league.vary.random))
    tune = load_tune(_shipped_with_lhs(tmp_path, "tune", "pd_payload_rope"))
    assert tune.sweep.design == "lhs"
    n = tune.sweep.samples  # training and validation, stratified together
    m = np.array([tune.sweep.draw(s)[0]["plant.m"] for s in range(n)])
    assert _strata((m - 0.2) / 2.8, n) == list(range(n))
