"""Notice of numba compiles: a line on stderr while kernels compile, and their time.

numba compiles a kernel at its first call when the cache (:mod:`jibsway._jit`) has no
entry for it: after an install or an upgrade, and for a user's ``kind = "numba"``
controller in every process.  That takes tens of seconds, during which a command would
otherwise print nothing.  :func:`watching` installs a listener on numba's compile events
(``numba:compile``, raised only on a cache miss, for jibsway's kernels and a user's alike)
which

* measures the time spent compiling (:func:`compile_seconds`), so that the ETA of a
  progress bar leaves it out (:class:`jibsway.progress.Progress`);
* on a terminal, and unless the command is quiet, says so, with a line redrawn while the
  compile lasts (seconds so far, the kernel being compiled, and a spinner)::

      jibsway: compiling kernels (once, about 60 s, as the last compile took)
        14 s, kernel 5 of ~23: run_lanes |

  which then reads ``compiled 23 kernels in 58.2 s (kept in the cache for later runs)``
  (:class:`Notice`);
* records each command's compile time and kernel count in ``compile-times.json`` beside
  the cache folders, the estimate of the next cold compile (the cache folder is new after
  every upgrade, the record is kept beside it).  Without a record the estimate is
  :data:`MEASURED`.

The Python API never installs it: it stays quiet, as do ``--quiet`` and a stderr that is
not a terminal (a log file, CI), which only get the ETA correction.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import shutil
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

RECORD_FILE = "compile-times.json"

MEASURED: dict[str, tuple[float, int]] = {
    "reproduce": (80.0, 111),
    "simulate": (72.0, 106),
    "sweep": (67.0, 102),
    "league": (67.0, 102),
}
"""Seconds and kernels of a cold compile per command (the estimate when the cache folder
holds no record of an earlier compile): the CPU seconds of each first run less those of
the second, on a 2-core AMD EPYC machine (a compile uses one core, so this is its time on
an idle one); the kernel counts are those the compile recorded.  ``reproduce`` and
``simulate`` (of fig2) as recorded on 2026-12-25, the engine's small kernels inlined by
LLVM (each its own kernel in the count), ``sweep`` on 2026-12-24.  A league compiles
what a sweep does."""

PARTIAL = 0.9
"""A compile of fewer kernels than this share of the recorded one leaves the record."""
SPIN_EVERY = 0.25  # s between redraws of the line
_SPINNER = "|/-\\"


@dataclass(frozen=True)
class Estimate:
    """What the notice announces: ``seconds`` and ``kernels`` of the compile (0 when not
    known), and ``source``: where the numbers come from, in words."""

    seconds: float
    kernels: int
    source: str

    def text(self) -> str:
        """``once, about 60 s, as the last compile took`` (or without the time)."""
        if self.seconds <= 0:
            return "once; this can take a minute"
        return f"once, about {_round(self.seconds)} s, {self.source}"


def _round(seconds: float) -> int:
    """Seconds rounded to a figure a person reads as an estimate (5 s steps above 20 s)."""
    return max(1, round(seconds)) if seconds < 20 else int(5 * round(seconds / 5))


class CompileWatch:
    """Time spent compiling in this process, from numba's ``numba:compile`` events.

    ``clock`` is the time source (seconds), ``cpu_clock`` the process's CPU time (recorded
    too: on a loaded machine a compile's wall time exceeds its CPU time).  ``on_begin`` and
    ``on_end`` are called when the first of a burst of nested compiles starts and when the
    outermost one ends; :attr:`current` names the kernel being compiled.  numba
    compiles under a global lock, so events never interleave between threads.
    """

    def __init__(
        self,
        clock: Callable[[], float] = time.perf_counter,
        cpu_clock: Callable[[], float] = time.process_time,
    ) -> None:
        self.clock = clock
        self.cpu_clock = cpu_clock
        self.depth = 0
        self.began = 0.0
        self.cpu_began = 0.0
        self.total = 0.0
        self.cpu_total = 0.0
        self.kernels = 0
        self.names: list[str] = []  # the kernels being compiled, outermost first ("" for numba's)
        self.on_begin: Callable[[], None] | None = None
        self.on_end: Callable[[], None] | None = None

    def start(self, name: str) -> None:
        """A kernel's compile starts (nested in another's when ``depth > 0``); ``name`` is
        "" for one of numba's own implementations (of a numpy function, say)."""
        self.depth += 1
        self.kernels += 1
        self.names.append(name)
        if self.depth == 1:
            self.began = self.clock()
            self.cpu_began = self.cpu_clock()
            if self.on_begin is not None:
                self.on_begin()

    def end(self) -> None:
        """A kernel's compile ended."""
        self.depth = max(self.depth - 1, 0)
        if self.names:
            self.names.pop()
        if self.depth == 0:
            self.total += self.clock() - self.began
            self.cpu_total += self.cpu_clock() - self.cpu_began
            if self.on_end is not None:
                self.on_end()

    @property
    def current(self) -> str:
        """The innermost kernel being compiled that is jibsway's or the user's ("" if none)."""
        return next((n for n in reversed(self.names) if n), "")

    def seconds(self) -> float:
        """Seconds spent compiling so far, the compile under way included."""
        running = self.clock() - self.began if self.depth > 0 else 0.0
        return self.total + running


