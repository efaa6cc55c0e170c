"""The controller kernels against a plain-numpy transcription of the paper's equations.

Everything expected below is written here from the paper (Sections 4.1 and 5), not from
the package's kernels.  From the package only the model kernels ``mass_matrix`` and
``bias`` (tested in ``test_independent_dynamics.py``) and ``gravity`` (a sanity check)
are used, and the controllers under test only through ``evaluate``, ``init``,
``state_names``, ``K`` and their default gains (checked against the printed ones).

* (11)-(12): ``Gamma = -M^-1 (C qd + G')``, ``Phi = M^-1[:, :3]``, where ``G'`` is ``G``
  without its hoist component ``G'_c = [0, 0, -m g C1 C2, 0, 0]`` (the sign of (12)'s
  ``G_c`` is a typo, PAPER-NOTES.md).
* RASMC: surface (15), gain law (26) (``a_i = Gamma_i`` and ``r_ddot_i = 0`` on the swing
  DOF), control law (28) (``law="reduced"``; with ``switching="sign"`` it is (27)) or the
  un-reduced (24)-(25) (``law="full"``), friction estimate (22)-(23), adaptation laws
  (29)-(32), with (31) integrated as an update law ``D_hat_dot = Pi_d^-1 (M^-1)^T S``.
* SMC (47), LQR (48)-(50) (and the printed gains), ASRC (51)-(53).

Tolerances: the expected values are computed with ``numpy.linalg.inv``/``solve`` instead
of the package's block elimination and Cholesky solve, so they agree to rounding only.
``u`` is checked to ``rtol = 1e-9`` plus an absolute floor of ``1e-9`` times the largest
term that enters the quantity (a component that happens to be near zero is a difference
of terms of the size ``mu S`` and carries their rounding error, not its own); state
derivatives to ``rtol = 1e-9``, ``atol = 1e-12``.  The observed agreement is ~1e-13
relative, so these tolerances leave room for a different but valid order of operations
and nothing more.  The LQR gain from this file's own Riccati solution is compared to
``rtol = 1e-7`` (two different CARE solvers).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from jibsway.controllers import ASRC, LQR, RASMC, SMC
from jibsway.model import kernels
from jibsway.model.params import PlantParams

N_CASES = 30
RTOL = 1e-9
ATOL_REL = 1e-9  # absolute floor, relative to the largest term entering the quantity

Array = np.ndarray

# --------------------------------------------------------------------- the paper's gains

# (46)
PAPER_RASMC = {
    "k": (0.19, 0.1, 5.5, 7.8, 7.8),
    "mu": (280.0,) * 5,
    "gamma": (80.0,) * 5,
    "phi1": (0.01, 0.01, 0.3),
    "phi2": (0.1, 0.1, 0.5),
    "phid": (0.5, 0.5, 0.5, 0.0005, 0.0005),
    "epsilon": 0.5,
}
# (47); I and H are not restated for the SMC, the package uses (46)'s mu and gamma
PAPER_SMC = {"zeta": (0.8, 0.8, 0.9, 2.5, 2.9), "mu": (280.0,) * 5, "gamma": (80.0,) * 5}
# after (53)
PAPER_ASRC = {
    "kp": (6.0, 6.0, 12.0),
    "kd": (15.0, 15.0, 18.0),
    "k_swing": (200.0, 200.0, 200.0),
    "Gamma_alpha": (5.0, 5.0),
    "Gamma_x": (2.0, 2.0),
    "Gamma_l": 1.5,
}
PAPER_TARGET = (math.radians(45.0), 0.8, 1.0)  # Section 5.1
# (48)-(50): (row, column of the state [e_a, de_a, e_x, de_x, e_l, de_l, th1, dth1, th2,
# dth2]) -> printed gain
PAPER_LQR_GAINS = {
    (0, 0): 31.62,  # k11 e_alpha
    (0, 1): 24.89,  # k12 de_alpha
    (0, 8): -0.41,  # k13 theta2
    (0, 9): 0.92,  # k14 dtheta2
    (1, 2): 31.62,  # k21 e_x
    (1, 3): 16.83,  # k22 de_x
    (1, 6): 1.33,  # k23 theta1
    (1, 7): 2.00,  # k24 dtheta1
    (2, 4): 22.36,  # k31 e_l
    (2, 5): 6.76,  # k32 de_l
}
PAPER_LQR_Q = (1000.0, 1.0, 1000.0, 1.0, 500.0, 1.0, 5.0, 1.0, 5.0, 1.0)

# The RASMC state as the paper names it: lambda_hat (15), Upsilon_hat_1 = [f11, f21, f31]
# and Upsilon_hat_2 = [f12, f22, f32] (23), D_hat (31), m_hat (32).
RASMC_STATES = (
    *(f"lambda_{i}" for i in range(1, 6)),
    "f11_hat",
    "f21_hat",
    "f31_hat",
    "f12_hat",
    "f22_hat",
    "f32_hat",
    *(f"d{i}_hat" for i in range(1, 6)),
    "m_hat",
)
ASRC_STATES = ("omega_alpha1", "omega_alpha2", "omega_x1", "omega_x2", "omega_l")

# A second set of gains, all different per axis, so that a gain applied to the wrong axis
# (which (46)'s equal mu and gamma would hide) shows up; with a friction epsilon of the
# size of the rates, so that tanh(qd / eps) is not saturated.
CUSTOM_RASMC = {
    "k": (0.7, 1.3, 2.1, 3.4, 0.9),
    "mu": (11.0, 23.0, 37.0, 5.0, 17.0),
    "gamma": (3.0, 7.0, 13.0, 2.0, 19.0),
    "phi1": (0.2, 0.7, 1.9),
    "phi2": (0.4, 1.1, 0.3),
    "phid": (0.6, 1.7, 2.3, 0.05, 0.9),
    "phim": 0.37,
    "epsilon": 0.21,
    "friction_epsilon": 0.35,
}
CUSTOM_NOMINAL = PlantParams(m=1.3, Mt=4.1, J0=5.2, g=9.81)
CUSTOM_SMC = {
    "zeta": (0.6, 1.4, 2.2, 3.1, 0.7),
    "mu": (9.0, 21.0, 33.0, 4.0, 15.0),
    "gamma": (2.0, 5.0, 11.0, 3.0, 17.0),
}
CUSTOM_ASRC = {
    "kp": (4.0, 7.0, 10.0),
    "kd": (13.0, 17.0, 19.0),
    "k_swing": (150.0, 220.0, 90.0),
    "Gamma_alpha": (3.0, 4.0),
    "Gamma_x": (1.5, 2.5),
    "Gamma_l": 0.8,
    "epsilon_alpha": 0.3,
    "epsilon_x": 0.45,
    "target": (0.4, 0.95, 1.2),
}


# ------------------------------------------------------------------ random test points


def random_cases(seed: int, n: int = N_CASES) -> list[tuple[float, Array, Array]]:
    """``(t, y, ref)``: crane states in the working range and references near them."""
    rng = np.random.default_rng(seed)
    cases = []
    for _ in range(n):
        q = np.array(
            [
                rng.uniform(-1.0, 2.0),  # alpha
                rng.uniform(0.2, 1.2),  # x
                rng.uniform(0.3, 1.5),  # l
                rng.uniform(-0.3, 0.3),  # theta1
                rng.uniform(-0.3, 0.3),  # theta2
            ]
        )
        qd = rng.uniform(-0.5, 0.5, 5)
        r = q[:3] + rng.uniform(-0.3, 0.3, 3)
        r_dot = rng.uniform(-0.5, 0.5, 3)
        r_ddot = rng.uniform(-1.0, 1.0, 3)
        cases.append(
            (rng.uniform(0.0, 20.0), np.concatenate([q, qd]), np.concatenate([r, r_dot, r_ddot]))
        )
    return cases


def random_rasmc_state(rng: np.random.Generator) -> dict[str, float]:
    """Internal state by name: gains in [0.5, 2], estimates in plausible ranges."""
    z: dict[str, float] = {}
    for i in range(1, 6):
        z[f"lambda_{i}"] = rng.uniform(0.5, 2.0)
    for i in range(1, 4):
        z[f"f{i}1_hat"] = rng.uniform(0.0, 3.0)  # Coulomb-like coefficients [N or N m]
        z[f"f{i}2_hat"] = rng.uniform(0.0, 1.0)  # quadratic coefficients
    for i in range(1, 6):
        z[f"d{i}_hat"] = rng.uniform(-2.0, 2.0)
    z["m_hat"] = rng.uniform(0.3, 2.0)
    return z


# ---------------------------------------------------------------- the model (11)-(12)


def affine_model(q: Array, qd: Array, nominal: PlantParams) -> dict[str, Array]:
    """``M^-1``, ``Gamma``, ``Phi`` of (12) and ``G_c*`` of (28) at one state."""
    p = nominal.to_array()
    q = np.ascontiguousarray(q, dtype=np.float64)
    qd = np.ascontiguousarray(qd, dtype=np.float64)
    M = np.empty((5, 5))
    h = np.empty(5)
    G = np.empty(5)
    kernels.mass_matrix(q, p, M)
    kernels.bias(q, qd, p, h)  # C qd + G
    kernels.gravity(q, p, G)
    c12 = math.cos(q[3]) * math.cos(q[4])
    # (11): G = G'_c + G' with G'_c = [0, 0, -m g C1 C2, 0, 0]
    Gc_prime = np.array([0.0, 0.0, -nominal.m * nominal.g * c12, 0.0, 0.0])
    assert G[2] == pytest.approx(Gc_prime[2], rel=1e-14)  # the model agrees on the split
    Minv = np.linalg.inv(M)
    return {
        "M": M,
        "Minv": Minv,
        "Gamma": -Minv @ (h - Gc_prime),  # (11)-(13)
        "Phi": Minv[:, :3],  # (12), (14)
        "Gc_star": np.array([0.0, 0.0, -c12 * nominal.g]),  # (28)
        "scale_h": float(np.max(np.abs(h))),
    }


def pinv(Phi: Array, v: Array) -> Array:
    """``(Phi^T Phi)^-1 Phi^T v``."""
    return np.linalg.solve(Phi.T @ Phi, Phi.T @ v)


def u_scale(Phi: Array, inner_scale: float) -> float:
    """Size of ``(Phi^T Phi)^-1 Phi^T v`` for entries of ``v`` of size ``inner_scale``."""
    return float(np.max(np.abs(np.linalg.solve(Phi.T @ Phi, Phi.T)).sum(axis=1))) * inner_scale


def errors(y: Array, ref: Array) -> tuple[Array, Array, Array]:
    """``e = q - q_r``, ``e_dot`` and ``q_r_ddot`` with ``q_r = [r_alpha, r_x, r_l, 0, 0]``."""
    q_r = np.concatenate([ref[0:3], np.zeros(2)])
    qd_r = np.concatenate([ref[3:6], np.zeros(2)])
    qdd_r = np.concatenate([ref[6:9], np.zeros(2)])
    return y[:5] - q_r, y[5:] - qd_r, qdd_r


def check_close(actual: Array, expected: Array, scale: float, what: str) -> None:
    np.testing.assert_allclose(actual, expected, rtol=RTOL, atol=ATOL_REL * scale, err_msg=what)


# ------------------------------------------------------------------------------- RASMC


def rasmc_expected(
    y: Array,
    ref: Array,
    z: dict[str, float],
    gains: dict,
    nominal: PlantParams,
    law: str,
    switching: str,
) -> tuple[Array, dict[str, float], Array, float]:
    """u, state derivative by name, S and the size of the largest term, from the paper."""
    q, qd = y[:5], y[5:]
    mod = affine_model(q, qd, nominal)
    Minv, Gamma, Phi, Gc_star = mod["Minv"], mod["Gamma"], mod["Phi"], mod["Gc_star"]
    k = np.array(gains["k"])
    mu = np.array(gains["mu"])
    gam = np.array(gains["gamma"])
    eps = gains["epsilon"]
    eps_f = gains["friction_epsilon"]
    lam = np.array([z[f"lambda_{i}"] for i in range(1, 6)])
    Y1 = np.array([z[f"f{i}1_hat"] for i in range(1, 4)])
    Y2 = np.array([z[f"f{i}2_hat"] for i in range(1, 4)])
    D_hat = np.array([z[f"d{i}_hat"] for i in range(1, 6)])
    m_hat = z["m_hat"]

    e, e_dot, qdd_r = errors(y, ref)
    Lam, Lam_hat = np.diag(k), np.diag(lam)
    S = e_dot + Lam @ Lam_hat @ e  # (15)
    # (26), i = 1..5, a_i = Gamma_i, r_ddot_i = 0 on the swing DOF
    lam_dot = e * (qdd_r - Gamma - k * lam * e_dot) / ((np.abs(e) ** 2 + eps) * k)
    sw = np.sign(S) if switching == "sign" else np.tanh(S)  # (16)/(27) or (28)
    v1 = np.diag(np.tanh(qd[:3] / eps_f))  # (23)
    v2 = np.diag(np.abs(qd[:3]) * qd[:3])  # (23)

    inner = -np.diag(mu) @ S - np.diag(gam) @ sw - Minv @ D_hat  # (28) / (25) + part of (24)
    if law == "full":  # (24): the terms that the reduction to (27)-(28) drops
        inner = inner - Gamma + qdd_r - Lam @ np.diag(lam_dot) @ e - Lam @ Lam_hat @ e_dot
    u = pinv(Phi, inner) + v1 @ Y1 + v2 @ Y2 + m_hat * Gc_star  # (28) / (24)+(25)

    Y1_dot = -np.linalg.inv(np.diag(gains["phi1"])) @ v1.T @ Phi.T @ S  # (29)
    Y2_dot = -np.linalg.inv(np.diag(gains["phi2"])) @ v2.T @ Phi.T @ S  # (30)
    D_dot = np.linalg.inv(np.diag(gains["phid"])) @ Minv.T @ S  # (31), as an update law
    m_dot = -(1.0 / gains["phim"]) * (S @ Phi @ Gc_star)  # (32)

    zdot = {f"lambda_{i + 1}": lam_dot[i] for i in range(5)}
    for i in range(3):
        zdot[f"f{i + 1}1_hat"] = Y1_dot[i]
        zdot[f"f{i + 1}2_hat"] = Y2_dot[i]
    for i in range(5):
        zdot[f"d{i + 1}_hat"] = D_dot[i]
    zdot["m_hat"] = m_dot
    terms = [np.abs(inner), mu * np.abs(S), gam, np.abs(Minv @ D_hat)]
    if law == "full":
        terms += [np.abs(Gamma), np.abs(qdd_r), np.abs(k * lam_dot * e), np.abs(k * lam * e_dot)]
    scale = u_scale(Phi, max(float(np.max(t)) for t in terms))
    scale += float(np.max(np.abs(v1 @ Y1) + np.abs(v2 @ Y2) + np.abs(m_hat * Gc_star)))
    return u, zdot, S, scale


def rasmc_config(which: str) -> tuple[dict, PlantParams]:
    if which == "paper":
        # the gains of (46); phi_m and the friction epsilon are not given: package defaults
        return {**PAPER_RASMC, "phim": 0.05, "friction_epsilon": 0.01}, PlantParams()
    return dict(CUSTOM_RASMC), CUSTOM_NOMINAL


def test_rasmc_state_is_named_and_initialized_as_the_paper_names_it():
    ctrl = RASMC(
        lambda0=(0.6, 0.7, 0.8, 0.9, 1.1),
        f1_bar=(1.5, 2.5, 3.5),
        f2_bar=(0.1, 0.2, 0.3),
        m_bar=0.75,
    )
    assert ctrl.state_names == RASMC_STATES
    z0 = dict(zip(ctrl.state_names, ctrl.init(), strict=True))
    # (23): f_hat_ij(t0) = f_bar_ij; m_hat(t0) = m_bar; lambda_i(0) and D_hat(0) not given
    expected = {
        "lambda_1": 0.6,
        "lambda_2": 0.7,
        "lambda_3": 0.8,
        "lambda_4": 0.9,
        "lambda_5": 1.1,
        "f11_hat": 1.5,
        "f21_hat": 2.5,
        "f31_hat": 3.5,
        "f12_hat": 0.1,
        "f22_hat": 0.2,
        "f32_hat": 0.3,
        **{f"d{i}_hat": 0.0 for i in range(1, 6)},
        "m_hat": 0.75,
    }
    assert z0 == expected


def test_rasmc_defaults_are_the_gains_of_46():
    ctrl = RASMC()
    for name, value in PAPER_RASMC.items():
        assert getattr(ctrl, name) == value, name
    assert ctrl.law == "reduced" and ctrl.switching == "tanh"  # (28) is the published law


@pytest.mark.parametrize(
    ("law", "switching"),
    [("reduced", "tanh"), ("reduced", "sign"), ("full", "sign"), ("full", "tanh")],
    ids=["eq28", "eq27", "eq24-25", "full-tanh"],
)
@pytest.mark.parametrize("which", ["paper", "custom"])
def test_rasmc_matches_the_published_equations(which, law, switching):
    gains, nominal = rasmc_config(which)
    ctrl = RASMC(nominal=nominal, law=law, switching=switching, **gains)
    assert ctrl.state_names == RASMC_STATES
    rng = np.random.default_rng(1234)
    for n, (t, y, ref) in enumerate(random_cases(seed=101 if which == "paper" else 202)):
        z = random_rasmc_state(rng)
        state = np.array([z[name] for name in ctrl.state_names])
        out = ctrl.evaluate(t, y, ref, state)
        u, zdot, S, scale = rasmc_expected(y, ref, z, gains, nominal, law, switching)
        check_close(out.u, u, scale, f"u, case {n}")
        got = dict(zip(ctrl.state_names, out.state_dot, strict=True))
        for name in RASMC_STATES:
            np.testing.assert_allclose(
                got[name], zdot[name], rtol=RTOL, atol=1e-12, err_msg=f"{name}_dot, case {n}"
            )
        check_close(out.signals[:5], S, float(np.max(np.abs(S))), f"S, case {n}")


@pytest.mark.parametrize(
    "flag", ["adapt_gain", "adapt_friction", "adapt_disturbance", "adapt_mass"]
)
def test_rasmc_ablation_flags_freeze_only_their_estimate(flag):
    frozen = {
        "adapt_gain": [f"lambda_{i}" for i in range(1, 6)],
        "adapt_friction": [n for n in RASMC_STATES if n.startswith("f")],
        "adapt_disturbance": [f"d{i}_hat" for i in range(1, 6)],
        "adapt_mass": ["m_hat"],
    }[flag]
    gains, nominal = rasmc_config("custom")
    base = RASMC(nominal=nominal, **gains)
    ablated = RASMC(nominal=nominal, **gains, **{flag: False})
    rng = np.random.default_rng(77)
    for t, y, ref in random_cases(seed=7, n=10):
        z = random_rasmc_state(rng)
        state = np.array([z[name] for name in RASMC_STATES])
        a = base.evaluate(t, y, ref, state)
        b = ablated.evaluate(t, y, ref, state)
        np.testing.assert_array_equal(b.u, a.u)  # (28) does not use the derivatives
        for i, name in enumerate(RASMC_STATES):
            assert b.state_dot[i] == (0.0 if name in frozen else a.state_dot[i]), name


# --------------------------------------------------------------------------------- SMC


def smc_expected(
    y: Array, ref: Array, gains: dict, nominal: PlantParams
) -> tuple[Array, Array, float]:
    """(47) with ``S = e_dot + Theta e``."""
    mod = affine_model(y[:5], y[5:], nominal)
    Gamma, Phi = mod["Gamma"], mod["Phi"]
    Theta = np.diag(gains["zeta"])
    I_, H = np.diag(gains["mu"]), np.diag(gains["gamma"])
    e, e_dot, qdd_r = errors(y, ref)
    S = e_dot + Theta @ e
    inner = -Gamma + qdd_r - Theta @ e_dot - I_ @ S - H @ np.tanh(S)
    terms = [np.abs(inner), np.abs(Gamma), np.abs(qdd_r), np.abs(Theta @ e_dot), np.abs(I_ @ S)]
    scale = u_scale(Phi, max(float(np.max(t)) for t in terms))
    return pinv(Phi, inner), S, scale


def test_smc_defaults_are_the_printed_gains():
    ctrl = SMC()
    for name, value in PAPER_SMC.items():
        assert getattr(ctrl, name) == value, name
    assert ctrl.state_names == ()


@pytest.mark.parametrize("which", ["paper", "custom"])
def test_smc_matches_47(which):
    gains, nominal = (
        (PAPER_SMC, PlantParams()) if which == "paper" else (CUSTOM_SMC, CUSTOM_NOMINAL)
    )
    ctrl = SMC(nominal=nominal, **gains)
    for n, (t, y, ref) in enumerate(random_cases(seed=303 if which == "paper" else 404)):
        out = ctrl.evaluate(t, y, ref, np.zeros(0))
        u, S, scale = smc_expected(y, ref, gains, nominal)
        check_close(out.u, u, scale, f"u, case {n}")
        assert out.state_dot.shape == (0,)
        check_close(out.signals, S, float(np.max(np.abs(S))), f"S, case {n}")


# --------------------------------------------------------------------------------- LQR


def lqr_state(y: Array, ref: Array) -> Array:
    """``[e_a, de_a, e_x, de_x, e_l, de_l, th1, dth1, th2, dth2]`` of (48)-(50)."""
    e, e_dot, _ = errors(y, ref)
    return np.ravel(np.column_stack([e, e_dot]))


def test_lqr_state_vector_is_interleaved_as_printed():
    y = np.arange(1.0, 11.0)  # q = 1..5, qd = 6..10
    ref = np.array([0.5, 0.25, 0.125, 4.0, 2.0, 1.0, 9.0, 9.0, 9.0])
    expected = [1 - 0.5, 6 - 4.0, 2 - 0.25, 7 - 2.0, 3 - 0.125, 8 - 1.0, 4, 9, 5, 10]
    np.testing.assert_array_equal(lqr_state(y, ref), expected)


def test_lqr_printed_gains_sit_where_48_50_put_them():
    K = LQR().K
    assert K.shape == (3, 10)
    printed = np.zeros((3, 10))  # every gain not printed in (48)-(50) is 0.00
    for (i, j), value in PAPER_LQR_GAINS.items():
        printed[i, j] = value
    np.testing.assert_array_equal(np.round(K, 2) + 0.0, printed)  # + 0.0: -0.00 is 0.00


def paper_lqr_gain(target: tuple[float, float, float], nominal: PlantParams) -> Array:
    """LQR gain on the model linearized by hand at ``theta = 0``, ``qd = 0``, ``Fl = -m g``.

    At rest ``C qd`` and its derivatives by ``qd`` vanish, and ``U_op - G(q_op) = 0`` kills
    the ``dM^-1/dq`` term, so ``qdd ~= M^-1 (dU - dG/dq dq)`` with, from
    ``G = [0, 0, -m g C1 C2, m g l S1 C2, m g l C1 S2]``, ``dG/dq = m g l diag(0,0,0,1,1)``.
    """
    scipy_linalg = pytest.importorskip("scipy.linalg")
    q_op = np.array([*target, 0.0, 0.0])
    M = np.empty((5, 5))
    kernels.mass_matrix(q_op, nominal.to_array(), M)
    Minv = np.linalg.inv(M)
    dG = np.zeros((5, 5))
    dG[3, 3] = dG[4, 4] = nominal.m * nominal.g * target[2]
    A = np.zeros((10, 10))
    A[:5, 5:] = np.eye(5)
    A[5:, :5] = -Minv @ dG
    B = np.zeros((10, 3))
    B[5:] = Minv[:, :3]
    order = [0, 5, 1, 6, 2, 7, 3, 8, 4, 9]  # [q, qd] -> the paper's interleaved order
    A, B = A[np.ix_(order, order)], B[order]
    Q, R = np.diag(PAPER_LQR_Q), np.eye(3)
    P = scipy_linalg.solve_continuous_are(A, B, Q, R)
    return np.linalg.solve(R, B.T @ P)


def test_lqr_gain_is_the_lqr_of_the_linearized_model():
    # different Riccati solvers agree to ~1e-10 relative on this well-conditioned problem
    np.testing.assert_allclose(
        LQR().K, paper_lqr_gain(PAPER_TARGET, PlantParams()), rtol=1e-7, atol=1e-8
    )


def test_lqr_kernel_is_minus_K_times_the_state():
    for nominal in (PlantParams(), CUSTOM_NOMINAL):
        ctrl = LQR(nominal=nominal)
        assert not ctrl.gravity_feedforward  # (50) has no gravity term
        for n, (t, y, ref) in enumerate(random_cases(seed=505)):
            x = lqr_state(y, ref)
            out = ctrl.evaluate(t, y, ref, np.zeros(0))
            u = -ctrl.K @ x  # (48)-(50)
            scale = float(np.max(np.abs(ctrl.K) @ np.abs(x)))
            check_close(out.u, u, scale, f"u, case {n}")
            assert out.state_dot.shape == (0,)


# -------------------------------------------------------------------------------- ASRC


def asrc_expected(
    y: Array, omega: dict[str, float], gains: dict, nominal: PlantParams
) -> tuple[Array, dict[str, float], float]:
    """(51)-(53) regulating to ``gains["target"]``, and the adaptation laws after (53)."""
    alpha, x, l = y[0:3]
    a_dot, x_dot, l_dot = y[5:8]
    swing = y[8] ** 2 + y[9] ** 2  # theta1_dot^2 + theta2_dot^2
    alpha_d, x_d, l_d = gains["target"]
    kp_a, kp_x, kp_l = gains["kp"]
    kd_a, kd_x, kd_l = gains["kd"]
    k_a, k_x, k_l = gains["k_swing"]
    eta_a = np.array([math.tanh(a_dot / gains["epsilon_alpha"]), abs(a_dot) * a_dot])
    eta_x = np.array([math.tanh(x_dot / gains["epsilon_x"]), abs(x_dot) * x_dot])
    eta_l = l_dot
    w_a = np.array([omega["omega_alpha1"], omega["omega_alpha2"]])
    w_x = np.array([omega["omega_x1"], omega["omega_x2"]])
    w_l = omega["omega_l"]
    m_p = nominal.m  # the ASRC does not estimate m
    F_a = -kp_a * (alpha - alpha_d) - kd_a * a_dot + eta_a @ w_a - k_a * swing * a_dot  # (51)
    F_x = -kp_x * (x - x_d) - kd_x * x_dot + eta_x @ w_x - k_x * swing * x_dot  # (52)
    F_l = (
        -kp_l * (l - l_d) - kd_l * l_dot - m_p * nominal.g + eta_l * w_l - k_l * swing * l_dot
    )  # (53)
    w_a_dot = -np.diag(gains["Gamma_alpha"]) @ eta_a * a_dot
    w_x_dot = -np.diag(gains["Gamma_x"]) @ eta_x * x_dot
    w_l_dot = -gains["Gamma_l"] * eta_l * l_dot
    zdot = {
        "omega_alpha1": w_a_dot[0],
        "omega_alpha2": w_a_dot[1],
        "omega_x1": w_x_dot[0],
        "omega_x2": w_x_dot[1],
        "omega_l": w_l_dot,
    }
    scale = max(
        abs(kp_a * (alpha - alpha_d)) + abs(kd_a * a_dot) + abs(k_a * swing * a_dot),
        abs(kp_x * (x - x_d)) + abs(kd_x * x_dot) + abs(k_x * swing * x_dot),
        abs(kp_l * (l - l_d)) + abs(kd_l * l_dot) + m_p * nominal.g + abs(k_l * swing * l_dot),
    ) + float(np.abs(eta_a) @ np.abs(w_a) + np.abs(eta_x) @ np.abs(w_x) + abs(eta_l * w_l))
    return np.array([F_a, F_x, F_l]), zdot, scale


def test_asrc_defaults_are_the_printed_gains():
    ctrl = ASRC()
    for name, value in PAPER_ASRC.items():
        assert getattr(ctrl, name) == value, name
    assert ctrl.target == pytest.approx(PAPER_TARGET, rel=1e-15)
    assert ctrl.state_names == ASRC_STATES


@pytest.mark.parametrize("which", ["paper", "custom"])
def test_asrc_matches_51_53(which):
    if which == "paper":
        # epsilon_alpha and epsilon_x are not given in the paper: package defaults
        gains = {**PAPER_ASRC, "epsilon_alpha": 0.01, "epsilon_x": 0.01, "target": PAPER_TARGET}
        nominal = PlantParams()
    else:
        gains, nominal = CUSTOM_ASRC, CUSTOM_NOMINAL
    ctrl = ASRC(nominal=nominal, **gains)
    assert ctrl.state_names == ASRC_STATES
    rng = np.random.default_rng(606)
    for n, (t, y, ref) in enumerate(random_cases(seed=707 if which == "paper" else 808)):
        omega = {name: rng.uniform(-2.0, 2.0) for name in ASRC_STATES}
        state = np.array([omega[name] for name in ctrl.state_names])
        out = ctrl.evaluate(t, y, ref, state)
        u, zdot, scale = asrc_expected(y, omega, gains, nominal)
        check_close(out.u, u, scale, f"u, case {n}")
        got = dict(zip(ctrl.state_names, out.state_dot, strict=True))
        for name in ASRC_STATES:
            np.testing.assert_allclose(
                got[name], zdot[name], rtol=RTOL, atol=1e-14, err_msg=f"{name}_dot, case {n}"
            )
        # a regulation law: the reference trajectory does not enter
        other = ctrl.evaluate(t, y, ref + rng.uniform(-1.0, 1.0, 9), state)
        np.testing.assert_array_equal(other.u, out.u)
