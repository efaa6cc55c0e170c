"""Hard end stops as buffers: a unilateral spring-damper past a travel limit.

A buffer acts on one generalized coordinate ``v`` (the trolley position ``x`` [m] or the
rope length ``l`` [m]) once it has passed a limit of the events table
(:meth:`jibsway.engine.events.Limits.table`, its rows :data:`EVENT_ROWS` and columns
:data:`EVENT_COLUMNS` ``[action, low, high, stiffness, damping]``).  Past the upper limit
the penetration is ``p = v - high``, past the lower one ``p = low - v``; the buffer pushes
back with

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
from .layout import Layout

EVENT_ROWS = Layout(
    "event_table.rows",
    ("slack_rope", 1, "the rope's tension [N]: below 0 the rope would push"),
    ("rope_length", 1, "the rope length l [m]"),
    ("trolley_range", 1, "the trolley position x [m]"),
    ("swing", 1, "the larger swing angle [rad]"),
    ("diverged", 1, "the largest generalized speed [m/s, rad/s]"),
)
"""The rows of the events table (:meth:`jibsway.engine.events.Limits.table`) and of the
kernels' record, one per event, in the order of :data:`jibsway.engine.events.EVENTS`."""
EVENT_COLUMNS = Layout(
    "event_table",
    ("action", 1, "the action's id, the index in ACTIONS"),
    ("low", 1, "the lower bound"),
    ("high", 1, "the upper bound"),
    ("stiffness", 1, "a buffer's stiffness [N/m], 0 but in a row set to buffer"),
    ("damping", 1, "a buffer's damping [N s/m], 0 but in a row set to buffer"),
)
"""The columns of a row of the events table."""
ACTIONS = ("off", "warn", "stop", "buffer")
"""What a crossed limit does (:mod:`jibsway.engine.events`); the action column holds the
index here."""
ACTION_BUFFER = float(ACTIONS.index("buffer"))
"""The action column of the events table for ``buffer``."""
ROW_ROPE = EVENT_ROWS["rope_length"]
"""The row of the rope length ``l`` in the events table (``rope_length``)."""
ROW_TROLLEY = EVENT_ROWS["trolley_range"]
"""The row of the trolley position ``x`` in the events table (``trolley_range``)."""
COL_ACTION = EVENT_COLUMNS["action"]
COL_LOW = EVENT_COLUMNS["low"]
COL_HIGH = EVENT_COLUMNS["high"]
COL_STIFFNESS = EVENT_COLUMNS["stiffness"]
COL_DAMPING = EVENT_COLUMNS["damping"]


@kernel(force_inline=True)
def buffer_force(v: float, vd: float, ev: np.ndarray, row: int) -> float:
    """The buffer's generalized force [N] on coordinate ``v`` [m] moving at ``vd`` [m/s],
    from row ``row`` of the events table ``ev``: 0 inside ``[low, high]``, else the push
    ``max(0, k p + c dp/dt)`` back towards the range (see the module)."""
    hi = ev[row, COL_HIGH]
    lo = ev[row, COL_LOW]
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
    if ev[row, COL_ACTION] != ACTION_BUFFER:
        return np.zeros(np.shape(v))
    lo, hi = ev[row, COL_LOW], ev[row, COL_HIGH]
    k, c = ev[row, COL_STIFFNESS], ev[row, COL_DAMPING]
    up = np.maximum(k * (v - hi) + c * vd, 0.0)
    down = np.maximum(k * (lo - v) - c * vd, 0.0)
    return np.where(v > hi, -up, np.where(v < lo, down, 0.0))
