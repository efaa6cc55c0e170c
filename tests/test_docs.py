"""The site: the strict build passes on the package as it is, fails on a docstring that
refers to something that does not exist, and its pages render in a real headless Chromium.
Needs the ``docs`` extra (CI installs it before the test run)."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from chromium import chromium

yaml = pytest.importorskip("yaml")
pytest.importorskip("mkdocs")
pytest.importorskip("mkdocstrings_handlers.python")

ROOT = Path(__file__).resolve().parents[1]


def build(tmp_path: Path, src: Path) -> subprocess.CompletedProcess[str]:
    """``mkdocs build`` of the repository's pages on the package at ``src``."""
    config = yaml.safe_load((ROOT / "mkdocs.yml").read_text())
    config["docs_dir"] = str(ROOT / "docs")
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
    assert (tmp_path / "ok" / "site" / "api" / "interop" / "index.html").is_file()
    # a role whose target resolves becomes a link on the page it points to
    page = (tmp_path / "ok" / "site" / "api" / "interop" / "index.html").read_text()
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


# --- the built site in a real browser ------------------------------------------------------


def visible_text(html_text: str) -> str:
    """The page's text outside code, scripts and tags."""
    body = re.sub(r"<(script|style|pre|code)\b.*?</\1>", " ", html_text, flags=re.S)
    return re.sub(r"<[^>]+>", " ", body)


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    """The repository's site, built once for this module's tests."""
    out = tmp_path_factory.mktemp("site")
    done = build(out, ROOT / "src")
    assert done.returncode == 0, done.stderr[-2000:]
    return out / "site"


@pytest.mark.slow
def test_no_page_shows_a_literal_double_colon(site):
    stray = {
        str(p.relative_to(site)): n
        for p in sorted(site.rglob("*.html"))
        if (n := len(re.findall(r"(?<![\w:])::(?![\w:])", visible_text(p.read_text()))))
    }
    assert not stray, stray


@pytest.mark.slow
def test_two_pages_render_in_chromium(site):
    with chromium() as browser:
        page = browser.new_page(viewport={"width": 1280, "height": 900})
        for rel, title in (
            ("api/engine/index.html", "Engine and results"),
            ("guide/model/index.html", "The model"),
        ):
            page.goto((site / rel).as_uri())
            page.wait_for_load_state("load")
            assert page.title().startswith(title), page.title()
            assert page.locator("nav.md-nav--primary").count() >= 1
            nav = page.locator("nav.md-nav--primary").first.inner_text()
            assert "Guide" in nav and "API reference" in nav
            assert "::" not in re.sub(r"\w::\w", "", page.locator("article").inner_text())
            if rel.startswith("api/"):
                # no signature wider than its box: they wrap (ruff formats them to 88
                # columns) instead of scrolling sideways
                assert page.locator("article .doc-signature").count() > 5
                wide = page.evaluate(
                    """() => [...document.querySelectorAll(
                        'article .doc-signature pre, article .doc-signature code')]
                        .filter(e => e.scrollWidth > e.clientWidth + 1)
                        .map(e => e.textContent.slice(0, 60))"""
                )
                assert wide == [], wide
