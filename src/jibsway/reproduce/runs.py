"""The runs of the reproduction: fig2 with the four controllers and the variants, the
ablations, fig6, fig7, the long runs and the plant calibrated to the paper's baselines.

Every scenario is a shipped file of ``scenarios/paper/`` with ``--set`` overrides; every
number of the report comes from these runs.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

from ..analysis.metrics import TIME_NAMES, metric, table2_row
from ..engine import SimulationResult, simulate
from ..identify.calibration import Calibration
from ..identify.fit import target_value
from ..identify.spec import Target
from ..scenario import Scenario, build, load

CONTROLLERS = ("rasmc", "smc", "lqr", "asrc")


# Variants: one documented change each, reported beside the published rows.
VARIANTS: dict[str, tuple[str, list[str], str]] = {
    "rasmc-tuned": (
        "rasmc",
        ["controller.phid=[0.5, 0.5, 0.5, 5.0, 5.0]"],
        "RASMC with the disturbance-adaptation gains phi_d4 and phi_d5 of the two swing DOF "
        "raised from (46)'s 0.0005 to 5, everything else as published",
    ),
    "rasmc-consistent": (
        "rasmc",
        ['controller.variant="consistent"'],
        "RASMC re-derived so that the proof's V-dot <= 0 holds without taking "
        "Phi (Phi^T Phi)^-1 Phi^T to be the identity (docs/rasmc-consistent.md): the reaching "
        "law and the adaptation laws act on sigma = Phi^+ S, with the gains of (46) unchanged",
    ),
}


# Long-horizon runs of fig2: is a 15 s final error a steady state, a stall or a slow transient?
LONG_DURATION = 40.0  # [s]; with --duration D the long runs last D * 40 / 15


LONG_RUNS = ("rasmc", "rasmc-consistent")


# Ablations of RASMC on fig2: switch one part off or change one gain.
ABLATIONS: dict[str, tuple[list[str], str]] = {
    "published": ([], "as published"),
    "no disturbance estimate": (["controller.adapt_disturbance=false"], "(31) off: D_hat = 0"),
    "no swing disturbance estimate": (
        ["controller.phid=[0.5, 0.5, 0.5, 1e12, 1e12]"],
        "(31) off on theta1, theta2 only",
    ),
    "no friction adaptation": (["controller.adapt_friction=false"], "(29), (30) off"),
    "no gain adaptation": (["controller.adapt_gain=false"], "(26) off: lambda_i = 1"),
    "full law (24)": (['controller.law="full"'], "the un-reduced law instead of (28)"),
    "sign instead of tanh": (['controller.switching="sign"'], "(16) instead of (28)"),
    "plant without friction": (["friction.enabled=false"], "the plant has no friction"),
}


# Ablations of RASMC on fig6 (C9): each disturbance part off in turn, and (31) off
_LEVEL = {
    "constant": "value",
    "step": "amplitude",
    "sine": "amplitude",
    "pulse": "amplitude",
    "noise": "rms",
}


def fig6_ablations(file: Path) -> dict[str, tuple[list[str], str]]:
    """One ablation per disturbance part of ``file`` (that part off), and (31) off."""
    out: dict[str, tuple[list[str], str]] = {"all disturbances": ([], "fig6 as designed")}
    parts = load(file).system.disturbance.parts
    for i, part in enumerate(parts):
        out[f"without part {i}"] = (
            [f"disturbance.parts.{i}.{_LEVEL[part.kind]}=0.0"],
            f"the {part.kind} on {part.dof} off",
        )
    out["no disturbance estimate"] = (["controller.adapt_disturbance=false"], "(31) off")
    return out


# The plant friction is not in the paper: how much do the comparisons depend on it?
LOW_FRICTION = [f"friction.{a}.f1={v}" for a, v in (("alpha", 0.2), ("x", 0.4), ("l", 0.2))]


def scenario_dir() -> Path:
    """The folder of the shipped paper scenarios."""
    return Path(str(resources.files("jibsway") / "scenarios" / "paper"))


@dataclass
class Run:
    """One run of the reproduction: its scenario, result and Table 2 metrics."""

    name: str
    scenario: Scenario
    result: SimulationResult
    metrics: dict[str, float] = field(default_factory=dict)
    change: str = ""


@dataclass
class Reproduction:
    """Everything ``reproduce`` computed."""

    fig2: dict[str, Run]
    ablations: dict[str, Run]
    fig6: dict[str, Run]
    fig7: dict[str, Run]
    lqr_gains: dict[str, float]
    duration: float
    fig6_ablations: dict[str, Run] = field(default_factory=dict)
    low_friction: dict[str, Run] = field(default_factory=dict)
    extra: dict[str, Run] = field(default_factory=dict)
    long: dict[str, Run] = field(default_factory=dict)
    calibrated: Calibrated | None = None


def run_one(name: str, file: Path, overrides: list[str]) -> Run:
    """Load ``file`` with ``overrides``, simulate it and compute its Table 2 row."""
    scenario = load(file, overrides)
    result = simulate(scenario.system, scenario.options)
    return Run(name, scenario, result, table2_row(result, scenario.system.reference))


def run_all(
    duration: float | None = None, progress: Callable[[str], None] | None = None
) -> Reproduction:
    """Run every scenario of the reproduction (``duration`` shortens them, for tests)."""
    base = scenario_dir()
    common = [f"duration={duration}"] if duration is not None else []
    say = progress or (lambda _: None)
    fig2: dict[str, Run] = {}
    for kind in CONTROLLERS:
        say(f"fig2 {kind}")
        fig2[kind] = run_one(kind, base / "fig2.toml", [*common, f'controller.kind="{kind}"'])
    for name, (kind, sets, _) in VARIANTS.items():
        say(f"fig2 {name}")
        fig2[name] = run_one(
            name, base / "fig2.toml", [*common, f'controller.kind="{kind}"', *sets]
        )
    ablations = {}
    for name, (sets, _) in ABLATIONS.items():
        say(f"ablation {name}")
        ablations[name] = run_one(name, base / "fig2.toml", [*common, *sets])
    fig6 = {}
    fig7 = {}
    for name in ("rasmc", *VARIANTS):
        kind, sets, _ = VARIANTS.get(name, ("rasmc", [], ""))
        say(f"fig6 {name}")
        fig6[name] = run_one(
            name, base / "fig6.toml", [*common, f'controller.kind="{kind}"', *sets]
        )
        say(f"fig7 {name}")
        fig7[name] = run_one(
            name, base / "fig7.toml", [*common, f'controller.kind="{kind}"', *sets]
        )
    fig6_abl = {}
    for name, (sets, change) in fig6_ablations(base / "fig6.toml").items():
        say(f"fig6 ablation {name}")
        fig6_abl[name] = run_one(name, base / "fig6.toml", [*common, *sets])
        fig6_abl[name].change = change
    low_friction = {}
    for kind in CONTROLLERS:
        say(f"fig2 low friction {kind}")
        low_friction[kind] = run_one(
            kind, base / "fig2.toml", [*common, f'controller.kind="{kind}"', *LOW_FRICTION]
        )
    say("asrc without hoist friction")
    extra = {
        "asrc without hoist friction": run_one(
            "asrc without hoist friction",
            base / "fig2.toml",
            [*common, 'controller.kind="asrc"', "friction.l.f1=0.0", "friction.l.f2=0.0"],
        )
    }
    paper_duration = load(base / "fig2.toml").options.duration
    long_duration = (
        LONG_DURATION
        if duration is None
        else round(duration * LONG_DURATION / paper_duration, 3)  # whole ms
    )
    long: dict[str, Run] = {}
    for name in LONG_RUNS:
        kind, sets, _ = VARIANTS.get(name, ("rasmc", [], ""))
        say(f"fig2 {name}, {long_duration:g} s")
        long[name] = run_one(
            name,
            base / "fig2.toml",
            [f"duration={long_duration}", f'controller.kind="{kind}"', *sets],
        )
    lqr = fig2["lqr"].scenario.controller.describe()["printed_gains"]
    return Reproduction(
        fig2,
        ablations,
        fig6,
        fig7,
        {k: float(v) for k, v in lqr.items()},
        duration if duration is not None else fig2["rasmc"].scenario.options.duration,
        fig6_abl,
        low_friction,
        extra,
        long,
        calibrated=run_calibrated(duration, say),
    )


BASELINES = ("smc", "lqr", "asrc")


CALIBRATION_PLANTS = ("default friction", "calibrated friction", "no friction")


@dataclass
class Calibrated:
    """The reproduction on the plant whose friction was fitted to the paper's baselines.

    The fit is ``scenarios/identify/paper_baselines.toml`` (``jibsway identify``), its
    result shipped beside it (:mod:`jibsway.identify.calibration`); nothing here fits.

    Attributes
    ----------
    calibration
        The shipped fit: the friction values and how the fit ended.
    targets
        The fit's targets: the paper's numbers for SMC, LQR and ASRC.
    rep
        fig2 (every controller and variant), fig6, fig7 and C7's extra run, on that plant.
    baselines
        Per plant of :data:`CALIBRATION_PLANTS`, SMC, LQR and ASRC on the fit's scenario
        (fig2 for the fit's duration): what each target measures on each plant.
    """

    calibration: Calibration
    targets: tuple[Target, ...]
    rep: Reproduction
    baselines: dict[str, dict[str, Run]]

    def values(self, plant: str, shown: bool = False) -> list[float]:
        """Each target's value on ``plant``: as the fit scores it (a time never reached is
        the run's duration), or, with ``shown``, as a table shows it (NaN: never)."""
        runs = self.baselines[plant]
        out = []
        for t in self.targets:
            if shown and t.metric in TIME_NAMES:
                out.append(metric(runs[t.controller].metrics, t.metric))
                continue
            out.append(
                target_value(
                    t, {c: (r.metrics, r.scenario.options.duration) for c, r in runs.items()}
                )
            )
        return out


def run_calibrated(
    duration: float | None = None, progress: Callable[[str], None] | None = None
) -> Calibrated:
    """Run fig2, fig6 and fig7 on the calibrated plant, and the baselines on three plants."""
    from ..identify.calibration import shipped, spec_path
    from ..identify.spec import load_spec

    say = progress or (lambda _: None)
    cal = shipped()
    spec = load_spec(spec_path())
    base = scenario_dir()
    sets = [*([f"duration={duration}"] if duration is not None else []), *cal.overrides()]
    fig2: dict[str, Run] = {}
    groups: dict[str, dict[str, Run]] = {"fig6": {}, "fig7": {}}
    for name in (*CONTROLLERS, *VARIANTS):
        kind, extra, _ = VARIANTS.get(name, (name, [], ""))
        say(f"calibrated fig2 {name}")
        fig2[name] = run_one(name, base / "fig2.toml", [*sets, f'controller.kind="{kind}"', *extra])
        if kind == "rasmc":
            for group, runs in groups.items():
                runs[name] = run_one(
                    name, base / f"{group}.toml", [*sets, f'controller.kind="{kind}"', *extra]
                )
    name = "asrc without hoist friction"
    hoist_off = ['controller.kind="asrc"', "friction.l.f1=0.0", "friction.l.f2=0.0"]
    extra_runs = {name: run_one(name, base / "fig2.toml", [*sets, *hoist_off])}
    lqr = fig2["lqr"].scenario.controller.describe()["printed_gains"]
    rep = Reproduction(
        fig2,
        {},
        groups["fig6"],
        groups["fig7"],
        {k: float(v) for k, v in lqr.items()},
        duration if duration is not None else fig2["rasmc"].scenario.options.duration,
        extra=extra_runs,
    )
    points = {
        CALIBRATION_PLANTS[0]: [p.start for p in spec.parameters],
        CALIBRATION_PLANTS[1]: [cal.values[k] for k in spec.keys],
        CALIBRATION_PLANTS[2]: [p.start for p in spec.parameters],
    }
    baselines: dict[str, dict[str, Run]] = {}
    for plant, x in points.items():
        say(f"baselines, {plant}")
        baselines[plant] = {}
        for c in BASELINES:
            doc = spec.controller(c).apply(spec.document(x), str(spec.path))
            if plant == CALIBRATION_PLANTS[2]:
                doc.setdefault("friction", {})["enabled"] = False
            sc = build(doc, str(spec.scenario_path), spec.scenario_path.parent)
            result = simulate(sc.system, sc.options)
            baselines[plant][c] = Run(c, sc, result, table2_row(result, sc.system.reference))
    return Calibrated(cal, spec.targets, rep, baselines)
