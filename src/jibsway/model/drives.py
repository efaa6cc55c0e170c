"""Drive trains between the inverter and the crane's axes, and the speed-controlled inverter.

A drive of axis ``i`` (``alpha``, ``x`` or ``l``) is a motor of rotor inertia ``J_m``
[kg m^2] behind a rigid gear of ratio ``n`` (motor turns per drum or pinion turn; for the
slew, motor turns per jib turn, the slewing ring's ratio included) and a drum or pinion of
radius ``r`` [m] (none for the slew).  The motor's angle is then ``phi = k q_i`` with
``k = n / r`` (slew: ``k = n``), one holonomic relation, so its kinetic energy
``J_m phi_dot^2 / 2 = (J_m k^2) q_i_dot^2 / 2`` is a function of ``q_i_dot`` alone: it adds
the constant ``J_m k^2`` (the reflected inertia) to the mass matrix's diagonal entry
``M[i, i]`` and nothing elsewhere, and being constant it adds no Coriolis or centrifugal
term.  That is exact for a rigid, backlash-free gear (the gear's own inertia can be folded
into ``J_m``).

A motor torque ``tau_m`` [N m] gives the force ``F = k tau_m`` at the axis before losses
(what the trajectory logs as the applied input).  The gear's efficiency ``eta`` is a loss
on the power that crosses it, in both directions: motoring (``F q_i_dot >= 0``, the motor
drives the load) the axis receives ``eta F``; generating (``F q_i_dot < 0``, the load drives
the motor back, as when lowering or braking) it receives ``F / eta``.  The loss power is
then ``(1 - eta) F q_i_dot`` or ``(1 / eta - 1) |F q_i_dot|``, never negative.

Modes: ``"force"`` (the controller commands the force at the axis, as today; the inverter
turns it into the motor torque ``F / k`` and clips it at the torque limit, and no torque
drives the motor further past its speed limit) and ``"speed"`` (the controller commands a
speed at the axis [m/s, rad/s]; a discrete PI speed loop at the integration step, with a
set-point ramp, a torque limit and conditional-integration anti-windup, as a crane VFD's,
makes the motor torque, held over the step).  In speed mode a brake of holding torque
``brake_torque`` [N m at the motor] closes when the ramped set-point is zero and the
motor's speed is at most ``brake_speed``; it opens at the next non-zero set-point.  While
closed the inverter gives no torque and its integrator keeps its value (the torque memory
that lets a hoist take its load back when the brake opens).  A closed brake holds the
motor at the angle ``phi_b`` where it closed as a stiff spring-damper,
``-(brake_stiffness (phi - phi_b) + brake_damping omega)``, up to its holding torque: past
that it slips (the torque is clipped at ``brake_torque``).  An explicit step needs the
spring resolved: ``dt sqrt(brake_stiffness k^2 / M_ii)`` well below 1.

The engine takes a drive as extra columns of its drive table (``drive_table`` of
:class:`~jibsway.engine.contract.CraneModel`, :data:`N_ACT` columns), so a run without
drives keeps today's arrays and code path.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._jit import kernel
from .._validate import choice, nonnegative, positive, real
from ..errors import InputError
from .layout import Layout

DRIVE_AXES = ("alpha", "x", "l")
MODES = ("force", "speed")

DRIVE_TABLE = Layout(
    "drive_table",
    ("max", 1, "saturation |u| <= max, the Actuator's limit [N m, N]"),
    ("rate", 1, "rate limit |du/dt| <= rate, the Actuator's [N m/s, N/s]"),
    ("mode", 1, "0: ideal source (no drive), 1: drive in force mode, 2: in speed mode"),
    ("inertia", 1, "reflected inertia J_m k^2 [kg, kg m^2]"),
    ("k", 1, "k = n / r: motor rad per axis unit [rad/m, rad/rad]"),
    ("eta", 1, "efficiency"),
    ("torque_max", 1, "motor torque limit [N m]"),
    ("speed_max", 1, "motor speed limit [rad/s]"),
    ("kp", 1, "speed loop proportional gain [N m s/rad at the motor]"),
    ("ki", 1, "speed loop integral gain [N m/rad at the motor]"),
    ("ramp", 1, "set-point ramp [m/s^2, rad/s^2 at the axis]"),
    ("brake", 1, "brake holding torque [N m at the motor], 0: none"),
    ("brake_speed", 1, "motor speed at or below which the brake closes [rad/s]"),
    ("brake_stiffness", 1, "closed brake's stiffness [N m/rad at the motor]"),
    ("brake_damping", 1, "closed brake's damping [N m s/rad at the motor]"),
)
"""One row of the engine's drive table ``CraneModel.drive_table`` (3, N_ACT), per axis
``alpha, x, l``: the Actuator's limits, then the drive train (:meth:`Drive.write_row`)."""
A_MAX = DRIVE_TABLE["max"]
A_RATE = DRIVE_TABLE["rate"]
A_MODE = DRIVE_TABLE["mode"]
A_INERTIA = DRIVE_TABLE["inertia"]
A_K = DRIVE_TABLE["k"]
A_ETA = DRIVE_TABLE["eta"]
A_TMAX = DRIVE_TABLE["torque_max"]
A_WMAX = DRIVE_TABLE["speed_max"]
A_KP = DRIVE_TABLE["kp"]
A_KI = DRIVE_TABLE["ki"]
A_RAMP = DRIVE_TABLE["ramp"]
A_BRAKE = DRIVE_TABLE["brake"]
A_BSPEED = DRIVE_TABLE["brake_speed"]
A_BSTIFF = DRIVE_TABLE["brake_stiffness"]
A_BDAMP = DRIVE_TABLE["brake_damping"]
N_ACT = DRIVE_TABLE.size

