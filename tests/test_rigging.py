"""The hook-and-payload model (model/rigging.py) and the rigid model against MuJoCo.

MuJoCo is the independent engine: its kinematic tree (a slew hinge about z, the trolley's
slide along the jib, then the rope's hinge about -y (theta1), hinge about x (theta2) and
slide down (l), point masses with rotational inertia ``TINY``) gives the paper's payload
position ``Rz(alpha) [x + l S1 C2, l S2, -l C1 C2]``, so its coordinates are ours,
reordered.  For the rigging, MuJoCo's sling joints (hinge about -y, hinge about x, below
the hook) are relative to the hook's frame, ours (phi1, phi2) absolute: the test maps
states through the angle relation (the sling's direction in the hook's frame,
``R_x(theta2)^T R_y(theta1) u(phi)``, its angles by asin and atan2), with its first and
second time derivatives by forward-mode jets, so ``M = A^T M_mj A`` and
``h = A^T (h_mj + M_mj c)`` with ``A = d q_mj / dq`` and ``c`` the map's part of the
acceleration.  The world positions of hook and payload check the map itself.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import NamedTuple

import mujoco
import numpy as np
import pytest

from jibsway.cli import main
from jibsway.engine.contract import make_model
from jibsway.engine.events import Limits
from jibsway.engine.plan import route, route_batch
from jibsway.engine.result import SimulationResult, Status
from jibsway.engine.simulate import simulate
from jibsway.errors import InputError
from jibsway.interop.plant import refuse_drives
from jibsway.model import kernels, rigging
from jibsway.model.friction import AxisFriction, Friction
from jibsway.model.params import PlantParams
from jibsway.model.rope import Rope
from jibsway.model.turbulence import add_drag, wind_table
from jibsway.model.wind import Wind
from jibsway.scenario import build
from jibsway.scenario.similarity import rescale_scenario

TINY = 1e-12  # MuJoCo's bodies' rotational inertia [kg m^2] (it refuses exact zeros)
N_STATES = 300
TOL_RIGID = 1e-10  # relative to the largest entry, per state; measured about 3e-13
TOL_RIGGING = 1e-9  # the map adds rounding; measured 1.1e-10 at worst (median 6e-14)
PLANT = PlantParams(m=1.3, Mt=3.6, J0=6.8, g=9.8)
HOOK = 0.7
SLING = 1.5
Rhs = Callable[[np.ndarray], np.ndarray]


class Arrays(NamedTuple):
    """What :func:`jibsway.model.rigging.rigging_rhs` reads of the plant's arrays."""

    plant_params: np.ndarray
    friction_params: np.ndarray
    event_table: np.ndarray
    wind_dir: np.ndarray
    wind_table: np.ndarray


def arrays(
    plant: PlantParams = PLANT, friction: Friction | None = None, table: np.ndarray | None = None
) -> Arrays:
    return Arrays(
        plant.to_array(),
        (friction or Friction(enabled=False)).to_array(),
        Limits().table(plant),
        np.array([0.0, 1.0, 0.0]),
        Wind().table(1.0) if table is None else table,
    )


def params(s: float = SLING, mh: float = HOOK) -> np.ndarray:
    return rigging.parameters(PLANT.to_array(), np.array([mh, s]))


# --------------------------------------------------------------------------- MuJoCo


def _bodies(m: float, Mt: float, J0: float, inner: str) -> str:
    return f"""
    <body name="jib">
      <joint name="alpha" type="hinge" axis="0 0 1"/>
      <inertial pos="0 0 0" mass="1" diaginertia="{J0 / 2} {J0 / 2} {J0}"/>
      <body name="trolley">
        <joint name="x" type="slide" axis="1 0 0"/>
        <inertial pos="0 0 0" mass="{Mt}" diaginertia="{TINY} {TINY} {TINY}"/>
        <body name="hook">
          <joint name="theta1" type="hinge" axis="0 -1 0"/>
          <joint name="theta2" type="hinge" axis="1 0 0"/>
          <joint name="l" type="slide" axis="0 0 -1"/>
          <inertial pos="0 0 0" mass="{m}" diaginertia="{TINY} {TINY} {TINY}"/>
          {inner}
        </body>
      </body>
    </body>"""


