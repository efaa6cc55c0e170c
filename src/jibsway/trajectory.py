"""A run folder's trajectory file: ``trajectory.csv``, ``trajectory.parquet`` or ``.mat``.

Every format holds the columns of ``trajectory.csv`` (``t``, the ten states, the applied
inputs, the commanded inputs when an actuator model is on, the controller's signals, then
the derived ``payload_x``, ``payload_y``, ``payload_z`` [m] and ``rope_tension`` [N] of
:mod:`jibsway.engine.derived`), one row per logged sample, in SI units with angles in rad:

``csv``
    Text with a header; each float as the shortest decimal that reads back to the same
    double, bit for bit (``0.3``, ``-8.56942303411604e-13``, ``nan``, ``inf``): the
    digits of Python's ``repr``, though not always its spelling (``-0`` and ``0.00001``
    where ``repr`` gives ``-0.0`` and ``1e-05``).  Written by pyarrow's CSV writer (C++),
    about four times faster than formatting each value in Python
    (``benchmarks/bench_csv.py``).
``parquet``
    One float64 column per name (Apache Parquet, zstd-compressed, written a row group at a
    time as the run goes): the format of long runs.
``mat``
    A MATLAB file (``scipy.io.savemat``, format 5): a struct ``trajectory`` with one column
    vector per column, named by :func:`matlab_names`; the cell arrays ``columns`` (the
    names of ``trajectory.csv``, in order), ``fields`` (the struct's field of each) and
    ``signals`` (the columns that are the controller's signals); the structs ``units`` and
    ``descriptions`` (by field: each column's SI unit, ``''`` where it has none or mixes
    units, and what it is, :func:`describe_column`); the char arrays ``scenario`` (the
    resolved scenario, the text of ``scenario.resolved.toml``) and ``jibsway_version``.

:class:`TrajectoryWriter` writes any of them from the blocks of a run as it goes (it is a
sink of :func:`jibsway.engine.simulate`); :func:`read_table` reads any of them back.
"""

from __future__ import annotations

import keyword
import re
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ._io import check_readable
from .engine.derived import DERIVED_NAMES, DERIVED_TEXT, Derived
from .engine.memory import CSV_BLOCK_ROWS
from .engine.stream import Block
from .errors import InputError

if TYPE_CHECKING:
    from .engine.system import CraneSystem

FORMATS = ("csv", "parquet", "mat")
FILE_NAMES = {fmt: f"trajectory.{fmt}" for fmt in FORMATS}
TRAJECTORY_NAMES = tuple(FILE_NAMES.values())
"""The trajectory file of a run folder: one of these (``simulate`` writes exactly one)."""
LONG_RUN_SAMPLES = 100_000
"""A run of more samples than this (100 s at dt = 1 ms) streams, and writes
``trajectory.parquet`` unless ``--format`` says otherwise; a shorter run is kept in memory
and writes ``trajectory.csv``, as it always did."""
PREVIEW_ROWS = 30_000
"""Rows of a streamed run kept in memory for ``view.html`` and the ``--plot`` figures (every
n-th sample, evenly spaced; the trajectory file has every logged sample)."""
MATLAB_NAME_MAX = 63  # namelengthmax
_PARQUET: dict[str, Any] = {"compression": "zstd", "use_dictionary": False}
"""Floats of a trajectory rarely repeat: dictionary pages cost memory and bytes for nothing."""


def is_long(samples: int) -> bool:
    """Whether a run of ``samples`` samples is long (streams; Parquet by default)."""
    return samples > LONG_RUN_SAMPLES


def default_format(samples: int) -> str:
    """``"parquet"`` for a long run, ``"csv"`` otherwise."""
    return "parquet" if is_long(samples) else "csv"


def columns_of(system: CraneSystem) -> list[str]:
    """The columns of ``system``'s trajectory (:meth:`SimulationResult.columns`), before a run."""
    from .model.devices import INPUT_NAMES, STATE_NAMES

    cols = ["t", *STATE_NAMES, *INPUT_NAMES]
    if system.actuator.enabled:
        cols += [f"{n}_cmd" for n in INPUT_NAMES]
    from .model.plants import state_names

    cols += list(system.controller.signal_names) + list(state_names(system.plant_model))
    return cols + list(DERIVED_NAMES)


def file_name(fmt: str) -> str:
    """The trajectory file's name for format ``fmt`` (``trajectory.<fmt>``)."""
    if fmt not in FILE_NAMES:
        raise InputError("--format", f"must be one of {', '.join(FORMATS)}, got {fmt!r}")
    return FILE_NAMES[fmt]


