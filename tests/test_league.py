"""`jibsway league`: shared draws, the composite ranking, the files, resume, bad input."""

from __future__ import annotations

import json
import math
import re
import shlex
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from jibsway.analysis.metrics import METRIC_NAMES
from jibsway.campaign.runner import columns
from jibsway.cli import main
from jibsway.league import cli as league_cli
from jibsway.league import figures
from jibsway.league.compute import (
    LEAGUE_COLUMNS,
    MCNEMAR_COLUMNS,
    PAIR_COLUMNS,
    REACHED_COLUMNS,
    UnpairedError,
    composite_cost,
    compute_league,
    pair_matrices,
    rank,
)
from jibsway.league.report import league_md
from jibsway.league.spec import load_league
from jibsway.scenario import build

ROOT = Path(__file__).resolve().parents[1]
SCEN = ROOT / "scenarios"


def write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def tiny_league(tmp: Path, samples: int = 2, extra: str = "", chunk: int = 2) -> Path:
    """Three entries on 1 s runs; one of them sampled at 10 ms through its own `set`."""
    write(tmp / "base.toml", "duration = 1.0\n[friction]\nenabled = true\n")
    return write(
        tmp / "league.toml",
        f"""
scenario = "base.toml"
controllers = [
    "pd",
    "lqr",
    {{ name = "pd-sampled", kind = "pd", set = {{ mode = "sampled", control_dt = 0.01 }} }},
]
samples = {samples}
seed = 3
chunk = {chunk}
metrics = ["largest_swing_deg", "e_s_x_m", "t_r_alpha", "Fx_effort"]
[set]
"nominal.m" = 1.0
[vary]
"plant.m" = {{ uniform = [0.5, 2.0] }}
"friction.x.f1" = {{ uniform = [0.5, 1.5], scale = true }}
[bootstrap]
resamples = 200
{extra}
""",
    )


@pytest.fixture
def no_figures(monkeypatch):
    """Skip the figures (3 s a league) where a test does not look at them."""
    monkeypatch.setattr(figures, "plot_league", lambda league, out_dir: [])


# ----------------------------------------------------------------------------------------
# end to end


