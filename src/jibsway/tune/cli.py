"""``jibsway tune SPEC --out DIR``: the command line of tuning."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..campaign.options import add_spec_options, command_line
from ..errors import InputError, install_hint

if TYPE_CHECKING:
    from ..output import OutputFolder
    from .spec import TuneSpec


def register(sub: Any) -> None:
    """Add the ``tune`` subcommand to the ``jibsway`` parser."""
    p = sub.add_parser(
        "tune",
        help="tune a controller's gains over Monte Carlo draws (optuna; resumable)",
        description="Run the optuna study of SPEC in DIR/study.db until it has `trials` "
        "complete trials, then write tuned.toml, tune.json, summary.md and history.png. "
        "Running the same command again resumes; raising `trials` adds trials.",
    )
    p.add_argument("spec", help="tune spec .toml file")
    p.add_argument("--out", required=True, help="output folder (study.db, summary.md, ...)")
    add_spec_options(p, samples=False)  # its samples are training draws beside validation
    p.add_argument("--workers", type=int, default=None, help="local threads (default: all cores)")
    p.add_argument("--scheduler", default=None, help="address of a Dask distributed scheduler")
    p.add_argument("--fresh", action="store_true", help="delete DIR/study.db and start over")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress, no summary line")
    p.set_defaults(func=cmd_tune)


def _optuna_or_refuse() -> None:
    try:
        import optuna  # noqa: F401
    except ImportError:
        raise InputError("tune", "needs optuna: " + install_hint("tune"), "command line") from None


def cmd_tune(args: argparse.Namespace) -> int:
    """Run (or resume) the study, then write the folder."""
    from ..output import check_out_dir, output_folder
    from .spec import load_spec
    from .study import DB_FILE, TUNE_FILES, check_sampler

    if args.workers is not None and args.workers < 1:
        raise InputError("--workers", f"must be >= 1, got {args.workers}", "command line")
    if not args.out.strip():  # Path("") would be the working folder
        raise InputError("--out", "must name a folder", "command line")
    out = Path(args.out)
    names = (*TUNE_FILES, DB_FILE)
    check_out_dir(out, names)
    spec = load_spec(args.spec, command_line(args))
    _optuna_or_refuse()
    check_sampler(spec)
    with output_folder(out, "tune", names) as folder:  # held until the output is written
        return _tune_into(folder, spec, args)


def _tune_into(folder: OutputFolder, spec: TuneSpec, args: argparse.Namespace) -> int:
    """The work of :func:`cmd_tune`, with ``folder`` held."""
    import copy
    import tempfile
    from dataclasses import replace

    from .. import __version__
    from ..output import json_text
    from ..scenario import build, dumps
    from .figures import plot_history
    from .report import summary_md, tune_json
    from .study import DB_FILE, close_study, run_tune

    out = folder.out
    started = time.perf_counter()

    def progress(done: int, total: int, value: float, best: float) -> None:
        if not args.quiet:
            sys.stderr.write(
                f"tune: trial {done}/{total}: {value:.6g} (best {best:.6g}) "
                f"[{time.perf_counter() - started:.1f} s]\n"
            )

    try:
        outcome = run_tune(
            spec,
            out,
            workers=args.workers,
            scheduler=args.scheduler,
            fresh=args.fresh,
            progress=progress,
        )
    except KeyboardInterrupt:
        sys.stderr.write(
            f"\njibsway: tune interrupted; finished trials are in {out}/{DB_FILE}. Run the "
            "same command again to continue.\n"
        )
        return 130
    sweep = spec.sweep
    best = replace(spec.controller, options=spec.options(outcome.best_params))
    doc = best.apply(copy.deepcopy(sweep.base), str(spec.path))
    scenario = build(doc, str(sweep.scenario_path), sweep.scenario_path.parent)
    header = (
        f"Tuned by jibsway {__version__} from {spec.path} (trial {outcome.best_number})\n"
        "The base scenario with the tuned gains; `jibsway simulate` runs it."
    )
    files: dict[str, str | bytes] = {
        "tuned.toml": dumps(scenario.resolved, header=header),
        "tune.json": json_text({"jibsway_version": __version__, **tune_json(spec, outcome)}),
        "summary.md": summary_md(spec, outcome),
    }
    with tempfile.TemporaryDirectory() as tmp:
        path = plot_history(spec, outcome, Path(tmp))
        files[path.name] = path.read_bytes()
    close_study(outcome.study)  # the reports read it again: its log goes now
    folder.write(files)
    if not args.quiet:
        again = f", {outcome.resumed} were already done" if outcome.resumed else ""
        print(
            f"wrote {out}/tuned.toml, tune.json, summary.md, history.png ({outcome.ran} trials "
            f"run{again}) in {outcome.wall:.1f} s"
        )
    return 0
