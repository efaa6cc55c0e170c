"""The package's equations of motion against an independent formulation written here.

Nothing below uses sympy, ``jibsway.model.derive`` or the generated code except through
the compiled kernels under test.  Two references are built from the world-frame positions
of the paper's notes, q = [alpha, x, l, theta1, theta2]:

* reference A (hand derived): the position Jacobians are written out by hand, so
  ``M = m Jp^T Jp + Mt Jt^T Jt + J0 e0 e0^T`` is exact, and the Euler-Lagrange bias
  ``h = C qd + G = Mdot qd - dT/dq + dV/dq`` takes dM/dq_i and dV/dq by complex-step
  differentiation of that M and V, which is exact to rounding (no subtractive
  cancellation), so reference A is good to a few ulps of the largest entry.
* reference B (d'Alembert, no hand derivatives at all): velocities and Jacobian columns
  come from complex-step derivatives of the position functions alone, and the velocity
  product term ``Jdot qd`` (each body's acceleration when qdd = 0) from a fourth-order
  central difference of those velocities along the path ``q + t qd``.  The finite
  difference limits it to about 1e-10 relative.

Both references are also checked against each other, so an error in the test's own
physics shows up as a disagreement between A and B rather than only against the package.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from jibsway.model import kernels

N = 5
N_STATES = 50
CS_STEP = 1e-30  # complex step: error O(step^2), no cancellation, any tiny step works
FD_STEP = 1e-3  # central difference step along the path (4th order, error ~ step^4)

Array = np.ndarray


# --------------------------------------------------------------------------- positions


def rot_z(alpha: complex) -> Array:
    """Rotation about the vertical axis (works for complex alpha)."""
    c, s = np.cos(alpha), np.sin(alpha)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]], dtype=np.result_type(c, 1.0))


def payload_pos(q: Array) -> Array:
    """World position of the payload: Rz(alpha) [x + l s1 c2, l s2, -l c1 c2]."""
    alpha, x, l, th1, th2 = q
    local = np.array(
        [
            x + l * np.sin(th1) * np.cos(th2),
            l * np.sin(th2),
            -l * np.cos(th1) * np.cos(th2),
        ]
    )
    return rot_z(alpha) @ local


def trolley_pos(q: Array) -> Array:
    """World position of the trolley: Rz(alpha) [x, 0, 0]."""
    alpha, x = q[0], q[1]
    return rot_z(alpha) @ np.array([x, 0.0 * x, 0.0 * x])


# ------------------------------------------------------------ reference A: by hand


def payload_jacobian(q: Array) -> Array:
    """Hand-derived d(payload_pos)/dq, shape (3, 5)."""
    alpha, x, l, th1, th2 = q
    s1, c1, s2, c2 = np.sin(th1), np.cos(th1), np.sin(th2), np.cos(th2)
    r = [x + l * s1 * c2, l * s2, -l * c1 * c2]
    cols = [
        [-r[1], r[0], 0.0 * x],  # d/dalpha of Rz r is Rz (e_z x r)
        [1.0 + 0.0 * x, 0.0 * x, 0.0 * x],
        [s1 * c2, s2, -c1 * c2],
        [l * c1 * c2, 0.0 * x, l * s1 * c2],
        [-l * s1 * s2, l * c2, l * c1 * s2],
    ]
    return rot_z(alpha) @ np.array(cols).T


def trolley_jacobian(q: Array) -> Array:
    """Hand-derived d(trolley_pos)/dq, shape (3, 5)."""
    alpha, x = q[0], q[1]
    z = 0.0 * x
    cols = [[z, x, z], [1.0 + z, z, z], [z, z, z], [z, z, z], [z, z, z]]
    return rot_z(alpha) @ np.array(cols).T


def mass_matrix_a(q: Array, p: Array) -> Array:
    """M = m Jp^T Jp + Mt Jt^T Jt + J0 e0 e0^T (plain transposes: complex-step safe)."""
    m, Mt, J0 = p[0], p[1], p[2]
    Jp = payload_jacobian(q)
    Jt = trolley_jacobian(q)
    M = m * (Jp.T @ Jp) + Mt * (Jt.T @ Jt)
    M[0, 0] += J0
    return M


def potential(q: Array, p: Array) -> complex:
    """V = m g z_payload (the trolley and jib stay at height 0)."""
    return p[0] * p[3] * payload_pos(q)[2]


def complex_step(f: Callable[[Array], Array], q: Array, direction: Array) -> Array:
    """Directional derivative of a real-analytic f at q, exact to rounding."""
    return np.imag(f(q + 1j * CS_STEP * direction)) / CS_STEP


def gravity_a(q: Array, p: Array) -> Array:
    """G = dV/dq by complex step."""
    return np.array([complex_step(lambda z: potential(z, p), q, e) for e in np.eye(N)])


def bias_a(q: Array, qd: Array, p: Array) -> Array:
    """Euler-Lagrange bias h = Mdot qd - dT/dq + dV/dq, with dM/dq_i by complex step."""
    dM = [complex_step(lambda z: mass_matrix_a(z, p), q, e) for e in np.eye(N)]
    Mdot = sum(dM[i] * qd[i] for i in range(N))
    dT_dq = np.array([0.5 * qd @ dM[i] @ qd for i in range(N)])
    return Mdot @ qd - dT_dq + gravity_a(q, p)


# ------------------------------------------- reference B: positions only, d'Alembert


def velocity(pos: Callable[[Array], Array], q: Array, qd: Array) -> Array:
    """World velocity d/dt pos(q(t)) = J qd, by complex step along qd."""
    return complex_step(pos, q, qd)


def jacobian_cs(pos: Callable[[Array], Array], q: Array) -> Array:
    """Position Jacobian (3, 5) column by column by complex step."""
    return np.column_stack([complex_step(pos, q, e) for e in np.eye(N)])


def path_acceleration(pos: Callable[[Array], Array], q: Array, qd: Array) -> Array:
    """Jdot qd: the body's acceleration along q + t qd (qdd = 0), 4th-order central FD."""
    h = FD_STEP
    v = [velocity(pos, q + k * h * qd, qd) for k in (-2, -1, 1, 2)]
    return (v[0] - 8.0 * v[1] + 8.0 * v[2] - v[3]) / (12.0 * h)


