"""Subcommands ``jibsway view`` and ``jibsway animate``.

Only argparse is imported at module level, so ``jibsway --help`` stays fast; the
handlers import the drawing code.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .data import ViewRun


def register(subparsers: Any) -> None:
    """Add the ``view`` and ``animate`` parsers to ``jibsway``'s subparsers."""
    view = subparsers.add_parser("view", help="write an HTML page showing runs in 3-D, animated")
    view.add_argument(
        "dirs",
        nargs="+",
        metavar="DIR",
        help="run folders (or a folder of run folders, e.g. reproduce's runs/fig2)",
    )
    view.add_argument("--out", required=True, help="the .html file to write")
    view.add_argument("--title", help="page title (default: the run names)")
    # --out names one file: it stays one self-contained file unless a shared copy is asked for
    add_plotly_option(view, "beside the page", default="inline")
    view.add_argument("-q", "--quiet", action="store_true", help="print nothing on success")
    view.set_defaults(func=cmd_view)

    anim = subparsers.add_parser("animate", help="write a GIF or MP4 animation of runs")
    anim.add_argument(
        "dirs", nargs="+", metavar="DIR", help="run folder(s); several are drawn overlaid"
    )
    anim.add_argument("--out", required=True, help="the .gif or .mp4 file to write")
    anim.add_argument("--fps", type=float, default=15.0, help="frames per second (default 15)")
    anim.add_argument(
        "--max-frames",
        type=int,
        default=300,
        help="at most this many frames; longer runs play faster (default 300)",
    )
    anim.add_argument("-q", "--quiet", action="store_true", help="print nothing on success")
    anim.set_defaults(func=cmd_animate)


def add_plotly_option(
    parser: Any, where: str = "at the top of the output folder", default: str = "shared"
) -> None:
    """Add ``--plotly {shared,cdn,inline}`` (where a view page gets plotly.js) to ``parser``."""
    parser.add_argument(
        "--plotly",
        choices=("shared", "cdn", "inline"),  # jibsway.view.html.PLOTLY_MODES
        default=default,
        help=f"where the page gets plotly.js (4.8 MB): shared (one copy {where}, "
        "plotly-VERSION.min.js, for every page), cdn (plotly's CDN: a small page that needs "
        f"the network) or inline (one self-contained file); default {default}",
    )


def load_runs(dirs: list[str]) -> list[ViewRun]:
    """The runs of ``dirs``: each a run folder, or a folder whose subfolders are run folders.

    Raises
    ------
    InputError
        For a folder with no trajectory in it or in any subfolder.
    """
    from .data import load_view_run

    return [load_view_run(f, n) for f, n in run_folders(dirs)]


def run_folders(dirs: list[str]) -> list[tuple[Path, str]]:
    """The run folders of ``dirs`` with a name for each (``view``, ``animate`` and ``plot``).

    Each of ``dirs`` is a run folder, or a folder whose subfolders are run folders.  Folders
    of the same name are told apart by their parent's name.

    Raises
    ------
    InputError
        For a folder with no trajectory in it or in any subfolder.
    """
    from .._io import resolve
    from ..errors import InputError
    from .data import find_trajectory, trajectory_names

    folders: list[Path] = []
    for d in dirs:
        folder = Path(d)
        if folder.is_dir() and find_trajectory(folder) is None:
            subs = sorted(p for p in folder.iterdir() if p.is_dir() and find_trajectory(p))
            if not subs:
                raise InputError(
                    "DIR",
                    f"no {trajectory_names()} here or in its subfolders; "
                    "give run folders written by simulate or reproduce",
                    str(folder),
                )
            folders.extend(subs)
        else:
            folders.append(folder)  # load_view_run says what is wrong with it
    real = [resolve(f, "DIR", str(f)) for f in folders]
    names = [f.name for f in real]
    if len(set(names)) < len(names):  # same-named folders: tell them apart by their parent
        names = [f"{f.parent.name}/{f.name}" for f in real]
    return list(zip(folders, names, strict=True))


def _check_out(out: Path, suffixes: tuple[str, ...]) -> None:
    from ..errors import InputError

    if out.suffix.lower() not in suffixes:
        raise InputError(
            "--out", f"must end in {' or '.join(suffixes)}, got {out.name!r}", "command line"
        )
    if out.is_dir():
        raise InputError("--out", f"{out} is a folder; give a file name", "command line")


def cmd_view(args: argparse.Namespace) -> int:
    """Write the HTML view of the given run folders."""
    from ..output import output_folder
    from .html import check_mode, plotly_file, plotly_file_name, view_html

    out = Path(args.out)
    _check_out(out, (".html", ".htm"))
    mode = check_mode(getattr(args, "plotly", "inline"))
    runs = load_runs(args.dirs)
    title = args.title or "jibsway: " + ", ".join(r.name for r in runs)
    files: dict[str, str | bytes] = {out.name: view_html(runs, title, plotly=mode)}
    if mode == "shared":
        shared, text = plotly_file_name(), plotly_file()
        if not _holds(out.parent / shared, text):  # a copy there already serves this page
            files[shared] = text
    with output_folder(out.parent, "view", owner=False) as folder:
        folder.add(files)
    if not args.quiet:
        print(out)
    return 0


def _holds(path: Path, text: str) -> bool:
    """Whether ``path`` is a regular file holding exactly ``text`` (UTF-8)."""
    data = text.encode("utf-8")
    try:
        if not path.is_file() or path.is_symlink() or path.stat().st_size != len(data):
            return False
        return path.read_bytes() == data
    except OSError:
        return False


def cmd_animate(args: argparse.Namespace) -> int:
    """Write a GIF or MP4 animation of the given run folders."""
    import tempfile

    from ..output import output_folder
    from .animate import FORMATS, animate_runs

    out = Path(args.out)
    _check_out(out, FORMATS)
    runs = load_runs(args.dirs)
    with tempfile.TemporaryDirectory() as tmp:
        drawn = animate_runs(
            runs, Path(tmp) / f"animation{out.suffix.lower()}", args.fps, args.max_frames
        )
        with output_folder(out.parent, "animate", owner=False) as folder:
            folder.add({out.name: drawn.read_bytes()})
    if not args.quiet:
        print(out)
    return 0
