"""Output folders never write through a planted link, never replace the current folder,
never delete or replace a file no jibsway command wrote, and a resume never merges another
campaign's parts."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pandas as pd
import pytest

from jibsway import output
from jibsway.cli import main
from jibsway.errors import InputError
from jibsway.output import COMPLETE_MARKER, LOCK_FILE, output_folder, write_files

ROOT = Path(__file__).resolve().parents[1]
QUICK = str(ROOT / "examples" / "quickstart.toml")
SHORT = ["-q", "--set", "duration=0.05"]


def write(path: Path, text: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def one_error_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("jibsway: error:"), err
    return lines[0]


def tree(root: Path) -> dict[str, bytes | None]:
    """Every path under ``root`` and its bytes (None for folders and links)."""
    found: dict[str, bytes | None] = {}
    for p in sorted(root.rglob("*")):
        rel = str(p.relative_to(root))
        found[rel] = p.read_bytes() if p.is_file() and not p.is_symlink() else None
    return found


def sweep_spec(tmp: Path, seed: int = 1, name: str = "spec.toml") -> Path:
    write(tmp / "base.toml", "duration = 0.05\n")
    return write(
        tmp / name,
        f'scenario="base.toml"\ncontrollers=["pd","none"]\nsamples=3\nchunk=2\nseed={seed}\n'
        '[vary]\n"plant.m" = { uniform = [0.5, 1.5] }\n',
    )


def league_spec(tmp: Path, seed: int = 1, name: str = "league.toml") -> Path:
    write(tmp / "base.toml", "duration = 0.05\n")
    return write(
        tmp / name,
        f'scenario = "base.toml"\ncontrollers = ["pd", "none"]\nsamples = 3\nseed = {seed}\n'
        'metrics = ["e_s_x_m", "largest_swing_deg"]\n[bootstrap]\nresamples = 100\n'
        '[vary]\n"plant.m" = { uniform = [0.5, 1.5] }\n',
    )


# ---------------------------------------- links planted where a command creates a file


@pytest.mark.parametrize("dangling", [False, True], ids=["to a file", "dangling"])
def test_a_planted_lock_link_is_refused_and_its_target_untouched(tmp_path, capsys, dangling):
    out, target = tmp_path / "run", tmp_path / "victim.txt"
    out.mkdir()
    if not dangling:
        target.write_text("precious")
    (out / LOCK_FILE).symlink_to(target)
    assert main(["simulate", QUICK, "--out", str(out), *SHORT]) == 2
    line = one_error_line(capsys.readouterr().err)
    assert "symbolic link" in line and LOCK_FILE in line
    if dangling:
        assert not os.path.lexists(target)
    else:
        assert target.read_text() == "precious"
    assert sorted(p.name for p in out.iterdir()) == [LOCK_FILE]


def test_open_inside_never_follows_a_link(tmp_path):
    open_inside = output.open_inside
    target = tmp_path / "elsewhere"
    target.write_text("x")
    (tmp_path / "link").symlink_to(target)
    (tmp_path / "dangling").symlink_to(tmp_path / "nothing")
    for name in ("link", "dangling"):
        for exclusive in (False, True):
            with pytest.raises(InputError, match="symbolic link"):
                open_inside(tmp_path, name, exclusive=exclusive)
    assert target.read_text() == "x" and not (tmp_path / "nothing").exists()
    os.mkfifo(tmp_path / "fifo")
    with pytest.raises(InputError, match="not a regular file"):
        open_inside(tmp_path, "fifo")  # refused, and without blocking
    fd = open_inside(tmp_path, "new.lock")
    os.close(fd)
    with pytest.raises(FileExistsError):
        open_inside(tmp_path, "new.lock", exclusive=True)
    for bad in ("", "..", "a/b"):
        with pytest.raises(InputError):
            open_inside(tmp_path, bad)


# ---------------------------------------- empty --out, and the current folder

EVERY_OUT = {  # every subcommand that takes --out, with inputs that parse
    "simulate": ["simulate", QUICK],
    "plot": ["plot", "{run}"],
    "reproduce": ["reproduce", "--duration", "0.02"],
    "robustness": ["robustness", "--duration", "0.02"],
    "sweep": ["sweep", "{spec}"],
    "view": ["view", "{run}"],
    "animate": ["animate", "{run}"],
    "linearize": ["linearize", QUICK],
    "league": ["league", "{league}"],
    "identify": ["identify", str(ROOT / "examples" / "identify" / "friction_mass.toml")],
    "record": ["record", str(ROOT / "examples" / "identify" / "truth.toml")],
    "tune": ["tune", str(ROOT / "src" / "jibsway" / "scenarios" / "tune" / "pd_payload_rope.toml")],
    "export-fmu": ["export-fmu", QUICK],
}
FOLDER_COMMANDS = [
    "simulate",
    "reproduce",
    "robustness",
    "sweep",
    "linearize",
    "league",
    "identify",
    "tune",
]


def test_every_command_with_out_is_listed():
    from jibsway.cli import make_parser

    sub = next(a for a in make_parser()._actions if a.dest == "command")
    takes_out = {
        name
        for name, p in sub.choices.items()  # type: ignore[attr-defined]
        if any("--out" in a.option_strings for a in p._actions)
    }
    assert takes_out == set(EVERY_OUT)


def _argv(command: str, tmp: Path, out: str) -> list[str]:
    spec, league = sweep_spec(tmp / "in"), league_spec(tmp / "in")
    return [a.format(run=tmp / "in", spec=spec, league=league) for a in EVERY_OUT[command]] + [
        "--out",
        out,
        "-q",
    ]


@pytest.mark.parametrize("command", sorted(EVERY_OUT))
def test_an_empty_out_is_refused_in_one_line(tmp_path, capsys, monkeypatch, command):
    here = tmp_path / "here"
    write(here / "mine.txt", "mine")
    monkeypatch.chdir(here)
    before = tree(here)
    assert main(_argv(command, tmp_path, "")) == 2
    line = one_error_line(capsys.readouterr().err)
    assert "--out" in line and "empty" in line
    assert tree(here) == before and os.path.samefile(Path.cwd(), here)


@pytest.mark.parametrize("command", FOLDER_COMMANDS)
@pytest.mark.parametrize("where", [".", "..", "above"])
def test_the_current_folder_or_one_above_is_refused(tmp_path, capsys, monkeypatch, command, where):
    here = tmp_path / "a" / "b"
    write(here / "mine.txt", "mine")
    monkeypatch.chdir(here)
    inode = os.stat(here).st_ino
    before = tree(tmp_path / "a")
    out = str(tmp_path / "a") if where == "above" else where
    assert main(_argv(command, tmp_path, out)) == 2
    line = one_error_line(capsys.readouterr().err)
    assert "current folder" in line
    assert tree(tmp_path / "a") == before
    assert os.stat(Path.cwd()).st_ino == inode


@pytest.mark.parametrize("command", ["view", "animate", "record", "export-fmu"])
def test_a_file_out_that_is_the_current_folder_is_refused(tmp_path, capsys, monkeypatch, command):
    monkeypatch.chdir(tmp_path)
    assert main(_argv(command, tmp_path, ".")) == 2
    one_error_line(capsys.readouterr().err)


@pytest.mark.slow
def test_simulate_into_the_current_folder_leaves_the_shell_in_place(tmp_path, capsys, monkeypatch):
    """The case itself: before, the folder was swapped and the shell stood in a removed one;
    a run folder below the current one, and plot's figures into it, are fine."""
    monkeypatch.chdir(tmp_path)
    inode = os.stat(tmp_path).st_ino
    assert main(["simulate", QUICK, "--out", ".", *SHORT]) == 2
    capsys.readouterr()
    assert main(["simulate", QUICK, "--out", "run", *SHORT, "--no-view"]) == 0
    monkeypatch.chdir(tmp_path / "run")
    assert main(["plot", ".", "--out", ".", "-q"]) == 0  # adds files: never swaps
    assert (tmp_path / "run" / "states.png").is_file()
    assert os.stat(tmp_path).st_ino == inode and Path.cwd().exists()


