"""``python``: your own controller, a Python object, sampled on the host path.

A scenario names it by an *entry* and may give its constructor's arguments::

    [controller]
    kind = "python"
    entry = "mycontrol:Hold"          # module:Name, or "path/to/file.py:Name"
    params = { gain = 2.0 }           # optional: Name(**params)

``module`` is looked up next to the scenario file first (``mycontrol.py``, or
``mycontrol/__init__.py``; ``a.b`` is ``a/b.py``), then on ``sys.path`` as an ordinary
import.  A module found next to the scenario is executed from its file under a private
module name made from a hash of its contents (two scenario folders may each have their
own ``mycontrol.py``); it may import installed packages, not its sibling files.
``Name`` (a class, or any callable, ``Outer.Inner`` allowed) is called once when the
scenario is loaded, as ``Name(**params)``, and the object it returns is the controller of
every run of that scenario.  It has

``reset(run) -> None``
    called at the start of each run, before the first ``step``.  ``run`` is a read-only
    :class:`~jibsway.controllers.hosted.HostRun`: ``run.dt`` (integration step),
    ``run.control_dt`` (= ``run.period``, the spacing of the ``step`` calls),
    ``run.duration``, ``run.target`` (final ``[alpha, x, l]``) and ``run.reference``
    (``run.reference.evaluate(t)`` previews the reference at any time).  A controller
    that keeps state clears it here: the same object serves every run.
``step(t, y, ref) -> [T, Fx, Fl]``
    called at ``t = k control_dt`` (and at the final sample when it falls on one) with
    ``y`` the ten measured states in the order of ``trajectory.csv``, ``[alpha, x, l,
    theta1, theta2, alpha_dot, x_dot, l_dot, theta1_dot, theta2_dot]`` (SI, rad, through
    the scenario's sensor model: delay, noise, quantization) and ``ref`` the nine
    reference values ``[alpha_r, x_r, l_r, alpha_r_dot, x_r_dot, l_r_dot, alpha_r_ddot,
    x_r_ddot, l_r_ddot]`` at ``t``.  ``y`` and ``ref`` are fresh copies.  It returns the
    three drive commands ``[T, Fx, Fl]`` [N m, N, N], held (zero-order hold) until the
    next call; the drives' saturation and rate limits act on them as on every kind.

The controller always runs sampled, every ``control_dt`` (which defaults to ``dt``): in
``mode = "continuous"`` it is called every integration step.  Loading refuses, in one
line naming the file and ``controller.entry`` (or ``controller.params``), an entry that
cannot be imported (missing module or name, a syntax error, an import that raises), a
constructor that raises or does not take ``params``, and an object without callable
``reset(run)`` and ``step(t, y, ref)``.  During a run, a ``reset`` or ``step`` that raises
or returns anything but three finite numbers stops it with status ``controller_failed``
and a message naming the time and the entry (:mod:`jibsway.engine.host`).  "Raises" means
any exception but ``KeyboardInterrupt``: ``SystemExit`` (``sys.exit()`` in a controller),
``GeneratorExit`` and the other ``BaseException`` classes are the controller's failure, not
the command's exit; ``KeyboardInterrupt`` (Ctrl-C) still interrupts the command.  The same
holds when loading: an import or constructor that raises any of them is refused in one line.

From Python, :func:`jibsway.simulate` takes any such object (``controller=obj``)
instead of the scenario's controller; :meth:`PythonController.wrap` does it by hand.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import inspect
import keyword
import sys
import threading
from dataclasses import dataclass, field
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

from ..errors import InputError
from ..model.params import PlantParams
from . import kinds
from .base import Controller
from .hosted import HostController, HostStepper, host_eval

ENTRY_KEY = "controller.entry"
PARAMS_KEY = "controller.params"
_LOCK = threading.RLock()
_FILES: dict[tuple[str, int, int], ModuleType] = {}


def split_entry(entry: Any, key: str = ENTRY_KEY) -> tuple[str, str]:
    """``"module:Name"`` (or ``"file.py:Name"``) as ``(module, Name)``; refuses other forms."""
    if not isinstance(entry, str) or not entry:
        raise InputError(key, f'must be a string "module:Name", got {type(entry).__name__}')
    module, colon, name = entry.rpartition(":")
    if not colon or not module.strip() or not name:
        raise InputError(key, f'must be "module:Name" (e.g. "mycontrol:Hold"), got {entry!r}')
    parts = name.split(".")
    if not all(p.isidentifier() and not keyword.iskeyword(p) for p in parts):
        raise InputError(key, f"{name!r} after the colon is not a Python name (in {entry!r})")
    return module.strip(), name


def _is_file(module: str) -> bool:
    return module.endswith(".py") or "/" in module or "\\" in module


def _candidates(module: str, base_dir: Path | None) -> list[Path]:
    """Where a module of the scenario's folder would be."""
    if _is_file(module):
        p = Path(module).expanduser()
        return [p if p.is_absolute() or base_dir is None else base_dir / p]
    if base_dir is None:
        return []
    rel = Path(*module.split("."))
    return [base_dir / rel.with_suffix(".py"), base_dir / rel / "__init__.py"]


