"""TOML out: resolved scenarios and specs through tomli-w, and one-line values for ``--set``.

Floats are written as Python writes them (``repr``: the shortest text that reads back to
the same bits), so a resolved scenario loads to exactly the numbers that produced it.
``inf`` is written as TOML's ``inf``; NaN is refused (no key of a scenario takes it).
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Mapping
from typing import Any

import tomli_w

BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")
"""A bare TOML key part (written without quotes)."""

NAN_REFUSED = "NaN has no place in a resolved scenario"


def _check_no_nan(v: Any) -> None:
    if isinstance(v, float) and math.isnan(v):
        raise ValueError(NAN_REFUSED)
    if isinstance(v, Mapping):
        for x in v.values():
            _check_no_nan(x)
    elif isinstance(v, list | tuple):
        for x in v:
            _check_no_nan(x)


def basic_string(s: str) -> str:
    """``s`` as a TOML basic string (tomli-w's escapes)."""
    return tomli_w.dumps({"v": s})[4:-1]


def _key(k: str) -> str:
    return tomli_w.dumps({k: 0})[: -len(" = 0\n")]


def toml_value(v: Any, allow_nan: bool = False) -> str:
    """``v`` as a one-line inline TOML value (what ``--set KEY=VALUE`` takes as VALUE).

    ``allow_nan``: a NaN (at the top level) is written ``nan`` instead of refused.
    """
    if allow_nan and isinstance(v, float) and math.isnan(v):
        return "nan"
    return _value(v)


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            raise ValueError(NAN_REFUSED)
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(float(v))
    if isinstance(v, str):
        return basic_string(v)
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{_key(k)} = {_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def dumps(data: dict[str, Any], header: str = "") -> str:
    """Serialize a nested dict with tomli-w, after ``header`` as ``#`` comment lines.

    Sub-dicts become tables, lists of dicts arrays of tables (inline when short).

    Raises
    ------
    ValueError
        For a NaN anywhere in ``data``.
    TypeError
        For a value TOML cannot hold.
    """
    _check_no_nan(data)
    printable = "".join(
        c if c == "\n" or (ord(c) >= 0x20 and ord(c) != 0x7F) else "?" for c in header
    )
    lines = [f"# {ln}" if ln else "#" for ln in printable.splitlines()]
    body = tomli_w.dumps(data)
    return ("\n".join(lines) + "\n\n" if lines else "") + body.strip("\n") + "\n"


def dotted(path: Iterable[str | int]) -> str:
    """The key text of ``path`` (parts quoted where they must be): the inverse of
    :func:`parse_key`."""
    out = []
    for p in path:
        if isinstance(p, int) or (BARE_KEY.fullmatch(p) and not p.isdigit()):
            out.append(str(p))
        else:
            out.append(basic_string(p))
    return ".".join(out)
