"""Benchmark of the generated lane forms (engine/lanegen.py): per compiled controller kind,
the kind's lane form (generated from the dispatch with the kind written in) on a block of
``LANES`` lanes against the scalar dispatch called once per lane (what the lanes' generic
path did before), on the same inputs, one thread, CPU time, medians.

Run from the repository root: ``python benchmarks/lane_codegen.py [kind ...]``.
"""

from __future__ import annotations

import statistics
import sys
import time
from pathlib import Path

import numba
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
FIG2 = ROOT / "scenarios" / "paper" / "fig2.toml"


def main(argv: list[str]) -> int:
    sys.path.insert(0, str(ROOT / "src"))
    from jibsway.controllers import REGISTRY
    from jibsway.controllers.dispatch import controller_eval
    from jibsway.controllers.layout import IO_REF, IO_Y, IO_Z
    from jibsway.controllers.registry import declared_kernel_name
    from jibsway.engine import lanegen, lanes
    from jibsway.engine.contract import make_model
    from jibsway.model.kernels import matrix_scratch
    from jibsway.scenario import load

    L = lanes.LANES
    names = argv or sorted(
        k for k, c in REGISTRY.items() if declared_kernel_name(c) and k != "replay"
    )

    @numba.njit(nogil=True)
    def per_lane(reps: int, kind: int, cp: np.ndarray, io: np.ndarray, cm: np.ndarray) -> None:
        for _ in range(reps):
            for lane in range(io.shape[0]):
                controller_eval(kind, cp[lane], io[lane], cm[lane])

    rows = []
    for name in names:
        sc = load(FIG2, [f"controller.kind='{name}'"])
        m = make_model(sc.system, sc.options)
        kind = int(m.ctrl_kind)
        nz = int(m.init_z.size)
        rng = np.random.default_rng(1)
        io = np.zeros((L, max(int(m.ctrl_nio), 1)))
        io[:, IO_Y : IO_Y + 10] = [0.2, 0.5, 0.9, 0.02, -0.03, 0.1, 0.2, -0.1, 0.05, 0.04]
        io[:, IO_Y : IO_Y + 10] += 0.05 * rng.normal(size=(L, 10))
        io[:, IO_REF : IO_REF + 9] = 0.3 * rng.normal(size=(L, 9))
        io[:, IO_Z : IO_Z + nz] = m.init_z
        cp = np.stack([m.ctrl_params * (1.0 + 0.002 * i) for i in range(L)])
        cm = np.stack([matrix_scratch() for _ in range(L)])
        soa = [np.ascontiguousarray(a.reshape(L, -1).T).ravel() for a in (cp, io, cm)]
        fn = lanegen.lane_kernel(controller_eval, lanes.CONTROLLER_SHAPES, {"kind": kind}, L)

        @numba.njit(nogil=True)
        def generated(reps: int, cp: np.ndarray, io: np.ndarray, cm: np.ndarray, nl: int) -> None:
            for _ in range(reps):
                fn(cp, io, cm, nl)  # noqa: B023 (compiled in this iteration)

        per_lane(1, kind, cp, io, cm)
        generated(1, *soa, L)
        reps = 20_000
        a, b = [], []
        for _ in range(5):
            t0 = time.thread_time()
            per_lane(reps, kind, cp, io, cm)
            a.append(time.thread_time() - t0)
            t0 = time.thread_time()
            generated(reps, *soa, L)
            b.append(time.thread_time() - t0)
        ns_a = 1e9 * statistics.median(a) / (reps * L)
        ns_b = 1e9 * statistics.median(b) / (reps * L)
        rows.append((name, ns_a, ns_b))
        print(
            f"{name:6s} ns per lane and evaluation: scalar dispatch per lane {ns_a:7.1f}, "
            f"generated lane form {ns_b:7.1f} ({ns_a / ns_b:4.1f}x)",
            flush=True,
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
