"""Identify specs (``SPEC.toml``): what to fit, within which bounds, and to what.

::

    scenario = "base.toml"          # the base scenario, relative to this file
    starts = 4                      # least-squares starts (optional, default 4)
    seed = 0                        # seeds the starts after the first (optional)

    [set]                           # fixed changes to the base (optional, as in sweeps)
    duration = 8.0

    [fit]                           # scenario key = [min, max]; starts from the base's value
    "friction.alpha.f1" = [0.5, 6.0]
    "plant.m" = [0.3, 3.0]

    [data]                          # recorded runs (see jibsway.identify.data) ...
    files = ["record.csv"]          # relative to this file
    signals = ["alpha", "x", "l", "theta1", "theta2"]   # optional: default every column
    noise = { alpha = 2e-4 }        # optional: the others are estimated

    # ... or metric values per controller (and scenario) instead of [data]:
    controllers = ["smc", "lqr"]    # as in sweep specs
    [[targets]]
    controller = "smc"
    metric = "positioning_time_s"   # a metrics.json name, or a derived one
    value = 6.01
    sigma = 0.1                     # residual = (simulated - value) / sigma
    [[targets]]
    ratio = ["lqr", "smc"]          # the metric of lqr divided by that of smc
    metric = "theta1m_deg"
    value = 1.43
    sigma = 0.05
    # scenario = "other.toml"       # optional: a target on another scenario (same [set], [fit])

Further top-level keys: ``penalty`` (the residual, in noise levels or sigmas, of each entry
of a run that fails or stops: default 1000), ``diff_step`` (the finite-difference step,
relative to a parameter's scale: default 1e-6 with [data], 0.02 with [targets]) and
``max_nfev`` (evaluations per start, default 100).  Everything is checked before a run
starts: keys, bounds (the base value must lie within them, and the scenario must accept
both bounds), the record files and the targets.
"""

from __future__ import annotations

import copy
import itertools
import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .._validate import real
from ..analysis.metrics import SCORE_NAMES
from ..campaign.spec import (
    CommandLine,
    ControllerChoice,
    base_scenario,
    controller_choices,
    fixed_keys,
    flatten_keys,
    integer_in,
)
from ..errors import InputError
from ..model.devices import STATE_NAMES
from ..scenario import Scenario, build, read_toml
from ..scenario.keys import get_path, parse_key, set_path
from ..scenario.shipped import locate
from .data import Record, read_record

_TOP_KEYS = {
    "scenario",
    "description",
    "controllers",
    "starts",
    "seed",
    "penalty",
    "diff_step",
    "max_nfev",
    "set",
    "fit",
    "data",
    "targets",
}
_DATA_KEYS = {"files", "signals", "noise", "horizons"}
DEFAULT_HORIZONS = (1 / 32, 1 / 16, 1 / 8, 1 / 4, 1 / 2, 1.0)
_TARGET_KEYS = {"controller", "ratio", "metric", "value", "sigma", "scenario"}
DEFAULT_STARTS = 4
DEFAULT_PENALTY = 1e3
DEFAULT_DIFF_STEP = {"data": 1e-6, "targets": 0.02}
DEFAULT_MAX_NFEV = 100
MAX_STARTS = 100


@dataclass(frozen=True)
class Parameter:
    """One fitted scenario key (file units) with its bounds and its base value."""

    key: str
    low: float
    high: float
    start: float

    @property
    def path(self) -> list[str | int]:
        """The key as a path for :func:`~jibsway.scenario.keys.set_path`."""
        return parse_key(self.key, None)

    @property
    def scale(self) -> float:
        """The parameter's typical size: its start, or 1 % of its range if that is smaller."""
        return max(abs(self.start), 0.01 * (self.high - self.low))


@dataclass(frozen=True)
class Target:
    """One metric value to match: of ``controller``, or the ratio ``controller / other``."""

    controller: str
    metric: str
    value: float
    sigma: float
    scenario: Path
    other: str | None = None

    @property
    def label(self) -> str:
        """``smc positioning_time_s``, or ``lqr/smc theta1m_deg``."""
        who = f"{self.controller}/{self.other}" if self.other else self.controller
        return f"{who} {self.metric}"


