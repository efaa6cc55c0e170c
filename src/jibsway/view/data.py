"""What the view and the animation draw: one run's trajectory, its target, and the crane's geometry.

Everything here is SI (rad, m, s); degrees appear only where the page and the figures label
their axes.  Positions are in the model's frame: the slew axis is the z axis and z = 0 is the
jib's height, so a hanging payload has z < 0.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .._io import check_readable, read_bytes, resolve
from ..errors import InputError

if TYPE_CHECKING:
    from ..engine.result import SimulationResult

Q_NAMES = ("alpha", "x", "l", "theta1", "theta2")
U_NAMES = ("T", "Fx", "Fl")
PAYLOAD_NAMES = ("payload_x", "payload_y", "payload_z")
TENSION_NAME = "rope_tension"
"""The derived columns the view reads when a trajectory has them
(:mod:`jibsway.engine.derived`): the payload's world position and the rope tension."""
ROPE_POINTS = 13
"""Points of a slack rope's drawn curve, ends included."""
RIGID_SAG = 0.1
"""A slack rope's sag as a fraction of the chord where the rope is no longer than the chord
(a rigid rope that would push): only a mark that the rope is slack."""
TRAJECTORY_FILES = ("trajectory.csv", "trajectory.parquet", "trajectory.mat", "trajectory_10ms.csv")
"""A run folder's trajectory: the first of these it has (jibsway.trajectory's formats)."""


def trajectory_names() -> str:
    """The trajectory files in words: ``a, b, c or d``."""
    return ", ".join(TRAJECTORY_FILES[:-1]) + " or " + TRAJECTORY_FILES[-1]


# 50 frames per second of simulated time: smooth playback, and a 15 s run stays ~100 kB.
DEFAULT_FPS = 50.0
# Colour-blind-safe (Okabe-Ito) colours, one per run, in order.
COLORS = (
    "#0072B2",
    "#D55E00",
    "#009E73",
    "#CC79A7",
    "#E69F00",
    "#56B4E9",
    "#F0E442",
    "#000000",
)
TOWER_TOP = 0.35  # [m] above the jib: where the jib's ties meet; only drawn
COUNTER_JIB = 0.3  # counter-jib length as a fraction of the jib's


