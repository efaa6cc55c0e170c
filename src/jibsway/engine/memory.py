"""How much memory a run needs, and the one place that refuses a run that would not fit.

The engine keeps the whole trajectory (and ``simulate`` turns it into CSV text) before
anything is written, so a run's memory grows with its number of samples.  Each estimate
here is an upper bound of what the run adds to the process, per sample, checked against
the peak resident memory of real runs by ``tests/test_memory.py`` and
``benchmarks/bench_memory.py``.  A streamed run (:mod:`jibsway.engine.stream`) keeps a
window of samples and what its sinks keep (:func:`stream_bytes`): it does not grow with the
run, except for the rows a MATLAB file or a preview keeps (``kept_rows``).
"""

from __future__ import annotations

import os
import re
from pathlib import Path
from typing import TYPE_CHECKING

from ..errors import InputError

if TYPE_CHECKING:
    from .system import CraneSystem, SimulationOptions

LIMIT_ENV = "JIBSWAY_MEMORY_LIMIT"
"""Environment variable: the most memory a run may use (bytes, or with K/M/G/T), below what
the machine has available."""

CSV_BYTES_PER_VALUE = 25
"""Longest text of one float in ``trajectory.csv`` (``%.17g``, sign and exponent) plus comma."""
FIXED_BYTES = 64 * 2**20
"""Headroom for what does not grow with the run (the view, writing buffers)."""
CSV_BLOCK_ROWS = 8192
"""Rows of ``trajectory.csv`` formatted at a time (:func:`jibsway.output.csv_text`)."""
CSV_BLOCK_BYTES_PER_VALUE = 96
"""A value of the block being formatted: its Python float, list slot, tuple slot and text."""


def engine_bytes(samples: int, columns: int, noisy: bool = False) -> int:
    """The engine's output arrays: states, controller states, inputs, commands, signals.

    ``columns`` is their total width per sample (10 + nz + 3 + 3 + nsig + np, and 2
    with a hoist drive train on the rigid rope).
    """
    per = 8 * columns + (80 if noisy else 0)  # sensor noise: 10 values per sample
    return samples * per


def result_file_bytes(samples: int, table_columns: int) -> int:
    """What ``simulate`` adds to write the run: the table, its CSV text twice, the metrics.

    The CSV text is built in blocks and joined once (two copies at the peak); the metrics
    evaluate the reference (9 values) and a few temporaries of the same size per sample.
    """
    table = 8 * table_columns
    text = 2 * CSV_BYTES_PER_VALUE * table_columns
    metrics = 8 * 9 * 4
    block = min(samples, CSV_BLOCK_ROWS) * table_columns * CSV_BLOCK_BYTES_PER_VALUE
    return samples * (table + text + metrics) + block


STREAM_ROW_BYTES = 150
"""What the sinks of a streamed run hold per sample of a chunk and column: the table handed
to the file, its text or Parquet pages, the metrics' temporaries."""
STREAM_FIXED_BYTES = 128 * 2**20
"""What a streamed run holds that does not grow with it: the Parquet library's code and
buffers (about 60 MiB once loaded), ``view.html`` of the preview (at most
``jibsway.trajectory.PREVIEW_ROWS`` rows), and ``t_c``'s record staircases
(:mod:`jibsway.analysis.streaming`: 10.6 MiB for fig2's RASMC hour; they grow only while an
input keeps moving one way)."""


def stream_bytes(columns: int, delay: int, noisy: bool, kept_rows: int, table_columns: int) -> int:
    """A streamed run: its window of samples (:data:`~jibsway.engine.stream.STREAM_CHUNK`
    plus the sensor delay), and ``kept_rows`` rows of the table kept in memory (a preview,
    or a MATLAB file's rows), which a sink copies once more to join them."""
    from .stream import STREAM_CHUNK

    window = (delay + 2 * STREAM_CHUNK) * (8 * columns + (160 if noisy else 0))
    sinks = STREAM_CHUNK * STREAM_ROW_BYTES * table_columns
    return window + sinks + kept_rows * 3 * 8 * table_columns + STREAM_FIXED_BYTES


def _parse_size(text: str) -> int | None:
    m = re.fullmatch(r"\s*([0-9]+(?:\.[0-9]*)?)\s*([kKmMgGtT]?)i?[bB]?\s*", text)
    if not m:
        return None
    scale = {"": 1, "k": 2**10, "m": 2**20, "g": 2**30, "t": 2**40}[m.group(2).lower()]
    return int(float(m.group(1)) * scale)


def _meminfo_available() -> int | None:
    try:
        text = Path("/proc/meminfo").read_text()
    except OSError:
        return None
    m = re.search(r"^MemAvailable:\s+([0-9]+) kB", text, re.MULTILINE)
    return int(m.group(1)) * 1024 if m else None


