"""Tune specs (``SPEC.toml``): which gains, over which draws, to minimize what.

::

    scenario = "../paper/fig2.toml"     # the base scenario, relative to this file
    controller = "pd"                   # a kind, or { kind = "rasmc", <options> }
    trials = 60                         # optuna trials (raise it and rerun to add trials)
    samples = 16                        # training draws per trial
    validation = 64                     # held-out draws, disjoint from the training ones
    seed = 2026
    sampler = "tpe"                     # or "cmaes" (optional, default "tpe")

    [set]                               # fixed changes to the base, as in sweep specs
    "nominal.m" = 1.0

    [vary]                              # the draws, as in sweep specs
    "plant.m" = { uniform = [0.2, 3.0] }

    [tune]                              # controller options, dotted list indices allowed
    "controller.kp.0" = { min = 5.0, max = 400.0, log = true }

    [objective]
    statistic = "mean"                  # over the draws: mean, median or pNN (p90, p99.5)
    metrics = { positioning_time_s = 1.0, largest_swing_deg = 2.0 }
    penalty = 1000.0                    # a failed or stopped run's value (optional)

**Draws.**  The draws are those of a sweep with the same ``scenario``, ``seed``, ``[set]`` and
``[vary]`` and ``samples + validation`` samples: training uses samples ``0 ..
samples - 1`` and validation the ``validation`` samples after them, so the two never share
a draw (grid keys give each sample every grid point).  Every trial sees the same training
draws.  With ``design = "lhs"`` they are one Latin hypercube of ``samples + validation``
points (:mod:`jibsway.campaign.spec`), stratified over training and validation together.

**Objective of a run.**  The weighted sum of ``metrics`` (names of ``metrics.json``, or the
derived ones of :mod:`jibsway.analysis.metrics`; a time never reached counts as the
run's duration).  A run that does not complete (it diverges, stops on an event, or the
scenario refuses its values) scores ``penalty`` (default 1000), as does a sum that is not
finite; choose it above any completed run's value.  The trial's value is ``statistic`` of
its runs' values.
"""

from __future__ import annotations

import copy
import hashlib
import json
import re
import sys
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from .._validate import real
from ..analysis.metrics import SCORE_NAMES
from ..campaign.spec import (
    CommandLine,
    ControllerChoice,
    SweepSpec,
    fixed_keys,
    integer_in,
    spec_from_table,
)
from ..errors import InputError
from ..scenario import build, read_toml
from ..scenario.keys import get_path, parse_key, set_path
from ..scenario.shipped import locate

_TOP_KEYS = {
    "scenario",
    "description",
    "controller",
    "trials",
    "samples",
    "validation",
    "seed",
    "sampler",
    "chunk",
    "set",
    "vary",
    "design",
    "tune",
    "objective",
}
SAMPLERS = ("tpe", "cmaes")
_RANGE_KEYS = {"min", "max", "log"}
_OBJECTIVE_KEYS = {"statistic", "metrics", "penalty"}
DEFAULT_PENALTY = 1000.0
MAX_TRIALS = 100_000
MAX_DEPTH = 32
"""Tables and arrays nest at most this deep in a spec (a tuned list option is 5 levels)."""


@dataclass(frozen=True)
class Range:
    """One tuned option: ``controller.<option>`` within ``[low, high]`` (log-uniform if ``log``)."""

    key: str
    low: float
    high: float
    log: bool
    default: float

    @property
    def option(self) -> list[str | int]:
        """The path inside the controller table (``kp.0`` -> ``["kp", 0]``)."""
        return parse_key(self.key, None)[1:]

    @property
    def inside(self) -> bool:
        """Whether the controller's default value lies within the range."""
        return self.low <= self.default <= self.high


@dataclass(frozen=True)
class Objective:
    """``statistic`` over the draws of ``sum(weight * metric)``; ``penalty`` for a failed run."""

    statistic: str
    metrics: dict[str, float]
    penalty: float

    @property
    def percentile(self) -> float | None:
        """NN of a ``pNN`` statistic."""
        return float(self.statistic[1:]) if self.statistic.startswith("p") else None


