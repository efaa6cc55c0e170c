"""Sweep specs (``SPEC.toml``) and the runs they stand for.

::

    scenario = "../paper/fig2.toml"        # the base scenario, relative to this file
    controllers = ["rasmc", "smc", "lqr", "asrc"]
    samples = 200                          # random draws (per grid point)
    seed = 1
    design = "random"                      # or "lhs": a Latin hypercube (optional)
    chunk = 16                             # runs per task, of one controller (optional)

    [set]                                  # fixed changes to the base (optional)
    "nominal.m" = 1.0

    [vary]
    "plant.m" = { uniform = [0.2, 3.0] }
    "reference.l.target" = { uniform = [0.6, 1.4] }

A controller is a kind, or a table ``{ name = "...", kind = "...", <options> }``; ``[vary]``
may vary its options (``controller.mu``) but not its kind, which ``controllers`` sets.  A
table may also carry ``set = { "dotted.key" = value }``: scenario keys that belong to that
entry (an input shaper on the reference, a sampled mode), applied after the top-level
``[set]`` and before ``[vary]``.  Runs are ordered grid point, then sample, then
controller; every controller sees the same draws.  Sample ``s`` has the sequence
``SeedSequence(seed, spawn_key=(s,))``; its two spawned children seed the draws and the
scenario's ``seed`` (sensor noise, gusts), so a run can be re-created alone from its row.
Grid points share the draws of a sample.

A task (a chunk) holds at most ``chunk`` runs, all of one controller: for a controller
that runs in the lane engine, as many whole blocks of lanes as fit
(:func:`jibsway.campaign.runner.block_chunks`).  The tables do not depend on the chunking.

``design = "lhs"`` draws the samples' values as one Latin hypercube instead (scipy's
``qmc.LatinHypercube`` from ``SeedSequence(seed, spawn_key=(DESIGN_STREAM,))``): the
``samples`` draws of every random key then fall one in each of ``samples`` strata of
equal probability, each value mapped through the key's inverse CDF
(:meth:`jibsway.scenario.vary.Distribution.at`).  The scenario seeds stay those of the
random design; ``design = "random"`` (the default) draws each sample on its own, as above.

``similarity = { length = LAM, mass = MU }`` runs the controllers on a crane ``LAM`` times
the laboratory's size and ``MU`` times its payload (a real crane as base scenario, e.g.
``../cranes/potain_mdt178_gslqi.toml``): each entry's controller, its kind's defaults and
its own options alike, is rescaled by dynamic similarity
(:func:`jibsway.scenario.similarity.rescale_controller`) before any run, so every run's
resolved scenario holds the crane's gains.  An entry's ``given = { key = value }`` holds
values for the crane taken as they are (RASMC's ``epsilon`` and ``friction_epsilon`` have no
similarity rule and must be given).
"""

from __future__ import annotations

import copy
import hashlib
import json
from collections.abc import Iterator
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from .._io import MAX_TABLE_BYTES, read_bytes, resolve
from ..controllers import REGISTRY
from ..engine.plan import fixed_step
from ..errors import InputError
from ..output import check_name
from ..scenario import build, read_toml
from ..scenario.keys import KeyIndex, dotted, get_path, parse_key, parse_override, set_path
from ..scenario.loader import culprit
from ..scenario.shipped import locate, name_of
from ..scenario.similarity import check_scale, rescale_controller, rescale_scenario
from ..scenario.toml_out import toml_value
from ..scenario.vary import DESIGNS, Vary

MAX_RUNS = 10_000_000
MAX_NAME_BYTES = 200  # a controller's name, so kept/NAME-runN fits a file name
_TOP_KEYS = {
    "scenario",
    "controllers",
    "samples",
    "seed",
    "chunk",
    "vary",
    "set",
    "description",
    "design",
    "similarity",
}
DESIGN_STREAM = int.from_bytes(b"latin hypercube")
"""The spawn key of the sequence that draws a Latin-hypercube design (``SeedSequence(seed,
spawn_key=(DESIGN_STREAM,))``): far above any sample's index, so no sample shares it."""
ID_COLUMNS = ("run_id", "point", "sample", "controller", "seed")
OUTCOME_COLUMNS = ("status", "reached", "message", "t_end", "events", "warnings", "engine")
FIXED_COLUMNS = (*ID_COLUMNS, *OUTCOME_COLUMNS, "set")
"""Columns of ``runs.parquet`` besides the varied values and the metrics."""


