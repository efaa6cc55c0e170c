"""The lane form generated from a scalar kernel's source (engine/lanegen.py): its text, and
its numbers against the scalar kernel run lane by lane, for every compiled kind."""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np
import pytest

from jibsway.controllers import REGISTRY
from jibsway.controllers.dispatch import controller_eval
from jibsway.controllers.kinds import HOST_KIND_IDS
from jibsway.controllers.layout import IO_REF, IO_Y, IO_Z
from jibsway.controllers.registry import declared_kernel_name
from jibsway.engine import lanegen, lanes
from jibsway.engine.contract import make_model
from jibsway.model.kernels import matrix_scratch
from jibsway.scenario import load

FIG2 = Path(__file__).resolve().parents[1] / "scenarios" / "paper" / "fig2.toml"
L = lanes.LANES
SHAPES = lanes.CONTROLLER_SHAPES
COMPILED = sorted(
    k
    for k, cls in REGISTRY.items()
    if declared_kernel_name(cls) and k != "replay" and cls.kind_id not in HOST_KIND_IDS
)


def _soa(a: np.ndarray) -> np.ndarray:
    """(L, ...) per-lane arrays as one lane buffer: entry i of lane l at i * L + l."""
    return np.ascontiguousarray(a.reshape(L, -1).T).ravel()


def _lane_inputs(sets: list[str]) -> tuple[int, np.ndarray, np.ndarray, np.ndarray]:
    """A kind's (kind id, cp, io, cm) for L lanes that differ: parameters scaled, states and
    references drawn near the task's."""
    sc = load(FIG2, ["duration=1.0", *sets])
    m = make_model(sc.system, sc.options)
    rng = np.random.default_rng(7)
    nz = int(m.init_z.size)
    io = np.zeros((L, max(int(m.ctrl_nio), 1)))
    for lane in range(L):
        io[lane, IO_Y : IO_Y + 10] = [0.2, 0.5, 0.9, 0.02, -0.03, 0.1, 0.2, -0.1, 0.05, 0.04]
        io[lane, IO_Y : IO_Y + 10] += 0.05 * rng.normal(size=10)
        io[lane, IO_REF : IO_REF + 9] = 0.3 * rng.normal(size=9)
        io[lane, IO_Z : IO_Z + nz] = m.init_z + 0.01 * rng.normal(size=nz)
    cp = np.stack([m.ctrl_params * (1.0 + 0.002 * lane) for lane in range(L)])
    cm = np.stack([matrix_scratch() for _ in range(L)])
    return int(m.ctrl_kind), cp, io, cm


