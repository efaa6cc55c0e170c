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
from array import array
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..model.devices import STATE_NAMES

COMMANDS = ("T", "Fx", "Fl")
REQUIRED = ("t", *COMMANDS)
NOISE_FLOOR = 1e-9  # relative to the signal's range: a noise-free record still has weights
MISSING = ("", "nan", "NaN", "NAN")
MAX_RECORD_BYTES = 256 * 2**20
"""The largest record file read, in bytes (256 MiB: about 800,000 rows of t, the commands
and every state column at 17 digits).  A record is read a row at a time, into less memory
than its size."""
MAX_FIELD_CHARS = 1000
"""The longest cell of a record (a number needs at most 25 characters)."""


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
    header, rows = _read_rows(path, src)
    for name in REQUIRED:
        if name not in header:
            raise InputError(name, f"missing column; a record needs {', '.join(REQUIRED)}", src)
    counts = Counter(header)  # linear in the columns: a header may have thousands
    dup = sorted(c for c, n in counts.items() if n > 1)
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
    col = {name: i for i, name in enumerate(header)}  # names are unique (checked above)
    # one row's numbers at a time: the file's text is never held whole (see MAX_RECORD_BYTES)
    fixed = array("d")
    measured = array("d")
    for line, row in rows:
        if len(row) != len(header):
            raise InputError(
                "(rows)", f"line {line}: {len(row)} values for {len(header)} columns", src
            )
        fixed.append(_cell(row[col["t"]], "t", line, src, missing_ok=False))
        for name in COMMANDS:
            fixed.append(_cell(row[col[name]], name, line, src, missing_ok=False))
        for name in signals:
            measured.append(_cell(row[col[name]], name, line, src, missing_ok=True))
    n = len(fixed) // 4
    if n < 3:
        raise InputError("(rows)", "needs at least 3 data rows", src)
    head = np.frombuffer(fixed, dtype=float).reshape(n, 4)
    t = head[:, 0].copy()
    commands = head[:, 1:].copy()
    values = np.frombuffer(measured, dtype=float).reshape(n, len(signals)).copy()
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


def _read_rows(path: Path, src: str) -> tuple[list[str], Iterator[tuple[int, list[str]]]]:
    """The header and an iterator of ``(line number, cells)`` of the non-blank data rows.

    Refused in one line: a file over :data:`MAX_RECORD_BYTES` (by its size before reading,
    and by the bytes read), a field over :data:`MAX_FIELD_CHARS`, text that is not UTF-8
    (a UTF-8 byte-order mark is skipped) and malformed CSV.
    """
    if not path.is_file():
        raise InputError("(file)", "no such file" if not path.exists() else "is not a file", src)
    try:
        size = path.stat().st_size
        fh = path.open("rb")
    except OSError as exc:
        raise InputError("(file)", f"cannot be read: {exc.strerror or exc}", src) from None
    if size > MAX_RECORD_BYTES:
        fh.close()
        raise InputError(
            "(file)", f"is {size:,} bytes; a record may have at most {MAX_RECORD_BYTES:,}", src
        )
    with fh:
        start = fh.read(4)
        fh.seek(0)
    wide = _wide_encoding(start)
    if wide:
        raise InputError("(file)", f"is {wide} text; records are UTF-8 (save it as UTF-8)", src)
    where = [0]  # the physical line the reader is on
    reader = csv.reader(_text_lines(path, src, where))
    rows = _data_rows(reader, where, src)
    for _, row in rows:
        return [c.strip() for c in row], rows
    raise InputError("(header)", "the file is empty; it needs a header line", src)


def _wide_encoding(start: bytes) -> str:
    """``UTF-16`` or ``UTF-32`` if the file's first bytes are a mark or NUL-padded text."""
    if start[:4] in (b"\xff\xfe\x00\x00", b"\x00\x00\xfe\xff"):
        return "UTF-32"
    if start[:2] in (b"\xff\xfe", b"\xfe\xff"):
        return "UTF-16"
    if len(start) >= 2 and b"\x00" in start:
        return "UTF-16 or UTF-32 (NUL bytes)"
    return ""


def _text_lines(path: Path, src: str, where: list[int]) -> Iterator[str]:
    total = 0
    with path.open("rb") as fh:
        for number, raw in enumerate(fh, start=1):
            where[0] = number
            total += len(raw)
            if total > MAX_RECORD_BYTES:  # the file grew after its size was checked
                raise InputError(
                    "(file)", f"is over {MAX_RECORD_BYTES:,} bytes, the most a record may have", src
                )
            if number == 1 and raw.startswith(b"\xef\xbb\xbf"):
                raw = raw[3:]  # the UTF-8 byte-order mark some spreadsheets write
            try:
                text = raw.decode("utf-8")
            except UnicodeDecodeError as exc:
                raise InputError(
                    "(file)",
                    f"line {number}: byte 0x{raw[exc.start]:02x} is not UTF-8 text; records are "
                    "UTF-8 (a Latin-1 or other 8-bit file: save it as UTF-8)",
                    src,
                ) from None
            if "\x00" in text:
                raise InputError("(file)", f"line {number}: a NUL byte; records are text", src)
            yield text


def _data_rows(
    reader: Iterator[list[str]], where: list[int], src: str
) -> Iterator[tuple[int, list[str]]]:
    too_long = f"a field longer than {MAX_FIELD_CHARS} characters; no cell may be longer"
    while True:
        try:
            row = next(reader)
        except StopIteration:
            return
        except csv.Error as exc:
            if "field limit" in str(exc):  # csv's own bound, above ours
                raise InputError("(rows)", f"line {where[0]}: {too_long}", src) from None
            raise InputError("(rows)", f"line {where[0]}: not valid CSV ({exc})", src) from None
        if not any(c.strip() for c in row):
            continue
        for cell in row:
            if len(cell) > MAX_FIELD_CHARS:
                raise InputError("(rows)", f"line {where[0]}: {too_long}", src)
        yield where[0], row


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
