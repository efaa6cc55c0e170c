"""The derived model: structure of M, C, G, the generated file, the linear solvers."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from jibsway.model import kernels
from jibsway.model.params import PlantParams

rng = np.random.default_rng(20261213)


def random_state(r: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    q = np.array(
        [
            r.uniform(-np.pi, np.pi),
            r.uniform(0.05, 2.0),
            r.uniform(0.1, 3.0),
            r.uniform(-1.3, 1.3),
            r.uniform(-1.3, 1.3),
        ]
    )
    qd = r.uniform(-2.0, 2.0, 5)
    p = np.array([r.uniform(0.1, 10), r.uniform(0.1, 10), r.uniform(0.1, 20), 9.81])
    return q, qd, p


def M_of(q: np.ndarray, p: np.ndarray) -> np.ndarray:
    out = np.empty((5, 5))
    kernels.mass_matrix(np.ascontiguousarray(q), p, out)
    return out


def C_of(q: np.ndarray, qd: np.ndarray, p: np.ndarray) -> np.ndarray:
    out = np.empty((5, 5))
    kernels.coriolis_matrix(np.ascontiguousarray(q), np.ascontiguousarray(qd), p, out)
    return out


def Mdot(q: np.ndarray, qd: np.ndarray, p: np.ndarray, h: float = 1e-6) -> np.ndarray:
    """dM/dt = sum_i dM/dq_i qd_i, by central differences along qd."""
    return (M_of(q + h * qd, p) - M_of(q - h * qd, p)) / (2 * h)


@settings(max_examples=200, deadline=None)
@given(
    x=st.floats(0.0, 3.0),
    l=st.floats(0.05, 5.0),
    th1=st.floats(-1.5, 1.5),
    th2=st.floats(-1.5, 1.5),
    m=st.floats(0.01, 100.0),
    Mt=st.floats(0.01, 100.0),
    J0=st.floats(0.01, 100.0),
)
def test_mass_matrix_symmetric_positive_definite(x, l, th1, th2, m, Mt, J0):
    M = M_of(np.array([0.3, x, l, th1, th2]), np.array([m, Mt, J0, 9.8]))
    assert np.array_equal(M, M.T)
    assert np.all(np.linalg.eigvalsh(M) > 0)


def test_skew_symmetry_of_Mdot_minus_2C():
    for _ in range(50):
        q, qd, p = random_state(rng)
        N = Mdot(q, qd, p) - 2 * C_of(q, qd, p)
        scale = np.abs(M_of(q, p)).max() * (1 + np.abs(qd).max())
        assert np.abs(N + N.T).max() < 1e-7 * scale
        assert abs(qd @ N @ qd) < 1e-7 * scale * (qd @ qd)


def test_bias_is_C_qd_plus_G():
    for _ in range(20):
        q, qd, p = random_state(rng)
        g = np.empty(5)
        kernels.gravity(q, p, g)
        h = np.empty(5)
        kernels.bias(q, qd, p, h)
        np.testing.assert_allclose(h, C_of(q, qd, p) @ qd + g, rtol=1e-12, atol=1e-12)


def appendix_a_mass_matrix(q: np.ndarray, p: np.ndarray) -> np.ndarray:
    """The entries printed in the paper's Appendix A, transcribed."""
    _, x, l, t1, t2 = q
    m, Mt, J0, _ = p
    S1, C1, S2, C2 = np.sin(t1), np.cos(t1), np.sin(t2), np.cos(t2)
    M = np.zeros((5, 5))
    M[0, 0] = (
        J0 + m * x**2 + Mt * x**2 + m * l**2 - m * l**2 * C1**2 * C2**2 + 2 * m * x * l * C2 * S1
    )
    M[0, 1] = M[1, 0] = -m * l * S2
    M[0, 2] = M[2, 0] = m * x * S2
    M[0, 3] = M[3, 0] = -m * l**2 * C1 * C2 * S2
    M[0, 4] = M[4, 0] = m * l**2 * S1 + m * x * l * C2
    M[1, 1] = Mt + m
    M[1, 2] = M[2, 1] = m * C2 * S1
    M[1, 3] = M[3, 1] = m * l * C1 * C2
    M[1, 4] = M[4, 1] = -m * l * S1 * S2
    M[2, 2] = m
    M[3, 3] = m * l**2 * C2**2
    M[4, 4] = m * l**2
    return M


def test_mass_matrix_equals_appendix_a():
    for _ in range(50):
        q, _, p = random_state(rng)
        np.testing.assert_allclose(M_of(q, p), appendix_a_mass_matrix(q, p), rtol=1e-12, atol=1e-12)


