"""Register ``jibsway/TowerCrane-v0`` with gymnasium once gymnasium is imported.

Gymnasium 1.x loads no plugins, so ``gymnasium.make("jibsway/TowerCrane-v0")`` finds
the id only if something registered it.  Importing gymnasium from ``import jibsway``
would cost a good part of a second and fail where it is not installed, so
:func:`install` (called by ``jibsway/__init__.py``) does this instead:

- gymnasium already imported: register now (``jibsway.envs`` is small);
- otherwise: put a finder at the front of ``sys.meta_path`` that answers only for the
  top-level module ``gymnasium``, hands back the spec the other finders give, and wraps its
  loader so that the id is registered as soon as gymnasium's own ``__init__`` has run.
  It then removes itself.  Where gymnasium is not installed it never acts.
"""

from __future__ import annotations

import sys
import warnings
from collections.abc import Sequence
from types import ModuleType
from typing import Any

_NAME = "gymnasium"


def _register() -> None:
    try:
        from .envs import register_envs  # importing it registers; the call is idempotent

        register_envs()
    except Exception as exc:  # never break gymnasium's import over our id
        from .errors import JibswayWarning

        warnings.warn(
            JibswayWarning(
                f"could not register jibsway/TowerCrane-v0 with gymnasium ({exc}); "
                "use gymnasium.make('jibsway.envs:jibsway/TowerCrane-v0')"
            ),
            stacklevel=2,
        )


class _AfterGymnasium:
    """Finds nothing itself: wraps the loader of ``gymnasium`` to register after it runs.

    A plain class with ``find_spec`` (the meta path protocol): the ``importlib.abc`` base
    and its imports would cost more than the rest of this module.
    """

    def __init__(self) -> None:
        self._busy = False

    def find_spec(
        self, fullname: str, path: Sequence[str] | None, target: ModuleType | None = None
    ) -> Any:
        if fullname != _NAME or self._busy:
            return None
        import importlib.util

        self._busy = True  # the lookup below goes through sys.meta_path again
        try:
            spec = importlib.util.find_spec(fullname)
        finally:
            self._busy = False
        if spec is None or spec.loader is None or not hasattr(spec.loader, "exec_module"):
            return spec
        loader = spec.loader
        run = loader.exec_module

        def exec_module(module: ModuleType) -> None:
            run(module)
            _remove()
            _register()

        loader.exec_module = exec_module  # type: ignore[method-assign]
        return spec


_FINDER = _AfterGymnasium()


def _remove() -> None:
    if _FINDER in sys.meta_path:
        sys.meta_path.remove(_FINDER)


def install() -> None:
    """Register now if gymnasium is imported, else once it is (see the module)."""
    module = sys.modules.get(_NAME)
    if module is not None and hasattr(module, "register"):
        _register()
    elif _FINDER not in sys.meta_path:
        sys.meta_path.insert(0, _FINDER)
