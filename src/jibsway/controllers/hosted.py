"""Controllers that run in Python, sampled, while the compiled engine integrates the plant.

The compiled loop cannot call Python, so a *host controller* is split in two:

* a frozen :class:`HostController` (options, nominal model, ``describe``), registered like
  every other kind.  Its compiled kernel :func:`host_eval` only reads a command that the
  host wrote into the parameter vector: ``cp = [T, Fx, Fl, signals...]``;
* a fresh, stateful *stepper* per run (:meth:`HostController.stepper`) with the protocol

  ``reset(run: HostRun) -> None``
      called once at the start of each run, with what the run is (:class:`HostRun`);
  ``step(t, y, ref) -> [T, Fx, Fl]``
      called every control period with the time [s], ``y`` the ten measured states
      ``[q (5), qd (5)]`` (through the scenario's sensor model: delay, noise,
      quantization; SI, rad) and ``ref`` the reference ``[r (3), r_dot (3), r_ddot (3)]``
      at ``t``;
  ``signals() -> sequence`` (optional)
      the logged values of :attr:`HostController.signal_names` after the last step.

:mod:`jibsway.engine.host` runs it: at each sample it measures, calls ``step`` and holds
the command (zero-order hold) while the compiled RK4 kernel integrates the next
``period / dt`` steps in sampled mode.  A stepper that raises :class:`HostControlError` (or
anything else), or returns a command that is not three finite numbers, stops the run with
status ``controller_failed`` and a message that names the time.  ``mpc`` (kind id 9) is the
first such controller; ``python`` (kind id 10, :mod:`.python`) runs a user's object.
"""

from __future__ import annotations

from abc import abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass
from typing import ClassVar, Protocol, runtime_checkable

import numpy as np

from .._jit import kernel
from ..errors import InputError
from ..model.reference import Reference
from . import kinds
from .base import IO_U, Controller
from .layout import KernelIo, ParamLayout

HOST_KIND_IDS = kinds.HOST_KIND_IDS
"""Kind ids whose kernel is :func:`host_eval` (see the dispatch)."""
CP_HEAD = ParamLayout(("u", 3, "the held command [T, Fx, Fl]"), owner="host.cp")
"""The head of ``cp``; then the logged signals."""
P_U = CP_HEAD["u"]
P_SIGNALS = CP_HEAD.end
SIG0 = KernelIo("host").sig.start  # no internal state: the signals start at IO_Z


class HostControlError(Exception):
    """A host controller could not produce a command (e.g. its QP solve failed)."""


@dataclass(frozen=True)
class HostRun:
    """What a stepper is told at the start of a run.

    Attributes
    ----------
    dt
        Integration step [s].
    period
        Control period [s]: ``step`` is called at ``t = k period``, a whole multiple of ``dt``.
    duration
        Simulated time [s].
    reference
        The run's reference (``reference.evaluate(t)`` gives ``[r, r_dot, r_ddot]`` at any
        time), so a controller may preview it, as a model predictive controller does.
    """

    dt: float
    period: float
    duration: float
    reference: Reference

    @property
    def control_dt(self) -> float:
        """The control period [s] (``period``, by its scenario name)."""
        return self.period

    @property
    def target(self) -> np.ndarray:
        """The reference's final ``[alpha, x, l]`` [rad, m, m] (a fresh array)."""
        return self.reference.targets()


@runtime_checkable
class HostStepper(Protocol):
    """The protocol a host controller's per-run object follows."""

    def reset(self, run: HostRun) -> None:
        """Start a run."""

    def step(self, t: float, y: np.ndarray, ref: np.ndarray) -> Sequence[float] | np.ndarray:
        """The command ``[T, Fx, Fl]`` held until the next sample."""
        ...


@dataclass(frozen=True)
class HostController(Controller):
    """Base of the kinds that run on the host (see the module docstring).

    Subclasses give :meth:`stepper`; :meth:`control_period` defaults to the run's ``control_dt``.
    """

    kernel = "host_eval"
    period_key: ClassVar[str] = "control_dt"
    """The scenario key that sets :meth:`control_period` (for messages)."""

    @abstractmethod
    def stepper(self) -> HostStepper:
        """A fresh stepper for one run."""

    def label(self) -> str:
        """How a run's message names this controller: its kind (and, for ``python``, entry)."""
        return repr(self.kind)

    def control_period(self, control_dt: float) -> float:
        """The control period [s] of a run whose ``control_dt`` is given."""
        return control_dt

    def check_run(self, dt: float, duration: float, control_dt: float) -> None:
        """Refuse a period the run cannot serve: a whole multiple of ``dt``, <= ``duration``."""
        period = self.control_period(control_dt)
        key = self.period_key
        if not period <= duration:
            raise InputError(key, f"must be <= duration ({duration:g} s), got {period:g} s")
        ratio = period / dt
        if abs(ratio - round(ratio)) > 1e-9 * ratio or round(ratio) < 1:
            raise InputError(key, f"must be a whole multiple of dt ({dt:g} s), got {period:g} s")

    def params_array(self) -> np.ndarray:
        """The held command and signals, written by the host before every chunk."""
        return np.zeros(3 + len(self.signal_names))


def is_host(controller: Controller) -> bool:
    """True for a controller that runs on the host path."""
    return isinstance(controller, HostController)


@kernel
def host_eval(cp: np.ndarray, io: np.ndarray) -> None:
    """The command and signals the host wrote into ``cp`` (no internal state: nz = 0)."""
    for i in range(3):
        io[IO_U + i] = cp[P_U + i]
    for i in range(cp.shape[0] - P_SIGNALS):
        io[SIG0 + i] = cp[P_SIGNALS + i]
