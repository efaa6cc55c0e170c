"""One fuzz harness for every subcommand: its arguments and every file it reads.

Each subcommand is one :class:`Command` entry in :data:`COMMANDS`: a hypothesis strategy
that draws a :class:`Case` (files to lay in a sandbox, and the argument list) and what a
completed case leaves under ``--out``.  Every case, whatever the command, must:

* exit 0 (completed: the expected outputs, the completion marker where the command writes a
  folder, no temporary folder left) or 2 (refused: exactly one line ``jibsway: error:``),
  never a traceback, another status, or a hang past :data:`BOUND` seconds;
* write nothing outside ``--out``: the sandbox holds the same paths as before, apart from
  ``--out`` (which sits at ``SANDBOX/a/b/out``, so an escape by ``../`` lands where the check
  sees it, and absolute names point into the sandbox too).

A new subcommand is one more entry: a strategy for its arguments and spec files, and its
outputs.  ``test_fuzz.py`` fuzzes simulate's scenario documents in depth; this file adds
simulate's arguments and files, and every other command.

Entries that are not subcommands run through their own ``call``, which turns an
:class:`~jibsway.errors.InputError` into exit 2 and its one line: ``set`` (hostile ``--set``
values alone, most refused before anything is compiled), ``api`` (``jibsway.load`` and
``jibsway.simulate`` with numpy scalars and out-of-range values), ``gym-step`` (actions into
one environment), ``gym-make`` (``gymnasium.make`` keywords) and ``fmu`` (the exported FMU's
slave, exec'd as tests/test_interop_fmu.py does; a step still running after 5 s fails).
Every command's inputs draw from :data:`BEYOND` (numbers past the float range, TOML's 64-bit
integers, Python's integer-string limit), :data:`DEEP` (nesting), :data:`CONTROL` and
:data:`REPLAYS`.  At ``JIBSWAY_FUZZ_CASES=300`` the entries' ``examples`` add up to 5,870
cases (fewer run where a strategy has fewer distinct cases: ``defaults``); the counts and
seconds per command are printed at the end of the module's run.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import shutil
import time
import warnings
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st
from hypothesis.control import currently_in_test_context

from jibsway.cli import main
from jibsway.errors import InputError, JibswayWarning
from jibsway.output import COMPLETE_MARKER, LOCK_FILE, STAGE_TAG

SCALE = int(os.environ.get("JIBSWAY_FUZZ_CASES", "300")) / 300
BOUND = 300.0
"""Seconds a case may take: more is a hang (a bound at least 10x what the slowest case, a
reproduce or a first compile, needs on an idle machine; never a speed check)."""
OUT = "a/b/out"
COUNTS: Counter[str] = Counter()
SECONDS: Counter[str] = Counter()

pytestmark = pytest.mark.timeout(900)

# ---------------------------------------- cases


@dataclass(frozen=True)
class Special:
    """A file that is not plain bytes: ``loop``, ``fifo``, ``dir``, ``zero`` (a link to
    /dev/zero), ``link:TARGET`` (a symbolic link)."""

    kind: str


@dataclass(frozen=True)
class Case:
    """Files to lay in the sandbox (relative name -> content) and the arguments.

    In arguments and file contents, ``{S}`` is the sandbox and ``{OUT}`` the output path.
    """

    files: dict[str, str | bytes | Special | Callable[[], bytes]] = field(default_factory=dict)
    argv: tuple[str, ...] = ()
    kwargs: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Command:
    """One subcommand under fuzz.

    Attributes
    ----------
    name
        The subcommand (and the test's id).
    case
        Strategy of :class:`Case`.
    outputs
        Paths under ``--out`` that a completed case has.
    examples
        Cases per CI run (at ``JIBSWAY_FUZZ_CASES=300``).
    out
        ``"dir"`` (a folder the command owns: marker expected), ``"file"`` (``--out`` names
        one file), ``"annotate"`` (files added to a folder) or ``"none"``.
    call
        Runs a case: ``(case, sandbox) -> (exit status, stderr)``; the command line by default.
    always
        Cases run every time besides the drawn ones (a completing one, where drawn cases
        would rarely complete because completing is slow).
    """

    name: str
    case: st.SearchStrategy[Case]
    outputs: tuple[str, ...] = ()
    examples: int = 100
    out: str = "dir"
    call: Callable[[Case, Path], tuple[int, str]] | None = None
    always: tuple[Case, ...] = ()


def _fill(text: str, sandbox: Path) -> str:
    return text.replace("{S}", str(sandbox)).replace("{OUT}", str(sandbox / OUT))


def lay(case: Case, sandbox: Path) -> None:
    for name, content in case.files.items():
        if callable(content):  # made once per session, after the kernels are compiled
            content = content()
        path = sandbox / name
        path.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(content, Special):
            if content.kind == "loop":
                path.symlink_to(path.name)
            elif content.kind == "fifo":
                os.mkfifo(path)
            elif content.kind == "dir":
                path.mkdir(exist_ok=True)
            elif content.kind == "zero":
                path.symlink_to("/dev/zero")
            elif content.kind.startswith("link:"):
                path.symlink_to(_fill(content.kind[5:], sandbox))
        elif isinstance(content, bytes):
            path.write_bytes(content)
        else:
            path.write_text(_fill(content, sandbox))


def run_cli(case: Case, sandbox: Path) -> tuple[int, str]:
    argv = [_fill(a, sandbox) for a in case.argv]
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            code = main(argv)
        except SystemExit as stop:  # argparse's usage errors
            code = int(stop.code or 0)
    return code, err.getvalue()


def snapshot(root: Path) -> set[str]:
    out: set[str] = set()
    for dirpath, dirnames, filenames in os.walk(root):
        for n in (*dirnames, *filenames):
            out.add(os.path.relpath(os.path.join(dirpath, n), root))
    return out


def check(cmd: Command, case: Case, sandbox: Path) -> None:
    before = snapshot(sandbox)
    started = time.monotonic()
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        code, err = (cmd.call or run_cli)(case, sandbox)
    took = time.monotonic() - started
    foreign = [w for w in seen if not issubclass(w.category, JibswayWarning)]
    assert not foreign, [str(w.message) for w in foreign]
    if currently_in_test_context():
        event(f"{cmd.name}: exit {code}")
    COUNTS[cmd.name] += 1
    COUNTS[f"{cmd.name} exit {code}"] += 1
    SECONDS[cmd.name] += took
    SECONDS[f"{cmd.name} exit {code}"] += took
    assert took < BOUND, f"took {took:.1f} s"
    assert "Traceback" not in err, err
    lines = err.strip().splitlines()
    if code == 2:
        assert len(lines) == 1 and lines[0].startswith("jibsway: error: "), err
    else:
        assert code == 0, (code, err)
        assert all(ln.startswith("jibsway: ") for ln in lines), err
        assert not any(ln.startswith("jibsway: error") for ln in lines), err
    out = _out_path(case, sandbox)
    rel = os.path.relpath(out, sandbox)
    after = snapshot(sandbox)
    ancestors = {str(Path(rel).parents[i]) for i in range(len(Path(rel).parents) - 1)}
    new = {p for p in after - before if not (p == rel or p.startswith(rel + "/"))}
    new -= ancestors  # the folders that hold --out
    assert not new, f"written outside --out: {sorted(new)[:5]}"
    assert not [p for p in after if STAGE_TAG in p or "/.jibsway-" in p], "temporary left"
    if code == 0 and cmd.out in ("dir", "annotate"):
        for name in cmd.outputs:
            assert (out / name).exists(), name
        if cmd.out == "dir":
            assert (out / COMPLETE_MARKER).is_file()
    if code == 0 and cmd.out == "file":
        assert out.is_file() and out.stat().st_size > 0
        assert not (out.parent / LOCK_FILE).exists(), "a file writer left its lock behind"
    if code == 2 and cmd.out == "dir" and rel not in before:
        assert not (out / COMPLETE_MARKER).exists()
        assert not out.exists() or {p.name for p in out.iterdir()} <= {LOCK_FILE, "parts"}


def _out_path(case: Case, sandbox: Path) -> Path:
    argv = list(case.argv)
    value = argv[argv.index("--out") + 1] if "--out" in argv[:-1] else "{OUT}"
    return Path(os.path.normpath(_fill(value, sandbox)))


# ---------------------------------------- shared strategies

BEYOND = ["9" * 400, "-" + "9" * 5000, "1e308", "-1.7976931348623157e308", "5e-324",
          "18446744073709551616", "9223372036854775808", "0x" + "f" * 300]  # fmt: skip
"""Numbers beyond the float range, TOML's 64-bit integers or Python's integer-string
limit, and the float range's edges (a later product or count can overflow)."""
DEEP = ["[" * 40 + "]" * 40, "[" * 3000 + "]" * 3000, "{a=" * 40 + "1" + "}" * 40,
        "{a=" * 900 + "1" + "}" * 900, "[{a=[" * 200 + "]}]" * 200]  # fmt: skip
"""Arrays and tables nested past any scenario's depth, and past Python's stack."""
CONTROL = ["2\nbogus=1", "2\r", "2\x00", '"a\nb"', "[1,\n2]", "2\x1b[0m", "2\x7f"]
"""``--set`` values with a control character (a newline used to end the value there)."""
NUMBERS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(-(10**20), 10**20).map(str),
    st.sampled_from(["nan", "inf", "-inf", "1e400", "-0", "", "abc", "0x10", "1_0", " 1"]),
    st.sampled_from(BEYOND),
)
TEXT = st.text(
    st.characters(blacklist_categories=["Cs"]), max_size=20
)  # any text, NUL and controls included
HOSTILE_NAMES = st.sampled_from(
    ["..", ".", "../../x", "../../../escaped", "{S}/abs", "/tmp", "a/b", "a\\b", "nul", "CON",
     "x\x00y", "\n", " ", "é", "x" * 300, "ok", "pd", "rasmc (tuned)", ".hidden", "c:x"]
)  # fmt: skip
FILE_KINDS = st.sampled_from(["missing", "loop", "fifo", "dir", "zero", "empty", "binary"])


def special(kind: str) -> str | bytes | Special | None:
    return {
        "missing": None,
        "loop": Special("loop"),
        "fifo": Special("fifo"),
        "dir": Special("dir"),
        "zero": Special("zero"),
        "empty": "",
        "binary": b"\xff\xfe\x00\x01 = [",
    }[kind]


