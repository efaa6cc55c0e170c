"""The elastic, unilateral hoist rope (``[rope] model = "elastic"``): the rigid rope as its
stiff limit, MuJoCo on a slack-and-snatch case, the energy balance with the rope's strain
energy, bad parameters refused in one line, and the rigid default left alone."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from jibsway.cli import main
from jibsway.engine import simulate
from jibsway.engine.contract import make_model
from jibsway.engine.plan import route_batch
from jibsway.errors import InputError
from jibsway.model import kernels
from jibsway.scenario import build, load

M, MT, J0, G = 1.0, 3.6, 6.8, 9.8  # the package's default plant (PlantParams)
PUSH_START, PUSH_WIDTH, PUSH = 0.1, 0.3, 40.0  # the trolley's push: one sine period [s, s, N]
DRUM = 20.0  # the slack case's drum inertia [kg]


def slack_case(ea: float = 2e4, zeta: float = 0.0, dt: float = 1e-4) -> dict[str, Any]:
    """A payload swung out to 50 deg (and 10 deg across) on the elastic rope, no friction,
    no controller; the hoist held by a constant pull ``-m g`` on the drum.  The trolley is
    pushed towards the payload harder than ``g cot(50 deg)`` (one sine period of the force
    on x), so the payload flies free, the rope goes slack and snatches taut, several times."""
    return {
        "duration": 2.0,
        "dt": dt,
        "initial": {"alpha": 0.0, "x": 0.4, "l": 1.0, "theta1": 50.0, "theta2": 10.0},
        "friction": {"enabled": False},
        "controller": {"kind": "none"},
        "events": {"swing": "off"},
        "disturbance": {
            "parts": [
                {"dof": "l", "kind": "constant", "value": -M * G},
                {
                    "dof": "x",
                    "kind": "sine",
                    "amplitude": PUSH,
                    "frequency": 1.0 / PUSH_WIDTH,
                    "start": PUSH_START,
                    "end": PUSH_START + PUSH_WIDTH,
                },
            ]
        },
        "rope": {"model": "elastic", "stiffness_EA": ea, "drum_mass": DRUM, "damping_ratio": zeta},
    }


def push(t: np.ndarray | float) -> Any:
    """The slack case's force on the trolley [N] at times ``t`` [s]."""
    on = (t >= PUSH_START) & (t < PUSH_START + PUSH_WIDTH)
    return np.where(on, PUSH * np.sin(2.0 * math.pi * (t - PUSH_START) / PUSH_WIDTH), 0.0)


def run(doc: dict[str, Any]):
    sc = build(doc)
    result = simulate(sc.system, sc.options)
    assert result.ok, result.message
    return result


# --- MuJoCo ---------------------------------------------------------------------------

MJCF = """<mujoco><option timestep="{dt}" integrator="RK4" gravity="0 0 -{g}"/>
<worldbody>
 <body name="jib"><joint name="alpha" type="hinge" axis="0 0 1"/>
  <inertial pos="0 0 0" mass="1e-9" diaginertia="{j0} {j0} {j0}"/>
  <body name="trolley"><joint name="x" type="slide" axis="1 0 0"/>
   <inertial pos="0 0 0" mass="{mt}" diaginertia="1e-12 1e-12 1e-12"/></body></body>
 <body name="payload"><freejoint/>
  <inertial pos="0 0 0" mass="{m}" diaginertia="1e-6 1e-6 1e-6"/></body>
 <body name="drum"><joint name="l" type="slide" axis="1 0 0"/>
  <inertial pos="0 0 0" mass="{md}" diaginertia="1e-6 1e-6 1e-6"/></body>
</worldbody></mujoco>"""


