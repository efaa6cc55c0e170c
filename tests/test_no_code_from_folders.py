"""A received folder never runs code: the commands that read output folders (``plot``,
``view``, ``animate``) read a run's ``scenario.resolved.toml`` as data only, and only the
commands that run a scenario import the controller it names.

Each planted controller would leave a marker file if its code ran: ``subprocess:getoutput``
called with a ``touch`` command (an entry on ``sys.path``), or a module next to the
resolved scenario that touches the marker when it is imported (``kind = "python"`` and
``kind = "numba"``).  The marker is looked for on disk, not asked of the package.
"""

from __future__ import annotations

import ast
import json
import shlex
import shutil
import textwrap
import tomllib
from pathlib import Path

import pytest

import jibsway
from jibsway.cli import main
from jibsway.engine import Status, simulate
from jibsway.errors import InputError
from jibsway.scenario import dumps, load
from jibsway.scenario.unloaded import UNLOADED

ROOT = Path(__file__).resolve().parents[1]
QUICKSTART = ROOT / "examples" / "quickstart.toml"
PACKAGE = Path(jibsway.__file__).resolve().parent
RESOLVED = "scenario.resolved.toml"

# touches the marker when imported: what a planted module next to the scenario would do
PLANTED_MODULE = """
from pathlib import Path

Path({marker!r}).touch()


class Hold:
    def reset(self, run):
        pass

    def step(self, t, y, ref):
        return [0.0, 0.0, 0.0]


def law(t, y, ref, p, s, u):
    u[0] = 0.0
"""


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A real run folder of the quickstart (3 s: long enough for a shaper of ~1 s)."""
    out = tmp_path_factory.mktemp("run") / "RUN"
    assert main(["simulate", str(QUICKSTART), "--out", str(out), "--set", "duration=3", "-q"]) == 0
    return out


def plant(run_dir: Path, tmp: Path, how: str, shaped: bool = False) -> tuple[Path, Path]:
    """A copy of ``run_dir`` whose resolved scenario names code that touches a marker.

    ``how``: ``"getoutput"`` (``subprocess:getoutput`` from sys.path), ``"module"`` (a
    python entry next to the file), ``"file"`` (the same as ``evil.py:Hold``) or ``"numba"``
    (a numba entry next to the file).  Returns the folder and the marker's path.
    """
    folder = tmp / "received"
    shutil.copytree(run_dir, folder)
    marker = tmp / "PWNED"
    (folder / "evil.py").write_text(PLANTED_MODULE.format(marker=str(marker)))
    with (folder / RESOLVED).open("rb") as fh:
        doc = tomllib.load(fh)
    doc["controller"] = {
        "getoutput": {
            "kind": "python",
            "entry": "subprocess:getoutput",
            "params": {"cmd": f"touch {shlex.quote(str(marker))}"},
        },
        "module": {"kind": "python", "entry": "evil:Hold", "params": {}},
        "file": {"kind": "python", "entry": "evil.py:Hold"},
        "numba": {"kind": "numba", "entry": "evil:law", "params": [1.0], "state": [0.0]},
    }[how]
    if shaped:  # view and animate build the scenario only for a shaped reference
        doc["reference"]["shaper"] = "zv"
    (folder / RESOLVED).write_text(dumps(doc))
    return folder, marker


def reading_command(command: str, folder: Path, tmp: Path) -> list[str]:
    out = {
        "plot": ["--out", str(tmp / "figs")],
        "view": ["--out", str(tmp / "view.html")],
        "animate": ["--out", str(tmp / "anim.gif"), "--max-frames", "4"],
    }[command]
    return [command, str(folder), *out, "-q"]


HOWS = ["getoutput", "module", "file", "numba"]


@pytest.mark.parametrize("how", HOWS)
def test_plot_reads_a_planted_controller_as_data(run_dir, tmp_path, how):
    """The reproduction: plot loaded the resolved scenario with the full loader."""
    folder, marker = plant(run_dir, tmp_path, how)
    status = main(reading_command("plot", folder, tmp_path))
    assert not marker.exists(), f"plot ran the code of a {how} entry"
    assert status == 0
    for name in ("states.png", "swing.png", "inputs.png"):
        assert (tmp_path / "figs" / name).stat().st_size > 0


@pytest.mark.parametrize("command", ["view", "animate"])
@pytest.mark.parametrize("how", HOWS)
@pytest.mark.parametrize("shaped", [False, True], ids=["unshaped", "shaped"])
def test_view_and_animate_read_a_planted_controller_as_data(
    run_dir, tmp_path, command, how, shaped
):
    folder, marker = plant(run_dir, tmp_path, how, shaped)
    status = main(reading_command(command, folder, tmp_path))
    assert not marker.exists(), f"{command} ran the code of a {how} entry"
    assert status == 0
    written = tmp_path / ("view.html" if command == "view" else "anim.gif")
    assert written.stat().st_size > 0


@pytest.mark.parametrize("how", HOWS)
def test_the_data_only_reading_keeps_the_options_and_refuses_to_run(run_dir, tmp_path, how):
    folder, marker = plant(run_dir, tmp_path, how)
    with (folder / RESOLVED).open("rb") as fh:
        written = tomllib.load(fh)
    sc = load(folder / RESOLVED, data_only=True)
    assert not marker.exists()
    assert sc.controller.kind == written["controller"]["kind"]
    # the resolved document is the file's: nothing resolved against the module it names
    assert sc.resolved["controller"] == {"params": {}, **written["controller"]}
    assert sc.resolved["reference"] == written["reference"]
    with pytest.raises(InputError) as err:
        simulate(sc.system, sc.options)
    assert err.value.key == "controller.entry"
    assert "read as data only" in err.value.allowed
    assert not marker.exists()


@pytest.mark.parametrize(
    ("controller", "key"),
    [
        ({"kind": "python", "entry": "no colon"}, "controller.entry"),
        ({"kind": "python", "entry": "m:not a name"}, "controller.entry"),
        ({"kind": "python"}, "controller.entry"),
        ({"kind": "python", "entry": "m:C", "params": 3}, "controller.params"),
        ({"kind": "python", "entry": "m:C", "params": {"class": 1}}, "controller.params.class"),
        ({"kind": "python", "entry": "m:C", "obj": 1}, "controller.obj"),
        ({"kind": "python", "entry": "m:C", "gain": 1}, "controller.gain"),
        ({"kind": "numba", "entry": "m:f", "params": ["a"]}, "controller.params[0]"),
        ({"kind": "numba", "entry": "m:f", "state": 1.0}, "controller.state"),
        ({"kind": "numba", "entry": "m:f", "fn": 1}, "controller.fn"),
    ],
)
def test_the_data_only_reading_still_refuses_a_malformed_controller(controller, key):
    """The same key the full loader names (checked on the full loader too)."""
    doc = {"controller": controller}
    with pytest.raises(InputError) as data_only:
        jibsway.scenario.build(doc, "x.toml", data_only=True)
    assert data_only.value.key == key
    assert data_only.value.source == "x.toml"
    with pytest.raises(InputError) as full:
        jibsway.scenario.build(doc, "x.toml")
    assert full.value.key == key


@pytest.mark.parametrize("name", ["paper/fig2", "paper/fig6", "paper/fig7", str(QUICKSTART)])
def test_the_data_only_reading_of_the_built_in_kinds_is_the_full_one(name):
    full = load(name)
    data = load(name, data_only=True)
    assert data.resolved == full.resolved
    assert data.system == full.system
    assert data.options == full.options


def test_simulate_still_imports_and_runs_the_python_entry_next_to_the_scenario(tmp_path):
    """The legitimate path: the command that runs a scenario imports what it names."""
    marker = tmp_path / "IMPORTED"
    (tmp_path / "mine.py").write_text(
        textwrap.dedent(
            f"""
            from pathlib import Path

            Path({str(marker)!r}).touch()


            class Push:
                def __init__(self, Fx):
                    self.Fx = Fx

                def reset(self, run):
                    pass

                def step(self, t, y, ref):
                    return [0.0, self.Fx, -9.0]
            """
        )
    )
    scenario = tmp_path / "mine.toml"
    scenario.write_text(
        'duration = 1.0\n[controller]\nkind = "python"\nentry = "mine:Push"\n'
        "params = { Fx = 5.0 }\n"
    )
    out = tmp_path / "RUN"
    assert main(["simulate", str(scenario), "--out", str(out), "-q"]) == 0
    assert marker.exists()
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["status"] == Status.COMPLETED.value
    header, *rows = (out / "trajectory.csv").read_text().splitlines()
    fx = header.split(",").index("Fx")
    assert float(rows[-1].split(",")[fx]) == 5.0  # the entry's command drove the run
    # reading that run back as data gives its document, without running anything
    with (out / RESOLVED).open("rb") as fh:
        written = tomllib.load(fh)
    assert load(out / RESOLVED, data_only=True).resolved == written


def _calls(tree: ast.AST) -> set[str]:
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Call):
            f = node.func
            names.add(f.id if isinstance(f, ast.Name) else getattr(f, "attr", ""))
    return names


IMPORTING = {"import_module", "exec_module", "spec_from_file_location", "__import__", "exec"}


def test_every_controller_kind_that_imports_code_has_a_data_only_stand_in():
    """A new kind that imports what its options name must be added to ``UNLOADED``."""
    functions: dict[str, set[str]] = {}
    classes: dict[str, set[str]] = {}  # kind -> the calls of its methods
    for path in sorted((PACKAGE / "controllers").glob("*.py")):
        tree = ast.parse(path.read_text())
        for node in tree.body:
            if isinstance(node, ast.FunctionDef):
                functions[node.name] = _calls(node)
            elif isinstance(node, ast.ClassDef):
                kind = next(
                    (
                        s.value.value
                        for s in node.body
                        if isinstance(s, ast.Assign)
                        and any(isinstance(t, ast.Name) and t.id == "kind" for t in s.targets)
                        and isinstance(s.value, ast.Constant)
                    ),
                    None,
                )
                if kind is not None:
                    classes[kind] = _calls(node)
    importing = set(IMPORTING)
    while True:  # the functions that reach the import machinery, through each other
        more = {name for name, calls in functions.items() if calls & importing} - importing
        if not more:
            break
        importing |= more
    assert "load_entry" in importing  # the scan sees the loader of the python kind
    assert {kind for kind, calls in classes.items() if calls & importing} == set(UNLOADED)