def toml_scalar(draw: st.DrawFn) -> str:
    return draw(
        st.one_of(
            NUMBERS,
            st.sampled_from(['"pd"', '"rasmc"', "true", "[]", "{}", '"x"', "[1, 2]", "0.02"]),
            st.sampled_from(DEEP),
        )
    )


SCENARIO_KEYS = ["duration", "dt", "plant.m", "initial.l", "controller.kind", "sensor.delay",
                 "reference.x.target", "limits.l_max", "bogus", "wind.mean"]  # fmt: skip


@st.composite
def scenario_text(draw: st.DrawFn, duration: str = "0.02") -> str:
    lines = [f"duration = {duration}"]
    for key in draw(st.lists(st.sampled_from(SCENARIO_KEYS), max_size=2, unique=True)):
        table, _, leaf = key.rpartition(".")
        value = toml_scalar(draw)
        lines.append(f"[{table}]\n{leaf} = {value}" if table else f"{leaf} = {value}")
    scalars = [ln for ln in lines if "[" not in ln.split("=")[0]]
    tables = [ln for ln in lines if ln not in scalars]
    return "\n".join(scalars + tables) + "\n"


@st.composite
def input_file(draw: st.DrawFn, good: st.SearchStrategy[str]) -> str | bytes | Special | None:
    """A file a command reads: usually a drawn document, sometimes a hostile kind."""
    if draw(st.integers(0, 5)) == 0:
        return special(draw(FILE_KINDS))
    return draw(good)


def with_file(files: dict[str, Any], name: str, content: Any) -> dict[str, Any]:
    if content is not None:
        files[name] = content
    return files


# ---------------------------------------- simulate


@st.composite
def simulate_case(draw: st.DrawFn) -> Case:
    files = with_file({}, "s.toml", draw(input_file(scenario_text())))
    argv = ["simulate", "{S}/s.toml", "--out", "{OUT}", "-q"]
    for _ in range(draw(st.integers(0, 2))):
        hostile = draw(st.integers(0, 4)) == 0
        value = draw(st.sampled_from(CONTROL)) if hostile else toml_scalar(draw)
        argv += ["--set", f"{draw(st.sampled_from(SCENARIO_KEYS))}={value}"]
    argv += draw(st.sampled_from([["--no-view"], [], ["--no-view", "--bogus"]]))
    if draw(st.booleans()):  # a replay file next to the scenario
        replay = draw(input_file(REPLAYS))
        files = with_file(files, "d.csv", replay)
        argv += ["--set", 'controller={kind="replay", file="d.csv"}']
    return Case(files, tuple(argv))


REPLAY_OK = "t,T,Fx,Fl\n0,0,0,-9.8\n"
REPLAYS = st.sampled_from(
    [REPLAY_OK, "t,T\n", "t,T,Fx,Fl\nx\n", b"\xef\xbb\xbf" + REPLAY_OK.encode(),
     REPLAY_OK.encode("utf-16"), REPLAY_OK.encode("utf-32"),
     (REPLAY_OK + "# \xe9\n").encode("latin-1"),
     REPLAY_OK.replace("\n", "\r"), REPLAY_OK.replace("\n", "\r\n"),
     "t,T,Fx,Fl\n0,0,0," + "1" * 131_073 + "\n", 't,T,Fx,Fl\n0,0,0,"' + "1" * 140_000,
     "t,T,Fx,Fl," + ",".join(f"c{i}" for i in range(20_000)) + "\n0,0,0,0\n",
     "t,T,Fx,Fl\n0,0,0," + "9" * 400 + "\n", "t,T,Fx,Fl\n0,0,0,1e309\n", "t,T,Fx,Fl\n\x00\n"]
)  # fmt: skip
"""Replay CSVs: good, with a byte-order mark or other line ends, in another encoding, a
field over the csv module's limit, an open quote, a wide header, numbers out of range."""

# ---------------------------------------- sweep


@st.composite
def controller_entry(draw: st.DrawFn, hostile: bool) -> str:
    kinds = ['"magic"', "3", '""', '"lqr"'] if hostile else ['"pd"', '"none"']
    kind = draw(st.sampled_from(kinds))
    if draw(st.booleans()):
        return kind
    name = draw(HOSTILE_NAMES) if hostile else draw(st.sampled_from(["ok", "pd-2", "a (b)"]))
    name = name.replace("\\", "\\\\").replace('"', '\\"')
    name = name.encode("unicode_escape").decode("ascii") if "\x00" in name else name
    return f'{{ name = "{name}", kind = {kind} }}'


VARY = st.sampled_from([
    "", '"plant.m" = { uniform = [0.5, 1.5] }', '"plant.m" = { grid = [0.5, 1.0] }',
    '"plant.m" = { uniform = [nan, 1] }', '"plant.m" = { normal = [1, -1] }',
    '"plant.m" = { choice = [1, "x"] }', '"plant.m" = 3', '"bogus.key" = { grid = [1] }',
    '"duration" = { grid = [0.02, 1e9] }', '"run_id" = { grid = [1] }',
    '"controller.kp" = { grid = [[1,1,1], [2,2,2]] }', '"seed" = { grid = [1] }',
])  # fmt: skip
ASPECTS = ["base", "spec", "scenario", "controllers", "numbers", "extra", "vary", "workers",
           "scheduler"]  # fmt: skip


@st.composite
def sweep_case(draw: st.DrawFn) -> Case:
    """A small sweep with two of its aspects made hostile (a completing sweep draws
    figures for seconds: the entry's ``always`` case completes, with kept runs)."""
    bad = set(draw(st.lists(st.sampled_from(ASPECTS), min_size=2, max_size=2, unique=True)))
    base = draw(input_file(scenario_text())) if "base" in bad else "duration = 0.02\n"
    scen = "base.toml"
    if "scenario" in bad:
        scen = draw(st.sampled_from(["../x.toml", "{S}/base.toml", "", "missing.toml", 3]))
    scen_text = f'"{scen}"' if isinstance(scen, str) else str(scen)
    n = draw(st.integers(0 if "controllers" in bad else 1, 3))
    entries = [draw(controller_entry("controllers" in bad)) for _ in range(n)]
    if len(set(entries)) < len(entries) and "controllers" not in bad:
        entries = entries[:1]
    lines = [f"scenario = {scen_text}", f"controllers = [{', '.join(entries)}]"]
    numbers = {"samples": "2", "seed": "1", "chunk": "2"}
    if "numbers" in bad:  # hostile, or small: a valid 10^6-run sweep is work, not a hang
        key = draw(st.sampled_from(sorted(numbers)))
        numbers[key] = draw(
            st.one_of(st.integers(-3, 4).map(str), NUMBERS, st.just("true")).filter(
                lambda v: key != "samples" or not v.strip().isdigit() or not 4 < int(v) <= 10**7
            )
        )
    lines += [f"{k} = {v}" for k, v in numbers.items()]
    if "extra" in bad:
        lines.append(draw(st.sampled_from(["description = 3", "bogus = 1", "[set]\nseed = 1"])))
    elif draw(st.booleans()):
        lines.append('[set]\n"plant.m" = 2.0')
    vary = draw(VARY) if "vary" in bad else draw(st.sampled_from(["", VARY_OK]))
    text = "\n".join(lines) + "\n" + (f"[vary]\n{vary}\n" if vary else "")
    files = with_file({}, "base.toml", base)
    spec = draw(input_file(st.just(text))) if "spec" in bad else text
    files = with_file(files, "spec.toml", spec)
    argv = ["sweep", "{S}/spec.toml", "--out", "{OUT}", "-q"]
    argv += draw(st.sampled_from([["--no-view"], ["--no-view"], [], ["--fresh", "--no-view"]]))
    if "workers" in bad:
        argv += ["--workers", draw(st.sampled_from(["0", "-1", "100000000", "x", "257", "1"]))]
    if "scheduler" in bad:
        argv += ["--scheduler", draw(SCHEDULERS)]
    return Case(files, tuple(argv))


VARY_OK = '"plant.m" = { uniform = [0.5, 1.5] }'
SWEEP_OK = (
    'scenario = "base.toml"\ncontrollers = ["pd", { name = "b (2)", kind = "none" }]\n'
    f"samples = 2\n[vary]\n{VARY_OK}\n"
)
SCHEDULERS = st.sampled_from(
    ["ucx://127.0.0.1:1", "tcp://127.0.0.1:1", "", "garbage", "tcp://[::1", "inproc://x",
     "tls://127.0.0.1:1", "ws://127.0.0.1:1", "tcp://127.0.0.1:0"]
)  # fmt: skip


# ---------------------------------------- linearize

POINT = ["alpha", "x", "l", "theta1", "theta2", "bogus", "", "x=1"]


@st.composite
def linearize_case(draw: st.DrawFn) -> Case:
    files = with_file({}, "s.toml", draw(input_file(scenario_text("15.0"))))
    argv = ["linearize", "{S}/s.toml", "--out", "{OUT}", "-q"]
    for _ in range(draw(st.integers(0, 3))):
        argv += ["--at", f"{draw(st.sampled_from(POINT))}={draw(NUMBERS)}"]
    if draw(st.booleans()):
        n = draw(st.sampled_from([10, 10, 3, 0, 11]))
        argv += ["--q", ",".join(draw(st.lists(NUMBERS | st.just("1"), min_size=n, max_size=n)))]
    if draw(st.booleans()):
        n = draw(st.sampled_from([3, 3, 2, 4]))
        argv += ["--r", ",".join(draw(st.lists(NUMBERS | st.just("1"), min_size=n, max_size=n)))]
    argv += draw(st.sampled_from([[], ["--order", "paper"], ["--order", "x"], ["--model",
                 "nominal"], ["--friction"], ["--set", "plant.m=2"]]))  # fmt: skip
    return Case(files, tuple(argv))


# ---------------------------------------- run folders (view, plot, animate)

_RUN: dict[str, bytes] = {}


