"""Your own controller: ``kind = "python"`` (a Python object on the host path), the API's
``jibsway.simulate(scenario, controller=obj)``, and ``kind = "numba"`` (an ``@njit``
function compiled into the loop).

The references are independent of the code under test: a constant command must give the
compiled replay of that constant bit for bit; the compiled numba controller must give the
Python controller that computes the same law; a bad controller is refused before anything
runs, one that fails during the run stops it with a status and the time.
"""

from __future__ import annotations

import json
import math
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from numba_law import LAW, NO_FAILURE

from jibsway.cli import main
from jibsway.engine import Status, simulate
from jibsway.errors import InputError
from jibsway.scenario import build, load

CONST = (3.5, 5.0, -9.0)  # above the static friction of the slew and trolley

HOLD = """
import math

class Hold:
    def __init__(self, T=0.0, Fx=0.0, Fl=-9.0):
        self.u = [T, Fx, Fl]
        self.calls = []
        self.runs = []

    def reset(self, run):
        self.calls = []
        self.runs.append(run)

    def step(self, t, y, ref):
        self.calls.append((t, y.copy(), ref.copy()))
        return self.u
"""

DEVICES = """
mode = "sampled"
control_dt = 0.01
seed = 5
[actuator]
T_max = 3.0
Fx_max = 6.0
T_rate = 40.0
Fx_rate = 60.0
[sensor]
delay = 0.003
[sensor.noise]
alpha = 0.01
x = 0.0005
theta1 = 0.02
[sensor.quantization]
alpha = 0.001
x = 1e-5
"""


def write(path: Path, text: str) -> Path:
    path.write_text(textwrap.dedent(text))
    return path


def python_scenario(tmp: Path, extra: str = "", duration: float = 3.0) -> Path:
    write(tmp / "hold.py", HOLD)
    return write(
        tmp / "s.toml",
        f'duration = {duration}\n{extra}\n[controller]\nkind = "python"\nentry = "hold:Hold"\n'
        f"params = {{ T = {CONST[0]}, Fx = {CONST[1]}, Fl = {CONST[2]} }}\n",
    )


def replay_scenario(tmp: Path, extra: str = "", duration: float = 3.0) -> Path:
    write(tmp / "const.csv", "t,T,Fx,Fl\n0.0,{},{},{}\n".format(*CONST))
    return write(
        tmp / "r.toml",
        f'duration = {duration}\n{extra}\n[controller]\nkind = "replay"\nfile = "const.csv"\n',
    )


def assert_same_run(a, b) -> None:
    assert a.status is b.status and a.message == b.message
    np.testing.assert_array_equal(a.t, b.t)
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.u, b.u)
    np.testing.assert_array_equal(a.u_cmd, b.u_cmd)
    assert a.events == b.events


# ----------------------------------------------------------------------------------------
# kind = "python"


@pytest.mark.parametrize("extra", ["", DEVICES], ids=["continuous", "sampled-with-devices"])
def test_a_constant_python_controller_equals_a_replay_of_that_constant(tmp_path, extra):
    py = load(python_scenario(tmp_path, extra))
    rep = load(replay_scenario(tmp_path, extra))
    a = simulate(py.system, py.options)
    b = simulate(rep.system, rep.options)
    assert a.ok and b.ok, (a.message, b.message)
    assert_same_run(a, b)
    assert np.ptp(a.x[:, 1]) > 0.05  # the trolley moved: not a run of nothing
    if extra:  # the drive saturated the slew's command
        assert np.all(a.u[:, 0] == 3.0) and np.all(a.u_cmd[:, 0] == CONST[0])


