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
reaches the dispatch from another module would need that module copied the same way.  The
kernels that never reach it (the plant's right-hand side of :mod:`jibsway.model.rhs`, the
step of :mod:`.tableau`, the checks of :mod:`.checks`) are the engine's own, not copied.

A call of the user's function that raises (any exception but ``KeyboardInterrupt``; an
index out of range included, since the function runs bounds-checked) unwinds the compiled
loop into :class:`GuardedLoop`, which turns it into the status ``controller_failed``: the
run keeps its samples up to the failed call, whose logged input is the previous command
(the drives hold it), as on the host path (:mod:`.host`).  A chunk that ends on a control
sample evaluates the function there at once (the next chunk, or the final log, gets the
same command back, see :func:`~jibsway.controllers.njit.user_eval_factory`): so a failure
at the final sample, which only the final log would meet, is a status too.

The copies are compiled once per function and cached on disk with the engine's kernels
(:mod:`jibsway._jit`), each under its own name: the kernel's name plus the function's tag
(:func:`user_kernels`: a hash of its bytecode, constants and module file).  So the first
run of a new or edited function pays the engine's compile time, later processes load it.
As with numba's own cache, an edit of another module the function calls is not noticed.
The lanes (:mod:`jibsway.engine.lanes`) compile the same dispatch into their loop and name
their copies by the same tag.
"""

from __future__ import annotations

import contextlib
import hashlib
import inspect
import math
import threading
import types
from pathlib import Path
from typing import Any, NamedTuple

import numba

from .._jit import kernel
from ..controllers.base import IO_REF, IO_T, IO_TS, IO_Y, IO_Z
from ..controllers.dispatch import controller_eval
from ..controllers.njit import NUMBA_KIND_ID, NumbaController, user_eval_factory
from . import rk4
from .contract import C_UCMD, CraneData, CraneModel
from .host import host_sample
from .status import STATUS_CONTROLLER, STATUS_OK, note_controller_failure

_LOCK = threading.Lock()
_COPIES: dict[int, tuple[Any, types.SimpleNamespace]] = {}
_USER: dict[int, tuple[Any, UserKernels]] = {}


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


def _hash(fn: Any) -> str:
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
    fn.__qualname__ = f"{py.__qualname__}__{tag}"
    fn.__doc__ = py.__doc__
    options = dispatcher.targetoptions
    return kernel(
        fn,
        inline=options.get("inline") == "always",
        force_inline=bool(options.get("forceinline", False)),
    )


class GuardedLoop:
    """``run_rk4`` and ``log_final`` of a copy, the user's exceptions made a status.

    ``run_rk4`` returns ``(STATUS_CONTROLLER, k)`` when the call at sample ``k`` raised,
    with ``d.fail = [t_k, ticket, nan]`` (the ticket finds the sentence, see
    :func:`~jibsway.engine.status.note_controller_failure`).
    """

    def __init__(self, copies: types.SimpleNamespace, label: str) -> None:
        self._copies = copies
        self._label = label

    def run_rk4(self, k_begin: int, k_end: int, m: CraneModel, d: CraneData) -> tuple[int, int]:
        try:
            status, last = self._copies.run_rk4(k_begin, k_end, m, d)
            if status == STATUS_OK and k_end % m.opt_control_every == 0:
                self._sample(k_end, m, d)
        except KeyboardInterrupt:
            raise
        except BaseException as exc:  # SystemExit from a user's function is its failure too
            return self._failed(exc, m, d)
        return status, last

    def log_final(self, k: int, m: CraneModel, d: CraneData) -> int:
        return int(self._copies.log_final(k, m, d))

    def _sample(self, k: int, m: CraneModel, d: CraneData) -> None:
        """Evaluate the function at sample ``k`` with the inputs :func:`.rk4.control` gives
        it there (the next evaluation at ``k`` gets this command back)."""
        t = k * m.opt_dt
        host_sample(k, t, m, d)
        io = d.ws.io
        io[IO_T] = t
        io[IO_TS] = t
        io[IO_Y : IO_Y + 10] = d.ws.y
        io[IO_REF : IO_REF + 9] = d.ws.buf9
        self._copies.user_eval(m.ctrl_params, io)

    def _failed(self, exc: BaseException, m: CraneModel, d: CraneData) -> tuple[int, int]:
        io = d.ws.io
        t = float(io[IO_TS])  # the failed call's sample time, k dt
        # the final log's evaluation at t gets the previous command: the drives hold it
        io[IO_Z] = 1.0
        io[IO_Z + 1] = t
        io[IO_Z + 2 : IO_Z + 5] = d.carry[C_UCMD : C_UCMD + 3]
        text = str(exc).splitlines()[0] if str(exc) else ""
        what = f"{type(exc).__name__}: {text[:300]}" if text else type(exc).__name__
        ticket = note_controller_failure(f"controller {self._label} failed: {what}")
        d.fail[0], d.fail[1], d.fail[2] = t, float(ticket), math.nan
        return STATUS_CONTROLLER, round(t / m.opt_dt)


def loop_kernels(controller: Any) -> Any:
    """``run_rk4`` and ``log_final`` for ``controller``: :mod:`.rk4` itself for every kind
    but ``numba``, whose copies (see the module docstring) are built on first use, in a
    :class:`GuardedLoop`."""
    if not isinstance(controller, NumbaController):
        return rk4
    return GuardedLoop(_copies(controller.fn), controller.label())


class UserKernels(NamedTuple):
    """What every loop that runs a user's function compiles it through."""

    tag: str
    """``numba_`` and the function's hash: a copied kernel is cached as its name plus
    ``__`` and this (numba keys its disk cache by the name, not by the globals)."""
    user_eval: Any
    """:func:`~jibsway.controllers.njit.user_eval_factory` of the function."""
    dispatch: Any
    """``controller_eval(kind, cp, io, cm)`` that calls ``user_eval`` for kind id 11 and
    the built-in dispatch otherwise: the global a copied kernel calls."""


def user_kernels(fn: Any) -> UserKernels:
    """The :class:`UserKernels` of the user's function ``fn``, built once per function."""
    with _LOCK:
        return _user_kernels(fn)


def _user_kernels(fn: Any) -> UserKernels:
    hit = _USER.get(id(fn))
    if hit is not None and hit[0] is fn:
        return hit[1]
    user_eval = user_eval_factory(fn)
    options = {k: v for k, v in controller_eval.targetoptions.items() if k != "nopython"}

    def dispatch(kind: int, cp: Any, io: Any, cm: Any) -> None:
        if kind == NUMBA_KIND_ID:
            user_eval(cp, io)
        else:
            controller_eval(kind, cp, io, cm)

    made = UserKernels(f"numba_{_hash(fn)}", user_eval, numba.njit(**options)(dispatch))
    _USER[id(fn)] = (fn, made)
    return made


def _copies(fn: Any) -> types.SimpleNamespace:
    with _LOCK:
        hit = _COPIES.get(id(fn))
        if hit is not None and hit[0] is fn:
            return hit[1]
        user = _user_kernels(fn)
        namespace = dict(vars(rk4))
        namespace["controller_eval"] = user.dispatch
        for name in _reaching(rk4, "controller_eval"):
            namespace[name] = _copy(getattr(rk4, name), namespace, user.tag)
        copies = types.SimpleNamespace(
            run_rk4=namespace["run_rk4"], log_final=namespace["log_final"], user_eval=user.user_eval
        )
        _COPIES[id(fn)] = (fn, copies)
        return copies