@dataclass(frozen=True)
class ControllerChoice:
    """One compared controller: a display name, its kind and options (scenario keys)."""

    name: str
    kind: str
    options: dict[str, Any] = field(default_factory=dict)
    settings: dict[str, Any] = field(default_factory=dict)
    """The entry's own scenario keys (its ``set`` table), dotted."""
    given: dict[str, Any] = field(default_factory=dict)
    """Controller keys taken as they are when the spec rescales (its ``given`` table)."""

    def table(self) -> dict[str, Any]:
        """The scenario ``[controller]`` table."""
        return {"kind": self.kind, **copy.deepcopy(self.options)}

    def apply(self, doc: dict[str, Any], source: str) -> dict[str, Any]:
        """``doc`` (changed in place) with this entry's ``set`` keys and controller table."""
        for key, value in self.settings.items():
            set_path(doc, parse_key(key, source), copy.deepcopy(value), source)
        doc["controller"] = self.table()
        return doc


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
    controllers, samples, seed, vary, chunk, design
        As in the file.
    resolved_by_controller
        The resolved base with each controller (what ``scale = true`` multiplies).
    text
        The spec file's bytes, as read.
    inputs_digest
        Hash of the files the runs read besides the scenario (a replay CSV).
    design_points
        With ``design = "lhs"``: the design, ``(samples, len(vary.random))`` numbers in
        [0, 1), one row per sample (None for the random design).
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
    resolved_by_controller: dict[str, dict[str, Any]] = field(default_factory=dict)
    text: bytes = b""
    inputs_digest: str = ""
    fixed: dict[str, Any] = field(default_factory=dict)
    design: str = "random"
    design_points: np.ndarray | None = field(default=None, compare=False, repr=False)

    @property
    def n_points(self) -> int:
        """Grid points times samples."""
        return self.vary.n_grid * self.samples

    @property
    def n_runs(self) -> int:
        """Every run of the sweep."""
        return self.n_points * len(self.controllers)

    def digest(self) -> str:
        """Hash of what determines the results.

        The spec (but ``chunk`` and ``description``), the base scenario's content, the
        files the runs read, the package version and the hash of its source.
        """
        from .. import __version__
        from .._jit import source_hash

        spec = {k: v for k, v in self.raw.items() if k not in ("chunk", "description")}
        doc = {
            "spec": spec,
            "base": self.base,
            "inputs": self.inputs_digest,
            "version": __version__,
            "source": source_hash(),
        }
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
        draws, scenario = np.random.SeedSequence(self.seed, spawn_key=(sample,)).spawn(2)
        run_seed = int(scenario.generate_state(1)[0])
        if self.design_points is not None:
            return self.vary.at(self.design_points[sample]), run_seed
        return self.vary.draw(np.random.default_rng(draws)), run_seed

    def document(self, run: RunSpec) -> dict[str, Any]:
        """The scenario document of ``run`` (the base as written, with its values set)."""
        ctrl = self.controller(run.controller)
        doc = copy.deepcopy(self.base)
        doc["seed"] = run.seed
        ctrl.apply(doc, str(self.path))  # before [vary], which may change its options
        resolved = self.resolved_by_controller.get(run.controller, self.resolved)
        return self.vary.apply(doc, run.values, resolved)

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
        out += [f"{key}={toml_value(value, allow_nan=True)}" for key, value in self.fixed.items()]
        ctrl = self.controller(run.controller)
        out += [
            f"{key}={toml_value(value, allow_nan=True)}" for key, value in ctrl.settings.items()
        ]
        out.append(f"controller={toml_value(ctrl.table(), allow_nan=True)}")
        by_name = {d.key: d for d in self.vary.distributions}
        for name in run.values:
            for key in by_name[name].keys:
                out.append(f"{key}={toml_value(get_path(doc, key), allow_nan=True)}")
        return out


def integer_in(key: str, x: Any, low: int, high: int) -> int:
    if isinstance(x, bool) or not isinstance(x, int):
        raise InputError(key, f"must be an integer, got {x!r}")
    if not low <= x <= high:
        raise InputError(key, f"must be in [{low}, {high:,}], got {x}")
    return x


