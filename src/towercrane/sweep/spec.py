"""Sweep specs (``SPEC.toml``) and the runs they stand for.

::

    scenario = "../paper/fig2.toml"        # the base scenario, relative to this file
    controllers = ["rasmc", "smc", "lqr", "asrc"]
    samples = 200                          # random draws (per grid point)
    seed = 1
    chunk = 16                             # runs per task (optional)

    [vary]
    "plant.m" = { uniform = [0.2, 3.0] }
    "reference.l.target" = { uniform = [0.6, 1.4] }

A controller is a kind, or a table ``{ name = "...", kind = "...", <options> }``.  Runs are
ordered grid point, then sample, then controller; every controller sees the same draws.
Sample ``s`` draws from ``SeedSequence(seed, spawn_key=(s,))`` and its scenario ``seed`` is
spawned from the same sequence, so a run can be re-created alone from its row.
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..controllers import REGISTRY
from ..errors import InputError
from ..scenario import build, read_toml
from ..scenario.vary import Vary

MAX_RUNS = 10_000_000
_TOP_KEYS = {"scenario", "controllers", "samples", "seed", "chunk", "vary", "description"}


@dataclass(frozen=True)
class ControllerChoice:
    """One compared controller: a display name, its kind and options (scenario keys)."""

    name: str
    kind: str
    options: dict[str, Any] = field(default_factory=dict)

    def table(self) -> dict[str, Any]:
        """The scenario ``[controller]`` table."""
        return {"kind": self.kind, **copy.deepcopy(self.options)}


@dataclass(frozen=True)
class RunSpec:
    """One run of a sweep: where it sits and what it sets."""

    run_id: int
    point: int
    sample: int
    controller: str
    seed: int
    values: dict[str, Any]


@dataclass(frozen=True)
class SweepSpec:
    """A validated sweep spec.

    Attributes
    ----------
    path
        The spec file.
    scenario_path
        The base scenario file.
    base
        The base scenario as written (a dict), ``resolved`` with every default filled in.
    controllers, samples, seed, vary, chunk
        As in the file.
    """

    path: Path
    scenario_path: Path
    base: dict[str, Any]
    resolved: dict[str, Any]
    controllers: tuple[ControllerChoice, ...]
    samples: int
    seed: int
    vary: Vary
    chunk: int
    raw: dict[str, Any]

    @property
    def n_points(self) -> int:
        """Grid points times samples."""
        return self.vary.n_grid * self.samples

    @property
    def n_runs(self) -> int:
        """Every run of the sweep."""
        return self.n_points * len(self.controllers)

    def digest(self) -> str:
        """Hash of what determines the results: the spec and the base scenario's content."""
        doc = {"spec": self.raw, "base": self.base}
        text = json.dumps(doc, sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def runs(self, skip: set[int] | frozenset[int] = frozenset()) -> Iterator[RunSpec]:
        """Every run not in ``skip``, in ``run_id`` order."""
        n_c = len(self.controllers)
        points = list(self.vary.points())
        for g, grid_values in enumerate(points):
            for s in range(self.samples):
                first = (g * self.samples + s) * n_c
                if all(first + c in skip for c in range(n_c)):
                    continue
                values, seed = self.draw(s)
                values = {**grid_values, **values}
                for c, ctrl in enumerate(self.controllers):
                    rid = first + c
                    if rid not in skip:
                        yield RunSpec(rid, g, s, ctrl.name, seed, values)

    def draw(self, sample: int) -> tuple[dict[str, Any], int]:
        """The random values and the scenario seed of sample ``sample``."""
        seq = np.random.SeedSequence(self.seed, spawn_key=(sample,))
        run_seed = int(seq.generate_state(1)[0])
        rng = np.random.default_rng(seq)
        return self.vary.draw(rng), run_seed

    def document(self, run: RunSpec) -> dict[str, Any]:
        """The scenario document of ``run`` (the base as written, with its values set)."""
        ctrl = self.controller(run.controller)
        doc = self.vary.apply(self.base, run.values, self.resolved)
        doc["seed"] = run.seed
        doc["controller"] = ctrl.table()
        return doc

    def controller(self, name: str) -> ControllerChoice:
        """The controller choice called ``name``."""
        for c in self.controllers:
            if c.name == name:
                return c
        raise KeyError(name)

    def overrides(self, run: RunSpec) -> list[str]:
        """``--set`` arguments that re-create ``run`` from the base scenario file."""
        doc = self.document(run)
        out = [f"seed={run.seed}"]
        ctrl = self.controller(run.controller)
        out.append(f"controller={_toml_inline(ctrl.table())}")
        for key in run.values:
            out.append(f"{key}={_toml_inline(_lookup(doc, key))}")
        return out


def _lookup(doc: dict[str, Any], key: str) -> Any:
    node: Any = doc
    for part in key.split("."):
        node = node[int(part)] if isinstance(node, list) else node[part]
    return node


def _toml_inline(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):
        if isinstance(value, float) and not math.isfinite(value):
            return "inf" if value > 0 else ("-inf" if value < 0 else "nan")
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, list):
        return "[" + ", ".join(_toml_inline(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k} = {_toml_inline(v)}" for k, v in value.items()) + "}"
    raise TypeError(f"cannot write {value!r} as TOML")


