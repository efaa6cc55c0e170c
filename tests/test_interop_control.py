"""python-control both ways: the scenario's plant as a NonlinearIOSystem against
``simulate`` of a replay of the same commands, its linearization against
``linearize_scenario``, the rest state from ``find_eqpt``, and the ``lqr`` controller
given a gain from ``control.lqr``; bad input for both."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from jibsway.analysis.linear import linearize_scenario
from jibsway.cli import main
from jibsway.engine import simulate
from jibsway.errors import InputError
from jibsway.scenario import build, load

control = pytest.importorskip("control")

from interop_cases import FORCE_WIND, SATURATION, SCENARIO, TURBULENT_WIND, write_replay  # noqa: E402

from jibsway.interop.control import initial_state, plant_iosystem, zoh_response  # noqa: E402

PAPER = Path(__file__).resolve().parents[1] / "src" / "jibsway" / "scenarios" / "paper"


def response(sys, table: np.ndarray, x0: np.ndarray, t_end: float, **kw) -> np.ndarray:
    """The iosystem driven by the replay's zero-order hold, segment by segment, with
    scipy's DOP853 at tight tolerances; the state at each row time and at ``t_end``."""
    x = x0
    out = [x]
    for k in range(table.shape[0]):
        ta = table[k, 0]
        tb = table[k + 1, 0] if k + 1 < table.shape[0] else t_end
        res = control.input_output_response(
            sys,
            [ta, tb],
            U=np.tile(table[k, 1:], (2, 1)).T,
            X0=x,
            solve_ivp_method="DOP853",
            solve_ivp_kwargs={"rtol": 1e-11, "atol": 1e-12},
            **kw,
        )
        x = res.states[:, -1]
        out.append(x)
    return np.array(out)


@pytest.mark.parametrize(
    ("extra", "saturation", "duration"),
    [(FORCE_WIND, False, 3.0), (TURBULENT_WIND, False, 2.0), (SATURATION, True, 2.0)],
    ids=["force-wind", "turbulent-wind", "saturation"],
)
def test_iosystem_equals_simulate_of_a_replay(tmp_path, extra, saturation, duration):
    write_replay(tmp_path, duration)
    path = tmp_path / "s.toml"
    path.write_text(SCENARIO.format(duration=duration, extra=extra))
    sc = load(path)
    rk4 = simulate(sc.system, sc.options)
    ref = simulate(sc.system, replace(sc.options, method="dop853"))
    assert rk4.ok and ref.ok
    sys = plant_iosystem(sc, saturation=saturation)
    table = sc.controller.table
    states = response(sys, table, initial_state(sc), duration)
    rows = np.round(np.r_[table[:, 0], duration] / sc.options.dt).astype(int)
    # the adaptive solvers agree with each other; RK4 at 1 ms is within its own error
    assert np.max(np.abs(states - ref.x[rows])) < 1e-9
    assert np.max(np.abs(states - rk4.x[rows])) < 1e-8
    # and the effects matter at that scale: the plant without them is far off
    bare = plant_iosystem(sc, friction=False, disturbance=False, wind=False)
    assert np.max(np.abs(response(bare, table[:4], initial_state(sc), 0.2)[-1] - ref.x[200])) > 1e-4
    if saturation:  # the commands exceed the limits, so the clip is exercised
        assert np.max(np.abs(table[:, 1])) > 1.2 and np.max(np.abs(table[:, 2])) > 3.0


# --- the engine's zero-order hold through zoh_response ---

# the bounds asserted on zoh_response against an RK4 run at dt = 1 ms: RK4's own error on
# these cases, measured against DOP853, is at most 1.1e-10 on positions and angles and
# 1.9e-8 on rates; the bounds leave a factor of 50 or more for other CPUs and libraries
POSITIONS = 1e-8  # rad, m
RATES = 1e-6  # rad/s, m/s


def _differences(states: np.ndarray, x: np.ndarray) -> tuple[float, float]:
    d = np.abs(np.asarray(states).T - x)
    return float(d[:, :5].max()), float(d[:, 5:].max())


