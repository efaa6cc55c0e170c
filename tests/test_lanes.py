"""The lane engine (engine/lanes.py) against the single-run path, and its vector math."""

from __future__ import annotations

import math

import numba
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from jibsway.model import vmath

# ---------------------------------------------------------------------------------------
# vmath: at most 2 ulp against the C library over the documented ranges


@numba.njit(error_model="numpy")
def _apply(which: int, xs: np.ndarray, out: np.ndarray) -> None:
    for i in range(xs.size):
        x = xs[i]
        if which == 0:
            out[i] = vmath.vsin(x)
        elif which == 1:
            out[i] = vmath.vcos(x)
        elif which == 2:
            out[i] = vmath.vtanh(x)
        elif which == 3:
            out[i] = vmath.vexp(x)
        else:
            out[i] = vmath.vexpm1(x)


_NAMES = {"sin": 0, "cos": 1, "tanh": 2, "exp": 3, "expm1": 4}
_REF = {"sin": math.sin, "cos": math.cos, "tanh": math.tanh, "exp": math.exp, "expm1": math.expm1}


def _ulps(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance in units in the last place (0 for equal values, +-0 included)."""
    ia = a.view(np.int64)
    ib = b.view(np.int64)
    lo = np.int64(-(2**63))
    ia = np.where(ia < 0, lo - ia, ia)
    ib = np.where(ib < 0, lo - ib, ib)
    d = np.abs(ia - ib)
    d[a == b] = 0
    d[np.isnan(a) & np.isnan(b)] = 0
    return d


def _check(name: str, xs: np.ndarray, bound: int = 2) -> np.ndarray:
    xs = np.ascontiguousarray(xs, dtype=np.float64)
    out = np.empty_like(xs)
    _apply(_NAMES[name], xs, out)
    ref = np.array([_REF[name](float(x)) for x in xs]) if xs.size < 5000 else None
    if ref is None:
        ref = {"sin": np.sin, "cos": np.cos, "tanh": np.tanh, "exp": np.exp, "expm1": np.expm1}[
            name
        ](xs)
    d = _ulps(out, ref)
    worst = int(np.argmax(d))
    assert d[worst] <= bound, f"{name}({xs[worst]!r}) = {out[worst]!r}, libm {ref[worst]!r}"
    return d


_RNG = np.random.default_rng(20261221)
_EDGES = np.array(
    [
        *(0.0, -0.0, 5e-324, 1e-300, 1e-20, 2**-27, 1e-8, 0.5, 0.55, 0.99999, 1.0, 1.0000001),
        *(math.pi / 4, math.pi / 2, math.pi, 2 * math.pi, 10 * math.pi, 1e3 * math.pi),
        *(0.5e5 * math.pi, 8e5, 21.99, 22.0, 22.01, 700.0, 708.0),
    ]
)


@pytest.mark.parametrize("name", ["sin", "cos"])
def test_sincos_ulp(name: str) -> None:
    small = _RNG.uniform(-7.0, 7.0, 400_000)  # swing angles, cycloid phases
    wide = _RNG.uniform(-8e5, 8e5, 400_000)  # disturbance phases over long runs
    logs = 10.0 ** _RNG.uniform(-20, math.log10(8e5), 200_000)
    near = np.concatenate([k * math.pi / 2 + np.linspace(-1e-6, 1e-6, 41) for k in range(1, 60)])
    edges = np.concatenate([_EDGES[_EDGES <= 8e5], -_EDGES[_EDGES <= 8e5]])
    d = _check(name, np.concatenate([small, wide, logs, -logs, near, edges]))
    assert d.mean() < 0.3  # mostly to the bit, not just within the bound


@pytest.mark.parametrize("name", ["tanh", "exp", "expm1"])
def test_exp_family_ulp(name: str) -> None:
    span = 30.0 if name == "tanh" else 700.0
    xs = np.concatenate(
        [
            _RNG.uniform(-span, span, 400_000),
            _RNG.uniform(-1.2, 1.2, 400_000),  # tanh's two formulas meet at 1
            10.0 ** _RNG.uniform(-20, math.log10(span), 200_000),
            -(10.0 ** _RNG.uniform(-20, math.log10(span), 200_000)),
            _EDGES[np.abs(_EDGES) <= span],
            -_EDGES[np.abs(_EDGES) <= span],
        ]
    )
    _check(name, xs)


def test_vmath_special_values() -> None:
    xs = np.array([math.nan, math.inf, -math.inf, 1e6, -800.0])
    out = np.empty(5)
    _apply(2, xs, out)
    assert math.isnan(out[0]) and out[1] == 1.0 and out[2] == -1.0 and out[3] == 1.0
    _apply(0, xs[:3], out[:3])
    assert np.isnan(out[:3]).all()
    _apply(3, xs, out)
    assert math.isnan(out[0]) and out[4] == 0.0


@settings(max_examples=300, deadline=None)
@given(st.floats(-8e5, 8e5, allow_nan=False))
def test_sincos_hypothesis(x: float) -> None:
    _check("sin", np.array([x]))
    _check("cos", np.array([x]))


@settings(max_examples=300, deadline=None)
@given(st.floats(-700.0, 700.0, allow_nan=False))
def test_tanh_exp_hypothesis(x: float) -> None:
    _check("tanh", np.array([x]))
    _check("exp", np.array([x]))


# ---------------------------------------------------------------------------------------
# the lane engine against the single-run path

from pathlib import Path  # noqa: E402

from jibsway.engine import batch, lanes  # noqa: E402
from jibsway.engine.contract import make_model  # noqa: E402
from jibsway.engine.plan import covered_by_lanes  # noqa: E402
from jibsway.engine.simulate import simulate  # noqa: E402
from jibsway.scenario import load  # noqa: E402

FIG2 = Path(__file__).resolve().parents[1] / "scenarios" / "paper" / "fig2.toml"
REL = 1e-9  # every metric, lane path against the single-run path


def _draws(kind: str, count: int, seed: int, stribeck: bool = True) -> list:
    """``count`` varied runs of ``kind``: friction, masses, rope, references, disturbances
    (and with ``stribeck`` a Stribeck peak in every third)."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(count):
        sets = [
            "duration=6.0",
            f"controller.kind='{kind}'",
            f"plant.m={rng.uniform(0.5, 2.0)}",
            f"plant.Mt={rng.uniform(3.0, 5.0)}",
            f"friction.x.f1={rng.uniform(2.0, 6.0)}",
            f"friction.alpha.f2={rng.uniform(0.2, 0.8)}",
            f"initial.l={rng.uniform(0.4, 0.7)}",
            f"reference.l.target={rng.uniform(0.8, 1.3)}",
            f"reference.x.target={rng.uniform(0.5, 1.0)}",
            f"reference.alpha.t_d={rng.uniform(3.0, 5.0)}",
        ]
        if stribeck and i % 3 == 1:  # a Stribeck peak on the trolley
            sets.append(f"friction.x.fs={rng.uniform(5.0, 8.0)}")
        if i % 2 == 1:  # disturbances: a sine on the slew, a step on theta1, noise on x
            sets.append(
                "disturbance.parts=["
                f"{{dof='alpha', kind='sine', amplitude={rng.uniform(0.1, 0.5)}, frequency=0.7}},"
                f"{{dof='theta1', kind='step', amplitude=0.01, start={rng.uniform(1.0, 3.0)}}},"
                "{dof='x', kind='noise', rms=0.3, f_low=0.2, f_high=2.0, components=16, seed=3}"
                "]"
            )
        out.append(load(FIG2, sets))
    return out


def _failing(kind: str) -> list:
    """Runs that stop: a limit set to stop, and a swing and a rope pushed over the edge
    (rasmc: swing limit and a diverged stop; pd: a diverged stop and the rope length)."""
    parts = "disturbance.parts=[{{dof='{}', kind='constant', value={}, start=1.0}}]"
    return [
        load(FIG2, [f"controller.kind='{kind}'", "duration=4.0", "events.trolley_range='stop'",
                    "limits.x_max=0.35"]),
        # the rope and swing events off: on to the model's own stops, as the lanes have them
        load(FIG2, [f"controller.kind='{kind}'", "duration=4.0", parts.format("theta2", 400.0),
                    "events.swing='off'", "events.slack_rope='off'"]),
        load(FIG2, [f"controller.kind='{kind}'", "duration=4.0", parts.format("l", -3000.0),
                    "events.swing='off'", "events.slack_rope='off'"]),
    ]  # fmt: skip


def _compare(scs: list) -> list:
    systems = [s.system for s in scs]
    options = [s.options for s in scs]
    pairs = zip(systems, options, strict=True)
    assert all(covered_by_lanes(s, o, make_model(s, o)) for s, o in pairs)
    lane = batch.run_many(systems, options, policy="auto")  # however few runs a group has
    single = batch.run_many(systems, options, policy="never")
    for a, b, sc in zip(lane, single, scs, strict=True):
        assert a.engine == "lanes" and b.engine == "single"
        assert (a.status, a.events) == (b.status, b.events)
        if a.status.value != "completed":
            # a run that blows up amplifies vmath's last-bit differences exponentially:
            # same status and limits, the stop within a few steps (exact lanes: to the bit)
            assert abs(a.t_end - b.t_end) <= 0.01
            continue
        assert a.t_end == b.t_end and a.message == b.message
        for k, v in b.metrics.items():
            w_ = a.metrics[k]
            if math.isnan(v):
                assert math.isnan(w_), k
            else:
                assert w_ == pytest.approx(v, rel=REL, abs=1e-12), (k, sc.options)
    return lane


@pytest.mark.parametrize("kind", ["rasmc", "pd"])
def test_lanes_agree_with_the_single_run_path(kind: str) -> None:
    # one full block and one padded
    scs = _draws(kind, lanes.LANES + 3, seed=7 if kind == "rasmc" else 8)
    out = _compare(scs)
    assert all(o.status.value == "completed" for o in out)


@pytest.mark.parametrize("kind", ["rasmc", "pd"])
def test_failing_lanes_stop_as_single_runs_do(kind: str) -> None:
    scs = [*_failing(kind), *_draws(kind, 2, seed=3)]  # failing lanes next to running ones
    out = _compare(scs)
    statuses = [o.status.value for o in out]
    assert statuses[0] == "stopped_by_event" and statuses[3:] == ["completed"] * 2
    expect = (
        ["swing_limit", "stopped_by_event"]
        if kind == "rasmc"
        else ["stopped_by_event", "rope_length"]
    )
    assert statuses[1:3] == expect  # fmt: skip
    assert all(o.t_end < 4.0 for o in out[:3])


def check_exact_lanes_are_the_scalar_kernel_to_the_bit(kinds: tuple[str, ...]) -> None:
    """With the C library's sin, cos, tanh and exp the lanes repeat the scalar arithmetic:
    every state and input sample equals simulate's.  What the lane engine changes is
    vmath's rounding, nothing else.  Per SIMD form in ``kinds`` ("rasmc", "pd"): the plain
    draw runs the lean stages, the shaped one (a Stribeck peak) the full ones."""
    assert lanes._lean([make_model(s.system, s.options) for s in _draws("rasmc", 1, 11)], True)
    seeds = {"rasmc": 11, "pd": 12}
    groups = [[sc] for kind in kinds for sc in _draws(kind, 2, seed=seeds[kind])]
    for group in groups:  # per kind: plain, then disturbances and a Stribeck peak
        _samples_are_simulates(group)


def _samples_are_simulates(
    group: list, form: int | None = None, label: str = ""
) -> dict[int, tuple[np.ndarray, ...]]:
    """``group`` through the lanes in one group (in the lane form ``form``, None: the one
    the lanes choose), its trajectories kept: every state and input sample, and a plant's
    own states (the elastic rope's, the sling's), equals simulate's (``label`` names the
    case in a failure).  Returns the lanes' samples per run."""
    got: dict[int, tuple[np.ndarray, ...]] = {}

    def keep(r: int, last: int, x: np.ndarray, u: np.ndarray, *p: np.ndarray) -> None:
        got[r] = (x.copy(), u.copy(), *(a.copy() for a in p))

    models = [make_model(s.system, s.options) for s in group]
    forms = () if form is None else (form,)
    lanes.run_group(
        models,
        np.stack([m.event_table for m in models]),
        group[0].options.n_steps,
        group[0].options.dt,
        group[0].options.theta2_limit,
        keep,
        *forms,
    )
    for r, sc in enumerate(group):
        res = simulate(sc.system, sc.options)
        np.testing.assert_array_equal(got[r][0], res.x, err_msg=label)
        np.testing.assert_array_equal(got[r][1], res.u, err_msg=label)
        if len(got[r]) > 2:
            np.testing.assert_array_equal(got[r][2], res.p, err_msg=label)
    return got


FIG6 = FIG2.with_name("fig6.toml")
FIG6_STRENGTHS = (
    ("0.amplitude", 1.5),
    ("1.amplitude", 1.0),
    ("2.amplitude", 2.0),
    ("3.rms", 0.1),
    ("4.value", 0.15),
)  # fig6.toml's disturbances, scaled per run


def _scaled_fig6(kind: str, count: int, seed: int, duration: float = 6.0) -> list:
    """fig6 runs as the shipped league draws them: the five disturbances scaled by a
    factor drawn per run (fig6's own amplitudes times 0 to 1) and a seed per run, so each
    run's noise has its own frequencies and phases (the lanes sum it across lanes)."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(count):
        f = rng.uniform(0.0, 1.0)
        sets = [f"controller.kind='{kind}'", f"duration={duration}", f"seed={seed + i}"]
        sets.append(f"plant.m={rng.uniform(0.5, 2.0)}")
        for key, value in FIG6_STRENGTHS:
            sets.append(f"disturbance.parts.{key}={value * f}")
        out.append(load(FIG6, sets))
    return out


def test_lanes_evaluate_each_runs_own_noise() -> None:
    scs = _scaled_fig6("pd", lanes.LANES + 1, seed=21)  # a full block and a padded one
    models = [make_model(s.system, s.options) for s in scs]
    assert len({m.dist_comps[:, 1:].tobytes() for m in models}) == len(models)  # own sines
    assert lanes._noise_rows(models).tolist() == [[3, 0, 64]]  # summed across lanes
    other = _draws("pd", 2, seed=3)[1]  # another scenario's parts: each lane its own
    other_model = make_model(other.system, other.options)
    assert lanes._noise_rows([*models[:2], other_model]).shape == (0, 3)
    out = _compare(scs)
    assert all(o.status.value == "completed" for o in out)


def check_exact_noise_in_lanes_is_the_scalar_kernel_to_the_bit() -> None:
    """A block of fig6 runs, each with its own noise (strength and seed drawn per run),
    repeats simulate's samples to the bit in the exact build (the lanes' noise sines are
    the C library's there)."""
    _samples_are_simulates(_scaled_fig6("rasmc", 3, seed=22, duration=3.0))


def test_groups_outside_the_lane_loop_controllers_take_the_generic_path() -> None:
    """Sampled mode, another kind and RASMC's consistent variant run in lanes (the generic
    path); a host controller does not."""
    sampled = load(FIG2, ["duration=1.0", "mode='sampled'", "control_dt=0.01"])
    smc = load(FIG2, ["duration=1.0", "controller.kind='smc'"])
    consistent = load(FIG2, ["duration=1.0", "controller.variant='consistent'"])
    host = load(FIG2, ["duration=0.05", "controller.kind='mpc'"])
    scs = [sampled, smc, consistent, host]
    for sc in scs:
        model = make_model(sc.system, sc.options)
        assert covered_by_lanes(sc.system, sc.options, model) == (sc is not host)
        assert lanes._simd_controller([model]) == lanes.CTL_GENERIC
    out = batch.run_many([s.system for s in scs], [s.options for s in scs], policy="auto")
    assert [o.engine for o in out] == ["lanes"] * 3 + ["host"]


def check_exact_failing_lanes_stop_as_the_scalar_kernel(kinds: tuple[str, ...]) -> None:
    """The failing runs of ``kinds``, with the C library in the lanes: the same status, stop
    time, failure record and limits as the single-run path, to the bit."""
    from jibsway.engine.events import collect
    from jibsway.engine.status import STATUS_OF_CODE, status_message

    for kind in kinds:
        fails = _failing(kind)
        for scs in ([fails[0]], fails[1:]):  # one shape per group
            arrays = [make_model(s.system, s.options) for s in scs]
            opt = scs[0].options
            status, last, fail, ev_rec, _ = lanes.run_group(
                arrays,
                np.stack([s.system.limits.table() for s in scs]),
                opt.n_steps,
                opt.dt,
                opt.theta2_limit,
                lambda *_: None,
            )
            for j, sc in enumerate(scs):
                res = simulate(sc.system, sc.options)
                assert res.status.value != "completed"
                assert float(last[j]) * opt.dt == res.t[-1]
                assert STATUS_OF_CODE[int(status[j])] == res.status
                names = sc.system.controller.state_names
                msg = status_message(res.status, fail[j, 0], int(fail[j, 1]), fail[j, 2], names)
                assert msg == res.message
                got = collect(sc.system.limits, ev_rec[j])
                assert [(e.name, e.time, e.value, e.steps) for e in got] == [
                    (e.name, e.time, e.value, e.steps) for e in res.events
                ]


def test_lanes_built_with_the_c_library_are_the_scalar_kernel_to_the_bit() -> None:
    """The two checks above and the generic path's, in a process whose lanes call the C
    library (lanes.EXACT, a compile-time constant: this builds the lane engine once more, in
    its own cache).  On one kind per way a controller runs in the lanes, the forms whose code
    the flag changes (stages, plant, a controller's lane code): rasmc's SIMD form, lqi's
    generated one and rasmc's scalar controller lane by lane under every effect
    (lanes_exact.py says what that leaves out).  Every kind:
    ``JIBSWAY_LANES_EXACT=1 python tests/lanes_exact.py``."""
    import os
    import subprocess
    import sys

    script = Path(__file__).with_name("lanes_exact.py")
    env = {**os.environ, "JIBSWAY_LANES_EXACT": "1"}
    done = subprocess.run(
        [sys.executable, str(script), "--one-per-form"],
        env=env,
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    assert done.stdout.split() == [
        *("exact-bits", "ok", "exact-failing", "ok", "exact-noise", "ok"),
        *("exact-generic", "ok"),
    ]


def test_lean_groups_are_the_ones_with_nothing_to_skip_wrongly() -> None:
    plain = [make_model(s.system, s.options) for s in _draws("rasmc", 1, 5)]
    assert lanes._lean(plain, True) and lanes._lean(plain, False)
    peak = load(FIG2, ["friction.x.fs=7.0"])
    assert not lanes._lean([*plain, make_model(peak.system, peak.options)], False)
    eps = load(FIG2, ["controller.friction_epsilon=0.02"])
    eps_model = make_model(eps.system, eps.options)
    assert not lanes._lean([*plain, eps_model], True)
    assert lanes._lean([*plain, eps_model], False)  # pd reads no friction_epsilon


@pytest.mark.parametrize("kind", ["rasmc", "pd"])
def test_lean_lanes_agree_with_the_single_run_path(kind: str) -> None:
    """Groups without a Stribeck peak run the lean stages; they agree like the others."""
    scs = _draws(kind, lanes.LANES + 3, seed=21, stribeck=False)  # a full and a padded block
    models = [make_model(s.system, s.options) for s in scs]
    assert lanes._lean(models, kind == "rasmc")
    out = _compare(scs)
    assert all(o.status.value == "completed" for o in out)


# ---------------------------------------------------------------------------------------
# the metrics accumulated in the lane loop

from jibsway.engine.metrics_kernel import N_METRICS, table2_metrics  # noqa: E402


def _goals(scs: list) -> np.ndarray:
    refs = [s.system.reference for s in scs]
    return np.array([[*r.targets(), *r.starts(), r.end_time] for r in refs])


def _streamed_and_kept(scs: list, form: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The metrics the lanes accumulate (no trajectory asked for), and table2_metrics on
    the trajectories the same lanes log when asked (``finish``; the metrics of that run,
    which read their tail from the logged states, must be those too)."""
    opt = scs[0].options
    goals = _goals(scs)
    kept = np.zeros((len(scs), N_METRICS))

    def finish(r: int, last: int, x: np.ndarray, u: np.ndarray) -> None:
        assert x.shape == (last + 1, 10) and u.shape == (last + 1, 3)
        table2_metrics(opt.dt, last + 1, x, u, goals[r, :3], goals[r, 3:6], goals[r, 6], kept[r])

    def run(keep: bool) -> np.ndarray:
        return lanes.run_group(
            [make_model(s.system, s.options) for s in scs],
            np.stack([s.system.limits.table() for s in scs]),
            opt.n_steps,
            opt.dt,
            opt.theta2_limit,
            finish if keep else None,
            form,
            goals,
        ).metrics

    logged = run(True)
    np.testing.assert_array_equal(logged, kept)
    return run(False), kept


@pytest.mark.parametrize("kind", ["rasmc", "pd"])
def test_metrics_in_the_loop_are_those_of_the_trajectory_to_the_bit(kind: str) -> None:
    """Every metric, for runs that complete (a full and a padded block, longer than the
    tail ring) and runs that stop: the same expressions in the same order of samples."""
    draws = _draws(kind, 2 * lanes.LANES + 6, seed=31)
    plain, disturbed = draws[0::2], draws[1::2]  # one shape each
    for scs in (plain, disturbed, _failing(kind)[1:]):
        streamed, kept = _streamed_and_kept(scs)
        np.testing.assert_array_equal(streamed, kept)
        assert np.isfinite(streamed[:, 6:9]).all()  # every run has its final errors


def test_metrics_in_the_loop_on_the_generic_path_with_a_delayed_sensor() -> None:
    """Sampled smc with a delayed, noisy sensor (the lanes then log the states, which the
    sensor reads), and runs shorter than HOLD and than the tail ring."""
    sets = ["controller.kind='smc'", "mode='sampled'", "control_dt=0.01", "sensor.delay=0.02"]
    sets += ["seed=4", "sensor.noise.x=0.001"]
    long = [load(FIG2, [*sets, "duration=2.5", f"plant.m={1 + 0.1 * i}"]) for i in range(3)]
    streamed, kept = _streamed_and_kept(long, lanes.CTL_GENERIC)
    np.testing.assert_array_equal(streamed, kept)
    short = [load(FIG2, [*sets, "duration=0.6", f"plant.m={1 + 0.1 * i}"]) for i in range(2)]
    streamed, kept = _streamed_and_kept(short, lanes.CTL_GENERIC)
    np.testing.assert_array_equal(streamed, kept)
    assert (streamed[:, -3:] == 0.0).all()  # shorter than HOLD: not settled


def test_a_lane_run_keeps_no_state_trajectory() -> None:
    """Without ``finish`` the lanes log the inputs alone: a run's buffers stay below the
    state and input trajectories of a block (what the lanes held before the metrics moved
    into the loop)."""
    import tracemalloc

    sc = load(FIG2, ["duration=20.0"])
    batch.run_many([sc.system], [sc.options], policy="auto")  # compiled or loaded first
    tracemalloc.start()
    try:
        (out,) = batch.run_many([sc.system], [sc.options], policy="auto")
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert out.engine == "lanes" and out.status.value == "completed"
    trajectories = lanes.LANES * (sc.options.n_steps + 1) * 13 * 8
    assert peak < 0.6 * trajectories, (peak, trajectories)


# ---------------------------------------------------------------------------------------
# the lane workspace's slots: laid by a declaration, never numbered by hand

import ast  # noqa: E402
import itertools  # noqa: E402
import re  # noqa: E402

SLOT = re.compile(r"^(S_|M_|N_SLOTS$|N_METRIC_SLOTS$)")


def hand_numbered_slots(tree: ast.Module) -> list[str]:
    """Module-level slot constants not read from a layout (``LAYOUT["name"]``, or its
    ``.size`` for a count)."""
    found = []
    for node in tree.body:
        if isinstance(node, ast.Assign):
            targets, value = node.targets, node.value
        elif isinstance(node, ast.AnnAssign) and node.value is not None:
            targets, value = [node.target], node.value
        else:
            continue
        for target in targets:
            names = target.elts if isinstance(target, ast.Tuple) else [target]
            for name in names:
                if not (isinstance(name, ast.Name) and SLOT.match(name.id)):
                    continue
                declared = isinstance(target, ast.Name) and (
                    (
                        isinstance(value, ast.Subscript)
                        and isinstance(value.value, ast.Name)
                        and isinstance(value.slice, ast.Constant)
                        and isinstance(value.slice.value, str)
                    )
                    or (isinstance(value, ast.Attribute) and value.attr == "size")
                )
                if not declared:
                    found.append(f"{name.id} = {ast.unparse(value)}")
    return found


def test_no_lane_slot_is_numbered_by_hand() -> None:
    assert hand_numbered_slots(ast.parse(Path(lanes.__file__).read_text())) == []


def test_the_slot_check_finds_hand_numbered_slots() -> None:
    src = (
        "S_P = 0\nS_X = S_CP + NCP\nS_A, S_B = range(2)\nM_T = S_X\nN_SLOTS = S_WS + 4\n"
        "S_OK = SLOTS['ok']\nN_METRIC_SLOTS = METRIC_SLOTS.size\nNX = 27\n"
    )
    assert hand_numbered_slots(ast.parse(src)) == [
        "S_P = 0",
        "S_X = S_CP + NCP",
        "S_A = range(2)",
        "S_B = range(2)",
        "M_T = S_X",
        "N_SLOTS = S_WS + 4",
    ]


def test_the_slots_are_those_the_lanes_were_built_on() -> None:
    """The computed addresses equal the hand-numbered ones they replace (each slot a
    field of the declaration, in the order the hand-numbered list had them)."""
    by_hand = {
        "S_P": 0, "S_FR": 4, "S_LIM": 19, "S_CP": 22, "S_X": 70, "S_K": 97, "S_REF": 205,
        "S_DIST": 232, "S_U": 247, "S_FRIC": 250, "S_OK": 253, "S_XN": 254, "S_QDD": 281,
        "S_MINV": 286, "S_PX": 311, "S_V": 314, "S_Y": 349, "S_KD": 376, "S_RS": 403,
        "S_DS": 412, "S_EVD": 417, "S_LIVE": 432, "S_HIT": 433, "S_ACC": 434, "S_FAIL": 435,
        "S_UA": 436, "S_TAU": 439, "S_SC": 444, "S_MY": 448, "S_WIND": 458, "S_WS": 470,
        # the drive trains' slots, added after the hand-numbered ones
        "S_INERTIA": 474, "S_SEEN": 477, "S_PFAIL": 478, "N_SLOTS": 479,
    }  # fmt: skip
    # those were numbered for a state of 27 (NX); a plant's own states (model/plants.py)
    # made it longer since: every address moves by that growth times the state-sized
    # fields before it (x, the four k, xn, y, kd)
    grown = lanes.NX - 27
    assert grown == lanes.NP_MAX
    blocks = {"S_P": 0, "S_FR": 0, "S_LIM": 0, "S_CP": 0, "S_X": 0, "S_K": 1}
    order = list(by_hand)
    for name in order[order.index("S_REF") :]:
        blocks[name] = 5
    for name in order[order.index("S_QDD") :]:
        blocks[name] = 6
    for name in order[order.index("S_KD") :]:
        blocks[name] = 7
    for name in order[order.index("S_RS") :]:
        blocks[name] = 8
    expected = {k: v + grown * blocks[k] for k, v in by_hand.items()}
    assert {k: getattr(lanes, k) for k in by_hand} == expected
    assert lanes.SLOTS.size == lanes.N_SLOTS
    # every slot of the table, in address order, with no gap or overlap
    table = lanes.SLOTS.table()
    for (_, a, shape, _), (_, b, _, _) in itertools.pairwise(table):
        assert b == a + math.prod(shape)


# ---------------------------------------------------------------------------------------
# the per-step kernels give the bits they gave in their earlier form

_L, _NX = lanes.LANES, lanes.NX
S_K, S_X, S_XN, S_ACC = lanes.S_K, lanes.S_X, lanes.S_XN, lanes.S_ACC
S_OK, S_LIVE, S_FAIL = lanes.S_OK, lanes.S_LIVE, lanes.S_FAIL


@numba.njit(error_model="numpy")
def _update_advance_as_before(w: np.ndarray, h6: float, theta2_max: float) -> None:
    """_update and _advance as they were written first: the new state, then the finite
    sum and the selects, each in loops of their own."""
    for i in range(_NX):
        for lane in range(_L):
            k0 = w[(S_K + i) * _L + lane]
            k1 = w[(S_K + _NX + i) * _L + lane]
            k2 = w[(S_K + 2 * _NX + i) * _L + lane]
            k3 = w[(S_K + 3 * _NX + i) * _L + lane]
            x = w[(S_X + i) * _L + lane]
            w[(S_XN + i) * _L + lane] = x + h6 * (k0 + 2.0 * k1 + 2.0 * k2 + k3)
    for lane in range(_L):
        w[S_ACC * _L + lane] = 0.0
    for i in range(_NX):
        for lane in range(_L):
            v = w[(S_XN + i) * _L + lane]
            w[S_ACC * _L + lane] += v - v
    for lane in range(_L):
        finite = w[S_ACC * _L + lane] == 0.0
        ok = (w[S_OK * _L + lane] != 0.0) & (w[(S_XN + 2) * _L + lane] > 0.0)
        ok = ok & (abs(w[(S_XN + 4) * _L + lane]) < theta2_max) & finite
        live = w[S_LIVE * _L + lane] != 0.0
        w[S_FAIL * _L + lane] = 1.0 if live & (not ok) else 0.0
        w[S_ACC * _L + lane] = 1.0 if live & ok else 0.0
    for i in range(_NX):
        for lane in range(_L):
            if w[S_ACC * _L + lane] != 0.0:
                w[(S_X + i) * _L + lane] = w[(S_XN + i) * _L + lane]


@numba.njit
def _update_advance(w: np.ndarray, h6: float, theta2_max: float) -> None:
    lanes._update(w, _L, h6)
    lanes._advance(w, _L, theta2_max)


def test_the_step_update_and_checks_give_the_bits_they_gave_before() -> None:
    """Random workspaces with lanes that fail every check (non-finite, singular, rope,
    swing), dead lanes and live ones: the same workspace to the bit."""
    rng = np.random.default_rng(5)
    for trial in range(40):
        w = rng.standard_normal(lanes.N_SLOTS * _L)
        slot = lambda s: slice(s * _L, (s + 1) * _L)  # noqa: E731
        w[slot(S_LIVE)] = rng.integers(0, 2, _L)
        w[slot(S_OK)] = rng.integers(0, 2, _L)
        w[slot(S_XN + 2)] = rng.uniform(-0.2, 1.0, _L)
        bad = rng.integers(0, _L, 3)
        w[(S_K + rng.integers(0, 4 * _NX)) * _L + bad[0]] = math.nan
        w[(S_K + rng.integers(0, 4 * _NX)) * _L + bad[1]] = math.inf
        w[(S_X + rng.integers(0, _NX)) * _L + bad[2]] = -math.inf
        a, b = w.copy(), w.copy()
        _update_advance_as_before(a, 1e-3 / 6.0, 1.2 + 0.01 * trial)
        _update_advance(b, 1e-3 / 6.0, 1.2 + 0.01 * trial)
        np.testing.assert_array_equal(a.view(np.int64), b.view(np.int64))