@dataclass(frozen=True)
class IdentifySpec:
    """A validated identify spec (see the module docstring).

    Attributes
    ----------
    base
        The base scenario as written, with ``[set]`` applied; fitted values are set into it.
    scenarios
        Per scenario file of the targets (targets mode), that file as written with ``[set]``.
    """

    path: Path
    scenario_path: Path
    base: dict[str, Any]
    parameters: tuple[Parameter, ...]
    kind: str  # "data" or "targets"
    records: tuple[Record, ...] = ()
    targets: tuple[Target, ...] = ()
    controllers: tuple[ControllerChoice, ...] = ()
    scenarios: dict[Path, dict[str, Any]] = field(default_factory=dict)
    starts: int = DEFAULT_STARTS
    seed: int = 0
    penalty: float = DEFAULT_PENALTY
    diff_step: float = 1e-6
    max_nfev: int = DEFAULT_MAX_NFEV
    horizons: tuple[float, ...] = DEFAULT_HORIZONS
    description: str = ""
    text: bytes = b""

    @property
    def keys(self) -> tuple[str, ...]:
        """The fitted keys, in spec order."""
        return tuple(p.key for p in self.parameters)

    def document(self, values: Any, scenario: Path | None = None) -> dict[str, Any]:
        """The scenario document (as written) of ``scenario`` with ``values`` set."""
        doc = copy.deepcopy(self.base if scenario is None else self.scenarios[scenario])
        for p, v in zip(self.parameters, values, strict=True):
            set_path(doc, p.path, float(v), str(self.path))
        return doc

    def controller(self, name: str) -> ControllerChoice:
        """The targets' controller called ``name``."""
        return next(c for c in self.controllers if c.name == name)


def load_spec(path: str | Path, scenario: str | None = None) -> IdentifySpec:
    """Read and validate an identify spec; every problem is one :class:`InputError`.

    ``scenario``: the base scenario instead of the spec's (``--scenario``, a path from the
    current folder).
    """
    p = locate(path)  # a file, or a shipped spec's name ("identify/paper_baselines")
    src = str(p)
    raw = read_toml(p)
    if scenario is not None:
        raw = CommandLine(scenario=scenario).apply(raw, src)
    here = p.resolve().parent
    try:
        unknown = sorted(set(raw) - _TOP_KEYS)
        if unknown:
            raise InputError(unknown[0], f"unknown key; allowed: {', '.join(sorted(_TOP_KEYS))}")
        scen = base_scenario(raw, p)
        if ("data" in raw) == ("targets" in raw):
            raise InputError("data", "give either [data] (records) or [[targets]], not both")
        kind = "data" if "data" in raw else "targets"
        if kind == "data" and "controllers" in raw:
            raise InputError("controllers", "the commands of [data] are replayed; no controllers")
        starts = integer_in("starts", raw.get("starts", DEFAULT_STARTS), 1, MAX_STARTS)
        seed = integer_in("seed", raw.get("seed", 0), 0, 2**63 - 1)
        penalty = real("penalty", raw.get("penalty", DEFAULT_PENALTY))
        if not penalty > 0:
            raise InputError("penalty", f"must be > 0, got {penalty:g}")
        diff_step = real("diff_step", raw.get("diff_step", DEFAULT_DIFF_STEP[kind]))
        if not 0 < diff_step < 1:
            raise InputError("diff_step", f"must be in (0, 1), got {diff_step:g}")
        max_nfev = integer_in("max_nfev", raw.get("max_nfev", DEFAULT_MAX_NFEV), 1, 100_000)
        description = raw.get("description", "")
        if not isinstance(description, str):
            raise InputError("description", "must be a string")
        fixed = fixed_keys(raw.get("set"))
        if not isinstance(raw.get("fit"), dict) or not raw["fit"]:
            raise InputError("fit", 'must be a table of "scenario.key" = [min, max]')
    except InputError as err:
        raise err.with_source(src) from None
    base = _with_set(read_toml(scen), fixed, src)
    parameters = _parameters(raw["fit"], base, scen, src)
    common: dict[str, Any] = {
        "starts": starts,
        "seed": seed,
        "penalty": penalty,
        "diff_step": diff_step,
        "max_nfev": max_nfev,
        "description": description,
        "text": p.read_bytes(),
    }
    if kind == "data":
        records = _records(raw["data"], here, src)
        horizons = _horizons(raw["data"].get("horizons", list(DEFAULT_HORIZONS)), src)
        spec = IdentifySpec(
            p, scen, base, parameters, kind, records=records, horizons=horizons, **common
        )
        _check_bounds(spec, [None], src)
        return spec
    try:
        controllers = controller_choices(raw.get("controllers"))
    except InputError as err:
        raise err.with_source(src) from None
    targets, scenarios = _targets(raw["targets"], controllers, here, scen, base, fixed, src)
    spec = IdentifySpec(
        p,
        scen,
        base,
        parameters,
        kind,
        targets=targets,
        controllers=controllers,
        scenarios=scenarios,
        **common,
    )
    _check_bounds(spec, sorted(scenarios), src)
    return spec


