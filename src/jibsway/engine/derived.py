"""Columns every trajectory derives from its states and inputs: the payload's position and
the rope tension.

``payload_x``, ``payload_y``, ``payload_z`` [m]
    The payload's world position in the model's frame (the frame of the 3-D view,
    :mod:`jibsway.view`): the slew axis is the z axis, z = 0 the jib's height, so a
    hanging payload has z < 0 (the expression of ``model/_generated.py``'s
    ``payload_position``, vectorized).
``rope_tension`` [N]
    The force the rope pulls the payload with, along the rope; for the rigid rope the
    constraint force.  From the model's equations: the payload's position depends on
    ``l`` through ``dp/dl = e``, the unit vector from the trolley down the rope, and ``l``
    carries no inertia but the payload's (the drum is massless), so Lagrange's ``l``
    equation is the payload's Newton equation along the rope,
    ``m a_p . e = m g . e + F_p . e + Q_l``, where ``F_p`` is what acts on the payload
    itself (wind, drag; the rope's drag acts across the rope, so not along ``l``) and
    ``Q_l = Fl - F_l(l_dot) + D_l + B_l`` is the generalized force of the hoist side: the
    applied hoist force, its friction (9), the disturbance on ``l`` and the rope's end
    buffer (:mod:`jibsway.model.endstops`: at ``l_max`` the drum's end adds to the pull, at
    ``l_min`` the hook block pressed against the trolley takes its push off it, so the
    column is the net pull on the payload from above).  The rope pulls the payload with ``-T e``, so
    ``T = -Q_l`` exactly, at any acceleration (not a quasi-static ``m g cos``): at rest
    ``T = m g``, and ``T = m e_up . (a_p - g)`` along the motion, which
    ``tests/test_trajectory_columns.py`` checks against finite differences of the
    payload's position.  ``T < 0`` means the rigid rope pushes (the ``slack_rope`` event).

    With a drive train on the hoist (:mod:`jibsway.model.drives`) ``Fl`` is not the logged
    input: the pull on the rope then holds the gear's loss (``eta F`` motoring, ``F / eta``
    generating), the brake's force and what the drum's reflected inertia takes, and the
    trajectory holds neither the brake's state nor the gear's direction within a step.  So
    the engine logs ``Q_l`` itself as it applied it (the result's ``hoist``,
    :func:`jibsway.engine.rk4.run_rk4`), with the drum's pull
    ``eta^(+-1) Fl + F_brake - J_r l_ddot`` for ``Fl``
    (:func:`jibsway.engine.rk4.rope_side_input`, what the ``slack_rope`` event sees), and
    the column is ``T = -Q_l`` as above.  Logged at a sample is the mean of the two steps
    on either side of it (each step's mean over its four RK4 stages, with RK4's weights;
    the first and last samples have one step each).  Not its value at the sample's state:
    near zero hoist speed the gear's direction flips between the stages of every step
    (RK4 straddles the law's discontinuity, as a static friction), so a payload at rest
    has a stage-0 tension off ``m g`` by the 7 % of a discrete chatter (measured: 0.71 N
    on the 1 kg payload behind a 0.9 efficient gear), while the step's mean holds it
    (``tests/test_trajectory_columns.py``).  In a smooth run the two steps' mean is the
    sample's value to ``O(dt^2)``; where the speed loop's held torque or the brake jumps
    at a sample it is the jump's midpoint, as the payload's motion across it says.
    Every path that runs the compiled RK4 loop logs it: the kernels', a host (Python)
    controller's, a numba controller's, and streamed runs (their blocks carry it); the
    lanes and ``dop853`` refuse drive trains.  A result or block without it (put together
    by hand) has NaN there.

    With the elastic rope (:mod:`jibsway.model.rope`) the column is the rope's own tension
    ``T = max(0, k (r - l) + c (r_dot - l_dot))`` (0 while slack), drive trains or not, and
    the payload's position is at the distance ``r`` from the trolley (the trajectory's
    ``payload_r`` column), not ``l``.

    With a hook and sling (:mod:`jibsway.model.rigging`, the hook plant) the position is
    the payload's at the sling's end, below the hook (the trajectory's ``phi1``, ``phi2``
    columns), and the tension is the rope's at the hook: the same ``T = -Q_l``, since
    ``dp/dl = e`` for hook and payload alike (the sling's angles are absolute), so ``l``'s
    equation is the two masses' Newton equation along the rope.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..model.disturbance import disturbance_eval
from ..model.endstops import ROW_ROPE, buffer_forces
from ..model.plants import P_PHI1, P_PHI2, P_R, P_RD, PLANT_ELASTIC, PLANT_HOOK, R_SLING
from ..model.rope import rope_tensions

if TYPE_CHECKING:
    from .system import CraneSystem

DERIVED_NAMES = ("payload_x", "payload_y", "payload_z", "rope_tension")
"""The derived columns, in their order (after a trajectory's other columns)."""
DERIVED_TEXT = {
    "payload_x": ("m", "world position of the payload, x (z up the slew axis)"),
    "payload_y": ("m", "world position of the payload, y (z up the slew axis)"),
    "payload_z": ("m", "world position of the payload, z (0 at the jib, < 0 below)"),
    "rope_tension": ("N", "tension at the payload (rigid rope: the constraint force)"),
}
"""Unit and meaning of each derived column."""


def payload_positions(q: np.ndarray) -> np.ndarray:
    """Payload positions [m] for rows ``alpha, x, l, theta1, theta2`` (N, >= 5), shape (N, 3).

    The same expression as the compiled ``payload_position`` kernel, vectorized in numpy.
    """
    alpha, x, l, th1, th2 = (q[:, i] for i in range(5))
    along = x + l * np.sin(th1) * np.cos(th2)
    across = l * np.sin(th2)
    ca, sa = np.cos(alpha), np.sin(alpha)
    return np.column_stack(
        [ca * along - sa * across, sa * along + ca * across, -l * np.cos(th1) * np.cos(th2)]
    )


def sling_offsets(alpha: np.ndarray, phi1: np.ndarray, phi2: np.ndarray, s: float) -> np.ndarray:
    """The payload's position from the hook [m] (N, 3) at slew angles ``alpha`` and sling
    angles ``phi1``, ``phi2`` (N) [rad] on a sling of length ``s`` [m]: the generated
    ``payload_position`` minus ``hook_position`` (:mod:`jibsway.model.rigging`), vectorized,
    ``Rz(alpha) s [sin(phi1) cos(phi2), sin(phi2), -cos(phi1) cos(phi2)]``."""
    along = s * np.sin(phi1) * np.cos(phi2)
    across = s * np.sin(phi2)
    ca, sa = np.cos(alpha), np.sin(alpha)
    return np.column_stack(
        [ca * along - sa * across, sa * along + ca * across, -s * np.cos(phi1) * np.cos(phi2)]
    )


def hoist_friction(v: np.ndarray, fr: np.ndarray) -> np.ndarray:
    """Friction (9) of the hoist [N] at rope speeds ``v`` [m/s] (the kernel's
    ``_friction_of`` for axis 2, vectorized); ``fr`` is ``Friction.to_array()``."""
    level = fr[2] + (fr[11] - fr[2]) * np.exp(-((v / fr[14]) ** 2))
    return level * np.tanh(v / fr[8]) + fr[5] * np.abs(v) * v


@dataclass(frozen=True, eq=False)
class Derived:
    """What the derived columns need of a run: friction (``Friction.to_array``), the
    disturbance's tables and the events table (its rope buffer)."""

    fr: np.ndarray
    dparts: np.ndarray
    dcomp: np.ndarray
    ev_def: np.ndarray
    hoist_driven: bool = False  # a drive train on the hoist: the tension is the logged Q_l's
    plant_model: int = 0  # jibsway.model.plants: the elastic rope's columns use its states
    rope_params: np.ndarray | None = None  # plants.ROPE_PARAMS
    m: float = 0.0  # payload mass [kg]

    @classmethod
    def of(cls, system: CraneSystem) -> Derived:
        """The derived columns of ``system``'s runs."""
        dparts, dcomp = system.disturbance.tables()
        dparts = np.ascontiguousarray(dparts[dparts[:, 0] == 2.0])  # the parts on l alone
        return cls(
            fr=system.friction.to_array(),
            dparts=dparts,
            dcomp=dcomp,
            ev_def=system.limits.table(system.plant),
            hoist_driven=system.actuator.drives[2] is not None,
            plant_model=system.plant_model,
            rope_params=system.rope_params(),
            m=system.plant.m,
        )

    def rope_tension(
        self, t: np.ndarray, x: np.ndarray, u: np.ndarray, hoist: np.ndarray | None = None
    ) -> np.ndarray:
        """``T = -(Fl - F_l + D_l + B_l)`` [N] (see the module) at times ``t`` (N) [s],
        states ``x`` (N, 10) and applied inputs ``u`` (N, 3).  With a hoist drive train
        ``T = -hoist[:, 0]``, the logged ``Q_l`` (N, 2) [N]; NaN without it."""
        if self.hoist_driven:
            if hoist is None or hoist.shape[-1] == 0 or hoist.shape[0] != t.shape[0]:
                return np.full(t.shape[0], np.nan)
            return -hoist[:, 0]
        ld = x[:, 7]
        buffer = buffer_forces(x[:, 2], ld, self.ev_def, ROW_ROPE)
        q_l = u[:, 2] - hoist_friction(ld, self.fr) + buffer
        if self.dparts.shape[0] > 0:
            buf = np.empty(5)
            d_l = np.empty(t.size)
            for i in range(t.size):
                disturbance_eval(float(t[i]), self.dparts, self.dcomp, buf, False)
                d_l[i] = buf[2]
            q_l = q_l + d_l
        return -q_l

    def __call__(
        self,
        t: np.ndarray,
        x: np.ndarray,
        u: np.ndarray,
        p: np.ndarray | None = None,
        hoist: np.ndarray | None = None,
    ) -> np.ndarray:
        """The derived columns (N, 4) of :data:`DERIVED_NAMES` for times ``t`` (N) [s],
        states ``x`` (N, 10), applied inputs ``u`` (N, 3), the plant's own states ``p``
        (N, np; needed for the elastic rope) and the logged hoist side's force ``hoist``
        (N, 2) [N] (needed for the rigid rope with a hoist drive train)."""
        out = np.empty((t.shape[0], len(DERIVED_NAMES)))
        if t.shape[0] == 0:
            return out
        if self.plant_model == PLANT_ELASTIC:
            assert p is not None and self.rope_params is not None
            q = x[:, :5].copy()
            q[:, 2] = p[:, P_R]
            out[:, :3] = payload_positions(q)
            r, rd = p[:, P_R], p[:, P_RD]
            out[:, 3] = rope_tensions(x[:, 2], x[:, 7], r, rd, self.rope_params, self.m)
            return out
        out[:, :3] = payload_positions(x)
        if self.plant_model == PLANT_HOOK:
            assert p is not None and self.rope_params is not None
            out[:, :3] += sling_offsets(
                x[:, 0], p[:, P_PHI1], p[:, P_PHI2], self.rope_params[R_SLING]
            )
        out[:, 3] = self.rope_tension(t, x, u, hoist)
        return out
