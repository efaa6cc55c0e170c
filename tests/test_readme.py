"""The README stays true: quick start, scenario reference and CI agree with the code."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

from jibsway.scenario import build

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def quick_start_commands() -> list[str]:
    section = README.split("## Quick start", 1)[1]
    block = re.search(r"```sh\n(.*?)```", section, re.S)
    assert block is not None
    return [ln for ln in block.group(1).splitlines() if ln.strip()]


def test_quick_start_has_exactly_two_commands_and_ci_runs_the_test_one():
    commands = quick_start_commands()
    assert len(commands) == 2
    assert "jibsway reproduce --out" in commands[0]
    assert "pytest" in commands[1]
    assert commands[1] in (ROOT / ".ci" / "run").read_text()
    example = README.split("To run a single scenario instead, use\n`jibsway simulate ", 1)[1]
    assert (ROOT / example.split()[0]).is_file()


def keys(table: dict, prefix: str = "") -> set[str]:
    out = set()
    for k, v in table.items():
        if isinstance(v, dict):
            out |= keys(v, f"{prefix}{k}.")
        elif isinstance(v, list) and v and isinstance(v[0], dict):
            for item in v:
                out |= keys(item, f"{prefix}{k}.")
        else:
            out.add(f"{prefix}{k}")
    return out


def test_every_scenario_key_is_in_the_reference():
    reference = README.split("## Scenario reference", 1)[1].split("\n## ", 1)[0]
    resolved = build(
        {
            "disturbance": {
                "parts": [
                    {"dof": "x", "kind": k} for k in ("constant", "step", "sine", "pulse", "noise")
                ]
            }
        }
    ).resolved
    missing = [k for k in sorted(keys(resolved)) if f"`{k.rsplit('.', 1)[-1]}`" not in reference]
    assert not missing, missing
    for table in (
        "[plant]",
        "[nominal]",
        "[initial]",
        "[friction]",
        "[disturbance]",
        "[reference]",
        "[controller]",
        "[actuator]",
        "[sensor]",
        "[limits]",
        "[events]",
    ):
        assert table in reference


def test_documented_defaults_match_the_code():
    d = build({}).resolved
    assert d["duration"] == 15.0 and d["dt"] == 0.001 and d["mode"] == "continuous"
    assert [d["friction"][a]["f1"] for a in ("alpha", "x", "l")] == [2.0, 4.0, 2.0]
    assert d["controller"]["kp"] == [40.0, 40.0, 40.0] and d["controller"]["kd"] == [
        30.0,
        20.0,
        10.0,
    ]
    assert d["initial"]["alpha"] == 15.0 and d["reference"]["alpha"]["moves"][0]["target"] == 45.0
    assert tomllib.loads((ROOT / "examples" / "quickstart.toml").read_text())["duration"] == 15.0


def test_the_readmes_error_lines_are_what_the_loader_prints():
    import pytest

    from jibsway.errors import InputError

    cases = {
        "plant.m": {"plant": {"m": -3}},
        "friction.x.epsilon": {"friction": {"x": {"epsilon": 0}}},
        "control_dt": {"control_dt": 0.0015},
    }
    lines = re.findall(r"jibsway: error: (s\.toml: .*)", README)
    assert len(lines) == len(cases)
    for line in lines:
        key = line.split(": ")[1]
        with pytest.raises(InputError) as err:
            build(cases[key], "s.toml")
        assert err.value.line() == line


def test_the_gymnasium_example_runs(capsys):
    block = README.split("## Gymnasium", 1)[1]
    code = re.search(r"```python\n(.*?)```", block, re.S)
    assert code is not None
    exec(compile(code.group(1), "README.md (Gymnasium)", "exec"), {})
    assert capsys.readouterr().out.startswith("return ")


def test_the_sweep_example_is_the_shipped_file():
    block = README.split("## Sweeps", 1)[1]
    shown = re.search(r"```toml\n# (scenarios/sweeps/\S+)\n(.*?)```", block, re.S)
    assert shown is not None
    shipped = tomllib.loads((ROOT / shown.group(1)).read_text())
    assert tomllib.loads(shown.group(2)) == {k: v for k, v in shipped.items() if k != "description"}
