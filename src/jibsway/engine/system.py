"""What a run simulates (:class:`CraneSystem`) and how (:class:`SimulationOptions`)."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from .._validate import choice, positive
from ..controllers.base import Controller
from ..controllers.pd import PDController
from ..errors import InputError
from ..model.devices import Actuator, Sensor
from ..model.disturbance import Disturbance
from ..model.drives import DRIVE_AXES
from ..model.friction import Friction
from ..model.params import PlantParams
from ..model.plants import PLANT_HOOK, n_states
from ..model.reference import AxisReference, Move, Reference
from ..model.rigging import Rigging
from ..model.rope import Rope
from ..model.state import THETA2_LIMIT, CraneState
from ..model.wind import Wind
from .events import Limits

MODES = ("continuous", "sampled")
MAX_SAMPLES = 20_000_000  # more is a typo, not a run; what fits in memory: engine.memory
METHODS = ("rk4", "dop853")

Progress = Callable[[float, float], None]
"""Called as ``progress(t_done, t_total)`` [s] during long runs (every path takes one)."""


def paper_reference() -> Reference:
    """The paper's task: alpha 15 -> 45 deg, x 0.3 -> 0.8 m, l 0.5 -> 1.0 m in t_d = 5 s."""
    return Reference(
        alpha=AxisReference(math.radians(15.0), (Move(math.radians(45.0), 5.0),)),
        x=AxisReference(0.3, (Move(0.8, 5.0),)),
        l=AxisReference(0.5, (Move(1.0, 5.0),)),
    )


@dataclass(frozen=True)
class CraneSystem:
    """The plant, its effects, the reference and the controller of one run.

    ``plant`` holds the true parameters; the controller carries its own nominal model,
    so model uncertainty is a matter of giving the two different values.
    """

    plant: PlantParams = field(default_factory=PlantParams)
    controller: Controller = field(default_factory=PDController)
    reference: Reference = field(default_factory=paper_reference)
    initial: CraneState = field(default_factory=CraneState)
    friction: Friction = field(default_factory=Friction)
    disturbance: Disturbance = field(default_factory=Disturbance)
    actuator: Actuator = field(default_factory=Actuator)
    sensor: Sensor = field(default_factory=Sensor)
    limits: Limits = field(default_factory=Limits)
    wind: Wind = field(default_factory=Wind)
    rope: Rope = field(default_factory=Rope)
    rigging: Rigging = field(default_factory=Rigging)

    def __post_init__(self) -> None:
        if self.rigging.active:
            self._check_rigging()
        # a speed command is not a force: the operator's speeds need speed-mode drives, and a
        # force law's output would be taken for a speed set-point by one
        speed = [d is not None and d.mode == "speed" for d in self.actuator.drives]
        kind = self.controller.kind
        if kind == "operator" and not all(speed):
            axis = DRIVE_AXES[speed.index(False)]
            raise InputError(
                f"drives.{axis}.mode",
                'must be "speed" for controller kind "operator" (it commands speeds)',
            )
        if kind in FORCE_LAWS and any(speed):
            axis = DRIVE_AXES[speed.index(True)]
            raise InputError(
                "controller.kind",
                f'{kind!r} commands forces and torques; drives.{axis} is in mode "speed" '
                '(use kind "operator", or mode = "force")',
            )

    def _check_rigging(self) -> None:
        """A hook and sling run on the rigid rope (what is modelled; ideal drives or drive
        trains), with a sling no longer than the longest rope (``limits.l_max``)."""
        s = self.rigging.sling_length
        if self.rope.elastic:
            raise InputError("rigging.sling_length", 'a sling needs [rope] model = "rigid"')
        if not s <= self.limits.l_max:
            raise InputError(
                "rigging.sling_length",
                f"must be <= limits.l_max = {self.limits.l_max:g} m (the longest rope), got {s:g}",
            )

    @property
    def plant_model(self) -> int:
        """The plant that runs (:mod:`jibsway.model.plants`): the hook plant with a sling,
        else the rope's."""
        return PLANT_HOOK if self.rigging.active else self.rope.plant_model

    @property
    def plant_states(self) -> int:
        """The plant's own states at the end of the state (``np``)."""
        return n_states(self.plant_model)

    def rope_params(self) -> np.ndarray:
        """``CraneModel.rope_params`` (:data:`jibsway.model.plants.ROPE_PARAMS`): the rope's
        and, with a sling, the hook's."""
        out = self.rope.to_array(self.initial.l)
        return self.rigging.write_params(out) if self.rigging.active else out

    def rope_initial(self) -> np.ndarray:
        """The plant's own initial states ``p`` (np; none for the rigid rope): the elastic
        rope's payload hanging in static equilibrium (:meth:`jibsway.model.rope.Rope.initial`),
        the sling on the rope's line (:meth:`jibsway.model.rigging.Rigging.initial`)."""
        s = self.initial
        if self.rigging.active:
            return self.rigging.initial(s.theta1, s.theta2, s.theta1_dot, s.theta2_dot)
        return self.rope.initial(s.l, s.l_dot, self.plant.m, self.plant.g)


