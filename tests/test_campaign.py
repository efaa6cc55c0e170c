"""The campaign package: the command packages share it and never import each other, and its
runner hands the lane engine full blocks whatever the order of samples and controllers."""

from __future__ import annotations

import ast
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from jibsway.campaign import runner
from jibsway.campaign.runner import block_chunks, block_size, lane_widths, run_chunk, run_sweep
from jibsway.campaign.spec import RunSpec, load_spec
from jibsway.engine import batch
from jibsway.engine.lanes import LANES

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "jibsway"
COMMANDS = ("sweep", "league", "tune", "identify")


def targets(path: Path) -> set[str]:
    """The package modules and packages (paths under the package, ``x.py`` or ``x/``) that
    the module at ``path`` imports from, relative or absolute, at any depth of the file."""
    rel = path.relative_to(PACKAGE).parts
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names = [a.name.split(".")[1:] for a in node.names if a.name.startswith("jibsway.")]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = list(rel[: len(rel) - node.level])
            elif node.module and node.module.split(".")[0] == "jibsway":
                base = []
            else:
                continue
            module = (node.module or "").split(".") if node.module else []
            if not node.level:
                module = module[1:]
            head = base + module
            names = [[*head, a.name] for a in node.names] if not module else [head]
        else:
            continue
        for parts in names:
            for k in range(len(parts), 0, -1):
                joined = "/".join(parts[:k])
                if (PACKAGE / f"{joined}.py").is_file():
                    out.add(f"{joined}.py")
                    break
                if (PACKAGE / joined).is_dir():
                    out.add(f"{joined}/")
                    break
    return out


def crossings(owner: str, forbidden: tuple[str, ...]) -> list[str]:
    found = []
    for path in sorted((PACKAGE / owner).rglob("*.py")):
        for target in targets(path):
            top = target.split("/", 1)[0].removesuffix(".py")
            if top in forbidden and top != owner:
                found.append(f"{path.relative_to(PACKAGE)} imports {target}")
    return found


def test_the_import_reader_sees_relative_absolute_and_nested_imports(tmp_path):
    # the reader the two tests below rely on, on the import forms the package uses
    found = targets(PACKAGE / "league" / "cli.py")
    assert {"campaign/options.py", "campaign/runner.py", "league/spec.py"} <= found
    assert "output.py" in found and "errors.py" in found


@pytest.mark.parametrize("owner", COMMANDS)
def test_the_command_packages_never_import_each_other(owner):
    assert not crossings(owner, COMMANDS)


def test_the_campaign_package_imports_no_command_package():
    assert not crossings("campaign", COMMANDS)


# ----------------------------------------------------------------------------------------
# full lane blocks


def _runs(controllers: list[str], samples: int, controller_major: bool) -> list[RunSpec]:
    runs = []
    order = (
        [(c, s) for c in range(len(controllers)) for s in range(samples)]
        if controller_major
        else [(c, s) for s in range(samples) for c in range(len(controllers))]
    )
    for run_id, (c, s) in enumerate(order):
        runs.append(RunSpec(run_id, 0, s, controllers[c], 0, {}))
    return runs


@pytest.mark.parametrize("controller_major", [False, True])
def test_a_leagues_runs_are_chunked_into_whole_blocks_of_one_controller(controller_major):
    names = [f"c{i}" for i in range(10)]
    widths = {n: (LANES if i < 5 else 1) for i, n in enumerate(names)}
    samples = 2 * LANES + LANES // 2  # two full blocks and a half block per controller
    runs = _runs(names, samples, controller_major)
    size = LANES + 4  # a chunk may hold 20 runs: one whole block of a laned controller
    got = block_chunks(runs, size, widths)
    # expected, by hand: each controller's samples in consecutive slices
    expected = {}
    for n in names:
        step = LANES if widths[n] == LANES else size
        cuts = list(range(0, samples, step))
        expected[n] = [list(range(a, min(a + step, samples))) for a in cuts]
    seen: dict[str, list[list[int]]] = {n: [] for n in names}
    for chunk in got:
        assert len({r.controller for r in chunk}) == 1
        seen[chunk[0].controller].append([r.sample for r in chunk])
    assert seen == expected
    assert sorted(r.run_id for c in got for r in c) == list(range(len(runs)))
    assert [c[0].run_id for c in got] == sorted(c[0].run_id for c in got)
    full = [c for c in got if widths[c[0].controller] == LANES and len(c) == LANES]
    assert len(full) == 5 * 2