def _with_set(doc: dict[str, Any], fixed: dict[str, Any], src: str) -> dict[str, Any]:
    doc.pop("vary", None)
    for key, value in fixed.items():
        set_path(doc, parse_key(key, src), copy.deepcopy(value), src)
    return doc


def _parameters(
    table: dict[str, Any], base: dict[str, Any], scen: Path, src: str
) -> tuple[Parameter, ...]:
    resolved = build(base, str(scen), scen.parent).resolved
    out = []
    for key, bounds in flatten_keys(table, ""):
        name = f"fit.{key}"
        try:
            parse_key(key, src)
        except InputError as err:
            raise InputError(name, f"must be a dotted scenario key: {err.allowed}", src) from None
        if key == "controller" or key.startswith("controller."):
            raise InputError(
                name, "only plant and effect keys can be fitted, not the controller", src
            )
        try:
            value = get_path(resolved, key)
        except KeyError:
            raise InputError(
                name,
                "unknown key: not in the resolved base scenario (`jibsway defaults` lists "
                "the keys; a reference target is reference.alpha.moves.0.target)",
                src,
            ) from None
        if isinstance(value, bool) or not isinstance(value, float):
            what = (
                "an integer"
                if isinstance(value, int) and not isinstance(value, bool)
                else (f"not a number ({type(value).__name__})")
            )
            raise InputError(name, f"is {what}; only real-valued keys can be fitted", src)
        if (
            not isinstance(bounds, list)
            or len(bounds) != 2
            or any(isinstance(b, bool) or not isinstance(b, int | float) for b in bounds)
            or not all(math.isfinite(float(b)) for b in bounds)
        ):
            raise InputError(name, f"must be [min, max], two finite numbers, got {bounds!r}", src)
        low, high = float(bounds[0]), float(bounds[1])
        if not low < high:
            raise InputError(name, f"needs min < max, got [{low:g}, {high:g}]", src)
        if not low <= value <= high:
            raise InputError(
                name,
                f"the bounds [{low:g}, {high:g}] exclude the base scenario's value {value:g}, "
                "where the fit starts",
                src,
            )
        out.append(Parameter(key, low, high, float(value)))
    return tuple(out)


def _records(data: Any, here: Path, src: str) -> tuple[Record, ...]:
    if not isinstance(data, dict):
        raise InputError("data", "must be a table with files = [...]", src)
    unknown = sorted(set(data) - _DATA_KEYS)
    if unknown:
        raise InputError(
            f"data.{unknown[0]}", f"unknown key; allowed: {', '.join(sorted(_DATA_KEYS))}", src
        )
    files = data.get("files")
    if not isinstance(files, list) or not files or not all(isinstance(f, str) for f in files):
        raise InputError(
            "data.files", "must be a non-empty list of CSV paths (relative to SPEC)", src
        )
    signals = data.get("signals")
    if signals is not None:
        if (
            not isinstance(signals, list)
            or not signals
            or not all(isinstance(s, str) and s in STATE_NAMES for s in signals)
            or len(set(signals)) != len(signals)
        ):
            raise InputError(
                "data.signals",
                f"must be a list of distinct names from {', '.join(STATE_NAMES)}",
                src,
            )
        signals = tuple(s for s in STATE_NAMES if s in signals)
    noise = data.get("noise", {})
    if not isinstance(noise, dict):
        raise InputError("data.noise", "must be a table of signal = standard deviation", src)
    given: dict[str, float] = {}
    for name, sd in noise.items():
        key = f"data.noise.{name}"
        if name not in STATE_NAMES:
            raise InputError(key, f"unknown signal; allowed: {', '.join(STATE_NAMES)}", src)
        v = real(key, sd) if not isinstance(sd, bool) else math.nan
        if not v > 0:
            raise InputError(key, f"must be a number > 0 (SI, rad), got {sd!r}", src)
        given[name] = v
    records = []
    for f in files:
        records.append(read_record((here / f).resolve(), signals, given))
    return tuple(records)


def _horizons(raw: Any, src: str) -> tuple[float, ...]:
    key = "data.horizons"
    if not isinstance(raw, list) or not raw:
        raise InputError(
            key, "must be a list of shares of the record, increasing, ending at 1", src
        )
    out = tuple(real(key, h) for h in raw)
    if (
        not all(0 < h <= 1 for h in out)
        or any(b <= a for a, b in itertools.pairwise(out))
        or out[-1] != 1
    ):
        raise InputError(key, f"must increase within (0, 1] and end at 1, got {raw!r}", src)
    return out


