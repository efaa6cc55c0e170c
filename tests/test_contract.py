"""The compiled-run contract (engine/contract.py), the one list of kind ids, and the
structure rules that keep them: at most 12 parameters per function, no private imports
across the engine's users, kind ids and event rows named in one place."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import numpy as np
import pytest

import jibsway
from jibsway.controllers import REGISTRY, kinds
from jibsway.controllers.base import IO_REF, IO_U, IO_Y, IO_Z
from jibsway.engine import CraneSystem, SimulationOptions, simulate
from jibsway.engine.contract import (
    CraneData,
    CraneModel,
    Workspace,
    make_data,
    make_model,
    make_workspace,
    model_row,
    stack_models,
)
from jibsway.engine.events import (
    EV_DIVERGED,
    EV_ROPE_LENGTH,
    EV_SLACK_ROPE,
    EV_SWING,
    EV_TROLLEY_RANGE,
    EVENTS,
)
from jibsway.model.kernels import matrix_scratch

PACKAGE = Path(jibsway.__file__).resolve().parent
MAX_PARAMETERS = 12

GENERATED = {  # not written by hand: by model/derive.py
    "model/_generated.py",
    "model/_terms.py",
    "model/_generated_rigging.py",
}


def _count(fn: ast.FunctionDef | ast.AsyncFunctionDef) -> int:
    a = fn.args
    names = [*a.posonlyargs, *a.args, *a.kwonlyargs]
    n = len(names) + (a.vararg is not None) + (a.kwarg is not None)
    if names and names[0].arg in ("self", "cls"):
        n -= 1
    return n


def test_no_function_takes_more_than_twelve_parameters():
    too_many = []
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE).as_posix()
        if rel in GENERATED:
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                n = _count(node)
                if n > MAX_PARAMETERS:
                    too_many.append(f"{rel}:{node.lineno} {node.name} ({n})")
    assert too_many == []


CONTRACT_USERS = ["engine", "envs"]


ALLOWED_PRIVATE: set[str] = set()  # none needed (the terms' generator moved to model/)


def test_the_engines_users_import_no_private_helpers_of_other_modules():
    bad = []
    for entry in CONTRACT_USERS:
        base = PACKAGE / entry
        paths = [base] if base.is_file() else sorted(base.rglob("*.py"))
        for path in paths:
            for node in ast.walk(ast.parse(path.read_text())):
                if isinstance(node, ast.ImportFrom):
                    for alias in node.names:
                        name = alias.name
                        if name.startswith("_") and not name.startswith("__"):
                            bad.append(f"{path.relative_to(PACKAGE)}: {node.module}.{name}")
    assert sorted(set(bad) - ALLOWED_PRIVATE) == []
    assert set(bad) >= ALLOWED_PRIVATE  # an allowance no longer needed goes


def test_no_module_imports_a_private_name_of_another_package():
    """A name that starts with "_" is its package's own; what packages share has a public
    name.  The package root's own ``_*.py`` modules (``_validate``, ``_jit``, ...) are the
    foundation every layer builds on: importing them, or a name from them, is allowed."""
    bad = []
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE)
        own = rel.parts[0] if len(rel.parts) > 1 else ""
        for node in ast.walk(ast.parse(path.read_text())):
            if not isinstance(node, ast.ImportFrom) or node.level == 0:
                continue
            here = list(rel.parts[:-1])
            base = here[: len(here) - (node.level - 1)] if node.level > 1 else here
            target = base + (node.module.split(".") if node.module else [])
            package = target[0] if target else ""
            if package == own or (target and target[-1].startswith("_")) or package.startswith("_"):
                continue
            for alias in node.names:
                name = alias.name
                if name.startswith("_") and not name.startswith("__"):
                    if not target and (PACKAGE / f"{name}.py").is_file():
                        continue  # `from .. import _validate`: a foundation module
                    bad.append(f"{rel}:{node.lineno}: {'.'.join(target)}.{name}")
    assert bad == []


def test_the_run_kernels_take_the_contract():
    """run_rk4, log_final and run_batch take (model, data) and a few scalars, not tables."""
    from jibsway.engine import batch, rk4
    from jibsway.envs import _kernels

    for fn in (rk4.run_rk4, rk4.log_final, batch.run_batch, _kernels.observe):
        tree = ast.parse(Path(fn.py_func.__code__.co_filename).read_text())
        (node,) = [
            n for n in ast.walk(tree) if isinstance(n, ast.FunctionDef) and n.name == fn.__name__
        ]
        annotations = [ast.unparse(a.annotation) for a in node.args.args if a.annotation]
        assert "CraneModel" in annotations and "CraneData" in annotations, fn.__name__
        assert _count(node) <= 8


# ----------------------------------------------------------------------------- kind ids


def test_every_registered_kind_takes_its_id_from_the_one_list():
    ids = {cls.kind: cls.kind_id for cls in REGISTRY.values()}
    assert ids == {k: kinds.KIND_IDS[k] for k in ids}
    assert len(set(kinds.KIND_IDS.values())) == len(kinds.KIND_IDS)
    assert max(kinds.KIND_IDS.values()) < kinds.RESIDUAL_OFFSET
    # the reserved ids
    assert (kinds.HSMC, kinds.LQI, kinds.MPC, kinds.PYTHON, kinds.NUMBA) == (7, 8, 9, 10, 11)
    assert kinds.RESIDUAL_OFFSET == 64


def test_the_dispatch_branches_on_the_named_kinds():
    """No literal id in the dispatch: every branch compares with a name of kinds.py, and every
    compiled kind in the registry has a branch."""
    src = (PACKAGE / "controllers" / "dispatch.py").read_text()
    tree = ast.parse(src)
    (fn,) = [n for n in tree.body if isinstance(n, ast.FunctionDef) and n.name == "controller_eval"]
    named = set()
    for node in ast.walk(fn):
        if isinstance(node, ast.Compare) and ast.unparse(node.left) == "base":
            (right,) = node.comparators
            assert isinstance(right, ast.Attribute), ast.unparse(node)
            assert ast.unparse(right.value) == "kinds"
            named.add(getattr(kinds, right.attr))
    compiled = {c.kind_id for c in REGISTRY.values() if c.kind_id != kinds.NONE}
    # kind numba has no branch here: its branch is in the copy of this dispatch that
    # engine/userloop.py compiles per user function
    assert compiled - {kinds.NUMBA} <= named
    assert kinds.NUMBA not in named
    userloop = (PACKAGE / "engine" / "userloop.py").read_text()
    assert "if kind == NUMBA_KIND_ID:" in userloop


# your own kinds (python, numba) need an entry; tests/test_python_controller.py checks them
@pytest.mark.parametrize(
    "kind", sorted(k for k in REGISTRY if k not in ("none", "replay", "python", "numba"))
)
def test_the_dispatch_runs_each_kinds_own_kernel(kind):
    """controller_eval(kind_id) gives what the kind's own kernel gives on the same io."""
    from jibsway.controllers import dispatch
    from jibsway.controllers.base import declared_kernel
    from jibsway.controllers.hosted import is_host

    ctrl = REGISTRY[kind]()
    if is_host(ctrl):
        pytest.skip("a host kind's kernel only hands on the command in cp")
    rng = np.random.default_rng(5)
    io = np.zeros(ctrl.io_length)
    io[IO_Y : IO_Y + 10] = [0.5, 0.6, 0.9, 0.1, -0.1, *rng.uniform(-0.5, 0.5, 5)]
    io[IO_REF : IO_REF + 9] = rng.uniform(0.1, 0.9, 9)
    io[IO_Z : IO_Z + ctrl.n_states] = ctrl.init()
    cp = ctrl.params_array()
    own = declared_kernel(type(ctrl))  # the kernel the kind's class names
    direct = io.copy()
    args = (cp, direct, matrix_scratch()) if own.py_func.__code__.co_argcount == 3 else (cp, direct)
    own(*args)
    via = io.copy()
    dispatch.controller_eval(ctrl.kind_id, cp, via, matrix_scratch())
    assert np.any(via[IO_U : IO_U + 3] != 0.0)
    np.testing.assert_array_equal(
        via[: IO_Z + 2 * ctrl.n_states], direct[: IO_Z + 2 * ctrl.n_states]
    )