def base_run() -> dict[str, bytes]:
    """The files of one real run folder (simulated once per session)."""
    if not _RUN:
        tmp = Path(os.environ.get("TMPDIR", "/tmp")) / f"jibsway-fuzz-run-{os.getpid()}"
        scen = tmp / "s.toml"
        scen.parent.mkdir(parents=True, exist_ok=True)
        scen.write_text("duration = 0.3\n")
        assert main(["simulate", str(scen), "--out", str(tmp / "r"), "-q", "--no-view"]) == 0
        for name in ("trajectory.csv", "scenario.resolved.toml"):
            _RUN[name] = (tmp / "r" / name).read_bytes()
        shutil.rmtree(tmp, ignore_errors=True)
    return _RUN


MUTATIONS = st.sampled_from(
    ["none", "none", "none", "truncate", "nan", "inf", "header", "shuffle", "empty",
     "no-scenario", "bad-scenario", "scenario-values", "loop", "fifo", "zero", "dir", "10ms",
     "wide-rows", "text-cell", "scenario-deep", "scenario-bigint", "bom", "utf-16",
     "long-field"]
)  # fmt: skip


@st.composite
def run_folder(draw: st.DrawFn, name: str) -> dict[str, Any]:
    run = base_run()
    traj, scen = run["trajectory.csv"], run["scenario.resolved.toml"]
    lines = traj.split(b"\n")
    how = draw(MUTATIONS)
    tname = "trajectory.csv"
    files: dict[str, Any] = {}
    if how == "truncate":
        traj = traj[: draw(st.integers(0, len(traj)))]
    elif how in ("nan", "inf", "text-cell"):
        row = draw(st.integers(1, max(1, len(lines) - 2)))
        cells = lines[row].split(b",")
        cells[draw(st.integers(0, len(cells) - 1))] = {"nan": b"nan", "inf": b"inf"}.get(how, b"x")
        lines[row] = b",".join(cells)
        traj = b"\n".join(lines)
    elif how == "header":
        traj = b"\n".join([b"t,alpha,bogus", *lines[1:]])
    elif how == "shuffle":
        traj = b"\n".join([lines[0], *reversed(lines[1:-1])]) + b"\n"
    elif how == "empty":
        traj = b""
    elif how == "wide-rows":
        traj = b"\n".join([lines[0], *(ln + b",1" for ln in lines[1:3])])
    elif how == "10ms":
        tname = "trajectory_10ms.csv"
    elif how == "no-scenario":
        scen = b""
    elif how == "bad-scenario":
        scen = b"[reference\n"
    elif how == "scenario-values":
        scen = scen.replace(b"target = ", b"target = 1e400 #")
    elif how == "scenario-deep":
        scen = b"x = " + b"[" * 3000 + b"]" * 3000 + b"\n" + scen
    elif how == "scenario-bigint":
        scen = scen.replace(b"target = ", b"target = " + b"9" * 5000 + b" #")
    elif how == "bom":
        traj = b"\xef\xbb\xbf" + traj
    elif how == "utf-16":
        traj = traj.decode().encode("utf-16")
    elif how == "long-field":
        traj = b"\n".join([lines[0], b"1" * 140_000, *lines[1:]])
    if how in ("loop", "fifo", "zero", "dir"):
        files[f"{name}/{tname}"] = Special(how)
    else:
        files[f"{name}/{tname}"] = traj
    if scen:
        files[f"{name}/scenario.resolved.toml"] = scen
    return files


OUT_NAMES = st.sampled_from(
    ["{OUT}/v", "{OUT}/v", "{OUT}/v", "{OUT}/../v", "{OUT}/.v", "{OUT}/nul", "{OUT}", "{OUT}/x/"]
)


@st.composite
def view_case(draw: st.DrawFn, command: str, suffixes: list[str]) -> Case:
    files: dict[str, Any] = {}
    dirs = []
    for i in range(draw(st.integers(1, 3))):
        files.update(draw(run_folder(f"runs/r{i}")))
        dirs.append(draw(st.sampled_from([f"{{S}}/runs/r{i}", "{S}/runs", "{S}/missing"])))
    out = draw(OUT_NAMES) + draw(st.sampled_from(suffixes))
    argv = [command, *dirs, "--out", out, "-q"]
    if command == "view" and draw(st.booleans()):
        argv += ["--title", draw(TEXT)]
    if command == "animate":
        argv += ["--fps", draw(st.sampled_from(["15", "0", "-1", "nan", "inf", "1e308", "x"]))]
        argv += ["--max-frames", draw(st.sampled_from(["2", "3", "1", "0", "-5", "x"]))]
    return Case(files, tuple(argv))


@st.composite
def plot_case(draw: st.DrawFn) -> Case:
    files = draw(run_folder("run"))
    target = draw(st.sampled_from(["{S}/run", "{S}/run", "{S}/missing", "{S}/run/trajectory.csv"]))
    return Case(files, ("plot", target, "--out", "{OUT}", "-q"))


# ---------------------------------------- reproduce, robustness, defaults

DURATIONS = st.sampled_from(
    ["nan", "inf", "-inf", "-1", "0", "1e300", "61", "x", "", "1e-320", "1e-9", "-0"]
)


@st.composite
def reproduce_case(draw: st.DrawFn, command: str) -> Case:
    argv = [command, "--out", "{OUT}", "-q", "--duration", draw(DURATIONS)]
    if draw(st.integers(0, 4)) == 0:
        argv += [draw(st.sampled_from(["--bogus", "--duration", "extra"]))]
    return Case({}, tuple(argv))


@st.composite
def defaults_case(draw: st.DrawFn) -> Case:
    extra = draw(
        st.lists(st.sampled_from(["-q", "--out", "x", "--set", "a=1", "--help"]), max_size=2)
    )
    return Case({}, ("defaults", *[e for e in extra if e != "--help"]))


# ---------------------------------------- the gym environment


@st.composite
def gym_case(draw: st.DrawFn) -> Case:
    import numpy as np

    files: dict[str, Any] = {}
    kind = draw(st.sampled_from(["none", "none", "file", "dict", "bad-type"]))
    scenario: Any = None
    if kind == "file":
        files = with_file(files, "g.toml", draw(input_file(scenario_text("0.5"))))
        scenario = "{S}/g.toml"
    elif kind == "dict":
        scenario = draw(
            st.sampled_from([{}, {"duration": 0.5}, {"duration": -1}, {"plant": 3}, {"vary": 3}])
        )
    elif kind == "bad-type":
        scenario = draw(st.sampled_from([3, b"x", ["a"]]))
    kw: dict[str, Any] = {"scenario": scenario}
    anything = st.one_of(
        st.none(), st.floats(allow_nan=True, allow_infinity=True), st.integers(-5, 5),
        st.text(max_size=5), st.booleans(), st.lists(st.floats(-10, 10), max_size=4),
    )  # fmt: skip
    for name, values in {
        "base_controller": st.sampled_from([None, "pd", "rasmc", "magic", 3]),
        "control_dt": st.sampled_from([None, 0.01, 0.001, 0.0015, 0.0, -1.0, float("nan"), 1e9]),
        "vary": st.sampled_from([None, {}, {"plant.m": {"uniform": [0.5, 1.5]}}, {"seed": 1}, 3]),
        "reward": st.sampled_from([None, {}, {"swing": 2.0}, {"swing": -1}, {"bogus": 1}, "x"]),
        "action_limit": st.sampled_from([None, [10, 10, 30], [0, 1, 1], [1, 2], "abc"]) | anything,
        "normalize_actions": st.sampled_from([False, True, "yes", 1]),
        "dtype": st.sampled_from([np.float32, np.float64, np.float16, "float32", None, 3]),
        "reseed": st.booleans(),
        "render_mode": st.sampled_from([None, None, "human"]),
    }.items():
        if draw(st.booleans()):
            kw[name] = draw(values)
    return Case(files, (), kw)


def run_gym(case: Case, sandbox: Path) -> tuple[int, str]:
    import numpy as np

    from jibsway.envs.crane_env import TowerCraneEnv

    kw = dict(case.kwargs)
    if isinstance(kw.get("scenario"), str):
        kw["scenario"] = _fill(kw["scenario"], sandbox)
    try:
        env = TowerCraneEnv(**kw)
        env.reset(seed=0)
        env.step(np.zeros(3))
    except InputError as err:
        assert "\n" not in err.line()
        return 2, f"jibsway: error: {err.line()}\n"
    return 0, ""


# ---------------------------------------- spec documents (league, tune, identify)


def small_or_hostile(limit: int) -> st.SearchStrategy[str]:
    """An integer key's value: small, or hostile (a valid large one is work, not a hang)."""
    return st.one_of(st.integers(-3, limit + 1).map(str), NUMBERS, st.just("true")).filter(
        lambda v: not v.strip().isdigit() or not limit < int(v) <= 10**7
    )


@st.composite
def spec_document(draw: st.DrawFn, parts: dict[str, tuple[str, Any]], bad: set[str]) -> str:
    """A TOML spec from ``parts`` (aspect -> (good chunk, strategy of hostile chunks)); the
    aspects in ``bad`` take a hostile chunk.  A chunk is a top-level line, a table starting
    with ``[``, or empty (the key left out)."""
    chunks = [draw(hostile) if name in bad else good for name, (good, hostile) in parts.items()]

    def rank(chunk: str) -> int:  # top-level lines, then a chunk that opens tables, then tables
        lines = chunk.splitlines()
        return 2 if lines[0].startswith("[") else int(any(ln.startswith("[") for ln in lines))

    return "\n".join(sorted((c for c in chunks if c), key=rank)) + "\n"


SPEC_VALUES = st.one_of(
    NUMBERS,
    st.sampled_from(
        ["1979-05-27", "07:32:00", "1979-05-27T07:32:00Z", '"1"', "true", "[1]", "{ a = 1 }",
         "[nan]", '"\\u0000"', "1e-320", "-1e308"]
    ),
)  # fmt: skip
"""A value in a spec: a number, or another TOML type (dates and times included)."""


def formatted(
    template: str, values: st.SearchStrategy[str] = SPEC_VALUES
) -> st.SearchStrategy[str]:
    return values.map(lambda v: template.replace("#", v))