def _exec_file(path: Path, key: str) -> ModuleType:
    """Execute ``path`` as a module under a private name (cached per file and version)."""
    try:
        stat = path.stat()
    except OSError as exc:
        raise InputError(key, f"cannot read {path}: {exc.strerror or exc}") from None
    cache_key = (str(path), stat.st_mtime_ns, stat.st_size)
    with _LOCK:  # sweep threads load the same file: once
        module = _FILES.get(cache_key)
        if module is not None:
            return module
        try:  # named by its contents: a disk-cached numba loop refers to it by this name
            digest = hashlib.sha256(path.read_bytes()).hexdigest()[:12]
        except OSError as exc:
            raise InputError(key, f"cannot read {path}: {exc.strerror or exc}") from None
        stem = path.parent.name if path.name == "__init__.py" else path.stem
        name = f"_jibsway_user_{digest}_{stem if stem.isidentifier() else 'module'}"
        spec = importlib.util.spec_from_file_location(name, path)
        if spec is None or spec.loader is None:
            raise InputError(key, f"{path} cannot be loaded as a Python module")
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module  # dataclasses and pickle look their module up here
        try:
            spec.loader.exec_module(module)
        except SyntaxError as exc:
            sys.modules.pop(name, None)
            raise InputError(key, f"{path} line {exc.lineno}: syntax error: {exc.msg}") from None
        except BaseException as exc:
            sys.modules.pop(name, None)
            if isinstance(exc, KeyboardInterrupt):
                raise
            raise InputError(key, f"importing {path} raised {_what(exc)}") from None
        _FILES[cache_key] = module
        return module


def _what(exc: BaseException) -> str:
    text = str(exc).splitlines()[0] if str(exc) else ""
    text = text if len(text) <= 300 else text[:297] + "..."
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def load_entry(entry: Any, base_dir: Path | None, key: str = ENTRY_KEY) -> tuple[Any, str, str]:
    """The object ``entry`` names, the entry as the resolved scenario writes it, the file.

    A module next to the scenario (``base_dir``) is written as its absolute file path, so
    that the resolved scenario runs from any folder; one imported from ``sys.path`` keeps
    its module name.
    """
    module_name, name = split_entry(entry, key)
    found = next((p for p in _candidates(module_name, base_dir) if p.is_file()), None)
    if found is not None:
        found = found.resolve()
        module = _exec_file(found, key)
        resolved = f"{found}:{name}"
    elif _is_file(module_name):
        where = f" (relative to {base_dir})" if base_dir is not None else ""
        raise InputError(key, f"file not found: {module_name}{where}")
    else:
        module = _import(module_name, base_dir, key)
        resolved = f"{module_name}:{name}"
    obj: Any = module
    for part in name.split("."):
        try:
            obj = getattr(obj, part)
        except AttributeError:
            raise InputError(
                key, f"module {module_name!r} ({_file_of(module)}) has no {name!r}"
            ) from None
        except KeyboardInterrupt:
            raise
        except BaseException as exc:
            raise InputError(key, f"reading {name!r} raised {_what(exc)}") from None
    return obj, resolved, _file_of(module)


def _file_of(module: ModuleType) -> str:
    return str(getattr(module, "__file__", None) or module.__name__)


def _import(module_name: str, base_dir: Path | None, key: str) -> ModuleType:
    try:
        with _LOCK:
            return importlib.import_module(module_name)
    except SyntaxError as exc:
        raise InputError(
            key, f"{exc.filename} line {exc.lineno}: syntax error: {exc.msg}"
        ) from None
    except ModuleNotFoundError as exc:
        if exc.name is not None and module_name.startswith(exc.name):
            here = f"next to the scenario ({base_dir}) or " if base_dir is not None else ""
            raise InputError(key, f"no module named {module_name!r} {here}on sys.path") from None
        raise InputError(key, f"importing {module_name!r} raised {_what(exc)}") from None
    except KeyboardInterrupt:
        raise
    except BaseException as exc:  # SystemExit at import time is the module's failure
        raise InputError(key, f"importing {module_name!r} raised {_what(exc)}") from None


def check_protocol(obj: Any, what: str, key: str = ENTRY_KEY) -> None:
    """Refuse an object without callable ``reset(run)`` and ``step(t, y, ref)``."""
    for method, args in (("step", 3), ("reset", 1)):
        fn = getattr(obj, method, None)
        if not callable(fn):
            raise InputError(
                key,
                f"{what} has no {method}() method; a controller has reset(run) and "
                "step(t, y, ref) -> [T, Fx, Fl]",
            )
        try:
            sig = inspect.signature(fn)
        except (TypeError, ValueError):  # a builtin or extension type: trust it
            continue
        try:
            sig.bind(*([None] * args))
        except TypeError:
            shown = "reset(run)" if method == "reset" else "step(t, y, ref)"
            raise InputError(key, f"{what}.{method}{sig} cannot be called as {shown}") from None


