"""The ``jibsway`` command line.

Exit status: 0 when the command completed (a run that stopped early on a domain event
is a completed command: its status and message are in ``metrics.json`` and on stderr),
2 for bad input (one line naming the file, key and what is allowed); ``provenance`` exits 1
when the folder was made by an installation unlike this one.
"""

from __future__ import annotations

import argparse
import contextlib
import gc
import importlib
import math
import os
import signal
import sys
import time
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, NoReturn, TextIO

from . import __version__
from .errors import InputError, JibswayWarning
from .view.cli import add_plotly_option

if TYPE_CHECKING:
    from .engine.events import Event
    from .engine.result import SimulationResult
    from .engine.system import CraneSystem, SimulationOptions
    from .output import Content, OutputFolder, Staged
    from .plotting import RunCurves

EXIT_OK = 0
EXIT_BAD_INPUT = 2
EXIT_BROKEN_PIPE = 141  # 128 + SIGPIPE, what a shell reports for a tool the pipe ended
VIEW_FILE = "view.html"
FILE_OUT_COMMANDS = ("view", "animate", "record", "export-fmu")
"""Subcommands whose ``--out`` is a file, not a folder: it must not be another's output."""
MAX_SHORT_DURATION = 60.0  # [s] --duration of reproduce/robustness only shortens runs

