"""The hoist rope: rigid (the paper's model) or elastic and unilateral.

:class:`Rope` is the scenario's ``[rope]`` section as a validated frozen object.  With
``model = "elastic"`` the payload hangs on a rope of axial stiffness ``EA`` [N], spring
constant ``k = EA / l`` (``l`` the paid-out, unstretched length), damping
``c = 2 zeta sqrt(k m)`` (``zeta`` the damping ratio of the payload's axial mode), that
pulls only when stretched::

    T = max(0, k (r - l) + c (r_dot - l_dot))   if r > l,   else 0

(``r`` the payload's distance from the trolley), so slack, free flight and the snatch
when it tightens are modelled.  The plant then has two states of its own,
``p = [r, r_dot]`` at the end of the state (:mod:`jibsway.model.plants`).

:func:`elastic_rhs` is the plant's right-hand side, in the style of
:mod:`jibsway.model.rhs` (the subset of Python that numba compiles and CPython runs
alike).  The rope is massless, so ``r`` belongs to the payload alone: the payload's block
is exactly the rigid Lagrangian with ``l`` replaced by ``r``, at
``q' = [alpha, x, r, theta1, theta2]``, and the rope's pull enters it as the generalized
force ``-T`` on ``r``, with the wind's and the drag's share at ``q'``.  The drum is a
scalar equation of its own::

    m_d l_ddot = u_l - F_l(l_dot) + D_l + B_l + T

(``m_d`` the drum's inertia reflected to the rope plus a hoist drive train's, ``F_l`` the
hoist friction (9), ``D_l`` the disturbance on ``l``, ``B_l`` the rope buffer of
:mod:`jibsway.model.endstops`).  In the stiff limit ``r -> l`` the two add up to the rigid
model's ``l`` equation with a drive inertia ``m_d`` on the hoist.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._jit import kernel
from .._validate import choice, nonnegative, positive
from ..errors import InputError
from .drives import A_INERTIA, drive_loads
from .endstops import ACTION_BUFFER, COL_ACTION, ROW_ROPE, buffer_force
from .kernels import crane_solve, friction_shared, mass_and_bias_shared
from .plants import (
    N_ELASTIC_STATES,
    N_ROPE_PARAMS,
    P_R,
    P_RD,
    PLANT_ELASTIC,
    PLANT_IDS,
    PLANT_RIGID,
    R_DRUM,
    R_EA,
    R_RMIN,
    R_ZETA,
    S_TD,
    S_UP,
    S_XP,
    n_states,
)
from .rhs import generalized_force

ROPE_MODELS = tuple(PLANT_IDS)
"""The ``[rope] model`` values: ``"rigid"`` (the default) and ``"elastic"``."""
R_MIN_FRACTION = 0.01
"""The run stops when the payload comes closer to the trolley than this fraction of the
initial paid-out length: the model has no hook block to meet the trolley with."""
LAMBDA_DT_MAX = 0.5
"""The largest ``|lambda| dt`` a run with the elastic rope may take on its axial mode
(about 12 steps per period).  Classic RK4 is stable to 2.83 there, but its numerical
damping of the undamped mode is ``(omega dt)^6 / 144`` per step: at 0.5 about 1e-4 per
step, 0.14 % of the amplitude per period, below any rope's own damping."""


