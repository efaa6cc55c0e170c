"""The lane engine: ``LANES`` runs of one shape advance together, one SIMD lane each.

:func:`jibsway.engine.rk4.run_rk4` advances one run; its per-stage work is a few hundred
float operations and about ten calls into the C library (sin, cos, tanh), which a CPU
executes one value at a time.  Here every quantity of a stage is stored for ``LANES`` runs
side by side (structure of arrays: slot ``i`` of lane ``l`` is ``w[i * LANES + l]``, the
offsets compile-time constants) and a stage is one loop over the lanes whose body is
straight-line arithmetic with selects, and the branch-free functions of
:mod:`jibsway.model.vmath` in place of the C library: LLVM turns that loop into SIMD
instructions.  ``LANES = 16`` float64, two AVX-512 registers (four AVX2 ones) per
quantity: a stage is one long chain of dependent operations, and two independent vectors
keep the core busy while each waits on the other (measured on this project's machine, a
15 s RASMC run: 4.8 ms per run with 8 lanes, 4.1 with 16, 4.2 with 32).

Each step, what is not a stage is done for all lanes at once too: the reference comes
from a table built once per group when every run shares it (:func:`reference_table`),
the limits are checked branch-free and only a lane that may have crossed one runs the
scalar check (:func:`_event_flags`), and the new state is checked and taken by selects
(:func:`_advance`).

The arithmetic is the scalar kernel's, in the same order (the mass matrix and bias come
from the same generated expressions, :mod:`jibsway.model._terms`; a controller of the
generic path is its own kernel's source, rewritten), so a
lane differs from :func:`jibsway.engine.simulate` only where vmath's sin, cos and tanh
differ from the C library's (at most 1 ulp, on about one value in ten).  Built with
``JIBSWAY_LANES_EXACT=1`` (:data:`EXACT`) the lanes call the C library too and agree
with the scalar kernel to the bit (a test checks it in a process of its own): what remains
between the two paths is then only vmath's rounding.

What is covered (:func:`why_not`, which :func:`jibsway.engine.plan.covered_by_lanes` asks):
every compiled controller kind
(``none``, ``replay``, ``pd``, ``rasmc`` in both variants, ``smc``, ``lqr``, ``asrc``,
``hsmc``, ``lqi``, ``gslqi`` and the residual kinds), continuous and sampled mode, sensor
noise, delay and quantization, rate limits and saturation, disturbances, force and
turbulent wind (and drag in still air), shapers (they are in the reference tables),
friction with or without a Stribeck peak, the limits (events), the trolley's and the
rope's end-stop buffers and drive trains (force and speed mode: their trajectories with a
hoist train excepted, :data:`HOIST_LOG`); and a user's ``@njit``
function (``numba``, sampled as on its single path: :func:`_user_entry`); and the plants
with states of their own (:mod:`jibsway.model.plants`: the elastic rope, the hook and
sling), on the generic path, without drive trains.  Outside: the host controllers
(``python``, ``mpc``), a controller of more than :data:`NZ_MAX` states, and a drive train
on the elastic rope or the hook plant; the method (RK4 only) is the router's to check.

Two forms of a stage (:func:`_make_stages`, :class:`LaneMode`):

- the lane-loop controllers: ``pd`` and the published ``rasmc``, continuous, with no
  sensor effect, rate limit or wind, have a form of their kernel written for the lane loop
  (:func:`_lane_stage`, :func:`_rasmc_control`), so the whole stage is one SIMD loop;
- the generic path, every other kind and effect: a stage is a SIMD loop (the stage state),
  the controller in lanes by its lane form generated from the one scalar source
  (:func:`jibsway.engine.lanegen.lane_kernel` applied to
  :func:`jibsway.controllers.dispatch.controller_eval` with the kind written in: the
  kind's own kernel and helpers, rewritten for the structure of arrays, never copied by
  hand), the drives by :func:`jibsway.engine.rk4.actuate` on each lane's command and
  drive carry (:func:`_control_lanes`), and a SIMD loop for the plant (:func:`_plant_lane`).
  With wind or end-stop buffers the plant's loop is split where the generalized force
  of drive input, friction and disturbance is complete, and the buffers, the wind force
  and drag are added per lane by the scalar kernels in between, in the scalar order
  (:func:`_loads_lanes`).  Sampled mode evaluates the controller once per sample, holds its
  input and advances its state by ``control_dt`` times its derivative; the sensor is
  :func:`jibsway.engine.rk4.measure` per lane (:func:`_measure_lanes`), all as
  :func:`jibsway.engine.rk4.run_rk4` does, in its order.  A plant with states of its own
  has no SIMD loop: its stage is its single-run kernel itself in each live lane
  (:func:`_make_plant_stage`: :func:`jibsway.model.rope.elastic_rhs`,
  :func:`jibsway.model.rigging.hook_rhs`, with the lane's run and a single-run workspace
  of its own), its states in the lane state after the controller's (:data:`NP_MAX`),
  integrated by the lanes' RK4 and checked after each step as ``run_rk4`` checks them
  (:func:`_plant_checks`); a block's lanes run one plant (:func:`lane_key`).

The SIMD forms have their stage and entry kernels (:func:`_make_stages`,
:func:`_make_entry`); the generic path has one entry per controller kind, made at the
kind's first run from a template whose callee (the kind's lane form) is rebound
(:func:`_generic_entry`): numba compiles a kernel at its first call, so a run compiles
only its form's kernels, and of the generic path only its own kind's controller.  A new
compiled kind (a module of :mod:`jibsway.controllers` and its branch in the generated
dispatch) runs in the lanes with no edit here.  A user's function (``kind = "numba"``)
has an entry of its own per function, the lane-by-lane form whose dispatch calls it
(:func:`_user_entry`); a block in which it raises is left to the single path
(:data:`RAISED`).

A disturbance shared by every run of a group is evaluated once for the group
(:func:`disturbance_table`, like the reference); otherwise, and for the wind, once per
distinct run of a block (``LaneDevices.src``): padding lanes and lanes with the same tables
copy.  Built exact (:data:`EXACT`), both forms agree with the scalar kernel to the bit.

Per lane, the status handling is the scalar kernel's: a lane that fails (non-finite
state, rope length, swing limit, singular mass matrix, a limit set to stop) is frozen at
its last valid sample and its metrics are computed from the samples up to it, as the
single-run path does for a stopped run.  The references, disturbances and events are
functions of time or of one lane, evaluated by the scalar kernels themselves.
"""

from __future__ import annotations

import math
import threading
import types
from collections.abc import Callable, Sequence
from typing import Any, NamedTuple

import numpy as np

from .._jit import kernel, lanes_exact
from ..controllers import kinds
from ..controllers.base import IO_REF, IO_T, IO_TS, IO_U, IO_Y, IO_Z
from ..controllers.dispatch import controller_eval
from ..controllers.layout import P_NOM, Layout
from ..controllers.pd import P_GRAVITY, P_KD, P_KP
from ..controllers.rasmc import (
    P_ADAPT,
    P_EPS,
    P_EPSF,
    P_FULL,
    P_GAM,
    P_K,
    P_MU,
    P_PHI1,
    P_PHI2,
    P_PHID,
    P_PHIM,
    P_SIGN,
    P_VARIANT,
)
from ..model._terms import mass_and_bias
from ..model.disturbance import D_NOISE, disturbance_eval, disturbance_sum
from ..model.drives import (
    A_INERTIA,
    A_MODE,
    A_RATE,
    N_DRIVE_CARRY,
    drive_input,
    drive_loads,
    hoist_pull,
)
from ..model.endstops import (
    ACTION_BUFFER,
    COL_ACTION,
    COL_HIGH,
    COL_LOW,
    COL_STIFFNESS,
    EVENT_ROWS,
    ROW_ROPE,
    ROW_TROLLEY,
)
from ..model.kernels import SHARED
from ..model.plants import PLANT_ELASTIC, PLANT_HOOK, PLANT_RIGID
from ..model.reference import reference_eval
from ..model.rhs import stop_and_wind_loads
from ..model.rigging import hook_rhs
from ..model.rope import elastic_rhs
from ..model.turbulence import wind_velocity
from ..model.vmath import vexp, vsin, vsincos, vtanh
from .checks import check_events, plant_status, step_status
from .contract import (
    C_SIG,
    C_TPREV,
    C_UCMD,
    C_UHOLD,
    C_UPREV,
    CraneModel,
    Workspace,
    make_workspace,
    model_row,
    stack_models,
)
from .lanegen import lane_kernel
from .metric_names import HOLD
from .metrics_kernel import N_METRICS, SETTLED, band_of, input_metrics, settled_limit, time_after
from .rk4 import actuate, measure
from .status import (
    STATUS_EVENT,
    STATUS_NONFINITE,
    STATUS_OK,
    STATUS_ROPE,
    STATUS_SINGULAR,
    STATUS_SWING,
)
from .userloop import user_kernels

EXACT = lanes_exact()
"""Compile the lanes with the C library's sin, cos, tanh and exp instead of vmath, read at
import (a compile-time constant, so that the usual build has one variant fewer): for the
test that the lane arithmetic is the scalar kernel's to the bit (tests/lanes_exact.py).
:mod:`jibsway._jit` keeps such kernels in a cache folder of their own."""
LANES = 16  # float64 lanes per block: two AVX-512 registers (lscpu: avx512f) per quantity
KIND_PD = kinds.PD
KIND_RASMC = kinds.RASMC
NZ_MAX = 17  # rasmc's 17 states; pd has none
NP_MAX = 4  # a plant's own states (model/plants.py): the hook's 4, the elastic rope's 2
NX = 10 + NZ_MAX + NP_MAX  # [q, qd, z, p], p right after the nz controller states
NCP = 48  # controller parameter slots (rasmc uses 40)

N_EVENTS = EVENT_ROWS.size  # rows of the limits table the vector check knows
N_EVD = COL_HIGH + 1  # the columns it reads: action, low and high (model/endstops.py)
assert (COL_ACTION, COL_LOW) == (0, 1)  # the first columns, in that order

SLOTS = Layout(
    "lanes.w",
    ("plant", 4, "plant m, Mt, J0, g"),
    ("friction", 15, "friction (15)"),
    ("limit", 3, "saturation (3)"),
    ("cp", NCP, "controller parameters (NCP)"),
    ("x", NX, "state at the start of the step (NX)"),
    ("k", (4, NX), "the four stage derivatives (4 NX)"),
    ("ref", (3, 9), "references at t, t + dt/2, t + dt (3 x 9)"),
    ("dist", (3, 5), "disturbances at t, t + dt/2, t + dt (3 x 5)"),
    ("u", 3, "applied input of stage 0 (3)"),
    ("fric", 3, "friction of stage 0 (3)"),
    ("ok", 1, "1.0 while every stage's mass matrix was positive definite"),
    ("xn", NX, "the new state (NX)"),
    ("qdd", 5, "accelerations of the last solve that succeeded (5)"),
    ("minv", 25, "controller's M^-1, kept when an inversion fails (25)"),
    ("px", 3, "controller's pseudo-inverse solution, kept likewise (3)"),
    ("v", (7, 5), "controller scratch: S, e, ed, rdd, gamma, h, v (5 each)"),
    ("y", NX, "the stage state X + h K[s-1] (NX)"),
    ("kd", NX, "the stage derivative (NX)"),
    ("rs", 9, "the stage's reference (9)"),
    ("ds", 5, "the stage's disturbance (5)"),
    ("evd", (N_EVENTS, N_EVD), "the limits table's [action, low, high] of each event"),
    ("live", 1, "1.0 while the lane runs (0: finished, or a padding copy)"),
    ("hit", 1, "1.0 when a limit may be crossed at the start of this step"),
    ("acc", 1, "sum of x - x over the new state: 0 when every entry is finite"),
    ("fail", 1, "1.0 when the new state fails a check (the lane stops)"),
    # the generic path (any compiled controller, the devices, wind)
    ("ua", 3, "the stage's applied input, after the drives (3)"),
    ("tau", 5, "the stage's generalized force, before wind (5)"),
    ("sc", 4, "the stage's sin theta1, cos theta1, sin theta2, cos theta2 (4)"),
    ("my", 10, "the measured state at the start of the step (10)"),
    ("wind", (3, 4), "wind force magnitude and air velocity at t, t + dt/2, t + dt (3 x 4)"),
    ("ws", 4, "the stage's wind (4)"),
    # drive trains (the generic path)
    ("inertia", 3, "the drives' reflected inertia on alpha, x, l (3)"),
    ("seen", 1, "the hoist's pull at the rope at stage 0, as the limits see it"),
    # a plant with states of its own (the elastic rope)
    ("pfail", 1, "1.0 when the new state leaves the plant's own range (plant_status)"),
)
"""The slots of the lane workspace, each ``LANES`` floats (slot ``i`` of lane ``l`` is
``w[i * LANES + l]``): named fields whose addresses are computed, never written by hand
(``tests/test_lanes.py`` refuses a hand-numbered slot)."""
S_P = SLOTS["plant"]
S_FR = SLOTS["friction"]
S_LIM = SLOTS["limit"]
S_CP = SLOTS["cp"]
S_X = SLOTS["x"]
S_K = SLOTS["k"]
S_REF = SLOTS["ref"]
S_DIST = SLOTS["dist"]
S_U = SLOTS["u"]
S_FRIC = SLOTS["fric"]
S_OK = SLOTS["ok"]
S_XN = SLOTS["xn"]
S_QDD = SLOTS["qdd"]
S_MINV = SLOTS["minv"]
S_PX = SLOTS["px"]
S_V = SLOTS["v"]
S_Y = SLOTS["y"]
S_KD = SLOTS["kd"]
S_RS = SLOTS["rs"]
S_DS = SLOTS["ds"]
S_EVD = SLOTS["evd"]
S_LIVE = SLOTS["live"]
S_HIT = SLOTS["hit"]
S_ACC = SLOTS["acc"]
S_FAIL = SLOTS["fail"]
S_UA = SLOTS["ua"]
S_TAU = SLOTS["tau"]
S_SC = SLOTS["sc"]
S_MY = SLOTS["my"]
S_WIND = SLOTS["wind"]
S_WS = SLOTS["ws"]
S_INERTIA = SLOTS["inertia"]
S_SEEN = SLOTS["seen"]
S_PFAIL = SLOTS["pfail"]
N_SLOTS = SLOTS.size


@kernel(force_inline=True)
def _sc(x: float) -> tuple[float, float]:
    if EXACT:
        return math.sin(x), math.cos(x)
    return vsincos(x)


@kernel(force_inline=True)
def _sn(x: float) -> float:
    if EXACT:
        return math.sin(x)
    return vsin(x)


@kernel(force_inline=True)
def _th(x: float) -> float:
    if EXACT:
        return math.tanh(x)
    return vtanh(x)


@kernel(force_inline=True)
def _ex(x: float) -> float:
    if EXACT:
        return math.exp(x)
    return vexp(x)


@kernel(force_inline=True)
def _crane_solve(
    M: tuple[float, float, float, float, float, float, float, float, float],
    d: tuple[float, float, float],
    b: tuple[float, float, float, float, float],
) -> tuple[bool, float, float, float, float, float]:
    """:func:`jibsway.model.kernels.crane_solve` on scalars, branch-free: ``M`` holds
    ``M00 M01 M02 M03 M04 M11 M12 M13 M14``, ``d`` the diagonal ``d2 d3 d4`` and ``b`` the
    right-hand side (tuples of scalars, which LLVM takes apart once inlined)."""
    M00, M01, M02, M03, M04, M11, M12, M13, M14 = M
    d2, d3, d4 = d
    b0, b1, b2, b3, b4 = b
    i2 = 1.0 / d2
    i3 = 1.0 / d3
    i4 = 1.0 / d4
    s00 = M00 - M02 * M02 * i2 - M03 * M03 * i3 - M04 * M04 * i4
    s01 = M01 - M02 * M12 * i2 - M03 * M13 * i3 - M04 * M14 * i4
    s11 = M11 - M12 * M12 * i2 - M13 * M13 * i3 - M14 * M14 * i4
    ok = (d2 > 0.0) & (d3 > 0.0) & (d4 > 0.0) & (s00 > 0.0) & (s00 * s11 - s01 * s01 > 0.0)
    w2 = b2 * i2
    w3 = b3 * i3
    w4 = b4 * i4
    r0 = b0 - M02 * w2 - M03 * w3 - M04 * w4
    r1 = b1 - M12 * w2 - M13 * w3 - M14 * w4
    idet = 1.0 / (s00 * s11 - s01 * s01)
    a0 = (s11 * r0 - s01 * r1) * idet
    a1 = (s00 * r1 - s01 * r0) * idet
    o2 = w2 - (M02 * a0 + M12 * a1) * i2
    o3 = w3 - (M03 * a0 + M13 * a1) * i3
    o4 = w4 - (M04 * a0 + M14 * a1) * i4
    return ok, a0, a1, o2, o3, o4


