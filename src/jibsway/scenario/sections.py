"""The sections of a scenario document, each read by its own builder.

:func:`build_document` reads the top-level keys and hands each table (``[plant]``,
``[friction]``, ``[reference]``, ...) to its builder, which reads every key once through
:class:`~jibsway.scenario.table.Table` (validated, with its default recorded for the
resolved file) and returns the model object of that section.  Angles (states,
references, sensor noise, phases) are in degrees in files; everything else is SI.
Building executes no code but the module that a ``kind = "python"`` or ``"numba"``
controller names (:mod:`jibsway.controllers.python`), and that only through the controller
factory it is given: the data-only reading of :mod:`~jibsway.scenario.loader` gives one
that imports nothing.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from .. import _validate as v
from ..controllers import REGISTRY, make_controller
from ..controllers.base import Controller
from ..engine.contract import check_rope_step as rope_step
from ..engine.events import ACTIONS, BUFFERED, EVENTS, Limits
from ..engine.system import METHODS, MODES, CraneSystem, SimulationOptions
from ..errors import InputError
from ..model.devices import STATE_NAMES, Actuator, Sensor
from ..model.disturbance import (
    DOFS,
    KINDS,
    MAX_PULSES,
    Disturbance,
    DisturbancePart,
)
from ..model.drives import DRIVE_AXES, Drive
from ..model.drives import MODES as DRIVE_MODES
from ..model.friction import AxisFriction, Friction
from ..model.params import PlantParams
from ..model.reference import AxisReference, Move, Reference, operator_profile
from ..model.rigging import Rigging
from ..model.rope import ROPE_MODELS, Rope
from ..model.shaper import SHAPERS, Shaper, swing_frequency
from ..model.state import CraneState
from ..model.turbulence import BLOCK, SPECTRA
from ..model.wind import MAX_RECORD, Wind
from ..model.wind import MODELS as WIND_MODELS
from .table import (
    Table,
    components,
    float_inf,
    nonneg,
    pos,
    pos_inf,
    real,
    seed_int,
    str_choice,
    tname,
)

ANGLE_STATES = {"alpha", "theta1", "theta2", "alpha_dot", "theta1_dot", "theta2_dot"}
STATE_KEYS = STATE_NAMES
DEFAULT_INITIAL = {
    "alpha": 15.0,
    "x": 0.3,
    "l": 0.5,
    "theta1": 0.0,
    "theta2": 0.0,
    "alpha_dot": 0.0,
    "x_dot": 0.0,
    "l_dot": 0.0,
    "theta1_dot": 0.0,
    "theta2_dot": 0.0,
}
DEFAULT_TARGET = {"alpha": 45.0, "x": 0.8, "l": 1.0}
DEFAULT_FRICTION_F1 = {"alpha": 2.0, "x": 4.0, "l": 2.0}
PART_KEYS: dict[str, tuple[str, ...]] = {
    "constant": ("value",),
    "step": ("amplitude",),
    "sine": ("amplitude", "frequency", "phase", "offset"),
    "pulse": ("amplitude", "period", "width"),
    "noise": ("rms", "f_low", "f_high", "components", "seed"),
}
PART_DEFAULTS: dict[str, Any] = {
    "value": 0.0,
    "amplitude": 0.0,
    "frequency": 1.0,
    "phase": 0.0,
    "offset": 0.0,
    "period": 1.0,
    "width": 0.1,
    "rms": 0.0,
    "f_low": 0.1,
    "f_high": 2.0,
    "components": 64,
}
SEED_SENSOR = 1
SEED_DISTURBANCE = 2
SEED_WIND = 3
SEED_TURBULENCE = 4  # the turbulent wind's record (model = "turbulent")
MIN_RECORD = 4  # samples of a turbulent record per block: the least that has a spectrum
DEFAULT_INTENSITY = 0.15  # sigma_u / U of open terrain near the ground


def derived_seed(seed: int, stream: int, index: int = 0) -> int:
    """A 32-bit seed for one random stream of a scenario (numpy SeedSequence)."""
    return int(np.random.SeedSequence([seed, stream, index]).generate_state(1)[0])


def _plant(t: Table, defaults: dict[str, float]) -> PlantParams:
    vals = {k: t.get(k, defaults[k], pos) for k in ("m", "Mt", "J0", "g")}
    t.done()
    return PlantParams(**vals)


@dataclass(frozen=True)
class Scenario:
    """A loaded, validated scenario.

    Attributes
    ----------
    system, options
        What to simulate and how; pass them to :func:`jibsway.engine.simulate`.
    resolved
        The scenario with every default filled in (file units), as written to
        ``scenario.resolved.toml``.
    source
        Where it came from (a path, or ``"<dict>"``).
    """

    system: CraneSystem
    options: SimulationOptions
    resolved: dict[str, Any]
    source: str
    seed: int

    @property
    def controller(self) -> Controller:
        """The scenario's controller."""
        return self.system.controller


