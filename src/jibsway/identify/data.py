"""Recorded runs for ``jibsway identify``: reading, checking, and their noise levels.

A record is a CSV file with a header.  It has the time ``t`` [s, from the scenario's start],
the drive commands ``T, Fx, Fl`` [N m, N, N] and any subset of the state columns of
``trajectory.csv`` (``alpha, x, l, theta1, theta2`` and their ``_dot`` rates; SI, radians).
Each row is a sample time; the commands of a row are held until the next row (the replay
controller's zero-order hold).  An empty cell, or ``nan``, in a state column is a sample not
measured; times and commands must be finite.  Other columns (a controller's signals in a
``trajectory.csv``) are ignored.

Noise levels, when not given, are estimated per signal from the second differences of
consecutive samples: for a signal sampled much faster than it changes, ``y[k+1] - 2 y[k] +
y[k-1]`` is the noise's, of variance ``6 sigma^2``.  The robust estimate is
``1.4826 MAD / sqrt(6)`` (MAD: median absolute deviation), which the few samples at a sharp
change do not move.  It assumes white noise; for quantized or coarsely sampled records
give ``[data.noise]`` instead.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..model.devices import STATE_NAMES

COMMANDS = ("T", "Fx", "Fl")
REQUIRED = ("t", *COMMANDS)
NOISE_FLOOR = 1e-9  # relative to the signal's range: a noise-free record still has weights
MISSING = ("", "nan", "NaN", "NAN")


@dataclass(frozen=True)
class Record:
    """One recorded run.

    Attributes
    ----------
    path
        The CSV file.
    t
        Sample times [s], strictly increasing, shape (n,).
    commands
        ``[T, Fx, Fl]`` per row, shape (n, 3).
    signals
        The measured state columns used, in :data:`STATE_NAMES` order.
    values
        Measured values (SI, rad), shape (n, len(signals)); NaN where not measured.
    noise
        Noise standard deviation per signal (SI, rad).
    estimated
        Per signal, whether ``noise`` was estimated from the record.
    """

    path: Path
    t: np.ndarray
    commands: np.ndarray
    signals: tuple[str, ...]
    values: np.ndarray
    noise: np.ndarray
    estimated: tuple[bool, ...]

    @property
    def replay_table(self) -> np.ndarray:
        """Rows ``[t, T, Fx, Fl]`` for the replay controller."""
        return np.column_stack([self.t, self.commands])

    @property
    def n_measured(self) -> int:
        """Measured values (residuals this record contributes)."""
        return int(np.count_nonzero(np.isfinite(self.values)))


def read_record(
    path: Path, signals: tuple[str, ...] | None = None, noise: dict[str, float] | None = None
) -> Record:
    """Read and check a record; every problem is one :class:`InputError` naming ``path``.

    Parameters
    ----------
    signals
        The state columns to fit (each must be in the file); default: every state column
        the file has.
    noise
        Given noise levels per signal; the others are estimated.
    """
    src = str(path)
    if not path.is_file():
        raise InputError("(file)", "no such file" if not path.exists() else "is not a file", src)
    try:
        with path.open(newline="", encoding="utf-8") as fh:
            rows = [r for r in csv.reader(fh) if any(c.strip() for c in r)]
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError("(file)", f"cannot be read: {exc}", src) from None
    if not rows:
        raise InputError("(header)", "the file is empty; it needs a header line", src)
    header = [c.strip() for c in rows[0]]
    for name in REQUIRED:
        if name not in header:
            raise InputError(name, f"missing column; a record needs {', '.join(REQUIRED)}", src)
    dup = sorted({c for c in header if header.count(c) > 1})
    if dup:
        raise InputError(dup[0], "the column appears more than once", src)
    present = tuple(s for s in STATE_NAMES if s in header)
    if signals is None:
        signals = present
        if not signals:
            raise InputError(
                "(header)",
                f"no measured state column; give at least one of {', '.join(STATE_NAMES)}",
                src,
            )
    else:
        for s in signals:
            if s not in header:
                raise InputError(s, "missing column (named in data.signals)", src)
    if len(rows) < 3:
        raise InputError("(rows)", "needs at least 3 data rows", src)
    col = {name: header.index(name) for name in header}
    n = len(rows) - 1
    t = np.empty(n)
    commands = np.empty((n, 3))
    values = np.full((n, len(signals)), np.nan)
    for i, row in enumerate(rows[1:]):
        line = i + 2
        if len(row) != len(header):
            raise InputError(
                "(rows)", f"line {line}: {len(row)} values for {len(header)} columns", src
            )
        t[i] = _cell(row[col["t"]], "t", line, src, missing_ok=False)
        for j, name in enumerate(COMMANDS):
            commands[i, j] = _cell(row[col[name]], name, line, src, missing_ok=False)
        for j, name in enumerate(signals):
            values[i, j] = _cell(row[col[name]], name, line, src, missing_ok=True)
    if t[0] < 0:
        raise InputError("t", "line 2: times must be >= 0 (the scenario starts at t = 0)", src)
    steps = np.diff(t)
    if np.any(steps <= 0):
        k = int(np.argmax(steps <= 0))
        what = "duplicate time" if steps[k] == 0 else "times out of order"
        raise InputError(
            "t", f"line {k + 3}: {what}; times must be strictly increasing (sorted, unique)", src
        )
    for j, name in enumerate(signals):
        if np.count_nonzero(np.isfinite(values[:, j])) < 3:
            raise InputError(name, "fewer than 3 measured samples", src)
    given = noise or {}
    sigma = np.empty(len(signals))
    estimated = []
    for j, name in enumerate(signals):
        if name in given:
            sigma[j] = given[name]
            estimated.append(False)
        else:
            sigma[j] = estimate_noise(values[:, j])
            estimated.append(True)
    return Record(path, t, commands, tuple(signals), values, sigma, tuple(estimated))


def _cell(text: str, name: str, line: int, src: str, missing_ok: bool) -> float:
    s = text.strip()
    if s in MISSING:
        if missing_ok:
            return math.nan
        raise InputError(name, f"line {line}: a value is required (empty or NaN)", src)
    try:
        v = float(s)
    except ValueError:
        raise InputError(name, f"line {line}: {s!r} is not a number", src) from None
    if math.isnan(v):
        if missing_ok:
            return math.nan
        raise InputError(name, f"line {line}: a value is required (empty or NaN)", src)
    if math.isinf(v):
        raise InputError(name, f"line {line}: must be finite, got {s}", src)
    return v


def estimate_noise(y: np.ndarray) -> float:
    """Noise standard deviation of a densely sampled signal (module docstring)."""
    v = y[np.isfinite(y)]
    d2 = v[2:] - 2.0 * v[1:-1] + v[:-2]
    mad = float(np.median(np.abs(d2 - np.median(d2))))
    sigma = 1.4826 * mad / math.sqrt(6.0)
    floor = NOISE_FLOOR * max(float(np.ptp(v)), 1.0)
    return max(sigma, floor)