@dataclass(frozen=True, eq=False)
class ViewRun:
    """One run as the view draws it.

    Attributes
    ----------
    name
        Label in legends.
    t
        Times [s], shape (N,).
    q
        Generalized coordinates ``alpha, x, l, theta1, theta2`` [rad, m], shape (N, 5).
    u
        Applied inputs ``T [N m], Fx [N], Fl [N]``, shape (N, 3).
    reference
        The reference ``alpha_r, x_r, l_r`` at ``t``, shape (N, 3), or None when unknown.
    target
        Where the reference ends (``alpha, x, l``), shape (3,), or None when unknown.
    x_max
        The trolley's travel limit [m] from the scenario (drawn as the jib's length), or None.
    source
        Where the run came from (a folder, or ``"<result>"``).
    payload_xyz
        The payload's world position [m], shape (N, 3), from the trajectory's derived
        columns ``payload_x, payload_y, payload_z``; None: computed from ``q`` (the rigid
        rope's geometry).  A row that is not finite falls back to ``q``'s.
    tension
        The rope tension [N], shape (N,), the derived column ``rope_tension``; NaN where the
        trajectory does not know it (a result put together without the engine's logged hoist
        force), None without the column.
    trolley_stops
        ``(x_min, x_max)`` [m] where the scenario's trolley limits are end-stop buffers
        (``events.trolley_range = "buffer"``), else None.
    rope_stops
        ``(l_min, l_max)`` [m] where the rope limits are buffers (``events.rope_length``).
    """

    name: str
    t: np.ndarray
    q: np.ndarray
    u: np.ndarray
    reference: np.ndarray | None = None
    target: np.ndarray | None = None
    x_max: float | None = None
    source: str = "<result>"
    payload_xyz: np.ndarray | None = None
    tension: np.ndarray | None = None
    trolley_stops: tuple[float, float] | None = None
    rope_stops: tuple[float, float] | None = None

    @classmethod
    def from_result(
        cls,
        name: str,
        result: SimulationResult,
        resolved: Mapping[str, Any] | None = None,
        fps: float | None = None,
    ) -> ViewRun:
        """A run from an in-memory result and its resolved scenario (file units, degrees).

        Parameters
        ----------
        name
            Label in legends.
        result
            The simulation's result.
        resolved
            ``Scenario.resolved``; gives the target and the jib's length.  None draws neither.
        fps
            If given, the run is first downsampled to that many frames per second of
            simulated time (:meth:`downsample`), then its reference evaluated: a page draws
            no more (a 15 s run's reference at every 1 ms sample costs ``simulate`` 0.02 s).
        """
        t = np.asarray(result.t, dtype=np.float64)
        q = np.asarray(result.x, dtype=np.float64)[:, :5]
        u = np.asarray(result.u, dtype=np.float64)
        run = cls(name, t, q, u)
        derived = np.asarray(result.derived, dtype=np.float64)
        if derived.shape == (t.size, 4):  # DERIVED_NAMES: payload_x, _y, _z, rope_tension
            run = replace(run, payload_xyz=derived[:, :3].copy(), tension=derived[:, 3].copy())
        if fps is not None:
            run = run.downsample(fps)
        return _with_scenario(run, resolved, "<result>")

    @property
    def duration(self) -> float:
        """Last time of the run [s]."""
        return float(self.t[-1])

    def payload(self) -> np.ndarray:
        """Payload positions, shape (N, 3): the trajectory's ``payload_x, _y, _z`` where it
        has them, else ``Rz(alpha) [x + l S1 C2, l S2, -l C1 C2]``."""
        rigid = payload_positions(self.q)
        if self.payload_xyz is None:
            return rigid
        known = np.all(np.isfinite(self.payload_xyz), axis=1)
        return np.where(known[:, None], self.payload_xyz, rigid)

    def slack(self) -> np.ndarray:
        """Where the rope is slack, shape (N,) bool: a known ``rope_tension`` <= 0 N (an
        elastic rope's tension is 0 while slack; a rigid rope's below 0 where it would
        push).  All False without the column."""
        if self.tension is None:
            return np.zeros(self.t.size, dtype=bool)
        with np.errstate(invalid="ignore"):
            return np.isfinite(self.tension) & (self.tension <= 0.0)

    def rope_stop_positions(self) -> np.ndarray | None:
        """Where the rope's end stops sit on the rope's line, shape (N, 2, 3): ``l_min`` and
        ``l_max`` from the trolley towards the payload; None without rope buffers."""
        if self.rope_stops is None:
            return None
        trolley = self.trolley()
        chord = self.payload() - trolley
        d = np.linalg.norm(chord, axis=1, keepdims=True)
        down = np.array([0.0, 0.0, -1.0])
        e = np.where(d > 1e-12, chord / np.where(d > 1e-12, d, 1.0), down)
        return np.stack([trolley + e * s for s in self.rope_stops], axis=1)

    def trolley(self) -> np.ndarray:
        """Trolley positions ``Rz(alpha) [x, 0, 0]``, shape (N, 3)."""
        alpha, x = self.q[:, 0], self.q[:, 1]
        return np.column_stack([x * np.cos(alpha), x * np.sin(alpha), np.zeros_like(x)])

    def target_position(self) -> np.ndarray | None:
        """Where the payload hangs, unswung, at the target; None without a target."""
        if self.target is None:
            return None
        a, x, l = (float(v) for v in self.target)
        return np.array([x * math.cos(a), x * math.sin(a), -l])

    def downsample(self, fps: float = DEFAULT_FPS) -> ViewRun:
        """The samples nearest to a grid of ``fps`` frames per second, first and last kept.

        Samples are picked, not interpolated, so every frame is a row of the trajectory.
        """
        if not fps > 0:
            raise InputError("fps", f"must be > 0, got {fps:g}")
        n = self.t.size
        if n <= 2:
            return self
        grid = np.arange(self.t[0], self.t[-1], 1.0 / fps)
        idx = np.searchsorted(self.t, grid).clip(1, n - 1)
        # searchsorted gives the right neighbour; step back where the left one is nearer
        left_nearer = (grid - self.t[idx - 1]) <= (self.t[idx] - grid)
        idx = np.where(left_nearer, idx - 1, idx)
        idx = np.unique(np.append(idx, n - 1))
        if idx.size >= n:
            return self
        ref = None if self.reference is None else self.reference[idx]
        p = None if self.payload_xyz is None else self.payload_xyz[idx]
        tension = None if self.tension is None else self.tension[idx]
        return replace(
            self,
            t=self.t[idx],
            q=self.q[idx],
            u=self.u[idx],
            reference=ref,
            payload_xyz=p,
            tension=tension,
        )