ControllerFactory = Callable[
    [str, dict[str, Any], PlantParams, Path | None, np.ndarray], Controller
]
"""``(kind, options, nominal, base_dir, target) -> Controller``, as :func:`make_controller`."""


def build_document(
    data: dict[str, Any],
    base_dir: Path | None,
    source: str,
    make: ControllerFactory = make_controller,
) -> Scenario:
    """The :class:`Scenario` of a document (changed in place; errors without the source).

    ``make`` builds the ``[controller]``: :func:`~jibsway.controllers.make_controller`
    imports what a ``python`` or ``numba`` kind names; the loader's data-only reading
    passes one that does not.
    """
    top = Table(data, "")
    duration = top.get("duration", 15.0, pos)
    dt = top.get("dt", 1e-3, pos)
    control_dt = top.get("control_dt", dt, pos)
    log_dt = None  # every step; recorded in the resolved file only when given
    if top.has("log_dt"):
        log_dt = top.get("log_dt", dt, pos)
    else:
        top.allowed.append("log_dt")
    mode = top.get("mode", "continuous", str_choice(MODES))
    method = top.get("method", "rk4", str_choice(METHODS))
    rtol = top.get("rtol", 1e-10, pos)
    atol = top.get("atol", 1e-12, pos)
    seed = top.get("seed", 0, seed_int)
    options = SimulationOptions(
        duration=duration,
        dt=dt,
        control_dt=control_dt,
        mode=mode,
        method=method,
        rtol=rtol,
        atol=atol,
        log_dt=log_dt,
    )

    plant = _plant(top.table("plant"), PlantParams().to_dict())
    nominal = _plant(top.table("nominal"), plant.to_dict())
    initial, init_file = _initial(top.table("initial"))
    friction = _friction(top.table("friction"))
    disturbance = _disturbance(top.table("disturbance"), seed, duration)
    reference = _reference(top.table("reference"), init_file, nominal.g, duration)
    controller = _controller(top.table("controller"), nominal, base_dir, reference.targets(), make)
    actuator = _actuator(top.table("actuator"), top)
    sensor = _sensor(top.table("sensor"), dt, duration, seed)
    limits = _limits(top.table("limits"), top.table("events"), plant)
    wind = _wind(top.table("wind"), seed, duration)
    rope = _rope(top)
    rigging = _rigging(top.table("rigging"))
    top.done()
    system = CraneSystem(
        plant=plant,
        controller=controller,
        reference=reference,
        initial=initial,
        friction=friction,
        disturbance=disturbance,
        actuator=actuator,
        sensor=sensor,
        limits=limits,
        wind=wind,
        rope=rope,
        rigging=rigging,
    )
    controller.check_run(dt, duration, control_dt)  # e.g. an MPC period the run cannot serve
    try:  # a stiff end buffer is the run's fastest mode: dt must be inside RK4's region
        limits.table(plant, dt)
    except InputError as err:
        raise InputError(f"limits.{err.key}", err.allowed) from None
    if rope.elastic:  # the rope's axial mode is the run's fastest: dt must resolve it
        rope_step(system, options)
    if method == "dop853":  # refused here, before anything runs, not halfway into the run
        from ..engine.simulate import check_reference_solver_support

        check_reference_solver_support(system)
    return Scenario(system, options, _order(top.out), source, seed)


def _order(out: dict[str, Any]) -> dict[str, Any]:
    """Top-level scalars first, then tables in reading order (TOML needs scalars first)."""
    scalars = {k: x for k, x in out.items() if not isinstance(x, dict)}
    tables = {k: x for k, x in out.items() if isinstance(x, dict)}
    return {**scalars, **tables}


