"""Reading input files without a hang, an unbounded read or a traceback.

Every file a command reads from a path it was given (scenario, sweep spec, replay CSV, a
run folder's files) goes through :func:`read_bytes` or :func:`check_readable`: a symlink
loop, a directory, a FIFO or socket (whose read could block for ever), a device that never
ends (``/dev/zero``) or an unreadable file is one :class:`InputError` naming the path.
"""

from __future__ import annotations

import errno
import os
import select
import stat
import time
from pathlib import Path

from .errors import InputError

MAX_TEXT_BYTES = 16 * 2**20
"""Largest scenario or spec file read [bytes]: a hand-written TOML file is a few kB."""
MAX_TABLE_BYTES = 1 * 2**30
"""Largest data table read (a replay CSV): 1 GiB is about 20 million rows."""
READ_TIMEOUT = 10.0
"""Seconds a device may take to give its bytes (a terminal waiting for input does not)."""

_KINDS = {
    stat.S_IFIFO: "a FIFO (named pipe)",
    stat.S_IFSOCK: "a socket",
    stat.S_IFDIR: "a directory",
}


def _os_error(exc: OSError) -> str:
    if exc.errno == errno.ELOOP:
        return "is a symbolic link loop"
    if exc.errno in (errno.ENOENT, errno.ENOTDIR):
        return "no such file"
    return f"cannot be read: {exc.strerror or exc}"


def resolve(path: Path, key: str = "(file)", source: str | None = None) -> Path:
    """``path`` made absolute with its links followed; a symlink loop, or a NUL character
    (no file has one in its name), is an InputError."""
    if "\x00" in str(path):
        raise InputError(key, f"{str(path)!r} has a NUL character; no file is named so", source)
    try:
        return path.resolve()
    except (RuntimeError, OSError):  # Python < 3.13 raises RuntimeError on a loop
        raise InputError(key, f"{path} is a symbolic link loop", source) from None


def check_readable(path: Path, key: str = "(file)", source: str | None = None) -> os.stat_result:
    """Refuse what cannot be read as a file; return its ``stat``.

    ``source`` defaults to the path itself, so the one-line message names it.
    """
    where = source if source is not None else str(path)
    if "\x00" in str(path):
        raise InputError(key, f"{str(path)!r} has a NUL character; no file is named so", where)
    try:
        st = os.stat(path)
    except OSError as exc:
        raise InputError(key, _os_error(exc), where) from None
    kind = _KINDS.get(stat.S_IFMT(st.st_mode))
    if kind is not None:
        raise InputError(key, f"is {kind}; give a regular file", where)
    return st


def read_bytes(
    path: Path,
    key: str = "(file)",
    source: str | None = None,
    limit: int = MAX_TEXT_BYTES,
    what: str = "file",
) -> bytes:
    """The bytes of ``path``, at most ``limit`` of them, within :data:`READ_TIMEOUT`.

    Raises
    ------
    InputError
        Naming ``source`` (default: the path) for a missing file, a symlink loop, a
        directory, FIFO or socket, an unreadable file, more than ``limit`` bytes, or a
        device that gives nothing for :data:`READ_TIMEOUT` seconds.
    """
    where = source if source is not None else str(path)
    check_readable(path, key, where)
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except OSError as exc:
        raise InputError(key, _os_error(exc), where) from None
    chunks: list[bytes] = []
    size = 0
    deadline = time.monotonic() + READ_TIMEOUT
    try:
        st = os.fstat(fd)
        kind = _KINDS.get(stat.S_IFMT(st.st_mode))  # it may have changed since the check
        if kind is not None:
            raise InputError(key, f"is {kind}; give a regular file", where)
        if stat.S_ISREG(st.st_mode) and st.st_size > limit:
            raise InputError(key, f"is {st.st_size:,} bytes; a {what} has at most {limit:,}", where)
        while True:
            try:
                block = os.read(fd, min(2**20, limit + 1 - size))
            except BlockingIOError:
                left = deadline - time.monotonic()
                if left <= 0 or not select.select([fd], [], [], left)[0]:
                    raise InputError(
                        key, f"gave nothing to read for {READ_TIMEOUT:g} s; give a file", where
                    ) from None
                continue
            except OSError as exc:
                raise InputError(key, _os_error(exc), where) from None
            if not block:
                break
            chunks.append(block)
            size += len(block)
            if size > limit:
                raise InputError(key, f"is more than {limit:,} bytes; give a {what}", where)
    finally:
        os.close(fd)
    return b"".join(chunks)
