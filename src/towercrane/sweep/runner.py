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
import shlex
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
from .spec import ID_COLUMNS, OUTCOME_COLUMNS, RunSpec, SweepSpec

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
    return [*ID_COLUMNS, *value_columns(spec), *OUTCOME_COLUMNS, *METRIC_NAMES, "set"]


def column_kinds(spec: SweepSpec) -> dict[str, str]:
    """Per varied column, how its cells are stored: ``float``, ``bool``, ``str`` or ``json``.

    Decided from the distribution, not from the values a chunk happens to draw, so every
    part has the same schema; a choice that mixes types is stored as JSON text throughout.
    """
    out = {}
    for d in spec.vary.distributions:
        if d.kind in ("uniform", "normal") or d.scale:
            out[d.key] = "float"
        elif all(isinstance(v, bool) for v in d.args):
            out[d.key] = "bool"
        elif all(isinstance(v, str) for v in d.args):
            out[d.key] = "str"
        elif all(isinstance(v, int | float) and not isinstance(v, bool) for v in d.args):
            out[d.key] = "float"
        else:
            out[d.key] = "json"
    return out


def _cell(value: Any, kind: str) -> Any:
    if kind == "float":
        return float(value)
    if kind in ("bool", "str"):
        return value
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
        except Exception as exc:  # a value the loader let through but a model step refused
            text = f"{type(exc).__name__}: {exc}".splitlines()[0]
            rows[j] = _row(spec, run, INVALID, False, text, math.nan, (), (), {})
            continue
        if sc.options.method != "rk4":
            text = f'method: a sweep runs "rk4", this run sets {sc.options.method!r}'
            rows[j] = _row(spec, run, INVALID, False, text, math.nan, (), (), {})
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
    for key, kind in column_kinds(spec).items():
        row[key] = _cell(run.values[key], kind)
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
        row["set"] = " ".join(f"--set {shlex.quote(s)}" for s in spec.overrides(run))
    except Exception:  # a value TOML cannot write: the row still holds the values
        row["set"] = ""
    return row


def _frame(spec: SweepSpec, rows: list[dict[str, Any]]) -> pd.DataFrame:
    import pandas as pd

    return _typed(spec, pd.DataFrame(rows, columns=columns(spec)))


def _typed(spec: SweepSpec, frame: pd.DataFrame) -> pd.DataFrame:
    """``frame`` with the table's column types, sorted by ``run_id``."""
    frame = frame[columns(spec)].copy()
    for name in ("run_id", "point", "sample"):
        frame[name] = frame[name].astype("int64")
    for name in ("controller", "status", "message", "events", "warnings", "set"):
        frame[name] = frame[name].astype("str")
    frame["seed"] = frame["seed"].astype("uint64")
    frame["reached"] = frame["reached"].astype(bool)
    for name in ("t_end", *METRIC_NAMES):
        frame[name] = frame[name].astype("float64")
    for name, kind in column_kinds(spec).items():
        frame[name] = frame[name].astype({"float": "float64", "bool": bool}.get(kind, "str"))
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
    """The sweep folder: state file, parts, and the consolidated table.

    Finished chunks are kept as the frames of their parts (not row by row), and
    ``runs.parquet`` is rebuilt from them at most every few seconds, less often as it grows,
    so a long sweep does not spend its time rewriting its table.
    """

    def __init__(self, out: Path, spec: SweepSpec, fresh: bool) -> None:

        self.out = out
        self.spec = spec
        self.parts = out / PARTS
        if not str(out).strip():
            raise InputError("--out", "must name a folder", "command line")
        check_out_dir(out, SWEEP_FILES)
        state = out / STATE_FILE
        if fresh and state.exists():
            self._clear()
        elif state.exists():
            try:
                old = json.loads(state.read_text(encoding="utf-8"))
            except (OSError, ValueError):
                old = {}
            if old.get("digest") != spec.digest():
                raise InputError(
                    "--out",
                    f"{out} holds another sweep, or this one with another spec, base scenario "
                    "or towercrane; use --fresh to start over, or another folder",
                    "command line",
                )
        if self.parts.exists() and any(self.parts.iterdir()) and not state.exists():
            raise InputError("--out", f"{self.parts} has files of unknown origin", "command line")
        self.parts.mkdir(parents=True, exist_ok=True)
        for stale in (*self.parts.glob(".tmp-*"), *out.glob(".tmp-*")):  # killed mid-write
            stale.unlink(missing_ok=True)
        self.frames: list[pd.DataFrame] = []
        self.done: set[int] = set()
        self._read_parts()
        self.last_write = 0.0
        self.write_cost = 0.0

    def _clear(self) -> None:
        keep = {self.spec.path.resolve(), self.spec.scenario_path.resolve()}
        shutil.rmtree(self.parts, ignore_errors=True)
        for name in (*SWEEP_FILES, COMPLETE_MARKER):
            path = self.out / name
            if path.resolve() not in keep:
                path.unlink(missing_ok=True)
        for folder in ("figures", "kept"):
            shutil.rmtree(self.out / folder, ignore_errors=True)

    def _read_parts(self) -> None:
        import pandas as pd

        for path in sorted(self.parts.glob("part-*.parquet")):
            try:
                frame = pd.read_parquet(path, engine="pyarrow")
            except Exception:  # a part that cannot be read is run again
                path.unlink(missing_ok=True)
                continue
            ids = set(int(i) for i in frame["run_id"])
            if ids & self.done:  # cannot happen unless parts were copied in: keep the first
                frame = frame[~frame["run_id"].isin(self.done)]
                ids -= self.done
            self.frames.append(frame)
            self.done |= ids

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
        if (self.out / "spec.toml").resolve() != spec.path.resolve():
            _atomic_write(self.out / "spec.toml", spec.text)
        _atomic_write(self.out / "scenario.resolved.toml", dumps(spec.resolved, header).encode())

    def add(self, rows: list[dict[str, Any]]) -> None:
        """Keep a finished chunk: its part file first, then the consolidated table."""
        if not rows:
            return
        frame = _frame(self.spec, rows)
        first = int(frame["run_id"].iloc[0])
        _atomic_write(self.parts / f"part-{first:010d}-{len(rows)}.parquet", _parquet_bytes(frame))
        self.frames.append(frame)
        self.done |= set(int(i) for i in frame["run_id"])
        # rebuild at most every 2 s, and spend at most a tenth of the time on it
        if time.monotonic() - self.last_write > max(_REWRITE_EVERY, 10.0 * self.write_cost):
            self.write_table()

    def table(self) -> pd.DataFrame:
        """Every finished run, sorted."""
        import pandas as pd

        if not self.frames:
            return _frame(self.spec, [])
        return _typed(self.spec, pd.concat(self.frames, ignore_index=True))

    def write_table(self) -> None:
        """Rebuild ``runs.parquet`` from every finished run."""
        started = time.monotonic()
        _atomic_write(self.out / RUNS_FILE, _parquet_bytes(self.table()))
        self.last_write = time.monotonic()
        self.write_cost = self.last_write - started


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
    done = set(store.done)
    resumed = len(done)
    todo = list(spec.runs(skip=done))
    store.begin()
    total = spec.n_runs
    started = time.perf_counter()
    if progress:
        progress(len(store.done), total)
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
                    progress(len(store.done), total)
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
            progress(len(store.done), total)
