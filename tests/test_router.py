"""One router: engine/plan.py alone decides how a run runs.

An ast test holds every other module (controllers/ defines the kinds) to reading no
host-ness, no ``numba`` kind id, no method and no lane eligibility; the plans of every
shipped kind and method are checked against a table written from the rules (the module
docstring of jibsway.engine.plan), not from the code; and the batch plan's groups.
"""

from __future__ import annotations

import ast
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import jibsway
from jibsway.controllers.python import PythonController
from jibsway.engine.contract import make_model
from jibsway.engine.plan import PLANT_SLOWER, route, route_batch
from jibsway.engine.system import SimulationOptions
from jibsway.errors import InputError
from jibsway.scenario import build, load

PACKAGE = Path(jibsway.__file__).resolve().parent

# --------------------------------------------------------------------------- the ast test

ROUTING_NAMES = {"is_host", "NUMBA_KIND_ID", "HOST_KIND_IDS"}
HOST_KIND_NAMES = {"NUMBA", "MPC", "PYTHON"}  # kinds.<name>: the ids the paths differ on
KIND_CLASSES = {"HostController", "NumbaController", "PythonController"}
LANE_CHECKS = {"eligible", "why_not"}

ALLOWED = {
    # the userloop path itself: its compiled dispatch branches on the kind inside the loop
    # (as controllers/dispatch.py does), and it builds that loop for the controller given
    ("engine/userloop.py", "<module>"),
    ("engine/userloop.py", "dispatch"),
    ("engine/userloop.py", "loop_kernels"),
    # what the lane engine can run: it has no kernel for a host or numba controller and says
    # so (the plan routes those runs before it ever asks)
    ("engine/lanes.py", "why_not"),
}


def _is_attr(node: ast.AST, attr: set[str]) -> bool:
    return isinstance(node, ast.Attribute) and node.attr in attr


def routing_reads(tree: ast.AST) -> list[tuple[int, str, str]]:
    """``(line, enclosing function or "<module>", what)`` for every read of the routing."""
    found: list[tuple[int, str, str]] = []

    def visit(node: ast.AST, where: str, in_assert: bool) -> None:
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            where = node.name
        in_assert = in_assert or isinstance(node, ast.Assert)
        what = ""
        if isinstance(node, ast.Name) and node.id in ROUTING_NAMES:
            what = node.id
        elif _is_attr(node, ROUTING_NAMES):
            what = node.attr  # type: ignore[attr-defined]
        elif isinstance(node, ast.ImportFrom):
            names = {a.name for a in node.names} & ROUTING_NAMES
            what = ", ".join(sorted(names))
        elif (
            _is_attr(node, HOST_KIND_NAMES)
            and isinstance(node.value, ast.Name)  # type: ignore[attr-defined]
            and node.value.id == "kinds"  # type: ignore[attr-defined]
        ):
            what = f"kinds.{node.attr}"  # type: ignore[attr-defined]
        elif isinstance(node, ast.Compare):
            for side in (node.left, *node.comparators):
                if _is_attr(side, {"kind_id", "method"}):
                    what = f".{side.attr} comparison"  # type: ignore[attr-defined]
        elif isinstance(node, ast.Call):
            fn = node.func
            if _is_attr(fn, LANE_CHECKS) or (isinstance(fn, ast.Name) and fn.id in LANE_CHECKS):
                what = "lane eligibility"
            if isinstance(fn, ast.Name) and fn.id == "isinstance" and not in_assert:
                kinds_named = {
                    n.id if isinstance(n, ast.Name) else getattr(n, "attr", "")
                    for n in ast.walk(node.args[1])
                }
                if kinds_named & KIND_CLASSES:
                    what = "isinstance of a host or numba controller class"
        if what:
            found.append((getattr(node, "lineno", 0), where, what))
        for child in ast.iter_child_nodes(node):
            visit(child, where, in_assert)

    visit(tree, "<module>", False)
    return found


def _outside_the_router() -> list[tuple[str, int, str, str]]:
    out = []
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE).as_posix()
        if rel == "engine/plan.py" or rel.startswith("controllers/"):
            continue
        for line, where, what in routing_reads(ast.parse(path.read_text())):
            out.append((rel, line, where, what))
    return out


def test_no_module_but_the_router_reads_host_ness_kind_method_or_lanes():
    bad = [f"{r}:{n} in {w}: {what}" for r, n, w, what in _outside_the_router()
           if (r, w) not in ALLOWED]  # fmt: skip
    assert bad == []


