"""Running a sweep: chunks of runs on local threads or a Dask cluster, resumable, nothing lost.

Every finished chunk is written at once as ``DIR/parts/part-<first run>.parquet`` (under a
temporary name, then renamed), so a sweep killed at any moment keeps every chunk it
finished.  ``DIR/runs.parquet`` is rebuilt from them as chunks arrive and once more at the
end, sorted by ``run_id``.  Running the same sweep into the same folder again reads the
parts, skips their runs, and runs only the rest: the final file has every run exactly once,
equal to an uninterrupted sweep's, because a run's numbers depend only on its spec.
"""

from __future__ import annotations

import io
import json
import math
import os
import shutil
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ThreadPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .. import __version__
from ..analysis.metrics_kernel import METRIC_NAMES
from ..engine.result import Status
from ..errors import InputError
from ..output import COMPLETE_MARKER, check_out_dir, json_text
from ..scenario import build, dumps
from .batch import run_many
from .report import INVALID
from .spec import RunSpec, SweepSpec

if TYPE_CHECKING:
    import pandas as pd

PARTS = "parts"
STATE_FILE = "sweep.json"
RUNS_FILE = "runs.parquet"
SWEEP_FILES = (RUNS_FILE, STATE_FILE, "summary.md", "spec.toml", "scenario.resolved.toml")
_REWRITE_EVERY = 2.0  # seconds between rebuilds of runs.parquet while chunks arrive

Progress = Callable[[int, int], None]
"""Called as ``progress(runs_done, runs_total)``."""


@dataclass(frozen=True)
class SweepOutcome:
    """What :func:`run_sweep` did.

    Attributes
    ----------
    table
        Every finished run, one row each, sorted by ``run_id``.
    total
        Runs in the sweep.
    resumed
        Runs found already done in the folder.
    complete
        Whether every run is in ``table``.
    wall
        Seconds spent running in this call.
    """

    table: pd.DataFrame
    total: int
    resumed: int
    complete: bool
    wall: float


def value_columns(spec: SweepSpec) -> list[str]:
    """The varied keys, as they are named in ``runs.parquet``."""
    return list(spec.vary.keys)


def columns(spec: SweepSpec) -> list[str]:
    """The columns of ``runs.parquet``, in order."""
    return [
        "run_id",
        "point",
        "sample",
        "controller",
        "seed",
        *value_columns(spec),
        "status",
        "reached",
        "message",
        "t_end",
        "events",
        "warnings",
        *METRIC_NAMES,
        "set",
    ]


def _cell(value: Any) -> Any:
    """A varied value as a parquet cell: numbers as float, text and flags as they are."""
    if isinstance(value, bool | str):
        return value
    if isinstance(value, int | float):
        return float(value)
    return json.dumps(value, sort_keys=True)


def run_chunk(spec: SweepSpec, runs: Sequence[RunSpec]) -> list[dict[str, Any]]:
    """Simulate ``runs`` through the batched engine and return their rows.

    A run whose varied values the scenario refuses is a row with status ``invalid_input``
    and the one-line reason, not an error: one bad draw must not end a sweep.
    """
    rows: list[dict[str, Any] | None] = [None] * len(runs)
    systems, options, where = [], [], []
    for j, run in enumerate(runs):
        try:
            sc = build(spec.document(run), str(spec.scenario_path), spec.scenario_path.parent)
        except InputError as err:
            rows[j] = _row(spec, run, INVALID, False, err.line(), math.nan, (), (), {})
            continue
        systems.append(sc.system)
        options.append(sc.options)
        where.append(j)
    for j, out in zip(where, run_many(systems, options), strict=True):
        m = out.metrics
        reached = out.status is Status.COMPLETED and all(
            math.isfinite(m[f"t_r_{a}"]) for a in ("alpha", "x", "l")
        )
        rows[j] = _row(
            spec,
            runs[j],
            out.status.value,
            reached,
            out.message,
            out.t_end,
            out.events,
            out.warnings,
            m,
        )
    return [r for r in rows if r is not None]