_WATCH: CompileWatch | None = None


def compile_seconds() -> float:
    """Seconds this process spent compiling kernels (0 unless :func:`watching` is on)."""
    return _WATCH.seconds() if _WATCH is not None else 0.0


def _kernel_name(event: Any) -> str:
    """The compiled function's name; "" for numba's own (``impl`` of ``np.sqrt``, ...)."""
    data = getattr(event, "data", None) or {}
    fn = getattr(data.get("dispatcher"), "py_func", None)
    if str(getattr(fn, "__module__", "")).startswith("numba."):
        return ""
    return str(getattr(fn, "__name__", "kernel"))


def _listener(watch: CompileWatch) -> Any:
    from numba.core import event

    class _Listener(event.Listener):
        def on_start(self, ev: Any) -> None:
            watch.start(_kernel_name(ev))

        def on_end(self, ev: Any) -> None:
            watch.end()

    return _Listener()


class Notice:
    """The lines on ``stream`` while kernels compile (a terminal: redrawn in place).

    A burst of compiles shorter than ``draw_after`` seconds shows nothing (a kernel or two
    of a new scenario feature); the first longer one writes the header with the estimate,
    and each longer one a line redrawn while it lasts, then left as the count so far::

        jibsway: compiling kernels (once, about 95 s, as measured on a 2-core machine)
          compiled 86 kernels in 159.2 s (kept in the cache for later runs)

    The numbers are those of the whole process (the estimate's are too).
    """

    def __init__(
        self, watch: CompileWatch, stream: Any, estimate: Estimate, draw_after: float = 1.0
    ) -> None:
        self.watch = watch
        self.stream = stream
        self.estimate = estimate
        self.draw_after = draw_after
        self.headed = False  # the header is written once per process
        self.drawing = False  # this burst's line is on the screen
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._lock = threading.Lock()
        self._spin = 0
        self._drawn = 0

    def begin(self) -> None:
        """A burst of compiles starts: draw its line from ``draw_after`` s on."""
        self._stop.clear()
        self.drawing = False
        self.tick()
        self._thread = threading.Thread(target=self._loop, name="jibsway-compiling", daemon=True)
        self._thread.start()

    def tick(self) -> None:
        """Draw (or redraw) the line once the burst has lasted ``draw_after`` s."""
        if not self.drawing:
            if self.watch.clock() - self.watch.began < self.draw_after:
                return
            self.drawing = True
            if not self.headed:
                self.headed = True
                self._drawn = shutil.get_terminal_size((100, 24)).columns - 1  # over a bar
                self._write(f"jibsway: compiling kernels ({self.estimate.text()})\n")
        self._spin += 1
        self._write(self.line(), redraw=True)

    def end(self) -> None:
        """The burst ended: leave what was compiled so far, and in what time."""
        self.stop()
        if self.drawing:
            n, seconds = self.watch.kernels, self.watch.seconds()
            self._write(
                f"  compiled {n} kernel{'s' if n != 1 else ''} in {seconds:.1f} s "
                "(kept in the cache for later runs)\n"
            )
        self.drawing = False

    def stop(self) -> None:
        """Stop redrawing (the burst ended, or the command in the middle of one)."""
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join()
        self._thread = None

    def line(self) -> str:
        """The line while compiling (without the carriage return)."""
        w = self.watch
        count = f"kernel {w.kernels}"
        if self.estimate.kernels >= w.kernels:
            count += f" of ~{self.estimate.kernels}"
        spin = _SPINNER[self._spin % len(_SPINNER)]
        return f"  {w.seconds():.0f} s, {count}: {w.current} {spin}"

    def _loop(self) -> None:
        while not self._stop.wait(SPIN_EVERY):
            self.tick()

    def _write(self, text: str, redraw: bool = False) -> None:
        width = shutil.get_terminal_size((100, 24)).columns - 1
        with self._lock:
            body = text.rstrip("\n")
            if len(body) > width:  # a wrapped line cannot be redrawn with a carriage return
                body = body[: width - 1] + "~"
            padded = body.ljust(self._drawn)  # blanks what is left of the line drawn before
            self._drawn = len(body) if redraw else 0
            with contextlib.suppress(OSError, ValueError):
                self.stream.write("\r" + padded + ("" if redraw else "\n"))
                self.stream.flush()