def test_every_allowance_is_still_needed():
    used = {(r, w) for r, _, w, _ in _outside_the_router()}
    assert used >= ALLOWED, sorted(ALLOWED - used)


def test_the_ast_check_sees_each_form_of_routing():
    """Each form the check looks for, in a few lines of code: each must be found."""
    forms = {
        "from ..controllers.hosted import is_host": "is_host",
        "if is_host(c): pass": "is_host",
        "if c.kind_id == NUMBA_KIND_ID: pass": "NUMBA_KIND_ID",
        "x = c.kind_id == 11": ".kind_id comparison",
        "x = kinds.NUMBA": "kinds.NUMBA",
        "if o.method != 'rk4': pass": ".method comparison",
        "ok = lanes.eligible(s, o, a)": "lane eligibility",
        "ok = lanes.why_not(a, False)": "lane eligibility",
        "if isinstance(c, HostController): pass": "isinstance of a host or numba controller class",
    }
    for code, what in forms.items():
        assert what in {w for _, _, w in routing_reads(ast.parse(code))}, code
    # what is not routing: a path asserting the type it is handed, a kind's name printed
    quiet = "assert isinstance(c, HostController)\nprint(o.method.upper())\nk = m.ctrl_kind"
    assert routing_reads(ast.parse(quiet)) == []


# ------------------------------------------------------------------ the plan of each kind

HOLD = """
class Hold:
    def reset(self, run):
        pass

    def step(self, t, y, ref):
        return [0.0, 0.0, -9.8]
"""
LAW = """
import numba


@numba.njit
def law(t, y, ref, p, s, u):
    u[0] = 0.0
    u[1] = 0.0
    u[2] = -9.8
"""

# written from the rules: Python controllers take the host path, numba its own loop; both
# step with RK4 only; every compiled kind takes its method.  None: refused.
COMPILED = ["none", "replay", "pd", "rasmc", "smc", "lqr", "asrc", "hsmc", "lqi", "gslqi"]
EXPECTED = {
    **{(k, "rk4"): "rk4" for k in COMPILED},
    **{(k, "dop853"): "dop853" for k in COMPILED},
    ("python", "rk4"): "host",
    ("python", "dop853"): None,
    ("mpc", "rk4"): "host",
    ("mpc", "dop853"): None,
    ("numba", "rk4"): "userloop",
    ("numba", "dop853"): None,
}
STREAMS = {"rk4": True, "userloop": True, "host": False, "dop853": False}


def _system(kind: str, tmp: Path):
    """A 1 s run of ``kind`` (rk4, continuous)."""
    if kind == "replay":
        (tmp / "drive.csv").write_text("t,T,Fx,Fl\n0,0,0,-9.8\n0.5,1,0,-9.8\n")
        return build({"duration": 1.0, "controller": {"kind": "replay", "file": "drive.csv"}},
                     str(tmp / "s.toml"), tmp).system  # fmt: skip
    if kind == "python":
        sc = build({"duration": 1.0})
        obj = {"Hold": None}
        exec(HOLD, obj)
        ctrl = PythonController.wrap(obj["Hold"](), nominal=sc.system.controller.nominal)
        return replace(sc.system, controller=ctrl)
    if kind == "numba":
        (tmp / "law.py").write_text(LAW)
        toml = tmp / "n.toml"
        toml.write_text('duration = 1.0\n[controller]\nkind = "numba"\nentry = "law:law"\n')
        return load(toml).system
    return build({"duration": 1.0, "controller": {"kind": kind}}).system


@pytest.mark.parametrize("kind", [*COMPILED, "python", "mpc", "numba"])
def test_the_plan_of_each_kind_and_method(kind, tmp_path):
    system = _system(kind, tmp_path)
    for method in ("rk4", "dop853"):
        opts = SimulationOptions(duration=1.0, dt=0.001, control_dt=0.01, method=method)
        expected = EXPECTED[(kind, method)]
        if expected is None:
            with pytest.raises(InputError, match="dop853"):
                route(system, opts)
            continue
        for stream in (False, True):
            plan = route(system, opts, stream=stream)
            assert plan.path == expected, (kind, method)
            assert plan.streamed == (stream and STREAMS[expected]), (kind, method, stream)
            assert plan.fixed_step == (method == "rk4")
            assert plan.reasons and all(isinstance(r, str) and r for r in plan.reasons)
            # numba runs sampled every control_dt, always; the others as asked
            mode = "sampled" if kind == "numba" else "continuous"
            assert plan.options.mode == mode
            if kind == "mpc":  # its own period (0.04 s by default), not control_dt
                assert (plan.control_step, plan.control_key) == (0.04, "controller.period")
            elif kind in ("python", "numba"):
                assert plan.control_step == pytest.approx(0.01)
                assert plan.control_key == "control_dt"
            else:
                assert (plan.control_step, plan.control_key) == (0.001, "dt")