def _row(
    spec: SweepSpec,
    run: RunSpec,
    status: str,
    reached: bool,
    message: str,
    t_end: float,
    events: Sequence[str],
    warnings: Sequence[str],
    metrics: dict[str, float],
) -> dict[str, Any]:
    row: dict[str, Any] = {
        "run_id": run.run_id,
        "point": run.point,
        "sample": run.sample,
        "controller": run.controller,
        "seed": run.seed,
    }
    for key in value_columns(spec):
        row[key] = _cell(run.values[key])
    row.update(
        status=status,
        reached=bool(reached),
        message=message,
        t_end=float(t_end),
        events=",".join(events),
        warnings="; ".join(warnings),
    )
    for name in METRIC_NAMES:
        row[name] = float(metrics.get(name, math.nan))
    try:
        row["set"] = " ".join(f"--set '{s}'" for s in spec.overrides(run))
    except InputError:
        row["set"] = ""
    return row


def _frame(spec: SweepSpec, rows: list[dict[str, Any]]) -> pd.DataFrame:
    import pandas as pd

    frame = pd.DataFrame(rows, columns=columns(spec))
    for name in ("run_id", "point", "sample"):
        frame[name] = frame[name].astype("int64")
    frame["seed"] = frame["seed"].astype("uint64")
    frame["reached"] = frame["reached"].astype(bool)
    for name in ("t_end", *METRIC_NAMES):
        frame[name] = frame[name].astype("float64")
    return frame.sort_values("run_id", kind="stable").reset_index(drop=True)


def _parquet_bytes(frame: pd.DataFrame) -> bytes:
    buf = io.BytesIO()
    frame.to_parquet(buf, engine="pyarrow", index=False)
    return buf.getvalue()


def _atomic_write(path: Path, data: bytes) -> None:
    tmp = path.with_name(f".tmp-{os.getpid()}-{path.name}")
    tmp.write_bytes(data)
    os.replace(tmp, path)


def chunks(runs: Sequence[RunSpec], size: int) -> Iterator[list[RunSpec]]:
    """Consecutive runs, ``size`` at a time."""
    for i in range(0, len(runs), size):
        yield list(runs[i : i + size])


class _Store:
    """The sweep folder: state file, parts, and the consolidated table."""

    def __init__(self, out: Path, spec: SweepSpec, fresh: bool) -> None:
        self.out = out
        self.spec = spec
        self.parts = out / PARTS
        check_out_dir(out, SWEEP_FILES)
        state = out / STATE_FILE
        if fresh:
            self._clear()
        elif state.exists():
            try:
                old = json.loads(state.read_text(encoding="utf-8"))
            except (OSError, ValueError):
                old = {}
            if old.get("digest") != spec.digest():
                raise InputError(
                    "--out",
                    f"{out} holds another sweep (or another version of this spec); "
                    "use --fresh to start over, or another folder",
                    "command line",
                )
        elif self.parts.exists() and any(self.parts.iterdir()):
            raise InputError("--out", f"{self.parts} has files of unknown origin", "command line")
        self.parts.mkdir(parents=True, exist_ok=True)
        for stale in self.parts.glob(".tmp-*"):  # a part that was being written when killed
            stale.unlink(missing_ok=True)
        self.rows: dict[int, dict[str, Any]] = {}
        self._read_parts()
        self.last_write = 0.0

    def _clear(self) -> None:
        shutil.rmtree(self.parts, ignore_errors=True)
        for name in (*SWEEP_FILES, COMPLETE_MARKER):
            (self.out / name).unlink(missing_ok=True)
        shutil.rmtree(self.out / "figures", ignore_errors=True)

    def _read_parts(self) -> None:
        import pandas as pd

        for path in sorted(self.parts.glob("part-*.parquet")):
            try:
                frame = pd.read_parquet(path, engine="pyarrow")
            except Exception:  # a part that cannot be read is run again
                path.unlink(missing_ok=True)
                continue
            for row in frame.to_dict("records"):
                self.rows.setdefault(int(row["run_id"]), row)

    def begin(self) -> None:
        """Record what this folder holds before the first chunk is written."""
        spec = self.spec
        header = f"Resolved by towercrane {__version__} from {spec.scenario_path}"
        state = {
            "towercrane_version": __version__,
            "digest": spec.digest(),
            "spec": str(spec.path),
            "scenario": str(spec.scenario_path),
            "runs": spec.n_runs,
        }
        _atomic_write(self.out / STATE_FILE, json_text(state).encode())
        _atomic_write(self.out / "spec.toml", spec.path.read_bytes())
        _atomic_write(self.out / "scenario.resolved.toml", dumps(spec.resolved, header).encode())

    def add(self, rows: list[dict[str, Any]]) -> None:
        """Keep a finished chunk: its part file first, then the consolidated table."""
        if not rows:
            return
        frame = _frame(self.spec, rows)
        first = int(frame["run_id"].iloc[0])
        _atomic_write(self.parts / f"part-{first:010d}-{len(rows)}.parquet", _parquet_bytes(frame))
        for row in frame.to_dict("records"):
            self.rows.setdefault(int(row["run_id"]), row)
        if time.monotonic() - self.last_write > _REWRITE_EVERY:
            self.write_table()

    def table(self) -> pd.DataFrame:
        """Every finished run, sorted."""
        return _frame(self.spec, [self.rows[k] for k in sorted(self.rows)])

    def write_table(self) -> None:
        """Rebuild ``runs.parquet`` from every finished run."""
        _atomic_write(self.out / RUNS_FILE, _parquet_bytes(self.table()))
        self.last_write = time.monotonic()