def _initial(t: Table) -> tuple[CraneState, dict[str, float]]:
    vals = {k: t.get(k, DEFAULT_INITIAL[k], real) for k in STATE_KEYS}
    t.done()
    si = {k: math.radians(x) if k in ANGLE_STATES else x for k, x in vals.items()}
    if not si["l"] > 0:
        raise InputError("initial.l", f"must be > 0 m, got {vals['l']:g}")
    if not abs(vals["theta2"]) < 89.0:
        raise InputError("initial.theta2", f"must be within (-89, 89) deg, got {vals['theta2']:g}")
    return CraneState(**si), vals


def _friction(t: Table) -> Friction:
    enabled = t.get("enabled", True, v.boolean)
    axes = {}
    for axis in ("alpha", "x", "l"):
        a = t.table(axis)
        f1 = a.get("f1", DEFAULT_FRICTION_F1[axis], nonneg)
        axes[axis] = AxisFriction(
            f1=f1,
            f2=a.get("f2", 0.5, nonneg),
            epsilon=a.get("epsilon", 0.01, pos),
            fs=a.get("fs", f1, nonneg),
            vs=a.get("vs", 0.05, pos),
        )
        a.done()
    t.done()
    return Friction(enabled=enabled, **axes)


def _disturbance(t: Table, seed: int, duration: float) -> Disturbance:
    enabled = t.get("enabled", True, v.boolean)
    raw_parts = t.raw("parts", [])
    if not isinstance(raw_parts, list):
        raise InputError(t.name("parts"), f"must be an array of tables, got {tname(raw_parts)}")
    parts = []
    resolved = []
    for i, raw in enumerate(raw_parts):
        p = Table(raw, f"disturbance.parts[{i}]")
        dof = p.get("dof", None, str_choice(DOFS))
        kind = p.get("kind", None, str_choice(KINDS))
        start = p.get("start", 0.0, nonneg)
        end = p.get("end", math.inf, float_inf)
        if not end > start:
            raise InputError(p.name("end"), f"must be > start ({start:g} s), got {end:g}")
        kw: dict[str, Any] = {}
        for key in PART_KEYS[kind]:
            if key == "seed":
                kw[key] = p.get(key, derived_seed(seed, SEED_DISTURBANCE, i), seed_int)
            elif key == "components":
                kw[key] = p.get(key, 64, components)
            elif key in ("frequency", "period", "width", "f_low", "f_high"):
                kw[key] = p.get(key, PART_DEFAULTS[key], pos)
            elif key == "rms":
                kw[key] = p.get(key, 0.0, nonneg)
            else:
                kw[key] = p.get(key, PART_DEFAULTS[key], real)
        p.done()
        if "phase" in kw:
            kw["phase"] = math.radians(kw["phase"])
        try:
            part = DisturbancePart(dof=dof, kind=kind, start=start, end=end, **kw)
        except InputError as err:
            raise InputError(p.name(err.key), err.allowed) from None
        if kind == "pulse" and (min(end, duration) - start) / part.period > MAX_PULSES:
            raise InputError(
                p.name("period"), f"gives more than {MAX_PULSES} pulses in the run; make it longer"
            )
        parts.append(part)
        resolved.append(p.out)
    t.out["parts"] = resolved
    t.done()
    return Disturbance(tuple(parts) if enabled else ())


def _reference(t: Table, init: dict[str, float], g: float, duration: float) -> Reference:
    shaping = {"": _shaper_keys(t, None)}  # [reference] first: the axes inherit from it
    axes = {}
    for axis in ("alpha", "x", "l"):
        a = Table(t.data.get(axis, {}), t.name(axis))
        t.allowed.append(axis)
        angle = axis == "alpha"
        start = a.get("start", init[axis], real)
        shaping[axis] = _shaper_keys(a, shaping[""])
        if a.has("speeds") or a.has("operator"):
            axes[axis] = _speed_reference(a, start, angle)
            t.out[axis] = a.out
            continue
        a.allowed += ["speeds", "operator"]
        if a.has("moves") and (a.has("target") or a.has("t_d") or a.has("t_start")):
            raise InputError(
                a.name("moves"), "give either moves = [...] or target/t_d/t_start, not both"
            )
        if a.has("moves"):
            raw_moves = a.raw("moves")
            if not isinstance(raw_moves, list):
                raise InputError(
                    a.name("moves"), f"must be an array of tables, got {tname(raw_moves)}"
                )
        else:
            raw_moves = [
                {
                    "target": a.raw("target", DEFAULT_TARGET[axis]),
                    "t_d": a.raw("t_d", 5.0),
                    "t_start": a.raw("t_start", 0.0),
                }
            ]
            a.allowed.append("moves")
        moves: list[Move] = []
        resolved_moves = []
        for i, rm in enumerate(raw_moves):
            mt = Table(rm, f"{a.name('moves')}[{i}]")
            target = mt.get("target", None, real)
            t_d = mt.get("t_d", 5.0, pos)
            t_start = mt.get("t_start", moves[-1].t_start + moves[-1].t_d if moves else 0.0, nonneg)
            mt.done()
            moves.append(Move(math.radians(target) if angle else target, t_d, t_start))
            resolved_moves.append(mt.out)
        a.out["moves"] = resolved_moves
        a.done()
        if axis == "l":
            for i, mv in enumerate(moves):
                if not mv.target > 0:
                    raise InputError(f"{a.name('moves')}[{i}].target", "rope length must be > 0 m")
            if not start > 0:
                raise InputError(a.name("start"), "rope length must be > 0 m")
        try:
            axes[axis] = AxisReference(math.radians(start) if angle else start, tuple(moves))
        except InputError as err:
            raise InputError(f"{a.name(err.key)}", err.allowed) from None
        t.out[axis] = a.out
    t.done()
    return _shaped(Reference(**axes), shaping, g, duration)


