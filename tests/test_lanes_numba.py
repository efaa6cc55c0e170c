"""A user's ``kind = "numba"`` function in the lanes (engine/lanes.py ``_user_entry``)
against its own single-run loop (engine/userloop.py): 1e-9 relative on every metric and
the final states; a block in which the function raises for one run gives that run
``controller_failed`` and the others their single-path numbers.

The law is tests/numba_law.py's, the suite's one user module, so that its compiled loops
are shared with test_python_controller.py and test_user_code_failures.py.

In the exact build the lanes repeat the function's own loop to the bit; that build is a
process of its own (tests/lanes_exact.py says why), not run by the suite:

    JIBSWAY_LANES_EXACT=1 python tests/test_lanes_numba.py
"""

from __future__ import annotations

import math
import tempfile
import textwrap
from pathlib import Path

import numpy as np
import pytest
from numba_law import LAW, NO_FAILURE

from jibsway.analysis.metrics import table2_row
from jibsway.engine import Status, batch, lanes, simulate
from jibsway.engine.contract import make_model
from jibsway.engine.plan import covered_by_lanes, route, route_batch
from jibsway.scenario import load

# numba_law.LAW: PD on each axis and an integral of the trolley error kept in s[0]
GAINS = [8.0, 4.0, 20.0, 6.0, 30.0, 8.0, 0.01]
REL = 1e-9  # the lanes' bound against the single path; measured here: at most 2.2e-14
ABS = 1e-12  # for a value that is 0 on one path: metrics in SI units, states in m and rad

# fig2's task (scenarios/paper/fig2.toml: 15 s at 1 ms, friction) with the numba law
FIG2 = """
duration = {duration}
dt = 0.001
[friction]
enabled = true
[controller]
kind = "numba"
entry = "law:compiled"
params = {params}
state = [0.5]
"""
# a second group: sampled every 10 ms, sensor noise, delay and quantization, saturation
# and rate limits (the lanes' generic path per lane, as for the compiled kinds)
DEVICES = (
    "mode='sampled'",
    "control_dt=0.01",
    "seed=5",
    "actuator.T_max=3.0",
    "actuator.Fx_max=6.0",
    "actuator.T_rate=40.0",
    "actuator.Fx_rate=60.0",
    "sensor.delay=0.003",
    "sensor.noise.alpha=0.01",
    "sensor.noise.x=0.0005",
    "sensor.noise.theta1=0.02",
    "sensor.quantization.x=1e-5",
)


def _scenario(tmp: Path, name: str, params: list[float], duration: float = 15.0) -> Path:
    (tmp / "law.py").write_text(LAW)
    path = tmp / name
    path.write_text(textwrap.dedent(FIG2.format(duration=duration, params=params)))
    return path


def _draws(path: Path, count: int, seed: int, extra: tuple[str, ...] = ()) -> list:
    rng = np.random.default_rng(seed)
    return [
        load(
            path,
            [
                *extra,
                f"plant.m={rng.uniform(0.6, 1.6)}",
                f"friction.x.f1={rng.uniform(2.0, 6.0)}",
                f"initial.l={rng.uniform(0.4, 0.7)}",
                f"reference.x.target={rng.uniform(0.5, 1.0)}",
            ],
        )
        for _ in range(count)
    ]


def _close(a: float, b: float) -> bool:
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    return a == pytest.approx(b, rel=REL, abs=ABS)


def _lane_finals(systems: list, options: list) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """Each run's last state and input from :func:`lanes.run_group` (one group)."""
    plans = [route(s, o) for s, o in zip(systems, options, strict=True)]
    models = [make_model(s, p.options) for s, p in zip(systems, plans, strict=True)]
    finals: dict[int, tuple[np.ndarray, np.ndarray]] = {}

    def keep(run: int, last: int, x: np.ndarray, u: np.ndarray) -> None:
        finals[run] = (x[last].copy(), u[last].copy())

    opt = plans[0].options
    lanes.run_group(
        models,
        np.stack([s.limits.table() for s in systems]),
        opt.n_steps,
        opt.dt,
        opt.theta2_limit,
        finish=keep,
        user=systems[0].controller.fn,
    )
    return finals


def test_the_router_puts_a_numba_function_in_lanes_one_group_per_function(tmp_path):
    path = _scenario(tmp_path, "n.toml", [*GAINS, *NO_FAILURE], duration=1.0)
    scs = _draws(path, 3, 1)
    systems = [s.system for s in scs]
    options = [s.options for s in scs]
    models = [make_model(s, route(s, o).options) for s, o in zip(systems, options, strict=True)]
    assert all(covered_by_lanes(s, o, m) for s, o, m in zip(systems, options, models, strict=True))
    plan = route_batch(systems, options, models)
    fn = systems[0].controller.fn
    assert plan.lanes == ((0, 1, 2),) and plan.alone == () and plan.lane_users == (fn,)
    assert plan.lane_forms == (lanes.CTL_GENERIC,)
    assert all(p.path == "userloop" and p.options.mode == "sampled" for p in plan.plans)
    # another function: a group of its own (the entry is compiled per function)
    (tmp_path / "law2.py").write_text(LAW)
    other = load(path, ["controller.entry='law2:compiled'"])
    assert other.system.controller.fn is not fn
    mixed = route_batch(
        [*systems, other.system],
        [*options, other.options],
        [*models, make_model(other.system, route(other.system, other.options).options)],
    )
    assert sorted(mixed.lanes) == [(0, 1, 2), (3,)]
    assert {mixed.lane_users[mixed.lanes.index((3,))]} == {other.system.controller.fn}
    never = route_batch(systems, options, models, policy="never")
    assert never.lanes == () and never.alone == (0, 1, 2)