def slack_rope_curve(
    trolley: np.ndarray, payload: np.ndarray, length: float, radial: np.ndarray
) -> np.ndarray:
    """A slack rope drawn as a parabola from ``trolley`` to ``payload`` (3 each) [m], shape
    (:data:`ROPE_POINTS`, 3).

    Its sag ``s`` at the middle gives the parabola over the chord ``d`` the arc length of the
    rope's ``length``: with ``k = 4 s / d`` the arc is ``(d / 2) (sqrt(1 + k^2) + asinh(k) /
    k)``, solved for ``k`` by bisection; the sag is :data:`RIGID_SAG` of the chord at
    least (a rope no longer than its chord, a rigid one that would push, shows slack too).
    It sags downwards, across the chord in the vertical plane
    that holds it; along ``radial`` (the jib's direction) where the chord is nearly
    vertical."""
    chord = payload - trolley
    d = float(np.linalg.norm(chord))
    u = np.linspace(0.0, 1.0, ROPE_POINTS)
    line = trolley[None, :] + u[:, None] * chord[None, :]
    if d < 1e-9:
        return line
    c = chord / d
    sag = RIGID_SAG * d
    if length > (1.0 + 1e-12) * d:
        lo, hi = 0.0, 2.0 * length / d + 1.0  # the arc grows with k, past d k / 2
        for _ in range(60):
            k = 0.5 * (lo + hi)
            if 0.5 * d * (math.sqrt(1.0 + k * k) + math.asinh(k) / k) < length:
                lo = k
            else:
                hi = k
        sag = max(sag, 0.25 * d * 0.5 * (lo + hi))
    down = np.array([0.0, 0.0, -1.0])
    n = down - (down @ c) * c
    if np.linalg.norm(n) < 0.2:  # a nearly vertical chord: bulge towards the jib's tip
        n = radial - (radial @ c) * c
    norm = float(np.linalg.norm(n))
    if norm < 1e-12:
        return line
    return line + (4.0 * sag * u * (1.0 - u))[:, None] * (n / norm)[None, :]


def scene_geometry(runs: Sequence[ViewRun]) -> dict[str, float]:
    """Jib length, ground depth and scene box shared by every run, so cranes line up."""
    x_all = np.concatenate([np.abs(r.q[:, 1]) for r in runs])
    l_all = np.concatenate([r.q[:, 2] for r in runs])
    x_max = [r.x_max for r in runs if r.x_max is not None]
    jib = max([float(np.nanmax(x_all)) * 1.1, *x_max, 0.2])
    depth = max(float(np.nanmax(l_all)) * 1.25, 0.5)
    pts = [np.zeros((1, 3))]
    for r in runs:
        a = r.q[:, 0]
        tip = np.column_stack([jib * np.cos(a), jib * np.sin(a), np.zeros_like(a)])
        pts += [r.payload(), tip, -COUNTER_JIB * tip]
        tp = r.target_position()
        if tp is not None:
            pts.append(tp[None, :])
    allp = np.concatenate(pts)
    allp = allp[np.all(np.isfinite(allp), axis=1)]
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    margin = 0.08 * float(np.max(hi - lo))
    return {
        "jib": jib,
        "depth": depth,
        "x0": float(lo[0]) - margin,
        "x1": float(hi[0]) + margin,
        "y0": float(lo[1]) - margin,
        "y1": float(hi[1]) + margin,
        "z0": -depth,
        "z1": TOWER_TOP + margin,
    }