def _speed_reference(a: Table, start: float, angle: bool) -> AxisReference:
    """An axis driven by an operator's speeds: ``speeds = [[t, v], ...]`` (knots of a
    piecewise-linear speed, m/s or deg/s) or ``operator = {speed, t_start, hold, push,
    reaction}`` (:func:`jibsway.model.reference.operator_profile`)."""
    for key in ("moves", "target", "t_d", "t_start"):
        if a.has(key):
            raise InputError(a.name(key), "an axis takes speeds or operator, or moves/target")
    if a.has("speeds") and a.has("operator"):
        raise InputError(a.name("operator"), "give either speeds = [...] or operator, not both")
    scale = math.radians(1.0) if angle else 1.0
    if a.has("speeds"):
        raw = a.raw("speeds")
        if not isinstance(raw, list) or not raw:
            raise InputError(
                a.name("speeds"), f"must be a non-empty array of [t, v], got {tname(raw)}"
            )
        knots = []
        for i, kn in enumerate(raw):
            if not isinstance(kn, list) or len(kn) != 2:
                raise InputError(f"{a.name('speeds')}[{i}]", f"must be [t, v], got {v.shown(kn)}")
            knots.append(
                (
                    nonneg(f"{a.name('speeds')}[{i}][0]", kn[0]),
                    real(f"{a.name('speeds')}[{i}][1]", kn[1]),
                )
            )
        a.out["speeds"] = [list(k) for k in knots]
        speeds = tuple((t, scale * s) for t, s in knots)
    else:
        op = a.table("operator")
        speed = op.get("speed", None, real)
        t_start = op.get("t_start", 0.0, nonneg)
        hold = op.get("hold", None, pos)
        push = op.get("push", 0.5, pos)
        reaction = op.get("reaction", 0.3, nonneg)
        op.done()
        try:
            speeds = operator_profile(scale * speed, t_start, hold, push, reaction)
        except InputError as err:
            raise InputError(op.name(err.key), err.allowed) from None
    a.done()
    try:
        return AxisReference(scale * start if angle else start, speeds=speeds)
    except InputError as err:
        raise InputError(a.name(err.key), err.allowed) from None


SHAPER_DEFAULTS: dict[str, Any] = {
    "shaper": "none",
    "shaper_damping": 0.0,
    "shaper_tolerance": 0.05,
}


def _shaper_keys(t: Table, inherited: dict[str, Any] | None) -> dict[str, Any]:
    """The input-shaper keys of ``[reference]`` (defaults filled in) or of one axis (only
    those given; the rest from ``inherited``).  Each value is kept with its dotted key."""
    out = {} if inherited is None else dict(inherited)
    convs: dict[str, Callable[[str, Any], Any]] = {
        "shaper": str_choice(SHAPERS),
        "shaper_frequency": pos,
        "shaper_length": pos,
        "shaper_damping": nonneg,
        "shaper_tolerance": pos,
    }
    for key, conv in convs.items():
        if t.has(key) or (inherited is None and key in SHAPER_DEFAULTS):
            out[key] = (t.get(key, SHAPER_DEFAULTS.get(key), conv), t.name(key))
        else:
            t.allowed.append(key)
    for key in ("shaper_frequency", "shaper_length"):  # the axis's own choice wins
        other = "shaper_length" if key == "shaper_frequency" else "shaper_frequency"
        if t.has(key) and other in out and not t.has(other):
            del out[other]
    if t.has("shaper_frequency") and t.has("shaper_length"):
        raise InputError(
            t.name("shaper_length"), "give shaper_frequency or shaper_length, not both"
        )
    return out