def matlab_names(columns: list[str]) -> list[str]:
    """Valid MATLAB identifiers for ``columns``, one each, all different.

    The names of ``trajectory.csv`` are kept when they are identifiers already (every
    built-in column and signal is).  Otherwise every character that is not a letter, digit
    or ``_`` becomes ``_``; a name that does not start with a letter gets the prefix ``x``;
    names are cut to 63 characters; a name met before gets ``_2``, ``_3``, ... .
    """
    out: list[str] = []
    seen: set[str] = set()
    for name in columns:
        ident = re.sub(r"[^A-Za-z0-9_]", "_", name)
        if not re.match(r"[A-Za-z]", ident):
            ident = "x" + ident
        ident = ident[:MATLAB_NAME_MAX]
        if keyword.iskeyword(ident) or ident in _MATLAB_KEYWORDS:
            ident = (ident + "_")[:MATLAB_NAME_MAX]
        base, i = ident, 1
        while ident in seen:
            i += 1
            tail = f"_{i}"
            ident = base[: MATLAB_NAME_MAX - len(tail)] + tail
        seen.add(ident)
        out.append(ident)
    return out


_MATLAB_KEYWORDS = {
    "break", "case", "catch", "classdef", "continue", "else", "elseif", "end", "for",
    "function", "global", "if", "otherwise", "parfor", "persistent", "return", "spmd",
    "switch", "try", "while",
}  # fmt: skip


def csv_block(table: np.ndarray) -> bytes:
    """Rows of ``trajectory.csv`` (no header), each ending in a newline, as UTF-8 bytes.

    ``table`` has shape (rows, columns), float64.  Each value is the shortest text that
    reads back to the same double (see the module docstring); a block of rows gives the
    same bytes whether it is formatted whole or in parts, so a streamed file equals the
    file of the same run kept in memory.  The package's one writer of float tables in CSV
    (the trajectories, the records, the matrices of ``linearize``); ``CSV_BLOCK_ROWS``
    rows are formatted at a time (:mod:`jibsway.engine.memory` counts one block's memory).
    """
    if table.shape[0] == 0:
        return b""
    import pyarrow as pa
    import pyarrow.csv as pacsv

    options = pacsv.WriteOptions(
        include_header=False, quoting_style="none", batch_size=CSV_BLOCK_ROWS
    )
    parts = []
    names = [str(i) for i in range(table.shape[1])]  # not written
    # the C library's allocator, not pyarrow's default pool (mimalloc), which kept 20 to
    # 45 MB more resident for fig2's text, in two threads, whose pages cost system time
    pool = pa.system_memory_pool()
    for start in range(0, table.shape[0], CSV_BLOCK_ROWS):
        block = np.asarray(table[start : start + CSV_BLOCK_ROWS], dtype=np.float64)
        # from the buffers: pa.array(ndarray) imports pandas first (0.6 s in a fresh process)
        cols = [np.ascontiguousarray(block[:, i]) for i in range(block.shape[1])]
        f64 = pa.float64()
        arrays = [pa.Array.from_buffers(f64, len(c), [None, pa.py_buffer(c)]) for c in cols]
        sink = pa.BufferOutputStream(memory_pool=pool)
        data = pa.Table.from_arrays(arrays, names=names)
        pacsv.write_csv(data, sink, write_options=options, memory_pool=pool)
        parts.append(sink.getvalue().to_pybytes())
    return b"".join(parts)


def csv_bytes(columns: list[str], table: np.ndarray) -> bytes:
    """The whole ``trajectory.csv``: the header line, then :func:`csv_block` of ``table``."""
    return (",".join(columns) + "\n").encode("utf-8") + csv_block(table)


def _arrow_table(columns: list[str], table: np.ndarray) -> Any:
    import pyarrow as pa

    return pa.table({name: table[:, i] for i, name in enumerate(columns)})