def mujoco_model(p: np.ndarray, dt: float = 1e-3) -> mujoco.MjModel:
    """The rigid model (p = [m, Mt, J0, g]) or the rigging (p of six: the hook's mass at
    the rope's end, the payload on a sling) as a MuJoCo tree, RK4 at step ``dt``."""
    m, Mt, J0, g = p[:4]
    if p.size == 4:
        tree = _bodies(m, Mt, J0, "")
    else:
        mh, s = p[4], p[5]
        sling = f"""<body name="payload">
            <joint name="beta1" type="hinge" axis="0 -1 0"/>
            <joint name="beta2" type="hinge" axis="1 0 0"/>
            <inertial pos="0 0 {-s}" mass="{m}" diaginertia="{TINY} {TINY} {TINY}"/>
          </body>"""
        tree = _bodies(mh, Mt, J0, sling)
    xml = f"""<mujoco><option gravity="0 0 {-g}" timestep="{dt}" integrator="RK4"/>
    <worldbody>{tree}</worldbody></mujoco>"""
    return mujoco.MjModel.from_xml_string(xml)


PERM = [0, 1, 4, 2, 3, 5, 6]  # MuJoCo's index of our q[i] (its order: alpha x theta1 theta2 l ...)


class Jet:
    """A function along the path ``q + t qd`` and its first two time derivatives at t = 0."""

    def __init__(self, v: float, d: float = 0.0, dd: float = 0.0) -> None:
        self.v, self.d, self.dd = v, d, dd

    def __add__(self, o: Jet) -> Jet:
        return Jet(self.v + o.v, self.d + o.d, self.dd + o.dd)

    def __neg__(self) -> Jet:
        return Jet(-self.v, -self.d, -self.dd)

    def __mul__(self, o: Jet) -> Jet:
        dd = self.dd * o.v + 2 * self.d * o.d + self.v * o.dd
        return Jet(self.v * o.v, self.d * o.v + self.v * o.d, dd)


def _sin(a: Jet) -> Jet:
    s, c = math.sin(a.v), math.cos(a.v)
    return Jet(s, c * a.d, c * a.dd - s * a.d**2)


def _cos(a: Jet) -> Jet:
    s, c = math.sin(a.v), math.cos(a.v)
    return Jet(c, -s * a.d, -s * a.dd - c * a.d**2)


def _asin(a: Jet) -> Jet:
    r = 1.0 - a.v**2
    return Jet(math.asin(a.v), a.d / math.sqrt(r), a.dd / math.sqrt(r) + a.v * a.d**2 / r**1.5)


def _atan2(y: Jet, x: Jet) -> Jet:
    r2 = x.v**2 + y.v**2
    num = x.v * y.d - y.v * x.d
    dd = (x.v * y.dd - y.v * x.dd) / r2 - num * 2 * (x.v * x.d + y.v * y.d) / r2**2
    return Jet(math.atan2(y.v, x.v), num / r2, dd)


def sling_angles(th1: Jet, th2: Jet, ph1: Jet, ph2: Jet) -> tuple[Jet, Jet]:
    """MuJoCo's sling angles, relative to the hook's frame, from the absolute (phi1, phi2)."""
    u = [_sin(ph1) * _cos(ph2), _sin(ph2), -(_cos(ph1) * _cos(ph2))]
    c1, s1 = _cos(th1), _sin(th1)  # R_{-y}(theta1)^T = R_y(theta1)
    v = [c1 * u[0] + s1 * u[2], u[1], -(s1 * u[0]) + c1 * u[2]]
    c2, s2 = _cos(th2), _sin(th2)  # R_x(theta2)^T
    d = [v[0], c2 * v[1] + s2 * v[2], -(s2 * v[1]) + c2 * v[2]]
    return _atan2(d[0], -d[2]), _asin(d[1])


