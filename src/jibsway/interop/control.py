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

The engine holds each input over its step (a zero-order hold: the command of sample
``k`` acts from ``t_k`` to ``t_{k+1}``), while ``control.input_output_response``
interpolates its inputs linearly between the time points.  :func:`zoh_response` drives a
system with the engine's hold instead, so that the logged inputs of a run, ``result.u``,
reproduce its trajectory ``result.x``.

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
from .plant import PlantArrays, plant_derivative, refuse_drives, workspace

PARAM_NAMES = ("m", "Mt", "J0", "g")
"""The ``params`` of the system, in the order of the kernels' parameter vector."""


ZOH_TOLERANCES = {"rtol": 1e-10, "atol": 1e-12}
""":func:`zoh_response`'s default ``solve_ivp_kwargs``: tight, so that the difference to an
engine run is the engine's own RK4 error."""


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
    control = _import_control()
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
    refuse_drives(system, sc.source, "the python-control plant")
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
    ws = workspace()
    defaults = dict(zip(PARAM_NAMES, arrays.plant_params.tolist(), strict=True))
    index = [STATE_NAMES.index(n) for n in names]

    def updfcn(t: float, x: np.ndarray, u: np.ndarray, params: dict[str, Any]) -> np.ndarray:
        p = np.array([float(params.get(k, defaults[k])) for k in PARAM_NAMES])
        xs = np.ascontiguousarray(x, dtype=np.float64)
        us = np.ascontiguousarray(u, dtype=np.float64)
        out = np.empty(10)
        ok = plant_derivative(float(t), xs, us, arrays._replace(plant_params=p), False, ws, out)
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


def _import_control() -> Any:
    try:
        import control
    except ImportError as exc:
        raise ImportError("python-control is not installed: " + install_hint("control")) from exc
    return control


def zoh_response(
    sys: Any,
    timepts: Any,
    inputs: Any,
    initial_state: Any,
    params: dict[str, Any] | None = None,
    *,
    solve_ivp_method: str = "DOP853",
    solve_ivp_kwargs: dict[str, Any] | None = None,
) -> Any:
    """The response of ``sys`` to ``inputs`` held constant between the time points, as the
    engine holds them: ``control.input_output_response`` with a zero-order hold.

    ``inputs[:, k]`` acts from ``timepts[k]`` up to ``timepts[k + 1]``; the last column
    acts at the last time point only (it is the input reported there, as in a run's last
    sample).  Each stretch of equal inputs is one call of ``input_output_response``,
    started from where the previous one ended, so no solver step straddles a jump.  With
    a run of :func:`jibsway.simulate` or :func:`jibsway.engine.simulate`,
    ``zoh_response(plant_iosystem(sc), result.t, result.u.T, initial_state(sc))``
    reproduces ``result.x`` to the engine's RK4 error wherever the engine held the input
    over each step: a ``replay`` controller, ``mode = "sampled"``, a Python controller.
    A continuous-mode controller changes its command within a step (at every RK4 stage),
    which one logged sample per step does not carry.

    Parameters
    ----------
    sys
        A ``control.NonlinearIOSystem`` (:func:`plant_iosystem`, or any other).
    timepts
        Times [s], shape (N,), strictly increasing, N >= 2; need not be evenly spaced.
    inputs
        Shape (ninputs, N), python-control's layout (a run's ``result.u.T``).
    initial_state
        The state at ``timepts[0]``, shape (nstates,).
    params
        Passed on to ``input_output_response``.
    solve_ivp_method, solve_ivp_kwargs
        scipy's ``solve_ivp`` method and options for each stretch; default DOP853 at
        :data:`ZOH_TOLERANCES`.

    Returns
    -------
    control.TimeResponseData
        ``time`` = ``timepts``, ``states`` (nstates, N), ``outputs`` (noutputs, N),
        ``inputs`` = ``inputs``, labelled with the system's names.

    Raises
    ------
    InputError
        For times that are not increasing finite numbers, or inputs or an initial state of
        the wrong shape or with a non-finite entry.
    RuntimeError
        When ``solve_ivp`` fails on a stretch (python-control's own error).
    """
    control = _import_control()
    t = _real_array("timepts", timepts)
    if t.ndim != 1 or t.size < 2 or not np.all(np.diff(t) > 0):
        raise InputError("timepts", "must be at least 2 strictly increasing finite times [s]")
    n = t.size
    u = _real_array("inputs", inputs)
    if u.ndim == 1 and sys.ninputs == 1:
        u = u[None, :]
    if u.shape != (sys.ninputs, n):
        raise InputError(
            "inputs",
            f"must have shape (ninputs, N) = ({sys.ninputs}, {n}) (a run's result.u.T), "
            f"got {u.shape}",
        )
    x = _real_array("initial_state", initial_state)
    if x.shape != (sys.nstates,):
        raise InputError(
            "initial_state", f"must have {sys.nstates} entries (the system's states), got {x.shape}"
        )
    kwargs = dict(ZOH_TOLERANCES if solve_ivp_kwargs is None else solve_ivp_kwargs)
    # the starts of the stretches of equal inputs (the last column is held for no time)
    held = u[:, :-1]
    jumps = np.flatnonzero(np.any(held[:, 1:] != held[:, :-1], axis=0)) + 1
    starts = [0, *jumps.tolist()]
    ends = [*jumps.tolist(), n - 1]
    states = np.empty((sys.nstates, n))
    outputs = np.empty((sys.noutputs, n))
    for a, b in zip(starts, ends, strict=True):
        span = t[a : b + 1]
        res = control.input_output_response(
            sys,
            span,
            np.repeat(u[:, a : a + 1], span.size, axis=1),
            x,
            params=params,
            solve_ivp_method=solve_ivp_method,
            solve_ivp_kwargs=dict(kwargs),
            return_states=True,
            squeeze=False,
        )
        states[:, a : b + 1] = res.states
        outputs[:, a : b + 1] = res.outputs
        x = res.states[:, -1]
    # the last point's output with the last column (a system with feedthrough sees it there)
    outputs[:, -1] = np.asarray(sys.output(t[-1], x, u[:, -1], params)).reshape(-1)
    return control.TimeResponseData(
        t,
        outputs,
        states,
        u,
        params=params,
        output_labels=sys.output_labels,
        input_labels=sys.input_labels,
        state_labels=sys.state_labels,
        sysname=sys.name,
        title="Zero-order-hold response for " + sys.name,
        return_x=True,
        squeeze=False,
    )


def _real_array(key: str, value: Any) -> np.ndarray:
    """``value`` as a float64 array of finite real numbers, or the one-line refusal."""
    try:
        a = np.asarray(value)
    except (TypeError, ValueError):
        raise InputError(key, "must be an array of finite real numbers") from None
    if a.dtype.kind not in "iuf" or not np.all(np.isfinite(a)):
        raise InputError(key, "must be an array of finite real numbers")
    return a.astype(np.float64)
