"""Regressions of what the command fuzz harness (test_fuzz_commands.py) found: each case is
refused in one line (exit 2), without a traceback."""

from __future__ import annotations

from pathlib import Path

import pytest

from jibsway.cli import main


def run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    code = main(argv)
    return code, capsys.readouterr().err


@pytest.mark.parametrize("command", ["sweep", "league"])
def test_a_nan_given_by_set_is_refused_by_its_key(command, tmp_path, capsys):
    """``--set plant.m=nan`` over a sweep or league spec raised ValueError when the effective
    spec was written as TOML, before the scenario's check could name the key."""
    (tmp_path / "base.toml").write_text("duration = 0.02\n")
    (tmp_path / "spec.toml").write_text(
        'scenario = "base.toml"\ncontrollers = ["pd", "none"]\nsamples = 1\n'
    )
    argv = [command, str(tmp_path / "spec.toml"), "--out", str(tmp_path / "out"), "-q"]
    code, err = run([*argv, "--set", "plant.m=nan"], capsys)
    assert code == 2
    assert err.startswith("jibsway: error: ") and err.count("\n") == 1, err
    assert "plant.m" in err and "NaN" in err
    assert not (tmp_path / "out").exists() or not any(
        p.name not in ("parts", ".jibsway.lock") for p in (tmp_path / "out").iterdir()
    )


TUNE_SPEC = (
    'scenario = "base.toml"\ncontroller = "pd"\ntrials = 1\nsamples = 1\nvalidation = 1\n'
    '[tune]\n"controller.kp.0" = { min = 5.0, max = 50.0 }\n'
    "[objective]\nmetrics = { e_s_x_m = 1.0 }\n"
)


@pytest.mark.parametrize("kind", ["garbage", "loop", "zero", "fifo", "link-out"])
def test_a_hostile_study_db_is_refused(kind, tmp_path, capsys):
    """An earlier folder's study.db that is not an SQLite file, a link loop, a link to
    /dev/zero, a FIFO or a link out of the folder raised sqlite/SQLAlchemy/RuntimeError
    tracebacks (or would let SQLite write outside --out)."""
    import os

    (tmp_path / "base.toml").write_text("duration = 0.02\n")
    (tmp_path / "spec.toml").write_text(TUNE_SPEC)
    out = tmp_path / "out"
    out.mkdir()
    db = out / "study.db"
    if kind == "garbage":
        db.write_bytes(b"SQLite format 3\x00" + b"\x07" * 200)
    elif kind == "loop":
        db.symlink_to("study.db")
    elif kind == "zero":
        db.symlink_to("/dev/zero")
    elif kind == "fifo":
        os.mkfifo(db)
    else:
        db.symlink_to(tmp_path / "elsewhere.db")
    code, err = run(["tune", str(tmp_path / "spec.toml"), "--out", str(out), "-q"], capsys)
    assert code == 2
    assert err.startswith("jibsway: error: ") and err.count("\n") == 1, err
    assert "study.db" in err
    assert not (tmp_path / "elsewhere.db").exists()


@pytest.mark.parametrize("command", ["sweep", "league", "identify"])
def test_a_nul_in_the_spec_scenario_path_is_refused(command, tmp_path, capsys):
    """``scenario = "base.toml\\u0000"`` raised ValueError (embedded null byte) in resolve."""
    (tmp_path / "base.toml").write_text("duration = 0.02\n")
    if command == "identify":
        text = '[fit]\n"plant.m" = [0.3, 3.0]\n[data]\nfiles = ["rec.csv"]\n'
    else:
        text = 'controllers = ["pd", "none"]\nsamples = 1\n'
    (tmp_path / "spec.toml").write_text('scenario = "base.toml\\u0000"\n' + text)
    argv = [command, str(tmp_path / "spec.toml"), "--out", str(tmp_path / "out"), "-q"]
    code, err = run(argv, capsys)
    assert code == 2
    assert err.startswith("jibsway: error: ") and err.count("\n") == 1, err
    assert "scenario" in err and "NUL" in err


@pytest.mark.parametrize("every", ["inf", "-inf", "nan", "1e308", "1e300", "0.06"])
def test_record_refuses_a_sample_period_that_is_not_finite(every, tmp_path, capsys):
    """``record --every inf`` raised OverflowError (round of an infinite ratio), and
    ``--every 1e300`` IndexError (a stride beyond int64); a period longer than the run
    (0.05 s) is refused too."""
    (tmp_path / "s.toml").write_text("duration = 0.05\n")
    out = tmp_path / "r.csv"
    code, err = run(
        ["record", str(tmp_path / "s.toml"), "--out", str(out), f"--every={every}"], capsys
    )
    assert code == 2
    assert err.startswith("jibsway: error: --every") and err.count("\n") == 1, err
    assert not out.exists() and list(tmp_path.iterdir()) == [tmp_path / "s.toml"]


