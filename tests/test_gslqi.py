"""``gslqi`` against a plain-numpy transcription of its equations (G1)-(G6).

Everything expected here is written from the module's docstring, not from the kernel.
From the package only ``linearize`` (tested against the paper's LQR gains) and the
controller's public surface (``evaluate``, ``K``, its options) are used.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from jibsway.controllers import GSLQI, LQI
from jibsway.engine import simulate
from jibsway.errors import InputError
from jibsway.model.linearize import linearize
from jibsway.model.params import PlantParams
from jibsway.scenario import build, load

CUSTOM_NOMINAL = PlantParams(m=1.3, Mt=4.1, J0=5.2, g=9.81)
ORDER = [0, 5, 1, 6, 2, 7, 3, 8, 4, 9]  # [q, qd] -> [e_a, de_a, e_x, de_x, ...]


def node_design(nominal: PlantParams, Q, R, alpha: float, x: float, length: float):
    """(G1) at one rope length, written here: the integral-augmented model's Riccati gain,
    and the quasi-steady input per unit reference acceleration."""
    scipy_linalg = pytest.importorskip("scipy.linalg")
    lin = linearize(np.array([alpha, x, length, 0.0, 0.0]), nominal)
    A = lin.A[np.ix_(ORDER, ORDER)]
    B = lin.B[ORDER]
    A_aug = np.zeros((13, 13))
    A_aug[:10, :10] = A
    A_aug[10, 0] = A_aug[11, 2] = A_aug[12, 4] = 1.0
    B_aug = np.vstack([B, np.zeros((3, 3))])
    P = scipy_linalg.solve_continuous_are(A_aug, B_aug, np.diag(Q), np.diag(R))
    K = np.linalg.solve(np.diag(R), B_aug.T @ P)
    U = np.zeros((3, 3))
    for j in range(3):  # unknowns [u (3), th1, th2]: actuated rows at r_ddot, swing at rest
        lhs = np.vstack(
            [
                np.hstack([lin.B[5:8], lin.A[5:8, 3:5]]),
                np.hstack([lin.B[8:10], lin.A[8:10, 3:5]]),
            ]
        )
        U[:, j] = np.linalg.solve(lhs, np.concatenate([np.eye(3)[j], [0.0, 0.0]]))[:3]
    return K, U


def expected(ctrl: GSLQI, tables, y, ref, z):
    """(G2)-(G6) written here: ``u`` and ``z_dot``."""
    Ks, Us = tables
    lo, hi = ctrl.rope_range
    nodes = np.linspace(lo, hi, len(Ks))
    length = float(np.clip(y[2], lo, hi))
    k = min(int(np.searchsorted(nodes, length, side="right")) - 1, len(Ks) - 2)
    w = (length - nodes[k]) / (nodes[k + 1] - nodes[k])
    K = (1 - w) * Ks[k] + w * Ks[k + 1]
    U = (1 - w) * Us[k] + w * Us[k + 1]
    e = y[:5] - np.concatenate([ref[:3], np.zeros(2)])
    ed = y[5:] - np.concatenate([ref[3:6], np.zeros(2)])
    x = np.ravel(np.column_stack([e, ed]))
    u = np.array([0.0, 0.0, -ctrl.nominal.m * ctrl.nominal.g]) + U @ ref[6:9]
    u -= K @ np.concatenate([x, z])
    floored = u[2] > -ctrl.tension_min
    u[2] = min(u[2], -ctrl.tension_min)
    zdot = e[:3].copy()
    for i in range(3):
        if (abs(u[i]) >= ctrl.u_max[i] and e[i] * u[i] < 0) or (i == 2 and floored and e[2] < 0):
            zdot[i] = 0.0
    scale = float(np.max(np.abs(K) @ np.abs(np.concatenate([x, z])))) + 10.0
    return u, zdot, scale


@pytest.fixture(scope="module")
def custom():
    ctrl = GSLQI(
        nominal=CUSTOM_NOMINAL,
        operating_point=(0.3, 0.6, 9.9),  # the l is not used: the schedule covers it
        rope_range=(0.3, 1.8),
        tension_min=4.0,
        u_max=(2.0, 3.0, 15.0),
    )
    nodes = np.linspace(0.3, 1.8, ctrl.K.shape[0])
    designs = [node_design(CUSTOM_NOMINAL, ctrl.Q, ctrl.R, 0.3, 0.6, lk) for lk in nodes]
    return ctrl, (np.array([d[0] for d in designs]), np.array([d[1] for d in designs]))


def test_every_node_gain_is_the_lqr_of_the_augmented_model_at_its_rope(custom):
    ctrl, (Ks, _) = custom
    np.testing.assert_allclose(ctrl.K, Ks, rtol=1e-7, atol=1e-7)
    # the default is the lqi design (the same weights) at each rope: equal to lqi at a node
    gs = GSLQI()
    lqi = LQI(operating_point=(math.radians(45.0), 0.8, 1.0))
    np.testing.assert_allclose(gs.gain(1.0), lqi.K, rtol=1e-9, atol=1e-9)


def test_kernel_matches_g2_to_g6(custom):
    ctrl, tables = custom
    rng = np.random.default_rng(7)
    floored = held = 0
    for n in range(40):
        # ropes inside and beyond the grid (0.3-1.8 m)
        q = np.array([rng.uniform(-1, 2), rng.uniform(0.2, 1.2), rng.uniform(0.1, 2.2)])
        q = np.concatenate([q, rng.uniform(-0.2, 0.2, 2)])
        y = np.concatenate([q, rng.uniform(-0.5, 0.5, 5)])
        ref = np.concatenate([q[:3] + rng.uniform(-0.2, 0.2, 3), rng.uniform(-0.4, 0.4, 6)])
        z = rng.uniform(-0.05, 0.05, 3)
        out = ctrl.evaluate(rng.uniform(0, 15), y, ref, z)
        u, zdot, scale = expected(ctrl, tables, y, ref, z)
        np.testing.assert_allclose(out.u, u, rtol=1e-9, atol=1e-9 * scale, err_msg=str(n))
        np.testing.assert_array_equal(out.state_dot, zdot, err_msg=str(n))
        np.testing.assert_array_equal(out.signals[:3], z)
        floored += bool(u[2] == -ctrl.tension_min)
        held += int(np.sum(zdot == 0.0))
    assert floored > 0 and held > 0  # the cases exercise the floor and the anti-windup


def test_the_schedule_is_continuous_in_rope_length():
    """u(l) with every error fixed: no jump at a node, and the steps shrink with the
    spacing of the sweep (Lipschitz), inside the grid and across its ends."""
    ctrl = GSLQI(tension_min=0.0)
    y = np.array([0.5, 0.6, 1.0, 0.05, -0.03, 0.1, -0.2, 0.05, 0.3, -0.1])
    ref = np.array([0.6, 0.7, 1.0, 0.1, 0.1, 0.0, 0.2, -0.1, 0.05])
    z = np.array([0.01, -0.02, 0.005])

    def u_at(length: float) -> np.ndarray:
        yy, rr = y.copy(), ref.copy()
        yy[2] = rr[2] = length  # the rope error stays fixed: only the schedule moves
        return ctrl.evaluate(0.0, yy, rr, z).u

    nodes = np.linspace(*ctrl.rope_range, ctrl.K.shape[0])
    for lk in nodes[1:-1]:
        np.testing.assert_allclose(u_at(lk - 1e-9), u_at(lk + 1e-9), rtol=0, atol=1e-6)
    steps = {}
    for h in (1e-2, 1e-3):
        ls = np.arange(0.1, 2.1, h)
        us = np.array([u_at(v) for v in ls])
        steps[h] = float(np.max(np.abs(np.diff(us, axis=0))))
    assert steps[1e-3] < 0.2 * steps[1e-2]
    assert steps[1e-2] > 0  # the gain does change with the rope
    np.testing.assert_array_equal(u_at(0.05), u_at(0.2))  # the end gains hold beyond the grid


LONG_ROPE_DRAW = [  # a league draw (seed 2030) on which lqi slackens the rope at 0.45 s
    "seed=1149579006",
    "nominal.m=1.0",
    "plant.m=0.6646253776386817",
    "reference.l.target=1.0713050433023485",
    "friction.alpha.f1=2.2241930302642645",
    "friction.alpha.f2=0.45555492302884604",
    "friction.x.f1=2.6816353902653582",
    "friction.x.f2=0.6266266285533391",
    "friction.l.f1=1.6797651326798602",
    "friction.l.f2=0.6683752468022734",
    "disturbance.parts.0.amplitude=1.4131457852100313",
    "disturbance.parts.1.amplitude=0.9420971901400209",
    "disturbance.parts.2.amplitude=1.8841943802800418",
    "disturbance.parts.3.rms=0.0942097190140021",
    "disturbance.parts.4.value=0.14131457852100313",
]


@pytest.mark.parametrize(
    ("controller", "completes"),
    [
        ('{ kind = "gslqi" }', True),
        # the same law with its gain frozen at the target rope: the unscheduled design fails
        ('{ kind = "gslqi", rope_range = [1.0713, 1.0714] }', False),
    ],
)
def test_the_schedule_keeps_a_long_rope_lift_stable(controller, completes):
    from jibsway.reproduce import scenario_dir

    sc = load(scenario_dir() / "fig6.toml", [*LONG_ROPE_DRAW, f"controller={controller}"])
    r = simulate(sc.system, sc.options)
    assert (r.status.value == "completed") is completes, r.message
    if not completes:
        assert r.status.value in ("slack_rope", "swing")


def test_bad_gains_are_refused_in_one_line():
    cases = [
        ({"Q": [1, 2]}, "controller.Q: must have 13 entries"),
        ({"R": [1.0, -1.0, 1.0]}, "controller.R[1]: must be > 0"),
        ({"Q": [math.inf] * 13}, "controller.Q: weights must be finite"),
        ({"rope_range": [1.5, 0.5]}, "controller.rope_range: must be [l_0, l_end]"),
        ({"rope_range": [0.0, 1.0]}, "controller.rope_range: must be [l_0, l_end]"),
        ({"tension_min": -1.0}, "controller.tension_min: must be >= 0"),
        ({"tension_min": math.inf}, "controller.tension_min"),
        ({"u_max": [1, 0, 1]}, "controller.u_max[1]: must be > 0"),
        ({"K": [[1]]}, "controller.K: is computed from Q, R"),
        ({"gain": 1}, 'controller.gain: unknown key for kind "gslqi"'),
    ]
    for length in (math.nan, math.inf):  # the API's gain(l) too
        with pytest.raises(InputError, match="length: must be a finite rope length"):
            GSLQI().gain(length)
    for table, message in cases:
        with pytest.raises(InputError) as err:
            build({"controller": {"kind": "gslqi", **table}}, "b.toml")
        line = err.value.line()
        assert line.startswith("b.toml: ") and "\n" not in line, line
        assert message in line, line


def test_a_bad_gain_exits_2_with_one_line(tmp_path, capsys):
    from jibsway.cli import main

    scen = tmp_path / "s.toml"
    scen.write_text('[controller]\nkind = "gslqi"\nrope_range = [2.0, 1.0]\n')
    out = tmp_path / "out"
    assert main(["simulate", str(scen), "--out", str(out), "-q"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert str(scen) in err and "controller.rope_range" in err, err
    assert not out.exists()


def test_fig2_meets_the_papers_accuracy_at_15_s():
    """C3 on the paper's nominal task: within 0.006 deg (slew) and 0.002 m (trolley, rope)
    at the end of the 15 s run, having reached, with the swing under a degree and a half."""
    from jibsway.analysis.metrics import table2_row
    from jibsway.reproduce import scenario_dir

    sc = load(scenario_dir() / "fig2.toml", ['controller.kind="gslqi"'])
    r = simulate(sc.system, sc.options)
    assert r.status.value == "completed" and not r.events, r.message
    m = table2_row(r, sc.system.reference)
    assert m["e_s_alpha_deg"] < 0.006
    assert m["e_s_x_m"] < 0.002 and m["e_s_l_m"] < 0.002
    assert max(m["t_r_alpha"], m["t_r_x"], m["t_r_l"]) < 6.0
    assert max(m["theta1m_deg"], m["theta2m_deg"]) < 1.5


def test_cp_holds_the_nominal_model_first_and_every_node():
    from jibsway.controllers.gslqi import LAYOUT, N_NODES

    ctrl = GSLQI(nominal=CUSTOM_NOMINAL, rope_range=(0.4, 1.6), tension_min=2.5)
    cp = ctrl.params_array()
    assert cp.size == LAYOUT.size
    np.testing.assert_array_equal(cp[:4], [1.3, 4.1, 5.2, 9.81])
    np.testing.assert_allclose(cp[LAYOUT["grid"] : LAYOUT["grid"] + 2], [0.4, 1.2 / (N_NODES - 1)])
    k = LAYOUT["K"]
    np.testing.assert_array_equal(cp[k : k + 39 * N_NODES], ctrl.K.ravel())
    assert cp[LAYOUT["tension_min"]] == 2.5