def _targets(
    raw: Any,
    controllers: tuple[ControllerChoice, ...],
    here: Path,
    scen: Path,
    base: dict[str, Any],
    fixed: dict[str, Any],
    src: str,
) -> tuple[tuple[Target, ...], dict[Path, dict[str, Any]]]:
    if not isinstance(raw, list) or not raw or not all(isinstance(t, dict) for t in raw):
        raise InputError("targets", "must be an array of tables ([[targets]])", src)
    names = [c.name for c in controllers]
    listed = ", ".join(repr(n) for n in names)
    scenarios: dict[Path, dict[str, Any]] = {scen: base}
    out = []
    for i, t in enumerate(raw):
        where = f"targets[{i}]"
        unknown = sorted(set(t) - _TARGET_KEYS)
        if unknown:
            raise InputError(
                f"{where}.{unknown[0]}",
                f"unknown key; allowed: {', '.join(sorted(_TARGET_KEYS))}",
                src,
            )
        if ("controller" in t) == ("ratio" in t):
            raise InputError(
                where, 'give controller = "name" or ratio = ["a", "b"], one of them', src
            )
        if "controller" in t:
            who, other = t["controller"], None
            if who not in names:
                raise InputError(
                    f"{where}.controller", f"unknown controller {who!r}; listed: {listed}", src
                )
        else:
            pair = t["ratio"]
            if not isinstance(pair, list) or len(pair) != 2:
                raise InputError(f"{where}.ratio", 'must be ["a", "b"] (a / b)', src)
            for c in pair:
                if c not in names:
                    raise InputError(
                        f"{where}.ratio", f"unknown controller {c!r}; listed: {listed}", src
                    )
            who, other = pair
        metric = t.get("metric")
        if metric not in SCORE_NAMES:
            raise InputError(
                f"{where}.metric",
                f"unknown metric {metric!r}; allowed: the names of metrics.json "
                f"({', '.join(SCORE_NAMES)})",
                src,
            )
        if "value" not in t:
            raise InputError(f"{where}.value", "the target value is required", src)
        value = real(f"{where}.value", t["value"])
        sigma = real(f"{where}.sigma", t.get("sigma", max(0.01 * abs(value), 1e-12)))
        if not sigma > 0:
            raise InputError(f"{where}.sigma", f"must be > 0, got {sigma:g}", src)
        path = scen
        if "scenario" in t:
            if not isinstance(t["scenario"], str) or not t["scenario"]:
                raise InputError(
                    f"{where}.scenario", "must be a scenario file (relative to SPEC)", src
                )
            path = (here / t["scenario"]).resolve()
            if path not in scenarios:
                scenarios[path] = _with_set(read_toml(path), fixed, src)
        out.append(Target(who, metric, value, sigma, path, other))
    return tuple(out), scenarios


def _check_bounds(spec: IdentifySpec, scenarios: Sequence[Path | None], src: str) -> None:
    """Build every scenario with each parameter at each bound (the others at their start),
    and, for targets, with every controller, so a bad bound is refused before a run."""
    starts = [p.start for p in spec.parameters]
    for scenario in scenarios:
        for j, p in enumerate(spec.parameters):
            for bound in (p.low, p.high):
                values = list(starts)
                values[j] = bound
                where = f" in {scenario.name}" if scenario else ""
                try:
                    documents = list(_documents(spec, values, scenario))
                except InputError as err:
                    raise InputError(f"fit.{p.key}", f"{err.key}: {err.allowed}", src) from None
                for doc, label in documents:
                    try:
                        _build(doc, spec, scenario)
                    except InputError as err:
                        raise InputError(
                            f"fit.{p.key}",
                            f"the scenario{where} refuses the bound {bound:g}{label}: "
                            f"{err.key}: {err.allowed}",
                            src,
                        ) from None


def _documents(
    spec: IdentifySpec, values: list[float], scenario: Path | None
) -> Iterator[tuple[dict[str, Any], str]]:
    doc = spec.document(values, scenario)
    if spec.kind == "data":
        doc["controller"] = {"kind": "none"}
        yield doc, ""
        return
    for c in spec.controllers:
        yield c.apply(copy.deepcopy(doc), str(spec.path)), f" (with controller {c.name!r})"


def _build(doc: dict[str, Any], spec: IdentifySpec, scenario: Path | None) -> Scenario:
    where = scenario or spec.scenario_path
    return build(doc, str(where), where.parent)
