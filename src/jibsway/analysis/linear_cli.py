"""Subcommand ``jibsway linearize``: A, B, eigenvalues and the LQR gain of a scenario.

Only argparse is imported at module level, so ``jibsway --help`` stays fast; the
handler imports the model.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

LINEAR_FILES = ("A.csv", "B.csv", "eigenvalues.csv", "K.csv", "linearization.json")


def register(subparsers: Any) -> None:
    """Add the ``linearize`` parser to ``jibsway``'s subparsers."""
    p = subparsers.add_parser(
        "linearize",
        help="linearize the plant at an operating point: A, B, eigenvalues, LQR gain",
        description=(
            "Linearize the scenario's crane at rest at an operating point (default: the "
            "scenario's target, hanging straight down) and write A.csv, B.csv, "
            "eigenvalues.csv, linearization.json and, with --q/--r, the LQR gain K.csv "
            "(u - u_op = -K (x - x_op))."
        ),
    )
    p.add_argument("scenario", help="scenario .toml file")
    p.add_argument("--out", required=True, help="output folder (created if missing)")
    p.add_argument(
        "--set",
        action="append",
        metavar="KEY=VALUE",
        help="override a scenario key, e.g. --set plant.m=1.2 (repeatable)",
    )
    p.add_argument(
        "--at",
        action="append",
        metavar="KEY=VALUE",
        help="operating point: alpha, theta1, theta2 [deg], x, l [m] (repeatable)",
    )
    p.add_argument("--q", metavar="LIST", help="LQR state weights: 10 comma-separated diagonals")
    p.add_argument("--r", metavar="LIST", help="LQR input weights: 3 comma-separated diagonals")
    p.add_argument(
        "--order",
        choices=("state", "paper"),
        default="state",
        help="state order: [q, qd] (default) or the paper's [e_a, de_a, e_x, de_x, ...]",
    )
    p.add_argument(
        "--model",
        choices=("plant", "nominal"),
        default="plant",
        help="the true plant parameters (default) or the controller's nominal ones",
    )
    p.add_argument("--friction", action="store_true", help="include the scenario's friction")
    p.add_argument("-q", "--quiet", action="store_true", help="print nothing on success")
    p.set_defaults(func=cmd_linearize)


def _numbers(option: str, text: str | None) -> list[float] | None:
    from ..errors import InputError

    if text is None:
        return None
    try:
        return [float(v) for v in text.replace(" ", "").split(",") if v != ""]
    except ValueError:
        raise InputError(
            option, f"must be comma-separated numbers, got {text!r}", "command line"
        ) from None


def _point(items: list[str] | None) -> dict[str, float]:
    from ..errors import InputError

    out: dict[str, float] = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        if not sep:
            raise InputError("--at", f"use --at KEY=VALUE, e.g. --at x=0.5, got {item!r}")
        try:
            out[key.strip()] = float(value)
        except ValueError:
            raise InputError(f"--at {key.strip()}", f"must be a number, got {value!r}") from None
    return out


def cmd_linearize(args: argparse.Namespace) -> int:
    """Write the linearization files of one scenario."""
    import math

    import numpy as np

    from .. import __version__
    from ..errors import InputError
    from ..output import check_out_dir, csv_text, json_text, output_folder
    from ..scenario import load
    from ..trajectory import csv_block
    from .linear import POINT_KEYS, linearize_scenario

    out = Path(args.out)
    check_out_dir(out, LINEAR_FILES)
    q = _numbers("--q", args.q)
    r = _numbers("--r", args.r)
    point = _point(args.at)
    scenario = load(args.scenario, args.set or [])
    try:
        with np.errstate(all="ignore"):  # said below, for the point, not as a warning
            lin = linearize_scenario(
                scenario, point, q, r, order=args.order, model=args.model, friction=args.friction
            )
            finite = all(bool(np.all(np.isfinite(m))) for m in (lin.A, lin.B, lin.eigenvalues))
    except InputError as err:
        key = {"Q": "--q", "R": "--r"}.get(err.key, err.key.replace("point.", "--at "))
        raise InputError(key, err.allowed, "command line") from None
    except (np.linalg.LinAlgError, ValueError, OverflowError, ZeroDivisionError) as exc:
        finite = False
        cause = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    else:
        cause = "the model's matrices are not finite there"
    if not finite:
        raise InputError(
            "--at",
            f"no linearization at this operating point ({cause}); give a point where the "
            "crane can be (finite angles, trolley and rope lengths of its size)",
            "command line",
        )

    def matrix(rows: tuple[str, ...], cols: tuple[str, ...], m: np.ndarray) -> str:
        # the numbers by the one CSV writer, each row after its name
        numbers = csv_block(np.asarray(m, dtype=np.float64)).decode("utf-8").splitlines()
        lines = [",".join(("", *cols))]
        lines += [f"{name},{row}" for name, row in zip(rows, numbers, strict=True)]
        return "\n".join(lines) + "\n"

    def eig_table(ev: np.ndarray) -> str:
        ev = ev[np.lexsort((ev.imag, ev.real))]
        return csv_text(["real", "imag"], np.column_stack([ev.real, ev.imag]))

    files: dict[str, str | bytes] = {
        "A.csv": matrix(lin.state_names, lin.state_names, lin.A),
        "B.csv": matrix(lin.state_names, lin.input_names, lin.B),
        "eigenvalues.csv": eig_table(lin.eigenvalues),
    }
    q_op = lin.x_op[:5] if args.order == "state" else lin.x_op[[0, 2, 4, 6, 8]]
    info: dict[str, object] = {
        "jibsway_version": __version__,
        "source": scenario.source,
        "operating_point": {
            k: math.degrees(v) if k in ("alpha", "theta1", "theta2") else v
            for k, v in zip(POINT_KEYS, q_op.tolist(), strict=True)
        },
        "operating_point_units": "deg for alpha, theta1, theta2; m for x, l; at rest",
        "x_op_si": lin.x_op.tolist(),
        "u_op": dict(zip(lin.input_names, lin.u_op.tolist(), strict=True)),
        "state_order": list(lin.state_names),
        "model": args.model,
        "friction": args.friction,
    }
    written = [*files, *(["K.csv"] if lin.K is not None else []), "linearization.json"]
    info["files"] = written
    if lin.K is not None and lin.Q is not None and lin.R is not None:
        files["K.csv"] = matrix(lin.input_names, lin.state_names, lin.K)
        closed = lin.closed_loop_eigenvalues
        assert closed is not None
        info["Q_diagonal"] = np.diag(lin.Q).tolist()
        info["R_diagonal"] = np.diag(lin.R).tolist()
        info["closed_loop_eigenvalues"] = [[z.real, z.imag] for z in closed.tolist()]
    info["scenario"] = scenario.resolved
    files["linearization.json"] = json_text(info)
    # a gain from an earlier call would look like this point's: it goes in the same swap
    with output_folder(out, "linearize", LINEAR_FILES) as folder:
        folder.write(files, drop=("K.csv",) if lin.K is None else ())
    if not args.quiet:
        stable = bool(np.all(lin.eigenvalues.real < 0))
        print(
            f"wrote {out}/ ({', '.join(written)}); "
            f"open loop {'stable' if stable else 'not asymptotically stable'}"
        )
    return 0
