"""Input bounds: numbers beyond what a float or a TOML integer holds, nesting that would
overflow the stack, control characters in ``--set``, replay CSVs that are huge, have a
huge field or another encoding, numpy scalars through the Python API, and checks that
were quadratic.  Each is refused in one line (exit 2) or read correctly, never a
traceback."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest

import jibsway
from jibsway.cli import main
from jibsway.errors import InputError


def refused(argv: list[str], capsys: pytest.CaptureFixture[str]) -> str:
    """The one line of a refused command (exit 2)."""
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.startswith("jibsway: error: ") and err.count("\n") == 1, err
    return err


def simulate(tmp_path: Path, text: str, *sets: str) -> list[str]:
    (tmp_path / "s.toml").write_text(text)
    argv = ["simulate", str(tmp_path / "s.toml"), "--out", str(tmp_path / "out"), "-q"]
    for s in sets:
        argv += ["--set", s]
    return [*argv, "--no-view"]


# ---------------------------------------- numbers


@pytest.mark.parametrize("digits", [400, 5000])
def test_an_integer_of_hundreds_or_thousands_of_digits_in_a_file(digits, tmp_path, capsys):
    """5000 digits raised ValueError (Python's integer-string limit) out of tomllib."""
    err = refused(simulate(tmp_path, f"duration = 0.02\n[plant]\nm = {'9' * digits}\n"), capsys)
    assert "64 bits" in err and "s.toml" in err


@pytest.mark.parametrize("digits", [25, 5000])
def test_an_integer_of_many_digits_in_set(digits, tmp_path, capsys):
    err = refused(simulate(tmp_path, "duration = 0.02\n", f"plant.m={'9' * digits}"), capsys)
    assert "plant.m" in err and "64 bits" in err


def test_an_array_index_of_thousands_of_digits_in_set(tmp_path, capsys):
    err = refused(
        simulate(tmp_path, "duration = 0.02\n", f"disturbance.parts.{'9' * 5000}=1"), capsys
    )
    assert "too large" in err


def test_a_vary_bound_beyond_the_float_range(tmp_path, capsys):
    """``uniform = [0, 1e400-as-an-integer]`` raised OverflowError in the [vary] check
    (an API override gets there without the file's integer check)."""
    (tmp_path / "base.toml").write_text("duration = 0.02\n")
    (tmp_path / "spec.toml").write_text(
        'scenario = "base.toml"\ncontrollers = ["pd"]\nsamples = 1\n'
        f'[vary]\n"plant.m" = {{ uniform = [0, {"9" * 400}] }}\n'
    )
    err = refused(["sweep", str(tmp_path / "spec.toml"), "--out", str(tmp_path / "o")], capsys)
    assert "vary" in err or "64 bits" in err
    from jibsway.scenario.vary import Vary

    with pytest.raises(InputError, match="float range"):
        Vary.from_table({"plant.m": {"uniform": [0, 10**400]}})


def test_a_league_cost_beyond_the_float_range():
    from jibsway.league.spec import _number

    with pytest.raises(InputError, match=r"cost\.cap"):
        _number("cost.cap", 10**400, 0.0, strict=True)


@pytest.mark.parametrize("f_max", ["1e308", "1.7976931348623157e308", "5e-324", "1e-3"])
def test_a_turbulent_wind_f_max_that_overflows_the_record(f_max, tmp_path, capsys):
    """1e308 Hz raised OverflowError (an infinite sample count), 5e-324 Hz ValueError (an
    empty record), both after every check had passed."""
    text = (
        'duration = 0.02\n[wind]\nenabled = true\nmodel = "turbulent"\nspeed = 5.0\n'
        f"f_max = {f_max}\n"
    )
    err = refused(simulate(tmp_path, text), capsys)
    assert "wind.f_max" in err and "Hz" in err


# ---------------------------------------- nesting


@pytest.mark.parametrize(
    "value", ["[" * 3000 + "]" * 3000, "{a=" * 600 + "1" + "}" * 600, "[" * 40 + "]" * 40]
)
def test_deep_nesting_in_a_file(value, tmp_path, capsys):
    """A RecursionError out of tomllib (or, at 40 levels, nothing refused)."""
    err = refused(simulate(tmp_path, f"duration = 0.02\nx = {value}\n"), capsys)
    assert "nested more than" in err


@pytest.mark.parametrize("value", ["[" * 3000 + "]" * 3000, "{a=" * 600 + "1" + "}" * 600])
def test_deep_nesting_in_set(value, tmp_path, capsys):
    err = refused(simulate(tmp_path, "duration = 0.02\n", f"plant.m={value}"), capsys)
    assert "plant.m" in err and "nested more than" in err


def test_a_key_of_thousands_of_parts_in_set(tmp_path, capsys):
    """``--set a.a.a...`` made a table thousands deep: a RecursionError in the copy."""
    err = refused(simulate(tmp_path, "duration = 0.02\n", "a" + ".a" * 3000 + "=1"), capsys)
    assert "parts" in err


def test_deep_nesting_in_a_spec(tmp_path, capsys):
    (tmp_path / "base.toml").write_text("duration = 0.02\n")
    (tmp_path / "spec.toml").write_text(
        'scenario = "base.toml"\ncontrollers = ["pd"]\n[set]\n"plant.m" = '
        + "[" * 3000
        + "]" * 3000
        + "\n"
    )
    err = refused(["sweep", str(tmp_path / "spec.toml"), "--out", str(tmp_path / "o")], capsys)
    assert "spec.toml" in err and "nested more than" in err


# ---------------------------------------- control characters in --set


@pytest.mark.parametrize("sep", ["\n", "\r", "\x00", "\x1b", "\x7f"])
def test_a_control_character_in_one_set_value(sep, tmp_path, capsys):
    """``--set "plant.m=2<newline>bogus=3"`` set plant.m and silently dropped the rest."""
    err = refused(simulate(tmp_path, "duration = 0.02\n", f"plant.m=2{sep}bogus=3"), capsys)
    assert "plant.m" in err and "control character" in err


def test_a_tab_in_a_set_value_is_whitespace():
    from jibsway.scenario.keys import parse_override

    assert parse_override("plant.m=\t2.5\t") == (["plant", "m"], 2.5)


# ---------------------------------------- replay CSVs


def replay(tmp_path: Path, content: bytes) -> list[str]:
    (tmp_path / "d.csv").write_bytes(content)
    text = 'duration = 0.02\n[controller]\nkind = "replay"\nfile = "d.csv"\n'
    return simulate(tmp_path, text)


def test_a_replay_field_over_the_csv_limit(tmp_path, capsys):
    """A field of 131,073 characters raised ``_csv.Error: field larger than field limit``."""
    argv = replay(tmp_path, b"t,T,Fx,Fl\n0,0,0," + b"1" * 131_073 + b"\n")
    err = refused(argv, capsys)
    assert "line 2" in err and "131,072" in err


def test_a_replay_with_an_open_quote(tmp_path, capsys):
    err = refused(replay(tmp_path, b't,T,Fx,Fl\n0,0,0,"' + b"1" * 200_000), capsys)
    assert "controller.file" in err


def test_a_replay_with_a_byte_order_mark_reads(tmp_path):
    from jibsway.controllers.replay import read_replay_csv

    (tmp_path / "d.csv").write_bytes(b"\xef\xbb\xbft,T,Fx,Fl\r\n0,1,2,-9.8\r\n0.5,3,4,5\r\n")
    table = read_replay_csv(tmp_path / "d.csv")
    np.testing.assert_array_equal(table, [[0, 1, 2, -9.8], [0.5, 3, 4, 5]])


@pytest.mark.parametrize(
    ("encoding", "said"), [("utf-16", "UTF-16"), ("utf-32", "UTF-32"), ("latin-1", "not UTF-8")]
)
def test_a_replay_in_another_encoding(encoding, said, tmp_path, capsys):
    err = refused(replay(tmp_path, "t,T,Fx,Fl\n0,0,0,-9.8\n# é\n".encode(encoding)), capsys)
    assert said in err and "UTF-8" in err


def test_an_oversized_replay_is_refused_from_its_size(tmp_path, capsys):
    """A replay over the documented maximum is refused from its size, before any read (a
    900 MB file was read whole and held as strings: 5.7 GB)."""
    from jibsway.controllers.replay import MAX_REPLAY_BYTES

    argv = replay(tmp_path, b"t,T,Fx,Fl\n")
    with (tmp_path / "d.csv").open("r+b") as fh:
        fh.truncate(MAX_REPLAY_BYTES + 1)  # sparse: nothing is written
    err = refused(argv, capsys)
    assert f"{MAX_REPLAY_BYTES:,}" in err


# ---------------------------------------- numpy scalars through the Python API


NUMPY_OVERRIDES = {
    "duration": np.float32(0.5),
    "plant.m": np.float16(0.75),
    "seed": np.int64(7),
    "initial.alpha": np.int8(20),
    "initial.l": np.uint16(1),
    "friction.enabled": np.bool_(False),
    "initial.x": np.array(0.4),
    "controller.kind": np.str_("pd"),
}


def test_numpy_scalars_are_numbers_in_overrides():
    """``np.float32`` and ``np.int64`` were "must be a number, got float32"; ``np.bool_``
    "must be true or false"."""
    sc = jibsway.load("paper/fig2", overrides=NUMPY_OVERRIDES)
    assert sc.options.duration == 0.5
    assert sc.system.plant.m == 0.75
    assert sc.resolved["seed"] == 7 and type(sc.resolved["seed"]) is int
    assert sc.resolved["initial"]["alpha"] == 20.0
    assert sc.resolved["friction"]["enabled"] is False
    result = jibsway.simulate(sc)
    assert result.t[-1] == pytest.approx(0.5)


def test_numpy_arrays_in_overrides_are_lists():
    over = {"controller.kind": "pd", "controller.kp": np.array([1.0, 2.0, 3.0])}
    sc = jibsway.load("paper/fig2", overrides=over)
    assert sc.resolved["controller"]["kp"] == [1.0, 2.0, 3.0]


@pytest.mark.parametrize(
    ("value", "said"),
    [(np.complex128(1), "must be a number"), (np.float64("nan"), "NaN"),
     (np.bool_(True), "must be a number"), (10**400, "64 bits")],
)  # fmt: skip
def test_numpy_values_that_are_not_finite_numbers(value, said):
    with pytest.raises(InputError, match=said):
        jibsway.load("paper/fig2", overrides={"plant.m": value})


def test_a_self_containing_override_is_refused():
    loop: list = []
    loop.append(loop)
    with pytest.raises(InputError, match="nests"):
        jibsway.load("paper/fig2", overrides={"plant.m": loop})


# ---------------------------------------- linear checks (a generous hang bound, no speed)


@pytest.mark.timeout(300)
def test_a_sweep_with_20000_set_and_vary_keys_finishes(tmp_path, capsys):
    """Every controller ``set`` key was compared with every ``[vary]`` key: 5,000 of each
    took 29 s, 20,000 about 8 minutes, 100,000 hours."""
    n = 20_000
    sets = ", ".join(f'"plant.k{i}" = 1' for i in range(n))
    vary = "\n".join(f'"k{i}" = {{ uniform = [0, 1] }}' for i in range(n))
    (tmp_path / "base.toml").write_text("duration = 0.02\n")
    (tmp_path / "spec.toml").write_text(
        f'scenario = "base.toml"\ncontrollers = [{{ kind = "pd", set = {{ {sets} }} }}]\n'
        f"samples = 1\n[vary]\n{vary}\n"
    )
    started = time.monotonic()
    refused(["sweep", str(tmp_path / "spec.toml"), "--out", str(tmp_path / "o")], capsys)
    assert time.monotonic() - started < 60


@pytest.mark.timeout(300)
def test_a_replay_header_of_100000_columns_finishes(tmp_path, capsys):
    cols = ",".join(f"c{i}" for i in range(100_000))
    argv = replay(tmp_path, f"t,T,Fx,Fl,{cols}\n0,0,0,0\n".encode())
    started = time.monotonic()
    err = refused(argv, capsys)
    assert time.monotonic() - started < 60
    assert "header line" in err


def test_key_overlaps_are_found():
    from jibsway.scenario.keys import KeyIndex

    index = KeyIndex(["plant.m", "disturbance.parts.0.rms", '"a.b".c'])
    assert index.overlap("plant.m") == "plant.m"
    assert index.overlap("plant") == "plant.m"  # holds it
    assert index.overlap("plant.m.x") == "plant.m"  # lies under it
    assert index.overlap("disturbance.parts") == "disturbance.parts.0.rms"
    assert index.overlap("plant.M") is None
    assert index.overlap("a") is None  # "a.b" is one part
    assert index.overlap('"a.b"') == '"a.b".c'
