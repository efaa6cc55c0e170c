"""The co-simulation slave of ``jibsway export-fmu``: source text that goes into each FMU.

jibsway never imports this module to run it.  ``export-fmu`` writes the FMU's script
as the plant's generated source (:func:`jibsway.interop.codegen.closure_source` of
:func:`~jibsway.interop.plant.plant_derivative`) followed by the text of this file
below the line ``# --- FMU script ---``, with the constants ``STATES`` and ``ARRAYS``
written from the package; the imports above that line only let linters and type checkers
read the class.  The script needs Python 3.10+ and numpy, nothing else
(pythonfmu embeds its own Python part in the FMU).
"""
# isort: skip_file

from __future__ import annotations

from jibsway.interop.fmu import ARRAYS, STATES
from jibsway.interop.plant import plant_derivative, workspace

# --- FMU script ---
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Real
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Status

UNITS = ("rad", "m", "m", "rad", "rad", "rad/s", "m/s", "m/s", "rad/s", "rad/s")
INPUTS = (("T", "slew torque [N m]"), ("Fx", "trolley force [N]"), ("Fl", "hoist force [N]"))
PARAMETERS = (
    ("m", "payload mass [kg]"),
    ("Mt", "trolley mass [kg]"),
    ("J0", "jib inertia [kg m^2]"),
    ("g", "gravitational acceleration [m/s^2]"),
    ("dt", "internal RK4 step [s]; communication steps must be whole multiples of it"),
)
GRID_TOL = 1e-9  # relative: a communication time or step this close to the grid is on it
MAX_STEPS = 100_000  # internal steps in one do_step (100 s at dt = 1 ms): one call stays bounded