def test_the_memory_estimate_follows_streaming_and_files():
    sc = build({"duration": 3600.0})
    whole = route(sc.system, sc.options)
    streamed = route(sc.system, sc.options, stream=True)
    files = route(sc.system, sc.options, files=True)
    assert streamed.streamed and not whole.streamed
    # kept whole: at least the states (10), inputs and commands (3 + 3) of 3,600,001 samples
    assert whole.memory >= 8 * 16 * 3_600_001
    assert files.memory > whole.memory  # the table and its text on top of the arrays
    assert streamed.memory < whole.memory  # a window, not the run
    # kept rows are counted only when the run streams
    assert route(sc.system, sc.options, kept_rows=10**5).memory == whole.memory
    assert route(sc.system, sc.options, stream=True, kept_rows=10**5).memory > streamed.memory


def test_the_plan_refuses_a_run_that_does_not_fit(monkeypatch):
    monkeypatch.setenv("JIBSWAY_MEMORY_LIMIT", "300M")
    sc = build({"duration": 3600.0})
    plan = route(sc.system, sc.options)
    with pytest.raises(InputError, match="would need about") as err:
        plan.check_memory(source="s.toml")
    assert err.value.key == "duration" and "3,600,001 samples" in str(err.value)
    route(sc.system, sc.options, stream=True).check_memory()  # streamed, it fits


# ------------------------------------------------------------------------- the batch plan


def _batch(kinds: list[str], **extra):
    scs = [build({"duration": 1.0, "plant": {"m": 1.0 + 0.01 * i}, "controller": {"kind": k},
                  **extra}) for i, k in enumerate(kinds)]  # fmt: skip
    systems = [s.system for s in scs]
    options = [s.options for s in scs]
    return systems, options, [make_model(s, o) for s, o in zip(systems, options, strict=True)]


def test_a_covered_group_goes_to_the_lanes_however_few_its_runs():
    from jibsway.engine.lanes import LANES

    for count in (1, 3, LANES + 1):
        plan = route_batch(*_batch(["pd"] * count))
        assert plan.lanes == (tuple(range(count)),) and plan.single == ()
    never = route_batch(*_batch(["pd"] * 4), policy="never")
    assert never.lanes == () and never.single == ((0, 1, 2, 3),)
    # a run whose law has no SIMD form (a rate limit) is a group of its own
    systems, options, models = _batch(["pd"] * 3)
    _, _, limited = _batch(["pd"], actuator={"T_rate": 1e6})
    plan = route_batch(systems, options, [*models[:2], limited[0]])
    assert sorted(plan.lanes) == [(0, 1), (2,)]


def _metrics_of_first(systems, options) -> dict:
    from jibsway.engine.batch import run_many

    (first, *_) = run_many(systems, options)
    assert first.engine == "lanes"
    # bits, so that NaN (a time not reached) compares equal to itself
    return {k: np.float64(v).tobytes() for k, v in first.metrics.items()}


def test_a_runs_numbers_do_not_depend_on_its_batch():
    """The lanes and the single-run loop differ in their last bits, and so do a law's SIMD
    form and the generic path: a run must give the same bits whatever shares its batch."""
    systems, options, _ = _batch(["rasmc"] * 5, duration=2.0)
    alone = _metrics_of_first(systems[:1], options[:1])
    assert _metrics_of_first(systems[:3], options[:3]) == alone
    assert _metrics_of_first(systems, options) == alone
    limited, lim_opts, _ = _batch(["rasmc"], duration=2.0, actuator={"T_rate": 1e6})
    mixed = _metrics_of_first([systems[0], *systems[1:4], limited[0]], [*options[:4], lim_opts[0]])
    assert mixed == alone


