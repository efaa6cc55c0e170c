"""The API site: the strict build passes on the package as it is, and fails on a docstring
that refers to something that does not exist.  Needs the ``docs`` extra (CI installs it
for this file after the main test run)."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

yaml = pytest.importorskip("yaml")
pytest.importorskip("mkdocs")
pytest.importorskip("mkdocstrings_handlers.python")

ROOT = Path(__file__).resolve().parents[1]


def build(tmp_path: Path, src: Path) -> subprocess.CompletedProcess[str]:
    """``mkdocs build`` of the repository's pages on the package at ``src``."""
    config = yaml.safe_load((ROOT / "mkdocs.yml").read_text())
    config["docs_dir"] = str(ROOT / "docs" / "api")
    config["site_dir"] = str(tmp_path / "site")
    python = config["plugins"][1]["mkdocstrings"]["handlers"]["python"]
    python["paths"] = [str(src)]
    python["options"]["extensions"] = [str(ROOT / "docs" / "griffe_sphinx_roles.py")]
    tmp_path.mkdir(parents=True, exist_ok=True)
    path = tmp_path / "mkdocs.yml"
    path.write_text(yaml.safe_dump(config))
    return subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "-f", str(path)],
        capture_output=True,
        text=True,
        timeout=300,
        env={"NO_MKDOCS_2_WARNING": "1", "PATH": "/usr/bin:/bin"},
    )


@pytest.mark.slow
def test_strict_build_fails_on_a_broken_docstring_reference(tmp_path):
    src = tmp_path / "src"
    shutil.copytree(ROOT / "src" / "jibsway", src / "jibsway")
    ok = build(tmp_path / "ok", src)
    assert ok.returncode == 0, ok.stderr[-2000:]
    assert (tmp_path / "ok" / "site" / "interop" / "index.html").is_file()
    # a role whose target resolves becomes a link on the page it points to
    page = (tmp_path / "ok" / "site" / "interop" / "index.html").read_text()
    assert 'href="#jibsway.interop.control.plant_iosystem"' in page
    # one reference to nothing, in a docstring the site renders
    target = src / "jibsway" / "interop" / "control.py"
    text = target.read_text()
    assert "python-control is imported only here" in text
    target.write_text(
        text.replace(
            "python-control is imported only here",
            "See :func:`plant_iosystem_that_does_not_exist`.  python-control is imported only here",
        )
    )
    broken = build(tmp_path / "broken", src)
    assert broken.returncode != 0
    said = broken.stdout + broken.stderr
    assert "Could not find cross-reference target 'plant_iosystem_that_does_not_exist'" in said
    assert "Aborted with 1 warnings in strict mode" in said
