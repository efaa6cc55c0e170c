"""The ``[vary]`` table: distributions over scenario keys, for sweeps and randomized resets.

A ``[vary]`` table maps a scenario key, dotted as in ``--set``, to one distribution::

    [vary]
    "plant.m" = { uniform = [0.2, 3.0] }
    "reference.l" = { normal = [1.0, 0.1], min = 0.6, max = 1.4 }   # truncated normal
    "initial.theta1" = { choice = [0.0, 2.0, 5.0] }
    "reference.alpha" = { grid = [30.0, 60.0, 90.0] }
    "friction.x.f1" = { uniform = [0.5, 1.5], scale = true }        # times the base value
    "load" = { uniform = [0, 2], scale = true, keys = ["disturbance.parts.0.amplitude",
                                                      "disturbance.parts.1.rms"] }

Keys may also be nested (``[vary.plant] m = { uniform = [0.2, 3.0] }``).  ``grid`` keys
combine as a product; every other key is drawn at random per sample.  With
``scale = true`` the drawn number multiplies the key's value in the fully resolved base
scenario (every element, if it is an array); that is how "friction +-50 %" or "the
disturbance scaled 0-2x" is written without restating the base values.  With
``keys = [...]`` one draw is set into (or, with ``scale``, multiplies) every listed key,
and the table key is only the draw's name (the column of a sweep's table).

A campaign draws its samples either at random (each sample on its own, the default) or
as a Latin-hypercube design (``design = "lhs"`` in a sweep, league or tune spec): then
the ``n`` samples split each drawn key's range into ``n`` strata of equal probability
and hit each stratum exactly once (:meth:`Vary.design` gives the uniform numbers,
:meth:`Distribution.at` maps one through the key's inverse CDF).
"""

from __future__ import annotations

import copy
import itertools
import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._validate import plain, real
from ..errors import InputError
from .keys import get_path, parse_key, set_path

KINDS = ("uniform", "normal", "choice", "grid")
DESIGNS = ("random", "lhs")
"""How a campaign's samples are drawn: each on its own, or as a Latin hypercube."""
_OPTIONS = {"min", "max", "scale", "keys"}
_MAX_GRID = 1_000_000
_MAX_TRUNCATION_TRIES = 10_000


def _number(key: str, x: Any) -> float:
    return real(key, x)  # a finite number: no bool, no NaN, within the float range