# ---------------------------------------- what a command did not write


def test_a_file_in_someone_s_folder_is_not_replaced(tmp_path, capsys):
    out = tmp_path / "mine"
    write(out / "metrics.json", '{"mine": true}')
    for _ in range(2):  # and the refused attempt does not make the folder simulate's
        assert main(["simulate", QUICK, "--out", str(out), *SHORT]) == 2
        line = one_error_line(capsys.readouterr().err)
        assert "metrics.json" in line and "no earlier `jibsway simulate` wrote it" in line
        assert (out / "metrics.json").read_text() == '{"mine": true}'
    # files of other names are no obstacle, and stay
    write(tmp_path / "other" / "notes.txt", "notes")
    assert main(["simulate", QUICK, "--out", str(tmp_path / "other"), *SHORT]) == 0
    assert (tmp_path / "other" / "notes.txt").read_text() == "notes"


def test_a_users_file_of_an_output_name_in_a_run_folder_stays(tmp_path, capsys):
    """A run folder written without --plot, then the user's own states.png in it, then a
    run with --plot; and the user's trajectory.parquet beside a csv run's trajectory."""
    out = tmp_path / "run"
    args = ["simulate", QUICK, "--out", str(out), *SHORT, "--no-view"]
    assert main(args) == 0
    write(out / "trajectory.parquet", "mine")
    assert main(args) == 0  # the csv run drops trajectory.parquet only if it wrote one
    assert (out / "trajectory.parquet").read_text() == "mine"
    write(out / "states.png", "my figure")
    assert main([*args, "--plot"]) == 2
    assert "states.png" in one_error_line(capsys.readouterr().err)
    assert (out / "states.png").read_text() == "my figure"
    # a file the earlier run wrote is its own: replaced as before
    (out / "states.png").unlink()
    assert main([*args, "--plot"]) == 0
    assert main([*args, "--plot"]) == 0


