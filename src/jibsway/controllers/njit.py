"""``numba``: your own controller as an ``@njit`` function, compiled into the engine's loop.

::

    [controller]
    kind = "numba"
    entry = "mylaw:pd_law"          # module:function, looked up as for kind = "python"
    params = [8.0, 4.0, 20.0, 6.0]  # p, a float array handed to every call (default [])
    state = [0.0, 0.0]              # s at the start of each run; its length = the states

The function (decorated with ``numba.njit``; a plain function is compiled with it) has
the signature

``step(t, y, ref, p, s, u) -> None``
    ``t`` the sample time [s]; ``y`` (10) the measured state and ``ref`` (9) the
    reference at ``t``, laid out as for ``kind = "python"``
    (:mod:`jibsway.controllers.python`); ``p`` the ``params``; ``s`` the controller's
    state, which keeps what the function writes into it from one call to the next (set to
    ``state`` at the start of each run); ``u`` (3) the output, which the function fills
    with ``[T, Fx, Fl]``.  All are float64 arrays (C-contiguous views into the engine's
    buffers): write only ``s`` and ``u``; the function cannot allocate arrays (the engine
    runs without numba's reference-counted runtime).

It is called where ``python`` calls ``step``: every ``control_dt`` (default ``dt``), at
``t = k control_dt`` and at the final sample when it falls on one; the command is held
in between, and ``mode = "continuous"`` is treated as ``"sampled"`` (see
:func:`sampled_options`).  So the same law written as a ``python`` class gives the same run,
bit for bit (a test checks it), but ``numba`` is a direct call inside the compiled loop
(:mod:`jibsway.engine.userloop`): no Python per sample.  The price is compile time: the
loop is compiled again for each function, once per process (in memory; about as long as
the engine's own first compile).

Loading refuses, in one line naming ``controller.entry``, an entry that cannot be imported
or is not a function, and a function numba cannot compile for this signature (the first
line of numba's message).  It also makes one checked call (:func:`check_first_call`: at
``t = 0`` with ``y = ref = 0``, the function compiled with bounds checks, every array
inside a larger buffer of sentinels): a function that reads or writes past ``p`` or ``s``
there is refused in one line naming ``controller.params`` or ``controller.state`` (and one
that indexes past ``y``, ``ref`` or ``u``, naming ``controller.entry``), instead of
corrupting memory during the run.

During the run the function is that bounds-checked build, called once per sample (a
second evaluation at the same sample, as at the final log, gets the same command).  A
call that raises (any exception but ``KeyboardInterrupt``, an out-of-range index
included) stops the run with status ``controller_failed`` and a message naming the time,
the entry and the exception (:mod:`jibsway.engine.userloop`); a command that is not
finite stops it with status ``nonfinite``.  Not supported: ``method = "dop853"`` and the
gym env's base controller.  In a batch (sweep, league, tune, identify) the runs of one
function run in SIMD lanes, the function compiled into the lane loop through the same
dispatch (:func:`jibsway.engine.lanes.run_group`, ``user``); a block in which it raises
runs again one run at a time through :func:`jibsway.engine.simulate`, which gives the
failing run ``controller_failed``.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .._validate import real
from ..errors import InputError
from ..model.params import PlantParams
from . import kinds
from .base import IO_REF, IO_TS, IO_U, IO_Y, Controller
from .layout import KernelIo, Layout
from .python import ENTRY_KEY, load_entry

NUMBA_KIND_ID = kinds.NUMBA
MAX_VALUES = 100_000
CP_HEAD = Layout("numba.cp", ("n_p", 1, "number of parameters p"), ("n_s", 1, "number of states s"))
"""The head of ``cp``; then ``p (n_p)`` and ``s0 (n_s)``."""
P_NP = CP_HEAD["n_p"]
P_NS = CP_HEAD["n_s"]
P_P = CP_HEAD.end
KERNEL_IO = KernelIo(
    "numba",
    scratch=[
        ("started", 1, "1.0 once s holds s0"),
        ("t_last", 1, "time of the last call [s]"),
        ("u_last", 3, "the last call's command"),
    ],
)
"""No engine states or signals: the scratch, then the function's state ``s (n_s)``."""
SC_STARTED = KERNEL_IO.scratch["started"]
SC_T_LAST = KERNEL_IO.scratch["t_last"]
SC_U_LAST = KERNEL_IO.scratch["u_last"]
SC_STATE = KERNEL_IO.scratch.end
SCRATCH = KERNEL_IO.n_scratch
"""Scratch floats before the function's state."""
"""Scratch floats before ``s``: ``[started, t of the last call, its command (3)]``."""
_PAD = 64  # sentinel floats each side of every array in the checked first call
_SENTINEL = np.array([0x7FF8_0BAD_CAFE_F00D], dtype=np.uint64).view(np.float64)[0]  # a quiet NaN
_CHECKED: dict[int, tuple[Any, Any]] = {}
_CHECKED_LOCK = threading.Lock()


