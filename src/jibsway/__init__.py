"""jibsway: tower crane simulation and anti-sway control.

The layers import one way: ``model`` (plant, friction, disturbances, references), then
``controllers``, then ``engine`` (compiled RK4, DOP853 reference), then ``scenario`` and
``analysis``, then ``plotting`` and ``cli``.  Importing the package loads numpy and the
model; numba compiles kernels only when they are first used, matplotlib only when
something plots.

The API: ``jibsway.load(path_or_name, overrides=...)`` gives a scenario,
``jibsway.simulate(scenario, controller=...)`` a result (see :mod:`jibsway.api`).
"""

from __future__ import annotations

from importlib import metadata as _metadata
from typing import TYPE_CHECKING, Any

try:
    __version__ = _metadata.version("jibsway")
except _metadata.PackageNotFoundError:  # running from a source tree without installing
    __version__ = "0.0.0+unknown"

# gymnasium.make("jibsway/TowerCrane-v0") after `import jibsway`, without importing
# gymnasium here: see jibsway/_gym_hook.py
from . import _gym_hook as _gym_hook

_gym_hook.install()

# the API (jibsway/api.py) is imported on first use so that `import jibsway` stays light
if TYPE_CHECKING:
    from .api import load, simulate
    from .engine.result import SimulationResult, Status
    from .scenario.sections import Scenario


def __getattr__(name: str) -> Any:
    if name in ("load", "simulate"):
        from . import api

        return getattr(api, name)
    if name in ("SimulationResult", "Status"):
        from .engine import result

        return getattr(result, name)
    if name == "Scenario":
        from .scenario.sections import Scenario

        return Scenario
    raise AttributeError(f"module 'jibsway' has no attribute {name!r}")


__all__ = ["Scenario", "SimulationResult", "Status", "__version__", "load", "simulate"]


def __dir__() -> list[str]:
    """The API only (what tab completion and ``dir`` show); the subpackages are imported
    by name (``import jibsway.engine``), and the module's own helpers stay out of view."""
    return sorted(__all__)
