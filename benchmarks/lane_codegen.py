"""Experiment: generate the lane form of a controller kernel from its scalar source, and
time it against the scalar kernel called once per lane (what engine/lanes.py's generic path
does) on the same inputs.

The rewrite (:func:`lane_form`) takes the kernel's source, turns every ``a[i]`` of its
array arguments into ``a[i * LANES + lane]`` (structure of arrays, an unsigned index as
engine/lanes.py uses, so that LLVM vectorizes) and wraps the body in a loop over the lanes.
It serves kernels that index only their array arguments (``lqr_eval``); kernels that call
helpers on arrays (``cm`` matrices, the shared sine table) would need those rewritten too.

Run from the repository root: ``python benchmarks/lane_codegen.py``.
"""

from __future__ import annotations

import ast
import inspect
import statistics
import textwrap
import time

import numba
import numpy as np

LANES = 16


class _ToLanes(ast.NodeTransformer):
    def __init__(self, arrays: set[str]) -> None:
        self.arrays = arrays

    def visit_Subscript(self, node: ast.Subscript) -> ast.AST:
        self.generic_visit(node)
        if isinstance(node.value, ast.Name) and node.value.id in self.arrays:
            flat = ast.BinOp(
                ast.BinOp(node.slice, ast.Mult(), ast.Name("LANES", ast.Load())),
                ast.Add(),
                ast.Name("lane", ast.Load()),
            )
            node.slice = ast.Call(
                ast.Attribute(ast.Name("np", ast.Load()), "uint64", ast.Load()), [flat], []
            )
        return node


def lane_form(fn: object) -> object:
    """The lane-loop form of the scalar kernel ``fn`` (a numba dispatcher): ``name(args...,
    nl)`` evaluates lanes ``0 .. nl - 1`` of structure-of-arrays arguments."""
    py = fn.py_func  # type: ignore[attr-defined]
    tree = ast.parse(textwrap.dedent(inspect.getsource(py)))
    func = tree.body[0]
    assert isinstance(func, ast.FunctionDef)
    func.decorator_list = []
    func.returns = None
    arrays = {a.arg for a in func.args.args}
    for a in func.args.args:
        a.annotation = None
    func = _ToLanes(arrays).visit(func)
    func.args.args.append(ast.arg("nl"))
    loop = ast.For(
        ast.Name("lane", ast.Store()),
        ast.Call(ast.Name("range", ast.Load()), [ast.Name("nl", ast.Load())], []),
        func.body,
        [],
    )
    func.body = [loop]
    func.name = py.__name__ + "_lanes"
    ast.fix_missing_locations(tree)
    scope = {**py.__globals__, "LANES": LANES, "np": np}
    exec(compile(tree, f"<lanes of {py.__name__}>", "exec"), scope)
    return numba.njit(error_model="numpy", nogil=True)(scope[func.name])


def main() -> int:
    from pathlib import Path

    from jibsway.controllers.lqr import lqr_eval
    from jibsway.scenario import load

    fig2 = Path(__file__).resolve().parents[1] / "scenarios" / "paper" / "fig2.toml"
    sc = load(fig2, ["controller.kind='lqr'"])
    ctrl = sc.system.controller
    cp1 = ctrl.params_array()
    nio = ctrl.io_length
    rng = np.random.default_rng(1)
    io_aos = rng.normal(size=(LANES, nio))
    cp_aos = np.stack([cp1 * (1 + 0.01 * i) for i in range(LANES)])
    io_soa = np.ascontiguousarray(io_aos.T).ravel()
    cp_soa = np.ascontiguousarray(cp_aos.T).ravel()
    lanes_fn = lane_form(lqr_eval)

    @numba.njit(nogil=True)
    def per_lane(reps: int, cp: np.ndarray, io: np.ndarray) -> None:
        for _ in range(reps):
            for lane in range(io.shape[0]):
                lqr_eval(cp[lane], io[lane])

    @numba.njit(nogil=True)
    def generated(reps: int, cp: np.ndarray, io: np.ndarray, nl: np.ndarray) -> None:
        for _ in range(reps):
            lanes_fn(cp, io, nl.shape[0])

    nl = np.zeros(LANES)
    per_lane(1, cp_aos, io_aos)
    generated(1, cp_soa, io_soa, nl)
    got = io_soa.reshape(nio, LANES).T
    assert np.array_equal(got[:, 21:24], io_aos[:, 21:24]), "the two forms disagree"
    reps = 200_000
    a, b = [], []
    for _ in range(5):
        t0 = time.thread_time()
        per_lane(reps, cp_aos, io_aos)
        a.append(time.thread_time() - t0)
        t0 = time.thread_time()
        generated(reps, cp_soa, io_soa, nl)
        b.append(time.thread_time() - t0)
    ns_a = 1e9 * statistics.median(a) / (reps * LANES)
    ns_b = 1e9 * statistics.median(b) / (reps * LANES)
    print(f"lqr_eval, ns per lane and evaluation: scalar kernel per lane {ns_a:.1f}, "
          f"generated lane form {ns_b:.1f} ({ns_a / ns_b:.1f}x)")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