# Modules that add subcommands: each has ``register(subparsers)``, which adds its parsers
# with ``set_defaults(func=...)``; a func returns the exit status and raises InputError for
# bad input.  They must import only argparse-level things at module level (keep --help fast).
_COMMAND_MODULES: tuple[str, ...] = (
    "jibsway.sweep.cli",
    "jibsway.view.cli",
    "jibsway.analysis.linear_cli",
    "jibsway.league.cli",
    "jibsway.identify.cli",
    "jibsway.tune.cli",
    "jibsway.interop.cli",
    "jibsway.scenario.cli",
)


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors and exit status 2."""

    def error(self, message: str) -> NoReturn:
        # ``prog`` is "jibsway SUBCOMMAND" for a subcommand's parser: point at its help
        self.exit(EXIT_BAD_INPUT, f"jibsway: error: {message} (see {self.prog} --help)\n")


class _HelpFormatter(argparse.HelpFormatter):
    """Wrapped descriptions, but an ``examples:`` epilog printed as written."""

    def _fill_text(self, text: str, width: int, indent: str) -> str:
        if text.startswith("examples:"):
            return "\n".join(indent + line for line in text.splitlines())
        return super()._fill_text(text, width, indent)


DESCRIPTION = (
    "Simulate tower cranes and their anti-sway controllers: run scenario files, reproduce "
    "the RASMC paper, sweep, compare, tune and identify. Exit status: 0 when the command "
    "completed (a run that stopped early on a limit is a completed command: its status is "
    "in metrics.json and on stderr), 2 for bad input (one line naming the file, the key "
    "and what is allowed); `provenance` exits 1 when a folder was made by an installation "
    "unlike this one."
)

# Examples shown under each subcommand's --help (``jibsway SUBCOMMAND --help``).  A
# subcommand may give its own ``epilog`` starting with "examples:" instead.
_EXAMPLES: dict[str, tuple[str, ...]] = {
    "simulate": (
        "jibsway simulate examples/quickstart.toml --out runs/quick --plot",
        "jibsway simulate scenarios/paper/fig2.toml --out runs/smc --set controller.kind=smc",
    ),
    "plot": (
        "jibsway plot runs/quick",
        "jibsway plot runs/pd runs/smc --out figures/pd-vs-smc",
    ),
    "reproduce": (
        "jibsway reproduce --out runs/paper",
        "jibsway reproduce --out runs/quick-check --duration 8",
    ),
    "robustness": ("jibsway robustness --out runs/robustness",),
    "defaults": ("jibsway defaults > my_scenario.toml",),
    "sweep": (
        "jibsway sweep scenarios/sweeps/payload_rope.toml --out runs/sweep",
        "jibsway sweep SPEC --out runs/sweep --samples 20 --set plant.m=1.5",
        "jibsway sweep my_copy_of_a_spec.toml --scenario my_scenario.toml --out runs/s",
    ),
    "view": (
        "jibsway view runs/quick --out quick.html",
        "jibsway view runs/paper/runs/fig2 --out fig2.html",
    ),
    "animate": (
        "jibsway animate runs/quick --out quick.gif",
        "jibsway animate runs/pd runs/smc --out compare.mp4",
    ),
    "linearize": (
        "jibsway linearize scenarios/paper/fig2.toml --out runs/lin",
        "jibsway linearize SCENARIO --out runs/lin --at l=1.5 "
        "--q 1000,1,1000,1,500,1,5,1,5,1 --r 1,1,1",
    ),
    "league": ("jibsway league scenarios/league/paper.toml --out runs/league",),
    "identify": ("jibsway identify examples/identify/friction_mass.toml --out runs/identify",),
    "record": ("jibsway record examples/identify/truth.toml --out record.csv --noise 1e-4",),
    "tune": ("jibsway tune scenarios/tune/pd_payload_rope.toml --out runs/tune-pd",),
    "export-fmu": (
        "jibsway export-fmu scenarios/paper/fig2.toml --out fig2_plant.fmu",
        "jibsway export-fmu SCENARIO --out light.fmu --set plant.m=0.8",
    ),
    "scenarios": ("jibsway scenarios --paths",),
    "provenance": ("jibsway provenance runs/paper", "jibsway provenance runs/sweep/kept/pd-run3"),
}


def _describe_subcommands(sub: Any) -> None:
    """Give every subcommand's --help a description (its one-line help if it has none) and
    its examples."""
    helps = {a.dest: a.help or "" for a in sub._choices_actions}
    for name, parser in sub.choices.items():
        parser.formatter_class = _HelpFormatter
        if not parser.description and helps.get(name):
            text = helps[name]
            parser.description = text[0].upper() + text[1:] + "."
        if name in _EXAMPLES and not (parser.epilog or "").startswith("examples:"):
            parser.epilog = "examples:\n" + "\n".join(f"  {ex}" for ex in _EXAMPLES[name])


def _progress_printer(label: str) -> Callable[[float, float], None]:
    """Progress of a run on stderr (:mod:`jibsway.progress`)."""
    from .progress import simulation_progress

    return simulation_progress(label)


def _duration(value: float | None) -> float | None:
    """``--duration`` of reproduce and robustness: shortens runs, so (0, 60] s."""
    if value is None:
        return None
    if not (math.isfinite(value) and 0 < value <= MAX_SHORT_DURATION):
        raise InputError(
            "--duration",
            f"shortens every run: give seconds in (0, {MAX_SHORT_DURATION:g}], got {value:g}",
            "command line",
        )
    return value


def _plot_into(folder: OutputFolder, runs: list[RunCurves]) -> list[Path]:
    """Draw the run figures of ``runs`` and move them into ``folder``, each whole."""
    import tempfile

    from .plotting import plot_runs

    with tempfile.TemporaryDirectory() as tmp:
        drawn = plot_runs(runs, Path(tmp))
        folder.add({p.name: p.read_bytes() for p in drawn})
    return [folder.out / p.name for p in drawn]


def _warm_kernels(system: CraneSystem, options: SimulationOptions) -> float:
    """Seconds to load (or compile) the kernels of a run, by running its first period.

    The first run of a process loads the compiled kernels from the cache (fig2's three in
    about 0.1 s) or compiles them; timing that apart lets ``simulate`` report the run's own
    time.  A host controller (its ``reset`` may be costly) or a run the short version
    refuses is not warmed: its kernels are then counted in the run.
    """
    from dataclasses import replace

    from .engine import simulate
    from .engine.plan import route

    started = time.perf_counter()
    try:
        if route(system, options).path == "host":
            return 0.0
        short = replace(options, duration=options.control_dt or options.dt)
        simulate(system, short)
    except (InputError, ValueError):
        return 0.0
    return time.perf_counter() - started


def _event_line(ev: Event) -> str:
    """A crossed limit as one ``jibsway: warning:`` line."""
    then = "the run stopped there" if ev.action == "stop" else "the run went on"
    return (
        f"jibsway: warning: limit '{ev.name}' crossed at t = {ev.time:.4f} s (value "
        f"{ev.value:.6g}, {ev.steps} steps; {then}); see metrics.json"
    )


def cmd_simulate(args: argparse.Namespace) -> int:
    """Run one scenario and write its run folder."""
    started = time.perf_counter()  # "load": the engine's modules and the scenario
    from . import trajectory as tj
    from .engine.plan import route
    from .engine.stream import thinning
    from .output import RUN_FILES, check_out_dir, output_folder
    from .scenario import dumps, load

    out = Path(args.out)
    check_out_dir(out, (*RUN_FILES, VIEW_FILE))
    scenario = load(args.scenario, args.set or [])
    opts = scenario.options
    samples = opts.n_steps + 1
    fmt = args.format or tj.default_format(samples)
    stride = thinning(opts.dt, opts.log_dt)
    streamed = tj.is_long(samples) or stride > 1  # the rule: docs/guide/outputs.md
    kept = min(samples, tj.PREVIEW_ROWS) + (samples // stride + 1 if fmt == "mat" else 0)
    # the engine's plan: whether the run really streams (host, dop853 keep it whole)
    plan = route(scenario.system, opts, stream=streamed, files=True, kept_rows=kept)
    plan.check_memory(source=scenario.source)
    traj = tj.file_name(fmt)
    from .view.html import check_mode, plotly_file_name

    check_mode(args.plotly)
    plotly = plotly_file_name()
    names = (traj, *RUN_FILES[1:], VIEW_FILE, plotly)
    check_out_dir(out, names)
    header = (
        f"Resolved by jibsway {__version__} from {scenario.source}\n"
        "Every default is filled in; `jibsway simulate` on this file gives the same run."
    )
    resolved = dumps(scenario.resolved, header=header)
    progress = None if args.quiet else _progress_printer(Path(args.scenario).name)
    with output_folder(out, "simulate", names) as folder:
        loaded = time.perf_counter()
        kernels = _warm_kernels(scenario.system, opts)
        _resume_collector()  # the modules and kernels are loaded: they live to the end
        began = time.perf_counter()
        staged: Staged | None = None
        if streamed:
            result, shown, metrics, staged = _simulate_streamed(
                scenario.system, opts, fmt, stride, folder.scratch() / traj, progress, resolved
            )
        else:
            result, shown, metrics, staged = _simulate_in_memory(scenario.system, opts, progress)
        ran = time.perf_counter()
        wall = ran - began
        metrics["wall_time_s"] = wall
        from concurrent.futures import Future, ThreadPoolExecutor

        from .output import run_files

        describe = scenario.controller.describe()
        files: dict[str, Content] = {}
        drawn: dict[str, Content] = {}
        table: list[Future[bytes]] = []
        with ThreadPoolExecutor(2, thread_name_prefix="jibsway-csv") as pool:
            if staged is None and fmt == "csv":
                # pyarrow formats the CSV text with the GIL let go: in two threads, each
                # half of the rows, it overlaps the view's page and the PNGs, built in
                # Python (fig2: 0.2 s of CPU for the text, half of it on each core), with
                # the same bytes (a row's text does not depend on the rows around it).
                # Its modules are imported first, here: a module half imported by one
                # thread is what another's checks then see
                import pyarrow.csv  # noqa: F401

                rows = shown.table()
                half = rows.shape[0] // 2
                table = [
                    pool.submit(tj.csv_bytes, shown.columns(), rows[:half]),
                    pool.submit(tj.csv_block, rows[half:]),
                ]
                del rows
            if not args.no_view:
                from .view import ViewRun
                from .view.data import DEFAULT_FPS
                from .view.html import view_pages

                # the frames the page draws (it picks them again: the same)
                run = ViewRun.from_result(
                    Path(args.scenario).stem, shown, scenario.resolved, fps=DEFAULT_FPS
                )
                title = f"jibsway: {Path(args.scenario).name}"
                drawn.update(view_pages({VIEW_FILE: ([run], title)}, args.plotly))
            if args.plot:  # drawn before the write, so the marker lists the figures too
                import tempfile

                from .plotting import RunCurves, plot_runs

                curves = RunCurves.from_result(
                    Path(args.scenario).stem, shown, scenario.system.reference
                )
                with tempfile.TemporaryDirectory() as tmp:
                    for path in plot_runs([curves], Path(tmp)):
                        drawn[path.name] = path.read_bytes()
                del curves
        if table:  # the trajectory first, as run_files gives it
            files[traj] = b"".join(part.result() for part in table)
        inline = staged is None and not table
        files.update(run_files(shown, resolved, describe, metrics, fmt, inline))
        if staged is not None:
            files[traj] = staged
        files.update(drawn)
        del shown, drawn, table
        written = sorted(files)
        # an earlier run's other trajectory file goes with the swap, and its shared plotly.js
        # when a new view.html (of another mode) replaces the page that loaded it
        stale = [*tj.TRAJECTORY_NAMES, *([plotly] if VIEW_FILE in files else [])]
        folder.write(files, drop=[n for n in stale if n not in files])
        del files
        wrote = time.perf_counter() - ran
        for text in result.warnings:
            sys.stderr.write(f"jibsway: warning: {text}\n")
        for ev in result.events:
            sys.stderr.write(_event_line(ev) + "\n")
        if not result.ok:
            sys.stderr.write(f"jibsway: run {result.status.value}: {result.message}\n")
        if not args.quiet:
            kernel_note = f", kernels {kernels:.2f} s" if kernels >= 0.01 else ""
            print(
                f"{result.status.value}: wrote {out}/ ({', '.join(written)}); "
                f"load {loaded - started:.2f} s{kernel_note}, run {wall:.3f} s, "
                f"write {wrote:.2f} s"
            )
    return EXIT_OK


def _simulate_in_memory(
    system: CraneSystem, options: SimulationOptions, progress: Callable[[float, float], None] | None
) -> tuple[SimulationResult, SimulationResult, dict[str, Any], None]:
    """A run kept whole: its result twice (to report and to draw), its metrics."""
    from .analysis.metrics import basic_metrics
    from .engine import simulate

    result = simulate(system, options, progress=progress)
    return result, result, basic_metrics(result, system.reference), None


def _simulate_streamed(
    system: CraneSystem,
    options: SimulationOptions,
    fmt: str,
    stride: int,
    path: Path,
    progress: Callable[[float, float], None] | None,
    resolved: str,
) -> tuple[SimulationResult, SimulationResult, dict[str, Any], Staged]:
    """A streamed run: its trajectory written to ``path`` as it goes, every ``stride``-th
    sample; the metrics of every sample; a preview of at most ``PREVIEW_ROWS`` rows to draw.
    Returns the result (its last sample), the preview as a result, the metrics, the file."""
    from dataclasses import replace

    from . import trajectory as tj
    from .analysis.streaming import RunningMetrics
    from .engine import simulate
    from .engine.derived import Derived
    from .engine.stream import Collect, Tee
    from .output import Staged

    samples = options.n_steps + 1
    writer = tj.TrajectoryWriter(
        path,
        fmt,
        tj.columns_of(system),
        options.dt,
        stride,
        system.actuator.enabled,
        resolved,
        derive=Derived.of(system),
    )
    running = RunningMetrics(system.reference, options.dt)
    # what is drawn (the plant's own states: the payload's position of the elastic rope)
    preview = Collect(-(-samples // tj.PREVIEW_ROWS), ("x", "u", "u_cmd", "p"))
    try:
        result = simulate(system, options, progress=progress, sink=Tee(writer, running, preview))
    finally:
        writer.abort()  # closed already when the run ended; a run that raised leaves no file
    kept = preview.arrays
    assert kept is not None
    shown = replace(
        result,
        t=preview.k * options.dt,
        x=kept.x,
        z=kept.z,
        u=kept.u,
        u_cmd=kept.u_cmd,
        signals=kept.signals,
        signal_names=(),
        p=kept.p,
        first=0,
    )
    return result, shown, running.metrics(result), Staged(path)


def cmd_plot(args: argparse.Namespace) -> int:
    """Draw the PNG figures of one run folder, or of several overlaid."""
    from .output import output_folder
    from .plotting import RunCurves
    from .view.cli import run_folders

    folders = run_folders(args.run_dirs)
    if len(folders) > 1 and not args.out:
        raise InputError(
            "--out",
            "several runs are drawn into one set of figures: give --out DIR",
            "command line",
        )
    out = Path(args.out) if args.out else folders[0][0]
    runs = [RunCurves.from_folder(f, name) for f, name in folders]
    with output_folder(out, "plot", owner=False) as folder:
        written = _plot_into(folder, runs)
    if not args.quiet:
        for p in written:
            print(p)
    return EXIT_OK


REPRODUCE_FILES = ("table2.csv", "table2.md", "REPORT.md")
REPRODUCE_FOLDERS = ("figures", "runs")


def cmd_reproduce(args: argparse.Namespace) -> int:
    """Run the paper's Section 5 and write tables, figures and the claim-by-claim report."""
    import tempfile

    from .analysis.metrics import basic_metrics
    from .output import check_out_dir, csv_text, json_text, output_folder
    from .plotting import plot_reproduction
    from .reproduce import report_md, run_all, table2_csv, table2_md
    from .scenario import dumps

    out = Path(args.out)
    duration = _duration(args.duration)
    check_out_dir(out, REPRODUCE_FILES, REPRODUCE_FOLDERS)
    started = time.perf_counter()

    def say(what: str) -> None:
        if not args.quiet:
            sys.stderr.write(f"reproduce: {what} ({time.perf_counter() - started:.1f} s)\n")

    with output_folder(out, "reproduce", REPRODUCE_FILES, REPRODUCE_FOLDERS) as folder:
        rep = run_all(duration, say)
        files: dict[str, str | bytes] = {
            "table2.csv": table2_csv(rep),
            "table2.md": table2_md(rep),
            "REPORT.md": report_md(rep),
        }
        groups = {
            "fig2": rep.fig2,
            "fig6": rep.fig6,
            "fig7": rep.fig7,
            "ablation": rep.ablations,
            "long": rep.long,
        }
        for group, runs in groups.items():
            for name, run in runs.items():
                folder_name = name.replace(" ", "_").replace("(", "").replace(")", "")
                prefix = f"runs/{group}/{folder_name}"
                header = f"Resolved by jibsway {__version__} (jibsway reproduce)"
                files[f"{prefix}/scenario.resolved.toml"] = dumps(
                    run.scenario.resolved, header=header
                )
                metrics = {
                    **basic_metrics(run.result, run.scenario.system.reference),
                    **run.metrics,
                }
                files[f"{prefix}/metrics.json"] = json_text(
                    {"jibsway_version": __version__, **metrics}
                )
                files[f"{prefix}/controller.json"] = json_text(
                    {"jibsway_version": __version__, **run.scenario.controller.describe()}
                )
                if group != "ablation":  # every 10th sample; the resolved scenario reruns it all
                    table = run.result.table()[::10]
                    files[f"{prefix}/trajectory_10ms.csv"] = csv_text(run.result.columns(), table)
        say("views")
        from .view import ViewRun
        from .view.html import view_pages

        pages = {}
        for group in ("fig2", "fig6", "fig7"):
            views = [
                ViewRun.from_result(name, run.result, run.scenario.resolved)
                for name, run in groups[group].items()
            ]
            pages[f"runs/{group}/{VIEW_FILE}"] = (views, f"jibsway reproduce: {group}")
        files.update(view_pages(pages, args.plotly))  # plotly.js once, at the top
        say("figures")
        with tempfile.TemporaryDirectory() as tmp:
            for path in plot_reproduction(rep, Path(tmp)):
                files[f"figures/{path.name}"] = path.read_bytes()
        folder.write(files)
    if not args.quiet:
        print(
            f"wrote {out}/REPORT.md, table2.csv, table2.md, figures/, runs/ "
            f"in {time.perf_counter() - started:.1f} s"
        )
    return EXIT_OK


