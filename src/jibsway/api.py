"""The top-level API: ``jibsway.load`` and ``jibsway.simulate``.

::

    import jibsway

    scenario = jibsway.load("paper/fig2", overrides={"plant.m": 0.8})
    result = jibsway.simulate(scenario)                  # the scenario's controller
    result = jibsway.simulate(scenario, controller=obj)  # your object instead
    print(result.status, result.message)
    print(result.metrics["t_c_x"])                       # the numbers of metrics.json
    frame = result.to_pandas()                              # the columns of trajectory.csv

``obj`` is any object with ``reset(run)`` and ``step(t, y, ref) -> [T, Fx, Fl]`` (the
protocol of ``kind = "python"``, :mod:`jibsway.controllers.python`), or a jibsway
controller (:mod:`jibsway.controllers`).  The result is a
:class:`~jibsway.engine.result.SimulationResult`, its ``status`` a
:class:`~jibsway.engine.result.Status`; a scenario is a
:class:`~jibsway.scenario.sections.Scenario`.  These are what ``import jibsway`` exports
(lazily: the engine is imported on first use, so ``import jibsway`` stays light).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .errors import InputError

if TYPE_CHECKING:
    from .engine.result import SimulationResult
    from .engine.simulate import ProgressCallback
    from .engine.system import SimulationOptions
    from .scenario.sections import Scenario


_OVERRIDES = 'give a mapping {"plant.m": 0.8} or a list of "key=value"'


def load(
    path_or_name: str | Path,
    overrides: Mapping[str, Any] | Iterable[str] = (),
) -> Scenario:
    """Load and validate a scenario file, or a shipped scenario by name.

    Parameters
    ----------
    path_or_name
        A ``.toml`` path, or the name of a shipped scenario (``"paper/fig2"``: the file
        ``jibsway/scenarios/paper/fig2.toml`` of the installed package).
    overrides
        Changes to the file before it is validated: a mapping ``{"plant.m": 0.8}`` of
        dotted keys to values in file units (degrees where files take degrees), or
        ``--set`` strings ``["plant.m=0.8"]``.

    Returns
    -------
    Scenario
        ``scenario.system`` and ``scenario.options`` are what :func:`simulate` runs.

    Raises
    ------
    InputError
        A bad file or value, with the file, the key and what is allowed.
    """
    from ._io import resolve
    from .scenario import build, parse_key, read_toml, set_path
    from .scenario.shipped import locate

    if not isinstance(path_or_name, str | Path):
        raise InputError(
            "path_or_name",
            f"must be a .toml path or a shipped scenario's name, got {type(path_or_name).__name__}",
        )
    path = locate(path_or_name)
    if isinstance(overrides, Mapping):
        data = read_toml(path)
        for key, value in overrides.items():
            if not isinstance(key, str):
                raise InputError(
                    str(key), "override keys are dotted names like plant.m", "overrides"
                )
            set_path(data, parse_key(key, "overrides"), _plain(value, key), "overrides")
        return build(data, str(path), resolve(path, "(file)", str(path)).parent)
    if isinstance(overrides, str):
        raise InputError("overrides", _OVERRIDES)
    from .scenario import load as load_file

    try:
        sets = list(overrides)
    except TypeError:
        raise InputError("overrides", _OVERRIDES) from None
    for text in sets:
        if not isinstance(text, str):
            raise InputError(
                "overrides", f'each override is a string "key=value", got {type(text).__name__}'
            )
    return load_file(path, sets)


def _plain(value: Any, key: str, depth: int = 0) -> Any:
    """An override's value as a TOML document holds it: numpy scalars as Python numbers
    and bools, numpy arrays and tuples as lists; nesting and integers checked as in files
    (:func:`~jibsway.scenario.read.check_document`)."""
    from ._validate import plain
    from .scenario.read import MAX_DEPTH, check_document

    if depth > MAX_DEPTH:  # a self-containing list included
        raise InputError(key, f"nests arrays or tables more than {MAX_DEPTH} deep", "overrides")
    value = plain(value)
    if type(value).__module__ == "numpy" and hasattr(value, "tolist"):
        value = value.tolist()  # an array: nested lists of Python numbers
    if isinstance(value, list | tuple):
        value = [_plain(x, key, depth + 1) for x in value]
    elif isinstance(value, Mapping):
        if not all(isinstance(k, str) for k in value):
            raise InputError(key, "the keys of a table value must be strings", "overrides")
        value = {k: _plain(x, key, depth + 1) for k, x in value.items()}
    if depth == 0:
        check_document(value, "overrides", key)
    return value


def simulate(
    scenario: Scenario | str | Path,
    controller: Any = None,
    *,
    options: SimulationOptions | None = None,
    progress: ProgressCallback | None = None,
) -> SimulationResult:
    """Simulate a scenario, with its own controller or with ``controller``.

    Parameters
    ----------
    scenario
        A :class:`~jibsway.scenario.sections.Scenario` from :func:`load` (or a path or
        shipped name, loaded first).
    controller
        ``None``: the scenario's controller.  A jibsway controller object
        (:mod:`jibsway.controllers`), or any object with ``reset(run)`` and
        ``step(t, y, ref) -> [T, Fx, Fl]``, sampled every ``control_dt`` as
        ``kind = "python"`` is (:mod:`jibsway.controllers.python`; its nominal model
        is the scenario's).
    options
        Replaces ``scenario.options`` (step, duration, mode, method).
    progress
        Called with ``(t_done, t_total)`` about every half second on long runs.

    Returns
    -------
    SimulationResult
        The trajectory up to the last valid sample, with ``status`` and ``message``: a run
        that stops (a limit, a diverging state, a failing controller) is a result, not an
        exception.  ``result.metrics`` holds what ``jibsway simulate`` writes to
        ``metrics.json`` for the same run (all but ``jibsway_version`` and
        ``wall_time_s``).

    Raises
    ------
    InputError
        A controller object without ``reset``/``step``, or a run the controller cannot
        serve (``dop853`` with a Python controller, a period that is not a multiple of dt).
    """
    from .controllers.base import Controller
    from .controllers.python import PythonController
    from .engine.simulate import simulate as run

    sc = load(scenario) if isinstance(scenario, str | Path) else scenario
    system = sc.system
    if controller is not None:
        if isinstance(controller, Controller):
            ctrl: Controller = controller
        else:
            ctrl = PythonController.wrap(controller, nominal=system.controller.nominal)
        system = replace(system, controller=ctrl)
    opts = options or sc.options
    from .analysis.metrics import basic_metrics

    result = run(system, opts, progress=progress)
    return replace(result, metrics=basic_metrics(result, system.reference))