def _shaped(
    ref: Reference, shaping: dict[str, dict[str, Any]], g: float, duration: float
) -> Reference:
    """``ref`` with each axis convolved with the impulses of its shaper (model/shaper.py).

    The design frequency is ``2 pi shaper_frequency``, or ``sqrt(g / shaper_length)``, or
    by default :func:`~jibsway.model.shaper.swing_frequency` at the rope length that the
    (unshaped) rope reference has when the axis's last move ends.
    """
    axes = {}
    for axis in ("alpha", "x", "l"):
        ax = getattr(ref, axis)
        spec = shaping[axis]
        kind, kind_key = spec["shaper"]
        if kind == "none" or not (ax.moves or ax.speeds):
            axes[axis] = ax
            continue
        if "shaper_frequency" in spec:
            f, key = spec["shaper_frequency"]
            omega = 2.0 * math.pi * f
        elif "shaper_length" in spec:
            length, key = spec["shaper_length"]
            omega = math.sqrt(g / length)
        else:  # the rope length at the end of the axis's moves: where the payload rings
            rope = float(ref.evaluate(ax.end_time)[0, 2])
            omega, key = swing_frequency(rope, g), kind_key
        try:
            shaper = Shaper(kind, omega, spec["shaper_damping"][0], spec["shaper_tolerance"][0])
        except InputError as err:
            raise InputError(spec[err.key][1] if err.key in spec else key, err.allowed) from None
        if shaper.duration >= duration:
            raise InputError(
                key,
                f"gives a {kind} shaper of {shaper.duration:.4g} s (design frequency "
                f"{omega / (2 * math.pi):.4g} Hz), not shorter than the run ({duration:g} s)",
            )
        axes[axis] = replace(ax, impulses=shaper.impulses)
    return Reference(**axes)


def _controller(
    t: Table,
    nominal: PlantParams,
    base_dir: Path | None,
    target: np.ndarray,
    make: ControllerFactory,
) -> Controller:
    kind = t.get("kind", "pd", str_choice(REGISTRY))
    options = {k: x for k, x in t.data.items() if k != "kind"}
    ctrl = make(kind, options, nominal, base_dir, target)
    # a replay file is written with its absolute path, so the resolved scenario runs anywhere
    t.out.update(ctrl.options())
    return ctrl


def _limits(t: Table, ev: Table, plant: PlantParams) -> Limits:
    d = Limits()
    vals = {
        "l_min": t.get("l_min", d.l_min, pos),
        "l_max": t.get("l_max", d.l_max, pos),
        "x_min": t.get("x_min", d.x_min, real),
        "x_max": t.get("x_max", d.x_max, real),
        "swing_warn": math.radians(t.get("swing_warn", math.degrees(d.swing_warn), pos)),
        "max_rate": t.get("max_rate", d.max_rate, pos),
    }
    actions = tuple(
        ev.get(name, a, str_choice(ACTIONS if name in BUFFERED else ACTIONS[:-1]))
        for name, a in zip(EVENTS, d.actions, strict=True)
    )
    ev.done()
    # the end buffers' keys; absent, the defaults from the masses (written resolved when used)
    given: dict[str, float] = {}
    for prefix in ("trolley", "rope"):
        for key, conv in ((f"{prefix}_stiffness", pos), (f"{prefix}_damping", nonneg)):
            if t.has(key):
                given[key] = t.get(key, None, conv)
            else:
                t.allowed.append(key)
    t.done()
    try:
        limits = Limits(**vals, actions=actions, **given)
    except InputError as err:
        raise InputError(t.name(err.key), err.allowed) from None
    for event, prefix in (("trolley_range", "trolley"), ("rope_length", "rope")):
        if actions[EVENTS.index(event)] == "buffer":
            k, c = limits.buffer(event, plant)
            t.out.setdefault(f"{prefix}_stiffness", k)
            t.out.setdefault(f"{prefix}_damping", c)
    return limits


