"""``residual``: another controller's output plus an additive command set from outside.

Used by the Gymnasium environment (:mod:`jibsway.envs`): the agent's action is added to
the output of a base controller before the drives (saturation, rate limits) act on it.
With the ``none`` controller as base, the action *is* the command.

The residual is the last three entries of the parameter vector ``cp`` (``[base cp...,
dT, dFx, dFl]``), so a caller that holds the ``cp`` array handed to the compiled engine
can change it between chunks of steps without rebuilding anything.  The engine sees the
kind ``RESIDUAL_OFFSET + base.kind_id``; :func:`jibsway.controllers.dispatch.controller_eval`
evaluates the base kernel on the same ``cp`` (base kernels read their parameters from the
front and never look at ``cp``'s length) and then adds the residual.

Not a scenario ``[controller]`` kind: a constant residual from a file would be a bias,
which belongs in the base controller's own options.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._validate import real
from ..errors import InputError
from . import kinds
from .base import Controller
from .hosted import is_host
from .layout import IO_U
from .none import NoController

RESIDUAL_OFFSET = kinds.RESIDUAL_OFFSET
"""``kind_id`` of a residual controller = this + the base controller's ``kind_id``."""


@dataclass(frozen=True, kw_only=True)  # ResidualController(ctrl) would set nominal
class ResidualController(Controller):
    """``u = base(t, y, r) + residual``, the residual held in the last three ``cp`` entries.

    Parameters
    ----------
    base
        The controller whose output the residual is added to (its state, signals and
        nominal model are this controller's).
    residual
        ``[dT, dFx, dFl]`` (N m, N, N) at the start; the environment overwrites it in the
        engine's ``cp`` array before every chunk.
    """

    kind = "residual"
    kind_id = RESIDUAL_OFFSET
    registered = False  # not a scenario kind
    base: Controller = field(default_factory=NoController)
    residual: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        if isinstance(self.base, ResidualController):
            raise InputError("base", "a residual controller cannot wrap another one")
        if is_host(self.base):
            raise InputError(
                "base", f'kind "{self.base.kind}" runs in Python on the host; it cannot be a base'
            )
        if self.base.kind == "numba":  # its kernel lives in its own copy of the loop
            raise InputError("base", 'kind "numba" cannot be a residual (gym env) base')
        if self.base.kind_id >= RESIDUAL_OFFSET:
            raise InputError("base", f"kind_id must be < {RESIDUAL_OFFSET}")
        r = tuple(self.residual)
        if len(r) != 3:
            raise InputError("residual", f"must have 3 entries (T, Fx, Fl), got {len(r)}")
        object.__setattr__(
            self, "residual", tuple(real(f"residual[{i}]", x) for i, x in enumerate(r))
        )
        # the controller's model of the plant is its base's; kind_id depends on the base,
        # so it is an instance attribute shadowing the class default
        object.__setattr__(self, "nominal", self.base.nominal)
        object.__setattr__(self, "kind_id", RESIDUAL_OFFSET + self.base.kind_id)

    @property
    def state_names(self) -> tuple[str, ...]:
        return self.base.state_names

    @property
    def signal_names(self) -> tuple[str, ...]:
        return self.base.signal_names

    @property
    def n_scratch(self) -> int:
        return self.base.n_scratch

    def fastest_rate(self) -> float:
        return self.base.fastest_rate()

    def breakpoints(self) -> tuple[float, ...]:
        return self.base.breakpoints()

    def init(self) -> np.ndarray:
        return self.base.init()

    def run_kernel(self, cp: np.ndarray, io: np.ndarray) -> None:
        """The base's kernel on the same ``cp``, plus the residual (its last three entries)."""
        self.base.run_kernel(cp, io)
        n = cp.shape[0]
        for i in range(3):
            io[IO_U + i] += cp[n - 3 + i]

    def params_array(self) -> np.ndarray:
        return np.concatenate(
            [np.asarray(self.base.params_array(), dtype=np.float64).ravel(), self.residual]
        )

    def describe(self) -> dict[str, Any]:
        return {"kind": self.kind, "residual": list(self.residual), "base": self.base.describe()}

    def options(self) -> dict[str, Any]:
        return {"residual": list(self.residual), "base": self.base.options()}
