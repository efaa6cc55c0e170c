"""Every trajectory's derived columns: the payload's world position and the rope tension,
after the other columns (whose order stays), in the result, the files and the stream."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from jibsway.cli import main
from jibsway.controllers import NoController
from jibsway.engine import CraneSystem, SimulationOptions, simulate
from jibsway.engine.derived import DERIVED_NAMES, Derived
from jibsway.engine.events import Limits
from jibsway.model import kernels
from jibsway.model.devices import INPUT_NAMES, STATE_NAMES
from jibsway.model.friction import Friction
from jibsway.model.reference import AxisReference, Reference
from jibsway.model.state import CraneState
from jibsway.trajectory import TrajectoryWriter, columns_of, describe_column, read_table
from jibsway.view.data import payload_positions


def fd_tension(result, m: float, g: float) -> tuple[np.ndarray, slice]:
    """``m e_up . (a_p - g)`` from central second differences of the payload's position
    columns, with ``e_up`` the unit vector from the payload to the trolley: the tension a
    point mass on a massless rope needs, computed from the trajectory alone."""
    cols = result.columns()
    tab = result.table()
    p = tab[:, [cols.index(n) for n in ("payload_x", "payload_y", "payload_z")]]
    dt = result.t[1] - result.t[0]
    acc = (p[2:] - 2.0 * p[1:-1] + p[:-2]) / dt**2
    alpha, x = result.x[1:-1, 0], result.x[1:-1, 1]
    trolley = np.column_stack([x * np.cos(alpha), x * np.sin(alpha), np.zeros_like(x)])
    up = trolley - p[1:-1]
    up /= np.linalg.norm(up, axis=1)[:, None]
    gravity = np.array([0.0, 0.0, -g])
    return m * np.einsum("ij,ij->i", up, acc - gravity), slice(1, -1)


def test_the_new_columns_follow_the_old_ones_in_their_order():
    result = simulate(CraneSystem(), SimulationOptions(duration=0.05))
    old = ["t", *STATE_NAMES, *INPUT_NAMES, *result.signal_names]
    assert result.columns() == [*old, *DERIVED_NAMES]
    assert columns_of(CraneSystem()) == result.columns()
    tab = result.table()
    assert tab.shape == (result.t.size, len(old) + 4)
    assert np.array_equal(tab[:, 1:11], result.x)  # the state columns are the states, bitwise
    for name, unit in zip(DERIVED_NAMES, ("m", "m", "m", "N"), strict=True):
        assert describe_column(name)[0] == unit


def test_payload_columns_are_the_kinematics_kernels_position():
    initial = CraneState(alpha=0.7, x=0.9, l=0.8, theta1=0.3, theta2=-0.4, theta1_dot=1.0)
    system = CraneSystem(controller=NoController(), initial=initial)
    result = simulate(system, SimulationOptions(duration=0.5))
    got = np.column_stack([result.column(n) for n in DERIVED_NAMES[:3]])
    out = np.empty(3)
    for i in range(0, result.t.size, 25):
        kernels.payload_position(result.x[i, :5].copy(), out)
        np.testing.assert_allclose(got[i], out, rtol=0, atol=1e-14)
    np.testing.assert_allclose(got, payload_positions(result.x[:, :5]), rtol=0, atol=1e-14)
    assert got[0, 2] < 0  # hangs below the jib: the view's frame


def test_a_crane_at_rest_holds_its_payload_with_m_g():
    """The PD controller holding the start: once settled, the rope carries the weight."""
    s = CraneState()
    hold = Reference(AxisReference(s.alpha), AxisReference(s.x), AxisReference(s.l))
    system = CraneSystem(reference=hold)
    result = simulate(system, SimulationOptions(duration=3.0))
    assert result.ok
    m, g = system.plant.m, system.plant.g
    np.testing.assert_allclose(result.column("rope_tension")[-500:], m * g, rtol=1e-6)


@pytest.mark.parametrize("friction", [True, False])
def test_rope_tension_is_m_times_g_plus_the_acceleration_along_the_rope(friction):
    """The paper's task (PD, 5 s moves, with or without friction): the tension column
    against ``m e_up . (a_p - g)`` by finite differences of the payload position, to
    1e-5 of m g (measured: 1.1e-6 N with friction, 1.3e-7 N without); the quasi-static
    ``m g cos(theta1) cos(theta2)`` misses it by far more."""
    system = CraneSystem(friction=Friction(enabled=friction))
    result = simulate(system, SimulationOptions(duration=8.0))
    assert result.ok
    m, g = system.plant.m, system.plant.g
    fd, inner = fd_tension(result, m, g)
    tension = result.column("rope_tension")[inner]
    assert np.ptp(tension) > 0.02 * m * g  # the moves load the rope: not a test at rest
    assert np.abs(tension - fd).max() < 1e-5 * m * g
    quasi = m * g * np.cos(result.x[inner, 3]) * np.cos(result.x[inner, 4])
    assert np.abs(quasi - fd).max() > 100 * np.abs(tension - fd).max()


def test_rope_tension_through_a_free_fall_onto_the_rope_buffer():
    """No hoist force: zero tension in free fall, then the rope's end buffer (at l_max)
    catches the payload and the tension is the buffer's push, as the payload's
    acceleration says."""
    initial = CraneState(l=1.8, l_dot=0.5, theta1=0.05)
    hold = Reference(AxisReference(initial.alpha), AxisReference(initial.x), AxisReference(1.8))
    system = CraneSystem(
        controller=NoController(),
        initial=initial,
        reference=hold,
        friction=Friction(enabled=False),
        limits=Limits(actions=("warn", "buffer", "warn", "stop", "stop")),
    )
    result = simulate(system, SimulationOptions(duration=0.6, dt=1e-4))
    assert result.ok, result.message
    m, g = system.plant.m, system.plant.g
    fd, inner = fd_tension(result, m, g)
    tension = result.column("rope_tension")[inner]
    falling = result.x[inner, 2] < 2.0
    assert falling[0] and not falling.all()
    assert np.abs(tension[falling]).max() == 0.0  # slack: the drive pushes nothing
    assert tension.max() > 3 * m * g  # the catch
    # the damper's push jumps to c l_dot at each touch: the differences straddling a touch
    # (the sample on each side) see a step, not an acceleration; elsewhere they agree
    touch = np.flatnonzero(np.diff(falling.astype(int)) != 0)
    assert touch.size >= 3  # caught, bounced off, caught again
    near = np.zeros(falling.size, dtype=bool)
    for i in touch:
        near[max(i - 1, 0) : i + 2] = True
    assert np.abs(tension - fd)[~near].max() < 1e-3 * tension.max()


def test_files_and_the_stream_have_the_columns(tmp_path: Path):
    scen = tmp_path / "s.toml"
    scen.write_text("duration = 0.3\n")
    for fmt in ("csv", "parquet", "mat"):
        out = tmp_path / fmt
        assert main(["simulate", str(scen), "--out", str(out), "--format", fmt, "-q"]) == 0
        header, table = read_table(out / f"trajectory.{fmt}")
        assert header[-4:] == list(DERIVED_NAMES)
        if fmt == "csv":
            first = table
        else:
            np.testing.assert_array_equal(table, first)
    system = CraneSystem()
    options = SimulationOptions(duration=0.3)
    whole = simulate(system, options)
    assert header == whole.columns()
    np.testing.assert_array_equal(first, whole.table())
    path = tmp_path / "streamed.csv"
    writer = TrajectoryWriter(
        path, "csv", columns_of(system), options.dt, derive=Derived.of(system)
    )
    simulate(system, options, sink=writer)
    streamed_header, streamed = read_table(path)
    assert streamed_header == whole.columns()
    np.testing.assert_array_equal(streamed, whole.table())


def test_the_slack_rope_check_sees_the_rope_buffers_pull():
    """A payload resting on the rope's end buffer while a 2 N disturbance pushes it down the
    rope and the hoist gives nothing: the rope pulls (the buffer holds it), so the
    slack-rope check must not fire, though the hoist side alone, -(0 + 2 N), would push."""
    from jibsway.model.disturbance import Disturbance, DisturbancePart

    # resting 3 mm into the buffer at l_max = 2 m: about its static compression under
    # m g + 2 N at the default 3.9 kN/m (the buffer is engaged from the first step)
    initial = CraneState(l=2.003, theta1=0.0)
    hold = Reference(AxisReference(initial.alpha), AxisReference(initial.x), AxisReference(2.0))
    system = CraneSystem(
        controller=NoController(),
        initial=initial,
        reference=hold,
        friction=Friction(enabled=False),
        disturbance=Disturbance((DisturbancePart("l", "constant", value=2.0),)),
        limits=Limits(actions=("stop", "buffer", "warn", "stop", "stop")),
    )
    result = simulate(system, SimulationOptions(duration=0.5, dt=1e-4))
    assert result.ok, result.message
    assert not [e for e in result.events if e.name == "slack_rope"], result.events
    m, g = system.plant.m, system.plant.g
    tension = result.column("rope_tension")
    assert tension[-1000:] == pytest.approx(m * g + 0.0, rel=0.05)


# a geared hoist drum: 10:1 on a 2 cm drum (k = 500 rad/m), 0.5 kg reflected, 90 % efficient
GEARED = {"rotor_inertia": 2e-6, "gear_ratio": 10.0, "radius": 0.02, "efficiency": 0.9}


def geared_hoist(system: CraneSystem, **drive: float) -> CraneSystem:
    """``system`` with a drive train on the hoist (force mode unless ``drive`` says)."""
    from dataclasses import replace

    from jibsway.model.devices import Actuator
    from jibsway.model.drives import Drive

    kw = {**GEARED, **drive}
    return replace(system, actuator=Actuator(drives=(None, None, Drive("l", **kw))))  # type: ignore[arg-type]


def test_a_geared_hoists_tension_follows_the_payloads_acceleration():
    """The paper's task (PD, 5 s moves) through a geared, lossy, force-mode hoist drive:
    the column is the rope's pull, not the drive's force.  While the hoist moves
    (|l_dot| > 1 mm/s) it matches the finite differences to 1e-5 of m g (measured
    1.0e-6 N).  Near zero hoist speed the gear's direction flips from step to step (the
    loss law's discontinuity, a chatter of the explicit step), and single samples differ
    by up to 0.25 N; over 50 samples (50 ms) the chatter averages out to 1e-3 of m g
    (measured 5.0e-3 N).  The drive's force after its losses, ``-Fl`` alone, is off by
    2.9 N."""
    system = geared_hoist(CraneSystem())
    result = simulate(system, SimulationOptions(duration=8.0))
    assert result.ok, result.message
    m, g = system.plant.m, system.plant.g
    fd, inner = fd_tension(result, m, g)
    tension = result.column("rope_tension")[inner]
    assert np.isfinite(tension).all()
    assert np.ptp(tension) > 0.02 * m * g  # the moves load the rope: not a test at rest
    moving = np.abs(result.x[inner, 7]) > 1e-3
    assert moving.mean() > 0.5
    assert np.abs(tension - fd)[moving].max() < 1e-5 * m * g
    window = np.ones(50) / 50
    smooth = np.convolve(tension, window, "valid") - np.convolve(fd, window, "valid")
    assert np.abs(smooth).max() < 1e-3 * m * g
    assert np.abs(-result.u[inner, 2] - fd).max() > 0.1 * m * g  # the drive's own force is not it


def test_a_geared_hoist_at_rest_holds_its_payload_with_m_g():
    """The PD controller holding the start through the lossy gear: the hoist creeps at
    0.3 mm/s and the gear's direction flips within every step, yet the rope carries the
    payload's weight, m g within 1e-5 of it (measured 3.9e-5 N).  The tension at each
    sample's own state (the first RK4 stage) is 0.71 N below it there: what the column
    must not be."""
    s = CraneState()
    hold = Reference(AxisReference(s.alpha), AxisReference(s.x), AxisReference(s.l))
    system = geared_hoist(CraneSystem(reference=hold))
    result = simulate(system, SimulationOptions(duration=3.0))
    assert result.ok, result.message
    m, g = system.plant.m, system.plant.g
    rest = result.t >= 2.0
    assert np.abs(result.x[rest, 7]).max() < 1e-3
    np.testing.assert_allclose(result.column("rope_tension")[rest], m * g, rtol=1e-5, atol=0)


def test_a_geared_hoists_tension_leaves_out_the_wind_on_the_payload():
    """A 1 N wind across the jib on the payload, and the geared hoist: the wind's part
    along the rope acts on the payload itself, not through the rope, so the column is
    ``m e_up . (a_p - g) - F_w . e_up`` (the payload's Newton equation), which the finite
    differences give to 1e-5 of m g while the hoist moves (measured 1.2e-6 N, as without
    wind; the wind's part along the rope, up to 0.20 N here, would be in the tension if
    the drum's pull were read from the generalized force on ``l``, which carries it)."""
    from jibsway.model.wind import Wind

    wind = Wind(enabled=True, mean=1.0)
    system = geared_hoist(CraneSystem(wind=wind))
    result = simulate(system, SimulationOptions(duration=8.0))
    assert result.ok, result.message
    m, g = system.plant.m, system.plant.g
    fd, inner = fd_tension(result, m, g)
    p = np.column_stack([result.column(n) for n in DERIVED_NAMES[:3]])[inner]
    alpha, x = result.x[inner, 0], result.x[inner, 1]
    up = np.column_stack([x * np.cos(alpha), x * np.sin(alpha), np.zeros_like(x)]) - p
    up /= np.linalg.norm(up, axis=1)[:, None]
    along = up @ (wind.mean * wind.unit())
    assert np.abs(along).max() > 0.01 * m * g  # the wind has a part along the rope
    tension = result.column("rope_tension")[inner]
    moving = np.abs(result.x[inner, 7]) > 1e-3
    assert moving.mean() > 0.5
    assert np.abs(tension - (fd - along))[moving].max() < 1e-5 * m * g


class _Lower:
    """Hoist speed set-points: lower at 0.2 m/s for 1 s, then stop."""

    def reset(self, run: object) -> None:
        pass

    def step(self, t: float, y: np.ndarray, ref: np.ndarray) -> list[float]:
        return [0.0, 0.0, 0.2 if t < 1.0 else 0.0]


def _speed_hoist_run(brake: float):
    """A speed-mode hoist (the drives test's, 2.5 kg reflected, 90 % efficient) lowering
    the payload and stopping, with a brake of holding torque ``brake`` [N m] (0: none)."""
    from jibsway.controllers.python import PythonController

    system = geared_hoist(
        CraneSystem(controller=PythonController.wrap(_Lower()), initial=CraneState(l=0.5)),
        mode="speed",
        rotor_inertia=1e-5,
        kp=6e-4,
        ki=3e-3,
        torque_max=0.05,
        ramp=0.5,
        brake_torque=brake,
        brake_speed=1.0 if brake > 0.0 else 0.0,
        brake_stiffness=1.0,
        brake_damping=5e-3,
    )
    return system, simulate(system, SimulationOptions(duration=4.0, dt=1e-3))


@pytest.mark.parametrize(
    ("brake", "fd_tol", "rest_tol"),
    [
        # measured: 0.071 N, at the brake's closing, where the payload rings on the brake's
        # stiff spring (267 rad/s: the finite differences' own error); at rest 1.8e-15 N
        (0.1, 1e-2, 1e-12),
        # measured: 2.7e-3 N, in the first steps of the speed loop; at rest 6.4e-5 N (the
        # speed loop still settling)
        (0.0, 1e-3, 2e-5),
    ],
)
def test_a_speed_mode_hoists_tension_with_and_without_its_brake(brake, fd_tol, rest_tol):
    """The speed loop's torque is held over each step, so the tension jumps at samples;
    the column against the finite differences (to ``fd_tol`` of m g) over the whole run,
    and at rest (the last second) m g to ``rest_tol`` of it, on the closed brake (the
    inverter gives no torque then) or on the speed loop's torque."""
    system, result = _speed_hoist_run(brake)
    assert result.ok, result.message
    m, g = system.plant.m, system.plant.g
    fd, inner = fd_tension(result, m, g)
    tension = result.column("rope_tension")
    assert np.ptp(tension) > 0.2 * m * g  # lowering and stopping load the rope
    assert np.abs(tension[inner] - fd).max() < fd_tol * m * g
    rest = result.t >= 3.0
    assert np.abs(result.x[rest, 7]).max() < 1e-4
    assert (result.u[rest, 2] == 0.0).all() == (brake > 0.0)  # braked: no inverter torque
    np.testing.assert_allclose(tension[rest], m * g, rtol=rest_tol, atol=0)


def test_a_geared_hoists_tension_is_the_same_streamed_and_in_files(tmp_path: Path, monkeypatch):
    """The column is logged by the engine, so a streamed run's file (chunks of 70 steps,
    the carried step mean crossing every chunk's boundary) holds the run's own numbers,
    bit for bit; a result put together without the logged force has NaN there."""
    from dataclasses import replace

    from jibsway.engine import stream

    system = geared_hoist(CraneSystem())
    options = SimulationOptions(duration=0.5)
    whole = simulate(system, options)
    assert np.isfinite(whole.column("rope_tension")).all()
    monkeypatch.setattr(stream, "STREAM_CHUNK", 70)
    path = tmp_path / "streamed.csv"
    cols = columns_of(system)
    on = system.actuator.enabled
    writer = TrajectoryWriter(
        path, "csv", cols, options.dt, commanded=on, derive=Derived.of(system)
    )
    last = simulate(system, options, sink=writer)
    header, streamed = read_table(path)
    assert header == whole.columns()
    np.testing.assert_array_equal(streamed, whole.table())
    assert last.column("rope_tension")[-1] == whole.column("rope_tension")[-1]
    bare = replace(whole, hoist=None)
    assert np.isnan(bare.column("rope_tension")).all()


def test_a_geared_hoists_tension_from_a_numba_controller_is_the_host_paths(tmp_path: Path):
    """A ``kind = "numba"`` controller runs a copy of the engine's loop
    (:mod:`jibsway.engine.userloop`): it logs the hoist's force as the loop does, so its
    tension column is the host path's of the same law, bit for bit, and the rope's."""
    from numba_law import LAW, NO_FAILURE

    import jibsway

    gains = [8.0, 4.0, 20.0, 6.0, 30.0, 8.0, 0.01, *NO_FAILURE]
    (tmp_path / "law.py").write_text(LAW)
    scenario = tmp_path / "n.toml"
    scenario.write_text(
        'duration = 2.0\nmode = "sampled"\ncontrol_dt = 0.01\n'
        '[drives.l]\nmode = "force"\nrotor_inertia = 2e-6\ngear_ratio = 10.0\n'
        "radius = 0.02\nefficiency = 0.9\n"
        f'[controller]\nkind = "numba"\nentry = "law:compiled"\nparams = {gains}\n'
        "state = [0.5]\n"
    )
    sc = jibsway.load(scenario)
    assert sc.system.actuator.drives[2] is not None
    compiled = jibsway.simulate(sc)
    assert compiled.ok, compiled.message
    namespace: dict[str, object] = {}
    exec(LAW, namespace)
    hosted = jibsway.simulate(sc, controller=namespace["Hosted"](gains, [0.5]))  # type: ignore[operator]
    tension = compiled.column("rope_tension")
    assert np.isfinite(tension).all()
    np.testing.assert_array_equal(tension, hosted.column("rope_tension"))
    m, g = sc.system.plant.m, sc.system.plant.g
    fd, inner = fd_tension(compiled, m, g)
    moving = np.abs(compiled.x[inner, 7]) > 1e-3
    assert moving.any()
    assert np.abs(tension[inner] - fd)[moving].max() < 1e-3 * m * g