def _rigging(t: Table) -> Rigging:
    """``[rigging]``: the hook and the sling; absent or a zero sling, none (the single
    pendulum).  The sling's bound by the rope's range is the system's check."""
    mh = t.get("hook_mass", 0.0, nonneg)
    s = t.get("sling_length", 0.0, nonneg)
    t.done()
    return Rigging(hook_mass=mh, sling_length=s)


def _wind(t: Table, seed: int, duration: float) -> Wind:
    d = Wind()
    enabled = t.get("enabled", False, v.boolean)
    model = t.get("model", d.model, str_choice(WIND_MODELS))
    if model == "turbulent":
        return _turbulent_wind(t, seed, duration, enabled)
    kw = {
        "enabled": enabled,
        "mean": t.get("mean", 0.0, real),
        "gust_rms": t.get("gust_rms", 0.0, nonneg),
        "f_low": t.get("f_low", d.f_low, pos),
        "f_high": t.get("f_high", d.f_high, pos),
        "components": t.get("components", d.components, components),
        "direction": math.radians(t.get("direction", math.degrees(d.direction), real)),
        "start": t.get("start", 0.0, nonneg),
        "seed": t.get("seed", derived_seed(seed, SEED_WIND), seed_int),
    }
    t.done()
    try:
        return Wind(**kw)
    except InputError as err:
        raise InputError(t.name(err.key), err.allowed) from None


def _turbulent_wind(t: Table, seed: int, duration: float, enabled: bool) -> Wind:
    """``[wind] model = "turbulent"``: Kaimal or Dryden turbulence, and drag
    (model/turbulence.py)."""
    d = Wind()
    speed = t.get("speed", d.speed, nonneg)
    direction = math.radians(t.get("direction", math.degrees(d.direction), real))
    if t.has("sigma") and t.has("turbulence_intensity"):
        raise InputError(t.name("sigma"), "give sigma or turbulence_intensity, not both")
    if t.has("sigma"):
        sigma = t.get("sigma", None, nonneg)
        t.allowed.append("turbulence_intensity")
    else:
        sigma = speed * t.get("turbulence_intensity", DEFAULT_INTENSITY, nonneg)
        t.allowed.append("sigma")
    kw = {
        "spectrum": t.get("spectrum", d.spectrum, str_choice(SPECTRA)),
        "length_scale": t.get("length_scale", d.length_scale, pos),
        "f_max": t.get("f_max", d.f_max, pos),
        "air_density": t.get("air_density", d.air_density, nonneg),
        "payload_cd": t.get("payload_cd", d.payload_cd, nonneg),
        "payload_area": t.get("payload_area", d.payload_area, nonneg),
        "rope_cd": t.get("rope_cd", d.rope_cd, nonneg),
        "rope_diameter": t.get("rope_diameter", d.rope_diameter, nonneg),
        "start": t.get("start", 0.0, nonneg),
        "seed": t.get("seed", derived_seed(seed, SEED_TURBULENCE), seed_int),
    }
    t.done()
    try:
        wind = Wind(
            enabled=enabled, model="turbulent", speed=speed, sigma=sigma, direction=direction, **kw
        )
    except InputError as err:
        raise InputError(t.name(err.key), err.allowed) from None
    # the record has 2 f_max samples a second over 10-minute blocks: bound f_max before the
    # grid is computed (1e308 Hz would make an infinite count, 5e-324 Hz an empty record)
    per_block = 2.0 * kw["f_max"] * BLOCK
    if enabled and not MIN_RECORD <= per_block <= MAX_RECORD:
        raise InputError(
            t.name("f_max"),
            f"must be in [{MIN_RECORD / (2 * BLOCK):.3g}, {MAX_RECORD / (2 * BLOCK):.4g}] Hz "
            f"(a record of {MIN_RECORD} to {MAX_RECORD:,} samples per 10 minutes), "
            f"got {kw['f_max']:g}",
        )
    if enabled and wind.record_size(duration) > MAX_RECORD:
        size = wind.record_size(duration)
        raise InputError(
            t.name("f_max"), f"gives {size} wind samples per component; at most {MAX_RECORD}"
        )
    return wind


def _actuator(t: Table, top: Table) -> Actuator:
    T, Fx, Fl = (t.get(f"{n}_max", math.inf, pos_inf) for n in ("T", "Fx", "Fl"))
    dT, dFx, dFl = (t.get(f"{n}_rate", math.inf, pos_inf) for n in ("T", "Fx", "Fl"))
    t.done()
    drives = _drives(top)
    return Actuator(max_abs=(T, Fx, Fl), max_rate=(dT, dFx, dFl), drives=drives)


