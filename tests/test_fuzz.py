"""Property-based fuzzing of scenario files and --set overrides through the real CLI.

Every case must end in one of two ways: refused (exit 2, one line naming the file and the
key) or a completed command (exit 0, a complete run folder).  Never a traceback, a hang or a
half-written folder.  The number of cases is set by the hypothesis profile below.
"""

from __future__ import annotations

import math
import os
import tomllib
from pathlib import Path

import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from jibsway.cli import main
from jibsway.output import COMPLETE_MARKER, RUN_FILES
from jibsway.scenario.toml_out import _value as toml_inline
from jibsway.scenario.toml_out import dumps

CASES = int(os.environ.get("JIBSWAY_FUZZ_CASES", "300"))

# Every example must finish well within this: a hang fails the case instead of the CI job.
pytestmark = [pytest.mark.filterwarnings("error"), pytest.mark.timeout(900)]


@pytest.fixture(scope="module", autouse=True)
def _compiled() -> None:
    """Compile the kernels once, so that the per-example deadline measures only the case."""
    for kind in ("pd", "rasmc", "smc", "lqr", "asrc", "none"):
        main(
            [
                "simulate",
                "/dev/null",
                "--out",
                "/tmp/jibsway-fuzz-warm",
                "-q",
                "--set",
                "duration=0.01",
                "--set",
                f'controller.kind="{kind}"',
            ]
        )


FUZZ = settings(
    max_examples=CASES,
    deadline=5000,
    derandomize=True,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)

KEYS = [
    "duration",
    "dt",
    "control_dt",
    "mode",
    "method",
    "seed",
    "plant.m",
    "plant.Mt",
    "plant.J0",
    "plant.g",
    "nominal.m",
    "initial.alpha",
    "initial.l",
    "initial.theta2",
    "initial.x_dot",
    "friction.enabled",
    "friction.x.f1",
    "friction.l.epsilon",
    "controller.kind",
    "controller.kp",
    "controller.k",
    "controller.law",
    "actuator.T_max",
    "actuator.Fx_rate",
    "sensor.delay",
    "sensor.noise.theta1",
    "limits.l_max",
    "events.swing",
    "reference.x.target",
    "reference.alpha.t_d",
    "reference.l.moves",
    "disturbance.parts",
    "disturbance.enabled",
    "bogus",
    "plant.bogus",
    "controller.bogus",
    "wind.enabled",
    "wind.mean",
    "wind.gust_rms",
    "wind.f_high",
    "sensor.quantization.x",
    "sensor.quantization.theta1",
    "friction.x.fs",
    "friction.alpha.vs",
]

scalars = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-(10**30), max_value=10**30),
    st.booleans(),
    st.text(max_size=12),
    st.sampled_from(
        [
            "nan",
            "inf",
            "-inf",
            "1e400",
            "rasmc",
            "pd",
            "none",
            "lqr",
            "smc",
            "asrc",
            "replay",
            "sampled",
            "continuous",
            "dop853",
            "warn",
            "stop",
        ]
    ),
    st.sampled_from([0.0, -0.0, 1e-300, 5e-324, 1e300, 0.001, 0.5, 2.0, 15.0, 45.0, 89.5]),
)
values = st.one_of(
    scalars,
    st.lists(scalars, max_size=6),
    st.dictionaries(st.text(max_size=6), scalars, max_size=3),
)


def toml_value(v: object) -> str:
    """A TOML rendering where possible; a raw (possibly invalid) string otherwise."""
    try:
        return toml_inline(v)
    except (TypeError, ValueError):
        return str(v)


def check(capsys: pytest.CaptureFixture[str], out: Path, code: int, source: Path) -> None:
    err = capsys.readouterr().err
    event(f"exit status {code}")  # the split shows in --hypothesis-show-statistics
    assert "Traceback" not in err and "Warning" not in err, err
    if code == 2:
        lines = [ln for ln in err.splitlines() if ln.startswith("jibsway: error:")]
        assert len(lines) == 1 and len(err.splitlines()) == 1, err
        # the line names where the input came from, then the key
        # (a key a --set gave: the --set, then the file it applies to)
        assert (
            f"error: {source}: " in err
            or "error: --set: " in err
            or ("error: --set " in err and f" (on {source}): " in err)
        ), err
        assert not any((out / n).exists() for n in RUN_FILES), "refused run left files"
        assert not (out / COMPLETE_MARKER).exists()
    else:
        assert code == 0, (code, err)
        for name in RUN_FILES:
            assert (out / name).is_file(), name
        assert (out / COMPLETE_MARKER).is_file()
        assert not list(out.glob(".jibsway-*")), "temporary folder left behind"