def test_the_batch_plan_routes_each_run_once(monkeypatch):
    import jibsway.engine.plan as plan_module

    routed: list[int] = []
    real = plan_module.route

    def counting(system, options=None, *args, **kwargs):
        routed.append(id(system))
        return real(system, options, *args, **kwargs)

    monkeypatch.setattr(plan_module, "route", counting)
    systems, options, models = _batch(["pd", "rasmc", "pd"])
    more, more_opts, more_models = _batch(["lqr"], mode="sampled", control_dt=0.01)
    batch = ([*systems, *more], [*options, *more_opts], [*models, *more_models])
    plan = plan_module.route_batch(*batch)
    assert sorted(routed) == sorted(id(s) for s in [*systems, *more])
    assert sorted(plan.lanes) == [(0, 2), (1,), (3,)]  # the sampled run in lanes too


def test_an_unknown_policy_is_refused():
    with pytest.raises(ValueError, match="policy"):
        route_batch(*_batch(["pd"]), policy="sometimes")


def test_groups_follow_kind_and_coverage_and_host_runs_run_alone():
    systems, options, models = _batch(["pd", "smc", "pd", "smc", "pd", "rasmc", "pd"])
    hold = {"Hold": None}
    exec(HOLD, hold)
    host = PythonController.wrap(hold["Hold"](), nominal=systems[0].controller.nominal)
    systems.append(replace(systems[0], controller=host))
    options.append(options[0])
    models.append(make_model(systems[-1], options[-1]))
    plan = route_batch(systems, options, models)
    assert plan.alone == (7,)
    # a group per kind, each in the lanes however few its runs; the host run alone
    assert sorted(plan.lanes) == [(0, 2, 4, 6), (1, 3), (5,)] and plan.single == ()
    never = route_batch(systems, options, models, policy="never")
    assert sorted(never.single) == [(0, 2, 4, 6), (1, 3), (5,)] and never.lanes == ()
    assert [p.path for p in plan.plans] == ["rk4"] * 7 + ["host"]
    with pytest.raises(ValueError, match="rk4"):
        route_batch(systems[:1], [replace(options[0], method="dop853")], models[:1])


def test_runs_the_lanes_do_not_model_say_which_model_it_is():
    """The hook and sling and the elastic rope: the lanes cover them, the plan keeps them on
    the single-run loop (slower in the lanes) and says so, ``policy="generic"`` runs them
    there; with a drive train they stay on the single-run loop whatever the policy, and
    the plan's reason names the plant, each its own."""
    rig = {"rigging": {"hook_mass": 0.3, "sling_length": 0.4}}
    rope = {"rope": {"model": "elastic", "stiffness_EA": 1e4, "drum_mass": 1.0}}
    for extra in (rig, rope):
        plan = route_batch(*_batch(["pd"], **extra))
        assert plan.single == ((0,),) and PLANT_SLOWER in plan.reasons[0], plan
        plan = route_batch(*_batch(["pd"], **extra), policy="generic")
        assert plan.lanes == ((0,),) and plan.single == (), plan
    drive = {"drives": {"l": {"rotor_inertia": 1.0}}}
    for extra, says, not_says in ((rig, "hook and sling", "elastic"), (rope, "elastic", "hook")):
        plan = route_batch(*_batch(["pd"], **extra, **drive), policy="generic")
        (why,) = plan.reasons
        assert plan.single == ((0,),), plan
        assert "single-run loop" in why and "drive train" in why, why
        assert says in why and not_says not in why, why


def test_a_run_alone_takes_the_metrics_it_is_given_or_the_kernels():
    import math

    from jibsway.analysis.metrics import table2_row
    from jibsway.engine import simulate
    from jibsway.engine.batch import run_many

    sc = build({"duration": 2.0})
    hold = {"Hold": None}
    exec(HOLD, hold)
    host = PythonController.wrap(hold["Hold"](), nominal=sc.system.controller.nominal)
    system = replace(sc.system, controller=host)
    row = table2_row(simulate(system, sc.options), system.reference)
    given = run_many([system], [sc.options], table2_row)[0]
    assert given.engine == "host" and list(given.metrics) == list(row)
    np.testing.assert_array_equal(list(given.metrics.values()), list(row.values()))  # NaN too
    kernel = run_many([system], [sc.options])[0].metrics  # in order, not pairwise: rounding
    assert list(kernel) == list(row)
    for k, v in row.items():
        assert math.isnan(v) == math.isnan(kernel[k]), k
        if not math.isnan(v):
            assert kernel[k] == pytest.approx(v, rel=1e-9, abs=1e-12), k
