"""Output folders: every path stays inside ``--out``, one command at a time, swapped in whole.

Three rules, one mechanism for every command:

* **Containment.** Every path a command writes is a relative name joined under the output
  folder by :func:`inside`, which refuses ``..``, absolute paths, separators, NUL and
  control characters, names a file system or another OS reserves, and symbolic links on the
  way (they could lead out of the folder).  Names from files (a sweep's controller names)
  are checked by :func:`check_name` when the file is read.
* **One command per folder.** :class:`OutputFolder` takes an exclusive ``flock`` on
  ``.jibsway.lock`` in the folder for the whole command (where there is no flock, on
  Windows or a file system without locks, it creates ``.jibsway-held`` exclusively and
  records its process, so that a killed command's file is known stale) and records which
  command owns the folder; a second command into a locked folder, or a command into a
  folder (or part of a folder) that holds another command's output, is refused in one line.
* **Whole outputs.** :meth:`OutputFolder.write` assembles the new output in a temporary
  folder beside ``--out`` (with hard links to the files it does not replace, so nothing
  else in the folder is touched) and exchanges the two folders in one ``renameat2``
  call: a reader, a crash or ``kill -9`` sees the old complete output or the new one, never a
  mix.  Where the exchange is not available (another OS, a file system without it, a
  folder that is a mount point), files are moved one by one with termination signals held,
  the completion marker removed first and written last.  A temporary folder left by a
  killed command is removed by the next command into the same folder.
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import json
import os
import shutil
import signal
import stat
import sys
import tempfile
import time
from collections.abc import Iterable, Iterator, Mapping
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np

from . import __version__
from .engine.result import SimulationResult
from .errors import InputError

COMPLETE_MARKER = "jibsway-complete.json"
LOCK_FILE = ".jibsway.lock"
STAGE_TAG = ".jibsway-new-"
"""Temporary folders are ``.<out name>.jibsway-new-*`` beside the output folder."""
_INNER_TMP = ".jibsway-"
MAX_NAME_BYTES = 255
_RESERVED = {"con", "prn", "aux", "nul", *(f"com{i}" for i in range(10))}
_RESERVED |= {f"lpt{i}" for i in range(10)}
_FORBIDDEN = set('/\\:*?"<>|')
_DELAY_ENV = "JIBSWAY_TEST_WRITE_DELAY"  # seconds per staged file: only tests set it
# A folder written before commands recorded their name is recognised by one of its files.
_LEGACY_SIGNS = (
    ("sweep.json", "sweep"),
    ("trajectory.csv", "simulate"),
    ("table2.csv", "reproduce"),
    ("robustness.csv", "robustness"),
    ("linearization.json", "linearize"),
)


# ------------------------------------------------------------------ containment


def check_name(name: object, key: str = "name", source: str | None = None) -> str:
    """``name`` if it is one safe path component; an InputError saying why not otherwise.

    Refused: empty, ``.``/``..`` or any leading dot (hidden and temporary names are
    jibsway's), separators and the characters Windows forbids (``\\ / : * ? " < > |``),
    NUL and control characters, trailing dots or spaces, names Windows reserves (``CON``,
    ``NUL``, ``COM1``, ...), and more than 255 bytes.
    """
    if not isinstance(name, str) or not name:
        raise InputError(key, "must be a non-empty name", source)
    why = ""
    if name.startswith("."):
        why = "must not start with '.'"
    elif any(c in _FORBIDDEN for c in name):
        bad = next(c for c in name if c in _FORBIDDEN)
        why = f"must not contain {bad!r} (it would name a path, not a file)"
    elif any(ord(c) < 32 or ord(c) == 127 for c in name):
        why = "must not contain control characters"
    elif name.endswith((" ", ".")):
        why = "must not end in a space or a dot"
    elif name.split(".")[0].strip().lower() in _RESERVED:
        why = "is a name Windows reserves for a device"
    else:
        try:
            size = len(name.encode("utf-8"))
        except UnicodeEncodeError:
            why = "must be valid Unicode text"
        else:
            if size > MAX_NAME_BYTES:
                why = f"is {size} bytes; a file name has at most {MAX_NAME_BYTES}"
    if why:
        raise InputError(key, f"{name!r} {why}; it names files in the output folder", source)
    return name


def inside(out: Path, relative: str, key: str = "(output file)", source: str | None = None) -> Path:
    """``out / relative``, refused unless every component is a safe name and no link is crossed.

    ``relative`` uses ``/`` between folders (``"kept/pd-run3/metrics.json"``).
    """
    parts = relative.split("/")
    for part in parts:
        check_name(part, key, source)
    path = out
    for part in parts:
        path = path / part
        if path.is_symlink():
            raise InputError(
                key,
                f"{path} is a symbolic link; jibsway writes only into real folders inside --out",
                source,
            )
    return path


_NOFOLLOW = getattr(os, "O_NOFOLLOW", 0)


def open_inside(folder: Path, name: str, *, exclusive: bool = False, mode: int = 0o666) -> int:
    """A descriptor (read and write) of the file ``name`` in ``folder``, created if missing,
    never through a symbolic link.

    Every file a command creates inside ``--out`` (lock files, temporary files) is opened
    so: a link planted in the file's place would make the command write to the link's
    target wherever it is (or create it, if it dangles).  With ``exclusive`` a file that
    is there already is refused too (``O_EXCL``: the file is new, for temporary names).

    Usage, e.g. for a lock::

        fd = open_inside(out, ".tune.lock")
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            ...
        finally:
            os.close(fd)

    Raises
    ------
    InputError
        (key ``--out``) ``name`` is a symbolic link or not a regular file, or is not one
        path component; or the file cannot be opened.
    FileExistsError
        With ``exclusive``, a regular file of that name is there already.
    """
    if not name or name in (".", "..") or "/" in name or os.sep in name or "\x00" in name:
        raise InputError("--out", f"{name!r} is not one file name", "command line")
    path = Path(folder) / name
    if not _NOFOLLOW and os.path.islink(path):  # an OS without O_NOFOLLOW: check first
        raise InputError("--out", f"{path} is a symbolic link; {_LINKS}", "command line")
    flags = os.O_RDWR | os.O_CREAT | _NOFOLLOW | getattr(os, "O_CLOEXEC", 0)
    flags |= getattr(os, "O_NONBLOCK", 0)  # a FIFO in the file's place must not block
    if exclusive:
        flags |= os.O_EXCL
    try:
        fd = os.open(path, flags, mode)
    except FileExistsError:
        if os.path.islink(path):
            raise InputError(
                "--out", f"{path} is a symbolic link; {_LINKS}", "command line"
            ) from None
        raise
    except OSError as exc:
        if exc.errno == errno.ELOOP or os.path.islink(path):
            raise InputError(
                "--out", f"{path} is a symbolic link; {_LINKS}", "command line"
            ) from None
        raise InputError(
            "--out", f"cannot open {path}: {exc.strerror or exc}", "command line"
        ) from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise InputError("--out", f"{path} is not a regular file; {_LINKS}", "command line")
        if hasattr(os, "set_blocking"):
            os.set_blocking(fd, True)
    except BaseException:
        os.close(fd)
        raise
    return fd


_CLI = "command line"
_LINKS = "jibsway writes only real files and folders inside --out (move it away)"


# ------------------------------------------------------------------ text formats


def csv_text(columns: list[str], table: np.ndarray) -> str:
    """CSV with a header line, as text: :func:`jibsway.trajectory.csv_bytes`, the
    package's one CSV writer (each float the shortest decimal that reads back to the same
    double, bit for bit).

    ``columns`` names the columns of ``table``, shape (rows, columns), float64.
    """
    from .trajectory import csv_bytes

    return csv_bytes(columns, table).decode("utf-8")


def json_text(data: Any) -> str:
    """JSON that turns NaN and infinities into null/strings rather than invalid JSON."""

    def clean(x: Any) -> Any:
        if isinstance(x, float):
            if x != x:
                return None
            if x in (float("inf"), float("-inf")):
                return "inf" if x > 0 else "-inf"
            return x
        if isinstance(x, dict):
            return {k: clean(v) for k, v in x.items()}
        if isinstance(x, list | tuple):
            return [clean(v) for v in x]
        if isinstance(x, np.generic):
            return clean(x.item())
        return x

    return json.dumps(clean(data), indent=2) + "\n"


# ------------------------------------------------------------------ checks before a run


def check_out_dir(
    out: Path, names: Iterable[str] = (), folders: Iterable[str] = (), whole: bool = True
) -> None:
    """Refuse, before anything runs, an output folder that could not receive the output.

    ``names`` are files the command writes (a folder in their place is refused), ``folders``
    the folders it writes into (a file in their place is refused).  ``whole``: the output is
    the folder, which :meth:`OutputFolder.write` replaces whole, so it must not be the
    current folder or hold it (a shell standing there would be left in a removed folder).
    """
    if not str(out).strip():
        raise InputError("--out", "must name a folder", "command line")
    if whole:
        check_not_current(out)
    if out.is_symlink() and not out.exists():
        raise InputError("--out", f"{out} is a broken symbolic link or a link loop", "command line")
    if out.exists() and not out.is_dir():
        raise InputError("--out", f"{out} exists and is not a folder", "command line")
    ancestor = out
    while not ancestor.exists() and ancestor != ancestor.parent:
        if ancestor.is_symlink():
            raise InputError("--out", f"{ancestor} is a broken symbolic link", "command line")
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise InputError(
            "--out", f"{ancestor} is a file, so {out} cannot be created", "command line"
        )
    if not os.access(ancestor, os.W_OK):
        raise InputError("--out", f"{ancestor} is not writable", "command line")
    for name in names:
        if (out / name).is_dir():
            raise InputError(
                "--out", f"{out / name} is a folder; cannot write {name}", "command line"
            )
    for name in folders:
        path = out / name
        if path.is_symlink() or (path.exists() and not path.is_dir()):
            raise InputError(
                "--out", f"{path} is not a folder; cannot write {name}/ into it", "command line"
            )


def check_not_current(out: Path) -> None:
    """Refuse an output folder that is the current folder or one of the folders above it."""
    try:
        here = Path.cwd().resolve()
    except OSError:  # the current folder is gone already: nothing to protect
        return
    real = _real_path(Path(out))
    if real == here or real in here.parents:
        which = "the current folder" if real == here else f"above the current folder {here}"
        raise InputError(
            "--out",
            f"{out} is {which}; an output folder is replaced whole when the command writes "
            "it, which would leave this shell in a removed folder: give a folder of its own "
            f"(e.g. {Path(out) / 'out'})",
            "command line",
        )


def check_out_value(value: object) -> None:
    """Refuse an empty ``--out`` (a path from an unset shell variable): ``Path("")`` is
    the current folder, which no one means by it."""
    if isinstance(value, str) and not value.strip():
        raise InputError(
            "--out",
            "is empty (an unset shell variable?); give a folder or file name",
            "command line",
        )


def check_file_out(out: Path, command: str) -> None:
    """Refuse a file ``--out`` that is part of the completed output of another command."""
    found = _enclosing_output(_real_path(Path(out)), exact=True)
    if found is not None and found[1] != command:
        raise InputError(
            "--out",
            f"{out} is part of the output of `jibsway {found[1]}` in {found[0]}; give another name",
            "command line",
        )


# ------------------------------------------------------------------ the folder lock


_MAX_RECORD_BYTES = 2**26  # a marker lists file names: 64 MiB is millions of them


def _read_json(path: Path) -> dict[str, Any]:
    """A record of jibsway's (a marker, a lock); {} for anything else, links included."""
    try:
        st = os.lstat(path)
        if not stat.S_ISREG(st.st_mode) or st.st_size > _MAX_RECORD_BYTES:
            return {}
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError, RecursionError):  # RecursionError: nested past the stack
        return {}
    return data if isinstance(data, dict) else {}