@FUZZ
@given(overrides=st.lists(st.tuples(st.sampled_from(KEYS), values), max_size=4))
def test_random_overrides(tmp_path_factory, capsys, overrides):
    tmp = tmp_path_factory.mktemp("fz")
    scen = tmp / "s.toml"
    scen.write_text("duration = 0.05\n")
    args = ["simulate", str(scen), "--out", str(tmp / "out"), "-q", "--no-view"]
    for key, value in overrides:
        args += ["--set", f"{key}={toml_value(value)}"]
    code = main(args)
    check(capsys, tmp / "out", code, scen)


tables = st.recursive(
    st.dictionaries(
        st.sampled_from([*KEYS, "m", "x", "l", "kind", "dof", "value"]), values, max_size=5
    ),
    lambda children: st.dictionaries(
        st.sampled_from(
            [
                "plant",
                "initial",
                "friction",
                "controller",
                "reference",
                "sensor",
                "limits",
                "events",
                "x",
                "noise",
            ]
        ),
        children,
        max_size=3,
    ),
    max_leaves=8,
)


@FUZZ
@given(doc=tables)
def test_random_documents(tmp_path_factory, capsys, doc):
    tmp = tmp_path_factory.mktemp("fz")
    scen = tmp / "s.toml"
    try:
        text = dumps({"duration": 0.05, **doc})
        tomllib.loads(text)
    except (TypeError, ValueError, tomllib.TOMLDecodeError):
        text = "duration = 0.05\n" + repr(doc)
    scen.write_text(text)
    code = main(["simulate", str(scen), "--out", str(tmp / "out"), "-q", "--no-view"])
    check(capsys, tmp / "out", code, scen)


@FUZZ
@given(data=st.binary(max_size=200))
def test_random_bytes(tmp_path_factory, capsys, data):
    tmp = tmp_path_factory.mktemp("fz")
    scen = tmp / "s.toml"
    scen.write_bytes(b"duration = 0.05\n" + data)
    code = main(["simulate", str(scen), "--out", str(tmp / "out"), "-q", "--no-view"])
    check(capsys, tmp / "out", code, scen)


@FUZZ
@given(
    rows=st.lists(
        st.tuples(
            st.floats(min_value=-1e3, max_value=1e3) | st.sampled_from([math.nan, math.inf]),
            st.floats(-50, 50),
            st.floats(-50, 50),
            st.floats(-50, 50),
        ),
        max_size=6,
    ),
    header=st.sampled_from(["t,T,Fx,Fl", "t,T,Fx", "T,t,Fx,Fl", ""]),
    encoding=st.sampled_from(["utf-8", "utf-8", "utf-8-sig", "utf-16", "utf-32", "latin-1"]),
    extra=st.sampled_from(["", "", "", "0,0,0," + "1" * 131_073, '0,0,0,"1', "9" * 400 + ",0,0,0"]),
)
def test_replay_csvs(tmp_path_factory, capsys, rows, header, encoding, extra):
    """Unsorted, duplicated or missing times, NaN, short rows, wrong headers; a byte-order
    mark, other encodings, a field over the csv module's limit, an open quote, a number
    beyond the float range."""
    tmp = tmp_path_factory.mktemp("fz")
    body = "".join(",".join(map(str, r)) + "\n" for r in rows)
    text = header + "\n" + body + (extra + "\n" if extra else "") + "# \xe9\n"
    (tmp / "d.csv").write_bytes(text.encode(encoding))
    scen = tmp / "s.toml"
    scen.write_text('duration = 0.05\n[controller]\nkind = "replay"\nfile = "d.csv"\n')
    code = main(["simulate", str(scen), "--out", str(tmp / "out"), "-q", "--no-view"])
    check(capsys, tmp / "out", code, scen)


BEYOND = ["9" * 400, "-" + "9" * 5000, "1e308", "-1.7976931348623157e308", "5e-324",
          "9223372036854775808", "[" * 40 + "]" * 40, "[" * 3000 + "]" * 3000,
          "{a=" * 900 + "1" + "}" * 900, "[1, [2, [3]]]"]  # fmt: skip
"""Value texts beyond the float range, TOML's 64-bit integers or Python's integer-string
limit, or nested past any scenario's depth and past Python's stack."""


