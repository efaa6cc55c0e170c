"""Each metric on a trajectory whose answer is known by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from jibsway.analysis.metrics import (
    effort,
    input_settling_times,
    overshoot,
    reaching_times,
    residual_swing_deg,
    rms,
    settling_time,
    total_variation,
)
from jibsway.model.reference import AxisReference, Move, Reference

t = np.linspace(0.0, 10.0, 10001)


def test_settling_time_of_an_exponential_is_its_log_band():
    y = 1.0 - np.exp(-t)  # enters |y - 1| <= 0.02 at t = ln(50)
    assert settling_time(t, y, 1.0, 0.02) == pytest.approx(math.log(50.0), abs=1e-3)
    assert settling_time(t, np.ones_like(t), 1.0, 0.02) == 0.0
    assert math.isnan(settling_time(t, t, 1.0, 0.02))  # never settles: NaN


def test_reaching_times_use_2_percent_of_each_move():
    ref = Reference(
        AxisReference(0.0, (Move(1.0, 1.0),)),
        AxisReference(0.3, (Move(0.8, 1.0),)),
        AxisReference(0.5),
    )
    x = np.zeros((t.size, 10))
    x[:, 0] = 1.0 - np.exp(-t)  # band 0.02 -> ln 50
    x[:, 1] = 0.8 - 0.5 * np.exp(-2 * t)  # band 0.01 -> ln(50) / 2
    x[:, 2] = 0.5 + 0.02 * np.exp(-t)  # no move: the band is 0.02 absolute -> t = 0
    tr = reaching_times(t, x, ref)
    np.testing.assert_allclose(tr, [math.log(50), math.log(50) / 2, 0.0], atol=1e-3)


def test_input_settling_time_and_overshoot_and_residual_swing():
    u = np.zeros((t.size, 3))
    u[:, 0] = np.where(t < 4.0, 10.0, 0.0)  # peak 10, settles to 0 at t = 4
    u[:, 1] = 3.0
    u[:, 2] = -9.8 + np.exp(-t)
    tc = input_settling_times(t, u)
    assert tc[0] == pytest.approx(4.0, abs=1e-3) and tc[1] == 0.0
    final = -9.8 + math.exp(-10.0)
    band = 0.02 * abs(final)  # the peak magnitude is the final value here
    assert tc[2] == pytest.approx(-math.log(band + math.exp(-10.0)), abs=1e-3)
    drifting = np.zeros((t.size, 3))
    drifting[:, 0] = t  # never settles: only the last sample is "at its final value"
    drifting[:, 1] = np.where(t < 9.5, 0.0, 1.0)  # settles 0.5 s before the end: too late
    assert np.all(np.isnan(input_settling_times(t, drifting)[:2]))
    ref = Reference(
        AxisReference(0.0, (Move(1.0, 1.0),)),
        AxisReference(0.5, (Move(0.2, 1.0),)),
        AxisReference(0.5),
    )
    x = np.zeros((t.size, 10))
    x[:, 0] = 1.0 + 0.1 * np.sin(t) * np.exp(-t)
    x[:, 1] = 0.2 - 0.05 * np.sin(t) * np.exp(-t)  # moving down: overshoot is below 0.2
    x[:, 2] = 0.5
    ov = overshoot(x, ref)
    peak = math.sin(math.pi / 4) * math.exp(-math.pi / 4)  # max of sin(t) e^-t at t = pi/4
    np.testing.assert_allclose(ov[:2], [0.1 * peak, 0.05 * peak], rtol=1e-6)
    x[:, 3] = np.radians(np.where(t < 5, 3.0, 0.5))
    x[:, 4] = np.radians(-2.0 * np.exp(-t))
    r1, r2 = residual_swing_deg(t, x, 5.0)
    assert r1 == pytest.approx(0.5) and r2 == pytest.approx(2.0 * math.exp(-5.0), rel=1e-9)


def test_rms_effort_and_total_variation():
    u = np.zeros((t.size, 3))
    u[:, 0] = np.sin(2 * np.pi * t)  # rms 1/sqrt(2), effort 5, variation 4 per period
    u[:, 1] = 2.0
    u[:, 2] = np.where(t < 5, 1.0, -1.0)
    assert rms(t, u)[0] == pytest.approx(1 / math.sqrt(2), rel=1e-4)
    np.testing.assert_allclose(effort(t, u), [5.0, 40.0, 10.0], rtol=1e-3)
    np.testing.assert_allclose(total_variation(u), [40.0, 0.0, 2.0], rtol=1e-3)


def test_final_errors_and_largest_swing():
    from jibsway.analysis.metrics import final_errors, max_swing_deg

    x = np.zeros((t.size, 10))
    x[:, 0] = np.radians(45.0) - 0.001 * np.exp(-t)
    x[:, 1] = 0.8 + 0.002
    x[:, 2] = 1.0
    x[:, 3] = np.radians(2.5) * np.sin(3 * t) * np.exp(-0.1 * t)
    x[:, 4] = -np.radians(4.0) * (t == 2.0)
    err = final_errors(x, np.array([np.radians(45.0), 0.8, 1.0]))
    np.testing.assert_allclose(err, [-0.001 * math.exp(-10.0), 0.002, 0.0], atol=1e-15)
    th1, th2 = max_swing_deg(x)
    t_peak = math.atan(30.0) / 3.0  # d/dt sin(3t) e^(-t/10) = 0
    assert th1 == pytest.approx(2.5 * math.sin(3 * t_peak) * math.exp(-0.1 * t_peak), rel=1e-5)
    assert th2 == pytest.approx(4.0)


def _settled_case() -> tuple[Reference, np.ndarray]:
    """Three axes over 0-10 s whose settled flags are known by hand.

    Bands (2 % of each move): alpha 0.02 rad, x 0.01 m, l 0.01 m; the speed limit is a
    tenth per second of the band (0.002 rad/s, 0.001 m/s, 0.001 m/s) and of the final error
    (at least 1 % of the band: 2e-5 rad/s, 1e-5 m/s, 1e-5 m/s).
    """
    ref = Reference(
        AxisReference(0.0, (Move(1.0, 1.0),)),
        AxisReference(0.3, (Move(0.8, 1.0),)),
        AxisReference(0.5, (Move(1.0, 1.0),)),
    )
    x = np.zeros((t.size, 10))
    x[:, 0] = 1.0 - np.exp(-2 * t)  # at 9 s: error 1.5e-8, speed 3e-8: settled
    x[:, 5] = 2 * np.exp(-2 * t)
    x[:, 1] = 0.8 + 0.018 * (t - 9.5)  # sweeps through its band at 0.018 m/s: not settled
    x[:, 6] = 0.018
    x[:, 2] = 1.0 + 0.05  # stalled 5 band-widths off: settled, a steady-state error
    return ref, x


def test_settled_means_steady_over_the_last_second_not_at_the_target():
    from jibsway.analysis.metrics import settled

    ref, x = _settled_case()
    np.testing.assert_array_equal(settled(t, x, ref), [True, False, True])
    # far from the target the speed limit is a tenth of the band per second, inclusive
    for speed, expected in ((0.9e-3, True), (1.1e-3, False)):
        y = x.copy()
        y[:, 1] = 0.85 + speed * (t - 9.5)
        y[:, 6] = speed
        assert settled(t, y, ref)[1] == expected, speed
    # near it, a tenth of the final error per second: a trolley 3.06 mm off (a third of its
    # band) still closing at 0.69 mm/s is a transient, not a steady-state error of 3.06 mm,
    # although it moves slower than a tenth of the band per second
    y = x.copy()
    y[:, 1] = 0.8 + 0.00306 + 0.00069 * (10.0 - t)
    y[:, 6] = -0.00069
    assert not settled(t, y, ref)[1]
    y[:, 1] = 0.8 + 0.00306 + 0.00029 * (10.0 - t)  # 0.29 mm/s: under a tenth of 3.06 mm
    y[:, 6] = -0.00029
    assert settled(t, y, ref)[1]
    # an approach with a time constant of 1 s, 4.5e-5 rad off at the end (a fifth of 1 % of
    # the band): its final error is no steady-state error either
    y = x.copy()
    y[:, 0] = 1.0 - np.exp(-t)
    y[:, 5] = np.exp(-t)
    assert not settled(t, y, ref)[0]
    # a slow creep far from the target, 0.5 mm/s: settled (its error is steady to 0.5 mm/s)
    y = x.copy()
    y[:, 2] = 1.05 - 0.0005 * t
    y[:, 7] = -0.0005
    assert settled(t, y, ref)[2]
    # a jump of more than the band in the last second (standing still otherwise): not settled
    y = x.copy()
    y[:, 2] = np.where(t < 9.1, 1.05, 1.0)
    assert not settled(t, y, ref)[2]
    y[:, 2] = np.where(t < 8.9, 1.05, 1.0)  # the jump is more than 1 s before the end
    assert settled(t, y, ref)[2]
    # a slow exponential approach, two band-widths from its final value one second before
    # the end and still moving at 1.1 bands per second at the end: not settled
    y = x.copy()
    y[:, 0] = 1.0 - 0.06 * np.exp(-(t - 9.0) * 1.1)
    y[:, 5] = 0.066 * np.exp(-(t - 9.0) * 1.1)
    assert not settled(t, y, ref)[0]
    # a run shorter than the hold time cannot have settled
    short = t <= 0.5
    still = np.tile([1.0, 0.8, 1.0, 0, 0, 0, 0, 0, 0, 0], (int(short.sum()), 1))
    assert not np.any(settled(t[short], still, ref))


def test_settled_flags_are_the_same_in_the_compiled_metrics():
    from jibsway.engine.metrics_kernel import N_METRICS, table2_metrics, to_row

    ref, x = _settled_case()
    u = np.zeros((t.size, 3))
    row = np.zeros(N_METRICS)
    dt = float(t[1] - t[0])
    table2_metrics(dt, t.size, x, u, ref.targets(), ref.starts(), ref.end_time, row)
    got = to_row(row)
    assert [got["settled_alpha"], got["settled_x"], got["settled_l"]] == [1.0, 0.0, 1.0]
    from jibsway.analysis.metrics import settled

    for n in (1000, 1001, 2000):  # 0.999 s is shorter than HOLD; 1 s and 2 s are not
        row[:] = 0.0
        table2_metrics(dt, n, x, u, ref.targets(), ref.starts(), ref.end_time, row)
        flags = [to_row(row)[f"settled_{a}"] for a in ("alpha", "x", "l")]
        assert flags == [float(f) for f in settled(t[:n], x[:n], ref)], n
    # the bound relative to the final error: a trolley closing at 0.69 or 0.29 mm/s, 3.06 mm off
    for speed, expected in ((0.00069, 0.0), (0.00029, 1.0)):
        y = x.copy()
        y[:, 1] = 0.8 + 0.00306 + speed * (10.0 - t)
        y[:, 6] = -speed
        row[:] = 0.0
        table2_metrics(dt, t.size, y, u, ref.targets(), ref.starts(), ref.end_time, row)
        assert to_row(row)["settled_x"] == expected == float(settled(t, y, ref)[1]), speed