def listed_files(folder: Path) -> list[str]:
    """The files that the marker of ``folder`` lists (relative names; [] without one)."""
    files = _read_json(Path(folder) / COMPLETE_MARKER).get("files")
    return [f for f in files if isinstance(f, str)] if isinstance(files, list) else []


def owner_of(folder: Path) -> str | None:
    """The command whose output ``folder`` holds, or None (empty, or not jibsway's)."""
    for path in (folder / LOCK_FILE, folder / COMPLETE_MARKER):
        command = _read_json(path).get("command")
        if isinstance(command, str) and command:
            return command
    if (folder / COMPLETE_MARKER).is_file() or (folder / "sweep.json").is_file():
        for sign, command in _LEGACY_SIGNS:
            if (folder / sign).exists():
                return command
    return None


def _enclosing_output(path: Path, exact: bool = False) -> tuple[Path, str] | None:
    """A folder above ``path`` whose completed output has ``path`` in it, and its command.

    With ``exact``, ``path`` is a file that must be listed itself; otherwise a folder that
    must hold a listed file.
    """
    for parent in path.parents:
        marker = _read_json(parent / COMPLETE_MARKER)
        files = marker.get("files")
        if not isinstance(files, list):
            continue
        rel = path.relative_to(parent).as_posix()
        if exact:
            hit = rel in files
        else:
            hit = any(isinstance(f, str) and f.startswith(rel + "/") for f in files)
        if hit:
            return parent, str(marker.get("command") or owner_of(parent) or "jibsway")
    return None