_STATE_TEXT = {
    "alpha": ("rad", "slew angle of the jib"),
    "x": ("m", "trolley position along the jib"),
    "l": ("m", "rope length"),
    "theta1": ("rad", "payload swing in the jib's vertical plane"),
    "theta2": ("rad", "payload swing across the jib"),
}
_INPUT_TEXT = {
    "T": ("N m", "slew torque"),
    "Fx": ("N", "trolley force"),
    "Fl": ("N", "hoist force"),
}
_AXIS_UNIT = {"alpha": "rad", "x": "m", "l": "m"}
_SIGNAL_TEXT: dict[str, tuple[str, str]] = {
    "e_{a}": ("{u}", "tracking error q - r(t) of {a} (pd)"),
    "z_{a}": ("{u} s", "integral of the tracking error of {a} (lqi, mpc)"),
    "S_{q}": ("", "sliding surface of {q}: an error rate plus gains times errors, which may "
              "mix axes and units (smc, hsmc, rasmc)"),
    "sigma_{a}": ("", "combined sliding variable of {a} (rasmc, variant consistent)"),
    "lambda_{i}": ("", "adaptive gain estimate lambda_{i} (rasmc)"),
    "f{i}{j}_hat": ("", "friction coefficient estimate f_{i}{j} (rasmc)"),
    "d{i}_hat": ("", "disturbance estimate d_{i} of generalized coordinate {i} (rasmc)"),
    "m_hat": ("kg", "payload mass estimate (rasmc)"),
    "V_sigma": ("", "1/2 sigma^T sigma, the part of the Lyapunov function the controller "
                "computes (rasmc, variant consistent)"),
    "V_dot": ("", "the rate of V_sigma that the control law imposes (rasmc, variant consistent)"),
    "omega_{w}": ("", "adaptive friction-parameter estimate omega_hat ({w}) (asrc)"),
    "mpc_iterations": ("", "iterations of the last QP solve (mpc)"),
    "mpc_cost": ("", "optimal cost of the last QP (mpc)"),
    "mpc_swing_slack": ("rad", "largest slack of the swing constraints in the last QP, 0 when "
                        "they hold (mpc)"),
}  # fmt: skip
_SIGNAL_PATTERNS = [
    (
        re.compile(
            "^"
            + re.escape(key)
            .replace(r"\{a\}", "(?P<a>alpha|x|l)")
            .replace(r"\{q\}", "(?P<q>alpha|x|l|theta1|theta2)")
            .replace(r"\{i\}", "(?P<i>[1-5])")
            .replace(r"\{j\}", "(?P<j>[12])")
            .replace(r"\{w\}", "(?P<w>alpha1|alpha2|x1|x2|l)")
            + "$"
        ),
        unit,
        text,
    )
    for key, (unit, text) in _SIGNAL_TEXT.items()
]


def describe_column(name: str) -> tuple[str, str]:
    """The SI unit (``""``: none, or mixed) and the meaning of trajectory column ``name``.

    Built-in columns (time, states, inputs, commanded inputs, the derived columns) and the
    built-in controllers' signals are described; any other name is a signal of a user's controller.
    """
    from .model.devices import STATE_NAMES

    if name == "t":
        return "s", "time"
    base, rate = (name[: -len("_dot")], True) if name.endswith("_dot") else (name, False)
    if base in _STATE_TEXT and name in STATE_NAMES:
        unit, text = _STATE_TEXT[base]
        return (f"{unit}/s", f"rate of the {text}") if rate else (unit, text)
    if name in _INPUT_TEXT:
        unit, text = _INPUT_TEXT[name]
        return unit, f"applied {text} (after the drive model, when there is one)"
    if name in DERIVED_TEXT:
        return DERIVED_TEXT[name]
    if name.endswith("_cmd") and name[:-4] in _INPUT_TEXT:
        unit, text = _INPUT_TEXT[name[:-4]]
        return unit, f"commanded {text} (the controller's output, before the drive model)"
    for pattern, unit, text in _SIGNAL_PATTERNS:
        m = pattern.match(name)
        if m:
            groups = m.groupdict()
            return unit.format(u=_AXIS_UNIT.get(groups.get("a") or "")), text.format(**groups)
    return "", "a signal of the scenario's controller (named by it; not described here)"


def _cells(values: list[str]) -> np.ndarray:
    cells = np.empty((1, len(values)), dtype=object)
    for i, v in enumerate(values):
        cells[0, i] = v
    return cells


def _mat_dict(columns: list[str], table: np.ndarray, scenario_toml: str) -> dict[str, Any]:
    from . import __version__
    from .model.devices import INPUT_NAMES, STATE_NAMES

    fields = matlab_names(columns)
    struct = {f: np.ascontiguousarray(table[:, i]) for i, f in enumerate(fields)}
    described = [describe_column(c) for c in columns]
    built_in = {"t", *STATE_NAMES, *INPUT_NAMES, *(f"{n}_cmd" for n in INPUT_NAMES)}
    built_in.update(DERIVED_NAMES)
    return {
        "trajectory": struct,
        "columns": _cells(columns),
        "fields": _cells(fields),
        "signals": _cells([c for c in columns if c not in built_in]),
        "units": {f: unit for f, (unit, _) in zip(fields, described, strict=True)},
        "descriptions": {f: text for f, (_, text) in zip(fields, described, strict=True)},
        "scenario": scenario_toml,
        "jibsway_version": __version__,
    }


