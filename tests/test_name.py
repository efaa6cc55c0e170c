"""The project's one name: the distribution, the import package and the command.

The package index holds an unrelated project under the name this one had before, with the
same import package and console command.  Nothing here may name it, so that no install
hint, import or command can reach that project.  ``TowerCrane`` in CamelCase is the
physical object (the Gymnasium id ``jibsway/TowerCrane-v0``, ``TowerCraneEnv``) and stays.
"""

from __future__ import annotations

import re
import subprocess
import tomllib
from pathlib import Path

from jibsway.errors import EXTRAS, install_hint

ROOT = Path(__file__).resolve().parents[1]
OLD = "tower" + "crane"  # spelled in two parts so that this file does not name it
PATTERN = re.compile(OLD, re.IGNORECASE)


def _files() -> list[Path]:
    try:
        out = subprocess.run(
            ["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True
        ).stdout
        names = [n for n in out.decode().split("\0") if n]
    except (OSError, subprocess.CalledProcessError):  # not a git checkout: walk the tree
        skip = {".git", ".venv", ".ci-venv", "runs", "site", "__pycache__", ".mypy_cache"}
        names = [
            str(p.relative_to(ROOT))
            for p in ROOT.rglob("*")
            if p.is_file() and not skip & set(p.relative_to(ROOT).parts)
        ]
    return [ROOT / n for n in names if (ROOT / n).is_file()]


def test_no_file_names_the_old_import_or_command():
    hits = []
    for path in _files():
        if OLD in str(path.relative_to(ROOT)).lower():
            hits.append(f"{path.relative_to(ROOT)}: the path")
        try:
            text = path.read_text(encoding="utf-8")
        except (UnicodeDecodeError, OSError):
            continue  # binary (the golden record's paths are checked by test_golden)
        for n, line in enumerate(text.splitlines(), 1):
            for m in PATTERN.finditer(line):
                if m.group() != "TowerCrane":
                    hits.append(f"{path.relative_to(ROOT)}:{n}: {line.strip()[:80]}")
    assert not hits, "\n".join(hits[:30])


def test_the_pattern_finds_what_it_must():
    # The check above is only as good as its pattern: the spellings a rename leaves behind.
    for leftover in (OLD, OLD.upper(), OLD.capitalize(), f"import {OLD}.cli", f"{OLD}[tune]"):
        assert [m.group() for m in PATTERN.finditer(leftover)] != ["TowerCrane"]
        assert PATTERN.search(leftover)


def test_distribution_import_package_and_command_share_the_name():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert project["name"] == "jibsway"
    assert project["scripts"] == {"jibsway": "jibsway.cli:main"}
    assert (ROOT / "src" / "jibsway" / "__init__.py").is_file()


def test_install_hints_name_the_extras_packages_as_pyproject_declares_them():
    extras = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"][
        "optional-dependencies"
    ]
    for name, packages in EXTRAS.items():
        assert tuple(extras[name]) == packages, name
        hint = install_hint(name)
        assert f'pip install ".[{name}]"' in hint
        assert "jibsway[" not in hint  # the index has no jibsway to take the extra from


def test_no_file_names_an_issue_number():
    # code, docs and scenarios say what is, not which issue brought it
    pattern = re.compile(r"\bissue\s+#?\d+|\bissue \d+'s", re.IGNORECASE)
    hits = []
    for path in _files():
        try:
            text = path.read_text(encoding="utf-8")
        except (UnicodeDecodeError, OSError):
            continue
        for n, line in enumerate(text.splitlines(), 1):
            if pattern.search(line):
                hits.append(f"{path.relative_to(ROOT)}:{n}: {line.strip()[:80]}")
    assert not hits, "\n".join(hits[:30])