def test_zoh_response_of_the_logged_inputs_reproduces_simulate(tmp_path):
    write_replay(tmp_path, 1.0)
    path = tmp_path / "s.toml"
    path.write_text(SCENARIO.format(duration=1.0, extra=FORCE_WIND))
    sc = load(path)
    run = simulate(sc.system, sc.options)
    ref = simulate(sc.system, replace(sc.options, method="dop853"))
    assert run.ok and ref.ok
    sys = plant_iosystem(sc)
    resp = zoh_response(sys, run.t, run.u.T, initial_state(sc))
    assert resp.time.tolist() == run.t.tolist()
    assert resp.states.shape == (10, run.t.size) and resp.outputs.shape == (10, run.t.size)
    assert np.array_equal(resp.inputs, run.u.T)
    assert resp.state_labels == sys.state_labels
    # at every sample, not only the replay's rows: the engine's RK4 run within its error,
    # and the engine's adaptive reference, which holds the same way, to rounding
    pos, rate = _differences(resp.states, run.x)
    assert pos < POSITIONS and rate < RATES
    assert max(_differences(resp.states, ref.x)) < 1e-12
    # what this replaces: input_output_response interpolates between the samples, which
    # smears every jump of the replay over one step, far beyond RK4's error
    linear = control.input_output_response(
        sys, run.t, run.u.T, initial_state(sc), solve_ivp_method="DOP853",
        solve_ivp_kwargs={"rtol": 1e-10, "atol": 1e-12},
    )  # fmt: skip
    assert _differences(linear.states, run.x)[0] > 100 * POSITIONS


def test_zoh_response_reproduces_a_sampled_controllers_run():
    # a feedback controller sampled every 10 ms holds its command for ten steps: the
    # hold of the logged inputs is the run's
    sets = ["duration=1.0", "mode=sampled", "control_dt=0.01", "controller.kind=pd"]
    sc = load(PAPER / "fig2.toml", sets)
    run = simulate(sc.system, sc.options)
    assert run.ok
    changes = np.count_nonzero(np.any(np.diff(run.u, axis=0) != 0, axis=1))
    assert 90 <= changes <= 100  # once per control period
    sys = plant_iosystem(sc)
    resp = zoh_response(sys, run.t, run.u.T, initial_state(sc))
    pos, rate = _differences(resp.states, run.x)
    assert pos < POSITIONS and rate < RATES
    assert np.max(np.abs(run.x[-1, :3] - run.x[0, :3])) > 1e-3  # it moved (4.6 mrad in 1 s)
    linear = control.input_output_response(
        sys, run.t, run.u.T, initial_state(sc), solve_ivp_method="DOP853",
        solve_ivp_kwargs={"rtol": 1e-10, "atol": 1e-12},
    )  # fmt: skip
    assert _differences(linear.states, run.x)[0] > 100 * POSITIONS


def test_zoh_response_holds_sparse_rows_and_the_last_column_for_no_time():
    # the replay's own rows (every 50 ms) and the run's end, instead of every sample
    sc = build({"duration": 0.3})
    sys = plant_iosystem(sc, outputs=["x"])
    t = np.array([0.0, 0.1, 0.25, 0.3])
    u = np.array([[0.0, 0.5, -0.5, 9.0], [2.0, -1.0, 0.0, 9.0], [-9.8] * 3 + [9.0]])
    resp = zoh_response(sys, t, u, initial_state(sc))
    x = initial_state(sc)
    for k in range(3):  # each row held alone, by input_output_response with constant input
        piece = control.input_output_response(
            sys, [t[k], t[k + 1]], np.tile(u[:, k], (2, 1)).T, x, solve_ivp_method="DOP853",
            solve_ivp_kwargs={"rtol": 1e-10, "atol": 1e-12},
        )  # fmt: skip
        x = piece.states[:, -1]
        assert np.max(np.abs(resp.states[:, k + 1] - x)) < 1e-12
    assert resp.outputs.shape == (1, 4) and resp.outputs[0, -1] == resp.states[1, -1]


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"timepts": [0.0, 0.0, 0.1]}, "timepts: must be at least 2 strictly increasing"),
        ({"timepts": [0.0]}, "timepts: must be at least 2 strictly increasing"),
        ({"timepts": [0.0, math.nan]}, "timepts: must be an array of finite real numbers"),
        ({"inputs": np.zeros((3, 5))}, r"inputs: must have shape \(ninputs, N\) = \(3, 3\)"),
        ({"inputs": np.zeros((3, 3), dtype=complex)}, "inputs: must be an array of finite"),
        ({"initial_state": np.zeros(9)}, "initial_state: must have 10 entries"),
        ({"initial_state": "rest"}, "initial_state: must be an array of finite real numbers"),
    ],
)
def test_bad_zoh_response_input_is_refused(kwargs, message):
    sc = build({"duration": 0.2})
    args = {
        "timepts": [0.0, 0.1, 0.2],
        "inputs": np.zeros((3, 3)),
        "initial_state": initial_state(sc),
    }
    with pytest.raises(InputError, match=message):
        zoh_response(plant_iosystem(sc), **{**args, **kwargs})


