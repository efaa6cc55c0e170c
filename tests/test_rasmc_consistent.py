"""RASMC's consistent variant: its equations, its Lyapunov function along runs, and the
published law's V-dot where the proof's step from (35) to (37) fails.

The expected values are written here from ``docs/rasmc-consistent.md`` with numpy, not from
the kernel.  From the package only the model kernels ``mass_matrix`` and ``bias`` are used
(tested in ``test_independent_dynamics.py``); ``Mdot`` is the complex-step derivative of
that file's hand-derived mass matrix along ``qd`` (not the package's Christoffel ``C``), the
pseudo-inverse is ``numpy.linalg.pinv`` (an SVD, not the normal equations), and its time
derivative is the Golub-Pereyra formula for a full-column-rank matrix.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_controllers_independent import (
    CUSTOM_NOMINAL,
    CUSTOM_RASMC,
    PAPER_RASMC,
    RASMC_STATES,
    affine_model,
    errors,
    random_cases,
    random_rasmc_state,
)
from test_independent_dynamics import complex_step, mass_matrix_a

from jibsway.analysis.metrics import table2_row
from jibsway.cli import main
from jibsway.controllers import RASMC
from jibsway.engine import simulate
from jibsway.errors import InputError
from jibsway.model import kernels
from jibsway.model.params import PlantParams
from jibsway.reproduce import scenario_dir
from jibsway.scenario import build, load

Array = np.ndarray
SIGNALS = (
    "S_alpha",
    "S_x",
    "S_l",
    "S_theta1",
    "S_theta2",
    "sigma_alpha",
    "sigma_x",
    "sigma_l",
    "V_sigma",
    "V_dot",
    *RASMC_STATES,
)


# ------------------------------------------------------------- the variant, independently


def pinv_and_rate(q: Array, qd: Array, nominal: PlantParams) -> tuple[Array, Array]:
    """``Phi^+`` and ``d/dt Phi^+`` along ``qd``, with ``Phi = M^-1 [:, :3]``."""
    p = nominal.to_array()
    mod = affine_model(q, qd, nominal)
    Minv, Phi = mod["Minv"], mod["Phi"]
    Mdot = complex_step(lambda z: mass_matrix_a(z, p), q, qd)  # dM/dt = sum_k dM/dq_k qd_k
    Phi_dot = -Minv @ Mdot @ Minv[:, :3]  # d(M^-1)/dt = -M^-1 Mdot M^-1
    Pp = np.linalg.pinv(Phi)
    # Golub & Pereyra (1973): d(A^+) = -A^+ dA A^+ + (A^T A)^-1 dA^T (I - A A^+)
    Pp_dot = -Pp @ Phi_dot @ Pp + np.linalg.inv(Phi.T @ Phi) @ Phi_dot.T @ (np.eye(5) - Phi @ Pp)
    return Pp, Pp_dot


def consistent_expected(
    y: Array, ref: Array, z: dict[str, float], gains: dict, nominal: PlantParams, switching: str
) -> tuple[Array, dict[str, float], dict[str, float], float]:
    """u, state derivative and signals by name from (15), (26) and (C1)-(C5); and a scale."""
    q, qd = y[:5], y[5:]
    mod = affine_model(q, qd, nominal)
    Minv, Gamma, Gc_star = mod["Minv"], mod["Gamma"], mod["Gc_star"]
    Pp, Pp_dot = pinv_and_rate(q, qd, nominal)
    k = np.array(gains["k"])
    mu = np.array(gains["mu"])[:3]  # sigma has three entries: I = diag(mu_1..3)
    gam = np.array(gains["gamma"])[:3]
    lam = np.array([z[f"lambda_{i}"] for i in range(1, 6)])
    Y1 = np.array([z[f"f{i}1_hat"] for i in range(1, 4)])
    Y2 = np.array([z[f"f{i}2_hat"] for i in range(1, 4)])
    D_hat = np.array([z[f"d{i}_hat"] for i in range(1, 6)])
    e, e_dot, qdd_r = errors(y, ref)
    S = e_dot + k * lam * e  # (15)
    lam_dot = e * (qdd_r - Gamma - k * lam * e_dot) / ((e**2 + gains["epsilon"]) * k)  # (26)
    sigma = Pp @ S
    sw = np.sign(sigma) if switching == "sign" else np.tanh(sigma)
    v1 = np.tanh(qd[:3] / gains["friction_epsilon"])  # (23), diagonal
    v2 = np.abs(qd[:3]) * qd[:3]
    drift = -Gamma + qdd_r - k * lam_dot * e - k * lam * e_dot - Minv @ D_hat
    u = Pp @ drift - Pp_dot @ S - mu * sigma - gam * sw + v1 * Y1 + v2 * Y2 + z["m_hat"] * Gc_star
    zdot = {f"lambda_{i + 1}": lam_dot[i] for i in range(5)}
    Y1_dot = -v1 * sigma / np.array(gains["phi1"])  # (C2)
    Y2_dot = -v2 * sigma / np.array(gains["phi2"])  # (C3)
    D_dot = (Pp @ Minv).T @ sigma / np.array(gains["phid"])  # (C4)
    for i in range(3):
        zdot[f"f{i + 1}1_hat"] = Y1_dot[i]
        zdot[f"f{i + 1}2_hat"] = Y2_dot[i]
    for i in range(5):
        zdot[f"d{i + 1}_hat"] = D_dot[i]
    zdot["m_hat"] = -(sigma @ Gc_star) / gains["phim"]  # (C5)
    sig = dict(zip(SIGNALS[:5], S, strict=True))
    sig.update(zip(("sigma_alpha", "sigma_x", "sigma_l"), sigma, strict=True))
    sig["V_sigma"] = 0.5 * sigma @ sigma
    sig["V_dot"] = -(sigma * mu) @ sigma - (sigma * gam) @ sw
    sig.update(z)
    terms = [Pp @ np.abs(drift), np.abs(Pp_dot) @ np.abs(S), mu * np.abs(sigma), gam]
    scale = float(max(np.max(t) for t in terms))
    scale += float(np.max(np.abs(v1 * Y1) + np.abs(v2 * Y2) + np.abs(z["m_hat"] * Gc_star)))
    return u, zdot, sig, scale


def config(which: str) -> tuple[dict, PlantParams]:
    if which == "paper":
        return {**PAPER_RASMC, "phim": 0.05, "friction_epsilon": 0.01}, PlantParams()
    return dict(CUSTOM_RASMC), CUSTOM_NOMINAL


def test_the_test_pinv_rate_is_the_derivative_of_pinv_along_the_motion():
    """The reference's d/dt Phi^+ against a central difference of pinv along q + s qd."""
    nominal = PlantParams()
    for _t, y, _ref in random_cases(seed=11, n=5):
        q, qd = y[:5], y[5:]
        _, rate = pinv_and_rate(q, qd, nominal)
        h = 1e-5
        plus = np.linalg.pinv(affine_model(q + h * qd, qd, nominal)["Phi"])
        minus = np.linalg.pinv(affine_model(q - h * qd, qd, nominal)["Phi"])
        np.testing.assert_allclose(rate, (plus - minus) / (2 * h), rtol=1e-6, atol=1e-8)


