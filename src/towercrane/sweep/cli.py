"""``towercrane sweep SPEC --out DIR``: the command line of sweeps."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

from ..errors import InputError


def register(sub: Any) -> None:
    """Add the ``sweep`` subcommand to the ``towercrane`` parser."""
    p = sub.add_parser(
        "sweep",
        help="run a Monte Carlo / grid campaign from a sweep spec (resumable)",
        description="Run every run of SPEC (locally, or on a Dask cluster) into DIR. "
        "Running the same command again after an interruption completes only the missing runs.",
    )
    p.add_argument("spec", help="sweep spec .toml file")
    p.add_argument("--out", required=True, help="output folder (runs.parquet, summary.md, ...)")
    p.add_argument("--workers", type=int, default=None, help="local threads (default: all cores)")
    p.add_argument("--scheduler", default=None, help="address of a Dask distributed scheduler")
    p.add_argument("--fresh", action="store_true", help="forget earlier results in DIR")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress, no summary line")
    p.set_defaults(func=cmd_sweep)


class ProgressLine:
    """Progress with rate and ETA: a redrawn bar on a terminal, a line every 5 s otherwise."""

    def __init__(self, stream: Any = None) -> None:
        self.stream = stream or sys.stderr
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.started = time.perf_counter()
        self.first: int | None = None
        self.last_print = 0.0

    def __call__(self, done: int, total: int) -> None:
        now = time.perf_counter()
        if self.first is None:
            self.first = done
        if done < total and now - self.last_print < (0.2 if self.tty else 5.0):
            return
        self.last_print = now
        elapsed = now - self.started
        new = done - self.first
        rate = new / elapsed if elapsed > 0 and new > 0 else 0.0
        eta = (total - done) / rate if rate > 0 else float("nan")
        eta_text = f"{eta:.0f} s" if eta == eta else "?"
        text = f"sweep: {done}/{total} runs, {rate:.1f} runs/s, ETA {eta_text}"
        if self.tty:
            width = 28
            filled = int(width * done / total) if total else width
            bar = "#" * filled + "-" * (width - filled)
            end = "\n" if done >= total else ""
            self.stream.write(f"\r[{bar}] {text}   {end}")
        else:
            self.stream.write(text + "\n")
        self.stream.flush()


def cmd_sweep(args: argparse.Namespace) -> int:
    """Run the sweep, then write the summary, figures and the completion marker."""
    import tempfile

    from ..output import write_files
    from .figures import plot_sweep
    from .report import summary_md
    from .runner import RUNS_FILE, _parquet_bytes, run_sweep
    from .spec import load_spec

    if args.workers is not None and args.workers < 1:
        raise InputError("--workers", f"must be >= 1, got {args.workers}", "command line")
    spec = load_spec(args.spec)
    out = Path(args.out)
    progress = None if args.quiet else ProgressLine()
    try:
        outcome = run_sweep(spec, out, args.workers, args.scheduler, args.fresh, progress)
    except KeyboardInterrupt:
        sys.stderr.write(
            f"\ntowercrane: sweep interrupted; finished chunks are in {out}/parts and "
            f"{out}/{RUNS_FILE}. Run the same command again to complete it.\n"
        )
        return 130
    files: dict[str, str | bytes] = {
        RUNS_FILE: _parquet_bytes(outcome.table),
        "summary.md": summary_md(spec, outcome.table),
    }
    with tempfile.TemporaryDirectory() as tmp:
        for path in plot_sweep(spec, outcome.table, Path(tmp)):
            files[f"figures/{path.name}"] = path.read_bytes()
    write_files(out, files)
    if not args.quiet:
        again = f" ({outcome.resumed} were already done)" if outcome.resumed else ""
        print(
            f"wrote {out}/runs.parquet ({len(outcome.table)} runs{again}), summary.md, "
            f"figures/ in {outcome.wall:.1f} s"
        )
    return 0