SPEC_SCENARIOS = st.sampled_from(
    ['scenario = "../x.toml"', 'scenario = "{S}/base.toml"', 'scenario = ""', "scenario = 3",
     "", 'scenario = "loop.toml"', 'scenario = "zero.toml"', 'scenario = "/dev/zero"',
     'scenario = "fifo.toml"', 'scenario = "base.toml\\u0000"', 'scenario = "."',
     'scenario = "spec.toml"', 'scenario = "../../../../../../../../etc/passwd"']
)  # fmt: skip
SPEC_SETS = st.one_of(
    formatted('[set]\n"plant.m" = #'),
    st.sampled_from(
        ['[set]\nduration = 1e9', '[set]\n"controller.kind" = "magic"', '[set]\n"../x" = 1',
         "set = 3", '[set]\n"plant.m" = "heavy"', '[set]\n"bogus.key" = 1', '[set]\nseed = -1',
         '[set]\ndt = 0.0015']
    ),
)  # fmt: skip
SPEC_EXTRA = st.sampled_from(["bogus = 1", "description = 3", 'description = "d"', "chunk = 0"])
HELPER_FILES: dict[str, Any] = {"loop.toml": Special("loop"), "zero.toml": Special("zero"),
                                "fifo.toml": Special("fifo")}  # fmt: skip
CLI_SCENARIOS = st.sampled_from(
    ["{S}/base.toml", "{S}/missing.toml", "{S}/loop.toml", "/dev/zero", "{S}", "{S}/fifo.toml",
     "{S}/../x.toml", ""]
)  # fmt: skip
CLI_SETS = st.sampled_from(
    ["plant.m=2", "plant.m=nan", "plant.m=1979-05-27", "duration=-1", "duration=1e9", "bogus=1",
     "=1", "plant.m",
     "controller.kind=magic", "seed=1e400", "vary.x=1", "../x=1", "dt=x",
     *(f"plant.m={v}" for v in (*BEYOND, *DEEP, *CONTROL)), "a" + ".a" * 40 + "=1",
     f"disturbance.parts.{'9' * 5000}=1"]
)  # fmt: skip
PREVIOUS = st.sampled_from(["junk", "empty", "dir", "loop", "zero", "fifo"])


@st.composite
def spec_argv(draw: st.DrawFn, command: str, bad: set[str], flags: tuple[str, ...]) -> list[str]:
    """The command line of a spec command, its flags hostile when ``argv`` is in ``bad``."""
    argv = [command, "{S}/spec.toml", "--out", "{OUT}", "-q"]
    if "argv" not in bad:
        return argv
    for flag in draw(st.lists(st.sampled_from(flags), min_size=1, max_size=2, unique=True)):
        if flag == "--scenario":
            argv += [flag, draw(CLI_SCENARIOS)]
        elif flag == "--set":
            argv += [flag, draw(CLI_SETS)]
        elif flag == "--samples":
            argv += [flag, draw(st.sampled_from(["0", "-1", "1", "x", "1e3", "10000000000"]))]
        elif flag == "--workers":
            argv += [flag, draw(st.sampled_from(["0", "-1", "100000000", "x", "257", "1"]))]
        elif flag == "--scheduler":
            argv += [flag, draw(SCHEDULERS)]
        else:
            argv.append(flag)
    return argv


def previous_output(draw: st.DrawFn, files: dict[str, Any], names: list[str]) -> None:
    """An earlier output folder whose file of ``names`` is hostile (read on a rerun)."""
    name = draw(st.sampled_from(names))
    how = draw(PREVIOUS)
    path = f"{OUT}/{name}"
    files[path] = {
        "junk": b"SQLite format 3\x00" + b"\x07" * 200,
        "empty": b"",
        "dir": Special("dir"),
        "loop": Special("loop"),
        "zero": Special("zero"),
        "fifo": Special("fifo"),
    }[how]


# ---------------------------------------- league

LEAGUE_PARTS: dict[str, tuple[str, Any]] = {
    "scenario": ('scenario = "base.toml"', SPEC_SCENARIOS),
    "controllers": (
        'controllers = ["pd", "none"]',
        st.one_of(
            st.lists(controller_entry(True), max_size=3).map(
                lambda e: f"controllers = [{', '.join(e)}]"
            ),
            st.sampled_from(
                [
                    'controllers = ["pd"]',
                    'controllers = ["pd", "pd"]',
                    "controllers = 3",
                    'controllers = ["pd", { name = "n", kind = "none", set = { duration = 0.03 }}]',
                    'controllers = ["pd", { name = "../../../escaped", kind = "none" }]',
                    'controllers = ["pd", { name = "{S}/abs", kind = "none" }]',
                    'controllers = ["pd", { name = "n", kind = "none", set = 3 }]',
                ]
            ),
        ),
    ),
    "samples": ("samples = 2", formatted("samples = #", small_or_hostile(3))),
    "seed": ("seed = 1", formatted("seed = #")),
    "metrics": (
        'metrics = ["e_s_x_m", "largest_swing_deg"]',
        st.sampled_from(
            [
                "metrics = []",
                'metrics = ["bogus"]',
                'metrics = ["e_s_x_m", "e_s_x_m"]',
                "metrics = 3",
                "metrics = [3]",
                "",
                'metrics = ["reaching_time_s"]',
                'metrics = ["../x"]',
            ]
        ),
    ),
    "cost": (
        "",
        st.one_of(
            formatted("[cost]\ncap = #"),
            formatted("[cost]\nfailed = #"),
            formatted("[cost.weights]\ne_s_x_m = #"),
            formatted("[cost.scale]\nlargest_swing_deg = #"),
            st.sampled_from(
                [
                    "[cost.weights]\nbogus = 1",
                    "[cost]\nbogus = 1",
                    "cost = 3",
                    "[cost.weights]\ne_s_x_m = 0\nlargest_swing_deg = 0",
                    "[cost.weights]\nreaching_time_s = 1",
                    "[cost]\nweights = 3",
                ]
            ),
        ),
    ),
    "bootstrap": (
        "[bootstrap]\nresamples = 100",
        st.one_of(
            formatted("[bootstrap]\nresamples = #", small_or_hostile(1000)),
            formatted("[bootstrap]\nresamples = 100\nlevel = #"),
            formatted("[bootstrap]\nresamples = 100\nseed = #"),
            st.sampled_from(['bootstrap = "x"', "[bootstrap]\nbogus = 1", ""]),
        ),
    ),
    "vary": ("", VARY.map(lambda v: f"[vary]\n{v}" if v else "")),
    "set": ("", SPEC_SETS),
    "extra": ("", SPEC_EXTRA),
}
LEAGUE_OK = (
    'scenario = "base.toml"\ncontrollers = ["pd", { name = "b (2)", kind = "none" }]\n'
    'samples = 2\nmetrics = ["e_s_x_m", "largest_swing_deg", "reaching_time_s"]\n'
    f"[bootstrap]\nresamples = 100\n[vary]\n{VARY_OK}\n"
)


@st.composite
def league_case(draw: st.DrawFn) -> Case:
    """A tiny league with one or two aspects hostile (a completing league draws figures for
    seconds: most drawn cases are refused, the entry's ``always`` case completes)."""
    aspects = [*LEAGUE_PARTS, "base", "spec", "argv", "previous"]
    bad = set(draw(st.lists(st.sampled_from(aspects), min_size=1, max_size=2, unique=True)))
    if bad <= {"vary", "set", "extra", "metrics", "cost", "seed"}:
        bad.add(draw(st.sampled_from(["samples", "controllers", "bootstrap", "spec", "argv"])))
    files: dict[str, Any] = dict(HELPER_FILES)
    base = draw(input_file(scenario_text())) if "base" in bad else "duration = 0.02\n"
    files = with_file(files, "base.toml", base)
    text = draw(spec_document(LEAGUE_PARTS, bad))
    files = with_file(
        files, "spec.toml", draw(input_file(st.just(text))) if "spec" in bad else text
    )
    if "previous" in bad:
        previous_output(
            draw,
            files,
            [
                "sweep.json",
                "parts",
                "league.json",
                "runs.parquet",
                "parts/part-0000000000-2.parquet",
            ],
        )
    flags = ("--scenario", "--set", "--samples", "--workers", "--scheduler", "--fresh")
    return Case(files, tuple(draw(spec_argv("league", bad, flags))))


# ---------------------------------------- tune