def run_sweep(
    spec: SweepSpec,
    out: Path,
    workers: int | None = None,
    scheduler: str | None = None,
    fresh: bool = False,
    progress: Progress | None = None,
) -> SweepOutcome:
    """Run every run of ``spec`` not yet in ``out``; see the module docstring.

    Parameters
    ----------
    workers
        Local threads (default: every core).  Ignored with ``scheduler``.
    scheduler
        Address of a Dask distributed scheduler; chunks become its tasks.
    fresh
        Forget what ``out`` holds of this sweep and start over.
    progress
        Called after every chunk with ``(runs done, runs total)``.
    """
    client = _connect(scheduler) if scheduler else None  # refuse a bad address before writing
    store = _Store(out, spec, fresh)
    done = set(store.rows)
    resumed = len(done)
    todo = list(spec.runs(skip=done))
    store.begin()
    total = spec.n_runs
    started = time.perf_counter()
    if progress:
        progress(len(store.rows), total)
    work = list(chunks(todo, spec.chunk))
    try:
        if client is not None:
            _run_dask(spec, work, client, store, total, progress)
        else:
            _run_local(spec, work, workers or os.cpu_count() or 1, store, total, progress)
    finally:
        store.write_table()
        if client is not None:
            client.close()
    table = store.table()
    return SweepOutcome(table, total, resumed, len(table) == total, time.perf_counter() - started)


def _run_local(
    spec: SweepSpec,
    work: list[list[RunSpec]],
    workers: int,
    store: _Store,
    total: int,
    progress: Progress | None,
) -> None:
    # threads, not processes: the compiled loop releases the GIL, and threads share it
    pool = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="towercrane-sweep")
    pending: set[Future[list[dict[str, Any]]]] = set()
    queue = iter(work)
    try:
        for chunk in queue:
            pending.add(pool.submit(run_chunk, spec, chunk))
            if len(pending) >= 2 * workers:
                break
        while pending:
            finished, pending = wait(pending, return_when=FIRST_COMPLETED)
            for fut in finished:
                store.add(fut.result())
                if progress:
                    progress(len(store.rows), total)
                nxt = next(queue, None)
                if nxt is not None:
                    pending.add(pool.submit(run_chunk, spec, nxt))
    finally:
        for fut in pending:
            fut.cancel()
        pool.shutdown(wait=True, cancel_futures=True)


def _connect(address: str) -> Any:
    try:
        from distributed import Client
    except ImportError:
        raise InputError(
            "--scheduler", 'needs dask.distributed: pip install "towercrane[cluster]"'
        ) from None
    try:
        return Client(address, timeout=5)
    except (OSError, TimeoutError, ValueError) as exc:
        raise InputError(
            "--scheduler", f"no Dask scheduler reachable at {address} ({exc})", "command line"
        ) from None


def _run_dask(
    spec: SweepSpec,
    work: list[list[RunSpec]],
    client: Any,
    store: _Store,
    total: int,
    progress: Progress | None,
) -> None:
    from distributed import as_completed

    # named keys: a resubmitted chunk (a worker died) is the same task, not a new one
    futures = [
        client.submit(run_chunk, spec, chunk, key=f"towercrane-{spec.digest()}-{chunk[0].run_id}")
        for chunk in work
    ]
    for fut in as_completed(futures):
        store.add(fut.result())
        if progress:
            progress(len(store.rows), total)
