"""Physical limits as events: named, timed, configurable as ``off``, ``warn`` or ``stop``.

Checked at every step, on the state and the applied inputs at the start of the step:

=================  ==========================================  ============================
event              quantity                                    violated when
=================  ==========================================  ============================
``slack_rope``     tension ``-(Fl - F_l + D_l + B_l)`` (+)     below 0: the rope would push
``rope_length``    rope length ``l`` [m]                       outside [``l_min``, ``l_max``]
``trolley_range``  trolley position ``x`` [m]                  outside [``x_min``, ``x_max``]
``swing``          ``max(|theta1|, |theta2|)`` [rad] (*)       above ``swing_warn`` (limit)
``diverged``       largest generalized speed [m/s, rad/s]      above ``max_rate``
=================  ==========================================  ============================

(+) [N], ``B_l`` the rope's end buffer; with a hoist drive train ``Fl`` is the drum's pull
after the train (:func:`jibsway.engine.rk4.rope_side_input`).
(*) With a hook and sling, the sling's ``|phi1|``, ``|phi2|`` too: the payload's own swing.

The paper's Section 4.1 names the rope limits ``l_l`` and ``l_u`` without values; the
defaults here fit its task (0.5 m to 1.0 m).  The hard domain stops of the model
(``l <= 0``, ``|theta2| >= 89 deg``, non-finite values) stay as they are.

By default ``slack_rope``, ``swing`` and ``diverged`` stop the run, and a stop by
``slack_rope`` or ``swing`` has a status of its own (``slack_rope``, ``swing``).  The rope
is rigid in the model and the hoist force acts on ``l`` both ways, so past the slack point
the plant would push the payload down through the rope: the run stops there, with the
trajectory kept up to it.  The swing limit, 30 deg, is where a lift has failed: an operator
stops the crane long before the load swings that far (the anti-sway controllers promise a
few degrees), and a load at 30 deg on a 1 m rope is half a metre off the hook's vertical.
``warn`` keeps either run going, for study; such a run is never counted as reached
(:mod:`jibsway.analysis.verdict`).

Actions: ``off`` (not checked), ``warn`` (recorded, the run goes on), ``stop`` (recorded,
the run stops there) and, for ``rope_length`` and ``trolley_range`` only, ``buffer``: the
limit is a hard end stop, a unilateral spring-damper (:mod:`jibsway.model.endstops`) that
pushes the trolley (or the hoist's rope length) back once it passes the limit; the event
is recorded as ``warn`` records it (first time, value, count) and the run goes on.  A
buffer's stiffness [N/m] and damping [N s/m] default to a buffer of natural frequency
:data:`BUFFER_FREQUENCY` and damping ratio :data:`BUFFER_DAMPING_RATIO` on the mass it
stops (trolley and payload, ``Mt + m``, for the trolley; the payload ``m`` for the rope).
The stiff buffer is the run's fastest mode: :meth:`Limits.table` refuses a step ``dt``
outside RK4's stability region for it (:func:`rk4_step_bound`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._validate import choice, nonnegative, positive, real
from ..errors import InputError
from ..model import endstops
from ..model.params import PlantParams

EVENTS = tuple(endstops.EVENT_ROWS.offsets)
"""The events, in the order of the events table's rows
(:data:`jibsway.model.endstops.EVENT_ROWS`)."""
ACTIONS = endstops.ACTIONS
ACTION_ID = {a: i for i, a in enumerate(ACTIONS)}
BUFFERED = ("rope_length", "trolley_range")
"""The events whose limit can be a buffer (the others are not travel limits)."""
# the rows of the events table (Limits.table) and of the kernels' record, by name
EV_SLACK_ROPE = endstops.EVENT_ROWS["slack_rope"]
EV_ROPE_LENGTH = endstops.EVENT_ROWS["rope_length"]
EV_TROLLEY_RANGE = endstops.EVENT_ROWS["trolley_range"]
EV_SWING = endstops.EVENT_ROWS["swing"]
EV_DIVERGED = endstops.EVENT_ROWS["diverged"]
ACTION_STOP = float(ACTION_ID["stop"])  # the action column of the table, as the kernels read it
ACTION_BUFFER = endstops.ACTION_BUFFER
TABLE_COLUMNS = tuple(endstops.EVENT_COLUMNS.offsets)
"""The columns of :meth:`Limits.table` (:data:`jibsway.model.endstops.EVENT_COLUMNS`);
stiffness [N/m] and damping [N s/m] are 0 but in a row set to ``buffer``."""
BUFFER_FREQUENCY = 10.0
"""Default natural frequency of a buffer on the mass it stops [Hz].  Elastomer and cellular
buffers of cranes stop the trolley in a contact of a few tens of milliseconds (a half
period of 50 ms at 10 Hz): at the paper's 0.3 m/s a stroke of ``v / omega`` = 5 mm."""
BUFFER_DAMPING_RATIO = 0.3
"""Default damping ratio of a buffer: a rebound of ``exp(-pi zeta / sqrt(1 - zeta^2))``
= 37 % of the impact speed (14 % of the energy), as elastomer buffers give back."""

