"""The controller kinds, found from their declarations, and the compiled dispatch made from them.

A kind is a :class:`~jibsway.controllers.base.Controller` subclass in a module of this
package that sets ``kind`` (its scenario name), ``kind_id`` (a name of
:mod:`jibsway.controllers.kinds`) and, when it is compiled, ``kernel`` (the name of its
``@kernel`` function in its module).  :func:`kinds_found` imports every module of the
package and collects them: ``REGISTRY`` is made from it, so a new kind is never listed by
hand.

numba needs the dispatch over kinds written out (a branch per kind that calls a kernel
known when it compiles), so :mod:`jibsway.controllers.dispatch` is generated from the same
declarations by :func:`dispatch_source`; ``python -m jibsway.controllers.registry`` writes
it, ``tests/test_layouts.py`` checks it is current, and :func:`check_dispatch` refuses,
when a scenario's controller is built, a compiled kind the dispatch has no branch for (the
dispatch itself commands NaN for it, so that its run stops as non-finite).
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil
from pathlib import Path

from . import kinds
from .base import Controller, declared_kernel, takes_matrices
from .hosted import HostController

NOT_KINDS = ("dispatch", "registry")
"""Modules of the package that define no kind (and must not be imported to find them)."""


def _order(cls: type[Controller]) -> tuple[int, int, int]:
    # the built-in compiled kinds, then the built-in host kinds, then the user's code
    host = issubclass(cls, HostController) and not cls.user_code
    return (int(cls.user_code), int(host), cls.kind_id)


def declared_kernel_name(cls: type[Controller]) -> str:
    """The name of the kernel a class declares (inherited declarations included), or ""."""
    for klass in cls.__mro__:
        if "kernel" in klass.__dict__:
            return str(klass.__dict__["kernel"])
    return ""


def kinds_found() -> dict[str, type[Controller]]:
    """Every registered kind of the package's modules, built-in compiled kinds first (by
    id), then host kinds, then the kinds that run user code; ``kind -> class``."""
    package = Path(__file__).parent
    found: dict[str, type[Controller]] = {}
    for info in sorted(pkgutil.iter_modules([str(package)]), key=lambda m: m.name):
        if info.name.startswith("_") or info.name in NOT_KINDS:
            continue
        module = importlib.import_module(f"{__package__}.{info.name}")
        for cls in vars(module).values():
            if (
                inspect.isclass(cls)
                and issubclass(cls, Controller)
                and cls.__module__ == module.__name__
                and "kind" in cls.__dict__
                and cls.registered
                and not inspect.isabstract(cls)
            ):
                if cls.kind in found:
                    raise RuntimeError(f"controller kind {cls.kind!r} is declared twice")
                found[cls.kind] = cls
    return dict(sorted(found.items(), key=lambda item: _order(item[1])))


def kind_names() -> dict[int, str]:
    """``kind_id -> name in kinds.py`` of the named kind ids."""
    return {
        value: name
        for name, value in vars(kinds).items()
        if name.isupper() and isinstance(value, int) and value < kinds.RESIDUAL_OFFSET
    }


def _branches(registry: dict[str, type[Controller]]) -> list[tuple[str, str, bool, list[int]]]:
    """``(module, kernel, takes cm, kind ids)`` per compiled kernel, by first kind id."""
    by_kernel: dict[tuple[str, str], list[int]] = {}
    matrices: dict[tuple[str, str], bool] = {}
    for cls in sorted(registry.values(), key=lambda c: c.kind_id):
        name = declared_kernel_name(cls)
        if not name:
            continue
        fn = declared_kernel(cls)
        key = (fn.__module__, name)
        by_kernel.setdefault(key, []).append(cls.kind_id)
        matrices[key] = takes_matrices(fn)
    return [(m, k, matrices[m, k], ids) for (m, k), ids in by_kernel.items()]


HEADER = '''"""Compiled dispatch from a controller's ``kind_id`` to its kernel.

Generated from the kinds' declarations by :func:`jibsway.controllers.registry.dispatch_source`
(``python -m jibsway.controllers.registry`` writes it; a test checks it is current): do not
edit.  The engine calls only :func:`controller_eval`.