def _floats(key: str, raw: Any) -> tuple[float, ...]:
    if not isinstance(raw, list | tuple | np.ndarray):
        raise InputError(key, f"must be an array of numbers, got {type(raw).__name__}")
    if len(raw) > MAX_VALUES:
        raise InputError(key, f"at most {MAX_VALUES} values, got {len(raw)}")
    return tuple(real(f"{key}[{i}]", v) for i, v in enumerate(raw))


def signature() -> tuple[Any, ...]:
    """The numba argument types of ``step(t, y, ref, p, s, u)``."""
    from numba import types

    arr = types.float64[::1]
    return (types.float64, arr, arr, arr, arr, arr)


def as_njit(fn: Any, entry: str) -> Any:
    """``fn`` as a numba dispatcher compiled for :func:`signature`; refuses it in one line."""
    import numba
    from numba.core.registry import CPUDispatcher

    if not isinstance(fn, CPUDispatcher):
        if not callable(fn) or not hasattr(fn, "__code__"):
            raise InputError(
                ENTRY_KEY,
                f"{entry!r} names a {type(fn).__name__}; kind numba needs a function "
                "step(t, y, ref, p, s, u), decorated with numba.njit",
            )
        fn = numba.njit(fn)
    try:
        fn.compile(signature())
    except Exception as exc:
        lines = [s.strip() for s in str(exc).splitlines() if s.strip()]
        text = next((s for s in lines if not s.startswith("Failed in")), type(exc).__name__)
        raise InputError(
            ENTRY_KEY,
            f"{entry} cannot be compiled as step(t, y, ref, p, s, u) of float64 arrays: "
            f"{text[:300]}",
        ) from None
    return fn


def bounds_checked(fn: Any) -> Any:
    """``fn`` (a dispatcher) compiled again with ``boundscheck=True`` for :func:`signature`:
    an index out of range raises ``IndexError`` instead of reading or writing past the
    array (the engine's buffers).  Built once per function."""
    import numba

    with _CHECKED_LOCK:
        hit = _CHECKED.get(id(fn))
        if hit is not None and hit[0] is fn:
            return hit[1]
        options = {k: v for k, v in fn.targetoptions.items() if k != "nopython"}
        options.update(boundscheck=True, inline="never")  # inlined, the caller's flags rule
        checked = numba.njit(**options)(fn.py_func)
        checked.compile(signature())
        _CHECKED[id(fn)] = (fn, checked)
        return checked