@dataclass(frozen=True)
class Distribution:
    """One varied key.

    Attributes
    ----------
    key
        Dotted scenario key, as in ``--set``.
    kind
        ``"uniform"``, ``"normal"``, ``"choice"`` or ``"grid"``.
    args
        ``(a, b)`` for uniform, ``(mean, sd)`` for normal, the values for choice and grid.
    low, high
        Truncation bounds of a normal (``-inf``/``inf`` when absent).
    scale
        The drawn number multiplies the base scenario's value of ``key``.
    """

    key: str
    kind: str
    args: tuple[Any, ...]
    low: float = -math.inf
    high: float = math.inf
    scale: bool = False
    targets: tuple[str, ...] = ()

    @property
    def keys(self) -> tuple[str, ...]:
        """The scenario keys the draw is set into."""
        return self.targets or (self.key,)

    @classmethod
    def parse(cls, key: str, spec: Any) -> Distribution:
        """Validate one entry of ``[vary]``; ``key`` is its dotted name."""
        name = f"vary.{key}"
        if not isinstance(spec, Mapping):
            raise InputError(name, f"must be a table with one of {', '.join(KINDS)}")
        kinds = [k for k in spec if k in KINDS]
        unknown = sorted(set(spec) - set(KINDS) - _OPTIONS)
        if unknown:
            allowed = ", ".join((*KINDS, *sorted(_OPTIONS)))
            raise InputError(f"{name}.{unknown[0]}", f"unknown key; allowed: {allowed}")
        if len(kinds) != 1:
            raise InputError(name, f"needs exactly one of {', '.join(KINDS)}, got {len(kinds)}")
        kind = kinds[0]
        raw = spec[kind]
        where = f"{name}.{kind}"
        scale = spec.get("scale", False)
        if not isinstance(scale, bool):
            raise InputError(f"{name}.scale", f"must be true or false, got {scale!r}")
        targets: tuple[str, ...] = ()
        if "keys" in spec:
            raw_keys = spec["keys"]
            if (
                not isinstance(raw_keys, list)
                or not raw_keys
                or not all(isinstance(k, str) and k for k in raw_keys)
            ):
                raise InputError(f"{name}.keys", "must be a non-empty list of dotted keys")
            targets = tuple(raw_keys)
        if ("min" in spec or "max" in spec) and kind != "normal":
            raise InputError(f"{name}.min", "min and max truncate a normal only")
        if kind in ("uniform", "normal"):
            if not isinstance(raw, list) or len(raw) != 2:
                raise InputError(where, f"must be a list of two numbers, got {raw!r}")
            a, b = (_number(where, x) for x in raw)
            if kind == "uniform" and not a <= b:
                raise InputError(where, f"needs a <= b, got [{a:g}, {b:g}]")
            if kind == "normal" and not b >= 0:
                raise InputError(where, f"needs sd >= 0, got {b:g}")
            low = _number(f"{name}.min", spec["min"]) if "min" in spec else -math.inf
            high = _number(f"{name}.max", spec["max"]) if "max" in spec else math.inf
            if not low <= high:
                raise InputError(f"{name}.min", f"must be <= max, got {low:g} > {high:g}")
            if kind == "normal" and not low <= a <= high and b == 0:
                raise InputError(where, "an sd of 0 needs the mean within [min, max]")
            return cls(key, kind, (a, b), low, high, scale, targets)
        if not isinstance(raw, list) or not raw:
            raise InputError(where, f"must be a non-empty list of values, got {raw!r}")
        if scale:
            for x in raw:
                _number(where, x)
        return cls(key, kind, tuple(raw), scale=scale, targets=targets)

    def draw(self, rng: np.random.Generator) -> Any:
        """One random value (``grid`` keys are not drawn: see :meth:`Vary.points`)."""
        if self.kind == "uniform":
            a, b = self.args
            return float(rng.uniform(a, b))
        if self.kind == "normal":
            mean, sd = self.args
            for _ in range(_MAX_TRUNCATION_TRIES):  # rejection keeps the normal's shape
                v = float(rng.normal(mean, sd))
                if self.low <= v <= self.high:
                    return v
            raise InputError(f"vary.{self.key}", "truncation [min, max] is too narrow to draw")
        if self.kind == "choice":
            return copy.deepcopy(self.args[int(rng.integers(len(self.args)))])
        raise ValueError(f"{self.key}: grid keys are enumerated, not drawn")

    def at(self, u: float) -> Any:
        """The value at probability ``u`` in [0, 1): the inverse of the key's CDF.

        ``a + u (b - a)`` for a uniform; for a normal the quantile of the normal truncated
        to ``[min, max]``, ``mean + sd Phi^-1(Phi(lo) + u (Phi(hi) - Phi(lo)))`` with
        ``lo, hi`` the bounds in sd from the mean (computed by scipy's ``truncnorm``);
        entry ``floor(u k)`` of a choice of ``k`` values.
        """
        if self.kind == "uniform":
            a, b = self.args
            return float(a + u * (b - a))
        if self.kind == "normal":
            from scipy.stats import norm, truncnorm

            mean, sd = self.args
            if sd == 0:
                return float(mean)
            # Phi^-1 of 0 is -inf: a number of [0, 1) from the design is kept inside it
            p = min(max(u, _TINY), 1.0 - _TINY)
            if math.isinf(self.low) and math.isinf(self.high):
                return float(norm.ppf(p, loc=mean, scale=sd))
            lo, hi = (self.low - mean) / sd, (self.high - mean) / sd
            v = float(truncnorm.ppf(p, lo, hi, loc=mean, scale=sd))
            return min(max(v, self.low), self.high)  # the last ulp of the quantile's rounding
        if self.kind == "choice":
            k = len(self.args)
            return copy.deepcopy(self.args[min(int(u * k), k - 1)])
        raise ValueError(f"{self.key}: grid keys are enumerated, not drawn")


_TINY = 1e-15


