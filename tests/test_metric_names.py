"""One set of metric names, and one value for a time never reached: NaN in numbers
(metrics.json's null, table2.csv, runs.parquet), "never" in the tables people read."""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest

from jibsway.analysis.metrics import (
    DERIVED_METRICS,
    METRIC_NAMES,
    TIME_NAMES,
    basic_metrics,
    table2_row,
)
from jibsway.cli import main
from jibsway.engine import simulate
from jibsway.engine.metrics_kernel import N_METRICS, table2_metrics, to_row
from jibsway.output import json_text
from jibsway.scenario import build

# PD on the paper's task, stopped at 2 s: the moves take t_d = 5 s, so no axis can settle
UNSETTLED = {"duration": 2.0, "controller": {"kind": "pd"}}
# without friction PD settles every axis (at 5.60, 4.93 and 4.19 s)
SETTLING = {"duration": 15.0, "controller": {"kind": "pd"}, "friction": {"enabled": False}}


def _run(doc):
    sc = build(doc)
    return sc, simulate(sc.system, sc.options)


def _same(a: float, b: float) -> bool:
    return (math.isnan(a) and math.isnan(b)) or a == b


@pytest.fixture(scope="module")
def unsettled():
    return _run(UNSETTLED)


def test_metrics_json_and_table2_row_use_the_same_names_and_values(unsettled):
    sc, result = unsettled
    ref = sc.system.reference
    row = table2_row(result, ref)
    basic = basic_metrics(result, ref)
    assert tuple(row) == METRIC_NAMES
    for name in METRIC_NAMES:  # every Table 2 metric under its own name, same value
        value = basic[name]
        if name.startswith("settled_"):
            assert value is (row[name] == 1.0)
        else:
            assert _same(value, row[name]), name
    for name in DERIVED_METRICS:
        assert name in basic
    # no second spelling of the same quantity
    assert not [k for k in basic if k.endswith(("_max_deg", "_total_variation"))]
    assert basic["final_error_x_m"] == result.x[-1, 1] - ref.targets()[1]  # signed
    assert abs(basic["final_error_x_m"]) == basic["e_s_x_m"]


def test_a_time_never_reached_is_nan_everywhere_in_numbers(unsettled):
    sc, result = unsettled
    ref = sc.system.reference
    row = table2_row(result, ref)
    basic = basic_metrics(result, ref)
    assert all(math.isnan(row[f"t_r_{a}"]) for a in ("alpha", "x", "l"))
    assert math.isnan(basic["reaching_time_s"]) and math.isnan(basic["positioning_time_s"])
    assert not any(math.isinf(basic[k]) for k in TIME_NAMES if k in basic)
    written = json.loads(json_text(basic))  # metrics.json: NaN is JSON's null
    assert written["t_r_alpha"] is None and written["reaching_time_s"] is None
    # the sweep's compiled metrics: the same names, the same NaN
    out = np.empty(N_METRICS)
    t = result.t
    table2_metrics(
        float(t[1] - t[0]), t.size, result.x, result.u, ref.targets(), ref.starts(),
        ref.end_time, out,
    )  # fmt: skip
    kernel = to_row(out)
    assert tuple(kernel) == METRIC_NAMES
    assert all(math.isnan(kernel[f"t_r_{a}"]) for a in ("alpha", "x", "l"))


def test_the_report_says_never_where_the_numbers_say_nan(unsettled):
    from jibsway.reproduce import Reproduction, Run, table2_csv, table2_md
    from jibsway.reproduce.text import NEVER, fmt_time, max_tr

    sc, result = unsettled
    done_sc, done = _run(SETTLING)
    rows = {
        "pd (2 s)": Run("pd (2 s)", sc, result, table2_row(result, sc.system.reference)),
        "pd": Run("pd", done_sc, done, table2_row(done, done_sc.system.reference)),
    }
    assert math.isnan(max_tr(rows["pd (2 s)"].metrics)) and fmt_time(math.nan) == NEVER
    settles = max_tr(rows["pd"].metrics)
    assert 5.0 < settles < 6.0 and fmt_time(settles) == f"{settles:.3g} s"
    rep = Reproduction(rows, {}, {}, {}, {}, 2.0)
    md = next(ln for ln in table2_md(rep).splitlines() if ln.startswith("| pd (2 s) "))
    cells = [c.strip() for c in md.strip("|").split("|")]
    assert cells[1:4] == ["never", "never", "never"]  # t_r of the three axes
    assert "inf" not in table2_md(rep) and "not reached" not in table2_md(rep)
    csv = table2_csv(rep).splitlines()
    header = csv[0].split(",")
    short = dict(zip(header, csv[1].split(","), strict=True))
    assert short["t_r_alpha"] == "nan" and float(short["t_r_alpha"]) != math.inf


def test_a_sweep_row_that_never_settles_is_nan_in_parquet(tmp_path):
    (tmp_path / "s.toml").write_text('duration = 2.0\n[controller]\nkind = "pd"\n')
    (tmp_path / "spec.toml").write_text('scenario = "s.toml"\ncontrollers = ["pd"]\nsamples = 1\n')
    out = tmp_path / "sweep"
    assert main(["sweep", str(tmp_path / "spec.toml"), "--out", str(out), "-q", "--no-view"]) == 0
    table = pd.read_parquet(out / "runs.parquet")
    assert set(METRIC_NAMES) <= set(table.columns)
    assert table["t_r_alpha"].isna().all() and not np.isinf(table["t_r_alpha"]).any()
    from jibsway.campaign.report import derived

    assert derived(table)["reaching_time_s"].isna().all()