def payload_positions(q: np.ndarray) -> np.ndarray:
    """Payload positions for rows ``alpha, x, l, theta1, theta2``, shape (N, 3).

    The same expression as the compiled ``payload_position`` kernel, vectorized in numpy so
    the view does not compile kernels to draw a file.
    """
    alpha, x, l, th1, th2 = (q[:, i] for i in range(5))
    along = x + l * np.sin(th1) * np.cos(th2)
    across = l * np.sin(th2)
    ca, sa = np.cos(alpha), np.sin(alpha)
    return np.column_stack(
        [ca * along - sa * across, sa * along + ca * across, -l * np.cos(th1) * np.cos(th2)]
    )


def _with_scenario(run: ViewRun, resolved: Mapping[str, Any] | None, source: str) -> ViewRun:
    """``run`` with its reference, target and jib length taken from a resolved scenario."""
    if resolved is None:
        return replace(run, source=source)
    from ..model.reference import AxisReference, Move, Reference

    raw = resolved.get("reference")
    axes: dict[str, AxisReference] = {}
    try:
        if not isinstance(raw, Mapping):
            raise InputError("reference", "missing; expected the [reference] table")
        for axis in ("alpha", "x", "l"):
            table = raw.get(axis)
            if not isinstance(table, Mapping) or "start" not in table:
                raise InputError(f"reference.{axis}", "missing start; expected a resolved file")
            # files hold degrees for angles; the model wants radians
            conv = math.radians if axis == "alpha" else float
            moves = tuple(
                Move(conv(float(m["target"])), float(m["t_d"]), float(m["t_start"]))
                for m in table.get("moves", [])
            )
            axes[axis] = AxisReference(conv(float(table["start"])), moves)
    except (KeyError, TypeError, ValueError) as exc:
        if isinstance(exc, InputError):
            raise exc.with_source(source) from None
        raise InputError("reference", f"not a resolved reference: {exc}", source) from None
    reference = Reference(**axes)
    tables = [raw, *(raw.get(axis) for axis in ("alpha", "x", "l"))]
    if any(isinstance(t, Mapping) and t.get("shaper", "none") != "none" for t in tables):
        from ..scenario import build  # the loader designs the shaper: build it as it does

        # as data only: a received run folder never imports the controller it names
        reference = build(dict(resolved), source, data_only=True).system.reference
    limits = resolved.get("limits")
    x_max = None
    if isinstance(limits, Mapping) and isinstance(limits.get("x_max"), int | float):
        x_max = float(limits["x_max"])
        if not math.isfinite(x_max):
            x_max = None
    return replace(
        run,
        reference=reference.evaluate(run.t)[:, :3],
        target=reference.targets(),
        x_max=x_max,
        source=source,
        trolley_stops=_stops(resolved, "trolley_range", ("x_min", "x_max")),
        rope_stops=_stops(resolved, "rope_length", ("l_min", "l_max")),
    )


def _stops(
    resolved: Mapping[str, Any], event: str, keys: tuple[str, str]
) -> tuple[float, float] | None:
    """The limits ``keys`` of ``[limits]`` [m] where ``[events]`` makes ``event`` a buffer."""
    events, limits = resolved.get("events"), resolved.get("limits")
    if not (isinstance(events, Mapping) and events.get(event) == "buffer"):
        return None
    if not isinstance(limits, Mapping):
        return None
    lo, hi = (limits.get(k) for k in keys)
    if not (isinstance(lo, int | float) and isinstance(hi, int | float)):
        return None
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return None
    return (float(lo), float(hi))


def find_trajectory(folder: Path) -> Path | None:
    """The trajectory file of a run folder, or None."""
    for name in TRAJECTORY_FILES:
        if (folder / name).is_file():
            return folder / name
    return None