def test_the_docs_list_the_same_kind_ids():
    table = dict(
        (name, int(i))
        for i, name in re.findall(r"^(\d+)\s+``(\w+)``", kinds.__doc__ or "", flags=re.MULTILINE)
    )
    assert table == kinds.KIND_IDS
    page = Path(__file__).resolve().parents[1] / "docs" / "guide" / "controllers.md"
    m = re.search(r"kind ids (\d+) and (\d+)\)", page.read_text())  # the clone's
    assert m is not None
    assert tuple(int(g) for g in m.groups()) == kinds.HOST_KIND_IDS


def test_the_event_rows_are_named_in_event_order():
    got = (EV_SLACK_ROPE, EV_ROPE_LENGTH, EV_TROLLEY_RANGE, EV_SWING, EV_DIVERGED)
    assert [EVENTS[i] for i in got] == [
        "slack_rope",
        "rope_length",
        "trolley_range",
        "swing",
        "diverged",
    ]


# ----------------------------------------------------------------------------- contract


def test_make_model_and_make_data_give_a_run_its_records():
    from jibsway.controllers import RASMC

    system = CraneSystem(controller=RASMC())
    options = SimulationOptions(duration=0.05)
    model = make_model(system, options)
    assert isinstance(model, CraneModel)
    assert model.ctrl_kind == RASMC.kind_id and model.opt_dt == options.dt and not model.opt_sampled
    assert model.ctrl_nsig == len(RASMC().signal_names)
    data = make_data(model, options.n_steps + 1)
    assert isinstance(data, CraneData) and isinstance(data.ws, Workspace)
    np.testing.assert_array_equal(data.out_x[0], system.initial.to_array())
    np.testing.assert_array_equal(data.out_z[0], RASMC().init())
    assert data.out_x.shape == (options.n_steps + 1, 10)
    assert data.ws.K.shape == (4, 10 + RASMC().n_states)
    for name in CraneModel._fields:  # one array layout, so the kernels compile once
        v = getattr(model, name)
        if isinstance(v, np.ndarray):
            assert v.flags.c_contiguous, name


