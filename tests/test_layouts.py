"""The named layouts of controllers/: every address computed from a declaration, the kernels
reading what the declarations say, and the compiled dispatch generated from the kinds."""

from __future__ import annotations

import ast
import importlib.util
import math
import re
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import jibsway
from jibsway.controllers import (
    ASRC,
    LQI,
    LQR,
    RASMC,
    REGISTRY,
    PDController,
    kinds,
    make_controller,
    registry,
)
from jibsway.controllers import layout as lay
from jibsway.controllers.base import Controller
from jibsway.controllers.dispatch import DISPATCHED
from jibsway.controllers.hosted import is_host
from jibsway.model.kernels import matrix_scratch
from jibsway.model.params import PlantParams

CONTROLLERS = Path(jibsway.__file__).parent / "controllers"
OFFSET = re.compile(r"^(P_|Z_|ZD|SC_|IO_|SIG|SCR|NZ$|NSIG$|N_SCRATCH|SCRATCH$)")


# ------------------------------------------------------------ no hand-numbered offsets


def hand_numbered(tree: ast.Module) -> list[str]:
    """Module-level offset constants given by a number or arithmetic, not by a layout."""
    found = []
    for node in tree.body:
        if isinstance(node, ast.Assign):
            targets, value = node.targets, node.value
        elif isinstance(node, ast.AnnAssign) and node.value is not None:
            targets, value = [node.target], node.value
        else:
            continue
        for target in targets:
            names = target.elts if isinstance(target, ast.Tuple) else [target]
            for name in names:
                if not (isinstance(name, ast.Name) and OFFSET.match(name.id)):
                    continue
                by_hand = isinstance(target, ast.Tuple) or isinstance(
                    value, ast.Constant | ast.BinOp | ast.UnaryOp | ast.Name
                )
                if by_hand:
                    found.append(f"{name.id} = {ast.unparse(value)}")
    return found


def test_no_offset_in_controllers_is_numbered_by_hand():
    found = {}
    for path in sorted(CONTROLLERS.glob("*.py")):
        bad = hand_numbered(ast.parse(path.read_text()))
        if bad:
            found[path.name] = bad
    assert not found


def test_the_check_finds_hand_numbered_offsets():
    src = "P_K = 17\nZD = IO_Z + NZ\nSC_A, SC_B = range(2)\nSIG = IO_Z\nP_OK = LAYOUT['k']\n"
    assert hand_numbered(ast.parse(src)) == [
        "P_K = 17",
        "ZD = IO_Z + NZ",
        "SC_A = range(2)",
        "SC_B = range(2)",
        "SIG = IO_Z",
    ]


# ------------------------------------------------------------ the addresses