def load_view_run(folder: Path, name: str | None = None) -> ViewRun:
    """Read a run folder written by ``simulate`` (or one of ``reproduce``'s ``runs/``).

    Parameters
    ----------
    folder
        Holds ``trajectory.csv`` or ``trajectory_10ms.csv``, and usually
        ``scenario.resolved.toml`` (without it no target is drawn).
    name
        Label in legends; the folder's name by default.

    Raises
    ------
    InputError
        For a missing folder or trajectory, a malformed CSV, or a malformed scenario file.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise InputError(
            "DIR", "no such folder; give a run folder written by simulate", str(folder)
        )
    path = find_trajectory(folder)
    if path is None:
        raise InputError(
            "DIR",
            f"no {trajectory_names()} here; give a run folder written by simulate",
            str(folder),
        )
    t, q, u, derived = _read_trajectory(path)
    run = ViewRun(
        name or resolve(folder, "DIR").name,
        t,
        q,
        u,
        source=str(folder),
        payload_xyz=derived.get("payload_xyz"),
        tension=derived.get("tension"),
    )
    scenario = folder / "scenario.resolved.toml"
    if not scenario.is_file():
        return run
    try:
        resolved = tomllib.loads(read_bytes(scenario).decode("utf-8"))
    except (UnicodeDecodeError, ValueError, RecursionError) as exc:  # syntax, huge ints, depth
        raise InputError("(file)", f"not a readable scenario: {exc}", str(scenario)) from None
    return _with_scenario(run, resolved, str(scenario))


Columns = tuple[np.ndarray, np.ndarray, np.ndarray, dict[str, np.ndarray]]
"""``t, q, u`` and the derived columns the view reads (``payload_xyz``, ``tension``)."""


def _read_trajectory(path: Path) -> Columns:
    """``t, q, u`` and the derived columns present from a trajectory file; every way it can
    be malformed is one InputError."""
    import warnings

    src = str(path)
    check_readable(path)  # a FIFO or socket would block the read
    if path.suffix != ".csv":  # Parquet or MATLAB: only the columns drawn are read
        from ..trajectory import read_table

        header, table = read_table(path, ("t", *Q_NAMES, *U_NAMES, *PAYLOAD_NAMES, TENSION_NAME))
        return _checked(header, table, src)
    try:
        with path.open(encoding="utf-8", newline="") as fh:
            header = fh.readline(2**20).strip().split(",")
            with warnings.catch_warnings():  # a file with a header only: said below instead
                warnings.simplefilter("ignore", UserWarning)
                # numpy parses floats exactly (the file has 17 digits), and fast
                table = np.loadtxt(fh, delimiter=",", dtype=np.float64, ndmin=2)
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise InputError("(file)", f"not a trajectory written by simulate: {exc}", src) from None
    if header == [""]:
        raise InputError("(file)", "not a trajectory written by simulate: the file is empty", src)
    return _checked(header, table, src)


def _checked(header: list[str], table: np.ndarray, src: str) -> Columns:
    """``t, q, u`` and the derived columns of a trajectory table read from ``src``, checked
    (the derived ones may hold NaN: a quantity the run does not know)."""
    missing = [c for c in ("t", *Q_NAMES, *U_NAMES) if c not in header]
    if missing:
        raise InputError("(header)", f"missing columns {', '.join(missing)}", src)
    if table.shape[0] == 0:
        raise InputError("(rows)", "no data rows", src)
    if table.shape[1] != len(header):
        raise InputError(
            "(rows)", f"rows have {table.shape[1]} values, the header {len(header)}", src
        )
    col = {name: i for i, name in enumerate(header)}
    t = table[:, col["t"]].copy()
    q = table[:, [col[c] for c in Q_NAMES]]
    u = table[:, [col[c] for c in U_NAMES]]
    if not (np.all(np.isfinite(t)) and np.all(np.diff(t) > 0)):
        raise InputError("t", "times must be finite and increasing", src)
    for names, block in ((Q_NAMES, q), (U_NAMES, u)):
        bad = ~np.isfinite(block)
        if bad.any():  # the engine never writes these; a hand-edited file might
            row, c = (int(i) for i in np.argwhere(bad)[0])
            raise InputError(names[c], f"must be finite; row {row + 1} has {block[row, c]!r}", src)
    derived: dict[str, np.ndarray] = {}
    if all(c in col for c in PAYLOAD_NAMES):
        derived["payload_xyz"] = table[:, [col[c] for c in PAYLOAD_NAMES]]
    if TENSION_NAME in col:
        derived["tension"] = table[:, col[TENSION_NAME]].copy()
    return t, q, u, derived