UNITS = {
    "slack_rope": "N",
    "rope_length": "m",
    "trolley_range": "m",
    "swing": "rad",
    "diverged": "m/s or rad/s",
}


@dataclass(frozen=True)
class Limits:
    """Limits and what to do when each is crossed.

    Parameters
    ----------
    l_min, l_max
        Rope-length limits ``l_l``, ``l_u`` [m]; defaults 0.1 and 2.0.
    x_min, x_max
        Trolley travel along the jib [m]; defaults 0.05 and 1.5.
    swing_warn
        The swing limit [rad]: larger ``|theta1|`` or ``|theta2|`` is a failed lift; default
        30 deg (the module docstring says why).
    max_rate
        A generalized speed above this means the run has diverged [m/s, rad/s]; default 100.
    actions
        Action per event, in the order of :data:`EVENTS`: ``stop`` for ``slack_rope``,
        ``swing`` and ``diverged``, ``warn`` for ``rope_length`` and ``trolley_range``;
        ``buffer`` is allowed for those two only.
    trolley_stiffness, trolley_damping
        The trolley's end buffers at ``x_min`` and ``x_max``: stiffness [N/m] (> 0) and
        damping [N s/m] (>= 0); None: from the masses (the module docstring says how).
        Used when ``trolley_range`` is ``buffer``.
    rope_stiffness, rope_damping
        The hoist's end buffers at ``l_min`` (the hook block at the trolley) and ``l_max``
        (the drum's end), the same way; used when ``rope_length`` is ``buffer``.
    """

    l_min: float = 0.1
    l_max: float = 2.0
    x_min: float = 0.05
    x_max: float = 1.5
    swing_warn: float = math.radians(30.0)
    max_rate: float = 100.0
    actions: tuple[str, ...] = ("stop", "warn", "warn", "stop", "stop")
    trolley_stiffness: float | None = None
    trolley_damping: float | None = None
    rope_stiffness: float | None = None
    rope_damping: float | None = None

    def __post_init__(self) -> None:
        positive("l_min", self.l_min)
        positive("l_max", self.l_max)
        if not self.l_max > self.l_min:
            raise InputError("l_max", f"must be > l_min ({self.l_min:g} m)")
        real("x_min", self.x_min)
        real("x_max", self.x_max)
        if not self.x_max > self.x_min:
            raise InputError("x_max", f"must be > x_min ({self.x_min:g} m)")
        if not 0 < self.swing_warn < math.pi / 2:
            raise InputError("swing_warn", "must be between 0 and 90 deg")
        positive("max_rate", self.max_rate)
        if len(self.actions) != len(EVENTS):
            raise InputError("actions", f"needs one action per event: {', '.join(EVENTS)}")
        for name, a in zip(EVENTS, self.actions, strict=True):
            choice(name, a, ACTIONS if name in BUFFERED else ACTIONS[:-1])
        for key in ("trolley_stiffness", "rope_stiffness"):
            if getattr(self, key) is not None:
                positive(key, getattr(self, key))
        for key in ("trolley_damping", "rope_damping"):
            if getattr(self, key) is not None:
                nonnegative(key, getattr(self, key))

    def buffer(self, event: str, plant: PlantParams) -> tuple[float, float]:
        """Stiffness [N/m] and damping [N s/m] of the buffers of ``event``
        (``rope_length`` or ``trolley_range``) on ``plant``: the given values, or those of
        :data:`BUFFER_FREQUENCY` and :data:`BUFFER_DAMPING_RATIO` on the mass stopped."""
        prefix = "rope" if event == "rope_length" else "trolley"
        mass = plant.m if event == "rope_length" else plant.Mt + plant.m
        k = getattr(self, f"{prefix}_stiffness")
        if k is None:
            k = mass * (2.0 * math.pi * BUFFER_FREQUENCY) ** 2
        c = getattr(self, f"{prefix}_damping")
        if c is None:
            c = 2.0 * BUFFER_DAMPING_RATIO * math.sqrt(k * mass)
        return float(k), float(c)

    def buffer_modes(self, plant: PlantParams) -> dict[str, tuple[float, float, float]]:
        """Per event set to ``buffer``: ``(stiffness, damping, fast mass)``; the fast mass
        [kg] is the least mass the buffer's fast mode moves (the trolley alone, ``Mt``, as
        the payload swings free of it in a short contact; the payload ``m`` on the rope)."""
        out = {}
        for name in BUFFERED:
            if self.actions[EVENTS.index(name)] == "buffer":
                k, c = self.buffer(name, plant)
                out[name] = (k, c, plant.m if name == "rope_length" else plant.Mt)
        return out

    def table(self, plant: PlantParams | None = None, dt: float | None = None) -> np.ndarray:
        """Kernel table (n_events, 5): ``[action, lower bound, upper bound, stiffness,
        damping]`` (:data:`TABLE_COLUMNS`), the buffers' on ``plant`` (default: the paper's).

        With ``dt`` [s], refuses (:class:`InputError`) a buffer for which the RK4 step is
        outside the stability region (:func:`rk4_step_bound`).
        """
        plant = PlantParams() if plant is None else plant
        inf = math.inf
        bounds = [
            (0.0, inf),
            (self.l_min, self.l_max),
            (self.x_min, self.x_max),
            (-inf, self.swing_warn),
            (-inf, self.max_rate),
        ]
        modes = self.buffer_modes(plant)
        table = np.zeros((endstops.EVENT_ROWS.size, endstops.EVENT_COLUMNS.size))
        for name, a, (lo, hi) in zip(EVENTS, self.actions, bounds, strict=True):
            k, c, mass = modes.get(name, (0.0, 0.0, 1.0))
            if dt is not None and name in modes:
                bound = rk4_step_bound(k, c, mass)
                if dt > bound:
                    prefix = "rope" if name == "rope_length" else "trolley"
                    raise InputError(
                        f"{prefix}_stiffness",
                        f"makes a mode of {math.sqrt(k / mass):.3g} rad/s that RK4 at dt = "
                        f"{dt:g} s cannot step (stable for dt <= {bound:.3g} s): lower the "
                        "stiffness or the step",
                    )
            row = table[endstops.EVENT_ROWS[name]]
            row[endstops.COL_ACTION] = ACTION_ID[a]
            row[endstops.COL_LOW] = lo
            row[endstops.COL_HIGH] = hi
            row[endstops.COL_STIFFNESS] = k
            row[endstops.COL_DAMPING] = c
        return table


