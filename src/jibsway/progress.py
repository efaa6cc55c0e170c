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
    """

    def __init__(
        self,
        label: str,
        line: Callable[[float, float, float, float], str],
        unit: str = "it",
        every: float = 5.0,
        stream: Any = None,
    ) -> None:
        self.label = label
        self.line = line
        self.unit = unit
        self.every = every
        self.stream = stream
        self.started = time.perf_counter()
        self.first: float | None = None
        self.last_print = -math.inf
        self.bar: Any = None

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
        now = time.perf_counter()
        if done < total and now - self.last_print < self.every:
            return
        self.last_print = now
        elapsed = now - self.started
        new = done - self.first
        rate = new / elapsed if elapsed > 0 and new > 0 else 0.0
        eta = (total - done) / rate if rate > 0 else math.nan
        out = self._out()
        out.write(self.line(done, total, rate, eta) + "\n")
        out.flush()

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


def runs_progress(label: str = "sweep", stream: Any = None) -> Progress:
    """Progress of a campaign, in runs (``sweep``, ``league``), with rate and ETA."""

    def line(done: float, total: float, rate: float, eta: float) -> str:
        eta_text = f"{eta:.0f} s" if math.isfinite(eta) else "?"
        return f"{label}: {int(done)}/{int(total)} runs, {rate:.1f} runs/s, ETA {eta_text}"

    return Progress(label, line, unit="run", every=5.0, stream=stream)
