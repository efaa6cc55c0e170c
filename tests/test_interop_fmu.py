"""``jibsway export-fmu``: the FMU through fmpy against ``jibsway simulate`` of a
replay of the same commands, fmpy's validation, the generated plant against the package's,
the FMU without jibsway or numba, its refusals, and bad input."""

from __future__ import annotations

import math
import re
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from jibsway.cli import main
from jibsway.engine import simulate
from jibsway.engine.derived import DERIVED_NAMES
from jibsway.model.devices import STATE_NAMES
from jibsway.scenario import load

pytest.importorskip("pythonfmu")
fmpy = pytest.importorskip("fmpy")

from interop_cases import (  # noqa: E402
    FORCE_WIND,
    ROW_DT,
    SATURATION,
    SCENARIO,
    TURBULENT_WIND,
    write_replay,
)

from jibsway.interop.plant import ARRAY_NAMES, PlantArrays, plant_derivative, workspace  # noqa: E402

PULSE = """
[[disturbance.parts]]
dof = "x"
kind = "pulse"
amplitude = 1.5
period = 0.5
width = 0.1
start = 0.2
"""


BUFFERS = """
[events]
trolley_range = "buffer"
rope_length = "buffer"
[limits]
x_max = 0.32
l_max = 0.501
"""


def export(tmp_path: Path, extra: str, duration: float, *sets: str) -> tuple[Path, Path]:
    write_replay(tmp_path, duration)
    scen = tmp_path / "s.toml"
    scen.write_text(SCENARIO.format(duration=duration, extra=extra))
    fmu = tmp_path / "crane.fmu"
    args = ["export-fmu", str(scen), "--out", str(fmu), "-q"]
    for s in sets:
        args += ["--set", s]
    assert main(args) == 0
    return scen, fmu


def run_fmu(fmu: Path, table: np.ndarray, stop: float, **kw) -> np.ndarray:
    """fmpy drives the FMU with the replay's rows, one communication step per row."""
    names = [("time", float), ("T", float), ("Fx", float), ("Fl", float)]
    signal = np.array([tuple(r) for r in table], dtype=names)
    res = fmpy.simulate_fmu(
        str(fmu),
        start_time=0.0,
        stop_time=stop,
        step_size=ROW_DT,
        output_interval=ROW_DT,
        input=signal,
        output=[*STATE_NAMES, *DERIVED_NAMES],
        **kw,
    )
    return res


@pytest.mark.parametrize(
    ("extra", "duration"),
    [(FORCE_WIND + PULSE, 3.0), (TURBULENT_WIND, 2.0), (SATURATION, 2.0), (BUFFERS, 2.0)],
    ids=["force-wind-and-pulses", "turbulent-wind", "saturation", "end-buffers"],
)
def test_fmu_through_fmpy_equals_simulate_of_a_replay(tmp_path, extra, duration):
    scen, fmu = export(tmp_path, extra, duration)
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(fmu)) == []
    sc = load(scen)
    ref = simulate(sc.system, sc.options)
    assert ref.ok
    res = run_fmu(fmu, sc.controller.table, duration)
    X = np.array([res[n] for n in STATE_NAMES]).T
    rows = np.round(res["time"] / sc.options.dt).astype(int)
    assert rows[-1] == ref.x.shape[0] - 1
    assert np.max(np.abs(X[-1] - ref.x[-1])) < 1e-6  # the bar set for the FMU
    # the same RK4 on the same grid: every communication point agrees to rounding
    assert np.max(np.abs(X - ref.x[rows])) < 1e-12
    assert np.max(np.abs(X[:, :3] - X[0, :3])) > 2e-3  # the commands moved the crane
    # the derived outputs: fmpy reads them after each step, before it sets the next input,
    # so the tension there feeds through the input of the step just taken
    D = np.array([res[n] for n in DERIVED_NAMES]).T
    held = ref.u[np.maximum(rows - 1, 0)]
    want = ref.derive(ref.t[rows], ref.x[rows], held)
    assert np.max(np.abs(D[1:] - want[1:])) < 1e-9
    assert np.ptp(D[:, 3]) > 0.5  # the hoist's commands load the rope
    if extra == BUFFERS:  # the trolley and the rope ran into their buffers on the way
        assert {e.name for e in ref.events} == {"trolley_range", "rope_length"}
        assert X[:, 1].max() > 0.32 and X[:, 2].max() > 0.501


