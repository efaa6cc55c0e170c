"""The host-controller path: a Python controller sampled while the compiled RK4 integrates.

For a :class:`~jibsway.controllers.hosted.HostController` :func:`jibsway.engine.simulate`
comes here.  Every control period (``every = period / dt`` steps):

1. the measured state at sample ``k`` is computed by the engine's own sensor model
   (:func:`jibsway.engine.rk4.measure`: delay, noise, quantization) and the reference at
   ``t_k = k dt`` by the engine's reference kernel;
2. the stepper's ``step(t_k, y, ref)`` gives the command; it is written into the
   controller's parameter vector, where the compiled kernel
   :func:`~jibsway.controllers.hosted.host_eval` reads it;
3. :func:`jibsway.engine.rk4.run_rk4` integrates steps ``k .. k + every - 1`` in sampled
   mode with ``control_every = every``: at step ``k`` it evaluates that kernel, applies the
   drives (rate limit, saturation) and holds the result (zero-order hold).

So the plant, friction, disturbances, wind, drives, events, stop checks and the logged
trajectory are those of the compiled sampled mode, computed by the same kernels: a host
controller that returns what a built-in kernel returns gives the compiled sampled run of
that controller bit for bit (a test checks it).  The final sample is logged as the compiled
path logs it (:func:`jibsway.engine.rk4.log_final`), with one more ``step`` call when it
falls on a control sample.  A stepper that raises (any exception but
``KeyboardInterrupt``, ``SystemExit`` included), or returns anything but three finite
numbers, stops the run: status ``controller_failed``, and a message naming the time, the
controller and what went wrong.  The trajectory is kept up to that sample, whose logged
input is the previous command (the drives hold it).
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from .._jit import kernel
from ..controllers.hosted import HostControlError, HostController, HostRun, HostStepper
from ..model.reference import reference_eval
from .contract import CraneData, CraneModel, make_data, make_result
from .events import collect
from .result import SimulationResult, Status
from .rk4 import log_final, measure, run_rk4
from .status import STATUS_EVENT, STATUS_OF_CODE, STATUS_OK
from .system import CraneSystem, Progress, SimulationOptions


@kernel
def host_sample(k: int, t: float, m: CraneModel, d: CraneData) -> None:
    """``d.ws.y``: the measured state at sample ``k``; ``d.ws.buf9``: the reference at ``t``."""
    w = d.ws
    for i in range(10):
        w.X[i] = d.out_x[k, i]
    measure(k, w.X, d.out_x, m.sensor_noise, m.sensor_delay, m.sensor_quant, w.y)
    reference_eval(t, m.ref_moves, m.ref_count, m.ref_start, w.buf9)


def host_period(controller: HostController, options: SimulationOptions) -> float:
    """The control period of ``controller`` in a run with ``options`` [s]."""
    assert options.control_dt is not None
    return controller.control_period(options.control_dt)


class HostStepError(Exception):
    """A stepper's failure, as the sentence for the result's message."""


def host_command(
    stepper: HostStepper, ctrl: HostController, t: float, y: np.ndarray, ref: np.ndarray
) -> np.ndarray:
    """The stepper's command and signals at ``t`` as ``cp``; raises :class:`HostStepError`."""
    nsig = len(ctrl.signal_names)
    try:
        raw = stepper.step(t, y.copy(), ref.copy())
        u = np.asarray(raw, dtype=np.float64)
        signals = getattr(stepper, "signals", None) if nsig else None
        sig = np.zeros(0) if signals is None else np.asarray(signals(), dtype=np.float64)
    except HostControlError as exc:  # the controller's own account of what failed
        raise HostStepError(str(exc)) from None
    except KeyboardInterrupt:  # Ctrl-C still interrupts the command
        raise
    except BaseException as exc:  # a failing controller is a result, not a traceback or exit
        raise HostStepError(f"{type(exc).__name__}: {exc}") from None
    if u.shape != (3,) or not np.all(np.isfinite(u)):
        raise HostStepError(f"step returned {raw!r}; it must return 3 finite numbers [T, Fx, Fl]")
    if sig.shape != (nsig,):
        raise HostStepError(f"signals() returned {sig.size} values; {nsig} are logged")
    return np.concatenate([u, sig])


