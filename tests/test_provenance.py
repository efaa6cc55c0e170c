"""Every output folder records where it came from, and ``jibsway provenance`` compares."""

from __future__ import annotations

import json
import platform
from pathlib import Path

import llvmlite.binding as llvm
import numba
import numpy as np
import pytest
import scipy

from jibsway import __version__
from jibsway._jit import cache_dir
from jibsway.cli import main
from jibsway.output import COMPLETE_MARKER, write_files
from jibsway.provenance import FIELDS, collect, differences

ROOT = Path(__file__).resolve().parents[1]
QUICK = str(ROOT / "examples" / "quickstart.toml")


def write(path: Path, text: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def spec(tmp: Path, league: bool = False) -> str:
    write(tmp / "base.toml", "duration = 0.05\n")
    text = 'scenario = "base.toml"\ncontrollers = ["pd", "none"]\nsamples = 2\nseed = 1\n'
    if league:
        text += 'metrics = ["e_s_x_m"]\n[bootstrap]\nresamples = 100\n'
    text += '[vary]\n"plant.m" = { uniform = [0.5, 1.5] }\n'
    return str(write(tmp / ("league.toml" if league else "spec.toml"), text))


COMMANDS = {  # a representative set of the commands that write a folder
    "simulate": lambda tmp: ["simulate", QUICK, "--set", "duration=0.05", "--no-view"],
    "linearize": lambda tmp: ["linearize", QUICK],
    "sweep": lambda tmp: ["sweep", spec(tmp)],
    "league": lambda tmp: ["league", spec(tmp, league=True)],
    "robustness": lambda tmp: ["robustness", "--duration", "0.2"],
}


def marker(folder: Path) -> dict:
    return json.loads((folder / COMPLETE_MARKER).read_text())


def check(folder: Path, capsys: pytest.CaptureFixture[str]) -> tuple[int, list[str], list[str]]:
    capsys.readouterr()
    code = main(["provenance", str(folder)])
    got = capsys.readouterr()
    return code, got.out.splitlines(), got.err.splitlines()


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_every_folder_command_records_the_installation(tmp_path, capsys, command):
    out = tmp_path / "out"
    assert main([*COMMANDS[command](tmp_path / "in"), "--out", str(out), "-q"]) == 0
    record = marker(out)["provenance"]
    assert tuple(record) == FIELDS
    # each value as the library itself reports it
    assert record["jibsway"] == __version__
    assert record["numpy"] == np.__version__
    assert record["scipy"] == scipy.__version__
    assert record["numba"] == numba.__version__
    assert record["llvm"] == ".".join(map(str, llvm.llvm_version_info))
    assert record["python"].startswith(platform.python_version() + " ")
    assert record["os"] == platform.platform()
    assert record["cpu_llvm"] == llvm.get_host_cpu_name()
    assert "sse2" in record["simd"].split() or platform.machine() not in ("x86_64", "AMD64")
    # the hash the compile cache is keyed on
    assert cache_dir().split("/")[-1].split("-")[1] == record["source"]
    code, lines, err = check(out, capsys)
    assert (code, err) == (0, [])
    assert len(lines) == 1 and "made by an installation like this one" in lines[0]


def fake(tmp_path: Path, **changed: str) -> Path:
    """An output folder written here, its record then edited as another machine's."""
    out = tmp_path / "out"
    write_files(out, {"a.txt": "1", "runs/r1/metrics.json": "{}"}, "simulate")
    data = marker(out)
    data["provenance"].update(changed)
    (out / COMPLETE_MARKER).write_text(json.dumps(data))
    return out


def test_the_same_installation_differs_in_nothing(tmp_path, capsys):
    out = fake(tmp_path)
    same = f"{out}: made by an installation like this one (versions, OS, CPU and source "
    assert check(out, capsys) == (0, [f"{same}{collect()['source']})"], [])
    assert check(out / "runs" / "r1", capsys)[0] == 0  # a folder inside the output
    assert check(out / "runs" / "r1" / "metrics.json", capsys)[0] == 0  # a file of it


def test_another_numpy_is_one_line_and_exit_1(tmp_path, capsys):
    here = np.__version__
    out = fake(tmp_path, numpy="1.26.4")
    assert check(out, capsys) == (1, [f"numpy: 1.26.4 in the folder, {here} here"], [])
    # -q prints the differences all the same
    assert main(["provenance", str(out), "-q"]) == 1
    assert capsys.readouterr().out == f"numpy: 1.26.4 in the folder, {here} here\n"


def test_several_differences_one_line_each_in_the_record_s_order(tmp_path, capsys):
    now = collect()
    simd = " ".join([*now["simd"].split()[1:], "sve2"])  # lost the first, gained sve2
    out = fake(tmp_path, source="0123456789abcdef", simd=simd, cpu="Apple M3", numba="0.59.0")
    code, lines, err = check(out, capsys)
    assert code == 1 and err == []
    assert lines == [
        f"source: 0123456789abcdef in the folder, {now['source']} here",
        f"numba: 0.59.0 in the folder, {now['numba']} here",
        f"cpu: Apple M3 in the folder, {now['cpu']} here",
        f"simd: only the folder's CPU: sve2; only this CPU: {now['simd'].split()[0]}",
    ]


def test_keys_only_one_side_has_are_differences():
    now = {"jibsway": "1", "numpy": "2"}
    assert differences({"jibsway": "1", "gpu": "x"}, now) == [
        "numpy: (not recorded) in the folder, 2 here",
        "gpu: x in the folder, (not known here) here",
    ]
    assert differences(dict(now), now) == []


BAD = {
    "missing": lambda out: out / "nowhere",
    "not an output": lambda out: write(out / "x.txt", "x").parent,
    "malformed marker": lambda out: write(out / COMPLETE_MARKER, "{not json").parent,
    "marker not an object": lambda out: write(out / COMPLETE_MARKER, "[1]").parent,
    "no record": lambda out: write(out / COMPLETE_MARKER, '{"jibsway_version": "0.1.0"}').parent,
    "record not an object": lambda out: (
        write(out / COMPLETE_MARKER, '{"provenance": ["numpy"]}').parent
    ),
    "record of numbers": lambda out: (
        write(out / COMPLETE_MARKER, '{"provenance": {"numpy": 2}}').parent
    ),
    "marker a folder": lambda out: (out / COMPLETE_MARKER).mkdir(parents=True) or out,
    "marker nested past the stack": lambda out: (
        write(out / COMPLETE_MARKER, '{"provenance": ' + "[" * 5000 + "]" * 5000 + "}").parent
    ),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, case):
    folder = BAD[case](tmp_path / "out")
    code, lines, err = check(folder, capsys)
    assert code == 2 and lines == []
    assert len(err) == 1 and err[0].startswith("jibsway: error: "), err
    assert str(tmp_path / "out") in err[0]  # it names the folder or its marker
    if case == "no record":
        assert "written by jibsway 0.1.0 that did not record it" in err[0]


def test_a_marker_nested_past_the_stack_above_out_is_no_output(tmp_path):
    """A hostile marker in a folder above ``--out`` is not a completed output (no
    traceback from the JSON reader's recursion)."""
    write(tmp_path / COMPLETE_MARKER, "[" * 5000 + "]" * 5000)
    write_files(tmp_path / "out", {"a.txt": "1"}, "test")
    assert (tmp_path / "out" / "a.txt").read_text() == "1"