TUNE_OK_RANGE = '[tune]\n"controller.kp.0" = { min = 5.0, max = 50.0 }'
TUNE_PARTS: dict[str, tuple[str, Any]] = {
    "scenario": ('scenario = "base.toml"', SPEC_SCENARIOS),
    "controller": (
        'controller = "pd"',
        st.sampled_from(
            [
                'controller = "magic"',
                "controller = 3",
                "",
                'controller = { kind = "pd", name = "../../../escaped" }',
                'controller = { kind = "pd", name = "{S}/abs" }',
                'controller = { kind = "pd", name = "" }',
                'controller = { name = "x" }',
                'controller = { kind = "pd", kp = [1, 2] }',
                'controller = { kind = "pd", set = { duration = -1 } }',
                'controller = "rasmc"',
                'controller = { kind = "pd", bogus = 1 }',
                'controller = { kind = "pd", set = 3 }',
            ]
        ),
    ),
    "trials": ("trials = 1", formatted("trials = #", small_or_hostile(1))),
    "samples": ("samples = 1", formatted("samples = #", small_or_hostile(1))),
    "validation": ("validation = 1", formatted("validation = #", small_or_hostile(1))),
    "seed": ("seed = 1", formatted("seed = #")),
    "sampler": ("", st.sampled_from(['sampler = "cmaes"', 'sampler = "bogus"', "sampler = 3"])),
    "chunk": ("", formatted("chunk = #", small_or_hostile(2))),
    "tune": (
        TUNE_OK_RANGE,
        st.one_of(
            formatted('[tune]\n"controller.kp.0" = { min = #, max = 50.0 }'),
            formatted('[tune]\n"controller.kp.0" = { min = 5.0, max = # }'),
            formatted('[tune]\n"controller.kp.1" = { min = #, max = 50.0, log = true }'),
            st.sampled_from(
                [
                    '[tune]\n"plant.m" = { min = 1.0, max = 2.0 }',
                    '[tune]\n"controller.kind" = { min = 1.0, max = 2.0 }',
                    '[tune]\n"controller.kp.9" = { min = 1.0, max = 2.0 }',
                    '[tune]\n"controller.kp" = { min = 1.0, max = 2.0 }',
                    '[tune]\n"controller.bogus" = { min = 1.0, max = 2.0 }',
                    '[tune]\n"controller.kp.0" = { min = 1.0, max = 2.0, bogus = 1 }',
                    '[tune]\n"controller.kp.0" = { min = 1.0, max = 2.0, log = "yes" }',
                    '[tune]\n"controller.kp.0" = 3',
                    "[tune]",
                    "tune = 3",
                    "",
                    '[tune]\n"controller..kp" = { min = 1.0, max = 2.0 }',
                    '[tune]\n"controller.kp.0" = { min = 50.0, max = 5.0 }',
                    '[tune]\n"controller.kp.0" = { min = -50.0, max = 5.0 }',
                    '[tune.controller.kp]\n"0" = { min = 1.0, max = 2.0 }',
                ]
            ),
        ),
    ),
    "objective": (
        "[objective]\nmetrics = { e_s_x_m = 1.0 }",
        st.one_of(
            formatted("[objective]\nmetrics = { e_s_x_m = # }"),
            formatted("[objective]\nmetrics = { e_s_x_m = 1.0 }\npenalty = #"),
            formatted(
                "[objective]\nmetrics = { e_s_x_m = 1.0 }\nstatistic = #",
                st.sampled_from(
                    [
                        '"p101"',
                        '"p50"',
                        '"pnan"',
                        '"p-1"',
                        '"median"',
                        "3",
                        '"p1e3"',
                        '"mean"',
                        '"p"',
                        '"p100.0"',
                    ]
                ),
            ),
            st.sampled_from(
                [
                    "[objective]\nmetrics = { bogus = 1.0 }",
                    "[objective]\nmetrics = {}",
                    "[objective]\nmetrics = 3",
                    "[objective]\nbogus = 1",
                    "objective = 3",
                    "",
                    '[objective]\nmetrics = { e_s_x_m = "x" }',
                ]
            ),
        ),
    ),
    "vary": (
        "",
        st.one_of(
            VARY.map(lambda v: f"[vary]\n{v}" if v else ""),
            st.just('[vary]\n"controller.kp.0" = { uniform = [5.0, 6.0] }'),
        ),
    ),
    "set": ("", SPEC_SETS),
    "extra": ("", SPEC_EXTRA),
}
TUNE_OK = (
    'scenario = "base.toml"\ncontroller = "pd"\ntrials = 1\nsamples = 1\nvalidation = 1\n'
    f"{TUNE_OK_RANGE}\n[objective]\nmetrics = {{ e_s_x_m = 1.0 }}\n[vary]\n{VARY_OK}\n"
)


@st.composite
def tune_case(draw: st.DrawFn) -> Case:
    """A one-trial study with one or two aspects hostile (mostly refused: a completing study
    takes seconds; the entry's ``always`` case completes)."""
    aspects = [*TUNE_PARTS, "base", "spec", "argv", "previous"]
    bad = set(draw(st.lists(st.sampled_from(aspects), min_size=1, max_size=2, unique=True)))
    if bad <= {"vary", "set", "extra", "seed", "sampler", "chunk"}:
        bad.add(draw(st.sampled_from(["tune", "objective", "controller", "spec", "previous"])))
    files: dict[str, Any] = dict(HELPER_FILES)
    base = draw(input_file(scenario_text())) if "base" in bad else "duration = 0.02\n"
    files = with_file(files, "base.toml", base)
    text = draw(spec_document(TUNE_PARTS, bad))
    files = with_file(
        files, "spec.toml", draw(input_file(st.just(text))) if "spec" in bad else text
    )
    if "previous" in bad:
        previous_output(draw, files, ["study.db", "study.db", "tune.json"])
    flags = ("--scenario", "--set", "--workers", "--scheduler", "--fresh")
    return Case(files, tuple(draw(spec_argv("tune", bad, flags))))


# ---------------------------------------- record and identify

RECORD_SCENARIO = (
    'duration = 0.05\nmode = "sampled"\ncontrol_dt = 0.01\n[controller]\nkind = "pd"\n'
)
_RECORD: dict[str, bytes] = {}


def base_record() -> bytes:
    """A real record of :data:`RECORD_SCENARIO` (recorded once per session)."""
    if not _RECORD:
        tmp = Path(os.environ.get("TMPDIR", "/tmp")) / f"jibsway-fuzz-rec-{os.getpid()}"
        tmp.mkdir(parents=True, exist_ok=True)
        (tmp / "s.toml").write_text(RECORD_SCENARIO)
        assert main(["record", str(tmp / "s.toml"), "--out", str(tmp / "r.csv"), "-q"]) == 0
        _RECORD["csv"] = (tmp / "r.csv").read_bytes()
        shutil.rmtree(tmp, ignore_errors=True)
    return _RECORD["csv"]


@st.composite
def record_text(draw: st.DrawFn) -> bytes:
    """The real record, intact or garbled."""
    text = base_record()
    lines = text.split(b"\n")
    how = draw(
        st.sampled_from(
            ["none", "none", "truncate", "nan", "inf", "text-cell", "header", "shuffle", "empty",
             "one-row", "no-commands", "dup-column", "wide-rows", "huge", "blank-cell", "crlf",
             "bom", "only-header"]
        )
    )  # fmt: skip
    if how == "truncate":
        return text[: draw(st.integers(0, len(text)))]
    if how in ("nan", "inf", "text-cell", "huge", "blank-cell"):
        row = draw(st.integers(1, max(1, len(lines) - 2)))
        cells = lines[row].split(b",")
        value = {"nan": b"nan", "inf": b"inf", "huge": b"1e308", "blank-cell": b""}.get(how, b"x")
        cells[draw(st.integers(0, len(cells) - 1))] = value
        lines[row] = b",".join(cells)
        return b"\n".join(lines)
    if how == "header":
        return b"\n".join([b"t,alpha,bogus", *lines[1:]])
    if how == "shuffle":
        return b"\n".join([lines[0], *reversed(lines[1:-1])]) + b"\n"
    if how == "empty":
        return b""
    if how == "one-row":
        return b"\n".join(lines[:2]) + b"\n"
    if how == "only-header":
        return lines[0] + b"\n"
    if how == "no-commands":
        return b"\n".join(b",".join(ln.split(b",")[:1] + ln.split(b",")[4:]) for ln in lines)
    if how == "dup-column":
        return b"\n".join(ln + b"," + ln.split(b",")[-1] if ln else ln for ln in lines)
    if how == "wide-rows":
        return b"\n".join([lines[0], *(ln + b",1" for ln in lines[1:3])])
    if how == "crlf":
        return text.replace(b"\n", b"\r\n")
    if how == "bom":
        return b"\xef\xbb\xbf" + text
    return text


SIGMA_TARGET = '{ controller = "pd", metric = "e_s_x_m", value = 0.1, sigma = 0.1 }'
IDENTIFY_PARTS: dict[str, tuple[str, Any]] = {
    "scenario": ('scenario = "base.toml"', SPEC_SCENARIOS),
    "starts": ("starts = 1", formatted("starts = #", small_or_hostile(2))),
    "seed": ("", formatted("seed = #")),
    "penalty": ("", formatted("penalty = #")),
    "diff_step": ("", formatted("diff_step = #")),
    "max_nfev": ("max_nfev = 2", formatted("max_nfev = #", small_or_hostile(3))),
    "set": ("", SPEC_SETS),
    "fit": (
        '[fit]\n"plant.m" = [0.3, 3.0]',
        st.one_of(
            formatted('[fit]\n"plant.m" = [#, 3.0]'),
            formatted('[fit]\n"friction.x.f1" = [0.5, #]'),
            st.sampled_from(
                [
                    '[fit]\n"plant.m" = [3.0, 0.3]',
                    '[fit]\n"plant.m" = [2.0, 3.0]',
                    '[fit]\n"controller.kp.0" = [1.0, 100.0]',
                    '[fit]\n"bogus.key" = [1.0, 2.0]',
                    "[fit]\ndt = [0.0005, 0.002]",
                    '[fit]\n"initial.l" = [0.1, 2.0]',
                    "[fit]",
                    "fit = 3",
                    '[fit]\n"plant.m" = [0.3]',
                    '[fit]\n"plant.m" = ["a", "b"]',
                    "[fit]\nmode = [0, 1]",
                    "[fit]\nseed = [0, 10]",
                    '[fit]\n"plant..m" = [0, 1]',
                    '[fit]\n"plant.m" = [0.3, 3.0]\n"plant.M" = [0.1, 1e300]',
                    '[fit]\n"../x" = [0, 1]',
                    '[fit]\n"plant.m" = [true, 3.0]',
                ]
            ),
        ),
    ),
    "data": (
        '[data]\nfiles = ["rec.csv"]',
        st.one_of(
            formatted(
                "[data]\nfiles = [#]",
                st.sampled_from(
                    [
                        '"missing.csv"',
                        '"../../../../../etc/passwd"',
                        '"{S}/rec.csv"',
                        '"loop.csv"',
                        '"zero.csv"',
                        '"fifo.csv"',
                        '"."',
                        '"rec.csv", "rec.csv"',
                        '""',
                        "3",
                        '"/dev/zero"',
                        '"spec.toml"',
                    ]
                ),
            ),
            formatted(
                '[data]\nfiles = ["rec.csv"]\nsignals = [#]',
                st.sampled_from(
                    [
                        '"alpha"',
                        '"bogus"',
                        '"alpha", "alpha"',
                        "",
                        "3",
                        '"T"',
                        '"theta1", "x"',
                        '"alpha_dot"',
                    ]
                ),
            ),
            formatted(
                '[data]\nfiles = ["rec.csv"]\nhorizons = [#]',
                st.sampled_from(
                    ["1.0", "0.5, 1.0", "1.0, 0.5", "0", "0.5", "nan, 1", "", '"x"', "1e-300, 1.0"]
                ),
            ),
            formatted('[data]\nfiles = ["rec.csv"]\nnoise = { alpha = # }'),
            st.sampled_from(
                [
                    "data = 3",
                    "[data]",
                    '[data]\nfiles = ["rec.csv"]\nbogus = 1',
                    '[data]\nfiles = ["rec.csv"]\nnoise = { bogus = 1.0 }',
                    '[data]\nfiles = ["rec.csv"]\nnoise = 3',
                    "",
                    'controllers = ["pd"]\n[[targets]]\n' + SIGMA_TARGET[2:-2].replace(", ", "\n"),
                    f'controllers = ["pd"]\ntargets = [{SIGMA_TARGET}]',
                    'controllers = ["pd", "none"]\ntargets = [{ ratio = ["pd", "none"], '
                    'metric = "e_s_x_m", value = 1.0, sigma = 0.1 }]',
                    'controllers = ["pd"]\ntargets = [{ controller = "lqr", metric = "e_s_x_m", '
                    "value = 0.1, sigma = 0.1 }]",
                    'controllers = ["pd"]\ntargets = [{ controller = "pd", metric = "bogus", '
                    "value = 0.1, sigma = 0.1 }]",
                    'controllers = ["pd"]\ntargets = [{ controller = "pd", metric = "e_s_x_m", '
                    "value = nan, sigma = 0 }]",
                    'controllers = ["pd"]\ntargets = [{ controller = "pd", metric = "e_s_x_m", '
                    'value = 0.1, sigma = 0.1, scenario = "../../x.toml" }]',
                    'controllers = ["pd"]\ntargets = [{ controller = "pd", metric = "e_s_x_m", '
                    'value = 0.1, sigma = 0.1, scenario = "zero.toml" }]',
                    'controllers = ["pd"]\ntargets = 3',
                    "targets = []",
                    '[data]\nfiles = ["rec.csv"]\n[[targets]]\ncontroller = "pd"',
                ]
            ),
        ),
    ),
    "extra": ("", st.sampled_from(["bogus = 1", "description = 3", 'controllers = ["pd"]'])),
}
IDENTIFY_OK = (
    'scenario = "base.toml"\nstarts = 1\nmax_nfev = 2\n[fit]\n"plant.m" = [0.3, 3.0]\n'
    '[data]\nfiles = ["rec.csv"]\n'
)


