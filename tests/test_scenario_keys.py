"""The dotted-key parser of --set and the specs' key tables (jibsway.scenario.keys)."""

from __future__ import annotations

import importlib
import types

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from jibsway.cli import main
from jibsway.errors import InputError
from jibsway.scenario import apply_overrides, build, get_path, parse_key, parse_override
from jibsway.scenario.keys import dotted


@pytest.mark.parametrize(
    ("key", "path"),
    [
        ("plant.m", ["plant", "m"]),
        ("disturbance.parts.0.amplitude", ["disturbance", "parts", 0, "amplitude"]),
        (" plant . m ", ["plant", "m"]),  # spaces around dots, as TOML allows
        ('"odd key".x', ["odd key", "x"]),
        ("'a.b'.c", ["a.b", "c"]),  # a literal string: the dot is part of the name
        ('a."0"', ["a", "0"]),  # a quoted number is a table key, not an index
        ('"tab\\tkey"', ["tab\tkey"]),  # TOML's escapes in a basic string
        ("T_max-2", ["T_max-2"]),
    ],
)
def test_keys_parse_as_toml_reads_them(key, path):
    assert parse_key(key) == path


@pytest.mark.parametrize(
    ("key", "words"),
    [
        ("", "empty"),
        ("plant..m", "position 6"),
        (".m", "position 0"),
        ("plant.", "nothing"),
        ('"open.x', "unterminated"),
        ("plant.m x", "unexpected 'x'"),
        ("kp[0]", "'['"),
        ('"bad\\q"', "not a valid quoted key"),
    ],
)
def test_a_bad_key_is_refused_naming_it(key, words):
    with pytest.raises(InputError) as info:
        parse_key(key, "spec.toml")
    assert words in info.value.allowed and info.value.source == "spec.toml"
    assert info.value.key == (key.strip() or "(empty key)")


def test_an_equals_sign_inside_quotes_belongs_to_the_key():
    assert parse_override('"a=b".c=1') == (["a=b", "c"], 1)
    assert parse_override("controller.kp=[50, 50, 40]") == (["controller", "kp"], [50, 50, 40])
    assert parse_override("controller.kind=none") == (["controller", "kind"], "none")
    with pytest.raises(InputError, match="KEY=VALUE"):
        parse_override("plant.m")


def test_overrides_reach_array_elements_and_quoted_tables():
    doc = {"disturbance": {"parts": [{"dof": "x", "kind": "step", "amplitude": 1.0}]}}
    out = apply_overrides(doc, ["disturbance.parts.0.amplitude=2.5", '"plant".m=1.5'])
    assert out["disturbance"]["parts"][0]["amplitude"] == 2.5 and out["plant"]["m"] == 1.5
    assert doc["disturbance"]["parts"][0]["amplitude"] == 1.0  # a copy
    sc = build(out)
    assert sc.system.plant.m == 1.5 and sc.system.disturbance.parts[0].amplitude == 2.5
    assert get_path(sc.resolved, "reference.x.moves.0.target") == 0.8
    with pytest.raises(KeyError):
        get_path(sc.resolved, "reference.x.moves.5.target")
    with pytest.raises(InputError, match="no such array element"):
        apply_overrides(doc, ["disturbance.parts.3.amplitude=1"])


@settings(max_examples=200, deadline=None, derandomize=True)
@given(
    st.lists(st.one_of(st.text(min_size=0, max_size=6), st.integers(0, 99)), min_size=1, max_size=4)
)
def test_dotted_is_the_inverse_of_parse_key(path):
    assert parse_key(dotted(path)) == path


def test_command_line_errors_name_the_key(tmp_path, capsys):
    (tmp_path / "s.toml").write_text("duration = 0.05\n")
    code = main(["simulate", str(tmp_path / "s.toml"), "--out", str(tmp_path / "o"),
                 "--set", "plant..m=1"])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1
    assert err.startswith("jibsway: error: --set: plant..m: a part of the key is empty")
    spec = tmp_path / "spec.toml"
    spec.write_text('scenario = "s.toml"\ncontrollers = ["pd"]\n[set]\n"plant..m" = 1.0\n')
    assert main(["sweep", str(spec), "--out", str(tmp_path / "sw"), "-q"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"jibsway: error: {spec}: set.plant..m: a part of the key")


def test_the_module_is_a_module_and_load_is_the_function():
    import jibsway.scenario as scenario

    loader = importlib.import_module("jibsway.scenario.loader")
    assert isinstance(loader, types.ModuleType) and loader.load is scenario.load
    assert callable(scenario.load) and not isinstance(scenario.load, types.ModuleType)
    with pytest.raises(ModuleNotFoundError):
        importlib.import_module("jibsway.scenario.load")  # no module of that name