def record_path() -> Path | None:
    """``compile-times.json`` in the folder that holds the cache folders of every version."""
    from ._jit import cache_dir

    try:
        return Path(cache_dir()).parent / RECORD_FILE
    except OSError:
        return None


def read_record(path: Path | None) -> dict[str, Any]:
    """The recorded compiles (``{}`` when there is none or it cannot be read)."""
    if path is None:
        return {}
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    return data if isinstance(data, dict) else {}


def estimate(command: str, record: dict[str, Any]) -> Estimate:
    """The estimate of ``command``'s compile: its last recorded one, else :data:`MEASURED`."""
    entry = record.get(command)
    if isinstance(entry, dict):
        seconds, kernels = entry.get("seconds"), entry.get("kernels")
        if isinstance(seconds, int | float) and math.isfinite(seconds) and seconds > 0:
            n = int(kernels) if isinstance(kernels, int) and kernels > 0 else 0
            return Estimate(float(seconds), n, "as the last compile took")
    if command in MEASURED:
        seconds, n = MEASURED[command]
        return Estimate(seconds, n, "as measured on a 2-core machine")
    return Estimate(0.0, 0, "")


def write_record(path: Path | None, command: str, watch: CompileWatch) -> None:
    """Add this process's compile to the record (atomically; a failure is ignored: the
    record only improves an estimate).  A compile of fewer than :data:`PARTIAL` times the
    kernels recorded is not recorded: some were in the cache, so it says little of a cold
    one."""
    if path is None or watch.kernels == 0:
        return
    record = read_record(path)
    old = record.get(command)
    kept = old.get("kernels") if isinstance(old, dict) else None
    if isinstance(kept, int) and watch.kernels < PARTIAL * kept:
        return  # some kernels came from the cache: the full compile stays the estimate
    record[command] = {
        "seconds": round(watch.total, 2),
        "cpu_seconds": round(watch.cpu_total, 2),
        "kernels": watch.kernels,
    }
    with contextlib.suppress(OSError):
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".compile-times-", suffix=".tmp")
        try:
            with os.fdopen(fd, "w", encoding="utf-8") as f:
                json.dump(record, f, indent=1, sort_keys=True)
            os.replace(tmp, path)
        finally:
            with contextlib.suppress(OSError):
                os.unlink(tmp)


@contextlib.contextmanager
def watching(
    command: str,
    show: bool,
    stream: Any = None,
    draw_after: float = 1.0,
    on_compile: Callable[[], None] | None = None,
) -> Iterator[CompileWatch]:
    """Watch numba's compiles while a command runs (see the module docstring).

    ``show``: draw the notice (:class:`Notice`, for compiles longer than ``draw_after``
    seconds) on ``stream`` (default ``sys.stderr``) when it is a terminal.  ``on_compile``
    is called as each burst of compiles begins (before the notice).
    """
    global _WATCH
    from numba.core import event

    out = stream if stream is not None else sys.stderr
    watch = CompileWatch()
    path = record_path()
    tty = bool(getattr(out, "isatty", lambda: False)())
    notice = None
    if show and tty:
        notice = Notice(watch, out, estimate(command, read_record(path)), draw_after)
        watch.on_begin = notice.begin
        watch.on_end = notice.end
    if on_compile is not None:
        shown = watch.on_begin

        def begin() -> None:
            on_compile()
            if shown is not None:
                shown()

        watch.on_begin = begin
    listener = _listener(watch)
    event.register("numba:compile", listener)
    previous, _WATCH = _WATCH, watch
    try:
        yield watch
    finally:
        event.unregister("numba:compile", listener)
        _WATCH = previous
        if notice is not None:
            notice.stop()  # a compile interrupted (Ctrl-C) leaves no redrawing thread
        write_record(path, command, watch)