_HELD: dict[Path, OutputFolder] = {}


class Staged:
    """A file of the output written already, as the command went (a streamed trajectory).

    It sits in the folder's scratch folder (:meth:`OutputFolder.scratch`) until
    :meth:`OutputFolder.write` puts it in the new output with the other files, whole.
    """

    def __init__(self, path: Path) -> None:
        self.path = Path(path)


Content = str | bytes | Staged


class OutputFolder:
    """The output folder of one command, locked for as long as the command runs.

    Use as a context manager, after the input is validated and before the work starts::

        with OutputFolder(out, "simulate", files=RUN_FILES) as folder:
            ...  # compute
            folder.write(files)

    Parameters
    ----------
    out
        The folder (created if missing; removed again if the command writes nothing).
    command
        The subcommand's name, recorded in the folder.
    files, folders
        What the command writes, checked by :func:`check_out_dir`.
    owner
        ``True`` for commands whose output is the folder (``simulate``, ``sweep``, ...);
        ``False`` for commands that add single files to a folder (``plot``, ``view``,
        ``animate``): they take the lock but do not claim the folder, and are refused only
        a file that is part of another command's output.
    """

    def __init__(
        self,
        out: Path,
        command: str,
        files: Iterable[str] = (),
        folders: Iterable[str] = (),
        owner: bool = True,
    ) -> None:
        self.out = Path(out)
        self.command = command
        self.files = tuple(files)
        self.folders = tuple(folders)
        self.owner = owner
        self._fd: int | None = None
        self._scratch: Path | None = None
        self._new_lock = False
        self._created: Path | None = None
        self._real = self.out
        # what the folder held when the command took it (see _claim): what it may replace
        self._prior: str | None = None
        self._listed: set[str] = set()
        self._marked = False
        self._fresh = True
        self._interrupted = False
        self._wrote: set[str] = set()
        self._held_file = False  # locked by HELD_FILE (_file_lock), not by flock

    # -- entering and leaving

    def __enter__(self) -> OutputFolder:
        check_out_dir(self.out, self.files, self.folders, whole=self.owner)
        real = _real_path(self.out)
        if real in _HELD:  # this process holds it already (a command calling another)
            raise InputError("--out", f"{self.out} is already being written", "command line")
        enclosing = _enclosing_output(real) if self.owner else None
        if enclosing is not None:
            where, command = enclosing
            raise InputError(
                "--out",
                f"{self.out} is part of the output of `jibsway {command}` in {where}; "
                "give a folder of its own",
                "command line",
            )
        if not real.exists():
            top = real
            while not top.parent.exists():
                top = top.parent
            real.mkdir(parents=True, exist_ok=True)
            self._created = top
        self._real = real
        try:
            self._lock()
            if self.owner:
                self._claim()
            self._remove_stale()
        except BaseException:
            self._release()
            raise
        _HELD[real] = self
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        _HELD.pop(self._real, None)
        if self._scratch is not None:  # written or not, a streamed file goes with the command
            shutil.rmtree(self._scratch, ignore_errors=True)
            self._scratch = None
        self._release()

    def _lock(self) -> None:
        path = self._real / LOCK_FILE
        self._new_lock = not os.path.lexists(path)
        fd = open_inside(self._real, LOCK_FILE)
        try:
            held = _os_lock(fd, path)
            if held is None:  # no flock here (Windows, a file system without locks)
                held = _file_lock(self._real)
                self._held_file = held
        except BaseException:
            os.close(fd)
            raise
        if not held:
            os.close(fd)
            holder = _read_json(path)
            who = f"`jibsway {holder['command']}`" if holder.get("command") else "a command"
            pid = f", process {holder['pid']}" if holder.get("pid") else ""
            raise InputError(
                "--out",
                f"{self.out} is being written by another jibsway command ({who}{pid}); "
                "wait for it to finish, or give another folder",
                "command line",
            ) from None
        self._fd = fd

    def _claim(self) -> None:
        """Refuse a folder that holds another command's output; note what it holds (for
        :meth:`_may_replace`); record ours."""
        assert self._fd is not None
        found = owner_of(self._real)
        if found is not None and found != self.command:
            raise InputError(
                "--out",
                f"{self.out} holds the output of `jibsway {found}`; give another folder "
                f"for `jibsway {self.command}`",
                "command line",
            )
        self._prior = found
        files = _read_json(self._real / COMPLETE_MARKER).get("files")
        self._marked = isinstance(files, list)
        self._listed = (
            {f for f in files if isinstance(f, str)} if isinstance(files, list) else set()
        )
        entries = {p.name for p in self._real.iterdir()} - {LOCK_FILE}
        self._fresh = not {e for e in entries if not e.startswith(_INNER_TMP)}
        self._interrupted = found == self.command and bool(
            _read_json(self._real / LOCK_FILE).get("writing")
        )
        record = {"command": self.command, "pid": os.getpid(), "jibsway_version": __version__}
        if self._interrupted:  # until this command writes, the earlier one's files stay its
            record["writing"] = True
        _rewrite(self._fd, json_text(record).encode())

    def wrote(self, names: Iterable[str]) -> None:
        """Note files this command wrote into the folder itself (a sweep's table as its
        chunks arrive): :meth:`write` may replace them."""
        self._wrote.update(names)
        self._writing()

    def _writing(self) -> None:
        """Record in the lock that this command has begun to write the folder: if it is
        killed now, the files of its names there are its own (see :meth:`_may_replace`)."""
        if self._fd is None or not self.owner:
            return
        record = json_text(
            {
                "command": self.command,
                "pid": os.getpid(),
                "jibsway_version": __version__,
                "writing": True,
            }
        ).encode()
        _rewrite(self._fd, record)

    def _may_replace(self, name: str) -> bool:
        """Whether the file ``name`` that is in the folder is this command's to replace:
        the folder was empty, the marker lists it, this command wrote it, or the last
        command of this kind here was killed while writing (its lock says so, no marker)."""
        if self._fresh or name in self._listed or name in self._wrote:
            return True
        return self._interrupted and not self._marked

    def _remove_stale(self) -> None:
        """Temporary folders of commands that were killed while writing here."""
        parent = self._real.parent
        with contextlib.suppress(OSError):
            for stale in parent.glob(f".{self._real.name}{STAGE_TAG}*"):
                shutil.rmtree(stale, ignore_errors=True)
        with contextlib.suppress(OSError):
            for stale in self._real.glob(f"{_INNER_TMP}*"):
                if stale.is_dir() and not stale.is_symlink():
                    shutil.rmtree(stale, ignore_errors=True)

    def _release(self) -> None:
        if self._fd is not None:
            if self._held_file:
                _file_unlock(self._real)
                self._held_file = False
            if not self.owner and self._new_lock:  # a file writer leaves no lock file behind
                (self._real / LOCK_FILE).unlink(missing_ok=True)
            os.close(self._fd)  # closing the descriptor releases the flock
            self._fd = None
        if self._created is not None:  # nothing was written: leave no empty folder behind
            with contextlib.suppress(OSError):
                entries = {p.name for p in self._real.iterdir()}
                if entries <= {LOCK_FILE}:
                    (self._real / LOCK_FILE).unlink(missing_ok=True)
                    path = self._real
                    while True:
                        path.rmdir()
                        if path == self._created:
                            break
                        path = path.parent

    # -- writing

    def scratch(self) -> Path:
        """A private folder, inside the output folder, for files written as the command
        goes (:class:`Staged`); removed when the command ends, and by the next command if
        this one was killed.  Its files never show in the output until :meth:`write`."""
        if self._scratch is None:
            self._scratch = Path(tempfile.mkdtemp(prefix=_INNER_TMP + "stream-", dir=self._real))
        return self._scratch

    def write(self, files: Mapping[str, Content], drop: Iterable[str] = ()) -> None:
        """Replace this command's output by ``files`` (relative name -> content), whole.

        The folder's marker ``jibsway-complete.json`` lists them, names the command and
        records the provenance (:func:`jibsway.provenance.collect`: versions, OS, CPU and
        the package's source hash).
        ``drop`` names earlier output files that the new output no longer has (they go with
        the swap, so the folder never shows them beside the new files).
        """
        targets = {name: inside(self._real, name) for name in files}
        _check_distinct(self.out, files)
        drop = tuple(n for n in drop if n not in files)
        for name in drop:
            inside(self._real, name)
        # only what this command wrote goes: another file of such a name stays
        drop = tuple(n for n in drop if self._may_replace(n))
        owners: dict[Path, str | None] = {}
        for name, target in targets.items():  # never replace or hide what is not a file
            if target.is_dir():
                raise InputError(
                    "--out", f"{target} is a folder; cannot write {name}", "command line"
                )
            if os.path.lexists(target) and not self._may_replace(name):
                raise InputError("--out", _not_ours(self.out / name, self.command), "command line")
            for parent in target.parents:
                if parent == self._real:
                    break
                if parent.exists() and not parent.is_dir():
                    raise InputError(
                        "--out", f"{parent} is not a folder; cannot write {name}", "command line"
                    )
                if parent not in owners:
                    owners[parent] = owner_of(parent) if parent.is_dir() else None
                if owners[parent] is not None:
                    raise InputError(
                        "--out",
                        f"{parent} holds the output of `jibsway {owners[parent]}`; "
                        f"`jibsway {self.command}` would write {name} into it: move it away, "
                        "or give another folder",
                        "command line",
                    )
        self._created = None  # from now on the folder is the command's output
        self._writing()
        from .provenance import collect

        marker = json_text(
            {
                "jibsway_version": __version__,
                "command": self.command,
                "files": sorted(files),
                "provenance": collect(),  # what made it: `jibsway provenance` compares
            }
        )
        stage = self._new_stage()
        if stage is not None:
            try:
                _write_tree(stage, files)
                known: set[str] = set()
                _link_others(self._real, stage, {*files, *drop}, known)
                _put(stage / COMPLETE_MARKER, marker)
                _exchange(stage, self._real)
            except OSError as exc:
                if exc.errno not in _NO_EXCHANGE:
                    shutil.rmtree(stage, ignore_errors=True)
                    raise
                shutil.rmtree(stage, ignore_errors=True)
            else:
                _adopt_late_entries(stage, self._real, known, {*files, *drop})
                shutil.rmtree(stage, ignore_errors=True)
                return
            finally:
                if stage.exists():
                    shutil.rmtree(stage, ignore_errors=True)
        self._write_in_place(files, targets, marker, drop)

    def add(self, files: dict[str, str | bytes]) -> None:
        """Add or replace single files (figures of ``plot``), each by an atomic rename.

        Refused for a file that is part of another command's output.
        """
        for name in files:
            target = inside(self._real, name)
            if target.is_dir():
                raise InputError("--out", f"{target} is a folder; give a file name", "command line")
            found = _enclosing_output(target, exact=True)
            if found is not None and found[1] != self.command:
                raise InputError(
                    "--out",
                    f"{self.out / name} is part of the output of `jibsway {found[1]}` in "
                    f"{found[0]}; give another name",
                    "command line",
                )
        for name, content in files.items():
            target = inside(self._real, name)
            target.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(prefix=f".{target.name}-", suffix=".tmp", dir=target.parent)
            try:
                with os.fdopen(fd, "wb") as fh:
                    _write_content(fh, content)
                os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes it private; a result is not
                os.replace(tmp, target)
            finally:
                Path(tmp).unlink(missing_ok=True)

    def _new_stage(self) -> Path | None:
        """A temporary folder beside the output folder, on its file system; None if not."""
        real = self._real
        if real.parent == real or os.path.ismount(real):
            return None
        try:
            stage = Path(tempfile.mkdtemp(prefix=f".{real.name}{STAGE_TAG}", dir=real.parent))
        except OSError:
            return None
        if os.stat(stage).st_dev != os.stat(real).st_dev:
            shutil.rmtree(stage, ignore_errors=True)
            return None
        os.chmod(stage, os.stat(real).st_mode & 0o7777)
        return stage

    def _write_in_place(
        self,
        files: Mapping[str, Content],
        targets: dict[str, Path],
        marker: str,
        drop: tuple[str, ...],
    ) -> None:
        tmp = Path(tempfile.mkdtemp(prefix=_INNER_TMP, dir=self._real))
        try:
            _write_tree(tmp, files)
            with _signals_held():
                (self._real / COMPLETE_MARKER).unlink(missing_ok=True)
                for name in drop:
                    (self._real / name).unlink(missing_ok=True)
                for name, dest in targets.items():
                    dest.parent.mkdir(parents=True, exist_ok=True)
                    os.replace(tmp / name, dest)
                _put(tmp / COMPLETE_MARKER, marker)
                os.replace(tmp / COMPLETE_MARKER, self._real / COMPLETE_MARKER)
        finally:
            shutil.rmtree(tmp, ignore_errors=True)


