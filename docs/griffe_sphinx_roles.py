"""A griffe extension for the API site: Sphinx roles in docstrings become checked links.

jibsway's docstrings are numpydoc with reStructuredText roles (``:func:`simulate```,
``:class:`~jibsway.errors.InputError```).  mkdocstrings renders Markdown, so each role
is rewritten once the package is loaded:

* a target that exists in the package (resolved in the docstring's own scope, as Sphinx
  would, or as a full path) becomes an optional cross-reference: a link where the target
  is on the site, plain code where it is private;
* a target that names nothing in the package becomes a required cross-reference, which
  mkdocs-autorefs reports as a warning, so the strict build fails on it;
* a dotted name outside the package (``scipy.stats.wilcoxon``) stays code.

reStructuredText's literal-block marker is rewritten too: ``text::`` before an indented
block becomes ``text:`` and a ``::`` on its own line goes, as Sphinx renders them (the
indented block itself is already code to mkdocstrings).
"""

from __future__ import annotations

import html
import re
from typing import Any

import griffe

PACKAGE = "jibsway"
LITERAL_ALONE = re.compile(r"^[ \t]*::[ \t]*\n", re.MULTILINE)
LITERAL_AFTER_SPACE = re.compile(r"[ \t]+::[ \t]*$", re.MULTILINE)
LITERAL_AFTER_TEXT = re.compile(r"(?<=[^\s:])::[ \t]*$", re.MULTILINE)
ROLE = re.compile(r"(?::py)?:(?:func|class|meth|mod|attr|data|obj|exc|const):`(~?)([^`<>]+)`")


def _exists(collection: Any, path: str) -> bool:
    """True when ``path`` is an object of the package, inherited members included."""
    try:
        collection.get_member(path)
    except (KeyError, ValueError, AttributeError):
        parent, _, last = path.rpartition(".")
        try:
            owner = collection.get_member(parent)
        except (KeyError, ValueError, AttributeError):
            return False
        return bool(owner.is_class and last in owner.all_members)
    return True


def resolve(obj: griffe.Object, name: str) -> str | None:
    """The full path ``name`` means in ``obj``'s docstring, or None when it names nothing."""
    collection = obj.modules_collection
    if name.startswith("."):  # relative to the docstring's package
        module = obj if obj.is_module else obj.module
        base = module.path if module.is_package else module.parent.path  # type: ignore[union-attr]
        path = f"{base}{name}"
        return path if _exists(collection, path) else None
    if _exists(collection, name):
        return name
    head, _, rest = name.partition(".")
    scope: griffe.Object | None = obj
    while scope is not None:  # a name in the object's scope, its class's, its module's
        try:
            full = scope.resolve(head)
        except (griffe.NameResolutionError, AttributeError, KeyError):
            scope = scope.parent
            continue
        path = f"{full}.{rest}" if rest else full
        return path if _exists(collection, path) else None
    return None


def literal_markers(text: str) -> str:
    """``text`` with reST's ``::`` literal-block markers rendered as Sphinx renders them."""
    text = LITERAL_ALONE.sub("", text)
    text = LITERAL_AFTER_SPACE.sub("", text)
    return LITERAL_AFTER_TEXT.sub(":", text)


class SphinxRoles(griffe.Extension):
    """Rewrite the roles of every docstring of the package after it is loaded."""

    def on_package(self, *, pkg: griffe.Module, **kwargs: Any) -> None:
        if pkg.name != PACKAGE:
            return
        self._walk(pkg)

    def _walk(self, obj: griffe.Object) -> None:
        if obj.docstring is not None:
            text = ROLE.sub(lambda m: self._role(obj, m), obj.docstring.value)
            obj.docstring.value = literal_markers(text)
        for member in obj.members.values():
            if not member.is_alias:
                self._walk(member)  # type: ignore[arg-type]

    def _role(self, obj: griffe.Object, m: re.Match[str]) -> str:
        short, name = m.group(1) == "~", m.group(2).strip()
        shown = name.rsplit(".", 1)[-1] if short else name.lstrip(".")
        path = resolve(obj, name)
        if path is not None:
            return (
                f'<autoref identifier="{html.escape(path)}" optional>'
                f"<code>{html.escape(shown)}</code></autoref>"
            )
        if "." in name and not name.startswith((".", PACKAGE + ".")):
            head = name.split(".", 1)[0]
            try:
                obj.resolve(head)
            except (griffe.NameResolutionError, AttributeError, KeyError):
                return f"`{shown}`"  # another package's object: no page of ours to link
        return f"[`{shown}`][{name}]"  # names nothing: autorefs warns, the strict build fails
