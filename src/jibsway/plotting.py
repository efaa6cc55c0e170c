"""Figures of a run folder (PNG).  matplotlib is imported here only, and never runs a simulation.

Axes are labelled with units; angles are shown in degrees (a documented boundary).
"""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ._io import check_readable
from .errors import InputError

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from .engine.result import SimulationResult
    from .model.reference import Reference
    from .reproduce import Reproduction, Run


def read_trajectory(run_dir: Path) -> dict[str, np.ndarray]:
    """Columns of a run folder's trajectory by name: ``trajectory.csv``, ``.parquet`` or
    ``.mat`` (:mod:`jibsway.trajectory`), or reproduce's ``trajectory_10ms.csv``."""
    from .view.data import find_trajectory

    found = find_trajectory(run_dir)
    path = found if found is not None else run_dir / "trajectory.csv"
    src = str(path)
    if not path.is_file():
        raise InputError(
            "run_dir", "no trajectory.csv here; give a folder written by simulate", src
        )
    needed = ("t", "alpha", "x", "l", "theta1", "theta2", "T", "Fx", "Fl")
    check_readable(path)  # a FIFO or socket would block the read
    if path.suffix != ".csv":  # the columns drawn (and the commanded inputs), not the signals
        from .trajectory import read_table

        wanted = (*needed, "T_cmd", "Fx_cmd", "Fl_cmd")
        header, data = read_table(path, wanted)
        missing = [c for c in needed if c not in header]
        if missing:
            raise InputError("(header)", f"missing columns {', '.join(missing)}", src)
        if data.shape[0] == 0:
            raise InputError("(rows)", "no data, or rows of the wrong length", src)
        return {name: data[:, i] for i, name in enumerate(header)}
    try:
        with path.open(newline="", encoding="utf-8") as fh:
            reader = csv.reader(fh)
            header = next(reader, [])
            rows = [[float(c) for c in row] for row in reader if row]
    except (OSError, UnicodeDecodeError, ValueError, csv.Error) as exc:  # csv: a huge field
        raise InputError("(file)", f"not a trajectory written by simulate: {exc}", src) from None
    missing = [c for c in needed if c not in header]
    if missing:
        raise InputError("(header)", f"missing columns {', '.join(missing)}", src)
    if not rows or any(len(r) != len(header) for r in rows):
        raise InputError("(rows)", "no data, or rows of the wrong length", src)
    data = np.array(rows)
    return {name: data[:, i] for i, name in enumerate(header)}


def _reference(run_dir: Path, t: np.ndarray) -> np.ndarray | None:
    """Reference (len(t), 9) from the resolved scenario, evaluated (not simulated).

    Read as data only: a received run folder never imports the controller it names.
    """
    path = run_dir / "scenario.resolved.toml"
    if not path.is_file():
        return None
    from .scenario import load

    return load(path, data_only=True).system.reference.evaluate(t)


@dataclass(frozen=True)
class RunCurves:
    """What the run figures draw of one run: its columns by name and its reference."""

    name: str
    cols: dict[str, np.ndarray]
    reference: np.ndarray | None = None
    """``(len(t), 9)``: ``[r, r_dot, r_ddot]`` of ``(alpha, x, l)`` at the run's times."""

    @classmethod
    def from_folder(cls, run_dir: Path, name: str | None = None) -> RunCurves:
        """The curves of a folder written by ``simulate``."""
        cols = read_trajectory(run_dir)
        return cls(name or run_dir.name, cols, _reference(run_dir, cols["t"]))

    @classmethod
    def from_result(cls, name: str, result: SimulationResult, reference: Reference) -> RunCurves:
        """The curves of a run in memory (what its trajectory.csv will hold)."""
        cols = dict(zip(result.columns(), result.table().T, strict=True))
        return cls(name, cols, reference.evaluate(result.t))


RUN_FIGURES = ("states.png", "swing.png", "inputs.png")


def plot_run(run_dir: Path, out_dir: Path | None = None) -> list[Path]:
    """Write ``states.png``, ``swing.png`` and ``inputs.png`` of one run folder."""
    return plot_runs([RunCurves.from_folder(run_dir)], out_dir or run_dir)