def test_league_end_to_end_on_shared_draws(tmp_path):
    spec = tiny_league(tmp_path, samples=2)
    out = tmp_path / "lg"
    assert main(["league", str(spec), "--out", str(out), "-q"]) == 0
    for name in ("league.csv", "pairs.csv", "league.md", "league.json", "runs.parquet"):
        assert (out / name).is_file(), name
    assert (out / "figures" / "league.png").stat().st_size > 10_000
    assert (out / "figures" / "pairs.png").stat().st_size > 10_000
    assert (out / "jibsway-complete.json").is_file()

    runs = pd.read_parquet(out / "runs.parquet")
    names = ["pd", "lqr", "pd-sampled"]
    assert len(runs) == 6 and runs["controller"].tolist() == names * 2
    # paired: per sample, every controller has the same seed and drawn values ...
    for _, draw in runs.groupby("sample"):
        for col in ("seed", "plant.m", "friction.x.f1"):
            assert draw[col].nunique() == 1, col
    assert runs.groupby("sample")["plant.m"].first().nunique() == 2  # ... and draws differ
    # ... and the scenarios that ran hold those values (the scaled key times its base)
    league = load_league(spec)
    sweep = league.sweep
    for run in sweep.runs():
        row = runs[runs["run_id"] == run.run_id].iloc[0]
        sc = build(sweep.document(run), str(sweep.scenario_path), sweep.scenario_path.parent)
        assert sc.resolved["plant"]["m"] == row["plant.m"]
        assert sc.resolved["friction"]["x"]["f1"] == pytest.approx(4.0 * row["friction.x.f1"])
        assert sc.resolved["nominal"]["m"] == 1.0
        assert sc.resolved["mode"] == (
            "sampled" if run.controller == "pd-sampled" else "continuous"
        )

    table = pd.read_csv(out / "league.csv")
    assert tuple(table.columns) == LEAGUE_COLUMNS
    assert len(table) == 3 * 5  # 4 metrics and the cost
    pd_swing = table[(table["controller"] == "pd") & (table["metric"] == "largest_swing_deg")]
    own = runs.loc[runs["controller"] == "pd", ["theta1m_deg", "theta2m_deg"]].max(axis=1)
    assert pd_swing["median"].iloc[0] == float(np.median(own))
    assert (table["ci_low"] <= table["median"]).all() and (
        table["median"] <= table["ci_high"]
    ).all()
    pairs = pd.read_csv(out / "pairs.csv")
    assert tuple(pairs.columns) == PAIR_COLUMNS and len(pairs) == 3 * 5
    row = pairs[(pairs["controller_a"] == "pd") & (pairs["metric"] == "e_s_x_m")].iloc[0]
    assert row["controller_b"] == "lqr"
    a = runs.loc[runs["controller"] == "pd", "e_s_x_m"].to_numpy()
    b = runs.loc[runs["controller"] == "lqr", "e_s_x_m"].to_numpy()
    assert row["median_diff"] == float(np.median(a - b))

    # reaching: the counts, Clopper-Pearson and McNemar from the runs' own reached column
    reached = pd.read_csv(out / "reached.csv")
    assert tuple(reached.columns) == REACHED_COLUMNS
    record = json.loads((out / "league.json").read_text())
    assert reached["controller"].tolist() == record["ranking"]
    hit = {n: runs.loc[runs["controller"] == n, "reached"].to_numpy(dtype=bool) for n in names}
    for r in reached.to_dict("records"):
        k = int(hit[r["controller"]].sum())
        assert (r["reached"], r["runs"]) == (k, 2)
        want_high = 1.0 if k == 2 else stats.beta.ppf(0.975, k + 1, 2 - k)
        assert r["rate_high"] == pytest.approx(want_high, abs=1e-9)
    mcn = pd.read_csv(out / "mcnemar.csv")
    assert tuple(mcn.columns) == MCNEMAR_COLUMNS and len(mcn) == 3
    first = mcn.iloc[0]
    assert (first["controller_a"], first["controller_b"]) == ("pd", "lqr")
    assert first["a_only"] == int(np.sum(hit["pd"] & ~hit["lqr"]))
    assert first["b_only"] == int(np.sum(~hit["pd"] & hit["lqr"]))

    md = (out / "league.md").read_text()
    assert "## Ranking" in md and "composite cost" in md and "Wilcoxon" in md
    assert "McNemar" in md and "Clopper-Pearson" in md and "Kaplan-Meier" in md
    assert "![pairwise comparisons](figures/pairs.png)" in md
    record = json.loads((out / "league.json").read_text())
    assert record["jibsway_version"]
    assert record["controllers"][2]["set"] == {"mode": "sampled", "control_dt": 0.01}
    assert record["bootstrap"] == {"resamples": 200, "level": 0.95, "seed": 3}
    assert (out / "spec.toml").read_bytes() == spec.read_bytes()
    assert (out / "scenario.resolved.toml").is_file()

    # the sampled entry's row re-creates its run, its own `set` included
    row = runs[runs["controller"] == "pd-sampled"].iloc[-1]
    assert 'mode="sampled"' in row["set"] and "control_dt=0.01" in row["set"]
    one = tmp_path / "one"
    args = ["simulate", str(tmp_path / "base.toml"), "--out", str(one), "-q", "--no-view"]
    assert main(args + shlex.split(row["set"])) == 0
    metrics = json.loads((one / "metrics.json").read_text())
    assert metrics["theta1m_deg"] == pytest.approx(row["theta1m_deg"], rel=1e-9)