MODE_IDEAL = 0
MODE_FORCE = 1
MODE_SPEED = 2


@dataclass(frozen=True)
class Drive:
    """One axis's drive train and inverter (see the module for the model).

    Parameters
    ----------
    axis
        ``"alpha"``, ``"x"`` or ``"l"`` (names the keys in messages).
    mode
        ``"force"`` or ``"speed"``.
    rotor_inertia
        Motor rotor (and gear) inertia at the motor shaft [kg m^2], >= 0.
    gear_ratio
        Motor turns per drum/pinion turn (slew: per jib turn), > 0.
    radius
        Drum or pinion radius [m], > 0 (the slew has none: 1).
    efficiency
        Gear efficiency in (0, 1].
    torque_max, speed_max
        Motor torque [N m] and speed [rad/s] limits, > 0 (``inf``: none).
    kp, ki
        Speed loop gains at the motor [N m s/rad], [N m/rad] (speed mode; kp > 0, ki >= 0).
    ramp
        Set-point ramp at the axis [m/s^2, rad/s^2], > 0 (``inf``: none; speed mode).
    brake_torque
        Brake holding torque at the motor [N m], >= 0 (0: no brake; speed mode).
    brake_speed
        Motor speed at or below which the brake closes [rad/s], >= 0.
    brake_stiffness, brake_damping
        Closed brake's stiffness [N m/rad] and damping [N m s/rad] at the motor, > 0 and
        >= 0.
    """

    axis: str = "x"
    mode: str = "force"
    rotor_inertia: float = 0.0
    gear_ratio: float = 1.0
    radius: float = 1.0
    efficiency: float = 1.0
    torque_max: float = math.inf
    speed_max: float = math.inf
    kp: float = 0.0
    ki: float = 0.0
    ramp: float = math.inf
    brake_torque: float = 0.0
    brake_speed: float = 0.0
    brake_stiffness: float = 1.0
    brake_damping: float = 0.0

    def __post_init__(self) -> None:
        choice("axis", self.axis, DRIVE_AXES)
        key = f"drives.{self.axis}."
        choice(key + "mode", self.mode, MODES)
        object.__setattr__(
            self, "rotor_inertia", nonnegative(key + "rotor_inertia", self.rotor_inertia)
        )
        for name in ("gear_ratio", "radius", "brake_stiffness"):
            object.__setattr__(self, name, positive(key + name, getattr(self, name)))
        for name in ("torque_max", "speed_max", "ramp"):
            object.__setattr__(
                self, name, positive(key + name, getattr(self, name), allow_inf=True)
            )
        for name in ("brake_torque", "brake_speed", "brake_damping", "ki"):
            object.__setattr__(self, name, nonnegative(key + name, getattr(self, name)))
        if self.axis == "alpha" and self.radius != 1.0:
            raise InputError(key + "radius", "the slew has none: its gear_ratio is per jib turn")
        eta = real(key + "efficiency", self.efficiency)
        if not 0.0 < eta <= 1.0:
            raise InputError(key + "efficiency", f"must be in (0, 1], got {eta:g}")
        object.__setattr__(self, "efficiency", eta)
        kp = real(key + "kp", self.kp)
        if self.mode == "speed":
            if not kp > 0.0:
                raise InputError(key + "kp", f"must be > 0 in speed mode, got {kp:g}")
        else:
            for name, idle in (("kp", 0.0), ("ki", 0.0), ("ramp", math.inf), ("brake_torque", 0.0)):
                if getattr(self, name) != idle:
                    raise InputError(key + name, 'is a speed-mode key; set mode = "speed"')
        object.__setattr__(self, "kp", kp)

    @property
    def k(self) -> float:
        """Motor radians per axis unit, ``gear_ratio / radius`` [rad/m or rad/rad]."""
        return self.gear_ratio / self.radius

    @property
    def reflected_inertia(self) -> float:
        """``rotor_inertia k^2``, added to the axis's mass [kg] or inertia [kg m^2]."""
        return self.rotor_inertia * self.k**2

    def write_row(self, row: np.ndarray) -> None:
        """The drive train's columns of its axis's row of the drive table (``row``, N_ACT,
        by :data:`DRIVE_TABLE`'s names; ``max`` and ``rate`` are the Actuator's)."""
        values = {
            "mode": MODE_SPEED if self.mode == "speed" else MODE_FORCE,
            "inertia": self.reflected_inertia,
            "k": self.k,
            "eta": self.efficiency,
            "torque_max": self.torque_max,
            "speed_max": self.speed_max,
            "kp": self.kp,
            "ki": self.ki,
            "ramp": self.ramp,
            "brake": self.brake_torque,
            "brake_speed": self.brake_speed,
            "brake_stiffness": self.brake_stiffness,
            "brake_damping": self.brake_damping,
        }
        for name, value in values.items():
            row[DRIVE_TABLE[name]] = value