def plot_runs(runs: Sequence[RunCurves], out_dir: Path) -> list[Path]:
    """Write :data:`RUN_FIGURES` with ``runs`` overlaid (one colour each); return their paths.

    One run: state and reference, applied and commanded input.  Several: one colour per
    run; the reference is drawn once when the runs share it.  Legends sit above the panels.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .figstyle import legend_outside

    if not runs:
        raise InputError("run_dir", "give at least one run folder")
    out_dir.mkdir(parents=True, exist_ok=True)
    many = len(runs) > 1
    colors = [f"C{i % 10}" for i in range(len(runs))]
    shared_ref = _shared_reference(runs)
    written = []

    def save(fig: Figure, name: str) -> None:
        legend_outside(fig)
        written.append(out_dir / name)
        fig.savefig(written[-1], dpi=110)
        plt.close(fig)

    def title(what: str) -> str:
        return what if many else f"{what}: {runs[0].name}"

    fig, axes = plt.subplots(3, 1, figsize=(8, 7.5), sharex=True, layout="constrained")
    specs = [
        ("alpha", r"slew $\alpha$ [deg]", True),
        ("x", "trolley $x$ [m]", False),
        ("l", "rope length $l$ [m]", False),
    ]
    for i, (ax, (name, label, deg)) in enumerate(zip(axes, specs, strict=True)):
        scale = 180.0 / math.pi if deg else 1.0
        for run, color in zip(runs, colors, strict=True):
            t = run.cols["t"]
            ax.plot(t, run.cols[name] * scale, color=color, label=run.name if many else "state")
            if run.reference is not None and (not many or shared_ref is None):
                ax.plot(
                    t,
                    run.reference[:, i] * scale,
                    "--",
                    color="k" if not many else color,
                    lw=1,
                    label="reference" if not many else f"{run.name}: reference",
                )
        if many and shared_ref is not None:
            ax.plot(runs[0].cols["t"], shared_ref[:, i] * scale, "k--", lw=1, label="reference")
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("time $t$ [s]")
    fig.suptitle(title("Actuated states"))
    save(fig, "states.png")

    fig, axes = plt.subplots(2, 1, figsize=(8, 5.5), sharex=True, layout="constrained")
    for ax, (name, label) in zip(
        axes,
        (
            ("theta1", r"$\theta_1$, in the jib plane [deg]"),
            ("theta2", r"$\theta_2$, across the jib [deg]"),
        ),
        strict=True,
    ):
        for run, color in zip(runs, colors, strict=True):
            ax.plot(run.cols["t"], np.degrees(run.cols[name]), color=color, label=run.name)
        ax.axhline(0.0, color="k", lw=0.5)
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("time $t$ [s]")
    fig.suptitle(title("Payload swing"))
    save(fig, "swing.png")

    fig, axes = plt.subplots(3, 1, figsize=(8, 7.5), sharex=True, layout="constrained")
    for ax, (name, label) in zip(
        axes,
        [
            ("T", "slew torque $T$ [N m]"),
            ("Fx", "trolley force $F_x$ [N]"),
            ("Fl", "hoist force $F_l$ [N]"),
        ],
        strict=True,
    ):
        for run, color in zip(runs, colors, strict=True):
            t = run.cols["t"]
            cmd = run.cols.get(f"{name}_cmd")
            if cmd is not None and not np.array_equal(cmd, run.cols[name]):
                # a saturated or rate-limited drive: what the controller asked for, dotted
                ax.plot(
                    t,
                    cmd,
                    ":",
                    color=color,
                    label="commanded" if not many else f"{run.name}: commanded",
                )
            ax.plot(t, run.cols[name], color=color, label="applied" if not many else run.name)
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("time $t$ [s]")
    fig.suptitle(title("Inputs"))
    save(fig, "inputs.png")
    return written


def _shared_reference(runs: Sequence[RunCurves]) -> np.ndarray | None:
    """The reference of the first run, if every run has the same one at the same times."""
    first = runs[0]
    if first.reference is None:
        return None
    for run in runs[1:]:
        if (
            run.reference is None
            or not np.array_equal(run.cols["t"], first.cols["t"])
            or not np.array_equal(run.reference, first.reference)
        ):
            return None
    return first.reference


_STATE_LABELS = (
    (r"slew $\alpha$ [deg]", True),
    ("trolley $x$ [m]", False),
    ("rope length $l$ [m]", False),
    (r"swing $\theta_1$ [deg]", True),
    (r"swing $\theta_2$ [deg]", True),
)
_INPUT_LABELS = ("slew torque $T$ [N m]", "trolley force $F_x$ [N]", "hoist force $F_l$ [N]")
_AXIS_WORDS = ("slew", "trolley", "hoist")


_Curve = tuple[str, np.ndarray, dict[str, Any]]
"""A curve to draw: its label, its values and its matplotlib style."""


def _curve_style(name: str) -> dict[str, Any]:
    """The published controllers solid, the documented variants (``rasmc-tuned``) dashed."""
    return {"lw": 1.0, "ls": "--"} if "-" in name else {"lw": 1.4, "ls": "-"}


def _plot_merged(ax: Axes, t: np.ndarray, curves: Sequence[_Curve]) -> None:
    """Plot ``(label, y, style)`` curves; a curve that lies on an earlier one joins its label.

    Curves on top of each other would hide (the adaptive gains that stay at 1): drawn once
    with the joined label (``=`` when equal, ``≈`` when within 0.2 % of the panel's span,
    closer than a line's width), the legend says that they are there.
    """
    finite = [y[np.isfinite(y)] for _, y, _ in curves]
    values = np.concatenate([f for f in finite if f.size] or [np.zeros(1)])
    tol = 2e-3 * float(values.max() - values.min())
    groups: list[tuple[list[str], np.ndarray, dict[str, Any]]] = []
    for label, y, style in curves:
        for names, y0, _ in groups:
            if y0.shape == y.shape and np.allclose(y0, y, rtol=0.0, atol=tol, equal_nan=True):
                names.append((" = " if np.array_equal(y0, y, equal_nan=True) else " ≈ ") + label)
                break
        else:
            groups.append(([label], y, style))
    for names, y, style in groups:
        ax.plot(t, y, label="".join(names), **style)


LEGEND_ROOM = 0.4
"""Headroom above a panel's curves for its legend, as a share of the curves' span."""


def legend_above_curves(ax: Axes, ncol: int = 3) -> None:
    """A one-row legend in the top left, with the y limits raised so that it sits above
    every curve (the 1.5 N m slew step of fig6 reached into the legend otherwise)."""
    ys = [np.asarray(line.get_ydata(), dtype=float) for line in ax.get_lines()]
    finite = np.concatenate([y[np.isfinite(y)] for y in ys] or [np.zeros(1)])
    lo, hi = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
    span = hi - lo if hi > lo else max(abs(hi), 1.0)
    ax.set_ylim(lo - 0.05 * span, hi + LEGEND_ROOM * span)
    ax.legend(fontsize="small", loc="upper left", ncol=ncol, framealpha=0.8)


def plot_reproduction(rep: Reproduction, fig_dir: Path) -> list[Path]:
    """The figures of ``jibsway reproduce`` in the roles of the paper's Figs. 2-7."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .figstyle import legend_outside

    fig_dir.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []

    def save(fig: Figure, name: str, legend: bool = True) -> None:
        if legend:
            legend_outside(fig)
        path = fig_dir / name
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)

    runs = rep.fig2
    fig, axes = plt.subplots(5, 1, figsize=(9, 11.5), sharex=True, layout="constrained")
    for name, run in runs.items():
        r = run.result
        for i, (ax, (label, deg)) in enumerate(zip(axes, _STATE_LABELS, strict=True)):
            ax.plot(
                r.t, np.degrees(r.x[:, i]) if deg else r.x[:, i], label=name, **_curve_style(name)
            )
            ax.set_ylabel(label)
            ax.grid(True, alpha=0.3)
    ref = next(iter(runs.values()))
    rr = ref.scenario.system.reference.evaluate(ref.result.t)
    for i in range(3):
        scale = 180 / math.pi if _STATE_LABELS[i][1] else 1.0
        axes[i].plot(ref.result.t, rr[:, i] * scale, "k:", lw=1, label="reference")
    axes[-1].set_xlabel("time $t$ [s]")
    fig.suptitle("Fig. 2 (states): the four controllers on the paper's task, with friction")
    save(fig, "fig2_states.png")

    fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True, layout="constrained")
    for name, run in runs.items():
        for i, (ax, lab) in enumerate(zip(axes, _INPUT_LABELS, strict=True)):
            ax.plot(run.result.t, run.result.u[:, i], label=name, **_curve_style(name))
            ax.set_ylabel(lab)
            ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("time $t$ [s]")
    fig.suptitle("Fig. 2 (inputs)")
    save(fig, "fig2_inputs.png")

    r = runs["rasmc"].result
    # the consistent variant's estimates beside the published law's (dashed), never instead
    rc = runs["rasmc-consistent"].result if "rasmc-consistent" in runs else None
    friction = runs["rasmc"].scenario.system.friction
    fig, axes = plt.subplots(2, 3, figsize=(12, 6.5), sharex=True, layout="constrained")
    units = (("N m", "N", "N"), ("N m s²/rad²", "N s²/m²", "N s²/m²"))
    for row, part in enumerate(("1", "2")):
        for col, axis_name in enumerate(("alpha", "x", "l")):
            ax = axes[row, col]
            column = f"f{col + 1}{part}_hat"
            curves: list[_Curve] = [("rasmc", r.column(column), {"lw": 1.4})]
            if rc is not None:
                curves.append(("rasmc-consistent", rc.column(column), {"lw": 1.0, "ls": "--"}))
            _plot_merged(ax, r.t, curves)
            truth = getattr(getattr(friction, axis_name), f"f{part}")
            ax.axhline(truth, color="k", ls=":", lw=1, label="plant's value")
            symbol = rf"$\hat f_{{{col + 1}{part}}}$"
            ax.set_ylabel(f"{symbol} [{units[row][col]}]")
            ax.set_title(
                f"{_AXIS_WORDS[col]}: {'Coulomb level' if part == '1' else 'quadratic drag'}",
                fontsize="medium",
            )
            ax.grid(True, alpha=0.3)
        axes[1, 0].set_xlabel("time $t$ [s]")
    for ax in axes[1]:
        ax.set_xlabel("time $t$ [s]")
    fig.suptitle("Fig. 3: RASMC friction estimates (29), (30)")
    save(fig, "fig3_friction.png")

    fig, ax = plt.subplots(figsize=(8, 4.4), layout="constrained")
    _plot_merged(
        ax,
        runs["rasmc"].result.t,
        [
            (name, runs[name].result.column("m_hat"), _curve_style(name))
            for name in ("rasmc", "rasmc-tuned", "rasmc-consistent")
            if name in runs
        ],
    )
    ax.axhline(runs["rasmc"].scenario.system.plant.m, color="k", ls=":", label="true $m$")
    ax.set_xlabel("time $t$ [s]")
    ax.set_ylabel(r"payload mass estimate $\hat m$ [kg]")
    ax.grid(True, alpha=0.3)
    fig.suptitle("Fig. 4: mass estimate (32)")
    save(fig, "fig4_mass.png")

    fig, ax = plt.subplots(figsize=(8, 4.6), layout="constrained")
    gains: list[_Curve] = [
        (rf"$\lambda_{i}$", r.column(f"lambda_{i}"), {"color": f"C{i - 1}"}) for i in range(1, 6)
    ]
    if rc is not None:
        gains += [
            (
                rf"$\lambda_{i}$ (consistent)",
                rc.column(f"lambda_{i}"),
                {"color": f"C{i - 1}", "ls": "--"},
            )
            for i in range(1, 6)
        ]
    _plot_merged(ax, r.t, gains)
    ax.set_xlabel("time $t$ [s]")
    ax.set_ylabel(r"adaptive gain $\lambda_i$ [-]")
    ax.grid(True, alpha=0.3)
    fig.suptitle("Fig. 5: RASMC adaptive gains (26); dashed: the consistent variant")
    save(fig, "fig5_lambda.png")

    for key, runs_x, title, fname in (
        (
            "fig6",
            rep.fig6,
            "Fig. 6: RASMC under disturbances on all five DOF",
            "fig6_disturbance.png",
        ),
        (
            "fig7",
            rep.fig7,
            "Fig. 7: RASMC with m = 0.8 kg, Mt = 5.6 kg, J0 = 4.8 kg m²",
            "fig7_uncertainty.png",
        ),
    ):
        # one quantity per panel, each with its own unit: the states on the left, the
        # inputs and what the figure is about on the right
        fig, axes = plt.subplots(5, 2, figsize=(12, 12), sharex=True, layout="constrained")
        for name, run in runs_x.items():
            rx = run.result
            for i, (label, deg) in enumerate(_STATE_LABELS):
                axes[i, 0].plot(
                    rx.t,
                    np.degrees(rx.x[:, i]) if deg else rx.x[:, i],
                    label=name,
                    **_curve_style(name),
                )
                axes[i, 0].set_ylabel(label)
            for i, label in enumerate(_INPUT_LABELS):
                axes[i, 1].plot(rx.t, rx.u[:, i], label=name, **_curve_style(name))
                axes[i, 1].set_ylabel(label)
        base = runs_x["rasmc"]
        rr = base.scenario.system.reference.evaluate(base.result.t)
        for i in range(3):
            scale = 180 / math.pi if _STATE_LABELS[i][1] else 1.0
            axes[i, 0].plot(base.result.t, rr[:, i] * scale, "k:", lw=1, label="reference")
        if key == "fig6":
            D = base.scenario.system.disturbance.evaluate(base.result.t)
            for i, sym in ((1, "x"), (2, "l")):
                axes[3, 1].plot(base.result.t, D[:, i], lw=1, label=f"$D_{sym}$")
            for i, sym in ((0, r"\alpha"), (3, r"\theta_1"), (4, r"\theta_2")):
                axes[4, 1].plot(base.result.t, D[:, i], lw=1, label=f"${{D_{{{sym}}}}}$")
            axes[3, 1].set_ylabel("disturbance forces [N]")
            axes[4, 1].set_ylabel("disturbance torques [N m]")
            for ax in axes[3:, 1]:
                legend_above_curves(ax)
        else:
            axes[3, 1].plot(base.result.t, base.result.column("m_hat"), label=r"$\hat m$ (rasmc)")
            axes[3, 1].axhline(base.scenario.system.plant.m, color="k", ls=":", label="true $m$")
            axes[3, 1].set_ylabel(r"mass estimate $\hat m$ [kg]")
            axes[3, 1].legend(fontsize="small", loc="lower right", framealpha=0.8)
            axes[4, 1].set_visible(False)
            axes[3, 1].xaxis.set_tick_params(labelbottom=True)
            axes[3, 1].set_xlabel("time $t$ [s]")
        for ax in axes.flat:
            ax.grid(True, alpha=0.3)
        for ax in axes[-1]:
            ax.set_xlabel("time $t$ [s]")
        fig.suptitle(title)
        # the panel legends of the disturbance name their own curves; the figure's, the runs
        legend_outside(fig, axes[:, 0])
        save(fig, fname, legend=False)

    if rep.long:
        fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True, layout="constrained")
        for name, run in rep.long.items():
            rl = run.result
            every = slice(None, None, 10)  # 10 ms: these are smooth, and 40 s long
            err = rl.x[every, :3] - run.scenario.system.reference.targets()
            axes[0].plot(rl.t[every], np.degrees(err[:, 0]), label=name)
            axes[1].plot(rl.t[every], err[:, 1], label=name)
            axes[2].plot(rl.t[every], np.degrees(rl.x[every, 5]), label=name)
        for ax in axes:
            ax.axvline(rep.duration, color="k", ls=":", lw=1)
            ax.axhline(0.0, color="k", lw=0.5)
            ax.grid(True, alpha=0.3)
        axes[0].set_ylabel(r"slew error $\alpha - \alpha_d$ [deg]")
        axes[1].set_ylabel("trolley error $x - x_d$ [m]")
        axes[2].set_ylabel(r"slew rate $\dot\alpha$ [deg/s]")
        axes[-1].set_xlabel("time $t$ [s] (dotted: the end of the paper's runs)")
        fig.suptitle("fig2 over a long horizon: a slow transient or a stall?")
        save(fig, "long_horizon.png")

    from .reproduce.probes import lyapunov

    chosen: dict[str, Run] = {n: runs[n] for n in ("rasmc", "rasmc-consistent") if n in runs}
    if "full law (24)" in rep.ablations:
        chosen["rasmc, law (24)"] = rep.ablations["full law (24)"]
    lyap = {n: (run.result.t, lyapunov(run)) for n, run in chosen.items()}
    if any(V is not None for _, V in lyap.values()):
        fig, ax = plt.subplots(figsize=(8, 4.4), layout="constrained")
        for name, (tv, V) in lyap.items():
            if V is not None:
                ax.plot(tv[::10], V[::10], label=name, ls="--" if "(24)" in name else "-")
        ax.set_xlabel("time $t$ [s]")
        ax.set_ylabel("$V$ of (34) [-]")
        ax.set_yscale("log")
        ax.grid(True, alpha=0.3)
        fig.suptitle("Lyapunov function along fig2 (true friction, mass and D = 0)")
        save(fig, "lyapunov.png")
    return written
