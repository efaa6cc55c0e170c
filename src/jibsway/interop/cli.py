"""Subcommand ``jibsway export-fmu``: the scenario's plant as an FMI 2.0 co-simulation FMU.

Only argparse is imported at module level, so ``jibsway --help`` stays fast.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any


def register(subparsers: Any) -> None:
    """Add the ``export-fmu`` parser to ``jibsway``'s subparsers."""
    p = subparsers.add_parser(
        "export-fmu",
        help="write the scenario's plant as an FMI 2.0 co-simulation FMU",
        description=(
            "Write the plant of a scenario (parameters, initial state, friction, "
            "disturbances, wind, drive saturation) as an FMI 2.0 co-simulation FMU with "
            "inputs T, Fx, Fl, outputs the ten states and parameters m, Mt, J0, g, dt and "
            "initial.alpha ... initial.theta2_dot (SI, with units declared), stepped by RK4 "
            "at the scenario's dt; each communication step must be a whole multiple of dt.  "
            "The controller is ignored: the FMU is the plant.  Sensor effects and rate "
            "limits cannot be represented and are refused.  The FMU needs Python and numpy "
            "to run; building it needs pythonfmu (pip install 'pythonfmu>=0.7', or "
            "pip install '.[fmu]' in a clone)."
        ),
    )
    p.add_argument("scenario", help="scenario .toml file")
    p.add_argument("--out", required=True, help="the FMU file to write (FILE.fmu)")
    p.add_argument(
        "--set",
        action="append",
        metavar="KEY=VALUE",
        help="override a scenario key, e.g. --set plant.m=1.2 (repeatable; VALUE is TOML)",
    )
    p.add_argument("-q", "--quiet", action="store_true", help="print nothing on success")
    p.set_defaults(func=cmd_export_fmu)


def cmd_export_fmu(args: argparse.Namespace) -> int:
    """Build the FMU of one scenario."""
    from ..scenario import load
    from .fmu import export_fmu

    scenario = load(args.scenario, args.set or [])
    warnings = export_fmu(scenario, args.out)
    for text in warnings:
        sys.stderr.write(f"jibsway: warning: {text}\n")
    if not args.quiet:
        saturated = scenario.system.actuator.enabled
        print(
            f"wrote {args.out} (FMI 2.0 co-simulation; inputs T, Fx, Fl; outputs the ten "
            f"states; RK4 at dt = {scenario.options.dt:g} s"
            f"{'; drive saturation included' if saturated else ''}; controller ignored)"
        )
    return 0