def _guarded(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``values`` as a view into a buffer with :data:`_PAD` sentinels on each side."""
    buf = np.full(values.size + 2 * _PAD, _SENTINEL)
    view = buf[_PAD : _PAD + values.size]
    view[:] = values
    return buf, view


def _pads_intact(buf: np.ndarray, n: int) -> bool:
    bits = buf.view(np.uint64)
    sentinel = np.float64(_SENTINEL).view(np.uint64)
    return bool(np.all(bits[:_PAD] == sentinel) and np.all(bits[_PAD + n :] == sentinel))


def _first_call_damage(checked: Any, n_p: int, n_s: int, p0: np.ndarray, s0: np.ndarray) -> bool:
    """Whether the checked call with ``p`` and ``s`` of ``n_p``/``n_s`` values indexed past an
    array (an ``IndexError``, or a sentinel overwritten by a function it calls)."""
    arrays = [np.zeros(10), np.zeros(9), _pad_to(p0, n_p), _pad_to(s0, n_s), np.zeros(3)]
    guarded = [_guarded(a) for a in arrays]
    try:
        checked(0.0, *(view for _, view in guarded))
    except IndexError:
        return True
    except BaseException as exc:  # the run reports other failures; only the indexing counts
        if isinstance(exc, KeyboardInterrupt):
            raise
    return not all(_pads_intact(buf, a.size) for (buf, _), a in zip(guarded, arrays, strict=True))


def _pad_to(values: np.ndarray, n: int) -> np.ndarray:
    out = np.zeros(n)
    out[: values.size] = values
    return out


def check_first_call(
    fn: Any, entry: str, params: tuple[float, ...], state: tuple[float, ...], keys: tuple[str, str]
) -> None:
    """Refuse (:class:`InputError` on ``keys = (params key, state key)``, or on the entry) a
    function whose first call indexes past ``p``, ``s``, ``y``, ``ref`` or ``u``.

    The call is ``fn(0, zeros(10), zeros(9), params, state, zeros(3))`` through
    :func:`bounds_checked`, every array inside a buffer of sentinels (which catches a
    helper function, compiled without bounds checks, that writes past them).  When it
    indexes past an array, calls with ``p`` and ``s`` padded with 64 zeros tell which.
    Other exceptions are left to the run, which reports them with their time.
    """
    checked = bounds_checked(fn)
    p0, s0 = np.array(params, dtype=np.float64), np.array(state, dtype=np.float64)
    n_p, n_s = p0.size, s0.size
    if not _first_call_damage(checked, n_p, n_s, p0, s0):
        return
    short_p = not _first_call_damage(checked, n_p + _PAD, n_s, p0, s0)
    short_s = not _first_call_damage(checked, n_p, n_s + _PAD, p0, s0)
    if (
        not short_p
        and not short_s
        and not _first_call_damage(checked, n_p + _PAD, n_s + _PAD, p0, s0)
    ):
        short_p = short_s = True
    first = "on its first call (t = 0, y = ref = 0)"
    if short_s:
        raise InputError(
            keys[1],
            f"{entry} reads or writes s past its {n_s} values {first}; give state as many "
            f"initial values as the function uses",
        )
    if short_p:
        raise InputError(
            keys[0],
            f"{entry} reads past the {n_p} values of p {first}; give params as many values "
            "as the function uses",
        )
    raise InputError(
        ENTRY_KEY,
        f"{entry} indexes past y (10 values), ref (9) or u (3) {first}",
    )


@dataclass(frozen=True)
class NumbaController(Controller):
    """A user's ``@njit`` function as the controller (see the module docstring).

    Parameters
    ----------
    entry
        ``"module:function"`` (resolved as for ``kind = "python"``).
    params
        ``p``, handed to every call.
    state
        The initial value of ``s``; its length is the number of states.
    fn
        The numba dispatcher (made from ``entry`` when the scenario is loaded).
    """

    kind = "numba"
    kind_id = NUMBA_KIND_ID
    user_code = True  # no kernel here: compiled into its own loop and the lanes' (engine/)
    entry: str = ""
    params: tuple[float, ...] = ()
    state: tuple[float, ...] = ()
    fn: Any = field(default=None, repr=False)
    module_file: str = ""

    def __post_init__(self) -> None:
        if self.fn is None:
            raise InputError("entry", 'a function "module:step" is required')

    @classmethod
    def wrap(
        cls,
        fn: Any,
        params: Any = (),
        state: Any = (),
        nominal: PlantParams | None = None,
    ) -> NumbaController:
        """A function ``step(t, y, ref, p, s, u)`` (njit or plain) as a controller."""
        name = f"{getattr(fn, '__module__', '?')}:{getattr(fn, '__qualname__', repr(fn))}"
        p = _floats("controller.params", list(params))
        s = _floats("controller.state", list(state))
        fn = as_njit(fn, name)
        check_first_call(fn, name, p, s, ("controller.params", "controller.state"))
        return cls(nominal=nominal or PlantParams(), entry=name, params=p, state=s, fn=fn)

    @classmethod
    def _build(
        cls,
        kwargs: dict[str, Any],
        nominal: PlantParams,
        base_dir: Path | None,
        target: np.ndarray | None,
    ) -> Controller:
        for key in ("fn", "module_file"):
            if key in kwargs:
                raise InputError(
                    key, 'unknown key for kind "numba"; allowed: kind, entry, params, state'
                )
        if "entry" not in kwargs:
            raise InputError("entry", 'is required: "module:function" (an @njit function)')
        params = _floats("params", kwargs.get("params", []))
        state = _floats("state", kwargs.get("state", []))
        fn, resolved, file = load_entry(kwargs["entry"], base_dir)
        fn = as_njit(fn, str(kwargs["entry"]))
        check_first_call(fn, str(kwargs["entry"]), params, state, ("params", "state"))
        return cls(
            nominal=nominal, entry=resolved, params=params, state=state, fn=fn, module_file=file
        )

    @property
    def n_scratch(self) -> int:
        return SCRATCH + len(self.state)  # [started, t_last, u_last (3)], then s

    def label(self) -> str:
        return f"{self.kind!r} ({self.entry})"

    def params_array(self) -> np.ndarray:
        return np.array(
            [float(len(self.params)), float(len(self.state)), *self.params, *self.state]
        )

    def check_run(self, dt: float, duration: float, control_dt: float) -> None:
        pass

    def options(self) -> dict[str, Any]:
        return {"entry": self.entry, "params": list(self.params), "state": list(self.state)}

    def describe(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "entry": self.entry,
            "params": list(self.params),
            "state": list(self.state),
            "module_file": self.module_file,
            "sampled": "every control_dt (compiled into the loop)",
            "states": [],
            "signals": [],
        }

    def evaluate(
        self,
        t: float,
        y: np.ndarray,
        ref: np.ndarray,
        state: np.ndarray,
        t_sample: float | None = None,
    ) -> Any:
        """The function's command at ``t`` from the initial ``state`` (its ``s`` is not kept)."""
        from .base import ControlOutput

        u = np.zeros(3)
        s = np.array(self.state, dtype=np.float64)
        p = np.array(self.params, dtype=np.float64)
        yy = np.ascontiguousarray(np.asarray(y, dtype=np.float64)[:10])
        rr = np.ascontiguousarray(ref, dtype=np.float64)
        self.fn(float(t if t_sample is None else t_sample), yy, rr, p, s, u)
        return ControlOutput(u, np.zeros(0), np.zeros(0))


def user_eval_factory(fn: Any) -> Any:
    """The kernel ``eval(cp, io)`` of kind id 11 that calls ``fn`` (compiled like the others).

    ``cp = [n_p, n_s, p (n_p), s0 (n_s)]``; the scratch at ``io[IO_Z:]`` (no engine states
    or signals) is ``[started, t_last, u_last (3), s (n_s)]``: the workspace is zeroed for
    each run, so the first call copies ``s0`` into ``s``, and later calls find what the
    last one left.  ``fn`` runs as its :func:`bounds_checked` build, once per sample: an
    evaluation at the time of the last call (the final log after a stop, or the sample
    :mod:`jibsway.engine.userloop` evaluated ahead) gets that call's command again.
    """
    import numba

    from .dispatch import controller_eval

    checked = bounds_checked(fn)
    options = {k: v for k, v in controller_eval.targetoptions.items() if k != "nopython"}
    options["inline"] = "never"

    def user_eval(cp: np.ndarray, io: np.ndarray) -> None:
        n_p = int(cp[P_NP])
        n_s = int(cp[P_NS])
        t = io[IO_TS]
        s0 = SC_STATE
        if io[SC_STARTED] == 0.0:
            for i in range(n_s):
                io[s0 + i] = cp[P_P + n_p + i]
            io[SC_STARTED] = 1.0
        elif io[SC_T_LAST] == t:
            for i in range(3):
                io[IO_U + i] = io[SC_U_LAST + i]
            return
        checked(
            t,
            io[IO_Y : IO_Y + 10],
            io[IO_REF : IO_REF + 9],
            cp[P_P : P_P + n_p],
            io[s0 : s0 + n_s],
            io[IO_U : IO_U + 3],
        )
        io[SC_T_LAST] = t
        for i in range(3):
            io[SC_U_LAST + i] = io[IO_U + i]

    return numba.njit(**options)(user_eval)


def sampled_options(options: Any) -> Any:
    """``options`` in sampled mode: ``numba`` runs sampled every ``control_dt``, as ``python``."""
    from dataclasses import replace

    return options if options.mode == "sampled" else replace(options, mode="sampled")
