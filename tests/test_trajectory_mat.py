"""The MATLAB trajectory file (``simulate --format mat``) read by ``scipy.io.loadmat``: its
units, the resolved scenario, the version, and what each column and controller signal is."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest

from jibsway import __version__
from jibsway.cli import main
from jibsway.trajectory import describe_column, read_table

scipy_io = pytest.importorskip("scipy.io")

ROOT = Path(__file__).resolve().parents[1]
QUICKSTART = ROOT / "examples" / "quickstart.toml"  # the PD controller: signals e_alpha, e_x, e_l


def simulate_mat(out: Path, *sets: str) -> dict:
    args = ["simulate", str(QUICKSTART), "--out", str(out), "-q", "--no-view",
            "--format", "mat", "--set", "duration=0.3"]  # fmt: skip
    for s in sets:
        args += ["--set", s]
    assert main(args) == 0
    return scipy_io.loadmat(out / "trajectory.mat", simplify_cells=True)


@pytest.mark.parametrize("sets", [(), ("log_dt=0.01",)], ids=["in-memory", "streamed"])
def test_the_mat_file_carries_units_scenario_version_and_signal_meanings(tmp_path, sets):
    mat = simulate_mat(tmp_path / "run", *sets)
    assert mat["jibsway_version"] == __version__
    # the resolved scenario, as the folder's scenario.resolved.toml, and it reads back
    resolved = (tmp_path / "run" / "scenario.resolved.toml").read_text()
    assert mat["scenario"] == resolved
    assert tomllib.loads(mat["scenario"])["controller"]["kind"] == "pd"
    assert tomllib.loads(mat["scenario"])["duration"] == 0.3
    # the units, by the trajectory's fields: SI with rad, as the columns hold
    units = mat["units"]
    assert set(units) == set(mat["fields"])
    expected = {"t": "s", "alpha": "rad", "x": "m", "l": "m", "theta1": "rad", "theta2": "rad",
                "alpha_dot": "rad/s", "x_dot": "m/s", "theta2_dot": "rad/s", "T": "N m",
                "Fx": "N", "Fl": "N", "e_alpha": "rad", "e_x": "m", "e_l": "m"}  # fmt: skip
    assert {k: units[k] for k in expected} == expected
    # the controller's signals: which columns they are, and what each one is
    assert list(mat["signals"]) == ["e_alpha", "e_x", "e_l"]
    for name in mat["signals"]:
        assert "tracking error" in mat["descriptions"][name], name
    assert "swing across the jib" in mat["descriptions"]["theta2"]
    # the numbers are those of the other formats (read_table reads the struct)
    header, table = read_table(tmp_path / "run" / "trajectory.mat")
    assert header == list(mat["columns"]) and table.shape[1] == len(header)
    assert np.array_equal(table[:, header.index("theta2")], mat["trajectory"]["theta2"])


@pytest.mark.parametrize(
    "controller",
    ['kind = "pd"', 'kind = "rasmc"', 'kind = "rasmc"\nvariant = "consistent"', 'kind = "smc"',
     'kind = "lqr"', 'kind = "asrc"', 'kind = "hsmc"', 'kind = "lqi"', 'kind = "mpc"'],
)  # fmt: skip
def test_every_built_in_controllers_signal_is_described(tmp_path, controller):
    from jibsway.scenario import load

    path = tmp_path / "s.toml"
    path.write_text(f"[controller]\n{controller}\n")
    names = load(path).controller.signal_names
    for name in names:
        unit, text = describe_column(name)
        assert "not described" not in text, name
        assert unit in {"", "rad", "m", "kg", "rad s", "m s"}, (name, unit)


def test_column_descriptions():
    assert describe_column("z_x") == ("m s", "integral of the tracking error of x (lqi, mpc)")
    assert describe_column("e_alpha")[0] == "rad"
    assert describe_column("theta1_dot")[0] == "rad/s"
    assert describe_column("Fx_cmd")[0] == "N"
    assert describe_column("m_hat")[0] == "kg"
    assert "not described" in describe_column("my.signal")[1]
    assert "not described" in describe_column("S_y")[1]  # no such coordinate
    assert "not described" in describe_column("lambda_6")[1]