def mujoco_slack_case(doc: dict[str, Any], r0: float) -> tuple[np.ndarray, np.ndarray]:
    """The slack case in MuJoCo, in its own coordinates: a slewing jib (hinge, J0), a
    trolley on it (slide, point mass Mt), the payload a free body in world coordinates
    and the drum a slide of mass ``drum_mass``.  The rope is a force between payload and
    trolley along their line, ``T = max(0, k (r - l) + c (r_dot - l_dot))`` with
    ``k = EA / l`` while ``r > l``, from MuJoCo's own positions (``r = |p - p_t|``), and
    pulls the drum out with ``T``; added in the passive-force callback at every RK4 stage.
    Returns the payload's world positions (N, 3) and the tension (N) per sample."""
    mujoco = pytest.importorskip("mujoco")
    rope, ini, dt = doc["rope"], doc["initial"], doc["dt"]
    ea, zeta = rope["stiffness_EA"], rope["damping_ratio"]
    xml = MJCF.format(dt=dt, g=G, j0=J0, mt=MT, m=M, md=rope["drum_mass"])
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    x0, l0 = ini["x"], ini["l"]
    t1, t2 = math.radians(ini["theta1"]), math.radians(ini["theta2"])
    p0 = [
        x0 + r0 * math.sin(t1) * math.cos(t2),
        r0 * math.sin(t2),
        -r0 * math.cos(t1) * math.cos(t2),
    ]
    data.qpos[:] = [math.radians(ini["alpha"]), x0, *p0, 1.0, 0.0, 0.0, 0.0, l0]
    tension = [0.0]

    def passive(_model: Any, d: Any) -> None:
        a, x, p, l = d.qpos[0], d.qpos[1], d.qpos[2:5], d.qpos[9]
        ad, xd, vp, ld = d.qvel[0], d.qvel[1], d.qvel[2:5], d.qvel[8]
        ca, sa = math.cos(a), math.sin(a)
        pt = np.array([x * ca, x * sa, 0.0])
        vt = np.array([xd * ca - x * ad * sa, xd * sa + x * ad * ca, 0.0])
        r = float(np.linalg.norm(p - pt))
        e = (p - pt) / r
        k = ea / l
        pull = k * (r - l) + 2.0 * zeta * math.sqrt(k * M) * (float(e @ (vp - vt)) - ld)
        T = max(0.0, pull) if r > l else 0.0
        tension[0] = T
        f = T * e
        d.qfrc_passive[2:5] -= f
        d.qfrc_passive[1] += f[0] * ca + f[1] * sa + float(push(d.time))
        d.qfrc_passive[0] += x * (f[1] * ca - f[0] * sa)
        d.qfrc_passive[8] += T - M * G

    n = round(doc["duration"] / dt)
    pos = np.empty((n + 1, 3))
    ten = np.empty(n + 1)
    mujoco.set_mjcb_passive(passive)
    try:
        for k in range(n + 1):
            mujoco.mj_forward(model, data)
            pos[k] = data.qpos[2:5]
            ten[k] = tension[0]
            if k < n:
                mujoco.mj_step(model, data)
    finally:
        mujoco.set_mjcb_passive(None)
    return pos, ten


def snatches(T: np.ndarray) -> np.ndarray:
    """Indices of the samples where a slack rope (T = 0) is taut again."""
    return np.flatnonzero((T[:-1] == 0.0) & (T[1:] > 0.0)) + 1


def test_slack_and_snatch_match_mujoco():
    doc = slack_case()
    result = run(doc)
    pos = np.column_stack([result.column(c) for c in ("payload_x", "payload_y", "payload_z")])
    T = result.column("rope_tension")
    mj_pos, mj_T = mujoco_slack_case(doc, float(result.column("payload_r")[0]))
    # the case is what it claims: the rope goes slack and snatches, more than once
    ours, theirs = snatches(T), snatches(mj_T)
    assert ours.size >= 2 and np.array_equal(ours, theirs), (ours, theirs)
    assert (T == 0.0).sum() > 100  # measured: 209 slack samples of 20001
    # both integrate the same equations with classic RK4 at the same step, so they agree
    # far below the step's own error: measured 2.3e-13 m and 4.8e-9 N (peak 23 N)
    assert np.abs(pos - mj_pos).max() < 1e-9
    assert np.abs(T - mj_T).max() < 1e-6 * T.max()
    first = ours[0]
    peak = first + int(np.argmax(T[first : first + 2000]))
    assert abs(T[peak] - mj_T[peak]) < 1e-6 * T[peak]
    # slack is the payload inside the rope's reach (the undamped rope: T = 0 iff r <= l)
    slack, l = T == 0.0, result.x[:, 2]
    assert np.array_equal(slack, result.column("payload_r") <= l)