def _drives(top: Table) -> tuple[Drive | None, Drive | None, Drive | None]:
    """``[drives.alpha]``, ``[drives.x]``, ``[drives.l]`` (:mod:`jibsway.model.drives`); an
    absent axis is an ideal source, and an absent ``[drives]`` writes nothing to the
    resolved file."""
    if not top.has("drives"):
        top.allowed.append("drives")
        return (None, None, None)
    t = top.table("drives")
    out: list[Drive | None] = []
    for axis in DRIVE_AXES:
        if not t.has(axis):
            t.allowed.append(axis)
            out.append(None)
            continue
        a = t.table(axis)
        kw: dict[str, Any] = {"mode": a.get("mode", "force", str_choice(DRIVE_MODES))}
        kw["rotor_inertia"] = a.get("rotor_inertia", 0.0, nonneg)
        kw["gear_ratio"] = a.get("gear_ratio", 1.0, pos)
        if axis != "alpha":  # the slewing ring's ratio is part of the slew's gear_ratio
            kw["radius"] = a.get("radius", 1.0, pos)
        kw["efficiency"] = a.get("efficiency", 1.0, pos)
        kw["torque_max"] = a.get("torque_max", math.inf, pos_inf)
        kw["speed_max"] = a.get("speed_max", math.inf, pos_inf)
        if kw["mode"] == "speed":
            if not a.has("kp"):
                raise InputError(
                    a.name("kp"), 'is required with mode = "speed" (N m s/rad at the motor, > 0)'
                )
            kw["kp"] = a.get("kp", None, pos)
            kw["ki"] = a.get("ki", 0.0, nonneg)
            ramp = a.get("ramp", math.inf, pos_inf)
            kw["ramp"] = math.radians(ramp) if axis == "alpha" else ramp
            kw["brake_torque"] = a.get("brake_torque", 0.0, nonneg)
            kw["brake_speed"] = a.get("brake_speed", 0.0, nonneg)
            kw["brake_stiffness"] = a.get("brake_stiffness", 1.0, pos)
            kw["brake_damping"] = a.get("brake_damping", 0.0, nonneg)
        a.done()
        out.append(Drive(axis=axis, **kw))
    t.done()
    return (out[0], out[1], out[2])


def _rope(top: Table) -> Rope:
    """``[rope]`` (:class:`~jibsway.model.rope.Rope`); absent, the rigid rope, and nothing
    written to the resolved file."""
    if not top.has("rope"):
        top.allowed.append("rope")
        return Rope()
    t = top.table("rope")
    model = t.get("model", "rigid", str_choice(ROPE_MODELS))
    if model == "rigid":
        t.done()
        return Rope()
    kw: dict[str, Any] = {}
    for key in ("stiffness_EA", "drum_mass"):
        if not t.has(key):
            raise InputError(t.name(key), 'is required with model = "elastic" (> 0)')
        kw[key] = t.get(key, None, pos)
    kw["damping_ratio"] = t.get("damping_ratio", 0.0, nonneg)
    t.done()
    return Rope(model=model, **kw)


def _sensor(t: Table, dt: float, duration: float, seed: int) -> Sensor:
    noise = t.table("noise")
    std = []
    for k in STATE_KEYS:
        s = noise.get(k, 0.0, nonneg)
        std.append(math.radians(s) if k in ANGLE_STATES else s)
    noise.done()
    delay = t.get("delay", 0.0, nonneg)
    if delay > duration:
        raise InputError(t.name("delay"), f"must be <= duration ({duration:g} s), got {delay:g}")
    steps = delay / dt
    if abs(steps - round(steps)) > 1e-9 * max(1.0, steps):
        raise InputError(
            t.name("delay"), f"must be a whole multiple of dt ({dt:g} s), got {delay:g}"
        )
    noise_seed = t.get("seed", derived_seed(seed, SEED_SENSOR), seed_int)
    qt = t.table("quantization")
    quant = []
    for k in STATE_KEYS:
        step = qt.get(k, 0.0, nonneg)
        quant.append(math.radians(step) if k in ANGLE_STATES else step)
    qt.done()
    t.done()
    return Sensor(
        noise_std=tuple(std), delay_steps=round(steps), seed=noise_seed, quantization=tuple(quant)
    )
