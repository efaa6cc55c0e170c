"""The site's pages stay true: the scenario reference lists every key with the code's
defaults, the examples on the pages run, their error lines are what the code prints, and
the architecture page's layers and module map are the package's."""

from __future__ import annotations

import ast
import re
import tomllib
from pathlib import Path

import pytest

import jibsway
from jibsway.errors import InputError
from jibsway.scenario import build

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
PACKAGE = Path(jibsway.__file__).resolve().parent


def page(name: str) -> str:
    return (DOCS / name).read_text()


# --- the scenario reference ----------------------------------------------------------------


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


def every_kind() -> dict:
    """A scenario whose resolved form holds every disturbance kind's keys, the end
    buffers', a speed-mode drive train's, the operator references' and the elastic rope's."""
    kinds = ("constant", "step", "sine", "pulse", "noise")
    return {
        "disturbance": {"parts": [{"dof": "x", "kind": k} for k in kinds]},
        "events": {"trolley_range": "buffer", "rope_length": "buffer"},
        "drives": {a: {"mode": "speed", "kp": 1.0} for a in ("alpha", "x", "l")},
        "reference": {"x": {"operator": {"speed": 0.2, "hold": 2.0}}, "l": {"speeds": [[0, 0]]}},
        "controller": {"kind": "operator"},
        "rope": {"model": "elastic", "stiffness_EA": 1e4, "drum_mass": 1.0},
    }


def test_every_scenario_key_is_in_the_reference():
    reference = page("reference/scenario.md")
    resolved = build(every_kind()).resolved
    missing = [k for k in sorted(keys(resolved)) if f"`{k.rsplit('.', 1)[-1]}`" not in reference]
    assert not missing, missing
    tables = {k.split(".", 1)[0] for k in keys(resolved) if "." in k}
    absent = [t for t in sorted(tables) if f"[{t}]" not in reference]
    assert not absent, absent


def test_the_references_tables_are_the_scenarios():
    """Every ``[table]`` the reference documents is one a scenario has."""
    named = set(re.findall(r"`\[([a-z_]+)\]`", page("reference/scenario.md")))
    tables = {k.split(".", 1)[0] for k in keys(build(every_kind()).resolved) if "." in k}
    assert named and named <= tables | {"set", "vary"}, sorted(named - tables)


def test_documented_defaults_match_the_code():
    d = build({}).resolved
    reference = page("reference/scenario.md")
    top = dict(re.findall(r"^\| `(\w+)` \| ([^|]+?) \|", reference.split("[plant]")[0], re.M))
    assert float(top["duration"]) == d["duration"] == 15.0
    assert float(top["dt"]) == d["dt"]
    assert top["mode"] == f'`"{d["mode"]}"`' and top["method"] == f'`"{d["method"]}"`'
    assert int(top["seed"]) == d["seed"]
    assert [d["friction"][a]["f1"] for a in ("alpha", "x", "l")] == [2.0, 4.0, 2.0]
    assert "| `f1` | 2.0 / 4.0 / 2.0 |" in reference
    assert d["controller"]["kp"] == [40.0, 40.0, 40.0]
    assert d["controller"]["kd"] == [30.0, 20.0, 10.0]
    assert "`kp` = [40.0, 40.0, 40.0], `kd` = [30.0, 20.0, 10.0]" in reference
    assert d["initial"]["alpha"] == 15.0 and d["reference"]["alpha"]["moves"][0]["target"] == 45.0
    assert tomllib.loads((ROOT / "examples" / "quickstart.toml").read_text())["duration"] == 15.0


# --- examples and error lines on the pages -----------------------------------------------


def test_the_error_lines_of_the_command_page_are_what_the_loader_prints():
    cases = {
        "plant.m": {"plant": {"m": -3}},
        "friction.x.epsilon": {"friction": {"x": {"epsilon": 0}}},
        "control_dt": {"control_dt": 0.0015},
    }
    lines = re.findall(r"jibsway: error: (s\.toml: .*)", page("commands/index.md"))
    assert len(lines) == len(cases)
    for line in lines:
        key = line.split(": ")[1]
        with pytest.raises(InputError) as err:
            build(cases[key], "s.toml")
        assert err.value.line() == line


def test_the_gymnasium_example_runs(capsys):
    pytest.importorskip("gymnasium")
    code = re.search(r"```python\n(.*?)```", page("guide/gym.md"), re.S)
    assert code is not None
    exec(compile(code.group(1), "docs/guide/gym.md", "exec"), {})
    assert capsys.readouterr().out.startswith("return ")


def test_the_sweep_example_is_the_shipped_file():
    shown = re.search(
        r"```toml\n# (scenarios/sweeps/\S+)\n(.*?)```", page("commands/sweep.md"), re.S
    )
    assert shown is not None
    shipped = tomllib.loads((ROOT / shown.group(1)).read_text())
    assert tomllib.loads(shown.group(2)) == {k: v for k, v in shipped.items() if k != "description"}


