"""League specs: a sweep spec plus the keys that say what to compare and how to rank.

::

    scenario = "../paper/fig6.toml"
    controllers = ["pd", "rasmc", "smc", "lqr", "asrc"]     # at least two
    samples = 200
    seed = 2030
    metrics = ["reaching_time_s", "largest_swing_deg", "e_s_x_m"]   # reported (optional)

    [set]     # and [vary]: as in a sweep spec
    "nominal.m" = 1.0

    [cost]                          # the composite cost of the ranking (optional)
    cap = 10.0                      # largest value of one normalized term
    failed = 10.0                   # cost of a run that failed (default: cap)
    [cost.weights]                  # default: 1 for every reported metric
    reaching_time_s = 1.0
    [cost.scale]                    # default: the pooled median of the league
    reaching_time_s = 5.0

    [bootstrap]
    resamples = 10000               # default 10,000
    level = 0.95                    # default 0.95
    seed = 2030                     # default: the spec's seed

Every key of the sweep spec (``scenario``, ``controllers``, ``samples``, ``seed``,
``design``, ``chunk``, ``description``, ``[set]``, ``[vary]``) means what it means there, and is
checked by :func:`jibsway.campaign.spec.load_spec`.  The league keys do not enter the
sweep's digest: changing the metrics, the cost or the bootstrap of a finished league and
running it again into the same folder recomputes the statistics without rerunning a run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .._validate import plain
from ..analysis.metrics import METRIC_NAMES
from ..campaign.spec import CommandLine, SweepSpec, load_spec
from ..errors import InputError
from ..scenario import read_toml
from ..scenario.shipped import locate

LEAGUE_KEYS = frozenset({"metrics", "cost", "bootstrap"})
COST = "cost"
"""The name of the composite cost in ``league.csv`` and ``pairs.csv``."""

DERIVED_METRICS = ("reaching_time_s", "largest_swing_deg", "residual_swing_deg")
"""Quantities derived from the table's columns (:func:`jibsway.campaign.report.derived`)."""
ALL_METRICS = (*DERIVED_METRICS, *METRIC_NAMES)
DEFAULT_METRICS = (
    "reaching_time_s",
    "largest_swing_deg",
    "residual_swing_deg",
    "e_s_alpha_deg",
    "e_s_x_m",
    "e_s_l_m",
    "T_effort",
    "Fx_effort",
    "Fl_effort",
)
_COST_KEYS = ("cap", "failed", "scale", "weights")
_BOOTSTRAP_KEYS = ("level", "resamples", "seed")
MIN_RESAMPLES, MAX_RESAMPLES = 100, 1_000_000


def is_settling_time(metric: str) -> bool:
    """Whether ``metric`` is a settling time, NaN in a run that did not settle (censored)."""
    return metric.startswith(("t_r_", "t_c_")) or metric == "reaching_time_s"


@dataclass(frozen=True)
class LeagueSpec:
    """A validated league spec.

    Attributes
    ----------
    sweep
        The runs: the sweep spec (paths, controllers, draws).
    metrics
        The reported metrics, in order (every one lower-is-better).
    weights
        Weight of each reported metric in the composite cost (0: reported, not ranked).
    scales
        The scales given in ``[cost.scale]``; the others are the league's pooled medians.
    cap, failed
        Largest value of one normalized term, and the cost of a run that failed.
    resamples, level, boot_seed
        The bootstrap: resamples, nominal coverage, seed.
    """

    sweep: SweepSpec
    metrics: tuple[str, ...]
    weights: dict[str, float]
    scales: dict[str, float] = field(default_factory=dict)
    cap: float = 10.0
    failed: float = 10.0
    resamples: int = 10_000
    level: float = 0.95
    boot_seed: int = 0

    @property
    def path(self) -> Path:
        """The spec file."""
        return self.sweep.path

    @property
    def names(self) -> tuple[str, ...]:
        """The controllers' names, in spec order."""
        return tuple(c.name for c in self.sweep.controllers)

    def settings(self) -> dict[str, Any]:
        """The league keys with every default filled in (for ``league.json``)."""
        return {
            "metrics": list(self.metrics),
            "cost": {
                "weights": dict(self.weights),
                "scale": dict(self.scales),
                "cap": self.cap,
                "failed": self.failed,
            },
            "bootstrap": {
                "resamples": self.resamples,
                "level": self.level,
                "seed": self.boot_seed,
            },
        }


def _finite(x: int | float) -> bool:
    try:
        return math.isfinite(float(x))
    except OverflowError:  # an int beyond the float range
        return False


def _number(key: str, x: Any, low: float, *, strict: bool) -> float:
    x = plain(x)
    ok = not isinstance(x, bool) and isinstance(x, int | float) and _finite(x)
    if not ok or (float(x) <= low if strict else float(x) < low):
        rel = ">" if strict else ">="
        raise InputError(key, f"must be a finite number {rel} {low:g}, got {x!r}")
    return float(x)


