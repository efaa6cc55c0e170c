"""Display names and units of scenario keys and metrics, for figure axes and tables.

Pure data (no matplotlib): the figures of sweep, league, tune and identify label their
axes with :func:`key_label` and :func:`metric_label` instead of raw keys such as
``plant.m``.  Units are those of the scenario file (degrees for angles, a documented
boundary) and of the metric's name.  An unknown key keeps its name, without a unit.
"""

from __future__ import annotations

import re

_AXIS = {"alpha": "slew", "x": "trolley", "l": "rope"}
_AXIS_NOUN = {"alpha": "slew angle", "x": "trolley position", "l": "rope length"}
_POS_UNIT = {"alpha": "deg", "x": "m", "l": "m", "theta1": "deg", "theta2": "deg"}
_FORCE_UNIT = {"alpha": "N m", "x": "N", "l": "N"}
_INPUT = {"T": ("slew torque", "N m"), "Fx": ("trolley force", "N"), "Fl": ("hoist force", "N")}

_KEYS: dict[str, tuple[str, str]] = {
    "plant.m": ("payload mass m", "kg"),
    "plant.Mt": ("trolley mass Mt", "kg"),
    "plant.J0": ("jib inertia J0", "kg m²"),
    "plant.g": ("gravity g", "m/s²"),
    "nominal.m": ("nominal payload mass", "kg"),
    "nominal.Mt": ("nominal trolley mass", "kg"),
    "nominal.J0": ("nominal jib inertia", "kg m²"),
    "duration": ("duration", "s"),
    "dt": ("step dt", "s"),
    "control_dt": ("control period", "s"),
    "sensor.delay": ("measurement delay", "s"),
    "wind.mean": ("mean wind force", "N"),
    "wind.gust_rms": ("gust RMS", "N"),
    "wind.speed": ("wind speed", "m/s"),
}

_METRICS: dict[str, tuple[str, str]] = {
    "reaching_time_s": ("reaching time", "s"),
    "positioning_time_s": ("positioning time", "s"),
    "largest_swing_deg": ("largest swing", "deg"),
    "residual_swing_deg": ("residual swing", "deg"),
    "theta1m_deg": ("largest θ1", "deg"),
    "theta2m_deg": ("largest θ2", "deg"),
    "theta1_residual_deg": ("residual θ1", "deg"),
    "theta2_residual_deg": ("residual θ2", "deg"),
    "cost": ("composite cost", ""),
    "wall_time_s": ("wall time", "s"),
}


def _with_unit(name: str, unit: str) -> str:
    return f"{name} [{unit}]" if unit else name


def key_label(key: str) -> str:
    """``plant.m`` -> ``payload mass m [kg]``; an unknown key is returned as it is."""
    if key in _KEYS:
        return _with_unit(*_KEYS[key])
    m = re.fullmatch(r"friction\.(alpha|x|l)\.(f1|f2|fs|vs|epsilon)", key)
    if m:
        axis, part = m.groups()
        force = _FORCE_UNIT[axis]
        speed = "rad/s" if axis == "alpha" else "m/s"
        drag = "N m s²/rad²" if axis == "alpha" else "N s²/m²"
        what = {
            "f1": ("Coulomb friction", force),
            "f2": ("quadratic drag", drag),
            "fs": ("static friction", force),
            "vs": ("Stribeck speed", speed),
            "epsilon": ("friction ε", speed),
        }[part]
        return _with_unit(f"{_AXIS[axis]} {what[0]}", what[1])
    m = re.fullmatch(r"reference\.(alpha|x|l)\.(target|start)", key)
    if m:
        axis, part = m.groups()
        return _with_unit(f"{part} {_AXIS_NOUN[axis]}", _POS_UNIT[axis])
    m = re.fullmatch(r"reference\.(alpha|x|l)\.(?:moves\.\d+\.)?t_d", key)
    if m:
        return _with_unit(f"{_AXIS[m.group(1)]} move time", "s")
    m = re.fullmatch(r"initial\.(alpha|x|l|theta1|theta2)", key)
    if m:
        axis = m.group(1)
        noun = _AXIS_NOUN.get(axis, axis.replace("theta", "swing θ"))
        return _with_unit(f"initial {noun}", _POS_UNIT[axis])
    m = re.fullmatch(r"actuator\.(T|Fx|Fl)_(max|rate)", key)
    if m:
        name, part = m.groups()
        noun, unit = _INPUT[name]
        if part == "max":
            return _with_unit(f"{noun} limit", unit)
        return _with_unit(f"{noun} rate limit", f"{unit}/s")
    return key


def varied_label(key: str, scale: bool = False, targets: tuple[str, ...] = ()) -> str:
    """The axis label of a ``[vary]`` entry: a drawn value, or a factor on the base's.

    With ``scale = true`` the column holds the factor that multiplies the base scenario's
    value (``friction.x.f1`` from 0.5 to 1.5 times its default), so it has no unit; a named
    entry that sets several ``keys`` is named by its own name.
    """
    if not scale and not targets:
        return key_label(key)
    name = key_label(key) if not targets else key.replace("_", " ")
    name = re.sub(r" \[[^\]]*\]$", "", name)
    return f"{name} (× base value) [-]" if scale else f"{name} [-]"


def metric_label(metric: str) -> str:
    """``e_s_x_m`` -> ``final trolley error [m]``; an unknown metric keeps its name."""
    if metric in _METRICS:
        return _with_unit(*_METRICS[metric])
    m = re.fullmatch(r"(t_r|t_c)_(alpha|x|l)", metric)
    if m:
        kind, axis = m.groups()
        what = "settling time" if kind == "t_r" else "input settling time"
        return _with_unit(f"{_AXIS[axis]} {what}", "s")
    m = re.fullmatch(r"(?:e_s|final_error)_(alpha|x|l)_(deg|m)", metric)
    if m:
        return _with_unit(f"final {_AXIS[m.group(1)]} error", m.group(2))
    m = re.fullmatch(r"overshoot_(alpha|x|l)_(deg|m)", metric)
    if m:
        return _with_unit(f"{_AXIS[m.group(1)]} overshoot", m.group(2))
    m = re.fullmatch(r"settled_(alpha|x|l)", metric)
    if m:
        return f"{_AXIS[m.group(1)]} settled (1: yes)"
    m = re.fullmatch(r"(T|Fx|Fl)_(peak|rms|effort|chattering|total_variation)", metric)
    if m:
        name, part = m.groups()
        noun, unit = _INPUT[name]
        if part == "effort":
            unit = "N² m² s" if name == "T" else "N² s"
        what = {"peak": "peak", "rms": "RMS", "effort": "effort"}.get(part, "total variation")
        return _with_unit(f"{noun} {what}", unit)
    return metric
