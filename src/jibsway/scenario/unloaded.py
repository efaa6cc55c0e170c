"""Controllers read as data: what the data-only reading of a scenario builds instead of
the kinds that import code.

A ``kind = "python"`` or ``kind = "numba"`` controller names code (``entry =
"module:Name"``) that loading imports and calls (:mod:`jibsway.controllers.python`).
The commands that read an output folder (``plot``, ``view``, ``animate``) must never do
that: a received folder is data.  :func:`make_data_only` is the controller factory of
:func:`jibsway.scenario.build` with ``data_only=True``: for those two kinds it checks the
keys as loading does (the entry's form, the params' and state's types) and builds an
:class:`UnloadedPython` or :class:`UnloadedNumba`, which keeps the options for the resolved
file but imports nothing and refuses to run; every other kind is built as usual (none of
them imports code).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .._validate import real
from ..controllers import NumbaController, PythonController, make_controller
from ..controllers.base import Controller, ControlOutput
from ..controllers.hosted import HostStepper
from ..controllers.njit import MAX_VALUES
from ..controllers.python import ENTRY_KEY, keyword_params, split_entry
from ..errors import InputError
from ..model.params import PlantParams


def _not_imported(entry: str) -> InputError:
    return InputError(
        ENTRY_KEY,
        f"{entry!r} was not imported: this scenario was read as data only; "
        "run the scenario file itself (jibsway simulate) to import its controller",
    )


def _refuse(kwargs: dict[str, Any], keys: tuple[str, ...], kind: str, allowed: str) -> None:
    for key in keys:
        if key in kwargs:
            raise InputError(key, f'unknown key for kind "{kind}"; allowed: {allowed}')


def _entry(kwargs: dict[str, Any], what: str) -> str:
    """The entry, checked in form only (``module:Name``); nothing is looked up."""
    if "entry" not in kwargs:
        raise InputError("entry", f'is required: "module:{what}"')
    split_entry(kwargs["entry"])
    return str(kwargs["entry"])


def _floats(key: str, raw: Any) -> tuple[float, ...]:
    """``params`` or ``state`` of kind ``numba``: an array of finite numbers."""
    if not isinstance(raw, list | tuple):
        raise InputError(key, f"must be an array of numbers, got {type(raw).__name__}")
    if len(raw) > MAX_VALUES:
        raise InputError(key, f"at most {MAX_VALUES} values, got {len(raw)}")
    return tuple(real(f"{key}[{i}]", v) for i, v in enumerate(raw))


@dataclass(frozen=True)
class UnloadedPython(PythonController):
    """A ``kind = "python"`` controller read as data: its entry named, never imported.

    Its options (``entry``, ``params``) are those of the file; :meth:`stepper` and
    :meth:`params_array` raise :class:`InputError`, so a run of it stops before it starts.
    """

    def __post_init__(self) -> None:
        pass  # no object to check: nothing was imported

    @classmethod
    def _build(
        cls,
        kwargs: dict[str, Any],
        nominal: PlantParams,
        base_dir: Path | None,
        target: np.ndarray | None,
    ) -> Controller:
        _refuse(kwargs, ("obj", "module_file"), cls.kind, "kind, entry, params")
        entry = _entry(kwargs, "Name")
        return cls(nominal=nominal, entry=entry, params=keyword_params(kwargs.get("params")))

    def stepper(self) -> HostStepper:
        raise _not_imported(self.entry)

    def params_array(self) -> np.ndarray:
        raise _not_imported(self.entry)

    def describe(self) -> dict[str, Any]:
        return {"kind": self.kind, "entry": self.entry, "params": dict(self.params)}


@dataclass(frozen=True)
class UnloadedNumba(NumbaController):
    """A ``kind = "numba"`` controller read as data: its entry named, never imported.

    Its options (``entry``, ``params``, ``state``) are those of the file; evaluating or
    running it raises :class:`InputError`.
    """

    def __post_init__(self) -> None:
        pass  # no function: nothing was imported or compiled

    @classmethod
    def _build(
        cls,
        kwargs: dict[str, Any],
        nominal: PlantParams,
        base_dir: Path | None,
        target: np.ndarray | None,
    ) -> Controller:
        _refuse(kwargs, ("fn", "module_file"), cls.kind, "kind, entry, params, state")
        entry = _entry(kwargs, "function")
        params = _floats("params", kwargs.get("params", []))
        state = _floats("state", kwargs.get("state", []))
        return cls(nominal=nominal, entry=entry, params=params, state=state)

    def params_array(self) -> np.ndarray:
        raise _not_imported(self.entry)

    def evaluate(
        self,
        t: float,
        y: np.ndarray,
        ref: np.ndarray,
        state: np.ndarray,
        t_sample: float | None = None,
    ) -> ControlOutput:
        raise _not_imported(self.entry)

    def describe(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "entry": self.entry,
            "params": list(self.params),
            "state": list(self.state),
        }


UNLOADED: dict[str, type[Controller]] = {
    PythonController.kind: UnloadedPython,
    NumbaController.kind: UnloadedNumba,
}
"""The kinds whose loading imports code, and what the data-only reading builds instead."""


def make_data_only(
    kind: str,
    options: dict[str, Any],
    nominal: PlantParams,
    base_dir: Path | None = None,
    target: np.ndarray | None = None,
) -> Controller:
    """:func:`~jibsway.controllers.make_controller`, but importing no code (see the module)."""
    cls = UNLOADED.get(kind)
    if cls is None:
        return make_controller(kind, options, nominal, base_dir, target)
    return cls.from_options(options, nominal, base_dir, target)