FORCE_LAWS = frozenset({"pd", "rasmc", "smc", "lqr", "asrc", "hsmc", "lqi", "gslqi", "mpc"})
"""Controller kinds whose command is a force or torque (refused on a speed-mode drive)."""


@dataclass(frozen=True)
class SimulationOptions:
    """How to integrate.

    Parameters
    ----------
    duration
        Simulated time [s].
    dt
        Integration step [s] of RK4, and the output grid of every method.
    control_dt
        Control period [s] in sampled mode, a whole multiple of ``dt`` (default ``dt``).
    mode
        ``"continuous"`` or ``"sampled"`` (see :mod:`jibsway.engine.rk4`).
    method
        ``"rk4"`` (compiled, fixed step) or ``"dop853"`` (scipy's adaptive 8th-order
        Dormand-Prince, the accuracy reference).
    rtol, atol
        Tolerances of ``dop853``.
    theta2_limit
        The run stops when ``|theta2|`` reaches this [rad]; the model is singular at 90 deg.
    log_dt
        Logging period [s] of the trajectory a streamed run writes, a whole multiple of
        ``dt`` (default: every step); see :mod:`jibsway.engine.stream`.
    """

    duration: float = 15.0
    dt: float = 1e-3
    control_dt: float | None = None
    mode: str = "continuous"
    method: str = "rk4"
    rtol: float = 1e-10
    atol: float = 1e-12
    theta2_limit: float = THETA2_LIMIT
    log_dt: float | None = None

    def __post_init__(self) -> None:
        positive("duration", self.duration)
        positive("dt", self.dt)
        if self.dt > self.duration:
            raise InputError("dt", f"must be <= duration ({self.duration:g} s), got {self.dt:g}")
        steps = self.duration / self.dt
        if not steps <= MAX_SAMPLES:
            raise InputError(
                "dt",
                f"duration / dt must be at most {MAX_SAMPLES:.0e} steps, got {steps:.3g}",
            )
        if abs(steps - round(steps)) > 1e-9 * steps:
            raise InputError(
                "duration", f"must be a whole multiple of dt ({self.dt:g} s), got {self.duration:g}"
            )
        cdt = self.dt if self.control_dt is None else positive("control_dt", self.control_dt)
        if cdt > self.duration:
            raise InputError(
                "control_dt", f"must be <= duration ({self.duration:g} s), got {cdt:g} s"
            )
        ratio = cdt / self.dt
        if abs(ratio - round(ratio)) > 1e-9 * ratio or round(ratio) < 1:
            raise InputError(
                "control_dt",
                f"must be a whole multiple of dt ({self.dt:g} s), got {cdt:g} s",
            )
        object.__setattr__(self, "control_dt", cdt)
        if self.log_dt is not None:
            every = positive("log_dt", self.log_dt) / self.dt
            if abs(every - round(every)) > 1e-9 * every or round(every) < 1:
                raise InputError(
                    "log_dt",
                    f"must be a whole multiple of dt ({self.dt:g} s), got {self.log_dt:g} s",
                )
        choice("mode", self.mode, MODES)
        choice("method", self.method, METHODS)
        positive("rtol", self.rtol)
        positive("atol", self.atol)
        if not 0 < self.theta2_limit <= math.pi / 2:
            raise InputError("theta2_limit", "must be in (0, 90] deg")

    @property
    def n_steps(self) -> int:
        """Number of integration steps (the grid has ``n_steps + 1`` samples)."""
        return max(1, round(self.duration / self.dt))

    @property
    def control_every(self) -> int:
        """Integration steps per control sample."""
        assert self.control_dt is not None
        return max(1, round(self.control_dt / self.dt))
