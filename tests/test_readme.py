"""The README stays short and true: its quick start is what CI runs, its commands are the
CLI's, its examples run on real keys and files, and its links point at pages that exist."""

from __future__ import annotations

import re
import shlex
import tomllib
from pathlib import Path

import pytest

from jibsway.cli import make_parser
from jibsway.errors import InputError
from jibsway.scenario import build, load

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()
MAX_LINES = 300


def section(title: str) -> str:
    return README.split(f"\n## {title}\n", 1)[1].split("\n## ", 1)[0]


def subcommands() -> set[str]:
    parser = make_parser()
    (sub,) = [a for a in parser._actions if a.dest == "command"]  # argparse's subparsers
    return set(sub.choices)


def test_the_readme_is_at_most_300_lines():
    assert len(README.splitlines()) <= MAX_LINES


def quick_start_commands() -> list[str]:
    block = re.search(r"```sh\n(.*?)```", section("Quick start"), re.S)
    assert block is not None
    return [ln for ln in block.group(1).splitlines() if ln.strip()]


def test_quick_start_has_exactly_two_commands_and_ci_runs_the_test_one():
    commands = quick_start_commands()
    assert commands == [
        "pip install . && jibsway reproduce --out runs/paper",
        'pip install ".[test]" && pytest',
    ]
    assert commands[1] in (ROOT / ".ci" / "run").read_text()
    example = README.split("To run a single scenario instead, use\n`jibsway simulate ", 1)[1]
    assert (ROOT / example.split()[0]).is_file()


def test_the_command_list_is_the_clis():
    block = re.search(r"```\n(.*?)```", section("Commands"), re.S)
    assert block is not None
    listed = [ln.split()[1] for ln in block.group(1).splitlines() if ln.startswith("jibsway ")]
    assert len(listed) == len(set(listed))
    assert set(listed) == subcommands()


def test_every_jibsway_command_shown_names_a_real_subcommand():
    blocks = "\n".join(re.findall(r"```\w*\n(.*?)```", README, re.S))
    shown = re.findall(r"^jibsway ([a-z-]+)", blocks, re.M)
    shown += re.findall(r"`jibsway ([a-z-]+)", README)
    assert shown and set(shown) <= subcommands() | {"SUBCOMMAND"}


def test_the_simulate_examples_set_real_keys(tmp_path):
    block = re.search(r"```sh\n(.*?)```", section("Examples").split("### simulate", 1)[1], re.S)
    assert block is not None
    for line in block.group(1).splitlines():
        argv = shlex.split(line)
        assert argv[:2] == ["jibsway", "simulate"]
        overrides = [argv[i + 1] for i, a in enumerate(argv) if a == "--set"]
        load(argv[2] if not argv[2].startswith("examples") else str(ROOT / argv[2]), overrides)


def test_the_python_example_runs(capsys):
    code = re.search(r"```python\n(.*?)```", section("Examples"), re.S)
    assert code is not None
    ns: dict = {}
    exec(compile(code.group(1), "README.md (Examples)", "exec"), ns)
    assert ns["result"].status.name == "COMPLETED"
    assert capsys.readouterr().out == "Status.COMPLETED completed\n"


def test_the_sweep_example_is_an_abridged_shipped_spec():
    block = section("Examples").split("### sweep", 1)[1]
    shown = re.search(r"```toml\n# (scenarios/sweeps/\S+) \(abridged\)\n(.*?)```", block, re.S)
    assert shown is not None
    shipped = tomllib.loads((ROOT / shown.group(1)).read_text())
    example = tomllib.loads(shown.group(2))
    for key, value in example.items():
        if key == "controllers":
            assert set(value) <= {c for c in shipped[key] if isinstance(c, str)}
        elif isinstance(value, dict):
            assert value.items() <= shipped[key].items(), key
        else:
            assert shipped[key] == value, key
    name = Path(shown.group(1)).with_suffix("").as_posix().removeprefix("scenarios/")
    assert f"jibsway sweep {name} " in block


def test_the_error_line_is_what_the_loader_prints():
    lines = re.findall(r"jibsway: error: (s\.toml: .*)", README)
    assert lines == ["s.toml: plant.m: must be > 0, got -3"]
    with pytest.raises(InputError) as err:
        build({"plant": {"m": -3}}, "s.toml")
    assert err.value.line() == lines[0]


def test_the_extras_named_exist():
    extras = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"][
        "optional-dependencies"
    ]
    line = README.split("Optional extras: ", 1)[1].split(": `pip", 1)[0]
    named = re.findall(r"`([a-z]+)`", line)
    assert named and set(named) <= set(extras)


def test_every_link_points_at_a_file_and_every_site_page_is_linked():
    links = re.findall(r"\]\((docs/[^)#]+)(?:#[^)]*)?\)", README)
    assert links
    missing = [link for link in links if not (ROOT / link).is_file()]
    assert not missing, missing
    pages = {
        p.relative_to(ROOT).as_posix()
        for p in (ROOT / "docs").rglob("*.md")
        if "api" not in p.relative_to(ROOT / "docs").parts
    }
    pages -= {"docs/index.md"}  # the site's home repeats the README's overview
    assert pages <= set(links), sorted(pages - set(links))