def test_a_numba_function_in_lanes_agrees_with_its_own_loop(tmp_path):
    path = _scenario(tmp_path, "n.toml", [*GAINS, *NO_FAILURE])
    plain = _draws(path, 5, 2)  # one block, padded
    devices = _draws(path, 3, 3, DEVICES)
    for scs in (plain, devices):
        systems = [s.system for s in scs]
        options = [s.options for s in scs]
        out = batch.run_many(systems, options)
        alone = [simulate(s, o) for s, o in zip(systems, options, strict=True)]
        for o, r, sc in zip(out, alone, scs, strict=True):
            assert o.engine == "lanes" and r.status is Status.COMPLETED
            assert (o.status, o.events) == (r.status, tuple(e.name for e in r.events))
            assert o.t_end == pytest.approx(float(r.t[-1]), abs=1e-12)
            row = table2_row(r, sc.system.reference)
            assert list(o.metrics) == list(row)
            bad = {k: (o.metrics[k], v) for k, v in row.items() if not _close(o.metrics[k], v)}
            assert bad == {}
        finals = _lane_finals(systems, options)  # through the lane engine's trajectories
        for i, r in enumerate(alone):
            np.testing.assert_allclose(finals[i][0], r.x[-1], rtol=REL, atol=ABS)
            np.testing.assert_allclose(finals[i][1], r.u[-1], rtol=REL, atol=ABS)
        # the law ran: the trolley reached its varied target, not the default one
        targets = [float(s.system.reference.targets()[1]) for s in scs]
        assert np.allclose([r.x[-1, 1] for r in alone], targets, atol=0.05)
        assert np.ptp(targets) > 0.05


def test_a_block_where_one_run_raises_fails_that_run_only(tmp_path):
    """One full block that runs in lanes, then a block of two in which the function raises
    for the second run at t = 1 s: that block's runs run again on the single path, which
    gives the failing run its status and message, and the other its single-path numbers."""
    ok = _scenario(tmp_path, "ok.toml", [*GAINS, *NO_FAILURE], duration=3.0)
    fails = _scenario(tmp_path, "fails.toml", [*GAINS, 1.0, 1.0, 0.0, 0.0], duration=3.0)
    scs = [*_draws(ok, lanes.LANES + 1, 4), load(fails)]
    systems = [s.system for s in scs]
    options = [s.options for s in scs]
    assert systems[0].controller.fn is systems[-1].controller.fn  # one group, two blocks
    out = batch.run_many(systems, options, table2_row)
    alone = [simulate(s, o) for s, o in zip(systems, options, strict=True)]
    assert [o.engine for o in out] == ["lanes"] * lanes.LANES + ["single"] * 2
    failed, failed_alone = out[-1], alone[-1]
    assert failed.status is Status.CONTROLLER_FAILED
    assert failed.message == failed_alone.message
    assert "failed: ValueError: gain schedule ran out" in failed.message
    assert failed.t_end == pytest.approx(1.0) and failed_alone.t[-1] == pytest.approx(1.0)
    for o, r, sc in zip(out[:-1], alone[:-1], scs[:-1], strict=True):
        assert o.status is Status.COMPLETED and r.status is Status.COMPLETED
        row = table2_row(r, sc.system.reference)
        if o.engine == "single":  # the block-mate of the failing run: the single path's bits
            np.testing.assert_array_equal(list(o.metrics.values()), list(row.values()))
        else:
            assert all(_close(o.metrics[k], v) for k, v in row.items())


def check_exact_numba_lanes_are_its_own_loop_to_the_bit(tmp: Path) -> None:
    """In the exact build: every metric, status and final state of the lane runs (both
    groups of the agreement test) equal the function's own loop's, bit for bit."""
    assert lanes.EXACT, "set JIBSWAY_LANES_EXACT=1"
    path = _scenario(tmp, "n.toml", [*GAINS, *NO_FAILURE])
    for scs in (_draws(path, 5, 2), _draws(path, 3, 3, DEVICES)):
        systems = [s.system for s in scs]
        options = [s.options for s in scs]
        out = batch.run_many(systems, options)
        # alone, with the compiled metrics kernel, which the lanes' in-loop metrics equal
        own = batch.run_many(systems, options, policy="never")
        alone = [simulate(s, o) for s, o in zip(systems, options, strict=True)]
        finals = _lane_finals(systems, options)
        for i, (o, b, r) in enumerate(zip(out, own, alone, strict=True)):
            assert o.engine == "lanes" and b.engine == "single" and o.status is r.status
            bits = [np.float64(v).tobytes() for v in b.metrics.values()]
            assert [np.float64(o.metrics[k]).tobytes() for k in b.metrics] == bits
            assert finals[i][0].tobytes() == r.x[-1].tobytes()
            assert finals[i][1].tobytes() == r.u[-1].tobytes()


if __name__ == "__main__":
    with tempfile.TemporaryDirectory() as folder:
        check_exact_numba_lanes_are_its_own_loop_to_the_bit(Path(folder))
    print("exact-numba ok", flush=True)
