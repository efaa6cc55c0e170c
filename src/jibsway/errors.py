"""Exceptions shared by every layer."""

from __future__ import annotations


class JibswayError(Exception):
    """Base class of jibsway's own errors."""


class InputError(JibswayError, ValueError):
    """An input was refused.

    Parameters
    ----------
    key
        Dotted name of the offending key, e.g. ``plant.m``.
    allowed
        What the key accepts, in words a user can act on.
    source
        File (or other origin) the value came from; filled in by the scenario loader.
    """

    def __init__(self, key: str, allowed: str, source: str | None = None) -> None:
        self.key = key
        self.allowed = allowed
        self.source = source
        super().__init__(self.line())

    def line(self) -> str:
        """The one-line message shown to a user."""
        where = f"{self.source}: " if self.source else ""
        # one line whatever a value's repr held (an array's spans lines)
        return " ".join(f"{where}{self.key}: {self.allowed}".splitlines())

    def with_source(self, source: str) -> InputError:
        """A copy of this error that names ``source``."""
        return InputError(self.key, self.allowed, source)


class JibswayWarning(UserWarning):
    """A warning of jibsway's own (shown by the command line as one line)."""


# The optional extras' packages, as pyproject.toml declares them (a test keeps the two in
# step).  A hint names these packages, which install from the index whatever way jibsway was
# installed, and the extra as a clone installs it: never "jibsway[...]" from the index.
EXTRAS: dict[str, tuple[str, ...]] = {
    "cluster": ("dask[distributed]>=2024.1",),
    "gym": ("gymnasium>=1.0",),
    "control": ("control>=0.10",),
    "mpc": ("clarabel>=0.11",),
    "view": ("pillow>=10", "imageio-ffmpeg>=0.5"),
    "tune": ("optuna>=4.4", "cmaes>=0.10"),
    "fmu": ("pythonfmu>=0.7",),
}


def install_hint(extra: str) -> str:
    """How to install the optional extra ``extra``, in words that work from any install.

    Examples
    --------
    >>> install_hint("tune")
    'pip install "optuna>=4.4" "cmaes>=0.10" (or, in a clone of jibsway: pip install ".[tune]")'
    """
    packages = " ".join(f'"{p}"' for p in EXTRAS[extra])
    return f'pip install {packages} (or, in a clone of jibsway: pip install ".[{extra}]")'