def _not_ours(path: Path, command: str) -> str:
    return (
        f"{path} is there already and no earlier `jibsway {command}` wrote it (it is not in "
        f"the folder's {COMPLETE_MARKER}); move it away, or give another folder"
    )


def _check_distinct(out: Path, files: Iterable[str]) -> None:
    """Refuse two output names that a case-insensitive or normalizing file system (macOS,
    Windows) takes for one file: the second would replace the first."""
    import unicodedata

    seen: dict[str, str] = {}
    for name in files:
        key = unicodedata.normalize("NFC", name).casefold()
        if key in seen and seen[key] != name:
            raise InputError(
                "--out",
                f"{out / seen[key]} and {out / name} would be one file on macOS or Windows; "
                "give the inputs names that differ by more than case",
                "command line",
            )
        seen[key] = name


def mark_written(out: Path, names: Iterable[str]) -> None:
    """Note, for the command holding ``out``, files it wrote there itself
    (:meth:`OutputFolder.wrote`); nothing when no command of this process holds it."""
    held = _HELD.get(_real_path(Path(out)))
    if held is not None:
        held.wrote(names)


_COMMAND = ["jibsway"]


def set_command(name: str) -> None:
    """Name the running subcommand (``cli.main`` does): the owner :func:`write_files` records."""
    _COMMAND[0] = name


