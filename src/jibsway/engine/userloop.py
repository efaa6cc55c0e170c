"""A copy of the compiled RK4 loop with a user's ``@njit`` controller compiled into it.

The engine's kernels reach the controllers through one global name,
:func:`~jibsway.controllers.dispatch.controller_eval`, looked up when numba compiles
them.  For ``kind = "numba"`` (:mod:`jibsway.controllers.njit`) this module builds, per
user function, a new dispatch that calls that function for kind id 11 (and the built-in
dispatch otherwise), and recompiles every kernel of :mod:`jibsway.engine.rk4` that
reaches ``controller_eval``, from the same bytecode, with a namespace in which that name
(and the copied kernels' own names) mean the copies.  No source is duplicated, and the
loop is the engine's: the user's function is a direct call in it, which LLVM may inline,
as the built-in kernels are.

What it relies on (for whoever changes the loop): the kernels of :mod:`.rk4` call the
dispatch by the global name ``controller_eval(kind, cp, io, cm)`` (directly or through
each other), and the entry points are named ``run_rk4`` and ``log_final``; a kernel that
reaches the dispatch from another module would need that module copied the same way.

The copies are compiled once per function and cached on disk with the engine's kernels
(:mod:`jibsway._jit`), each under its own name: the kernel's name plus a hash of the
user's function (its bytecode, constants and module file).  So the first run of a new or
edited function pays the engine's compile time, later processes load it.  As with numba's
own cache, an edit of another module the function calls is not noticed.
"""

from __future__ import annotations

import contextlib
import hashlib
import inspect
import threading
import types
from pathlib import Path
from typing import Any

import numba

from .._jit import kernel
from ..controllers.dispatch import controller_eval
from ..controllers.njit import NUMBA_KIND_ID, NumbaController, user_eval_factory
from . import rk4

_LOCK = threading.Lock()
_COPIES: dict[int, tuple[Any, types.SimpleNamespace]] = {}


def _reaching(module: types.ModuleType, name: str) -> list[str]:
    """The numba kernels of ``module`` that call ``name``, directly or through each other."""
    kernels = {
        k: v
        for k, v in vars(module).items()
        if isinstance(v, numba.core.registry.CPUDispatcher)
        and v.py_func.__module__ == module.__name__
    }
    found: set[str] = set()
    frontier = {name}
    while frontier:
        new = {
            k
            for k, v in kernels.items()
            if k not in found and frontier & set(v.py_func.__code__.co_names)
        }
        found |= new
        frontier = new
    return sorted(found)


def _tag(fn: Any) -> str:
    """A hash of the user's function: its bytecode, constants and module file."""
    py = getattr(fn, "py_func", fn)
    digest = hashlib.sha256()
    digest.update(py.__code__.co_code)
    digest.update(repr(py.__code__.co_consts).encode())
    digest.update(f"{py.__module__}.{py.__qualname__}".encode())
    with contextlib.suppress(OSError, TypeError):
        digest.update(Path(inspect.getfile(py)).read_bytes())
    return digest.hexdigest()[:16]


def _copy(dispatcher: Any, namespace: dict[str, Any], tag: str) -> Any:
    py = dispatcher.py_func
    fn = types.FunctionType(py.__code__, namespace, py.__name__, py.__defaults__, py.__closure__)
    # its own name in numba's disk cache, per user function (the cache keys by name)
    fn.__qualname__ = f"{py.__qualname__}__numba_{tag}"
    fn.__doc__ = py.__doc__
    return kernel(fn, inline=dispatcher.targetoptions.get("inline") == "always")


def loop_kernels(controller: Any) -> Any:
    """``run_rk4`` and ``log_final`` for ``controller``: :mod:`.rk4` itself for every kind
    but ``numba``, whose copies (see the module docstring) are built on first use."""
    if not isinstance(controller, NumbaController):
        return rk4
    fn = controller.fn
    with _LOCK:
        hit = _COPIES.get(id(fn))
        if hit is not None and hit[0] is fn:
            return hit[1]
        tag = _tag(fn)
        user_eval = user_eval_factory(fn)
        options = {k: v for k, v in controller_eval.targetoptions.items() if k != "nopython"}

        def dispatch(kind: int, cp: Any, io: Any, cm: Any) -> None:
            if kind == NUMBA_KIND_ID:
                user_eval(cp, io)
            else:
                controller_eval(kind, cp, io, cm)

        namespace = dict(vars(rk4))
        namespace["controller_eval"] = numba.njit(**options)(dispatch)
        for name in _reaching(rk4, "controller_eval"):
            namespace[name] = _copy(getattr(rk4, name), namespace, tag)
        copies = types.SimpleNamespace(
            run_rk4=namespace["run_rk4"], log_final=namespace["log_final"]
        )
        _COPIES[id(fn)] = (fn, copies)
        return copies