def test_the_addresses_are_those_the_engine_was_built_on():
    """The computed addresses equal the hand-numbered ones they replace (the engine, the
    lanes and the golden record were built on them)."""
    from jibsway.controllers import gslqi, hosted, lqi, njit, pd, rasmc, rasmc_consistent, sliding

    assert (lay.IO_T, lay.IO_TS, lay.IO_Y, lay.IO_REF, lay.IO_U, lay.IO_Z) == (0, 1, 2, 12, 21, 24)
    assert (lay.IO_Q, lay.IO_QD, lay.IO_R, lay.IO_RD, lay.IO_RDD) == (2, 7, 12, 15, 18)
    scratch = (sliding.SC_CS, sliding.SC_MINV, sliding.SC_H, sliding.SC_GAMMA, sliding.SC_E)
    scratch += (sliding.SC_ED, sliding.SC_S, sliding.SC_V, sliding.SC_X, sliding.SC_RDD)
    assert scratch == (0, 25, 50, 55, 60, 65, 70, 75, 80, 83)
    assert sliding.N_SCRATCH == 88
    z = (rasmc.Z_LAM, rasmc.Z_F1, rasmc.Z_F2, rasmc.Z_D, rasmc.Z_M)
    assert z == (24, 29, 32, 35, 40)
    dz = (rasmc.ZD_LAM, rasmc.ZD_F1, rasmc.ZD_F2, rasmc.ZD_D, rasmc.ZD_M)
    assert dz == (41, 46, 49, 52, 57)
    assert (rasmc.SIG_S, rasmc.SIG_Z, rasmc.SCR) == (58, 63, 80)
    rc = rasmc_consistent
    assert (rc.SIG_S, rc.SIG_SIGMA, rc.SIG_V, rc.SIG_VDOT, rc.SIG_Z, rc.SCR) == (
        58,
        63,
        66,
        67,
        68,
        85,
    )
    consistent = (rc.SC_C, rc.SC_SIG, rc.SC_PS, rc.SC_R, rc.SC_T1, rc.SC_T2, rc.SC_T3, rc.SC_RHO)
    assert consistent == (88, 113, 116, 121, 126, 131, 136, 141)
    assert rc.N_SCRATCH_CONSISTENT == 144
    assert (lqi.Z0, lqi.ZD, lqi.SIG_Z) == (24, 27, 30)
    assert (gslqi.Z0, gslqi.ZD, gslqi.SIG_Z, gslqi.SIG_S) == (24, 27, 30, 33)
    assert pd.SIG_E == 24
    assert (njit.SC_STARTED, njit.SC_T_LAST, njit.SC_U_LAST, njit.SC_STATE) == (24, 25, 26, 29)
    assert (hosted.P_U, hosted.P_SIGNALS, hosted.SIG0) == (0, 3, 24)
    # rasmc's cp, counted by hand from (46)'s blocks: what engine/lanes.py reads
    cp = (rasmc.P_K, rasmc.P_MU, rasmc.P_GAM, rasmc.P_PHI1, rasmc.P_PHI2, rasmc.P_PHID)
    cp += (rasmc.P_PHIM, rasmc.P_EPS, rasmc.P_EPSF, rasmc.P_SIGN, rasmc.P_FULL, rasmc.P_ADAPT)
    assert (*cp, rasmc.P_VARIANT) == (4, 9, 14, 19, 22, 25, 30, 31, 32, 33, 34, 35, 39)
    adapt = (rasmc.P_ADAPT_GAIN, rasmc.P_ADAPT_FRICTION, rasmc.P_ADAPT_DISTURBANCE)
    assert (*adapt, rasmc.P_ADAPT_MASS) == (35, 36, 37, 38)
    assert (pd.P_KP, pd.P_KD, pd.P_GRAVITY, lay.P_NOM, lay.P_NOM_M, lay.P_NOM_G) == (
        4,
        7,
        10,
        0,
        0,
        3,
    )


def test_a_kernel_io_puts_state_derivative_signals_and_scratch_in_order():
    io = lay.KernelIo("k", state=[("s", 2)], signals=[("g", 3)], scratch=[("w", (2, 2))])
    assert (io.z["s"], io.dz["s"], io.sig["g"], io.scratch["w"]) == (24, 26, 28, 31)
    assert (io.nz, io.nsig, io.n_scratch, io.length) == (2, 3, 4, 35)
    assert io.length == lay.io_size(io.nz, io.nsig, io.n_scratch)
    assert io.local_scratch["w"] == 0


def test_every_layout_matches_its_controllers_io_length_and_cp():
    from jibsway.controllers import asrc, gslqi, hsmc, lqi, pd, rasmc, rasmc_consistent, smc

    pairs = [
        (pd, PDController()),
        (rasmc, RASMC()),
        (rasmc_consistent, RASMC(variant="consistent")),
        (smc, REGISTRY["smc"]()),
        (asrc, ASRC()),
        (hsmc, REGISTRY["hsmc"]()),
        (lqi, LQI()),
        (gslqi, REGISTRY["gslqi"]()),
    ]
    for module, ctrl in pairs:
        io = module.KERNEL_IO
        assert (io.nz, io.nsig, io.n_scratch) == (
            ctrl.n_states,
            len(ctrl.signal_names),
            ctrl.n_scratch,
        ), module.__name__
        assert io.length == ctrl.io_length
        cp_layout = getattr(module, "LAYOUT", None)
        if cp_layout is not None:
            assert ctrl.params_array().size == cp_layout.size


# ------------------------------------------------------------ what the kernels read


def compiled_kinds() -> list[Controller]:
    out: list[Controller] = [
        cls() for k, cls in REGISTRY.items() if k not in ("replay", "python", "numba", "none")
    ]
    out += [RASMC(variant="consistent"), RASMC(law="full"), RASMC(switching="sign")]
    return [c for c in out if not is_host(c)]


