"""The plant of a scenario as plain arrays and one right-hand side, for the interop layers.

:func:`plant_derivative` saturates the drive input and hands it, with the scenario's
loads at the time (:func:`jibsway.model.rhs.plant_loads`: the disturbance parts, the
wind's force and turbulent air velocity), to the model's one right-hand side,
:func:`jibsway.model.rhs.plant_rhs`: the engine's.  It gives
``dx/dt`` of the ten states ``[alpha, x, l, theta1, theta2, and their rates]`` (SI, rad)
under the drive inputs ``[T, Fx, Fl]``.  It is written in the subset of Python that numba
compiles and that plain CPython runs with numpy arrays alike: the python-control system
calls it with the compiled kernels, and ``jibsway export-fmu`` copies its source, with the
kernels' own source, into the FMU (:mod:`jibsway.interop.codegen`), so the FMU carries no
second, hand-kept copy of the model.

:func:`plant_outputs` gives the derived outputs of every trajectory
(:mod:`jibsway.engine.derived`): the payload's world position and the rope tension.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ..engine.contract import Workspace, make_workspace
from ..engine.system import CraneSystem
from ..errors import InputError
from ..model.disturbance import disturbance_eval
from ..model.drives import DRIVE_AXES
from ..model.endstops import ACTION_BUFFER, COL_ACTION, ROW_ROPE, buffer_force
from ..model.kernels import SHARED as SHARED_TABLE
from ..model.kernels import friction, payload_position
from ..model.rhs import plant_loads, plant_rhs


class PlantArrays(NamedTuple):
    """A plant as the arrays :func:`plant_derivative` reads (a ``NamedTuple``, which numba
    takes as an argument and the FMU rebuilds from its resources).

    Attributes
    ----------
    The names are :class:`jibsway.engine.contract.CraneModel`'s, whose plant fields these are
    (the plant's kernels in :mod:`jibsway.model.rhs` read either).

    plant_params
        ``[m, Mt, J0, g]`` (4).
    friction_params
        Friction (15) with the Stribeck terms (:meth:`jibsway.model.friction.Friction.to_array`).
    dist_parts, dist_comps
        Disturbance tables (:meth:`jibsway.model.disturbance.Disturbance.tables`).
    wind_parts, wind_comps, wind_dir
        The wind force's magnitude as a disturbance table, and its world direction (3).
    wind_table
        The turbulent wind's table (still air when the wind is not turbulent).
    drive_max
        Saturation of ``[T, Fx, Fl]`` (3; ``inf``: none).
    event_table
        The events table (:meth:`jibsway.engine.events.Limits.table`): its rows set to
        ``buffer`` are end stops that push back (:mod:`jibsway.model.endstops`); the other
        events are the engine's, not the plant's, and are not checked here.
    init_x
        Initial state (10).
    """

    plant_params: np.ndarray
    friction_params: np.ndarray
    dist_parts: np.ndarray
    dist_comps: np.ndarray
    wind_parts: np.ndarray
    wind_comps: np.ndarray
    wind_dir: np.ndarray
    wind_table: np.ndarray
    drive_max: np.ndarray
    event_table: np.ndarray
    init_x: np.ndarray

    @classmethod
    def from_system(
        cls,
        system: CraneSystem,
        duration: float,
        *,
        friction: bool = True,
        disturbance: bool = True,
        wind: bool = True,
        saturation: bool = False,
    ) -> PlantArrays:
        """The arrays of ``system``'s true plant; ``duration`` sizes the turbulent wind's
        record (it repeats after it).  Each effect can be left out."""
        from ..model.disturbance import Disturbance
        from ..model.friction import Friction
        from ..model.wind import Wind

        fr = system.friction if friction else Friction(enabled=False)
        dist = system.disturbance if disturbance else Disturbance()
        w = system.wind if wind else Wind()
        dparts, dcomp = dist.tables()
        wparts, wcomps = w.magnitude().tables()
        umax = system.actuator.max_abs if saturation else (math.inf,) * 3
        return cls(
            plant_params=system.plant.to_array(),
            friction_params=fr.to_array(),
            dist_parts=dparts,
            dist_comps=dcomp,
            wind_parts=wparts,
            wind_comps=wcomps,
            wind_dir=w.unit(),
            wind_table=w.table(duration),
            drive_max=np.asarray(umax, dtype=np.float64),
            event_table=system.limits.table(system.plant),
            init_x=system.initial.to_array(),
        )


def refuse_drives(system: CraneSystem, source: str, what: str) -> None:
    """:class:`InputError` when ``system`` has a drive train, the elastic rope or a sling:
    a drive's reflected inertia, losses, inverter and brake, the rope's own states and the
    hook plant are not in :class:`PlantArrays`, and ``what`` (the FMU, the python-control
    plant) would silently run ideal drives on the rigid single pendulum instead."""
    for axis, drive in zip(DRIVE_AXES, system.actuator.drives, strict=True):
        if drive is not None:
            raise InputError(
                f"drives.{axis}",
                f"a drive train is not in {what} (it models ideal force and torque sources); "
                f"remove [drives.{axis}]",
                source,
            )
    if system.rope.elastic:
        raise InputError(
            "rope.model",
            f'the elastic rope is not in {what} (it models the rigid rope); use "rigid"',
            source,
        )
    if system.rigging.active:  # nor is the hook plant's double pendulum
        raise InputError(
            "rigging.sling_length",
            f"a hook and sling are not in {what} (it models the single pendulum); remove [rigging]",
            source,
        )


ARRAY_NAMES = PlantArrays._fields
"""The fields of :class:`PlantArrays`, in order (``init_x`` last: :func:`plant_derivative`
does not read it)."""


def workspace() -> Workspace:
    """Scratch arrays for :func:`plant_derivative`: the engine's
    (:func:`jibsway.engine.contract.make_workspace`) of a controller without states or io,
    so that the plant's scratch is laid out and allocated in one place."""
    return make_workspace(0, 0)


def plant_derivative(
    t: float,
    x: np.ndarray,
    u: np.ndarray,
    plant: PlantArrays,
    left: bool,
    ws: Workspace,
    out: np.ndarray,
) -> bool:
    """``dx/dt`` of the plant into ``out`` (10); False when M is not positive definite.

    ``u`` is the drive command ``[T, Fx, Fl]``, saturated at ``plant.drive_max``.  With ``left``
    the time functions take their limit from below at ``t`` (the end of a fixed step, where
    a window that opens at ``t`` belongs to the next step).  ``ws`` is :func:`workspace`.
    """
    plant_loads(plant, t, left, ws.buf5, ws.dists, 0)
    umax = plant.drive_max
    for i in range(3):
        ws.u_app[i] = min(max(u[i], -umax[i]), umax[i])
    return bool(plant_rhs(plant, ws, x, ws.u_app, ws.dists, 0, ws.cm[SHARED_TABLE], out))


OUTPUT_NAMES = ("payload_x", "payload_y", "payload_z", "rope_tension")
"""The outputs of :func:`plant_outputs`: the trajectory's derived columns
(:data:`jibsway.engine.derived.DERIVED_NAMES`)."""


def plant_outputs(
    t: float, x: np.ndarray, u: np.ndarray, plant: PlantArrays, ws: Workspace, out: np.ndarray
) -> None:
    """The payload's world position [m] (model frame) and the rope tension [N] at time
    ``t`` [s], state ``x`` (10) and drive command ``u`` (3, saturated at ``plant.drive_max``)
    into ``out`` (4): ``T = -(Fl - F_l + D_l + B_l)``, the hoist side's generalized force
    on ``l`` (:mod:`jibsway.engine.derived` derives it).  ``ws`` is :func:`workspace`."""
    payload_position(x, out)
    for i in range(5):
        ws.qd[i] = x[5 + i]
    friction(ws.qd, plant.friction_params, ws.fric)
    fl = min(max(u[2], -plant.drive_max[2]), plant.drive_max[2])
    d = 0.0
    if plant.dist_parts.shape[0] > 0:
        disturbance_eval(t, plant.dist_parts, plant.dist_comps, ws.buf5, False)
        d = ws.buf5[2]
    b = 0.0
    if plant.event_table[ROW_ROPE, COL_ACTION] == ACTION_BUFFER:
        b = buffer_force(x[2], x[7], plant.event_table, ROW_ROPE)
    out[3] = -(fl - ws.fric[2] + d + b)