@st.composite
def identify_case(draw: st.DrawFn) -> Case:
    """A fit of a 0.05 s record with one or two aspects hostile."""
    aspects = [*IDENTIFY_PARTS, "base", "spec", "record", "argv"]
    bad = set(draw(st.lists(st.sampled_from(aspects), min_size=1, max_size=2, unique=True)))
    files: dict[str, Any] = dict(HELPER_FILES)
    files.update({"loop.csv": Special("loop"), "zero.csv": Special("zero"),
                  "fifo.csv": Special("fifo")})  # fmt: skip
    good_base = st.just(RECORD_SCENARIO)
    files = with_file(
        files, "base.toml", draw(input_file(good_base)) if "base" in bad else RECORD_SCENARIO
    )
    rec = draw(input_file(record_text())) if "record" in bad else base_record()
    files = with_file(files, "rec.csv", rec)
    text = draw(spec_document(IDENTIFY_PARTS, bad))
    files = with_file(
        files, "spec.toml", draw(input_file(st.just(text))) if "spec" in bad else text
    )
    argv = ["identify", "{S}/spec.toml", "--out", "{OUT}", "-q"]
    if "argv" in bad:
        if draw(st.booleans()):
            argv += ["--scenario", draw(CLI_SCENARIOS)]
        else:
            argv += ["--workers", draw(st.sampled_from(["0", "-1", "100000000", "x", "1"]))]
    return Case(files, tuple(argv))


FILE_OUTS = st.sampled_from(
    ["{OUT}/r", "{OUT}/r", "{OUT}/../r", "{OUT}/.r", "{OUT}/nul", "{OUT}", "{OUT}/x/",
     "{OUT}/../../../r", "{S}/a/b/out/r"]
)  # fmt: skip


@st.composite
def record_case(draw: st.DrawFn) -> Case:
    scenarios = st.one_of(st.just(RECORD_SCENARIO), st.just("duration = 0.05\n"), scenario_text())
    files = with_file(dict(HELPER_FILES), "s.toml", draw(input_file(scenarios)))
    scen = draw(st.sampled_from(["{S}/s.toml"] * 4 + ["{S}/loop.toml", "/dev/zero", "{S}"]))
    out = draw(FILE_OUTS) + draw(st.sampled_from([".csv", ".csv", ".csv", ".txt", ""]))
    argv = ["record", scen, "--out", out, "-q"]
    options = {
        "--duration": st.sampled_from(["0.05", "0.03", "nan", "inf", "-1", "0", "1e300",
                                       "x", "", "1e-320", "-0", "1e-9"]),
        "--every": st.sampled_from(["0.01", "0.001", "0.0015", "0", "-1", "nan", "inf",
                                    "1e300", "x", "1e-320", "0.02"]),
        "--noise": st.sampled_from(["0", "1e-4", "-1", "nan", "inf", "1e308", "x"]),
        "--signals": st.sampled_from(["alpha,x", "", "bogus", "alpha,alpha", "T", ",", "t",
                                      "alpha_dot", "x,,l"]),
        "--seed": st.sampled_from(["0", "-1", "1e3", "x", "18446744073709551616", "3"]),
        "--set": CLI_SETS,
    }  # fmt: skip
    for flag in draw(st.lists(st.sampled_from(sorted(options)), max_size=3, unique=True)):
        argv += [flag, draw(options[flag])]
    out_folder(draw, files)
    return Case(files, tuple(argv))


def out_folder(draw: st.DrawFn, files: dict[str, Any]) -> None:
    """The folder of a file command's ``--out``: usually there, sometimes missing, a link
    loop, a link to /dev/zero or a file (the command must not create it silently)."""
    kind = draw(st.sampled_from(["dir", "dir", "dir", "dir", "missing", "loop", "zero", "file"]))
    if kind != "missing":
        files[OUT] = "not a folder" if kind == "file" else Special(kind)


@st.composite
def export_fmu_case(draw: st.DrawFn) -> Case:
    files = with_file(dict(HELPER_FILES), "s.toml", draw(input_file(scenario_text())))
    scen = draw(st.sampled_from(["{S}/s.toml"] * 4 + ["{S}/loop.toml", "/dev/zero", "{S}"]))
    out = draw(FILE_OUTS) + draw(st.sampled_from([".fmu", ".fmu", ".zip", ""]))
    argv = ["export-fmu", scen, "--out", out, "-q"]
    for _ in range(draw(st.integers(0, 2))):
        argv += ["--set", draw(st.one_of(CLI_SETS, st.sampled_from(
            ["sensor.delay=0.01", "limits.rate=[1,1,1]", "wind.mean=3", "mode=sampled",
             "controller.kind=magic", "dt=1e-9", "dt=10"])))]  # fmt: skip
    out_folder(draw, files)
    return Case(files, tuple(argv))


# ---------------------------------------- --set values alone (cheap: refused before a run)


@st.composite
def set_case(draw: st.DrawFn) -> Case:
    """simulate with hostile ``--set`` values only: most are refused before anything is
    compiled or run, so these cases are many."""
    argv = ["simulate", "{S}/s.toml", "--out", "{OUT}", "-q", "--no-view"]
    values = st.one_of(
        st.sampled_from([*BEYOND, *DEEP, *CONTROL]),
        NUMBERS,
        st.text(st.characters(blacklist_categories=["Cs"]), max_size=8),
    )
    keys = st.one_of(
        st.sampled_from(SCENARIO_KEYS),
        st.sampled_from(["a" + ".a" * 40, f"disturbance.parts.{'9' * 5000}", "plant.'m'",
                         '"plant".m', "plant . m", "plant.\\nm", "x" * 10_000]),
    )  # fmt: skip
    for _ in range(draw(st.integers(1, 3))):
        argv += ["--set", f"{draw(keys)}={draw(values)}"]
    return Case({"s.toml": "duration = 0.02\n"}, tuple(argv))


# ---------------------------------------- the Python API (jibsway.load, jibsway.simulate)


def numpy_values() -> st.SearchStrategy[Any]:
    """A value an API user passes: numpy scalars of every kind, arrays, out-of-range and
    nested Python values."""
    import numpy as np

    kinds = [np.float16, np.float32, np.float64, np.longdouble, np.int8, np.int16,
             np.int32, np.int64, np.uint8, np.uint16, np.uint32, np.uint64, np.bool_,
             np.complex64]  # fmt: skip
    loop: list[Any] = []
    loop.append(loop)
    return st.one_of(
        st.builds(lambda k, x: k(x), st.sampled_from(kinds), st.integers(0, 3)),
        st.sampled_from(
            [
                np.float64("nan"),
                np.float32("inf"),
                np.str_("pd"),
                np.array(0.5),
                np.array([1.0, 2.0, 3.0]),
                np.zeros((2, 2)),
                np.datetime64("2020-01-01"),
                np.array([np.nan]),
                np.int64(-1),
            ]
        ),
        st.sampled_from(
            [
                10**400,
                -(10**4000),
                1e308,
                5e-324,
                loop,
                [[[[0.5]]]] * 2,
                (1, 2, 3),
                {"a": 1},
                {1: 2},
                None,
                b"x",
                object(),
                "2\nbogus=1",
                0.8,
                2,
            ]
        ),
        st.floats(allow_nan=True, allow_infinity=True),
    )


API_KEYS = ["plant.m", "initial.alpha", "seed", "friction.enabled", "duration", "dt",
            "controller.kind", "controller.kp", "sensor.noise.x", "wind.f_max", "bogus",
            "", "a" + ".a" * 40, "plant..m"]  # fmt: skip


class _Steps:
    """A Python controller: its ``step`` returns ``out`` (a good, short, NaN or huge command)."""

    def __init__(self, out: Any) -> None:
        self.out = out

    def reset(self, run: Any) -> None:
        pass

    def step(self, t: float, y: Any, ref: Any) -> Any:
        return self.out


@st.composite
def api_case(draw: st.DrawFn) -> Case:
    import numpy as np

    target = draw(st.sampled_from(["{S}/s.toml"] * 6 + ["paper/fig2", "{S}/missing.toml", "", 3,
                                                       None, b"x", "{S}"]))  # fmt: skip
    kw: dict[str, Any] = {"target": target}
    kind = draw(st.sampled_from(["mapping", "mapping", "mapping", "strings", "bad"]))
    if kind == "mapping":
        pairs = draw(st.lists(st.tuples(st.sampled_from(API_KEYS), numpy_values()), max_size=3))
        kw["overrides"] = dict(pairs)
    elif kind == "strings":
        sets = draw(st.lists(st.one_of(CLI_SETS, st.sampled_from(["plant.m=0.8", 3, None])),
                             max_size=3))  # fmt: skip
        kw["overrides"] = sets
    else:
        kw["overrides"] = draw(st.sampled_from(["plant.m=2", 3, {3: 1}, [b"x"]]))
    if draw(st.booleans()):
        outs = [np.zeros(3), [0.0, 0.0], [np.nan, 0, 0], np.float32([1, 2, 3]), "x", None,
                [1e308, 1e308, 1e308], [10**400, 0, 0]]  # fmt: skip
        kw["controller"] = draw(st.sampled_from([None, "pd", object(), *map(_Steps, outs)]))
    return Case({"s.toml": "duration = 0.02\n"}, (), kw)


