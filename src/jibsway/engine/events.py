"""Physical limits as events: named, timed, configurable as ``off``, ``warn`` or ``stop``.

Checked at every step, on the state and the applied inputs at the start of the step:

=================  ==========================================  ============================
event              quantity                                    violated when
=================  ==========================================  ============================
``slack_rope``     rope tension ``-(Fl - F_l + D_l)`` [N]      below 0: the rope would push
``rope_length``    rope length ``l`` [m]                       outside [``l_min``, ``l_max``]
``trolley_range``  trolley position ``x`` [m]                  outside [``x_min``, ``x_max``]
``swing``          ``max(|theta1|, |theta2|)`` [rad]           above ``swing_warn`` (limit)
``diverged``       largest generalized speed [m/s, rad/s]      above ``max_rate``
=================  ==========================================  ============================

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
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._validate import choice, positive, real
from ..errors import InputError

EVENTS = ("slack_rope", "rope_length", "trolley_range", "swing", "diverged")
ACTIONS = ("off", "warn", "stop")
ACTION_ID = {a: i for i, a in enumerate(ACTIONS)}
# the rows of the events table (Limits.table) and of the kernels' record, by name
EV_SLACK_ROPE = EVENTS.index("slack_rope")
EV_ROPE_LENGTH = EVENTS.index("rope_length")
EV_TROLLEY_RANGE = EVENTS.index("trolley_range")
EV_SWING = EVENTS.index("swing")
EV_DIVERGED = EVENTS.index("diverged")
ACTION_STOP = float(ACTION_ID["stop"])  # the action column of the table, as the kernels read it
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
        ``swing`` and ``diverged``, ``warn`` for ``rope_length`` and ``trolley_range``.
    """

    l_min: float = 0.1
    l_max: float = 2.0
    x_min: float = 0.05
    x_max: float = 1.5
    swing_warn: float = math.radians(30.0)
    max_rate: float = 100.0
    actions: tuple[str, ...] = ("stop", "warn", "warn", "stop", "stop")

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
            choice(name, a, ACTIONS)

    def table(self) -> np.ndarray:
        """Kernel table (n_events, 3): ``[action, lower bound, upper bound]``."""
        inf = math.inf
        bounds = [
            (0.0, inf),
            (self.l_min, self.l_max),
            (self.x_min, self.x_max),
            (-inf, self.swing_warn),
            (-inf, self.max_rate),
        ]
        return np.array(
            [(ACTION_ID[a], lo, hi) for a, (lo, hi) in zip(self.actions, bounds, strict=True)],
            dtype=np.float64,
        )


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
