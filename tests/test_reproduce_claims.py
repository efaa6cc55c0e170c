"""The reproduction's package: one function per claim, C1 to C11, on short runs."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numpy as np
import pytest

from jibsway.reproduce import CLAIMS, Reproduction, evaluate_claims, scenario_dir
from jibsway.reproduce.claims import PAPER_GAINS, PAPER_TR_MAX
from jibsway.reproduce.runs import CONTROLLERS, run_one
from jibsway.reproduce.text import NEVER, max_tr

SHORT = "duration=4.0"  # the moves take 5 s: no axis reaches, every time is "never"


@pytest.fixture(scope="module")
def rep() -> Reproduction:
    base = scenario_dir()
    kinds = {k: [SHORT, f'controller.kind="{k}"'] for k in CONTROLLERS}
    fig2 = {k: run_one(k, base / "fig2.toml", sets) for k, sets in kinds.items()}
    fig6 = {"rasmc": run_one("rasmc", base / "fig6.toml", [SHORT])}
    fig7 = {"rasmc": run_one("rasmc", base / "fig7.toml", [SHORT])}
    gains = fig2["lqr"].scenario.controller.describe()["printed_gains"]
    return Reproduction(fig2, {}, fig6, fig7, {k: float(v) for k, v in gains.items()}, 4.0)


def test_one_function_per_claim_in_order(rep):
    claims = evaluate_claims(rep)
    assert [c.key for c in claims] == [f"C{i}" for i in range(1, 12)]
    assert [f.__name__.split("_")[0] for f in CLAIMS] == [f"c{i}" for i in range(1, 12)]
    assert claims == [f(rep, "rasmc") for f in CLAIMS]
    assert all(c.verdict in ("reproduced", "partly", "not reproduced") for c in claims)


def test_claims_judge_what_the_runs_measured(rep):
    c1, c11 = CLAIMS[0](rep, "rasmc"), CLAIMS[10](rep, "rasmc")
    # nobody reaches in 4 s: the largest reaching time is NaN, written "never", and C1 fails
    assert all(math.isnan(max_tr(r.metrics)) for r in rep.fig2.values())
    assert c1.measured.startswith(f"RASMC {NEVER}") and c1.verdict == "not reproduced"
    # the LQR gains come from the model linearized at the target: they match the paper's
    assert c11.verdict == "reproduced"
    assert all(round(rep.lqr_gains[k], 2) == v for k, v in PAPER_GAINS.items())
    wrong = Reproduction(rep.fig2, {}, rep.fig6, rep.fig7, {**rep.lqr_gains, "k11": 30.0}, 4.0)
    assert CLAIMS[10](wrong, "rasmc").verdict == "not reproduced"


# ------------------------------------------------ verdicts on constructed inputs
# The short runs above, with some of their metrics (or logged estimates) replaced: each
# test builds the case a rule is about and checks the verdict the rule gives.

RANK = {"not reproduced": 0, "partly": 1, "reproduced": 2}


def _with(rep: Reproduction, **changes: dict[str, float]) -> Reproduction:
    """``rep`` with the fig2 metrics of the named controllers changed."""
    fig2 = {
        k: dataclasses.replace(run, metrics={**run.metrics, **changes.get(k, {})})
        for k, run in rep.fig2.items()
    }
    return dataclasses.replace(rep, fig2=fig2)


def _reach(t: float) -> dict[str, float]:
    return {"t_r_alpha": t, "t_r_x": t, "t_r_l": t}


def test_c1_is_at_most_partly_when_the_rivals_never_reach(rep):
    c1 = CLAIMS[0]
    nan = math.nan
    # RASMC at the paper's 5.07 s and the others at the paper's times: every part checks
    paper = {k: _reach(t) for k, t in PAPER_TR_MAX.items()}
    assert c1(_with(rep, **paper), "rasmc").verdict == "reproduced"
    # the rivals never reach within the run: RASMC reaches first at the paper's time, but
    # their times and the savings cannot be checked
    never = {"rasmc": _reach(5.07), "smc": _reach(nan), "lqr": _reach(nan), "asrc": _reach(nan)}
    got = c1(_with(rep, **never), "rasmc")
    assert got.verdict == "partly"
    assert "Not checkable: the times of SMC, LQR, ASRC" in got.why
    # one rival that never reaches is enough to leave the savings unchecked
    one = {**paper, "lqr": _reach(nan)}
    got = c1(_with(rep, **one), "rasmc")
    assert got.verdict == "partly" and "times of LQR and" in got.why
    # rivals that reach, but far from the paper's times, do not reproduce the savings
    late = {"rasmc": _reach(5.07), "smc": _reach(12.0), "lqr": _reach(14.0), "asrc": _reach(13.0)}
    assert c1(_with(rep, **late), "rasmc").verdict == "partly"
    # a variant is judged in RASMC's place on the same rule
    with_variant = dataclasses.replace(
        rep, fig2={**rep.fig2, "rasmc-consistent": rep.fig2["rasmc"]}
    )
    variant = {**never, "rasmc": _reach(math.nan), "rasmc-consistent": _reach(5.64)}
    assert c1(_with(with_variant, **variant), "rasmc-consistent").verdict == "partly"
    variant = {**paper, "rasmc": _reach(math.nan), "rasmc-consistent": _reach(5.64)}
    assert c1(_with(with_variant, **variant), "rasmc-consistent").verdict == "reproduced"


def test_an_unsettled_steady_state_error_is_never_reproduced(rep):
    c3, c5, c7 = CLAIMS[2], CLAIMS[4], CLAIMS[6]
    # C3: tiny errors, 1000x below every other controller's, on axes that have settled
    tiny = {"e_s_alpha_deg": 0.001, "e_s_x_m": 0.0001, "e_s_l_m": 0.0001}
    big = {"e_s_alpha_deg": 10.0, "e_s_x_m": 1.0, "e_s_l_m": 1.0}
    settled = {"settled_alpha": 1.0, "settled_x": 1.0, "settled_l": 1.0}
    ok = {"rasmc": {**tiny, **settled}, **{k: big for k in ("smc", "lqr", "asrc")}}
    assert c3(_with(rep, **ok), "rasmc").verdict == "reproduced"
    for axis in ("alpha", "x", "l"):
        snap = {**ok, "rasmc": {**ok["rasmc"], f"settled_{axis}": 0.0}}
        assert c3(_with(rep, **snap), "rasmc").verdict != "reproduced", axis
    # C5: LQR 0.4 m off in height; "leaves the payload at the wrong height" needs a settled rope
    lqr = {"e_s_l_m": 0.4, "settled_l": 1.0, **_reach(math.nan)}
    assert c5(_with(rep, lqr=lqr), "rasmc").verdict == "reproduced"
    got = c5(_with(rep, lqr={**lqr, "settled_l": 0.0}), "rasmc")
    assert got.verdict == "partly" and "has not settled" in got.why
    # C7: ASRC's rope error only counts as a steady-state error if its rope has settled.
    # Its other parts are made to hold: more residual swing than RASMC (the large early
    # force and the early swing hold in these runs, as the measured text says)
    asrc = {"e_s_l_m": 0.09, "settled_l": 1.0, "theta1_residual_deg": 1.0}
    asrc["theta2_residual_deg"] = 1.0
    rasmc = {"e_s_l_m": 1e-6, "theta1_residual_deg": 0.0, "theta2_residual_deg": 0.0}
    steady = c7(_with(rep, asrc=asrc, rasmc=rasmc), "rasmc")
    snap = c7(_with(rep, asrc={**asrc, "settled_l": 0.0}, rasmc=rasmc), "rasmc")
    assert steady.measured.startswith("steady-state rope error: 0.09 m (yes); larger force")
    assert steady.measured.endswith(
        "swing > 0.1 deg earlier: yes; more residual swing after t_d: yes"
    )
    assert steady.verdict == "reproduced"
    assert "0.09 m (not settled) (no: closing on its target at" in snap.measured
    assert snap.verdict == "partly"


def _estimates(rep: Reproduction, shape: Callable[[np.ndarray, float], np.ndarray]) -> Reproduction:
    """``rep`` with RASMC's logged friction estimates replaced by ``shape(t, start)``, and
    the other two parts of C8 made to hold: m_hat at the plant's mass, and each lambda_i
    falling as its axis's error rises (a correlation of -1)."""
    run = rep.fig2["rasmc"]
    r = run.result
    signals = r.signals.copy()
    for i in (1, 2, 3):
        for j in (1, 2):
            col = r.signal_names.index(f"f{i}{j}_hat")
            signals[:, col] = shape(r.t, float(signals[0, col]))
    signals[:, r.signal_names.index("m_hat")] = run.scenario.system.plant.m
    ref = run.scenario.system.reference.evaluate(r.t)
    for i in range(3):
        e = np.abs(r.x[:, i] - ref[:, i])
        signals[:, r.signal_names.index(f"lambda_{i + 1}")] = 2.0 - e / np.max(e)
    fig2 = {
        **rep.fig2,
        "rasmc": dataclasses.replace(run, result=dataclasses.replace(r, signals=signals)),
    }
    return dataclasses.replace(rep, fig2=fig2)


def test_c8_friction_estimates_that_never_leave_their_guesses_do_not_converge(rep):
    c8 = CLAIMS[7]
    # constant at the initial guess: they "stop moving" trivially, and have not converged
    still = c8(_estimates(rep, lambda t, f0: np.full_like(t, f0)), "rasmc")
    assert "initial guess: 0 of 6" in still.measured
    assert still.verdict != "reproduced"
    assert "stay at their initial guesses" in still.why
    # a ramp to twice the guess over the first 0.5 s, then constant over the last 3 s of
    # the 4 s run: they adapt and settle
    moved = c8(_estimates(rep, lambda t, f0: f0 * (1 + np.minimum(t / 0.5, 1.0))), "rasmc")
    assert "initial guess: 6 of 6" in moved.measured
    assert "stay at their initial guesses" not in moved.why
    assert (still.verdict, moved.verdict) == ("partly", "reproduced")