def test_an_interrupted_league_resumes_to_the_same_league(
    tmp_path, monkeypatch, capsys, no_figures
):
    spec = tiny_league(tmp_path, samples=4, chunk=1)
    ref = tmp_path / "ref"
    assert main(["league", str(spec), "--out", str(ref), "-q"]) == 0

    class Interrupt:  # Ctrl-C after the second finished chunk
        def __init__(self) -> None:
            self.calls = 0

        def __call__(self, done: int, total: int) -> None:
            self.calls += 1
            if self.calls == 3:
                raise KeyboardInterrupt

    monkeypatch.setattr(league_cli, "ProgressLine", Interrupt)
    cut = tmp_path / "cut"
    assert main(["league", str(spec), "--out", str(cut), "--workers", "1"]) == 130
    assert "league interrupted" in capsys.readouterr().err
    done = pd.read_parquet(cut / "runs.parquet")
    assert 0 < len(done) < 12
    assert not (cut / "league.csv").exists() and not (cut / "jibsway-complete.json").exists()
    assert main(["league", str(spec), "--out", str(cut), "-q"]) == 0
    for name in ("league.csv", "pairs.csv", "league.md"):
        assert (cut / name).read_bytes() == (ref / name).read_bytes(), name
    pd.testing.assert_frame_equal(
        pd.read_parquet(cut / "runs.parquet"), pd.read_parquet(ref / "runs.parquet")
    )


def test_league_keys_change_the_statistics_not_the_runs(tmp_path, capsys, no_figures):
    spec = tiny_league(tmp_path, samples=2)
    out = tmp_path / "lg"
    assert main(["league", str(spec), "--out", str(out)]) == 0
    before = pd.read_csv(out / "league.csv")
    progress = capsys.readouterr().err  # labelled as the command it is
    assert "league: 6/6 runs" in progress and "sweep" not in progress
    spec.write_text(
        spec.read_text() + "[cost.weights]\nlargest_swing_deg = 1.0\n[cost.scale]\n"
        "largest_swing_deg = 0.5\n"
    )
    assert main(["league", str(spec), "--out", str(out)]) == 0
    assert "(6 were already done)" in capsys.readouterr().out
    after = pd.read_csv(out / "league.csv")
    metric = before["metric"] != "cost"
    pd.testing.assert_frame_equal(before[metric], after[metric])
    runs = pd.read_parquet(out / "runs.parquet")
    swing = runs[["theta1m_deg", "theta2m_deg"]].max(axis=1).to_numpy().reshape(-1, 3).T
    cost = after[after["metric"] == "cost"]
    want = np.median(np.minimum(swing / 0.5, 10.0), axis=1)  # every run completed
    assert cost["median"].tolist() == want.tolist()


def test_a_recomputed_league_never_shows_stale_statistics(tmp_path, monkeypatch, no_figures):
    spec = tiny_league(tmp_path, samples=2)
    out = tmp_path / "lg"
    assert main(["league", str(spec), "--out", str(out), "-q"]) == 0
    runs = (out / "runs.parquet").read_bytes()
    spec.write_text(spec.read_text() + "[cost]\ncap = 3.0\n")

    def interrupt(*args: object) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(league_cli, "ProgressLine", lambda: interrupt)
    assert main(["league", str(spec), "--out", str(out)]) == 130
    assert not (out / "league.csv").exists() and not (out / "jibsway-complete.json").exists()
    assert (out / "runs.parquet").read_bytes() == runs
    assert main(["league", str(spec), "--out", str(out), "-q"]) == 0
    assert json.loads((out / "league.json").read_text())["cost"]["cap"] == 3.0
    # a refused league touches nothing
    spec.write_text(spec.read_text().replace("seed = 3", "seed = 4"))
    before = sorted(p.name for p in out.iterdir())
    assert main(["league", str(spec), "--out", str(out), "-q"]) == 2
    assert sorted(p.name for p in out.iterdir()) == before


def test_an_unpaired_table_is_refused(tmp_path, no_figures):
    spec = tiny_league(tmp_path, samples=2)
    out = tmp_path / "lg"
    assert main(["league", str(spec), "--out", str(out), "-q"]) == 0
    league = load_league(spec)
    runs = pd.read_parquet(out / "runs.parquet")
    shifted = runs.copy()
    shifted.loc[4, "plant.m"] += 1e-12  # one controller's draw moved by a hair
    with pytest.raises(UnpairedError, match=r"plant\.m"):
        compute_league(league, shifted)
    with pytest.raises(UnpairedError, match="6"):
        compute_league(league, runs.iloc[:-1])
    swapped = runs.copy()
    swapped.loc[[0, 1], "controller"] = ["lqr", "pd"]
    with pytest.raises(UnpairedError):
        compute_league(league, swapped)


