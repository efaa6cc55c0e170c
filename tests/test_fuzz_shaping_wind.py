"""Fuzzing the input-shaper and turbulent-wind keys through the real CLI.

As in test_fuzz.py: every case is refused (exit 2, one line naming the file and the key)
or completes (exit 0, a complete run folder); never a traceback.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from jibsway.cli import main
from jibsway.output import COMPLETE_MARKER, RUN_FILES
from jibsway.scenario.toml_out import toml_value

CASES = int(os.environ.get("JIBSWAY_FUZZ_CASES", "300"))
pytestmark = [pytest.mark.filterwarnings("error"), pytest.mark.timeout(900)]

FUZZ = settings(
    max_examples=CASES,
    deadline=5000,
    derandomize=True,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)


@pytest.fixture(scope="module", autouse=True)
def _compiled(tmp_path_factory) -> None:
    """Compile the kernels once, so that the per-example deadline measures only the case."""
    out = tmp_path_factory.mktemp("warm") / "out"
    sets = ["duration=0.05", 'reference.shaper="zv"', "wind.enabled=true", 'wind.model="turbulent"']
    main(
        ["simulate", "/dev/null", "--out", str(out), "-q", *(a for s in sets for a in ("--set", s))]
    )


SHAPER_KEYS = [
    "reference.shaper",
    "reference.shaper_frequency",
    "reference.shaper_length",
    "reference.shaper_damping",
    "reference.shaper_tolerance",
    "reference.x.shaper",
    "reference.l.shaper_length",
    "reference.alpha.shaper_frequency",
    "reference.x.t_d",
]
WIND_KEYS = [
    "wind.speed",
    "wind.direction",
    "wind.turbulence_intensity",
    "wind.sigma",
    "wind.length_scale",
    "wind.f_max",
    "wind.air_density",
    "wind.payload_cd",
    "wind.payload_area",
    "wind.rope_cd",
    "wind.rope_diameter",
    "wind.start",
    "wind.seed",
    "wind.mean",
    "duration",
]
numbers = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-(10**20), max_value=10**20),
    st.sampled_from([0.0, -0.0, 1e-300, 5e-324, 1e300, 1e308, 0.02, 0.5, 1.0, 9.0, 60.0, 0.99]),
)
values = st.one_of(
    numbers,
    st.sampled_from(["zv", "zvd", "ei", "none", "zvdd", "", "turbulent", "force"]),
    st.booleans(),
    st.lists(numbers, max_size=2),
)


def check(capsys: pytest.CaptureFixture[str], out: Path, code: int, source: Path) -> None:
    err = capsys.readouterr().err
    event(f"exit status {code}")
    assert "Traceback" not in err and "Warning" not in err, err
    if code == 2:
        assert len(err.splitlines()) == 1 and err.startswith("jibsway: error:"), err
        # (a key a --set gave: the --set, then the file it applies to)
        assert (
            f"error: {source}: " in err
            or "error: --set: " in err
            or ("error: --set " in err and f" (on {source}): " in err)
        ), err
        assert not any((out / n).exists() for n in RUN_FILES)
    else:
        assert code == 0, (code, err)
        assert (out / COMPLETE_MARKER).is_file()


def _run(tmp: Path, base: str, overrides: list[tuple[str, object]], capsys) -> None:
    scen = tmp / "s.toml"
    scen.write_text(base)
    args = ["simulate", str(scen), "--out", str(tmp / "out"), "-q", "--no-view"]
    for key, value in overrides:
        try:
            text = toml_value(value)
        except (TypeError, ValueError):
            text = str(value)
        args += ["--set", f"{key}={text}"]
    check(capsys, tmp / "out", main(args), scen)


@FUZZ
@given(overrides=st.lists(st.tuples(st.sampled_from(SHAPER_KEYS), values), max_size=4))
def test_random_shaper_keys(tmp_path_factory, capsys, overrides):
    base = 'duration = 2.0\ndt = 0.01\n[reference]\nshaper = "zv"\n[reference.x]\nt_d = 1.0\n'
    _run(tmp_path_factory.mktemp("fz"), base, overrides, capsys)


@FUZZ
@given(overrides=st.lists(st.tuples(st.sampled_from(WIND_KEYS), values), max_size=4))
def test_random_turbulent_wind_keys(tmp_path_factory, capsys, overrides):
    base = 'duration = 0.5\ndt = 0.01\n[wind]\nenabled = true\nmodel = "turbulent"\nspeed = 9.0\n'
    _run(tmp_path_factory.mktemp("fz"), base, overrides, capsys)
