"""The co-simulation slave of ``jibsway export-fmu``: source text that goes into each FMU.

jibsway never imports this module to run it.  ``export-fmu`` writes the FMU's script
as the generated source of what the class calls
(:func:`jibsway.interop.codegen.closure_source` of
:func:`~jibsway.interop.plant.plant_derivative`, the RK4 tableau's kernels of
:mod:`jibsway.engine.tableau` and the post-step check of :mod:`jibsway.engine.checks`:
the engine's own) followed by the text of this file below the line
``# --- FMU script ---``, with the constants ``STATES``, ``ARRAYS`` and ``STAGES``
written from the package; the imports above that line only let linters and type checkers
read the class.  The script needs Python 3.10+ and numpy, nothing else
(pythonfmu embeds its own Python part in the FMU).
"""
# isort: skip_file

from __future__ import annotations

from jibsway.engine.checks import step_status
from jibsway.engine.status import STATUS_NONFINITE, STATUS_OK, STATUS_ROPE, STATUS_SINGULAR
from jibsway.engine.tableau import STAGES, combine, stage_state, stage_time
from jibsway.interop.fmu import ARRAYS, OUTPUTS, STATES
from jibsway.interop.plant import PlantArrays, plant_derivative, plant_outputs, workspace

# --- FMU script ---
import json
import math
from pathlib import Path
from typing import Any, NoReturn
from xml.etree.ElementTree import Element

import numpy as np
from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Real
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Status

UNITS = {
    # FMI 2.0 <BaseUnit> exponents of each unit the variables use
    "rad": {"rad": 1},
    "rad/s": {"rad": 1, "s": -1},
    "m": {"m": 1},
    "m/s": {"m": 1, "s": -1},
    "m/s2": {"m": 1, "s": -2},
    "s": {"s": 1},
    "kg": {"kg": 1},
    "kg.m2": {"kg": 1, "m": 2},
    "N": {"kg": 1, "m": 1, "s": -2},
    "N.m": {"kg": 1, "m": 2, "s": -2},
}
DISPLAY_UNITS = {"rad": ("deg", 180.0 / math.pi), "rad/s": ("deg/s", 180.0 / math.pi)}
TYPES = {
    # declared type: (quantity, unit); the type's displayUnit is the unit's display unit
    "Angle": ("Angle", "rad"),
    "AngularVelocity": ("AngularVelocity", "rad/s"),
    "Length": ("Length", "m"),
    "Velocity": ("Velocity", "m/s"),
    "Acceleration": ("Acceleration", "m/s2"),
    "Time": ("Time", "s"),
    "Mass": ("Mass", "kg"),
    "MomentOfInertia": ("MomentOfInertia", "kg.m2"),
    "Force": ("Force", "N"),
    "Torque": ("Torque", "N.m"),
}
INPUTS = (
    ("T", "Torque", "slew torque"),
    ("Fx", "Force", "trolley force"),
    ("Fl", "Force", "hoist force"),
)
POSITION_TYPES = ("Angle", "Length", "Length", "Angle", "Angle")
RATE_TYPES = ("AngularVelocity", "Velocity", "Velocity", "AngularVelocity", "AngularVelocity")
STATE_TYPES = (*POSITION_TYPES, *RATE_TYPES)
STATE_TEXT = (
    "slew angle of the jib",
    "trolley position along the jib",
    "rope length",
    "payload swing in the jib's vertical plane (theta1)",
    "payload swing across the jib (theta2)",
)
DERIVED = (
    # the trajectory's derived columns (jibsway.engine.derived), after the states
    ("payload_x", "Length", "payload's world position x (z up the slew axis)"),
    ("payload_y", "Length", "payload's world position y"),
    ("payload_z", "Length", "payload's world position z (0 at the jib, < 0 below)"),
    ("rope_tension", "Force", "rope tension at the payload (the rigid rope's constraint force)"),
)
PLANT = (
    # the scenario's [plant]: tunable, a change applies from the next communication step
    ("m", "Mass", "payload mass"),
    ("Mt", "Mass", "trolley mass"),
    ("J0", "MomentOfInertia", "jib inertia"),
    ("g", "Acceleration", "gravitational acceleration"),
)
DT_TEXT = (
    "internal RK4 step; every communication step must be a whole multiple of it and start "
    "on its grid"
)
GRID_TOL = 1e-9  # relative: a communication time or step this close to the grid is on it
MAX_STEPS = 100_000  # internal steps in one do_step (100 s at dt = 1 ms): one call stays bounded