def mass_matrix_b(q: Array, p: Array) -> Array:
    """M from complex-step Jacobians of the positions."""
    m, Mt, J0 = p[0], p[1], p[2]
    Jp = jacobian_cs(payload_pos, q)
    Jt = jacobian_cs(trolley_pos, q)
    M = m * Jp.T @ Jp + Mt * Jt.T @ Jt
    M[0, 0] += J0
    return M


def bias_b(q: Array, qd: Array, p: Array) -> Array:
    """d'Alembert: h = sum_b m_b J_b^T (Jdot_b qd) + J^T(-gravity force).

    The jib is a rigid body about a fixed axis with constant inertia J0, so it adds
    J0 alpha_dd to the first equation and nothing to the bias.
    """
    m, Mt, g = p[0], p[1], p[3]
    Jp = jacobian_cs(payload_pos, q)
    Jt = jacobian_cs(trolley_pos, q)
    ap = path_acceleration(payload_pos, q, qd)
    at = path_acceleration(trolley_pos, q, qd)
    weight = np.array([0.0, 0.0, -m * g])
    return m * Jp.T @ ap + Mt * Jt.T @ at - Jp.T @ weight


def energy_b(q: Array, qd: Array, p: Array) -> float:
    """T + V from the world velocities: m|vp|^2/2 + Mt|vt|^2/2 + J0 alpha_dot^2/2 + V."""
    m, Mt, J0, g = p
    vp = velocity(payload_pos, q, qd)
    vt = velocity(trolley_pos, q, qd)
    T = 0.5 * m * vp @ vp + 0.5 * Mt * vt @ vt + 0.5 * J0 * qd[0] ** 2
    return float(T + m * g * payload_pos(q)[2])


# --------------------------------------------------------------------------- states


