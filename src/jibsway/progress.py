"""Progress of long commands on stderr: a tqdm bar on a terminal, plain lines otherwise.

On a terminal, tqdm draws the bar (rate, elapsed and remaining time); it is imported only
when a bar is shown, so ``import jibsway`` and quiet or piped runs never load it.  When
stderr is not a terminal (a log file, CI), a plain line every few seconds and one at the
end: a redrawn bar would fill the log with carriage returns.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable
from typing import Any


def _now() -> float:
    return time.perf_counter()  # looked up at each call (tests replace it)


class Progress:
    """A progress callback ``progress(done, total)``.

    Parameters
    ----------
    label
        What progresses (``quickstart.toml``, ``sweep``): the bar's description and the
        lines' first word.
    line
        The plain line for ``(done, total, rate, eta)`` when stderr is not a terminal.
    unit, scale
        tqdm's unit, and ``done``/``total`` are multiplied by ``scale`` for it (tqdm counts
        in its own units).
    every
        Seconds between plain lines.
    stream
        Where to write (default ``sys.stderr``, looked up at the first call).
    paused, clock
        Seconds spent compiling kernels so far (default
        :func:`jibsway.compiling.compile_seconds`) and the clock (seconds): the time
        spent compiling counts in neither the rate nor the ETA, which would otherwise
        take a first compile as the pace of the runs.
    """

    def __init__(
        self,
        label: str,
        line: Callable[[float, float, float, float], str],
        unit: str = "it",
        every: float = 5.0,
        stream: Any = None,
        paused: Callable[[], float] | None = None,
        clock: Callable[[], float] | None = None,
    ) -> None:
        if paused is None:
            from .compiling import compile_seconds

            paused = compile_seconds
        self.paused: Callable[[], float] = paused
        self.clock = clock if clock is not None else _now
        self.paused_at = paused()  # compiles before the first call do not count either
        self.label = label
        self.line = line
        self.unit = unit
        self.every = every
        self.stream = stream
        self.started = self.clock()
        self.first: float | None = None
        self.last_print = -math.inf
        self.bar: Any = None
        self.bar_paused = 0.0

    def _out(self) -> Any:
        return self.stream if self.stream is not None else sys.stderr

    @property
    def tty(self) -> bool:
        """Whether the stream is a terminal (then a tqdm bar is drawn)."""
        return bool(getattr(self._out(), "isatty", lambda: False)())

    def __call__(self, done: float, total: float) -> None:
        if self.first is None:
            self.first = done  # a resumed sweep starts with runs done: not counted in the rate
        if self.tty:
            self._bar(done, total)
            return
        now = self.clock()
        if done < total and now - self.last_print < self.every:
            return
        self.last_print = now
        elapsed = self.working(now)
        new = done - self.first
        rate = new / elapsed if elapsed > 0 and new > 0 else 0.0
        eta = (total - done) / rate if rate > 0 else math.nan
        out = self._out()
        out.write(self.line(done, total, rate, eta) + "\n")
        out.flush()

    def working(self, now: float) -> float:
        """Seconds since the start, less those spent compiling."""
        return now - self.started - (self.paused() - self.paused_at)

    def _bar(self, done: float, total: float) -> None:
        if self.bar is None:
            from tqdm import tqdm

            self.bar = tqdm(
                total=total,
                initial=done,
                desc=self.label,
                unit=self.unit,
                file=self._out(),
                dynamic_ncols=True,
                leave=True,
            )
            self.bar_paused = self.paused() - self.paused_at
        compiled = self.paused() - self.paused_at
        if compiled > self.bar_paused:  # tqdm's clock skips the compile: its rate and ETA
            shift = compiled - self.bar_paused
            self.bar.start_t += shift
            self.bar.last_print_t += shift
            self.bar_paused = compiled
        self.bar.update(done - self.bar.n)
        if done >= total:
            self.close()

    def close(self) -> None:
        """End the bar (a finished or interrupted command)."""
        if self.bar is not None:
            self.bar.close()
            self.bar = None


def simulation_progress(label: str, stream: Any = None) -> Progress:
    """Progress of one run, in simulated seconds (``simulate``)."""

    def line(done: float, total: float, rate: float, eta: float) -> str:
        pct = 100.0 * done / total if total else 100.0
        return f"{label}: t = {done:.2f} / {total:.2f} s ({pct:3.0f}%)"

    return Progress(label, line, unit="s", every=2.0, stream=stream)


def runs_progress(
    label: str = "sweep",
    stream: Any = None,
    paused: Callable[[], float] | None = None,
    clock: Callable[[], float] | None = None,
) -> Progress:
    """Progress of a campaign, in runs (``sweep``, ``league``), with rate and ETA (both
    without the time spent compiling: see :class:`Progress`)."""

    def line(done: float, total: float, rate: float, eta: float) -> str:
        eta_text = f"{eta:.0f} s" if math.isfinite(eta) else "?"
        return f"{label}: {int(done)}/{int(total)} runs, {rate:.1f} runs/s, ETA {eta_text}"

    return Progress(label, line, unit="run", every=5.0, stream=stream, paused=paused, clock=clock)
