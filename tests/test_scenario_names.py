"""Shipped scenarios by name: ``jibsway simulate paper/fig2`` from any folder, and
``jibsway scenarios``."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import jibsway
from jibsway.cli import main
from jibsway.errors import InputError
from jibsway.scenario.shipped import locate, names

# the scenarios of the package that runs (the clone's src/ when installed in editable mode,
# site-packages in CI)
PACKAGE_SCENARIOS = Path(jibsway.__file__).resolve().parent / "scenarios"


def test_the_names_are_every_shipped_toml_file():
    on_disk = sorted(f"{p.parent.name}/{p.stem}" for p in PACKAGE_SCENARIOS.glob("*/*.toml"))
    assert names() == on_disk
    assert {"paper/fig2", "paper/fig6", "paper/fig7", "sweeps/payload_rope"} <= set(on_disk)


def test_a_name_runs_the_shipped_file_from_any_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # nothing called paper/ here
    short = ["--set", "duration=0.3", "-q", "--no-view"]
    assert main(["simulate", "paper/fig2", "--out", "by_name", *short]) == 0
    path = PACKAGE_SCENARIOS / "paper" / "fig2.toml"
    assert main(["simulate", str(path), "--out", "by_path", *short]) == 0
    a = np.loadtxt(tmp_path / "by_name" / "trajectory.csv", delimiter=",", skiprows=1)
    b = np.loadtxt(tmp_path / "by_path" / "trajectory.csv", delimiter=",", skiprows=1)
    assert a.shape == (301, b.shape[1]) and np.array_equal(a, b)
    resolved = (tmp_path / "by_name" / "scenario.resolved.toml").read_text()
    assert str(path) in resolved.splitlines()[0]  # the header names the file that ran


def test_a_real_file_of_that_name_wins(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "paper").mkdir()
    (tmp_path / "paper" / "fig2").write_text('duration = 0.05\n[controller]\nkind = "none"\n')
    assert main(["simulate", "paper/fig2", "--out", "run", "-q", "--no-view"]) == 0
    ctrl = json.loads((tmp_path / "run" / "controller.json").read_text())
    assert ctrl["kind"] == "none"
    assert locate("paper/fig2") == Path("paper/fig2")


def test_an_unknown_name_lists_the_names_in_one_line(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["simulate", "nothing/alike", "--out", "run"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("jibsway: error: nothing/alike: ")
    assert "paper/fig2" in err and "sweeps/payload_rope" in err
    assert not (tmp_path / "run").exists()
    assert locate("missing.toml") == Path("missing.toml")  # a .toml path is a path


@pytest.mark.parametrize(
    ("given", "meant"),
    [
        ("paper/fig22", "paper/fig2"),
        ("paper/fgi6", "paper/fig6"),
        ("sweeps/payload-rope", "sweeps/payload_rope"),
        ("fig7", "paper/fig7"),  # a name is GROUP/NAME
        ("fig2.toml", "paper/fig2"),  # a file name, as a summary once printed it
        ("league/papers", "league/paper"),
    ],
)
def test_a_mistyped_name_gets_a_did_you_mean(tmp_path, monkeypatch, capsys, given, meant):
    monkeypatch.chdir(tmp_path)
    assert main(["simulate", given, "--out", "run", "-q"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"jibsway: error: {given}: "), err
    said = err.split("did you mean", 1)[1]
    assert meant in said.split("?")[0], err
    assert "sweeps/payload_rope" not in err or meant == "sweeps/payload_rope"  # not the list
    assert not (tmp_path / "run").exists()
    with pytest.raises(InputError, match="did you mean"):
        locate(given)


@pytest.mark.parametrize(
    ("sets", "named"),
    [
        (["friction.x.f1=abc"], "--set friction.x.f1=abc (on paper/fig2): friction.x.f1: must be"),
        (['friction.x={f1="abc"}'], '--set friction.x={f1="abc"} (on paper/fig2): friction.x.f1:'),
        (["plant.m=1.5", "plant.m=-1"], "--set plant.m=-1 (on paper/fig2): plant.m: must be > 0"),
        (
            ["duration=2", "plant.bogus=1"],
            "--set plant.bogus=1 (on paper/fig2): plant.bogus: unknown",
        ),
        (
            ['controller={kind = "nope"}'],
            '--set controller={kind = "nope"} (on paper/fig2): controller',
        ),
    ],
)
def test_an_error_of_a_set_key_names_the_set(tmp_path, monkeypatch, capsys, sets, named):
    """Not the shipped file's path inside the installed package, which the user never
    wrote: the --set that gave the value, and the file it applies to by the name given."""
    monkeypatch.chdir(tmp_path)
    args = [a for s in sets for a in ("--set", s)]
    assert main(["simulate", "paper/fig2", "--out", "run", "-q", *args]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"jibsway: error: {named}"), err
    assert str(PACKAGE_SCENARIOS) not in err and "fig2.toml" not in err
    assert not (tmp_path / "run").exists()


def test_an_error_of_a_file_names_the_file(tmp_path, monkeypatch):
    """A key the --set did not touch is the file's: a shipped one by the name given, any
    other by its path."""
    from jibsway.scenario import load, shipped

    monkeypatch.chdir(tmp_path)
    (tmp_path / "pkg" / "paper").mkdir(parents=True)
    (tmp_path / "pkg" / "paper" / "bad.toml").write_text("[plant]\nm = -1.0\n")
    monkeypatch.setattr(shipped, "root", lambda: tmp_path / "pkg")
    with pytest.raises(InputError) as err:
        load("paper/bad", ["duration=2"])
    assert err.value.line() == "paper/bad: plant.m: must be > 0, got -1"
    (tmp_path / "mine.toml").write_text("duration = 0\n")
    with pytest.raises(InputError) as err:
        load("mine.toml", ["plant.m=2"])
    assert err.value.line().startswith("mine.toml: duration: must be > 0")


def test_specs_are_named_too(tmp_path, monkeypatch):
    from jibsway.campaign.spec import CommandLine, load_spec
    from jibsway.league.spec import load_league

    monkeypatch.chdir(tmp_path)
    spec = load_spec("sweeps/payload_rope", command_line=CommandLine(samples=1))
    assert spec.path == PACKAGE_SCENARIOS / "sweeps" / "payload_rope.toml"
    assert spec.scenario_path == (PACKAGE_SCENARIOS / "paper" / "fig2.toml").resolve()
    other = load_spec(
        "sweeps/payload_rope", command_line=CommandLine(scenario="paper/fig7", samples=1)
    )
    assert other.scenario_path == (PACKAGE_SCENARIOS / "paper" / "fig7.toml").resolve()
    league = load_league("league/paper", CommandLine(samples=1))
    assert len(league.sweep.controllers) >= 2


def test_scenarios_lists_each_name_with_its_command_and_first_sentence(capsys):
    assert main(["scenarios"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [ln.split()[0] for ln in lines] == names()
    by_name = {ln.split()[0]: ln.split(None, 2)[1:] for ln in lines}
    assert by_name["paper/fig2"][0] == "simulate"
    assert by_name["sweeps/payload_rope"] == ["sweep", "Payload mass and target rope length"]
    assert by_name["paper/fig6"][1] == (
        "RASMC under disturbances on all five DOF (Section 5.3, Fig. 6, claim C9)."
    )
    assert by_name["league/paper"][0] == "league" and by_name["tune/pd_payload_rope"][0] == "tune"


@pytest.mark.parametrize(
    ("argv", "named"),
    [
        (
            ["sweep", "sweeps/friction", "--set", "plant.m=-1"],
            "--set plant.m=-1 (on sweeps/friction): plant.m:",
        ),
        (
            ["league", "league/paper", "--set", "controller.kp=1"],
            "--set controller.kp=1 (on league/paper): set.",
        ),
    ],
)
def test_a_campaigns_set_is_named_too(tmp_path, monkeypatch, capsys, argv, named):
    monkeypatch.chdir(tmp_path)
    assert main([*argv, "--out", "out", "-q"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"jibsway: error: {named}"), err
    assert str(PACKAGE_SCENARIOS) not in err
    assert not (tmp_path / "out").exists()