# ----------------------------------------------------------------------------------------
# the composite cost and the ranking on tables whose answer is known by construction


def test_composite_cost_and_ranking_by_hand():
    rng = np.random.default_rng(0)
    n = 50
    scales = {"a": 2.0, "b": 0.1, "c": 5.0}
    weights = {"a": 1.0, "b": 1.0, "c": 2.0}
    jitter = rng.uniform(0.9, 1.1, n)

    def runs(level: dict[str, float]) -> dict[str, np.ndarray]:
        return {m: level[m] * scales[m] * jitter for m in scales}

    names = ("worse-on-c", "best", "fails-half", "capped")
    per = [
        runs({"a": 1.0, "b": 1.0, "c": 3.0}),  # (1 + 1 + 2*3) / 4 = 2 (times jitter)
        runs({"a": 0.5, "b": 0.5, "c": 0.5}),  # 0.5
        runs({"a": 0.0, "b": 0.0, "c": 0.0}),  # 0, but half the runs fail at 10
        runs({"a": 1e6, "b": 0.0, "c": 0.0}),  # a is capped: 10 / 4 = 2.5
    ]
    values = {m: np.stack([p[m] for p in per]) for m in scales}
    failed = np.zeros((4, n), dtype=bool)
    failed[2, ::2] = True
    cost = composite_cost(values, failed, weights, scales, cap=10.0, penalty=10.0)
    assert cost[0] == pytest.approx(2.0 * jitter)
    assert cost[1] == pytest.approx(0.5 * jitter)
    assert cost[3] == pytest.approx(np.full(n, 2.5))
    assert np.all(cost[2, ::2] == 10.0) and np.all(cost[2, 1::2] == 0.0)
    # means: best 0.5, worse-on-c 2.0, capped 2.5, fails-half 5.0
    assert [names[i] for i in rank(names, cost)] == ["best", "worse-on-c", "capped", "fails-half"]
    # a metric a run does not define is left out of its sums, the weights renormalized
    values["c"][1, 0] = math.nan
    again = composite_cost(values, failed, weights, scales, cap=10.0, penalty=10.0)
    assert again[1, 0] == pytest.approx(0.5 * jitter[0])


def _fake_table(league, metric_values, status=None) -> pd.DataFrame:
    """A runs table for ``league`` (draw-major) with the metric columns given."""
    sweep = league.sweep
    rows = []
    for run in sweep.runs():
        c = league.names.index(run.controller)
        row = {"run_id": run.run_id, "point": run.point, "sample": run.sample}
        row.update(controller=run.controller, seed=run.seed, **run.values)
        row.update(status="completed", reached=True, message="", t_end=1.0, events="")
        row.update(warnings="", engine="", set="")
        for name in METRIC_NAMES:
            row[name] = metric_values(name, c, run.sample)
        if status is not None:
            row["status"] = status(c, run.sample)
        rows.append(row)
    return pd.DataFrame(rows)[columns(sweep)]


