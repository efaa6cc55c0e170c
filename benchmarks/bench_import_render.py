"""Benchmark: what the gymnasium registration costs `import jibsway`, and a render frame.

Medians over fresh processes (imports) and over frames (render), each beside the usual
way of doing the job in the same run:

- ``import jibsway`` (with the registration hook) against ``import gymnasium``, what an
  eager registration in ``jibsway/__init__.py`` would add to every import;
- the hook module's own import time (``python -X importtime``);
- one ``render_mode="rgb_array"`` frame of the environment (a full redraw of the figure)
  against one frame of ``jibsway animate`` (only what moves is redrawn).

Run: ``python benchmarks/bench_import_render.py`` (add ``--quick`` for fewer repeats).
"""

from __future__ import annotations

import statistics
import subprocess
import sys
import time

QUICK = "--quick" in sys.argv
N_IMPORT = 5 if QUICK else 15
N_FRAMES = 10 if QUICK else 40


def fresh(code: str) -> float:
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return float(out.stdout.strip().splitlines()[-1])


def timed_import(module: str) -> float:
    return fresh(
        f"import time; t = time.perf_counter(); import {module}; print(time.perf_counter() - t)"
    )


def hook_self_time() -> float:
    """Microseconds of ``jibsway._gym_hook`` itself, from ``-X importtime``."""
    proc = subprocess.run(
        [sys.executable, "-X", "importtime", "-c", "import jibsway"],
        capture_output=True,
        text=True,
        check=True,
    )
    for line in proc.stderr.splitlines():
        if line.rstrip().endswith("jibsway._gym_hook"):
            return float(line.split("|")[1])
    raise RuntimeError("jibsway._gym_hook not in the import log")


def render_frames() -> tuple[float, float]:
    import gymnasium
    import numpy as np

    import jibsway  # noqa: F401  (registers the id)
    from jibsway.view.animate import CraneFigure
    from jibsway.view.data import ViewRun

    env = gymnasium.make("jibsway/TowerCrane-v0", base_controller="pd", render_mode="rgb_array")
    env.reset(seed=0)
    env.render()  # the figure is made once per environment
    times = []
    for _ in range(N_FRAMES):
        for _ in range(5):
            env.step(np.zeros(3))
        t = time.perf_counter()
        env.render()
        times.append(time.perf_counter() - t)
    env.close()
    inner = env.unwrapped
    k = inner._k
    run = ViewRun("pd", np.arange(k + 1) * 0.001, inner._out_x[: k + 1, :5], inner._out_u[: k + 1])
    scene = CraneFigure([run.downsample(50.0)], "pd", (0.0, 15.0))
    blit = []
    for now in np.linspace(0.0, k * 0.001, N_FRAMES):
        t = time.perf_counter()
        scene.frame(float(now))
        blit.append(time.perf_counter() - t)
    scene.close()
    return statistics.median(times), statistics.median(blit)


def main() -> None:
    tc = statistics.median(timed_import("jibsway") for _ in range(N_IMPORT))
    gym = statistics.median(timed_import("gymnasium") for _ in range(N_IMPORT))
    hook = statistics.median(hook_self_time() for _ in range(N_IMPORT))
    frame, blit = render_frames()
    print(f"import jibsway (with the hook), median of {N_IMPORT}: {tc * 1e3:.1f} ms")
    print(f"import gymnasium (an eager registration would add it): {gym * 1e3:.1f} ms")
    print(f"the hook module's own import: {hook:.0f} us")
    print(f"env.render() rgb_array frame, median of {N_FRAMES}: {frame * 1e3:.1f} ms")
    print(f"jibsway animate frame (blitted), median of {N_FRAMES}: {blit * 1e3:.1f} ms")


if __name__ == "__main__":
    main()