def test_outputs_are_the_chosen_states_with_names():
    sc = build({"duration": 1.0})
    sys = plant_iosystem(sc, outputs=["theta1", "x"])
    assert sys.output_labels == ["theta1", "x"]
    assert sys.state_labels[:5] == ["alpha", "x", "l", "theta1", "theta2"]
    assert sys.input_labels == ["T", "Fx", "Fl"]
    x = initial_state(sc) + 0.01
    assert np.array_equal(sys.output(0.0, x, [0.0, 0.0, 0.0]), x[[3, 1]])


@pytest.mark.parametrize("friction", [False, True])
@pytest.mark.parametrize(
    "point", [{}, {"alpha": 30.0, "x": 0.5, "l": 1.4}], ids=["target", "elsewhere"]
)
def test_linearize_equals_linearize_scenario(friction, point):
    sc = load(PAPER / "fig2.toml")
    lin = linearize_scenario(sc, point, friction=friction)
    sys = plant_iosystem(sc, friction=friction, disturbance=False, wind=False)
    ss = control.linearize(sys, lin.x_op, lin.u_op, eps=1e-8, copy_names=True)
    # two finite-difference Jacobians (central 1e-6 against forward 1e-8) of one model
    scale = np.max(np.abs(lin.A))
    assert np.max(np.abs(ss.A - lin.A)) < 1e-7 * scale
    assert np.max(np.abs(ss.B - lin.B)) < 1e-6
    assert ss.state_labels == list(lin.state_names)
    assert ss.input_labels == ["T", "Fx", "Fl"]
    # friction's slope at standstill, f1 / epsilon = 400 N s/m on the trolley, acts on the
    # trolley's rate through the channel of Fx, and only when asked for
    slope = -400.0 if friction else 0.0
    A, B = np.asarray(ss.A), np.asarray(ss.B)
    assert np.allclose(A[5:, 6], slope * B[5:, 1], rtol=1e-5, atol=1e-6)


def test_find_eqpt_finds_the_rest_state_held_by_minus_m_g():
    sc = load(PAPER / "fig2.toml", ["plant.m=0.8"])
    sys = plant_iosystem(sc, outputs=["alpha", "x", "l"])
    # asked for: the positions (outputs), T = Fx = 0, every derivative zero except the
    # slew's and the trolley's accelerations (any slew angle and trolley position is a
    # rest state, so those two equations are the others' consequence); free: the ten
    # states and Fl, starting away from rest
    x0 = np.array([0.7, 0.9, 0.8, 0.1, -0.05, 0.01, 0.02, 0.03, 0.0, 0.0])
    kw = {"iu": [0, 1], "iy": [0, 1, 2], "idx": [0, 1, 2, 3, 4, 7, 8, 9]}
    y0 = [0.8, 0.8, 1.0]
    xeq, ueq, res = control.find_eqpt(sys, x0, [0.0, 0.0, -5.0], y0, return_result=True, **kw)
    assert res.success
    assert np.allclose(xeq[:3], y0, atol=1e-12)
    assert np.allclose(xeq[3:], 0.0, atol=1e-9)
    assert ueq[2] == pytest.approx(-0.8 * 9.8, rel=1e-10)
    assert np.max(np.abs(sys.dynamics(0.0, xeq, ueq))) < 1e-8
    # the params reach the plant: a heavier payload needs more
    _, ueq2 = control.find_eqpt(sys, x0, [0.0, 0.0, -5.0], y0, params={"m": 1.3}, **kw)
    assert ueq2[2] == pytest.approx(-1.3 * 9.8, rel=1e-10)


def test_bad_iosystem_input_is_refused():
    sc = build({"actuator": {"T_rate": 5.0}}, "r.toml")
    with pytest.raises(InputError) as err:
        plant_iosystem(sc, saturation=True)
    assert err.value.line().startswith("r.toml: actuator.T_rate: a rate limit is a state")
    plant_iosystem(sc)  # without saturation the drive is not modelled at all
    for outputs, message in (
        (["alpha", "speed"], "outputs: unknown state 'speed'"),
        (["x", "x"], "outputs: must name each state at most once"),
        ([], "outputs: must name each state at most once, and at least one"),
    ):
        with pytest.raises(InputError, match=message):
            plant_iosystem(sc, outputs=outputs)


