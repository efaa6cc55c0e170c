"""The TOML writer (tomli-w): a resolved scenario reads back to the same scenario."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from jibsway.scenario import build, dumps, load
from jibsway.scenario.shipped import COMMANDS, listing
from jibsway.scenario.toml_out import NAN_REFUSED, toml_value

SCENARIOS = [s for s in listing() if s.command == "simulate"]
EXTRA = {  # keys the shipped files leave at their defaults: arrays of tables, moves, noise
    "disturbance": {
        "parts": [
            {"dof": "x", "kind": "sine", "amplitude": 0.5, "start": 1.0, "end": 3.0},
            {"dof": "theta1", "kind": "noise", "rms": 0.1, "end": 2.0},
        ]
    },
    "reference": {"x": {"moves": [{"target": 0.6, "t_d": 2.0}, {"target": 0.2, "t_d": 1.5}]}},
    "actuator": {"T_max": 5.0},
    "controller": {"kind": "lqr"},
}


@pytest.mark.parametrize("shipped", SCENARIOS, ids=[s.name for s in SCENARIOS])
def test_every_shipped_scenario_round_trips(shipped):
    sc = load(shipped.path)
    text = dumps(sc.resolved, header=f"resolved from {shipped.path}")
    assert text.startswith("# resolved from ")
    back = tomllib.loads(text)
    assert back == sc.resolved  # every number bit for bit (inf included), every string
    again = build(back, "<again>", shipped.path.parent)
    assert again.resolved == sc.resolved
    assert again.options == sc.options and again.seed == sc.seed
    assert repr(again.system) == repr(sc.system)


def test_arrays_of_tables_and_infinities_round_trip():
    sc = build(EXTRA)
    resolved = sc.resolved
    assert resolved["actuator"]["Fx_max"] == math.inf  # a default that is infinite
    assert resolved["disturbance"]["parts"][1]["end"] == 2.0
    back = tomllib.loads(dumps(resolved))
    assert back == resolved
    assert repr(build(back).system) == repr(sc.system)


def test_nan_is_refused_anywhere_inf_is_kept():
    for doc in ({"a": math.nan}, {"t": {"x": [1.0, math.nan]}}, {"p": [{"v": math.nan}]}):
        with pytest.raises(ValueError, match=NAN_REFUSED):
            dumps(doc)
    assert tomllib.loads(dumps({"a": math.inf, "b": -math.inf})) == {"a": math.inf, "b": -math.inf}
    with pytest.raises(ValueError, match=NAN_REFUSED):
        toml_value(math.nan)
    assert toml_value(math.nan, allow_nan=True) == "nan"
    with pytest.raises(TypeError):
        dumps({"a": object()})


def test_header_is_comments_only():
    text = dumps({"duration": 1.0}, header="line one\n\x1b[31mred\x00\nlast")
    assert text.splitlines()[:3] == ["# line one", "# ?[31mred?", "# last"]
    assert tomllib.loads(text) == {"duration": 1.0}


@settings(max_examples=300, deadline=None, derandomize=True)
@given(
    st.dictionaries(
        st.text(max_size=8),
        st.one_of(
            st.floats(allow_nan=False),
            st.integers(-(2**63), 2**63 - 1),
            st.text(max_size=12),
            st.lists(st.floats(allow_nan=False), max_size=4),
            st.dictionaries(st.text(max_size=4), st.floats(allow_nan=False), max_size=3),
        ),
        max_size=5,
    )
)
def test_any_table_reads_back_bit_for_bit(doc):
    back = tomllib.loads(dumps(doc))
    assert back == doc
    assert all(
        math.copysign(1.0, back[k]) == math.copysign(1.0, v)
        for k, v in doc.items()
        if isinstance(v, float)
    )  # -0.0 stays -0.0
    for v in doc.values():
        one = toml_value(v)
        assert "\n" not in one and tomllib.loads(f"v = {one}")["v"] == v


def test_spec_groups_are_not_scenarios():
    assert set(COMMANDS) == {"sweeps", "league", "tune", "identify"}
    assert {s.name.split("/")[0] for s in SCENARIOS} == {
        "paper",
        "effects",
        "gym",
        "cranes",
        "operator",
    }
    assert all(Path(s.path).is_file() for s in SCENARIOS)
