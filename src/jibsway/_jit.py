"""One place that decides how jibsway's kernels are compiled and cached.

numba's on-disk cache checks only the source file that defines a function.  The engine
calls kernels defined in other files, so an edit to a controller would leave a stale
compiled engine behind.  Every jibsway kernel is therefore cached in a folder keyed by
a hash of the whole package's source: any change anywhere gives a fresh cache.
"""

from __future__ import annotations

import contextlib
import os
import stat
import tempfile
import warnings
from collections.abc import Callable
from functools import lru_cache
from pathlib import Path
from typing import Any, TypeVar

import numba
from numba.core import config as numba_config
from numba.core.caching import FunctionCache, NullCache

from .errors import JibswayWarning
from .provenance import source_hash as source_hash  # the cache's key, and provenance's

F = TypeVar("F", bound=Callable[..., Any])


@lru_cache(maxsize=1)
def cache_dir() -> str:
    """The folder that holds jibsway's compiled kernels.

    ``$NUMBA_CACHE_DIR/jibsway`` when that is set; else ``numba`` in the user cache
    folder of the platform (platformdirs: ``$XDG_CACHE_HOME/jibsway`` or
    ``~/.cache/jibsway`` on Linux, ``~/Library/Caches/jibsway`` on macOS,
    ``%LOCALAPPDATA%/jibsway/Cache`` on Windows); ``jibsway-<uid>`` in the system's
    temporary folder when no home folder is known.  Always a subfolder named by numba's
    version and the package's source hash.  :func:`cache_problem` says whether it may be
    used.
    """
    return str(_cache_location()[0])


@lru_cache(maxsize=1)
def _cache_location() -> tuple[Path, Path]:
    """The cache folder and its top: the first folder of the path that is jibsway's own
    (``$NUMBA_CACHE_DIR/jibsway``, the user cache folder ``.../jibsway``, or
    ``$TMPDIR/jibsway-<uid>``), from which down every folder must be the user's."""
    base = os.environ.get("NUMBA_CACHE_DIR")
    if base:
        top = Path(base) / "jibsway"
        root = top
    else:
        top = _user_cache()
        root = top / "numba"
    # the lanes built with the C library (engine/lanes.py EXACT) are other kernels
    exact = "-exact" if lanes_exact() else ""
    return root / f"{numba.__version__}-{source_hash()}{exact}", top


def lanes_exact() -> bool:
    """Whether ``JIBSWAY_LANES_EXACT=1`` asks for the lane engine built with the C
    library's functions (:data:`jibsway.engine.lanes.EXACT`); its kernels get a cache
    folder of their own."""
    return os.environ.get("JIBSWAY_LANES_EXACT") == "1"


def _user_cache() -> Path:
    """platformdirs' user cache folder of jibsway, or one of this user in the temporary folder."""
    from platformdirs import user_cache_dir

    try:
        folder = Path(user_cache_dir("jibsway", appauthor=False))
    except (RuntimeError, KeyError, OSError):  # no home folder known (no passwd entry)
        folder = Path()
    # without HOME and a passwd entry, "~" stays unexpanded: a relative path, which would
    # put the cache wherever the command runs
    if not folder.is_absolute() or "~" in folder.parts:
        uid = _uid()
        folder = Path(tempfile.gettempdir()) / f"jibsway-{uid if uid is not None else 'user'}"
    return folder


def _uid() -> int | None:
    """The user's id; None where the OS has none (Windows: no ownership check there)."""
    getuid = getattr(os, "getuid", None)
    return int(getuid()) if getuid is not None else None


def _unsafe(folder: Path, uid: int | None) -> str:
    """Why another user could put files into ``folder`` ("" when no one else can).

    numba unpickles its index files, so a cache another user can write runs their code.
    A link is followed only if this user made it (a link planted in a shared folder is
    someone else's); the folder itself must be this user's and not writable by group or
    others.
    """
    if uid is None:
        return ""
    link = os.lstat(folder)
    if stat.S_ISLNK(link.st_mode) and link.st_uid != uid:
        return f"is a symbolic link of another user (uid {link.st_uid})"
    st = os.stat(folder)
    if not stat.S_ISDIR(st.st_mode):
        return "is not a folder"
    if st.st_uid != uid:
        return f"is owned by another user (uid {st.st_uid}, not {uid})"
    if st.st_mode & 0o022:
        return f"is writable by group or others (mode {stat.S_IMODE(st.st_mode):04o})"
    return ""


def cache_problem(path: Path, top: Path) -> str:
    """Why ``path`` cannot hold the cache ("" when it can); creates what is missing.

    Every folder from ``top`` down that is missing is created with mode 0700; every one
    from ``top`` down must be owned by the user and not writable by group or others
    (:func:`_unsafe`), and the folder that holds ``top`` must not let others replace it
    (writable by group or others only with the sticky bit, as ``/tmp`` is).
    """
    uid = _uid()
    chain = [path, *path.parents][::-1]  # "/" first
    try:
        holder = top.parent
        if uid is not None and holder.is_dir():
            st = os.stat(holder)
            if st.st_mode & 0o022 and not st.st_mode & stat.S_ISVTX:
                return f"is in {holder}, which others may write without the sticky bit"
        for folder in chain:
            if not os.path.lexists(folder):  # one level at a time, each one 0700
                try:
                    os.mkdir(folder, 0o700)
                except FileExistsError:  # made by another process meanwhile: checked below
                    pass
                except OSError as exc:
                    return f"cannot be created ({exc.strerror or exc})"
            if folder == top or top in folder.parents:  # checked before anything goes in
                why = _unsafe(folder, uid)
                if why:
                    return why if folder == path else f"is inside {folder}, which {why}"
    except OSError as exc:
        return f"cannot be checked ({exc.strerror or exc})"
    try:
        tempfile.TemporaryFile(dir=path).close()
    except OSError as exc:
        return f"cannot be written ({exc.strerror or exc})"
    return ""