def test_step_sees_the_measured_state_and_the_reference_and_reset_the_run(tmp_path):
    sc = load(python_scenario(tmp_path, "control_dt = 0.02", duration=1.0))
    r = simulate(sc.system, sc.options)
    obj = sc.controller.obj
    (run,) = obj.runs
    assert (run.dt, run.control_dt, run.period, run.duration) == (0.001, 0.02, 0.02, 1.0)
    np.testing.assert_allclose(run.target, [math.radians(45.0), 0.8, 1.0])
    times = [c[0] for c in obj.calls]
    assert len(times) == 51 and times[1] == pytest.approx(0.02) and times[-1] == 1.0
    for t, y, ref in obj.calls:  # no sensor effects: y is the logged state at t
        k = round(t / 0.001)
        np.testing.assert_array_equal(y, r.x[k])
        np.testing.assert_array_equal(ref, sc.system.reference.evaluate(t)[0])
    # a second run of the same scenario resets the same object
    simulate(sc.system, sc.options)
    assert len(obj.runs) == 2 and len(obj.calls) == 51


def test_the_resolved_scenario_names_the_module_file_and_reruns_from_anywhere(
    tmp_path, monkeypatch
):
    src = python_scenario(tmp_path, duration=1.0)
    out = tmp_path / "run"
    assert main(["simulate", str(src), "--out", str(out), "-q", "--no-view"]) == 0
    ctrl = json.loads((out / "controller.json").read_text())
    assert ctrl["kind"] == "python" and ctrl["module_file"] == str(tmp_path / "hold.py")
    assert ctrl["params"] == {"T": CONST[0], "Fx": CONST[1], "Fl": CONST[2]}
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (out / "scenario.resolved.toml").rename(elsewhere / "again.toml")
    monkeypatch.chdir(elsewhere)
    again = tmp_path / "again"
    assert main(["simulate", "again.toml", "--out", str(again), "-q", "--no-view"]) == 0
    assert (out / "trajectory.csv").read_bytes() == (again / "trajectory.csv").read_bytes()


def test_a_module_on_sys_path_is_imported_and_a_local_one_wins(tmp_path, monkeypatch):
    lib = tmp_path / "lib"
    lib.mkdir()
    write(lib / "tc_user_law.py", HOLD.replace("Fx=0.0", "Fx=0.25"))
    monkeypatch.syspath_prepend(str(lib))
    doc = {"duration": 0.5, "controller": {"kind": "python", "entry": "tc_user_law:Hold"}}
    sc = build(doc, "d.toml", tmp_path)  # nothing of that name next to the scenario
    assert (
        sc.controller.obj.u[1] == 0.25
        and sc.resolved["controller"]["entry"] == doc["controller"]["entry"]
    )
    write(tmp_path / "tc_user_law.py", HOLD.replace("Fx=0.0", "Fx=0.5"))
    local = build(doc, "d.toml", tmp_path)
    assert local.controller.obj.u[1] == 0.5
    assert local.resolved["controller"]["entry"] == f"{tmp_path / 'tc_user_law.py'}:Hold"
    sys.modules.pop("tc_user_law", None)


BAD_ENTRIES = [
    ("nosuchmodule:Hold", None, "controller.entry", "no module named 'nosuchmodule'"),
    ("hold:Missing", HOLD, "controller.entry", "has no 'Missing'"),
    ("hold:Hold", "class Hold(:\n    pass\n", "controller.entry", "line 1: syntax error"),
    ("hold:Hold", "raise RuntimeError('no licence')\n", "controller.entry", "no licence"),
    ("hold:Hold", "import numpy_nonexistent_pkg\n", "controller.entry", "numpy_nonexistent"),
    (
        "hold:Hold",
        "class Hold:\n    def reset(self, run): pass\n",
        "controller.entry",
        "has no step() method",
    ),
    (
        "hold:Hold",
        "class Hold:\n    def step(self, t, y, ref): return [0, 0, 0]\n",
        "controller.entry",
        "has no reset() method",
    ),
    (
        "hold:Hold",
        "class Hold:\n    def reset(self, run): pass\n    def step(self, t): return [0, 0, 0]\n",
        "controller.entry",
        "cannot be called as step(t, y, ref)",
    ),
    ("hold:VALUE", "VALUE = 3\n", "controller.entry", "not a class or function"),
    ("hold", HOLD, "controller.entry", 'must be "module:Name"'),
    (
        "hold:Hold",
        HOLD.replace("self.u = [T", "1 / 0\n        self.u = [T"),
        "controller.params",
        "ZeroDivisionError",
    ),
    ("missing.py:Hold", None, "controller.entry", "file not found: missing.py"),
]