@kernel(force_inline=True)
def _put(w: np.ndarray, slot: int, lane: int, value: float) -> None:
    # an unsigned index: numba adds no wraparound select, which LLVM's dependence analysis
    # cannot see through ("unsafe indirect dependence": the loop stays scalar)
    w[np.uint64(slot * LANES + lane)] = value


@kernel(force_inline=True)
def _keep(w: np.ndarray, slot: int, lane: int, value: float, new: bool) -> None:
    """Store ``value`` if ``new``, else keep the slot (a select, not a branch)."""
    i = np.uint64(slot * LANES + lane)
    old = w[i]
    w[i] = value if new else old


@kernel(force_inline=True)
def _get(w: np.ndarray, slot: int, lane: int) -> float:
    return w[np.uint64(slot * LANES + lane)]


@kernel(force_inline=True)
def _friction_tanh(w: np.ndarray, lane: int, i: int, v: float) -> float:
    """``tanh(v / epsilon_i)`` of axis ``i``'s friction (9), one lane."""
    return _th(v / _get(w, S_FR + 6 + i, lane))


@kernel(force_inline=True)
def _friction_axis(w: np.ndarray, lane: int, i: int, v: float, t: float, lean: bool) -> float:
    """:func:`jibsway.model.kernels.friction` of axis ``i`` at speed ``v``, one lane,
    with ``t`` from :func:`_friction_tanh`.  ``lean``: no lane has a Stribeck peak, whose
    bracket is then exactly ``f_i1``, so its exp is not computed."""
    fr = S_FR
    level = _get(w, fr + i, lane)
    if not lean:
        fs = _get(w, fr + 9 + i, lane)
        wv = v / _get(w, fr + 12 + i, lane)
        peak = level + (fs - level) * _ex(-wv * wv)
        level = peak if fs != level else level
    return level * t + _get(w, fr + 3 + i, lane) * abs(v) * v


@kernel(force_inline=True)
def _reaching(w: np.ndarray, lane: int, i: int, z0: int) -> None:
    """(28) ``v_i``: the reaching law minus the disturbance estimate, (24) with the full law."""
    cp = S_CP
    SS = S_V
    SE = S_V + 5
    SED = S_V + 10
    SRDD = S_V + 15
    SGAM = S_V + 20
    SVV = S_V + 30
    MI = S_MINV
    sign = _get(w, cp + P_SIGN, lane) != 0.0
    full = _get(w, cp + P_FULL, lane) != 0.0
    md = 0.0  # (M^-1 D_hat)_i
    for j in range(5):
        md += _get(w, MI + 5 * i + j, lane) * _get(w, S_Y + 10 + 11 + j, lane)
    S_i = _get(w, SS + i, lane)
    sgn = 1.0 if S_i > 0.0 else -1.0
    sgn = sgn if S_i != 0.0 else 0.0
    sgn = sgn if S_i == S_i else 0.0
    smooth = _th(S_i)
    sw = sgn if sign else smooth  # switch(): sgn (16) or tanh (28)
    v = -_get(w, cp + P_MU + i, lane) * S_i - _get(w, cp + P_GAM + i, lane) * sw - md  # (28)
    k = _get(w, cp + P_K + i, lane)
    vf = v + (
        -_get(w, SGAM + i, lane)
        + _get(w, SRDD + i, lane)
        - k * _get(w, z0 + i, lane) * _get(w, SE + i, lane)
        - k * _get(w, S_Y + 10 + i, lane) * _get(w, SED + i, lane)
    )  # (24)
    _put(w, SVV + i, lane, vf if full else v)


@kernel(force_inline=True)
def _rasmc_axis(
    w: np.ndarray, lane: int, j: int, z0: int, c12: float, t_fric: float, lean: bool
) -> float:
    """(28) input ``j`` with the friction compensation, and the laws (29), (30), (32).

    ``lean``: every lane's ``friction_epsilon`` is the plant's epsilon of this axis, so
    ``v_1`` is the plant friction's tanh ``t_fric`` (the same argument, the same bits)."""
    cp = S_CP
    SS = S_V
    MI = S_MINV
    g = _get(w, cp + 3, lane)
    epsf = _get(w, cp + P_EPSF, lane)
    adapt_f = _get(w, cp + P_ADAPT + 1, lane) != 0.0
    qdj = _get(w, S_Y + 5 + j, lane)
    v1 = t_fric if lean else _th(qdj / epsf)  # (23) v_1(qd)
    v2 = abs(qdj) * qdj  # (23) v_2(qd)
    u = (
        _get(w, S_PX + j, lane)
        + v1 * _get(w, S_Y + 10 + 5 + j, lane)
        + v2 * _get(w, S_Y + 10 + 8 + j, lane)
    )  # (28)
    if j == 2:
        u += _get(w, S_Y + 10 + 16, lane) * (-c12 * g)  # (28) m_hat G_c*
    phis = 0.0  # (Phi^T S)_j
    for i in range(5):
        phis += _get(w, MI + 5 * i + j, lane) * _get(w, SS + i, lane)
    d1 = -v1 * phis / _get(w, cp + P_PHI1 + j, lane)  # (29)
    d2 = -v2 * phis / _get(w, cp + P_PHI2 + j, lane)  # (30)
    _put(w, z0 + 5 + j, lane, d1 if adapt_f else 0.0)
    _put(w, z0 + 8 + j, lane, d2 if adapt_f else 0.0)
    if j == 2:
        mdot = phis * c12 * g / _get(w, cp + P_PHIM, lane)  # (32)
        _put(w, z0 + 16, lane, mdot if _get(w, cp + P_ADAPT + 3, lane) != 0.0 else 0.0)
    return u


@kernel(force_inline=True)
def _rasmc_control(
    w: np.ndarray,
    lane: int,
    z0: int,
    ref0: int,
    s1: float,
    c1: float,
    s2: float,
    c2: float,
    t_fric: tuple[float, float, float],
    lean: bool,
) -> tuple[float, float, float]:
    """:func:`jibsway.controllers.rasmc.rasmc_eval` in one lane: the command; the state
    derivative goes to ``K``'s controller slots at ``z0`` (dz at ``z0 + 10 ..``)."""
    cp = S_CP
    SS = S_V
    SE = S_V + 5
    SED = S_V + 10
    SRDD = S_V + 15
    SGAM = S_V + 20
    SH = S_V + 25
    SVV = S_V + 30
    for i in range(3):
        _put(w, SE + i, lane, _get(w, S_Y + i, lane) - _get(w, ref0 + i, lane))
        _put(w, SED + i, lane, _get(w, S_Y + 5 + i, lane) - _get(w, ref0 + 3 + i, lane))
        _put(w, SRDD + i, lane, _get(w, ref0 + 6 + i, lane))
    for i in range(3, 5):
        _put(w, SE + i, lane, _get(w, S_Y + i, lane))
        _put(w, SED + i, lane, _get(w, S_Y + 5 + i, lane))
        _put(w, SRDD + i, lane, 0.0)
    # affine_terms with the nominal model cp[0:4]
    m = _get(w, cp + 0, lane)
    Mt = _get(w, cp + 1, lane)
    J0 = _get(w, cp + 2, lane)
    g = _get(w, cp + 3, lane)
    M00, M01, M02, M03, M04, M11, M12, M13, M14, d2, d3, d4, h0, h1, h2, h3, h4 = mass_and_bias(
        _get(w, S_Y + 1, lane),
        _get(w, S_Y + 2, lane),
        s1,
        c1,
        s2,
        c2,
        _get(w, S_Y + 5, lane),
        _get(w, S_Y + 6, lane),
        _get(w, S_Y + 7, lane),
        _get(w, S_Y + 8, lane),
        _get(w, S_Y + 9, lane),
        m,
        Mt,
        J0,
        g,
    )
    h2 += m * g * c1 * c2
    _put(w, SH + 0, lane, h0)
    _put(w, SH + 1, lane, h1)
    _put(w, SH + 2, lane, h2)
    _put(w, SH + 3, lane, h3)
    _put(w, SH + 4, lane, h4)
    # crane_inverse, kept when M is not positive definite (the scalar kernel leaves it)
    i2 = 1.0 / d2
    i3 = 1.0 / d3
    i4 = 1.0 / d4
    s00 = M00 - M02 * M02 * i2 - M03 * M03 * i3 - M04 * M04 * i4
    s01 = M01 - M02 * M12 * i2 - M03 * M13 * i3 - M04 * M14 * i4
    s11 = M11 - M12 * M12 * i2 - M13 * M13 * i3 - M14 * M14 * i4
    inv_ok = (d2 > 0.0) & (d3 > 0.0) & (d4 > 0.0) & (s00 > 0.0) & (s00 * s11 - s01 * s01 > 0.0)
    idet = 1.0 / (s00 * s11 - s01 * s01)
    t00 = s11 * idet
    t01 = -s01 * idet
    t11 = s00 * idet
    MI = S_MINV
    _keep(w, MI + 0, lane, t00, inv_ok)
    _keep(w, MI + 1, lane, t01, inv_ok)
    _keep(w, MI + 5, lane, t01, inv_ok)
    _keep(w, MI + 6, lane, t11, inv_ok)
    w00 = M02 * i2
    w01 = M03 * i3
    w02 = M04 * i4
    w10 = M12 * i2
    w11 = M13 * i3
    w12 = M14 * i4
    for c in range(3):
        wa = w00 if c == 0 else (w01 if c == 1 else w02)
        wb = w10 if c == 0 else (w11 if c == 1 else w12)
        u0 = -(t00 * wa + t01 * wb)
        u1 = -(t01 * wa + t11 * wb)
        _keep(w, MI + 2 + c, lane, u0, inv_ok)
        _keep(w, MI + 7 + c, lane, u1, inv_ok)
        _keep(w, MI + 5 * (2 + c), lane, u0, inv_ok)
        _keep(w, MI + 5 * (2 + c) + 1, lane, u1, inv_ok)
    for c in range(3):
        wa = w00 if c == 0 else (w01 if c == 1 else w02)
        wb = w10 if c == 0 else (w11 if c == 1 else w12)
        for e in range(3):  # e >= c: a loop of fixed count, which LLVM unrolls
            xa = w00 if e == 0 else (w01 if e == 1 else w02)
            xb = w10 if e == 0 else (w11 if e == 1 else w12)
            v = wa * (t00 * xa + t01 * xb) + wb * (t01 * xa + t11 * xb)
            if e == c:
                v += i2 if c == 0 else (i3 if c == 1 else i4)
            if e >= c:
                _keep(w, MI + 5 * (2 + c) + 2 + e, lane, v, inv_ok)
                _keep(w, MI + 5 * (2 + e) + 2 + c, lane, v, inv_ok)
    for i in range(5):
        s = 0.0
        for j in range(5):
            s += _get(w, MI + 5 * i + j, lane) * _get(w, SH + j, lane)
        _put(w, SGAM + i, lane, -s)
    eps = _get(w, cp + P_EPS, lane)
    for i in range(5):
        k = _get(w, cp + P_K + i, lane)
        lam = _get(w, S_Y + 10 + i, lane)
        e_i = _get(w, SE + i, lane)
        ed_i = _get(w, SED + i, lane)
        _put(w, SS + i, lane, ed_i + k * lam * e_i)  # (15)
        lam_dot = (
            e_i
            * (_get(w, SRDD + i, lane) - _get(w, SGAM + i, lane) - k * lam * ed_i)
            / ((e_i * e_i + eps) * k)
        )  # (26)
        _put(w, z0 + i, lane, lam_dot if _get(w, cp + P_ADAPT, lane) != 0.0 else 0.0)
    _reaching(w, lane, 0, z0)
    _reaching(w, lane, 1, z0)
    _reaching(w, lane, 2, z0)
    _reaching(w, lane, 3, z0)
    _reaching(w, lane, 4, z0)
    # pinv_apply: (Phi^T Phi)^-1 Phi^T v, kept when Phi^T Phi is not positive definite
    b0 = 0.0
    b1 = 0.0
    b2 = 0.0
    a00 = 0.0
    a01 = 0.0
    a02 = 0.0
    a11 = 0.0
    a12 = 0.0
    a22 = 0.0
    for i in range(5):
        p0 = _get(w, MI + 5 * i, lane)
        p1 = _get(w, MI + 5 * i + 1, lane)
        p2 = _get(w, MI + 5 * i + 2, lane)
        vi = _get(w, SVV + i, lane)
        b0 += p0 * vi
        b1 += p1 * vi
        b2 += p2 * vi
        a00 += p0 * p0
        a01 += p0 * p1
        a02 += p0 * p2
        a11 += p1 * p1
        a12 += p1 * p2
        a22 += p2 * p2
    l00 = math.sqrt(a00)
    l10 = a01 / l00
    l20 = a02 / l00
    dd1 = a11 - l10 * l10
    l11 = math.sqrt(dd1)
    l21 = (a12 - l20 * l10) / l11
    dd2 = a22 - l20 * l20 - l21 * l21
    l22 = math.sqrt(dd2)
    yy0 = b0 / l00
    yy1 = (b1 - l10 * yy0) / l11
    yy2 = (b2 - l20 * yy0 - l21 * yy1) / l22
    x2 = yy2 / l22
    x1 = (yy1 - l21 * x2) / l11
    x0 = (yy0 - l10 * x1 - l20 * x2) / l00
    pinv_ok = (a00 > 0.0) & (dd1 > 0.0) & (dd2 > 0.0)
    _keep(w, S_PX + 0, lane, x0, pinv_ok)
    _keep(w, S_PX + 1, lane, x1, pinv_ok)
    _keep(w, S_PX + 2, lane, x2, pinv_ok)
    c12 = c1 * c2
    u0 = _rasmc_axis(w, lane, 0, z0, c12, t_fric[0], lean)
    u1 = _rasmc_axis(w, lane, 1, z0, c12, t_fric[1], lean)
    u2 = _rasmc_axis(w, lane, 2, z0, c12, t_fric[2], lean)
    adapt_d = _get(w, cp + P_ADAPT + 2, lane) != 0.0
    for i in range(5):
        ms = 0.0
        for j in range(5):
            ms += _get(w, MI + 5 * j + i, lane) * _get(w, SS + j, lane)
        dd = ms / _get(w, cp + P_PHID + i, lane)  # (31)
        _put(w, z0 + 11 + i, lane, dd if adapt_d else 0.0)
    return u0, u1, u2


