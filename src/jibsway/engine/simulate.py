"""``simulate``: the one entry point that runs a :class:`CraneSystem`."""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from .contract import CraneData, CraneModel, hoist_width, make_data, make_model, make_result
from .events import collect
from .plan import Plan, check_reference_solver_support, route
from .result import SimulationResult
from .status import STATUS_EVENT, STATUS_OF_CODE, STATUS_OK, status_message
from .stepcheck import step_warnings
from .stream import Block, NoiseRows, Sink, Store
from .system import CraneSystem, Progress, SimulationOptions
from .userloop import loop_kernels

ProgressCallback = Progress
"""Called as ``progress(t_done, t_total)`` during long runs."""

_STATUS = STATUS_OF_CODE  # the names of earlier versions
_message = status_message

__all__ = ["ProgressCallback", "check_reference_solver_support", "simulate"]


def simulate(
    system: CraneSystem,
    options: SimulationOptions | None = None,
    progress: ProgressCallback | None = None,
    sink: Sink | None = None,
) -> SimulationResult:
    """Simulate ``system``; the result carries a status instead of raising halfway.

    Parameters
    ----------
    system
        Plant, effects, reference and controller.
    options
        Step, duration, mode and method (defaults: 15 s, 1 ms, continuous, RK4).
    progress
        Called with ``(t_done, t_total)`` about every half second on long runs.
    sink
        Stream the run (:mod:`jibsway.engine.stream`): every chunk of samples goes to
        ``sink.write`` as the run goes, and the memory used does not grow with the run.
        (The host and ``dop853`` paths keep the run and hand it over whole at the end.)

    Returns
    -------
    SimulationResult
        The trajectory up to the last valid sample, with ``status`` and ``message``; with
        a ``sink``, the last sample only (``first`` is its index).
    """
    plan = route(system, options, stream=sink is not None)
    options = plan.options  # a numba controller runs sampled every control_dt, always
    plan.check_memory()  # before the first array is allocated
    system.controller.check_run(options.dt, options.duration, options.control_dt or options.dt)
    model = make_model(system, options, noise=not plan.streamed)
    if plan.path == "host":  # a Python controller (engine/host.py)
        from .host import simulate_host

        result = simulate_host(system, options, model, progress)
    elif plan.path == "dop853":
        from .reference_solver import simulate_dop853

        result = simulate_dop853(system, options, model, progress)
    else:
        result = _simulate_rk4(system, plan, model, progress, sink)
    if sink is not None and not plan.streamed:  # kept whole: hand it over whole
        p = result.plant_states
        hoist = result.hoist if result.hoist is not None else np.zeros((0, 0))
        sink.write(0, Block(result.x, result.z, result.u, result.u_cmd, result.signals, p, hoist))
        sink.close()
        result = _last_only(result)
    warnings = step_warnings(system, options) if plan.fixed_step else []
    return replace(result, warnings=tuple(warnings))


def _last_only(result: SimulationResult) -> SimulationResult:
    """``result`` reduced to its last sample (what a streamed run returns)."""
    m = result.t.size
    tail = slice(m - 1, m)
    return replace(
        result,
        t=result.t[tail].copy(),
        x=result.x[tail].copy(),
        u=result.u[tail].copy(),
        u_cmd=result.u_cmd[tail].copy(),
        z=result.z[tail].copy(),
        signals=result.signals[tail].copy(),
        p=result.plant_states[tail].copy(),
        hoist=None if result.hoist is None else result.hoist[tail].copy(),
        first=m - 1,
    )


def _simulate_rk4(
    system: CraneSystem,
    plan: Plan,
    model: CraneModel,
    progress: ProgressCallback | None,
    sink: Sink | None = None,
) -> SimulationResult:
    options = plan.options
    n = options.n_steps
    dt = options.dt
    store: Store | None = None
    if sink is None:
        data: CraneData = make_data(model, n + 1)
    else:  # streamed: windows of rows that the chunks pass to the sink (engine/stream.py)
        data = make_data(model, 1)  # the kernels' carry and workspace; rows from the store
        sensor = system.sensor
        rows = NoiseRows(sensor.seed, sensor.noise_std) if sensor.noisy else None
        store = Store(
            model.init_x,
            model.init_z,
            n,
            model.ctrl_nsig,
            model.sensor_delay,
            rows,
            sink,
            p0=model.plant_init,
            hoist=hoist_width(model),
        )
    # bounded chunks even without progress: SIGTERM and Ctrl-C are seen between them
    chunk = min(n, 200_000) if progress is None else max(1000, min(n, 20000))
    kern = loop_kernels(system.controller)  # rk4, or its copy with a numba controller inside
    if store is not None:
        chunk = store.chunk
    k = 0
    status = STATUS_OK
    last = n
    started = time.perf_counter()
    while k < n:
        k_end = min(n, k + chunk)
        if store is not None:
            out_x, out_z, out_u, out_ucmd, out_sig, out_p, out_hoist, noise = store.window(k, k_end)
            data = data._replace(
                out_x=out_x,
                out_z=out_z,
                out_u=out_u,
                out_ucmd=out_ucmd,
                out_sig=out_sig,
                out_p=out_p,
                out_hoist=out_hoist,
            )
            model = model._replace(sensor_noise=noise)
        status, last = kern.run_rk4(k, k_end, model, data)
        if status != STATUS_OK:
            break
        if store is not None:
            store.hand(k_end)
        k = k_end
        if progress is not None and time.perf_counter() - started > 0.5:
            progress(k * dt, n * dt)
    hit = kern.log_final(last, model, data)
    fail, ev_out = data.fail, data.ev_out
    if hit >= 0 and status == STATUS_OK:
        status = STATUS_EVENT
        fail[0], fail[1], fail[2] = last * dt, float(hit), ev_out[hit, 1]
    first = 0
    if store is not None:  # the sink has the samples; the result keeps the last one
        x, z, u, ucmd, sig, p, hoist = store.finish(last)
        data = data._replace(
            out_x=x, out_z=z, out_u=u, out_ucmd=ucmd, out_sig=sig, out_p=p, out_hoist=hoist
        )
        first = last
    result = make_result(system, model, data, last + 1 - first, STATUS_OF_CODE[status], first)
    return replace(result, events=collect(system.limits, ev_out))
