"""The table of values the plant and the controller share within a stage (model/kernels.py).

It hands a caller the sine, cosine or tanh another caller computed of the same argument,
so it must give exactly what the C library gives, whatever the table held before: these
tests compare with ``math`` bit for bit, after the table was filled with other arguments,
with ``-0.0`` after ``0.0``, and with NaN.  (The golden record, tests/test_golden.py,
shows that every shipped scenario kept its numbers to the bit.)
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from jibsway.model import kernels
from jibsway.model.kernels import SHARED, matrix_scratch

finite = st.floats(-50.0, 50.0, allow_nan=False)


def _bits(x: float) -> int:
    return int(np.float64(x).view(np.int64))


def _same(a: float, b: float) -> bool:
    return _bits(a) == _bits(b) or (math.isnan(a) and math.isnan(b))


@given(st.lists(st.floats(allow_nan=True, allow_infinity=False, width=64), min_size=1))
@settings(max_examples=200, deadline=None)
def test_the_shared_sines_cosines_and_tanh_are_the_c_library_s(xs: list[float]) -> None:
    table = matrix_scratch()[SHARED]
    for x in [*xs, *xs[::-1]]:  # every value twice: once computed, once from the table
        for row in (0, 1):
            s, c = kernels.shared_sincos(x, table, row)
            assert _same(s, math.sin(x)) and _same(c, math.cos(x)), x
        for axis in range(3):
            assert _same(kernels.shared_tanh(x, table, axis), math.tanh(x)), x


def test_minus_zero_is_not_taken_for_zero() -> None:
    table = matrix_scratch()[SHARED]
    assert _bits(kernels.shared_sincos(0.0, table, 0)[0]) == _bits(0.0)
    assert _bits(kernels.shared_sincos(-0.0, table, 0)[0]) == _bits(-0.0)
    assert _bits(kernels.shared_tanh(0.0, table, 1)) == _bits(0.0)
    assert _bits(kernels.shared_tanh(-0.0, table, 1)) == _bits(-0.0)


def test_a_fresh_table_matches_no_argument() -> None:
    table = matrix_scratch()[SHARED]
    assert np.isnan(table).all()  # NaN == anything is False: the first call computes
    assert kernels.shared_tanh(0.3, table, 0) == math.tanh(0.3)


@given(
    st.tuples(finite, st.floats(0.0, 3.0), st.floats(0.1, 3.0), finite, finite),
    st.tuples(finite, finite, finite, finite, finite),
)
@settings(max_examples=200, deadline=None)
def test_mass_bias_and_friction_from_the_table_are_the_generated_ones(q, qd) -> None:
    """The plant's M, C qd + G and friction with the table, stale or filled by another
    caller's angles, against the generated functions that call the C library."""
    q = np.array(q)
    qd = np.array(qd)
    p = np.array([1.2, 10.0, 5.0, 9.81])
    fr = np.array(
        [20.0, 30.0, 40.0, 5.0, 6.0, 7.0, 0.01, 0.01, 0.02, 25.0, 30.0, 45.0, 0.05, 0.05, 0.1]
    )
    M_ref, h_ref = np.zeros((5, 5)), np.zeros(5)
    kernels.mass_and_bias(q, qd, p, M_ref, h_ref)
    f_ref = np.zeros(3)
    kernels.friction(qd, fr, f_ref)
    table = matrix_scratch()[SHARED]
    for fill in ((q[3] + 1.0, q[4] - 1.0, qd[:3] + 1.0), (q[3], q[4], qd[:3] / fr[6:9])):
        kernels.shared_sincos(fill[0], table, 0)  # stale, then the same values
        kernels.shared_sincos(fill[1], table, 1)
        for i in range(3):
            kernels.shared_tanh(fill[2][i], table, i)
        M, h, f = np.full((5, 5), np.nan), np.zeros(5), np.zeros(3)
        kernels.mass_and_bias_shared(q, qd, p, table, M, h)
        kernels.friction_shared(qd, fr, table, f)
        np.testing.assert_array_equal(M.view(np.int64), M_ref.view(np.int64))
        np.testing.assert_array_equal(h.view(np.int64), h_ref.view(np.int64))
        np.testing.assert_array_equal(f.view(np.int64), f_ref.view(np.int64))


def test_a_short_matrix_scratch_is_refused_not_written_past() -> None:
    import pytest

    from jibsway.controllers import RASMC
    from jibsway.controllers.dispatch import controller_eval

    ctrl = RASMC()
    io = np.zeros(ctrl.io_length)
    with pytest.raises(ValueError, match="matrix_scratch"):
        controller_eval(ctrl.kind_id, ctrl.params_array(), io, np.zeros((2, 5, 5)))
    controller_eval(ctrl.kind_id, ctrl.params_array(), io, matrix_scratch())  # the right one
