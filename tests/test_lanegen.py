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
