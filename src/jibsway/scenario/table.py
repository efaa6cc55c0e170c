"""The table reader of scenario documents, and the converters its keys go through.

:class:`Table` reads one TOML table: each key once, through a converter that validates it
(raising :class:`~jibsway.errors.InputError` naming the dotted key and what is
allowed), and records the value for the resolved file; :meth:`Table.done` refuses any key
that was not read.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import Any

from .. import _validate as v
from ..errors import InputError
from ..model.disturbance import MAX_COMPONENTS


class Table:
    """Reads one TOML table: each key read once, validated, recorded for the resolved file.

    ``path`` is the table's dotted name (``""`` for the top level); :meth:`name` gives a
    key's full dotted name, as errors show it.
    """

    def __init__(self, data: Any, path: str) -> None:
        if not isinstance(data, dict):
            raise InputError(path or "(top level)", f"must be a table, got {tname(data)}")
        self.data = data
        self.path = path
        self.out: dict[str, Any] = {}
        self.allowed: list[str] = []

    def name(self, key: str) -> str:
        return f"{self.path}.{key}" if self.path else key

    def has(self, key: str) -> bool:
        return key in self.data

    def get(self, key: str, default: Any, conv: Callable[[str, Any], Any]) -> Any:
        self.allowed.append(key)
        raw = self.data.get(key, default)
        value = conv(self.name(key), raw)
        self.out[key] = value
        return value

    def raw(self, key: str, default: Any = None) -> Any:
        self.allowed.append(key)
        return self.data.get(key, default)

    def table(self, key: str) -> Table:
        self.allowed.append(key)
        sub = Table(self.data.get(key, {}), self.name(key))
        self.out[key] = sub.out
        return sub

    def done(self) -> None:
        extra = [k for k in self.data if k not in self.allowed]
        if extra:
            allowed = ", ".join(self.allowed) or "(none)"
            raise InputError(self.name(extra[0]), f"unknown key; allowed here: {allowed}")


def tname(x: Any) -> str:
    """What a TOML value is, in words (``a table``, ``an array``, ...)."""
    return {dict: "a table", list: "an array", str: "a string", bool: "a boolean"}.get(
        type(x), type(x).__name__
    )


def real(key: str, x: Any) -> float:
    """A finite real number."""
    return v.real(key, x)


def float_inf(key: str, x: Any) -> float:
    """A real number, infinities allowed."""
    return v.real(key, x, allow_inf=True)


def pos(key: str, x: Any) -> float:
    """A finite number > 0."""
    return v.positive(key, x)


def pos_inf(key: str, x: Any) -> float:
    """A number > 0, inf allowed."""
    return v.positive(key, x, allow_inf=True)


def nonneg(key: str, x: Any) -> float:
    """A finite number >= 0."""
    return v.nonnegative(key, x)


def seed_int(key: str, x: Any) -> int:
    """A seed: an integer >= 0."""
    return v.integer(key, x, minimum=0)


def components(key: str, x: Any) -> int:
    """A number of random components, 1 to ``MAX_COMPONENTS``."""
    n = v.integer(key, x, minimum=1)
    if n > MAX_COMPONENTS:
        raise InputError(key, f"must be <= {MAX_COMPONENTS}, got {n}")
    return n


def str_choice(options: Iterable[str]) -> Callable[[str, Any], str]:
    """A converter that takes one of ``options``."""
    opts = tuple(options)
    return lambda key, x: v.choice(key, x, opts)
