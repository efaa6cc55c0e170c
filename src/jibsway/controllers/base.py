"""The interface every controller implements.

A controller is a frozen object holding its gains and the nominal plant model it believes
in.  Its state is explicit: :meth:`Controller.init` returns the initial internal state,
:meth:`Controller.evaluate` returns the input, the state's time derivative and the logged
signals, and :meth:`Controller.step` advances the state over one sample.  A compiled kind
names its kernel (:attr:`Controller.kernel`); :meth:`Controller.evaluate` calls it
directly, and the compiled engine through :func:`jibsway.controllers.dispatch.controller_eval`,
which is generated from these declarations (:mod:`jibsway.controllers.registry`), so
adding a controller never touches the engine.

Kernel convention (one ``@kernel`` function per kind, its id in
:mod:`jibsway.controllers.kinds`)::

    eval(cp, io) -> None            # or eval(cp, io, cm) for the kinds that need matrices

``cp`` is the controller's float parameter vector (its :class:`~.layout.ParamLayout`),
``cm`` (3, 5, 5) matrix scratch (a view of ``io`` reshaped on every call cost a runtime
call; ``cm[2]`` is the table of values shared with the plant,
``jibsway.model.kernels.SHARED``), and ``io`` one float array laid out as (the head
:data:`~.layout.IO`, then the kind's :class:`~.layout.KernelIo`)

======================  =====================================================
``io[IO_T]``            evaluation time t
``io[IO_TS]``           time of the current sample (start of the RK4 step, or
                        the control sample)
``io[IO_Y + 0..9]``     measured state ``[q (5), qd (5)]``
``io[IO_REF + 0..8]``   reference ``[r (3), r_dot (3), r_ddot (3)]``
``io[IO_U + 0..2]``     out: ``[T, Fx, Fl]``
``io[IO_Z + 0..nz-1]``  internal state z
next nz entries         out: dz/dt
next nsig entries       out: logged signals
next n_scratch entries  the controller's own scratch (kernels cannot allocate)
======================  =====================================================

One array rather than nine: in compiled code every array crossing a branch costs
reference counting, and the dispatch over controller kinds is such a branch.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import sys
import typing
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar, NamedTuple

import numpy as np

from ..errors import InputError
from ..model.kernels import matrix_scratch
from ..model.params import PlantParams
from .layout import IO_REF, IO_T, IO_TS, IO_U, IO_Y, IO_Z, io_size

__all__ = [
    "IO_REF",
    "IO_T",
    "IO_TS",
    "IO_U",
    "IO_Y",
    "IO_Z",
    "ControlOutput",
    "Controller",
    "declared_kernel",
    "io_size",
    "pd_pole_rate",
    "takes_matrices",
]


def pd_pole_rate(kp: tuple[float, ...], kd: tuple[float, ...], inertia: tuple[float, ...]) -> float:
    """Fastest pole of PD loops ``I s^2 + kd s + kp`` on each axis [1/s]."""
    rates = []
    for p, d, i in zip(kp, kd, inertia, strict=True):
        a = d / (2 * i)
        disc = a * a - p / i
        rates.append(a + math.sqrt(disc) if disc > 0 else math.sqrt(p / i))
    return max(rates)


class ControlOutput(NamedTuple):
    """What a controller returns at one instant."""

    u: np.ndarray
    state_dot: np.ndarray
    signals: np.ndarray


@dataclass(frozen=True)
class Controller(ABC):
    """Base of all controllers.

    Parameters
    ----------
    nominal
        The controller's model of the plant; it never sees the true plant parameters.
    """

    kind: ClassVar[str]
    kind_id: ClassVar[int]
    computed: ClassVar[tuple[str, ...]] = ()
    """Fields the controller computes (a gain, a model): refused as keys, not in options()."""
    computed_from: ClassVar[str] = "the other keys"
    at_target: ClassVar[str | None] = None
    """A field that defaults to the scenario's target (a design point), if any."""
    kernel: ClassVar[str] = ""
    """Name of the kind's compiled kernel ``eval(cp, io[, cm])`` in the module of the class
    that declares it ("": none, e.g. ``numba``, compiled into its own loop).  The compiled
    dispatch is generated from it (:mod:`jibsway.controllers.registry`)."""
    registered: ClassVar[bool] = True
    """Whether the kind is a scenario ``[controller] kind`` (in ``REGISTRY``)."""
    user_code: ClassVar[bool] = False
    """Whether the kind runs the user's code (listed after the built-in kinds)."""
    nominal: PlantParams = field(default_factory=PlantParams)

    @property
    def n_states(self) -> int:
        """Number of internal (integrated) states."""
        return len(self.state_names)

    @property
    def state_names(self) -> tuple[str, ...]:
        """Names of the internal states."""
        return ()

    @property
    def signal_names(self) -> tuple[str, ...]:
        """Names of the logged internal signals (extra trajectory columns)."""
        return ()

    def fastest_rate(self) -> float:
        """An estimate of the fastest rate [1/s] this controller imposes (0: none)."""
        return 0.0

    @property
    def n_scratch(self) -> int:
        """Scratch floats the kernel needs at the end of ``io``."""
        return 0

    @property
    def io_length(self) -> int:
        """Length of this controller's ``io`` array."""
        return io_size(self.n_states, len(self.signal_names), self.n_scratch)

    @abstractmethod
    def params_array(self) -> np.ndarray:
        """Float parameter vector ``cp`` of the kernel."""

    def check_run(self, dt: float, duration: float, control_dt: float) -> None:  # noqa: B027
        """Refuse, with :class:`InputError`, a run this controller cannot serve (an optional
        hook, called before a run; the compiled kinds serve every run)."""

    def breakpoints(self) -> tuple[float, ...]:
        """Times at which the controller's output jumps by design (none for most)."""
        return ()

    def init(self) -> np.ndarray:
        """Initial internal state."""
        return np.zeros(self.n_states)

    def evaluate(
        self,
        t: float,
        y: np.ndarray,
        ref: np.ndarray,
        state: np.ndarray,
        t_sample: float | None = None,
    ) -> ControlOutput:
        """Input, state derivative and signals at time ``t`` (``t_sample`` defaults to ``t``)."""
        nz = self.n_states
        nsig = len(self.signal_names)
        io = np.zeros(self.io_length)
        io[IO_T] = t
        io[IO_TS] = t if t_sample is None else t_sample
        io[IO_Y : IO_Y + 10] = np.asarray(y, dtype=np.float64)[:10]
        io[IO_REF : IO_REF + 9] = ref
        io[IO_Z : IO_Z + nz] = state
        self.run_kernel(self.params_array(), io)
        return ControlOutput(
            io[IO_U : IO_U + 3].copy(),
            io[IO_Z + nz : IO_Z + 2 * nz].copy(),
            io[IO_Z + 2 * nz : IO_Z + 2 * nz + nsig].copy(),
        )

    def run_kernel(self, cp: np.ndarray, io: np.ndarray) -> None:
        """Evaluate the kind's kernel in place on ``io`` (what the dispatch does for its id)."""
        fn = declared_kernel(type(self))
        if takes_matrices(fn):
            fn(cp, io, matrix_scratch())
        else:
            fn(cp, io)

    def step(
        self, t: float, y: np.ndarray, ref: np.ndarray, state: np.ndarray, dt: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """Input held over ``[t, t + dt)`` and the state at ``t + dt`` (forward Euler)."""
        out = self.evaluate(t, y, ref, state)
        return out.u, state + dt * out.state_dot

    def describe(self) -> dict[str, Any]:
        """Every parameter, resolved, for ``controller.json``."""
        d: dict[str, Any] = {"kind": self.kind}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if isinstance(v, PlantParams):
                v = v.to_dict()
            elif isinstance(v, tuple):
                v = list(v)
            d[f.name] = v
        d["states"] = list(self.state_names)
        d["signals"] = list(self.signal_names)
        return d

    def options(self) -> dict[str, Any]:
        """The user-settable options (scenario ``[controller]`` keys) and their values."""
        out: dict[str, Any] = {}
        for f in dataclasses.fields(self):
            if f.name == "nominal" or f.name in self.computed:
                continue
            v = getattr(self, f.name)
            out[f.name] = list(v) if isinstance(v, tuple) else v
        return out

    @classmethod
    def from_options(
        cls,
        options: dict[str, Any],
        nominal: PlantParams,
        base_dir: Path | None = None,
        target: np.ndarray | None = None,
    ) -> Controller:
        """Build from scenario ``[controller]`` keys (without ``kind``), refusing unknown ones.

        ``target`` is the final ``[alpha, x, l]`` of the scenario's reference (SI), for
        controllers designed at or regulating to the target.
        """
        hints = _type_hints(cls)
        names = [f.name for f in dataclasses.fields(cls) if f.name != "nominal"]
        kwargs: dict[str, Any] = {}
        for key, value in options.items():
            if key not in names:
                allowed = ", ".join(["kind", *names])
                raise InputError(
                    f"controller.{key}", f'unknown key for kind "{cls.kind}"; allowed: {allowed}'
                )
            hint = hints[key]
            if typing.get_origin(hint) is tuple:
                if not isinstance(value, list | tuple):
                    raise InputError(
                        f"controller.{key}", f"must be an array, got {type(value).__name__}"
                    )
                value = tuple(value)
            kwargs[key] = value
        try:
            return cls._build(kwargs, nominal, base_dir, target)
        except InputError as err:
            key = err.key if err.key.startswith("controller.") else f"controller.{err.key}"
            raise InputError(key, err.allowed) from None

    @classmethod
    def _build(
        cls,
        kwargs: dict[str, Any],
        nominal: PlantParams,
        base_dir: Path | None,
        target: np.ndarray | None,
    ) -> Controller:
        for key in cls.computed:
            if key in kwargs:
                raise InputError(key, f"is computed from {cls.computed_from}; it cannot be set")
        if cls.at_target is not None and cls.at_target not in kwargs and target is not None:
            kwargs = {**kwargs, cls.at_target: tuple(float(v) for v in target)}
        return cls(nominal=nominal, **kwargs)


@functools.cache
def _type_hints(cls: type) -> dict[str, Any]:
    """``typing.get_type_hints`` of a controller class, resolved once per class (it evaluates
    every annotation's string: a third of the cost of building a scenario)."""
    return typing.get_type_hints(cls)


def declared_kernel(cls: type[Controller]) -> Callable[..., None]:
    """The compiled kernel a controller class names (:attr:`Controller.kernel`), looked up
    in the module of the class that declares it; ``LookupError`` if it names none."""
    for klass in cls.__mro__:
        name = klass.__dict__.get("kernel")
        if name is not None:
            if not name:
                break
            fn: Callable[..., None] = getattr(sys.modules[klass.__module__], name)
            return fn
    raise LookupError(f"controller kind {getattr(cls, 'kind', cls.__name__)!r} has no kernel")


def takes_matrices(fn: Callable[..., None]) -> bool:
    """Whether a kernel is ``eval(cp, io, cm)`` (takes the matrix scratch), not ``eval(cp, io)``."""
    py = getattr(fn, "py_func", fn)
    return int(py.__code__.co_argcount) == 3