DRIVE_CARRY = Layout(
    "carry",
    ("ramped", 3, "the ramped speed set-point per axis"),
    ("integral", 3, "the PI speed loop's integrator per axis"),
    ("torque", 3, "the held motor torque per axis"),
    ("brake", 3, "brake closed (1) or open (0) per axis"),
    ("lock", 3, "the axis's position where its brake closed"),
)
"""The drive trains' part of the engine's carry, from its offset (``drive_input``)."""
D_RAMPED = DRIVE_CARRY["ramped"]
D_INTEG = DRIVE_CARRY["integral"]
D_TORQUE = DRIVE_CARRY["torque"]
D_BRAKE = DRIVE_CARRY["brake"]
D_LOCK = DRIVE_CARRY["lock"]
N_DRIVE_CARRY = DRIVE_CARRY.size


@kernel(force_inline=True)
def has_drives(act: np.ndarray) -> bool:
    """Whether any axis of the act table (3, N_ACT) has a drive train."""
    return act[0, A_MODE] + act[1, A_MODE] + act[2, A_MODE] != 0.0


@kernel(force_inline=True)
def drive_input(
    act: np.ndarray,
    carry: np.ndarray,
    off: int,
    X: np.ndarray,
    first: bool,
    dt: float,
    u: np.ndarray,
) -> None:
    """Turn the applied command ``u`` (3) into each driven axis's force ``k tau_m`` before
    losses, in place, at the stage state ``X`` (>= 10).

    Force mode: ``tau_m = u / k`` clipped at the torque limit, and zero when it would drive
    the motor further past its speed limit.  Speed mode: ``u`` is the speed set-point; at
    the step's first stage (``first``) the PI loop advances one step of ``dt`` [s] on the
    step's start state (``carry[off:off + N_DRIVE_CARRY]`` holds its state); every stage
    applies the torque held over the step.
    """
    for i in range(3):
        mode = act[i, A_MODE]
        if mode == MODE_IDEAL:
            continue
        k = act[i, A_K]
        tmax = act[i, A_TMAX]
        wmax = act[i, A_WMAX]
        if mode == MODE_FORCE:
            tau = u[i] / k
            tau = min(max(tau, -tmax), tmax)
            w = k * X[5 + i]
            if abs(w) >= wmax and tau * w > 0.0:
                tau = 0.0
            u[i] = k * tau
            continue
        if first:
            sp = min(max(u[i], -wmax / k), wmax / k)
            prev = carry[off + D_RAMPED + i]
            dmax = act[i, A_RAMP] * dt
            ramped = min(max(sp, prev - dmax), prev + dmax)
            carry[off + D_RAMPED + i] = ramped
            w = k * X[5 + i]
            braked = carry[off + D_BRAKE + i] != 0.0
            if act[i, A_BRAKE] > 0.0:
                if ramped == 0.0 and abs(w) <= act[i, A_BSPEED]:
                    if not braked:
                        carry[off + D_LOCK + i] = X[i]
                    braked = True
                elif ramped != 0.0:
                    braked = False
            carry[off + D_BRAKE + i] = 1.0 if braked else 0.0
            if braked:
                carry[off + D_TORQUE + i] = 0.0
            else:
                e = k * ramped - w
                integ = carry[off + D_INTEG + i]
                raw = act[i, A_KP] * e + integ
                tau = min(max(raw, -tmax), tmax)
                # conditional integration: no winding up against the torque limit
                if raw == tau or raw * e < 0.0:
                    integ = min(max(integ + act[i, A_KI] * e * dt, -tmax), tmax)
                carry[off + D_INTEG + i] = integ
                carry[off + D_TORQUE + i] = tau
        u[i] = k * carry[off + D_TORQUE + i]


