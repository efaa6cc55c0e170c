"""The scenarios and specs shipped inside the package, by name: ``paper/fig2``.

A name is ``GROUP/NAME`` for the file ``jibsway/scenarios/GROUP/NAME.toml`` of the
installed package (found as package data, so also inside a wheel), so ``jibsway simulate
paper/fig2 --out D`` works from any folder.  A real path always wins: :func:`locate`
returns the argument itself when it exists or ends in ``.toml``.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from ..errors import InputError

SUFFIX = ".toml"
# the command each group's files are for (the rest are scenarios: `jibsway simulate`)
COMMANDS = {"sweeps": "sweep", "league": "league", "tune": "tune", "identify": "identify"}
DESCRIPTION_WIDTH = 100  # characters of a description in the listing
_ABBREVIATIONS = {"fig", "figs", "eq", "eqs", "sec", "e.g", "i.e", "cf", "vs", "no"}


@dataclass(frozen=True)
class Shipped:
    """One shipped file: its name (``paper/fig2``), path, command and first line."""

    name: str
    path: Path
    command: str
    description: str


def root() -> Path:
    """The folder of the shipped scenarios (``jibsway/scenarios``)."""
    return Path(str(resources.files("jibsway").joinpath("scenarios")))


def names() -> list[str]:
    """Every shipped name, ``GROUP/NAME``, sorted."""
    base = root()
    return sorted(f"{p.parent.name}/{p.stem}" for p in base.glob(f"*/*{SUFFIX}") if p.is_file())


def path_of(name: str) -> Path | None:
    """The file of the shipped ``name`` (``paper/fig2``), or None if there is none."""
    name = name.replace(os.sep, "/").strip("/")
    return root().joinpath(*name.split("/")).with_suffix(SUFFIX) if name in names() else None


def name_of(path: str | Path) -> str | None:
    """The shipped name (``paper/fig2``) of the file ``path``, or None if it is not one."""
    try:
        real = Path(path).resolve()
        rel = real.relative_to(root().resolve())
    except (OSError, ValueError):
        return None
    name = rel.with_suffix("").as_posix()
    return name if rel.suffix == SUFFIX and name in names() else None


def command_name(path: str | Path) -> str:
    """How a command line names the file ``path`` from any folder: its shipped name
    (``paper/fig2``), else its absolute path (shell-quoted where it must be)."""
    import shlex

    name = name_of(path)
    if name is not None:
        return name
    try:
        real = str(Path(path).resolve())
    except OSError:
        real = str(Path(path).absolute())
    return shlex.quote(real)


def locate(path: str | Path, key: str = "(file)") -> Path:
    """The file that ``path`` names: itself when it exists or ends in ``.toml``, else the
    shipped file of that name.

    Raises
    ------
    InputError
        For a name that is neither a file nor shipped: the one line suggests the closest
        shipped names (:func:`suggestions`), or lists every name when none is close.  Also
        for a missing ``.toml`` file that a shipped name resembles (``fig2.toml``: "did you
        mean the shipped paper/fig2?"); another missing ``.toml`` path is returned as it is.
    """
    p = Path(path)
    text = str(path)
    if p.exists() or not text:
        return p
    if text.endswith(SUFFIX):
        close = " or ".join(suggestions(text))
        if close and not p.is_symlink():  # a file name a shipped one resembles (fig2.toml)
            raise InputError(key, f"no such file; did you mean the shipped {close}?", text)
        return p
    found = path_of(text)
    if found is not None:
        return found
    close = " or ".join(suggestions(text))
    if close:
        what = f"did you mean {close}? (all names: `jibsway scenarios`)"
    else:
        what = f"one of (see `jibsway scenarios`): {', '.join(names())}"
    raise InputError(key, f"no such file, nor a shipped scenario; {what}", text)


def suggestions(text: str) -> list[str]:
    """Shipped names that ``text`` (a mistyped name, or a file name such as ``fig2.toml``)
    may have meant, the closest first; at most three.

    The whole name is compared (``paper/fig22``), and the part after the group alone
    (``fig2``, ``fig2.toml``), which matches only a name of that exact ending.
    """
    import difflib

    every = names()
    name = text.replace(os.sep, "/").strip("/")
    name = name[: -len(SUFFIX)] if name.endswith(SUFFIX) else name
    close = difflib.get_close_matches(name, every, n=3, cutoff=0.75)
    tail = name.rsplit("/", 1)[-1]
    close += [n for n in every if n.rsplit("/", 1)[-1] == tail and n not in close]
    return close[:3]


def describe(path: Path) -> str:
    """The ``description`` of a spec, else the first sentence of the file's opening comment."""
    import tomllib

    lines = path.read_text(encoding="utf-8").splitlines()
    for line in lines:
        if line.startswith("description") and "=" in line:
            try:
                value = tomllib.loads(line)["description"]
            except (tomllib.TOMLDecodeError, KeyError):
                break
            if isinstance(value, str) and value:
                return _short(value[0].upper() + value[1:])
            break
    comment = []
    for line in lines:
        if not line.startswith("#"):
            break
        text = line.lstrip("#").strip()
        if not text:
            break
        comment.append(text)
    first = " ".join(comment)
    for m in re.finditer(r"(\S+)\.\s", first + " "):  # the first full stop, not "Fig."
        if m.group(1).lower() not in _ABBREVIATIONS:
            return _short(first[: m.end(1) + 1])
    return _short(first)


def _short(text: str) -> str:
    if len(text) <= DESCRIPTION_WIDTH:
        return text
    return text[: DESCRIPTION_WIDTH - 3].rsplit(" ", 1)[0] + " ..."


def listing() -> list[Shipped]:
    """Every shipped file, sorted by name."""
    out = []
    for name in names():
        path = path_of(name)
        assert path is not None
        group = name.split("/")[0]
        out.append(Shipped(name, path, COMMANDS.get(group, "simulate"), describe(path)))
    return out