# --- the other way: a gain from control.lqr in the lqr controller ---


def paper_lqr_gain(sc) -> np.ndarray:
    """control.lqr on the nominal model linearized at the target, paper order and Q, R."""
    lin = linearize_scenario(sc, order="paper", model="nominal")
    Q = np.diag(sc.controller.Q)
    R = np.diag(sc.controller.R)
    K, _, _ = control.lqr(lin.A, lin.B, Q, R, method="scipy")
    return np.asarray(K)


def test_lqr_with_a_gain_from_control_lqr_reproduces_the_computed_run(tmp_path):
    computed = load(PAPER / "fig2.toml", ["controller.kind=lqr", "duration=3.0"])
    K = paper_lqr_gain(computed)
    text = "[" + ", ".join("[" + ", ".join(repr(float(v)) for v in row) + "]" for row in K) + "]"
    given = load(
        PAPER / "fig2.toml", ["controller.kind=lqr", "duration=3.0", f"controller.K={text}"]
    )
    assert given.controller.gain_given and not computed.controller.gain_given
    a = simulate(computed.system, computed.options)
    b = simulate(given.system, given.options)
    assert np.array_equal(a.x, b.x) and np.array_equal(a.u, b.u)
    assert np.max(np.abs(a.x[-1, :3] - a.x[0, :3])) > 0.1  # it moved
    # controller.json says where the gain came from; the resolved scenario reruns it
    out = tmp_path / "run"
    kset = f"controller.K={text}"
    args = ["simulate", str(PAPER / "fig2.toml"), "--out", str(out), "--no-view", "-q"]
    assert (
        main([*args, "--set", "controller.kind=lqr", "--set", "duration=3.0", "--set", kset]) == 0
    )
    info = json.loads((out / "controller.json").read_text())
    assert info["K_source"] == "given"
    assert info["K"] == K.tolist()
    assert "Q" not in info and "R" not in info
    assert info["K_state_order"][:2] == ["e_alpha", "de_alpha"]
    again = load(out / "scenario.resolved.toml")
    assert np.array_equal(simulate(again.system, again.options).x, b.x)
    plain = json.loads(json.dumps(computed.controller.describe()))
    assert plain["K_source"] == "computed from Q and R"


@pytest.mark.parametrize(
    ("value", "message"),
    [
        ("[[1.0]]", "controller.K: must be 3 rows (T, Fx, Fl) of 10 finite numbers"),
        ("[" + ", ".join(["[" + ", ".join(["0.0"] * 9) + "]"] * 3) + "]",
         "controller.K: must be 3 rows (T, Fx, Fl) of 10 finite"),
        ("[" + ", ".join(["[" + ", ".join(["0.0"] * 9 + ["nan"]) + "]"] * 3) + "]",
         "controller.K[0][9]: must be a finite number, got nan"),
        ('"big"', "controller.K: must be 3 rows"),
    ],
    ids=["1x1", "3x9", "nan", "string"],
)  # fmt: skip
def test_bad_gain_is_refused_in_one_line(tmp_path, capsys, value, message):
    path = tmp_path / "k.toml"
    path.write_text(f'[controller]\nkind = "lqr"\nK = {value}\n')
    assert main(["simulate", str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"k.toml: {message}" in err, err
    assert not (tmp_path / "o").exists()


def test_gain_and_weights_together_are_refused():
    row = [0.0] * 10
    with pytest.raises(InputError, match=r"controller\.Q: cannot be set together with K"):
        build({"controller": {"kind": "lqr", "K": [row] * 3, "Q": [1.0] * 10}}, "q.toml")
    # a given gain that does not stabilize still runs: it is the user's design
    sc = build({"duration": 0.5, "controller": {"kind": "lqr", "K": [row] * 3}})
    assert simulate(sc.system, sc.options).ok
    assert math.isfinite(sc.controller.fastest_rate())


def test_the_readmes_interop_example_runs(monkeypatch):
    root = Path(__file__).resolve().parents[1]
    block = (root / "docs" / "guide" / "interop.md").read_text()
    code = block.split("```python\n", 1)[1].split("```", 1)[0]
    monkeypatch.chdir(root)
    ns: dict = {}
    exec(compile(code, "docs/guide/interop.md", "exec"), ns)
    assert np.allclose(ns["x_eq"], [0.8, 0.8, 1.0, 0, 0, 0, 0, 0, 0, 0], atol=1e-9)
    assert ns["u_eq"][2] == pytest.approx(-9.8)
    assert ns["lin"].state_labels[0] == "alpha"