def keyword_params(raw: Any) -> dict[str, Any]:
    """``params`` of kind ``python``: a table of keyword-argument names of ``Name``."""
    if raw is None:
        return {}
    if not isinstance(raw, dict):
        raise InputError(PARAMS_KEY, f"must be a table of keyword arguments, got {raw!r}")
    for k in raw:
        if not (isinstance(k, str) and k.isidentifier() and not keyword.iskeyword(k)):
            raise InputError(f"{PARAMS_KEY}.{k}", "is not a Python keyword-argument name")
    return dict(raw)


def instantiate(factory: Any, params: dict[str, Any], entry: str) -> Any:
    """``factory(**params)``, refusing a constructor that fails in one line."""
    if not callable(factory):
        raise InputError(
            ENTRY_KEY,
            f"{entry!r} names a {type(factory).__name__}, not a class or function; it is "
            "called as Name(**params) to make the controller",
        )
    try:
        inspect.signature(factory).bind(**params)
    except TypeError as exc:
        raise InputError(PARAMS_KEY, f"{entry} does not take these params: {exc}") from None
    except ValueError:  # no signature to check
        pass
    try:
        return factory(**params)
    except KeyboardInterrupt:
        raise
    except BaseException as exc:
        raise InputError(PARAMS_KEY, f"{entry}(**params) raised {_what(exc)}") from None


@dataclass(frozen=True)
class PythonController(HostController):
    """A user's Python object as the controller (see the module docstring).

    Parameters
    ----------
    entry
        ``"module:Name"`` or ``"file.py:Name"``; after loading, the resolved form (a file
        next to the scenario as its absolute path).
    params
        Keyword arguments of ``Name``.
    obj
        The controller object, made when the scenario is loaded (or given to :meth:`wrap`).
    module_file
        The file the entry was loaded from (for ``controller.json``).
    """

    kind = "python"
    kind_id = kinds.PYTHON
    user_code = True
    entry: str = ""
    params: dict[str, Any] = field(default_factory=dict, compare=False)
    obj: Any = field(default=None, repr=False)
    module_file: str = ""

    def __post_init__(self) -> None:
        if self.obj is None:
            raise InputError("entry", 'a controller "module:Name" is required')
        check_protocol(self.obj, self.entry or type(self.obj).__name__)

    @classmethod
    def wrap(cls, obj: Any, nominal: PlantParams | None = None) -> PythonController:
        """Any object with ``reset(run)`` and ``step(t, y, ref)`` as a controller."""
        if isinstance(obj, Controller):
            raise TypeError("already a jibsway controller; pass it as the system's")
        name = f"{type(obj).__module__}:{type(obj).__qualname__}"
        check_protocol(obj, f"the controller object ({name})", "controller")
        return cls(nominal=nominal or PlantParams(), entry=name, obj=obj)

    @classmethod
    def _build(
        cls,
        kwargs: dict[str, Any],
        nominal: PlantParams,
        base_dir: Path | None,
        target: np.ndarray | None,
    ) -> Controller:
        for key in ("obj", "module_file"):
            if key in kwargs:
                raise InputError(key, 'unknown key for kind "python"; allowed: kind, entry, params')
        if "entry" not in kwargs:
            raise InputError(
                "entry", 'is required: "module:Name" (next to the scenario file, or on sys.path)'
            )
        params = keyword_params(kwargs.get("params"))
        factory, resolved, file = load_entry(kwargs["entry"], base_dir)
        obj = instantiate(factory, params, str(kwargs["entry"]))
        check_protocol(obj, f"{kwargs['entry']}(**params)")
        return cls(nominal=nominal, entry=resolved, params=params, obj=obj, module_file=file)

    def stepper(self) -> HostStepper:
        return self.obj

    def options(self) -> dict[str, Any]:
        return {"entry": self.entry, "params": dict(self.params)}

    def describe(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "entry": self.entry,
            "params": dict(self.params),
            "module_file": self.module_file,
            "class": f"{type(self.obj).__module__}.{type(self.obj).__qualname__}",
            "sampled": "every control_dt (host path)",
            "states": [],
            "signals": [],
        }

    def label(self) -> str:
        return f"{self.kind!r} ({self.entry})"


@dataclass(frozen=True)
class HeldCommand(Controller):
    """A command written into ``cp[:3]`` from outside, read by the kernel of the host kinds.

    What the gym environment's residual wraps when its base controller runs on the host
    (``python``, ``mpc``): the environment calls the base's ``step`` every period and writes
    the command here.  :func:`~jibsway.controllers.hosted.host_eval` also copies
    ``cp[3:]`` (the residual's three entries, under a residual) into ``io[IO_Z:]``, so the
    ``io`` array carries three scratch floats for them.
    """

    kind = "held"
    kind_id = kinds.PYTHON
    registered = False  # the gym environment's, not a scenario kind

    @property
    def n_scratch(self) -> int:
        return 3

    def params_array(self) -> np.ndarray:
        return np.zeros(3)

    def run_kernel(self, cp: np.ndarray, io: np.ndarray) -> None:
        host_eval(cp, io)  # what the dispatch runs for its kind id