@kernel(force_inline=True)
def _lane_stage(w: np.ndarray, lane: int, s: int, rasmc: bool, lean: bool) -> None:
    """Stage ``s`` of RK4 in one lane: ``KD = f(Y)`` for the stage state ``Y`` and its
    reference and disturbance (:func:`_prepare`), the stage-0 input and friction, and the
    lane's positive-definiteness flag.  Every load and store is at a fixed slot, so that
    LLVM sees the lanes' accesses do not overlap and vectorizes the loop over them."""
    first = s == 0
    y0 = _get(w, S_Y + 0, lane)
    y1 = _get(w, S_Y + 1, lane)
    y2 = _get(w, S_Y + 2, lane)
    y3 = _get(w, S_Y + 3, lane)
    y4 = _get(w, S_Y + 4, lane)
    y5 = _get(w, S_Y + 5, lane)
    y6 = _get(w, S_Y + 6, lane)
    y7 = _get(w, S_Y + 7, lane)
    y8 = _get(w, S_Y + 8, lane)
    y9 = _get(w, S_Y + 9, lane)
    s1, c1 = _sc(y3)
    s2, c2 = _sc(y4)
    t0 = _friction_tanh(w, lane, 0, y5)
    t1 = _friction_tanh(w, lane, 1, y6)
    t2 = _friction_tanh(w, lane, 2, y7)
    ref0 = S_RS
    kcur = S_KD
    if rasmc:
        # the stage's controller state z (17) next to q, qd, as the scalar kernel's Xs
        # the controller reads its stage state (q, qd, z) from the slots S_Y: a tuple indexed
        # in a loop costs a switch per access, which keeps LLVM from unrolling the loop
        c0, c1u, c2u = _rasmc_control(w, lane, kcur + 10, ref0, s1, c1, s2, c2, (t0, t1, t2), lean)
    else:
        # pd_eval: u_i = -kp_i e_i - kd_i e_i_dot, gravity compensation on the hoist
        cp = S_CP
        kp, kd = cp + P_KP, cp + P_KD  # pd's layout (controllers/pd.py)
        c0 = -_get(w, kp + 0, lane) * (y0 - _get(w, ref0 + 0, lane)) - _get(w, kd + 0, lane) * (
            y5 - _get(w, ref0 + 3, lane)
        )
        c1u = -_get(w, kp + 1, lane) * (y1 - _get(w, ref0 + 1, lane)) - _get(w, kd + 1, lane) * (
            y6 - _get(w, ref0 + 4, lane)
        )
        c2u = -_get(w, kp + 2, lane) * (y2 - _get(w, ref0 + 2, lane)) - _get(w, kd + 2, lane) * (
            y7 - _get(w, ref0 + 5, lane)
        )
        m_nom, g_nom = _get(w, cp + P_NOM + 0, lane), _get(w, cp + P_NOM + 3, lane)
        gc = c2u - m_nom * g_nom * c1 * c2
        c2u = gc if _get(w, cp + P_GRAVITY, lane) != 0.0 else c2u
    # actuate: saturation (no rate limit in lanes)
    lim0 = _get(w, S_LIM + 0, lane)
    lim1 = _get(w, S_LIM + 1, lane)
    lim2 = _get(w, S_LIM + 2, lane)
    ua0 = min(max(c0, -lim0), lim0)
    ua1 = min(max(c1u, -lim1), lim1)
    ua2 = min(max(c2u, -lim2), lim2)
    # friction (9) with the optional Stribeck peak, axis by axis (no loop: a loop whose
    # body holds exp and tanh is not unrolled, and the lane loop around it not vectorized)
    f0 = _friction_axis(w, lane, 0, y5, t0, lean)
    f1 = _friction_axis(w, lane, 1, y6, t1, lean)
    f2 = _friction_axis(w, lane, 2, y7, t2, lean)
    dd = S_DS
    tau0 = ua0 - f0 + _get(w, dd + 0, lane)
    tau1 = ua1 - f1 + _get(w, dd + 1, lane)
    tau2 = ua2 - f2 + _get(w, dd + 2, lane)
    tau3 = _get(w, dd + 3, lane)
    tau4 = _get(w, dd + 4, lane)
    _keep(w, S_U + 0, lane, ua0, first)
    _keep(w, S_U + 1, lane, ua1, first)
    _keep(w, S_U + 2, lane, ua2, first)
    _keep(w, S_FRIC + 0, lane, f0, first)
    _keep(w, S_FRIC + 1, lane, f1, first)
    _keep(w, S_FRIC + 2, lane, f2, first)
    M00, M01, M02, M03, M04, M11, M12, M13, M14, d2, d3, d4, h0, h1, h2, h3, h4 = mass_and_bias(
        y1,
        y2,
        s1,
        c1,
        s2,
        c2,
        y5,
        y6,
        y7,
        y8,
        y9,
        _get(w, S_P + 0, lane),
        _get(w, S_P + 1, lane),
        _get(w, S_P + 2, lane),
        _get(w, S_P + 3, lane),
    )
    ok, a0, a1, a2, a3, a4 = _crane_solve(
        (M00, M01, M02, M03, M04, M11, M12, M13, M14),
        (d2, d3, d4),
        (tau0 - h0, tau1 - h1, tau2 - h2, tau3 - h3, tau4 - h4),
    )
    # a failed solve leaves the scalar kernel's accelerations as the last solve left them
    _keep(w, S_QDD + 0, lane, a0, ok)
    _keep(w, S_QDD + 1, lane, a1, ok)
    _keep(w, S_QDD + 2, lane, a2, ok)
    _keep(w, S_QDD + 3, lane, a3, ok)
    _keep(w, S_QDD + 4, lane, a4, ok)
    _put(w, kcur + 0, lane, y5)
    _put(w, kcur + 1, lane, y6)
    _put(w, kcur + 2, lane, y7)
    _put(w, kcur + 3, lane, y8)
    _put(w, kcur + 4, lane, y9)
    for i in range(5):
        _put(w, kcur + 5 + i, lane, _get(w, S_QDD + i, lane))
    okv = _get(w, S_OK, lane)
    _put(w, S_OK, lane, okv if ok else 0.0)


@kernel(force_inline=True)
def _plant_lane(w: np.ndarray, lane: int, s: int, lean: bool, part: int) -> None:
    """The plant's part of stage ``s`` in one lane under the applied input ``S_UA`` (the
    generic path: the controller and the drives ran per lane before).

    ``part`` 0: all of it; 1: up to the generalized force (into ``S_TAU``, the sines and
    cosines into ``S_SC``), for the per-lane loads to add to; 2: the rest, from there; 3:
    that rest with the drive trains' reflected inertia ``S_INERTIA`` on the mass matrix's
    diagonal (:func:`jibsway.model.rhs.plant_rhs_driven`).  The arithmetic is
    :func:`jibsway.engine.rk4.plant_derivative`'s (and ``driven_derivative``'s), in its
    order."""
    first = s == 0
    y1 = _get(w, S_Y + 1, lane)
    y2 = _get(w, S_Y + 2, lane)
    y5 = _get(w, S_Y + 5, lane)
    y6 = _get(w, S_Y + 6, lane)
    y7 = _get(w, S_Y + 7, lane)
    y8 = _get(w, S_Y + 8, lane)
    y9 = _get(w, S_Y + 9, lane)
    if part >= 2:
        s1 = _get(w, S_SC + 0, lane)
        c1 = _get(w, S_SC + 1, lane)
        s2 = _get(w, S_SC + 2, lane)
        c2 = _get(w, S_SC + 3, lane)
        tau0 = _get(w, S_TAU + 0, lane)
        tau1 = _get(w, S_TAU + 1, lane)
        tau2 = _get(w, S_TAU + 2, lane)
        tau3 = _get(w, S_TAU + 3, lane)
        tau4 = _get(w, S_TAU + 4, lane)
    else:
        s1, c1 = _sc(_get(w, S_Y + 3, lane))
        s2, c2 = _sc(_get(w, S_Y + 4, lane))
        t0 = _friction_tanh(w, lane, 0, y5)
        t1 = _friction_tanh(w, lane, 1, y6)
        t2 = _friction_tanh(w, lane, 2, y7)
        ua0 = _get(w, S_UA + 0, lane)
        ua1 = _get(w, S_UA + 1, lane)
        ua2 = _get(w, S_UA + 2, lane)
        f0 = _friction_axis(w, lane, 0, y5, t0, lean)
        f1 = _friction_axis(w, lane, 1, y6, t1, lean)
        f2 = _friction_axis(w, lane, 2, y7, t2, lean)
        dd = S_DS
        tau0 = ua0 - f0 + _get(w, dd + 0, lane)
        tau1 = ua1 - f1 + _get(w, dd + 1, lane)
        tau2 = ua2 - f2 + _get(w, dd + 2, lane)
        tau3 = _get(w, dd + 3, lane)
        tau4 = _get(w, dd + 4, lane)
        _keep(w, S_U + 0, lane, ua0, first)
        _keep(w, S_U + 1, lane, ua1, first)
        _keep(w, S_U + 2, lane, ua2, first)
        _keep(w, S_FRIC + 0, lane, f0, first)
        _keep(w, S_FRIC + 1, lane, f1, first)
        _keep(w, S_FRIC + 2, lane, f2, first)
        if part == 1:
            _put(w, S_SC + 0, lane, s1)
            _put(w, S_SC + 1, lane, c1)
            _put(w, S_SC + 2, lane, s2)
            _put(w, S_SC + 3, lane, c2)
            _put(w, S_TAU + 0, lane, tau0)
            _put(w, S_TAU + 1, lane, tau1)
            _put(w, S_TAU + 2, lane, tau2)
            _put(w, S_TAU + 3, lane, tau3)
            _put(w, S_TAU + 4, lane, tau4)
            return
    M00, M01, M02, M03, M04, M11, M12, M13, M14, d2, d3, d4, h0, h1, h2, h3, h4 = mass_and_bias(
        y1,
        y2,
        s1,
        c1,
        s2,
        c2,
        y5,
        y6,
        y7,
        y8,
        y9,
        _get(w, S_P + 0, lane),
        _get(w, S_P + 1, lane),
        _get(w, S_P + 2, lane),
        _get(w, S_P + 3, lane),
    )
    if part == 3:
        M00 += _get(w, S_INERTIA + 0, lane)
        M11 += _get(w, S_INERTIA + 1, lane)
        d2 += _get(w, S_INERTIA + 2, lane)
    ok, a0, a1, a2, a3, a4 = _crane_solve(
        (M00, M01, M02, M03, M04, M11, M12, M13, M14),
        (d2, d3, d4),
        (tau0 - h0, tau1 - h1, tau2 - h2, tau3 - h3, tau4 - h4),
    )
    kcur = S_KD
    _keep(w, S_QDD + 0, lane, a0, ok)
    _keep(w, S_QDD + 1, lane, a1, ok)
    _keep(w, S_QDD + 2, lane, a2, ok)
    _keep(w, S_QDD + 3, lane, a3, ok)
    _keep(w, S_QDD + 4, lane, a4, ok)
    _put(w, kcur + 0, lane, y5)
    _put(w, kcur + 1, lane, y6)
    _put(w, kcur + 2, lane, y7)
    _put(w, kcur + 3, lane, y8)
    _put(w, kcur + 4, lane, y9)
    for i in range(5):
        _put(w, kcur + 5 + i, lane, _get(w, S_QDD + i, lane))
    okv = _get(w, S_OK, lane)
    _put(w, S_OK, lane, okv if ok else 0.0)


class LaneMode(NamedTuple):
    """What a group's lanes run, the same for every lane of it."""

    ctl: int  # CTL_PD, CTL_RASMC (the SIMD controllers) or CTL_GENERIC
    lean: bool  # no Stribeck peak (and for CTL_RASMC v_1 is the plant's tanh): see _lean
    kind: int  # the controller kind id (jibsway.controllers.kinds), for CTL_GENERIC
    sampled: bool  # sampled mode (else continuous)
    control_every: int  # steps per control sample (sampled mode)
    control_dt: float  # dt * control_every [s]
    sensed: bool  # sensor noise, delay or quantization: the controller sees S_MY
    windy: bool  # wind force or drag: the stage's force gets the wind per lane
    buffered: bool  # an end-stop buffer in some run: the stage's force gets it per lane
    nz: int  # controller states
    driven: bool  # a drive train in some run: drive_input per stage, drive_loads per lane
    dt: float  # the step [s], for the speed loops
    plant: int  # the plant (model/plants.py): PLANT_RIGID, or a plant of the scalar kernel
    np: int  # its own states, in the lane state right after the controller's


CTL_PD = 0
CTL_RASMC = 1
CTL_GENERIC = 2


class LaneDevices(NamedTuple):
    """What the generic path keeps per lane (leading axis ``LANES``) or per run (leading
    axis: the runs of the group), and its scalar scratch."""

    io: np.ndarray  # each lane's command, for the drives (LANES, nio): io[IO_U:IO_U + 3]
    iol: np.ndarray  # the controllers' io arrays in lanes (nio * LANES), kept over the run
    cpl: np.ndarray  # the block's controller parameters in lanes (ncp * LANES)
    cml: np.ndarray  # the controllers' matrix scratch in lanes (75 * LANES), kept likewise
    cm: np.ndarray  # each lane's matrix scratch (LANES, 3, 5, 5) for LANE_BY_LANE kinds, kept
    carry: np.ndarray  # each lane's drive carry (LANES, C_SIG): the rk4 carry's C_* slots
    noise: np.ndarray  # each lane's sensor noise (LANES, n + 1, 10), or (LANES, 1, 10)
    src: np.ndarray  # per lane: the lane whose disturbance, wind force, gust it copies (LANES, 3)
    noise_rows: np.ndarray  # the group's noise parts [row, first, count] (Q, 3), when every
    # run has them in the same rows of its table, else (0, 3): see _noise_rows
    amp: np.ndarray  # the block's noise components' amplitude, omega [rad/s] and phi [rad]
    omega: np.ndarray  # in lanes (C * LANES each; C the components of a run's table)
    phi: np.ndarray
    sums: np.ndarray  # each noise part's value at the step's three times, in lanes, flat
    sums3: np.ndarray  # (3 * P * LANES) and as (3, P, LANES), the view disturbance_sum reads
    act: np.ndarray  # drives per run (runs, 3, 2)
    delay: np.ndarray  # sensor delay [steps] per run (runs,)
    quant: np.ndarray  # sensor resolution per run (runs, 10)
    wparts: np.ndarray  # wind force parts, components, direction, turbulence table per run
    wcomps: np.ndarray
    wdir: np.ndarray
    wtab: np.ndarray
    ev: np.ndarray  # the events table per run (runs, events, 5), the buffers' columns too
    x: np.ndarray  # scratch: a state (10)
    y: np.ndarray  # scratch: a measured state (10)
    u: np.ndarray  # scratch: an applied input (3)
    q: np.ndarray  # scratch (5)
    qd: np.ndarray  # scratch (5)
    tau: np.ndarray  # scratch (5)
    J: np.ndarray  # scratch: the payload Jacobian (3, 5)
    fric: np.ndarray  # scratch: a friction (3)
    dist: np.ndarray  # scratch: the loads at a step's start (1, 5)
    # a plant with states of its own (else None: a rigid group's kernels never read them, and
    # a record of fifty arrays passed to every stage call cost the SIMD forms a third more
    # time, measured on fig2 RASMC)
    model: Any  # the group's runs stacked (contract.stack_models): CraneModel, or None
    ws: Any  # each lane's single-run workspace (leading axis LANES): Workspace, or None
    xe: np.ndarray  # scratch: a whole state [q, qd, z, p] (10 + nz + np)
    pf: np.ndarray  # each lane's failure record of a plant check (LANES, 3)


def _gen_controller(cp: np.ndarray, io: np.ndarray, cm: np.ndarray, nl: int) -> None:
    """Stands for a kind's generated lane form in :func:`_control_lanes`'s template (its
    copies, :func:`_generic_entry`, have the kind's own)."""
    raise NotImplementedError("the template of _control_lanes is not run")


@kernel
def _control_lanes(
    w: np.ndarray,
    s: int,
    ts: float,
    tsamp: float,
    mode: LaneMode,
    runs: np.ndarray,
    cp: np.ndarray,
    dev: LaneDevices,
) -> None:
    """The controller and the drives of every live lane, one lane at a time, by the scalar
    kernels themselves (:func:`jibsway.controllers.dispatch.controller_eval`,
    :func:`jibsway.engine.rk4.actuate`): gather the lane's time, measurement, reference
    and controller state into its io array, evaluate, scatter the applied input into
    ``S_UA`` and the state derivative into ``S_KD``.

    Continuous mode: stage ``s`` at time ``ts`` of the step from ``tsamp``, on the stage
    state (or, with sensor effects, on the measurement of the step's start).  Sampled mode
    (``s = -1``): the sample at ``tsamp``, whose input is held and whose state advances by
    ``control_dt`` times its derivative, as :func:`jibsway.engine.rk4.run_rk4` does.
    """
    nz = mode.nz
    sample = s < 0
    ysrc = S_MY if (mode.sensed or sample) else S_Y
    rsrc = S_REF if sample else S_RS
    zsrc = S_X + 10 if sample else S_Y + 10
    iol = dev.iol
    nl = runs.shape[0]  # LANES, not known to LLVM (see _make_entry)
    for lane in range(nl):
        _put(iol, IO_T, lane, ts)
        _put(iol, IO_TS, lane, tsamp)
    for i in range(10):
        for lane in range(nl):
            _put(iol, IO_Y + i, lane, _get(w, ysrc + i, lane))
    for i in range(9):
        for lane in range(nl):
            _put(iol, IO_REF + i, lane, _get(w, rsrc + i, lane))
    for i in range(nz):
        for lane in range(nl):
            _put(iol, IO_Z + i, lane, _get(w, zsrc + i, lane))
    # the kind's lane form, generated from the dispatch (lanegen), a global of this copy
    _gen_controller(dev.cpl, iol, dev.cml, nl)
    for lane in range(LANES):
        if _get(w, S_LIVE, lane) == 0.0:
            continue  # finished, or a padding copy
        io = dev.io[lane]
        for i in range(3):
            io[IO_U + i] = _get(iol, IO_U + i, lane)
        for i in range(nz):
            io[IO_Z + nz + i] = _get(iol, IO_Z + nz + i, lane)
        _drive_lane(w, s, ts, tsamp, mode, lane, runs[lane], dev)