@dataclass(frozen=True)
class Rope:
    """The hoist rope (scenario ``[rope]``).

    Parameters
    ----------
    model
        ``"rigid"`` (the paper's rope of length ``l``) or ``"elastic"`` (see the module).
    stiffness_EA
        Axial stiffness ``E A`` of the rope [N] (elastic: required, > 0).
    damping_ratio
        Damping ratio ``zeta`` of the payload's axial mode (elastic; >= 0, default 0).
    drum_mass
        The hoist drum's inertia reflected to the rope [kg] (elastic: required, > 0).  A
        massless force source in series with a spring makes the spring irrelevant (the
        force reaches the payload unchanged, whatever the stretch), so the drum needs an
        inertia for the rope's axial mode to exist; a ``[drives.l]`` train's reflected
        inertia adds to it.
    """

    model: str = "rigid"
    stiffness_EA: float | None = None
    damping_ratio: float = 0.0
    drum_mass: float | None = None

    def __post_init__(self) -> None:
        choice("rope.model", self.model, ROPE_MODELS)
        object.__setattr__(
            self, "damping_ratio", nonnegative("rope.damping_ratio", self.damping_ratio)
        )
        for key in ("stiffness_EA", "drum_mass"):
            value = getattr(self, key)
            if value is None:
                if self.model == "elastic":
                    raise InputError(f"rope.{key}", 'is required with model = "elastic" (> 0)')
                continue
            object.__setattr__(self, key, positive(f"rope.{key}", value))

    @property
    def elastic(self) -> bool:
        """The elastic rope (else the rigid one)."""
        return self.model == "elastic"

    @property
    def plant_model(self) -> int:
        """The plant's id (:data:`jibsway.model.plants.PLANT_IDS`)."""
        return PLANT_IDS[self.model]

    @property
    def n_states(self) -> int:
        """The states the rope adds at the end of the state (``np``)."""
        return n_states(self.plant_model)

    def to_array(self, l0: float) -> np.ndarray:
        """``rope_params`` (:data:`jibsway.model.plants.ROPE_PARAMS`) for a run starting
        with the paid-out length ``l0`` [m]; zeros for the rigid rope."""
        out = np.zeros(N_ROPE_PARAMS)
        if self.plant_model == PLANT_RIGID:
            return out
        assert self.stiffness_EA is not None and self.drum_mass is not None
        out[R_EA] = self.stiffness_EA
        out[R_ZETA] = self.damping_ratio
        out[R_DRUM] = self.drum_mass
        out[R_RMIN] = R_MIN_FRACTION * l0
        return out

    def initial(self, l0: float, l_dot0: float, m: float, g: float) -> np.ndarray:
        """The rope's initial states ``p`` (np): the hanging payload in static equilibrium,
        ``r0 = l0 + m g / k`` with ``k = EA / l0``, moving with the drum."""
        if self.plant_model != PLANT_ELASTIC:
            return np.zeros(self.n_states)
        assert self.stiffness_EA is not None
        return np.array([l0 + m * g * l0 / self.stiffness_EA, l_dot0])

    def fastest_mode(self, l_short: float, m: float, drum: float) -> float:
        """``|lambda|`` [rad/s] of the fastest root of the rope's axial mode at the paid-out
        length ``l_short`` [m]: payload ``m`` and drum ``drum`` [kg] on the spring
        ``k = EA / l`` with the damper ``c = 2 zeta sqrt(k m)``, i.e. ``mu s^2 + c s + k = 0``
        with the reduced mass ``mu = m m_d / (m + m_d)`` (undamped: ``omega^2 = k (1/m +
        1/m_d)``); 0 for the rigid rope."""
        if not self.elastic:
            return 0.0
        assert self.stiffness_EA is not None
        k = self.stiffness_EA / l_short
        c = 2.0 * self.damping_ratio * math.sqrt(k * m)
        mu = m * drum / (m + drum)
        disc = complex(c * c - 4.0 * mu * k)
        return max(abs((-c + sgn * disc**0.5) / (2.0 * mu)) for sgn in (1.0, -1.0))

    def check_step(self, dt: float, l_short: float, m: float, drum: float, why: str = "") -> None:
        """Refuse (:class:`InputError` on ``dt``) a step that RK4 would integrate badly on
        the rope's axial mode (:func:`fastest_mode` at the shortest paid-out length of the
        run ``l_short`` [m]): ``|lambda| dt`` must stay within :data:`LAMBDA_DT_MAX`.
        ``why``: where ``l_short`` comes from, for the message (default: the plan)."""
        fastest = self.fastest_mode(l_short, m, drum)
        if fastest * dt <= LAMBDA_DT_MAX:
            return
        where = f" ({why})" if why else ""
        raise InputError(
            "dt",
            f"must be <= {LAMBDA_DT_MAX / fastest:.3g} s with the elastic rope (its axial mode "
            f"at l = {l_short:.4g} m{where} is {fastest:.4g} rad/s, RK4 needs |lambda| dt <= "
            f"{LAMBDA_DT_MAX:g}), got {dt:g} s: lower dt or rope.stiffness_EA, or raise "
            "rope.drum_mass",
        )

    def to_dict(self) -> dict[str, object]:
        """The section as a scenario writes it (keys that are set)."""
        out: dict[str, object] = {"model": self.model}
        if self.elastic:
            out["stiffness_EA"] = self.stiffness_EA
            out["damping_ratio"] = self.damping_ratio
            out["drum_mass"] = self.drum_mass
        return out


def rope_tensions(
    l: np.ndarray, l_dot: np.ndarray, r: np.ndarray, r_dot: np.ndarray, rp: np.ndarray, m: float
) -> np.ndarray:
    """The elastic rope's tension [N] at paid-out lengths ``l`` [m], drum speeds ``l_dot``
    [m/s] and payload distances ``r`` [m], ``r_dot`` [m/s] (arrays of one shape), from
    ``rp`` (:data:`jibsway.model.plants.ROPE_PARAMS`) and the payload mass ``m`` [kg]:
    :func:`rope_tension`, vectorized."""
    k = rp[R_EA] / l
    c = 2.0 * rp[R_ZETA] * np.sqrt(k * m)
    pull = np.maximum(k * (r - l) + c * (r_dot - l_dot), 0.0)
    return np.where(r > l, pull, 0.0)