@dataclass(frozen=True)
class Vary:
    """A parsed ``[vary]`` table: the grid (a product) and the randomly drawn keys."""

    distributions: tuple[Distribution, ...] = ()

    @classmethod
    def from_table(cls, table: Any, source: str | None = None) -> Vary:
        """Parse ``[vary]``; bad entries raise :class:`InputError` naming ``source``."""
        try:
            if table is None:
                return cls()
            if not isinstance(table, Mapping):
                raise InputError("vary", "must be a table of key = { distribution }")
            dists = tuple(Distribution.parse(k, v) for k, v in _leaves(table, ""))
            for d in dists:  # every key must be one --set accepts
                for k in d.keys:
                    try:
                        parse_key(k, None)
                    except InputError as err:
                        raise InputError(
                            f"vary.{d.key}", f"{k!r} is not a dotted key: {err.allowed}"
                        ) from None
            n = 1
            for d in dists:
                if d.kind == "grid":
                    n *= len(d.args)
            if n > _MAX_GRID:
                raise InputError("vary", f"the grid has {n} points; at most {_MAX_GRID:,}")
            return cls(dists)
        except InputError as err:
            raise (err.with_source(source) if source else err) from None

    @property
    def keys(self) -> tuple[str, ...]:
        """The varied keys, in table order."""
        return tuple(d.key for d in self.distributions)

    @property
    def random(self) -> tuple[Distribution, ...]:
        """The keys drawn per sample."""
        return tuple(d for d in self.distributions if d.kind != "grid")

    @property
    def grid(self) -> tuple[Distribution, ...]:
        """The keys enumerated as a product."""
        return tuple(d for d in self.distributions if d.kind == "grid")

    @property
    def n_grid(self) -> int:
        """Number of grid points (1 without grid keys)."""
        return math.prod(len(d.args) for d in self.grid)

    def points(self) -> Iterator[dict[str, Any]]:
        """The grid points, in product order (the last key varies fastest)."""
        grid = self.grid
        for combo in itertools.product(*(d.args for d in grid)):
            yield {d.key: copy.deepcopy(v) for d, v in zip(grid, combo, strict=True)}

    def draw(self, rng: np.random.Generator) -> dict[str, Any]:
        """Random values of the non-grid keys, drawn in table order from ``rng``."""
        return {d.key: d.draw(rng) for d in self.random}

    def design(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """A Latin hypercube ``(n, len(random))`` of numbers in [0, 1) for the drawn keys
        (scipy's ``qmc.LatinHypercube``, scrambled, drawn from ``rng``): in every column
        each of the ``n`` intervals ``[i / n, (i + 1) / n)`` holds one number."""
        from scipy.stats import qmc

        d = len(self.random)
        try:
            sampler = qmc.LatinHypercube(d, rng=rng)
        except TypeError:  # scipy before 1.15 calls it seed
            sampler = qmc.LatinHypercube(d, seed=rng)
        return np.asarray(sampler.random(n), dtype=float)

    def at(self, row: np.ndarray) -> dict[str, Any]:
        """The values of the drawn keys at one row of :meth:`design`."""
        return {d.key: d.at(float(u)) for d, u in zip(self.random, row, strict=True)}

    def draw_all(self, rng: np.random.Generator) -> dict[str, Any]:
        """Every key at random, grid keys included (one grid value uniformly): for resets."""
        out: dict[str, Any] = {}
        for d in self.distributions:
            if d.kind == "grid":
                out[d.key] = copy.deepcopy(d.args[int(rng.integers(len(d.args)))])
            else:
                out[d.key] = d.draw(rng)
        return out

    def central(self) -> dict[str, Any]:
        """A value per key that does not depend on a draw: the midpoint of a uniform, the
        (clipped) mean of a normal, the first entry of a choice or grid.  For checking a
        table's keys up front."""
        out: dict[str, Any] = {}
        for d in self.distributions:
            if d.kind == "uniform":
                out[d.key] = 0.5 * (d.args[0] + d.args[1])
            elif d.kind == "normal":
                out[d.key] = min(max(d.args[0], d.low), d.high)
            else:
                out[d.key] = copy.deepcopy(d.args[0])
        return out

    def refuse(self, forbidden: Mapping[str, str], source: str | None = None) -> None:
        """Raise :class:`InputError` if a key is, or lies under, one of ``forbidden``
        (key -> the reason, e.g. ``{"seed": "the sweep sets it"}``)."""
        for d in self.distributions:
            for k in d.keys:
                for bad, why in forbidden.items():
                    if k == bad or k.startswith(bad + "."):
                        raise InputError(f"vary.{d.key}", f"cannot vary {k}: {why}", source)

    def apply(
        self,
        base: dict[str, Any],
        values: Mapping[str, Any],
        resolved: dict[str, Any] | None = None,
    ) -> dict[str, Any]:
        """A copy of the scenario document ``base`` with ``values`` set.

        ``scale = true`` keys multiply their value in ``resolved`` (the base scenario with
        every default filled in), or in ``base`` when ``resolved`` is not given.  Keep
        ``base`` the file as written: derived values (the sensor's seed from ``seed``)
        are then derived again from what was set.
        """
        by_name = {d.key: d for d in self.distributions}
        out = copy.deepcopy(base)
        for name, value in values.items():
            dist = by_name.get(name)
            for key in dist.keys if dist else (name,):
                v = value
                if dist is not None and dist.scale:
                    v = _scaled(resolved if resolved is not None else base, key, value)
                _set(out, key, v)
        return out


def _leaves(table: Mapping[str, Any], prefix: str) -> Iterator[tuple[str, Any]]:
    for k, v in table.items():
        key = f"{prefix}{k}"
        if isinstance(v, Mapping) and not (set(v) & set(KINDS)) and v:
            yield from _leaves(v, key + ".")
        else:
            yield key, v


def _get(doc: dict[str, Any], key: str) -> Any:
    try:
        return get_path(doc, key)
    except KeyError:
        raise InputError(
            f"vary.{key}",
            "scale = true needs the key in the resolved base scenario "
            "(`jibsway defaults` lists them; a reference target is moves.0.target)",
        ) from None


def _scaled(doc: dict[str, Any], key: str, factor: Any) -> Any:
    base = _get(doc, key)

    def mul(x: Any) -> Any:
        x = plain(x)
        if isinstance(x, bool) or not isinstance(x, int | float):
            raise InputError(f"vary.{key}", f"scale = true needs a number or list, got {x!r}")
        return real(f"vary.{key}", float(x) * real(f"vary.{key}", factor))

    if isinstance(base, list):
        return [mul(x) for x in base]
    return mul(base)


def _set(doc: dict[str, Any], key: str, value: Any) -> None:
    set_path(doc, parse_key(key, "vary"), copy.deepcopy(value), "vary")