def random_states(seed: int = 20240611) -> list[tuple[Array, Array, Array, Array]]:
    """(q, qd, p, tau) over the brief's ranges; g kept at 9.8."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(N_STATES):
        q = np.array(
            [
                rng.uniform(-np.pi, np.pi),
                rng.uniform(0.1, 1.5),
                rng.uniform(0.2, 2.0),
                rng.uniform(-1.2, 1.2),
                rng.uniform(-1.2, 1.2),
            ]
        )
        qd = rng.uniform(-2.0, 2.0, N)
        p = np.array([*rng.uniform(0.2, 10.0, 3), 9.8])
        tau = rng.uniform(-20.0, 20.0, N)
        out.append((q, qd, p, tau))
    return out


STATES = random_states()


def pkg_mass(q: Array, p: Array) -> Array:
    out = np.zeros((N, N))
    kernels.mass_matrix(q, p, out)
    return out


def pkg_bias(q: Array, qd: Array, p: Array) -> Array:
    out = np.zeros(N)
    kernels.bias(q, qd, p, out)
    return out


def pkg_gravity(q: Array, p: Array) -> Array:
    out = np.zeros(N)
    kernels.gravity(q, p, out)
    return out


def pkg_accelerations(q: Array, qd: Array, tau: Array, p: Array) -> tuple[bool, Array]:
    M, L, rhs, out = np.zeros((N, N)), np.zeros((N, N)), np.zeros(N), np.zeros(N)
    ok = kernels.accelerations(q, qd, tau, p, M, L, rhs, out)
    return bool(ok), out


def mismatch(name: str, k: int, q: Array, qd: Array, got: Array, ref: Array, tol: float) -> str:
    """Readable description of the entries of got and ref that differ by more than tol."""
    diff = np.abs(got - ref)
    bad = np.argwhere(diff > tol)
    entries = ", ".join(
        f"{tuple(int(i) for i in idx)}: pkg={got[tuple(idx)]:.12g} "
        f"ref={ref[tuple(idx)]:.12g} diff={diff[tuple(idx)]:.3g}"
        for idx in bad
    )
    return f"{name} state {k} q={q.tolist()} qd={qd.tolist()} tol={tol:.3g}: {entries}"


# Tolerances are on the absolute error scaled by the largest entry of the reference
# (entries such as M[0, 1] = -m l sin(theta2) can be tiny, so entry-wise relative error is
# meaningless).  Reference A and the package are both closed form evaluations of the same
# quantity: they can only differ by rounding, O(10) ulps of the largest term, so 1e-12 is
# honest with a wide margin.  Reference B carries a finite-difference error of about
# FD_STEP^4 * (5th path derivative) + eps / FD_STEP, i.e. ~1e-11 here; 1e-8 leaves room.
RTOL_EXACT = 1e-12
RTOL_FD = 1e-8


def scale(a: Array) -> float:
    return max(1.0, float(np.max(np.abs(a))))


# --------------------------------------------------------------------------- tests


def test_reference_jacobians_match_complex_step_of_positions() -> None:
    """Self-check: the hand Jacobians of reference A are those of the position functions."""
    for q, _, _, _ in STATES:
        np.testing.assert_allclose(payload_jacobian(q), jacobian_cs(payload_pos, q), atol=1e-13)
        np.testing.assert_allclose(trolley_jacobian(q), jacobian_cs(trolley_pos, q), atol=1e-13)


def test_references_agree_with_each_other() -> None:
    """Self-check: the Euler-Lagrange (A) and d'Alembert (B) references give the same h."""
    for q, qd, p, _ in STATES:
        ha, hb = bias_a(q, qd, p), bias_b(q, qd, p)
        np.testing.assert_allclose(hb, ha, rtol=0, atol=RTOL_FD * scale(ha))
        Ma, Mb = mass_matrix_a(q, p), mass_matrix_b(q, p)
        np.testing.assert_allclose(Mb, Ma, rtol=0, atol=RTOL_EXACT * scale(Ma))


def test_payload_position_matches_notes() -> None:
    """kernels.payload_position is Rz(alpha) [x + l s1 c2, l s2, -l c1 c2]."""
    out = np.zeros(3)
    for q, _, _, _ in STATES:
        kernels.payload_position(q, out)
        np.testing.assert_allclose(out, payload_pos(q), rtol=0, atol=1e-13)


def test_mass_matrix_matches_independent() -> None:
    """M(q) from the package equals the hand-derived J^T diag(masses) J + J0 e0 e0^T."""
    failures = []
    for k, (q, qd, p, _) in enumerate(STATES):
        got, ref = pkg_mass(q, p), mass_matrix_a(q, p)
        tol = RTOL_EXACT * scale(ref)
        if np.any(np.abs(got - ref) > tol):
            failures.append(mismatch("M", k, q, qd, got, ref, tol))
    assert not failures, "\n".join(failures)


def test_bias_matches_independent() -> None:
    """C(q, qd) qd + G(q) equals both references (A exactly, B to finite-difference error)."""
    failures = []
    for k, (q, qd, p, _) in enumerate(STATES):
        got = pkg_bias(q, qd, p)
        ref_a, ref_b = bias_a(q, qd, p), bias_b(q, qd, p)
        tol_a, tol_b = RTOL_EXACT * scale(ref_a), RTOL_FD * scale(ref_b)
        if np.any(np.abs(got - ref_a) > tol_a):
            failures.append(mismatch("h (Euler-Lagrange)", k, q, qd, got, ref_a, tol_a))
        if np.any(np.abs(got - ref_b) > tol_b):
            failures.append(mismatch("h (d'Alembert)", k, q, qd, got, ref_b, tol_b))
    assert not failures, "\n".join(failures)