def test_fmu_parameters_reach_the_plant_and_the_initial_state(tmp_path):
    scen, fmu = export(tmp_path, "", 1.0)
    sets = ["plant.m=0.8", "plant.g=9.81", "plant.J0=7.5", "initial.x=0.45", "initial.theta1=3.0",
            "initial.l=0.6", "initial.alpha_dot=2.0"]  # fmt: skip
    sc = load(scen, sets)
    ref = simulate(sc.system, sc.options)
    assert ref.ok
    # the FMU's initial state is SI (rad, rad/s); the scenario file's angles are degrees
    start = {"m": 0.8, "g": 9.81, "J0": 7.5, "initial.x": 0.45,
             "initial.theta1": math.radians(3.0), "initial.l": 0.6,
             "initial.alpha_dot": math.radians(2.0)}  # fmt: skip
    # stop at 0.975 s: fmpy shortens the last step to 0.025 s (steps of two sizes)
    res = run_fmu(fmu, sc.controller.table, 0.975, start_values=start)
    X = np.array([res[n] for n in STATE_NAMES]).T
    rows = np.round(res["time"] / sc.options.dt).astype(int)
    assert rows[-1] == 975 and rows[-2] == 950
    assert np.max(np.abs(X - ref.x[rows])) < 1e-12
    base = run_fmu(fmu, sc.controller.table, 0.975)
    assert base["x"][0] == 0.3 and res["x"][0] == 0.45  # the start is the parameter's
    assert abs(base["l"][-1] - res["l"][-1]) > 1e-3  # a lighter payload rises further


def test_a_tunable_parameter_applies_from_the_next_step(crane_fmu):
    """m changed at t = 0.2 s: the run goes on as a new one started there, with that m."""
    names = list(STATE_NAMES)
    a = Slave(crane_fmu)
    for k in range(4):
        assert a.step(k * 0.05, 0.05) == 0
    at = {f"initial.{n}": a.get(n) for n in names}
    a.set("m", 0.7)
    b = Slave(crane_fmu, {**at, "m": 0.7}, start_time=0.2)
    c = Slave(crane_fmu, at, start_time=0.2)  # m kept at 1 kg
    for k in range(4, 8):
        assert a.step(k * 0.05, 0.05) == 0 and b.step(k * 0.05, 0.05) == 0
        assert c.step(k * 0.05, 0.05) == 0
    assert [a.get(n) for n in names] == [b.get(n) for n in names]
    assert abs(a.get("l") - c.get("l")) > 1e-4  # the change mattered


def model_description_text(fmu: Path) -> str:
    with zipfile.ZipFile(fmu) as z:
        return z.read("modelDescription.xml").decode()


# SI units of every variable, and each unit in SI base units (kg, m, s, rad)
UNITS = {"T": "N.m", "Fx": "N", "Fl": "N", "m": "kg", "Mt": "kg", "J0": "kg.m2", "g": "m/s2",
         "dt": "s", "payload_x": "m", "payload_y": "m", "payload_z": "m",
         "rope_tension": "N"}  # fmt: skip
for _i, _n in enumerate(STATE_NAMES):
    UNITS[_n] = UNITS[f"initial.{_n}"] = ("rad", "m", "m", "rad", "rad")[_i % 5] + (
        "/s" if _i >= 5 else ""
    )
BASE = {"N.m": {"kg": 1, "m": 2, "s": -2}, "N": {"kg": 1, "m": 1, "s": -2}, "kg": {"kg": 1},
        "kg.m2": {"kg": 1, "m": 2}, "m/s2": {"m": 1, "s": -2}, "s": {"s": 1}, "rad": {"rad": 1},
        "m": {"m": 1}, "rad/s": {"rad": 1, "s": -1}, "m/s": {"m": 1, "s": -1}}  # fmt: skip


