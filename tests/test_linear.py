"""Linearization of a scenario and ``jibsway linearize``: the gain against
python-control's own LQR, the paper's printed gains through the command line, the
eigenvalues against numpy, bad input, and the StateSpace object."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from test_trajectory_csv import significant_digits

from jibsway import cli
from jibsway.analysis.linear import linearize_scenario
from jibsway.errors import InputError
from jibsway.output import COMPLETE_MARKER, LOCK_FILE
from jibsway.scenario import build, load

PAPER = Path(__file__).resolve().parents[1] / "src" / "jibsway" / "scenarios" / "paper"
PAPER_Q = "1000,1,1000,1,500,1,5,1,5,1"
# the paper's (50), as printed: k11..k32 (state order e_a, de_a, e_x, de_x, e_l, de_l,
# th1, dth1, th2, dth2)
PRINTED = {
    (0, 0): 31.62,
    (0, 1): 24.89,
    (0, 8): -0.41,
    (0, 9): 0.92,
    (1, 2): 31.62,
    (1, 3): 16.83,
    (1, 6): 1.33,
    (1, 7): 2.00,
    (2, 4): 22.36,
    (2, 5): 6.76,
}


@pytest.fixture
def linearize_cli(monkeypatch):
    # until cli.py lists the module in _COMMAND_MODULES, add it for the test
    modules = cli._COMMAND_MODULES
    if "jibsway.analysis.linear_cli" not in modules:
        monkeypatch.setattr(cli, "_COMMAND_MODULES", (*modules, "jibsway.analysis.linear_cli"))
    return cli.main


def read_matrix(path: Path) -> tuple[list[str], list[str], np.ndarray]:
    lines = path.read_text().strip().splitlines()
    cols = lines[0].split(",")[1:]
    rows = [ln.split(",") for ln in lines[1:]]
    return [r[0] for r in rows], cols, np.array([[float(v) for v in r[1:]] for r in rows])


def test_gain_equals_python_control_lqr():
    control = pytest.importorskip("control")
    sc = build({"plant": {"m": 1.7}, "reference": {"x": {"target": 0.6}}})
    Q = np.array([10.0, 1, 200, 2, 50, 1, 3, 1, 7, 1])
    R = np.array([0.5, 2.0, 1.0])
    lin = linearize_scenario(sc, {"theta1": 0.0}, Q, R, order="paper")
    K_ctrl, _, _ = control.lqr(lin.A, lin.B, np.diag(Q), np.diag(R))
    assert np.allclose(lin.K, K_ctrl, rtol=1e-8, atol=1e-10)
    # and the closed loop is stable, as an LQR gain makes it
    assert np.all(lin.closed_loop_eigenvalues.real < 0)


def test_statespace_has_the_dimensions_and_names():
    control = pytest.importorskip("control")
    lin = linearize_scenario(build({}))
    ss = lin.to_statespace()
    assert isinstance(ss, control.StateSpace)
    assert (ss.nstates, ss.ninputs, ss.noutputs) == (10, 3, 10)
    assert ss.input_labels == ["T", "Fx", "Fl"]
    assert ss.state_labels[:3] == ["alpha", "x", "l"]
    assert np.array_equal(ss.A, lin.A) and np.array_equal(ss.B, lin.B)
    assert lin.statespace is not None


def test_eigenvalues_match_numpy_and_the_pendulum():
    lin = linearize_scenario(build({}), {"l": 0.7})
    assert np.allclose(np.sort_complex(lin.eigenvalues), np.sort_complex(np.linalg.eigvals(lin.A)))
    # undamped swing without friction: imaginary pairs; the fastest sqrt(g/l) scaled by
    # the cart's and jib's inertia, so at least sqrt(g/l)
    w = np.abs(lin.eigenvalues.imag).max()
    assert w >= math.sqrt(9.8 / 0.7) * 0.999
    assert np.allclose(lin.eigenvalues.real, 0.0, atol=1e-5)


def test_operating_point_defaults_to_target_and_takes_overrides():
    sc = build({"reference": {"alpha": {"target": 30.0}, "l": {"target": 0.8}}})
    lin = linearize_scenario(sc)
    assert np.allclose(lin.x_op[:5], [math.radians(30.0), 0.8, 0.8, 0.0, 0.0])
    assert lin.u_op[2] == pytest.approx(-9.8)  # holding the 1 kg payload
    lin = linearize_scenario(sc, {"x": 0.5, "alpha": 10.0})
    assert np.allclose(lin.x_op[:5], [math.radians(10.0), 0.5, 0.8, 0.0, 0.0])
    # a swung payload is not at rest: f(x_op, u_op) would not vanish there
    with pytest.raises(InputError, match=r"point.theta1: must be 0"):
        linearize_scenario(sc, {"theta1": 2.0})
    with pytest.raises(InputError, match=r"point.speed"):
        linearize_scenario(sc, {"speed": 1.0})
    with pytest.raises(InputError, match=r"point.l"):
        linearize_scenario(sc, {"l": -1.0})
    with pytest.raises(InputError, match="R"):
        linearize_scenario(sc, None, np.ones(10), [1.0, 0.0, 1.0])


def test_paper_gains_through_the_cli(tmp_path, linearize_cli):
    out = tmp_path / "lin"
    args = ["linearize", str(PAPER / "fig2.toml"), "--out", str(out), "-q"]
    assert linearize_cli([*args, "--order", "paper", "--q", PAPER_Q, "--r", "1,1,1"]) == 0
    rows, cols, K = read_matrix(out / "K.csv")
    assert rows == ["T", "Fx", "Fl"] and cols[:2] == ["e_alpha", "de_alpha"]
    for (i, j), printed in PRINTED.items():
        assert round(K[i, j], 2) == printed
    info = json.loads((out / "linearization.json").read_text())
    assert info["operating_point"] == {"alpha": 45.0, "x": 0.8, "l": 1.0, "theta1": 0, "theta2": 0}
    assert info["scenario"]["controller"]["kind"] == "rasmc"
    assert info["Q_diagonal"] == [float(v) for v in PAPER_Q.split(",")]
    _, _, A = read_matrix(out / "A.csv")
    eig = np.loadtxt(out / "eigenvalues.csv", delimiter=",", skiprows=1)
    assert A.shape == (10, 10) and eig.shape == (10, 2)
    # trajectory.csv's writer: every number in its shortest round-trip digits
    for name, matrix in (("A.csv", A), ("K.csv", K)):
        lines = (out / name).read_text().splitlines()[1:]
        cells = [c for ln in lines for c in ln.split(",")[1:]]
        for cell, value in zip(cells, matrix.ravel().tolist(), strict=True):
            assert significant_digits(cell) == significant_digits(repr(value)), (name, cell)
    assert np.allclose(np.sort(eig[:, 1]), np.sort(np.linalg.eigvals(A).imag), atol=1e-9)


def test_cli_writes_no_gain_without_weights(tmp_path, linearize_cli):
    out = tmp_path / "lin"
    assert linearize_cli(["linearize", str(PAPER / "fig2.toml"), "--out", str(out), "-q"]) == 0
    assert sorted(p.name for p in out.iterdir() if p.name != LOCK_FILE) == sorted(
        ["A.csv", "B.csv", "eigenvalues.csv", "linearization.json", COMPLETE_MARKER]
    )
    rows, cols, B = read_matrix(out / "B.csv")
    assert rows[:3] == ["alpha", "x", "l"] and cols == ["T", "Fx", "Fl"]
    # the hoist force accelerates the rope length by 1/m at the straight-down point
    lin = linearize_scenario(load(PAPER / "fig2.toml"))
    assert B[7, 2] == pytest.approx(1.0 / 1.0, rel=1e-6) and np.array_equal(B, lin.B)


@pytest.mark.parametrize(
    ("extra", "needle"),
    [
        (["--q", "1,2"], "--q: needs 10 diagonal entries"),
        (["--q", "a,b"], "--q: must be comma-separated numbers"),
        (["--at", "bogus=1"], "--at bogus: unknown key"),
        (["--at", "x"], "--at: use --at KEY=VALUE"),
        (["--set", "plant.m=-1"], "plant.m"),
        (["--order", "sideways"], "invalid choice"),
        (["--at", "theta2=5"], "theta2: must be 0"),
    ],
)
def test_cli_bad_input_is_one_line_and_exit_2(tmp_path, linearize_cli, capsys, extra, needle):
    args = ["linearize", str(PAPER / "fig2.toml"), "--out", str(tmp_path / "o"), *extra]
    try:
        rc = linearize_cli(args)
    except SystemExit as exc:  # argparse's own refusals
        rc = exc.code
    err = capsys.readouterr().err
    assert rc == 2
    assert err.count("\n") == 1 and needle in err
    assert not (tmp_path / "o" / "A.csv").exists()


def test_cli_missing_file(tmp_path, linearize_cli, capsys):
    rc = linearize_cli(["linearize", str(tmp_path / "nope.toml"), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "no such file" in err