def table_bytes(
    fmt: str, columns: list[str], table: np.ndarray, scenario_toml: str = ""
) -> str | bytes:
    """The whole trajectory file of format ``fmt`` for an in-memory table.

    ``scenario_toml`` (the resolved scenario) goes into a MATLAB file; the other formats
    have it beside them in ``scenario.resolved.toml`` only.
    """
    if fmt == "csv":
        return csv_bytes(columns, table)
    import io

    buf = io.BytesIO()
    if fmt == "parquet":
        import pyarrow.parquet as pq

        pq.write_table(_arrow_table(columns, table), buf, **_PARQUET)
    elif fmt == "mat":
        import scipy.io

        scipy.io.savemat(buf, _mat_dict(columns, table, scenario_toml), oned_as="column")
    else:
        file_name(fmt)  # says what is allowed
    return buf.getvalue()


class TrajectoryWriter:
    """A sink that writes a run's samples to a trajectory file as the run goes.

    Parameters
    ----------
    path
        The file (a temporary one: the output folder moves it in whole).
    fmt
        ``"csv"``, ``"parquet"`` or ``"mat"``.  CSV and Parquet are written a block at a
        time; a MATLAB file cannot grow, so its rows are kept and written at :meth:`close`.
    columns
        The names of :meth:`jibsway.engine.result.SimulationResult.columns`.
    dt
        The integration step [s]: sample ``k`` is at ``t = k * dt``.
    stride
        Log every ``stride``-th sample (``log_dt / dt``); the run's last sample is always
        logged, so the file ends where the run did.
    commanded
        Whether the commanded inputs are columns (an actuator model is on).
    scenario_toml
        The resolved scenario, kept in a MATLAB file (``scenario``).
    derive
        The run's derived columns (:class:`jibsway.engine.derived.Derived`), which then
        follow the others (as ``columns`` names them: :func:`columns_of`); None: none.
    """

    def __init__(
        self,
        path: Path,
        fmt: str,
        columns: list[str],
        dt: float,
        stride: int = 1,
        commanded: bool = False,
        scenario_toml: str = "",
        derive: Derived | None = None,
    ) -> None:
        file_name(fmt)
        self.derive = derive
        self.scenario_toml = scenario_toml
        self.path = Path(path)
        self.fmt = fmt
        self.columns = list(columns)
        self.dt = dt
        self.stride = max(1, int(stride))
        self.commanded = commanded
        self.rows = 0
        self._last: np.ndarray | None = None  # the newest sample seen, if not logged
        self._kept: list[np.ndarray] = []
        self._fh: Any = None
        self._pq: Any = None
        if fmt == "csv":
            self._fh = open(self.path, "wb")  # noqa: SIM115
            self._fh.write((",".join(self.columns) + "\n").encode("utf-8"))

    def _table(self, ks: np.ndarray, block: Block) -> np.ndarray:
        """The rows of samples ``ks`` (their states etc. in ``block``)."""
        t = ks * self.dt
        parts: list[np.ndarray] = [t[:, None], block.x, block.u]
        if self.commanded:
            parts.append(block.u_cmd)
        parts.append(block.signals)
        p = block.p if block.p.shape[0] == block.x.shape[0] else np.zeros((t.size, 0))
        parts.append(p)
        if self.derive is not None:
            parts.append(self.derive(t, block.x, block.u, p, block.hoist))
        return np.hstack(parts)

    def write(self, k0: int, block: Block) -> None:
        """Log samples ``k0, k0 + 1, ...`` of ``block`` that fall on the logging grid."""
        m = block.x.shape[0]
        if m == 0:
            return
        first = (-k0) % self.stride
        if self.stride == 1:
            table = self._table(np.arange(k0, k0 + m), block)
        else:
            ks = np.arange(k0 + first, k0 + m, self.stride)
            table = self._table(ks, Block(*(a[first :: self.stride] for a in block)))
        if self.stride > 1 and (k0 + m - 1) % self.stride != 0:
            end = np.arange(k0 + m - 1, k0 + m)
            self._last = self._table(end, Block(*(a[m - 1 :] for a in block)))
        else:
            self._last = None
        self._emit(table)

    def _emit(self, table: np.ndarray) -> None:
        if table.shape[0] == 0:
            return
        if table.shape[1] != len(self.columns):  # a column list and flags that disagree
            raise ValueError(
                f"{table.shape[1]} values a row for {len(self.columns)} columns "
                f"(commanded={self.commanded}, derived={self.derive is not None})"
            )
        self.rows += table.shape[0]
        if self.fmt == "csv":
            self._fh.write(csv_block(table))
        elif self.fmt == "parquet":
            import pyarrow.parquet as pq

            part = _arrow_table(self.columns, table)
            if self._pq is None:
                self._pq = pq.ParquetWriter(self.path, part.schema, **_PARQUET)
            self._pq.write_table(part)
        else:
            self._kept.append(table.copy())

    def close(self) -> None:
        """Log the run's last sample if it was off the grid, and finish the file."""
        if self._last is not None:
            self._emit(self._last)
            self._last = None
        if self.fmt == "csv" and self._fh is not None:
            self._fh.close()
            self._fh = None
        elif self.fmt == "parquet":
            if self._pq is None:  # no rows: still a file with the columns
                import pyarrow.parquet as pq

                empty = np.zeros((0, len(self.columns)))
                pq.write_table(_arrow_table(self.columns, empty), self.path, **_PARQUET)
            else:
                self._pq.close()
                self._pq = None
        elif self.fmt == "mat":
            import scipy.io

            table = np.concatenate(self._kept) if self._kept else np.zeros((0, len(self.columns)))
            self._kept = []
            with open(self.path, "wb") as fh:
                mat = _mat_dict(self.columns, table, self.scenario_toml)
                scipy.io.savemat(fh, mat, oned_as="column")

    def abort(self) -> None:
        """Close the file without finishing it (the run failed; the file is thrown away)."""
        if self._fh is not None:
            self._fh.close()
            self._fh = None
        if self._pq is not None:
            self._pq.close()
            self._pq = None
        self._kept = []