def test_league_statistics_on_a_synthetic_table(tmp_path):
    spec = tiny_league(
        tmp_path,
        samples=30,
        extra="[cost.scale]\nlargest_swing_deg = 1.0\ne_s_x_m = 0.01\nt_r_alpha = 1.0\n"
        "Fx_effort = 1.0\n",
    )
    league = load_league(spec)
    base = np.random.default_rng(1).uniform(1.0, 2.0, 30)

    def value(name: str, c: int, s: int) -> float:
        if name == "t_r_alpha" and c == 1 and s < 12:
            return math.nan  # lqr does not settle in 12 draws: censored at 1 s
        return (c + 1) * base[s] * (0.01 if name.startswith("e_s") else 0.1)

    def status(c: int, s: int) -> str:
        if c == 2 and s < 5:
            return "stopped_by_event"
        if s == 29:
            return "invalid_input"  # the whole draw is left out
        return "completed"

    lg = compute_league(league, _fake_table(league, value, status))
    assert lg.draws == 29 and lg.dropped == 1
    t = lg.table.set_index(["controller", "metric"])
    swing = t.loc[("pd", "largest_swing_deg")]
    assert swing["median"] == float(np.median(0.1 * base[:29])) and swing["n"] == 29
    censored = t.loc[("lqr", "t_r_alpha")]
    assert censored["n_censored"] == 12 and censored["n"] == 29
    assert censored["median"] == float(np.median(np.r_[np.ones(12), 2 * base[12:29] * 0.1]))
    failed = t.loc[("pd-sampled", "e_s_x_m")]
    assert failed["n_failed"] == 5 and failed["n"] == 24 and failed["n_excluded"] == 5
    assert t.loc[("pd-sampled", "cost")]["n"] == 29  # failures enter the cost
    # the order is known: every metric grows with the controller's index, and the last one
    # also fails; the paired differences are then one-sided in every draw
    assert lg.ranking["controller"].tolist() == ["pd", "lqr", "pd-sampled"]
    p = lg.pairs.set_index(["controller_a", "controller_b", "metric"])
    row = p.loc[("pd", "lqr", "e_s_x_m")]
    diff = 1 * base[:29] * 0.01 - 2 * base[:29] * 0.01
    assert row["median_diff"] == float(np.median(diff)) and row["n_pairs"] == 29
    assert row["ci_high"] < 0 and row["p_value"] < 1e-5 and row["p_holm"] >= row["p_value"]
    assert p.loc[("pd", "pd-sampled", "e_s_x_m")]["n_pairs"] == 24
    # reaching, from the same construction: every completed run of pd and pd-sampled
    # reaches at max(t_r) = (c + 1) 0.1 base; lqr's 12 unsettled runs and pd-sampled's 5
    # stopped ones are censored at the horizon, the runs' 1 s
    o = lg.outcomes.set_index("controller")
    assert o["reached"].tolist() == [29, 17, 24] and (o["horizon_s"] == 1.0).all()
    times = {
        "pd": 0.1 * base[:29],
        "lqr": np.where(np.arange(29) < 12, 1.0, 0.2 * base[:29]),
        "pd-sampled": np.where(np.arange(29) < 5, 1.0, 0.3 * base[:29]),
    }
    for name, t in times.items():  # all censoring at the horizon: RMST = mean(min(T, 1 s))
        assert o.loc[name, "rmst_s"] == pytest.approx(float(np.mean(t)), rel=1e-12)
    assert o.loc["lqr", "censored"] == 12
    m = lg.mcnemar.set_index(["controller_a", "controller_b"]).loc[("pd", "lqr")]
    assert (m["a_only"], m["b_only"], m["both"]) == (12, 0, 17)
    assert m["p_value"] == pytest.approx(2 * 0.5**12, rel=1e-12)
    assert m["p_holm"] == pytest.approx(min(1.0, 3 * 2 * 0.5**12), rel=1e-12)  # smallest of 3
    # the effect sizes: pd is lower than lqr on every draw
    assert row["rank_biserial"] == -1.0 and row["wins_a"] == 29 and row["ties"] == 0
    assert row["cohen_dz"] == pytest.approx(np.mean(diff) / np.std(diff, ddof=1))
    # bit-for-bit: the same table gives the same statistics
    again = compute_league(league, _fake_table(league, value, status))
    pd.testing.assert_frame_equal(lg.table, again.table)
    pd.testing.assert_frame_equal(lg.pairs, again.pairs)


def test_tables_and_figures_follow_the_rank_order(tmp_path, monkeypatch):
    # the entries are listed best-last: every metric shrinks with the index
    league = load_league(tiny_league(tmp_path, samples=12))
    base = np.random.default_rng(2).uniform(1.0, 2.0, 12)
    lg = compute_league(league, _fake_table(league, lambda n, c, s: (3 - c) * base[s] * 0.1))
    best_first = ["pd-sampled", "lqr", "pd"]
    assert lg.order == best_first and lg.outcomes["controller"].tolist() == best_first
    effect, p = pair_matrices(lg)["cost"]
    assert np.all(effect[0, 1:] == -1.0) and np.all(effect[1:, 0] == 1.0)  # row 0 the best
    assert np.isnan(effect[0, 0]) and p[0, 1] == p[1, 0]
    md = league_md(lg)
    assert "| metric | pd-sampled | lqr | pd |" in md
    assert "| row vs column | pd-sampled | lqr | pd |" in md
    ticks: dict[str, list[list[str]]] = {}

    def keep(fig, path, plt):
        ticks[path.name] = [
            [t.get_text() for t in ax.get_yticklabels()] for ax in fig.axes if ax.get_visible()
        ]
        plt.close(fig)
        return path

    monkeypatch.setattr(figures, "save_figure", keep)
    figures.plot_league(lg, tmp_path / "fig")
    panels = [t for t in ticks["league.png"] if t]
    assert len(panels) == 4 + 3 and all(t == best_first for t in panels)
    assert [t for t in ticks["pairs.png"] if len(t) == 3] == [best_first, best_first]