def controller_choices(raw: Any) -> tuple[ControllerChoice, ...]:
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
        if not isinstance(kind, str) or kind not in REGISTRY:
            listed = ", ".join(f'"{k}"' for k in REGISTRY)
            raise InputError(f"{key}.kind", f"must be one of {listed}, got {kind!r}")
        name = item.get("name", kind)
        if not isinstance(name, str) or not name:
            raise InputError(f"{key}.name", "must be a non-empty string")
        check_name(name, f"{key}.name")  # it names the kept run's folder: kept/NAME-runN/
        if len(name.encode("utf-8")) > MAX_NAME_BYTES:
            raise InputError(f"{key}.name", f"must be at most {MAX_NAME_BYTES} bytes")
        options = {k: v for k, v in item.items() if k not in ("kind", "name", "set", "given")}
        settings = fixed_keys(item.get("set"), f"{key}.set")
        given = item.get("given", {})
        if not isinstance(given, dict):
            raise InputError(f"{key}.given", "must be a table of controller keys")
        out.append(ControllerChoice(name, kind, options, settings, dict(given)))
    names = [c.name for c in out]
    if len(set(names)) != len(names):
        raise InputError("controllers", "names must differ; give tables a distinct name")
    return tuple(out)


@dataclass(frozen=True)
class CommandLine:
    """What ``sweep``, ``league`` and ``tune`` take on the command line over their spec.

    ``scenario``: the base scenario instead of the spec's ``scenario`` (a path from the
    current folder); ``sets``: ``KEY=VALUE`` scenario keys added to the spec's ``[set]``;
    ``samples``: instead of the spec's ``samples``.
    """

    scenario: str | None = None
    sets: tuple[str, ...] = ()
    samples: int | None = None

    def __bool__(self) -> bool:
        return self.scenario is not None or bool(self.sets) or self.samples is not None

    def describe(self) -> str:
        """The options as they would be typed, e.g. ``--samples 20 --set plant.m=1.5``."""
        parts = [f"--scenario {self.scenario}"] if self.scenario is not None else []
        parts += [f"--samples {self.samples}"] if self.samples is not None else []
        parts += [f"--set {s}" for s in self.sets]
        return " ".join(parts)

    def apply(self, raw: dict[str, Any], source: str) -> dict[str, Any]:
        """``raw`` (a spec as read) with these options applied, as a new table."""
        out = copy.deepcopy(raw)
        if self.scenario is not None:
            scen = resolve(locate(self.scenario, "--scenario"), "--scenario", "command line")
            if not scen.is_file():
                raise InputError("--scenario", f"{self.scenario}: no such file", "command line")
            out["scenario"] = str(scen)
        if self.samples is not None:
            out["samples"] = integer_in("--samples", self.samples, 1, MAX_RUNS)
        if self.sets:
            try:
                table = (
                    dict(flatten_keys(out["set"], "")) if isinstance(out.get("set"), dict) else {}
                )
            except InputError as err:
                raise err.with_source(source) from None
            try:
                varied = [k for d in Vary.from_table(out.get("vary")).distributions for k in d.keys]
            except InputError:
                varied = []  # the spec's own error is reported when it is loaded
            index = KeyIndex(varied)
            for text in self.sets:
                path_, value = parse_override(text)
                key = ".".join(str(k) for k in path_)
                hit = index.overlap(dotted(path_))  # [vary] goes after [set]: the draw would win
                if hit is not None:
                    raise InputError("--set", f"{key} is varied by [vary] ({hit})", source)
                table[key] = value
            out["set"] = table
        return out