def test_the_command_pages_are_the_clis_subcommands():
    from jibsway.cli import make_parser

    (sub,) = [a for a in make_parser()._actions if a.dest == "command"]
    pages = {p.stem for p in (DOCS / "commands").glob("*.md")} - {"index"}
    assert pages == set(sub.choices)
    listed = re.findall(r"^jibsway ([a-z-]+)", page("commands/index.md"), re.M)
    assert set(listed) - {"--version"} == set(sub.choices)


def test_the_pages_name_no_issue_numbers_or_history():
    words = re.compile(
        r"\b(issue \d+|issue's|this round|last session|this session|the previous run|"
        r"as before|was already|no longer)\b",
        re.I,
    )
    hits = [
        f"{p.relative_to(DOCS)}: {m.group(0)}"
        for p in sorted(DOCS.rglob("*.md"))
        for m in words.finditer(p.read_text())
    ]
    assert not hits, hits


# --- the architecture page -----------------------------------------------------------------


def layers() -> dict[str, int]:
    """The architecture page's layer table: module or package path -> layer number."""
    table = page("architecture.md").split("## Layers", 1)[1].split("\n## ", 1)[0]
    out = {}
    for number, cell in re.findall(r"^\| (\d+) \| \w+ \| (.+) \|$", table, re.M):
        for name in re.findall(r"`([^`]+)`", cell):
            out[name] = int(number)
    return out


def layer_of(rel: str, table: dict[str, int]) -> int:
    """The layer of the module at ``rel`` (a path under the package): the row of its
    top-level package, or its own row when it is a module of the package root."""
    top = rel.split("/", 1)[0]
    return table[f"{top}/"] if "/" in rel else table[rel]


def modules() -> list[str]:
    return sorted(p.relative_to(PACKAGE).as_posix() for p in PACKAGE.rglob("*.py"))


def module_file(path: list[str]) -> str | None:
    """The file under the package of the module at dotted ``path`` (``[]``: the root), or
    None when it names no module of the package (a name inside a module, or nothing)."""
    joined = "/".join(path)
    if path and (PACKAGE / f"{joined}.py").is_file():
        return f"{joined}.py"
    if (PACKAGE / joined / "__init__.py").is_file():
        return f"{joined}/__init__.py" if path else "__init__.py"
    return None


def imported(rel: str) -> set[str]:
    """The package modules (paths under the package) that module ``rel`` imports: every
    ``import`` and ``from ... import`` statement in it, at module level, inside functions
    or under ``TYPE_CHECKING``, relative or absolute.

    ``from p import name`` is an edge to the submodule ``p/name`` when there is one, else
    to ``p`` (whose body defines or re-exports ``name``); the parent packages a module
    implies are not edges of their own.  ``from jibsway import __version__`` is no edge:
    the root sets ``__version__`` before it imports anything of the package, and it is the
    one name every layer may take from it.  A name computed at run time
    (``importlib.import_module``) is not seen.
    """
    parts = rel.split("/")[:-1]
    out = set()
    for node in ast.walk(ast.parse((PACKAGE / rel).read_text())):
        if isinstance(node, ast.Import):
            for alias in node.names:
                dotted = alias.name.split(".")
                if dotted[0] == "jibsway" and (target := module_file(dotted[1:])):
                    out.add(target)
            continue
        if not isinstance(node, ast.ImportFrom):
            continue
        module = node.module.split(".") if node.module else []
        if node.level:
            path = parts[: len(parts) - node.level + 1] + module
        elif module[:1] == ["jibsway"]:
            path = module[1:]
        else:
            continue
        if not path and all(alias.name == "__version__" for alias in node.names):
            continue
        for alias in node.names:
            target = module_file([*path, alias.name]) or module_file(path)
            if target:
                out.add(target)
    return out


def test_every_module_has_a_layer_and_every_row_exists():
    table = layers()
    assert len(set(table.values())) == 8
    # a package takes one layer whole: a row names a package or a module of the root
    inside = [name for name in table if "/" in name.rstrip("/")]
    assert not inside, inside
    for name in table:
        assert (PACKAGE / name).exists(), name
    for rel in modules():
        layer_of(rel, table)  # a KeyError names a module the page does not place


def test_imports_go_down_the_layers():
    table = layers()
    up = []
    for rel in modules():
        mine = layer_of(rel, table)
        for target in imported(rel):
            if layer_of(target, table) > mine:
                up.append(f"{rel} ({mine}) imports {target} ({layer_of(target, table)})")
    assert not up, up