def cmd_robustness(args: argparse.Namespace) -> int:
    """Run the controllers under every real-equipment effect; write the table."""
    import tempfile

    from .output import check_out_dir, output_folder
    from .reproduce.robustness import (
        FIGURE,
        plot_robustness,
        robustness_csv,
        robustness_md,
        run_robustness,
    )

    out = Path(args.out)
    duration = _duration(args.duration)
    names = ("ROBUSTNESS.md", "robustness.csv", FIGURE)
    check_out_dir(out, names)
    started = time.perf_counter()

    def say(what: str) -> None:
        if not args.quiet:
            sys.stderr.write(f"robustness: {what} ({time.perf_counter() - started:.1f} s)\n")

    with output_folder(out, "robustness", names) as folder:
        rob = run_robustness(duration, say)
        files: dict[str, str | bytes] = {
            "ROBUSTNESS.md": robustness_md(rob),
            "robustness.csv": robustness_csv(rob),
        }
        with tempfile.TemporaryDirectory() as tmp:
            files[FIGURE] = plot_robustness(rob, Path(tmp)).read_bytes()
        folder.write(files)
    if not args.quiet:
        print(
            f"wrote {out}/ROBUSTNESS.md, robustness.csv, {FIGURE} in "
            f"{time.perf_counter() - started:.1f} s"
        )
    return EXIT_OK


