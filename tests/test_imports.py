"""No module of the package imports itself through others: the import graph (every import
statement of every module, at module level and inside functions, relative and absolute:
:func:`test_docs_pages.imported`) has no circle.  That every edge goes down the layer table
of ``docs/architecture.md`` is ``test_docs_pages.test_imports_go_down_the_layers``, on the
same graph."""

from __future__ import annotations

from test_docs_pages import imported, modules


def graph() -> dict[str, set[str]]:
    """Module -> the modules it imports (paths under the package)."""
    return {rel: imported(rel) for rel in modules()}


def circles(edges: dict[str, set[str]]) -> list[list[str]]:
    """The circles of ``edges``: each strongly connected component of more than one
    module (or a module that imports itself), as one circle through all of it, from its
    first module back to it (Tarjan's algorithm, then a walk inside the component)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components: list[set[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(edges.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = set()
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.add(w)
                if w == v:
                    break
            if len(component) > 1 or v in edges.get(v, ()):
                components.append(component)

    for v in sorted(edges):
        if v not in index:
            visit(v)
    return [walk(edges, sorted(c)[0], c) for c in components]


def walk(edges: dict[str, set[str]], start: str, inside: set[str]) -> list[str]:
    """A shortest path inside ``inside`` from ``start`` back to ``start`` (breadth first)."""
    paths = {w: [start, w] for w in sorted(edges[start] & inside)}
    seen = set(paths)
    while start not in paths:
        step = {}
        for last, path in paths.items():
            for w in sorted(edges[last] & inside):
                if w not in seen:
                    seen.add(w)
                    step[w] = [*path, w]
        paths = step
    return paths[start]


def without(edges: dict[str, set[str]], cut: set[tuple[str, str]]) -> dict[str, set[str]]:
    return {v: {w for w in ws if (v, w) not in cut} for v, ws in edges.items()}


def test_the_graph_sees_imports_of_every_kind():
    """Edges of each kind of import: module level, inside a function, under
    TYPE_CHECKING, ``from package import submodule``, and a package's re-export."""
    edges = graph()
    assert "analysis/verdict.py" in edges["analysis/metrics.py"]
    assert "engine/system.py" in edges["trajectory.py"]  # under TYPE_CHECKING
    assert "trajectory.py" in edges["output.py"]  # inside run_files
    assert "view/html.py" in edges["cli.py"]  # from .view.html import ...
    assert "engine/result.py" in edges["__init__.py"]  # from .engine import result
    assert "api.py" in edges["__init__.py"]  # from . import api, inside __getattr__
    assert edges["api.py"] >= {"engine/simulate.py", "scenario/__init__.py"}


def test_circles_finds_a_circle_and_its_path():
    edges = {"a.py": {"b.py"}, "b.py": {"c.py"}, "c.py": {"a.py", "d.py"}, "d.py": set()}
    assert circles(edges) == [["a.py", "b.py", "c.py", "a.py"]]
    assert circles({"a.py": {"a.py"}}) == [["a.py", "a.py"]]
    assert circles(without(edges, {("c.py", "a.py")})) == []


def test_no_import_circles():
    found = circles(graph())
    assert not found, [" -> ".join(c) for c in found]