class RefusedError(RuntimeError):
    """A call the plant cannot honour.

    pythonfmu 0.7 turns an exception raised here into the status fmi2Fatal (it has no way
    for Python to return fmi2Error, and it drops the exception's text): the instance is
    ended, and an importer such as fmpy raises.  The reason is logged first, at the error
    status, so that the importer's log says why.
    """


def initial_name(state: str) -> str:
    """The parameter that holds the initial value of output ``state``."""
    return f"initial.{state}"


class JibswayCrane(Fmi2Slave):
    """The tower crane's plant: inputs T, Fx, Fl; outputs the ten states, the payload's
    position and the rope tension; RK4 inside."""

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
        # the plant's arrays but the parameter vector p, which do_step takes from m ... g
        self._arrays = {k: arrays[k] for k in ARRAYS}
        self._x0 = [float(v) for v in arrays["init_x"]]
        self._x = np.array(self._x0)
        self._ws = workspace()
        self._k = np.zeros((STAGES, 10))
        self._xs = np.zeros(10)
        self._record = np.zeros(3)  # the failure record of step_status
        self._failed = ""
        self._types: dict[str, str] = {}
        self.m, self.Mt, self.J0, self.g = (float(v) for v in arrays["plant_params"])
        self.dt = float(info["dt"])
        # the scenario's run as the default experiment; one communication step per dt
        self.default_experiment = DefaultExperiment(0.0, float(info["duration"]), self.dt)
        self.T = self.Fx = self.Fl = 0.0
        for name, kind, text in INPUTS:
            self._register(
                name,
                kind,
                text,
                causality=Fmi2Causality.input,
                variability=Fmi2Variability.continuous,
                start=0.0,
            )
        for i, (name, kind) in enumerate(zip(STATES, STATE_TYPES, strict=True)):
            setattr(self, name, self._x0[i])
            text = STATE_TEXT[i] if i < 5 else f"rate of {STATES[i - 5]}"
            self._register(
                name,
                kind,
                text,
                causality=Fmi2Causality.output,
                variability=Fmi2Variability.continuous,
                initial=Fmi2Initial.calculated,
            )
        self._out = np.zeros(len(OUTPUTS))
        self._time = 0.0  # the communication time the state is at
        for i, (name, kind, text) in enumerate(DERIVED):
            self._register(
                name,
                kind,
                text,
                causality=Fmi2Causality.output,
                variability=Fmi2Variability.continuous,
                initial=Fmi2Initial.calculated,
                getter=lambda i=i: self._derived(i),
            )
        for name, kind, text in PLANT:
            self._register(
                name,
                kind,
                text,
                causality=Fmi2Causality.parameter,
                variability=Fmi2Variability.tunable,
            )
        fixed = {"causality": Fmi2Causality.parameter, "variability": Fmi2Variability.fixed}
        self._register("dt", "Time", DT_TEXT, **fixed)
        for i, (state, kind) in enumerate(zip(STATES, STATE_TYPES, strict=True)):
            self._register(
                initial_name(state),
                kind,
                f"initial value of {state}",
                **fixed,
                getter=lambda i=i: self._x0[i],
                setter=lambda v, i=i: self._x0.__setitem__(i, float(v)),
            )

    def _register(self, name: str, kind: str, text: str, **kw: Any) -> None:
        """Register a Real of declared type ``kind``; the description ends with its unit."""
        unit = TYPES[kind][1]
        self._types[name] = kind
        self.register_variable(Real(name, description=f"{text} [{unit}]", **kw), nested=False)

    def to_xml(self, model_options: dict[str, str] | None = None) -> Element:
        """pythonfmu's model description, with the units, the declared types and the
        initial unknowns added, and start values written as the shortest decimal that
        reads back as the same float (pythonfmu writes 16 digits: 9.8 -> 9.800000000000001)."""
        root = super().to_xml(model_options or {})
        at = list(root).index(root.find("CoSimulation")) + 1
        units = Element("UnitDefinitions")
        for name, exponents in UNITS.items():
            node = Element("Unit", {"name": name})
            node.append(Element("BaseUnit", {k: str(v) for k, v in exponents.items()}))
            if name in DISPLAY_UNITS:
                shown, factor = DISPLAY_UNITS[name]
                node.append(Element("DisplayUnit", {"name": shown, "factor": repr(factor)}))
            units.append(node)
        types = Element("TypeDefinitions")
        for name, (quantity, unit) in TYPES.items():
            attrib = {"quantity": quantity, "unit": unit}
            if unit in DISPLAY_UNITS:
                attrib["displayUnit"] = DISPLAY_UNITS[unit][0]
            simple = Element("SimpleType", {"name": name})
            simple.append(Element("Real", attrib))
            types.append(simple)
        root.insert(at, units)
        root.insert(at + 1, types)
        index = {}
        for i, variable in enumerate(root.find("ModelVariables")):
            name = variable.get("name")
            index[name] = i + 1
            real = variable.find("Real")
            real.set("declaredType", self._types[name])
            real.set("unit", TYPES[self._types[name]][1])
            if real.get("start") is not None:
                var = self.vars[int(variable.get("valueReference"))]
                real.set("start", repr(float(var.getter())))
        # each output starts at its initial-value parameter (FMI 2.0: an output that is
        # calculated in initialization is an initial unknown, with what it depends on)
        unknowns = Element("InitialUnknowns")
        for state in STATES:
            unknowns.append(
                Element(
                    "Unknown",
                    {"index": str(index[state]), "dependencies": str(index[initial_name(state)])},
                )
            )
        for name, _, _ in DERIVED:  # no dependencies given: they depend on every known
            unknowns.append(Element("Unknown", {"index": str(index[name])}))
        root.find("ModelStructure").append(unknowns)
        return root

    def _refuse(self, message: str) -> NoReturn:
        """Log why a call is refused, at the error status, and end the instance."""
        self.log(message, Fmi2Status.error)
        raise RefusedError(message)

    def _fail(self, message: str) -> bool:
        """The plant left its domain: fmi2Discard, and every later step is refused so.

        pythonfmu answers a ``do_step`` that returns False with fmi2Discard and reports
        the instance as terminated (fmi2Terminated): the importer ends the run at the last
        valid communication point, as ``jibsway simulate`` keeps the last valid sample.
        """
        self._failed = self._failed or message
        self.log(message, Fmi2Status.error)
        return False

    def _parameter_error(self) -> str:
        """Why the parameters cannot be run, or ``""``."""
        dt = self.dt
        if not (isinstance(dt, float) and math.isfinite(dt) and dt > 0.0):
            return f"parameter dt = {dt!r} s must be a finite number > 0"
        for name in ("m", "Mt", "J0"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                return f"parameter {name} = {value!r} must be a finite number > 0"
        if not math.isfinite(self.g):
            return f"parameter g = {self.g!r} must be finite"
        return ""

    def exit_initialization_mode(self) -> None:
        """Check the parameters and start the state from the initial-value parameters."""
        why = self._parameter_error()
        for state, value in zip(STATES, self._x0, strict=True):
            if why:
                break
            if not math.isfinite(value):
                why = f"parameter {initial_name(state)} = {value!r} is not finite"
        if not why and not self._x0[2] > 0.0:
            why = f"parameter initial.l = {self._x0[2]!r} m must be > 0"
        if not why and not abs(self._x0[4]) < self._theta2_limit:
            why = (
                f"parameter initial.theta2 = {self._x0[4]!r} rad must be within "
                f"+-{self._theta2_limit!r} rad (the model's limit)"
            )
        if why:
            self._refuse(why)
        self._x = np.array(self._x0, dtype=np.float64)
        for i, name in enumerate(STATES):
            setattr(self, name, self._x0[i])

    def setup_experiment(self, start_time: float, stop_time: Any = None, tolerance: Any = None):
        """Keep the start time: the derived outputs' time before the first step."""
        self._time = float(start_time)
        return super().setup_experiment(start_time, stop_time, tolerance)

    def _derived(self, i: int) -> float:
        """Derived output ``i`` (:data:`OUTPUTS`) now: from the state at the communication
        time and the inputs as they are set (the tension feeds the hoist force through)."""
        p = np.array([self.m, self.Mt, self.J0, self.g])
        u = np.array([self.T, self.Fx, self.Fl], dtype=np.float64)
        plant = PlantArrays(plant_params=p, init_x=self._x, **self._arrays)
        plant_outputs(self._time, self._x, u, plant, self._ws, self._out)
        return float(self._out[i])

    def _check_step(self, current_time: float, step_size: float) -> str:
        """Why ``do_step(current_time, step_size)`` cannot be taken, or ``""``."""
        why = self._parameter_error()
        if why:
            return why
        dt = self.dt
        for name, _, _ in INPUTS:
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

    def _failure(self, status: int, X: np.ndarray) -> str:
        """What left the model's domain, for a status of :func:`step_status`."""
        if status == STATUS_NONFINITE:
            i = int(self._record[1])
            return f"{STATES[i]} became {X[i]} (non-finite)"
        if status == STATUS_SINGULAR:
            return "mass matrix not positive definite"
        if status == STATUS_ROPE:
            return f"rope length l = {X[2]:.6g} m left the domain l > 0"
        return f"theta2 = {math.degrees(X[4]):.3f} deg reached the model's limit"

    def do_step(self, current_time: float, step_size: float) -> bool:
        """Advance ``step_size`` seconds in RK4 steps of ``dt``, the inputs held."""
        if self._failed:
            return self._fail(f"the plant left its domain earlier: {self._failed}")
        why = self._check_step(current_time, step_size)
        if why:
            self._refuse(why)
        dt = self.dt
        n = round(step_size / dt)
        k0 = round(current_time / dt)
        p = np.array([self.m, self.Mt, self.J0, self.g])
        u = np.array([self.T, self.Fx, self.Fl], dtype=np.float64)
        plant = PlantArrays(plant_params=p, init_x=self._x, **self._arrays)
        X = self._x.copy()
        K = self._k
        Xs = self._xs
        ws = self._ws
        for j in range(n):
            t = (k0 + j) * dt
            t_next = (k0 + j + 1) * dt
            ok = True
            # RK4 as the engine steps it; the last stage (at t + dt) takes the time
            # functions' limit from below
            where = f"at t = {t_next:.4f} s"
            try:  # a stage past the float range (huge inputs) fails in math, not as inf
                with np.errstate(over="ignore", invalid="ignore"):
                    for s in range(STAGES):
                        ts = stage_time(s, t, t_next, dt)
                        stage_state(X, K, s, dt, 10, Xs)
                        last = s == STAGES - 1
                        ok = plant_derivative(ts, Xs, u, plant, last, ws, K[s]) and ok
                    combine(X, K, dt, 10)
            except (ValueError, OverflowError, ZeroDivisionError) as exc:
                return self._fail(f"{where}: the state left the float range ({exc})")
            status = step_status(X, 10, ok, self._theta2_limit, t_next, self._record)
            if status != STATUS_OK:
                return self._fail(f"{where}: {self._failure(status, X)}")
            self._x = X.copy()
        for i, name in enumerate(STATES):
            setattr(self, name, float(X[i]))
        self._time = (k0 + n) * dt
        return True
