"""Is the step small enough to be trusted?  Estimates of the fastest dynamics of a run.

RK4 is stable for ``|lambda dt| < 2.8`` on the real axis and accurate to about ``(lambda dt)^4``;
past ``lambda dt = 0.5`` its error is no longer small.  The rates estimated here are:

* the pendulum, ``sqrt(g / l (1 + m / Mt))`` at the shortest rope the run plans;
* friction near standstill, ``(peak level / epsilon) / inertia`` per axis: tanh's slope is
  a viscous damping ``f / epsilon`` on the axis's inertia;
* an end buffer (events set to ``buffer``): its spring-damper on the least mass it moves
  (:meth:`jibsway.engine.events.Limits.buffer_modes`; a step outside RK4's stability
  region for it is refused outright, :func:`jibsway.engine.events.rk4_step_bound`);
* the controller's own fastest rate (:meth:`Controller.fastest_rate`), checked against
  ``dt`` in continuous mode, against ``control_dt`` in sampled mode, and against a host
  controller's own period (:mod:`jibsway.engine.host`).
"""

from __future__ import annotations

import math

from .plan import route
from .system import CraneSystem, SimulationOptions

TRUSTED = 0.5  # largest rate * step still called accurate


def fastest_rates(system: CraneSystem) -> dict[str, float]:
    """Named rates [1/s] of the fastest dynamics the run can excite."""
    p = system.plant
    ref = system.reference
    l_short = min(system.initial.l, ref.l.start, *(m.target for m in ref.l.moves))
    rates = {"pendulum": math.sqrt(p.g / l_short * (1.0 + p.m / p.Mt))}
    if system.friction.enabled:
        inertia = {"alpha": p.J0, "x": p.Mt + p.m, "l": p.m}
        for axis in ("alpha", "x", "l"):
            f = getattr(system.friction, axis)
            level = max(f.f1, f.fs if f.fs is not None else f.f1)
            rates[f"friction {axis}"] = level / f.epsilon / inertia[axis]
    for event, (k, c, mass) in system.limits.buffer_modes(p).items():
        # the end buffer's fastest root of mass s^2 + c s + k = 0
        rates[f"{event} buffer"] = abs(-c - complex(c * c - 4.0 * k * mass) ** 0.5) / (2.0 * mass)
    rates["controller"] = system.controller.fastest_rate()
    return rates


def step_warnings(system: CraneSystem, options: SimulationOptions) -> list[str]:
    """Sentences for every rate the step cannot follow accurately."""
    out = []
    plan = route(system, options)  # the controller's own step: dt, control_dt, a host's period
    for name, rate in fastest_rates(system).items():
        step, which = options.dt, "dt"
        if name == "controller":
            step, which = plan.control_step, plan.control_key
        if rate * step > TRUSTED:
            out.append(
                f"{which} = {step:g} s is too large to be trusted for the {name} "
                f"(rate {rate:.3g} 1/s, rate * step = {rate * step:.3g} > {TRUSTED}); "
                f"use {which} <= {TRUSTED / rate:.2g} s"
            )
    return out
