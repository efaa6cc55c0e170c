"""Where an output came from: the versions, the machine and the source that produced it.

Every output folder's completion marker (``jibsway-complete.json``, written by
:meth:`jibsway.output.OutputFolder.write`) holds a ``provenance`` record, :func:`collect`:

=============  =================================================================
key            what
=============  =================================================================
``jibsway``    the package version
``source``     hash of the package's source (:func:`source_hash`; the compile
               cache is keyed by the same hash)
``python``     Python's version and implementation
``numpy``,     the versions of the numerical libraries (installed distributions)
``scipy``,
``numba``,
``llvmlite``
``llvm``       the LLVM that numba compiles the kernels with
``blas``       the BLAS/LAPACK numpy was built against
``os``         the operating system (``platform.platform()``)
``cpu``        the CPU model
``cpu_llvm``   the CPU as LLVM names it (what numba's kernels are compiled for)
``simd``       the SIMD extensions of this CPU that LLVM may use (space-separated)
=============  =================================================================

The last digits of a result can differ between two installations that differ in any of
these (LAPACK and the compiled kernels pick code paths by CPU and SIMD extensions).
``jibsway provenance FOLDER`` (:func:`check_folder`) compares a folder's record with the
running installation, one line per difference.

The record is computed when an output is written, once per process: nothing here is
imported at start-up, and the versions come from the installed distributions' metadata
(no library is imported to read its version).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import platform
import subprocess
import sys
from collections.abc import Mapping
from functools import lru_cache
from importlib import metadata
from pathlib import Path

from .errors import InputError

_PACKAGE_DIR = Path(__file__).resolve().parent

FIELDS = (
    "jibsway",
    "source",
    "python",
    "numpy",
    "scipy",
    "numba",
    "llvmlite",
    "llvm",
    "blas",
    "os",
    "cpu",
    "cpu_llvm",
    "simd",
)
"""The keys of a provenance record, in the order they are compared and shown."""
UNKNOWN = "unknown"
"""The value of a key that could not be found on this installation."""

# LLVM's names of SIMD extensions (x86 and ARM): those that change which code runs
_SIMD_PREFIXES = (
    "sse",
    "ssse",
    "avx",
    "fma",
    "f16c",
    "amx",
    "neon",
    "asimd",
    "sve",
    "fp-armv8",
    "dotprod",
    "i8mm",
    "bf16",
)
_MAX_MARKER_BYTES = 2**26  # a marker lists file names: as jibsway.output reads it


@lru_cache(maxsize=1)
def source_hash() -> str:
    """Short hash (16 hex digits) of every ``.py`` file of the package (names and contents).

    The compile cache's folder (:func:`jibsway._jit.cache_dir`) is keyed by it.
    """
    digest = hashlib.sha256()
    for path in sorted(_PACKAGE_DIR.rglob("*.py")):
        digest.update(str(path.relative_to(_PACKAGE_DIR)).encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def _version(dist: str) -> str:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return UNKNOWN


def _llvm() -> tuple[str, str, str]:
    """LLVM's version, its name of this CPU, and the SIMD extensions it may use here."""
    try:
        import llvmlite.binding as llvm
    except ImportError:  # numba needs llvmlite: only a broken installation lacks it
        return UNKNOWN, UNKNOWN, UNKNOWN
    version = ".".join(str(n) for n in llvm.llvm_version_info)
    try:
        name = str(llvm.get_host_cpu_name())
        features = str(llvm.get_host_cpu_features().flatten())
    except (RuntimeError, OSError, AttributeError):
        return version, UNKNOWN, UNKNOWN
    simd = sorted(
        f[1:] for f in features.split(",") if f.startswith("+") and f[1:].startswith(_SIMD_PREFIXES)
    )
    return version, name, " ".join(simd)


def _blas() -> str:
    """The BLAS numpy was built against, e.g. ``scipy-openblas 0.3.27``."""
    try:
        import numpy as np

        config = np.show_config(mode="dicts")
        blas = config["Build Dependencies"]["blas"]
        return f"{blas['name']} {blas.get('version', '')}".strip()
    except Exception:  # an older or differently built numpy: the key is just not known
        return UNKNOWN