# ----------------------------------------------------------------------------------------
# the shipped league and bad input


def test_the_shipped_league_loads_with_every_controller_and_table1_nominal():
    league = load_league(SCEN / "league" / "paper.toml")
    assert league.names == (
        "pd",
        "rasmc",
        "rasmc-tuned",
        "smc",
        "lqr",
        "asrc",
        "rasmc-consistent",
        "hsmc",
        "lqi",
        "gslqi",
        "pd-zvd",
    )
    consistent = league.sweep.controller("rasmc-consistent")
    assert consistent.kind == "rasmc" and consistent.options == {"variant": "consistent"}
    tuned = league.sweep.controller("rasmc-tuned")
    assert tuned.kind == "rasmc" and tuned.options == {"phid": [0.5, 0.5, 0.5, 5.0, 5.0]}
    sweep = league.sweep
    run = next(r for r in sweep.runs() if abs(r.values["plant.m"] - 1.0) > 0.3)
    sc = build(sweep.document(run), str(sweep.scenario_path), sweep.scenario_path.parent)
    assert sc.resolved["nominal"]["m"] == 1.0 and sc.resolved["plant"]["m"] == run.values["plant.m"]
    assert sc.resolved["nominal"]["J0"] == 6.8 and sc.resolved["nominal"]["Mt"] == 3.6
    assert len(sc.resolved["disturbance"]["parts"]) == 5
    assert set(league.scales) == set(league.metrics) - {"T_effort", "Fx_effort", "Fl_effort"}


def test_the_shipped_league_runs_end_to_end(tmp_path, no_figures):
    shipped = SCEN / "league" / "paper.toml"
    text = shipped.read_text()
    doc = tomllib.loads(text)
    base = (shipped.parent / doc["scenario"]).resolve()
    text = text.replace(f'scenario = "{doc["scenario"]}"', f'scenario = "{base}"')
    text = text.replace(f"samples = {doc['samples']}", "samples = 2")
    # 3 s: pd-zvd's shaper lasts 2 s, and a shaper must be shorter than the run
    text = re.sub(r"^\[set\].*$", '[set]\n"duration" = 3.0', text, count=1, flags=re.M)
    text = text.replace("resamples = 10000", "resamples = 200")
    spec = write(tmp_path / "paper.toml", text)
    out = tmp_path / "lg"
    assert main(["league", str(spec), "--out", str(out), "-q"]) == 0
    runs = pd.read_parquet(out / "runs.parquet")
    assert len(runs) == 22 and (runs["status"] != "invalid_input").all()
    table = pd.read_csv(out / "league.csv")
    assert len(table) == 11 * 10