def test_gravity_equals_paper():
    for _ in range(20):
        q, _, p = random_state(rng)
        m, _, _, g = p
        _, _, l, t1, t2 = q
        expected = [
            0,
            0,
            -m * g * np.cos(t1) * np.cos(t2),
            m * g * l * np.sin(t1) * np.cos(t2),
            m * g * l * np.cos(t1) * np.sin(t2),
        ]
        out = np.empty(5)
        kernels.gravity(q, p, out)
        np.testing.assert_allclose(out, expected, rtol=1e-12, atol=1e-12)


def test_lower_right_block_is_diagonal_as_crane_solve_assumes():
    for _ in range(50):
        q, _, p = random_state(rng)
        M = M_of(q, p)
        assert M[2, 3] == M[2, 4] == M[3, 4] == 0.0


@pytest.mark.parametrize("solver", ["crane", "cholesky"])
def test_solvers_match_numpy(solver):
    for _ in range(50):
        q, _, p = random_state(rng)
        M = M_of(q, p)
        b = rng.normal(size=5)
        out = np.empty(5)
        if solver == "crane":
            assert kernels.crane_solve(M, b, out)
        else:
            assert kernels.cholesky_solve(M, b, np.empty((5, 5)), out)
        np.testing.assert_allclose(out, np.linalg.solve(M, b), rtol=1e-9, atol=1e-12)


def test_crane_inverse_matches_numpy_inverse():
    for _ in range(50):
        q, _, p = random_state(rng)
        M = M_of(q, p)
        out = np.empty(25)
        assert kernels.crane_inverse(M, out)
        np.testing.assert_allclose(out.reshape(5, 5), np.linalg.inv(M), rtol=1e-9, atol=1e-12)


def test_solver_refuses_indefinite_matrix():
    M = np.eye(5)
    M[3, 3] = 0.0
    assert not kernels.crane_solve(M, np.ones(5), np.empty(5))
    assert not kernels.crane_inverse(M, np.empty(25))
    assert not kernels.cholesky_solve(M, np.ones(5), np.empty((5, 5)), np.empty(5))


def test_energy_is_half_qd_M_qd_plus_V():
    for _ in range(20):
        q, qd, p = random_state(rng)
        V = -p[0] * p[3] * q[2] * np.cos(q[3]) * np.cos(q[4])
        expected = 0.5 * qd @ M_of(q, p) @ qd + V
        assert kernels.energy(q, qd, p) == pytest.approx(expected, rel=1e-12, abs=1e-12)


def test_friction_is_equation_9():
    f1, f2, eps = [2.0, 4.0, 3.0], [0.5, 0.7, 0.9], [0.01, 0.02, 0.03]
    qd = np.array([0.05, -0.2, 0.001, 9.0, 9.0])
    out = np.empty(3)
    kernels.friction(qd, np.array(f1 + f2 + eps + f1 + [0.05] * 3), out)
    for i in range(3):
        v = qd[i]
        assert out[i] == f1[i] * np.tanh(v / eps[i]) + f2[i] * abs(v) * v  # bit for bit: (9)
    # a Stribeck breakaway fs = 3 f1 at vs: near standstill the level is fs, far above it f1
    kernels.friction(
        np.array([0.02, 2.0, -0.02, 0, 0]),
        np.array(f1 + [0, 0, 0] + [1e-3] * 3 + [6.0, 12.0, 9.0] + [0.05] * 3),
        out,
    )
    assert out[0] == pytest.approx(2.0 + 4.0 * np.exp(-((0.02 / 0.05) ** 2)))
    assert out[1] == pytest.approx(4.0, rel=1e-6) and out[2] < -3.0 * np.exp(-0.16) * 2.9


def test_plant_params_validated_and_frozen():
    assert PlantParams().to_dict() == {"m": 1.0, "Mt": 3.6, "J0": 6.8, "g": 9.8}
    with pytest.raises(ValueError, match="m: must be > 0"):
        PlantParams(m=0.0)
    with pytest.raises(ValueError, match="J0: must be a number, got NaN"):
        PlantParams(J0=float("nan"))
    with pytest.raises(AttributeError):
        PlantParams().m = 2.0  # type: ignore[misc]


@pytest.mark.slow
def test_generated_module_is_what_the_derivation_produces():
    from jibsway.model import derive

    assert derive.GENERATED_PATH.read_text() == derive.generate()


@pytest.mark.slow
def test_generated_rigging_module_is_what_the_derivation_produces():
    from jibsway.model import derive

    assert derive.RIGGING_PATH.read_text() == derive.generate_rigging()
