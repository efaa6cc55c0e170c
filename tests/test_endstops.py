"""Hard end stops as buffers: a unilateral spring-damper past the trolley's and the rope's
limits, recorded as an event while the run goes on; energy, overshoot, the step bound,
bad values, and the lanes' routing."""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import pytest

from jibsway.cli import main
from jibsway.controllers import NoController
from jibsway.engine import CraneSystem, SimulationOptions, simulate
from jibsway.engine.contract import make_model
from jibsway.engine.events import Limits, rk4_step_bound
from jibsway.errors import InputError
from jibsway.model import kernels
from jibsway.model.disturbance import Disturbance, DisturbancePart
from jibsway.model.friction import Friction
from jibsway.model.params import PlantParams
from jibsway.model.reference import AxisReference, Reference
from jibsway.model.state import CraneState
from jibsway.scenario import load

BUFFERS = ("stop", "buffer", "buffer", "stop", "stop")
NO_FRICTION = Friction(enabled=False)


def hold(state: CraneState) -> Reference:
    return Reference(AxisReference(state.alpha), AxisReference(state.x), AxisReference(state.l))


def penetration(v: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """How far past its range ``v`` is (>= 0)."""
    return np.maximum(v - hi, 0.0) + np.maximum(lo - v, 0.0)


def _energy_drift(dt: float) -> float:
    """No drive, no friction: the payload falls onto the rope's end buffer and the trolley
    runs into its buffer.  The largest drift of mechanical energy + the work the buffers
    took (what their springs hold plus what their dampers burnt), relative to the energy
    traded; the work is integrated from the samples, independently of the kernel."""
    initial = CraneState(alpha=0.3, x=1.3, l=1.2, theta1=0.1, x_dot=0.6, l_dot=0.5)
    limits = Limits(actions=BUFFERS)
    system = CraneSystem(
        controller=NoController(),
        initial=initial,
        friction=NO_FRICTION,
        reference=hold(initial),
        limits=limits,
    )
    result = simulate(system, SimulationOptions(duration=1.5, dt=dt))
    assert result.ok, result.message
    fired = {e.name: e for e in result.events}
    assert fired["trolley_range"].action == "buffer" and fired["rope_length"].action == "buffer"
    assert fired["trolley_range"].value > limits.x_max and fired["rope_length"].value > limits.l_max
    plant = system.plant
    p = plant.to_array()
    mech = np.array([kernels.energy(x[:5].copy(), x[5:].copy(), p) for x in result.x])
    stored = np.zeros(result.t.size)
    power_out = np.zeros(result.t.size)  # power the coordinates lose to the buffers
    for coord, event, lo, hi in ((1, "trolley_range", limits.x_min, limits.x_max),
                                 (2, "rope_length", limits.l_min, limits.l_max)):  # fmt: skip
        k, c = limits.buffer(event, plant)
        v, vd = result.x[:, coord], result.x[:, 5 + coord]
        pen = penetration(v, lo, hi)
        pen_rate = np.where(v > hi, vd, np.where(v < lo, -vd, 0.0))
        push = np.where(pen > 0, np.maximum(k * pen + c * pen_rate, 0.0), 0.0)
        stored += 0.5 * k * pen**2
        power_out += push * pen_rate
    work = np.concatenate([[0.0], np.cumsum(0.5 * (power_out[1:] + power_out[:-1]) * dt)])
    dissipated = work - stored
    scale = np.ptp(mech)
    assert scale > 5.0  # joules traded: the test is not at rest
    assert stored.max() > 0.1 * scale  # the springs held energy while compressed
    assert dissipated[-1] > 0.5 * scale  # the dampers took out most of it
    assert np.diff(dissipated).min() > -1e-3 * scale  # and gave none back
    drift = float(np.abs(mech + work - mech[0]).max() / scale)
    # without the dampers' share the balance is off by far more than its tolerance
    assert np.abs(mech + stored - mech[0]).max() / scale > 50 * drift
    return drift


def test_a_free_crane_caught_by_both_buffers_keeps_its_energy_balance():
    """The balance holds to first order in dt: the damper's force jumps to c v at the first
    touch (a Kelvin-Voigt buffer), which the step and the samples' trapezoid resolve to
    O(dt).  Measured: 1.0e-2 at dt = 0.4 ms, 2.9e-3 at 0.1 ms."""
    coarse, fine = _energy_drift(4e-4), _energy_drift(1e-4)
    assert fine < 4e-3, fine
    assert fine < 0.5 * coarse, (coarse, fine)


def _overshoot(k: float, dt: float = 1e-4) -> tuple[float, float]:
    """Trolley overshoot past x_max [m] at impact speed 0.4 m/s on a buffer of stiffness
    ``k`` (damping from the masses), the payload held on its rope by a constant hoist
    force m g; and the impact speed the run had."""
    v = 0.4
    initial = CraneState(x=1.45, x_dot=v, theta1=0.0)
    plant = PlantParams()
    hold_load = Disturbance((DisturbancePart(dof="l", kind="constant", value=-plant.m * plant.g),))
    limits = Limits(actions=BUFFERS, trolley_stiffness=k)
    system = CraneSystem(
        controller=NoController(),
        initial=initial,
        friction=NO_FRICTION,
        disturbance=hold_load,
        reference=hold(initial),
        limits=limits,
    )
    result = simulate(system, SimulationOptions(duration=0.4, dt=dt))
    assert result.ok, result.message
    return float(result.x[:, 1].max() - limits.x_max), v


def _rigid_overshoot(k: float, c: float, mass: float, v: float) -> float:
    """Largest compression of a mass hitting a Kelvin-Voigt spring at speed v (closed form)."""
    w = math.sqrt(k / mass)
    z = c / (2.0 * math.sqrt(k * mass))
    s = math.sqrt(1.0 - z * z)
    return v / w * math.exp(-z / s * math.atan2(s, z))


def test_a_stiffer_buffer_keeps_the_overshoot_smaller():
    """Overshoot falls as 1/sqrt(k) (the buffer's damping ratio stays the same), and lies
    between the closed forms for the trolley alone and for trolley and payload."""
    plant = PlantParams()
    stiffness = (1e3, 1e4, 1e5)
    got = []
    for k in stiffness:
        over, v = _overshoot(k)
        got.append(over)
        _, c = Limits(actions=BUFFERS, trolley_stiffness=k).buffer("trolley_range", plant)
        light = _rigid_overshoot(k, c, plant.Mt, v)
        heavy = _rigid_overshoot(k, c, plant.Mt + plant.m, v)
        assert light * 0.99 < over < heavy * 1.01, (k, over, light, heavy)
    ratios = [a / b for a, b in itertools.pairwise(got)]
    assert all(2.5 < r < 3.8 for r in ratios), ratios  # sqrt(10) = 3.16
    assert got[-1] < 2e-3  # the default-like stiff buffer: a millimetre or so


def test_the_buffer_only_pushes():
    """Leaving the buffer faster than the spring relaxes, it lets go: no pull inwards."""
    from jibsway.model.endstops import buffer_force

    ev = Limits(actions=BUFFERS, trolley_stiffness=1e4, trolley_damping=500.0).table()
    row = 2
    assert buffer_force(1.5 + 1e-3, 0.0, ev, row) == pytest.approx(-10.0)  # k p, pushes in
    assert buffer_force(1.5 + 1e-3, -1.0, ev, row) == 0.0  # 10 - 500 < 0: let go, no pull
    assert buffer_force(1.5 + 1e-3, 0.1, ev, row) == pytest.approx(-60.0)
    assert buffer_force(0.05 - 1e-3, 0.0, ev, row) == pytest.approx(10.0)  # the other end
    assert buffer_force(0.05 - 1e-3, 1.0, ev, row) == 0.0
    assert buffer_force(1.0, 5.0, ev, row) == 0.0  # inside: nothing


def test_the_default_buffer_is_10_hz_on_the_mass_it_stops_and_rk4s_bound_is_exact():
    plant = PlantParams()
    k, c = Limits().buffer("trolley_range", plant)
    mass = plant.Mt + plant.m
    assert math.sqrt(k / mass) / (2 * math.pi) == pytest.approx(10.0)
    assert c / (2 * math.sqrt(k * mass)) == pytest.approx(0.3)
    kr, _ = Limits().buffer("rope_length", plant)
    assert math.sqrt(kr / plant.m) / (2 * math.pi) == pytest.approx(10.0)
    # undamped, classic RK4 is stable up to |lambda| dt = 2 sqrt(2) on the imaginary axis
    assert rk4_step_bound(100.0, 0.0, 1.0) == pytest.approx(2 * math.sqrt(2) / 10.0, rel=1e-3)
    # overdamped and stiff: the real root c/m bounds it at 2.785 / (c/m)
    assert rk4_step_bound(1.0, 1000.0, 1.0) == pytest.approx(2.7853 / 1000.0, rel=1e-3)


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "s.toml"
    path.write_text("duration = 0.2\n" + text)
    return path


@pytest.mark.parametrize(
    ("text", "key", "said"),
    [
        ('[events]\ntrolley_range = "buffer"\n[limits]\ntrolley_stiffness = -5.0\n',
         "limits.trolley_stiffness", "> 0"),
        ('[events]\nrope_length = "buffer"\n[limits]\nrope_damping = -1.0\n',
         "limits.rope_damping", ">= 0"),
        ('[events]\nswing = "buffer"\n', "events.swing", "one of"),
        ('dt = 0.05\n[events]\ntrolley_range = "buffer"\n', "limits.trolley_stiffness",
         "stable for dt <= 0.0392"),
        ('[events]\nrope_length = "buffer"\n[limits]\nrope_stiffness = 1e9\n',
         "limits.rope_stiffness", "cannot step"),
    ],
)  # fmt: skip
def test_bad_buffers_are_refused_in_one_line(tmp_path, capsys, text, key, said):
    path = write(tmp_path, text)
    with pytest.raises(InputError) as err:
        load(path)
    assert err.value.key == key and said in str(err.value)
    assert main(["simulate", str(path), "--out", str(tmp_path / "out"), "-q"]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and key in lines[0] and lines[0].startswith("jibsway: error:")
    assert not (tmp_path / "out").exists()


def test_the_resolved_scenario_records_the_buffers_it_used(tmp_path):
    sc = load(
        write(tmp_path, '[events]\ntrolley_range = "buffer"\n[limits]\nrope_stiffness = 5e3\n')
    )
    got = sc.resolved["limits"]
    k, c = sc.system.limits.buffer("trolley_range", sc.system.plant)
    assert got["trolley_stiffness"] == k and got["trolley_damping"] == c
    assert got["rope_stiffness"] == 5e3 and "rope_damping" not in got  # rope not buffered
    again = tmp_path / "again.toml"
    from jibsway.scenario import dumps

    again.write_text(dumps(sc.resolved))
    assert load(again).system.limits.table(sc.system.plant).tolist() == (
        sc.system.limits.table(sc.system.plant).tolist()
    )


def test_buffered_runs_go_to_the_lanes_and_a_batch_gives_the_same_numbers():
    from jibsway.engine import lanes
    from jibsway.engine.batch import run_many

    initial = CraneState(x=1.4, x_dot=0.5)
    system = CraneSystem(
        controller=NoController(),
        initial=initial,
        reference=hold(initial),
        limits=Limits(actions=BUFFERS),
    )
    options = SimulationOptions(duration=0.5)
    assert lanes.why_not(make_model(system, options), False) == ""
    single = simulate(system, options)
    (out,) = run_many([system], [options])
    assert out.engine == "lanes"
    assert out.status == single.status and out.events == tuple(e.name for e in single.events)
    assert "trolley_range" in out.events and out.t_end == single.t[-1]


def test_a_rescaled_crane_gets_the_buffer_its_masses_give(tmp_path):
    """Froude similarity: stiffness N/m scales as mu / lam and damping N s/m as
    mu / sqrt(lam), so the rescaled buffer is the similar image of the lab's: on the
    rescaled masses its frequency is 10 / sqrt(lam) Hz (as every frequency scales) and its
    damping ratio stays 0.3."""
    from jibsway.scenario import build
    from jibsway.scenario.similarity import rescale_scenario

    sc = load(write(tmp_path, '[events]\ntrolley_range = "buffer"\nrope_length = "buffer"\n'))
    lam, mu = 4.0, 8.0
    big = rescale_scenario(sc.resolved, lam, mu)
    got = big.data["limits"]
    for prefix, event in (("trolley", "trolley_range"), ("rope", "rope_length")):
        k, c = sc.system.limits.buffer(event, sc.system.plant)
        assert got[f"{prefix}_stiffness"] == pytest.approx(k * mu / lam, rel=1e-12)
        assert got[f"{prefix}_damping"] == pytest.approx(c * mu / math.sqrt(lam), rel=1e-12)
    rebuilt = build(big.data)
    plant = rebuilt.system.plant
    for event in ("trolley_range", "rope_length"):
        k, c = rebuilt.system.limits.buffer(event, plant)
        mass = plant.m if event == "rope_length" else plant.Mt + plant.m
        assert math.sqrt(k / mass) / (2 * math.pi) == pytest.approx(10.0 / math.sqrt(lam))
        assert c / (2 * math.sqrt(k * mass)) == pytest.approx(0.3)


def test_the_events_table_layout_keeps_its_addresses():
    """The rows and columns of the events table are declared by name
    (model/endstops.py EVENT_ROWS, EVENT_COLUMNS); their addresses are the ones the table
    had when it was numbered by hand, which the FMU's and the golden record's tables
    hold: rows slack_rope .. diverged 0 .. 4, columns action, low, high, stiffness,
    damping 0 .. 4."""
    from jibsway.engine import events
    from jibsway.model import endstops

    assert [endstops.EVENT_ROWS[e] for e in events.EVENTS] == [0, 1, 2, 3, 4]
    assert events.EVENTS == ("slack_rope", "rope_length", "trolley_range", "swing", "diverged")
    assert (endstops.ROW_ROPE, endstops.ROW_TROLLEY) == (1, 2)
    cols = ("action", "low", "high", "stiffness", "damping")
    assert cols == events.TABLE_COLUMNS
    assert [endstops.EVENT_COLUMNS[c] for c in cols] == [0, 1, 2, 3, 4]
    assert (endstops.COL_STIFFNESS, endstops.COL_DAMPING) == (3, 4)
    assert endstops.ACTION_BUFFER == 3.0 and events.ACTIONS == ("off", "warn", "stop", "buffer")
    # Limits.table writes each value where its names say
    limits = Limits(l_min=0.2, l_max=1.7, x_min=0.1, x_max=1.2, actions=BUFFERS)
    plant = PlantParams()
    table = limits.table(plant)
    assert table.shape == (5, 5)
    rope = table[endstops.ROW_ROPE]
    k, c = limits.buffer("rope_length", plant)
    assert rope.tolist() == [3.0, 0.2, 1.7, k, c]
    k, c = limits.buffer("trolley_range", plant)
    assert table[endstops.ROW_TROLLEY].tolist() == [3.0, 0.1, 1.2, k, c]
    assert table[events.EV_SWING].tolist() == [2.0, -math.inf, limits.swing_warn, 0.0, 0.0]
    assert table[events.EV_SLACK_ROPE].tolist() == [2.0, 0.0, math.inf, 0.0, 0.0]
    assert table[events.EV_DIVERGED].tolist() == [2.0, -math.inf, 100.0, 0.0, 0.0]