def run_api(case: Case, sandbox: Path) -> tuple[int, str]:
    import jibsway

    kw = case.kwargs
    target = kw["target"]
    if isinstance(target, str) and "{S}" in target:
        target = _fill(target, sandbox)
    try:
        scenario = jibsway.load(target, kw["overrides"])
        if "controller" in kw and not (isinstance(target, str) and "paper" in target):
            result = jibsway.simulate(scenario, kw["controller"])
            assert result.status is not None and isinstance(result.message, str)
    except InputError as err:
        assert "\n" not in err.line()
        return 2, f"jibsway: error: {err.line()}\n"
    return 0, ""


# ---------------------------------------- the gym environment: actions, and gymnasium.make

_ENV: dict[str, Any] = {}


def actions() -> st.SearchStrategy[Any]:
    import numpy as np

    finite = st.floats(-1e3, 1e3)
    return st.one_of(
        st.lists(finite, min_size=3, max_size=3).map(np.array),
        st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=0, max_size=5),
        st.sampled_from(
            [
                np.full(3, np.nan),
                np.array([np.inf, 0, 0]),
                np.zeros((3, 1)),
                np.zeros((1, 3)),
                np.zeros(0),
                np.float64(1.0),
                np.zeros(3, np.float32),
                np.zeros(3, np.int64),
                np.ones(3, bool),
                np.zeros(3, complex),
                np.array(["a", "b", "c"]),
                [1e308, -1e308, 1e308],
                [10**400, 0, 0],
                [[0, 0, 0]],
                (0, 0, 0),
                "abc",
                None,
                {"T": 0},
                [None, 0, 0],
                np.full(3, 1e300),
                [np.float32(1), np.int8(2), np.bool_(True)],
            ]
        ),
    )


@st.composite
def gym_step_case(draw: st.DrawFn) -> Case:
    return Case({}, (), {"actions": draw(st.lists(actions(), min_size=1, max_size=4))})


def run_gym_step(case: Case, sandbox: Path) -> tuple[int, str]:
    """Actions into one environment (made once): a bad action is one InputError and leaves
    the episode as it was; a good one gives finite observations and reward."""
    import numpy as np

    from jibsway.envs.crane_env import TowerCraneEnv

    if "env" not in _ENV:
        _ENV["env"] = TowerCraneEnv(
            scenario={"duration": 0.05}, base_controller="pd", action_limit=[10, 10, 30]
        )
        _ENV["env"].reset(seed=0)
    env = _ENV["env"]
    refused = ""
    for action in case.kwargs["actions"]:
        try:
            obs, reward, terminated, truncated, _ = env.step(action)
        except InputError as err:
            assert "\n" not in err.line()
            refused = f"jibsway: error: {err.line()}\n"
            continue
        assert np.all(np.isfinite(obs)) and np.isfinite(reward)
        if terminated or truncated:
            env.reset(seed=0)
    return (2, refused) if refused else (0, "")


def _nested(depth: int) -> list[Any]:
    out: list[Any] = [0]
    for _ in range(depth):
        out = [out]
    return out


@st.composite
def gym_make_case(draw: st.DrawFn) -> Case:
    import numpy as np

    kw: dict[str, Any] = {}
    values = st.one_of(numpy_values(), st.sampled_from([None, "pd", "x", 0, -1, 0.01]))
    # the environment's own keywords (gymnasium's render_mode and max_episode_steps, and the
    # TypeError of an unknown keyword, are gymnasium's behaviour, not jibsway's)
    names = ["scenario", "base_controller", "control_dt", "vary", "reward", "action_limit",
             "normalize_actions", "dtype", "reseed"]  # fmt: skip
    for name in draw(st.lists(st.sampled_from(names), max_size=3, unique=True)):
        kw[name] = draw(values)
    if draw(st.booleans()):
        kw["scenario"] = draw(st.sampled_from([
            {"duration": 0.05, "plant": {"m": np.float32(0.8)}},
            {"duration": 0.05, "x": _nested(40)},
            {"duration": 10**400}, {"duration": np.int64(1)}, {"seed": 2**70},
        ]))  # fmt: skip
    return Case({}, (), kw)


def run_gym_make(case: Case, sandbox: Path) -> tuple[int, str]:
    import gymnasium
    import numpy as np

    from jibsway.envs import ENV_ID

    try:
        env = gymnasium.make(ENV_ID, **case.kwargs)
        obs, _ = env.reset(seed=0)
        assert np.all(np.isfinite(obs))
        env.step(env.action_space.sample())
        env.close()
    except InputError as err:
        assert "\n" not in err.line()
        return 2, f"jibsway: error: {err.line()}\n"
    return 0, ""


# ---------------------------------------- the exported FMU, its slave run in this process

_FMU: dict[str, Any] = {}


def fmu_slave_class() -> Any:
    """The slave class of one exported FMU (exported once per session), and its folder of
    resources, as tests/test_interop_fmu.py runs it: the FMU's script exec'd."""
    if not _FMU:
        import zipfile

        tmp = Path(os.environ.get("TMPDIR", "/tmp")) / f"jibsway-fuzz-fmu-{os.getpid()}"
        tmp.mkdir(parents=True, exist_ok=True)
        (tmp / "s.toml").write_text("duration = 1.0\n")
        fmu = tmp / "c.fmu"
        assert main(["export-fmu", str(tmp / "s.toml"), "--out", str(fmu), "-q"]) == 0
        with zipfile.ZipFile(fmu) as z:
            z.extractall(tmp / "unzipped")
        text = (tmp / "unzipped" / "resources" / "JibswayCrane.py").read_text()
        ns: dict[str, Any] = {}
        exec(compile(text, "JibswayCrane.py", "exec"), ns)
        _FMU.update(
            cls=ns["JibswayCrane"],
            refused=ns["RefusedError"],
            resources=str(tmp / "unzipped" / "resources"),
        )
    return _FMU


FMU_TIMES = [0.0, 0.001, 0.01, 0.1, 0.5, -0.001, 0.0015, 1e-12, 1e9, 1e300, -1e300,
             float("nan"), float("inf"), -float("inf"), 5e-324, 1e308]  # fmt: skip
FMU_VALUES = [0.0, 1.0, -40.0, 1e3, 1e308, -1e308, float("nan"), float("inf"), 5e-324, 0.5]


@st.composite
def fmu_case(draw: st.DrawFn) -> Case:
    sets = draw(st.dictionaries(st.sampled_from(["T", "Fx", "Fl", "m", "Mt", "J0", "g", "dt"]),
                                st.sampled_from(FMU_VALUES), max_size=2))  # fmt: skip
    steps = draw(st.lists(st.tuples(st.sampled_from(FMU_TIMES), st.sampled_from(FMU_TIMES)),
                          min_size=1, max_size=3))  # fmt: skip
    return Case({}, (), {"sets": sets, "steps": steps})


@contextlib.contextmanager
def _alarm(seconds: float) -> Any:
    """Raise TimeoutError in the block after ``seconds`` (a hang fails the case, not CI)."""
    import signal

    def hang(*_: Any) -> None:
        raise TimeoutError(f"still running after {seconds:g} s")

    previous = signal.signal(signal.SIGALRM, hang)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def run_fmu(case: Case, sandbox: Path) -> tuple[int, str]:
    """do_step returns True (the states finite), returns False with one logged message (the
    plant left its domain), or raises the slave's RefusedError with one message logged at
    the error status (a call it cannot honour: the instance ends there); it never raises
    anything else and never runs past the time bound."""
    import math

    fmu = fmu_slave_class()
    slave = fmu["cls"](instance_name="fuzz", resources=fmu["resources"])
    for name, value in case.kwargs["sets"].items():
        setattr(slave, name, value)
    refused = ""
    for current, step in case.kwargs["steps"]:
        n_logged = len(slave.log_queue)
        try:
            with _alarm(5.0):  # a step of 1e300 s must be refused, not run
                ok = slave.do_step(current, step)
        except fmu["refused"] as exc:
            logged = slave.log_queue[n_logged:]
            assert len(logged) == 1 and logged[0].status == 3 and logged[0].msg == str(exc)
            refused = f"jibsway: error: {str(logged[0])[:200]}\n".replace("\n", " ").strip() + "\n"
            break
        assert isinstance(ok, bool)
        if ok:
            assert all(math.isfinite(getattr(slave, n)) for n in ("alpha", "x", "l"))
        else:
            logged = slave.log_queue[n_logged:]
            assert len(logged) == 1, logged
            refused = f"jibsway: error: {str(logged[0])[:200]}\n".replace("\n", " ").strip() + "\n"
    return (2, refused) if refused else (0, "")


# ---------------------------------------- output folders a command must never take

HERE = f"{OUT}/here"
"""The folder a case's command runs in (it holds a file of the user's)."""
OUT_REFUSED = ["", ".", "./", "..", "../..", "{S}", "{S}/" + HERE, "{S}/a/b/out", "{S}/a"]
"""``--out`` values that are empty (an unset shell variable) or the folder the user stands
in or one above it: swapping such a folder for a new one would leave the shell in a
deleted folder, and removing it would lose the user's files."""


