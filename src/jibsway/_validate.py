"""Small checks that raise :class:`~jibsway.errors.InputError` with a usable message."""

from __future__ import annotations

import math
from typing import Any

from .errors import InputError


def plain(value: Any) -> Any:
    """A numpy scalar (``np.float32(1)``, ``np.int64(2)``, ``np.bool_(True)``, a 0-d array)
    as the Python float, int or bool it holds; anything else unchanged."""
    if type(value).__module__ == "numpy" and getattr(value, "shape", None) == ():
        return value.item()
    return value


def real(key: str, value: Any, *, allow_inf: bool = False) -> float:
    """Return ``value`` as a float, refusing bools, strings, NaN and (by default) infinities.

    Numpy scalars count as the Python numbers they hold (:func:`plain`).
    """
    value = plain(value)
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise InputError(key, f"must be a number, got {type(value).__name__} {shown(value)}")
    try:
        v = float(value)
    except OverflowError:
        raise InputError(key, "must be a number within the float range (about 1.8e308)") from None
    if math.isnan(v):
        raise InputError(key, "must be a number, got NaN")
    if math.isinf(v) and not allow_inf:
        raise InputError(key, f"must be finite, got {v}")
    return v


def shown(value: Any, width: int = 60) -> str:
    """``value``'s repr for a one-line message: on one line (an array's repr spans lines),
    cut to ``width`` characters."""
    text = " ".join(repr(value).split())
    return text if len(text) <= width else text[: width - 3] + "..."


def positive(key: str, value: Any, *, allow_inf: bool = False) -> float:
    """A real number > 0."""
    v = real(key, value, allow_inf=allow_inf)
    if not v > 0:
        raise InputError(key, f"must be > 0, got {v:g}")
    return v


def nonnegative(key: str, value: Any, *, allow_inf: bool = False) -> float:
    """A real number >= 0."""
    v = real(key, value, allow_inf=allow_inf)
    if not v >= 0:
        raise InputError(key, f"must be >= 0, got {v:g}")
    return v


def in_open_interval(key: str, value: Any, lo: float, hi: float, unit: str = "") -> float:
    """A real number strictly between ``lo`` and ``hi``."""
    v = real(key, value)
    if not lo < v < hi:
        raise InputError(key, f"must be between {lo:g} and {hi:g}{unit} (exclusive), got {v:g}")
    return v


def integer(key: str, value: Any, *, minimum: int | None = None) -> int:
    """An int (not a bool; a numpy integer counts), optionally at least ``minimum``."""
    value = plain(value)
    if isinstance(value, bool) or not isinstance(value, int):
        raise InputError(key, f"must be an integer, got {type(value).__name__} {shown(value)}")
    if minimum is not None and value < minimum:
        raise InputError(key, f"must be an integer >= {minimum}, got {value}")
    return int(value)


def choice(key: str, value: Any, options: tuple[str, ...]) -> str:
    """One of a fixed set of strings."""
    value = plain(value)
    if not isinstance(value, str) or value not in options:
        listed = ", ".join(f'"{o}"' for o in options)
        raise InputError(key, f"must be one of {listed}, got {shown(value)}")
    return value


def boolean(key: str, value: Any) -> bool:
    """A true bool (``np.bool_`` counts)."""
    value = plain(value)
    if not isinstance(value, bool):
        raise InputError(key, f"must be true or false, got {shown(value)}")
    return value


def entries(key: str, value: Any, n: int, *, positive_only: bool = False) -> tuple[float, ...]:
    """``n`` real numbers as a tuple (``positive_only``: each > 0, infinity allowed)."""
    v = tuple(value)
    if len(v) != n:
        raise InputError(key, f"must have {n} entries, got {len(v)}")
    if positive_only:
        return tuple(positive(f"{key}[{i}]", x, allow_inf=True) for i, x in enumerate(v))
    return tuple(real(f"{key}[{i}]", x) for i, x in enumerate(v))
