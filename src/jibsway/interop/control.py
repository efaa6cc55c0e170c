"""A scenario's plant as a python-control ``NonlinearIOSystem``, and back.

:func:`plant_iosystem` gives the true plant of a scenario (its parameters, friction (9)
with the Stribeck terms when configured, the disturbance parts and the wind as functions
of time, optionally the drive saturation) as a ``control.NonlinearIOSystem`` with inputs
``T, Fx, Fl`` [N m, N, N], the ten states of ``trajectory.csv`` (SI, rad) and, as outputs,
the states or a chosen subset.  ``control.input_output_response``, ``control.find_eqpt``
and ``control.linearize`` then work at any operating point.  The other way round,
:meth:`jibsway.analysis.linear.LinearModel.to_statespace` gives the linearization as
a ``control.StateSpace``, and a gain from ``control.lqr`` on it is accepted by the
``lqr`` controller as ``controller.K``.

The system's ``params`` are ``m, Mt, J0, g``: the scenario's plant by default, and any
of them may be changed per call (``params={"m": 0.8}``).  The disturbances and the wind
are functions of time only, so they move the equilibrium, not the Jacobians; linearize at
a time where they vanish to compare with :func:`~jibsway.analysis.linear.linearize_scenario`.

python-control is imported only here (the ``control`` extra).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError, install_hint
from ..model.devices import INPUT_NAMES, STATE_NAMES
from ..scenario import Scenario
from .plant import PlantArrays, plant_derivative, workspace

PARAM_NAMES = ("m", "Mt", "J0", "g")
"""The ``params`` of the system, in the order of the kernels' parameter vector."""


def _scenario(scenario: Scenario | str | Path) -> Scenario:
    if isinstance(scenario, Scenario):
        return scenario
    from ..scenario import load

    return load(scenario)


def plant_iosystem(
    scenario: Scenario | str | Path,
    outputs: Sequence[str] | None = None,
    *,
    friction: bool = True,
    disturbance: bool = True,
    wind: bool = True,
    saturation: bool = False,
    name: str = "jibsway",
) -> Any:
    """The scenario's true plant as a ``control.NonlinearIOSystem``.

    Parameters
    ----------
    scenario
        A loaded scenario (:func:`jibsway.scenario.load`) or the path of a file.
    outputs
        Names of the states to output (default all ten, in the state order).
    friction, disturbance, wind
        Include the scenario's friction (9), disturbance parts and wind (default: all).
    saturation
        Clip the inputs at the scenario's ``[actuator]`` saturation (default: no).  Rate
        limits are a state of the drive, not of the plant: a scenario with them is refused
        here.
    name
        The system's name.

    Returns
    -------
    control.NonlinearIOSystem
        States ``alpha, x, l, theta1, theta2, alpha_dot, ..., theta2_dot``, inputs
        ``T, Fx, Fl``, outputs named like the states they are, ``params`` ``m, Mt, J0, g``.

    Raises
    ------
    InputError
        For an unknown output name or a saturated system with rate limits.
    ImportError
        When python-control is not installed (``pip install ".[control]"`` in a clone).
    """
    try:
        import control
    except ImportError as exc:
        raise ImportError("python-control is not installed: " + install_hint("control")) from exc
    sc = _scenario(scenario)
    system = sc.system
    names = tuple(STATE_NAMES if outputs is None else outputs)
    for out_name in names:
        if out_name not in STATE_NAMES:
            raise InputError(
                "outputs", f"unknown state {out_name!r}; allowed: {', '.join(STATE_NAMES)}"
            )
    if len(set(names)) != len(names) or not names:
        raise InputError("outputs", "must name each state at most once, and at least one")
    if saturation and any(math.isfinite(r) for r in system.actuator.max_rate):
        axis = next(i for i, r in enumerate(system.actuator.max_rate) if math.isfinite(r))
        raise InputError(
            f"actuator.{INPUT_NAMES[axis]}_rate",
            "a rate limit is a state of the drive, not part of the plant; plant_iosystem "
            "models saturation only (remove the rate limits, or saturation=False)",
            sc.source,
        )
    arrays = PlantArrays.from_system(
        system,
        sc.options.duration,
        friction=friction,
        disturbance=disturbance,
        wind=wind,
        saturation=saturation,
    )
    a = arrays
    ws = workspace()
    defaults = dict(zip(PARAM_NAMES, arrays.p.tolist(), strict=True))
    index = [STATE_NAMES.index(n) for n in names]

    def updfcn(t: float, x: np.ndarray, u: np.ndarray, params: dict[str, Any]) -> np.ndarray:
        p = np.array([float(params.get(k, defaults[k])) for k in PARAM_NAMES])
        xs = np.ascontiguousarray(x, dtype=np.float64)
        us = np.ascontiguousarray(u, dtype=np.float64)
        out = np.empty(10)
        ok = plant_derivative(
            float(t), xs, us, p, a.fr, a.dparts, a.dcomp, a.wparts, a.wcomps, a.wdir, a.wtab,
            a.umax, False, ws, out,
        )  # fmt: skip
        if not ok:
            out[:] = math.nan  # M not positive definite: outside the model's domain
        return out

    def outfcn(t: float, x: np.ndarray, u: np.ndarray, params: dict[str, Any]) -> np.ndarray:
        return np.asarray(x, dtype=np.float64)[index]

    return control.NonlinearIOSystem(
        updfcn,
        outfcn,
        inputs=list(INPUT_NAMES),
        outputs=list(names),
        states=list(STATE_NAMES),
        params=defaults,
        name=name,
    )


def initial_state(scenario: Scenario | str | Path) -> np.ndarray:
    """The scenario's initial state (10, SI), the ``X0`` of ``input_output_response``."""
    return _scenario(scenario).system.initial.to_array()
