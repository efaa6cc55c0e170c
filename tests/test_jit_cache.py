"""The exact lane build (``JIBSWAY_LANES_EXACT=1``) keeps the lanes' kernels in a folder of
their own and shares every other compiled kernel with the plain build; a kernel loaded from
the cache needs none of numba's registries, and a compile after it still works."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

import jibsway
from jibsway import _jit

SRC = Path(jibsway.__file__).resolve().parent


def _reads_the_flag(path: Path) -> bool:
    """Whether the module at ``path`` names the flag or the function that reads it, in its
    code or in the source it writes (engine/lanegen.py's generated modules read it)."""
    text = path.read_text()
    return "lanes_exact" in text or "JIBSWAY_LANES_EXACT" in text


def test_only_the_lane_modules_read_the_exact_flag():
    """A kernel outside LANE_MODULES that changed with the flag would be cached once for
    both builds: the shared folder is safe only while no other module reads it."""
    readers = set()
    for path in SRC.rglob("*.py"):
        if _reads_the_flag(path):
            rel = path.relative_to(SRC.parent).with_suffix("")
            readers.add(".".join(rel.parts))
    assert readers - {"jibsway._jit"} == set(_jit.LANE_MODULES)


_PROBE = """
import json
from jibsway._jit import cache_dir
from jibsway.controllers import kinds
from jibsway.controllers.dispatch import controller_eval
from jibsway.engine import lanegen, lanes, rk4
from jibsway.model import rhs
lqr = lanegen.lane_kernel(controller_eval, lanes.CONTROLLER_SHAPES, {"kind": kinds.LQR}, 16)
print(json.dumps({
    "folder": cache_dir(),
    "lanes": lanes._th._cache._path,
    "generated": lqr._cache._path,
    "rk4": rk4.run_rk4._cache._path,
    "model": rhs.plant_rhs._cache._path,
}))
"""


def _folders(tmp_path: Path, exact: bool) -> dict[str, str]:
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}
    env.pop("JIBSWAY_LANES_EXACT", None)
    if exact:
        env["JIBSWAY_LANES_EXACT"] = "1"
    out = subprocess.run(
        [sys.executable, "-c", _PROBE], env=env, capture_output=True, text=True, timeout=300
    )
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.splitlines()[-1])


def test_the_exact_build_shares_the_plain_kernels_and_keeps_its_lanes_apart(tmp_path):
    plain = _folders(tmp_path, exact=False)
    exact = _folders(tmp_path, exact=True)
    assert exact["folder"] == plain["folder"] + "-exact"
    assert plain["lanes"] == plain["generated"] == plain["rk4"] == plain["model"] == plain["folder"]
    assert exact["lanes"] == exact["generated"] == exact["folder"]
    assert exact["rk4"] == exact["model"] == plain["folder"]


LOADS_THEN_COMPILES = """
import sys
sys.path.insert(0, sys.argv[1])
import numpy as np
import numba
import tiny
r = tiny.norm(np.array([3.0, 4.0]))  # from the disk cache on the second run
hits = sum(tiny.norm.stats.cache_hits.values())
registries = "numba.np.arraymath" in sys.modules
# a compile after the load: numba's registries are loaded then, by the compile itself
dot = numba.njit(lambda a, b: np.dot(a, b) + np.sin(a[0]))(np.ones(3), np.arange(3.0))
print(r, hits, registries, dot)
"""
NORM = """
import numpy as np
from jibsway._jit import kernel

@kernel
def norm(v):  # no array made: kernels run without numba's runtime
    s = 0.0
    for x in v:
        s += x * x
    return np.sqrt(s)
"""


def test_a_kernel_from_the_cache_loads_without_the_registries_and_a_compile_after_works(
    tmp_path,
):
    # loading a compiled kernel skips numba's refresh of its CPU target (its typing and
    # lowering registries, which import scipy.linalg); compiling later still refreshes it
    mod = tmp_path / "mod"
    mod.mkdir()
    (mod / "tiny.py").write_text(NORM)
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    runs = [
        subprocess.run(
            [sys.executable, "-c", LOADS_THEN_COMPILES, str(mod)],
            capture_output=True,
            text=True,
            timeout=300,
            env=env,
        )
        for _ in range(2)
    ]
    for proc in runs:
        assert proc.returncode == 0, proc.stderr
    compiled, loaded = (proc.stdout.split() for proc in runs)
    assert compiled[:3] == ["5.0", "0", "True"]  # the first run compiles
    assert loaded[:3] == ["5.0", "1", "False"]
    # 0 + 1 + 2 + sin(1): the C library's sin in the kernel, numpy's here, within an ulp
    for out in (compiled, loaded):
        assert abs(float(out[3]) - (3.0 + np.sin(1.0))) <= 1e-15 * 4.0