def test_a_batch_row_is_the_runs_own_model():
    """model_row(stack_models(models), r) reads run r's tables (checked in compiled code:
    arrays handed back to Python without numba's runtime box as their parent)."""
    from jibsway.controllers import PDController
    from jibsway.model.devices import Sensor
    from jibsway.model.params import PlantParams

    options = SimulationOptions(duration=0.02)
    models = [
        make_model(
            CraneSystem(
                plant=PlantParams(m=m), controller=PDController(), sensor=Sensor(delay_steps=delay)
            ),
            options,
        )
        for m, delay in ((0.5, 0), (1.0, 2), (2.0, 1))
    ]
    batch = stack_models(models)
    assert batch.plant_params.shape == (3, models[0].plant_params.size)
    assert batch.ctrl_kind == models[0].ctrl_kind and batch.opt_dt == options.dt
    for r, model in enumerate(models):
        p0, delay, nx0, nact = _row_probe(batch, r)
        assert (p0, delay, nx0, nact) == (
            model.plant_params[0],
            model.sensor_delay,
            10,
            model.drive_table.size,
        )


def test_a_batch_row_names_every_field_and_indexes_the_per_run_ones():
    """model_row builds the run's model by keyword, each field from the batch: a field of
    :data:`_SHARED` as it is, every other one at the run's index."""
    import ast
    import inspect

    from jibsway.engine import contract

    tree = ast.parse(inspect.getsource(contract.model_row.py_func))
    call = next(
        n
        for n in ast.walk(tree)
        if isinstance(n, ast.Call) and isinstance(n.func, ast.Name) and n.func.id == "CraneModel"
    )
    assert not call.args
    assert [k.arg for k in call.keywords] == list(CraneModel._fields)
    for k in call.keywords:
        shared = isinstance(k.value, ast.Attribute)
        assert shared == (k.arg in contract._SHARED), k.arg
        source = k.value if shared else k.value.value  # b.<field>[r]
        assert isinstance(source, ast.Attribute) and source.attr == k.arg, k.arg


def _row_probe(batch: CraneModel, r: int) -> tuple[float, int, int, int]:
    from jibsway._jit import kernel

    @kernel
    def probe(b: CraneModel, i: int) -> tuple[float, int, int, int]:
        m = model_row(b, i)
        return (
            m.plant_params[0],
            m.sensor_delay,
            m.init_x.shape[0],
            m.drive_table.shape[0] * m.drive_table.shape[1],
        )

    return probe(batch, r)