@pytest.mark.parametrize(("entry", "module", "key", "text"), BAD_ENTRIES)
def test_a_controller_that_cannot_work_is_refused_before_the_run(
    tmp_path, capsys, entry, module, key, text
):
    if module is not None:
        write(tmp_path / "hold.py", module)
    src = write(tmp_path / "s.toml", f'[controller]\nkind = "python"\nentry = "{entry}"\n')
    out = tmp_path / "run"
    assert main(["simulate", str(src), "--out", str(out), "-q", "--no-view"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert err.startswith(f"jibsway: error: {src}: {key}: "), err
    assert text in err, err
    assert not out.exists()


def test_params_the_constructor_does_not_take_are_refused(tmp_path, capsys):
    write(tmp_path / "hold.py", HOLD)
    src = write(
        tmp_path / "s.toml",
        '[controller]\nkind = "python"\nentry = "hold:Hold"\nparams = { gain = 1.0 }\n',
    )
    assert main(["simulate", str(src), "--out", str(tmp_path / "o"), "-q"]) == 2
    err = capsys.readouterr().err
    assert f"{src}: controller.params: hold:Hold does not take these params" in err
    assert "gain" in err and err.count("\n") == 1


FAILING = """
import math

class Bad:
    def __init__(self, how):
        self.how = how

    def reset(self, run):
        pass

    def step(self, t, y, ref):
        if t < 0.5 - 1e-12:
            return [0.0, 0.0, -9.8]
        if self.how == "raise":
            raise KeyError("gain")
        if self.how == "nan":
            return [0.0, math.nan, -9.8]
        if self.how == "shape":
            return [1.0, 2.0]
        if self.how == "exit":
            raise SystemExit(0)
        if self.how == "generator-exit":
            raise GeneratorExit("closed")
        return "T"
"""


@pytest.mark.parametrize(
    ("how", "text"),
    [
        ("raise", "KeyError: 'gain'"),
        ("nan", "it must return 3 finite numbers"),
        ("shape", "it must return 3 finite numbers"),
        ("text", "ValueError"),
        ("exit", "SystemExit: 0"),
        ("generator-exit", "GeneratorExit: closed"),
    ],
)
def test_a_controller_failing_during_the_run_stops_it_naming_the_time(tmp_path, how, text):
    write(tmp_path / "bad.py", FAILING)
    src = write(
        tmp_path / "s.toml",
        f'duration = 2.0\ncontrol_dt = 0.02\n[controller]\nkind = "python"\n'
        f'entry = "bad:Bad"\nparams = {{ how = "{how}" }}\n',
    )
    sc = load(src)
    r = simulate(sc.system, sc.options)
    assert r.status is Status.CONTROLLER_FAILED
    assert r.message.startswith(
        f"stopped at t = 0.5000 s: controller 'python' ({tmp_path / 'bad.py'}:Bad) failed: "
    ), r.message
    assert text in r.message
    assert r.t[-1] == pytest.approx(0.5) and np.all(np.isfinite(r.x))


EXITS = """
import sys

class Exits:
    def __init__(self, where="step"):
        if where == "init":
            sys.exit(3)
        self.where = where

    def reset(self, run):
        if self.where == "reset":
            sys.exit(0)

    def step(self, t, y, ref):
        if t >= 0.25:
            sys.exit(0)
        return [0.0, 0.0, -9.8]
"""


@pytest.mark.parametrize(("where", "t_fail"), [("step", 0.25), ("reset", 0.0)])
def test_sys_exit_in_a_controller_is_its_failure_not_the_commands_exit(
    tmp_path, capsys, where, t_fail
):
    write(tmp_path / "exits.py", EXITS)
    src = write(
        tmp_path / "s.toml",
        f'duration = 0.5\n[controller]\nkind = "python"\nentry = "exits:Exits"\n'
        f'params = {{ where = "{where}" }}\n',
    )
    out = tmp_path / "run"
    assert main(["simulate", str(src), "--out", str(out), "-q", "--no-view"]) == 0
    err = capsys.readouterr().err
    assert f"jibsway: run controller_failed: stopped at t = {t_fail:.4f} s: controller " in err
    assert "SystemExit: 0" in err, err
    assert (out / "trajectory.csv").is_file()


def test_sys_exit_when_a_controller_is_made_is_refused_in_one_line(tmp_path, capsys):
    write(tmp_path / "exits.py", EXITS)
    src = write(
        tmp_path / "s.toml",
        '[controller]\nkind = "python"\nentry = "exits:Exits"\nparams = { where = "init" }\n',
    )
    assert main(["simulate", str(src), "--out", str(tmp_path / "run"), "-q"]) == 2
    err = capsys.readouterr().err
    said = "controller.params: exits:Exits(**params) raised SystemExit: 3"
    assert err == f"jibsway: error: {src}: {said}\n"


def test_a_sweep_goes_on_past_a_controller_that_calls_sys_exit(tmp_path):
    import pandas as pd

    write(tmp_path / "exits.py", EXITS)
    write(tmp_path / "s.toml", 'duration = 0.5\n[controller]\nkind = "lqr"\n')
    py = 'kind = "python", entry = "exits:Exits"'
    spec = write(
        tmp_path / "spec.toml",
        f"""
        scenario = "s.toml"
        controllers = [{{ name = "exits", {py} }}, {{ name = "lqr", kind = "lqr" }}]
        samples = 2
        seed = 3
        [vary]
        "plant.m" = {{ uniform = [0.8, 1.2] }}
        """,
    )
    out = tmp_path / "sweep"
    assert main(["sweep", str(spec), "--out", str(out), "-q", "--workers", "1"]) == 0
    table = pd.read_parquet(out / "runs.parquet")
    statuses = table.groupby("controller")["status"].agg(set).to_dict()
    assert statuses == {"exits": {"controller_failed"}, "lqr": {"completed"}}


def test_python_controllers_refuse_dop853_and_api_objects_without_step(tmp_path):
    src = python_scenario(tmp_path)
    with pytest.raises(InputError, match="dop853"):
        load(src, ["method=dop853"])
    from jibsway.controllers.python import PythonController

    with pytest.raises(InputError, match="has no step"):
        PythonController.wrap(object())


# ----------------------------------------------------------------------------------------
# the API: jibsway.load, jibsway.simulate


def test_jibsway_load_takes_shipped_names_and_overrides_either_way():
    import jibsway
    from jibsway.scenario.shipped import root

    SHIPPED = root()

    by_name = jibsway.load("paper/fig2", overrides={"plant.m": 0.8, "initial.alpha": 20.0})
    by_set = load(SHIPPED / "paper" / "fig2.toml", ["plant.m=0.8", "initial.alpha=20.0"])
    assert by_name.resolved == by_set.resolved and by_name.source == by_set.source
    assert by_name.system.plant.m == 0.8
    assert by_name.system.initial.alpha == pytest.approx(math.radians(20.0))
    with pytest.raises(InputError, match="nor a shipped scenario"):
        jibsway.load("paper/fig99")
    with pytest.raises(InputError, match="nor a shipped scenario"):
        jibsway.load("../paper/fig2")


def test_simulate_with_an_object_equals_the_scenario_that_names_it(tmp_path):
    import jibsway

    sc = jibsway.load(python_scenario(tmp_path, DEVICES, duration=1.0))
    own = jibsway.simulate(sc)
    namespace: dict[str, object] = {}
    exec(HOLD, namespace)  # the same class, not the loaded module's
    obj = namespace["Hold"](*CONST)  # type: ignore[operator]
    given = jibsway.simulate(sc, controller=obj)
    assert isinstance(given, jibsway.SimulationResult) and given.status is jibsway.Status.COMPLETED
    assert_same_run(own, given)
    assert len(obj.calls) == 101  # every 10 ms over 1 s, both ends
    # a built-in controller object replaces the scenario's too
    from jibsway.controllers import LQR

    lqr = jibsway.simulate(sc, controller=LQR())
    assert lqr.ok and not np.array_equal(lqr.x, own.x)
    with pytest.raises(InputError, match="has no step"):
        jibsway.simulate(sc, controller=object())


def test_import_jibsway_stays_light_and_exports_the_api():
    import subprocess

    code = (
        "import sys, jibsway\n"
        "heavy = [m for m in ('numba', 'numpy', 'scipy', 'pandas', 'jibsway.engine') "
        "if m in sys.modules]\n"
        "assert not heavy, heavy\n"
        "assert callable(jibsway.load) and callable(jibsway.simulate)\n"
        "assert jibsway.Status.COMPLETED.value == 'completed'\n"
        "api = {'load', 'simulate', 'SimulationResult', 'Status', 'Scenario'}\n"
        "assert api <= set(dir(jibsway)) and api <= set(jibsway.__all__)\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


# ----------------------------------------------------------------------------------------
# sweeps and the gym environment


def test_a_python_controller_runs_in_a_sweep_as_it_runs_alone(tmp_path):
    import pandas as pd

    python_scenario(tmp_path, duration=2.0)
    spec = write(
        tmp_path / "spec.toml",
        """
        scenario = "s.toml"
        controllers = [
            { name = "mine", kind = "python", entry = "hold:Hold", params = { Fx = 5.0 } },
            "pd",
        ]
        samples = 2
        seed = 3
        [vary]
        "plant.m" = { uniform = [0.5, 1.5] }
        """,
    )
    out = tmp_path / "sweep"
    assert main(["sweep", str(spec), "--out", str(out), "-q", "--workers", "2"]) == 0
    table = pd.read_parquet(out / "runs.parquet")
    assert len(table) == 4 and set(table["status"]) == {"completed"}
    mine = table[table["controller"] == "mine"]
    assert mine["plant.m"].nunique() == 2
    from jibsway.analysis.metrics import table2_row

    for _, row in mine.iterrows():
        sc = load(
            tmp_path / "s.toml",
            [
                f"plant.m={row['plant.m']!r}",
                f"seed={row['seed']}",
                "controller.params={ Fx = 5.0 }",
            ],
        )
        alone = table2_row(simulate(sc.system, sc.options), sc.system.reference)
        for key, value in alone.items():
            assert row[key] == value or (math.isnan(row[key]) and math.isnan(value)), key


@pytest.mark.slow
def test_a_python_controller_sweep_on_a_dask_cluster_equals_the_local_one(tmp_path):
    """Each worker process imports the module next to the base scenario itself."""
    import pandas as pd

    distributed = pytest.importorskip("distributed")
    python_scenario(tmp_path, duration=1.0)
    spec = write(
        tmp_path / "spec.toml",
        """
        scenario = "s.toml"
        controllers = [{ name = "mine", kind = "python", entry = "hold:Hold" }]
        samples = 3
        seed = 4
        chunk = 1
        [vary]
        "plant.m" = { uniform = [0.5, 1.5] }
        """,
    )
    assert main(["sweep", str(spec), "--out", str(tmp_path / "local"), "-q"]) == 0
    local = pd.read_parquet(tmp_path / "local" / "runs.parquet")
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        args = ["sweep", str(spec), "--out", str(tmp_path / "dask")]
        assert main([*args, "--scheduler", cluster.scheduler_address, "-q"]) == 0
    got = pd.read_parquet(tmp_path / "dask" / "runs.parquet")
    assert set(got["status"]) == {"completed"} and got["plant.m"].nunique() == 3
    pd.testing.assert_frame_equal(got, local)


def test_a_python_controller_is_the_gym_environments_base_controller(tmp_path):
    pytest.importorskip("gymnasium")
    from jibsway.envs.crane_env import TowerCraneEnv

    extra = (
        'mode = "sampled"\ncontrol_dt = 0.01\n[actuator]\nT_max = 5.0\nFx_max = 10.0\nFl_max = 20.0'
    )
    src = python_scenario(tmp_path, extra, duration=1.0)
    env = TowerCraneEnv(src, base_controller="python")
    assert env.control_dt == 0.01
    env.reset(seed=1)
    done = False
    while not done:
        _, _, term, trunc, info = env.step(np.zeros(3))
        done = term or trunc
    assert trunc and not term
    sc = load(src)
    alone = simulate(sc.system, sc.options)
    np.testing.assert_array_equal(env.trajectory(), alone.x)  # a zero residual: the same run
    obj = env.scenario.controller.obj
    assert len(obj.calls) == 100 and obj.runs[-1].control_dt == 0.01
    # a base controller that fails ends the episode with the host path's status
    write(tmp_path / "bad.py", FAILING)
    bad = write(
        tmp_path / "b.toml",
        f'duration = 1.0\n{extra}\n[controller]\nkind = "python"\nentry = "bad:Bad"\n'
        'params = { how = "nan" }\n',
    )
    env = TowerCraneEnv(bad, base_controller="python")
    env.reset(seed=1)
    for _ in range(60):
        _, _, term, _, info = env.step(np.zeros(3))
        if term:
            break
    assert term and info["status"] == "controller_failed" and info["t"] == pytest.approx(0.5)
    assert "stopped at t = 0.5000 s: controller 'python'" in info["message"]


# ----------------------------------------------------------------------------------------
# kind = "numba"

# numba_law.LAW: PD on each axis and an integral of the trolley error kept in s[0]
GAINS = [8.0, 4.0, 20.0, 6.0, 30.0, 8.0, 0.01, *NO_FAILURE]


def numba_scenario(tmp: Path, extra: str = "", duration: float = 2.0) -> Path:
    write(tmp / "law.py", LAW)
    return write(
        tmp / "n.toml",
        f'duration = {duration}\n{extra}\n[controller]\nkind = "numba"\nentry = "law:compiled"\n'
        f"params = {GAINS}\nstate = [0.5]\n",
    )


def test_the_numba_path_equals_the_python_path_bit_for_bit(tmp_path):
    import jibsway

    sc = jibsway.load(numba_scenario(tmp_path, DEVICES))
    compiled = jibsway.simulate(sc)
    assert compiled.ok, compiled.message
    namespace: dict[str, object] = {}
    exec(LAW, namespace)
    hosted = jibsway.simulate(sc, controller=namespace["Hosted"](GAINS, [0.5]))
    assert_same_run(compiled, hosted)
    assert compiled.host == {} and hosted.host["samples"] == 201  # no Python per sample
    # the state integrates: without it the trolley ends elsewhere
    no_state = jibsway.simulate(
        sc, controller=namespace["Hosted"]([*GAINS[:6], 0.0, *NO_FAILURE], [0.5])
    )
    assert abs(no_state.x[-1, 1] - compiled.x[-1, 1]) > 1e-4
    # continuous mode is run sampled every control_dt, as kind python is
    cont = jibsway.load(numba_scenario(tmp_path, "control_dt = 0.01"))
    samp = jibsway.load(numba_scenario(tmp_path, 'control_dt = 0.01\nmode = "sampled"'))
    assert_same_run(jibsway.simulate(cont), jibsway.simulate(samp))


@pytest.mark.parametrize(
    ("module", "entry", "text"),
    [
        ("VALUE = 2\n", "law:VALUE", "kind numba needs a function step(t, y, ref, p, s, u)"),
        (
            "import numba\n@numba.njit\ndef f(t, y, ref, p, s, u):\n    u[0] = undefined_name\n",
            "law:f",
            "cannot be compiled as step(t, y, ref, p, s, u)",
        ),
        (
            "import numba\n@numba.njit\ndef f(t, y):\n    pass\n",
            "law:f",
            "cannot be compiled as step(t, y, ref, p, s, u)",
        ),
        ("def f(t, y, ref, p, s, u):\n    u[0] = 'text'\n", "law:f", "cannot be compiled"),
    ],
    ids=["not-a-function", "undefined-name", "wrong-arguments", "wrong-type"],
)
def test_a_numba_function_that_cannot_work_is_refused_before_the_run(
    tmp_path, capsys, module, entry, text
):
    write(tmp_path / "law.py", module)
    src = write(tmp_path / "n.toml", f'[controller]\nkind = "numba"\nentry = "{entry}"\n')
    out = tmp_path / "run"
    assert main(["simulate", str(src), "--out", str(out), "-q", "--no-view"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"jibsway: error: {src}: controller.entry: ")
    assert text in err, err
    assert not out.exists()


def test_numba_controllers_refuse_dop853_and_the_gym_base(tmp_path):
    src = numba_scenario(tmp_path)
    with pytest.raises(InputError, match='does not run kind "numba"'):
        load(src, ["method=dop853"])
    from jibsway.controllers.residual import ResidualController

    with pytest.raises(InputError, match='kind "numba" cannot be a residual'):
        ResidualController(base=load(src).controller)


def test_a_numba_controller_runs_in_a_sweep_as_it_runs_alone(tmp_path):
    import pandas as pd

    numba_scenario(tmp_path)
    entry = f'name = "law", kind = "numba", entry = "law:compiled", params = {GAINS}, state = [0.5]'
    spec = write(
        tmp_path / "spec.toml",
        f"""
        scenario = "n.toml"
        controllers = [{{ {entry} }}]
        samples = 2
        seed = 3
        [vary]
        "plant.m" = {{ uniform = [0.5, 1.5] }}
        """,
    )
    out = tmp_path / "sweep"
    assert main(["sweep", str(spec), "--out", str(out), "-q", "--workers", "2"]) == 0
    table = pd.read_parquet(out / "runs.parquet")
    assert len(table) == 2 and set(table["status"]) == {"completed"}
    # the sweep runs the function in lanes: within their bound of its own loop (1e-9
    # relative, tests/test_lanes_numba.py; the two differ here in the last bit)
    assert set(table["engine"]) == {"lanes"}
    from jibsway.analysis.metrics import table2_row

    for _, row in table.iterrows():
        sc = load(
            tmp_path / "n.toml",
            [f"plant.m={row['plant.m']!r}", f"seed={row['seed']}"],
        )
        alone = table2_row(simulate(sc.system, sc.options), sc.system.reference)
        for key, value in alone.items():
            if math.isnan(value):
                assert math.isnan(row[key]), key
            else:
                assert row[key] == pytest.approx(value, rel=1e-9, abs=1e-12), key


# ----------------------------------------------------------------------------------------
# the README's section


def test_the_readmes_example_runs_and_its_error_line_is_what_the_command_prints(
    tmp_path, capsys, monkeypatch
):
    import re

    root = Path(__file__).resolve().parents[1]
    section = (root / "docs" / "guide" / "own-controller.md").read_text()
    toml, module, api = (
        re.findall(r"```toml\n(.*?)```", section, re.S)[0],
        *re.findall(r"```python\n(.*?)```", section, re.S)[:2],
    )
    write(tmp_path / "crane.toml", toml)
    write(tmp_path / "mycontrol.py", module)
    monkeypatch.chdir(tmp_path)
    sc = load("crane.toml")
    assert sc.controller.obj.u == [0.0, 5.0, -9.8]
    namespace: dict[str, object] = {}
    exec(module, namespace)
    exec(api, namespace)
    assert "completed" in capsys.readouterr().out
    # the error line: the same class without its step method
    write(tmp_path / "mycontrol.py", module.split("    def step")[0])
    assert main(["simulate", "crane.toml", "--out", "o", "-q"]) == 2
    (line,) = re.findall(r"```text\n(jibsway: error: .*?)\n```", section)
    assert capsys.readouterr().err.strip() == line