@pytest.mark.parametrize("switching", ["tanh", "sign"])
@pytest.mark.parametrize("which", ["paper", "custom"])
def test_consistent_variant_matches_its_equations(which, switching):
    gains, nominal = config(which)
    ctrl = RASMC(nominal=nominal, variant="consistent", switching=switching, **gains)
    assert ctrl.state_names == RASMC_STATES and ctrl.signal_names == SIGNALS
    rng = np.random.default_rng(99)
    for n, (t, y, ref) in enumerate(random_cases(seed=303 if which == "paper" else 404)):
        z = random_rasmc_state(rng)
        state = np.array([z[name] for name in RASMC_STATES])
        out = ctrl.evaluate(t, y, ref, state)
        u, zdot, sig, scale = consistent_expected(y, ref, z, gains, nominal, switching)
        np.testing.assert_allclose(out.u, u, rtol=1e-9, atol=1e-9 * scale, err_msg=f"u {n}")
        got = dict(zip(RASMC_STATES, out.state_dot, strict=True))
        for name in RASMC_STATES:
            np.testing.assert_allclose(got[name], zdot[name], rtol=1e-9, atol=1e-11, err_msg=name)
        logged = dict(zip(SIGNALS, out.signals, strict=True))
        for name in SIGNALS:
            np.testing.assert_allclose(logged[name], sig[name], rtol=1e-9, atol=1e-12, err_msg=name)