@kernel(force_inline=True)
def _drive_lane(
    w: np.ndarray,
    s: int,
    ts: float,
    tsamp: float,
    mode: LaneMode,
    lane: int,
    r: int,
    dev: LaneDevices,
) -> None:
    """After a lane's controller (its command and state derivative in ``dev.io[lane]``):
    its drives by :func:`jibsway.engine.rk4.actuate` into ``S_UA``, its carry, and its
    controller state advanced (a sample, ``s = -1``) or its derivative into ``S_KD``.  At a
    stage, a drive train then turns the command into its force on the stage state
    (:func:`jibsway.model.drives.drive_input`), before the carry takes it, as
    :func:`jibsway.engine.rk4.stage_input` does."""
    nz = mode.nz
    io = dev.io[lane]
    carry = dev.carry[lane]
    u = dev.u
    actuate(io, carry, ts - carry[C_TPREV], dev.act[r], u)
    if mode.driven and s >= 0:
        _drive_force(w, s, mode, lane, r, dev, u)
    for i in range(3):
        _put(w, S_UA + i, lane, u[i])
    if s < 0:
        for i in range(3):
            carry[C_UHOLD + i] = u[i]
            carry[C_UPREV + i] = u[i]
            carry[C_UCMD + i] = io[IO_U + i]
        carry[C_TPREV] = tsamp
        for i in range(nz):
            z = _get(w, S_X + 10 + i, lane)
            _put(w, S_X + 10 + i, lane, z + mode.control_dt * io[IO_Z + nz + i])
        return
    for i in range(nz):
        _put(w, S_KD + 10 + i, lane, io[IO_Z + nz + i])
    if s == 0:
        for i in range(3):
            carry[C_UPREV + i] = u[i]
            carry[C_UCMD + i] = io[IO_U + i]
        carry[C_TPREV] = tsamp


@kernel(force_inline=True)
def _drive_force(
    w: np.ndarray, s: int, mode: LaneMode, lane: int, r: int, dev: LaneDevices, u: np.ndarray
) -> None:
    """``u`` (3), a lane's applied command at stage ``s``, turned into its drive trains'
    forces by :func:`jibsway.model.drives.drive_input` on the stage state ``S_Y`` (a speed
    loop advances at stage 0), with the lane's drive carry after the rk4 carry's slots."""
    x = dev.x
    for i in range(10):
        x[i] = _get(w, S_Y + i, lane)
    drive_input(dev.act[r], dev.carry[lane], C_SIG, x, s == 0, mode.dt, u)


@kernel
def _held_lanes(w: np.ndarray, s: int, mode: LaneMode, runs: np.ndarray, dev: LaneDevices) -> None:
    """Sampled mode with drive trains: each live lane's stage input ``S_UA``, the held input
    of the last sample turned into the drives' forces at stage ``s``
    (:func:`_drive_force`), as :func:`jibsway.engine.rk4.stage_input` does."""
    u = dev.u
    for lane in range(LANES):
        if _get(w, S_LIVE, lane) == 0.0:
            continue
        carry = dev.carry[lane]
        for i in range(3):
            u[i] = carry[C_UHOLD + i]
        _drive_force(w, s, mode, lane, runs[lane], dev, u)
        for i in range(3):
            _put(w, S_UA + i, lane, u[i])


@kernel
def _final_drive(
    w: np.ndarray,
    lane: int,
    r: int,
    k: int,
    mode: LaneMode,
    dev: LaneDevices,
    out_u: np.ndarray,
) -> None:
    """``out_u[lane, k]`` of a lane with drive trains that stops at sample ``k``, as
    :func:`jibsway.engine.rk4.log_final` logs it there: the input of sample ``k`` again
    (sampled: the held one; continuous: the step's command through ``actuate``, no time
    elapsed since its stage 0), then :func:`jibsway.model.drives.drive_input` as a first
    stage, which advances a speed loop once more.  (The limits this sample's check reads
    keep the step's values: the hoist's pull is not solved again.)"""
    carry = dev.carry[lane]
    u = dev.u
    if mode.sampled:
        for i in range(3):
            u[i] = carry[C_UHOLD + i]
    else:
        io = dev.io[lane]
        for i in range(3):
            io[IO_U + i] = carry[C_UCMD + i]
        actuate(io, carry, 0.0, dev.act[r], u)
    x = dev.x
    for i in range(10):
        x[i] = _get(w, S_X + i, lane)
    drive_input(dev.act[r], carry, C_SIG, x, True, mode.dt, u)
    for i in range(3):
        out_u[lane, k, i] = u[i]


@kernel
def _seen_lanes(w: np.ndarray, runs: np.ndarray, dev: LaneDevices) -> None:
    """``S_SEEN``: after stage 0 of a step with drive trains, each live lane's hoist pull at
    the rope as the limits read it, :func:`jibsway.engine.rk4.rope_side_input`'s
    (:func:`jibsway.model.drives.hoist_pull`)."""
    q = dev.q
    qd = dev.qd
    u = dev.u
    b = dev.tau
    for lane in range(LANES):
        if _get(w, S_LIVE, lane) == 0.0:
            continue
        act = dev.act[runs[lane]]
        for i in range(5):
            q[i] = _get(w, S_Y + i, lane)
            qd[i] = _get(w, S_Y + 5 + i, lane)
        for i in range(3):
            u[i] = _get(w, S_UA + i, lane)
        l_ddot = _get(w, S_KD + 7, lane)
        _put(w, S_SEEN, lane, hoist_pull(act, dev.carry[lane], C_SIG, q, qd, u, l_ddot, b))


LANE_BY_LANE = frozenset({kinds.SMC, kinds.HSMC, kinds.RASMC})
"""Kinds whose generic path calls the scalar kernel lane by lane (:func:`_control_lanes_scalar`)
instead of their generated lane form: measured (benchmarks/bench_lanes.py --kinds, fig2,
2026-12-24) the generated forms of the kinds built on ``affine_terms`` made a lane run
slower, smc 17.6 ms against 13.4 ms lane by lane, hsmc 21.9 against 12.2 (its single run
20.6): their early returns and conditional stores into the shared table keep LLVM from
vectorizing them, and the lane layout then costs locality.  Residual kinds follow their base."""


@kernel
def _control_lanes_scalar(
    w: np.ndarray,
    s: int,
    ts: float,
    tsamp: float,
    mode: LaneMode,
    runs: np.ndarray,
    cp: np.ndarray,
    dev: LaneDevices,
) -> None:
    """:func:`_control_lanes` for the :data:`LANE_BY_LANE` kinds: the controller of each
    live lane by the scalar :func:`~jibsway.controllers.dispatch.controller_eval` on the
    lane's own io array (``dev.io[lane]``) and matrix scratch (``dev.cm[lane]``), kept over
    the run; then the drives, as there."""
    nz = mode.nz
    sample = s < 0
    ysrc = S_MY if (mode.sensed or sample) else S_Y
    rsrc = S_REF if sample else S_RS
    zsrc = S_X + 10 if sample else S_Y + 10
    for lane in range(LANES):
        if _get(w, S_LIVE, lane) == 0.0:
            continue  # finished, or a padding copy
        r = runs[lane]
        io = dev.io[lane]
        io[IO_T] = ts
        io[IO_TS] = tsamp
        for i in range(10):
            io[IO_Y + i] = _get(w, ysrc + i, lane)
        for i in range(9):
            io[IO_REF + i] = _get(w, rsrc + i, lane)
        for i in range(nz):
            io[IO_Z + i] = _get(w, zsrc + i, lane)
        controller_eval(mode.kind, cp[r], io, dev.cm[lane])
        _drive_lane(w, s, ts, tsamp, mode, lane, r, dev)


@kernel
def _measure_lanes(
    k: int, w: np.ndarray, runs: np.ndarray, out_x: np.ndarray, dev: LaneDevices
) -> None:
    """``S_MY``: each live lane's measurement at sample ``k`` by
    :func:`jibsway.engine.rk4.measure` (delay from the lane's logged states, noise,
    quantization)."""
    x = dev.x
    y = dev.y
    for lane in range(LANES):
        if _get(w, S_LIVE, lane) == 0.0:
            continue
        r = runs[lane]
        for i in range(10):
            x[i] = _get(w, S_X + i, lane)
        measure(k, x, out_x[lane], dev.noise[lane], dev.delay[r], dev.quant[r], y)
        for i in range(10):
            _put(w, S_MY + i, lane, y[i])


@kernel
def _loads_lanes(w: np.ndarray, runs: np.ndarray, mode: LaneMode, dev: LaneDevices) -> None:
    """Add the loads that act on each live lane's ``S_TAU`` past the drive input, friction
    and disturbance, by the single run's kernel in its order
    (:func:`jibsway.model.rhs.stop_and_wind_loads`: the end stops' buffers, the wind force,
    the drag; the wind's values of a group with ``mode.windy``); then with ``mode.driven``
    the drive trains' gear losses and brakes (:func:`jibsway.model.drives.drive_loads`), as
    :func:`jibsway.model.rhs.plant_rhs_driven` adds them."""
    q = dev.q
    qd = dev.qd
    tau = dev.tau
    J = dev.J
    for lane in range(LANES):
        if _get(w, S_LIVE, lane) == 0.0:
            continue
        r = runs[lane]
        for i in range(5):
            q[i] = _get(w, S_Y + i, lane)
            qd[i] = _get(w, S_Y + 5 + i, lane)
            tau[i] = _get(w, S_TAU + i, lane)
        wf, v0, v1, v2 = 0.0, 0.0, 0.0, 0.0  # a group without wind has none
        if mode.windy:
            wf = _get(w, S_WS, lane)
            v0 = _get(w, S_WS + 1, lane)
            v1 = _get(w, S_WS + 2, lane)
            v2 = _get(w, S_WS + 3, lane)
        ev, wdir, wtab = dev.ev[r], dev.wdir[r], dev.wtab[r]
        stop_and_wind_loads(ev, wdir, wtab, q, qd, wf, v0, v1, v2, J, tau)
        if mode.driven:  # plant_rhs_driven: the gear losses and brakes, after the loads
            u = dev.u
            for i in range(3):
                u[i] = _get(w, S_UA + i, lane)
            drive_loads(dev.act[r], dev.carry[lane], C_SIG, q, qd, u, tau)
        for i in range(5):
            _put(w, S_TAU + i, lane, tau[i])


@kernel(force_inline=True)
def _ws_row(ws: Workspace, lane: int) -> Workspace:
    """Lane ``lane``'s single-run :class:`~jibsway.engine.contract.Workspace` of the
    stacked ``ws`` (:func:`_lane_workspaces`): the record a plant's kernel takes on the
    single path, views of the same types, so the kernel compiled for it runs unchanged."""
    return Workspace(
        X=ws.X[lane],
        Xs=ws.Xs[lane],
        kd=ws.kd[lane],
        K=ws.K[lane],
        y=ws.y[lane],
        u_app=ws.u_app[lane],
        io=ws.io[lane],
        q=ws.q[lane],
        qd=ws.qd[lane],
        fric=ws.fric[lane],
        tau=ws.tau[lane],
        rhs=ws.rhs[lane],
        qdd=ws.qdd[lane],
        M=ws.M[lane],
        refs=ws.refs[lane],
        dists=ws.dists[lane],
        buf9=ws.buf9[lane],
        buf5=ws.buf5[lane],
        J=ws.J[lane],
        cm=ws.cm[lane],
        plant_scratch=ws.plant_scratch[lane],
    )


def _make_plant_stage(elastic: bool) -> Any:
    """The plant stage of a plant with states of its own (:mod:`jibsway.model.plants`):
    the elastic rope's (``elastic``) or the hook plant's; the plant a constant of the
    kernel's closure, so that each compiles only its own plant's kernel."""

    @kernel
    def _plant_lanes(
        w: np.ndarray, s: int, mode: LaneMode, runs: np.ndarray, dev: LaneDevices
    ) -> None:
        """The plant's part of stage ``s`` in each live lane, under the applied input
        ``S_UA``, by the single run's kernel itself
        (:func:`jibsway.model.rope.elastic_rhs`, :func:`jibsway.model.rigging.hook_rhs`,
        as :func:`jibsway.engine.rk4.plant_derivative` calls them): the lane's run
        (:func:`~jibsway.engine.contract.model_row`), its own workspace (``dev.ws``, its
        scratch and shared table kept over the run as a single run keeps them), the stage
        state ``S_Y`` with the plant's states after the controller's, the stage's loads
        (``S_DS``, and ``S_WS`` with wind) as row 0 of the loads.  The derivative of
        ``[q, qd]`` and of the plant's states goes to ``S_KD`` (the controller's part is
        its own), and at stage 0 the applied input and the friction the kernel leaves to
        the limit checks to ``S_U``, ``S_FRIC``."""
        p0 = 10 + mode.nz
        nx = p0 + mode.np
        first = s == 0
        r0 = s - s
        for lane in range(LANES):
            if _get(w, S_LIVE, lane) == 0.0:
                continue  # finished, or a padding copy
            m = model_row(dev.model, runs[lane])
            ws = _ws_row(dev.ws, lane)
            X = ws.Xs
            for i in range(nx):
                X[i] = _get(w, S_Y + i, lane)
            u = ws.u_app
            for i in range(3):
                u[i] = _get(w, S_UA + i, lane)
            loads = ws.dists
            for i in range(5):
                loads[r0, i] = _get(w, S_DS + i, lane)
            for i in range(4):
                loads[r0, 5 + i] = _get(w, S_WS + i, lane) if mode.windy else 0.0
            kd = ws.kd
            # the arguments of rk4.plant_derivative's call, of the same types (row r0 of
            # the loads, a number not typed as a literal): the kernel compiled for the
            # single path, not a second specialization of it
            if elastic:
                ok = elastic_rhs(m, ws, X, u, loads, r0, ws.cm[SHARED], ws.buf5, 0, False, kd)
            else:
                ok = hook_rhs(m, ws, X, u, loads, r0, ws.buf5, 0, False, kd)
            for i in range(10):
                _put(w, S_KD + i, lane, kd[i])
            for i in range(p0, nx):
                _put(w, S_KD + i, lane, kd[i])
            for i in range(3):
                _keep(w, S_U + i, lane, u[i], first)
                _keep(w, S_FRIC + i, lane, ws.fric[i], first)
            okv = _get(w, S_OK, lane)
            _put(w, S_OK, lane, okv if ok else 0.0)

    return _plant_lanes


_plant_lanes_elastic = _make_plant_stage(True)
_plant_lanes_hook = _make_plant_stage(False)


@kernel
def _plant_checks(
    w: np.ndarray, t: float, theta2_max: float, mode: LaneMode, runs: np.ndarray, dev: LaneDevices
) -> None:
    """Before :func:`_advance`, the plant's own range at the new state ``S_XN`` (reached at
    ``t``) in each live lane, as :func:`jibsway.engine.rk4.run_rk4` checks it: when
    :func:`~jibsway.engine.checks.step_status` finds the state valid and
    :func:`~jibsway.engine.checks.plant_status` does not, ``S_PFAIL`` gets the status
    and ``dev.pf[lane]`` the failure record, and the lane stops (``S_LIVE`` 0, so that
    :func:`_advance` keeps its last valid state)."""
    nx = 10 + mode.nz + mode.np
    x = dev.xe
    for lane in range(LANES):
        if _get(w, S_LIVE, lane) == 0.0:
            continue
        for i in range(nx):
            x[i] = _get(w, S_XN + i, lane)
        fail = dev.pf[lane]
        ok = _get(w, S_OK, lane) != 0.0
        st = step_status(x, nx, ok, theta2_max, t, fail)
        if st == STATUS_OK:
            rp = dev.model.rope_params[runs[lane]]
            st = plant_status(mode.plant, rp, x, nx, t, fail)
            if st != STATUS_OK:
                _put(w, S_PFAIL, lane, float(st))
                _put(w, S_LIVE, lane, 0.0)