def rk4_step_bound(stiffness: float, damping: float, mass: float) -> float:
    """The largest step [s] for which classic RK4 is stable on the buffer's mode
    ``mass p'' + damping p' + stiffness p = 0`` (SI): both roots ``lambda`` have
    ``|R(lambda dt)| <= 1``, ``R(z) = 1 + z + z^2/2 + z^3/6 + z^4/24``.  Undamped, it is
    ``2 sqrt(2) / omega``."""
    disc = complex(damping * damping - 4.0 * stiffness * mass)
    roots = [(-damping + sgn * disc**0.5) / (2.0 * mass) for sgn in (1.0, -1.0)]
    fastest = max(abs(r) for r in roots)
    if fastest == 0.0:
        return math.inf
    h = np.linspace(0.0, 3.0 / fastest, 30001)[1:]
    stable = np.ones(h.size, dtype=bool)
    for lam in roots:
        z = lam * h
        stable &= np.abs(1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24) <= 1.0 + 1e-12
    first_bad = np.flatnonzero(~stable)
    return float(h[first_bad[0] - 1]) if first_bad.size else float(h[-1])


@dataclass(frozen=True)
class Event:
    """A limit that was crossed: first time, value then, and at how many samples (``steps``)."""

    name: str
    action: str
    time: float
    value: float
    steps: int

    def to_dict(self) -> dict[str, object]:
        """For ``metrics.json``."""
        return {
            "event": self.name,
            "action": self.action,
            "first_time_s": self.time,
            "value": self.value,
            "unit": UNITS[self.name],
            "steps": self.steps,
        }


def collect(limits: Limits, ev_out: np.ndarray) -> tuple[Event, ...]:
    """The events of a run from the kernel's record (rows ``[time, value, steps]``)."""
    out = []
    for i, name in enumerate(EVENTS):
        if ev_out[i, 2] > 0:
            out.append(
                Event(
                    name,
                    limits.actions[i],
                    float(ev_out[i, 0]),
                    float(ev_out[i, 1]),
                    int(ev_out[i, 2]),
                )
            )
    return tuple(out)
