"""The outcome of a run: the trajectory, a status and a message (never an exception halfway)."""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING, Any

import numpy as np

from ..model.devices import INPUT_NAMES, STATE_NAMES
from .derived import DERIVED_NAMES, Derived
from .events import Event

if TYPE_CHECKING:
    import pandas as pd


class Status(enum.Enum):
    """How a run ended."""

    COMPLETED = "completed"
    NONFINITE = "nonfinite"
    ROPE_LENGTH = "rope_length"
    SWING_LIMIT = "swing_limit"
    SINGULAR = "singular_mass_matrix"
    SOLVER_FAILED = "solver_failed"
    EVENT_STOP = "stopped_by_event"  # rope_length, trolley_range or diverged set to stop
    SLACK_ROPE = "slack_rope"  # the rope would have pushed (event slack_rope set to stop)
    SWING = "swing"  # the swing passed the scenario's limit (event swing set to stop)
    CONTROLLER_FAILED = "controller_failed"  # a host (Python) controller gave no command
    AT_TROLLEY = "payload_at_trolley"  # the elastic rope's payload reached the trolley
    ABOVE_JIB = "payload_above_jib"  # the elastic rope's payload rose to the jib's height


@dataclass(frozen=True)
class SimulationResult:
    """Trajectory of a run on the output grid, up to the last valid sample.

    Attributes
    ----------
    t
        Times [s], shape (N,).
    x
        States ``[q, qd]`` (SI, rad), shape (N, 10).
    u
        Applied inputs ``[T, Fx, Fl]``, shape (N, 3).
    u_cmd
        Commanded inputs (equal to ``u`` without actuator limits), shape (N, 3).
    z
        Controller internal states, shape (N, nz).
    signals
        Controller signals, shape (N, nsig), named by ``signal_names``.
    status, message
        How the run ended, and a sentence naming the time and quantity when it stopped.
    host
        For a host (Python) controller: its control period, the number of samples and the
        wall time of its ``step`` calls (see :mod:`jibsway.engine.host`); else empty.
    first
        Index of the first sample held: 0, except for a streamed run
        (:mod:`jibsway.engine.stream`), whose result holds its last sample only.
    metrics
        The run's metrics, the entries of ``metrics.json`` under the same names and with
        the same values (status, ``reached``, ``cause``, times [s], errors, swing [deg],
        input peaks, ...; a time never reached is NaN, ``null`` in the file), as
        :func:`jibsway.analysis.metrics.basic_metrics` computes them.  Filled by
        :func:`jibsway.simulate`; empty in a result of the engine's own
        :func:`jibsway.engine.simulate`, which knows no metrics (call ``basic_metrics``
        with the scenario's reference there).  The file's two other entries are not
        here: ``jibsway_version`` (``jibsway.__version__``) and ``wall_time_s`` (a
        measurement of that run, not of its trajectory).
    p, p_names
        The plant's own states (N, np) (:mod:`jibsway.model.plants`; the elastic rope's
        ``payload_r`` [m], ``payload_r_dot`` [m/s]) and their column names; None or zero
        columns for the rigid rope.  Their columns follow the signals.
    derive
        What computes the derived columns (:mod:`jibsway.engine.derived`: ``payload_x``,
        ``payload_y``, ``payload_z`` [m], ``rope_tension`` [N]) from ``t``, ``x`` and ``u``;
        they follow the other columns.  Every run's result has it (None: a result put
        together by hand, without them).
    hoist
        With a drive train on the hoist (rigid rope), the hoist side's generalized force
        on ``l`` [N] (N, 2) as the engine applied it (:func:`jibsway.engine.rk4.run_rk4`):
        column 0 at each sample (``rope_tension`` is its negative), column 1 over the step
        into it.  None or zero columns without one.
    """

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    u_cmd: np.ndarray
    z: np.ndarray
    signals: np.ndarray
    signal_names: tuple[str, ...]
    state_names: tuple[str, ...]
    status: Status
    message: str
    include_commanded: bool = False
    events: tuple[Event, ...] = ()
    warnings: tuple[str, ...] = ()
    host: dict[str, float] = field(default_factory=dict)
    first: int = 0
    metrics: dict[str, Any] = field(default_factory=dict, repr=False)
    derive: Derived | None = field(default=None, repr=False)
    p: np.ndarray | None = field(default=None, repr=False)
    p_names: tuple[str, ...] = ()
    hoist: np.ndarray | None = field(default=None, repr=False)

    @property
    def ok(self) -> bool:
        """True when the run reached its end time."""
        return self.status is Status.COMPLETED

    def columns(self) -> list[str]:
        """Column names of :meth:`table`."""
        cols = ["t", *STATE_NAMES, *INPUT_NAMES]
        if self.include_commanded:
            cols += [f"{n}_cmd" for n in INPUT_NAMES]
        cols += list(self.signal_names)
        cols += list(self.p_names)
        return cols + (list(DERIVED_NAMES) if self.derive is not None else [])

    @cached_property
    def derived(self) -> np.ndarray:
        """The derived columns (N, 4) of :data:`~jibsway.engine.derived.DERIVED_NAMES`
        (N, 0 without :attr:`derive`)."""
        if self.derive is None:
            return np.zeros((self.t.size, 0))
        return self.derive(self.t, self.x, self.u, self.plant_states, self.hoist)

    @property
    def plant_states(self) -> np.ndarray:
        """:attr:`p` as an (N, np) array (N, 0 when the result has none)."""
        if self.p is None:
            return np.zeros((self.t.size, 0))
        return self.p

    def table(self) -> np.ndarray:
        """All columns side by side, shape (N, len(columns()))."""
        parts: list[np.ndarray] = [self.t[:, None], self.x, self.u]
        if self.include_commanded:
            parts.append(self.u_cmd)
        parts += [self.signals, self.plant_states[:, : len(self.p_names)], self.derived]
        return np.hstack(parts)

    def to_pandas(self) -> pd.DataFrame:
        """The trajectory as a DataFrame indexed by nothing, one column per quantity."""
        import pandas as pd

        return pd.DataFrame(self.table(), columns=self.columns())

    def column(self, name: str) -> np.ndarray:
        """One column of :meth:`table` by name."""
        return self.table()[:, self.columns().index(name)]

    def summary(self) -> dict[str, Any]:
        """Status, message and the final state, for reports."""
        return {
            "status": self.status.value,
            "message": self.message,
            "t_end": float(self.t[-1]),
            "samples": self.first + int(self.t.size),
            "events": [e.to_dict() for e in self.events],
            "warnings": list(self.warnings),
            **({"host_controller": dict(self.host)} if self.host else {}),
        }