def output_folder(
    out: Path,
    command: str | None = None,
    files: Iterable[str] = (),
    folders: Iterable[str] = (),
    owner: bool = True,
) -> contextlib.AbstractContextManager[OutputFolder]:
    """The :class:`OutputFolder` of ``out`` as a context manager.

    If this process holds ``out`` already (a command that locked it calls code that writes
    there), that one is given back and stays held.  ``command`` defaults to the running
    subcommand (:func:`set_command`).
    """
    held = _HELD.get(_real_path(Path(out)))
    if held is not None:
        return contextlib.nullcontext(held)
    return OutputFolder(Path(out), command or _COMMAND[0], files, folders, owner)


def write_files(out: Path, files: Mapping[str, Content], command: str | None = None) -> None:
    """Write ``files`` (relative name -> content) as the whole output of a command in ``out``.

    Within ``with output_folder(out, ...)`` this is that folder's :meth:`OutputFolder.write`;
    otherwise the folder is locked and claimed for the write alone.
    """
    with output_folder(Path(out), command) as folder:
        folder.write(files)


# ------------------------------------------------------------------ locks

HELD_FILE = ".jibsway-held"
"""Where there is no ``flock``: the file whose exclusive creation holds the folder."""
# errno values of a file system or OS that has no flock (the lock file takes over)
_NO_LOCKS = {errno.ENOLCK, errno.ENOSYS, errno.EOPNOTSUPP}
if hasattr(errno, "ENOTSUP"):
    _NO_LOCKS.add(errno.ENOTSUP)


