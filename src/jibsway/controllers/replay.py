"""``replay``: recorded drive commands from a CSV, applied with a zero-order hold.

The CSV has a header and the columns ``t, T, Fx, Fl`` (s, N m, N, N).  Row k is applied
from its own time ``t_k`` up to ``t_{k+1}``; the last row holds to the end, and before the
first row the inputs are zero.  The hold is evaluated at the start of each integration
step (the sample time ``io[IO_TS]``), so a row whose time is on the step grid takes effect
exactly at that
step, for the whole step, never one step late and never half a step early.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .._csvtable import csv_rows, read_csv_text
from .._io import resolve
from .._jit import kernel
from ..errors import InputError
from ..model.params import PlantParams
from . import kinds
from .base import IO_TS, IO_U, Controller

COLUMNS = ("t", "T", "Fx", "Fl")
MAX_REPLAY_BYTES = 256 * 2**20
"""Largest replay CSV [bytes]: about 5 million rows (an hour at 1 ms); read into memory
as about three times its size."""


def read_replay_csv(path: Path) -> np.ndarray:
    """Rows ``[t, T, Fx, Fl]`` of a replay file, validated; times strictly increasing.

    The file is at most :data:`MAX_REPLAY_BYTES` (refused from its size before it is
    read), UTF-8 (a byte-order mark is dropped), each field at most 131,072 characters.
    """
    key = "controller.file"
    if not os.path.lexists(path):
        raise InputError(key, f"file not found: {path}")
    try:  # bounded: a symlink loop, FIFO, endless device or oversized file is refused
        text = read_csv_text(path, key, MAX_REPLAY_BYTES, "replay CSV")
        rows = csv_rows(text, key, None)
        first = next(rows, None)
        if first is None or tuple(c.strip() for c in first[1]) != COLUMNS:
            raise InputError(key, "must start with the header line t,T,Fx,Fl")
        # a row ends at \n, \r or \r\n: more rows than data rows, never fewer
        data = np.empty((text.count("\n") + text.count("\r") + 1, 4))
        n = 0
        for line, row in rows:
            if len(row) != 4:
                raise InputError(key, f"line {line}: expected 4 values, got {len(row)}")
            for j, cell in enumerate(row):
                data[n, j] = _cell(cell, j, line, key)
            n += 1
    except InputError as err:
        raise InputError(key, f"{path}: {err.allowed}") from None
    if n == 0:
        raise InputError(key, f"{path} has no data rows")
    data = data[:n].copy()
    dt = np.diff(data[:, 0])
    if np.any(dt <= 0):
        bad = int(np.argmax(dt <= 0)) + 3
        raise InputError(
            key, f"{path} line {bad}: times must be strictly increasing (sorted, no duplicates)"
        )
    return data


def _cell(cell: str, j: int, line: int, key: str) -> float:
    try:
        v = float(cell)
    except ValueError:
        raise InputError(key, f"line {line}: {_short(cell)} is not a number") from None
    if not math.isfinite(v):
        raise InputError(key, f"line {line}: {COLUMNS[j]} must be finite")
    return v


def _short(cell: str) -> str:
    return repr(cell) if len(cell) <= 40 else repr(cell[:37]) + "..."


@dataclass(frozen=True)
class ReplayController(Controller):
    """Replays ``file`` (resolved against the scenario's folder by the scenario loader)."""

    kind = "replay"
    kind_id = kinds.REPLAY
    kernel = "replay_eval"
    file: str = ""
    table: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)), repr=False, compare=False)

    def __post_init__(self) -> None:
        if not self.file:
            raise InputError("file", "a replay CSV (columns t,T,Fx,Fl) is required")
        if self.table.shape[0] == 0:
            object.__setattr__(self, "table", read_replay_csv(Path(self.file)))

    @classmethod
    def _build(
        cls,
        kwargs: dict[str, Any],
        nominal: PlantParams,
        base_dir: Path | None,
        target: np.ndarray | None,
    ) -> Controller:
        if "table" in kwargs:
            raise InputError("table", 'unknown key for kind "replay"; allowed: kind, file')
        file = kwargs.get("file", "")
        if not isinstance(file, str):
            raise InputError("file", f"must be a path string, got {type(file).__name__}")
        if file and base_dir is not None and not Path(file).is_absolute():
            # a relative path names a file in the scenario's own folder tree, never outside it
            resolved = resolve(base_dir / file, "file")
            if not resolved.is_relative_to(resolve(base_dir, "file")):
                raise InputError(
                    "file",
                    f"{file!r} leaves the scenario's folder; give a path inside it, or an "
                    "absolute path",
                )
            file = str(resolved)
        return cls(nominal=nominal, file=file)

    def options(self) -> dict[str, Any]:
        return {"file": self.file}

    def describe(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "file": self.file,
            "rows": int(self.table.shape[0]),
            "t_first": float(self.table[0, 0]),
            "t_last": float(self.table[-1, 0]),
            "states": [],
            "signals": [],
        }

    def breakpoints(self) -> tuple[float, ...]:
        return tuple(float(t) for t in self.table[:, 0])

    def params_array(self) -> np.ndarray:
        n = self.table.shape[0]
        return np.concatenate([[float(n)], self.table.T.ravel()])


@kernel
def replay_eval(
    cp: np.ndarray,
    io: np.ndarray,
) -> None:
    n = int(cp[0])
    t_sample = io[IO_TS]
    # Times on the step grid are k * dt, which can differ from the CSV's decimal by an ulp.
    ts = t_sample + 1e-9 * max(1.0, abs(t_sample))
    lo = 0
    hi = n
    while lo < hi:  # first row with time > ts
        mid = (lo + hi) // 2
        if cp[1 + mid] > ts:
            hi = mid
        else:
            lo = mid + 1
    k = lo - 1
    for i in range(3):
        io[IO_U + i] = 0.0 if k < 0 else cp[1 + (i + 1) * n + k]