def _table(key: str, x: Any, allowed: tuple[str, ...]) -> dict[str, Any]:
    if x is None:
        return {}
    if not isinstance(x, dict):
        raise InputError(key, f"must be a table with keys {', '.join(allowed)}")
    unknown = sorted(set(x) - set(allowed))
    if unknown:
        raise InputError(f"{key}.{unknown[0]}", f"unknown key; allowed: {', '.join(allowed)}")
    return x


def _metrics(raw: Any) -> tuple[str, ...]:
    if raw is None:
        return DEFAULT_METRICS
    if not isinstance(raw, list) or not raw:
        raise InputError("metrics", "must be a non-empty list of metric names")
    out: list[str] = []
    for i, name in enumerate(raw):
        if not isinstance(name, str) or name not in ALL_METRICS:
            raise InputError(
                f"metrics[{i}]", f"unknown metric {name!r}; allowed: {', '.join(ALL_METRICS)}"
            )
        if name in out:
            raise InputError(f"metrics[{i}]", f"{name!r} is listed twice")
        out.append(name)
    return tuple(out)


def _per_metric(key: str, raw: Any, metrics: tuple[str, ...], strict: bool) -> dict[str, float]:
    if not isinstance(raw, dict):
        raise InputError(key, "must be a table of metric = number")
    out = {}
    for name, value in raw.items():
        where = f"{key}.{name}"
        if name not in ALL_METRICS:
            raise InputError(where, f"unknown metric; allowed: {', '.join(metrics)}")
        if name not in metrics:
            raise InputError(where, "is not in `metrics`; list it there to rank on it")
        out[name] = _number(where, value, 0.0, strict=strict)
    return out


def _league_keys(raw: dict[str, Any], seed: int) -> dict[str, Any]:
    metrics = _metrics(raw.get("metrics"))
    cost = _table("cost", raw.get("cost"), _COST_KEYS)
    if "weights" in cost:
        weights = dict.fromkeys(metrics, 0.0)
        weights.update(_per_metric("cost.weights", cost["weights"], metrics, strict=False))
        if not any(w > 0 for w in weights.values()):
            raise InputError("cost.weights", "needs at least one weight > 0")
    else:
        weights = dict.fromkeys(metrics, 1.0)
    scales = _per_metric("cost.scale", cost.get("scale", {}), metrics, strict=True)
    cap = _number("cost.cap", cost.get("cap", 10.0), 0.0, strict=True)
    failed = _number("cost.failed", cost.get("failed", cap), 0.0, strict=False)
    boot = _table("bootstrap", raw.get("bootstrap"), _BOOTSTRAP_KEYS)
    resamples = boot.get("resamples", 10_000)
    if (
        isinstance(resamples, bool)
        or not isinstance(resamples, int)
        or not MIN_RESAMPLES <= resamples <= MAX_RESAMPLES
    ):
        raise InputError(
            "bootstrap.resamples",
            f"must be an integer in [{MIN_RESAMPLES}, {MAX_RESAMPLES:,}], got {resamples!r}",
        )
    level = boot.get("level", 0.95)
    if isinstance(level, bool) or not isinstance(level, float | int) or not 0.5 <= level < 1.0:
        raise InputError("bootstrap.level", f"must be a number in [0.5, 1), got {level!r}")
    boot_seed = boot.get("seed", seed)
    if isinstance(boot_seed, bool) or not isinstance(boot_seed, int) or boot_seed < 0:
        raise InputError("bootstrap.seed", f"must be an integer >= 0, got {boot_seed!r}")
    return {
        "metrics": metrics,
        "weights": weights,
        "scales": scales,
        "cap": cap,
        "failed": failed,
        "resamples": resamples,
        "level": float(level),
        "boot_seed": boot_seed,
    }


def load_league(path: str | Path, command_line: CommandLine | None = None) -> LeagueSpec:
    """Read and validate a league spec; every problem is one :class:`InputError`.

    The league keys are checked first, then the sweep's (its loader builds every
    controller's base scenario and draws every sample), then what only a league needs:
    at least two controllers, all run for the same duration.
    """
    p = locate(path)  # a file, or a shipped spec's name ("league/paper")
    src = str(p)
    raw = read_toml(p)
    try:
        seed = raw.get("seed", 0)
        keys = _league_keys(raw, seed if isinstance(seed, int) and seed >= 0 else 0)
    except InputError as err:
        raise err.with_source(src) from None
    sweep = load_spec(p, extra_keys=LEAGUE_KEYS, command_line=command_line)
    if len(sweep.controllers) < 2:
        raise InputError(
            "controllers",
            f"a league compares at least two controllers, got {len(sweep.controllers)}",
            src,
        )
    durations = {
        c.name: sweep.resolved_by_controller[c.name]["duration"] for c in sweep.controllers
    }
    first = sweep.controllers[0].name
    for i, ctrl in enumerate(sweep.controllers):
        if durations[ctrl.name] != durations[first]:
            raise InputError(
                f"controllers[{i}].set.duration",
                f"every controller of a league runs as long ({durations[first]:g} s for "
                f"{first!r}), got {durations[ctrl.name]:g} s",
                src,
            )
    return LeagueSpec(sweep=sweep, **keys)