def _int(key: str, x: Any, low: int, high: int) -> int:
    if isinstance(x, bool) or not isinstance(x, int):
        raise InputError(key, f"must be an integer, got {x!r}")
    if not low <= x <= high:
        raise InputError(key, f"must be in [{low}, {high:,}], got {x}")
    return x


def _controllers(raw: Any) -> tuple[ControllerChoice, ...]:
    if not isinstance(raw, list) or not raw:
        kinds = ", ".join(f'"{k}"' for k in REGISTRY)
        raise InputError("controllers", f"must be a non-empty list of kinds ({kinds}) or tables")
    out = []
    for i, item in enumerate(raw):
        key = f"controllers[{i}]"
        if isinstance(item, str):
            item = {"kind": item}
        if not isinstance(item, dict) or "kind" not in item:
            raise InputError(key, 'must be a kind or a table { name = "...", kind = "..." }')
        kind = item["kind"]
        if kind not in REGISTRY:
            listed = ", ".join(f'"{k}"' for k in REGISTRY)
            raise InputError(f"{key}.kind", f"must be one of {listed}, got {kind!r}")
        name = item.get("name", kind)
        if not isinstance(name, str) or not name:
            raise InputError(f"{key}.name", "must be a non-empty string")
        options = {k: v for k, v in item.items() if k not in ("kind", "name")}
        out.append(ControllerChoice(name, kind, options))
    names = [c.name for c in out]
    if len(set(names)) != len(names):
        raise InputError("controllers", "names must differ; give tables a distinct name")
    return tuple(out)


def load_spec(path: str | Path) -> SweepSpec:
    """Read and validate a sweep spec; every problem is one :class:`InputError`."""
    p = Path(path)
    src = str(p)
    raw = read_toml(p)
    try:
        unknown = sorted(set(raw) - _TOP_KEYS)
        if unknown:
            raise InputError(unknown[0], f"unknown key; allowed: {', '.join(sorted(_TOP_KEYS))}")
        if "scenario" not in raw or not isinstance(raw["scenario"], str):
            raise InputError("scenario", "must name the base scenario file (relative to SPEC)")
        scen = (p.resolve().parent / raw["scenario"]).resolve()
        controllers = _controllers(raw.get("controllers", ["rasmc"]))
        vary = Vary.from_table(raw.get("vary"))
        # without random keys, samples are replicates that differ in their seed (sensor noise,
        # gusts): a Monte Carlo over the scenario's own randomness
        samples = _int("samples", raw.get("samples", 1 if not vary.random else 100), 1, MAX_RUNS)
        seed = _int("seed", raw.get("seed", 0), 0, 2**63 - 1)
        chunk = _int("chunk", raw.get("chunk", 16), 1, 100_000)
        if samples * vary.n_grid * len(controllers) > MAX_RUNS:
            raise InputError("samples", f"the sweep would have more than {MAX_RUNS:,} runs")
        if "description" in raw and not isinstance(raw["description"], str):
            raise InputError("description", "must be a string")
    except InputError as err:
        raise err.with_source(src) from None
    base = read_toml(scen)
    base.pop("vary", None)
    scenario = build(base, str(scen), scen.parent)
    spec = SweepSpec(p, scen, base, scenario.resolved, controllers, samples, seed, vary, chunk, raw)
    _check_first_runs(spec)
    return spec


def _check_first_runs(spec: SweepSpec) -> None:
    """Build the first sample's scenario with every controller: catch a bad key up front."""
    first = []
    for run in spec.runs():
        if run.point or run.sample:
            break
        first.append(run)
    for run in first:
        try:
            build(spec.document(run), str(spec.scenario_path), spec.scenario_path.parent)
        except InputError as err:
            raise InputError(
                err.key, f"{err.allowed} (in run {run.run_id}, {run.controller})", str(spec.path)
            ) from None