def _make_stages(ctl: int, lean_form: bool = False, plant: int = PLANT_RIGID) -> Any:
    """The stage kernel of the form ``ctl`` (``CTL_PD``, ``CTL_RASMC`` or
    ``CTL_GENERIC``) and, for the SIMD forms, ``lean_form`` (``mode.lean``; the generic
    path reads it at run time), and for the generic path the ``plant``
    (:mod:`jibsway.model.plants`): constants of the kernel's closure, so that numba prunes
    the other forms' branches before typing and compiles only what this form runs."""
    pd_form = ctl == CTL_PD
    rasmc_form = ctl == CTL_RASMC
    elastic_form = plant == PLANT_ELASTIC
    hook_form = plant == PLANT_HOOK

    @kernel
    def _stages(
        w: np.ndarray,
        nl: int,
        s: int,
        times: tuple[float, float, float],
        mode: LaneMode,
        runs: np.ndarray,
        cp: np.ndarray,
        dev: LaneDevices,
    ) -> None:
        """RK4 stage ``s`` in lanes ``0 .. nl - 1``: ``times`` is ``(h, ts, tsamp)``, the
        step from X, the stage's time and the step's start.

        ``nl`` is :data:`LANES`, passed at run time on purpose: a loop of a known small count is
        unrolled by LLVM before its vectorizer sees it, and then stays scalar.  The branches on
        the mode, the same in every lane, are outside the loops.  The SIMD controllers
        (``CTL_PD``, ``CTL_RASMC``) run in the lane loop; the generic path runs the controller
        and the drives per lane (:func:`_control_lanes`), then the plant in the lane loop,
        split around the per-lane loads (:func:`_loads_lanes`) when there is wind or a buffer.
        """
        h, ts, tsamp = times
        r = 0 if s == 0 else (2 if s == 3 else 1)
        kprev = S_K + ((s + 3) % 4) * NX
        for i in range(NX):
            for lane in range(nl):
                x = _get(w, S_X + i, lane)
                y = x + h * _get(w, kprev + i, lane)
                _put(w, S_Y + i, lane, x if s == 0 else y)
        for i in range(9):
            for lane in range(nl):
                _put(w, S_RS + i, lane, _get(w, S_REF + 9 * r + i, lane))
        for i in range(5):
            for lane in range(nl):
                _put(w, S_DS + i, lane, _get(w, S_DIST + 5 * r + i, lane))
        if rasmc_form:
            if lean_form:
                for lane in range(nl):
                    _lane_stage(w, lane, s, True, True)
            else:
                for lane in range(nl):
                    _lane_stage(w, lane, s, True, False)
        elif pd_form:
            if lean_form:
                for lane in range(nl):
                    _lane_stage(w, lane, s, False, True)
            else:
                for lane in range(nl):
                    _lane_stage(w, lane, s, False, False)
        else:
            lean = mode.lean
            if mode.sampled:
                for i in range(10, NX):  # the held input's controller state does not move
                    for lane in range(nl):
                        _put(w, S_KD + i, lane, 0.0)
                if mode.driven:
                    _held_lanes(w, s, mode, runs, dev)
            else:
                _control_lanes(w, s, ts, tsamp, mode, runs, cp, dev)
            if (elastic_form or hook_form) and mode.windy:
                for i in range(4):
                    for lane in range(nl):
                        _put(w, S_WS + i, lane, _get(w, S_WIND + 4 * r + i, lane))
            if elastic_form:  # the plant's own kernel, per lane: its loads are in it
                _plant_lanes_elastic(w, s, mode, runs, dev)
            elif hook_form:
                _plant_lanes_hook(w, s, mode, runs, dev)
            elif mode.windy or mode.buffered or mode.driven:
                if mode.windy:
                    for i in range(4):
                        for lane in range(nl):
                            _put(w, S_WS + i, lane, _get(w, S_WIND + 4 * r + i, lane))
                if lean:
                    for lane in range(nl):
                        _plant_lane(w, lane, s, True, 1)
                else:
                    for lane in range(nl):
                        _plant_lane(w, lane, s, False, 1)
                _loads_lanes(w, runs, mode, dev)
                if mode.driven:
                    for lane in range(nl):
                        _plant_lane(w, lane, s, False, 3)
                    if s == 0:
                        _seen_lanes(w, runs, dev)
                else:
                    for lane in range(nl):
                        _plant_lane(w, lane, s, False, 2)
            elif lean:
                for lane in range(nl):
                    _plant_lane(w, lane, s, True, 0)
            else:
                for lane in range(nl):
                    _plant_lane(w, lane, s, False, 0)
        kcur = S_K + s * NX
        for i in range(NX):
            for lane in range(nl):
                _put(w, kcur + i, lane, _get(w, S_KD + i, lane))

    return _stages


_stages_pd = _make_stages(CTL_PD)
_stages_pd_lean = _make_stages(CTL_PD, lean_form=True)
_stages_rasmc = _make_stages(CTL_RASMC)
_stages_rasmc_lean = _make_stages(CTL_RASMC, lean_form=True)
_stages_generic = _make_stages(CTL_GENERIC)  # a template: _generic_entry rebinds it per kind
_stages_generic_plants = {
    plant: _make_stages(CTL_GENERIC, plant=plant) for plant in (PLANT_ELASTIC, PLANT_HOOK)
}  # the templates of the plants with states of their own


@kernel
def _update(w: np.ndarray, nl: int, h6: float) -> None:
    """``XN = X + dt/6 (K0 + 2 K1 + 2 K2 + K3)`` in lanes ``0 .. nl - 1``, and in ``S_ACC``
    the sum of ``v - v`` over ``XN`` (0 when every entry is finite) for :func:`_advance`:
    one pass over the new state instead of two."""
    for lane in range(nl):
        _put(w, S_ACC, lane, 0.0)
    for i in range(NX):
        for lane in range(nl):
            k0 = _get(w, S_K + i, lane)
            k1 = _get(w, S_K + NX + i, lane)
            k2 = _get(w, S_K + 2 * NX + i, lane)
            k3 = _get(w, S_K + 3 * NX + i, lane)
            v = _get(w, S_X + i, lane) + h6 * (k0 + 2.0 * k1 + 2.0 * k2 + k3)
            _put(w, S_XN + i, lane, v)
            _put(w, S_ACC, lane, _get(w, S_ACC, lane) + (v - v))  # NaN for inf or NaN


@kernel(force_inline=True)
def _event_values(w: np.ndarray, lane: int) -> tuple[float, float, float, float, float]:
    """What the limits of :data:`jibsway.engine.events.EVENTS` bound, in their order, at
    the start of a step in one lane: what the hoist pushes (minus the rope tension), the
    rope length, the trolley position, the larger swing angle and the largest speed."""
    v0 = -(_get(w, S_U + 2, lane) - _get(w, S_FRIC + 2, lane) + _get(w, S_DIST + 2, lane))
    v3 = max(abs(_get(w, S_X + 3, lane)), abs(_get(w, S_X + 4, lane)))
    v4 = 0.0
    for i in range(5, 10):
        v4 = max(v4, abs(_get(w, S_X + i, lane)))
    return v0, _get(w, S_X + 2, lane), _get(w, S_X + 1, lane), v3, v4


@kernel(force_inline=True)
def _events(
    w: np.ndarray,
    lane: int,
    t: float,
    ev_def: np.ndarray,
    ev_out: np.ndarray,
    dev: LaneDevices,
    mode: LaneMode,
) -> int:
    """:func:`jibsway.engine.checks.check_events` at the start of a step, in one lane: the
    lane's state, stage-0 input, friction and loads gathered into ``dev``'s scratch, so
    that every action (``buffer`` too: recorded, the run goes on; the rope's buffer in
    the slack-rope tension) is the scalar engine's.  With drive trains (``mode.driven``)
    the hoist's input is its pull at the rope, ``S_SEEN`` (:func:`_seen_lanes`); with a
    plant of states of its own (``mode.plant``) the whole state, which the hook plant's
    swing limit reads."""
    driven = mode.driven
    x = dev.x
    if mode.plant != PLANT_RIGID:
        x = dev.xe
    u = dev.u
    fric = dev.fric
    dist = dev.dist
    for i in range(x.shape[0]):
        x[i] = _get(w, S_X + i, lane)
    for i in range(3):
        u[i] = _get(w, S_U + i, lane)
        fric[i] = _get(w, S_FRIC + i, lane)
    if driven:
        u[2] = _get(w, S_SEEN, lane)
    for i in range(5):
        dist[0, i] = _get(w, S_DIST + i, lane)
    return check_events(t, x, u, fric, dist, ev_def, ev_out, mode.plant)


@kernel(force_inline=True)
def _same_reference(
    rmoves: np.ndarray, rcount: np.ndarray, rstart: np.ndarray, a: int, b: int
) -> bool:
    """Whether runs ``a`` and ``b`` have the same reference tables."""
    for i in range(3):
        if rcount[a, i] != rcount[b, i] or rstart[a, i] != rstart[b, i]:
            return False
        for j in range(rmoves.shape[2]):
            for c in range(rmoves.shape[3]):  # every column: a speed reference's knots too
                if rmoves[a, i, j, c] != rmoves[b, i, j, c]:
                    return False
    return True


@kernel(force_inline=True)
def _outside(w: np.ndarray, lane: int, e: int, v: float) -> bool:
    """Whether event ``e`` is on and ``v`` not inside its bounds (NaN: outside, so that
    :func:`_events` decides)."""
    row = S_EVD + N_EVD * e
    on = _get(w, row + COL_ACTION, lane) != 0.0
    inside = (v >= _get(w, row + COL_LOW, lane)) & (v <= _get(w, row + COL_HIGH, lane))
    return on & (not inside)


@kernel
def _event_flags(w: np.ndarray, nl: int) -> None:
    """``S_HIT``: whether :func:`_events` may record anything this step, for all lanes at
    once (its five quantities and bounds, branch-free).  A superset of the lanes it would
    record, so that only those lanes pay for the scalar check."""
    for lane in range(nl):
        v0, v1, v2, v3, v4 = _event_values(w, lane)
        hit = _outside(w, lane, 0, v0) | _outside(w, lane, 1, v1)
        hit = hit | _outside(w, lane, 2, v2) | _outside(w, lane, 3, v3)
        hit = hit | _outside(w, lane, 4, v4)
        _put(w, S_HIT, lane, 1.0 if hit else 0.0)


@kernel
def _advance(w: np.ndarray, nl: int, theta2_max: float) -> None:
    """The checks of the new state for all lanes at once: ``S_FAIL`` for a live lane whose
    state is not finite (``S_ACC`` from :func:`_update`), whose mass matrix was singular,
    or past the rope or swing limit; every other live lane takes the new state (a select
    per slot, no branch).  One loop over the lanes, the slots inside it: LLVM vectorizes
    it across the lanes and keeps each lane's verdict in a register (measured: the two
    kernels take 140 ns a step for a block, 245 ns with the finite sum and the selects in
    loops of their own)."""
    for lane in range(nl):
        finite = _get(w, S_ACC, lane) == 0.0
        ok = (_get(w, S_OK, lane) != 0.0) & (_get(w, S_XN + 2, lane) > 0.0)
        ok = ok & (abs(_get(w, S_XN + 4, lane)) < theta2_max) & finite
        live = _get(w, S_LIVE, lane) != 0.0
        new = live & ok
        _put(w, S_FAIL, lane, 1.0 if live & (not ok) else 0.0)
        _put(w, S_ACC, lane, 1.0 if new else 0.0)  # reused: the lane advances
        for i in range(NX):
            _keep(w, S_X + i, lane, _get(w, S_XN + i, lane), new)


@kernel
def reference_table(
    n: int,
    dt: float,
    rmoves: np.ndarray,
    rcount: np.ndarray,
    rstart: np.ndarray,
    buf9: np.ndarray,
    out: np.ndarray,
) -> None:
    """The reference of a block whose lanes share it, at every time :func:`run_lanes`
    asks for: row ``2 k`` at ``t = k dt``, row ``2 k + 1`` at ``t + dt/2`` (``out`` has
    ``2 n + 1`` rows of 9).  The same calls of the same kernel as per step, done once for
    every block of a group."""
    for k in range(n + 1):
        t = 0.0 + k * dt
        reference_eval(t, rmoves, rcount, rstart, buf9)
        for i in range(9):
            out[2 * k, i] = buf9[i]
        if k < n:
            reference_eval(t + 0.5 * dt, rmoves, rcount, rstart, buf9)
            for i in range(9):
                out[2 * k + 1, i] = buf9[i]


@kernel
def _wind_values(
    w: np.ndarray, times: tuple[float, float, float], nr: int, runs: np.ndarray, dev: LaneDevices
) -> None:
    """``S_WIND``: each lane's wind force magnitude and air velocity at the step's first
    ``nr`` times ``times`` (``t``, ``t + dt/2``, ``t + dt``), by the scalar kernels
    (:func:`jibsway.model.disturbance.disturbance_eval`,
    :func:`jibsway.model.turbulence.wind_velocity`), once per distinct run of the block
    (``dev.src``): a lane whose tables another lane has copies its values."""
    buf = dev.y
    force = dev.wparts.shape[1] > 0
    for rr in range(nr):
        tr = times[rr]
        for lane in range(LANES):
            r = runs[lane]
            first = dev.src[lane, 1]
            if force and first == lane:
                disturbance_eval(tr, dev.wparts[r], dev.wcomps[r], buf, rr == 2)
                _put(w, S_WIND + 4 * rr, lane, buf[0])
            elif force:
                _put(w, S_WIND + 4 * rr, lane, _get(w, S_WIND + 4 * rr, first))
            first = dev.src[lane, 2]
            if first != lane:
                for i in range(1, 4):
                    _put(w, S_WIND + 4 * rr + i, lane, _get(w, S_WIND + 4 * rr + i, first))
            elif int(dev.wtab[r, 0, 1]) != 0:
                wind_velocity(tr, dev.wtab[r], rr == 2, buf)
                for i in range(3):
                    _put(w, S_WIND + 4 * rr + 1 + i, lane, buf[i])


@kernel
def disturbance_table(
    n: int, dt: float, dparts: np.ndarray, dcomp: np.ndarray, buf5: np.ndarray, out: np.ndarray
) -> None:
    """The disturbance of a group whose runs share it, at every time :func:`run_lanes` asks
    for: row ``3 k + r`` at ``t = k dt`` (``r = 0``), ``t + dt/2`` and the left limit at
    ``t + dt`` (``out`` has ``3 n + 1`` rows of 5).  The same calls of the same kernel as
    per step, done once for the group rather than per lane and step (a noise part sums
    tens of sines)."""
    for k in range(n + 1):
        t = 0.0 + k * dt
        t_next = 0.0 + (k + 1) * dt
        for rr in range(3 if k < n else 1):
            tr = t if rr == 0 else (t + 0.5 * dt if rr == 1 else t_next)
            disturbance_eval(tr, dparts, dcomp, buf5, rr == 2)
            for i in range(5):
                out[3 * k + rr, i] = buf5[i]


class LaneInputs(NamedTuple):
    """The stacked inputs of a group (leading axis: the run)."""

    x0: np.ndarray
    z0: np.ndarray
    p: np.ndarray
    fr: np.ndarray
    lim: np.ndarray  # saturation limits (runs, 3)
    cp: np.ndarray
    dparts: np.ndarray
    dcomp: np.ndarray
    rmoves: np.ndarray
    rcount: np.ndarray
    rstart: np.ndarray
    ev_def: np.ndarray
    rtab: np.ndarray  # the shared reference (reference_table), or (0, 9): per lane
    dtab: np.ndarray  # the shared disturbance (disturbance_table), or (0, 5): per lane


class LaneBuffers(NamedTuple):
    """What :func:`run_lanes` works in and writes: the lane workspace ``w``, each lane's
    samples, scratch, the per-run outcome records and the metrics accumulated as the
    lanes run."""

    w: np.ndarray  # N_SLOTS * LANES
    out_x: np.ndarray  # (LANES, n + 1, 10) when the states are logged, else (LANES, 1, 10)
    out_u: np.ndarray  # (LANES, n + 1, 3): the applied inputs (t_c needs the whole series)
    buf9: np.ndarray
    buf5: np.ndarray
    status_out: np.ndarray
    last_out: np.ndarray
    fail_out: np.ndarray
    ev_rec: np.ndarray
    met: LaneMetrics
    out_p: np.ndarray  # (LANES, n + 1 when the states are logged, else 1, np): the plant's


@kernel(force_inline=True)
def _fresh_matrix_scratch(cm: np.ndarray) -> None:
    """``cm`` (3, 5, 5) as :func:`jibsway.model.kernels.matrix_scratch` makes it: the two
    matrices zero, the shared table NaN (so that no value is taken from it before it is
    written)."""
    for k in range(3):
        v = math.nan if k == SHARED else 0.0
        for i in range(5):
            for j in range(5):
                cm[k, i, j] = v