def test_simulate_in_chunks_equals_one_call():
    """The contract keeps nothing between run_rk4 calls but the data record."""
    from jibsway.controllers import RASMC
    from jibsway.engine.rk4 import log_final, run_rk4

    system = CraneSystem(controller=RASMC())
    options = SimulationOptions(duration=0.3)
    model = make_model(system, options)
    n = options.n_steps
    data = make_data(model, n + 1)
    for k in range(0, n, 37):
        status, last = run_rk4(k, min(n, k + 37), model, data)
        assert (status, last) == (0, min(n, k + 37))
    log_final(n, model, data)
    ref = simulate(system, options)
    np.testing.assert_array_equal(data.out_x, ref.x)
    np.testing.assert_array_equal(data.out_u, ref.u)
    np.testing.assert_array_equal(data.out_sig, ref.signals)


# ----------------------------------------------------------------------------- layouts

MODEL_BASED = ("pd", "rasmc", "smc", "lqr", "asrc", "hsmc", "lqi")


@pytest.mark.parametrize("kind", MODEL_BASED)
def test_each_layout_packs_its_controller_with_the_nominal_model_first(kind):
    import importlib

    from jibsway.controllers.layout import P_NOM
    from jibsway.model.params import PlantParams

    cls = REGISTRY[kind]
    module = importlib.import_module(cls.__module__)
    layout = module.LAYOUT
    nominal = PlantParams(m=1.3, Mt=3.1, J0=7.2, g=9.81)
    ctrl = cls(nominal=nominal)
    cp = ctrl.params_array()
    assert cp.size == layout.size
    assert layout["nominal"] == P_NOM == 0
    np.testing.assert_array_equal(cp[P_NOM : P_NOM + 4], [1.3, 3.1, 7.2, 9.81])
    # the kernel's offsets are the layout's: every P_ constant names a block start, or the
    # start of a field of a block declared as a layout of its own (the nominal model's m, g)
    from jibsway.controllers.layout import NOMINAL_MODEL, Layout

    starts = set(layout.offsets.values()) | set(NOMINAL_MODEL.offsets.values())
    for sub in vars(module).values():
        if isinstance(sub, Layout) and ".cp." in sub.owner:
            starts |= set(sub.offsets.values())
    consts = {k: v for k, v in vars(module).items() if k.startswith("P_") and isinstance(v, int)}
    assert consts and set(consts.values()) <= starts | {P_NOM}


def test_a_layout_refuses_a_missing_unknown_or_missized_block():
    from jibsway.controllers.layout import NOMINAL, ParamLayout

    layout = ParamLayout(NOMINAL, ("k", 2))
    np.testing.assert_array_equal(layout.pack(nominal=[1, 2, 3, 4], k=[5, 6]), [1, 2, 3, 4, 5, 6])
    with pytest.raises(ValueError, match="missing"):
        layout.pack(nominal=[1, 2, 3, 4])
    with pytest.raises(ValueError, match="unknown"):
        layout.pack(nominal=[1, 2, 3, 4], k=[5, 6], j=1.0)
    with pytest.raises(ValueError, match="2 entries"):
        layout.pack(nominal=[1, 2, 3, 4], k=[5, 6, 7])
    with pytest.raises(ValueError, match="first"):
        ParamLayout(("k", 2), NOMINAL)


def test_the_disturbance_kinds_are_named_in_kind_order():
    from jibsway.model import disturbance as d

    named = (d.D_CONSTANT, d.D_STEP, d.D_SINE, d.D_PULSE, d.D_NOISE)
    assert [d.KINDS[i] for i in named] == ["constant", "step", "sine", "pulse", "noise"]
    src = Path(d.__file__).read_text()
    body = src[src.index("def disturbance_eval(") :]
    assert re.search(r"kind (==|<=|<|>=|>) \d", body) is None  # no kind matched by number


def test_the_interop_plant_takes_the_engines_scratch():
    """The plant's scratch arrays are laid out in one place (``make_workspace``): the
    python-control system and the FMU use the engine's workspace of a stateless controller."""
    from jibsway.interop.plant import workspace

    ws, engine = workspace(), make_workspace(0, 0)
    assert type(ws) is type(engine)
    assert [(f, a.shape) for f, a in zip(ws._fields, ws, strict=True)] == [
        (f, a.shape) for f, a in zip(engine._fields, engine, strict=True)
    ]