def test_a_sweep_does_not_write_over_files_of_its_names_in_someone_s_folder(tmp_path, capsys):
    spec = sweep_spec(tmp_path)
    out = tmp_path / "mine"
    write(out / "scenario.resolved.toml", "# mine")
    assert main(["sweep", str(spec), "--out", str(out), "-q", "--no-view"]) == 2
    assert "scenario.resolved.toml" in one_error_line(capsys.readouterr().err)
    assert (out / "scenario.resolved.toml").read_text() == "# mine"
    assert not (out / "parts").exists() and not (out / "sweep.json").exists()


def test_a_league_keeps_a_file_of_its_names_that_it_did_not_write(tmp_path, capsys):
    spec = league_spec(tmp_path)
    out = tmp_path / "mine"
    write(out / "league.md", "# my notes")
    assert main(["league", str(spec), "--out", str(out), "-q"]) == 2
    assert "league.md" in one_error_line(capsys.readouterr().err)
    assert (out / "league.md").read_text() == "# my notes"


def test_sweep_fresh_removes_only_what_the_sweep_wrote(tmp_path):
    spec = sweep_spec(tmp_path)
    out = tmp_path / "sw"
    assert main(["sweep", str(spec), "--out", str(out), "-q"]) == 0
    kept = sorted(p.relative_to(out) for p in (out / "kept").rglob("*"))
    assert kept
    write(out / "figures" / "my-notes.txt", "mine")
    write(out / "kept" / "mine" / "a.txt", "mine too")
    write(out / "parts" / "README", "why these parts")
    assert main(["sweep", str(spec), "--out", str(out), "-q", "--fresh"]) == 0
    assert (out / "figures" / "my-notes.txt").read_text() == "mine"
    assert (out / "kept" / "mine" / "a.txt").read_text() == "mine too"
    assert (out / "parts" / "README").read_text() == "why these parts"
    assert (out / COMPLETE_MARKER).is_file()


