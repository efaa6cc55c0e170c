"""The top-level API: ``result.metrics`` against the ``metrics.json`` the command writes for
the same run, and ``dir(jibsway)`` showing the API only."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import textwrap

import pytest

import jibsway
from jibsway.cli import main

NOT_METRICS = {"jibsway_version", "wall_time_s"}  # in the file, documented as not in metrics


def _from_json(value: object) -> object:
    """A value of metrics.json as Python holds it: null is NaN, "inf" is inf."""
    if value is None:
        return math.nan
    if value in ("inf", "-inf"):
        return float(value)
    if isinstance(value, list):
        return [_from_json(v) for v in value]
    if isinstance(value, dict):
        return {k: _from_json(v) for k, v in value.items()}
    return value


def _same(a: object, b: object) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    if isinstance(a, list) and isinstance(b, list | tuple):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    return type(a) is type(b) and a == b


@pytest.mark.parametrize(
    "sets",
    [
        ["duration=2.0"],  # still moving at the end: times never reached are NaN
        ["duration=4.0", "events.trolley_range=stop", "limits.x_max=0.5"],  # a stop
    ],
    ids=["unsettled", "stopped"],
)
def test_result_metrics_are_what_the_command_writes(tmp_path, sets):
    out = tmp_path / "run"
    args = ["simulate", "paper/fig2", "--out", str(out), "--no-view", "-q"]
    assert main([*args, *(a for s in sets for a in ("--set", s))]) in (0, 1)
    written = json.loads((out / "metrics.json").read_text())
    result = jibsway.simulate(jibsway.load("paper/fig2", sets))
    assert set(written) - set(result.metrics) == NOT_METRICS
    assert list(result.metrics) == [k for k in written if k not in NOT_METRICS]  # same order
    differ = [k for k in result.metrics if not _same(_from_json(written[k]), result.metrics[k])]
    assert differ == []
    # the cases are what they claim to be
    nan_times = [k for k, v in result.metrics.items() if k.startswith("t_c_") and math.isnan(v)]
    if "stopped" in str(sets):
        assert result.metrics["status"] == "stopped_by_event" and not result.ok
    else:
        assert result.ok and nan_times
    assert result.metrics["status"] == result.status.value


def test_the_engines_own_result_has_no_metrics():
    from jibsway.engine import simulate

    sc = jibsway.load("paper/fig2", ["duration=0.2"])
    assert simulate(sc.system, sc.options).metrics == {}
    assert jibsway.simulate(sc).metrics["samples"] == 201


def test_dir_shows_the_api_only():
    code = """
        import sys
        import jibsway
        before = dir(jibsway)
        import jibsway.engine, jibsway.scenario, jibsway.api  # subpackages become attributes
        jibsway.load, jibsway.Status  # so do resolved lazy names in some designs
        assert dir(jibsway) == before, dir(jibsway)
        assert all(getattr(jibsway, name) is not None for name in before)
        print(" ".join(before))
        """
    proc = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == sorted(jibsway.__all__)
    assert set(jibsway.__all__) == {
        "Scenario", "SimulationResult", "Status", "__version__", "load", "simulate"
    }  # fmt: skip
