"""Dotted keys: ``plant.m``, ``disturbance.parts.0.amplitude``, ``"odd key".x``.

One parser for every place that names a scenario key: ``--set KEY=VALUE``, the ``[set]``
tables of sweep, league, tune and identify specs, ``[vary]``, ``[fit]`` and ``[tune]``.
A key is parts separated by dots (spaces around a dot are allowed, as in TOML).  A part
is a bare name (letters, digits, ``_`` and ``-``), a quoted name (``"..."`` with TOML's
escapes, or ``'...'`` taken literally) for anything else, or a whole number, which is an
index into an array (``parts.0``); a quoted number (``"0"``) is a table key.  Every error
names the key and says what is wrong.
"""

from __future__ import annotations

import copy
import re
import tomllib
from collections.abc import Iterable
from typing import Any

from ..errors import InputError
from .read import MAX_DEPTH, check_document, parse_toml
from .toml_out import BARE_KEY, dotted

Path_ = list[str | int]
"""A parsed key: table keys (str) and array indices (int)."""

_CONTROL = re.compile(r"[\x00-\x08\x0a-\x1f\x7f]")  # every C0 control but tab, and DEL
EXAMPLE = 'use a dotted name like plant.m, disturbance.parts.0.amplitude or "a key".x'


def _quoted(text: str, i: int, key: str, source: str | None) -> tuple[str, int]:
    """The quoted part that starts at ``text[i]``, and the index after it."""
    quote = text[i]
    j = i + 1
    while j < len(text):
        if text[j] == "\\" and quote == '"':
            j += 2
            continue
        if text[j] == quote:
            break
        j += 1
    else:
        raise InputError(key, f"unterminated {quote} quote in the key; {EXAMPLE}", source)
    try:
        value = tomllib.loads(f"v = {text[i : j + 1]}")["v"]
    except tomllib.TOMLDecodeError:
        raise InputError(key, f"{text[i : j + 1]} is not a valid quoted key", source) from None
    return value, j + 1


def parse_key(key: str, source: str | None = "--set") -> Path_:
    """The parts of the dotted ``key``.

    Raises
    ------
    InputError
        Naming ``key`` and ``source``: an empty key or part, a character a bare part may
        not hold, an unterminated quote, more than
        :data:`~jibsway.scenario.read.MAX_DEPTH` parts.
    """
    text = key.strip()
    if not text:
        raise InputError(key or "(empty key)", f"the key is empty; {EXAMPLE}", source)
    parts: Path_ = []
    i = 0
    while True:
        while i < len(text) and text[i] in " \t":
            i += 1
        if i < len(text) and text[i] in "\"'":
            name, i = _quoted(text, i, text, source)
            parts.append(name)
        else:
            m = BARE_KEY.match(text, i)
            if not m:
                what = f"{text[i]!r} at position {i}" if i < len(text) else "nothing"
                raise InputError(
                    text, f"a part of the key is empty or has {what}; {EXAMPLE}", source
                )
            bare = m.group(0)
            if bare.isdigit() and len(bare) > 18:  # no array has so many elements
                raise InputError(text, f"the array index {bare[:20]}... is too large", source)
            parts.append(int(bare) if bare.isdigit() else bare)
            i = m.end()
        while i < len(text) and text[i] in " \t":
            i += 1
        if len(parts) > MAX_DEPTH:
            raise InputError(text, f"has more than {MAX_DEPTH} parts; {EXAMPLE}", source)
        if i == len(text):
            return parts
        if text[i] != ".":
            raise InputError(text, f"unexpected {text[i]!r} at position {i}; {EXAMPLE}", source)
        i += 1


def split_assignment(text: str, source: str = "--set") -> tuple[str, str]:
    """``KEY=VALUE`` split at the first ``=`` outside a quoted key part."""
    quote = ""
    i = 0
    while i < len(text):
        c = text[i]
        if quote:
            if c == "\\" and quote == '"':
                i += 2
                continue
            if c == quote:
                quote = ""
        elif c in "\"'":
            quote = c
        elif c == "=":
            return text[:i], text[i + 1 :]
        i += 1
    raise InputError(text, "use --set KEY=VALUE, e.g. --set plant.m=1.2", source)


