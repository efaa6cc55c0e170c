"""The reproduction's package: one function per claim, C1 to C11, on short runs."""

from __future__ import annotations

import math

import pytest

from jibsway.reproduce import CLAIMS, Reproduction, evaluate_claims, scenario_dir
from jibsway.reproduce.claims import PAPER_GAINS
from jibsway.reproduce.runs import CONTROLLERS, run_one
from jibsway.reproduce.text import NEVER, max_tr

SHORT = "duration=2.0"  # the moves take 5 s: no axis reaches, every time is "never"


@pytest.fixture(scope="module")
def rep() -> Reproduction:
    base = scenario_dir()
    kinds = {k: [SHORT, f'controller.kind="{k}"'] for k in CONTROLLERS}
    fig2 = {k: run_one(k, base / "fig2.toml", sets) for k, sets in kinds.items()}
    fig6 = {"rasmc": run_one("rasmc", base / "fig6.toml", [SHORT])}
    fig7 = {"rasmc": run_one("rasmc", base / "fig7.toml", [SHORT])}
    gains = fig2["lqr"].scenario.controller.describe()["printed_gains"]
    return Reproduction(fig2, {}, fig6, fig7, {k: float(v) for k, v in gains.items()}, 2.0)


def test_one_function_per_claim_in_order(rep):
    claims = evaluate_claims(rep)
    assert [c.key for c in claims] == [f"C{i}" for i in range(1, 12)]
    assert [f.__name__.split("_")[0] for f in CLAIMS] == [f"c{i}" for i in range(1, 12)]
    assert claims == [f(rep, "rasmc") for f in CLAIMS]
    assert all(c.verdict in ("reproduced", "partly", "not reproduced") for c in claims)


def test_claims_judge_what_the_runs_measured(rep):
    c1, c11 = CLAIMS[0](rep, "rasmc"), CLAIMS[10](rep, "rasmc")
    # nobody reaches in 2 s: the largest reaching time is NaN, written "never", and C1 fails
    assert all(math.isnan(max_tr(r.metrics)) for r in rep.fig2.values())
    assert c1.measured.startswith(f"RASMC {NEVER}") and c1.verdict == "not reproduced"
    # the LQR gains come from the model linearized at the target: they match the paper's
    assert c11.verdict == "reproduced"
    assert all(round(rep.lqr_gains[k], 2) == v for k, v in PAPER_GAINS.items())
    wrong = Reproduction(rep.fig2, {}, rep.fig6, rep.fig7, {**rep.lqr_gains, "k11": 30.0}, 2.0)
    assert CLAIMS[10](wrong, "rasmc").verdict == "not reproduced"
