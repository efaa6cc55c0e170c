"""``mpc``: its QP against independent solutions, its bounds, its failures and bad input.

The expected values are computed here from the equations (M1)-(M7) of the module's
docstring in other coordinates (absolute deviations from the target, a condensed QP in the
inputs alone, the discretization by ``scipy.linalg.expm`` written here) and solved by other
means (the discrete Riccati gain; SLSQP).  From the package only ``linearize`` (the model)
and the controller's stepper are used.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from jibsway.analysis.metrics import table2_row
from jibsway.cli import main
from jibsway.controllers import MPC, HostRun
from jibsway.engine import SimulationOptions, Status, simulate
from jibsway.engine.system import paper_reference
from jibsway.errors import InputError
from jibsway.model.linearize import linearize
from jibsway.model.params import PlantParams
from jibsway.model.reference import AxisReference, Reference
from jibsway.scenario import build

pytest.importorskip("clarabel")
scipy_linalg = pytest.importorskip("scipy.linalg")
scipy_optimize = pytest.importorskip("scipy.optimize")

TARGET = np.array([math.radians(45.0), 0.8, 1.0])
ORDER = [0, 5, 1, 6, 2, 7, 3, 8, 4, 9]  # [q, qd] -> [e_a, de_a, e_x, de_x, ..., dth2]


def model_at(q: np.ndarray, Ts: float, nominal: PlantParams) -> tuple[np.ndarray, np.ndarray]:
    """ZOH discretization of the linearization at rest at ``q = (alpha, x, l)``, written here:
    ``x_{k+1} = Ad x_k + Bd u_k`` in the interleaved order."""
    lin = linearize(np.array([*q, 0.0, 0.0]), nominal)
    A = lin.A[np.ix_(ORDER, ORDER)]
    B = lin.B[ORDER]
    M = np.zeros((13, 13))
    M[:10, :10] = A * Ts
    M[:10, 10:] = B * Ts
    E = scipy_linalg.expm(M)
    return E[:10, :10], E[:10, 10:]


def augmented(Ad: np.ndarray, Bd: np.ndarray, Ts: float) -> tuple[np.ndarray, np.ndarray]:
    """With the integrals ``z_{k+1} = z_k + Ts [e_a, e_x, e_l]_k``."""
    A = np.eye(13)
    A[:10, :10] = Ad
    A[10, 0] = A[11, 2] = A[12, 4] = Ts
    return A, np.vstack([Bd, np.zeros((3, 3))])


def state_of(y: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """The error ``[x - xr]`` in the interleaved order, from ``y`` and ``ref`` at one time."""
    e = y - np.concatenate([ref[0:3], [0.0, 0.0], ref[3:6], [0.0, 0.0]])
    return e[ORDER]


def at_rest_reference() -> Reference:
    return Reference(
        alpha=AxisReference(float(TARGET[0])),
        x=AxisReference(float(TARGET[1])),
        l=AxisReference(float(TARGET[2])),
    )


def one_step(ctrl: MPC, reference: Reference, t: float, y: np.ndarray):
    stepper = ctrl.stepper()
    stepper.reset(HostRun(dt=1e-3, period=ctrl.period, duration=15.0, reference=reference))
    ref = reference.evaluate(t)[0]
    return stepper.step(t, y, ref), stepper


@pytest.mark.parametrize("model", ["target", "reference"])
def test_unconstrained_first_move_is_the_discrete_lqr_gain(model):
    """(M6): with no bound active and a model that does not change, the first move of the
    QP is the infinite-horizon discrete LQR of the augmented model."""
    ctrl = MPC(model=model, horizon=15)
    rng = np.random.default_rng(3)
    Ad, Bd = model_at(TARGET, ctrl.period, PlantParams())
    A, B = augmented(Ad, Bd, ctrl.period)
    Q, R = np.diag(ctrl.Q), np.diag(ctrl.R)
    P = scipy_linalg.solve_discrete_are(A, B, Q, R)
    K = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
    for _ in range(5):
        q = np.concatenate([TARGET + rng.uniform(-1e-4, 1e-4, 3), rng.uniform(-1e-4, 1e-4, 2)])
        y = np.concatenate([q, rng.uniform(-1e-4, 1e-4, 5)])
        u, stepper = one_step(ctrl, at_rest_reference(), 0.0, y)
        xi = np.concatenate([state_of(y, np.concatenate([TARGET, np.zeros(6)])), np.zeros(3)])
        expected = np.array([0.0, 0.0, -9.8]) - K @ xi
        assert np.all(np.abs(expected - [0, 0, -9.8]) < 1.0)  # far from every bound
        np.testing.assert_allclose(u, expected, rtol=0, atol=1e-6)
        assert stepper.signals()[2] == pytest.approx(0.0, abs=1e-9)  # no slack


def condensed_solution(ctrl: MPC, reference: Reference, t0: float, y: np.ndarray) -> np.ndarray:
    """(M1)-(M5) as a dense QP in ``w = [v_0 .. v_{N-1}, s_1 .. s_N]`` (inputs as deviations
    from the holding input, states as deviations from the target), solved by SLSQP."""
    N, Ts = ctrl.horizon, ctrl.period
    nominal = ctrl.nominal
    times = t0 + Ts * np.arange(N + 1)
    refs = reference.evaluate(times)
    xr = np.zeros((N + 1, 10))  # the reference state, deviation from the target
    xr[:, [0, 2, 4]] = refs[:, 0:3] - TARGET
    xr[:, [1, 3, 5]] = refs[:, 3:6]
    models = [model_at(refs[k, 0:3], Ts, nominal) for k in range(N)]
    v_ff = np.array(
        [
            np.linalg.solve(models[k][1][[1, 3, 5]], (xr[k + 1] - models[k][0] @ xr[k])[[1, 3, 5]])
            for k in range(N)
        ]
    )
    Q, R = np.diag(ctrl.Q), np.diag(ctrl.R)
    A_N, B_N = augmented(*model_at(TARGET, Ts, nominal), Ts)  # (M6): the target's
    P_N = scipy_linalg.solve_discrete_are(A_N, B_N, Q, R)
    x0 = np.concatenate([y[:3] - TARGET, y[3:5], y[5:]])[ORDER]
    nv, ns = 3 * N, 2 * N
    th_max = ctrl.theta_max
    rho1, rho2 = ctrl.swing_penalty / th_max, ctrl.swing_penalty / th_max**2

    def rollout(v: np.ndarray) -> list[np.ndarray]:
        """The predicted [x - xr; z] at k = 0..N for the inputs v (N, 3)."""
        x, z = x0.copy(), np.zeros(3)
        out = []
        for k in range(N + 1):
            err = x - xr[k]
            out.append(np.concatenate([err, z]))
            if k < N:
                z = z + Ts * err[[0, 2, 4]]
                x = models[k][0] @ x + models[k][1] @ v[k]
        return out

    # the prediction is affine in v: build it from unit responses
    base = np.array(rollout(np.zeros((N, 3))))
    G = np.zeros((N + 1, 13, nv))
    for j in range(nv):
        e = np.zeros(nv)
        e[j] = 1.0
        G[:, :, j] = np.array(rollout(e.reshape(N, 3))) - base
    H = np.zeros((nv + ns, nv + ns))
    f = np.zeros(nv + ns)
    for k in range(N + 1):
        W = P_N if k == N else Q
        H[:nv, :nv] += 2 * G[k].T @ W @ G[k]
        f[:nv] += 2 * G[k].T @ W @ base[k]
    for k in range(N):
        sl = slice(3 * k, 3 * k + 3)
        H[sl, sl] += 2 * R
        f[sl] -= 2 * R @ v_ff[k]
    H[nv:, nv:] = 2 * rho2 * np.eye(ns)
    f[nv:] = rho1
    # |theta_i,k| <= theta_max + s_i,k for k = 1..N: rows of G for th1 (6) and th2 (8)
    rows, rhs = [], []
    for k in range(1, N + 1):
        for j, th in enumerate((6, 8)):
            s = np.zeros(ns)
            s[2 * (k - 1) + j] = 1.0
            for sign in (1.0, -1.0):  # sign th - s <= theta_max
                rows.append(np.concatenate([sign * G[k, th], -s]))
                rhs.append(th_max - sign * base[k, th])
    Gi, hi = np.array(rows), np.array(rhs)
    u_op = np.array([0.0, 0.0, -nominal.m * nominal.g])
    lo = np.tile(-np.array(ctrl.u_max) - u_op, N)
    up = np.tile(np.array(ctrl.u_max) - u_op, N)
    # scaled to unit weights (v by sqrt(R), s by theta_max), as one would for any solver
    scale = np.concatenate([np.tile(1.0 / np.sqrt(np.diag(R)), N), np.full(ns, th_max)])
    Hs, fs, Gs = H * np.outer(scale, scale), f * scale, Gi * scale
    lows = np.concatenate([lo, np.zeros(ns)]) / scale
    ups = np.concatenate([up, np.full(ns, np.inf)]) / scale
    res = scipy_optimize.minimize(
        lambda w: 0.5 * w @ Hs @ w + fs @ w,
        np.concatenate([np.clip(v_ff.ravel(), lo, up), np.zeros(ns)]) / scale,
        jac=lambda w: Hs @ w + fs,
        hess=lambda w: Hs,
        method="trust-constr",
        bounds=scipy_optimize.Bounds(lows, ups),
        constraints=[scipy_optimize.LinearConstraint(Gs, -np.inf, hi)],
        options={"gtol": 1e-12, "xtol": 1e-14, "maxiter": 5000},
    )
    assert res.status in (1, 2), res.message
    res.x = res.x * scale
    return u_op + res.x[:3]


def test_constrained_first_move_equals_an_independent_solve_and_respects_its_bounds():
    """A moving reference (the fig2 move at t = 1 s), a model linearized along it, a trolley
    error the input bound cannot correct at once and a swing past a tight bound."""
    ctrl = MPC(horizon=6, u_max=(5.0, 8.0, 20.0), theta_max=math.radians(0.5))
    reference = paper_reference()
    t0 = 1.0
    ref = reference.evaluate(t0)[0]
    y = np.concatenate([ref[0:3], [math.radians(0.8), 0.0], ref[3:6], [0.0, 0.0]])
    y[1] -= 0.05  # 5 cm behind the reference
    u, stepper = one_step(ctrl, reference, t0, y)
    expected = condensed_solution(ctrl, reference, t0, y)
    np.testing.assert_allclose(u, expected, rtol=0, atol=1e-6)
    assert u[1] == pytest.approx(8.0, abs=1e-6)  # the trolley's bound is active
    assert np.all(np.abs(u) <= np.array(ctrl.u_max))
    assert stepper.signals()[2] > 0.0  # the swing bound could not be met: its slack is used


@pytest.mark.slow
def test_mpc_completes_the_papers_figures_within_its_bounds():
    from jibsway.reproduce import scenario_dir
    from jibsway.scenario import load

    for fig in ("fig2", "fig6", "fig7"):
        sc = load(scenario_dir() / f"{fig}.toml", ['controller.kind="mpc"'])
        r = simulate(sc.system, sc.options)
        assert r.status is Status.COMPLETED, (fig, r.message)
        ctrl = sc.system.controller
        assert np.all(np.abs(r.u) <= np.array(ctrl.u_max) + 1e-9), fig  # hard input bounds
        m = table2_row(r, sc.system.reference)
        if fig == "fig2":
            assert max(m["theta1m_deg"], m["theta2m_deg"]) <= math.degrees(ctrl.theta_max)
            assert m["e_s_alpha_deg"] < 0.02 and m["e_s_x_m"] < 0.002 and m["e_s_l_m"] < 0.002
            assert max(m["t_r_alpha"], m["t_r_x"], m["t_r_l"]) < 6.0
        assert r.host["qp_solves"] == 376


def test_a_failing_solve_stops_the_run_with_the_time():
    sc = build({"duration": 1.0, "controller": {"kind": "mpc", "max_iter": 2}})
    r = simulate(sc.system, sc.options)
    assert r.status is Status.CONTROLLER_FAILED
    assert r.message.startswith("stopped at t = 0.0000 s: controller 'mpc' failed: ")
    assert "the QP solve ended 'MaxIterations' after 2 iterations" in r.message


BAD = [
    ({"horizon": 0}, "controller.horizon: must be an integer >= 1, got 0"),
    ({"horizon": 2.5}, "controller.horizon: must be an integer"),
    ({"period": 0.0015}, "controller.period: must be a whole multiple of dt (0.001 s)"),
    ({"period": 2.0}, "controller.period: must be <= duration (1 s)"),
    ({"period": -0.04}, "controller.period: must be > 0"),
    ({"u_max": [5.0, 10.0, 9.0]}, "controller.u_max[2]: must exceed the holding input"),
    ({"u_max": [0.0, 10.0, 20.0]}, "controller.u_max[0]: must be > 0"),
    ({"theta_max": 0.0}, "controller.theta_max: must be > 0"),
    ({"theta_max": 2.0}, "controller.theta_max: must be < pi/2"),
    ({"model": "moving"}, 'controller.model: must be one of "reference", "target"'),
    ({"Q": [1.0]}, "controller.Q: must have 13 entries"),
    ({"solver": "osqp"}, 'controller.solver: unknown key for kind "mpc"'),
]


@pytest.mark.parametrize(("keys", "message"), BAD, ids=[next(iter(k)) for k, _ in BAD])
def test_mpc_settings_that_cannot_work_are_refused_before_anything_runs(keys, message):
    with pytest.raises(InputError) as err:
        build({"duration": 1.0, "controller": {"kind": "mpc", **keys}}, "m.toml")
    assert err.value.line().startswith("m.toml: " + message.split(":")[0]), err.value.line()
    assert message in err.value.line()


def test_cli_refuses_a_bad_mpc_in_one_line_and_touches_nothing(tmp_path, capsys):
    src = tmp_path / "m.toml"
    src.write_text('duration = 1.0\n[controller]\nkind = "mpc"\nhorizon = 0\n')
    out = tmp_path / "out"
    assert main(["simulate", str(src), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "m.toml: controller.horizon: must be an integer >= 1" in err[0]
    assert not out.exists()
    assert main(["simulate", str(src), "--out", str(out), "--set", "controller.horizon=5",
                 "--set", "controller.period=0.0025", "-q"]) == 2  # fmt: skip
    assert "controller.period: must be a whole multiple of dt" in capsys.readouterr().err


def test_the_period_check_holds_for_the_api_too():
    sc = build({"duration": 1.0})
    with pytest.raises(InputError, match=r"controller\.period: must be <= duration"):
        simulate(replace(sc.system, controller=MPC(period=0.5)), SimulationOptions(duration=0.2))


def test_mpc_runs_are_reproducible_bit_for_bit():
    sc = build({"duration": 0.6, "controller": {"kind": "mpc"}})
    a = simulate(sc.system, sc.options)
    b = simulate(sc.system, sc.options)
    assert a.ok
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.signals, b.signals)


def test_mpc_describes_its_period_and_its_unconstrained_gain():
    d = MPC().describe()
    assert d["control_period_s"] == 0.04 and d["horizon_s"] == pytest.approx(1.0)
    assert d["solver"] == "clarabel" and len(d["unconstrained_gain_at_target"]) == 3