def to_mujoco(q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(q_mj, A, c)`` in our order: MuJoCo's coordinates, ``A = d q_mj / dq`` (7, 7) and
    ``c = d2 q_mj / dt2`` at ``qdd = 0`` (7)."""
    qm, A, c = q.copy(), np.eye(7), np.zeros(7)
    b = sling_angles(*(Jet(v) for v in q[3:7]))
    qm[5], qm[6] = b[0].v, b[1].v
    for j in range(4):
        e = np.eye(4)[j]
        bj = sling_angles(*(Jet(v, d) for v, d in zip(q[3:7], e, strict=True)))
        A[5, 3 + j], A[6, 3 + j] = bj[0].d, bj[1].d
    bq = sling_angles(*(Jet(v, d) for v, d in zip(q[3:7], qd[3:7], strict=True)))
    c[5], c[6] = bq[0].dd, bq[1].dd
    return qm, A, c


def mujoco_terms(
    model: mujoco.MjModel, data: mujoco.MjData, n: int
) -> tuple[np.ndarray, np.ndarray]:
    """MuJoCo's M (n, n) and ``qfrc_bias`` (n) at its current state, in our order."""
    mujoco.mj_forward(model, data)
    full = np.zeros((n, n))
    mujoco.mj_fullM(model, data, full)
    perm = PERM[:n]
    return full[np.ix_(perm, perm)], data.qfrc_bias[perm].copy()


def random_states(n_dof: int, seed: int) -> list[tuple[np.ndarray, np.ndarray]]:
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(N_STATES):
        q = np.concatenate(
            [
                [rng.uniform(-3, 3), rng.uniform(-2, 2), rng.uniform(0.3, 5)],
                rng.uniform(-1.2, 1.2, n_dof - 3),
            ]
        )
        out.append((q, rng.normal(size=n_dof)))
    return out


def test_the_rigid_model_is_mujocos_kinematic_tree() -> None:
    p = PLANT.to_array()
    model = mujoco_model(p)
    data = mujoco.MjData(model)
    worst_m = worst_h = 0.0
    for q, qd in random_states(5, 1):
        data.qpos[PERM[:5]] = q
        data.qvel[PERM[:5]] = qd
        m_mj, h_mj = mujoco_terms(model, data, 5)
        M = np.zeros((5, 5))
        kernels.mass_matrix(q, p, M)
        h = np.zeros(5)
        kernels.bias(q, qd, p, h)
        pos = np.zeros(3)
        kernels.payload_position(q, pos)
        np.testing.assert_allclose(pos, data.xipos[model.body("hook").id], rtol=0, atol=1e-12)
        worst_m = max(worst_m, np.max(np.abs(M - m_mj)) / np.max(np.abs(m_mj)))
        worst_h = max(worst_h, np.max(np.abs(h - h_mj)) / max(np.max(np.abs(h_mj)), 1.0))
    assert worst_m < TOL_RIGID
    assert worst_h < TOL_RIGID


def test_the_rigging_is_mujocos_kinematic_tree() -> None:
    p = params()
    model = mujoco_model(p)
    data = mujoco.MjData(model)
    hook_id, payload_id = model.body("hook").id, model.body("payload").id
    worst_m = worst_h = 0.0
    for q, qd in random_states(7, 2):
        qm, A, c = to_mujoco(q, qd)
        data.qpos[PERM] = qm
        data.qvel[PERM] = A @ qd
        m_mj, h_mj = mujoco_terms(model, data, 7)
        M = np.zeros((7, 7))
        rigging.mass_matrix(q, p, M)
        h = np.zeros(7)
        rigging.bias(q, qd, p, h)
        hook, pay = np.zeros(3), np.zeros(3)
        rigging.hook_position(q, hook)
        rigging.payload_position(q, p, pay)
        np.testing.assert_allclose(hook, data.xipos[hook_id], rtol=0, atol=1e-12)
        np.testing.assert_allclose(pay, data.xipos[payload_id], rtol=0, atol=1e-12)
        m_ours = A.T @ m_mj @ A
        h_ours = A.T @ (h_mj + m_mj @ c)
        worst_m = max(worst_m, np.max(np.abs(M - m_ours)) / np.max(np.abs(m_ours)))
        worst_h = max(worst_h, np.max(np.abs(h - h_ours)) / max(np.max(np.abs(h_ours)), 1.0))
    assert worst_m < TOL_RIGGING
    assert worst_h < TOL_RIGGING


def test_the_payload_jacobian_is_the_derivative_of_its_position() -> None:
    p = params()
    for q, _ in random_states(7, 3)[:20]:
        J = np.zeros((3, 7))
        rigging.payload_jacobian(q, p, J)
        num = np.zeros((3, 7))
        for j in range(7):
            hi, lo = np.zeros(3), np.zeros(3)
            e = np.eye(7)[j] * 1e-6
            rigging.payload_position(q + e, p, hi)
            rigging.payload_position(q - e, p, lo)
            num[:, j] = (hi - lo) / 2e-6
        np.testing.assert_allclose(J, num, rtol=0, atol=1e-8)


# --------------------------------------------------------------------------- motion


def rigging_rhs(
    arr: Arrays, rig: np.ndarray, u: np.ndarray, loads: np.ndarray
) -> tuple[Rhs, np.ndarray]:
    """``f(X) -> dX`` of the rigging (X = [hook's ten, phi1, phi2, rates]) and its scratch."""
    sc = rigging.scratch()

    def f(X: np.ndarray) -> np.ndarray:
        dX = np.zeros(14)
        assert rigging.rigging_rhs(arr, X, u, loads, 0, rig, 10, sc, dX)
        return dX

    return f, sc


def rk4(f: Rhs, X: np.ndarray, dt: float, n: int) -> np.ndarray:
    """States (n + 1, len(X)) of classical RK4."""
    out = np.empty((n + 1, X.size))
    out[0] = X
    for i in range(n):
        k1 = f(X)
        k2 = f(X + 0.5 * dt * k1)
        k3 = f(X + 0.5 * dt * k2)
        k4 = f(X + dt * k3)
        X = X + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        out[i + 1] = X
    return out


def hold(mass: float) -> np.ndarray:
    """The drive input [T, Fx, Fl] that holds the rope against the weight ``mass`` g."""
    return np.array([0.0, 0.0, -mass * PLANT.g])


X0 = np.array([0.2, 1.0, 2.0, 0.15, -0.1, 0.3, -0.2, 0.0, 0.1, 0.0, 0.4, 0.2, 0.0, 0.0])
"""A swinging start: the hook's ten, then phi1, phi2 (the sling off the rope's line), rates."""


def test_a_free_swing_follows_mujoco() -> None:
    dt, n = 1e-3, 3000
    p = params()
    u = hold(PLANT.m + HOOK)
    f, _ = rigging_rhs(arrays(), np.array([HOOK, SLING]), u, np.zeros((1, 9)))
    ours = rk4(f, X0, dt, n)
    model = mujoco_model(p, dt)
    data = mujoco.MjData(model)
    q0 = np.concatenate([X0[:5], X0[10:12]])
    qd0 = np.concatenate([X0[5:10], X0[12:14]])
    qm, A, _ = to_mujoco(q0, qd0)
    data.qpos[PERM] = qm
    data.qvel[PERM] = A @ qd0
    data.qfrc_applied[PERM[2]] = u[2]
    hook_id, payload_id = model.body("hook").id, model.body("payload").id
    worst = 0.0
    for i in range(n + 1):
        if i % 100 == 0:
            mujoco.mj_kinematics(model, data)
            q = np.concatenate([ours[i, :5], ours[i, 10:12]])
            hook, pay = np.zeros(3), np.zeros(3)
            rigging.hook_position(q, hook)
            rigging.payload_position(q, p, pay)
            worst = max(worst, *np.abs(hook - data.xipos[hook_id]))
            worst = max(worst, *np.abs(pay - data.xipos[payload_id]))
        if i < n:
            mujoco.mj_step(model, data)
    assert worst < 1e-9  # m, over 3 s of swing (RK4 at 1 ms in both; measured 2e-12)
    assert np.ptp(ours[:, 10]) > 0.3  # the sling did swing


def energy_of(X: np.ndarray, p: np.ndarray) -> float:
    q = np.concatenate([X[:5], X[10:12]])
    qd = np.concatenate([X[5:10], X[12:14]])
    return float(rigging.energy(q, qd, p))


def test_energy_is_conserved_in_a_free_swing() -> None:
    dt, n = 1e-3, 5000
    p = params()
    u = hold(PLANT.m + HOOK)
    f, _ = rigging_rhs(arrays(), np.array([HOOK, SLING]), u, np.zeros((1, 9)))
    xs = rk4(f, X0, dt, n)
    # the hoist's constant force is conservative: E - Fl l is the invariant
    e = np.array([energy_of(x, p) - u[2] * x[2] for x in xs])
    scale = (PLANT.m + HOOK) * PLANT.g * X0[2]
    assert np.max(np.abs(e - e[0])) < 1e-9 * scale
    assert np.ptp([energy_of(x, p) for x in xs]) > 1e-3 * scale  # energy did move between terms


def rigid_rhs(mass: float, u: np.ndarray) -> Rhs:
    """``f(X) -> dX`` of the single pendulum with the payload's mass ``mass`` (no friction)."""
    p = PlantParams(m=mass, Mt=PLANT.Mt, J0=PLANT.J0, g=PLANT.g).to_array()
    tau = np.array([u[0], u[1], u[2], 0.0, 0.0])

    def f(X: np.ndarray) -> np.ndarray:
        M, h = np.zeros((5, 5)), np.zeros(5)
        kernels.mass_and_bias(X[:5], X[5:10], p, M, h)
        return np.concatenate([X[5:10], np.linalg.solve(M, tau - h)])

    return f


def test_a_vanishing_sling_is_the_single_pendulum_of_both_masses() -> None:
    dt, n = 5e-4, 3000  # 1.5 s
    u = hold(PLANT.m + HOOK)
    start = X0[:10]
    rigid = rk4(rigid_rhs(PLANT.m + HOOK, u), start, dt, n)
    errors = []
    for s in (0.08, 0.04, 0.02, 0.01):
        f, _ = rigging_rhs(arrays(), np.array([HOOK, s]), u, np.zeros((1, 9)))
        # the sling on the rope's line, turning with it
        X = np.concatenate([start, start[3:5], start[8:10]])
        xs = rk4(f, X, dt, n)
        errors.append(np.max(np.abs(xs[:, :10] - rigid)))
    ratios = [a / b for a, b in itertools.pairwise(errors)]
    # the differences fall in proportion to s (measured ratios about 2 per halving)
    assert all(r > 1.6 for r in ratios), (errors, ratios)
    assert errors[-1] < 0.01


# --------------------------------------------------------------------------- loads


def test_the_rope_tension_is_the_newton_equation_of_hook_and_payload() -> None:
    dt, n = 1e-3, 1000
    p = params()
    # friction is part of the hoist side; smooth (epsilon 0.5) so finite differences hold
    fr = Friction(
        alpha=AxisFriction(f1=2.0, epsilon=0.5),
        x=AxisFriction(f1=4.0, epsilon=0.5),
        l=AxisFriction(f1=2.0, f2=1.5, epsilon=0.5),
    )
    arr = arrays(friction=fr)
    u = np.array([3.0, 2.0, -1.05 * (PLANT.m + HOOK) * PLANT.g])  # lift while slewing
    loads = np.zeros((1, 9))
    loads[0, 2] = 0.7  # a disturbance on l joins the hoist side
    loads[0, 5] = 0.9  # a wind force on the payload does not
    f, _ = rigging_rhs(arr, np.array([HOOK, SLING]), u, loads)
    xs = rk4(f, X0, dt, n)
    qs = np.concatenate([xs[:, :5], xs[:, 10:12]], axis=1)
    hook = np.array([_pos(rigging.hook_position, q) for q in qs])
    pay = np.array([_pos(lambda q, out: rigging.payload_position(q, p, out), q) for q in qs])
    a_h = (hook[2:] - 2 * hook[1:-1] + hook[:-2]) / dt**2
    a_p = (pay[2:] - 2 * pay[1:-1] + pay[:-2]) / dt**2
    g = np.array([0.0, 0.0, -PLANT.g])
    wind = loads[0, 5] * arr.wind_dir
    got, newton = [], []
    for i in range(1, n):
        e = (hook[i] - _trolley(qs[i])) / qs[i, 2]  # down the rope
        newton.append(-e @ (HOOK * (a_h[i - 1] - g) + PLANT.m * (a_p[i - 1] - g) - wind))
        got.append(rigging.rope_tension(arr, xs[i], u, loads, 0))
    # the finite differences' error; measured 8e-6 N
    assert np.max(np.abs(np.array(got) - newton)) < 1e-5 * (PLANT.m + HOOK) * PLANT.g
    assert np.ptp(got) > 1.0  # the tension did vary (N)


def _pos(fn: Callable[[np.ndarray, np.ndarray], None], q: np.ndarray) -> np.ndarray:
    out = np.zeros(3)
    fn(q, out)
    return out


def _trolley(q: np.ndarray) -> np.ndarray:
    return q[1] * np.array([math.cos(q[0]), math.sin(q[0]), 0.0])


def test_wind_and_drag_on_a_vanishing_sling_are_the_rigid_models() -> None:
    air = np.tile([4.0, -2.0, 0.5], (8, 1))
    table = wind_table(air, 0.1, 0.0, 0.03, 0.004)
    arr = arrays(table=table)
    loads = np.zeros((1, 9))
    loads[0, 5] = 1.7
    loads[0, 6:9] = air[0]
    for X in (X0, X0 * 0.5):
        rigid_tau = np.zeros(5)
        q5, qd5 = X[:5].copy(), X[5:10].copy()
        J = np.zeros((3, 5))
        kernels.payload_jacobian(q5, J)
        rigid_tau += loads[0, 5] * (J.T @ arr.wind_dir)
        add_drag(q5, qd5, *air[0], table, J, rigid_tau)
        # the sling on the rope's line, of length 1e-9 m
        Xr = np.concatenate([X[:10], X[3:5], X[8:10]])
        sc = rigging.scratch()
        rigging.rigging_force(arr, Xr, np.zeros(3), loads, 0, np.array([HOOK, 1e-9]), 10, sc)
        tau = sc[rigging.S_TAU : rigging.S_TAU + 7]
        np.testing.assert_allclose(tau[:5], rigid_tau, rtol=1e-7, atol=1e-12)
        assert np.max(np.abs(tau[5:])) < 1e-7
        assert np.max(np.abs(rigid_tau)) > 0.1


# --------------------------------------------------------------------------- parameters


@pytest.mark.parametrize(
    ("kwargs", "key"),
    [
        ({"hook_mass": 0.0, "sling_length": 1.0}, "rigging.hook_mass"),
        ({"hook_mass": -2.0, "sling_length": 1.0}, "rigging.hook_mass"),
        ({"hook_mass": math.nan, "sling_length": 1.0}, "rigging.hook_mass"),
        ({"hook_mass": math.inf, "sling_length": 1.0}, "rigging.hook_mass"),
        ({"hook_mass": "50", "sling_length": 1.0}, "rigging.hook_mass"),
        ({"hook_mass": 50.0}, "rigging.hook_mass"),  # a hook without a sling
        ({"hook_mass": 1.0, "sling_length": -0.5}, "rigging.sling_length"),
        ({"hook_mass": 1.0, "sling_length": math.nan}, "rigging.sling_length"),
        ({"hook_mass": 1.0, "sling_length": math.inf}, "rigging.sling_length"),
        ({"hook_mass": 1.0, "sling_length": True}, "rigging.sling_length"),
    ],
)
def test_bad_rigging_parameters_are_refused_in_one_line(kwargs: dict, key: str) -> None:
    with pytest.raises(InputError) as info:
        rigging.Rigging(**kwargs)
    assert info.value.key == key
    assert "\n" not in str(info.value)


def test_rigging_parameters() -> None:
    r = rigging.Rigging(hook_mass=50.0, sling_length=4.0)
    assert r.active and r.to_array().tolist() == [50.0, 4.0]
    assert not rigging.Rigging().active
    assert not rigging.Rigging(hook_mass=0.0, sling_length=0.0).active


# --------------------------------------------------------------------------- the engine

M_PAYLOAD = 1.0
M_HOOK = 0.3


def run(doc: dict) -> SimulationResult:
    """A 6 s run of the paper's task under RASMC (nominal payload 1 kg) with ``doc``'s keys."""
    base = {"duration": 6.0, "controller": {"kind": "rasmc"}, "nominal": {"m": M_PAYLOAD}}
    sc = build({**base, **doc})
    return simulate(sc.system, sc.options)


def test_a_rigging_scenario_runs_end_to_end_under_rasmc() -> None:
    s = 0.4
    r = run({"rigging": {"hook_mass": M_HOOK, "sling_length": s}})
    assert r.status == Status.COMPLETED, r.message
    cols = r.columns()
    for name in ("phi1", "phi2", "phi1_dot", "phi2_dot", "payload_x", "rope_tension"):
        assert name in cols
    table = r.table()
    at = {name: i for i, name in enumerate(cols)}
    p = rigging.parameters(np.array([M_PAYLOAD, 3.6, 6.8, 9.8]), np.array([M_HOOK, s]))
    for i in range(0, r.t.size, 500):
        q = np.concatenate([r.x[i, :5], r.p[i, :2]])
        want = np.zeros(3)
        rigging.payload_position(q, p, want)
        got = table[i, [at["payload_x"], at["payload_y"], at["payload_z"]]]
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)  # two roundings apart
    # the sling did swing on its own: not on the rope's line all along (measured 6.4e-5
    # rad: RASMC keeps the hook within 0.23 deg)
    assert np.max(np.abs(r.p[:, 0] - r.x[:, 3])) > 3e-5
    # at the end the move is done and the two hang still: the rope holds hook and payload
    weight = (M_PAYLOAD + M_HOOK) * 9.8
    assert abs(table[-1, at["rope_tension"]] - weight) < 0.01 * weight


