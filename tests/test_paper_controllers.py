"""The paper's four controllers on the paper's task, and `jibsway reproduce` end to end."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest

from jibsway.analysis.metrics import table2_row
from jibsway.cli import main
from jibsway.controllers import ASRC, LQR, RASMC, SMC
from jibsway.engine import CraneSystem, SimulationOptions, simulate
from jibsway.errors import InputError
from jibsway.model.kernels import matrix_scratch
from jibsway.scenario import build


def run(ctrl, **kw):
    system = CraneSystem(controller=ctrl, **kw)
    result = simulate(system, SimulationOptions(duration=15.0))
    assert result.ok, result.message
    return result, table2_row(result, system.reference)


def test_smc_tracks_but_sags_without_gravity_compensation():
    _, m = run(SMC())
    assert m["e_s_alpha_deg"] < 0.05 and m["e_s_x_m"] < 1e-3
    # (47) has no G_c term: the hoist error is what the reaching law needs to carry m g
    assert 0.01 < m["e_s_l_m"] < 0.06
    assert m["overshoot_x_m"] > 0.01  # C6: it overshoots


def test_lqr_leaves_the_payload_where_k31_e_l_carries_its_weight():
    _result, m = run(LQR())
    k31 = LQR().K[2, 4]
    statics = 1.0 * 9.8 / k31  # Fl = -k31 e_l = -m g at rest
    assert 0.8 * statics < m["e_s_l_m"] <= statics * 1.001
    assert math.isnan(m["t_r_x"])  # C5: the trolley creeps against friction, never settles


def test_lqr_gain_is_computed_and_equals_the_printed_gains():
    d = LQR().describe()
    printed = {
        "k11": 31.62,
        "k12": 24.89,
        "k13": -0.41,
        "k14": 0.92,
        "k21": 31.62,
        "k22": 16.83,
        "k23": 1.33,
        "k24": 2.00,
        "k31": 22.36,
        "k32": 6.76,
    }
    assert {k: round(v, 2) for k, v in d["printed_gains"].items()} == printed
    # a different Q gives a different gain: it is computed, not typed in
    other = LQR(Q=(100.0, 1, 100, 1, 50, 1, 5, 1, 5, 1)).describe()["printed_gains"]
    assert round(other["k11"], 2) == 10.0


def test_rasmc_positions_the_rope_and_keeps_the_swing_small():
    _result, m = run(RASMC())
    assert m["e_s_l_m"] < 1e-5 and m["theta1m_deg"] < 0.3 and m["theta2m_deg"] < 0.2


def test_rasmc_tuned_variant_positions_every_axis():
    _, m = run(RASMC(phid=(0.5, 0.5, 0.5, 5.0, 5.0)))
    assert m["e_s_alpha_deg"] < 0.05 and m["e_s_x_m"] < 0.005 and m["e_s_l_m"] < 1e-6
    assert m["t_r_alpha"] < 6.0 and m["t_r_x"] < 7.0


@pytest.mark.parametrize("m_bar", [0.5, 1.5])
def test_rasmc_mass_estimate_moves_toward_the_true_mass(m_bar):
    result, _ = run(RASMC(m_bar=m_bar, phid=(0.5, 0.5, 0.5, 5.0, 5.0)))
    m_hat = result.column("m_hat")
    assert abs(m_hat[-1] - 1.0) < 0.02 < abs(m_bar - 1.0)
    # (32) drives m_hat toward m: the error never grows much past its start
    assert np.max(np.abs(m_hat - 1.0)) <= abs(m_bar - 1.0) * 1.05


def test_rasmc_gains_follow_large_error_small_gain():
    """C8, Remark 4: during the move lambda_i falls while |e_i| is large."""
    result, _ = run(RASMC(phid=(0.5, 0.5, 0.5, 5.0, 5.0)))
    ref = CraneSystem().reference.evaluate(result.t)
    for i in range(2):
        e = np.abs(result.x[:, i] - ref[:, i])
        lam = result.column(f"lambda_{i + 1}")
        assert np.corrcoef(e, lam)[0, 1] < -0.3


def test_asrc_regulates_to_the_target_not_the_reference():
    result, _m = run(ASRC())
    # a regulation law pushes hardest at t = 0, when the whole move is still the error
    assert np.abs(result.u[0, 0]) == pytest.approx(6.0 * math.radians(30.0), rel=1e-6)


def test_bad_controller_keys_are_refused():
    cases = [
        ({"kind": "rasmc", "k": [1, 2]}, "controller.k: must have 5 entries"),
        ({"kind": "rasmc", "law": "fast"}, 'controller.law: must be one of "reduced", "full"'),
        ({"kind": "smc", "zeta": [0.8, 0.8, 0.9, 2.5, -1]}, "controller.zeta[4]: must be > 0"),
        ({"kind": "lqr", "K": [[1]]}, "controller.K: must be 3 rows (T, Fx, Fl) of 10"),
        ({"kind": "lqr", "Q": [1, 2]}, "controller.Q: must have 10 entries"),
        ({"kind": "asrc", "kp": [6, 6]}, "controller.kp: must have 3 entries"),
        ({"kind": "asrc", "gain": 1}, 'controller.gain: unknown key for kind "asrc"'),
    ]
    for table, message in cases:
        with pytest.raises(InputError) as err:
            build({"controller": table}, "c.toml")
        assert message in err.value.line(), err.value.line()


@pytest.mark.slow
def test_reproduce_end_to_end_on_a_short_run(tmp_path):
    out = tmp_path / "rep"
    assert main(["reproduce", "--out", str(out), "--duration", "3.0", "-q"]) == 0
    with (out / "table2.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    names = ["rasmc", "smc", "lqr", "asrc", "rasmc-tuned", "rasmc-consistent"]
    assert [r["controller"] for r in rows] == names
    head = (
        "controller,t_r_alpha,t_r_x,t_r_l,t_c_alpha,t_c_x,t_c_l,e_s_alpha_deg,e_s_x_m,"
        "e_s_l_m,theta1m_deg,theta2m_deg"
    )
    assert (out / "table2.csv").read_text().startswith(head)
    report = (out / "REPORT.md").read_text()
    for key in [f"C{i}" for i in range(1, 12)]:
        assert f"### {key}:" in report
    assert "3 s per run" in report
    verdicts = "| verdict (as published) | verdict (rasmc-tuned) | verdict (rasmc-consistent) |"
    assert verdicts in report
    assert "## What a 15 s snapshot hides" in report and "## Is V-dot <= 0" in report
    # every final error of an axis that has not settled is marked, in table2.md too
    table_md = {
        line.split(" | ")[0].lstrip("| "): line.split(" | ")
        for line in (out / "table2.md").read_text().splitlines()
        if line.startswith("| ") and not line.startswith("| controller")
    }
    marked = 0
    for row in rows:
        for axis, col in (("alpha", 7), ("x", 8), ("l", 9)):
            flag = row[f"settled_{axis}"]
            assert flag in ("0.0", "1.0")
            assert table_md[row["controller"]][col].endswith("(not settled)") == (flag == "0.0")
            marked += flag == "0.0"
    assert marked > 0  # 3 s runs: most axes are still moving
    # the long-horizon runs are scaled with --duration (40 s for 15 s) and kept in runs/long
    long = (out / "runs" / "long" / "rasmc" / "scenario.resolved.toml").read_text()
    assert "duration = 8.0" in long
    figures = sorted(p.name for p in (out / "figures").iterdir())
    assert len(figures) == 9 and "long_horizon.png" in figures and "lyapunov.png" in figures
    lqr = json.loads((out / "runs" / "fig2" / "lqr" / "controller.json").read_text())
    assert round(lqr["printed_gains"]["k11"], 2) == 31.62
    # the runs behind the report rerun from their resolved scenarios
    resolved = out / "runs" / "fig2" / "rasmc" / "scenario.resolved.toml"
    assert main(["simulate", str(resolved), "--out", str(tmp_path / "again"), "-q"]) == 0


@pytest.mark.parametrize(
    "ctrl",
    [RASMC(), RASMC(law="full"), RASMC(variant="consistent"), SMC(), LQR(), ASRC()],
    ids=["rasmc", "rasmc-full", "rasmc-consistent", "smc", "lqr", "asrc"],
)
def test_kernels_stay_inside_their_arrays(ctrl):
    """numba does not check bounds: compile each kernel again with checks on and run it on
    exactly-sized arrays, so a read past the end of cp or io raises instead of reading junk."""
    import numba

    from jibsway.controllers import asrc, lqr, rasmc, rasmc_consistent, smc
    from jibsway.controllers.base import IO_REF, IO_Y, IO_Z

    kernel = {3: rasmc.rasmc_eval, 4: smc.smc_eval, 5: lqr.lqr_eval, 6: asrc.asrc_eval}
    fn = kernel[ctrl.kind_id]
    if isinstance(ctrl, RASMC) and ctrl.variant == "consistent":
        fn = rasmc_consistent.rasmc_consistent_eval  # same kind id; chosen by cp[P_VARIANT]
    checked = numba.njit(boundscheck=True)(fn.py_func)
    rng = np.random.default_rng(3)
    cp = ctrl.params_array()
    for _ in range(5):
        io = np.zeros(ctrl.io_length)
        io[IO_Y : IO_Y + 10] = [0.5, 0.6, 0.9, 0.1, -0.1, *rng.uniform(-0.5, 0.5, 5)]
        io[IO_REF : IO_REF + 9] = rng.uniform(0.1, 0.9, 9)
        io[IO_Z : IO_Z + ctrl.n_states] = ctrl.init()
        if checked.py_func.__code__.co_argcount == 3:  # the kernels that need matrix scratch
            checked(cp, io, matrix_scratch())
        else:
            checked(cp, io)
        assert np.all(np.isfinite(io))
