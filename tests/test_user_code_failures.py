"""A user's ``kind = "numba"`` function that fails: a status, never a traceback or a crash.

A call that raises stops the run with ``controller_failed`` (time, entry and exception in
the message), as a ``kind = "python"`` controller's does, and a sweep goes on; ``p`` or
``s`` shorter than the function indexes is refused before the run (it used to corrupt
memory: a subprocess runs that case).
"""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from numba_law import LAW, NO_FAILURE

from jibsway.cli import main
from jibsway.engine import Status
from jibsway.errors import InputError

# numba_law.LAW's gains for a PD on the trolley, the payload held (u[2] = -9.8 exactly)
PD = [0.0, 0.0, 20.0, 6.0, 0.0, 0.0, 0.0]


def write(path: Path, text: str) -> Path:
    path.write_text(textwrap.dedent(text))
    return path


def scenario(tmp: Path, entry: str, params: list[float], state: str = "[0.0]") -> Path:
    """A run of ``entry`` in ``law.py`` (numba_law.LAW); ``params`` is its ``p``."""
    write(tmp / "law.py", LAW)
    return write(
        tmp / "n.toml",
        f'duration = 1.0\ncontrol_dt = 0.01\n[controller]\nkind = "numba"\nentry = "law:{entry}"\n'
        f"params = {params}\nstate = {state}\n",
    )


@pytest.mark.parametrize(
    ("params", "t_fail", "what"),
    [
        ([*PD, 1.0, 0.5, 0.0, 0.0], 0.5, "ValueError: gain schedule ran out"),
        ([*PD, 2.0, 0.25, 0.0, 0.0], 0.25, "ZeroDivisionError"),
        ([*PD, 3.0, 0.3, 0.0, 1.0], 0.3, "IndexError"),  # past s after the first call: checked
        ([*PD, 1.0, 1.0, 0.0, 0.0], 1.0, "ValueError: gain schedule ran out"),  # the final one
    ],
    ids=["raise", "integer-division-by-zero", "index-later-in-the-run", "at-the-final-sample"],
)
def test_a_failing_numba_function_stops_the_run_as_the_python_one_does(
    tmp_path, params, t_fail, what
):
    import jibsway

    sc = jibsway.load(scenario(tmp_path, "compiled", params))
    r = jibsway.simulate(sc)
    assert r.status is Status.CONTROLLER_FAILED
    entry = f"{tmp_path / 'law.py'}:compiled"
    assert r.message.startswith(
        f"stopped at t = {t_fail:.4f} s: controller 'numba' ({entry}) failed: {what}"
    ), r.message
    assert r.t[-1] == pytest.approx(t_fail) and np.all(np.isfinite(r.x))
    # the host path of the same law: the same samples, the last one logged with the
    # previous command (the drives hold it)
    namespace: dict[str, object] = {}
    exec(LAW, namespace)
    hosted = jibsway.simulate(sc, controller=namespace["Hosted"](params, [0.0]))
    assert hosted.status is Status.CONTROLLER_FAILED
    np.testing.assert_array_equal(r.t, hosted.t)
    np.testing.assert_array_equal(r.x, hosted.x)
    np.testing.assert_array_equal(r.u, hosted.u)
    assert np.all(r.u[:, 2] == -9.8) and np.any(r.u[:, 1] != 0.0)  # the law's commands


def test_simulate_reports_a_failing_numba_function_and_writes_the_run(tmp_path, capsys):
    src = scenario(tmp_path, "compiled", [*PD, 1.0, 0.5, 0.0, 0.0])
    out = tmp_path / "run"
    assert main(["simulate", str(src), "--out", str(out), "-q", "--no-view"]) == 0
    err = capsys.readouterr().err
    assert "jibsway: run controller_failed: stopped at t = 0.5000 s: controller 'numba'" in err
    assert "Traceback" not in err and (out / "trajectory.csv").is_file()


def test_a_sweep_goes_on_past_a_failing_numba_function(tmp_path):
    import pandas as pd

    scenario(tmp_path, "compiled", [*PD, *NO_FAILURE])
    entry = 'kind = "numba", entry = "law:compiled", state = [0.0]'
    spec = write(
        tmp_path / "spec.toml",
        f"""
        scenario = "n.toml"
        controllers = [
            {{ name = "fails", {entry}, params = {[*PD, 1.0, 0.5, 0.0, 0.0]} }},
            {{ name = "works", {entry}, params = {[*PD, *NO_FAILURE]} }},
        ]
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
    assert statuses == {"fails": {"controller_failed"}, "works": {"completed"}}


@pytest.mark.parametrize(
    ("entry", "params", "state", "key", "text"),
    [
        ("writes_s0", "[]", "[]", "controller.state", "reads or writes s past its 0 values"),
        ("reads_p3", "[1.0, 2.0]", "[]", "controller.params", "reads past the 2 values of p"),
        ("calls_a_helper", "[]", "[0.0]", "controller.state", "s past its 1 values"),
    ],
    ids=["write-past-s", "read-past-p", "a-helper-writes-past-s"],
)
def test_arrays_shorter_than_the_function_uses_are_refused_before_the_run(
    tmp_path, entry, params, state, key, text
):
    # in a subprocess: without the check, the run wrote past the engine's buffer
    write(tmp_path / "law.py", LAW)
    src = write(
        tmp_path / "n.toml",
        f'duration = 0.2\n[controller]\nkind = "numba"\nentry = "law:{entry}"\n'
        f"params = {params}\nstate = {state}\n",
    )
    code = (
        "import sys\nfrom jibsway.cli import main\n"
        f"sys.exit(main(['simulate', {str(src)!r}, '--out', {str(tmp_path / 'run')!r}, "
        "'-q', '--no-view']))\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=900)
    assert done.returncode == 2, (done.returncode, done.stderr[-2000:])
    err = done.stderr
    assert err.count("\n") == 1 and err.startswith(f"jibsway: error: {src}: {key}: "), err
    assert text in err, err
    assert not (tmp_path / "run").exists()


def test_the_api_wrap_checks_the_first_call_too():
    import numba

    from jibsway.controllers import NumbaController

    @numba.njit
    def writes_s2(t, y, ref, p, s, u):
        s[2] = 1.0

    with pytest.raises(InputError, match=r"controller\.state: .* s past its 2 values"):
        NumbaController.wrap(writes_s2, state=[0.0, 0.0])
    assert NumbaController.wrap(writes_s2, state=[0.0, 0.0, 0.0]).state == (0.0, 0.0, 0.0)