def kernel(fn: F | None = None, *, inline: bool = False, force_inline: bool = False) -> Any:
    """Compile ``fn`` in nopython mode with on-disk caching in :func:`cache_dir`.

    Kernels are compiled without numba's reference-counted runtime (NRT).  Measured with
    perf on the engine: with the runtime, 53 % of a run went to the atomic increments and
    decrements of array reference counts that numba emits at calls and branches; without
    it a stage costs about a third.  The price is that kernels cannot allocate arrays:
    callers pass every buffer in (see :func:`jibsway.engine.contract.make_workspace`).

    ``inline=True`` inlines at numba's IR level: worth it for the small per-stage kernels
    of the plant and engine (8.5 ms instead of 13 ms per run), not for controllers, whose
    copies in every caller made the engine take 41 s instead of 8 s to compile.

    ``force_inline=True`` asks LLVM instead (numba's ``forceinline``): the function is
    compiled once and inlined into its callers when they are optimized, which costs no
    numba compile time per call site; the lane engine's many small helpers need it.

    A cache folder that cannot be used (a file in its place, read-only, full, corrupt
    entries) never stops a run: the kernels are compiled in memory instead, and one
    :class:`~jibsway.errors.JibswayWarning` names the folder.
    """
    if fn is None:
        return lambda f: kernel(f, inline=inline, force_inline=force_inline)
    options: dict[str, Any] = {
        "cache": True,
        "nogil": True,
        "error_model": "numpy",
        "inline": "always" if inline else "never",
    }
    if force_inline:
        options["forceinline"] = True
    path = cache_dir()
    problem = _folder_problem(path)
    if problem:
        cache_trouble(path, problem)
        return _njit(fn, {**options, "cache": False})
    previous = getattr(numba_config, "CACHE_DIR", "")
    setattr(numba_config, "CACHE_DIR", path)  # noqa: B010 (numba reads it at decoration)
    try:
        dispatcher = _njit(fn, options)
    except (RuntimeError, OSError) as exc:  # numba found no place for the cache at all
        cache_trouble(path, "cannot be used", exc)
        return _njit(fn, {**options, "cache": False})
    finally:
        setattr(numba_config, "CACHE_DIR", previous)  # noqa: B010
    cache = getattr(dispatcher, "_cache", None)
    if isinstance(cache, FunctionCache):
        if not str(cache.cache_path).startswith(path):
            # numba fell back to the package's __pycache__, keyed by one file's source
            # only: the stale-kernel hazard this module exists to avoid
            cache_trouble(path, "cannot be written")
            dispatcher._cache = NullCache()
        else:
            dispatcher._cache = _SafeCache(cache, path)
    return dispatcher


def _njit(fn: Callable[..., Any], options: dict[str, Any]) -> Any:
    njit: Any = numba.njit
    try:
        return njit(**options, _nrt=False)(fn)
    except (KeyError, TypeError, ValueError):  # a numba without the private option: slower
        return njit(**options)(fn)


@lru_cache(maxsize=8)
def _folder_problem(path: str) -> str:
    """:func:`cache_problem` of the cache folder, checked once per process."""
    leaf, top = _cache_location()
    if Path(path) != leaf:
        top = Path(path)
    return cache_problem(Path(path), top)


_WARNED: set[str] = set()


def cache_trouble(path: str, what: str, exc: BaseException | None = None) -> None:
    """Warn, once per process and folder, that kernels compile in memory."""
    if path in _WARNED:
        return
    _WARNED.add(path)
    reason = ""
    if exc is not None:
        text = str(exc).splitlines()[0] if str(exc) else ""
        reason = f" ({type(exc).__name__}{': ' + text[:200] if text else ''})"
    warnings.warn(
        JibswayWarning(
            f"compile cache {path} {what}{reason}; compiling in memory instead (slower start; "
            "set NUMBA_CACHE_DIR to a writable folder of your own)"
        ),
        stacklevel=3,
    )


class _SafeCache:
    """numba's cache of one kernel, where a failing read or write is a warning, not an error.

    A corrupt index or data file (an interrupted write, a full disk) reads as a miss, so the
    kernel is compiled and its entry written again; a write that fails (full, read-only)
    stops the writes of this kernel.
    """

    def __init__(self, inner: FunctionCache, path: str) -> None:
        self._inner = inner
        self._path = path
        self._writable = True
        self._corrupt = False

    def load_overload(self, sig: Any, target_context: Any) -> Any:
        try:
            return self._inner.load_overload(sig, target_context)
        except Exception as exc:  # corrupt pickles raise anything
            self._corrupt = True
            cache_trouble(self._path, "has an entry that cannot be read", exc)
            return None

    def save_overload(self, sig: Any, data: Any) -> None:
        if not self._writable:
            return
        if self._corrupt:  # numba reads the index before it adds to it: start a fresh one
            index = getattr(getattr(self._inner, "_cache_file", None), "_index_path", None)
            if isinstance(index, str) and index.startswith(self._path):
                with contextlib.suppress(OSError):
                    os.unlink(index)
            self._corrupt = False
        try:
            self._inner.save_overload(sig, data)
        except Exception as exc:
            self._writable = False
            cache_trouble(self._path, "cannot be written", exc)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._inner, name)
