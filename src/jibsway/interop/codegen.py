"""Plain-Python source of compiled kernels and everything they call, for code that leaves
the package.

The model's kernels are ordinary Python functions that numba compiles; their source runs
unchanged under CPython on numpy arrays.  :func:`closure_source` collects a set of
functions with every function, constant and module they reach through their globals
(recursively), strips the decorators, and returns one module's text; a ``NamedTuple``
record they build or are given becomes a ``collections.namedtuple`` of its fields.
``export-fmu`` puts it into each FMU, so the FMU's plant is generated from the package's own source
(``model/_generated.py`` from the Lagrangian, ``model/kernels.py``, ...) at export time
and never kept by hand; a test compares it with the compiled plant.
"""

from __future__ import annotations

import ast
import inspect
import textwrap
import types
from collections.abc import Callable, Iterable, Iterator
from typing import Any

MODULES = {"math": "math", "numpy": "np", "collections": "collections"}
"""Modules the generated code may use, and the names it imports them as."""


def _python(fn: Any) -> types.FunctionType:
    """The Python function behind ``fn`` (a numba dispatcher keeps it as ``py_func``)."""
    py = getattr(fn, "py_func", fn)
    if not isinstance(py, types.FunctionType):
        raise TypeError(f"{fn!r} is neither a function nor a compiled kernel")
    return py


def _names(code: types.CodeType) -> Iterator[str]:
    """Global and attribute names a code object and its nested code objects use."""
    yield from code.co_names
    for const in code.co_consts:
        if isinstance(const, types.CodeType):
            yield from _names(const)


def _definition(py: types.FunctionType) -> str:
    """The ``def`` of ``py`` without its decorators, dedented."""
    source = textwrap.dedent(inspect.getsource(py))
    node = ast.parse(source).body[0]
    if not isinstance(node, ast.FunctionDef):
        raise TypeError(f"{py.__qualname__} is not a plain function definition")
    lines = source.splitlines()
    return "\n".join(lines[node.lineno - 1 : node.end_lineno]) + "\n"


def _is_record(value: Any) -> bool:
    """Whether ``value`` is a ``NamedTuple`` class."""
    return isinstance(value, type) and issubclass(value, tuple) and hasattr(value, "_fields")


def _is_number(value: Any) -> bool:
    """A number, or a tuple of numbers (the kernels' constant tables)."""
    if isinstance(value, tuple):
        return all(isinstance(v, bool | int | float) for v in value)
    return isinstance(value, bool | int | float)


def closure_source(functions: Iterable[Callable[..., Any] | type]) -> str:
    """One module's source: ``functions`` and all they reach, callees first.

    Globals that are functions or compiled kernels are included by their source,
    numbers and tuples of numbers as constants, ``NamedTuple`` classes as
    ``collections.namedtuple`` records of their fields (in ``functions`` too), and the
    modules of :data:`MODULES` as imports.  A global of any other kind, or one name bound
    to two different values, raises ``TypeError``: the generated code would not be the
    package's.
    """
    defs: dict[str, str] = {}
    seen: set[str] = set()
    constants: dict[str, Any] = {}
    imports: dict[str, str] = {}
    aliases: dict[str, str] = {}
    origin: dict[str, str] = {}
    records: dict[str, tuple[str, ...]] = {}

    def record(cls: type, ref: str) -> None:
        fields = tuple(cls._fields)  # type: ignore[attr-defined]
        if records.get(ref, fields) != fields:
            raise TypeError(f"two records named {ref!r}")
        records[ref] = fields
        imports["collections"] = "collections"

    def visit(fn: Callable[..., Any], bound_as: str | None) -> None:
        py = _python(fn)
        name = py.__name__
        where = f"{py.__module__}.{py.__qualname__}"
        if name in origin and origin[name] != where:
            raise TypeError(f"two functions named {name!r}: {origin[name]} and {where}")
        if bound_as is not None and bound_as != name:
            aliases[bound_as] = name
        if name in seen:
            return
        origin[name] = where
        seen.add(name)  # before recursing: kernels may call each other
        for ref in dict.fromkeys(_names(py.__code__)):
            if ref not in py.__globals__:
                continue  # a builtin, a local's attribute, or an attribute of a module
            value = py.__globals__[ref]
            if isinstance(value, types.ModuleType):
                if MODULES.get(value.__name__) != ref and value.__name__ != ref:
                    raise TypeError(f"{where} uses module {value.__name__} as {ref!r}")
                imports[ref] = value.__name__
            elif _is_record(value):
                record(value, ref)
            elif callable(value) and hasattr(_maybe(value), "__code__"):
                visit(value, ref)
            elif _is_number(value):
                if ref in constants and constants[ref] != value:
                    raise TypeError(f"constant {ref!r} has two values in {where}'s closure")
                constants[ref] = value
            else:
                raise TypeError(f"{where} uses {ref!r}, a {type(value).__name__}")
        defs[name] = _definition(py)

    for fn in functions:
        if isinstance(fn, type) and _is_record(fn):
            record(fn, fn.__name__)
        else:
            visit(fn, None)
    lines = ["from __future__ import annotations", ""]
    for ref, module in sorted(imports.items()):
        lines.append(f"import {module}" if ref == module else f"import {module} as {ref}")
    lines.append("")
    lines += [f"{ref} = {value!r}" for ref, value in sorted(constants.items())]
    lines += [
        f"{ref} = collections.namedtuple({ref!r}, {fields!r})"
        for ref, fields in sorted(records.items())
    ]
    body = "\n\n".join(defs.values())
    tail = [f"{alias} = {name}" for alias, name in sorted(aliases.items())]
    return "\n".join(lines) + "\n\n\n" + body + ("\n" + "\n".join(tail) + "\n" if tail else "")


def _maybe(value: Any) -> Any:
    """``value``'s Python function when it is a compiled kernel, else ``value``."""
    return getattr(value, "py_func", value)