def test_gravity_and_coriolis_split_matches_independent() -> None:
    """G(q) equals dV/dq, and C(q, qd) qd equals h - G from reference A."""
    failures = []
    C = np.zeros((N, N))
    for k, (q, qd, p, _) in enumerate(STATES):
        G_ref = gravity_a(q, p)
        G = pkg_gravity(q, p)
        tol = RTOL_EXACT * scale(G_ref)
        if np.any(np.abs(G - G_ref) > tol):
            failures.append(mismatch("G", k, q, qd, G, G_ref, tol))
        kernels.coriolis_matrix(q, qd, p, C)
        cqd_ref = bias_a(q, qd, p) - G_ref
        tol = RTOL_EXACT * max(scale(cqd_ref), scale(G_ref))
        if np.any(np.abs(C @ qd - cqd_ref) > tol):
            failures.append(mismatch("C qd", k, q, qd, C @ qd, cqd_ref, tol))
    assert not failures, "\n".join(failures)


def test_accelerations_match_independent_solve() -> None:
    """kernels.accelerations equals np.linalg.solve(M_indep, tau - h_indep).

    Both sides solve a linear system, so they may differ by ~cond(M) * eps relative to
    |qdd|; the tolerance is 100 * cond(M) * eps on top of the reference error.
    """
    failures = []
    for k, (q, qd, p, tau) in enumerate(STATES):
        M_ref = mass_matrix_a(q, p)
        qdd_ref = np.linalg.solve(M_ref, tau - bias_a(q, qd, p))
        ok, qdd = pkg_accelerations(q, qd, tau, p)
        if not ok:
            failures.append(f"qdd state {k}: accelerations() returned False")
            continue
        rtol = max(RTOL_EXACT, 100.0 * np.linalg.cond(M_ref) * np.finfo(float).eps)
        tol = rtol * scale(qdd_ref)
        if np.any(np.abs(qdd - qdd_ref) > tol):
            failures.append(mismatch("qdd", k, q, qd, qdd, qdd_ref, tol))
    assert not failures, "\n".join(failures)


def test_energy_matches_independent() -> None:
    """kernels.energy equals T + V from the world-frame velocities."""
    failures = []
    for k, (q, qd, p, _) in enumerate(STATES):
        got, ref = kernels.energy(q, qd, p), energy_b(q, qd, p)
        # T + V can nearly cancel, so scale by the size of the terms, not of the sum.
        size = 1.0 + 0.5 * qd @ mass_matrix_a(q, p) @ qd + abs(p[0] * p[3] * q[2])
        if abs(got - ref) > RTOL_EXACT * size:
            failures.append(f"E state {k}: pkg={got:.15g} ref={ref:.15g} diff={got - ref:.3g}")
    assert not failures, "\n".join(failures)


@pytest.mark.parametrize(
    "params",
    [np.array([1.0, 3.6, 6.8, 9.8]), np.array([2.5, 0.7, 11.0, 9.81])],
    ids=["table1", "other"],
)
@pytest.mark.parametrize("x", [0.1, 0.8, 1.5])
def test_hanging_at_rest_special_case(params: Array, x: float) -> None:
    """Payload hanging straight down, at rest: M and G by hand.

    M[1,1] = Mt + m, M[2,2] = m, M[0,0] = J0 + (Mt + m) x^2, G = [0, 0, -m g, 0, 0].
    """
    m, Mt, J0, g = params
    l = 1.3
    for alpha in (0.0, 0.9, -2.4):
        q = np.array([alpha, x, l, 0.0, 0.0])
        qd = np.zeros(N)
        M = pkg_mass(q, params)
        assert M[1, 1] == pytest.approx(Mt + m, rel=1e-14)
        assert M[2, 2] == pytest.approx(m, rel=1e-14)
        assert M[0, 0] == pytest.approx(J0 + (Mt + m) * x**2, rel=1e-14)
        # The rest of M by hand: theta1 moves the payload along the jib (like x), theta2
        # across it (like alpha at radius x), l vertically; every other pair is orthogonal.
        M_hand = np.diag([J0 + (Mt + m) * x**2, Mt + m, m, m * l**2, m * l**2])
        M_hand[1, 3] = M_hand[3, 1] = m * l
        M_hand[0, 4] = M_hand[4, 0] = m * l * x
        np.testing.assert_allclose(M, M_hand, rtol=1e-14, atol=1e-14)
        G_hand = np.array([0.0, 0.0, -m * g, 0.0, 0.0])
        np.testing.assert_allclose(pkg_gravity(q, params), G_hand, rtol=1e-14, atol=1e-14)
        np.testing.assert_allclose(pkg_bias(q, qd, params), G_hand, rtol=1e-14, atol=1e-14)
        assert kernels.energy(q, qd, params) == pytest.approx(-m * g * l, rel=1e-14)
