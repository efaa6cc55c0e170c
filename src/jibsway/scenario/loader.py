"""Scenario files: one TOML file describes a run completely; every key has a default.

Loading validates every key before anything runs and raises :class:`InputError` naming
the file, the key and what is allowed.  The loader also produces the *resolved*
scenario: the same document with every default filled in, in file units, which loads
back to bit-identical numbers.  Angles (states, references, sensor noise, phases) are in
degrees in files; everything else is SI.

Loading executes no code but the module that a ``kind = "python"`` or ``kind = "numba"``
controller names (next to the scenario file, then on ``sys.path``): that is for the
commands that run the scenario.  With ``data_only=True`` it executes none: those two kinds
are checked in form and built as :mod:`~jibsway.scenario.unloaded` controllers, which
keep their options but refuse to run.  The commands that read output folders (``plot``,
``view``, ``animate``) read a run's ``scenario.resolved.toml`` that way.

The functions are :func:`jibsway.scenario.load` and :func:`jibsway.scenario.build`;
this module is ``jibsway.scenario.loader`` (``jibsway.scenario.load`` is the
function, so the module has another name).  The work is done by
:mod:`~jibsway.scenario.read` (files), :mod:`~jibsway.scenario.keys` (``--set``),
:mod:`~jibsway.scenario.table` (the table reader) and
:mod:`~jibsway.scenario.sections` (one builder per section).
"""

from __future__ import annotations

import copy
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from .._io import resolve
from ..errors import InputError
from .keys import apply_overrides, parse_key, parse_override
from .read import read_toml
from .sections import Scenario, build_document
from .shipped import locate, path_of
from .unloaded import make_data_only

__all__ = ["Scenario", "build", "load"]


def build(
    data: dict[str, Any],
    source: str = "<dict>",
    base_dir: Path | None = None,
    *,
    data_only: bool = False,
) -> Scenario:
    """Validate a scenario document and build the run it describes.

    ``data`` is not changed.  Relative paths inside it (a replay CSV, a controller's
    module) are resolved against ``base_dir``.  With ``data_only`` no code is imported:
    a ``python`` or ``numba`` controller is checked in form only and cannot be run (see
    the module docstring); everything else is built and validated as usual.

    Raises
    ------
    InputError
        For any unknown key, wrong type or out-of-range value, naming ``source``.
    """
    try:
        if data_only:
            return build_document(copy.deepcopy(data), base_dir, source, make_data_only)
        return build_document(copy.deepcopy(data), base_dir, source)
    except InputError as err:
        raise err.with_source(source) from None


def load(path: str | Path, overrides: Iterable[str] = (), *, data_only: bool = False) -> Scenario:
    """Load and validate a scenario file, with ``--set`` style overrides applied.

    Relative paths inside the file (the replay CSV) are resolved against the file's folder.
    ``path`` may name a shipped scenario instead (``"paper/fig2"``, see
    :mod:`jibsway.scenario.shipped`); an existing file of that name wins.  ``data_only``
    imports no code (see :func:`build`): for reading a file that came with an output.
    """
    p = locate(path)
    data = read_toml(p)
    overrides = list(overrides)
    if overrides:
        data = apply_overrides(data, overrides)
    base_dir = resolve(p, "(file)", str(p)).parent
    try:
        return build(data, str(p), base_dir, data_only=data_only)
    except InputError as err:
        shown = _shown(path, p)
        raise err.with_source(culprit(err.key, overrides, shown) or shown) from None


def culprit(key: str, overrides: Iterable[str], shown: str) -> str | None:
    """``--set TEXT (on SHOWN)`` of the last override whose key is ``key``, lies under it
    or holds it (``--set friction.x={f1="a"}`` for the key ``friction.x.f1``); None for
    none.  ``shown`` names the file the overrides apply to."""
    try:
        wrong = parse_key(key, None)
    except InputError:  # "(file)", "(syntax)": no scenario key
        return None
    for text in reversed(list(overrides)):
        given = parse_override(text)[0]
        n = min(len(given), len(wrong))
        if given[:n] == wrong[:n]:
            return f"--set {text} (on {shown})"
    return None


def _shown(path: str | Path, p: Path) -> str:
    """How an error names the file: a shipped one by the name the user gave
    (``paper/fig2``, not a path into the installed package), any other by its path."""
    text = str(path)
    return text if p != Path(text) and path_of(text) == p else str(p)