def test_the_fmu_declares_units_types_and_clean_start_values(crane_fmu):
    from fmpy import read_model_description
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(crane_fmu)) == []
    md = read_model_description(str(crane_fmu), validate=True)
    variables = {v.name: v for v in md.modelVariables}
    assert set(variables) == set(UNITS)
    for name, unit in UNITS.items():
        v = variables[name]
        assert v.unit == unit and v.declaredType is not None, name
        assert v.declaredType.unit == unit
    units = {u.name: u for u in md.unitDefinitions}
    for name, base in BASE.items():
        got = {k: getattr(units[name].baseUnit, k) for k in ("kg", "m", "s", "rad")}
        assert got == {k: base.get(k, 0) for k in got}, name
    deg = {d.name: d.factor for d in units["rad"].displayUnits}
    assert deg == {"deg": 180.0 / math.pi}
    assert variables["theta2"].declaredType.displayUnit == "deg"
    # the plant's parameters and the initial state are parameters, with the scenario's values
    for name in ("m", "Mt", "J0", "g"):
        assert (variables[name].causality, variables[name].variability) == ("parameter", "tunable")
    for name in ["dt", *(f"initial.{n}" for n in STATE_NAMES)]:
        assert (variables[name].causality, variables[name].variability) == ("parameter", "fixed")
    assert float(variables["initial.alpha"].start) == math.radians(15.0)  # the default 15 deg
    assert float(variables["initial.l"].start) == 0.5
    assert md.coSimulation.canHandleVariableCommunicationStepSize
    # every start value is the shortest decimal of its float: g = 9.8, not 9.800000000000001
    text = model_description_text(crane_fmu)
    starts = re.findall(r'start="([^"]*)"', text)
    assert len(starts) == 3 + 4 + 1 + 10
    assert all(repr(float(s)) == s for s in starts), starts
    assert re.search(r'name="g"[^>]*>\s*<Real start="9.8"', text)


def fmu_script_of(fmu: Path) -> str:
    with zipfile.ZipFile(fmu) as z:
        return z.read("resources/JibswayCrane.py").decode()


def test_the_fmus_plant_is_the_packages(tmp_path):
    scen, fmu = export(tmp_path, FORCE_WIND + PULSE, 2.0)
    text = fmu_script_of(fmu)
    assert "import jibsway" not in text and "from jibsway" not in text
    assert "numba" not in text
    ns: dict = {}
    exec(compile(text, "JibswayCrane.py", "exec"), ns)
    assert ns["ARRAYS"] == ARRAY_NAMES[1:-1]
    sc = load(scen)
    plant = PlantArrays.from_system(sc.system, 2.0, saturation=True)
    plant_py = ns["PlantArrays"](*plant)
    rng = np.random.default_rng(7)
    ws_py, ws_nb = ns["workspace"](), workspace()
    for _ in range(200):
        x = sc.system.initial.to_array() + rng.normal(0.0, 0.3, 10)
        u = rng.normal(0.0, 5.0, 3)
        t = float(rng.uniform(0.0, 2.0))
        left = bool(rng.integers(2))
        a, b = np.empty(10), np.empty(10)
        assert ns["plant_derivative"](t, x, u, plant_py, left, ws_py, a)
        assert plant_derivative(t, x, u, plant, left, ws_nb, b)
        np.testing.assert_allclose(a, b, rtol=1e-13, atol=1e-13)


def test_the_fmu_runs_without_jibsway_or_numba(tmp_path):
    _, fmu = export(tmp_path, FORCE_WIND, 0.5)
    code = f"""
import sys
sys.modules["jibsway"] = None  # any import of them fails
sys.modules["numba"] = None
import fmpy
res = fmpy.simulate_fmu({str(fmu)!r}, output=["l"])  # the default experiment: 0.5 s
print(repr(float(res["l"][-1])))
"""
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd="/"
    )
    assert out.returncode == 0, out.stderr
    # no hoist force: the payload falls, l = 0.5 + g t^2 / 2 less the hoist's friction
    assert 1.2 < float(out.stdout.strip()) < 0.5 + 9.8 * 0.5**2 / 2


