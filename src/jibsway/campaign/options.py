"""The command-line options every campaign spec takes (sweep, league, tune)."""

from __future__ import annotations

import argparse
from typing import Any


def add_spec_options(p: argparse.ArgumentParser, samples: bool = True) -> None:
    """``--scenario``, ``--set`` (and ``--samples``) over a spec (sweep, league, tune)."""
    p.add_argument(
        "--scenario",
        metavar="FILE",
        help="base scenario instead of the spec's `scenario` (which is relative to the spec)",
    )
    p.add_argument(
        "--set",
        action="append",
        metavar="KEY=VALUE",
        help="add a scenario key to the spec's [set], e.g. --set plant.m=1.2 (repeatable)",
    )
    if samples:
        p.add_argument(
            "--samples", type=int, help="random draws (per grid point) instead of the spec's"
        )


def command_line(args: argparse.Namespace) -> Any:
    """The :class:`~jibsway.campaign.spec.CommandLine` of ``args``."""
    from .spec import CommandLine

    return CommandLine(args.scenario, tuple(args.set or ()), getattr(args, "samples", None))
