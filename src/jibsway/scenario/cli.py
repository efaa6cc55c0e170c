"""``jibsway scenarios``: the scenarios and specs shipped with the package, by name."""

from __future__ import annotations

import argparse
from typing import Any


def register(sub: Any) -> None:
    """Add the ``scenarios`` subcommand to the ``jibsway`` parser."""
    p = sub.add_parser(
        "scenarios",
        help="list the shipped scenarios and specs (names such as paper/fig2)",
        description="List the scenario files and specs shipped in the package. Each NAME "
        "can be given wherever a file is taken (jibsway simulate paper/fig2 --out D) from "
        "any folder; a file of that name in the current folder wins.",
    )
    p.add_argument("--paths", action="store_true", help="also print each file's path")
    p.set_defaults(func=cmd_scenarios)


def cmd_scenarios(args: argparse.Namespace) -> int:
    """Print one line per shipped file: name, the command it is for, its first sentence."""
    from .shipped import listing

    items = listing()
    width = max(len(s.name) for s in items)
    cmd_width = max(len(s.command) for s in items)
    for s in items:
        print(f"{s.name:<{width}}  {s.command:<{cmd_width}}  {s.description}")
        if args.paths:
            print(f"{'':<{width}}  {'':<{cmd_width}}  {s.path}")
    return 0
