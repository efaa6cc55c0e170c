"""``jibsway export-fmu``: the FMU through fmpy against ``jibsway simulate`` of a
replay of the same commands, fmpy's validation, the generated plant against the package's,
the FMU without jibsway or numba, its refusals, and bad input."""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from jibsway.cli import main
from jibsway.engine import simulate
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
        output=list(STATE_NAMES),
        **kw,
    )
    return res


@pytest.mark.parametrize(
    ("extra", "duration"),
    [(FORCE_WIND + PULSE, 3.0), (TURBULENT_WIND, 2.0), (SATURATION, 2.0)],
    ids=["force-wind-and-pulses", "turbulent-wind", "saturation"],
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


def test_fmu_parameters_reach_the_plant(tmp_path):
    scen, fmu = export(tmp_path, "", 1.0)
    sc = load(scen, ["plant.m=0.8"])
    ref = simulate(sc.system, sc.options)
    res = run_fmu(fmu, sc.controller.table, 1.0, start_values={"m": 0.8})
    X = np.array([res[n] for n in STATE_NAMES]).T
    assert np.max(np.abs(X[-1] - ref.x[-1])) < 1e-12
    base = run_fmu(fmu, sc.controller.table, 1.0)
    assert abs(base["l"][-1] - res["l"][-1]) > 1e-3  # a lighter payload rises further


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
    args = PlantArrays.from_system(sc.system, 2.0, saturation=True).arguments()
    rng = np.random.default_rng(7)
    ws_py, ws_nb = ns["workspace"](), workspace()
    for _ in range(200):
        x = sc.system.initial.to_array() + rng.normal(0.0, 0.3, 10)
        u = rng.normal(0.0, 5.0, 3)
        t = float(rng.uniform(0.0, 2.0))
        left = bool(rng.integers(2))
        a, b = np.empty(10), np.empty(10)
        assert ns["plant_derivative"](t, x, u, *args, left, ws_py, a)
        assert plant_derivative(t, x, u, *args, left, ws_nb, b)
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


def test_fmu_refuses_a_step_off_the_grid(tmp_path):
    _, fmu = export(tmp_path, "", 1.0)
    res, logged = logging_run(fmu, stop_time=0.1, step_size=0.0015, output_interval=0.0015)
    assert res["time"][-1] == 0.0  # fmpy ends the run at the refused first step
    assert any(b"not a whole multiple of the internal step dt = 0.001" in m for m in logged)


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


FMI_DISCARD = 2  # what pythonfmu makes of do_step returning False (an exception is Fatal)


class Slave:
    """One FMU instance driven call by call through fmpy, its log kept."""

    def __init__(self, fmu: Path, start: dict[str, float] | None = None) -> None:
        from fmpy import extract, instantiate_fmu, read_model_description

        md = read_model_description(str(fmu))
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.logged: list[bytes] = []
        self.fmu = instantiate_fmu(
            extract(str(fmu)),
            md,
            "CoSimulation",
            debug_logging=True,
            logger=lambda *a: self.logged.append(a[-1]),
        )
        self.fmu.setupExperiment(startTime=0.0)
        for name, value in (start or {}).items():
            self.fmu.setReal([self.vr[name]], [value])
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()

    def step(self, t: float, h: float) -> int:
        """The FMI status of ``doStep(t, h)``."""
        from fmpy.fmi1 import FMICallException

        try:
            self.fmu.doStep(t, h)
        except FMICallException as exc:
            return exc.status
        return 0

    def get(self, name: str) -> float:
        return self.fmu.getReal([self.vr[name]])[0]

    def set(self, name: str, value: float) -> None:
        self.fmu.setReal([self.vr[name]], [value])


@pytest.fixture(scope="module")
def crane_fmu(tmp_path_factory) -> Path:
    _, fmu = export(tmp_path_factory.mktemp("fmu"), "", 1.0)
    return fmu


@pytest.mark.parametrize(
    ("t", "h", "said"),
    [
        (0.001, float("nan"), b"communication step nan s must be a finite number > 0"),
        (0.001, float("inf"), b"communication step inf s must be a finite number > 0"),
        (0.001, 0.0, b"communication step 0.0 s must be a finite number > 0"),
        (0.001, -0.001, b"communication step -0.001 s must be a finite number > 0"),
        (float("nan"), 0.001, b"communication time nan s is not finite"),
        (float("inf"), 0.001, b"communication time inf s is not finite"),
        (1e300, 0.001, b"communication time 1e+300 s is beyond 2**52 steps"),
        (0.001, 0.0015, b"0.0015 s is not a whole multiple of the internal step dt = 0.001"),
        (0.0015, 0.001, b"communication time 0.0015 s is not on the dt grid"),
        (0.001, 1e12, b"is 1e+15 internal steps of dt = 0.001 s; at most 100000"),
    ],
    ids=["nan-step", "inf-step", "zero-step", "negative-step", "nan-time", "inf-time",
         "huge-time", "off-grid-step", "off-grid-time", "huge-step"],
)  # fmt: skip
def test_a_bad_step_is_refused_at_once_and_the_instance_goes_on(crane_fmu, t, h, said):
    import time

    good, bad = Slave(crane_fmu), Slave(crane_fmu)
    assert good.step(0.0, 0.001) == 0 and bad.step(0.0, 0.001) == 0
    began = time.perf_counter()
    assert bad.step(t, h) == FMI_DISCARD
    assert time.perf_counter() - began < 60.0  # refused, not attempted: a hang bound
    assert any(said in m for m in bad.logged), bad.logged
    assert bad.get("l") == good.get("l")  # nothing was integrated
    # still usable: the next valid steps give what an instance never refused gives
    for k in (1, 2):
        assert bad.step(k * 0.001, 0.001) == 0 and good.step(k * 0.001, 0.001) == 0
    assert [bad.get(n) for n in STATE_NAMES] == [good.get(n) for n in STATE_NAMES]
    assert good.get("l") != 0.5  # the payload moved: the comparison means something


def test_bad_parameters_and_inputs_are_refused_and_the_instance_goes_on(crane_fmu):
    for name, value in (("dt", 0.0), ("dt", float("nan")), ("m", float("nan"))):
        slave = Slave(crane_fmu, {name: value})
        assert slave.step(0.0, 0.001) == FMI_DISCARD
        assert any(f"parameter {name} = {value!r}".encode() in m for m in slave.logged)
        assert slave.get("l") == 0.5
    slave = Slave(crane_fmu)
    slave.set("Fx", float("inf"))
    assert slave.step(0.0, 0.001) == FMI_DISCARD
    assert any(b"input Fx = inf is not finite" in m for m in slave.logged)
    slave.set("Fx", 1.0)
    assert slave.step(0.0, 0.001) == 0 and slave.get("x_dot") > 0.0