def test_another_run_folder_inside_the_output_is_not_written_into(tmp_path):
    out = tmp_path / "paper"
    nested = out / "runs" / "fig2"
    write_files(nested, {"metrics.json": "{}"}, command="simulate")
    before = tree(nested)
    refused = pytest.raises(InputError, match="holds the output of `jibsway simulate`")
    with refused, output_folder(out, "reproduce") as folder:
        folder.write({"runs/fig2/pd/metrics.json": "{}", "REPORT.md": "r"})
    assert tree(nested) == before and not (out / "REPORT.md").exists()


def test_a_run_s_file_is_not_the_target_of_record(tmp_path, capsys):
    run = tmp_path / "run"
    assert main(["simulate", QUICK, "--out", str(run), *SHORT, "--no-view"]) == 0
    before = (run / "trajectory.csv").read_bytes()
    truth = str(ROOT / "examples" / "identify" / "truth.toml")
    assert main(["record", truth, "--out", str(run / "trajectory.csv"), "-q"]) == 2
    assert "part of the output of `jibsway simulate`" in one_error_line(capsys.readouterr().err)
    assert (run / "trajectory.csv").read_bytes() == before


def test_two_outputs_that_one_file_system_takes_for_one_are_refused(tmp_path):
    with pytest.raises(InputError, match="one file on macOS or Windows"):
        write_files(tmp_path / "o", {"Report.md": "a", "report.md": "b"}, command="x")
    assert not (tmp_path / "o").exists()


def test_a_file_saved_over_while_the_output_is_assembled_keeps_the_new_text(tmp_path, monkeypatch):
    """An editor saves notes.txt (a new file renamed over it) after the swap linked it."""
    out = tmp_path / "o"
    write_files(out, {"a.txt": "1"}, command="x")
    write(out / "notes.txt", "old")
    real = output._link_others

    def link_then_save(src, dst, produced, known, prefix=""):
        real(src, dst, produced, known, prefix)
        if not prefix:
            write(src / ".notes.swp", "new")
            os.replace(src / ".notes.swp", src / "notes.txt")

    monkeypatch.setattr(output, "_link_others", link_then_save)
    write_files(out, {"a.txt": "2"}, command="x")
    assert (out / "notes.txt").read_text() == "new"
    assert (out / "a.txt").read_text() == "2"


# ---------------------------------------- resume: only this campaign's parts


def _copy_parts(src: Path, dst: Path) -> None:
    for part in (dst / "parts").glob("part-*.parquet"):
        part.unlink()
    for part in (src / "parts").glob("part-*.parquet"):
        shutil.copy(part, dst / "parts" / part.name)


@pytest.mark.parametrize("command", ["sweep", "league"])
def test_a_resume_sets_aside_the_parts_of_another_campaign(tmp_path, capsys, command):
    """Same columns, another seed: before, the resume took their rows as its own."""
    make = sweep_spec if command == "sweep" else league_spec
    a_spec, b_spec = make(tmp_path, 1, "a.toml"), make(tmp_path, 2, "b.toml")
    extra = ["--no-view"] if command == "sweep" else []
    a, b = tmp_path / "a", tmp_path / "b"
    assert main([command, str(a_spec), "--out", str(a), "-q", *extra]) == 0
    assert main([command, str(b_spec), "--out", str(b), "-q", *extra]) == 0
    capsys.readouterr()
    expected = pd.read_parquet(a / "runs.parquet")
    other = pd.read_parquet(b / "runs.parquet")
    assert not expected.equals(other)  # the campaigns differ in their numbers
    _copy_parts(b, a)
    assert main([command, str(a_spec), "--out", str(a), "-q", *extra]) == 0
    err = capsys.readouterr().err
    assert "set aside" in err and "not of this one" in err, err
    pd.testing.assert_frame_equal(pd.read_parquet(a / "runs.parquet"), expected)
    aside = sorted(p.name for p in (a / "parts" / "set-aside").iterdir())
    assert aside == sorted(p.name for p in (b / "parts").glob("part-*.parquet"))
