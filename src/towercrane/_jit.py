"""One place that decides how towercrane's kernels are compiled and cached.

numba's on-disk cache checks only the source file that defines a function.  The engine
calls kernels defined in other files, so an edit to a controller would leave a stale
compiled engine behind.  Every towercrane kernel is therefore cached in a folder keyed by
a hash of the whole package's source: any change anywhere gives a fresh cache.
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Callable
from functools import lru_cache
from pathlib import Path
from typing import Any, TypeVar

import numba
from numba.core import config as numba_config

F = TypeVar("F", bound=Callable[..., Any])

_PACKAGE_DIR = Path(__file__).resolve().parent


@lru_cache(maxsize=1)
def source_hash() -> str:
    """Short hash of every ``.py`` file of the package (names and contents)."""
    digest = hashlib.sha256()
    for path in sorted(_PACKAGE_DIR.rglob("*.py")):
        digest.update(str(path.relative_to(_PACKAGE_DIR)).encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


@lru_cache(maxsize=1)
def cache_dir() -> str:
    """The folder that holds towercrane's compiled kernels."""
    base = os.environ.get("NUMBA_CACHE_DIR")
    if base:
        root = Path(base) / "towercrane"
    else:
        xdg = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
        root = Path(xdg) / "towercrane" / "numba"
    return str(root / f"{numba.__version__}-{source_hash()}")


def kernel(fn: F | None = None, *, inline: bool = False) -> Any:
    """Compile ``fn`` in nopython mode with on-disk caching in :func:`cache_dir`.

    Kernels are compiled without numba's reference-counted runtime (NRT).  Measured with
    perf on the engine: with the runtime, 53 % of a run went to the atomic increments and
    decrements of array reference counts that numba emits at calls and branches; without
    it a stage costs about a third.  The price is that kernels cannot allocate arrays:
    callers pass every buffer in (see :func:`towercrane.engine.rk4.workspace`).

    ``inline=True`` inlines at numba's IR level: worth it for the small per-stage kernels
    of the plant and engine (8.5 ms instead of 13 ms per run), not for controllers, whose
    copies in every caller made the engine take 41 s instead of 8 s to compile.
    """
    if fn is None:
        return lambda f: kernel(f, inline=inline)
    options: dict[str, Any] = {
        "cache": True,
        "nogil": True,
        "error_model": "numpy",
        "inline": "always" if inline else "never",
    }
    njit: Any = numba.njit
    previous = getattr(numba_config, "CACHE_DIR", "")
    setattr(numba_config, "CACHE_DIR", cache_dir())  # noqa: B010 (numba reads it at decoration)
    try:
        try:
            dispatcher = njit(**options, _nrt=False)(fn)
        except (KeyError, TypeError, ValueError):  # a numba without the private option: slower
            dispatcher = njit(**options)(fn)
    finally:
        setattr(numba_config, "CACHE_DIR", previous)  # noqa: B010
    return dispatcher
