"""``trajectory.csv``'s text: every double reads back bit for bit, in the shortest digits,
and a table gives the same bytes formatted whole or a block at a time (streamed)."""

from __future__ import annotations

import csv
import io
import itertools
from pathlib import Path

import numpy as np
import pytest

from jibsway.trajectory import TrajectoryWriter, csv_block, csv_bytes, read_table

SPECIAL = [
    0.0,
    -0.0,
    np.inf,
    -np.inf,
    np.nan,
    5e-324,  # the smallest subnormal
    -2.2250738585072014e-308,  # the smallest normal
    1.7976931348623157e308,
    0.1,
    0.3,
    1e16,
    1e-5,
    123456789.0,
    2.0**53 + 2,
]


def random_doubles(rows: int, cols: int, seed: int = 7) -> np.ndarray:
    """Doubles of uniformly random bit patterns (every exponent, subnormals, NaN payloads
    made plain NaN), with :data:`SPECIAL` as the last rows."""
    rng = np.random.default_rng(seed)
    bits = rng.integers(-(2**63), 2**63 - 1, size=(rows, cols), dtype=np.int64, endpoint=True)
    vals = bits.view(np.float64).copy()
    vals[np.isnan(vals)] = np.nan
    tail = np.resize(np.array(SPECIAL), (-(-len(SPECIAL) // cols)) * cols).reshape(-1, cols)
    return np.vstack([vals, tail])


def same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    """Equal as doubles bit for bit (the sign of zero too), NaN equal to NaN."""
    nan = np.isnan(a)
    return bool(
        a.shape == b.shape
        and np.array_equal(nan, np.isnan(b))
        and np.array_equal(a[~nan].view(np.int64), b[~nan].view(np.int64))
    )


def significant_digits(text: str) -> int:
    mantissa = text.lower().split("e")[0].lstrip("+-").replace(".", "")
    return len(mantissa.strip("0")) or 1


def test_every_double_reads_back_bit_for_bit_in_its_shortest_digits():
    table = random_doubles(5_000, 7)
    text = csv_bytes([f"c{i}" for i in range(7)], table).decode("utf-8")
    rows = list(csv.reader(io.StringIO(text)))
    assert rows[0] == [f"c{i}" for i in range(7)]
    back = np.array([[float(v) for v in r] for r in rows[1:]])  # Python's own parser
    assert same_bits(back, table)
    assert same_bits(np.loadtxt(io.StringIO(text), delimiter=",", skiprows=1), table)
    # never longer than Python's shortest round-trip repr (and so never 17 digits for 0.3)
    cells = [v for r in rows[1:] for v in r]
    for cell, value in zip(cells, table.ravel().tolist(), strict=True):
        if np.isfinite(value):
            assert significant_digits(cell) == significant_digits(repr(value)), (cell, value)
    assert "0.3" in cells and "nan" in cells and "-inf" in cells and "-0" in cells


def test_the_other_csv_files_have_the_same_writer():
    """``jibsway.output.csv_text`` (reproduce's ``trajectory_10ms.csv``, identify's records)
    writes the text of ``trajectory.csv``: the same shortest digits, the same bits back."""
    from jibsway.output import csv_text

    table = random_doubles(300, 3, seed=11)
    text = csv_text(["t", "a", "b"], table)
    assert text.encode("utf-8") == csv_bytes(["t", "a", "b"], table)
    rows = list(csv.reader(io.StringIO(text)))
    assert same_bits(np.array([[float(v) for v in r] for r in rows[1:]]), table)
    cells = [v for r in rows[1:] for v in r]
    for cell, value in zip(cells, table.ravel().tolist(), strict=True):
        if np.isfinite(value):
            assert significant_digits(cell) == significant_digits(repr(value)), (cell, value)


@pytest.mark.parametrize("cuts", [(1,), (3, 8193), (8192,), (5000, 9000, 16385)])
def test_blocks_give_the_bytes_of_the_whole(cuts):
    table = random_doubles(17_000, 4, seed=3)
    edges = [0, *cuts, table.shape[0]]
    parts = b"".join(csv_block(table[a:b]) for a, b in itertools.pairwise(edges))
    assert parts == csv_block(table)
    assert csv_block(table[:0]) == b""


def test_the_writer_streams_the_same_file(tmp_path: Path):
    """A sink fed block by block, with a stride, writes the rows of the whole table."""
    from jibsway.engine.stream import Block

    rng = np.random.default_rng(5)
    n = 20_001
    x, u = rng.normal(size=(n, 10)), rng.normal(size=(n, 3))
    sig = rng.normal(size=(n, 2))
    cols = ["t", *(f"x{i}" for i in range(10)), "T", "Fx", "Fl", "s0", "s1"]
    path = tmp_path / "trajectory.csv"
    w = TrajectoryWriter(path, "csv", cols, dt=1e-3, stride=3)
    for k0 in range(0, n, 4099):
        sl = slice(k0, min(k0 + 4099, n))
        m = sl.stop - k0
        w.write(k0, Block(x[sl], np.zeros((m, 1)), u[sl], np.zeros((m, 3)), sig[sl]))
    w.close()
    ks = np.r_[np.arange(0, n, 3), [n - 1] if (n - 1) % 3 else []].astype(int)
    whole = np.column_stack([ks * 1e-3, x[ks], u[ks], sig[ks]])
    assert path.read_bytes() == csv_bytes(cols, whole)
    header, back = read_table(path)
    assert header == cols and same_bits(back, whole)


def test_the_writer_refuses_rows_that_do_not_fit_its_columns(tmp_path: Path):
    """Column names with the commanded inputs but ``commanded=False`` would write rows
    three values short of the header: the writer says so instead."""
    from jibsway.engine.stream import Block

    n = 5
    cols = ["t", *(f"x{i}" for i in range(10)), "T", "Fx", "Fl", "T_cmd", "Fx_cmd", "Fl_cmd"]
    block = Block(np.zeros((n, 10)), np.zeros((n, 1)), np.zeros((n, 3)), np.ones((n, 3)),
                  np.zeros((n, 0)))  # fmt: skip
    for commanded, fits in ((True, True), (False, False)):
        w = TrajectoryWriter(tmp_path / f"{commanded}.csv", "csv", cols, 1e-3, commanded=commanded)
        if fits:
            w.write(0, block)
            w.close()
            header, back = read_table(tmp_path / f"{commanded}.csv")
            assert header == cols and back.shape == (n, len(cols))
        else:
            with pytest.raises(ValueError, match="14 values a row for 17 columns"):
                w.write(0, block)


def test_writing_imports_no_pandas():
    """pyarrow's pa.array(ndarray) imports pandas first: 0.6 s of a fresh simulate's write."""
    import subprocess
    import sys

    code = (
        "import sys, numpy as np; from jibsway.trajectory import csv_bytes; "
        "assert 'pandas' not in sys.modules; "
        "csv_bytes(['a', 'b'], np.ones((3, 2))); print('pandas' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