ONE_LINE_CASES = [
    ('controllers = ["pd"]\n', "controllers"),
    ("", "controllers"),  # the sweep's default is one controller
    ('controllers = ["pd", "lqr"]\nmetrics = ["t_r_alpha", "swing"]\n', "metrics[1]"),
    ('controllers = ["pd", "lqr"]\nmetrics = []\n', "metrics"),
    ('controllers = ["pd", "lqr"]\nmetrics = ["e_s_x_m", "e_s_x_m"]\n', "metrics[1]"),
    ('controllers = ["pd", "lqr"]\nmetrcs = ["e_s_x_m"]\n', "metrcs"),
    ('controllers = ["pd", "lqr"]\n[cost]\nwieghts = {}\n', "cost.wieghts"),
    ('controllers = ["pd", "lqr"]\n[cost.weights]\nfoo = 1.0\n', "cost.weights.foo"),
    ('controllers = ["pd", "lqr"]\n[cost.weights]\nt_r_alpha = 1.0\n', "cost.weights.t_r_alpha"),
    ('controllers = ["pd", "lqr"]\n[cost.weights]\ne_s_x_m = -1.0\n', "cost.weights.e_s_x_m"),
    ('controllers = ["pd", "lqr"]\n[cost.weights]\ne_s_x_m = 0.0\n', "cost.weights"),
    ('controllers = ["pd", "lqr"]\n[cost.scale]\ne_s_x_m = 0\n', "cost.scale.e_s_x_m"),
    ('controllers = ["pd", "lqr"]\n[cost]\ncap = nan\n', "cost.cap"),
    ('controllers = ["pd", "lqr"]\n[bootstrap]\nlevel = 1.5\n', "bootstrap.level"),
    ('controllers = ["pd", "lqr"]\n[bootstrap]\nresamples = 10\n', "bootstrap.resamples"),
    ('controllers = ["pd", "lqr"]\n[bootstrap]\nsed = 1\n', "bootstrap.sed"),
    (
        'controllers = ["pd", { name = "x", kind = "pd", set = { "plant.m" = 2.0 } }]\n'
        '[vary]\n"plant.m" = { uniform = [0.5, 1.0] }\n',
        "controllers[1].set.plant.m",
    ),
    (
        'controllers = ["pd", { name = "x", kind = "pd", set = { duration = 2.0 } }]\n',
        "controllers[1].set.duration",
    ),
    (
        'controllers = ["pd", { name = "x", kind = "pd", set = { "controller.kp" = 1 } }]\n',
        "controllers[1].set.controller.kp",
    ),
]


@pytest.mark.parametrize(("text", "key"), ONE_LINE_CASES)
def test_bad_league_specs_are_one_line_and_exit_2(tmp_path, capsys, text, key):
    write(tmp_path / "base.toml", "duration = 1.0\n")
    head = 'scenario = "base.toml"\n' + ("" if "metrics" in text else 'metrics = ["e_s_x_m"]\n')
    spec = write(tmp_path / "bad.toml", head + text)
    out = tmp_path / "lg"
    assert main(["league", str(spec), "--out", str(out), "-q"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert f"bad.toml: {key}:" in err[0], err[0]
    assert not out.exists()


@pytest.mark.slow
def test_a_league_on_a_dask_cluster_equals_the_local_one(tmp_path, no_figures):
    distributed = pytest.importorskip("distributed")
    spec = tiny_league(tmp_path, samples=3, chunk=2)
    assert main(["league", str(spec), "--out", str(tmp_path / "local"), "-q"]) == 0
    # worker threads in this process (the kernels are loaded); the sweep's own test kills
    # worker processes
    with distributed.LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=False,
        protocol="tcp://",  # the command refuses inproc:// addresses (another process's)
        dashboard_address=None,
    ) as cluster:
        args = ["league", str(spec), "--out", str(tmp_path / "dask"), "-q"]
        assert main([*args, "--scheduler", cluster.scheduler_address]) == 0
    for name in ("league.csv", "pairs.csv", "league.md"):
        local = (tmp_path / "local" / name).read_bytes()
        assert (tmp_path / "dask" / name).read_bytes() == local, name


def test_the_shipped_league_designs_lqi_at_each_draws_own_target():
    """README: LQI's gain is designed at the draw's target (45 deg, 0.8 m, the drawn rope)."""
    league = load_league(SCEN / "league" / "paper.toml")
    sweep = league.sweep
    runs = [r for r in sweep.runs() if r.controller == "lqi"][:3]
    ropes = {r.values["reference.l.target"] for r in runs}
    assert len(ropes) == 3  # three different draws
    for run in runs:
        sc = build(sweep.document(run), str(sweep.scenario_path), sweep.scenario_path.parent)
        point = sc.system.controller.operating_point
        assert point == pytest.approx((math.radians(45.0), 0.8, run.values["reference.l.target"]))
