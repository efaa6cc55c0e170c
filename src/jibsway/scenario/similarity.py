"""Dynamic (Froude) similarity: a resolved scenario or a ``[controller]`` table rescaled from
the laboratory crane to a crane ``lam`` times larger and ``mu`` times heavier.

Gravity is the same on both cranes, so the pendulum's ``sqrt(l / g)`` fixes the time scale
at ``sqrt(lam)``: with lengths ``lam``, masses ``mu`` and times ``sqrt(lam)``, a quantity of
dimension ``L^a M^b T^c`` scales by ``lam^(a + c/2) mu^b``.  Each key's rule is kept as the
pair of exponents ``(p, q)`` of ``lam^p mu^q``:

=================================  ==============  ======================================
quantity                           SI unit         factor
=================================  ==============  ======================================
angle, angle of swing, ratio       rad, 1          1
length (x, l, limits, targets)     m               lam
time (duration, dt, t_d, delay)    s               lam^(1/2)
mass (m, Mt, m_bar)                kg              mu
inertia J0                         kg m^2          mu lam^2
force (Fx, Fl, friction on x, l)   N               mu            (m g: g is unchanged)
torque (T, friction on alpha)      N m             mu lam
speed, angular rate                m/s, rad/s      lam^(1/2), lam^(-1/2)
linear, angular acceleration       m/s^2, rad/s^2  1, lam^-1
=================================  ==============  ======================================

A gain's factor follows from its law: the product with what it multiplies must have the
dimension of what it adds to.  A PD gain ``kp`` [N/m] scales as a force over a length,
``mu / lam``; an LQ weight ``Q_i`` weighs ``e_i^2`` against ``R_j u_j^2``, so ``Q_i`` scales as
``1 / [e_i]^2`` and ``R_j`` as ``1 / [u_j]^2`` (the cost's own scale cancels out of the gain:
the rescaled design gives the rescaled gain exactly).  :data:`CONTROLLER_RULES` holds the
rule of every key, entry by entry.

Where the law is not dimensionally homogeneous no rule exists: the paper's RASMC adds
radians and metres in one scalar.  Its ``epsilon`` (26) is compared with ``e_i^2`` of every
axis (rad^2 and m^2), and its ``friction_epsilon`` (22) with the rates of the slew (rad/s)
and of the trolley and hoist (m/s): at ``lam != 1`` each needs two factors at once, so
:func:`rescale_controller` refuses them unless the caller gives their values (``given``).
Beyond keys, RASMC's pseudo-inverse ``Phi^+`` (28) weighs the residuals of angle and length
accelerations alike, its adaptation laws (29)-(32) sum ``M^-1 S`` over axes of different
units, and ``tanh(S)`` has a boundary layer of 1 rad/s or 1 m/s: no choice of gains makes
the rescaled RASMC the similar image of the lab's.  Its phi gains are scaled by their own
axis's term (the diagonal of ``M^-1``), ``gamma`` as the switching term's acceleration; the
result says ``exact = False``.  At ``lam = 1`` (a mass scaling alone) every RASMC law is
exactly similar.

Drive trains (``[drives.alpha|x|l]``, :mod:`jibsway.model.drives`) scale as the similar
image of the lab's drive, motor included: the gear ratio is a ratio (1) and the drum or
pinion radius a length (lam), so ``k = n / r`` (motor rad per axis unit) scales as
``1 / lam`` on the trolley and hoist and 1 on the slew, and the motor's angle is the same
number on both cranes.  The motor's quantities then follow from their units at the motor
shaft: rotor inertia [kg m^2] ``mu lam^2`` (so the reflected inertia ``J_m k^2`` scales as
the axis's mass ``mu``, or as the slew's inertia ``mu lam^2``), torque limit, brake torque,
the brake's stiffness [N m/rad] and the speed loop's ``ki`` [N m/rad: torque per radian of
integrated speed error] ``mu lam``, speed limit and brake speed [rad/s] ``lam^(-1/2)``,
``kp`` and the brake's damping [N m s/rad] ``mu lam^(3/2)``, the efficiency 1, and the
set-point ramp, an acceleration at the axis, 1 (m/s^2) or ``lam^-1`` (deg/s^2).  The
speed loop runs at the integration step ``dt``, which scales as a time, so the discrete
loop is similar too, step for step.  An operator's speed reference scales its knots
``speeds = [[t, v], ...]`` as (time, axis speed) and its ``operator = {speed, t_start,
hold, push, reaction}`` as a speed and four times; the ``operator`` controller's
``sway_damping`` is a ratio and ``x_min`` a length.  Every such run is exactly similar.

The plant's dimensionless groups (``Mt / m``, ``J0 / (m lam^2)``, friction over weight) are
what make two cranes similar.  A real crane has its own, so its scenario takes its plant
from its datasheet and only its controller from :func:`rescale_controller`.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from .._validate import real
from ..errors import InputError

SOURCE = "similarity"

Dim = tuple[float, float]
"""``(p, q)``: the factor ``lam^p mu^q``."""

ONE: Dim = (0.0, 0.0)
LENGTH: Dim = (1.0, 0.0)
TIME: Dim = (0.5, 0.0)
FREQUENCY: Dim = (-0.5, 0.0)  # 1/s, rad/s, Hz
SPEED: Dim = (0.5, 0.0)
MASS: Dim = (0.0, 1.0)
INERTIA: Dim = (2.0, 1.0)
FORCE: Dim = (0.0, 1.0)
TORQUE: Dim = (1.0, 1.0)
FORCE_RATE: Dim = (-0.5, 1.0)
TORQUE_RATE: Dim = (0.5, 1.0)


def _over(a: Dim, b: Dim) -> Dim:
    return (a[0] - b[0], a[1] - b[1])


def _inverse_square(a: Dim) -> Dim:
    return (-2.0 * a[0], -2.0 * a[1])


# the paper's LQR state order: e_a, de_a, e_x, de_x, e_l, de_l, th1, dth1, th2, dth2
_LQ_STATES: tuple[Dim, ...] = (
    *(ONE, FREQUENCY),
    *(LENGTH, SPEED),
    *(LENGTH, SPEED),
    *(ONE, FREQUENCY),
    *(ONE, FREQUENCY),
)
_INTEGRALS: tuple[Dim, ...] = (TIME, (1.5, 0.0), (1.5, 0.0))  # rad s, m s, m s
_INPUTS: tuple[Dim, ...] = (TORQUE, FORCE, FORCE)  # T, Fx, Fl
_Q_LQR = tuple(_inverse_square(d) for d in _LQ_STATES)
_Q_LQI = tuple(_inverse_square(d) for d in (*_LQ_STATES, *_INTEGRALS))
_R = tuple(_inverse_square(d) for d in _INPUTS)
_OPERATING_POINT: tuple[Dim, ...] = (ONE, LENGTH, LENGTH)
_K_LQR = tuple(_over(u, x) for u in _INPUTS for x in _LQ_STATES)  # 3 x 10, row-major

# RASMC, per DOF (alpha, x, l, theta1, theta2): q_i's dimension d_i, and the generalized
# force Q_i = energy / d_i (energy: mu lam^2 / T^2 = mu lam)
_D = (ONE, LENGTH, LENGTH, ONE, ONE)
_ENERGY: Dim = (1.0, 1.0)
_GEN_FORCE = tuple(_over(_ENERGY, d) for d in _D)
_ACC = tuple(_over(d, (1.0, 0.0)) for d in _D)  # d_i / T^2, T^2 = lam
_RATE = tuple(_over(d, TIME) for d in _D)  # d_i / T
_MINV_S = tuple(  # the own-axis term (M^-1)_ii S_i of (29)-(32)
    (a[0] - f[0] + r[0], a[1] - f[1] + r[1])
    for a, f, r in zip(_ACC, _GEN_FORCE, _RATE, strict=True)
)


def _adapt_gain(own: Dim, estimate: Dim, regressor: Dim = ONE) -> Dim:
    """``phi`` of ``estimate_dot = regressor * own / phi``: [regressor][own] T / [estimate]."""
    return (regressor[0] + own[0] + TIME[0] - estimate[0], regressor[1] + own[1] - estimate[1])


_V2 = tuple(_RATE[j][0] * 2 for j in range(3))  # v_2 = |qd| qd: (d_j / T)^2
_F2_BAR = tuple((_GEN_FORCE[j][0] - _V2[j], _GEN_FORCE[j][1]) for j in range(3))

Rule = tuple[Dim, ...] | Dim | None
"""A key's rule: one :data:`Dim` for a number, one per entry for a list, None: unchanged
(a string, a boolean, a kind)."""

_UNSCALABLE = object()

CONTROLLER_RULES: dict[str, dict[str, Any]] = {
    "pd": {
        "kp": (_over(TORQUE, ONE), _over(FORCE, LENGTH), _over(FORCE, LENGTH)),
        "kd": (_over(TORQUE, FREQUENCY), _over(FORCE, SPEED), _over(FORCE, SPEED)),
        "gravity_compensation": None,
    },
    "lqr": {
        "Q": _Q_LQR,
        "R": _R,
        "operating_point": _OPERATING_POINT,
        "gravity_feedforward": None,
        "K": _K_LQR,
    },
    "lqi": {
        "Q": _Q_LQI,
        "R": _R,
        "operating_point": _OPERATING_POINT,
        "gravity_feedforward": None,
        "reference_feedforward": None,
        "u_max": _INPUTS,
    },
    "gslqi": {
        "Q": _Q_LQI,
        "R": _R,
        "operating_point": _OPERATING_POINT,
        "rope_range": (LENGTH, LENGTH),
        "tension_min": FORCE,
        "gravity_feedforward": None,
        "reference_feedforward": None,
        "u_max": _INPUTS,
    },
    "operator": {
        "sway_damping": ONE,  # a damping ratio: 2 zeta sqrt(g l) theta1 is a speed
        "x_min": LENGTH,
    },
    "rasmc": {
        "k": (FREQUENCY,) * 5,  # lambda_hat is a ratio: k lambda_hat is 1/s in (15)
        "mu": (FREQUENCY,) * 5,  # -I S: an acceleration from a rate
        "gamma": _ACC,  # -H sgn(S): an acceleration (exact with switching = "sign")
        "phi1": tuple(_adapt_gain(_MINV_S[j], _GEN_FORCE[j]) for j in range(3)),
        "phi2": tuple(_adapt_gain(_MINV_S[j], _F2_BAR[j], (_V2[j], 0.0)) for j in range(3)),
        "phid": tuple(_adapt_gain(_MINV_S[i], _GEN_FORCE[i]) for i in range(5)),
        "phim": _adapt_gain(_MINV_S[2], MASS),
        "epsilon": _UNSCALABLE,
        "friction_epsilon": _UNSCALABLE,
        "lambda0": (ONE,) * 5,
        "f1_bar": _GEN_FORCE[:3],
        "f2_bar": _F2_BAR,
        "m_bar": MASS,
        "switching": None,
        "law": None,
        "variant": None,
        "adapt_gain": None,
        "adapt_friction": None,
        "adapt_disturbance": None,
        "adapt_mass": None,
    },
}
"""The rule of every ``[controller]`` key per kind (see the module docstring)."""

WHY_UNSCALABLE = {
    "epsilon": "is compared with e_i^2 of angle (rad^2) and length (m^2) axes alike in (26)",
    "friction_epsilon": "is the rate scale of the slew (rad/s) and of the trolley and hoist "
    "(m/s) alike in (22)",
}
RASMC_INEXACT = (
    "rasmc at lam != 1 is not exactly similar: its pseudo-inverse (28) and adaptation laws "
    "(29)-(32) add terms in rad and m, and tanh(S) has a fixed boundary layer; each gain is "
    "scaled by its own axis's term"
)


@dataclass(frozen=True)
class Rescaled:
    """A rescaled table or scenario.

    Attributes
    ----------
    data
        The rescaled document (file units: degrees stay degrees).
    exact
        True when the rescaled run is the exact similar image of the original (equal
        dimensionless trajectories); False when a law is not dimensionally homogeneous.
    notes
        Why it is not exact, and what was taken from ``given``.
    """

    data: dict[str, Any]
    exact: bool
    notes: tuple[str, ...]


def check_scale(lam: Any, mu: Any) -> tuple[float, float]:
    """``(lam, mu)`` as floats; :class:`InputError` unless both are finite and > 0."""
    out = []
    for key, v in (("lam", lam), ("mu", mu)):
        x = _real(key, v, allow_inf=False)
        if not x > 0:
            raise InputError(
                key, f"must be a finite number > 0 (a scale factor), got {x:g}", SOURCE
            )
        out.append(x)
    return out[0], out[1]


def _real(key: str, value: Any, allow_inf: bool = True) -> float:
    try:
        return real(key, value, allow_inf=allow_inf)
    except InputError as err:
        raise err.with_source(SOURCE) from None


def factor(dim: Dim, lam: float, mu: float) -> float:
    """The factor ``lam^p mu^q`` of the dimension ``dim = (p, q)``."""
    return float(lam ** dim[0] * mu ** dim[1])


def _scale(key: str, value: Any, rule: Rule, lam: float, mu: float) -> Any:
    if rule is None:
        return copy.deepcopy(value)
    if isinstance(rule[0], tuple):  # one rule per entry
        rules: tuple[Dim, ...] = rule
        flat = _entries(key, value, len(rules))
        scaled = [
            _real(f"{key}[{i}]", x) * factor(r, lam, mu)
            for i, (x, r) in enumerate(zip(flat, rules, strict=True))
        ]
        if _is_matrix(value):
            n = len(value[0])
            return [scaled[i : i + n] for i in range(0, len(scaled), n)]
        return scaled
    return _real(key, value) * factor(rule, lam, mu)


def _is_matrix(value: Any) -> bool:
    return isinstance(value, list | tuple) and bool(value) and isinstance(value[0], list | tuple)


def _entries(key: str, value: Any, n: int) -> list[Any]:
    if hasattr(value, "tolist"):
        value = value.tolist()
    flat = [x for row in value for x in row] if _is_matrix(value) else value
    if not isinstance(flat, list | tuple) or len(flat) != n:
        raise InputError(key, f"must have {n} entries to be rescaled", SOURCE)
    return list(flat)


def rescale_controller(
    options: Mapping[str, Any],
    lam: float,
    mu: float,
    given: Mapping[str, Any] | None = None,
) -> Rescaled:
    """A ``[controller]`` table (with its ``kind``) rescaled by ``(lam, mu)``.

    ``options`` should hold every key (the resolved scenario's table): a default left out
    would stay the laboratory's default.  ``given`` holds values for keys without a rule
    (RASMC's ``epsilon``, ``friction_epsilon``), taken as they are.

    Raises
    ------
    InputError
        For ``lam`` or ``mu`` not finite and > 0, a kind or key without a rule, or a key
        whose scaling is not defined (see the module docstring) and not in ``given``.
    """
    lam, mu = check_scale(lam, mu)
    given = dict(given or {})
    kind = options.get("kind", "pd")
    rules = CONTROLLER_RULES.get(kind)
    if rules is None:
        raise InputError(
            "controller.kind",
            f"{kind!r} has no similarity rule; kinds with one: {', '.join(CONTROLLER_RULES)}",
            SOURCE,
        )
    if kind == "rasmc" and options.get("variant", "published") != "published":
        raise InputError(
            "controller.variant",
            'no similarity rule is derived for rasmc variant "consistent"; only "published"',
            SOURCE,
        )
    out: dict[str, Any] = {"kind": kind}
    notes: list[str] = []
    exact = True
    for key, value in options.items():
        if key == "kind":
            continue
        if key not in rules:
            raise InputError(
                f"controller.{key}",
                f"has no similarity rule for kind {kind!r}; keys with one: {', '.join(rules)}",
                SOURCE,
            )
        rule = rules[key]
        if key in given:
            out[key] = copy.deepcopy(given.pop(key))
            notes.append(f"controller.{key} given, not scaled")
        elif rule is _UNSCALABLE:
            if lam != 1.0:
                raise InputError(
                    f"controller.{key}",
                    f"has no similarity rule at lam != 1: it {WHY_UNSCALABLE[key]}; give its "
                    "value for the rescaled crane",
                    SOURCE,
                )
            out[key] = copy.deepcopy(value)
        else:
            out[key] = _scale(f"controller.{key}", value, rule, lam, mu)
    if given:
        unused = ", ".join(sorted(given))
        raise InputError("given", f"names keys the table does not hold: {unused}", SOURCE)
    if kind == "rasmc" and lam != 1.0:
        exact = False
        notes.append(RASMC_INEXACT)
    return Rescaled(out, exact, tuple(notes))


# ----------------------------------------------------------------- the scenario's sections

_AXES_DIM = {"alpha": ONE, "x": LENGTH, "l": LENGTH}
_AXIS_FORCE = {"alpha": TORQUE, "x": FORCE, "l": FORCE}
_DOF_FORCE = {**_AXIS_FORCE, "theta1": TORQUE, "theta2": TORQUE}
_STATE_DIM = {
    "alpha": ONE,
    "x": LENGTH,
    "l": LENGTH,
    "theta1": ONE,
    "theta2": ONE,
    "alpha_dot": FREQUENCY,
    "x_dot": SPEED,
    "l_dot": SPEED,
    "theta1_dot": FREQUENCY,
    "theta2_dot": FREQUENCY,
}
_TOP = {
    "duration": TIME,
    "dt": TIME,
    "control_dt": TIME,
    "log_dt": TIME,
    "mode": None,
    "method": None,
    "rtol": ONE,
    "atol": None,  # checked below: absolute on mixed units
    "seed": None,
}
_PLANT = {"m": MASS, "Mt": MASS, "J0": INERTIA, "g": ONE}
_RIGGING = {"hook_mass": MASS, "sling_length": LENGTH}
_SHAPER = {
    "shaper": None,
    "shaper_damping": ONE,
    "shaper_tolerance": ONE,
    "shaper_frequency": FREQUENCY,
    "shaper_length": LENGTH,
}
_ACTUATOR = {
    "T_max": TORQUE,
    "Fx_max": FORCE,
    "Fl_max": FORCE,
    "T_rate": TORQUE_RATE,
    "Fx_rate": FORCE_RATE,
    "Fl_rate": FORCE_RATE,
}
_LIMITS = {
    "l_min": LENGTH,
    "l_max": LENGTH,
    "x_min": LENGTH,
    "x_max": LENGTH,
    "swing_warn": ONE,
    # end buffers: stiffness N/m, damping N s/m (their natural frequency scales as 1/s)
    "trolley_stiffness": _over(FORCE, LENGTH),
    "rope_stiffness": _over(FORCE, LENGTH),
    "trolley_damping": _over(FORCE, SPEED),
    "rope_damping": _over(FORCE, SPEED),
}
_ROPE = {  # the elastic rope: EA a force (k = EA / l then scales as force per length)
    "model": None,
    "stiffness_EA": FORCE,
    "damping_ratio": ONE,
    "drum_mass": MASS,
}
_FORCE_WIND = {
    "enabled": None,
    "model": None,
    "mean": FORCE,
    "gust_rms": FORCE,
    "f_low": FREQUENCY,
    "f_high": FREQUENCY,
    "components": None,
    "direction": ONE,
    "start": TIME,
    "seed": None,
}


def _drive_rules(axis: str) -> dict[str, Rule]:
    """The rule of every key of ``[drives.<axis>]`` (see the module docstring)."""
    acceleration = _over(_AXES_DIM[axis], (1.0, 0.0))  # axis unit / T^2, T^2 = lam
    rules: dict[str, Rule] = {
        "mode": None,
        "rotor_inertia": INERTIA,
        "gear_ratio": ONE,
        "efficiency": ONE,
        "torque_max": TORQUE,
        "speed_max": FREQUENCY,
        "kp": _over(TORQUE, FREQUENCY),
        "ki": TORQUE,
        "ramp": acceleration,
        "brake_torque": TORQUE,
        "brake_speed": FREQUENCY,
        "brake_stiffness": TORQUE,
        "brake_damping": _over(TORQUE, FREQUENCY),
    }
    if axis != "alpha":  # the slew has no radius: its gear ratio is per jib turn
        rules["radius"] = LENGTH
    return rules


_PART_TIME = {"start": TIME, "end": TIME, "period": TIME, "width": TIME}
_PART_RATE = {"frequency": FREQUENCY, "f_low": FREQUENCY, "f_high": FREQUENCY}


def _table(
    name: str, data: Mapping[str, Any], rules: Mapping[str, Rule], lam: float, mu: float
) -> dict[str, Any]:
    out = {}
    for key, value in data.items():
        dotted = f"{name}.{key}" if name else key
        if key not in rules:
            raise InputError(
                dotted, f"has no similarity rule; keys with one: {', '.join(rules)}", SOURCE
            )
        out[key] = _scale(dotted, value, rules[key], lam, mu)
    return out


def _sub(data: Mapping[str, Any], name: str) -> Mapping[str, Any]:
    t = data.get(name, {})
    if not isinstance(t, Mapping):
        raise InputError(name, "must be a table", SOURCE)
    return t


def _friction(t: Mapping[str, Any], lam: float, mu: float) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in t.items():
        if key == "enabled":
            out[key] = value
        elif key in _AXIS_FORCE:
            force = _AXIS_FORCE[key]
            rate = _over(_AXES_DIM[key], TIME)
            quad = _over(force, (2 * rate[0], 0.0))  # f2 v^2 is a force
            rules = {"f1": force, "fs": force, "f2": quad, "epsilon": rate, "vs": rate}
            out[key] = _table(f"friction.{key}", value, rules, lam, mu)
        else:
            raise InputError(f"friction.{key}", "has no similarity rule", SOURCE)
    return out


def _speed_knots(key: str, value: Any, rate: Dim, lam: float, mu: float) -> list[list[float]]:
    """An operator's ``speeds = [[t, v], ...]`` scaled as (time, axis speed) per knot."""
    if not isinstance(value, list | tuple) or not all(
        isinstance(kn, list | tuple) and len(kn) == 2 for kn in value
    ):
        raise InputError(key, "must be an array of [t, v] knots to be rescaled", SOURCE)
    return [
        [
            _real(f"{key}[{i}][0]", t) * factor(TIME, lam, mu),
            _real(f"{key}[{i}][1]", v) * factor(rate, lam, mu),
        ]
        for i, (t, v) in enumerate(value)
    ]


def _reference(t: Mapping[str, Any], lam: float, mu: float) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in t.items():
        if key in _AXES_DIM:
            dim = _AXES_DIM[key]
            rate = _over(dim, TIME)
            axis: dict[str, Any] = {}
            for k, v in value.items():
                if k == "speeds":
                    axis[k] = _speed_knots(f"reference.{key}.speeds", v, rate, lam, mu)
                elif k == "operator":
                    op_rules: dict[str, Rule] = {
                        "speed": rate,
                        **{n: TIME for n in ("t_start", "hold", "push", "reaction")},
                    }
                    name = f"reference.{key}.operator"
                    if not isinstance(v, Mapping):
                        raise InputError(name, "must be a table", SOURCE)
                    axis[k] = _table(name, v, op_rules, lam, mu)
                elif k == "moves":
                    move_rules = {"target": dim, "t_d": TIME, "t_start": TIME}
                    axis[k] = [
                        _table(f"reference.{key}.moves[{i}]", m, move_rules, lam, mu)
                        for i, m in enumerate(v)
                    ]
                else:
                    rules: dict[str, Rule] = {
                        "start": dim,
                        "target": dim,
                        "t_d": TIME,
                        "t_start": TIME,
                        **_SHAPER,
                    }
                    axis.update(_table(f"reference.{key}", {k: v}, rules, lam, mu))
            out[key] = axis
        else:
            out.update(_table("reference", {key: value}, _SHAPER, lam, mu))
    return out


def _disturbance(t: Mapping[str, Any], lam: float, mu: float) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in t.items():
        if key == "enabled":
            out[key] = value
        elif key == "parts":
            parts = []
            for i, part in enumerate(value):
                dof = part.get("dof")
                if dof not in _DOF_FORCE:
                    raise InputError(f"disturbance.parts[{i}].dof", "must be a DOF name", SOURCE)
                force = _DOF_FORCE[dof]
                rules: dict[str, Rule] = {
                    "dof": None,
                    "kind": None,
                    "seed": None,
                    "components": None,
                    "phase": ONE,
                    **{k: force for k in ("value", "amplitude", "offset", "rms")},
                    **_PART_TIME,
                    **_PART_RATE,
                }
                parts.append(_table(f"disturbance.parts[{i}]", part, rules, lam, mu))
            out[key] = parts
        else:
            raise InputError(f"disturbance.{key}", "has no similarity rule", SOURCE)
    return out


def _drives(t: Mapping[str, Any], lam: float, mu: float) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key in t:
        if key not in _AXES_DIM:
            raise InputError(f"drives.{key}", "has no similarity rule (not an axis)", SOURCE)
        out[key] = _table(f"drives.{key}", _sub(t, key), _drive_rules(key), lam, mu)
    return out


def _sensor(t: Mapping[str, Any], lam: float, mu: float) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in t.items():
        if key in ("noise", "quantization"):
            out[key] = _table(f"sensor.{key}", value, _STATE_DIM, lam, mu)
        else:
            out.update(_table("sensor", {key: value}, {"delay": TIME, "seed": None}, lam, mu))
    return out


def _wind(t: Mapping[str, Any], lam: float, mu: float) -> dict[str, Any]:
    if not t.get("enabled", False):
        return copy.deepcopy(dict(t))
    if t.get("model", "force") != "force":
        raise InputError(
            "wind.model",
            'only "force" wind has a similarity rule: a turbulent wind\'s air density and drag '
            "do not scale with the crane's masses",
            SOURCE,
        )
    return _table("wind", t, _FORCE_WIND, lam, mu)


def rescale_scenario(
    resolved: Mapping[str, Any],
    lam: float,
    mu: float,
    given: Mapping[str, Any] | None = None,
) -> Rescaled:
    """A resolved scenario (``Scenario.resolved``: every key given) rescaled by
    ``(lam, mu)``: plant, nominal model, initial state, friction, references, times,
    limits, drives, sensor, disturbances, force wind, rigging and controller alike.

    ``limits.max_rate`` (a divergence catch on speeds of mixed units) is scaled by the
    larger of the two speed factors, so that it stops no similar run the original kept;
    ``events`` are unchanged.  ``given`` is passed to :func:`rescale_controller`.

    Raises
    ------
    InputError
        For a bad scale, a key without a rule, a ``dop853`` run's ``atol`` (an absolute
        tolerance on rad and m alike) at ``lam != 1``, or a turbulent wind.
    """
    lam, mu = check_scale(lam, mu)
    out: dict[str, Any] = {}
    notes: list[str] = []
    exact = True
    sections = {
        "plant": lambda t: _table("plant", t, _PLANT, lam, mu),
        "nominal": lambda t: _table("nominal", t, _PLANT, lam, mu),
        "initial": lambda t: _table("initial", t, _STATE_DIM, lam, mu),
        "friction": lambda t: _friction(t, lam, mu),
        "disturbance": lambda t: _disturbance(t, lam, mu),
        "reference": lambda t: _reference(t, lam, mu),
        "actuator": lambda t: _table("actuator", t, _ACTUATOR, lam, mu),
        "drives": lambda t: _drives(t, lam, mu),
        "sensor": lambda t: _sensor(t, lam, mu),
        "wind": lambda t: _wind(t, lam, mu),
        "rigging": lambda t: _table("rigging", t, _RIGGING, lam, mu),
        "events": lambda t: copy.deepcopy(dict(t)),
        "rope": lambda t: _table("rope", t, _ROPE, lam, mu),
    }
    for key, value in resolved.items():
        if key in sections:
            out[key] = sections[key](_sub(resolved, key))
        elif key == "limits":
            t = dict(_sub(resolved, key))
            max_rate = t.pop("max_rate", None)
            out[key] = _table("limits", t, _LIMITS, lam, mu)
            if max_rate is not None:
                out[key]["max_rate"] = _real("limits.max_rate", max_rate) * max(
                    factor(SPEED, lam, mu), factor(FREQUENCY, lam, mu)
                )
        elif key == "controller":
            r = rescale_controller(_sub(resolved, key), lam, mu, given)
            out[key] = r.data
            exact = exact and r.exact
            notes.extend(r.notes)
        elif key == "atol" and lam != 1.0 and resolved.get("method", "rk4") == "dop853":
            raise InputError(
                "atol",
                "has no similarity rule at lam != 1 (one absolute tolerance on rad and m); "
                'use method = "rk4"',
                SOURCE,
            )
        elif isinstance(value, Mapping):
            raise InputError(key, "has no similarity rule (an unknown section)", SOURCE)
        else:
            out.update(_table("", {key: value}, _TOP, lam, mu))
    return Rescaled(out, exact, tuple(notes))