def test_a_vanishing_sling_through_the_engine_is_the_rigid_run_of_both_masses() -> None:
    rigid = run({"plant": {"m": M_PAYLOAD + M_HOOK}})
    assert rigid.status == Status.COMPLETED
    errors = []
    for s in (2e-3, 1e-3):
        r = run({"rigging": {"hook_mass": M_HOOK, "sling_length": s}})
        assert r.status == Status.COMPLETED, r.message
        errors.append(float(np.max(np.abs(r.x - rigid.x))))
    # the difference falls in proportion to the sling: measured 8.8e-6 and 4.4e-6 (alpha,
    # rad; ratio 2.000), so 1e-5 at 1 mm is the first-order term with room to spare
    assert errors[0] / errors[1] > 1.8, errors
    assert errors[1] < 1e-5, errors


def test_no_sling_is_the_single_pendulum_bit_for_bit() -> None:
    base = build({"duration": 1.0})
    zero = build({"duration": 1.0, "rigging": {"hook_mass": 0.0, "sling_length": 0.0}})
    assert zero.system.plant_model == base.system.plant_model == 0
    a = simulate(base.system, base.options)
    b = simulate(zero.system, zero.options)
    assert a.columns() == b.columns()
    assert np.array_equal(a.table(), b.table())


@pytest.mark.parametrize(
    ("doc", "key", "says"),
    [
        ({"rigging": {"hook_mass": -1.0, "sling_length": 0.5}}, "rigging.hook_mass", ">= 0"),
        ({"rigging": {"hook_mass": 0.0, "sling_length": 0.5}}, "rigging.hook_mass", "> 0 kg"),
        ({"rigging": {"hook_mass": 50.0}}, "rigging.hook_mass", "plant.m"),
        ({"rigging": {"hook_mass": 1.0, "sling_length": -0.5}}, "rigging.sling_length", ">= 0"),
        ({"rigging": {"hook_mass": 1.0, "sling_length": 2.5}}, "rigging.sling_length", "l_max"),
        ({"rigging": {"hook_mass": 1.0, "sling": 0.5}}, "rigging.sling", "allowed here"),
        (
            {"rigging": {"hook_mass": 1.0, "sling_length": 0.5}, "method": "dop853"},
            "method",
            "hook and sling",
        ),
    ],
)
def test_bad_rigging_in_a_scenario_is_refused_in_one_line(doc: dict, key: str, says: str) -> None:
    with pytest.raises(InputError) as info:
        build(doc, "s.toml")
    line = info.value.line()
    assert line.startswith(f"s.toml: {key}: ") and says in line, line
    assert "\n" not in line