def _os_lock(fd: int, path: Path) -> bool | None:
    """Take ``flock`` on ``fd``: True when taken, False when another process holds it,
    None where there is no flock (Windows has no ``fcntl``; some network file systems
    refuse it), so that :func:`_file_lock` takes over."""
    try:
        import fcntl
    except ImportError:
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError as exc:
        if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
            return False
        if exc.errno in _NO_LOCKS:
            return None
        raise InputError(
            "--out", f"cannot lock {path}: {exc.strerror or exc}", "command line"
        ) from None
    return True


def _process_start(pid: int) -> float | None:
    """When the process ``pid`` started (psutil's clock), None when there is none, 0.0
    when it is alive but its start time cannot be read (another user's, or no psutil)."""
    try:
        import psutil
    except ImportError:
        psutil = None
    if psutil is not None:
        try:
            return float(psutil.Process(pid).create_time())
        except (psutil.NoSuchProcess, psutil.ZombieProcess):
            return None
        except psutil.Error:  # AccessDenied: alive, another user's
            return 0.0
    if os.name == "nt":  # os.kill(pid, 0) would terminate it there: count it alive
        return 0.0
    try:  # POSIX without psutil: alive or not, no start time to tell a reused pid
        os.kill(pid, 0)
    except ProcessLookupError:
        return None
    except OSError:  # EPERM: alive, another user's
        pass
    return 0.0


