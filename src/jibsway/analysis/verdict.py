"""Did a run reach its target, and if not, why: the one definition every count uses.

A run has **reached** when

- it completed (ran to its end time: no stop, no model-domain failure, no controller
  failure);
- every actuated axis is inside its 2 % band around its target at the end (every ``t_r``
  finite, :func:`~jibsway.analysis.metrics.reaching_times`);
- no event of :data:`~jibsway.engine.events.EVENTS` fired on the way, whatever its action:
  they are all physical (the rope would push, the swing passed its limit, the rope or the
  trolley left its travel, a speed ran away).  An event set to ``warn`` keeps the run going
  for study, but the run is not a reach; an event set to ``off`` is not checked.

Otherwise its **cause** is one of :data:`CAUSES`, the first that applies:

- the status of a run that did not complete: ``controller_failed``, ``diverged``
  (non-finite state, the ``diverged`` event, the DOP853 solver gave up), ``slack_rope``,
  ``swing`` (the scenario's swing limit, or the model's 89 deg), ``limits`` (a rope-length
  or trolley-range stop, or ``l <= 0``), ``model_domain`` (a singular mass matrix),
  ``invalid_input`` (a sweep's draw the scenario refused), ``other`` (any other status);
- for a completed run, the first fired event in the order ``slack_rope``, ``swing``,
  ``rope_length`` and ``trolley_range`` (``limits``), ``diverged``;
- ``not_settled``: completed, no event, but an axis outside its band at the end.

A run that failed (:func:`failed`) is one whose cause is neither ``reached`` nor
``not_settled``: its numbers are not those of a physical lift.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence

from ..engine.result import Status

REACHED = "reached"
NOT_SETTLED = "not_settled"
CAUSES = (
    REACHED,
    NOT_SETTLED,
    "diverged",
    "slack_rope",
    "swing",
    "limits",
    "model_domain",
    "controller_failed",
    "invalid_input",
    "other",
)
"""Every cause, in the order the summaries give them."""

CAUSE_LABELS = {
    REACHED: "reached",
    NOT_SETTLED: "not settled",
    "diverged": "diverged",
    "slack_rope": "slack rope",
    "swing": "swing",
    "limits": "rope/trolley limits",
    "model_domain": "model domain",
    "controller_failed": "controller failed",
    "invalid_input": "invalid input",
    "other": "other",
}

_OF_STATUS = {
    Status.CONTROLLER_FAILED.value: "controller_failed",
    Status.NONFINITE.value: "diverged",
    Status.SOLVER_FAILED.value: "diverged",
    Status.SLACK_ROPE.value: "slack_rope",
    Status.SWING.value: "swing",
    Status.SWING_LIMIT.value: "swing",
    Status.ROPE_LENGTH.value: "limits",
    Status.SINGULAR.value: "model_domain",
    Status.AT_TROLLEY.value: "model_domain",
    Status.ABOVE_JIB.value: "model_domain",
    "invalid_input": "invalid_input",
}
# a completed run's events, first that applies; for a stop by event, ``diverged`` decides
_OF_EVENT = (
    ("slack_rope", "slack_rope"),
    ("swing", "swing"),
    ("rope_length", "limits"),
    ("trolley_range", "limits"),
    ("diverged", "diverged"),
)


def cause(status: str, events: Iterable[str], t_r: Sequence[float]) -> str:
    """The cause (one of :data:`CAUSES`) of a run.

    ``status`` is the run's :class:`~jibsway.engine.result.Status` value (or
    ``invalid_input``), ``events`` the names of the events that fired, ``t_r`` the three
    reaching times [s] (NaN: the axis is outside its band at the end).
    """
    fired = set(events)
    if status == Status.EVENT_STOP.value:  # rope_length, trolley_range or diverged stopped it
        return "diverged" if "diverged" in fired else "limits"
    if status != Status.COMPLETED.value:
        return _OF_STATUS.get(status, "other")
    for name, why in _OF_EVENT:
        if name in fired:
            return why
    if all(math.isfinite(float(v)) for v in t_r):
        return REACHED
    return NOT_SETTLED


def reached(status: str, events: Iterable[str], t_r: Sequence[float]) -> bool:
    """Whether the run reached its target (see the module docstring); arguments of
    :func:`cause`."""
    return cause(status, events, t_r) == REACHED


def failed(why: str) -> bool:
    """Whether a run of cause ``why`` failed: it did not complete as a physical lift."""
    return why not in (REACHED, NOT_SETTLED)


def cause_columns(seen: Iterable[str]) -> list[str]:
    """The causes a summary lists, in :data:`CAUSES` order: reached, not settled, and every
    other cause among ``seen``."""
    seen = set(seen)
    return [c for c in CAUSES if c in (REACHED, NOT_SETTLED) or c in seen]


def split_events(text: str) -> list[str]:
    """The event names of a sweep table's ``events`` cell (comma-separated, "" for none)."""
    return [e for e in str(text).split(",") if e]


def cause_of_row(row: Mapping[str, object]) -> str:
    """:func:`cause` of a sweep table's row (``status``, ``events``, ``t_r_*``)."""
    t_r = [float(row[f"t_r_{a}"]) for a in ("alpha", "x", "l")]  # type: ignore[arg-type]
    return cause(str(row["status"]), split_events(str(row["events"])), t_r)


def cause_of_result(status: Status, events: Iterable[str], metrics: Mapping[str, object]) -> str:
    """:func:`cause` of a run from its status, fired events and metrics (``t_r_*``)."""
    t_r = [float(metrics[f"t_r_{a}"]) for a in ("alpha", "x", "l")]  # type: ignore[arg-type]
    return cause(status.value, events, t_r)