@kernel(force_inline=True)
def drive_loads(
    act: np.ndarray,
    carry: np.ndarray,
    off: int,
    q: np.ndarray,
    qd: np.ndarray,
    u: np.ndarray,
    tau: np.ndarray,
) -> None:
    """Add to the generalized force ``tau`` (5), which holds ``u`` (3) on the driven axes,
    each drive's gear loss and brake torque at the positions ``q`` and velocities ``qd``
    (5), so that a driven axis receives ``eta F`` motoring, ``F / eta`` generating, plus
    the brake's force."""
    for i in range(3):
        if act[i, A_MODE] == MODE_IDEAL:
            continue
        f = u[i]
        v = qd[i]
        eta = act[i, A_ETA]
        eff = eta * f if f * v >= 0.0 else f / eta
        tau[i] += eff - f
        if carry[off + D_BRAKE + i] != 0.0:
            k = act[i, A_K]
            hold = act[i, A_BSTIFF] * k * (q[i] - carry[off + D_LOCK + i]) + act[i, A_BDAMP] * k * v
            cap = act[i, A_BRAKE]
            tau[i] -= k * min(max(hold, -cap), cap)


@kernel(force_inline=True)
def hoist_pull(
    act: np.ndarray,
    carry: np.ndarray,
    off: int,
    q: np.ndarray,
    qd: np.ndarray,
    u: np.ndarray,
    l_ddot: float,
    b: np.ndarray,
) -> float:
    """The force [N] the rope feels from a hoist drive train: the drive's force ``u[2]``
    after its gear loss, plus the brake's, minus what the drum's reflected inertia takes,
    ``eta^(+-1) F_l + F_brake - J_r l_ddot`` (:func:`drive_loads` on the state ``q``,
    ``qd`` (5), ``l_ddot`` [m/s^2] the stage's rope acceleration); ``b`` (5) is scratch.
    Without a hoist train, ``u[2]``."""
    for i in range(5):
        b[i] = 0.0
    drive_loads(act, carry, off, q, qd, u, b)
    return u[2] + b[2] - act[2, A_INERTIA] * l_ddot


@kernel(force_inline=True)
def drive_block(
    act: np.ndarray,
    carry: np.ndarray,
    off: int,
    q: np.ndarray,
    qd: np.ndarray,
    u: np.ndarray,
    tau: np.ndarray,
    M: np.ndarray,
) -> None:
    """The drive trains' part of a plant whose first three coordinates are ``alpha, x, l``
    (the rigid crane's five, the hook plant's seven): :func:`drive_loads` into the
    generalized force ``tau`` (n), and each axis's reflected inertia ``J_m k^2`` on the
    mass matrix's diagonal entry ``M[i, i]`` (n, n), ``i < 3`` (exact for a rigid gear:
    the motor's angle is ``k q_i``, see the module).  ``q``, ``qd`` (>= 3) are the
    positions and velocities, ``u`` (3) the driven axes' forces ``k tau_m`` before
    losses.  With zero rotor inertia, ``k = 1`` and efficiency 1 every added term is an
    exact zero."""
    drive_loads(act, carry, off, q, qd, u, tau)
    for i in range(3):
        M[i, i] += act[i, A_INERTIA]