def test_a_spec_asking_for_tasks_under_a_block_keeps_them():
    assert block_size(1, LANES) == 1
    assert block_size(LANES - 1, LANES) == LANES - 1
    assert block_size(3 * LANES - 1, LANES) == 2 * LANES
    assert block_size(5, 1) == 5


def _league_like(tmp: Path, samples: int) -> Path:
    (tmp / "base.toml").write_text("duration = 0.5\n[friction]\nenabled = true\n")
    spec = tmp / "spec.toml"
    spec.write_text(
        f"""
scenario = "base.toml"
controllers = ["pd", "rasmc", "lqr", {{ name = "pd-m", kind = "pd" }}]
samples = {samples}
seed = 5
[vary]
"plant.m" = {{ uniform = [0.5, 2.0] }}
"friction.x.f1" = {{ uniform = [0.5, 1.5], scale = true }}
"""
    )
    return spec


def test_lane_widths_follow_the_lane_engine(tmp_path):
    spec = load_spec(_league_like(tmp_path, 1))
    # every compiled kind runs in lanes
    assert lane_widths(spec) == {"pd": LANES, "rasmc": LANES, "lqr": LANES, "pd-m": LANES}


def test_lane_widths_give_a_refused_run_one_lane_and_raise_a_real_error(tmp_path, monkeypatch):
    spec = load_spec(_league_like(tmp_path, 1))
    real = runner.make_model

    def refusing(system, options):  # the central run of rasmc refused by a model step
        if system.controller.kind == "rasmc":
            raise ValueError("a singular design")
        return real(system, options)

    monkeypatch.setattr(runner, "make_model", refusing)
    assert lane_widths(spec) == {"pd": LANES, "rasmc": 1, "lqr": LANES, "pd-m": LANES}

    def broken(system, options):
        raise RuntimeError("a bug, not a refused run")

    monkeypatch.setattr(runner, "make_model", broken)
    with pytest.raises(RuntimeError, match="a bug"):
        lane_widths(spec)


def test_a_league_like_sweep_gives_the_lanes_full_blocks_and_the_rows_of_single_runs(
    tmp_path, monkeypatch
):
    # run order is sample, then controller: chunked in that order, a block held 4 or 5 runs
    spec = load_spec(_league_like(tmp_path, LANES))
    blocks: list[int] = []
    group = batch.run_lane_group

    def counted(models, *args, **kwargs):  # type: ignore[no-untyped-def]
        blocks.append(len(models))
        return group(models, *args, **kwargs)

    monkeypatch.setattr(batch, "run_lane_group", counted)
    table = run_sweep(spec, tmp_path / "out", workers=2).table
    assert sorted(blocks) == [LANES] * 4  # pd, rasmc, lqr, pd-m: one full block each
    assert table["run_id"].tolist() == list(range(4 * LANES))
    assert set(table["engine"]) == {"lanes"}
    # a run's row does not depend on its block: a run alone gives the same numbers
    firsts = [run for run in spec.runs() if run.sample == 0]
    alone = pd.DataFrame([row for run in firsts for row in run_chunk(spec, [run])])
    alone = runner._typed(spec, alone)  # the table's own column types, to compare
    first = table[table["sample"] == 0].reset_index(drop=True)
    pd.testing.assert_frame_equal(first, alone, check_exact=True)
    assert np.isfinite(table["e_s_x_m"]).all()


def test_tune_evaluates_a_trial_in_whole_blocks(tmp_path, monkeypatch):
    pytest.importorskip("optuna")
    from jibsway.tune import study
    from jibsway.tune.spec import load_spec as load_tune

    (tmp_path / "base.toml").write_text("duration = 0.5\n")
    path = tmp_path / "tune.toml"
    path.write_text(
        f'scenario = "base.toml"\ncontroller = "pd"\ntrials = 1\nsamples = {LANES}\n'
        'validation = 2\nseed = 7\n[vary]\n"plant.m" = { uniform = [0.5, 2.0] }\n'
        '[tune]\n"controller.kd.1" = { min = 1.0, max = 100.0, log = true }\n'
        "[objective]\nmetrics = { Fx_effort = 1.0 }\n"
    )
    sizes: list[int] = []

    def counted(sweep, runs):  # type: ignore[no-untyped-def]
        sizes.append(len(runs))
        return run_chunk(sweep, runs)

    monkeypatch.setattr(study, "run_chunk", counted)
    ev = study.Evaluator(load_tune(path), workers=2)
    values = ev.values({"controller.kd.1": 20.0}, "train")
    # two threads: one full block, not two half blocks
    assert sizes == [LANES]
    assert values.shape == (LANES,) and all(math.isfinite(v) for v in values)