def logging_run(fmu: Path, **kw) -> tuple[np.ndarray, list[bytes]]:
    logged: list[bytes] = []
    res = fmpy.simulate_fmu(
        str(fmu), debug_logging=True, logger=lambda *a: logged.append(a[-1]), **kw
    )
    return res, logged


def test_a_step_off_the_grid_makes_fmpy_raise(tmp_path):
    from fmpy.fmi1 import FMICallException

    _, fmu = export(tmp_path, "", 1.0)
    logged: list[tuple[int, bytes]] = []
    with pytest.raises(FMICallException) as err:
        fmpy.simulate_fmu(str(fmu), stop_time=0.1, output_interval=0.0015, debug_logging=True,
                          logger=lambda *a: logged.append((a[2], a[-1])))  # fmt: skip
    assert err.value.status == FMI_FATAL and "fmi2DoStep" in str(err.value)
    said = b"communication step 0.0015 s is not a whole multiple of the internal step dt = 0.001"
    assert (FMI_ERROR, said + b" s") in logged, logged
    # a bad initial state is refused when initialization ends
    with pytest.raises(FMICallException) as err:
        fmpy.simulate_fmu(str(fmu), stop_time=0.1, start_values={"initial.l": -0.5})
    assert "fmi2ExitInitializationMode" in str(err.value)


def test_fmu_stops_where_simulate_stops_outside_the_domain(tmp_path):
    # a hoist that pulls four times the payload's weight: the rope shortens to nothing
    (tmp_path / "u.csv").write_text("t,T,Fx,Fl\n0.0,0.0,0.0,-40.0\n")
    scen = tmp_path / "s.toml"
    scen.write_text('duration = 1.0\n[controller]\nkind = "replay"\nfile = "u.csv"\n')
    sc = load(scen)
    ref = simulate(sc.system, sc.options)
    assert not ref.ok
    fmu = tmp_path / "c.fmu"
    assert main(["export-fmu", str(scen), "--out", str(fmu), "-q"]) == 0
    names = [(n, float) for n in ("time", "T", "Fx", "Fl")]
    signal = np.array([(0.0, 0.0, 0.0, -40.0)], dtype=names)
    res, logged = logging_run(
        fmu, stop_time=1.0, step_size=0.01, output_interval=0.01, input=signal, output=["l"]
    )
    t_stop = ref.t[-1] + sc.options.dt  # simulate keeps the last valid sample
    assert res["time"][-1] < t_stop <= res["time"][-1] + 0.01 + 1e-12
    stop = f"at t = {t_stop:.4f} s".encode()
    quantity = {"swing_limit": b"theta2", "rope_length": b"rope length"}[ref.status.value]
    assert any(stop in m and quantity in m for m in logged), (ref.message, logged[-2:])
    rows = np.round(res["time"] / sc.options.dt).astype(int)
    assert np.max(np.abs(res["l"] - ref.x[rows, 2])) < 1e-12


@pytest.mark.parametrize(
    ("sets", "message"),
    [
        (["sensor.noise.x=0.001"], "s.toml: sensor.noise.x: sensor noise is not part of the plant"),
        (["sensor.quantization.alpha=0.1"], "s.toml: sensor.quantization.alpha: quantization"),
        (["sensor.delay=0.002"], "s.toml: sensor.delay: a measurement delay is not part"),
        (["actuator.Fx_rate=10.0"], "s.toml: actuator.Fx_rate: a rate limit is a state"),
        (["plant.m=-1"], "s.toml): plant.m: must be > 0"),
    ],
)  # fmt: skip
def test_unrepresentable_and_bad_scenarios_are_refused_in_one_line(tmp_path, capsys, sets, message):
    write_replay(tmp_path, 1.0)
    scen = tmp_path / "s.toml"
    scen.write_text(SCENARIO.format(duration=1.0, extra=""))
    fmu = tmp_path / "out.fmu"
    args = ["export-fmu", str(scen), "--out", str(fmu)]
    for s in sets:
        args += ["--set", s]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err, err
    assert not fmu.exists() and not list(tmp_path.glob(".jibsway-fmu-*"))


