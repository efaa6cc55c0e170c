""" "Reached" means a physical lift: the rope only pulls, a swing past the limit fails the run,
and every count (simulate's metrics, sweep, league, robustness) uses one definition."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from jibsway.analysis.metrics import METRIC_NAMES, basic_metrics
from jibsway.analysis.verdict import CAUSES, cause, failed, reached
from jibsway.controllers import ReplayController
from jibsway.engine import CraneSystem, SimulationOptions, Status, simulate
from jibsway.engine.events import EVENTS, Limits
from jibsway.model.disturbance import Disturbance, DisturbancePart
from jibsway.model.friction import Friction

NAN = math.nan
SETTLED = (4.0, 4.5, 5.0)
ROOT = Path(__file__).resolve().parents[1]
# draw 6 of the shipped league for lqi, as its runs.parquet's `set` column gives it: with the
# limits as warnings it "reached" while swinging 466 deg and pushing with the rope
DRAW6 = [
    "seed=251393234",
    "nominal.m=1.0",
    "nominal.Mt=3.6",
    "nominal.J0=6.8",
    "nominal.g=9.8",
    'controller.kind="lqi"',
    "plant.m=1.7317574919340244",
    "reference.l.target=1.1565223516099323",
    "friction.alpha.f1=1.5374352168678558",
    "friction.alpha.f2=0.3469183916466055",
    "friction.x.f1=5.041373953616018",
    "friction.x.f2=0.6281853085144444",
    "friction.l.f1=2.099915675945292",
    "friction.l.f2=0.6795410026809742",
    "disturbance.parts.0.amplitude=0.33263197933416827",
    "disturbance.parts.1.amplitude=0.2217546528894455",
    "disturbance.parts.2.amplitude=0.443509305778891",
    "disturbance.parts.3.rms=0.022175465288944554",
    "disturbance.parts.4.value=0.033263197933416824",
]


def constant(tmp_path: Path, T: float, Fx: float, Fl: float) -> ReplayController:
    path = tmp_path / "u.csv"
    path.write_text(f"t,T,Fx,Fl\n0,{T},{Fx},{Fl}\n")
    return ReplayController(file=str(path))


def actions(**which: str) -> tuple[str, ...]:
    """The default actions with ``which`` changed, by event name."""
    return tuple(which.get(n, a) for n, a in zip(EVENTS, Limits().actions, strict=True))


# ---------------------------------------------------------------------------------------
# the rope can only pull


def test_a_hoist_that_pushes_stops_the_run_with_status_slack_rope(tmp_path):
    """Fl = +20 N from rest pushes the payload down through the rope: it would fall at about
    g + 20 N / 1 kg = 3 g.  By default the run stops before the first step."""
    push = constant(tmp_path, 0.0, 0.0, 20.0)
    stopped = simulate(CraneSystem(controller=push), SimulationOptions(duration=1.0))
    assert stopped.status is Status.SLACK_ROPE
    assert stopped.t.size == 1 and stopped.t[-1] == 0.0  # kept up to the slack point
    assert np.all(stopped.x[0, 5:] == 0.0)  # at rest: the push was never applied
    assert "rope can only pull" in stopped.message and "t = 0.0000 s" in stopped.message
    m = basic_metrics(stopped, CraneSystem().reference)
    assert m["reached"] is False and m["cause"] == "slack_rope"


def test_a_pushing_hoist_set_to_warn_falls_at_three_g_and_is_never_reached(tmp_path):
    system = CraneSystem(
        controller=constant(tmp_path, 0.0, 0.0, 20.0),
        friction=Friction(enabled=False),
        limits=Limits(actions=actions(slack_rope="warn")),
    )
    run = simulate(system, SimulationOptions(duration=0.2))
    assert run.status is Status.COMPLETED  # what every run like this said before
    l0 = run.x[0, 2]
    fall = 2 * (run.x[-1, 2] - l0) / 0.2**2  # the rope's acceleration
    assert fall == pytest.approx(9.8 + 20.0 / 1.0, rel=0.02)
    m = basic_metrics(run, system.reference)
    assert m["reached"] is False and m["cause"] == "slack_rope"


def test_a_hoist_that_holds_the_payload_is_no_slack_rope(tmp_path):
    hold = CraneSystem(controller=constant(tmp_path, 0.0, 0.0, -9.8))
    run = simulate(hold, SimulationOptions(duration=0.5))
    assert run.status is Status.COMPLETED and run.events == ()


# ---------------------------------------------------------------------------------------
# a swing past the limit fails the run


def _gust() -> Disturbance:
    return Disturbance(
        (DisturbancePart(dof="theta2", kind="step", amplitude=3.0, start=1.0, end=1.5),)
    )


def test_a_swing_past_the_limit_stops_the_run_by_default():
    assert Limits().swing_warn == pytest.approx(math.radians(30.0))
    run = simulate(CraneSystem(disturbance=_gust()), SimulationOptions(duration=4.0))
    assert run.status is Status.SWING and "swing limit" in run.message
    swing = np.degrees(np.max(np.abs(run.x[:, 3:5]), axis=1))
    assert swing[-1] > 30.0 and np.all(swing[:-1] <= 30.0)  # stopped at the first crossing
    assert basic_metrics(run, CraneSystem().reference)["cause"] == "swing"


def test_a_swing_set_to_warn_completes_and_is_never_reached():
    system = CraneSystem(disturbance=_gust(), limits=Limits(actions=actions(swing="warn")))
    run = simulate(system, SimulationOptions(duration=4.0))
    assert run.status is Status.COMPLETED and "swing" in [e.name for e in run.events]
    assert np.degrees(np.max(np.abs(run.x[:, 3:5]))) > 30.0
    m = basic_metrics(run, system.reference)
    assert m["reached"] is False and m["cause"] == "swing"


def test_the_league_draw_that_went_over_the_top_is_not_reached():
    from jibsway.scenario import load

    sc = load(ROOT / "scenarios" / "paper" / "fig6.toml", DRAW6)
    run = simulate(sc.system, sc.options)
    m = basic_metrics(run, sc.system.reference)
    assert m["reached"] is False and m["cause"] in ("slack_rope", "swing")
    assert run.status in (Status.SLACK_ROPE, Status.SWING) and run.t[-1] < 15.0
    swing = np.degrees(np.max(np.abs(run.x[:-1, 3:5])))
    assert swing <= 30.0  # every sample before the stop is within the limit
    with_warnings = load(
        ROOT / "scenarios" / "paper" / "fig6.toml",
        [*DRAW6, 'events.slack_rope="warn"', 'events.swing="warn"', "limits.swing_warn=80"],
    )
    old = simulate(with_warnings.system, with_warnings.options)
    assert old.status is Status.COMPLETED  # what the league counted as reached
    assert np.degrees(np.max(np.abs(old.x[:, 3:5]))) > 90.0
    assert basic_metrics(old, sc.system.reference)["reached"] is False


def test_lqi_on_the_paper_task_is_reached_and_rasmc_is_not_settled():
    from jibsway.scenario import load

    fig2 = ROOT / "scenarios" / "paper" / "fig2.toml"
    for kind, why in (("lqi", "reached"), ("rasmc", "not_settled")):
        sc = load(fig2, [f'controller.kind="{kind}"'])
        run = simulate(sc.system, sc.options)
        m = basic_metrics(run, sc.system.reference)
        assert run.status is Status.COMPLETED and run.events == ()
        assert m["cause"] == why and m["reached"] is (why == "reached")


# ---------------------------------------------------------------------------------------
# one definition


@pytest.mark.parametrize(
    ("status", "events", "t_r", "expected"),
    [
        ("completed", [], SETTLED, "reached"),
        ("completed", [], (4.0, NAN, 5.0), "not_settled"),
        ("completed", ["slack_rope"], SETTLED, "slack_rope"),  # warn: not a reach
        ("completed", ["swing"], SETTLED, "swing"),
        ("completed", ["trolley_range"], SETTLED, "limits"),
        ("completed", ["rope_length"], (NAN, NAN, NAN), "limits"),
        ("completed", ["swing", "slack_rope"], SETTLED, "slack_rope"),
        ("slack_rope", ["slack_rope"], SETTLED, "slack_rope"),
        ("swing", ["swing"], SETTLED, "swing"),
        ("swing_limit", [], SETTLED, "swing"),
        ("stopped_by_event", ["trolley_range", "diverged"], SETTLED, "diverged"),
        ("stopped_by_event", ["rope_length"], SETTLED, "limits"),
        ("nonfinite", [], SETTLED, "diverged"),
        ("rope_length", [], SETTLED, "limits"),
        ("singular_mass_matrix", [], SETTLED, "model_domain"),
        ("controller_failed", [], SETTLED, "controller_failed"),
        ("invalid_input", [], (NAN, NAN, NAN), "invalid_input"),
        ("some_new_status", [], SETTLED, "other"),
    ],
)
def test_the_cause_of_a_run(status, events, t_r, expected):
    assert cause(status, events, t_r) == expected
    assert reached(status, events, t_r) is (expected == "reached")
    assert failed(expected) is (expected not in ("reached", "not_settled"))
    assert expected in CAUSES


def test_every_status_has_a_cause_other_than_other():
    for status in Status:
        assert cause(status.value, [], SETTLED) != "other", status


# ---------------------------------------------------------------------------------------
# sweep and league count by the same definition


def _sweep(tmp_path: Path) -> Path:
    (tmp_path / "base.toml").write_text(
        'duration = 8.0\n[controller]\nkind = "lqi"\n[events]\nswing = "warn"\n'
        '[[disturbance.parts]]\ndof = "theta2"\nkind = "step"\nstart = 1.0\nend = 1.5\n'
        "amplitude = 1.0\n"
    )
    spec = tmp_path / "sweep.toml"
    spec.write_text(
        'scenario = "base.toml"\ncontrollers = ["lqi"]\nsamples = 1\n'
        '[vary]\n"disturbance.parts.0.amplitude" = { grid = [0.0, 2.0] }\n'
    )
    return spec


def test_a_sweep_counts_a_warned_swing_as_not_reached_by_cause(tmp_path):
    from jibsway.cli import main

    out = tmp_path / "out"
    assert main(["sweep", str(_sweep(tmp_path)), "--out", str(out), "-q", "--no-view"]) == 0
    runs = pd.read_parquet(out / "runs.parquet").sort_values("run_id")
    calm, gust = runs.to_dict("records")
    assert calm["status"] == "completed" and calm["events"] == "" and calm["reached"]
    assert gust["status"] == "completed" and gust["events"] == "swing"
    assert max(gust["theta1m_deg"], gust["theta2m_deg"]) > 30.0
    # every axis ended in its band: "completed and every t_r finite" would call it reached
    assert all(math.isfinite(gust[f"t_r_{a}"]) for a in ("alpha", "x", "l"))
    assert not gust["reached"]
    summary = (out / "summary.md").read_text()
    header = next(line for line in summary.splitlines() if line.startswith("| controller"))
    row = next(line for line in summary.splitlines() if line.startswith("| lqi |"))
    cells = dict(zip(header.split("|")[2:-1], row.split("|")[2:-1], strict=True))
    cells = {k.strip(): v.strip() for k, v in cells.items()}
    assert cells == {"runs": "2", "reached": "1 (50.0 %)", "not settled": "0", "swing": "1"}


def test_a_league_counts_a_warned_slack_rope_as_failed(tmp_path):
    from test_league import _fake_table, tiny_league

    from jibsway.league.compute import compute_league
    from jibsway.league.report import league_json, league_md
    from jibsway.league.spec import load_league

    league = load_league(tiny_league(tmp_path, samples=10))
    base = np.random.default_rng(2).uniform(1.0, 2.0, 10)
    table = _fake_table(league, lambda name, c, s: (c + 1) * base[s])
    pushed = (table["controller"] == "lqr") & (table["sample"] < 3)
    table.loc[pushed, "events"] = "slack_rope"  # completed, but the rope pushed (warn)
    lg = compute_league(league, table)
    i = league.names.index("lqr")
    assert int(lg.failed[i].sum()) == 3 and int(lg.reached[i].sum()) == 7
    assert list(lg.causes[i][:3]) == ["slack_rope"] * 3
    t = lg.table.set_index(["controller", "metric"])
    assert t.loc[("lqr", "e_s_x_m")]["n"] == 7  # left out of the statistics
    assert t.loc[("pd", "e_s_x_m")]["n"] == 10
    assert league_json(lg)["causes"]["lqr"] == {"reached": 7, "slack_rope": 3}
    md = league_md(lg)
    assert "| lqr | 7 | 0 | 3 |" in md  # reached, not settled, slack rope
    assert [n for n in METRIC_NAMES if n.startswith("t_r_")] == ["t_r_alpha", "t_r_x", "t_r_l"]


def test_reached_in_metrics_uses_the_band_at_the_end():
    """An axis that leaves its band before the end is not reached, though it was in it once."""
    run = simulate(CraneSystem(), SimulationOptions(duration=3.0))  # ends mid-move
    m = basic_metrics(run, CraneSystem().reference)
    assert m["cause"] == "not_settled" and m["reached"] is False
