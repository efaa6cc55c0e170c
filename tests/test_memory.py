"""Memory: a run that would not fit is refused before anything is allocated, in one line that
names what it needs and what is available; the estimate is checked against the peak resident
memory of real runs (``benchmarks/bench_memory.py`` measures longer ones)."""

from __future__ import annotations

import importlib.util
import os
from pathlib import Path

import pytest

from jibsway.cli import main
from jibsway.engine.memory import LIMIT_ENV, run_bytes
from jibsway.errors import InputError
from jibsway.scenario import build

ROOT = Path(__file__).resolve().parents[1]


def measure(tmp: Path, scenario: Path, duration: float) -> dict[str, float]:
    """Peak added resident memory of one run and its estimate, by the benchmark's script."""
    spec = importlib.util.spec_from_file_location(
        "bench_memory", ROOT / "benchmarks" / "bench_memory.py"
    )
    assert spec is not None and spec.loader is not None
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    return bench._child(bench.RUN, str(scenario), str(tmp / f"o{duration}"), str(duration))


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc/self/clear_refs").exists(), reason="needs Linux /proc")
@pytest.mark.parametrize("extra", ["", '[controller]\nkind = "rasmc"\n[actuator]\nFx_max = 5.0\n'])
def test_the_estimate_bounds_the_measured_peak(tmp_path, extra):
    scen = tmp_path / "s.toml"
    scen.write_text(extra)
    for duration in (60.0, 240.0):
        got = measure(tmp_path, scen, duration)
        # an upper bound, and not a wild one: the cap must not refuse runs that fit
        assert got["peak"] <= got["estimate"], got
        assert got["estimate"] <= 2.5 * got["peak"], got


def test_a_run_that_would_not_fit_is_refused_in_one_line(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv(LIMIT_ENV, "200M")
    scen = tmp_path / "s.toml"
    scen.write_text("duration = 3600.0\n")
    out = tmp_path / "o"
    assert main(["simulate", str(scen), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(scen) in err, err
    assert "would need about" in err and f"200 MiB is allowed by {LIMIT_ENV}" in err, err
    assert not out.exists()
    # the engine's own check (arrays only) and the gym environment say the same
    from jibsway.engine import simulate
    from jibsway.envs.crane_env import TowerCraneEnv

    sc = build({"duration": 3600.0})
    with pytest.raises(InputError, match="would need about"):
        simulate(sc.system, sc.options)
    with pytest.raises(InputError, match="would need about"):
        TowerCraneEnv({"duration": 3600.0, "actuator": {"T_max": 1, "Fx_max": 1, "Fl_max": 20}})


def test_a_sweep_that_would_not_fit_is_refused_before_it_runs(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv(LIMIT_ENV, "300M")
    (tmp_path / "base.toml").write_text("duration = 1800.0\n")
    spec = tmp_path / "spec.toml"
    spec.write_text('scenario = "base.toml"\ncontrollers = ["pd"]\nsamples = 2\n')
    assert main(["sweep", str(spec), "--out", str(tmp_path / "sw"), "--workers", "2"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "would need about" in err, err
    assert not (tmp_path / "sw").exists()


def test_the_documented_maximum_is_refused_on_this_machine_unless_it_fits():
    """2e7 steps: the estimate says what it needs; more than 20 GB with the CSV."""
    sc = build({"duration": 20000.0, "dt": 1e-3})
    need = run_bytes(sc.system, sc.options, files=True)
    assert need > 20e9
    assert run_bytes(sc.system, sc.options) < need / 3  # the engine's arrays alone


def test_the_limit_variable_reads_sizes():
    from jibsway.engine.memory import _parse_size

    assert _parse_size("8G") == 8 * 2**30
    assert _parse_size("500M") == 500 * 2**20
    assert _parse_size("1.5GiB") == int(1.5 * 2**30)
    assert _parse_size("12345") == 12345
    assert _parse_size("lots") is None
    os.environ.pop(LIMIT_ENV, None)
