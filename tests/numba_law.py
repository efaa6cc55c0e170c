"""The user module of the ``kind = "numba"`` tests (test_python_controller.py and
test_user_code_failures.py), written to a ``law.py`` next to their scenarios.

One text for both files, because the engine compiles a copy of its loop per user function
(jibsway.engine.userloop), named by the function and its module file's contents: with
one text the copy compiles once, then loads from the compile cache, instead of once per
file (the compile is most of either file's time).
"""

from __future__ import annotations

LAW = """
import numba


@numba.njit
def helper_writes_two(s):
    s[1] = 1.0  # compiled without bounds checks: only the sentinels see this


def law(t, y, ref, p, s, u):
    # PD on each axis and an integral of the trolley error kept in s[0];
    # p = [7 gains, failure, t_fail, divisor, index]: from t_fail on, failure 1 raises,
    # 2 divides an integer by the divisor, 3 writes s[index]
    e_x = ref[1] - y[1]
    s[0] = s[0] + p[6] * e_x
    u[0] = p[0] * (ref[0] - y[0]) + p[1] * (ref[3] - y[5])
    u[1] = p[2] * e_x + p[3] * (ref[4] - y[6]) + s[0]
    u[2] = -9.8 + p[4] * (ref[2] - y[2]) + p[5] * (ref[5] - y[7])
    if t >= p[8]:
        mode = int(p[7])
        if mode == 1:
            raise ValueError("gain schedule ran out")
        if mode == 2:
            u[0] = 1 // int(p[9])
        if mode == 3:
            s[int(p[10])] = 1.0


compiled = numba.njit(law)


@numba.njit
def writes_s0(t, y, ref, p, s, u):
    s[0] = s[0] + 1.0
    u[2] = -9.8


@numba.njit
def reads_p3(t, y, ref, p, s, u):
    u[2] = -9.8 + p[3]


@numba.njit
def calls_a_helper(t, y, ref, p, s, u):
    helper_writes_two(s)
    u[2] = -9.8


class Hosted:
    '''The same law on the host path.'''

    def __init__(self, p, s0):
        self.p, self.s0 = list(p), list(s0)

    def reset(self, run):
        self.s = list(self.s0)

    def step(self, t, y, ref):
        u = [0.0, 0.0, 0.0]
        law(t, y, ref, self.p, self.s, u)
        return u
"""

NO_FAILURE = [0.0, 0.0, 0.0, 0.0]
"""The last four of ``p``: the law never fails."""