@dataclass(frozen=True)
class TuneSpec:
    """A validated tune spec; ``sweep`` holds the draws (samples then validation samples)."""

    path: Path
    sweep: SweepSpec
    controller: ControllerChoice
    ranges: tuple[Range, ...]
    objective: Objective
    trials: int
    samples: int
    validation: int
    seed: int
    sampler: str
    raw: dict[str, Any]
    description: str = ""
    text: bytes = field(default=b"", repr=False)

    def options(self, params: dict[str, float]) -> dict[str, Any]:
        """The controller's options with ``params`` (by key) set."""
        table = copy.deepcopy(self.controller.options)
        for r in self.ranges:
            if r.key in params:
                _set_option(table, self.resolved_options, r, float(params[r.key]))
        return table

    @property
    def resolved_options(self) -> dict[str, Any]:
        """The controller's options with every default filled in."""
        resolved = self.sweep.resolved_by_controller[self.controller.name]["controller"]
        return {k: v for k, v in resolved.items() if k != "kind"}

    @property
    def defaults(self) -> dict[str, float]:
        """The controller's own value of each tuned option."""
        return {r.key: r.default for r in self.ranges}

    def digest(self) -> str:
        """Hash of what the study depends on: everything but ``trials`` and the text."""
        spec = {k: v for k, v in self.raw.items() if k not in ("trials", "description", "chunk")}
        doc = {"tune": spec, "draws": self.sweep.digest()}
        return hashlib.sha256(json.dumps(doc, sort_keys=True, default=str).encode()).hexdigest()[
            :16
        ]


def _set_option(table: dict[str, Any], resolved: dict[str, Any], r: Range, value: float) -> None:
    """Set ``r`` in ``table`` (the options as written); a list option the table does not
    write yet is copied from the resolved options first, so ``kp.0`` keeps ``kp[1:]``."""
    path = r.option
    if len(path) > 1 and isinstance(path[1], int) and path[0] not in table:
        table[str(path[0])] = copy.deepcopy(resolved[str(path[0])])
    set_path(table, path, value, "tune")


def load_spec(path: str | Path, command_line: CommandLine | None = None) -> TuneSpec:
    """Read and validate a tune spec; every problem is one :class:`InputError` naming it.

    ``command_line``: ``--scenario`` and ``--set`` over the spec, as for a sweep.
    """
    p = locate(path)  # a file, or a shipped spec's name ("tune/pd_payload_rope")
    src = str(p)
    try:
        raw = read_toml(p)
    except InputError:
        raise
    except RecursionError:  # the TOML reader recurses into nested arrays and inline tables
        raise InputError("(syntax)", f"nested deeper than {MAX_DEPTH} levels", src) from None
    except ValueError:  # an integer of more digits than Python converts (4300)
        raise InputError(
            "(syntax)",
            "holds an integer of thousands of digits; numbers must be within the float range "
            "(about 1.8e308)",
            src,
        ) from None
    if command_line:
        raw = command_line.apply(raw, src)
    _check_tree(raw, src)
    try:
        unknown = sorted(set(raw) - _TOP_KEYS)
        if unknown:
            raise InputError(unknown[0], f"unknown key; allowed: {', '.join(sorted(_TOP_KEYS))}")
        controller = _controller(raw.get("controller"))
        trials = integer_in("trials", raw.get("trials"), 1, MAX_TRIALS)
        samples = integer_in("samples", raw.get("samples"), 1, 1_000_000)
        validation = integer_in("validation", raw.get("validation"), 1, 1_000_000)
        seed = integer_in("seed", raw.get("seed", 0), 0, 2**63 - 1)
        sampler = raw.get("sampler", "tpe")
        if sampler not in SAMPLERS:
            raise InputError("sampler", f'must be "tpe" or "cmaes", got {sampler!r}')
        description = raw.get("description", "")
        if not isinstance(description, str):
            raise InputError("description", "must be a string")
        objective = _objective(raw.get("objective"))
        if not isinstance(raw.get("tune"), dict) or not raw["tune"]:
            raise InputError("tune", 'must be a table of "controller.OPTION" = { min, max, log }')
    except InputError as err:
        raise err.with_source(src) from None
    table: dict[str, Any] = {
        k: raw[k]
        for k in ("scenario", "seed", "chunk", "set", "vary", "design", "description")
        if k in raw
    }
    entry: dict[str, Any] = {"name": controller.name, "kind": controller.kind}
    entry.update(controller.options)
    if controller.settings:  # the entry's own scenario keys, as in a sweep's controllers
        entry["set"] = raw["controller"]["set"]
    table["controllers"] = [entry]
    table["samples"] = samples + validation
    try:
        sweep = spec_from_table(table, p)
    except InputError as err:
        key = re.sub(r"^controllers\[0\]", "controller", err.key)
        allowed = err.allowed.replace(f" (with controller {controller.name!r})", "")
        raise InputError(key, allowed, err.source or src) from None
    ranges = _ranges(raw["tune"], sweep, controller, src)
    for d in sweep.vary.distributions:
        for k in d.keys:
            for r in ranges:
                if k == r.key or r.key.startswith(k + "."):
                    raise InputError(f"tune.{r.key}", f"is varied by [vary] ({d.key})", src)
    spec = TuneSpec(
        p,
        sweep,
        controller,
        ranges,
        objective,
        trials,
        samples,
        validation,
        seed,
        sampler,
        raw,
        description,
        p.read_bytes(),
    )
    _check_bounds(spec, src)
    return spec