def load_spec(
    path: str | Path,
    extra_keys: frozenset[str] = frozenset(),
    command_line: CommandLine | None = None,
) -> SweepSpec:
    """Read and validate a sweep spec; every problem is one :class:`InputError`.

    Everything that can be checked before a run starts is: the keys, the base scenario
    with each controller, and every sample's draws.  ``extra_keys`` are further top-level
    keys a caller reads and checks itself (the league's); they do not enter
    :meth:`SweepSpec.digest`, since the runs do not depend on them.  ``command_line``
    overrides the spec (:class:`CommandLine`); the spec the sweep then records
    (``spec.toml``) is the effective one, with a header naming the options.
    """
    p = locate(path)  # a file, or a shipped spec's name ("sweeps/payload_rope")
    raw = read_toml(p)
    if not command_line:
        return spec_from_table(raw, p, extra_keys=extra_keys)
    raw = command_line.apply(raw, str(p))
    # validated before it is written as TOML: a value TOML output refuses (NaN, a date) is
    # then refused in one line by the check of its key
    try:
        spec = spec_from_table(raw, p, b"", extra_keys)
    except InputError as err:  # a key a --set gave: named by that --set, not by a file
        key = err.key.removeprefix("set.")  # a check of the [set] table names set.KEY
        given = culprit(key, command_line.sets, name_of(p) or str(p))
        raise (err.with_source(given) if given else err) from None
    return replace(spec, text=effective_text(raw, p, command_line))


def effective_text(raw: dict[str, Any], p: Path, command_line: CommandLine) -> bytes:
    """The spec as run: ``raw`` as TOML, with a header naming the file and the options."""
    from ..scenario import dumps

    header = (
        f"{p} with the command line's {command_line.describe()}\n"
        "(the scenario path is absolute, so this file runs from any folder)"
    )
    table = dict(raw)
    if isinstance(table.get("scenario"), str):
        table["scenario"] = str(resolve(resolve(p).parent / table["scenario"], "scenario"))
    try:
        return dumps(table, header=header).encode()
    except (ValueError, TypeError) as err:  # a value no check of the spec looks at
        raise InputError(
            "--set", f"the spec with these options cannot be recorded: {err}", str(p)
        ) from None


def base_scenario(raw: dict[str, Any], p: Path, what: str = "SPEC") -> Path:
    """The base scenario file of spec ``p`` (its ``scenario``, relative to the spec's folder).

    Raises
    ------
    InputError
        When the key is missing, or names no file: the message gives the path tried and
        says that it is relative to the spec (a copied spec loses its base scenario).
    """
    name = raw.get("scenario")
    if not isinstance(name, str) or not name:
        raise InputError("scenario", f"must name the base scenario file (relative to {what})")
    scen = resolve(resolve(p).parent / name, "scenario")
    if not scen.is_file():
        folder = resolve(p).parent
        raise InputError(
            "scenario",
            f"{name!r} is relative to the spec's folder {folder}, which gives {scen}: "
            f"{'no such file' if not scen.exists() else 'not a file'}; fix the path, copy "
            "the scenario beside the spec, or give --scenario FILE",
        )
    return scen


def spec_from_table(
    raw: dict[str, Any],
    p: Path,
    text: bytes | None = None,
    extra_keys: frozenset[str] = frozenset(),
) -> SweepSpec:
    """:func:`load_spec` of a spec already read from ``p`` (``text``: its bytes, default
    read from ``p``); relative paths are relative to ``p``, and errors name it."""
    src = str(p)
    try:
        allowed = _TOP_KEYS | extra_keys
        unknown = sorted(set(raw) - allowed)
        if unknown:
            raise InputError(unknown[0], f"unknown key; allowed: {', '.join(sorted(allowed))}")
        scen = base_scenario(raw, p)
        controllers = controller_choices(raw.get("controllers", ["rasmc"]))
        vary = Vary.from_table(raw.get("vary"))
        scale = _similarity(raw.get("similarity"), controllers, vary)
        _check_vary_names(vary)
        _check_settings(controllers, vary)
        fixed = fixed_keys(raw.get("set"))
        # without random keys, samples are replicates that differ in their seed (sensor noise,
        # gusts): a Monte Carlo over the scenario's own randomness
        samples = integer_in(
            "samples", raw.get("samples", 1 if not vary.random else 100), 1, MAX_RUNS
        )
        seed = integer_in("seed", raw.get("seed", 0), 0, 2**63 - 1)
        design = _design(raw.get("design", "random"), vary)
        chunk = integer_in("chunk", raw.get("chunk", 16), 1, 100_000)
        if samples * vary.n_grid * len(controllers) > MAX_RUNS:
            raise InputError("samples", f"the sweep would have more than {MAX_RUNS:,} runs")
        if "description" in raw and not isinstance(raw["description"], str):
            raise InputError("description", "must be a string")
    except InputError as err:
        raise err.with_source(src) from None
    base = read_toml(scen)
    base.pop("vary", None)
    for key, value in fixed.items():
        set_path(base, parse_key(key, src), copy.deepcopy(value), src)
    scenario = build(base, str(scen), scen.parent)
    if scale is not None:
        controllers = tuple(_rescaled(c, base, scen, src, scale) for c in controllers)
    if not fixed_step(scenario.options):
        raise InputError(
            "method",
            f'a sweep runs the "rk4" method; the base scenario sets {scenario.options.method!r}',
            str(scen),
        )
    by_controller = {}
    for ctrl in controllers:
        try:
            doc = ctrl.apply(copy.deepcopy(base), src)
            by_controller[ctrl.name] = build(doc, str(scen), scen.parent).resolved
        except InputError as err:
            raise InputError(
                err.key, f"{err.allowed} (with controller {ctrl.name!r})", src
            ) from None
    spec = SweepSpec(
        p,
        scen,
        base,
        scenario.resolved,
        controllers,
        samples,
        seed,
        vary,
        chunk,
        {k: v for k, v in raw.items() if k not in extra_keys},
        by_controller,
        read_bytes(p, "(file)", src) if text is None else text,
        _inputs_digest(by_controller),
        fixed,
        design,
        _design_points(design, vary, samples, seed),
    )
    _check_draws(spec)
    return spec


