"""``jibsway sweep SPEC --out DIR``: the command line of sweeps."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from ..campaign.options import add_spec_options, command_line
from ..errors import InputError
from ..view.cli import add_plotly_option


def register(sub: Any) -> None:
    """Add the ``sweep`` subcommand to the ``jibsway`` parser."""
    p = sub.add_parser(
        "sweep",
        help="run a Monte Carlo / grid campaign from a sweep spec (resumable)",
        description="Run every run of SPEC (locally, or on a Dask cluster) into DIR. "
        "Running the same command again after an interruption completes only the missing runs.",
    )
    p.add_argument("spec", help="sweep spec .toml file")
    p.add_argument("--out", required=True, help="output folder (runs.parquet, summary.md, ...)")
    add_spec_options(p)
    p.add_argument("--workers", type=int, default=None, help="local threads (default: all cores)")
    p.add_argument("--scheduler", default=None, help="address of a Dask distributed scheduler")
    p.add_argument("--fresh", action="store_true", help="forget earlier results in DIR")
    p.add_argument(
        "--no-view", action="store_true", help="do not keep the worst runs with their 3-D view"
    )
    add_plotly_option(p)
    p.add_argument("-q", "--quiet", action="store_true", help="no progress, no summary line")
    p.set_defaults(func=cmd_sweep)


def ProgressLine(stream: Any = None) -> Any:
    """Progress of the runs: a tqdm bar on a terminal, a line every 5 s otherwise."""
    from ..progress import runs_progress

    return runs_progress("sweep", stream)


MAX_WORKERS = 256


def cmd_sweep(args: argparse.Namespace) -> int:
    """Run the sweep, then write the summary, figures and the completion marker."""
    import tempfile

    from ..campaign.report import summary_md
    from ..campaign.runner import PARTS, RUNS_FILE, SWEEP_FILES, parquet_bytes, run_sweep
    from ..campaign.spec import load_spec
    from ..output import output_folder
    from .figures import plot_sweep

    if args.workers is not None and not 1 <= args.workers <= MAX_WORKERS:
        raise InputError(
            "--workers", f"must be in [1, {MAX_WORKERS}], got {args.workers}", "command line"
        )
    spec = load_spec(args.spec, command_line=command_line(args))
    out = Path(args.out)
    if not args.no_view:
        _check_kept_memory(spec)
    progress = None if args.quiet else ProgressLine()
    with output_folder(out, "sweep", SWEEP_FILES, (PARTS, "figures", "kept")) as folder:
        try:
            outcome = run_sweep(spec, out, args.workers, args.scheduler, args.fresh, progress)
        except KeyboardInterrupt as stop:
            sys.stderr.write(
                f"\njibsway: sweep interrupted; finished chunks are in {out}/parts and "
                f"{out}/{RUNS_FILE}. Run the same command again to complete it.\n"
            )
            return 143 if type(stop).__name__ == "Terminated" else 130  # SIGTERM, Ctrl-C
        for note in outcome.notes:
            sys.stderr.write(f"jibsway: warning: {note}\n")
        if not outcome.complete:  # every chunk returned, so this would be a bug: keep data
            sys.stderr.write(
                f"jibsway: sweep incomplete: {len(outcome.table)} of {outcome.total} runs "
                f"in {out}/{RUNS_FILE}; run the same command again\n"
            )
            return 1
        files: dict[str, str | bytes] = {
            RUNS_FILE: parquet_bytes(outcome.table),
            "summary.md": summary_md(spec, outcome.table),
        }
        with tempfile.TemporaryDirectory() as tmp:
            for path in plot_sweep(spec, outcome.table, Path(tmp)):
                files[f"figures/{path.name}"] = path.read_bytes()
        if not args.no_view:
            files.update(kept_runs(spec, outcome.table, args.plotly))
        folder.write(files)
    if not args.quiet:
        again = f" ({outcome.resumed} were already done)" if outcome.resumed else ""
        print(
            f"wrote {out}/runs.parquet ({len(outcome.table)} runs{again}), summary.md, "
            f"figures/ in {outcome.wall:.1f} s"
        )
    return 0


def _check_kept_memory(spec: Any) -> None:
    """Refuse, before the sweep, kept runs (full trajectories) that would not fit."""
    from ..campaign.spec import RunSpec
    from ..engine.memory import check_run
    from ..scenario import build

    central = spec.vary.central()
    for ctrl in spec.controllers:
        run = RunSpec(0, 0, 0, ctrl.name, 0, central)
        sc = build(spec.document(run), str(spec.scenario_path), spec.scenario_path.parent)
        check_run(sc.system, sc.options, files=True, source=str(spec.scenario_path))


def kept_runs(spec: Any, table: Any, plotly: str = "shared") -> dict[str, str | bytes]:
    """Run folders of the run with the largest swing per controller, and their 3-D view.

    A sweep keeps no trajectories; these few are simulated again from their rows (the same
    numbers, bit for bit), so ``kept/view.html`` shows what the worst case looks like;
    ``plotly``: where it gets plotly.js (:data:`jibsway.view.html.PLOTLY_MODES`).
    """
    import math

    from .. import __version__
    from ..analysis.metrics import basic_metrics
    from ..campaign.report import derived
    from ..engine import simulate
    from ..output import run_files
    from ..scenario import build, dumps
    from ..view import ViewRun
    from ..view.html import view_pages

    d = derived(table)
    wanted: dict[int, str] = {}
    for ctrl in spec.controllers:
        rows = d[(d["controller"] == ctrl.name) & d["largest_swing_deg"].map(math.isfinite)]
        if not rows.empty:
            wanted[int(rows.loc[rows["largest_swing_deg"].idxmax(), "run_id"])] = ctrl.name
    files: dict[str, str | bytes] = {}
    views = []
    for run in spec.runs():
        if run.run_id not in wanted:
            continue
        sc = build(spec.document(run), str(spec.scenario_path), spec.scenario_path.parent)
        result = simulate(sc.system, sc.options)
        name = f"{run.controller}-run{run.run_id}"
        header = f"Resolved by jibsway {__version__} (sweep {spec.path.name}, run {run.run_id})"
        metrics = basic_metrics(result, sc.system.reference)
        for fname, content in run_files(
            result, dumps(sc.resolved, header=header), sc.controller.describe(), metrics
        ).items():
            files[f"kept/{name}/{fname}"] = content
        views.append(ViewRun.from_result(f"{name} (largest swing)", result, sc.resolved))
        if len(views) == len(wanted):
            break
    if views:
        title = f"jibsway sweep {spec.path.name}: worst runs"
        files.update(view_pages({"kept/view.html": (views, title)}, plotly))
    return files
