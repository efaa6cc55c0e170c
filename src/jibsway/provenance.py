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
``jibsway provenance FOLDER`` (:func:`jibsway.output.check_provenance`) compares a
folder's record with the running installation, one line per difference.

The record is computed when an output is written, once per process: nothing here is
imported at start-up, and the versions come from the installed distributions' metadata
(no library is imported to read its version).
"""

from __future__ import annotations

import contextlib
import hashlib
import platform
import subprocess
import sys
from collections.abc import Mapping
from functools import lru_cache
from importlib import metadata
from pathlib import Path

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
MAX_MARKER_BYTES = 2**26  # a marker lists file names: the bound jibsway.output reads it with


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