def _cpu_model() -> str:
    """The CPU's model name: /proc/cpuinfo on Linux, sysctl on macOS, else ``platform``."""
    if sys.platform.startswith("linux"):
        with contextlib.suppress(OSError):
            text = Path("/proc/cpuinfo").read_text(errors="replace")
            for key in ("model name", "Model", "Hardware", "cpu model"):
                for line in text.splitlines():
                    name, sep, value = line.partition(":")
                    if sep and name.strip() == key and value.strip():
                        return value.strip()
    if sys.platform == "darwin":
        with contextlib.suppress(OSError, subprocess.SubprocessError):
            done = subprocess.run(
                ["sysctl", "-n", "machdep.cpu.brand_string"],
                capture_output=True,
                text=True,
                timeout=5,
                check=True,
            )
            if done.stdout.strip():
                return done.stdout.strip()
    return platform.processor() or platform.machine() or UNKNOWN


@lru_cache(maxsize=1)
def _collected() -> tuple[tuple[str, str], ...]:
    llvm, cpu_llvm, simd = _llvm()
    record = {
        "jibsway": _version("jibsway"),
        "source": source_hash(),
        "python": f"{platform.python_version()} ({platform.python_implementation()})",
        "numpy": _version("numpy"),
        "scipy": _version("scipy"),
        "numba": _version("numba"),
        "llvmlite": _version("llvmlite"),
        "llvm": llvm,
        "blas": _blas(),
        "os": platform.platform(),
        "cpu": _cpu_model(),
        "cpu_llvm": cpu_llvm,
        "simd": simd,
    }
    return tuple((k, record[k]) for k in FIELDS)


def collect() -> dict[str, str]:
    """The provenance record of the running installation (keys :data:`FIELDS`, text values).

    Computed once per process (about 0.2 s the first time when numba has not loaded LLVM
    yet), then copied.
    """
    from . import __version__

    record = dict(_collected())
    if record["jibsway"] == UNKNOWN:  # a source tree run without installing
        record["jibsway"] = __version__
    return record


def differences(recorded: Mapping[str, object], current: Mapping[str, str]) -> list[str]:
    """One line per key whose value differs between ``recorded`` (a folder's) and
    ``current`` (this installation's); [] when they agree.

    Keys only one side has are differences too (a record of another jibsway version).
    """
    lines = []
    keys = [*FIELDS, *sorted(k for k in {*recorded, *current} if k not in FIELDS)]
    for key in keys:
        if key not in recorded and key not in current:
            continue
        was = recorded.get(key)
        now = current.get(key)
        if was == now:
            continue
        if key == "simd" and isinstance(was, str) and isinstance(now, str):
            gone = sorted(set(was.split()) - set(now.split()))
            new = sorted(set(now.split()) - set(was.split()))
            parts = [f"only the folder's CPU: {' '.join(gone)}"] if gone else []
            parts += [f"only this CPU: {' '.join(new)}"] if new else []
            lines.append(f"simd: {'; '.join(parts)}")
            continue
        shown_was = "(not recorded)" if was is None else str(was)
        shown_now = "(not known here)" if now is None else now
        lines.append(f"{key}: {shown_was} in the folder, {shown_now} here")
    return lines


def _marker_of(path: Path) -> Path:
    """The completion marker that covers ``path``: the folder's own, or that of the
    completed output ``path`` is part of (a run folder inside a reproduce or sweep)."""
    from ._io import resolve
    from .output import COMPLETE_MARKER, _enclosing_output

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


def recorded(path: Path) -> tuple[dict[str, str], Path]:
    """The provenance record of the output ``path`` (a folder, or a file or folder inside
    one), and the marker it was read from.

    Raises
    ------
    InputError
        (exit 2 on the command line) ``path`` is missing, not a jibsway output, or its
        marker is not a JSON object with a ``provenance`` object of text values.
    """
    from ._io import read_bytes

    marker = _marker_of(Path(path))
    raw = read_bytes(marker, "FOLDER", str(marker), limit=_MAX_MARKER_BYTES, what="marker")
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


def check_folder(path: Path) -> list[str]:
    """The differences (:func:`differences`) between the provenance of the output ``path``
    and the running installation; [] when the folder was made by one like it.

    Raises :class:`InputError` as :func:`recorded` does.
    """
    record, _ = recorded(path)
    return differences(record, collect())
