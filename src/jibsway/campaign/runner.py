"""Running a sweep: chunks of runs on local threads or a Dask cluster, resumable, nothing lost.

Every finished chunk is written at once as ``DIR/parts/part-<first run>.parquet`` (under a
temporary name, then renamed), so a sweep killed at any moment keeps every chunk it
finished.  ``DIR/runs.parquet`` is rebuilt from them as chunks arrive and once more at the
end, sorted by ``run_id``.  Running the same sweep into the same folder again reads the
parts, skips their runs, and runs only the rest: the final file has every run exactly once,
equal to an uninterrupted sweep's, because a run's numbers depend only on its spec.
A chunk holds runs of one controller, in whole lane blocks where its runs go through the
lanes (:func:`block_chunks`), whatever the order of samples and controllers.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import os
import shlex
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, CancelledError, Future, ThreadPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .. import __version__
from ..analysis.metrics import table2_row
from ..analysis.verdict import REACHED, cause_of_result
from ..engine.batch import run_many
from ..engine.contract import make_model
from ..engine.lanes import LANES, workspace_bytes
from ..engine.memory import available, check_fits, check_run, run_bytes
from ..engine.metric_names import METRIC_NAMES
from ..engine.plan import covered_by_lanes, fixed_step
from ..errors import InputError, install_hint
from ..output import (
    COMPLETE_MARKER,
    check_out_dir,
    inside,
    json_text,
    listed_files,
    mark_written,
    open_inside,
)
from ..scenario import build, dumps
from .report import INVALID
from .spec import ID_COLUMNS, OUTCOME_COLUMNS, RunSpec, SweepSpec

if TYPE_CHECKING:
    import pandas as pd

PARTS = "parts"
SET_ASIDE = "set-aside"
"""Parts a resume does not use (another sweep's, unreadable) go to ``parts/set-aside/``."""
DIGEST_KEY = b"jibsway_digest"
"""Each part records the :meth:`SweepSpec.digest` of its sweep in its parquet metadata."""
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
    notes
        What was found and set aside in the folder (a part of another schema), one line each.
    """

    table: pd.DataFrame
    total: int
    resumed: int
    complete: bool
    wall: float
    notes: tuple[str, ...] = ()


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
    try:
        room: tuple[int, str] | None = available()  # once per chunk: /proc reads per run add up
    except InputError:
        room = None  # a bad memory limit setting: each run's check reports it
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
        if not fixed_step(sc.options):
            text = f'method: a sweep runs "rk4", this run sets {sc.options.method!r}'
            rows[j] = _row(spec, run, INVALID, False, text, math.nan, (), (), {})
            continue
        try:  # a drawn duration or dt that would not fit in memory is this run's status
            copies = 2 if sc.system.sensor.noisy else 1
            check_run(sc.system, sc.options, copies=copies, room=room)
        except InputError as err:
            rows[j] = _row(spec, run, INVALID, False, err.line(), math.nan, (), (), {})
            continue
        systems.append(sc.system)
        options.append(sc.options)
        where.append(j)
    for j, out in zip(where, run_many(systems, options, table2_row), strict=True):
        m = out.metrics
        reached = cause_of_result(out.status, out.events, m) == REACHED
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
            out.engine,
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
    engine: str = "",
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
        engine=engine,  # lanes, single or host (engine/batch.py); empty: not simulated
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
    for name in ("controller", "status", "message", "events", "warnings", "engine", "set"):
        frame[name] = frame[name].astype("str")
    frame["seed"] = frame["seed"].astype("uint64")
    frame["reached"] = frame["reached"].astype(bool)
    for name in ("t_end", *METRIC_NAMES):
        frame[name] = frame[name].astype("float64")
    for name, kind in column_kinds(spec).items():
        frame[name] = frame[name].astype({"float": "float64", "bool": bool}.get(kind, "str"))
    return frame.sort_values("run_id", kind="stable").reset_index(drop=True)


def parquet_bytes(frame: pd.DataFrame) -> bytes:
    buf = io.BytesIO()
    frame.to_parquet(buf, engine="pyarrow", index=False)
    return buf.getvalue()


def _part_bytes(frame: pd.DataFrame, digest: str) -> bytes:
    """A part file: the rows and, in its metadata, the digest of the sweep they belong to."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.Table.from_pandas(frame, preserve_index=False)
    table = table.replace_schema_metadata({**(table.schema.metadata or {}), DIGEST_KEY: digest})
    buf = io.BytesIO()
    pq.write_table(table, buf)
    return buf.getvalue()


def _part_digest(path: Path) -> str | None:
    import pyarrow.parquet as pq

    meta = pq.read_schema(path).metadata or {}
    value = meta.get(DIGEST_KEY)
    return value.decode("ascii", "replace") if value is not None else None


def _atomic_write(path: Path, data: bytes) -> None:
    """``data`` as the file ``path``, whole: written under a new temporary name (never
    through a link planted there), then renamed over it."""
    name = f".tmp-{os.getpid()}-{path.name}"
    tmp = path.with_name(name)
    with contextlib.suppress(FileNotFoundError):  # one of a killed process of this id
        os.unlink(tmp)
    fd = open_inside(path.parent, name, exclusive=True)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.replace(tmp, path)
    finally:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)