def _check(kind: int, cp: np.ndarray, io: np.ndarray, cm: np.ndarray) -> None:
    """The generated lane form against the scalar dispatch, per lane, twice (the second
    evaluation reads the shared table the first filled)."""
    fn = lanegen.lane_kernel(controller_eval, SHAPES, {"kind": kind}, L)
    cps, ios, cms = _soa(cp), _soa(io), _soa(cm)
    for _ in range(2):
        fn(cps, ios, cms, L)
        for lane in range(L):
            controller_eval(kind, cp[lane], io[lane], cm[lane])
        got = ios.reshape(-1, L).T
        np.testing.assert_allclose(got, io, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(cms.reshape(-1, L).T, cm.reshape(L, -1), rtol=1e-9, atol=1e-12)
        io[:, IO_Y : IO_Y + 10] += 0.01  # a new state: the table's entries are stale now
        ios = _soa(io)


@pytest.mark.parametrize("kind", COMPILED)
def test_generated_lane_form_agrees_with_the_scalar_kernel(kind: str) -> None:
    # the operator commands speeds: its scenario needs speed-mode drives on every axis
    drives = [f"drives.{a}={{ mode = 'speed', kp = 1.0 }}" for a in ("alpha", "x", "l")]
    _check(*_lane_inputs([f"controller.kind='{kind}'", *(drives if kind == "operator" else [])]))


def test_generated_lane_forms_of_variants_and_residuals() -> None:
    consistent = _lane_inputs(["controller.variant='consistent'"])
    _check(*consistent)
    kind, cp, io, cm = _lane_inputs(["controller.kind='pd'"])
    residual = np.concatenate([cp, np.tile([0.3, -0.2, 0.1], (L, 1))], axis=1)
    _check(kind + 64, residual, io, cm)


def test_generated_source_is_the_kinds_own() -> None:
    """The dispatch specialized on a kind keeps only that kind's kernel and the helpers it
    calls; the C library's functions are replaced; arrays are indexed by lane."""
    src = lanegen.lane_source(controller_eval, SHAPES, {"kind": REGISTRY["smc"].kind_id}, L)
    assert "def controller_eval__lanes(cp, io, cm, nl):" in src
    assert "smc_eval__l" in src and "pinv_apply__l" in src and "affine_terms__l" in src
    for other in ("rasmc_eval", "lqr_eval", "pd_eval", "hsmc_eval", "host_eval"):
        assert other not in src
    assert "math.tanh" not in src.split("def _ltanh")[1].split("def _lexp")[1]
    assert "np.tanh" not in src and "_ltanh(" in src
    assert "* LANES + lane)]" in src
    compile(src, "<generated>", "exec")  # the text is Python


def _temporary_kernel(tmp_path: Path, body: str, name: str) -> object:
    import importlib.util
    import sys

    path = tmp_path / f"{name}.py"
    path.write_text(textwrap.dedent(body))
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module.law_eval


def test_a_kernel_of_a_new_module_gets_its_lane_form(tmp_path: Path) -> None:
    """A kernel written anywhere, with views and the package's helpers, needs no engine edit."""
    fn = _temporary_kernel(
        tmp_path,
        """
        import math
        import numpy as np
        from jibsway._jit import kernel
        from jibsway.controllers.layout import IO_Q, IO_QD, IO_U
        from jibsway.controllers.sliding import switch

        GAIN = 3.0

        @kernel
        def law_eval(cp, io):
            q = io[IO_Q : IO_Q + 5]
            for i in range(3):
                io[IO_U + i] = -GAIN * cp[i] * math.tanh(q[i]) - switch(io[IO_QD + i], False)
        """,
        "lanegen_law_a",
    )
    run = lanegen.lane_kernel(fn, ((None,), (None,)), None, L)
    cp = np.tile([1.0, 2.0, 0.5], (L, 1)) * np.arange(1, L + 1)[:, None]
    io = np.random.default_rng(3).normal(size=(L, 30))
    ios = _soa(io)
    run(_soa(cp), ios, L)
    for lane in range(L):
        fn(cp[lane], io[lane])  # type: ignore[operator]
    np.testing.assert_allclose(ios.reshape(-1, L).T, io, rtol=1e-12, atol=1e-15)


def test_what_the_rewrite_does_not_know_is_refused(tmp_path: Path) -> None:
    fn = _temporary_kernel(
        tmp_path,
        """
        import numpy as np
        from jibsway._jit import kernel

        TABLE = np.ones(3)

        @kernel
        def law_eval(cp, io):
            io[0] = TABLE[0]
        """,
        "lanegen_law_b",
    )
    with pytest.raises(lanegen.LaneFormError, match=r"law_eval \(line \d+\): the global 'TABLE'"):
        lanegen.lane_source(fn, ((None,), (None,)))


# ---------------------------------------------------------------------------------------
# records and predication: the lane form of model/rhs.py's plant_rhs

from jibsway.engine.contract import make_workspace  # noqa: E402
from jibsway.model.rhs import N_LOADS, plant_rhs  # noqa: E402

MODEL = lanegen.record(
    plant_params=(4,), friction_params=(15,), wind_dir=(3,), wind_table=(2, 3), event_table=(5, 5)
)
WORK = lanegen.record(q=(5,), qd=(5,), fric=(3,), tau=(5,), rhs=(5,), qdd=(5,), M=(5, 5), J=(3, 5))
PLANT = (MODEL, WORK, (10,), (3,), (1, N_LOADS), None, (5, 5), (10,))  # (m, w, X, u, loads, r, ...)
FIELDS = {"X": 10, "u": 3, "loads": N_LOADS, "table": 25, "dX": 10}
FIELDS.update({f"m.{f}": int(np.prod(shape)) for f, shape in MODEL})
FIELDS.update({f"w.{f}": int(np.prod(shape)) for f, shape in WORK})
ROOTS = {}  # every array of plant_rhs in one lane buffer "lw", one after the other
for _name, _size in FIELDS.items():
    ROOTS[_name] = ("lw", sum(n for k, n in FIELDS.items() if k in ROOTS))
EFFECT_TESTS = {  # the tests of model/rhs.py's kernels that an effect's lanes take
    "stribeck": "fr[9 + i] != fr[i]",
    "force_wind": "wf != 0.0",
    "turbulent": "wtab[1, 0] != 0.0 or wtab[1, 1] != 0.0",
    "buffers_x": "ev[ROW_TROLLEY, COL_ACTION] == ACTION_BUFFER",
    "buffers_l": "ev[ROW_ROPE, COL_ACTION] == ACTION_BUFFER",
}
TURBULENT = [
    "seed=12",
    "wind.enabled=true",
    "wind.model='turbulent'",
    "wind.speed=9.0",
    "wind.turbulence_intensity=0.2",
    "wind.length_scale=11.3",
    "wind.f_max=10.0",
    "wind.payload_cd=1.05",
    "wind.payload_area=0.0025",
    "wind.rope_cd=1.2",
    "wind.rope_diameter=0.002",
]
PLANT_CASES = {
    "plain": [],
    "stribeck": ["friction.x.fs=8.0", "friction.alpha.fs=4.0"],
    "force_wind": ["seed=12", "wind.enabled=true", "wind.mean=0.3", "wind.gust_rms=0.2"],
    "turbulent": TURBULENT,
    "buffers": ["events.trolley_range='buffer'", "events.rope_length='buffer'"],
}


def _plant_form(dropped: tuple[str, ...] = ()) -> object:
    """The plant's form of one lane, ``ok = form(lw, lane)``, on the buffer of ROOTS,
    predicated, with the tests of the effects ``dropped`` taken as false."""
    assume = {EFFECT_TESTS[e]: False for e in dropped}
    return lanegen.lane_kernel(
        plant_rhs, PLANT, {"r": 0}, L, roots=ROOTS, predicate=True, assume=assume, per_lane=True
    )


def _plant_lanes(cases: list[str], seed: int) -> tuple[list, np.ndarray, np.ndarray, np.ndarray]:
    """L lanes of the plant: each lane's model (cycling through ``cases``), stage state X
    (10), applied input u (3) and loads (N_LOADS), drawn so that every branch of the
    plant is taken in some lane: buffer lanes past their trolley and rope limits, a lane
    at l = 0 (M singular, the solve fails), wind only where the model has it."""
    rng = np.random.default_rng(seed)
    models, X, u, loads = [], np.zeros((L, 10)), np.zeros((L, 3)), np.zeros((L, N_LOADS))
    for lane in range(L):
        case = cases[lane % len(cases)]
        sc = load(FIG2, ["duration=1.0", f"plant.m={0.8 + 0.05 * lane}", *PLANT_CASES[case]])
        m = make_model(sc.system, sc.options)
        models.append(m)
        X[lane] = [0.3, 0.5, 0.8, 0.05, -0.04, 0.2, 0.3, -0.1, 0.1, 0.05]
        X[lane] += 0.1 * rng.normal(size=10)
        X[lane, 5:8] *= rng.choice([1.0, 1e-3])  # near-zero speeds: friction's steep tanh
        if case == "buffers":  # past the trolley's high and the rope's low limit
            ev = np.asarray(m.event_table)
            X[lane, 1] = ev[1, 2] + 0.01 * (lane + 1)
            X[lane, 2] = ev[2, 1] - 0.002 * (lane + 1)
        u[lane] = rng.normal(size=3) * [2.0, 5.0, 10.0]
        loads[lane, :5] = rng.normal(size=5)
        if m.wind_parts.shape[0] > 0:
            loads[lane, 5] = rng.uniform(0.5, 3.0)
        if case == "turbulent":
            loads[lane, 6:9] = rng.normal(size=3) * 5.0
    X[L - 1, 2] = 0.0  # l = 0: M33 = M44 = 0, not positive definite
    return models, X, u, loads


def _plant_on_lanes(
    form: object, models: list, X: np.ndarray, u: np.ndarray, loads: np.ndarray, qdd0: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``(ok, dX)`` of the plant's lane form in every lane, evaluated twice on one lane
    buffer (the second time it finds its arguments in the shared table)."""
    lw = np.zeros(sum(FIELDS.values()) * L)

    def put(name: str, lane: int, values: np.ndarray) -> None:
        flat = np.ravel(values)
        lw[(ROOTS[name][1] + np.arange(flat.size)) * L + lane] = flat

    for lane, m in enumerate(models):
        put("X", lane, X[lane])
        put("u", lane, u[lane])
        put("loads", lane, loads[lane])
        put("table", lane, np.full(25, np.nan))
        put("w.qdd", lane, qdd0[lane])
        for f in ("plant_params", "friction_params", "wind_dir", "event_table"):
            put(f"m.{f}", lane, getattr(m, f))
        put("m.wind_table", lane, np.asarray(m.wind_table)[:2])
    for _ in range(2):
        ok = np.array([form(lw, lane) for lane in range(L)])  # type: ignore[operator]
    dX = np.stack([lw[(ROOTS["dX"][1] + np.arange(10)) * L + lane] for lane in range(L)])
    return ok, dX


def _plant_scalar(
    models: list, X: np.ndarray, u: np.ndarray, loads: np.ndarray, qdd0: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``(ok, dX)`` of model/rhs.py's plant_rhs, one run at a time, on fresh scratch."""
    oks, dXs = [], []
    for lane, m in enumerate(models):
        w = make_workspace(int(m.init_z.size), int(m.ctrl_nio))
        w.qdd[:] = qdd0[lane]
        dX = np.zeros(10)
        row = loads[lane : lane + 1].copy()
        oks.append(
            plant_rhs(m, w, X[lane].copy(), u[lane].copy(), row, 0, np.full((5, 5), np.nan), dX)
        )
        dXs.append(dX)
    return np.array(oks), np.stack(dXs)


# vmath's sin, cos, tanh and exp are within a few ulp of the C library's (test_lanes.py);
# measured on ten draws of these lanes, the largest relative difference of a derivative is
# 1.0e-15 (most lanes to the bit): 1e-12 leaves margin for other draws
PLANT_REL = 1e-12


def test_the_plants_lane_form_is_plant_rhs_in_every_lane() -> None:
    """Every effect in some lane of one block (the full form), and a plain block in the
    form with every effect's test dropped: the derivative and the positive-definiteness
    flag of the scalar kernel, lane by lane (a failed solve keeps the last accelerations)."""
    models, X, u, loads = _plant_lanes(sorted(PLANT_CASES), seed=5)
    qdd0 = np.random.default_rng(9).normal(size=(L, 5))
    want_ok, want = _plant_scalar(models, X, u, loads, qdd0)
    assert not want_ok[L - 1] and want_ok[: L - 1].all()
    ok, got = _plant_on_lanes(_plant_form(), models, X, u, loads, qdd0)
    np.testing.assert_array_equal(ok, want_ok)
    np.testing.assert_allclose(got, want, rtol=PLANT_REL, atol=1e-14)
    np.testing.assert_array_equal(got[L - 1, 5:], qdd0[L - 1])
    plain, X, u, loads = _plant_lanes(["plain"], seed=6)
    want_ok, want = _plant_scalar(plain, X, u, loads, qdd0)
    ok, got = _plant_on_lanes(_plant_form(tuple(EFFECT_TESTS)), plain, X, u, loads, qdd0)
    np.testing.assert_array_equal(ok, want_ok)
    np.testing.assert_allclose(got, want, rtol=PLANT_REL, atol=1e-14)


def test_each_effect_moves_the_plant_and_only_its_own_test_keeps_it() -> None:
    """For each effect's lanes: the form that drops every other effect's test is
    plant_rhs; the one that drops its own is not (so the test above could not pass with
    the effects dropped)."""
    own = {
        "stribeck": ("stribeck",),
        "force_wind": ("force_wind",),
        "turbulent": ("turbulent",),
        "buffers": ("buffers_x", "buffers_l"),
    }
    for case, tests in own.items():
        models, X, u, loads = _plant_lanes([case], seed=7)
        X[:, 5:8] = np.abs(X[:, 5:8]) + 1e-3  # a Stribeck peak matters at low speed
        qdd0 = np.zeros((L, 5))
        _, want = _plant_scalar(models, X, u, loads, qdd0)
        others = tuple(e for e in EFFECT_TESTS if e not in tests)
        _, kept = _plant_on_lanes(_plant_form(others), models, X, u, loads, qdd0)
        _, dropped = _plant_on_lanes(_plant_form(tuple(EFFECT_TESTS)), models, X, u, loads, qdd0)
        np.testing.assert_allclose(kept[: L - 1], want[: L - 1], rtol=PLANT_REL, atol=1e-14)
        assert np.abs(dropped[: L - 1] - want[: L - 1]).max() > 1e-6, case


def test_the_plants_form_has_no_branch_that_differs_between_lanes() -> None:
    """Predicated: the tests that differ between lanes are masks (stores are selects, an
    early return a flag); the records' fields are views of the lane buffer at constant
    offsets; the effects assumed absent are gone from the text."""
    import ast

    full = lanegen.lane_source(plant_rhs, PLANT, {"r": 0}, L, roots=ROOTS, predicate=True)
    assert "done__" in full and "ret__" in full  # crane_solve's early return, predicated
    assert "payload_jacobian__l" in full and "add_drag__l" in full and "buffer_force__l" in full
    assert "_lexp(-" in full  # the Stribeck peak
    assert "def plant_rhs__lanes(lw, nl):" in full  # one buffer, no other argument
    for fn in ast.parse(full).body:
        if isinstance(fn, ast.FunctionDef) and "__l" in fn.name:
            ifs = [n for n in ast.walk(fn) if isinstance(n, ast.If | ast.While)]
            assert not ifs, (fn.name, [ast.unparse(n.test) for n in ifs])
    branchy = lanegen.lane_source(plant_rhs, PLANT, {"r": 0}, L, roots=ROOTS)
    assert "if not ok:" in branchy  # without predication the branches stay
    every = dict.fromkeys(EFFECT_TESTS.values(), False)
    every["shared_tanh: not _same(table[row, 0], x)"] = False  # the table holds the tanh
    lean = lanegen.lane_source(
        plant_rhs, PLANT, {"r": 0}, L, roots=ROOTS, predicate=True, assume=every
    )
    for name in (
        "payload_jacobian__l",
        "add_drag__l",
        "buffer_force__l",
        "_lexp(-",
        "_ltanh(x) if",
    ):
        assert name not in lean, name
    assert "_lsin(x) if" in lean  # shared_sincos keeps its test: the assumption was tanh's
    with pytest.raises(lanegen.LaneFormError, match="assumptions that match no test"):
        lanegen.lane_source(plant_rhs, PLANT, {"r": 0}, L, predicate=True, assume={"x > 1": True})
    short = (lanegen.record(plant_params=(4,)), *PLANT[1:])  # a record missing fields
    with pytest.raises(lanegen.LaneFormError, match=r"the field m\.\w+, given no shape"):
        lanegen.lane_source(plant_rhs, short, {"r": 0}, L)
