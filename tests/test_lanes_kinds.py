"""Every compiled controller kind and every plant effect in the lanes (engine/lanes.py's
generic path) against the single-run path: 1e-9 relative on every metric, the same
status, limits and stop."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from test_lanes import _samples_are_simulates

from jibsway.controllers.residual import ResidualController
from jibsway.engine import batch, lanes
from jibsway.engine.contract import make_model
from jibsway.engine.plan import covered_by_lanes
from jibsway.model.drives import A_MODE, MODE_SPEED
from jibsway.scenario import load

FIG2 = Path(__file__).resolve().parents[1] / "scenarios" / "paper" / "fig2.toml"
REL = 1e-9

# the keys of scenarios/effects/*.toml, on the command line's --set form
NOISE = [
    "seed=11",
    *(f"sensor.noise.{k}={v}" for k, v in (("alpha", 0.05), ("x", 5e-4), ("l", 5e-4))),
    *(f"sensor.noise.{k}={v}" for k, v in (("theta1", 0.1), ("theta2", 0.1), ("x_dot", 5e-3))),
]
EFFECTS: dict[str, list[str]] = {
    "sampled": ["mode='sampled'", "control_dt=0.01"],
    "noise": NOISE,
    "delay": ["sensor.delay=0.02"],
    "quantization": ["sensor.quantization.x=1e-4", "sensor.quantization.theta1=0.05"],
    "rate_limit": ["actuator.T_rate=3.0", "actuator.Fx_rate=5.0", "actuator.Fl_rate=20.0"],
    "saturation": ["actuator.T_max=2.5", "actuator.Fx_max=4.5", "actuator.Fl_max=11.0"],
    "force_wind": ["seed=12", "wind.enabled=true", "wind.mean=0.3", "wind.gust_rms=0.2"],
    "turbulent_wind": [
        "seed=12",
        "wind.enabled=true",
        "wind.model='turbulent'",
        "wind.speed=9.0",
        "wind.direction=90.0",
        "wind.turbulence_intensity=0.2",
        "wind.length_scale=11.3",
        "wind.f_max=10.0",
        "wind.payload_cd=1.05",
        "wind.payload_area=0.0025",
        "wind.rope_cd=1.2",
        "wind.rope_diameter=0.002",
    ],
    "shaper": ["reference.shaper='zvd'"],
    "disturbance": [
        "disturbance.parts=[{dof='alpha', kind='sine', amplitude=0.3, frequency=0.7},"
        "{dof='theta1', kind='step', amplitude=0.01, start=1.0},"
        "{dof='x', kind='noise', rms=0.3, f_low=0.2, f_high=2.0, components=16, seed=3}]"
    ],
    "stribeck": ["friction.x.fs=8.0", "friction.alpha.fs=4.0"],
    "sampled_noise_saturation": [
        "mode='sampled'",
        "control_dt=0.01",
        *NOISE,
        "actuator.T_max=2.5",
        "actuator.Fx_max=4.5",
    ],
}

KINDS = ["none", "pd", "rasmc", "smc", "lqr", "asrc", "hsmc", "lqi", "gslqi"]


def _runs(sets: list[str], count: int = 3, duration: float = 3.0) -> list:
    """``count`` runs that differ (payload, rope, targets), so that no two lanes agree."""
    out = []
    for i in range(count):
        vary = [
            f"duration={duration}",
            f"plant.m={0.8 + 0.15 * i}",
            f"initial.l={0.5 + 0.03 * i}",
            f"reference.x.target={0.6 + 0.05 * i}",
        ]
        out.append(load(FIG2, [*vary, *sets]))
    return out


def _compare(scs: list, simd: bool = True) -> list:
    """The batched engine with the lanes against it without, on every run of ``scs``."""
    systems = [s.system for s in scs]
    options = [s.options for s in scs]
    for s, o in zip(systems, options, strict=True):
        assert lanes.why_not(make_model(s, o), o.mode == "sampled") == ""
    lane = batch.run_many(systems, options, policy="auto" if simd else "generic")
    single = batch.run_many(systems, options, policy="never")
    for a, b in zip(lane, single, strict=True):
        assert a.engine == "lanes" and b.engine == "single"
        assert (a.status, a.events, a.message, a.t_end) == (b.status, b.events, b.message, b.t_end)
        for k, v in b.metrics.items():
            if math.isnan(v):
                assert math.isnan(a.metrics[k]), k
            else:
                assert a.metrics[k] == pytest.approx(v, rel=REL, abs=1e-12), k
    return lane


def _replay_csv(tmp_path: Path) -> Path:
    t = np.arange(0.0, 3.0, 0.05)
    rows = np.column_stack([t, 0.4 * np.sin(t), 2.0 * np.cos(2 * t), 9.0 + 0.5 * np.sin(3 * t)])
    path = tmp_path / "drive.csv"
    np.savetxt(path, rows, delimiter=",", header="t,T,Fx,Fl", comments="")
    return path


@pytest.mark.parametrize("kind", KINDS)
def test_every_kind_in_lanes_agrees_with_single_runs(kind: str) -> None:
    out = _compare(_runs([f"controller.kind='{kind}'"]), simd=False)
    assert all(o.status.value == "completed" for o in out)


def test_replay_in_lanes(tmp_path: Path) -> None:
    path = _replay_csv(tmp_path)
    _compare(_runs(["controller.kind='replay'", f"controller.file='{path}'"]))


def test_rasmc_variants_in_lanes() -> None:
    consistent = _runs(["controller.variant='consistent'"])
    _compare(consistent)
    tuned = _runs(
        [
            "controller.k=[0.25, 0.12, 5.0, 7.0, 7.0]",
            "controller.mu=[250.0, 250.0, 300.0, 250.0, 250.0]",
            "controller.friction_epsilon=0.02",
            "controller.law='full'",
        ]
    )
    _compare(tuned)  # the lane-loop RASMC
    _compare(tuned, simd=False)  # and the generic path


def test_residual_kinds_in_lanes() -> None:
    scs = []
    for i, sc in enumerate(_runs(["controller.kind='pd'"])):
        ctrl = ResidualController(base=sc.system.controller, residual=(0.1 * i, 0.3, -0.2))
        scs.append(dataclasses.replace(sc, system=dataclasses.replace(sc.system, controller=ctrl)))
    assert make_model(scs[0].system, scs[0].options).ctrl_kind >= 64
    _compare(scs)


@pytest.mark.parametrize("effect", sorted(EFFECTS))
def test_every_effect_in_lanes_agrees_with_single_runs(effect: str) -> None:
    kind = "pd" if effect in ("rate_limit", "delay") else "rasmc"
    _compare(_runs([f"controller.kind='{kind}'", *EFFECTS[effect]]), simd=False)
    if effect in ("shaper", "disturbance", "stribeck"):  # the lane-loop controllers take these
        _compare(_runs([f"controller.kind='{kind}'", *EFFECTS[effect]]))


def test_generic_lanes_over_several_blocks_and_failures() -> None:
    """A full and a padded block of a sampled smc group, and runs that stop (a limit set to
    stop, a swing past the model's edge) next to ones that complete."""
    scs = _runs(["controller.kind='smc'", "mode='sampled'", "control_dt=0.005"], 19, 1.0)
    _compare(scs)
    off = ("swing", "slack_rope", "diverged")  # on to the model's own swing limit
    push = "disturbance.parts=[{dof='theta2', kind='constant', value=400.0, start=0.5}]"
    failing = [
        *_runs(["controller.kind='lqr'", "events.trolley_range='stop'", "limits.x_max=0.35"], 2),
        *_runs(["controller.kind='lqr'", push, *(f"events.{e}='off'" for e in off)], 2),
    ]
    out = _compare(failing[:2]) + _compare(failing[2:])
    assert [o.status.value for o in out] == ["stopped_by_event"] * 2 + ["swing_limit"] * 2


def test_why_not_names_what_stays_outside() -> None:
    host = load(FIG2, ["duration=1.0", "controller.kind='mpc'"])
    assert lanes.why_not(make_model(host.system, host.options), False) == "host controller"
    sc = load(FIG2, ["duration=1.0"])
    model = make_model(sc.system, sc.options)
    assert lanes.why_not(model._replace(ctrl_kind=11), False) == ""  # numba: in lanes too
    driven = model.drive_table.copy()
    driven[2, A_MODE] = MODE_SPEED
    assert lanes.why_not(model._replace(drive_table=driven), False) == ""  # drives: in lanes
    assert "states" in lanes.why_not(model._replace(init_z=np.zeros(18)), False)
    dop = dataclasses.replace(sc.options, method="dop853")
    assert not covered_by_lanes(sc.system, dop, model)
    assert covered_by_lanes(sc.system, sc.options, model)


def check_exact_generic_lanes_are_the_scalar_kernel_to_the_bit(kinds: tuple[str, ...]) -> None:
    """With the C library in the lanes, the generic path repeats the scalar arithmetic: every
    state and input sample of each of ``kinds`` and of rasmc under every effect equals
    simulate's (lanes_exact.py)."""
    cases = [[f"controller.kind='{k}'"] for k in kinds]
    cases += [["controller.kind='rasmc'", *EFFECTS[e]] for e in sorted(EFFECTS)]
    for sets in cases:
        _samples_are_simulates(_runs(sets, 2, 2.5), lanes.CTL_GENERIC, str(sets))


def test_speed_references_that_differ_only_in_their_knots_stay_apart_in_a_block() -> None:
    """Operator speed profiles differ only in the speed knots' columns of the reference
    table: each lane must follow its own, whatever its block-mates."""
    scs = [
        load(
            FIG2,
            [
                "duration=3.0",
                "controller.kind='pd'",
                f"reference.x={{ operator = {{ speed = {speed}, t_start = 0.2, hold = 1.0 }} }}",
            ],
        )
        for speed in (0.1, 0.15, 0.2)
    ]
    models = [make_model(s.system, s.options) for s in scs]
    first = models[0].ref_moves
    assert all(np.array_equal(m.ref_moves[..., :6], first[..., :6]) for m in models)
    assert not np.array_equal(models[1].ref_moves, first)
    _compare(scs)