@kernel(force_inline=True)
def rope_tension(l: float, l_dot: float, r: float, r_dot: float, rp: np.ndarray, m: float) -> float:
    """``T = max(0, k (r - l) + c (r_dot - l_dot))`` [N] while ``r > l``, else 0, with
    ``k = EA / l`` and ``c = 2 zeta sqrt(k m)`` from ``rp``
    (:data:`jibsway.model.plants.ROPE_PARAMS`) and the payload mass ``m`` [kg]."""
    if not r > l:
        return 0.0
    k = rp[R_EA] / l
    c = 2.0 * rp[R_ZETA] * math.sqrt(k * m)
    f = k * (r - l) + c * (r_dot - l_dot)
    return f if f > 0.0 else 0.0


# called, not inlined: a plant the rigid run never takes (jibsway._jit.kernel)
@kernel
def elastic_rhs(
    m: Any,
    w: Any,
    X: np.ndarray,
    u: np.ndarray,
    loads: np.ndarray,
    r: int,
    table: np.ndarray,
    carry: np.ndarray,
    off: int,
    driven: bool,
    dX: np.ndarray,
) -> bool:
    """``dX[:10]`` and the rope's ``dX[-2:]`` (``[r_dot, r_ddot]``) of the elastic plant at
    state ``X = [q, qd, z, r, r_dot]`` under the applied input ``u`` (3) and the loads
    ``loads[r]`` (see the module and :func:`jibsway.model.rhs.plant_rhs`, whose arguments
    these are).  ``driven``: the run has drive trains (``m.drive_table``, their brakes'
    state in ``carry[off:]``, as :func:`jibsway.model.rhs.plant_rhs_driven`).

    Uses ``w.plant_scratch`` (:data:`jibsway.model.plants.ELASTIC_SCRATCH`); leaves ``w.q``,
    ``w.qd`` at the payload's ``q'``, ``qd'`` and ``w.fric`` at the drum's speed.  Returns
    False when the payload's mass matrix is not positive definite.
    """
    s = w.plant_scratch
    ip = X.shape[0] - N_ELASTIC_STATES
    rr = X[ip + P_R]
    rrd = X[ip + P_RD]
    l = X[2]
    ld = X[7]
    rp = m.rope_params
    mass = m.plant_params[0]
    ev = m.event_table
    xp = s[S_XP : S_XP + 10]
    up = s[S_UP : S_UP + 3]
    for i in range(10):
        xp[i] = X[i]
    xp[2] = rr
    xp[7] = rrd
    up[0] = u[0]
    up[1] = u[1]
    up[2] = 0.0
    # the payload's generalized force at q'; on r it also holds the hoist side's friction
    # (at r_dot), disturbance and buffer, which belong to the drum: taken off again
    generalized_force(m, w, xp, up, loads, r, table)
    hoist = -w.fric[2] + loads[r, 2]
    buffered = ev[ROW_ROPE, COL_ACTION] == ACTION_BUFFER
    if buffered:
        hoist += buffer_force(rr, rrd, ev, ROW_ROPE)
    T = rope_tension(l, ld, rr, rrd, rp, mass)
    w.tau[2] = w.tau[2] - hoist - T
    # the drum, at its own speed
    w.qd[2] = ld
    friction_shared(w.qd, m.friction_params, table, w.fric)
    w.qd[2] = rrd
    fl = u[2] - w.fric[2] + loads[r, 2] + T
    if buffered:
        fl += buffer_force(l, ld, ev, ROW_ROPE)
    md = rp[R_DRUM]
    mass_and_bias_shared(w.q, w.qd, m.plant_params, table, w.M, w.rhs)
    if driven:
        act = m.drive_table
        td = s[S_TD : S_TD + 5]
        for i in range(5):
            td[i] = 0.0
        drive_loads(act, carry, off, X[:5], X[5:10], u, td)
        w.tau[0] += td[0]
        w.tau[1] += td[1]
        fl += td[2]
        w.M[0, 0] += act[0, A_INERTIA]
        w.M[1, 1] += act[1, A_INERTIA]
        md += act[2, A_INERTIA]
    for i in range(5):
        w.rhs[i] = w.tau[i] - w.rhs[i]
    ok = crane_solve(w.M, w.rhs, w.qdd)
    for i in range(5):
        dX[i] = X[5 + i]
    dX[5] = w.qdd[0]
    dX[6] = w.qdd[1]
    dX[7] = fl / md
    dX[8] = w.qdd[3]
    dX[9] = w.qdd[4]
    dX[ip + P_R] = rrd
    dX[ip + P_RD] = w.qdd[2]
    return ok
