"""Reading scenario and spec files: bounded, and every failure one :class:`InputError`."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

from .._io import read_bytes
from ..errors import InputError


def read_toml(path: Path) -> dict[str, Any]:
    """Read a TOML file, turning every way it can fail into one :class:`InputError`.

    The read is bounded (:func:`jibsway._io.read_bytes`): a symlink loop, a FIFO, an
    endless device or an oversized file is refused rather than waited on.
    """
    src = str(path)
    if path.is_dir():
        raise InputError("(file)", "is a directory; give a scenario .toml file", src)
    raw = read_bytes(path, "(file)", src)  # bounded: no loop, FIFO or endless device
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise InputError("(file)", "is not UTF-8 text", src) from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError("(syntax)", f"not valid TOML: {exc}", src) from None
