"""References (7), disturbance parts and the paper's LQR gains."""

from __future__ import annotations

import math

import numpy as np
import pytest

from jibsway.errors import InputError
from jibsway.model.disturbance import Disturbance, DisturbancePart
from jibsway.model.linearize import holding_input, linearize, lqr
from jibsway.model.params import PlantParams
from jibsway.model.reference import AxisReference, Move, Reference


def single(start: float, target: float, t_d: float, t_start: float = 0.0) -> Reference:
    still = AxisReference(0.0)
    return Reference(AxisReference(start, (Move(target, t_d, t_start),)), still, still)


def test_cycloid_meets_conditions_4_to_6():
    ref = single(0.3, 0.8, 5.0)
    at = ref.evaluate([0.0, 5.0, 7.0])
    assert at[0, 0] == 0.3 and at[0, 3] == 0.0 and at[0, 6] == 0.0  # (6)
    for row in at[1:]:
        assert row[0] == pytest.approx(0.8) and row[3] == pytest.approx(0.0, abs=1e-15)  # (4)
        assert row[6] == pytest.approx(0.0, abs=1e-12)
    mid = ref.evaluate(2.5)[0]
    assert mid[0] == pytest.approx(0.55)  # symmetric: halfway at t_d / 2
    assert mid[3] == pytest.approx(2 * 0.5 / 5.0)  # peak speed 2 (q_d - q_0) / t_d


def test_cycloid_derivatives_are_exact():
    ref = single(-0.2, 1.1, 3.0, t_start=0.5)
    t = np.linspace(0.51, 3.49, 50)
    h = 1e-5
    r = ref.evaluate(t)
    rp, rm = ref.evaluate(t + h), ref.evaluate(t - h)
    np.testing.assert_allclose(r[:, 3], (rp[:, 0] - rm[:, 0]) / (2 * h), atol=1e-8)
    np.testing.assert_allclose(r[:, 6], (rp[:, 3] - rm[:, 3]) / (2 * h), atol=1e-7)


def test_sequence_of_moves_is_continuous_and_chains_targets():
    axis = AxisReference(0.0, (Move(1.0, 2.0), Move(-0.5, 1.0, t_start=3.0)))
    ref = Reference(axis, AxisReference(0.3), AxisReference(0.5))
    t = np.linspace(0, 5, 5001)
    r = ref.evaluate(t)
    assert np.abs(np.diff(r[:, 0])).max() < 1e-2
    assert r[2500, 0] == pytest.approx(1.0)  # resting between the moves
    assert r[-1, 0] == pytest.approx(-0.5) and ref.targets()[0] == -0.5
    assert ref.end_time == 4.0
    with pytest.raises(InputError, match="end of the previous move"):
        AxisReference(0.0, (Move(1.0, 2.0), Move(0.0, 1.0, t_start=1.0)))


def test_disturbance_kinds_and_windows():
    parts = (
        DisturbancePart(dof="alpha", kind="constant", value=2.0, start=1.0, end=2.0),
        DisturbancePart(dof="x", kind="step", amplitude=-3.0, start=0.5),
        DisturbancePart(
            dof="l", kind="sine", amplitude=1.5, frequency=2.0, phase=math.pi / 2, offset=0.1
        ),
        DisturbancePart(dof="theta1", kind="pulse", amplitude=4.0, period=1.0, width=0.25),
    )
    t = np.array([0.0, 0.5, 1.0, 1.1, 2.0, 2.3])
    D = Disturbance(parts).evaluate(t)
    assert list(D[:, 0]) == [0, 0, 2.0, 2.0, 0, 0]
    assert list(D[:, 1]) == [0, -3.0, -3.0, -3.0, -3.0, -3.0]
    # sin(x + pi/2) = cos(x)
    np.testing.assert_allclose(D[:, 2], 1.5 * np.cos(2 * np.pi * 2.0 * t) + 0.1)
    assert list(D[:, 3]) == [4.0, 0, 4.0, 4.0, 4.0, 0.0]
    assert np.all(D[:, 4] == 0)


def test_band_limited_noise_has_its_rms_band_and_seed():
    part = DisturbancePart(dof="x", kind="noise", rms=0.7, f_low=1.0, f_high=3.0, seed=11)
    t = np.arange(0, 200, 0.01)
    y = Disturbance((part,)).evaluate(t)[:, 1]
    assert np.sqrt(np.mean(y**2)) == pytest.approx(0.7, rel=0.05)
    spec = np.abs(np.fft.rfft(y)) ** 2
    f = np.fft.rfftfreq(t.size, 0.01)
    in_band = spec[(f >= 0.95) & (f <= 3.05)].sum()
    assert in_band / spec.sum() > 0.99
    again = Disturbance((part,)).evaluate(t)[:, 1]
    other = Disturbance(
        (DisturbancePart(dof="x", kind="noise", rms=0.7, f_low=1.0, f_high=3.0, seed=12),)
    ).evaluate(t)[:, 1]
    assert np.array_equal(y, again) and not np.array_equal(y, other)


def test_holding_input_at_the_target_is_minus_m_g():
    np.testing.assert_allclose(
        holding_input(np.array([0.8, 0.8, 1.0, 0, 0]), PlantParams()), [0, 0, -9.8]
    )


def test_linearization_reproduces_the_papers_lqr_gains():
    """PAPER-NOTES: Q, R and the model linearized at the target give (48)-(50) to 2 decimals."""
    lin = linearize(np.array([math.radians(45.0), 0.8, 1.0, 0.0, 0.0])).reordered()
    Q = np.diag([1000.0, 1, 1000, 1, 500, 1, 5, 1, 5, 1])
    K = lqr(lin.A, lin.B, Q, np.eye(3))
    printed = np.zeros((3, 10))
    # state order [e_a, de_a, e_x, de_x, e_l, de_l, th1, dth1, th2, dth2]
    printed[0, [0, 1, 8, 9]] = [31.62, 24.89, -0.41, 0.92]
    printed[1, [2, 3, 6, 7]] = [31.62, 16.83, 1.33, 2.00]
    printed[2, [4, 5]] = [22.36, 6.76]
    assert np.array_equal(np.round(K, 2) + 0.0, printed)


def test_linearization_eigenvalues_are_the_pendulum():
    lin = linearize(np.array([0.0, 0.8, 1.0, 0.0, 0.0]))
    eig = lin.eigenvalues()
    # undamped oscillators only (plus integrators of the free actuated axes)
    assert np.abs(eig.real).max() < 1e-6
    assert np.abs(eig.imag).max() > 3.0