def _file_lock(folder: Path) -> bool:
    """Hold ``folder`` by creating :data:`HELD_FILE` exclusively (``O_EXCL``), recording
    this process and its start time; False when a live process holds it.

    A file left by a killed command on this host is stale: its process is gone, or the
    pid now names a process that started later.  Stale files are replaced; the inode read
    is compared with the one removed, which narrows, but does not close, the window in
    which two commands breaking one stale lock at once both win (an inode can be reused):
    the price of a file system without flock.  A file written on another host (a network
    file system shared by two machines) is never judged from here: it holds the folder
    until its command removes it, or a person does.
    """
    path = folder / HELD_FILE
    me = os.getpid()
    for _ in range(3):
        try:
            fd = open_inside(folder, HELD_FILE, exclusive=True)
        except FileExistsError:
            try:
                before = os.lstat(path)
            except FileNotFoundError:
                continue  # released meanwhile: try again
            holder = _read_json(path)
            pid, started = holder.get("pid"), holder.get("started")
            host = holder.get("host")
            if isinstance(host, str) and host != _host():
                return False  # another machine's process: its liveness is not ours to judge
            if isinstance(pid, int) and not isinstance(pid, bool) and pid > 0:
                alive = _process_start(pid)
                recorded = started if isinstance(started, int | float) else None
                same = alive is not None and (
                    not alive or recorded is None or abs(alive - recorded) < 1.0
                )
                if same:
                    return False
            elif time.time() - before.st_mtime < 10.0:  # being written by its creator
                return False
            with contextlib.suppress(OSError):
                if os.lstat(path).st_ino == before.st_ino:
                    os.unlink(path)
            continue
        try:
            record = {"pid": me, "started": _process_start(me) or 0.0, "host": _host()}
            os.write(fd, json_text(record).encode())
        finally:
            os.close(fd)
        return True
    return False


def _host() -> str:
    """This machine's name, as a lock file records it."""
    import socket

    return socket.gethostname()


def _file_unlock(folder: Path) -> None:
    """Remove :data:`HELD_FILE` if this process holds it."""
    path = folder / HELD_FILE
    if _read_json(path).get("pid") == os.getpid():
        with contextlib.suppress(OSError):
            path.unlink()


def _rewrite(fd: int, data: bytes) -> None:
    """Replace the whole content of the open file ``fd`` by ``data`` (a lock's record)."""
    os.ftruncate(fd, 0)
    if hasattr(os, "pwrite"):
        os.pwrite(fd, data, 0)
    else:  # Windows
        os.lseek(fd, 0, os.SEEK_SET)
        os.write(fd, data)


# ------------------------------------------------------------------ helpers

# errno values that mean "this file system or OS cannot exchange (or link) here"
_NO_EXCHANGE = {errno.EINVAL, errno.ENOSYS, errno.EXDEV, errno.EPERM, errno.EMLINK}
if hasattr(errno, "ENOTSUP"):
    _NO_EXCHANGE.add(errno.ENOTSUP)
_RENAME_EXCHANGE = 2
_renameat2: Any = None
_LINUX = sys.platform.startswith("linux")  # renameat2 is Linux's alone


def _exchange(a: Path, b: Path) -> None:
    """Swap the folders ``a`` and ``b`` in one system call (Linux ``renameat2``)."""
    global _renameat2
    if _renameat2 is None:
        if not _LINUX:
            raise OSError(errno.ENOSYS, "no renameat2 on this OS")
        try:
            fn = ctypes.CDLL(None, use_errno=True).renameat2
        except (OSError, AttributeError):
            raise OSError(errno.ENOSYS, "no renameat2 in this C library") from None
        fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
        fn.restype = ctypes.c_int
        _renameat2 = fn
    at_cwd = -100
    if _renameat2(at_cwd, os.fsencode(a), at_cwd, os.fsencode(b), _RENAME_EXCHANGE) != 0:
        code = ctypes.get_errno()
        raise OSError(code, os.strerror(code), str(b))


def _real_path(out: Path) -> Path:
    from ._io import resolve

    return resolve(Path(out), "--out", "command line")


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _write_content(fh: Any, content: str | bytes) -> None:
    if isinstance(content, bytes):
        fh.write(content)
        return
    step = 2**24  # encode a slice at a time: no second full-size copy of a large text
    for i in range(0, len(content), step):
        fh.write(content[i : i + step].encode("utf-8"))


def _put(path: Path, content: str | bytes) -> None:
    """Write a new file of a temporary folder (never through a link, never over a file)."""
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | _NOFOLLOW | getattr(os, "O_CLOEXEC", 0)
    with os.fdopen(os.open(path, flags, 0o666), "wb") as fh:
        _write_content(fh, content)


def _write_tree(root: Path, files: Mapping[str, Content]) -> None:
    delay = float(os.environ.get(_DELAY_ENV, "0") or 0)
    for name, content in files.items():
        target = root / name
        target.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(content, Staged):  # linked, not moved: a fallback may need it again
            try:
                os.link(content.path, target)
            except OSError:
                shutil.copyfile(content.path, target)
        else:
            _put(target, content)
        if delay > 0:
            time.sleep(delay)


def _link_others(
    src: Path, dst: Path, produced: set[str], known: set[str], prefix: str = ""
) -> None:
    """Hard-link into ``dst`` every entry of ``src`` that the new output does not replace.

    ``known`` collects every entry seen (relative path), so entries that appear later can
    be told apart.
    """
    skip = {COMPLETE_MARKER} if not prefix else set()
    for entry in os.scandir(src):
        rel = prefix + entry.name
        known.add(rel)
        if rel in produced or entry.name in skip:
            continue
        if not prefix and entry.name.startswith(_INNER_TMP) and entry.is_dir():
            continue  # a temporary folder of an interrupted in-place write
        target = dst / entry.name
        if entry.is_dir(follow_symlinks=False):
            target.mkdir(exist_ok=True)
            _link_others(Path(entry.path), target, produced, known, rel + "/")
            # after its entries: a read-only folder of the user's could not take them
            os.chmod(target, entry.stat(follow_symlinks=False).st_mode & 0o7777)
        elif not os.path.lexists(target):
            os.link(entry.path, target, follow_symlinks=False)