def _similarity(
    raw: Any, controllers: tuple[ControllerChoice, ...], vary: Vary
) -> tuple[float, float] | None:
    """The ``similarity`` table's ``(length, mass)`` scales, or None without one."""
    if raw is None:
        for i, c in enumerate(controllers):
            if c.given:
                raise InputError(f"controllers[{i}].given", "needs a similarity table")
        return None
    if not isinstance(raw, dict) or set(raw) != {"length", "mass"}:
        raise InputError("similarity", "must be a table { length = LAM, mass = MU }")
    varied = [k for d in vary.distributions for k in d.keys if k.startswith("controller.")]
    if varied:
        raise InputError(
            "similarity",
            f"[vary] varies {varied[0]}, which would not be rescaled; vary it by entry",
        )
    try:
        return check_scale(raw["length"], raw["mass"])
    except InputError as err:
        key = {"lam": "length", "mu": "mass"}.get(err.key, err.key)
        raise InputError(f"similarity.{key}", err.allowed) from None


def _rescaled(
    choice: ControllerChoice,
    base: dict[str, Any],
    scen: Path,
    src: str,
    scale: tuple[float, float],
) -> ControllerChoice:
    """``choice`` with its whole controller table rescaled by ``scale``; its ``given`` keys
    taken as they are.

    The defaults are the laboratory's: the table is resolved on the base scenario scaled
    back to the laboratory (a default that follows the scenario, as an LQR's operating
    point follows the targets, is the lab's), then scaled up with its options.
    """
    lam, mu = scale
    doc = choice.apply(copy.deepcopy(base), src)
    try:
        crane = build(doc, str(scen), scen.parent).resolved
        plant = {k: v for k, v in crane.items() if k != "controller"}
        lab = rescale_scenario(plant, 1.0 / lam, 1.0 / mu).data
        lab["controller"] = choice.table()
        table = build(lab, str(scen), scen.parent).resolved["controller"]
        data = rescale_controller(table, lam, mu, given=choice.given).data
    except InputError as err:
        raise InputError(
            err.key, f"{err.allowed} (rescaling controller {choice.name!r})", src
        ) from None
    options = {k: v for k, v in data.items() if k != "kind"}
    return replace(choice, options=options, given={})


def _design(raw: Any, vary: Vary) -> str:
    """The ``design`` key: ``"random"`` or ``"lhs"`` (which needs a key drawn at random)."""
    if not isinstance(raw, str) or raw not in DESIGNS:
        listed = " or ".join(f'"{d}"' for d in DESIGNS)
        raise InputError("design", f"must be {listed}, got {raw!r}")
    if raw == "lhs" and not vary.random:
        raise InputError(
            "design",
            '"lhs" needs a key of [vary] drawn at random (uniform, normal or choice); '
            "grid keys are enumerated",
        )
    return raw


