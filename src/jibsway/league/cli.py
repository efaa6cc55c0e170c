"""``jibsway league SPEC --out DIR``: a sweep on shared draws, then paired statistics."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from ..campaign.options import add_spec_options, command_line
from ..errors import InputError

LEAGUE_FILES = (
    "league.csv",
    "pairs.csv",
    "reached.csv",
    "mcnemar.csv",
    "league.md",
    "league.json",
    "figures/league.png",
    "figures/pairs.png",
)


def register(sub: Any) -> None:
    """Add the ``league`` subcommand to the ``jibsway`` parser."""
    p = sub.add_parser(
        "league",
        help="compare controllers on shared random draws: medians, paired tests, a ranking",
        description="Run every controller of SPEC on the same draws (a resumable sweep, "
        "locally or on a Dask cluster) into DIR, then write league.csv, pairs.csv, "
        "league.md and figures. Running the same command again after an interruption "
        "completes only the missing runs.",
    )
    p.add_argument("spec", help="league spec .toml file (a sweep spec plus league keys)")
    p.add_argument("--out", required=True, help="output folder")
    add_spec_options(p)
    p.add_argument("--workers", type=int, default=None, help="local threads (default: all cores)")
    p.add_argument("--scheduler", default=None, help="address of a Dask distributed scheduler")
    p.add_argument("--fresh", action="store_true", help="forget earlier runs in DIR")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress, no summary line")
    p.set_defaults(func=cmd_league)


def ProgressLine(stream: Any = None) -> Any:
    """Progress of the league's runs, labelled ``league``: a tqdm bar on a terminal, a line
    every 5 s otherwise."""
    from ..progress import runs_progress

    return runs_progress("league", stream)


class _ClearStale:
    """Progress that first removes the league's own files (those the marker lists) and the
    completion marker.

    The sweep calls its progress once it has accepted the folder (its spec, digest and
    parts), before any run: only then may the statistics of an earlier league go, so that
    a league interrupted while it runs or recomputes never leaves statistics that its
    runs do not back.  ``runs.parquet`` and the parts stay.
    """

    def __init__(self, out: Path, inner: Any) -> None:
        self.out = out
        self.inner = inner
        self.cleared = False

    def __call__(self, done: int, total: int) -> None:
        if not self.cleared:
            from ..output import COMPLETE_MARKER, listed_files

            listed = set(listed_files(self.out))  # only what an earlier league wrote goes
            for name in (*(n for n in LEAGUE_FILES if n in listed), COMPLETE_MARKER):
                (self.out / name).unlink(missing_ok=True)
            self.cleared = True
        if self.inner is not None:
            self.inner(done, total)


def cmd_league(args: argparse.Namespace) -> int:
    """Run the league's sweep, compute its statistics, write its files."""
    import json
    import tempfile

    from ..campaign.report import summary_md
    from ..campaign.runner import PARTS, RUNS_FILE, SWEEP_FILES, parquet_bytes, run_sweep
    from ..output import check_out_dir, json_text, output_folder
    from .compute import UnpairedError, compute_league, csv_bytes
    from .figures import plot_league
    from .report import league_json, league_md
    from .spec import load_league

    if args.workers is not None and args.workers < 1:
        raise InputError("--workers", f"must be >= 1, got {args.workers}", "command line")
    spec = load_league(args.spec, command_line(args))
    out = Path(args.out)
    check_out_dir(out, (*SWEEP_FILES, *LEAGUE_FILES))
    progress = _ClearStale(out, None if args.quiet else ProgressLine())
    # held for the whole command, as sweep does: the folder is the league's from the start,
    # so its write is not taken for another command's (the sweep's sweep.json is in it)
    with output_folder(out, "league", (*SWEEP_FILES, *LEAGUE_FILES), (PARTS, "figures")) as folder:
        try:
            outcome = run_sweep(spec.sweep, out, args.workers, args.scheduler, args.fresh, progress)
        except KeyboardInterrupt:
            sys.stderr.write(
                f"\njibsway: league interrupted; finished chunks are in {out}/parts and "
                f"{out}/{RUNS_FILE}. Run the same command again to complete it.\n"
            )
            return 130
        for note in outcome.notes:  # parts the resume set aside, as sweep says them
            sys.stderr.write(f"jibsway: warning: {note}\n")
        if not outcome.complete:
            sys.stderr.write(
                f"jibsway: league incomplete: {len(outcome.table)} of {outcome.total} runs in "
                f"{out}/{RUNS_FILE}; run the same command again\n"
            )
            return 1
        try:
            league = compute_league(spec, outcome.table, args.workers)
        except UnpairedError as err:
            sys.stderr.write(f"jibsway: league: the runs in {out} are not paired: {err}\n")
            return 1
        files: dict[str, str | bytes] = {
            RUNS_FILE: parquet_bytes(outcome.table),
            "summary.md": summary_md(spec.sweep, outcome.table),
            "league.csv": csv_bytes(league.table),
            "pairs.csv": csv_bytes(league.pairs),
            "reached.csv": csv_bytes(league.outcomes),
            "mcnemar.csv": csv_bytes(league.mcnemar),
            "league.md": league_md(league),
            "league.json": json_text(league_json(league)),
        }
        with tempfile.TemporaryDirectory() as tmp:
            for path in plot_league(league, Path(tmp)):
                files[f"figures/{path.name}"] = path.read_bytes()
        folder.write(files)
    if not args.quiet:
        again = f" ({outcome.resumed} were already done)" if outcome.resumed else ""
        best = json.dumps(str(league.ranking["controller"].iloc[0]))
        print(
            f"wrote {out}/league.md, league.csv, pairs.csv, reached.csv, mcnemar.csv, "
            f"runs.parquet ({len(outcome.table)} "
            f"runs{again}), figures/ in {outcome.wall:.1f} s; lowest mean cost: {best}"
        )
    return 0
