"""Scenario files (TOML): loading, validation, overrides and the resolved form.

``jibsway.scenario.load`` and ``jibsway.scenario.build`` are functions; the modules
are :mod:`~jibsway.scenario.loader` (load, build), :mod:`~jibsway.scenario.read`
(files), :mod:`~jibsway.scenario.keys` (dotted keys, ``--set``),
:mod:`~jibsway.scenario.table` (the table reader), :mod:`~jibsway.scenario.sections`
(one builder per section), :mod:`~jibsway.scenario.shipped` (the shipped scenarios by
name), :mod:`~jibsway.scenario.vary` (``[vary]``),
:mod:`~jibsway.scenario.toml_out` (writing TOML) and
:mod:`~jibsway.scenario.unloaded` (the controllers of the data-only reading, which imports
no code: ``load(path, data_only=True)``).
"""

from .keys import apply_overrides, get_path, parse_key, parse_override, set_path
from .loader import build, load
from .read import read_toml
from .sections import Scenario
from .toml_out import dumps

__all__ = [
    "Scenario",
    "apply_overrides",
    "build",
    "dumps",
    "get_path",
    "load",
    "parse_key",
    "parse_override",
    "read_toml",
    "set_path",
]