def _design_points(design: str, vary: Vary, samples: int, seed: int) -> np.ndarray | None:
    """The Latin hypercube of an ``"lhs"`` design (None for ``"random"``)."""
    if design != "lhs":
        return None
    stream = np.random.SeedSequence(seed, spawn_key=(DESIGN_STREAM,))
    return vary.design(samples, np.random.default_rng(stream))


def fixed_keys(table: Any, where: str = "set") -> dict[str, Any]:
    """A ``[set]`` table (``where`` names it): dotted keys and values for the scenario."""
    if table is None:
        return {}
    if not isinstance(table, dict):
        raise InputError(where, 'must be a table of "dotted.key" = value')
    out: dict[str, Any] = {}
    for k, v in flatten_keys(table, ""):
        if k == "seed" or k == "controller" or k.startswith("controller."):
            raise InputError(f"{where}.{k}", "seed and controller are set by the sweep itself")
        try:
            parse_key(k, None)
        except InputError as err:
            raise InputError(f"{where}.{k}", err.allowed) from None
        out[k] = v
    return out


def flatten_keys(table: dict[str, Any], prefix: str) -> Iterator[tuple[str, Any]]:
    for k, v in table.items():
        if isinstance(v, dict) and v:
            yield from flatten_keys(v, f"{prefix}{k}.")
        else:
            yield f"{prefix}{k}", v


def _check_vary_names(vary: Vary) -> None:
    from ..analysis.metrics import METRIC_NAMES

    reserved = set(FIXED_COLUMNS) | set(METRIC_NAMES)
    for d in vary.distributions:
        if d.key in reserved:
            raise InputError(f"vary.{d.key}", "is the name of a column of runs.parquet; rename it")
    vary.refuse(
        {
            "seed": "it is set per sample from the sweep's seed",
            "controller.kind": "the controllers are listed in `controllers`",
        }
    )
    for d in vary.distributions:
        if "controller" in d.keys:
            raise InputError(f"vary.{d.key}", "vary the controller's options, not its table")


def _check_settings(controllers: tuple[ControllerChoice, ...], vary: Vary) -> None:
    """An entry's ``set`` may not touch what ``[vary]`` draws: the draw would silently win."""
    name: dict[str, str] = {}  # each varied key -> its distribution's name
    for d in vary.distributions:
        for v in d.keys:
            name.setdefault(v, d.key)
    varied = KeyIndex(name)
    for i, ctrl in enumerate(controllers):
        for k in ctrl.settings:
            hit = varied.overlap(k)
            if hit is not None:
                raise InputError(f"controllers[{i}].set.{k}", f"is varied by [vary] ({name[hit]})")


def _inputs_digest(by_controller: dict[str, dict[str, Any]]) -> str:
    """Hash of the files the controllers read (a replay table, a controller's module next to
    the scenario), so an edit is noticed."""
    digest = hashlib.sha256()
    for name in sorted(by_controller):
        table = by_controller[name].get("controller", {})
        file = table.get("file")
        entry = table.get("entry")  # a python or numba controller's module file
        if isinstance(entry, str) and entry.rpartition(":")[0].endswith(".py"):
            file = entry.rpartition(":")[0]
        if isinstance(file, str):
            try:
                digest.update(read_bytes(Path(file), limit=MAX_TABLE_BYTES))
            except InputError:
                digest.update(b"unreadable")
    return digest.hexdigest()[:16]


def _check_draws(spec: SweepSpec) -> None:
    """Build one run per controller with central values, and draw every sample once.

    Central values (the midpoint of a uniform, the mean of a normal, the first of a choice
    or grid) check the keys without depending on a lucky draw; a value a draw makes
    invalid later is a row with status ``invalid_input``, not an error.
    """
    central = spec.vary.central()
    for ctrl in spec.controllers:
        run = RunSpec(0, 0, 0, ctrl.name, 0, central)
        try:
            build(spec.document(run), str(spec.scenario_path), spec.scenario_path.parent)
        except InputError as err:
            raise InputError(
                err.key, f"{err.allowed} (with controller {ctrl.name!r})", str(spec.path)
            ) from None
    try:
        for s in range(spec.samples):
            spec.draw(s)
    except InputError as err:
        raise err.with_source(str(spec.path)) from None