def _adopt_late_entries(
    old: Path, new: Path, known: set[str], produced: set[str], prefix: str = ""
) -> None:
    """Move into ``new`` what another program put into ``old`` while ``new`` was assembled:
    new entries, and files it replaced by another (an editor saving a file renames a new
    copy over it, so the hard link taken before holds the old text)."""
    for entry in os.scandir(old):
        rel = prefix + entry.name
        target = new / entry.name
        if rel not in known and not os.path.lexists(target):
            with contextlib.suppress(OSError):
                os.rename(entry.path, target)
        elif entry.is_dir(follow_symlinks=False) and target.is_dir() and not target.is_symlink():
            _adopt_late_entries(Path(entry.path), target, known, produced, rel + "/")
        elif rel not in produced and (prefix or entry.name != COMPLETE_MARKER):
            with contextlib.suppress(OSError):
                if os.lstat(target).st_ino != entry.inode():
                    os.rename(entry.path, target)


@contextlib.contextmanager
def _signals_held() -> Iterator[None]:
    """Hold SIGTERM, SIGINT and SIGHUP while the files of an in-place write move (where
    signals can be held: Windows has neither SIGHUP nor ``pthread_sigmask``)."""
    if not hasattr(signal, "pthread_sigmask"):
        yield
        return
    sigs = {getattr(signal, n) for n in ("SIGTERM", "SIGINT", "SIGHUP") if hasattr(signal, n)}
    old = signal.pthread_sigmask(signal.SIG_BLOCK, sigs)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


# ------------------------------------------------------------------ run folders

RUN_FILES = ("trajectory.csv", "scenario.resolved.toml", "controller.json", "metrics.json")


def run_files(
    result: SimulationResult,
    resolved_toml: str,
    controller: dict[str, Any],
    metrics: dict[str, Any],
    fmt: str = "csv",
    trajectory: bool = True,
) -> dict[str, str | bytes]:
    """The files of one ``simulate`` run folder, the trajectory in format ``fmt``
    (:mod:`jibsway.trajectory`); without ``trajectory`` (streamed to a file already)."""
    from .trajectory import file_name, table_bytes

    files: dict[str, str | bytes] = {}
    if trajectory:
        files[file_name(fmt)] = table_bytes(fmt, result.columns(), result.table(), resolved_toml)
    files["scenario.resolved.toml"] = resolved_toml
    files["controller.json"] = json_text({"jibsway_version": __version__, **controller})
    files["metrics.json"] = json_text({"jibsway_version": __version__, **metrics})
    return files


def _marker_of(path: Path) -> Path:
    """The completion marker that covers ``path``: the folder's own, or that of the
    completed output ``path`` is part of (a run folder inside a reproduce or sweep)."""
    from ._io import resolve

    real = resolve(path, "FOLDER", "command line")
    if not real.exists():
        raise InputError(
            "FOLDER",
            f"{path} does not exist; give the output folder of a jibsway command",
            "command line",
        )
    if real.is_dir() and (real / COMPLETE_MARKER).exists():
        return real / COMPLETE_MARKER
    if real.is_file() and real.name == COMPLETE_MARKER:
        return real
    found = _enclosing_output(real, exact=real.is_file())
    if found is not None:
        return found[0] / COMPLETE_MARKER
    raise InputError(
        "FOLDER",
        f"{path} holds no {COMPLETE_MARKER} and is not part of a completed jibsway output; "
        "give the output folder of a jibsway command",
        "command line",
    )


def recorded_provenance(path: Path) -> tuple[dict[str, str], Path]:
    """The provenance record of the output ``path`` (a folder, or a file or folder inside
    one), and the marker it was read from.

    Raises
    ------
    InputError
        (exit 2 on the command line) ``path`` is missing, not a jibsway output, or its
        marker is not a JSON object with a ``provenance`` object of text values.
    """
    from ._io import read_bytes
    from .provenance import MAX_MARKER_BYTES

    marker = _marker_of(Path(path))
    raw = read_bytes(marker, "FOLDER", str(marker), limit=MAX_MARKER_BYTES, what="marker")
    try:
        data = json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, ValueError, RecursionError):  # nested past the stack
        raise InputError("(marker)", "is not valid JSON", str(marker)) from None
    if not isinstance(data, dict):
        raise InputError("(marker)", "must be a JSON object", str(marker))
    record = data.get("provenance")
    if record is None:
        version = data.get("jibsway_version")
        by = f"jibsway {version}" if isinstance(version, str) else "a jibsway"
        raise InputError(
            "provenance",
            f"is not recorded: the folder was written by {by} that did not record it; "
            "run its command again to record it",
            str(marker),
        )
    if not isinstance(record, dict) or not all(
        isinstance(k, str) and isinstance(v, str) for k, v in record.items()
    ):
        raise InputError("provenance", "must be an object of text values", str(marker))
    return dict(record), marker


def check_provenance(path: Path) -> list[str]:
    """The differences (:func:`jibsway.provenance.differences`) between the provenance of
    the output ``path`` and the running installation; [] when the folder was made by one
    like it.

    Raises :class:`InputError` as :func:`recorded_provenance` does.
    """
    from .provenance import collect, differences

    record, _ = recorded_provenance(path)
    return differences(record, collect())
