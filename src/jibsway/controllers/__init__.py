"""Controllers: frozen gains, explicit state, one compiled kernel per kind."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..model.params import PlantParams
from .asrc import ASRC
from .base import Controller, ControlOutput
from .gslqi import GSLQI
from .hosted import HostController, HostRun
from .hsmc import HSMC
from .lqi import LQI
from .lqr import LQR
from .mpc import MPC
from .njit import NumbaController
from .none import NoController
from .operator import OperatorController
from .pd import PDController
from .python import PythonController
from .rasmc import RASMC
from .registry import check_dispatch, kinds_found
from .replay import ReplayController
from .smc import SMC

REGISTRY: dict[str, type[Controller]] = kinds_found()
"""Every scenario ``[controller] kind``, found from the classes' own declarations
(:func:`~jibsway.controllers.registry.kinds_found`): built-in compiled kinds, host kinds,
then ``python`` and ``numba`` (your own)."""


def make_controller(
    kind: str,
    options: dict[str, Any],
    nominal: PlantParams,
    base_dir: Path | None = None,
    target: np.ndarray | None = None,
) -> Controller:
    """Build the controller ``kind`` from its options (scenario ``[controller]`` keys)."""
    if kind not in REGISTRY:
        listed = ", ".join(f'"{k}"' for k in REGISTRY)
        raise InputError("controller.kind", f"must be one of {listed}, got {kind!r}")
    from .dispatch import DISPATCHED  # here: the compiled dispatch is the engine's to load

    cls = REGISTRY[kind]
    check_dispatch({kind: cls}, DISPATCHED)  # a new kind before its dispatch is regenerated
    return cls.from_options(options, nominal, base_dir, target)


__all__ = [
    "ASRC",
    "GSLQI",
    "HSMC",
    "LQI",
    "LQR",
    "MPC",
    "RASMC",
    "REGISTRY",
    "SMC",
    "ControlOutput",
    "Controller",
    "HostController",
    "HostRun",
    "NoController",
    "NumbaController",
    "OperatorController",
    "PDController",
    "PythonController",
    "ReplayController",
    "make_controller",
]
