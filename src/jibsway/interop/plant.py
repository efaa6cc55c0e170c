"""The plant of a scenario as plain arrays and one right-hand side, for the interop layers.

:func:`plant_derivative` composes the model's public kernels (the generated dynamics (10),
friction (9), the disturbance parts, the wind) into ``dx/dt`` of the ten states
``[alpha, x, l, theta1, theta2, and their rates]`` (SI, rad) under the applied drive
inputs ``[T, Fx, Fl]``.  It is written in the subset of Python that numba compiles and that
plain CPython runs with numpy arrays alike: the python-control system calls it with the
compiled kernels, and ``jibsway export-fmu`` copies its source, with the kernels' own
source, into the FMU (:mod:`jibsway.interop.codegen`), so the FMU carries no second,
hand-kept copy of the model.

The generalized force is built in the engine's order: drive input (saturated when the
system has drive limits and they are asked for) minus friction plus disturbance, then the
wind force on the payload ``J_p(q)^T F`` and, for the turbulent wind, the drag on payload
and rope.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..engine.system import CraneSystem
from ..model.disturbance import disturbance_eval
from ..model.kernels import accelerations, friction, payload_jacobian
from ..model.turbulence import add_drag, wind_velocity

ARRAY_NAMES = (
    "p",
    "fr",
    "dparts",
    "dcomp",
    "wparts",
    "wcomps",
    "wdir",
    "wtab",
    "umax",
    "x0",
)
"""The arrays of :class:`PlantArrays`, in :func:`plant_derivative`'s argument order
(``x0`` last: it is not an argument)."""


@dataclass(frozen=True)
class PlantArrays:
    """A plant as the arrays :func:`plant_derivative` reads.

    Attributes
    ----------
    p
        ``[m, Mt, J0, g]``.
    fr
        Friction (9) with the Stribeck terms (:meth:`jibsway.model.friction.Friction.to_array`).
    dparts, dcomp
        Disturbance tables (:meth:`jibsway.model.disturbance.Disturbance.tables`).
    wparts, wcomps, wdir
        The wind force's magnitude as a disturbance table, and its world direction.
    wtab
        The turbulent wind's table (still air when the wind is not turbulent).
    umax
        Saturation of ``[T, Fx, Fl]`` (``inf``: none).
    x0
        Initial state (10).
    """

    p: np.ndarray
    fr: np.ndarray
    dparts: np.ndarray
    dcomp: np.ndarray
    wparts: np.ndarray
    wcomps: np.ndarray
    wdir: np.ndarray
    wtab: np.ndarray
    umax: np.ndarray
    x0: np.ndarray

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
            p=system.plant.to_array(),
            fr=fr.to_array(),
            dparts=dparts,
            dcomp=dcomp,
            wparts=wparts,
            wcomps=wcomps,
            wdir=w.unit(),
            wtab=w.table(duration),
            umax=np.asarray(umax, dtype=np.float64),
            x0=system.initial.to_array(),
        )

    def arguments(self) -> tuple[np.ndarray, ...]:
        """The arrays in :func:`plant_derivative`'s order (``p`` to ``umax``)."""
        return tuple(getattr(self, name) for name in ARRAY_NAMES[:-1])


def workspace() -> tuple[np.ndarray, ...]:
    """Scratch arrays for :func:`plant_derivative`."""
    return (
        np.empty(5),  # q
        np.empty(5),  # qd
        np.empty(3),  # friction
        np.empty(5),  # generalized force
        np.empty(5),  # right-hand side of the solve
        np.empty(5),  # accelerations
        np.empty((5, 5)),  # mass matrix
        np.empty((3, 5)),  # payload Jacobian
        np.empty(5),  # disturbance, wind magnitude, air velocity
    )


def plant_derivative(
    t: float,
    x: np.ndarray,
    u: np.ndarray,
    p: np.ndarray,
    fr: np.ndarray,
    dparts: np.ndarray,
    dcomp: np.ndarray,
    wparts: np.ndarray,
    wcomps: np.ndarray,
    wdir: np.ndarray,
    wtab: np.ndarray,
    umax: np.ndarray,
    left: bool,
    ws: tuple[np.ndarray, ...],
    out: np.ndarray,
) -> bool:
    """``dx/dt`` of the plant into ``out`` (10); False when M is not positive definite.

    ``u`` is the drive command ``[T, Fx, Fl]``, saturated at ``umax``.  With ``left`` the
    time functions take their limit from below at ``t`` (the end of a fixed step, where a
    window that opens at ``t`` belongs to the next step).  ``ws`` is :func:`workspace`.
    """
    q, qd, fric, tau, rhs, qdd, M, J, buf = ws
    for i in range(5):
        q[i] = x[i]
        qd[i] = x[5 + i]
    friction(qd, fr, fric)
    disturbance_eval(t, dparts, dcomp, buf, left)
    for i in range(3):
        tau[i] = min(max(u[i], -umax[i]), umax[i]) - fric[i] + buf[i]
    tau[3] = buf[3]
    tau[4] = buf[4]
    disturbance_eval(t, wparts, wcomps, buf, left)
    w = buf[0]
    if w != 0.0:  # the wind force on the payload, J_p(q)^T F
        payload_jacobian(q, J)
        for i in range(5):
            tau[i] += w * (J[0, i] * wdir[0] + J[1, i] * wdir[1] + J[2, i] * wdir[2])
    if wtab[1, 0] != 0.0 or wtab[1, 1] != 0.0:  # turbulent wind: drag on payload and rope
        wind_velocity(t, wtab, left, buf)
        add_drag(q, qd, buf[0], buf[1], buf[2], wtab, J, tau)
    ok = accelerations(q, qd, tau, p, M, M, rhs, qdd)
    for i in range(5):
        out[i] = qd[i]
        out[5 + i] = qdd[i]
    return bool(ok)