def test_the_root_gives_only_its_version_to_the_layers():
    names = set()
    for rel in modules():
        if rel == "__init__.py":
            continue
        parts = rel.split("/")[:-1]
        for node in ast.walk(ast.parse((PACKAGE / rel).read_text())):
            root = isinstance(node, ast.ImportFrom) and node.level == len(parts) + 1
            if root and node.module is None:  # a module of the package is no name of it
                names |= {
                    a.name
                    for a in node.names
                    if not (PACKAGE / f"{a.name}.py").is_file() and not (PACKAGE / a.name).is_dir()
                }
    assert names <= {"__version__"}, names


def test_the_module_map_names_every_module_and_only_real_ones():
    text = page("architecture.md").split("## Module map", 1)[1]
    block = re.search(r"```\n(.*?)```", text, re.S)
    assert block is not None
    named, folder = set(), ""
    for line in block.group(1).splitlines()[1:]:
        head = line[:16].strip()
        if head.endswith("/"):
            folder = head
        elif head:
            folder = ""
            named.add(head)
        for name in re.findall(r"\b(\w+\.py)\b", line[16:] if head else line):
            named.add(f"{folder}{name}")
    real = {m for m in modules() if not m.endswith("__init__.py")}
    assert not named - real, sorted(named - real)
    assert not real - named, sorted(real - named)


def test_the_named_modules_of_the_recipes_exist():
    text = page("architecture.md").split("## Adding a controller", 1)[1].split("## Module map")[0]
    for name in set(re.findall(r"`((?:\w+/)+\w+\.py)`", text)):
        where = ROOT / name if name.startswith("tests/") else PACKAGE / name
        assert where.is_file(), name


def test_every_option_a_command_page_names_is_the_commands():
    """``--option`` on a command's page is an option of that subcommand (or of another
    command the page names beside it, as ``jibsway X --opt`` in an example)."""
    from jibsway.cli import make_parser

    (sub,) = [a for a in make_parser()._actions if a.dest == "command"]
    options = {
        name: {s for a in parser._actions for s in a.option_strings}
        for name, parser in sub.choices.items()
    }
    everyone = set().union(*options.values())
    wrong = []
    for name, known in options.items():
        text = page(f"commands/{name}.md")
        usage = re.search(r"```\n(jibsway .*?)```", text, re.S)
        assert usage is not None and usage.group(1).startswith(f"jibsway {name}"), name
        for opt in set(re.findall(r"(?<![\w-])(--[a-z][a-z-]+)", usage.group(1))):
            if opt not in known:
                wrong.append(f"{name} (usage): {opt}")
        for opt in set(re.findall(r"(?<![\w-])(--[a-z][a-z-]+)", text)) - everyone:
            wrong.append(f"{name}: {opt}")
    assert not wrong, wrong


def leaves(table: object, out: dict[str, list] | None = None) -> dict[str, list]:
    """Every scalar of a resolved table by its own name, through its sub-tables."""
    out = {} if out is None else out
    if isinstance(table, dict):
        for k, v in table.items():
            if isinstance(v, dict):
                leaves(v, out)
            else:
                out.setdefault(k, []).append(v)
    return out


def shown_value(text: str) -> object:
    """A default as the reference writes it: numbers (``a / b / c`` per axis), booleans,
    quoted strings; None for prose."""
    text = text.strip().strip("`")
    if text in ("true", "false"):
        return text == "true"
    if re.fullmatch(r'"[^"]*"', text):
        return text.strip('"')
    try:
        return [float(part) for part in text.split(" / ")]
    except ValueError:
        return None


def test_the_defaults_the_reference_shows_are_the_codes():
    """Each ``| `key` | default |`` row and ``` `key` = value ``` of a table's paragraph
    equals the resolved default scenario's value for that key."""
    resolved = build({}).resolved
    reference = page("reference/scenario.md").split("Top level:", 1)[1]
    segments = re.split(r"\n(?=`\[)", reference)
    checked, wrong = 0, []
    for segment in segments:
        m = re.match(r"`\[(\w+)\]`", segment)
        if m and m.group(1) == "disturbance":
            continue  # the parts' table has its own layout (applies-to column)
        if m:
            found = leaves(resolved[m.group(1)])
        else:  # the top level's own keys
            found = {k: [v] for k, v in resolved.items() if not isinstance(v, dict)}
        pairs = re.findall(r"^\| `(\w+)` \| ([^|]+) \|", segment, re.M)
        pairs += re.findall(r"`(\w+)` = (`?\"[^\"]*\"`?|[-\d.e]+|true|false)(?![\w.])", segment)
        for key, text in pairs:
            value = shown_value(text)
            if key not in found or value is None:
                continue
            checked += 1
            got = found[key]
            ok = (
                set(value) == {float(g) for g in got}
                if isinstance(value, list)
                else set(got) == {value}
            )
            if not ok:
                wrong.append(f"{m.group(1) if m else '(top)'}.{key}: shown {text}, code {got}")
    assert not wrong, wrong
    assert checked >= 30, checked  # the parser still reads the tables and paragraphs