def test_published_variant_is_the_default_and_unknown_variants_are_refused(tmp_path, capsys):
    assert RASMC().variant == "published"
    with pytest.raises(InputError) as err:
        build({"controller": {"kind": "rasmc", "variant": "lyapunov"}}, "c.toml")
    assert err.value.line() == (
        'c.toml: controller.variant: must be one of "published", "consistent", got \'lyapunov\''
    )
    with pytest.raises(InputError) as err:
        build({"controller": {"kind": "rasmc", "variant": "consistent", "law": "full"}}, "c.toml")
    assert 'c.toml: controller.law: applies to variant "published" only' in err.value.line()
    scen = tmp_path / "s.toml"
    scen.write_text('duration = 1.0\n[controller]\nkind = "rasmc"\nvariant = "Consistent"\n')
    out = tmp_path / "out"
    assert main(["simulate", str(scen), "--out", str(out)]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and "s.toml: controller.variant: must be one of" in lines[0]
    assert not out.exists()  # refused before anything ran


# ------------------------------------------------------------------ Lyapunov along runs


def estimation_terms(run_z: dict[str, Array], ctrl: RASMC, plant_sc) -> Array:
    """The estimation part of V (34): 1/2 sum phi (true - estimate)^2, along a run.

    True values from the plant: the friction coefficients of (9), the payload mass, and
    D = 0 (fig2 has no disturbance).
    """
    fr = plant_sc.system.friction
    f1 = (fr.alpha.f1, fr.x.f1, fr.l.f1)
    f2 = (fr.alpha.f2, fr.x.f2, fr.l.f2)
    m = plant_sc.system.plant.m
    total = 0.5 * ctrl.phim * (m - run_z["m_hat"]) ** 2
    for i in range(3):
        total += 0.5 * ctrl.phi1[i] * (f1[i] - run_z[f"f{i + 1}1_hat"]) ** 2
        total += 0.5 * ctrl.phi2[i] * (f2[i] - run_z[f"f{i + 1}2_hat"]) ** 2
    for i in range(5):
        total += 0.5 * ctrl.phid[i] * run_z[f"d{i + 1}_hat"] ** 2
    return total


def fig2(*sets: str):
    sc = load(scenario_dir() / "fig2.toml", list(sets))
    fr = sc.system.friction
    # the proof's assumptions hold on fig2: the controller's model is the plant, the
    # friction has the structure (9) with the controller's epsilon, and D = 0 is constant
    assert sc.controller.nominal == sc.system.plant and not sc.system.disturbance.parts
    assert all(
        a.fs == a.f1 and a.epsilon == sc.controller.friction_epsilon for a in (fr.alpha, fr.x, fr.l)
    )
    result = simulate(sc.system, sc.options)
    assert result.ok
    return sc, result


def test_consistent_V_never_increases_along_fig2_and_follows_its_V_dot():
    sc, r = fig2('controller.variant="consistent"')
    ctrl = sc.controller
    z = {n: r.column(n) for n in RASMC_STATES}
    V = r.column("V_sigma") + estimation_terms(z, ctrl, sc)
    V_dot = r.column("V_dot")
    assert np.all(V_dot <= 0.0)
    # non-increasing along the whole run, within the integration error of a 1 ms RK4 step
    assert np.max(np.diff(V)) <= 1e-12
    # and it does decrease: the derivation is not vacuous on this run
    assert V[-1] < V[0] - 1e-3
    # V(t) - V(0) is the integral of the logged V_dot, to the trapezoid rule's O(dt^2)
    # (measured 7e-7, against a total decrease of 5e-3)
    integral = np.concatenate([[0.0], np.cumsum(0.5 * (V_dot[1:] + V_dot[:-1]) * np.diff(r.t))])
    assert np.max(np.abs(V - V[0] - integral)) < 2e-6


def plant_V_dot(sc, r, k: int, law_sigma: bool) -> tuple[float, float, float]:
    """At sample k of a fig2 run: dV/dt of (34) from the plant's own acceleration, (37)'s
    claimed value, and for the published law the term the step from (35) to (37) drops.

    With ``law_sigma`` V uses sigma = Phi^+ S (the consistent variant) instead of S.
    """
    ctrl = sc.controller
    plant = sc.system.plant
    y = r.x[k]
    q, qd = y[:5], y[5:]
    ref = sc.system.reference.evaluate(np.array([r.t[k]]))[0]
    z = r.z[k]
    out = ctrl.evaluate(float(r.t[k]), y, ref, z)
    # the plant: M qdd + C qd + G = [u - F(qd), 0, 0] with friction (9), D = 0
    p = plant.to_array()
    M = np.empty((5, 5))
    h = np.empty(5)
    kernels.mass_matrix(q, p, M)
    kernels.bias(q, qd, p, h)
    fr = sc.system.friction
    axes = (fr.alpha, fr.x, fr.l)
    F = np.array(
        [
            a.f1 * math.tanh(v / a.epsilon) + a.f2 * abs(v) * v
            for a, v in zip(axes, qd[:3], strict=True)
        ]
    )
    tau = np.zeros(5)
    tau[:3] = out.u - F
    qdd = np.linalg.solve(M, tau - h)
    e, e_dot, qdd_r = errors(y, ref)
    kk = np.array(ctrl.k)
    lam = z[:5]
    lam_dot = out.state_dot[:5]
    S = e_dot + kk * lam * e
    S_dot = (qdd - qdd_r) + kk * lam_dot * e + kk * lam * e_dot
    zn = dict(zip(ctrl.state_names, z, strict=True))
    zd = dict(zip(ctrl.state_names, out.state_dot, strict=True))
    f1 = [a.f1 for a in axes]
    f2 = [a.f2 for a in axes]
    est = -ctrl.phim * (plant.m - zn["m_hat"]) * zd["m_hat"]
    for i in range(3):
        est -= ctrl.phi1[i] * (f1[i] - zn[f"f{i + 1}1_hat"]) * zd[f"f{i + 1}1_hat"]
        est -= ctrl.phi2[i] * (f2[i] - zn[f"f{i + 1}2_hat"]) * zd[f"f{i + 1}2_hat"]
    for i in range(5):
        est -= ctrl.phid[i] * (0.0 - zn[f"d{i + 1}_hat"]) * zd[f"d{i + 1}_hat"]
    mu, gam = np.array(ctrl.mu), np.array(ctrl.gamma)
    if law_sigma:
        Pp, Pp_dot = pinv_and_rate(q, qd, ctrl.nominal)
        sigma = Pp @ S
        sigma_dot = Pp @ S_dot + Pp_dot @ S
        claimed = -(mu[:3] * sigma) @ sigma - (gam[:3] * sigma) @ np.tanh(sigma)
        return float(sigma @ sigma_dot + est), float(claimed), 0.0
    claimed = -(mu * S) @ S - (gam * S) @ np.tanh(S)  # (37)
    mod = affine_model(q, qd, ctrl.nominal)
    Phi = mod["Phi"]
    P = Phi @ np.linalg.pinv(Phi)
    D_hat = np.array([zn[f"d{i}_hat"] for i in range(1, 6)])
    w = mu * S + gam * np.tanh(S) + mod["Gamma"] - qdd_r + kk * lam_dot * e + kk * lam * e_dot
    w = w + mod["Minv"] @ D_hat
    dropped = float(S @ (np.eye(5) - P) @ w)  # what (35) -> (37) drops with P = I
    return float(S @ S_dot + est), float(claimed), dropped


def test_consistent_V_dot_from_the_plant_equals_the_derivation_at_run_states():
    """No integration error: dV/dt from the plant's acceleration at states of the run."""
    sc, r = fig2('controller.variant="consistent"')
    for k in range(0, r.t.size, 250):
        actual, claimed, _ = plant_V_dot(sc, r, k, law_sigma=True)
        assert claimed <= 0.0
        assert actual == pytest.approx(claimed, rel=1e-6, abs=1e-15), r.t[k]


@pytest.mark.parametrize("law", ["full", "reduced"])
def test_published_V_grows_where_the_proof_takes_P_to_be_the_identity(law):
    sc, r = fig2(f'controller.law="{law}"')
    ctrl = sc.controller
    S = np.column_stack([r.column(n) for n in SIGNALS[:5]])
    z = {n: r.column(n) for n in RASMC_STATES}
    V = 0.5 * np.sum(S**2, axis=1) + estimation_terms(z, ctrl, sc)
    # (37) says V never increases; along the published law's own run it grows tenfold
    i1, i3 = np.searchsorted(r.t, [1.0, 3.0])
    assert V[i3] > 5.0 * V[i1]
    # at states of that run: the plant's dV/dt is positive where (37) claims a negative
    # value, and the difference is exactly the term S^T (I - P) w that the step drops
    positive = 0
    for k in range(i1, i3, 100):
        actual, claimed, dropped = plant_V_dot(sc, r, k, law_sigma=False)
        assert claimed <= 0.0
        if law == "full":
            assert actual - claimed == pytest.approx(dropped, rel=1e-6, abs=1e-9)
        if actual > 1e-3:
            positive += 1
            assert actual > claimed + 1e-3
    assert positive >= 5


# ------------------------------------------------------------------ what it delivers


def test_consistent_variant_meets_the_fig2_targets():
    """The targets: all axes in their 2 % band by 6 s; within 0.02 deg and 0.002 m."""
    sc, r = fig2('controller.variant="consistent"')
    m = table2_row(r, sc.system.reference)
    assert max(m["t_r_alpha"], m["t_r_x"], m["t_r_l"]) <= 6.0
    assert m["e_s_alpha_deg"] <= 0.02 and m["e_s_x_m"] <= 0.002 and m["e_s_l_m"] <= 0.002
    assert abs(r.column("m_hat")[-1] - sc.system.plant.m) < 0.01  # (C5) finds the payload


def test_closed_loop_poles_show_the_reaching_law_and_the_rope_on_its_surface():
    """Known by hand at rest at the target: sigma decays at mu_j + gamma_j (tanh'(0) = 1),
    and the rope, uncoupled from the swing at theta = 0, slides on S_l = 0 at k_3 lambda_3."""
    from jibsway.reproduce.probes import closed_loop_poles

    mu = (100.0, 150.0, 210.0, 1.0, 1.0)
    gamma = (20.0, 40.0, 60.0, 1.0, 1.0)
    ctrl = RASMC(variant="consistent", mu=mu, gamma=gamma, k=(0.3, 0.2, 4.0, 6.0, 5.0))
    lam = np.array([1.1, 0.9, 1.25, 1.0, 1.0])
    ev = closed_loop_poles(ctrl, PlantParams(), np.array([0.7, 0.9, 1.2]), lam)
    for rate in (120.0, 190.0, 270.0, 4.0 * 1.25):
        assert np.min(np.abs(ev + rate)) < 1e-5 * rate, (rate, ev)
    assert np.all(ev.real < 0)