def chunks(runs: Sequence[RunSpec], size: int) -> Iterator[list[RunSpec]]:
    """Consecutive runs, ``size`` at a time."""
    for i in range(0, len(runs), size):
        yield list(runs[i : i + size])


def lane_widths(spec: SweepSpec) -> dict[str, int]:
    """Per controller name, the runs one block of the batched engine advances together:
    :data:`~jibsway.engine.lanes.LANES` for a controller whose central run goes through
    the lanes, else 1.

    A controller whose central run is refused gets 1 (its runs' rows say why): refused by
    the scenario or the router (:class:`~jibsway.errors.InputError`), or by a model step,
    as :func:`run_chunk` counts it (``ValueError``, ``ArithmeticError``: a singular
    design, an overflow).  Any other error is raised as it is.
    """
    widths = {}
    central = spec.vary.central()
    for ctrl in spec.controllers:
        run = RunSpec(0, 0, 0, ctrl.name, 0, central)
        try:
            sc = build(spec.document(run), str(spec.scenario_path), spec.scenario_path.parent)
            laned = covered_by_lanes(sc.system, sc.options, make_model(sc.system, sc.options))
        except (InputError, ValueError, ArithmeticError):  # its rows' status, not chunking's
            laned = False
        widths[ctrl.name] = LANES if laned else 1
    return widths