def _psutil_available() -> int | None:
    """What psutil says is available: the measure of every OS without /proc/meminfo."""
    try:
        import psutil
    except ImportError:
        return None
    try:
        return int(psutil.virtual_memory().available)
    except (OSError, RuntimeError, AttributeError):
        return None


def _system_available() -> int | None:
    """Memory available on this machine [bytes]: Linux's ``MemAvailable`` (no import
    needed), else psutil's (macOS, Windows, the BSDs); None when neither tells."""
    free = _meminfo_available()
    return free if free is not None else _psutil_available()


def _cgroup_available() -> int | None:
    """What the process's cgroup (v2) still allows, when it sets a limit."""
    try:
        rel = Path("/proc/self/cgroup").read_text().strip().split("::", 1)[1]
        base = Path("/sys/fs/cgroup") / rel.lstrip("/")
        limit = (base / "memory.max").read_text().strip()
        if limit == "max":
            return None
        return int(limit) - int((base / "memory.current").read_text().strip())
    except (OSError, IndexError, ValueError):
        return None


def available() -> tuple[int, str]:
    """The memory a run may use [bytes], and what set it (for the refusal's message)."""
    found: list[tuple[int, str]] = []
    free = _system_available()
    if free is not None:
        found.append((free, "available on this machine"))
    group = _cgroup_available()
    if group is not None:
        found.append((max(group, 0), "left in this process's memory limit (cgroup)"))
    raw = os.environ.get(LIMIT_ENV)
    if raw:
        size = _parse_size(raw)
        if size is None:
            raise InputError(
                LIMIT_ENV, f"must be a size like 8G or 500M, got {raw!r}", "environment"
            )
        found.append((size, f"allowed by {LIMIT_ENV}"))
    if not found:
        return 2**62, "unknown here"
    return min(found)


def gib(n: float) -> str:
    """``n`` bytes in words."""
    if n >= 2**30:
        return f"{n / 2**30:.1f} GiB"
    return f"{n / 2**20:.0f} MiB"


def check_fits(
    needed: int,
    what: str,
    key: str = "duration",
    source: str | None = None,
    room: tuple[int, str] | None = None,
) -> None:
    """Refuse, before anything is allocated, a run that needs more memory than it may use.

    ``room``: :func:`available`, when the caller read it already (a sweep reads it once
    per chunk, not once per run).
    """
    space, why = room or available()
    if needed + FIXED_BYTES > space:
        raise InputError(
            key,
            f"{what} would need about {gib(needed + FIXED_BYTES)} of memory, and "
            f"{gib(space)} is {why}; shorten the run or make dt larger",
            source,
        )


def run_bytes(
    system: CraneSystem,
    options: SimulationOptions,
    files: bool = False,
    streamed: bool = False,
    kept_rows: int = 0,
) -> int:
    """Memory one run of ``system`` adds: the engine's arrays, and with ``files`` the
    run folder's table, CSV text and metrics (what ``jibsway simulate`` holds).

    ``streamed``: the run streams (:func:`stream_bytes`), keeping ``kept_rows`` rows.
    """
    import numpy as np

    from ..model.plants import PLANT_ELASTIC
    from .derived import DERIVED_NAMES

    ctrl = system.controller
    nz = int(np.asarray(ctrl.init()).size)
    nsig = len(ctrl.signal_names)
    samples = options.n_steps + 1
    commanded = 3 if system.actuator.enabled else 0
    n_p = system.plant_states  # the plant's own states: logged and trajectory columns
    table = 1 + 10 + 3 + commanded + nsig + n_p + len(DERIVED_NAMES)  # the derived columns too
    columns = 10 + nz + 3 + 3 + nsig + n_p
    if system.actuator.drives[2] is not None and system.plant_model != PLANT_ELASTIC:
        columns += 2  # the hoist's force the engine logs (contract.hoist_width)
    if streamed:
        sensor = system.sensor
        return stream_bytes(columns, sensor.delay_steps, sensor.noisy, kept_rows, table)
    need = engine_bytes(samples, columns, system.sensor.noisy)
    if files:
        need += result_file_bytes(samples, table)
    return need


def check_run(
    system: CraneSystem,
    options: SimulationOptions,
    files: bool = False,
    source: str | None = None,
    copies: int = 1,
    streamed: bool = False,
    kept_rows: int = 0,
    room: tuple[int, str] | None = None,
) -> None:
    """Refuse a run (``copies`` of it at once) that would not fit; see :func:`check_fits`.

    ``streamed`` and ``kept_rows``: see :func:`run_bytes`; ``room``: see :func:`check_fits`.
    """
    what = f"a run of {options.n_steps + 1:,} samples"
    if copies > 1:
        what = f"{copies} runs of {options.n_steps + 1:,} samples at once"
    need = copies * run_bytes(system, options, files, streamed, kept_rows)
    check_fits(need, what, "duration", source, room)
