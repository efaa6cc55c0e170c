"""The baselines ``hsmc`` and ``lqi`` against plain-numpy transcriptions of their equations.

Everything expected here is written from the equations in the modules' docstrings ((H1)-(H7)
of hsmc, (L1)-(L5) of lqi), not from the kernels.  From the package only the model kernels
(``mass_matrix`` and ``bias``, tested in ``test_independent_dynamics.py``) and
``linearize`` (tested against the paper's LQR gains) are used; the controllers under test
only through ``evaluate`` and the design outputs they record (``c``, ``lam``, ``eta``,
``phi``, ``K``), and those are checked here against their own definitions: the poles the
surfaces are placed at, and the Riccati equation.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from jibsway.analysis.metrics import table2_row
from jibsway.controllers import HSMC, LQI, LQR
from jibsway.controllers.hsmc import pairing
from jibsway.engine import CraneSystem, SimulationOptions, simulate
from jibsway.errors import InputError
from jibsway.model import kernels
from jibsway.model.disturbance import Disturbance, DisturbancePart
from jibsway.model.linearize import linearize
from jibsway.model.params import PlantParams
from jibsway.scenario import build

TARGET = (math.radians(45.0), 0.8, 1.0)
CUSTOM_NOMINAL = PlantParams(m=1.3, Mt=4.1, J0=5.2, g=9.81)
RTOL = 1e-9


def random_cases(seed: int, n: int = 25) -> list[tuple[float, np.ndarray, np.ndarray]]:
    """``(t, y, ref)``: states in the working range, references near them."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        q = np.array(
            [
                rng.uniform(-1.0, 2.0),
                rng.uniform(0.2, 1.2),
                rng.uniform(0.3, 1.5),
                rng.uniform(-0.2, 0.2),
                rng.uniform(-0.2, 0.2),
            ]
        )
        qd = rng.uniform(-0.5, 0.5, 5)
        ref = np.concatenate([q[:3] + rng.uniform(-0.2, 0.2, 3), rng.uniform(-0.4, 0.4, 6)])
        out.append((rng.uniform(0.0, 20.0), np.concatenate([q, qd]), ref))
    return out


def model_terms(y: np.ndarray, nominal: PlantParams) -> dict[str, np.ndarray]:
    """``M``, ``h = C qd + G``, ``Gamma``, ``Phi`` and ``G_c`` of (12) at one state."""
    q = np.ascontiguousarray(y[:5])
    qd = np.ascontiguousarray(y[5:])
    p = nominal.to_array()
    M = np.empty((5, 5))
    h = np.empty(5)
    kernels.mass_matrix(q, p, M)
    kernels.bias(q, qd, p, h)
    gc = -nominal.m * nominal.g * math.cos(q[3]) * math.cos(q[4])
    h_prime = h - np.array([0.0, 0.0, gc, 0.0, 0.0])  # (11): G' = G - G'_c
    Minv = np.linalg.inv(M)
    return {"M": M, "h": h, "Gamma": -Minv @ h_prime, "Phi": Minv[:, :3], "Gc": gc}


# ----------------------------------------------------------------------------- HSMC