def cmd_defaults(args: argparse.Namespace) -> int:
    """Print the fully resolved default scenario."""
    from .scenario import build, dumps

    sys.stdout.write(dumps(build({}).resolved, header="jibsway default scenario (resolved)"))
    return EXIT_OK


EXIT_DIFFERS = 1
"""``jibsway provenance``: the folder was made by an installation unlike this one."""


def cmd_provenance(args: argparse.Namespace) -> int:
    """Compare an output folder's provenance with this installation: one line per
    difference on stdout; 0 when the same, 1 when different, 2 for bad input."""
    from .output import recorded_provenance
    from .provenance import collect, differences

    record, _ = recorded_provenance(Path(args.folder))
    lines = differences(record, collect())
    for line in lines:
        sys.stdout.write(line + "\n")
    if not lines and not args.quiet:
        sys.stdout.write(
            f"{args.folder}: made by an installation like this one (versions, OS, CPU and "
            f"source {record.get('source', '?')})\n"
        )
    return EXIT_DIFFERS if lines else EXIT_OK


def make_parser() -> argparse.ArgumentParser:
    """The argument parser of ``jibsway``."""
    parser = _Parser(
        prog="jibsway",
        description=DESCRIPTION,
        epilog="examples:\n  jibsway simulate examples/quickstart.toml --out runs/quick --plot\n"
        "  jibsway reproduce --out runs/paper\n  jibsway SUBCOMMAND --help",
        formatter_class=_HelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"jibsway {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    sim = sub.add_parser("simulate", help="run a scenario file and write a run folder")
    sim.add_argument("scenario", help="scenario .toml file, or a shipped name such as paper/fig2")
    sim.add_argument("--out", required=True, help="output folder (created if missing)")
    sim.add_argument(
        "--set",
        action="append",
        metavar="KEY=VALUE",
        help="override a scenario key, e.g. --set plant.m=1.2 (repeatable; VALUE is TOML)",
    )
    sim.add_argument(
        "--format",
        choices=("csv", "parquet", "mat"),
        default=None,
        help="trajectory file: trajectory.csv, .parquet or .mat (default: csv; parquet for "
        "runs of more than 100,000 samples, which stream)",
    )
    sim.add_argument("--plot", action="store_true", help="also draw the PNG figures")
    sim.add_argument(
        "--no-view", action="store_true", help="do not write view.html (the 3-D browser view)"
    )
    add_plotly_option(sim)
    sim.add_argument("-q", "--quiet", action="store_true", help="print nothing on success")
    sim.set_defaults(func=cmd_simulate)

    plot = sub.add_parser(
        "plot",
        help="draw states, swing angles and inputs of run folders (several: overlaid)",
        description="Draw states.png, swing.png and inputs.png of one run, or of several "
        "runs overlaid (one colour each), as view and animate do.",
    )
    plot.add_argument(
        "run_dirs",
        nargs="+",
        metavar="DIR",
        help="run folders written by `jibsway simulate` (or a folder of run folders, "
        "e.g. reproduce's runs/fig2)",
    )
    plot.add_argument(
        "--out", help="where to put the PNGs (default: the run folder; needed for several)"
    )
    plot.add_argument("-q", "--quiet", action="store_true")
    plot.set_defaults(func=cmd_plot)

    rep = sub.add_parser("reproduce", help="regenerate the paper's Section 5 and a claim report")
    rep.add_argument("--out", required=True, help="output folder")
    rep.add_argument(
        "--duration",
        type=float,
        default=None,
        help="shorten every run (for quick checks; the report then says so)",
    )
    add_plotly_option(rep)
    rep.add_argument("-q", "--quiet", action="store_true")
    rep.set_defaults(func=cmd_reproduce)

    rob = sub.add_parser("robustness", help="the controllers under every effect, a table")
    rob.add_argument("--out", required=True, help="output folder")
    rob.add_argument("--duration", type=float, default=None, help="shorten every run")
    rob.add_argument("-q", "--quiet", action="store_true")
    rob.set_defaults(func=cmd_robustness)

    dflt = sub.add_parser("defaults", help="print the resolved default scenario (every key)")
    dflt.set_defaults(func=cmd_defaults)

    prov = sub.add_parser(
        "provenance",
        help="say how an output folder's versions, OS, CPU and source differ from here",
        description="Compare the provenance an output folder records (jibsway, Python, numpy, "
        "scipy, numba, llvmlite and LLVM versions, BLAS, OS, CPU model and SIMD extensions, "
        "and the hash of jibsway's source) with the running installation: one line per "
        "difference. Exit status: 0 when they agree, 1 when something differs, 2 for bad "
        "input (a missing folder, one that is not a jibsway output, a malformed record).",
    )
    prov.add_argument(
        "folder",
        metavar="FOLDER",
        help="an output folder of a jibsway command (or a folder or file inside one)",
    )
    prov.add_argument("-q", "--quiet", action="store_true", help="print only the differences")
    prov.set_defaults(func=cmd_provenance)
    for module in _COMMAND_MODULES:
        importlib.import_module(module).register(sub)
    _describe_subcommands(sub)
    return parser


_COLLECTOR_HELD = False
"""Whether this process's cyclic garbage collector waits for the command to load its modules
(:func:`_hold_collector`)."""


def _hold_collector() -> None:
    """Collect no cyclic garbage until :func:`_resume_collector` (the process's entry only).

    A command's start imports numba, numpy, the scenario and the kernels' modules: some
    150,000 objects that live until the process ends, which the collector would scan again
    and again as they pile up, and once more at exit.  Measured on a warm
    ``jibsway simulate paper/fig2`` (CPU time, 2-core AMD EPYC, 2026-12-24): of 2.0 s,
    0.4 s in collections while importing and 0.4 s in the collection at exit.  A compile
    is another matter (its garbage cycles are many): the collector resumes as one begins.
    """
    global _COLLECTOR_HELD
    if gc.isenabled():
        gc.disable()
        _COLLECTOR_HELD = True


def _resume_collector() -> None:
    """The command has what it needs loaded: keep every object made so far out of the
    collector's scans (``gc.freeze``: they stay until the process ends) and collect what
    comes after as usual.  Nothing when the collector was not held (``main`` called
    with arguments: a test, or a program that goes on)."""
    global _COLLECTOR_HELD
    if _COLLECTOR_HELD:
        _COLLECTOR_HELD = False
        gc.freeze()
        gc.enable()


def _leave_to_exit() -> None:
    """The process ends next: freeze what it holds, so that the interpreter's collection at
    exit scans none of it (0.4 s of a warm ``simulate``, above).  Every file the command
    wrote is closed by then; what is frozen is only not collected, its memory goes with the
    process."""
    _resume_collector()
    gc.freeze()


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread so that every ``finally`` cleans up."""


def _on_sigterm(signum: int, frame: object) -> None:
    raise Terminated


def _one_line_warnings(
    message: Warning | str,
    category: type[Warning],
    filename: str,
    lineno: int,
    file: TextIO | None = None,
    line: str | None = None,
) -> None:
    """jibsway's own warnings (an unusable compile cache) as one line on stderr."""
    if issubclass(category, JibswayWarning):
        sys.stderr.write(f"jibsway: warning: {message}\n")
    else:
        _SHOW_WARNING(message, category, filename, lineno, file, line)


_SHOW_WARNING = warnings.showwarning


FAST_EXIT_COMMANDS = ("simulate",)
"""Subcommands whose process, the console script's, ends at once when the command returns
(:func:`_exit_now`): every file they write is closed by then, they start no other process
and leave nothing to the interpreter's exit."""


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``jibsway`` command.

    Without ``argv`` (the console script) it is the process's entry, and the process ends
    when it returns: the cyclic garbage collector then waits while the command loads its
    modules, and what the process holds is frozen before the exit (:func:`_hold_collector`);
    a command of :data:`FAST_EXIT_COMMANDS` ends the process itself.  With ``argv`` (tests,
    programs) the collector is left as it is, and ``main`` returns.
    """
    entry = argv is None
    ran: list[str] = []  # the subcommand, once the arguments are parsed
    status = _main(argv, ran)
    if entry and ran and ran[0] in FAST_EXIT_COMMANDS:
        _exit_now(status)
    return status


def _exit_now(status: int) -> None:
    """End the process with ``status`` once stdout and stderr are flushed, without the
    interpreter's exit: it tears down every module and object of numpy, numba and the
    kernels (0.07 s of CPU of a warm ``simulate``, 2-core AMD EPYC, 2026-12-25) for a
    process that goes anyway.  A flush that fails (the reader went away) leaves the exit
    to the interpreter, which reports it as it always did."""
    try:
        sys.stdout.flush()
        sys.stderr.flush()
    except (OSError, ValueError):
        return
    os._exit(status)


def _main(argv: Sequence[str] | None, ran: list[str]) -> int:
    """:func:`main`'s work: parse, run the subcommand (named into ``ran``), return its
    exit status, and say in one line on stderr why it failed."""
    entry = argv is None
    if entry:
        _hold_collector()
    shown = warnings.showwarning
    warnings.showwarning = _one_line_warnings  # before the kernels are imported
    previous = None
    with contextlib.suppress(ValueError):  # only the main thread may set a handler
        previous = signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        parser = make_parser()  # the subcommands' modules may import kernels
        args = parser.parse_args(argv)
        from .output import check_file_out, check_out_value, set_command

        set_command(args.command)
        ran.append(args.command)
        out = getattr(args, "out", None)
        check_out_value(out)  # "" is the current folder to Path: never what was meant
        if args.command in FILE_OUT_COMMANDS and out:
            check_file_out(Path(out), args.command)
        from .compiling import watching

        if args.func is not cmd_simulate:  # simulate resumes it once its kernels are loaded
            _resume_collector()
        # a compile makes garbage cycles by the million (a cold simulate held 0.5 GB more
        # without collections): the collector runs again once one begins
        quiet = getattr(args, "quiet", False)
        with watching(args.command, show=not quiet, on_compile=_resume_collector):
            return int(args.func(args))
    except InputError as err:
        sys.stderr.write(f"jibsway: error: {err.line()}\n")
        return EXIT_BAD_INPUT
    except BrokenPipeError:  # the reader went away (`jibsway scenarios | head`): no error
        with contextlib.suppress(OSError):  # and none from the flush at exit either
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_BROKEN_PIPE
    except OSError as err:  # the file system refused: say so in one line
        where = f"{err.filename}: " if err.filename else ""
        sys.stderr.write(f"jibsway: error: {where}{err.strerror or err}\n")
        return EXIT_BAD_INPUT
    except MemoryError:
        sys.stderr.write(
            "jibsway: error: out of memory; shorten the run, make dt larger, or set "
            "JIBSWAY_MEMORY_LIMIT lower than the memory this process may use\n"
        )
        return EXIT_BAD_INPUT
    except Terminated:
        sys.stderr.write("jibsway: terminated\n")
        return 143
    except KeyboardInterrupt:
        sys.stderr.write("jibsway: interrupted\n")
        return 130
    finally:
        warnings.showwarning = shown
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
        if entry:
            _leave_to_exit()


if __name__ == "__main__":
    raise SystemExit(main())