def block_size(size: int, width: int) -> int:
    """Runs per chunk of a controller of lane width ``width`` (:func:`lane_widths`) under
    ``size`` runs at most: the whole blocks that fit, or ``size`` itself when not one does
    (a spec asks for tasks smaller than a block)."""
    size, width = max(1, size), max(1, width)
    return width * (size // width) if size >= width else size


def block_chunks(
    runs: Sequence[RunSpec], size: int, widths: Mapping[str, int]
) -> list[list[RunSpec]]:
    """``runs`` in chunks of one controller each, so that the lane engine gets full blocks.

    Chunked in run order (sample, then controller), a block of one controller of a league
    of ten would hold one or two live runs of its ``LANES``.  Here each controller's runs
    (in their order) go :func:`block_size` at a time (a controller not in ``widths`` has
    width 1), so only its last chunk may hold a part-filled block.  The chunks come in the
    order of their first run; the rows are sorted back by ``run_id`` wherever they are
    kept, so the tables do not depend on the chunking.
    """
    by_controller: dict[str, list[RunSpec]] = {}
    for run in runs:
        by_controller.setdefault(run.controller, []).append(run)
    out: list[list[RunSpec]] = []
    for name, mine in by_controller.items():
        out += chunks(mine, block_size(size, widths.get(name, 1)))
    return sorted(out, key=lambda c: c[0].run_id)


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
        self.notes: list[str] = []
        check_out_dir(out, SWEEP_FILES, (PARTS,))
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
                    "or jibsway; use --fresh to start over, or another folder",
                    "command line",
                )
        if not state.exists():  # no sweep here yet: what it writes must not be there
            for name in (*SWEEP_FILES, COMPLETE_MARKER):
                path = out / name
                if name == "spec.toml" and path.exists() and path.resolve() == spec.path.resolve():
                    continue  # the spec itself, kept in its folder: never written over
                if os.path.lexists(path):
                    raise InputError(
                        "--out",
                        f"{path} is there already and no sweep wrote it (there is no "
                        f"{STATE_FILE}); move it away, or give another folder",
                        "command line",
                    )
        # only part files are read: a note of the user's or the parts set aside are no harm
        foreign = self.parts.is_dir() and any(self.parts.glob("part-*.parquet"))
        if foreign and not state.exists():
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
        """Forget the sweep of this folder (``--fresh``): remove its files, nothing else.

        The parts, the sweep's files and what the folder's marker lists go; a file the user
        put into ``figures/`` or ``kept/``, and parts set aside, stay.
        """
        keep = {self.spec.path.resolve(), self.spec.scenario_path.resolve()}
        ours = [*SWEEP_FILES, COMPLETE_MARKER, *listed_files(self.out)]
        for path in self.parts.glob("part-*.parquet"):
            path.unlink(missing_ok=True)
        for name in ours:
            try:
                path = inside(self.out, name)  # no link on the way: it could lead out
            except InputError:
                continue
            if path.resolve() not in keep and (path.is_file() or path.is_symlink()):
                path.unlink(missing_ok=True)
        for name in sorted({str(Path(n).parent) for n in ours}, key=len, reverse=True):
            folder = self.out / name
            while folder != self.out and folder.is_dir() and not folder.is_symlink():
                with contextlib.suppress(OSError):  # not empty: someone else's files
                    folder.rmdir()
                folder = folder.parent

    def _read_parts(self) -> None:
        import pandas as pd

        digest = self.spec.digest()
        for path in sorted(self.parts.glob("part-*.parquet")):
            try:
                found = _part_digest(path)
                if found != digest:  # same columns, another seed or spec: not these runs
                    what = f"of sweep {found}" if found else "of no recorded sweep"
                    raise ValueError(f"a part {what}, not of this one ({digest})")
                frame = self._valid(pd.read_parquet(path, engine="pyarrow"))
            except Exception as exc:  # unreadable, or not this sweep's: its runs run again
                reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
                where = self._set_aside(path)
                self.notes.append(
                    f"{path}: set aside as {where} ({reason[:200]}); its runs run again"
                )
                continue
            frame = frame[~frame["run_id"].isin(self.done)]  # copied-in duplicates: keep first
            self.frames.append(frame)
            self.done |= set(int(i) for i in frame["run_id"])

    def _set_aside(self, path: Path) -> Path:
        """Move ``path`` out of the way of the resume, into ``parts/set-aside/``."""
        aside = self.parts / SET_ASIDE
        aside.mkdir(exist_ok=True)
        target = aside / path.name
        n = 1
        while os.path.lexists(target):
            target = aside / f"{path.stem}-{n}{path.suffix}"
            n += 1
        os.rename(path, target)
        return target

    def _valid(self, frame: pd.DataFrame) -> pd.DataFrame:
        """The rows of a part that are runs of this sweep, with the table's types.

        A part of another schema raises; rows whose ``run_id`` is outside the sweep, or
        whose point, sample or controller are not those of their ``run_id``, are dropped,
        so a resume counts only this sweep's runs and converges.
        """
        spec = self.spec
        expected = columns(spec)
        if list(frame.columns) != expected:
            missing = [c for c in expected if c not in frame.columns]
            extra = [c for c in frame.columns if c not in expected]
            raise ValueError(
                f"columns differ from this sweep's (missing {missing[:3]}, extra {extra[:3]})"
            )
        frame = _typed(spec, frame)
        ids = frame["run_id"]
        n_c = len(spec.controllers)
        names = [c.name for c in spec.controllers]
        inside = (ids >= 0) & (ids < spec.n_runs)
        ps = ids // n_c
        same = (
            (frame["point"] == ps // spec.samples)
            & (frame["sample"] == ps % spec.samples)
            & (frame["controller"] == [names[int(i) % n_c] for i in ids])
        )
        frame = frame[inside & same]
        return frame[~frame["run_id"].duplicated()]

    def begin(self) -> None:
        """Record what this folder holds before the first chunk is written."""
        spec = self.spec
        header = f"Resolved by jibsway {__version__} from {spec.scenario_path}"
        state = {
            "jibsway_version": __version__,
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
        part = self.parts / f"part-{first:010d}-{len(rows)}.parquet"
        _atomic_write(part, _part_bytes(frame, self.spec.digest()))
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
        _atomic_write(self.out / RUNS_FILE, parquet_bytes(self.table()))
        mark_written(self.out, [RUNS_FILE])  # the command's final write may replace it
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
    if scheduler is None:
        _check_memory(spec, workers or os.cpu_count() or 1)
    client = (
        connect_scheduler(scheduler) if scheduler else None
    )  # refuse a bad address before writing
    try:
        store = _Store(out, spec, fresh)
    except BaseException:
        if client is not None:
            _close(client)
        raise
    done = set(store.done)
    resumed = len(done)
    todo = list(spec.runs(skip=done))
    store.begin()
    total = spec.n_runs
    started = time.perf_counter()
    if progress:
        progress(len(store.done), total)
    work = block_chunks(todo, spec.chunk, lane_widths(spec))
    try:
        if client is not None:
            _run_dask(spec, work, client, store, total, progress)
        else:
            _run_local(spec, work, workers or os.cpu_count() or 1, store, total, progress)
    finally:
        store.write_table()
        if client is not None:
            _close(client)
    table = store.table()
    wall = time.perf_counter() - started
    return SweepOutcome(table, total, resumed, len(table) == total, wall, tuple(store.notes))


def _check_memory(spec: SweepSpec, workers: int) -> None:
    """Refuse a sweep whose runs, ``workers`` at a time, would not fit in memory."""
    central = spec.vary.central()
    for ctrl in spec.controllers:
        run = RunSpec(0, 0, 0, ctrl.name, 0, central)
        sc = build(spec.document(run), str(spec.scenario_path), spec.scenario_path.parent)
        noisy = sc.system.sensor.noisy
        # per thread: one set of engine buffers, and each run's noise table twice
        copies = workers * (1 + (2 * min(spec.chunk, spec.n_runs) if noisy else 0))
        # the lane engine holds LANES trajectories per thread (engine/lanes.py)
        per_thread = max(run_bytes(sc.system, sc.options), workspace_bytes(sc.options.n_steps))
        check_fits(
            copies * per_thread,
            f"{workers} threads of runs of {sc.options.n_steps + 1:,} samples",
            "duration",
            str(spec.scenario_path),
        )


def _run_local(
    spec: SweepSpec,
    work: list[list[RunSpec]],
    workers: int,
    store: _Store,
    total: int,
    progress: Progress | None,
) -> None:
    # threads, not processes: the compiled loop releases the GIL, and threads share it
    pool = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="jibsway-sweep")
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


CONNECT_TIMEOUT = 10.0
"""Seconds the whole connection to a scheduler may take, probe and handshake included."""
LOST_AFTER = 20.0
"""Seconds a sweep waits for a scheduler that stopped answering before it gives up."""


def _probe(address: str, timeout: float) -> None:
    """Refuse, in one line, an address where no Dask scheduler answers.

    Only ``tcp://`` (or a bare ``host:port``) and ``tls://`` are supported.  On TCP a Dask
    scheduler speaks first (its handshake); silence is then asked an HTTP question, so the
    message can say whether an HTTP server (a dashboard port), a silent listener or some
    other program answered.
    """
    import socket

    scheme, sep, rest = address.partition("://")
    if not sep:
        scheme, rest = "tcp", address
    if scheme not in ("tcp", "tls"):
        raise InputError(
            "--scheduler",
            f"{scheme}:// is not supported; give the scheduler's tcp://HOST:PORT address",
            "command line",
        )
    host, colon, port_text = rest.rstrip("/").rpartition(":")
    host = host.strip("[]")
    if not colon or not host or not port_text.isdigit() or not 0 < int(port_text) < 65536:
        raise InputError(
            "--scheduler", f"give tcp://HOST:PORT (port 1-65535), got {address!r}", "command line"
        )
    port = int(port_text)
    try:
        sock = socket.create_connection((host, port), timeout=timeout / 3)
    except socket.gaierror:
        raise InputError(
            "--scheduler", f"unknown host {host!r} in {address}", "command line"
        ) from None
    except TimeoutError:
        raise InputError(
            "--scheduler", f"no answer from {address} within {timeout / 3:g} s", "command line"
        ) from None
    except OSError as exc:
        raise InputError(
            "--scheduler",
            f"nothing accepts connections at {address} ({exc.strerror or exc})",
            "command line",
        ) from None
    with sock:
        if scheme == "tls":  # the peer waits for our TLS hello: the client's handshake checks it
            return
        sock.settimeout(timeout / 3)
        greeting = b""
        try:
            greeting = sock.recv(4096)
        except TimeoutError:
            pass
        except OSError as exc:
            raise InputError(
                "--scheduler", f"{address} closed the connection ({exc})", "command line"
            ) from None
        if b"pickle-protocol" in greeting or b"compression" in greeting:
            return
        if greeting:
            shown = greeting[:40].decode("ascii", "replace").strip()
            raise InputError(
                "--scheduler",
                f"{address} is not a Dask scheduler (it sent {shown!r})",
                "command line",
            )
        try:
            sock.sendall(
                b"GET / HTTP/1.0\r\nHost: " + host.encode("ascii", "replace") + b"\r\n\r\n"
            )
            reply = sock.recv(64)
        except OSError:
            reply = b""
        if reply.startswith(b"HTTP/"):
            raise InputError(
                "--scheduler",
                f"an HTTP server answered at {address}, not a Dask scheduler (the dashboard "
                "port? the scheduler's port is usually 8786)",
                "command line",
            )
        raise InputError(
            "--scheduler",
            f"a TCP listener at {address} sent nothing within {timeout / 3:g} s; not a Dask "
            "scheduler",
            "command line",
        )


def connect_scheduler(address: str, timeout: float = CONNECT_TIMEOUT) -> Any:
    """A Dask client of ``address``; every way that fails is one InputError within ``timeout``."""
    import threading

    try:
        from distributed import Client
    except ImportError:
        raise InputError(
            "--scheduler", "needs dask.distributed: " + install_hint("cluster")
        ) from None
    started = time.monotonic()
    _probe(address, timeout * 0.6)
    _quiet_distributed()
    box: dict[str, Any] = {}

    def connect() -> None:
        try:
            box["client"] = Client(
                address, timeout=max(1.0, timeout - (time.monotonic() - started))
            )
        except BaseException as exc:  # reported by the caller, in one line
            box["error"] = exc

    worker = threading.Thread(target=connect, name="jibsway-connect", daemon=True)
    worker.start()
    worker.join(max(1.0, timeout - (time.monotonic() - started)) + 1.0)
    if worker.is_alive():
        raise InputError(
            "--scheduler",
            f"{address} accepted the connection but did not complete Dask's handshake within "
            f"{timeout:g} s",
            "command line",
        )
    if "error" in box:
        exc = box["error"]
        text = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise InputError(
            "--scheduler", f"no Dask scheduler reachable at {address} ({text})", "command line"
        )
    return box["client"]


def _quiet_distributed() -> None:
    """distributed logs a lost scheduler as tracebacks; the sweep says it in one line."""
    import logging

    silent = logging.CRITICAL + 1
    names = [n for n in logging.Logger.manager.loggerDict if n.startswith("distributed")]
    for name in ("distributed", *names):
        log = logging.getLogger(name)
        log.setLevel(silent)
        for handler in log.handlers:  # records of child loggers reach these too
            handler.setLevel(silent)


def _close(client: Any) -> None:
    with contextlib.suppress(Exception):
        client.close(timeout=2)


def _run_dask(
    spec: SweepSpec,
    work: list[list[RunSpec]],
    client: Any,
    store: _Store,
    total: int,
    progress: Progress | None,
) -> None:
    from distributed import wait as dask_wait

    # named keys: a resubmitted chunk (a worker died) is the same task, not a new one
    futures = [
        client.submit(run_chunk, spec, chunk, key=f"jibsway-{spec.digest()}-{chunk[0].run_id}")
        for chunk in work
    ]
    pending = set(futures)
    lost: float | None = None
    while pending:
        try:
            done, pending = dask_wait(pending, timeout=1.0, return_when="FIRST_COMPLETED")
        except TimeoutError:
            done = set()
        except CancelledError:  # distributed's FuturesCancelledError: the scheduler is gone
            raise _lost(client, store, total, None) from None
        except Exception as exc:
            raise _lost(client, store, total, exc) from None
        for fut in done:
            try:
                rows = fut.result(timeout=LOST_AFTER)
            except Exception as exc:
                raise _lost(client, store, total, exc) from None
            store.add(rows)
            if progress:
                progress(len(store.done), total)
        if client.status == "running":
            lost = None
        elif lost is None:
            lost = time.monotonic()
        elif time.monotonic() - lost > LOST_AFTER:
            raise _lost(client, store, total, None)


def _lost(client: Any, store: _Store, total: int, exc: BaseException | None) -> InputError:
    """The one line for a scheduler that went away or a task that failed mid-sweep."""
    address = str(getattr(getattr(client, "scheduler", None), "address", "") or "")
    cause = "stopped answering" if exc is None else f"failed a task ({type(exc).__name__}: {exc})"
    cause = cause.splitlines()[0][:300]
    return InputError(
        "--scheduler",
        f"the scheduler at {address} {cause}; {len(store.done)} of {total} runs are kept in "
        f"{store.parts}; run the same command again to complete the sweep",
        "command line",
    )