class JibswayCrane(Fmi2Slave):
    """The tower crane's plant: inputs T, Fx, Fl; outputs the ten states; RK4 inside."""

    author = "jibsway"
    description = "Tower crane plant exported by jibsway (RK4 at a fixed internal step)"

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        resources = Path(self.resources)
        data = np.load(resources / "plant.npz")
        arrays = {k: np.ascontiguousarray(data[k], dtype=np.float64) for k in data.files}
        info = json.loads((resources / "plant.json").read_text(encoding="utf-8"))
        self.version = info["jibsway_version"]
        self._theta2_limit = float(info["theta2_limit"])
        # the plant's arrays in plant_derivative's order, after the parameter vector p
        self._arrays = [arrays[k] for k in ARRAYS]
        x0 = arrays["x0"]
        self._x = x0.copy()
        self._ws = workspace()
        self._k = np.zeros((4, 10))
        self._failed = ""
        self.m, self.Mt, self.J0, self.g = (float(v) for v in arrays["p"])
        self.dt = float(info["dt"])
        # the scenario's run as the default experiment; one communication step per dt
        self.default_experiment = DefaultExperiment(0.0, float(info["duration"]), self.dt)
        self.T = self.Fx = self.Fl = 0.0
        for name, text in INPUTS:
            self.register_variable(
                Real(
                    name,
                    causality=Fmi2Causality.input,
                    variability=Fmi2Variability.continuous,
                    description=text,
                    start=0.0,
                )
            )
        for name, unit, value in zip(STATES, UNITS, x0, strict=True):
            setattr(self, name, float(value))
            self.register_variable(
                Real(
                    name,
                    causality=Fmi2Causality.output,
                    variability=Fmi2Variability.continuous,
                    initial=Fmi2Initial.exact,
                    description=f"[{unit}]",
                )
            )
        for name, text in PARAMETERS:
            self.register_variable(
                Real(
                    name,
                    causality=Fmi2Causality.parameter,
                    variability=Fmi2Variability.fixed,
                    description=text,
                )
            )

    def _refuse(self, message: str) -> bool:
        """Refuse a call that the plant cannot honour; the instance stays usable.

        pythonfmu 0.7 maps ``do_step`` returning False to fmi2Discard (nothing computed:
        the last successful time is the current one) and a raised exception to fmi2Fatal,
        which would end every instance; so a refusal is a Discard with an error log line.
        """
        self.log(message, Fmi2Status.error)
        return False

    def _fail(self, message: str) -> bool:
        """The plant left its domain: this and every later step is refused."""
        self._failed = message
        return self._refuse(message)

    def _check_step(self, current_time: float, step_size: float) -> str:
        """Why ``do_step(current_time, step_size)`` cannot be taken, or ``""``."""
        dt = self.dt
        if not (isinstance(dt, float) and math.isfinite(dt) and dt > 0.0):
            return f"parameter dt = {dt!r} s must be a finite number > 0"
        for name in ("m", "Mt", "J0"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                return f"parameter {name} = {value!r} must be a finite number > 0"
        if not math.isfinite(self.g):
            return f"parameter g = {self.g!r} must be finite"
        for name, _ in INPUTS:
            if not math.isfinite(getattr(self, name)):
                return f"input {name} = {getattr(self, name)!r} is not finite"
        if not math.isfinite(current_time):
            return f"communication time {current_time!r} s is not finite"
        if not (math.isfinite(step_size) and step_size > 0.0):
            return f"communication step {step_size!r} s must be a finite number > 0"
        n = step_size / dt
        if n > MAX_STEPS + 0.5:
            return (
                f"communication step {step_size!r} s is {n:.4g} internal steps of dt = "
                f"{dt!r} s; at most {MAX_STEPS} are taken in one step (split it)"
            )
        k = round(n)
        if k < 1 or abs(step_size - k * dt) > GRID_TOL * step_size:
            return (
                f"communication step {step_size!r} s is not a whole multiple of the "
                f"internal step dt = {dt!r} s"
            )
        k0 = current_time / dt
        if abs(k0) > 2.0**52:  # past it the grid's times are not exact in float64
            return f"communication time {current_time!r} s is beyond 2**52 steps of dt"
        if abs(current_time - round(k0) * dt) > GRID_TOL * max(1.0, abs(current_time)):
            return f"communication time {current_time!r} s is not on the dt grid"
        return ""

    def do_step(self, current_time: float, step_size: float) -> bool:
        """Advance ``step_size`` seconds in RK4 steps of ``dt``, the inputs held."""
        if self._failed:
            return self._refuse(f"the plant left its domain earlier: {self._failed}")
        why = self._check_step(current_time, step_size)
        if why:
            return self._refuse(why)
        dt = self.dt
        n = round(step_size / dt)
        k0 = round(current_time / dt)
        p = np.array([self.m, self.Mt, self.J0, self.g])
        u = np.array([self.T, self.Fx, self.Fl], dtype=np.float64)
        fr, dparts, dcomp, wparts, wcomps, wdir, wtab, umax = self._arrays
        X = self._x
        K = self._k
        ws = self._ws
        h6 = dt / 6.0
        for j in range(n):
            t = (k0 + j) * dt
            t_next = (k0 + j + 1) * dt
            ok = True
            # classic RK4 (ode4), as the engine: stages at t, t + dt/2, t + dt/2, t + dt;
            # the last stage takes the time functions' limit from below
            where = f"at t = {t_next:.4f} s"
            try:  # a stage past the float range (huge inputs) fails in math, not as inf
                with np.errstate(over="ignore", invalid="ignore"):
                    for s in range(4):
                        h = 0.0 if s == 0 else (dt if s == 3 else 0.5 * dt)
                        ts = t_next if s == 3 else t + h
                        Xs = X if s == 0 else X + h * K[s - 1]
                        last = s == 3
                        args = (fr, dparts, dcomp, wparts, wcomps, wdir, wtab, umax, last, ws, K[s])
                        ok = plant_derivative(ts, Xs, u, p, *args) and ok
                    X = X + h6 * (K[0] + 2.0 * K[1] + 2.0 * K[2] + K[3])
            except (ValueError, OverflowError, ZeroDivisionError) as exc:
                return self._fail(f"{where}: the state left the float range ({exc})")
            bad = [i for i in range(10) if not math.isfinite(X[i])]
            if bad:
                return self._fail(f"{where}: {STATES[bad[0]]} became {X[bad[0]]} (non-finite)")
            if not ok:
                return self._fail(f"{where}: mass matrix not positive definite")
            if not X[2] > 0.0:
                return self._fail(f"{where}: rope length l = {X[2]:.6g} m left the domain l > 0")
            if not abs(X[4]) < self._theta2_limit:
                return self._fail(
                    f"{where}: theta2 = {math.degrees(X[4]):.3f} deg reached the model's limit"
                )
            self._x = X
        for i, name in enumerate(STATES):
            setattr(self, name, float(X[i]))
        return True