def parse_value(text: str, key: str = "(value)", source: str | None = "--set") -> Any:
    """A ``--set`` value: TOML (a number, string, array, inline table), or a bare word.

    Raises
    ------
    InputError
        Naming ``key``: a control character (a newline would end the TOML value there and
        silently drop the rest), an integer outside TOML's 64 bits or of thousands of
        digits, or nesting deeper than :data:`~jibsway.scenario.read.MAX_DEPTH`.
    """
    value = text.strip()
    bad = _CONTROL.search(value)
    if bad:
        raise InputError(
            key,
            f"the value has the control character {bad.group(0)!r} at position {bad.start()}; "
            "give one value on one line (a TOML string writes a newline as \\n)",
            source,
        )
    try:
        parsed = parse_toml(f"v = {value}", key, source)["v"]
    except InputError as err:
        if not err.allowed.startswith("not valid TOML"):
            raise
        return value
    check_document(parsed, source, key)
    return parsed


def parse_override(text: str, source: str = "--set") -> tuple[Path_, Any]:
    """Parse ``--set key.path=value``; the value is TOML, or a bare string."""
    key, value = split_assignment(text, source)
    path = parse_key(key, source)
    return path, parse_value(value, dotted(path), source)


def apply_overrides(data: dict[str, Any], overrides: Iterable[str]) -> dict[str, Any]:
    """Return a copy of ``data`` with each ``--set`` applied in order."""
    out = copy.deepcopy(data)
    for text in overrides:
        path, value = parse_override(text)
        set_path(out, path, value, "--set")
    return out


def get_path(data: dict[str, Any], key: str | Path_) -> Any:
    """``data`` at the dotted ``key`` (array elements by index); KeyError if it is not there
    (or the key does not parse)."""
    try:
        path = parse_key(key) if isinstance(key, str) else key
    except InputError:
        raise KeyError(key) from None
    node: Any = data
    for part in path:
        if isinstance(node, list) and isinstance(part, int) and part < len(node):
            node = node[part]
        elif isinstance(node, dict) and str(part) in node:
            node = node[str(part)]
        else:
            raise KeyError(key)
    return node


def set_path(data: dict[str, Any], path: Path_, value: Any, source: str) -> None:
    """Set ``data[path] = value`` in place, creating tables as ``--set`` does."""
    node: Any = data
    for i, part in enumerate(path[:-1]):
        nxt = path[i + 1]
        if isinstance(part, int):
            if not isinstance(node, list) or part >= len(node):
                raise InputError(dotted(path[: i + 1]), "no such array element", source)
            node = node[part]
        else:
            if not isinstance(node, dict):
                raise InputError(dotted(path[: i + 1]), "is not a table", source)
            node = node.setdefault(part, [] if isinstance(nxt, int) else {})
    last = path[-1]
    if isinstance(last, int):
        if not isinstance(node, list) or last >= len(node):
            raise InputError(dotted(path), "no such array element", source)
        node[last] = value
    elif isinstance(node, dict):
        node[last] = value
    else:
        raise InputError(dotted(path), "is not a table", source)


class KeyIndex:
    """Dotted keys, to ask in constant time which of them a key is, lies under
    (``plant.m`` under ``plant``) or holds: linear where comparing every pair was quadratic
    (each key has at most :data:`~jibsway.scenario.read.MAX_DEPTH` parts)."""

    def __init__(self, keys: Iterable[str]) -> None:
        self._exact: dict[tuple[str | int, ...], str] = {}
        self._holders: dict[tuple[str | int, ...], str] = {}  # proper prefixes of the keys
        for key in keys:
            parts = _parts(key)
            self._exact.setdefault(parts, key)
            for i in range(1, len(parts)):
                self._holders.setdefault(parts[:i], key)

    def overlap(self, key: str) -> str | None:
        """A key of the index that ``key`` is, lies under or holds; ``None`` if none."""
        parts = _parts(key)
        for i in range(1, len(parts) + 1):
            if parts[:i] in self._exact:
                return self._exact[parts[:i]]
        return self._holders.get(parts)


def _parts(key: str) -> tuple[str | int, ...]:
    try:
        return tuple(parse_key(key, None))
    except InputError:  # a key refused elsewhere: compared as one part
        return (key,)
