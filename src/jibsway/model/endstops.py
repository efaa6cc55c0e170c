"""Hard end stops as buffers: a unilateral spring-damper past a travel limit.

A buffer acts on one generalized coordinate ``v`` (the trolley position ``x`` [m] or the
rope length ``l`` [m]) once it has passed a limit of the events table
(:meth:`jibsway.engine.events.Limits.table`, row ``[action, low, high, stiffness,
damping]``).  Past the upper limit the penetration is ``p = v - high``, past the lower one
``p = low - v``; the buffer pushes back with

``F = max(0, k p + c dp/dt)``

(stiffness ``k`` [N/m], damping ``c`` [N s/m]): it only pushes, so on the way out, when
the damper would pull, the force is zero (no glue).  It stores ``k p^2 / 2`` and
dissipates ``F dp/dt - k p dp/dt >= 0``: ``c (dp/dt)^2`` while it pushes, ``-k p dp/dt``
once it lets go of the coordinate faster than the spring relaxes.

Written in the subset of Python that numba compiles and CPython runs alike (the FMU
carries it with :func:`jibsway.model.rhs.plant_rhs`).
"""

from __future__ import annotations

import numpy as np

from .._jit import kernel

ACTION_BUFFER = 3.0
"""The action column of the events table for ``buffer`` (``off``, ``warn``, ``stop`` are 0,
1, 2: :data:`jibsway.engine.events.ACTIONS`)."""
ROW_ROPE = 1
"""The row of the rope length ``l`` in the events table (``rope_length``)."""
ROW_TROLLEY = 2
"""The row of the trolley position ``x`` in the events table (``trolley_range``)."""
COL_STIFFNESS = 3
COL_DAMPING = 4


@kernel(inline=True)
def buffer_force(v: float, vd: float, ev: np.ndarray, row: int) -> float:
    """The buffer's generalized force [N] on coordinate ``v`` [m] moving at ``vd`` [m/s],
    from row ``row`` of the events table ``ev``: 0 inside ``[low, high]``, else the push
    ``max(0, k p + c dp/dt)`` back towards the range (see the module)."""
    hi = ev[row, 2]
    lo = ev[row, 1]
    if v > hi:
        f = ev[row, COL_STIFFNESS] * (v - hi) + ev[row, COL_DAMPING] * vd
        return -f if f > 0.0 else 0.0
    if v < lo:
        f = ev[row, COL_STIFFNESS] * (lo - v) - ev[row, COL_DAMPING] * vd
        return f if f > 0.0 else 0.0
    return 0.0


def buffer_forces(v: np.ndarray, vd: np.ndarray, ev: np.ndarray, row: int) -> np.ndarray:
    """:func:`buffer_force` on arrays of ``v`` [m] and ``vd`` [m/s] (for the trajectory's
    derived columns): 0 where the row's action is not ``buffer``."""
    if ev[row, 0] != ACTION_BUFFER:
        return np.zeros(np.shape(v))
    lo, hi, k, c = ev[row, 1], ev[row, 2], ev[row, COL_STIFFNESS], ev[row, COL_DAMPING]
    up = np.maximum(k * (v - hi) + c * vd, 0.0)
    down = np.maximum(k * (lo - v) - c * vd, 0.0)
    return np.where(v > hi, -up, np.where(v < lo, down, 0.0))