def test_the_command_refuses_a_bad_sling_with_status_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    scen = tmp_path / "bad.toml"
    scen.write_text("[rigging]\nhook_mass = 20.0\nsling_length = 3.0\n")
    assert main(["simulate", str(scen), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    assert f"{scen}: rigging.sling_length: must be <= limits.l_max = 2 m" in err, err


def test_a_sling_is_refused_on_the_elastic_rope_and_by_the_fmu() -> None:
    sc = build({"rigging": {"hook_mass": 1.0, "sling_length": 0.5}})
    with pytest.raises(InputError) as info:
        replace(sc.system, rope=Rope(model="elastic", stiffness_EA=1e5, drum_mass=1.0))
    assert info.value.key == "rigging.sling_length"
    with pytest.raises(InputError) as info:  # the FMU's plant is the single pendulum
        refuse_drives(sc.system, "s.toml", "the FMU")
    assert info.value.key == "rigging.sling_length" and "\n" not in info.value.line()


def test_a_sling_runs_in_the_compiled_rk4_loop_only() -> None:
    rig = {"rigging": {"hook_mass": 1.0, "sling_length": 0.5}}
    assert route(build(rig).system).path == "rk4"
    sc = build({**rig, "controller": {"kind": "mpc"}})  # a host kind: the host path
    with pytest.raises(InputError) as info:
        route(sc.system, sc.options)
    assert info.value.key == "rigging.sling_length" and "host path" in info.value.line()


def test_a_batch_runs_a_sling_apart_and_off_the_lanes() -> None:
    from jibsway.engine.lanes import why_not

    plain = build({"duration": 1.0})
    rig = build({"duration": 1.0, "rigging": {"hook_mass": 1.0, "sling_length": 0.5}})
    systems = [plain.system, rig.system, plain.system]
    options = [plain.options] * 3
    models = [make_model(s, o) for s, o in zip(systems, options, strict=True)]
    assert why_not(models[1], False) == why_not(models[0], False) == ""  # the lanes cover both
    # stacked with the single pendulum, the sling would run the first run's plant
    assert route_batch(systems, options, models, policy="never").single == ((0, 2), (1,))
    assert route_batch(systems, options, models, policy="generic").lanes == ((0, 2), (1,))
    auto = route_batch(systems, options, models)  # no faster in the lanes: single
    assert auto.lanes == ((0, 2),) and auto.single == ((1,),), auto


def test_similarity_scales_the_hook_as_a_mass_and_the_sling_as_a_length() -> None:
    sc = build({"rigging": {"hook_mass": 1.5, "sling_length": 0.5}})
    scaled = rescale_scenario(sc.resolved, 4.0, 8.0)  # lengths x 4, masses x 8
    assert scaled.data["rigging"] == {"hook_mass": 12.0, "sling_length": 2.0}
    assert build(scaled.data).system.rigging.sling_length == 2.0


def test_the_rigging_keys_are_in_the_scenario_reference() -> None:
    reference = (Path(__file__).resolve().parents[1] / "docs/reference/scenario.md").read_text()
    resolved = build({"rigging": {"hook_mass": 1.0, "sling_length": 0.5}}).resolved["rigging"]
    assert "`[rigging]`" in reference
    assert all(f"`{k}`" in reference for k in resolved), resolved


# --------------------------------------------------------------------------- events


def test_a_payload_that_swings_out_on_its_sling_is_a_swing_event() -> None:
    """The swing limit holds for the payload's own angles: on fig2's pd move with a 1 m
    sling the payload swings further than the hook (measured: 2.86 deg on the sling
    against 2.65 deg on the rope), so a 2.75 deg limit is crossed by the sling only.  The
    event is recorded at the first sample where the trajectory's ``phi1``, ``phi2``
    columns pass it, with their value there; with the default action the run stops there
    with the status ``swing``."""
    from jibsway.scenario import load

    limit = 2.75  # deg, between the rope's and the sling's largest swing
    sets = ['controller.kind="pd"', "rigging.hook_mass=0.3", "rigging.sling_length=1.0"]
    sets += ["limits.l_max=3.0", f"limits.swing_warn={limit}"]
    sc = load("paper/fig2", [*sets, 'events.swing="warn"'])
    warned = simulate(sc.system, sc.options)
    theta = np.degrees(np.abs(warned.x[:, 3:5])).max(axis=1)
    sling = np.degrees(np.abs(np.c_[warned.column("phi1"), warned.column("phi2")])).max(axis=1)
    assert theta.max() < limit < sling.max()  # the rope's angles alone never cross it
    first = int(np.argmax(sling > limit))
    (event,) = [e for e in warned.events if e.name == "swing"]
    assert event.time == pytest.approx(warned.t[first], abs=1e-12)
    assert math.degrees(event.value) == pytest.approx(sling[first], rel=1e-12)
    assert event.steps == int(np.sum(sling > limit))

    sc = load("paper/fig2", sets)
    stopped = simulate(sc.system, sc.options)
    assert stopped.status == Status.SWING
    assert stopped.t[-1] == pytest.approx(warned.t[first], abs=1e-12)