@st.composite
def out_case(draw: st.DrawFn) -> Case:
    files: dict[str, Any] = {f"{HERE}/mine.txt": "the user's own file\n"}
    files["s.toml"] = "duration = 0.02\n"
    files["base.toml"] = "duration = 0.02\n"
    out = draw(st.sampled_from(OUT_REFUSED))
    folder_commands = {
        "simulate": ("simulate", "{S}/s.toml"),
        "linearize": ("linearize", "{S}/s.toml"),
        "reproduce": ("reproduce", "--duration", "0.02"),
        "robustness": ("robustness", "--duration", "0.02"),
        "sweep": ("sweep", "{S}/spec.toml"),
        "league": ("league", "{S}/spec.toml"),
    }
    name = draw(st.sampled_from(sorted(folder_commands)))
    if name == "sweep":
        files["spec.toml"] = SWEEP_OK
    if name == "league":
        files["spec.toml"] = LEAGUE_OK
    if out == "" and draw(st.booleans()):  # every command refuses an empty --out
        name = draw(st.sampled_from(["tune", "identify", "view", "animate", "record",
                                     "export-fmu", "plot"]))  # fmt: skip
        rest = {"tune": ("tune", "{S}/s.toml"), "identify": ("identify", "{S}/s.toml"),
                "view": ("view", "{S}"), "animate": ("animate", "{S}"),
                "record": ("record", "{S}/s.toml"), "export-fmu": ("export-fmu", "{S}/s.toml"),
                "plot": ("plot", "{S}")}[name]  # fmt: skip
    else:
        rest = folder_commands[name]
    return Case(files, (*rest, "--out", out, "-q"))


def run_in_here(case: Case, sandbox: Path) -> tuple[int, str]:
    """The case run from inside ``HERE``: it must be refused, and the user's file kept."""
    previous = os.getcwd()
    os.chdir(sandbox / HERE)
    try:
        code, err = run_cli(case, sandbox)
    finally:
        os.chdir(previous)
    assert code == 2, (case.argv, code, err)
    assert (sandbox / HERE / "mine.txt").read_text() == "the user's own file\n"
    return code, err


# ---------------------------------------- the entries

COMMANDS = [
    Command("simulate", simulate_case(), ("trajectory.csv", "metrics.json"), 250),
    Command(
        "sweep",
        sweep_case(),
        ("runs.parquet", "summary.md"),
        400,
        always=(
            Case(
                {"base.toml": "duration = 0.02\n", "spec.toml": SWEEP_OK},
                ("sweep", "{S}/spec.toml", "--out", "{OUT}", "-q"),
            ),
        ),
    ),
    Command("linearize", linearize_case(), ("A.csv", "B.csv", "linearization.json"), 400),
    Command("view", view_case("view", [".html", ".html", ".txt", ""]), (), 300, out="file"),
    Command("animate", view_case("animate", [".gif", ".gif", ".mp5"]), (), 60, out="file"),
    Command("plot", plot_case(), ("states.png", "swing.png", "inputs.png"), 30, out="annotate"),
    Command(
        "reproduce",
        reproduce_case("reproduce"),
        ("REPORT.md", "table2.csv", "figures", "runs/fig2/view.html"),
        25,
        always=(Case({}, ("reproduce", "--out", "{OUT}", "-q", "--duration", "0.02")),),
    ),
    Command(
        "robustness",
        reproduce_case("robustness"),
        ("ROBUSTNESS.md", "robustness.csv"),
        25,
        always=(Case({}, ("robustness", "--out", "{OUT}", "-q", "--duration", "0.02")),),
    ),
    Command("defaults", defaults_case(), (), 60, out="none"),
    Command("gym", gym_case(), (), 300, out="none", call=run_gym),
    Command(
        "league",
        league_case(),
        ("league.csv", "pairs.csv", "league.md", "runs.parquet"),
        40,
        always=(
            Case(
                {"base.toml": "duration = 0.02\n", "spec.toml": LEAGUE_OK},
                ("league", "{S}/spec.toml", "--out", "{OUT}", "-q"),
            ),
        ),
    ),
    Command(
        "tune",
        tune_case(),
        ("tuned.toml", "tune.json", "summary.md", "study.db"),
        40,
        always=(
            Case(
                {"base.toml": "duration = 0.02\n", "spec.toml": TUNE_OK},
                ("tune", "{S}/spec.toml", "--out", "{OUT}", "-q"),
            ),
        ),
    ),
    Command(
        "identify",
        identify_case(),
        ("identify.json", "identified.toml"),
        60,
        always=(
            Case(
                {"base.toml": RECORD_SCENARIO, "spec.toml": IDENTIFY_OK, "rec.csv": base_record},
                ("identify", "{S}/spec.toml", "--out", "{OUT}", "-q"),
            ),
        ),
    ),
    Command("record", record_case(), (), 200, out="file"),
    Command("export-fmu", export_fmu_case(), (), 150, out="file"),
    Command("set", set_case(), (), 800, out="none"),
    Command("api", api_case(), (), 800, out="none", call=run_api),
    Command("gym-step", gym_step_case(), (), 1000, out="none", call=run_gym_step),
    Command("gym-make", gym_make_case(), (), 300, out="none", call=run_gym_make),
    Command("fmu", fmu_case(), (), 600, out="none", call=run_fmu),
    Command("out", out_case(), (), 200, out="none", call=run_in_here),
]


@pytest.fixture(scope="module", autouse=True)
def _compiled(tmp_path_factory: pytest.TempPathFactory) -> None:
    """Compile the kernels first, so that a case's time bound measures the case."""
    tmp = tmp_path_factory.mktemp("warm")
    (tmp / "s.toml").write_text("duration = 0.02\n")
    for kind in ("pd", "none", "lqr", "rasmc"):
        args = ["simulate", str(tmp / "s.toml"), "--out", str(tmp / kind), "-q", "--no-view"]
        assert main([*args, "--set", f'controller.kind="{kind}"']) == 0
    (tmp / "spec.toml").write_text(
        'scenario = "s.toml"\ncontrollers = ["pd", "none"]\nsamples = 1\n'
    )
    assert main(["sweep", str(tmp / "spec.toml"), "--out", str(tmp / "sw"), "-q"]) == 0
    base_run()
    (tmp / "rec.csv").write_bytes(base_record())  # and the replay of identify
    (tmp / "base.toml").write_text(RECORD_SCENARIO)
    (tmp / "id.toml").write_text(IDENTIFY_OK)
    assert main(["identify", str(tmp / "id.toml"), "--out", str(tmp / "id"), "-q"]) == 0


@pytest.fixture(scope="module", autouse=True)
def _report(request: pytest.FixtureRequest) -> Any:
    yield
    reporter = request.config.pluginmanager.get_plugin("terminalreporter")
    capture = request.config.pluginmanager.get_plugin("capturemanager")
    if reporter is not None and COUNTS:
        total = sum(v for k, v in COUNTS.items() if " exit " not in k)
        parts = ", ".join(f"{k} {v}" for k, v in sorted(COUNTS.items()))
        spent = ", ".join(f"{k} {v:.1f}" for k, v in sorted(SECONDS.items()))
        quiet = capture.global_and_fixture_disabled() if capture else contextlib.nullcontext()
        with quiet:  # shown however the output is captured
            reporter.write_line(f"fuzz cases by command: {parts}; total {total}")
            reporter.write_line(f"fuzz seconds by command: {spent}")


# ---------------------------------------- scenarios (the shipped names; listing only)


@st.composite
def scenarios_case(draw: st.DrawFn) -> Case:
    extra = st.sampled_from(["--paths", "-q", "--out", "x", "paper/fig2", "--bogus", ""])
    return Case({}, ("scenarios", *draw(st.lists(extra, max_size=3))))


COMMANDS.append(Command("scenarios", scenarios_case(), (), 30, out="none"))


# ---------------------------------------- provenance (reads a folder's marker)


def _marker(draw: st.DrawFn) -> str:
    from jibsway.provenance import collect

    record: Any = collect()
    kind = draw(st.integers(0, 5))
    if kind == 0:  # another machine's values, drawn
        record = {**record, **draw(st.dictionaries(st.sampled_from(sorted(record)), TEXT))}
    elif kind == 1:  # values of every JSON kind, keys of any name
        values = st.one_of(TEXT, st.integers(), st.floats(), st.none(), st.lists(st.integers()))
        record = draw(st.dictionaries(TEXT, values, max_size=4))
    elif kind == 2:
        return '{"provenance": ' + draw(st.sampled_from([*DEEP, *BEYOND, "", "null"])) + "}"
    elif kind == 3:
        return draw(st.sampled_from([*DEEP, *BEYOND, "[]", "{}", '{"files": []}']))
    return json.dumps({"command": "simulate", "files": ["a.txt"], "provenance": record})


@st.composite
def provenance_case(draw: st.DrawFn) -> Case:
    files: dict[str, Any] = {"f/a.txt": "1"}
    marker = draw(input_file(st.just(_marker(draw))))
    if marker is not None:
        files[f"f/{COMPLETE_MARKER}"] = marker
    target = draw(st.sampled_from(["f", f"f/{COMPLETE_MARKER}", "f/a.txt", "nowhere", "", "f/"]))
    extra = draw(st.lists(st.sampled_from(["-q", "--bogus", "x", "--out"]), max_size=2))
    return Case(files, ("provenance", f"{{S}}/{target}", *extra))


def run_provenance(case: Case, sandbox: Path) -> tuple[int, str]:
    """Exit 1 (the folder differs) is a completed check, as 0 is."""
    code, err = run_cli(case, sandbox)
    assert code in (0, 1, 2), (code, err)
    return (0 if code == 1 else code), err


COMMANDS.append(Command("provenance", provenance_case(), (), 100, out="none", call=run_provenance))


@pytest.mark.parametrize("cmd", COMMANDS, ids=[c.name for c in COMMANDS])
def test_every_case_is_refused_in_one_line_or_completes(cmd, tmp_path_factory):
    @settings(
        max_examples=max(5, round(cmd.examples * SCALE)),
        deadline=None,
        derandomize=True,
        database=None,
        suppress_health_check=list(HealthCheck),
    )
    @given(case=cmd.case)
    def one(case: Case) -> None:
        run_case(case)

    def run_case(case: Case) -> None:
        sandbox = tmp_path_factory.mktemp(cmd.name)
        (sandbox / "a" / "b").mkdir(parents=True)
        lay(case, sandbox)
        check(cmd, case, sandbox)

    for case in cmd.always:
        run_case(case)
    one()


def test_every_subcommand_has_an_entry():
    """A subcommand added to the parser without a fuzz entry fails here."""
    from jibsway.cli import make_parser

    parser = make_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    names = set(sub.choices)  # type: ignore[attr-defined]
    covered = {c.name for c in COMMANDS}
    assert names <= covered, f"no fuzz entry for {sorted(names - covered)}"