def generic_io(ctrl: Controller, length: int) -> np.ndarray:
    rng = np.random.default_rng(11)
    io = np.full(length, np.nan)
    io[lay.IO_T] = io[lay.IO_TS] = 0.3
    io[lay.IO_Y : lay.IO_Y + 10] = [0.5, 0.6, 0.9, 0.1, -0.1, *rng.uniform(-0.5, 0.5, 5)]
    io[lay.IO_REF : lay.IO_REF + 9] = rng.uniform(0.1, 0.9, 9)
    io[lay.IO_Z : lay.IO_Z + ctrl.n_states] = ctrl.init()
    return io


@pytest.mark.parametrize("ctrl", compiled_kinds(), ids=lambda c: f"{c.kind}-{c.io_length}")
def test_each_kernel_reads_only_its_layouts_and_writes_every_output(ctrl):
    """cp past its layout, and io's outputs and scratch, start as NaN: the kernel reads none
    of them (its outputs are finite) and writes every declared output, nothing past io."""
    from jibsway.controllers.base import declared_kernel, takes_matrices

    cp = ctrl.params_array()
    padded = np.concatenate([cp, np.full(8, np.nan)])
    io = generic_io(ctrl, ctrl.io_length + 8)
    fn = declared_kernel(type(ctrl))
    fn(*((padded, io, matrix_scratch()) if takes_matrices(fn) else (padded, io)))
    nz, nsig = ctrl.n_states, len(ctrl.signal_names)
    outputs = np.concatenate(
        [io[lay.IO_U : lay.IO_U + 3], io[lay.IO_Z + nz : lay.IO_Z + 2 * nz + nsig]]
    )
    assert np.all(np.isfinite(outputs)), outputs
    assert np.all(np.isnan(io[ctrl.io_length :]))


def run(ctrl: Controller, cp: np.ndarray, io: np.ndarray) -> np.ndarray:
    ctrl.run_kernel(cp, io)
    return io


def distinct_io(n: int) -> np.ndarray:
    """An io whose head slots hold distinct values: slot i is 0.1 + i / 97."""
    io = np.zeros(n)
    io[:24] = 0.1 + np.arange(24) / 97.0
    return io


def test_pd_reads_the_slots_its_equations_name():
    """Slots written out by hand (cp: m, Mt, J0, g, kp 4-6, kd 7-9, gravity 10; io: y 2-11,
    ref 12-20, u 21-23, signals from 24), on a cp and io of distinct values."""
    ctrl = PDController()
    cp = 1.0 + np.arange(11) / 10.0
    io = run(ctrl, cp, distinct_io(ctrl.io_length))
    y, r = io[2:12], io[12:21]
    e, ed = y[:3] - r[:3], y[5:8] - r[3:6]
    u = -cp[4:7] * e - cp[7:10] * ed
    u[2] -= cp[0] * cp[3] * math.cos(y[3]) * math.cos(y[4])
    np.testing.assert_allclose(io[21:24], u, rtol=1e-12)
    np.testing.assert_array_equal(io[24:27], e)


def test_lqr_reads_the_slots_its_equations_name():
    """cp: nominal 0-3, K (3 x 10) 4-33, gravity flag 34, m g 35."""
    ctrl = LQR()
    cp = 1.0 + np.arange(36) / 50.0
    io = run(ctrl, cp, distinct_io(ctrl.io_length))
    y, r = io[2:12], io[12:21]
    x = []
    for q, rate, ref, ref_dot in zip(y[:5], y[5:], [*r[:3], 0, 0], [*r[3:6], 0, 0], strict=True):
        x += [q - ref, rate - ref_dot]
    u = -cp[4:34].reshape(3, 10) @ np.array(x)
    u[2] -= cp[35]
    np.testing.assert_allclose(io[21:24], u, rtol=1e-12)