def _controller(raw: Any) -> ControllerChoice:
    from ..controllers import REGISTRY

    kinds = ", ".join(f'"{k}"' for k in REGISTRY)
    if isinstance(raw, str):
        raw = {"kind": raw}
    if not isinstance(raw, dict) or "kind" not in raw:
        raise InputError("controller", f"must be a kind ({kinds}) or a table {{ kind, options }}")
    kind = raw["kind"]
    if not isinstance(kind, str) or kind not in REGISTRY:
        raise InputError("controller.kind", f"must be one of {kinds}, got {kind!r}")
    name = raw.get("name", kind)
    if not isinstance(name, str) or not name:
        raise InputError("controller.name", "must be a non-empty string")
    options = {k: v for k, v in raw.items() if k not in ("kind", "name", "set")}
    return ControllerChoice(name, kind, options, fixed_keys(raw.get("set"), "controller.set"))


def _objective(raw: Any) -> Objective:
    if not isinstance(raw, dict):
        raise InputError(
            "objective", "must be a table with statistic and metrics = { name = weight }"
        )
    unknown = sorted(set(raw) - _OBJECTIVE_KEYS)
    if unknown:
        raise InputError(
            f"objective.{unknown[0]}", f"unknown key; allowed: {', '.join(sorted(_OBJECTIVE_KEYS))}"
        )
    statistic = raw.get("statistic", "mean")
    ok = statistic in ("mean", "median")
    if isinstance(statistic, str) and re.fullmatch(r"p[0-9]+(\.[0-9]+)?", statistic):
        ok = 0 <= float(statistic[1:]) <= 100
    if not ok:
        raise InputError(
            "objective.statistic",
            f'must be "mean", "median" or "pNN" (NN in 0-100), got {statistic!r}',
        )
    metrics = raw.get("metrics")
    if not isinstance(metrics, dict) or not metrics:
        raise InputError("objective.metrics", "must be a table of metric name = weight")
    weights = {}
    for name, w in metrics.items():
        key = f"objective.metrics.{name}"
        if name not in SCORE_NAMES:
            raise InputError(
                key,
                f"unknown metric; allowed: the names of metrics.json ({', '.join(SCORE_NAMES)})",
            )
        weights[name] = real(key, w)
        if weights[name] == 0:
            raise InputError(key, "a weight of 0 has no effect; remove the metric")
    penalty = real("objective.penalty", raw.get("penalty", DEFAULT_PENALTY))
    return Objective(str(statistic), weights, penalty)