def hsmc_expected(ctrl: HSMC, y: np.ndarray, ref: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(H1)-(H5), (H7) with numpy: the input and the second-layer surfaces."""
    nom = ctrl.nominal
    mt = model_terms(y, nom)
    q_r = np.concatenate([ref[0:3], np.zeros(2)])
    qd_r = np.concatenate([ref[3:6], np.zeros(2)])
    qdd_r = np.concatenate([ref[6:9], np.zeros(2)])
    e = y[:5] - q_r
    ed = y[5:] - qd_r
    if ctrl.swing_reference == "tilt":  # (H7)
        e[3:] = (mt["h"][3:] + mt["M"][3:, :3] @ ref[6:9]) / (nom.m * nom.g * y[2])
    c = np.array(ctrl.c)
    s = ed + c * e  # (H1)
    W = np.zeros((3, 5))  # (H2): slew with theta2, trolley with theta1, hoist alone
    W[0, 0], W[0, 4] = ctrl.lam[0], 1.0
    W[1, 1], W[1, 3] = ctrl.lam[1], 1.0
    W[2, 2] = 1.0
    S = W @ s
    kappa, eta, phi = (np.array(v) for v in (ctrl.kappa, ctrl.eta, ctrl.phi))
    rhs = -W @ (mt["Gamma"] - qdd_r + c * ed) - kappa * S - eta * np.tanh(S / phi)  # (H4)
    u = np.linalg.solve(W @ mt["Phi"], rhs)  # (H5)
    u[2] += mt["Gc"]
    return u, S


@pytest.mark.parametrize("swing_reference", ["tilt", "zero"])
@pytest.mark.parametrize("which", ["default", "custom"])
def test_hsmc_kernel_matches_its_equations(which, swing_reference):
    if which == "default":
        ctrl = HSMC(swing_reference=swing_reference)
    else:
        ctrl = HSMC(
            nominal=CUSTOM_NOMINAL,
            omega=(1.1, 1.7),
            c_l=3.3,
            kappa=(2.0, 7.0, 4.0),
            friction_bound=(1.5, 5.0, 2.5),
            boundary_rate=60.0,
            swing_reference=swing_reference,
            operating_point=(0.3, 0.9, 1.2),
        )
    assert ctrl.state_names == ()
    for n, (t, y, ref) in enumerate(random_cases(11 if which == "default" else 12)):
        out = ctrl.evaluate(t, y, ref, np.zeros(0))
        u, S = hsmc_expected(ctrl, y, ref)
        np.testing.assert_allclose(out.u, u, rtol=1e-8, atol=1e-9 * np.max(np.abs(u)), err_msg=n)
        np.testing.assert_allclose(out.signals, S, rtol=1e-9, atol=1e-12, err_msg=n)


def sliding_poles(a1: float, b1: float, w2: float, b2: float, cq: float, cth: float, lam: float):
    """Eigenvalues of the linearized pair under (H5) with kappa = 0: the motion on S = 0
    (three poles) and a zero (S itself is then constant)."""
    D = lam * b1 + b2
    Srow = np.array([lam * cq, lam, cth, 1.0])  # S = lam (cq e + ed) + cth th + thd
    # (H5) with kappa = eta = 0: S_dot = 0 -> u = -(lam cq ed + (lam a1 - w2) th + cth thd) / D
    urow = -np.array([0.0, lam * cq, lam * a1 - w2, cth]) / D
    A = np.array([[0, 1, 0, 0], [0, 0, a1, 0], [0, 0, 0, 1], [0, 0, -w2, 0]], dtype=float)
    A += np.outer([0.0, b1, 0.0, b2], urow)
    assert np.allclose(Srow @ A, 0.0, atol=1e-9)  # S is invariant: S_dot = 0
    return np.linalg.eigvals(A)


def pair_terms(nominal: PlantParams, l: float, x: float = 0.8) -> dict[int, tuple]:
    lin = linearize(np.array([TARGET[0], x, l, 0.0, 0.0]), nominal)
    A, B = lin.A, lin.B
    # slew (0) with theta2 (4), trolley (1) with theta1 (3)
    return {
        0: (A[5, 4], B[5, 0], -A[9, 4], B[9, 0]),
        1: (A[6, 3], B[6, 1], -A[8, 3], B[8, 1]),
    }


def test_hsmc_pairs_each_axis_with_the_swing_it_excites():
    lin = linearize(np.array([*TARGET, 0.0, 0.0]))
    assert pairing(lin.B) == {0: 4, 1: 3}
    # the input matrix itself: T moves theta2 only, Fx theta1 only, Fl neither
    assert abs(lin.B[9, 0]) > 0.05 and lin.B[8, 0] == pytest.approx(0.0, abs=1e-9)
    assert abs(lin.B[8, 1]) > 0.05 and lin.B[9, 1] == pytest.approx(0.0, abs=1e-9)
    assert np.allclose(lin.B[8:10, 2], 0.0, atol=1e-9)


@pytest.mark.parametrize("omega", [None, (1.2, 1.5)])
def test_hsmc_surfaces_place_the_sliding_motion_where_h6_says(omega):
    ctrl = HSMC() if omega is None else HSMC(omega=omega)
    terms = pair_terms(PlantParams(), TARGET[2])
    for axis, th in ((0, 4), (1, 3)):
        w = ctrl.omega[axis]
        expected = np.sort_complex(
            np.array([-w, w * (-1 + 1j) / math.sqrt(2), w * (-1 - 1j) / math.sqrt(2), 0.0])
        )
        got = sliding_poles(*terms[axis], ctrl.c[axis], ctrl.c[th], ctrl.lam[axis])
        np.testing.assert_allclose(np.sort_complex(got), expected, atol=1e-6)
        assert ctrl.lam[axis] < 0.0  # the robust regime


def test_hsmc_default_bandwidth_is_90_percent_of_the_bound():
    ctrl = HSMC()
    for w in ctrl.omega:  # p1 = (1 + sqrt 2) omega^2 = 0.9 g / l at l = 1 m
        assert (1 + math.sqrt(2)) * w * w == pytest.approx(0.9 * 9.8 / 1.0, rel=1e-6)


def test_hsmc_sliding_motion_stays_stable_at_every_rope_length():
    """lam < 0 and c_th > c_q: the surfaces placed at 1 m keep the motion on S = 0 stable
    for ropes from 0.2 m to 3 m (the argument of (H6))."""
    ctrl = HSMC()
    for l in (0.2, 0.5, 1.0, 2.0, 3.0):
        terms = pair_terms(PlantParams(), l)
        for axis, th in ((0, 4), (1, 3)):
            poles = sliding_poles(*terms[axis], ctrl.c[axis], ctrl.c[th], ctrl.lam[axis])
            poles = poles[np.abs(poles) > 1e-7]  # the invariant S
            assert np.all(poles.real < 0), (l, axis, poles)


def test_hsmc_switching_gain_dominates_the_friction_bound():
    ctrl = HSMC(friction_bound=(2.0, 5.0, 1.0))
    lin = linearize(np.array([*TARGET, 0.0, 0.0]))
    WPhi_diag = (
        ctrl.lam[0] * lin.B[5, 0] + lin.B[9, 0],
        ctrl.lam[1] * lin.B[6, 1] + lin.B[8, 1],
        lin.B[7, 2],
    )
    for j in range(3):
        assert ctrl.eta[j] == pytest.approx(abs(WPhi_diag[j]) * ctrl.friction_bound[j], rel=1e-9)
        # the boundary layer's linear rate is boundary_rate
        assert ctrl.kappa[j] + ctrl.eta[j] / ctrl.phi[j] == pytest.approx(ctrl.boundary_rate)


# ------------------------------------------------------------------------------- LQI


def lqi_gain(nominal: PlantParams, Q: tuple, R: tuple, op: tuple) -> np.ndarray:
    """(L2)-(L3) written here: the augmented model and its Riccati solution."""
    scipy_linalg = pytest.importorskip("scipy.linalg")
    lin = linearize(np.array([*op, 0.0, 0.0]), nominal)
    order = [0, 5, 1, 6, 2, 7, 3, 8, 4, 9]  # [q, qd] -> [e_a, de_a, e_x, de_x, ...]
    A = lin.A[np.ix_(order, order)]
    B = lin.B[order]
    A_aug = np.zeros((13, 13))
    A_aug[:10, :10] = A
    A_aug[10, 0] = A_aug[11, 2] = A_aug[12, 4] = 1.0  # (L1) z_dot = [e_a, e_x, e_l]
    B_aug = np.vstack([B, np.zeros((3, 3))])
    P = scipy_linalg.solve_continuous_are(A_aug, B_aug, np.diag(Q), np.diag(R))
    return np.linalg.solve(np.diag(R), B_aug.T @ P)


def quasi_static_input(nominal: PlantParams, op: tuple) -> np.ndarray:
    """``U_ff``: the input that accelerates the linearized crane at r_ddot with the swing at
    its steady tilt, from the swing rows ``0 = A_th,th th + B_th u``."""
    lin = linearize(np.array([*op, 0.0, 0.0]), nominal)
    A, B = lin.A, lin.B
    out = np.zeros((3, 3))
    for j in range(3):
        r_ddot = np.eye(3)[j]
        # unknowns [u (3), th1, th2]
        lhs = np.vstack([np.hstack([B[5:8], A[5:8, 3:5]]), np.hstack([B[8:10], A[8:10, 3:5]])])
        out[:, j] = np.linalg.solve(lhs, np.concatenate([r_ddot, [0.0, 0.0]]))[:3]
    return out


def test_lqi_gain_is_the_lqr_of_the_integral_augmented_model():
    for nominal, op in ((PlantParams(), TARGET), (CUSTOM_NOMINAL, (0.2, 0.6, 1.3))):
        ctrl = LQI(nominal=nominal, operating_point=op)
        np.testing.assert_allclose(
            ctrl.K, lqi_gain(nominal, ctrl.Q, ctrl.R, op), rtol=1e-7, atol=1e-7
        )


def test_lqi_defaults_are_brysons_rule():
    ctrl = LQI()
    deg = math.pi / 180
    largest = [deg, 10 * deg, 0.01, 0.1, 0.01, 0.1, deg, 10 * deg, deg, 10 * deg]
    largest += [0.5 * deg, 0.005, 0.005]
    np.testing.assert_allclose(ctrl.Q, [1 / v**2 for v in largest], rtol=1e-12)
    np.testing.assert_allclose(ctrl.R, [1 / 25.0, 1 / 100.0, 1 / 100.0], rtol=1e-12)
    # the trolley's feedforward is (Mt + m): the crane and its trailing payload
    assert quasi_static_input(PlantParams(), TARGET)[1, 1] == pytest.approx(4.6, rel=1e-6)


@pytest.mark.parametrize("which", ["default", "custom"])
def test_lqi_kernel_matches_l4_and_l5(which):
    if which == "default":
        ctrl = LQI()
        nominal, op = PlantParams(), TARGET
    else:
        nominal, op = CUSTOM_NOMINAL, (0.2, 0.6, 1.3)
        ctrl = LQI(nominal=nominal, operating_point=op, u_max=(2.0, 3.0, 15.0))
    U_ff = quasi_static_input(nominal, op)
    u_op = np.array([0.0, 0.0, -nominal.m * nominal.g])
    rng = np.random.default_rng(31)
    clamped = 0
    for n, (t, y, ref) in enumerate(random_cases(21)):
        z = rng.uniform(-0.05, 0.05, 3)
        out = ctrl.evaluate(t, y, ref, z)
        e = y[:5] - np.concatenate([ref[:3], np.zeros(2)])
        ed = y[5:] - np.concatenate([ref[3:6], np.zeros(2)])
        x = np.ravel(np.column_stack([e, ed]))  # the paper's interleaved order
        u = u_op + U_ff @ ref[6:9] - ctrl.K @ np.concatenate([x, z])  # (L4)
        scale = float(np.max(np.abs(ctrl.K) @ np.abs(np.concatenate([x, z])))) + 10.0
        np.testing.assert_allclose(out.u, u, rtol=1e-9, atol=1e-9 * scale, err_msg=n)
        zdot = e[:3].copy()  # (L1), with (L5)
        for i in range(3):
            if abs(u[i]) >= ctrl.u_max[i] and e[i] * u[i] < 0:
                zdot[i] = 0.0
                clamped += 1
        np.testing.assert_array_equal(out.state_dot, zdot)
        np.testing.assert_array_equal(out.signals, z)
    if which == "custom":
        assert clamped > 0  # the cases exercise the anti-windup


def constant_load_system(ctrl, load_x: float, load_alpha: float) -> CraneSystem:
    """fig2's task without friction, with constant loads on trolley and slew from t = 0."""
    parts = (
        DisturbancePart(dof="x", kind="constant", value=load_x),
        DisturbancePart(dof="alpha", kind="constant", value=load_alpha),
    )
    # the loads switched on at t = 0 throw the payload (the rope dips below zero tension at
    # 0.7 s, the swing passes 30 deg at 1.1 s): warnings, as the rest state is what this shows
    events = {"slack_rope": "warn", "swing": "warn"}
    base = build({"friction": {"enabled": False}, "events": events}).system
    return replace(base, controller=ctrl, disturbance=Disturbance(parts=parts))


def test_lqi_integral_removes_the_constant_load_error_plain_lqr_leaves():
    """A constant load (what friction is to a slow move, without its standstill decay)
    leaves a proportional law at ``e = load / k``; the integral takes the error to zero."""
    lqi = LQI()
    lqr = LQR(Q=lqi.Q[:10], R=lqi.R, gravity_feedforward=True)  # the same design, no integral
    opts = SimulationOptions(duration=30.0)
    res = {}
    for name, ctrl in (("lqi", lqi), ("lqr", lqr)):
        system = constant_load_system(ctrl, load_x=-2.0, load_alpha=0.8)
        r = simulate(system, opts)
        assert r.ok, r.message
        res[name] = table2_row(r, system.reference)
    # plain LQR: the static balance of its own gain, e = load / k at rest (10 % for the
    # swing's share of the balance)
    k_x, k_alpha = lqr.K[1, 2], lqr.K[0, 0]
    assert res["lqr"]["e_s_x_m"] == pytest.approx(2.0 / k_x, rel=0.1)
    assert res["lqr"]["e_s_alpha_deg"] == pytest.approx(math.degrees(0.8 / k_alpha), rel=0.1)
    assert res["lqi"]["e_s_x_m"] < 1e-4 * res["lqr"]["e_s_x_m"]
    assert res["lqi"]["e_s_alpha_deg"] < 1e-4 * res["lqr"]["e_s_alpha_deg"]


def test_lqi_anti_windup_keeps_the_integral_bounded_under_saturation():
    """With the drives saturated below what the move needs, the integrals of an LQI told
    the limits stay far below those of one that is not, and it overshoots less."""
    doc = {
        "friction": {"enabled": True},
        "actuator": {"T_max": 2.5, "Fx_max": 4.5, "Fl_max": 11.0},
    }
    out = {}
    for name, u_max in (("told", [2.5, 4.5, 11.0]), ("not told", [math.inf] * 3)):
        sc = build({**doc, "controller": {"kind": "lqi", "u_max": u_max}})
        r = simulate(sc.system, sc.options)
        assert r.ok, r.message
        out[name] = (np.max(np.abs(r.z), axis=0), table2_row(r, sc.system.reference))
    assert out["told"][0][1] < 0.5 * out["not told"][0][1]  # the trolley's integral
    assert out["told"][1]["overshoot_x_m"] < out["not told"][1]["overshoot_x_m"]


# ------------------------------------------------------------------------ bad input


def test_baseline_bad_keys_are_refused_in_one_line():
    cases = [
        ({"kind": "hsmc", "omega": [1.0]}, "controller.omega: must have 2 entries"),
        ({"kind": "hsmc", "c": [1, 2, 3, 4, 5]}, "controller.c: is computed from omega"),
        ({"kind": "hsmc", "swing_reference": "up"}, "controller.swing_reference: must be one"),
        ({"kind": "hsmc", "boundary_rate": 2.0}, "controller.boundary_rate: must be > every"),
        ({"kind": "hsmc", "gain": 1}, 'controller.gain: unknown key for kind "hsmc"'),
        ({"kind": "lqi", "Q": [1, 2]}, "controller.Q: must have 13 entries"),
        ({"kind": "lqi", "u_max": [1, 0, 1]}, "controller.u_max[1]: must be > 0"),
        ({"kind": "lqi", "K": [[1]]}, "controller.K: is computed from Q, R"),
        ({"kind": "lqi", "integral": True}, 'controller.integral: unknown key for kind "lqi"'),
    ]
    for table, message in cases:
        with pytest.raises(InputError) as err:
            build({"controller": table}, "b.toml")
        assert err.value.line().startswith("b.toml: "), err.value.line()
        assert message in err.value.line(), err.value.line()


# --------------------------------------------------------------- the paper's figures


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["hsmc", "lqi"])
@pytest.mark.parametrize("fig", ["fig2", "fig6", "fig7"])
def test_baseline_completes_the_papers_figures(kind, fig):
    from jibsway.reproduce import scenario_dir
    from jibsway.scenario import load

    sc = load(scenario_dir() / f"{fig}.toml", [f'controller.kind="{kind}"'])
    r = simulate(sc.system, sc.options)
    assert r.status.value == "completed", r.message
    m = table2_row(r, sc.system.reference)
    if fig != "fig6":  # fig6's lasting side load on theta2 is a different story (README)
        # the positioning task is done: the target accuracy (0.02 deg, 0.002 m), in 6 s
        assert m["e_s_alpha_deg"] < 0.02 and m["e_s_x_m"] < 0.002
        assert max(m["t_r_alpha"], m["t_r_x"]) < 6.0
        assert max(m["theta1m_deg"], m["theta2m_deg"]) < 2.0