def test_lqi_reads_the_slots_its_equations_name():
    """cp: nominal 0-3, K (3 x 13) 4-42, u0 43-45, U_ff (3 x 3) 46-54, u_max 55-57;
    io: z 24-26, dz 27-29, signals 30-32."""
    ctrl = LQI()
    cp = 1.0 + np.arange(58) / 80.0
    cp[55:58] = np.inf  # no anti-windup
    io = run(ctrl, cp, distinct_io(ctrl.io_length))
    y, r, z = io[2:12], io[12:21], io[24:27]
    x = []
    for q, rate, ref, ref_dot in zip(y[:5], y[5:], [*r[:3], 0, 0], [*r[3:6], 0, 0], strict=True):
        x += [q - ref, rate - ref_dot]
    u = cp[43:46] + cp[46:55].reshape(3, 3) @ r[6:9] - cp[4:43].reshape(3, 13) @ [*x, *z]
    np.testing.assert_allclose(io[21:24], u, rtol=1e-12)
    np.testing.assert_array_equal(io[27:30], y[:3] - r[:3])
    np.testing.assert_array_equal(io[30:33], z)


def test_asrc_reads_the_slots_its_equations_name():
    """cp: nominal 0-3, kp 4-6, kd 7-9, k_swing 10-12, Gamma_alpha 13-14, Gamma_x 15-16,
    Gamma_l 17, epsilon 18-19, target 20-22, m g 23; io: z 24-28, dz 29-33."""
    ctrl = ASRC()
    cp = 1.0 + np.arange(24) / 30.0
    io = run(ctrl, cp, distinct_io(ctrl.io_length))
    q, qd, w = io[2:7], io[7:12], io[24:29]
    swing = qd[3] ** 2 + qd[4] ** 2
    eta = [math.tanh(qd[0] / cp[18]), abs(qd[0]) * qd[0]]
    eta += [math.tanh(qd[1] / cp[19]), abs(qd[1]) * qd[1]]
    u0 = -cp[4] * (q[0] - cp[20]) - cp[7] * qd[0] + eta[0] * w[0] + eta[1] * w[1]
    u0 -= cp[10] * swing * qd[0]
    u2 = -cp[6] * (q[2] - cp[22]) - cp[9] * qd[2] - cp[23] + qd[2] * w[4]
    u2 -= cp[12] * swing * qd[2]
    np.testing.assert_allclose(io[[21, 23]], [u0, u2], rtol=1e-12)
    dz = [-cp[13] * eta[0] * qd[0], -cp[14] * eta[1] * qd[0], -cp[15] * eta[2] * qd[1]]
    dz += [-cp[16] * eta[3] * qd[1], -cp[17] * qd[2] * qd[2]]
    np.testing.assert_allclose(io[29:34], dz, rtol=1e-12)


# ------------------------------------------------------------ kinds and the dispatch


def test_the_dispatch_file_is_generated_from_the_kinds():
    assert registry.DISPATCH_FILE.read_text() == registry.dispatch_source(), (
        "regenerate it: python -m jibsway.controllers.registry"
    )


def test_the_registry_is_every_kind_of_the_package_in_the_listed_order():
    assert list(REGISTRY) == [
        "none",
        "replay",
        "pd",
        "rasmc",
        "smc",
        "lqr",
        "asrc",
        "hsmc",
        "lqi",
        "gslqi",
        "operator",
        "mpc",
        "python",
        "numba",
    ]
    assert {cls.kind_id for cls in REGISTRY.values()} == set(kinds.KIND_IDS.values())


TMP_KIND = """
from dataclasses import dataclass

import numpy as np

from jibsway._jit import kernel
from jibsway.controllers.base import Controller
from jibsway.controllers.dispatch import DISPATCHED
from jibsway.controllers.layout import IO_Q, IO_U, KernelIo, ParamLayout

LAYOUT = ParamLayout(("gain", 3, "per axis"), owner="tmp.cp")
P_GAIN = LAYOUT["gain"]
KERNEL_IO = KernelIo("tmp", signals=[("q", 3, "the actuated coordinates")])
SIG_Q = KERNEL_IO.sig["q"]


@dataclass(frozen=True)
class TmpController(Controller):
    kind = "tmp"
    kind_id = 14
    kernel = "tmp_eval"

    @property
    def signal_names(self):
        return ("q_alpha", "q_x", "q_l")

    def params_array(self):
        return LAYOUT.pack(gain=(1.0, 2.0, 3.0))


@kernel
def tmp_eval(cp: np.ndarray, io: np.ndarray) -> None:
    for i in range(3):
        io[IO_U + i] = -cp[P_GAIN + i] * io[IO_Q + i]
        io[SIG_Q + i] = io[IO_Q + i]
"""


