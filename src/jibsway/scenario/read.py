"""Reading scenario and spec files: bounded, and every failure one :class:`InputError`.

Every TOML text a user gives (a file, a ``--set`` value) goes through :func:`loads_toml`,
which also refuses what TOML parses but no scenario can hold: arrays or tables nested
deeper than :data:`MAX_DEPTH` (a RecursionError later, in a copy or a check) and integers
outside TOML's 64-bit range (an OverflowError later, where a float is made of them).
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

from .._io import read_bytes
from ..errors import InputError

MAX_DEPTH = 32
"""Deepest nesting of arrays and tables in a document (a scenario nests at most about 5)."""
INT_RANGE = (-(2**63), 2**63 - 1)
"""TOML's integers: 64-bit signed (the TOML specification has a larger one be an error)."""


def read_toml(path: Path) -> dict[str, Any]:
    """Read a TOML file, turning every way it can fail into one :class:`InputError`.

    The read is bounded (:func:`jibsway._io.read_bytes`): a symlink loop, a FIFO, an
    endless device or an oversized file is refused rather than waited on.
    """
    src = str(path)
    if path.is_dir():
        raise InputError("(file)", "is a directory; give a scenario .toml file", src)
    raw = read_bytes(path, "(file)", src)  # bounded: no loop, FIFO or endless device
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise InputError("(file)", "is not UTF-8 text", src) from None
    return loads_toml(text, "(syntax)", src)


def loads_toml(text: str, key: str = "(syntax)", source: str | None = None) -> dict[str, Any]:
    """``tomllib.loads(text)``, checked by :func:`check_document`; every failure (bad
    syntax, an integer of thousands of digits, nesting too deep) one :class:`InputError`
    naming ``key`` and ``source``."""
    data = parse_toml(text, key, source)
    check_document(data, source)
    return data


def parse_toml(text: str, key: str, source: str | None) -> dict[str, Any]:
    """``tomllib.loads(text)``, its failures one :class:`InputError` (no
    :func:`check_document`)."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(key, f"not valid TOML: {exc}", source) from None
    except RecursionError:
        raise InputError(key, _too_deep(), source) from None
    except ValueError:  # int() past sys.get_int_max_str_digits
        what = f"has an integer of thousands of digits; {_int_range()}"
        raise InputError(key, what, source) from None
    return data


def check_document(data: Any, source: str | None = None, prefix: str = "") -> None:
    """Refuse nesting deeper than :data:`MAX_DEPTH` and integers outside :data:`INT_RANGE`,
    naming the dotted key (``prefix`` before it).  Iterative: the check itself cannot
    overflow the stack."""
    from .toml_out import dotted

    lo, hi = INT_RANGE
    stack: list[tuple[Any, tuple[str | int, ...]]] = [(data, ())]
    while stack:
        node, path = stack.pop()
        if isinstance(node, dict | list | tuple):
            if len(path) >= MAX_DEPTH:
                raise InputError(_name(prefix, dotted(path[:MAX_DEPTH])), _too_deep(), source)
            items = node.items() if isinstance(node, dict) else enumerate(node)
            stack.extend((v, (*path, k)) for k, v in items)
        elif isinstance(node, int) and not isinstance(node, bool) and not lo <= node <= hi:
            raise InputError(_name(prefix, dotted(path)), _int_range(), source)


def _name(prefix: str, key: str) -> str:
    return ".".join(p for p in (prefix, key) if p) or "(value)"


def _too_deep() -> str:
    return f"arrays or tables nested more than {MAX_DEPTH} deep; a scenario nests about 5"


def _int_range() -> str:
    return (
        f"integers must be within {INT_RANGE[0]:,} to {INT_RANGE[1]:,} (TOML's 64 bits); "
        "write a larger number as a float (1e20), within the float range (about 1.8e308)"
    )