def test_bad_out_paths_and_dropped_parts(tmp_path, capsys):
    write_replay(tmp_path, 1.0)
    scen = tmp_path / "s.toml"
    scen.write_text(SCENARIO.format(duration=1.0, extra=""))
    assert main(["export-fmu", str(scen), "--out", str(tmp_path / "crane.zip")]) == 2
    assert "--out: must be a file name ending in .fmu" in capsys.readouterr().err
    (tmp_path / "dir.fmu").mkdir()
    assert main(["export-fmu", str(scen), "--out", str(tmp_path / "dir.fmu")]) == 2
    assert "is a folder" in capsys.readouterr().err
    # what is dropped is said, once per part, and the FMU is still written
    out = tmp_path / "deep" / "crane.fmu"
    sets = ["--set", "events.trolley_range=stop", "--set", "method=dop853"]
    assert main(["export-fmu", str(scen), "--out", str(out), *sets]) == 0
    cap = capsys.readouterr()
    assert cap.err.count("jibsway: warning:") == 2
    assert "[limits]/[events] are not in the FMU" in cap.err and "steps with RK4" in cap.err
    assert "controller ignored" in cap.out and out.is_file()
    with zipfile.ZipFile(out) as z:
        assert "documentation/scenario.resolved.toml" in z.namelist()


FMI_ERROR = 3  # the status of the FMU's log line that gives the reason
FMI_FATAL = 4  # what pythonfmu 0.7 makes of an exception in the slave (it has no fmi2Error)


class Slave:
    """One FMU instance driven call by call through fmpy, its log kept.

    After a call fails with fmi2Fatal, pythonfmu has released the instance's Python side:
    the instance is not touched again (not even freed).
    """

    def __init__(self, fmu: Path, start: dict[str, float] | None = None, start_time: float = 0.0):
        from fmpy import extract, instantiate_fmu, read_model_description

        md = read_model_description(str(fmu))
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.logged: list[tuple[int, bytes]] = []
        self.fmu = instantiate_fmu(
            extract(str(fmu)),
            md,
            "CoSimulation",
            debug_logging=True,
            logger=lambda *a: self.logged.append((a[2], a[-1])),
        )
        self.fmu.setupExperiment(startTime=start_time)
        for name, value in (start or {}).items():
            self.fmu.setReal([self.vr[name]], [value])
        self.fmu.enterInitializationMode()
        self.init = self.call(self.fmu.exitInitializationMode)

    def call(self, fn, *args) -> int:
        """The FMI status of ``fn(*args)``."""
        from fmpy.fmi1 import FMICallException

        try:
            fn(*args)
        except FMICallException as exc:
            return exc.status
        return 0

    def step(self, t: float, h: float) -> int:
        """The FMI status of ``doStep(t, h)``."""
        return self.call(self.fmu.doStep, t, h)

    def get(self, name: str) -> float:
        return self.fmu.getReal([self.vr[name]])[0]

    def set(self, name: str, value: float) -> None:
        self.fmu.setReal([self.vr[name]], [value])


@pytest.fixture(scope="module")
def crane_fmu(tmp_path_factory) -> Path:
    _, fmu = export(tmp_path_factory.mktemp("fmu"), "", 1.0)
    return fmu


@pytest.fixture(scope="module")
def slave_class(crane_fmu, tmp_path_factory):
    """The FMU's slave class, its script exec'd as the FMU runs it, and its resources."""
    folder = tmp_path_factory.mktemp("unzipped")
    with zipfile.ZipFile(crane_fmu) as z:
        z.extractall(folder)
    ns: dict = {}
    text = (folder / "resources" / "JibswayCrane.py").read_text()
    exec(compile(text, "JibswayCrane.py", "exec"), ns)
    return ns, str(folder / "resources")