def read_table(path: Path, wanted: tuple[str, ...] = ()) -> tuple[list[str], np.ndarray]:
    """The header and the rows of a trajectory file of any format (by its suffix).

    ``wanted`` limits the columns read from a Parquet or MATLAB file to these (and those of
    them it has), in the file's order; a CSV file is read whole.

    Raises
    ------
    InputError
        For a file that is not a trajectory (unreadable, malformed, not a table of floats).
    """
    src = str(path)
    check_readable(path)
    suffix = Path(path).suffix.lower()
    try:
        if suffix == ".parquet":
            import pyarrow.parquet as pq

            names = pq.read_schema(path).names
            use = [c for c in names if not wanted or c in wanted]
            tab = pq.read_table(path, columns=use)
            data = (
                np.column_stack(
                    [tab.column(c).to_numpy().astype(np.float64, copy=False) for c in use]
                )
                if use
                else np.zeros((0, 0))
            )
            return use, data.reshape(tab.num_rows, len(use))
        if suffix == ".mat":
            return _read_mat(path, wanted)
        if suffix == ".csv":
            import warnings

            with open(path, encoding="utf-8", newline="") as fh:
                header = fh.readline(2**20).strip().split(",")
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", UserWarning)
                    table = np.loadtxt(fh, delimiter=",", dtype=np.float64, ndmin=2)
            return header, table
    except InputError:
        raise
    except Exception as exc:  # pyarrow and scipy raise their own kinds for a bad file
        raise InputError("(file)", f"not a trajectory written by simulate: {exc}", src) from None
    raise InputError("(file)", f"not a trajectory file ({', '.join(TRAJECTORY_NAMES)})", src)


def _read_mat(path: Path, wanted: tuple[str, ...]) -> tuple[list[str], np.ndarray]:
    import scipy.io

    data = scipy.io.loadmat(path, squeeze_me=False, struct_as_record=True)
    struct = data["trajectory"]
    columns = [str(np.asarray(c).ravel()[0]) for c in np.asarray(data["columns"]).ravel()]
    fields = [str(np.asarray(c).ravel()[0]) for c in np.asarray(data["fields"]).ravel()]
    use = [(c, f) for c, f in zip(columns, fields, strict=True) if not wanted or c in wanted]
    cols = [np.asarray(struct[f][0, 0], dtype=np.float64).ravel() for _, f in use]
    rows = cols[0].size if cols else 0
    table = np.column_stack(cols) if cols else np.zeros((rows, 0))
    return [c for c, _ in use], table.reshape(rows, len(use))