def _ranges(
    table: dict[str, Any], sweep: SweepSpec, controller: ControllerChoice, src: str
) -> tuple[Range, ...]:
    resolved = sweep.resolved_by_controller[controller.name]["controller"]
    out = []
    for key, spec in _leaves(table, ""):
        name = f"tune.{key}"
        if not key.startswith("controller.") or key == "controller.kind":
            raise InputError(name, 'must be a controller option, "controller.OPTION"', src)
        try:
            parse_key(key, src)
            value = get_path({"controller": resolved}, key)
        except (InputError, KeyError):
            opts = ", ".join(k for k in resolved if k != "kind")
            raise InputError(
                name, f"unknown option of {controller.kind!r}; its options: {opts}", src
            ) from None
        if isinstance(value, bool) or not isinstance(value, float):
            raise InputError(
                name, f"is not a real number ({value!r}); only those can be tuned", src
            )
        if not isinstance(spec, dict):
            raise InputError(name, "must be a table { min, max, log }", src)
        unknown = sorted(set(spec) - _RANGE_KEYS)
        if unknown:
            raise InputError(f"{name}.{unknown[0]}", "unknown key; allowed: log, max, min", src)
        try:
            low = real(f"{name}.min", spec.get("min"))
            high = real(f"{name}.max", spec.get("max"))
        except InputError as err:
            raise err.with_source(src) from None
        log = spec.get("log", False)
        if not isinstance(log, bool):
            raise InputError(f"{name}.log", f"must be true or false, got {log!r}", src)
        if not low < high:
            raise InputError(name, f"needs min < max, got [{low:g}, {high:g}]", src)
        if log and not low > 0:
            raise InputError(f"{name}.min", f"must be > 0 with log = true, got {low:g}", src)
        out.append(Range(key, low, high, log, float(value)))
    return tuple(out)


def _leaves(table: dict[str, Any], prefix: str) -> Any:
    for k, v in table.items():
        if isinstance(v, dict) and v and not (set(v) & _RANGE_KEYS):
            yield from _leaves(v, f"{prefix}{k}.")  # as deep as _check_tree allows
        else:
            yield f"{prefix}{k}", v


def _check_tree(raw: dict[str, Any], src: str) -> None:
    """Refuse nesting deeper than :data:`MAX_DEPTH` and integers beyond the float range,
    anywhere in the spec, before any part of it is read (without recursing itself)."""
    stack: list[tuple[str, Any, int]] = [(str(k), v, 1) for k, v in raw.items()]
    while stack:
        key, value, depth = stack.pop()
        if isinstance(value, dict | list) and depth >= MAX_DEPTH:
            shown = key if len(key) <= 80 else key[:77] + "..."
            raise InputError(shown, f"nested deeper than {MAX_DEPTH} levels", src)
        if isinstance(value, dict):
            stack += [(f"{key}.{k}", v, depth + 1) for k, v in value.items()]
        elif isinstance(value, list):
            stack += [(f"{key}[{i}]", v, depth + 1) for i, v in enumerate(value)]
        elif isinstance(value, int) and abs(value) > sys.float_info.max:
            raise InputError(
                key,
                "must be within the float range (about 1.8e308), got an integer of "
                f"{value.bit_length()} bits",
                src,
            )


def _check_bounds(spec: TuneSpec, src: str) -> None:
    """Build the base scenario with each option at each bound, so a bad bound is refused
    before a trial runs (the controller validates its options when built)."""
    sweep = spec.sweep
    for r in spec.ranges:
        for bound in (r.low, r.high):
            choice = replace(spec.controller, options=spec.options({r.key: bound}))
            doc = choice.apply(copy.deepcopy(sweep.base), src)
            try:
                build(doc, str(sweep.scenario_path), sweep.scenario_path.parent)
            except InputError as err:
                raise InputError(
                    f"tune.{r.key}",
                    f"the controller refuses the bound {bound:g}: {err.key}: {err.allowed}",
                    src,
                ) from None