BAD_STEPS = [
    (0.001, float("nan"), "communication step nan s must be a finite number > 0"),
    (0.001, float("inf"), "communication step inf s must be a finite number > 0"),
    (0.001, 0.0, "communication step 0.0 s must be a finite number > 0"),
    (0.001, -0.001, "communication step -0.001 s must be a finite number > 0"),
    (float("nan"), 0.001, "communication time nan s is not finite"),
    (float("inf"), 0.001, "communication time inf s is not finite"),
    (1e300, 0.001, "communication time 1e+300 s is beyond 2**52 steps"),
    (0.001, 0.0015, "0.0015 s is not a whole multiple of the internal step dt = 0.001"),
    (0.0015, 0.001, "communication time 0.0015 s is not on the dt grid"),
    (0.001, 1e12, "is 1e+15 internal steps of dt = 0.001 s; at most 100000"),
]
BAD_IDS = ["nan-step", "inf-step", "zero-step", "negative-step", "nan-time", "inf-time",
           "huge-time", "off-grid-step", "off-grid-time", "huge-step"]  # fmt: skip


@pytest.mark.parametrize(("t", "h", "said"), BAD_STEPS, ids=BAD_IDS)
def test_a_bad_step_is_refused_before_anything_is_integrated(slave_class, t, h, said):
    import time

    ns, resources = slave_class
    slave = ns["JibswayCrane"](instance_name="t", resources=resources)
    slave.exit_initialization_mode()
    assert slave.do_step(0.0, 0.001) is True
    before = [getattr(slave, n) for n in STATE_NAMES], slave._x.copy()
    began = time.perf_counter()
    with pytest.raises(ns["RefusedError"], match=re.escape(said)):
        slave.do_step(t, h)
    assert time.perf_counter() - began < 60.0  # refused, not attempted: a hang bound
    assert [getattr(slave, n) for n in STATE_NAMES] == before[0]
    assert np.array_equal(slave._x, before[1])  # nothing was integrated
    (logged,) = slave.log_queue  # one line, at the error status, with the reason
    assert logged.status == FMI_ERROR and said in logged.msg


@pytest.mark.parametrize(("t", "h", "said"), [BAD_STEPS[7], BAD_STEPS[8]], ids=BAD_IDS[7:9])
def test_a_bad_step_fails_with_the_failing_status_through_fmpy(crane_fmu, t, h, said):
    slave = Slave(crane_fmu)
    assert slave.init == 0 and slave.step(0.0, 0.001) == 0
    assert slave.get("l") != 0.5  # it stepped
    assert slave.step(t, h) == FMI_FATAL
    assert any(s == FMI_ERROR and said.encode() in m for s, m in slave.logged), slave.logged


def test_bad_parameters_and_inputs_are_refused(crane_fmu):
    cases = [("dt", 0.0), ("dt", float("nan")), ("m", float("nan")), ("J0", -1.0),
             ("g", float("inf")), ("initial.l", 0.0), ("initial.x", float("nan")),
             ("initial.theta2", math.radians(89.5))]  # fmt: skip
    for name, value in cases:
        slave = Slave(crane_fmu, {name: value})
        assert slave.init == FMI_FATAL, name
        assert any(f"parameter {name} = {value!r}".encode() in m for _, m in slave.logged), (
            name,
            slave.logged,
        )
    slave = Slave(crane_fmu)
    slave.set("Fx", float("inf"))
    assert slave.step(0.0, 0.001) == FMI_FATAL
    assert any(b"input Fx = inf is not finite" in m for _, m in slave.logged)
    slave = Slave(crane_fmu)
    slave.set("Fx", 1.0)
    assert slave.step(0.0, 0.001) == 0 and slave.get("x_dot") > 0.0
    slave.set("m", -1.0)  # tunable, so checked at each step
    assert slave.step(0.001, 0.001) == FMI_FATAL
    assert any(b"parameter m = -1.0 must be a finite number > 0" in m for _, m in slave.logged)