def load(name: str, path: Path) -> object:
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def test_a_kind_in_a_module_of_its_own_runs_through_a_generated_dispatch(tmp_path, monkeypatch):
    """A kind declared in one new module (its class and kernel) gets its branch from the
    generator, and the generated dispatch, compiled, runs it (also under a residual).
    The package's own dispatch file is static (numba compiles it): a kind added to the
    package takes ``python -m jibsway.controllers.registry`` to get its branch; until then
    a scenario's controller of that kind is refused, and the dispatch commands NaN for an id
    it has no branch for (the run stops as non-finite, never runs as kind none)."""
    monkeypatch.setattr(kinds, "TMP", 14, raising=False)
    monkeypatch.delitem(sys.modules, "jibsway.controllers.tmp_kind", raising=False)
    monkeypatch.delitem(sys.modules, "jibsway.controllers.tmp_dispatch", raising=False)
    (tmp_path / "tmp_kind.py").write_text(textwrap.dedent(TMP_KIND))
    mod = load("jibsway.controllers.tmp_kind", tmp_path / "tmp_kind.py")
    cls = mod.TmpController  # type: ignore[attr-defined]
    with pytest.raises(RuntimeError, match=r"\['tmp'\] have no branch"):
        registry.check_dispatch({"tmp": cls}, DISPATCHED)
    monkeypatch.setitem(REGISTRY, "tmp", cls)
    with pytest.raises(RuntimeError, match=r"python -m jibsway\.controllers\.registry"):
        make_controller("tmp", {}, PlantParams())
    source = registry.dispatch_source({"none": REGISTRY["none"], "tmp": cls})
    assert "from .tmp_kind import tmp_eval\n" in source
    assert "    if base == kinds.TMP:\n        tmp_eval(cp, io)\n" in source
    (tmp_path / "tmp_dispatch.py").write_text(source)
    dispatch = load("jibsway.controllers.tmp_dispatch", tmp_path / "tmp_dispatch.py")
    ctrl = cls()
    cp = ctrl.params_array()
    io = distinct_io(ctrl.io_length)
    dispatch.controller_eval(14, cp, io, matrix_scratch())  # type: ignore[attr-defined]
    q = io[2:5]
    np.testing.assert_array_equal(io[21:24], -np.array([1.0, 2.0, 3.0]) * q)
    np.testing.assert_array_equal(io[24:27], q)
    out = ctrl.evaluate(0.0, io[2:12], io[12:21], np.zeros(0))
    np.testing.assert_array_equal(out.u, io[21:24])
    residual = distinct_io(ctrl.io_length)
    with_residual = np.concatenate([cp, [0.5, -0.25, 2.0]])
    dispatch.controller_eval(  # type: ignore[attr-defined]
        kinds.RESIDUAL_OFFSET + 14, with_residual, residual, matrix_scratch()
    )
    np.testing.assert_array_equal(residual[21:24], io[21:24] + np.array([0.5, -0.25, 2.0]))
    unknown = distinct_io(ctrl.io_length)  # pd has no branch in this dispatch
    dispatch.controller_eval(kinds.PD, cp, unknown, matrix_scratch())  # type: ignore[attr-defined]
    assert np.all(np.isnan(unknown[21:24]))


def imports_within(package: Path) -> dict[str, set[str]]:
    """Module -> the modules of ``package`` it imports (at the top or inside a function)."""
    names = {p.stem for p in package.glob("*.py")}
    graph: dict[str, set[str]] = {}
    for path in package.glob("*.py"):
        found: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.level == 1:
                if node.module is None:
                    found |= {a.name for a in node.names if a.name in names}
                else:
                    found.add(node.module.split(".")[0])
        graph[path.stem] = found - {path.stem}
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    out, done = [], set()

    def visit(node: str, path: list[str]) -> None:
        if node in path:
            out.append([*path[path.index(node) :], node])
            return
        if node in done:
            return
        for nxt in sorted(graph.get(node, ())):
            visit(nxt, [*path, node])
        done.add(node)

    for node in sorted(graph):
        visit(node, [])
    return out


def test_no_import_circle_in_controllers():
    """Not even through a function-level import (base once imported the dispatch lazily)."""
    assert cycles(imports_within(CONTROLLERS)) == []
    assert cycles({"base": {"dispatch"}, "dispatch": {"pd"}, "pd": {"base"}}) == [
        ["base", "dispatch", "pd", "base"]
    ]
