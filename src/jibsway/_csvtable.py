"""Reading a CSV data table a user gives: bounded by size, by field and by encoding.

:func:`read_csv_text` reads a file's text (its size checked before the read, a byte-order
mark dropped, another encoding refused in words), and :func:`csv_rows` gives its rows one
at a time, so that a caller converts them into an array without holding every cell as a
string (a 900 MB file held so took 5.7 GB).  Every failure is one :class:`InputError`.
"""

from __future__ import annotations

import csv
from collections import Counter
from collections.abc import Iterator, Sequence
from pathlib import Path

from ._io import read_bytes
from .errors import InputError

_BOMS = (
    (b"\xef\xbb\xbf", None),
    (b"\x00\x00\xfe\xff", "UTF-32"),
    (b"\xff\xfe\x00\x00", "UTF-32"),
    (b"\xfe\xff", "UTF-16"),
    (b"\xff\xfe", "UTF-16"),
)


def read_csv_text(path: Path, key: str, limit: int, what: str, source: str | None = None) -> str:
    """The text of ``path``: at most ``limit`` bytes (refused from its size before it is
    read), UTF-8 with or without a byte-order mark.

    Raises
    ------
    InputError
        Naming ``key`` and ``source`` (default: the path): the file's kind or size
        (:func:`jibsway._io.read_bytes`), or text that is not UTF-8 (UTF-16 and UTF-32 are
        named, so that the message says how to save the file).
    """
    where = source if source is not None else str(path)
    raw = read_bytes(path, key, where, limit=limit, what=what)
    for bom, encoding in _BOMS:
        if raw.startswith(bom):
            if encoding is not None:
                raise InputError(key, f"is {encoding} text; save the {what} as UTF-8", where)
            raw = raw[len(bom) :]
            break
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(
            key,
            f"is not UTF-8 text (byte 0x{raw[exc.start]:02x} at offset {exc.start:,}); "
            f"save the {what} as UTF-8",
            where,
        ) from None


def csv_rows(text: str, key: str, source: str | None) -> Iterator[tuple[int, list[str]]]:
    """``(line, cells)`` of each row of ``text`` that has a non-blank cell.

    Raises
    ------
    InputError
        A field longer than ``csv.field_size_limit()`` characters (131,072 unless changed),
        or text the csv module cannot read, with its line.
    """
    reader = csv.reader(_lines(text))
    while True:
        try:
            row = next(reader)
        except StopIteration:
            return
        except csv.Error as exc:
            if "field limit" in str(exc):
                what = f"a field is longer than {csv.field_size_limit():,} characters"
            else:
                what = f"not CSV: {exc}"
            raise InputError(key, f"line {reader.line_num}: {what}", source) from None
        if any(c.strip() for c in row):
            yield reader.line_num, row


def _lines(text: str) -> Iterator[str]:
    """The lines of ``text`` with their ends, one at a time (``io.StringIO`` would hold a
    copy of four bytes a character)."""
    if "\n" not in text:  # one line, or lines that end in \r alone
        yield from text.splitlines(keepends=True)
        return
    start = 0
    while start < len(text):
        end = text.find("\n", start)
        end = len(text) if end < 0 else end + 1
        yield text[start:end]
        start = end


def duplicate(header: Sequence[str]) -> str | None:
    """The first name that appears more than once in ``header`` (in linear time)."""
    counts = Counter(header)
    return next((c for c in header if counts[c] > 1), None)
