"""The compiled engine's status codes, and the sentence a result carries for each.

Public so that every path that runs the kernels (:func:`~jibsway.engine.simulate`, the
batched engine, the gym environment, the host and DOP853 paths) maps codes the same way.
"""

from __future__ import annotations

import itertools
import math
import threading

from ..model.devices import STATE_NAMES
from .events import EV_SLACK_ROPE, EV_SWING, EVENTS
from .result import Status

STATUS_OK = 0
STATUS_NONFINITE = 1
STATUS_ROPE = 2
STATUS_SWING = 3
STATUS_SINGULAR = 4
STATUS_EVENT = 5  # a limit configured to stop the run (see events.py)
STATUS_AT_TROLLEY = 6  # the elastic rope's payload reached the trolley (checks.plant_status)
STATUS_ABOVE_JIB = 7  # the elastic rope's payload rose to the jib's height
STATUS_CONTROLLER = 64  # set on the Python side (userloop.py), never by a kernel

STATUS_OF_CODE: dict[int, Status] = {
    STATUS_OK: Status.COMPLETED,
    STATUS_NONFINITE: Status.NONFINITE,
    STATUS_ROPE: Status.ROPE_LENGTH,
    STATUS_SWING: Status.SWING_LIMIT,
    STATUS_SINGULAR: Status.SINGULAR,
    STATUS_EVENT: Status.EVENT_STOP,
    STATUS_AT_TROLLEY: Status.AT_TROLLEY,
    STATUS_ABOVE_JIB: Status.ABOVE_JIB,
    STATUS_CONTROLLER: Status.CONTROLLER_FAILED,
}
"""The :class:`~jibsway.engine.result.Status` of each kernel status code."""

# a stop by one of these events has a status of its own: the rope cannot push, and a swing
# past the limit is a failed lift, whatever else the run did
_OWN_STATUS = {EV_SLACK_ROPE: Status.SLACK_ROPE, EV_SWING: Status.SWING}


def refine(status: Status, qty: int) -> Status:
    """``status`` with a stop by the ``slack_rope`` or ``swing`` event (``qty``: the failure
    record's event index) named as such; any other status as it is."""
    if status is Status.EVENT_STOP:
        return _OWN_STATUS.get(qty, status)
    return status


_NOTES: dict[int, str] = {}
_NOTES_LOCK = threading.Lock()
_TICKETS = itertools.count(1)


def note_controller_failure(text: str) -> int:
    """Keep ``text`` (what failed) for the message of a run stopped with
    :data:`STATUS_CONTROLLER`; the number returned goes into the failure record's
    quantity slot, where :func:`status_message` finds the text (the record holds floats)."""
    with _NOTES_LOCK:
        ticket = next(_TICKETS)
        _NOTES[ticket] = text
    return ticket


def status_message(
    status: Status, t: float, qty: int, value: float, state_names: tuple[str, ...]
) -> str:
    """The result's message for a run that ended with ``status``.

    ``t, qty, value`` are the kernels' failure record ``[t, quantity index, value]``;
    ``state_names`` name the controller's states (quantities past the plant's ten).
    """
    if status is Status.COMPLETED:
        return "completed"
    names = (*STATE_NAMES, *(f"controller state {n}" for n in state_names))
    name = names[qty] if 0 <= qty < len(names) else f"quantity {qty}"
    where = f"stopped at t = {t:.4f} s: "
    if status is Status.NONFINITE:
        return where + f"{name} became {value} (non-finite)"
    if status is Status.ROPE_LENGTH:
        return where + f"rope length l = {value:.6g} m left the model's domain l > 0"
    if status is Status.SWING_LIMIT:
        return (
            where + f"theta2 = {math.degrees(value):.3f} deg reached the swing limit of the model"
        )
    if status is Status.EVENT_STOP:
        return where + f"limit '{EVENTS[qty]}' crossed (value {value:.6g}), configured to stop"
    if status is Status.CONTROLLER_FAILED:
        with _NOTES_LOCK:
            return where + _NOTES.pop(qty, "the controller failed")
    if status is Status.SLACK_ROPE:
        return where + f"the rope would push (tension {value:.6g} N): the rope can only pull"
    if status is Status.SWING:
        return where + f"swing {math.degrees(value):.3f} deg past the scenario's swing limit"
    if status is Status.AT_TROLLEY:
        return where + (
            f"the payload came within r = {value:.6g} m of the trolley (the elastic rope's "
            "model has no hook block to meet it with)"
        )
    if status is Status.ABOVE_JIB:
        return where + (
            f"the payload rose to the jib's height (theta1 = {math.degrees(value):.3f} deg): "
            "the elastic rope's payload flew over"
        )
    if status is Status.SINGULAR:
        return where + f"mass matrix not positive definite (theta2 = {math.degrees(value):.3f} deg)"
    return where + "solver failed"