# --- the stiff limit ------------------------------------------------------------------


def fig2(overrides: list[str]):
    sc = load("paper/fig2", ["duration=6", "dt=5e-5", *overrides])
    result = simulate(sc.system, sc.options)
    assert result.ok, result.message
    return result


def test_the_rigid_rope_is_the_stiff_limit():
    """fig2's move (RASMC, friction) on the elastic rope, stiffness rising by decades, against
    the rigid rope with the same drum inertia on the hoist (a force-mode drive train of
    1 kg reflected inertia), all at dt = 5e-5 s: the difference in x, l, theta1, theta2 and
    the payload's position falls monotonically, about tenfold per decade (the static
    stretch m g l / EA sets it)."""
    drum = ["drives.l.rotor_inertia=1.0"]
    rigid = fig2(drum)
    errors = []
    for ea in (1e5, 1e6, 1e7):
        el = fig2(["rope.model=elastic", f"rope.stiffness_EA={ea}", "rope.drum_mass=1.0"])
        e_states = np.abs(el.x[:, [1, 2, 3, 4]] - rigid.x[:, [1, 2, 3, 4]]).max(axis=0)
        e_pos = np.abs(el.derived[:, :3] - rigid.derived[:, :3]).max()
        errors.append([*e_states, e_pos])
    errors = np.array(errors)
    # measured (1e5, 1e6, 1e7 N): x 2.3e-7, 2.3e-8, 2.3e-9 m; l 4.3e-6, 8.2e-7, 1.1e-7 m;
    # theta1 9.5e-9, 9.5e-10, 9.5e-11 rad; theta2 3.7e-8, 3.7e-9, 3.7e-10 rad; payload
    # 9.8e-5, 9.8e-6, 9.8e-7 m (the stretch m g l / EA): rates 10, l's 5.2 and 7.7
    assert np.all(np.diff(errors, axis=0) < 0.0), errors
    rates = errors[:-1] / errors[1:]
    assert np.all(rates > 4.0), rates
    assert errors[-1, -1] < 2e-6  # the payload within 2 um of the rigid rope's at 1e7 N


# --- energy ---------------------------------------------------------------------------


