"""``jibsway identify SPEC --out DIR`` and ``jibsway record SCENARIO --out FILE``."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

from ..errors import InputError

IDENTIFY_FILES = ("identify.json", "identified.toml")


def register(sub: Any) -> None:
    """Add the ``identify`` and ``record`` subcommands to the ``jibsway`` parser."""
    p = sub.add_parser(
        "identify",
        help="fit plant parameters to recorded runs or to metric targets (least squares)",
        description="Fit the [fit] keys of SPEC to its [data] records or [[targets]]; write "
        "DIR/identify.json (values, standard errors, correlation, unidentifiable directions), "
        "DIR/identified.toml (the base scenario with the fitted values) and a figure.",
    )
    p.add_argument("spec", help="identify spec .toml file")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument(
        "--scenario",
        metavar="FILE",
        help="base scenario instead of the spec's `scenario` (which is relative to the spec)",
    )
    p.add_argument("--workers", type=int, default=None, help="threads (default: all cores)")
    p.add_argument("-q", "--quiet", action="store_true", help="print nothing on success")
    p.set_defaults(func=cmd_identify)

    r = sub.add_parser(
        "record",
        help="simulate a scenario and write a noisy record (the input of identify)",
        description="Simulate SCENARIO and write FILE.csv: t, the applied commands T, Fx, Fl "
        "and the chosen states (SI, rad) every EVERY seconds, with seeded white noise.",
    )
    r.add_argument("scenario", help="scenario .toml file")
    r.add_argument("--out", required=True, help="the record .csv to write")
    r.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a scenario key")
    r.add_argument("--duration", type=float, default=None, help="seconds (default: the scenario's)")
    r.add_argument("--every", type=float, default=0.01, help="sample period [s] (default 0.01)")
    r.add_argument(
        "--noise", type=float, default=2e-4, help="noise standard deviation (SI, rad; 2e-4)"
    )
    r.add_argument(
        "--signals",
        default="alpha,x,l,theta1,theta2",
        help="comma-separated state columns (default: the positions and angles)",
    )
    r.add_argument("--seed", type=int, default=0, help="seed of the noise (default 0)")
    r.add_argument("-q", "--quiet", action="store_true")
    r.set_defaults(func=cmd_record)


def cmd_identify(args: argparse.Namespace) -> int:
    """Fit, then write the folder."""
    import tempfile

    from .. import __version__
    from ..output import check_name, check_out_dir, csv_text, json_text, output_folder
    from ..scenario import build, dumps
    from .figures import plot_fit
    from .fit import fit
    from .spec import load_spec

    if args.workers is not None and args.workers < 1:
        raise InputError("--workers", f"must be >= 1, got {args.workers}", "command line")
    out = Path(args.out)
    check_out_dir(out, IDENTIFY_FILES)
    spec = load_spec(args.spec, args.scenario)
    names = (
        *IDENTIFY_FILES,
        *(f"simulated_{rec.path.stem}.csv" for rec in spec.records),
        *(
            (f"fit_{rec.path.stem}.png" for rec in spec.records)
            if spec.kind == "data"
            else ("fit_targets.png",)
        ),
    )
    for name in names:  # a record's name makes file names: refused now, not after the fit
        check_name(name, "data.files", str(spec.path))
    # held from before the fit to the last file: no other command can take the folder
    # meanwhile, and a folder that cannot be ours is refused before any run
    with output_folder(out, "identify", names) as folder:
        result = fit(spec, args.workers)
        doc = result.document()
        scenario = build(doc, str(spec.scenario_path), spec.scenario_path.parent)
        header = (
            f"Identified by jibsway {__version__} from {spec.path} (base {spec.scenario_path})\n"
            "The base scenario with the fitted values; `jibsway simulate` runs it."
        )
        files: dict[str, str | bytes] = {
            "identify.json": json_text({"jibsway_version": __version__, **result.to_json()}),
            "identified.toml": dumps(scenario.resolved, header=header),
        }
        for curves in result.curves:
            import numpy as np

            rec = curves.record
            table = np.column_stack([rec.t, curves.fitted])
            files[f"simulated_{rec.path.stem}.csv"] = csv_text(["t", *rec.signals], table)
        with tempfile.TemporaryDirectory() as tmp:
            for path in plot_fit(result, Path(tmp)):
                files[path.name] = path.read_bytes()
        folder.write(files)
    if not args.quiet:
        sys.stdout.write(summary_text(result))
        print(f"wrote {out}/identify.json, identified.toml and {len(files) - 2} more file(s)")
    return 0


def summary_text(result: Any) -> str:
    """A few lines: each value with its standard error, and what the data cannot identify."""
    lines = [
        f"identify: {result.status}, cost {result.cost:.6g} over {result.n_residuals} residuals, "
        f"{result.runs} runs in {result.wall:.1f} s (CPU {result.cpu:.1f} s)"
    ]
    check = result.fit
    if check.adequate is not None:
        verdict = "adequate" if check.adequate else "NOT ADEQUATE"
        lines.append(
            f"  fit {verdict}: chi2_reduced {check.chi2_reduced:.4g}, p = {check.p_value:.3g}"
            + ("" if check.adequate else f"; misfit: {', '.join(check.misfits)}")
        )
    for e in result.estimates:
        se = "inf" if math.isinf(e.stderr) else f"{e.stderr:.3g}"
        flags = []
        if not e.reliable:
            flags.append("standard error of an inadequate fit")
        if e.at_bound:
            flags.append("at a bound")
        if not e.identifiable:
            flags.append("NOT IDENTIFIABLE")
        extra = f"  [{', '.join(flags)}]" if flags else ""
        lines.append(f"  {e.key} = {e.value:.6g} +- {se} (start {e.start:g}){extra}")
    for d in result.unidentifiable:
        lines.append(
            f"  unidentifiable: {d.text} (standard error {d.relative_stderr:.3g} of the values)"
        )
    if check.adequate is False:
        lines.append(
            "  the standard errors are those of a model that does not explain the data"
            + (f"; fit some of {', '.join(check.fixed)}" if check.fixed else "")
        )
    return "\n".join(lines) + "\n"


def cmd_record(args: argparse.Namespace) -> int:
    """Write a synthetic record."""
    import os

    from ..output import csv_text, open_inside
    from ..scenario import load
    from .record import synthetic_record

    out = Path(args.out)
    if out.is_dir():
        raise InputError("--out", f"{out} is a folder; give a .csv file name", "command line")
    if not out.parent.exists() or not out.parent.is_dir():
        raise InputError("--out", f"the folder {out.parent} does not exist", "command line")
    scenario = load(args.scenario, args.set or [])
    signals = tuple(s.strip() for s in args.signals.split(",") if s.strip())
    columns, table, result = synthetic_record(
        scenario,
        duration=args.duration,
        every=args.every,
        noise=args.noise,
        signals=signals,
        seed=args.seed,
    )
    tmp = out.with_name(f".tmp-{os.getpid()}-{out.name}")
    tmp.unlink(missing_ok=True)  # a name of this process's own: a planted link goes first
    try:  # the whole file or none: a failed or interrupted write leaves no part behind
        # never through a link: one planted at the temporary name would write elsewhere
        fd = open_inside(out.parent, tmp.name, exclusive=True)
        with os.fdopen(fd, "w", encoding="utf-8", newline="") as f:
            f.write(csv_text(columns, table))
        os.replace(tmp, out)
    finally:
        tmp.unlink(missing_ok=True)
    if not result.ok:
        sys.stderr.write(f"jibsway: run {result.status.value}: {result.message}\n")
    if not args.quiet:
        print(f"wrote {out} ({table.shape[0]} rows, {', '.join(columns)})")
    return 0