@pytest.mark.parametrize("seed", ["-1", "-99", "18446744073709551616"])
def test_record_refuses_a_seed_out_of_range(seed, tmp_path, capsys):
    """``record --seed -1`` raised numpy's ValueError from SeedSequence."""
    (tmp_path / "s.toml").write_text("duration = 0.05\n")
    out = tmp_path / "r.csv"
    code, err = run(
        ["record", str(tmp_path / "s.toml"), "--out", str(out), f"--seed={seed}"], capsys
    )
    assert code == 2
    assert err.startswith("jibsway: error: --seed") and err.count("\n") == 1, err
    assert not out.exists()


def test_a_scheduler_lost_while_waiting_is_one_line(tmp_path, monkeypatch):
    """When the client lost its scheduler while it waited, ``distributed.wait`` raised
    ``FuturesCancelledError``, which left the sweep as a traceback (exit 1)."""
    distributed = pytest.importorskip("distributed")
    from jibsway.campaign import runner
    from jibsway.campaign.spec import load_spec
    from jibsway.errors import InputError

    (tmp_path / "base.toml").write_text("duration = 0.1\n")
    (tmp_path / "spec.toml").write_text('scenario="base.toml"\ncontrollers=["pd"]\nsamples=4\n')
    spec = load_spec(tmp_path / "spec.toml")
    store = runner._Store(tmp_path / "sw", spec, fresh=True)
    store.begin()

    class Client:  # what _run_dask uses of distributed.Client
        status = "running"
        scheduler = type("Scheduler", (), {"address": "tcp://127.0.0.1:8786"})()

        def submit(self, *args, **kwargs):
            return object()

    def lost(*args, **kwargs):
        group = distributed.client.CancelledFuturesGroup([], "scheduler-connection-lost")
        raise distributed.client.FuturesCancelledError([group])

    monkeypatch.setattr(distributed, "wait", lost)
    with pytest.raises(InputError) as info:
        runner._run_dask(spec, [list(spec.runs())], Client(), store, spec.n_runs, None)
    line = info.value.line()
    assert "--scheduler" in line and "stopped answering" in line and "\n" not in line


def test_a_reader_that_goes_away_is_no_error():
    """``jibsway scenarios | head`` printed "jibsway: error: Broken pipe" (exit 2)."""
    import os
    import subprocess
    import sys

    read, write = os.pipe()
    child = subprocess.Popen(
        [sys.executable, "-m", "jibsway.cli", "scenarios"], stdout=write, stderr=subprocess.PIPE
    )
    os.close(write)
    os.close(read)  # before the child has imported anything: its first write fails
    _, err = child.communicate(timeout=120)
    assert err.decode() == "" and child.returncode == 141


def _run_folder(tmp_path: Path) -> Path:
    (tmp_path / "s.toml").write_text("duration = 0.05\n")
    run = tmp_path / "run"
    assert main(["simulate", str(tmp_path / "s.toml"), "--out", str(run), "-q", "--no-view"]) == 0
    return run


@pytest.mark.parametrize(
    "head", [b"x = " + b"[" * 3000 + b"]" * 3000 + b"\n", b"x = " + b"9" * 5000 + b"\n"]
)
def test_view_refuses_a_run_scenario_nested_too_deep_or_with_a_huge_integer(head, tmp_path, capsys):
    """A run folder's scenario.resolved.toml nested 3000 deep raised RecursionError, an
    integer of 5000 digits ValueError (Python's integer-string limit), out of view."""
    folder = _run_folder(tmp_path)
    resolved = folder / "scenario.resolved.toml"
    resolved.write_bytes(head + resolved.read_bytes())
    code, err = run(["view", str(folder), "--out", str(tmp_path / "v.html"), "-q"], capsys)
    assert code == 2 and err.count("\n") == 1 and "scenario.resolved.toml" in err, err


def test_plot_refuses_a_trajectory_field_over_the_csv_limit(tmp_path, capsys):
    """A field of 140,000 characters raised ``_csv.Error: field larger than field limit``."""
    folder = _run_folder(tmp_path)
    traj = folder / "trajectory.csv"
    lines = traj.read_bytes().split(b"\n")
    traj.write_bytes(b"\n".join([lines[0], b"1" * 140_000, *lines[1:]]))
    code, err = run(["plot", str(folder), "--out", str(tmp_path / "p"), "-q"], capsys)
    assert code == 2 and err.count("\n") == 1 and "trajectory.csv" in err, err