@FUZZ
@given(
    placed=st.lists(
        st.tuples(st.sampled_from(KEYS), st.sampled_from(BEYOND), st.booleans()),
        min_size=1,
        max_size=3,
    ),
    control=st.sampled_from(["", "", "\n", "\r", "\x00", "\x1b"]),
)
def test_values_beyond_every_bound(tmp_path_factory, capsys, placed, control):
    """Each value in the file or in ``--set`` (a control character in a ``--set`` value
    too): refused in one line, never a traceback (an OverflowError, a RecursionError, the
    integer-string limit) or a value silently cut at a newline."""
    tmp = tmp_path_factory.mktemp("fz")
    scen = tmp / "s.toml"
    lines, args = ["duration = 0.05"], []
    for key, value, in_file in placed:
        if in_file:
            lines.append(f"{key} = {value}")  # a dotted key: TOML's plant.m = ...
        else:
            args += ["--set", f"{key}={value}{control}"]
    scen.write_text("\n".join(lines) + "\n")
    code = main(["simulate", str(scen), "--out", str(tmp / "out"), "-q", "--no-view", *args])
    check(capsys, tmp / "out", code, scen)


def test_special_paths(tmp_path, capsys):
    """A directory, an unreadable file, a replay path that leaves the folder."""
    cases = []
    cases.append(["simulate", str(tmp_path), "--out", str(tmp_path / "o1")])
    locked = tmp_path / "locked.toml"
    locked.write_text("duration = 0.05\n")
    locked.chmod(0)
    if os.geteuid() != 0:  # root reads anything
        cases.append(["simulate", str(locked), "--out", str(tmp_path / "o2")])
    sub = tmp_path / "case"
    sub.mkdir()
    (tmp_path / "outside.csv").write_text("t,T,Fx,Fl\n0,0,0,-9.8\n")
    (sub / "s.toml").write_text('[controller]\nkind = "replay"\nfile = "../outside.csv"\n')
    cases.append(["simulate", str(sub / "s.toml"), "--out", str(tmp_path / "o3")])
    for args in cases:
        assert main(args) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1, err
    assert "leaves the scenario's folder" in err
    # the same file named absolutely is the user's explicit choice
    (sub / "abs.toml").write_text(
        f'duration = 0.05\n[controller]\nkind = "replay"\nfile = "{tmp_path / "outside.csv"}"\n'
    )
    assert main(["simulate", str(sub / "abs.toml"), "--out", str(tmp_path / "o4"), "-q"]) == 0


plausible = st.fixed_dictionaries(
    {
        "controller.kind": st.sampled_from(
            ['"none"', '"pd"', '"rasmc"', '"smc"', '"lqr"', '"asrc"']
        ),
        "plant.m": st.floats(0.05, 20.0).map(repr),
        "plant.Mt": st.floats(0.5, 50.0).map(repr),
        "nominal.J0": st.floats(0.5, 50.0).map(repr),
        "initial.theta1": st.floats(-60.0, 60.0).map(repr),
        "initial.theta2": st.floats(-60.0, 60.0).map(repr),
        "initial.l": st.floats(0.05, 3.0).map(repr),
        "initial.x_dot": st.floats(-3.0, 3.0).map(repr),
        "mode": st.sampled_from(['"continuous"', '"sampled"']),
        "control_dt": st.sampled_from(["0.001", "0.005", "0.02"]),
        "actuator.Fx_max": st.sampled_from(["inf", "0.5", "5.0"]),
        "actuator.T_rate": st.sampled_from(["inf", "1.0"]),
        "sensor.noise.theta1": st.sampled_from(["0.0", "0.5"]),
        "sensor.delay": st.sampled_from(["0.0", "0.01"]),
        "friction.x.f1": st.floats(0.0, 20.0).map(repr),
        "friction.x.epsilon": st.floats(0.001, 1.0).map(repr),
    }
)


@settings(
    max_examples=max(20, CASES // 3),
    deadline=5000,
    derandomize=True,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(overrides=plausible)
def test_plausible_scenarios_complete_with_a_status(tmp_path_factory, capsys, overrides):
    """In-range but unusual crane set-ups: every one runs to a status, nothing raises."""
    import json

    tmp = tmp_path_factory.mktemp("fz")
    scen = tmp / "s.toml"
    scen.write_text("duration = 0.5\n")
    args = ["simulate", str(scen), "--out", str(tmp / "out"), "-q", "--no-view"]
    for key, value in overrides.items():
        args += ["--set", f"{key}={value}"]
    code = main(args)
    check(capsys, tmp / "out", code, scen)
    if code == 0:
        status = json.loads((tmp / "out" / "metrics.json").read_text())["status"]
        event(f"run {status}")