def simulate_host(
    system: CraneSystem,
    options: SimulationOptions,
    model: CraneModel,
    progress: Progress | None,
) -> SimulationResult:
    """Run ``system`` (whose controller is a host controller) with RK4; see the module."""
    ctrl = system.controller
    assert isinstance(ctrl, HostController)
    n = options.n_steps
    dt = options.dt
    every = max(1, round(host_period(ctrl, options) / dt))
    # sampled mode every `every` steps; cp is the command the host writes each period
    model = model._replace(
        opt_sampled=True, opt_control_every=every, ctrl_params=np.zeros_like(model.ctrl_params)
    )
    cp = model.ctrl_params
    data = make_data(model, n + 1)
    y, ref = data.ws.y, data.ws.buf9
    failure: tuple[float, str] | None = None
    stepper = ctrl.stepper()

    step_times: list[float] = []

    def command(k: int) -> bool:
        nonlocal failure
        t = k * dt  # the time the compiled loop gives sample k
        host_sample(k, t, model, data)
        began = time.perf_counter()
        try:
            cp[:] = host_command(stepper, ctrl, t, y, ref)
        except HostStepError as f:
            failure = (t, str(f))
            return False
        finally:
            step_times.append(time.perf_counter() - began)
        return True

    began = time.perf_counter()
    try:
        stepper.reset(
            HostRun(dt=dt, period=every * dt, duration=n * dt, reference=system.reference)
        )
    except KeyboardInterrupt:
        raise
    except BaseException as exc:
        failure = (0.0, f"reset failed: {type(exc).__name__}: {exc}")
    reset_s = time.perf_counter() - began
    k = 0
    status = STATUS_OK
    last = 0 if failure else n
    sampled_at = -1
    started = time.perf_counter()
    reported = started
    while failure is None and k < n:
        if not command(k):
            last = k
            break
        sampled_at = k
        k_end = min(n, k + every)
        status, last = run_rk4(k, k_end, model, data)
        if status != STATUS_OK:
            break
        k = k_end
        now = time.perf_counter()
        if progress is not None and now - reported > 0.5:
            reported = now
            progress(k * dt, n * dt)
    if failure is None and last % every == 0 and last != sampled_at and not command(last):
        pass  # the final sample's command failed: logged with the previous command
    hit = log_final(last, model, data)
    fail, ev_out = data.fail, data.ev_out
    if hit >= 0 and status == STATUS_OK and failure is None:
        status = STATUS_EVENT
        fail[0], fail[1], fail[2] = last * dt, float(hit), ev_out[hit, 1]
    st = Status.CONTROLLER_FAILED if failure else STATUS_OF_CODE[status]
    result = make_result(system, model, data, last + 1, st)
    if failure is not None:
        t_fail, text = failure
        message = f"stopped at t = {t_fail:.4f} s: controller {ctrl.label()} failed: {text}"
        result = replace(result, message=message)
    return replace(
        result,
        events=collect(system.limits, ev_out),
        host=_stats(stepper, every * dt, step_times, reset_s),
    )


def _stats(
    stepper: HostStepper, period: float, step_times: list[float], reset_s: float
) -> dict[str, float]:
    """``result.host``: the period, the samples, the wall time of ``reset`` and of the
    ``step`` calls (wall times vary from run to run; the trajectory does not)."""
    ms = np.array(step_times) * 1e3
    out = {"control_period_s": period, "samples": float(ms.size), "reset_ms": 1e3 * reset_s}
    if ms.size:
        out["step_ms_median"] = float(np.median(ms))
        out["step_ms_max"] = float(np.max(ms))
        out["step_ms_total"] = float(np.sum(ms))
    extra = getattr(stepper, "stats", None)
    if callable(extra):
        # statistics are a courtesy: never fail (or exit) a finished run on them
        try:
            out.update({str(k): float(v) for k, v in extra().items()})
        except KeyboardInterrupt:
            raise
        except BaseException:
            pass
    return out