A ``kind`` of ``RESIDUAL_OFFSET + k`` evaluates kind ``k`` and adds the last three entries
of ``cp`` to its output (:mod:`jibsway.controllers.residual`): one branch after the
base kernels rather than a second copy of each, so the engine compiles no more kernels.
"""

from __future__ import annotations

import numpy as np

from .._jit import kernel
from ..model.kernels import SHARED
from . import kinds
'''

BODY = '''

@kernel
def controller_eval(kind: int, cp: np.ndarray, io: np.ndarray, cm: np.ndarray) -> None:
    """Evaluate controller ``kind`` (:mod:`jibsway.controllers.kinds`) on its ``io`` array
    (see :mod:`jibsway.controllers.base`); ``cm`` is (3, 5, 5) matrix scratch
    (``jibsway.model.kernels.matrix_scratch``)."""
    if cm.shape[0] <= SHARED or cm.shape[1] < 5 or cm.shape[2] < 5:
        # the kernels index cm without bounds checks: a short one would be written past
        raise ValueError("cm must be matrix_scratch(): (3, 5, 5)")
    base = kind - RESIDUAL_OFFSET if kind >= RESIDUAL_OFFSET else kind
'''

UNKNOWN = """    else:  # a kind this file has no branch for: regenerate it
        for i in range(3):
            io[IO_U + i] = np.nan
"""

TAIL = """    if kind >= RESIDUAL_OFFSET:
        n = cp.shape[0]
        for i in range(3):
            io[IO_U + i] += cp[n - 3 + i]
"""


def dispatch_source(registry: dict[str, type[Controller]] | None = None) -> str:
    """The text of :mod:`jibsway.controllers.dispatch` for ``registry`` (default: the kinds
    found): a branch per compiled kernel on its kind ids, by name (``base == kinds.PD``),
    kind ``none`` last; a kind id without a branch commands NaN, so that a kind added
    without regenerating the file stops its run as non-finite, never runs as ``none``."""
    registry = kinds_found() if registry is None else registry
    names = kind_names()
    branches = _branches(registry)
    if not any(b[3] == [kinds.NONE] for b in branches):
        raise RuntimeError("kind none must have a kernel of its own")
    branches.sort(key=lambda b: b[3] == [kinds.NONE])  # the others first, as they run more
    imports = {(m, k) for m, k, _, _ in branches}
    imports |= {(f"{__package__}.layout", "IO_U"), (f"{__package__}.kinds", "RESIDUAL_OFFSET")}
    lines = [HEADER]
    lines += [f"from {_relative(m)} import {k}\n" for m, k in sorted(imports)]
    lines.append("\nDISPATCHED = (\n")
    lines += [f"    kinds.{_name(names, i)},\n" for b in branches for i in b[3]]
    lines.append(')\n"""The kind ids with a branch in :func:`controller_eval`."""\n')
    lines.append(BODY)
    keyword = "if"
    for _, fn, cm, ids in branches:
        test = " or ".join(f"base == kinds.{_name(names, i)}" for i in ids)
        lines.append(f"    {keyword} {test}:\n        {_call(fn, cm)}\n")
        keyword = "elif"
    lines.append(UNKNOWN)
    lines.append(TAIL)
    return "".join(lines)


def _call(fn: str, cm: bool) -> str:
    return f"{fn}(cp, io, cm)" if cm else f"{fn}(cp, io)"


def _relative(module: str) -> str:
    if not module.startswith(f"{__package__}."):
        raise RuntimeError(f"a kernel must be defined in {__package__}, not {module}")
    return "." + module.removeprefix(f"{__package__}.")


def _name(names: dict[int, str], kind_id: int) -> str:
    if kind_id not in names:
        raise RuntimeError(f"kind id {kind_id} has no name in {kinds.__name__}: add it there")
    return names[kind_id]


DISPATCH_FILE = Path(__file__).with_name("dispatch.py")


def check_dispatch(registry: dict[str, type[Controller]], dispatched: tuple[int, ...]) -> None:
    """Refuse a compiled kind without a branch in the dispatch (regenerate it)."""
    missing = sorted(
        cls.kind
        for cls in registry.values()
        if declared_kernel_name(cls) and cls.kind_id not in dispatched
    )
    if missing:
        raise RuntimeError(
            f"controller kinds {missing} have no branch in {DISPATCH_FILE}: "
            "run python -m jibsway.controllers.registry"
        )


if __name__ == "__main__":
    DISPATCH_FILE.write_text(dispatch_source())
    print(f"wrote {DISPATCH_FILE}")
