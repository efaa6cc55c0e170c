"""A small TOML writer for resolved scenarios (tables, scalars, arrays, inline tables).

Floats are written with ``repr``, the shortest text that reads back to the same bits, so a
resolved scenario loads to exactly the numbers that produced it.
"""

from __future__ import annotations

import math
from typing import Any


def _string(s: str) -> str:
    """A TOML basic string; control characters as \\uXXXX escapes."""
    out = []
    for c in s:
        if c == "\\":
            out.append("\\\\")
        elif c == '"':
            out.append('\\"')
        elif ord(c) < 0x20 or ord(c) == 0x7F:
            out.append(f"\\u{ord(c):04x}")
        else:
            out.append(c)
    return '"' + "".join(out) + '"'


def _key(k: str) -> str:
    if k and all(c.isascii() and (c.isalnum() or c in "_-") for c in k):
        return k
    return _string(k)


def toml_value(v: Any, allow_nan: bool = False) -> str:
    """``v`` as an inline TOML value (what ``--set KEY=VALUE`` takes as VALUE)."""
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
            raise ValueError("NaN has no place in a resolved scenario")
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return _string(v)
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{_key(k)} = {_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def _is_table_array(v: Any) -> bool:
    return isinstance(v, list) and len(v) > 0 and all(isinstance(x, dict) for x in v)


def dumps(data: dict[str, Any], header: str = "") -> str:
    """Serialize a nested dict; sub-dicts become tables, lists of dicts arrays of tables."""
    printable = "".join(
        c if c == "\n" or (ord(c) >= 0x20 and ord(c) != 0x7F) else "?" for c in header
    )
    lines: list[str] = [f"# {ln}" if ln else "#" for ln in printable.splitlines()]
    if lines:
        lines.append("")

    def emit(table: dict[str, Any], prefix: str) -> None:
        scalars = {
            k: v for k, v in table.items() if not isinstance(v, dict) and not _is_table_array(v)
        }
        for k, v in scalars.items():
            lines.append(f"{_key(k)} = {_value(v)}")
        for k, v in table.items():
            name = f"{prefix}.{_key(k)}" if prefix else _key(k)
            if isinstance(v, dict):
                lines.append("")
                lines.append(f"[{name}]")
                emit(v, name)
            elif _is_table_array(v):
                for item in v:
                    lines.append("")
                    lines.append(f"[[{name}]]")
                    emit(item, name)

    emit(data, "")
    return "\n".join(lines).strip("\n") + "\n"