def _make_entry(ctl: int, lean_form: bool = False, plant: int = PLANT_RIGID) -> Any:
    """The entry kernel of :func:`run_lanes` for the form ``ctl`` (and ``lean_form`` and
    ``plant``, as :func:`_make_stages`): the form is a constant of its closure, so numba
    prunes the other forms' calls before typing, and a run compiles only the stage kernel
    (and, for the generic path, the per-lane controller, sensor and wind kernels) that it
    uses, at the first call of its own entry."""
    pd_form = ctl == CTL_PD
    rasmc_form = ctl == CTL_RASMC
    generic = ctl == CTL_GENERIC
    elastic_form = plant == PLANT_ELASTIC
    plant_form = plant != PLANT_RIGID

    @kernel
    def run_lanes(
        n: int,
        dt: float,
        theta2_max: float,
        mode: LaneMode,
        runs: np.ndarray,
        inp: LaneInputs,
        dev: LaneDevices,
        buf: LaneBuffers,
    ) -> None:
        """:func:`run_lanes` for one form of stage (``mode.ctl`` is this kernel's)."""
        x0, z0, p, fr, lim, cp, dparts, dcomp, rmoves, rcount, rstart, ev_def, rtab, dtab = inp
        w, out_x, out_u, buf9, buf5, status_out, last_out, fail_out, ev_rec, met, out_p = buf
        keep_x = out_x.shape[1] > n  # the states are logged (asked, or a delayed sensor)
        nz = z0.shape[1]
        npl = mode.np  # the plant's own states, at S_X + 10 + nz
        nx = 10 + nz + npl
        # LANES, read from an array so that LLVM does not know it: with a known count it
        # inlines the stages here and unrolls their lane loops into scalar code (4x slower)
        nl = runs.shape[0]
        # stage 0, a number numba does not type as a literal: a call with the literal 0
        # compiles the stage kernel a second time, for that one stage
        s0 = nl - nl
        shared_tab = rtab.shape[0] > 0
        shared_dist = dtab.shape[0] > 0
        disturbed = dparts.shape[1] > 0 and not shared_dist  # else the slots stay 0, or the table
        nq = dev.noise_rows.shape[0] if disturbed else 0  # noise parts summed across lanes
        nc = dcomp.shape[1] if nq > 0 else 0  # their components
        npart = dparts.shape[1]
        # the vector pre-check knows the rope's swing, not a sling's: every hook lane checks
        precheck = ev_def.shape[1] == N_EVENTS and plant != PLANT_HOOK
        sampled = mode.sampled
        src = dev.src
        for i in range(w.shape[0]):
            w[i] = 0.0
        if generic:  # as make_data leaves a run: io zero, the carry's t_prev -inf, cm fresh
            for lane in range(LANES):
                for i in range(dev.io.shape[1]):
                    dev.io[lane, i] = 0.0
                    _put(dev.iol, i, lane, 0.0)
                for i in range(dev.carry.shape[1]):
                    dev.carry[lane, i] = 0.0
                dev.carry[lane, C_TPREV] = -math.inf
                _fresh_matrix_scratch(dev.cm[lane])
                for i in range(75):
                    _put(dev.cml, i, lane, dev.cm[lane, i // 25, (i // 5) % 5, i % 5])
                for i in range(cp.shape[1]):
                    _put(dev.cpl, i, lane, cp[runs[lane], i])
        if plant_form:  # each lane's workspace as make_data leaves a run's
            for lane in range(LANES):
                _fresh_matrix_scratch(dev.ws.cm[lane])
                for i in range(dev.ws.plant_scratch.shape[1]):
                    dev.ws.plant_scratch[lane, i] = 0.0
                for i in range(5):
                    dev.ws.qdd[lane, i] = 0.0
        for lane in range(LANES):
            r = runs[lane]
            for i in range(4):
                _put(w, S_P + i, lane, p[r, i])
            for i in range(15):
                _put(w, S_FR + i, lane, fr[r, i])
            for i in range(3):
                _put(w, S_LIM + i, lane, lim[r, i])
            for i in range(0 if generic else cp.shape[1]):
                _put(w, S_CP + i, lane, cp[r, i])
            for i in range(10):
                _put(w, S_X + i, lane, x0[r, i])
                out_x[lane, 0, i] = x0[r, i]
            for c in range(nc):
                _put(dev.amp, c, lane, dcomp[r, c, 0])
                _put(dev.omega, c, lane, dcomp[r, c, 1])
                _put(dev.phi, c, lane, dcomp[r, c, 2])
            for i in range(nz):
                _put(w, S_X + 10 + i, lane, z0[r, i])
            if plant_form:
                for i in range(npl):
                    _put(w, S_X + 10 + nz + i, lane, dev.model.plant_init[r, i])
                    out_p[lane, 0, i] = dev.model.plant_init[r, i]
            _put(w, S_OK, lane, 1.0)
            for i in range(3):
                _put(w, S_INERTIA + i, lane, dev.act[r, i, A_INERTIA])
            if precheck:
                for e in range(N_EVENTS):
                    for j in range(N_EVD):
                        _put(w, S_EVD + N_EVD * e + j, lane, ev_def[r, e, j])
            pad = lane > 0 and runs[lane - 1] == r
            _put(w, S_LIVE, lane, 0.0 if pad else 1.0)
            _put(w, S_HIT, lane, 1.0)  # every lane checked until _event_flags says otherwise
        shared_ref = True
        for lane in range(1, LANES):
            a = runs[0]
            b = runs[lane]
            shared_ref = shared_ref and _same_reference(rmoves, rcount, rstart, a, b)
        active = LANES
        for lane in range(LANES):
            r = runs[lane]
            status_out[r] = -1  # running
            for e in range(ev_rec.shape[1]):
                for j in range(3):
                    ev_rec[r, e, j] = 0.0
            for j in range(3):
                fail_out[r, j] = 0.0
            if _get(w, S_LIVE, lane) == 0.0:
                active -= 1
        for k in range(n + 1):
            t = 0.0 + k * dt
            t_next = 0.0 + (k + 1) * dt
            final = k == n  # only the last sample's input and limits (log_final)
            nr = 1 if final else 3
            if shared_tab:
                for rr in range(nr):
                    for i in range(9):
                        v = rtab[2 * k + rr, i]
                        for lane in range(nl):
                            _put(w, S_REF + 9 * rr + i, lane, v)
            for rr in range(0 if shared_tab else nr):
                tr = t if rr == 0 else (t + 0.5 * dt if rr == 1 else t_next)
                for lane in range(LANES):
                    r = runs[lane]
                    if lane == 0 or not shared_ref:
                        if rr == 0 and k > 0:
                            for i in range(9):
                                buf9[i] = _get(w, S_REF + 18 + i, lane)
                        else:
                            reference_eval(tr, rmoves[r], rcount[r], rstart[r], buf9)
                    for i in range(9):
                        _put(w, S_REF + 9 * rr + i, lane, buf9[i])
            if shared_dist:
                for rr in range(nr):
                    for i in range(5):
                        v = dtab[3 * k + rr, i]
                        for lane in range(nl):
                            _put(w, S_DIST + 5 * rr + i, lane, v)
            for rr in range(nr if disturbed else 0):
                tr = t if rr == 0 else (t + 0.5 * dt if rr == 1 else t_next)
                # each noise part's sum of tens of sines, across lanes; a step starts where
                # the last one ended (the same time, so the same sums)
                node = 2 if (rr == 0 and k > 0) else rr
                for q in range(nq if node == rr else 0):
                    slot = node * npart + dev.noise_rows[q, 0]
                    for lane in range(nl):
                        _put(dev.sums, slot, lane, 0.0)
                    c0 = dev.noise_rows[q, 1]
                    for c in range(c0, c0 + dev.noise_rows[q, 2]):
                        for lane in range(nl):
                            arg = _get(dev.omega, c, lane) * tr + _get(dev.phi, c, lane)
                            v = _get(dev.sums, slot, lane) + _get(dev.amp, c, lane) * _sn(arg)
                            _put(dev.sums, slot, lane, v)
                for lane in range(LANES):
                    first = src[lane, 0]  # a lane whose disturbance another has: a copy
                    if first == lane:
                        r = runs[lane]
                        sums = dev.sums3[node, :, lane : lane + 1]
                        disturbance_sum(tr, dparts[r], dcomp[r], sums, nq > 0, buf5, rr == 2)
                        for i in range(5):
                            _put(w, S_DIST + 5 * rr + i, lane, buf5[i])
                    else:
                        for i in range(5):
                            _put(w, S_DIST + 5 * rr + i, lane, _get(w, S_DIST + 5 * rr + i, first))
            if generic:  # the SIMD forms are continuous, with no sensor effect and no wind
                if mode.windy:
                    _wind_values(w, (t, t + 0.5 * dt, t_next), nr, runs, dev)
                if (mode.sensed and not sampled) or (sampled and k % mode.control_every == 0):
                    _measure_lanes(k, w, runs, out_x, dev)
                if sampled and k % mode.control_every == 0:
                    _control_lanes(w, s0 - 1, t, t, mode, runs, cp, dev)  # -1: a sample
            stage0 = (0.0, t, t)
            if pd_form and lean_form:
                _stages_pd_lean(w, nl, s0, stage0, mode, runs, cp, dev)
            elif pd_form:
                _stages_pd(w, nl, s0, stage0, mode, runs, cp, dev)
            elif rasmc_form and lean_form:
                _stages_rasmc_lean(w, nl, s0, stage0, mode, runs, cp, dev)
            elif rasmc_form:
                _stages_rasmc(w, nl, s0, stage0, mode, runs, cp, dev)
            else:
                _stages_generic(w, nl, s0, stage0, mode, runs, cp, dev)
            if precheck and not mode.driven:  # a hoist train's pull: every lane checks
                _event_flags(w, nl)
            _accumulate(w, met, nl, k, dt)  # sample k of every live lane, for its metrics
            for lane in range(LANES):
                if _get(w, S_LIVE, lane) == 0.0:
                    continue  # finished, or a padding copy of the previous lane
                r = runs[lane]
                for i in range(3):
                    out_u[lane, k, i] = _get(w, S_U + i, lane)
                hit = -1
                if _get(w, S_HIT, lane) != 0.0:
                    hit = _events(w, lane, t, ev_def[r], ev_rec[r], dev, mode)
                if final:
                    st = STATUS_OK
                    if hit >= 0:
                        st = STATUS_EVENT
                        fail_out[r, 0] = k * dt
                        fail_out[r, 1] = float(hit)
                        fail_out[r, 2] = ev_rec[r, hit, 1]
                    status_out[r] = st
                    last_out[r] = k
                elif hit >= 0:
                    fail_out[r, 0] = t
                    fail_out[r, 1] = float(hit)
                    fail_out[r, 2] = ev_rec[r, hit, 1]
                    # log_final checks again
                    _events(w, lane, t, ev_def[r], ev_rec[r], dev, mode)
                    if mode.driven:
                        _final_drive(w, lane, r, k, mode, dev, out_u)
                    status_out[r] = STATUS_EVENT
                    last_out[r] = k
                    _put(w, S_LIVE, lane, 0.0)
                    active -= 1
            if final or active == 0:
                break
            half = 0.5 * dt
            for s in range(1, 4):
                times = (dt, t_next, t) if s == 3 else (half, t + half, t)
                if pd_form and lean_form:
                    _stages_pd_lean(w, nl, s, times, mode, runs, cp, dev)
                elif pd_form:
                    _stages_pd(w, nl, s, times, mode, runs, cp, dev)
                elif rasmc_form and lean_form:
                    _stages_rasmc_lean(w, nl, s, times, mode, runs, cp, dev)
                elif rasmc_form:
                    _stages_rasmc(w, nl, s, times, mode, runs, cp, dev)
                else:
                    _stages_generic(w, nl, s, times, mode, runs, cp, dev)
            _update(w, nl, dt / 6.0)
            if elastic_form:  # the plant's own range (the hook's is in its kernel's ok)
                _plant_checks(w, t_next, theta2_max, mode, runs, dev)
            _advance(w, nl, theta2_max)
            for lane in range(LANES):
                if elastic_form and _get(w, S_PFAIL, lane) != 0.0:  # out of the plant's range
                    r = runs[lane]
                    status_out[r] = int(_get(w, S_PFAIL, lane))
                    _put(w, S_PFAIL, lane, 0.0)
                    for j in range(3):
                        fail_out[r, j] = dev.pf[lane, j]
                    _events(w, lane, t, ev_def[r], ev_rec[r], dev, mode)  # log_final
                    last_out[r] = k
                    active -= 1
                    continue
                if _get(w, S_LIVE, lane) == 0.0:
                    continue
                r = runs[lane]
                if _get(w, S_FAIL, lane) != 0.0:  # the scalar kernel's checks, in its order
                    st = STATUS_OK
                    for i in range(nx):
                        v = _get(w, S_XN + i, lane)
                        if not math.isfinite(v):
                            st = STATUS_NONFINITE
                            fail_out[r, 1] = float(i)
                            fail_out[r, 2] = v
                            break
                    x2 = _get(w, S_XN + 2, lane)
                    x4 = _get(w, S_XN + 4, lane)
                    if st == STATUS_OK and _get(w, S_OK, lane) == 0.0:
                        st = STATUS_SINGULAR
                        fail_out[r, 1] = 4.0
                        fail_out[r, 2] = x4
                    if st == STATUS_OK and not x2 > 0.0:
                        st = STATUS_ROPE
                        fail_out[r, 1] = 2.0
                        fail_out[r, 2] = x2
                    if st == STATUS_OK and not abs(x4) < theta2_max:
                        st = STATUS_SWING
                        fail_out[r, 1] = 4.0
                        fail_out[r, 2] = x4
                    fail_out[r, 0] = t_next
                    # log_final at the last sample
                    _events(w, lane, t, ev_def[r], ev_rec[r], dev, mode)
                    if mode.driven:
                        _final_drive(w, lane, r, k, mode, dev, out_u)
                    status_out[r] = st
                    last_out[r] = k
                    _put(w, S_LIVE, lane, 0.0)
                    active -= 1
                    continue  # frozen: its state stays the last valid one (_advance kept it)
                if keep_x:
                    for i in range(10):
                        out_x[lane, k + 1, i] = _get(w, S_X + i, lane)
                    for i in range(npl if plant_form else 0):
                        out_p[lane, k + 1, i] = _get(w, S_X + 10 + nz + i, lane)
            if active == 0:
                break

    return run_lanes


_ENTRIES: dict[tuple[int, bool, int], Any] = {
    (ctl, lean, -1): _make_entry(ctl, lean) for ctl in (CTL_PD, CTL_RASMC) for lean in (False, True)
}
"""The entry kernels by ``(ctl, lean, kind)``: the SIMD forms' under kind -1; the generic
path's, one per controller kind, are made at a kind's first run (:func:`_generic_entry`)."""
_generic_template = _make_entry(CTL_GENERIC)  # rebound per kind by _generic_entry
_generic_templates = {
    PLANT_RIGID: (_generic_template, _stages_generic),
    **{
        plant: (_make_entry(CTL_GENERIC, plant=plant), stages)
        for plant, stages in _stages_generic_plants.items()
    },
}
"""The generic path's entry and stage templates by plant (:mod:`jibsway.model.plants`)."""


def _rebound(fn: Any, tag: str, **names: Any) -> Any:
    """A copy of kernel ``fn`` whose globals ``names`` are replaced (the callee it compiles
    against), under a name of its own (``tag``): numba keys its on-disk cache by the name,
    the code and the closure, not the globals, so each copy has its own cache entry."""
    py = fn.py_func
    glob = {**py.__globals__, **names}
    copy = types.FunctionType(py.__code__, glob, py.__name__, py.__defaults__, py.__closure__)
    copy.__qualname__ = f"{py.__qualname__}__{tag}"
    copy.__module__ = py.__module__
    copy.__doc__ = py.__doc__
    return kernel(copy)


def _generic_entry(kind: int, plant: int = PLANT_RIGID) -> Any:
    """The generic path's entry kernel for controller ``kind`` on ``plant``: its stages
    call the kind's lane form, generated from
    :func:`jibsway.controllers.dispatch.controller_eval` with the kind written in
    (:func:`jibsway.engine.lanegen.lane_kernel`), so a run compiles the kernel of its own
    kind (and plant) only, and a new kind needs no line here."""
    key = (CTL_GENERIC, False, kind + 1000 * plant)
    if key not in _ENTRIES:
        tag = f"kind{kind}" if plant == PLANT_RIGID else f"kind{kind}_plant{plant}"
        entry_template, stages_template = _generic_templates[plant]
        base = kind - kinds.RESIDUAL_OFFSET if kind >= kinds.RESIDUAL_OFFSET else kind
        if base in LANE_BY_LANE:
            control = _rebound(_control_lanes_scalar, tag)
        else:
            ctl = lane_kernel(controller_eval, CONTROLLER_SHAPES, {"kind": kind}, LANES)
            control = _rebound(_control_lanes, tag, _gen_controller=ctl)
        stages = _rebound(stages_template, tag, _control_lanes=control)
        _ENTRIES[key] = _rebound(
            entry_template, tag, _control_lanes=control, _stages_generic=stages
        )
    return _ENTRIES[key]


_USER_ENTRIES: dict[tuple[int, int], tuple[Any, Any]] = {}
"""The entry kernels of users' functions, by ``id`` of the function (with the function, so
that an id reused by a later function is not taken for it)."""
_USER_LOCK = threading.Lock()  # a campaign's threads meet a new function at once: one entry


def _user_entry(fn: Any, plant: int = PLANT_RIGID) -> Any:
    """The generic path's entry kernel for the user's ``@njit`` function ``fn`` (kind
    ``numba``) on ``plant``: the lane-by-lane form (:func:`_control_lanes_scalar`) with its dispatch
    rebound to the one :mod:`jibsway.engine.userloop` compiles into the single loop
    (:func:`~jibsway.engine.userloop.user_kernels`: the function, bounds-checked, called
    once per sample), each copy cached on disk under its kernel's name and the function's
    tag.  The function is sampled every ``control_dt``, as on the single path (the router
    gives its runs sampled options)."""
    with _USER_LOCK:
        hit = _USER_ENTRIES.get((id(fn), plant))
        if hit is not None and hit[0] is fn:
            return hit[1]
        user = user_kernels(fn)
        tag = user.tag if plant == PLANT_RIGID else f"{user.tag}_plant{plant}"
        entry_template, stages_template = _generic_templates[plant]
        control = _rebound(_control_lanes_scalar, tag, controller_eval=user.dispatch)
        stages = _rebound(stages_template, tag, _control_lanes=control)
        entry = _rebound(entry_template, tag, _control_lanes=control, _stages_generic=stages)
        _USER_ENTRIES[(id(fn), plant)] = (fn, entry)
        return entry


CONTROLLER_SHAPES = (None, (None,), (None,), (3, 5, 5))
"""One lane's shapes of :func:`~jibsway.controllers.dispatch.controller_eval`'s arguments
``(kind, cp, io, cm)``: the kind a scalar (written in), ``cm`` the matrix scratch."""


def run_lanes(
    n: int,
    dt: float,
    theta2_max: float,
    mode: LaneMode,
    runs: np.ndarray,
    inp: LaneInputs,
    dev: LaneDevices,
    buf: LaneBuffers,
    user: Any = None,
) -> None:
    """Simulate the runs ``runs`` (indices into the stacked inputs, ``LANES`` of them; a
    repeated index pads a short block) together, and record each one's outcome.

    Per run ``r``: ``status_out[r]``, ``last_out[r]``, ``fail_out[r]`` (``[t, quantity,
    value]``) and ``ev_rec[r]``, as :func:`jibsway.engine.batch.run_batch` records them.
    ``w`` has :data:`N_SLOTS` ``* LANES`` floats; ``out_u`` (LANES, n + 1, 3) receives each
    lane's applied input up to its last sample, and ``out_x`` its state when it has the
    rows for it (LANES, n + 1, 10; else one row, the initial state: no trajectory is kept).
    ``buf.met`` accumulates what the metrics need of the states, sample by sample
    (:func:`metrics_start` before, :func:`metrics_finish` after).
    ``mode`` says what runs (the SIMD controllers or the generic path); ``dev`` holds
    what the generic path keeps per lane and per run (its per-lane parts are reset here).

    What every lane does each step (references from the shared table, the limit checks,
    the checks of the new state) is done for all lanes at once; a lane pays for the scalar
    code only on the step where a limit may be crossed or its run ends.

    Runs the entry kernel of the group's form (``mode.ctl``, and for the SIMD forms
    ``mode.lean``), compiled at its first call; with ``user``, the user's ``@njit``
    function of kind ``numba`` (the generic path), that function's entry
    (:func:`_user_entry`), from which the function's exceptions propagate.
    """
    if user is not None:
        _user_entry(user, mode.plant)(n, dt, theta2_max, mode, runs, inp, dev, buf)
    elif mode.ctl == CTL_GENERIC:
        _generic_entry(mode.kind, mode.plant)(n, dt, theta2_max, mode, runs, inp, dev, buf)
    else:
        _ENTRIES[(mode.ctl, mode.lean, -1)](n, dt, theta2_max, mode, runs, inp, dev, buf)


def workspace_bytes(n: int, dt: float | None = None, sensed: bool = True) -> int:
    """Memory of :func:`workspace`, the shared reference and disturbance tables and a
    block's sensor noise for runs of ``n`` steps of ``dt`` (None: the metrics' tail counted
    as long as the run): a thread of the lane engine holds ``LANES`` input series, and with
    a sensor that adds anything (``sensed``; the default counts it) ``LANES`` noise tables
    and state trajectories (a delayed sensor reads the logged states)."""
    table = min((2 * n + 1) * 9 * 8, TABLE_BYTES) + min((3 * n + 1) * 5 * 8, TABLE_BYTES)
    per_sample = 3 + (20 if sensed else 0)  # inputs; noise and states (or the tail, smaller)
    tail = 0 if sensed else (tail_rows(n, dt) if dt is not None else n + 1)
    slots = N_SLOTS + N_METRIC_SLOTS + tail * TAIL
    return (slots * LANES + LANES * (n + 1) * per_sample) * 8 + table


def workspace(n: int, dt: float, keep_x: bool = False, n_p: int = 0) -> tuple[Any, ...]:
    """Buffers of :func:`run_lanes` for runs of ``n`` steps of ``dt``: ``(w, out_x, out_u,
    buf9, buf5, met, out_p)``; ``out_x`` holds the states only with ``keep_x`` (the metrics
    then read their tail from it, and the tail ring has one row), and ``out_p`` the
    plant's ``n_p`` own states likewise."""
    tail = 1 if keep_x else tail_rows(n, dt)
    rows = n + 1 if keep_x else 1
    return (
        np.zeros(N_SLOTS * LANES),
        np.zeros((LANES, rows, 10)),
        np.zeros((LANES, n + 1, 3)),
        np.zeros(9),
        np.zeros(5),
        LaneMetrics(np.zeros(N_METRIC_SLOTS * LANES), np.zeros(tail * TAIL * LANES)),
        np.zeros((LANES, rows, n_p)),
    )


def why_not(arrays: Any, sampled: bool) -> str:
    """Why the lanes cannot run a model, or ``""`` when they can.

    ``arrays`` is the run's :class:`~jibsway.engine.contract.CraneModel`, ``sampled``
    its mode (both modes run in lanes).  The method (RK4 only) is the router's to check;
    a ``numba`` kind's function is the caller's to pass (:func:`run_group`'s ``user``).
    """
    del sampled  # both modes: the generic path samples as run_rk4 does
    kind = int(arrays.ctrl_kind)
    base = kind - kinds.RESIDUAL_OFFSET if kind >= kinds.RESIDUAL_OFFSET else kind
    if base in kinds.HOST_KIND_IDS:
        return "host controller"
    plant = int(arrays.plant_model)
    if plant != PLANT_RIGID and _driven(arrays):
        name = "the elastic rope" if plant == PLANT_ELASTIC else "the hook and sling"
        return (
            f"a drive train on {name} (the single-run loop models the two together; the "
            "lanes' plant stage calls the plant's kernel without drives)"
        )
    nz = int(arrays.init_z.size)
    if nz > NZ_MAX:
        return f"{nz} controller states; the lanes hold at most {NZ_MAX}"
    return ""


def _sensed(a: Any) -> bool:
    """Whether a model's sensor adds noise, delay or quantization."""
    return (
        a.sensor_noise.shape[0] > 1
        or a.sensor_delay > 0
        or bool(np.any(np.asarray(a.sensor_quant) > 0.0))
    )


def _windy(a: Any) -> bool:
    """Whether a model has a wind force or drag (turbulent wind, or drag in still air)."""
    return a.wind_parts.shape[0] > 0 or bool(np.any(a.wind_table[1, :2] != 0.0))


def _driven(a: Any) -> bool:
    """Whether a model has a drive train on some axis."""
    return bool(np.any(np.asarray(a.drive_table)[:, A_MODE] != 0.0))


def _buffered(a: Any) -> bool:
    """Whether a model has an end-stop buffer (a trolley or rope limit set to ``buffer``)."""
    ev = np.asarray(a.event_table)
    return bool(
        ev[ROW_TROLLEY, COL_ACTION] == ACTION_BUFFER or ev[ROW_ROPE, COL_ACTION] == ACTION_BUFFER
    )


def _simd_controller(arrays: Sequence[Any]) -> int:
    """``CTL_PD`` or ``CTL_RASMC`` when every run of a group fits the controller written
    for the lane loop (continuous, no sensor effect, no rate limit, no wind; RASMC's
    published variant; no end-stop buffer nor drive train: such a group takes the generic
    path, whose per-lane steps add them), else ``CTL_GENERIC``."""
    kind = arrays[0].ctrl_kind
    if kind not in (KIND_PD, KIND_RASMC) or arrays[0].opt_sampled:
        return CTL_GENERIC
    if any(int(a.plant_model) != PLANT_RIGID for a in arrays):
        return CTL_GENERIC  # the SIMD stage is the rigid plant's
    for a in arrays:
        if kind == KIND_RASMC and (a.ctrl_params.size > NCP or a.ctrl_params[P_VARIANT] != 0.0):
            return CTL_GENERIC
        if a.init_z.size != (NZ_MAX if kind == KIND_RASMC else 0):
            return CTL_GENERIC
        if _sensed(a) or _windy(a) or bool(np.any(np.isfinite(a.drive_table[:, A_RATE]))):
            return CTL_GENERIC
        if _buffered(a) or _driven(a):
            return CTL_GENERIC
    return CTL_RASMC if kind == KIND_RASMC else CTL_PD


def _lean(arrays: Sequence[Any], rasmc: bool) -> bool:
    """Whether a group can skip what gives a known value: the Stribeck exp when no run has a
    peak (``fs == f1`` on every axis: the bracket is ``f1`` exactly), and RASMC's ``v_1``
    tanh when every run's ``friction_epsilon`` is the plant's epsilon on every axis (its
    argument is then the plant friction's, bit for bit)."""
    for a in arrays:
        if not np.array_equal(a.friction_params[9:12], a.friction_params[0:3]):
            return False
        if rasmc and not bool(np.all(a.friction_params[6:9] == a.ctrl_params[P_EPSF])):
            return False
    return True


TABLE_BYTES = 64 * 2**20
"""Largest shared reference table (:func:`reference_table`) a group builds; longer runs
evaluate the reference per step (an hour at 1 ms would take 0.5 GB)."""


def _shared_table(arrays: Sequence[Any], n: int, dt: float) -> np.ndarray:
    """The reference table of a group whose runs all have one reference, or (0, 9)."""
    first = arrays[0]
    same = all(
        np.array_equal(a.ref_moves, first.ref_moves)
        and np.array_equal(a.ref_count, first.ref_count)
        and np.array_equal(a.ref_start, first.ref_start)
        for a in arrays[1:]
    )
    if not same or (2 * n + 1) * 9 * 8 > TABLE_BYTES:
        return np.zeros((0, 9))
    out = np.zeros((2 * n + 1, 9))
    reference_table(n, dt, first.ref_moves, first.ref_count, first.ref_start, np.zeros(9), out)
    return out


def _shared_disturbance(arrays: Sequence[Any], n: int, dt: float) -> np.ndarray:
    """The disturbance table of a group whose runs all have one disturbance (with parts),
    or (0, 5)."""
    first = arrays[0]
    same = first.dist_parts.shape[0] > 0 and all(
        np.array_equal(a.dist_parts, first.dist_parts)
        and np.array_equal(a.dist_comps, first.dist_comps)
        for a in arrays[1:]
    )
    if not same or (3 * n + 1) * 5 * 8 > TABLE_BYTES:
        return np.zeros((0, 5))
    out = np.zeros((3 * n + 1, 5))
    disturbance_table(n, dt, first.dist_parts, first.dist_comps, np.zeros(5), out)
    return out


Finish = Callable[..., None]
"""Called as ``finish(run, last, x, u)`` once a run is done, with its state and applied
input samples ``0 .. last`` (views into buffers reused by the next block): a caller that
passes one asks for the trajectories, which the lanes then log.  A plant with states of
its own (:mod:`jibsway.model.plants`) adds their samples, ``finish(run, last, x, u, p)``
(``p``: samples, np), the single run's ``out_p``."""


RAISED = -1
"""The status of a run whose block the user's function (``numba``) made raise: the lanes
cannot tell which lane's call raised, nor stop one lane's run for it, so every run of that
block is left unrecorded, for the caller to run on the single path (which gives the
failing run its ``controller_failed``, and the others their numbers there)."""


class GroupOutcome(NamedTuple):
    """What :func:`run_group` records of each run (leading axis: the runs of the group)."""

    status: np.ndarray  # kernel status code (int64); RAISED: left to the single path
    last: np.ndarray  # last valid sample (int64)
    fail: np.ndarray  # the failure record [t, quantity, value] (runs, 3)
    ev_rec: np.ndarray  # limits crossed (runs, events, 3)
    metrics: np.ndarray  # METRIC_NAMES, angles in rad (runs, N_METRICS); NaN without goals


def _run_tables(ev_def: np.ndarray, arrays: Sequence[Any]) -> np.ndarray:
    """The events tables the lanes check (:func:`run_group`): ``ev_def``'s actions and
    bounds, each run's own buffer columns (stiffness, damping)."""
    table = np.array(ev_def, dtype=np.float64)
    for i, a in enumerate(arrays):
        own = np.asarray(a.event_table)
        table[i, :, COL_STIFFNESS:] = own[:, COL_STIFFNESS:]
    return np.ascontiguousarray(table)


def _sources(keys: Sequence[bytes], block: Sequence[int]) -> np.ndarray:
    """Per lane of ``block``, the first lane whose run has the same table ``keys[run]``."""
    first: dict[bytes, int] = {}
    return np.array([first.setdefault(keys[r], lane) for lane, r in enumerate(block)])


def _noise_rows(arrays: Sequence[Any]) -> np.ndarray:
    """``[row, first, count]`` (Q, 3) of each noise part of a group whose runs all have the
    same parts (DOF and kind) in the same rows and their noise components at the same rows of
    the components table (as draws of one scenario do, whatever their amplitudes, seeds and
    windows): the lanes then sum the noise across lanes (:func:`run_lanes`).  Else (0, 3),
    and each lane evaluates its own (:func:`jibsway.model.disturbance.disturbance_eval`)."""
    first = arrays[0].dist_parts
    rows = [j for j in range(first.shape[0]) if int(first[j, 1]) == D_NOISE]
    same = all(
        np.array_equal(a.dist_parts[:, :2], first[:, :2])
        and np.array_equal(a.dist_parts[rows, 4:6], first[rows, 4:6])
        for a in arrays[1:]
    )
    found = [(j, int(first[j, 4]), int(first[j, 5])) for j in rows] if same else []
    return np.array(found, dtype=np.int64).reshape(-1, 3)


def _devices(arrays: Sequence[Any], tables: np.ndarray) -> LaneDevices:
    """The generic path's per-run arrays of a group (``tables``: the events tables the
    lanes check, :func:`_run_tables`) and fresh per-lane ones (the noise and the copy
    sources are set per block by :func:`run_group`)."""

    def stack(name: str) -> np.ndarray:
        return np.ascontiguousarray(np.stack([getattr(a, name) for a in arrays]))

    first = arrays[0]
    nc = first.dist_comps.shape[0]
    npart = first.dist_parts.shape[0]
    sums = np.zeros(3 * npart * LANES)
    own = int(first.plant_model) != PLANT_RIGID  # a plant with states of its own
    return LaneDevices(
        io=np.zeros((LANES, max(int(first.ctrl_nio), 1))),
        iol=np.zeros(max(int(first.ctrl_nio), 1) * LANES),
        cpl=np.zeros(first.ctrl_params.size * LANES),
        cml=np.zeros(75 * LANES),
        cm=np.zeros((LANES, 3, 5, 5)),
        carry=np.zeros((LANES, C_SIG + N_DRIVE_CARRY)),
        noise=np.zeros((LANES, first.sensor_noise.shape[0], 10)),
        src=np.zeros((LANES, 3), dtype=np.int64),
        noise_rows=_noise_rows(arrays),
        amp=np.zeros(nc * LANES),
        omega=np.zeros(nc * LANES),
        phi=np.zeros(nc * LANES),
        sums=sums,
        sums3=sums.reshape(3, npart, LANES),
        act=stack("drive_table"),
        delay=np.array([a.sensor_delay for a in arrays], dtype=np.int64),
        quant=stack("sensor_quant"),
        wparts=stack("wind_parts"),
        wcomps=stack("wind_comps"),
        wdir=stack("wind_dir"),
        wtab=stack("wind_table"),
        ev=tables,
        x=np.zeros(10),
        y=np.zeros(10),
        u=np.zeros(3),
        q=np.zeros(5),
        qd=np.zeros(5),
        tau=np.zeros(5),
        J=np.zeros((3, 5)),
        fric=np.zeros(3),
        dist=np.zeros((1, 5)),
        model=_plant_models(arrays) if own else None,
        ws=_lane_workspaces(first) if own else None,
        xe=np.zeros(10 + first.init_z.size + int(first.plant_np)),
        pf=np.zeros((LANES, 3)),
    )


def _plant_models(arrays: Sequence[Any]) -> CraneModel:
    """The group's runs stacked (:func:`~jibsway.engine.contract.stack_models`), which the
    plant stage reads a run's model from (:func:`_make_plant_stage`); their sensor noise
    left out (the plant does not read it; the lanes hold a block's)."""
    return stack_models([a._replace(sensor_noise=np.zeros((1, 10))) for a in arrays])


def _lane_workspaces(first: Any) -> Workspace:
    """``LANES`` single-run workspaces (:func:`~jibsway.engine.contract.make_workspace`)
    stacked field by field, lane ``l``'s the rows ``[l]`` (:func:`_ws_row`)."""
    nz, npl = int(first.init_z.size), int(first.plant_np)
    one = make_workspace(nz, max(int(first.ctrl_nio), 1), npl, int(first.plant_model))
    return Workspace(*(np.ascontiguousarray(np.stack([f] * LANES)) for f in one))


HOIST_LOG = (
    "a hoist drive train's trajectory needs the hoist side's force on the rope (its "
    "rope_tension), which only the single-run loop logs: run it there"
)
"""Why :func:`run_group` refuses to hand out (``finish``) the trajectory of a run with a
hoist drive train: the lanes keep states and inputs, not the force the drum pulls with
after its train (:func:`jibsway.engine.rk4.hoist_side`), from which a trajectory's
``rope_tension`` is derived.  Their metrics and limits need no such log."""


def run_group(
    arrays: Sequence[Any],
    ev_def: np.ndarray,
    n: int,
    dt: float,
    theta2_max: float,
    finish: Finish | None = None,
    form: int | None = None,
    goals: np.ndarray | None = None,
    user: Any = None,
) -> GroupOutcome:
    """Simulate runs of one shape (each with :func:`why_not` empty; one kind, one mode) in
    blocks of ``LANES``.

    ``arrays[i]`` are run ``i``'s kernel arrays and ``ev_def[i]`` its limits table, whose
    actions and bounds the lanes check; the end stops' stiffness and damping come from
    ``arrays[i].event_table``, the single path's table (on the run's plant masses, where
    :meth:`~jibsway.engine.events.Limits.table` called without a plant has the paper's).  Returns
    the :class:`GroupOutcome`: ``status, last, fail, ev_rec`` as
    :func:`jibsway.engine.batch.run_batch` fills them, and with ``goals`` (runs, 7: each
    run's final reference ``[alpha, x, l]``, its starts and its end time [s]) the metrics
    of :func:`jibsway.engine.metrics_kernel.table2_metrics`, accumulated as the lanes run
    (equal to that kernel's on the trajectory, to the bit).  No trajectory is kept unless
    ``finish`` asks for it: it is handed each run's samples (refused, ValueError, for a
    group with a hoist drive train: :data:`HOIST_LOG`).  A group whose runs
    have no Stribeck peak (and, for RASMC, a ``friction_epsilon`` equal to the plant's on
    every axis) runs the lean stages (:func:`_lean`), with the same numbers.  ``form``
    (``CTL_GENERIC``) sends a group through the generic path whatever its law (for
    comparisons); by default a law with a SIMD form takes it.  ``user``: the runs'
    ``@njit`` function when their kind is ``numba`` (every run of a group has the same);
    a block in which it raises gets status :data:`RAISED` for each of its runs, and no
    ``finish`` call nor metrics.
    """
    count = len(arrays)
    if finish is not None and any(np.asarray(a.drive_table)[2, A_MODE] != 0.0 for a in arrays):
        raise ValueError(HOIST_LOG)

    def stack(name: str) -> np.ndarray:
        return np.ascontiguousarray(np.stack([getattr(a, name) for a in arrays]))

    first = arrays[0]
    kind = int(first.ctrl_kind)
    ncp = first.ctrl_params.size
    cp = np.zeros((count, ncp))
    for i, a in enumerate(arrays):
        cp[i] = a.ctrl_params
    ctl = _simd_controller(arrays) if form is None else form
    mode = LaneMode(
        ctl=ctl,
        lean=_lean(arrays, ctl == CTL_RASMC),
        kind=kind,
        sampled=bool(first.opt_sampled),
        control_every=int(first.opt_control_every),
        control_dt=float(first.opt_dt * first.opt_control_every),
        sensed=any(_sensed(a) for a in arrays),
        windy=ctl == CTL_GENERIC and any(_windy(a) for a in arrays),
        buffered=ctl == CTL_GENERIC and any(_buffered(a) for a in arrays),
        nz=int(first.init_z.size),
        driven=ctl == CTL_GENERIC and any(_driven(a) for a in arrays),
        dt=float(first.opt_dt),
        plant=int(first.plant_model),
        np=int(first.plant_np),
    )
    lim = np.ascontiguousarray(stack("drive_table")[:, :, 0])
    tables = _run_tables(ev_def, arrays)
    inputs = LaneInputs(
        stack("init_x"),
        stack("init_z").reshape(count, -1),
        stack("plant_params"),
        stack("friction_params"),
        lim,
        cp,
        stack("dist_parts"),
        stack("dist_comps"),
        stack("ref_moves"),
        stack("ref_count"),
        stack("ref_start"),
        tables,
        _shared_table(arrays, n, dt),
        _shared_disturbance(arrays, n, dt),
    )
    dev = _devices(arrays, tables)
    keys = [
        [a.dist_parts.tobytes() + a.dist_comps.tobytes() for a in arrays],
        [a.wind_parts.tobytes() + a.wind_comps.tobytes() for a in arrays],
        [a.wind_table.tobytes() for a in arrays],
    ]
    status = np.zeros(count, dtype=np.int64)
    last = np.zeros(count, dtype=np.int64)
    fail = np.zeros((count, 3))
    ev_rec = np.zeros((count, ev_def.shape[1], 3))
    metrics = np.full((count, N_METRICS), math.nan)
    delayed = any(int(a.sensor_delay) > 0 for a in arrays)  # the sensor reads the logged states
    w, out_x, out_u, buf9, buf5, met, out_p = workspace(
        n, dt, finish is not None or delayed, mode.np
    )
    for b in range(0, count, LANES):
        block = list(range(b, min(b + LANES, count)))
        block += [block[-1]] * (LANES - len(block))  # padding repeats the last run
        runs = np.array(block, dtype=np.int64)
        for j in range(3):
            dev.src[:, j] = _sources(keys[j], block)
        if mode.sensed:
            for lane, r in enumerate(block):
                dev.noise[lane] = arrays[r].sensor_noise
        buffers = LaneBuffers(w, out_x, out_u, buf9, buf5, status, last, fail, ev_rec, met, out_p)
        if goals is not None:
            metrics_start(met, runs, goals)
        real = min(LANES, count - b)
        try:
            run_lanes(n, dt, theta2_max, mode, runs, inputs, dev, buffers, user)
        except KeyboardInterrupt:
            raise
        except BaseException:  # the user's function raised (SystemExit included, as userloop)
            if user is None:
                raise
            status[block[:real]] = RAISED
            continue
        if goals is not None:
            metrics_finish(met, out_x, out_u, runs, real, last, dt, metrics)
        if finish is not None:
            for lane, r in enumerate(block[:real]):
                m = int(last[r]) + 1
                if mode.np:  # a plant with states of its own hands them too
                    finish(r, int(last[r]), out_x[lane, :m], out_u[lane, :m], out_p[lane, :m])
                else:
                    finish(r, int(last[r]), out_x[lane, :m], out_u[lane, :m])
    return GroupOutcome(status, last, fail, ev_rec, metrics)


def lane_key(model: Any, generic: bool = False) -> tuple[int, bool, bool, bool, bool, int]:
    """What of one covered run decides how the lanes run it, and so its last bits: its form
    (``CTL_PD`` or ``CTL_RASMC``, the law's SIMD form, or ``CTL_GENERIC``; the generic path
    whatever the law with ``generic``), whether its sensor adds anything, whether it has
    wind, whether it has an end-stop buffer, whether it has a drive train and its plant
    (:mod:`jibsway.model.plants`: a block's lanes run one plant's stage).  It depends
    on the run alone; the batch plan groups runs by it
    (:func:`jibsway.engine.plan.route_batch`), so a run's numbers never depend on its
    batch-mates."""
    form = CTL_GENERIC if generic else _simd_controller([model])
    plant = int(model.plant_model)
    return form, _sensed(model), _windy(model), _buffered(model), _driven(model), plant


# ---------------------------------------------------------------------------------------
# the metrics in the loop: what table2_metrics needs of the states, sample by sample

METRIC_SLOTS = Layout(
    "lanes.metrics",
    ("target", 3, "the final reference of alpha, x, l (SI)"),
    ("band", 3, "their 2 % settling bands (metrics_kernel.band_of)"),
    ("direction", 3, "the sign of each move, 1 for none"),
    ("ref_end", 1, "the reference's end time [s]"),
    ("outside", 3, "the last sample outside each band (t_r), -1 for none yet"),
    ("over", 3, "the largest excursion past each target along its move, from 0"),
    ("big", 2, "the largest |theta1|, |theta2| [rad], from 0"),
    ("late", 2, "the largest of them from ref_end on, -inf for none yet"),
)
"""The slots (each ``LANES`` floats, ``mw[slot * LANES + lane]``) of a block's running
metrics: all that the metrics need of the state trajectory but its last ``HOLD`` seconds
(the ring ``LaneMetrics.tail``).  The inputs are logged whole: ``t_c``'s band and final
value are known only at the end, and the record staircases that would stand in for them
(:mod:`jibsway.analysis.streaming`) hold most samples of a smooth input that decays to its
final value (8,000 to 12,500 of fig2's 15,001 per input), more than the series itself."""
M_TARGET = METRIC_SLOTS["target"]
M_BAND = METRIC_SLOTS["band"]
M_DIR = METRIC_SLOTS["direction"]
M_REF_END = METRIC_SLOTS["ref_end"]
M_OUTSIDE = METRIC_SLOTS["outside"]
M_OVER = METRIC_SLOTS["over"]
M_BIG = METRIC_SLOTS["big"]
M_LATE = METRIC_SLOTS["late"]
N_METRIC_SLOTS = METRIC_SLOTS.size
TAIL = Layout(
    "lanes.tail",
    ("q", 3, "alpha, x, l of the sample"),
    ("qd", 3, "their rates"),
).size
"""Floats per sample (per lane) of the tail ring: what ``settled`` reads."""


class LaneMetrics(NamedTuple):
    """A block's running metrics (:data:`METRIC_SLOTS`) and the ring of its last samples."""

    mw: np.ndarray  # N_METRIC_SLOTS * LANES
    tail: np.ndarray  # tail_rows * TAIL * LANES: sample k in row k % tail_rows, slot row * TAIL


def tail_rows(n: int, dt: float) -> int:
    """Rows of the tail ring: every sample of the last ``HOLD`` seconds (what
    :func:`~jibsway.engine.metrics_kernel.table2_metrics`'s ``settled`` reads) and margin."""
    return min(n + 1, math.ceil(HOLD / dt) + 3)


@kernel
def metrics_start(met: LaneMetrics, runs: np.ndarray, goals: np.ndarray) -> None:
    """Set each lane's :data:`METRIC_SLOTS` from its run's ``goals`` (runs, 7: the final
    reference, its starts, its end time), as ``table2_metrics`` starts."""
    mw = met.mw
    for lane in range(LANES):
        g = goals[runs[lane]]
        for i in range(3):
            _put(mw, M_TARGET + i, lane, g[i])
            _put(mw, M_BAND + i, lane, band_of(g[i], g[3 + i]))
            _put(mw, M_DIR + i, lane, 1.0 if g[i] >= g[3 + i] else -1.0)
            _put(mw, M_OUTSIDE + i, lane, -1.0)
            _put(mw, M_OVER + i, lane, 0.0)
        _put(mw, M_REF_END, lane, g[6])
        for j in range(2):
            _put(mw, M_BIG + j, lane, 0.0)
            _put(mw, M_LATE + j, lane, -math.inf)


@kernel
def _accumulate(w: np.ndarray, met: LaneMetrics, nl: int, k: int, dt: float) -> None:
    """Take sample ``k`` (the state ``S_X`` at the start of step ``k``) into every live
    lane's running metrics, for all lanes at once (selects, no branch): the expressions of
    :func:`~jibsway.engine.metrics_kernel.table2_metrics`, in its order of samples."""
    mw = met.mw
    tail = met.tail
    row = (k % (tail.size // (TAIL * LANES))) * TAIL
    late = k * dt
    kf = float(k)
    for lane in range(nl):
        live = _get(w, S_LIVE, lane) != 0.0
        for i in range(3):
            xi = _get(w, S_X + i, lane)
            target = _get(mw, M_TARGET + i, lane)
            out = abs(xi - target) > _get(mw, M_BAND + i, lane)
            _keep(mw, M_OUTSIDE + i, lane, kf, live & out)
            ov = max(_get(mw, M_OVER + i, lane), _get(mw, M_DIR + i, lane) * (xi - target))
            _keep(mw, M_OVER + i, lane, ov, live)
            _keep(tail, row + i, lane, xi, live)
            _keep(tail, row + 3 + i, lane, _get(w, S_X + 5 + i, lane), live)
        after = late >= _get(mw, M_REF_END, lane) - 1e-12
        for j in range(2):
            a = abs(_get(w, S_X + 3 + j, lane))
            _keep(mw, M_BIG + j, lane, max(_get(mw, M_BIG + j, lane), a), live)
            _keep(mw, M_LATE + j, lane, max(_get(mw, M_LATE + j, lane), a), live & after)


@kernel
def metrics_finish(
    met: LaneMetrics,
    out_x: np.ndarray,
    out_u: np.ndarray,
    runs: np.ndarray,
    count: int,
    last_out: np.ndarray,
    dt: float,
    rows: np.ndarray,
) -> None:
    """``rows[r]`` (``N_METRICS``) of the runs of lanes ``0 .. count - 1``: the inputs'
    metrics from ``out_u`` by :func:`~jibsway.engine.metrics_kernel.input_metrics`, the
    states' from the running slots and the tail (the ring, or ``out_x`` when the states
    are logged: it has as many rows as ``out_u``), as ``table2_metrics`` gives them."""
    mw = met.mw
    tail = met.tail
    nrow = tail.size // (TAIL * LANES)
    logged = out_x.shape[1] == out_u.shape[1]
    for lane in range(count):
        r = runs[lane]
        row = rows[r]
        m = last_out[r] + 1
        input_metrics(dt, m, out_u[lane], row)
        t_end = (m - 1) * dt
        end = ((m - 1) % nrow) * TAIL
        for i in range(3):
            row[i] = time_after(dt, m, int(_get(mw, M_OUTSIDE + i, lane)))  # t_r
            x_end = out_x[lane, m - 1, i] if logged else _get(tail, end + i, lane)
            es = abs(x_end - _get(mw, M_TARGET + i, lane))
            row[6 + i] = es
            row[13 + i] = _get(mw, M_OVER + i, lane)
            band = _get(mw, M_BAND + i, lane)
            limit = settled_limit(band, es)
            ok = t_end >= HOLD - 1e-12
            k = m - 1
            while ok and k >= 0 and k * dt >= t_end - HOLD - 1e-12:
                at = (k % nrow) * TAIL
                q = out_x[lane, k, i] if logged else _get(tail, at + i, lane)
                qd = out_x[lane, k, 5 + i] if logged else _get(tail, at + 3 + i, lane)
                if abs(q - x_end) > band or abs(qd) > limit:
                    ok = False
                k -= 1
            row[SETTLED + i] = 1.0 if ok else 0.0
        for j in range(2):
            row[9 + j] = _get(mw, M_BIG + j, lane)
            late = _get(mw, M_LATE + j, lane)
            row[11 + j] = late if late > -math.inf else math.nan