def energy_terms(result, doc: dict[str, Any]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(E, external, feed)`` per sample: the energy ``E`` (kinetic and potential of the
    payload at ``q' = [alpha, x, r, theta1, theta2]``, the drum's kinetic, the rope's strain
    ``V = k s^2 / 2``, ``s = max(r - l, 0)``), the work of the loads on x and l, and the
    energy the paid-out rope brings (``k = EA / l`` changes with ``l``:
    ``dV/dt = k s s_dot - EA l_dot s^2 / (2 l^2)``), integrated from the samples by the
    trapezoid rule."""
    rope = doc["rope"]
    ea = rope["stiffness_EA"]
    x, t = result.x, result.t
    r, rd = result.column("payload_r"), result.column("payload_r_dot")
    q, qd = x[:, :5].copy(), x[:, 5:10].copy()
    q[:, 2], qd[:, 2] = r, rd
    p = np.array([M, MT, J0, G])
    mech = np.array([kernels.energy(q[i].copy(), qd[i].copy(), p) for i in range(t.size)])
    l, ld = x[:, 2], x[:, 7]
    s = np.maximum(r - l, 0.0)
    E = mech + 0.5 * rope["drum_mass"] * ld**2 + 0.5 * ea / l * s**2
    dt = doc["dt"]

    def integral(f: np.ndarray) -> np.ndarray:
        return np.concatenate([[0.0], np.cumsum(0.5 * (f[1:] + f[:-1]) * dt)])

    external = integral(push(t) * x[:, 6] - M * G * ld)
    feed = integral(-0.5 * ea * ld * s**2 / l**2)
    return E, external, feed


def test_energy_balance_with_the_undamped_rope():
    doc = slack_case()
    result = run(doc)
    E, external, feed = energy_terms(result, doc)
    drift = E - E[0] - external - feed
    traded = np.ptp(E)  # measured: 4.79 J
    # measured: 2.1e-7 of the energy traded (the trapezoid rule on 1e-4 s samples, through
    # the snatches' kinks); the undamped rope loses nothing
    assert np.abs(drift).max() < 1e-5 * traded


def test_the_damped_rope_loses_what_its_damper_burns():
    doc = slack_case(zeta=0.5)
    result = run(doc)
    E, external, feed = energy_terms(result, doc)
    l, ld = result.x[:, 2], result.x[:, 7]
    s = result.column("payload_r") - l
    sd = result.column("payload_r_dot") - ld
    T = result.column("rope_tension")
    k = doc["rope"]["stiffness_EA"] / l
    # the rope's power T s_dot less what its spring stores: what the damper burns (where
    # the damper would push, T is 0 and the spring's own release is lost, -k s s_dot > 0)
    burnt_rate = np.where(s > 0.0, (T - k * s) * sd, 0.0)
    assert burnt_rate.min() > -1e-9 * np.abs(burnt_rate).max()
    burnt = np.concatenate([[0.0], np.cumsum(0.5 * (burnt_rate[1:] + burnt_rate[:-1]) * doc["dt"])])
    drift = E - E[0] - external - feed + burnt
    # measured: the damper burns 1.76e-3 J, 3.7e-4 of the energy traded (it acts only while
    # taut, on the small axial oscillation and the snatches), 2000 times the undamped
    # case's drift; the balance closes to 5.8e-4 of it (the trapezoid rule through the kinks)
    assert burnt[-1] > 1e-4 * np.ptp(E)
    assert np.abs(drift).max() < 5e-3 * burnt[-1]


# --- input ----------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("key", "value", "words"),
    [
        ("rope.stiffness_EA", "-1e5", "rope.stiffness_EA"),
        ("rope.stiffness_EA", "0", "rope.stiffness_EA"),
        ("rope.drum_mass", "-2", "rope.drum_mass"),
        ("rope.damping_ratio", "-0.1", "rope.damping_ratio"),
        ("rope.model", '"bungee"', "rope.model"),
    ],
)
def test_bad_rope_values_are_refused_in_one_line(tmp_path, capsys, key, value, words):
    good = ["dt=5e-4", "rope.model=elastic", "rope.stiffness_EA=1e5", "rope.drum_mass=1.0"]
    sets = [s for s in good if not s.startswith(key + "=")] + [f"{key}={value}"]
    args = ["simulate", "paper/fig2", "--out", str(tmp_path / "o"), "-q"]
    for s in sets:
        args += ["--set", s]
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and words in err, err


def test_elastic_keys_need_the_elastic_model_and_the_elastic_model_needs_them():
    with pytest.raises(InputError, match=r"rope\.stiffness_EA: unknown key"):
        load("paper/fig2", ["rope.stiffness_EA=1e5"])  # the rigid rope has no stiffness
    with pytest.raises(InputError, match=r"rope\.drum_mass: is required"):
        load("paper/fig2", ["dt=5e-4", "rope.model=elastic", "rope.stiffness_EA=1e5"])


def test_a_step_too_long_for_the_axial_mode_is_refused_naming_dt():
    # EA 1e7 N on 0.5 m with 1 kg on both ends: omega = sqrt(2e7 * 2) = 6325 rad/s, so dt
    # at most 0.5 / 6325 = 7.9e-5 s
    rope = ["rope.model=elastic", "rope.stiffness_EA=1e7", "rope.drum_mass=1.0"]
    with pytest.raises(InputError, match=r"dt.*7\.9\de-05"):
        load("paper/fig2", [*rope, "dt=1e-4"])
    load("paper/fig2", [*rope, "dt=7.5e-5"])


def test_a_speed_mode_hoist_is_checked_at_the_shortest_rope_the_limits_allow(capsys):
    """Speed set-points, not the reference, say how far a speed-mode hoist pays in, so the
    axial mode is checked at ``limits.l_min`` (0.1 m), not at fig2's shortest planned rope
    (its initial 0.5 m).  EA 1e6 N with 1 kg on both ends: omega = sqrt(EA / l * 2), 2000
    rad/s at 0.5 m (dt <= 2.5e-4 s) but 4472 rad/s at 0.1 m (dt <= 1.118e-4 s)."""
    rope = ["rope.model=elastic", "rope.stiffness_EA=1e6", "rope.drum_mass=1.0"]
    speed = ["controller.kind=none", 'drives.l.mode="speed"', "drives.l.kp=50.0"]
    dt_max = 0.5 / math.sqrt(1e6 / 0.1 * (1.0 / M + 1.0 / 1.0))
    load("paper/fig2", [*rope, "dt=2e-4"])  # the ideal hoist follows the plan: 0.5 m
    load("paper/fig2", [*rope, "dt=2e-4", 'drives.l.mode="force"'])
    load("paper/fig2", [*rope, *speed, "dt=1e-4"])  # within 1.118e-4 s
    args = ["simulate", "paper/fig2", "--out", "/nonexistent/never-written", "-q"]
    for s in [*rope, *speed, "dt=2e-4"]:
        args += ["--set", s]
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert "paper/fig2" in err and "dt: must be <=" in err and "limits.l_min" in err, err
    assert f"{dt_max:.3g}" in err, err  # 0.000112


def test_the_rope_keys_are_in_the_scenario_reference():
    from pathlib import Path

    text = (Path(__file__).parents[1] / "docs" / "reference" / "scenario.md").read_text()
    for key in ("[rope]", "`model`", "`stiffness_EA`", "`damping_ratio`", "`drum_mass`"):
        assert key in text, key


def test_the_router_keeps_the_elastic_rope_off_the_lanes_and_says_why():
    rope = ["rope.model=elastic", "rope.stiffness_EA=1e5", "rope.drum_mass=1.0"]
    sc = load("paper/fig2", ["dt=5e-4", *rope])
    rigid = load("paper/fig2", ["dt=5e-4"])
    systems, options = [sc.system, rigid.system], [sc.options, rigid.options]
    models = [make_model(s, o) for s, o in zip(systems, options, strict=True)]
    plan = route_batch(systems, options, models)
    assert plan.single == ((0,),) and plan.lanes == ((1,),), plan
    assert any("elastic rope" in r for r in plan.reasons), plan.reasons


# --- the rigid default ----------------------------------------------------------------


def test_the_rigid_rope_is_the_default_and_writes_nothing_new():
    default = load("paper/fig2", ["duration=1"])
    named = load("paper/fig2", ["duration=1", 'rope.model="rigid"'])
    assert "rope" not in default.resolved
    a, b = simulate(default.system, default.options), simulate(named.system, named.options)
    assert np.array_equal(a.table(), b.table()) and a.columns() == b.columns()
    assert "payload_r" not in a.columns()


# --- the FMU, python-control, similarity, the gym environment -------------------------

ELASTIC = ["dt=5e-4", "rope.model=elastic", "rope.stiffness_EA=1e5", "rope.drum_mass=1.0"]


def test_the_fmu_and_the_control_plant_refuse_the_elastic_rope_in_one_line():
    from jibsway.interop.fmu import check_representable
    from jibsway.interop.plant import refuse_drives

    sc = load("paper/fig2", ELASTIC)
    with pytest.raises(InputError, match=r"rope\.model: the elastic rope is not in the FMU"):
        check_representable(sc)
    with pytest.raises(InputError, match=r"rope\.model: the elastic rope is not in the py"):
        refuse_drives(sc.system, sc.source, "the python-control plant")


def test_similarity_scales_the_rope_as_a_force_and_a_mass():
    from jibsway.scenario.similarity import rescale_scenario

    lam, mu = 4.0, 8.0  # lengths x4, masses x8: times x2
    base = load("paper/fig2", [*ELASTIC, "controller.kind=pd"]).resolved
    out = rescale_scenario(base, lam, mu).data
    assert out["rope"]["stiffness_EA"] == pytest.approx(mu * base["rope"]["stiffness_EA"])
    assert out["rope"]["drum_mass"] == pytest.approx(mu * base["rope"]["drum_mass"])
    assert out["rope"]["damping_ratio"] == base["rope"]["damping_ratio"]
    assert out["rope"]["model"] == "elastic"
    # the axial mode's frequency scales as 1/sqrt(lam) like every other: dt x2 still fits
    assert build(out).options.dt == pytest.approx(2.0 * 5e-4)


def test_the_gym_environment_steps_the_elastic_rope():
    """The environment's engine is run_rk4: with a stiff rope and a light drum its episode
    is the rigid one's nearly, but not to the bit (the rope is in it)."""
    pytest.importorskip("gymnasium")
    from jibsway.envs.crane_env import TowerCraneEnv

    limits = {"T_max": 10.0, "Fx_max": 15.0, "Fl_max": 30.0}
    doc = {"duration": 0.5, "dt": 1e-4, "actuator": limits}
    rope = {"model": "elastic", "stiffness_EA": 1e5, "drum_mass": 0.01}
    runs = []
    for d in (doc, {**doc, "rope": rope}):
        env = TowerCraneEnv(d, base_controller="pd")
        obs, _ = env.reset(seed=1)
        observations = [obs]
        for _ in range(25):
            obs, _, term, _, _ = env.step(np.array([0.5, 1.0, -2.0], dtype=np.float32))
            assert not term
            observations.append(obs)
        runs.append(np.array(observations, dtype=np.float64))
    rigid, elastic = runs
    gap = np.abs(elastic - rigid).max()
    print(gap, np.abs(rigid).max())
    assert 0.0 < gap < 1e-3 * np.abs(rigid).max()


def test_a_payload_hoisted_into_the_trolley_leaves_the_model():
    """A heavy drum hoisting at 3 m/s, braked at 3 m/s^2: the payload, flung up with it,
    reaches the trolley; the run stops there (no hook block to meet it with), not as a
    success."""
    doc = slack_case()
    doc["initial"].update({"theta1": 0.0, "theta2": 0.0, "l_dot": -3.0})
    doc["rope"]["drum_mass"] = 1e4
    doc["disturbance"] = {"parts": [{"dof": "l", "kind": "constant", "value": 3e4}]}
    sc = build(doc)
    result = simulate(sc.system, sc.options)
    assert result.status.value == "payload_at_trolley", result.message
    r_min = 0.01 * doc["initial"]["l"]  # model/rope.py's R_MIN_FRACTION of the initial l
    assert result.column("payload_r")[-1] > r_min  # the last valid sample is inside
    assert "within r = 0.0099" in result.message and "trolley" in result.message
    assert result.t[-1] < doc["duration"]


def test_a_payload_thrown_over_the_jib_leaves_the_model_and_counts_as_failed():
    """The payload struck sideways at 6 m/s on 1 m of rope (theta1_dot = 6 rad/s, the drum
    held by a pull of m g): its kinetic energy m v^2 / 2 = 18 J is more than the m g l =
    9.8 J that lifts it to the jib's height, so it swings up to theta1 = 90 deg; the run
    stops there as having left the model (the payload would fly over the jib), and the
    verdict counts it as a failure whatever the axes' settling times."""
    from jibsway.analysis.verdict import cause, failed

    doc = slack_case()
    doc["initial"].update({"theta1": 0.0, "theta2": 0.0, "theta1_dot": math.degrees(6.0)})
    doc["disturbance"] = {"parts": [{"dof": "l", "kind": "constant", "value": -M * G}]}
    sc = build(doc)
    result = simulate(sc.system, sc.options)
    assert result.status.value == "payload_above_jib", result.message
    assert "rose to the jib's height" in result.message
    assert result.t[-1] < doc["duration"]
    # the samples kept are all inside the model: below the jib (z < 0), swung out to
    # nearly 90 deg at the last one
    assert np.all(result.column("payload_z") < 0.0)
    assert 80.0 < math.degrees(result.column("theta1")[-1]) < 90.0
    why = cause(result.status.value, [], [1.0, 1.0, 1.0])  # as if every axis had settled
    assert why == "model_domain" and failed(why)
