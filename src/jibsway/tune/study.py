"""Running a tune: optuna trials, each evaluated over the training draws by the batched engine.

**Storage.**  The study lives in ``DIR/study.db`` (optuna's RDB storage on SQLite).  Open it
with ``optuna-dashboard sqlite:///DIR/study.db`` (optuna-dashboard takes the URL; given the
bare file name it asks for the URL) or ``optuna.load_study(study_name="tune",
storage="sqlite:///DIR/study.db")``.  A trial is written when it is asked (its parameters)
and when it is told (its value and the value of every training run), so a tune killed at any
moment keeps every finished trial.

**Resume.**  Running the same command again opens the study, checks that it belongs to the
same spec (a hash of everything but ``trials``; ``--fresh`` starts over), and continues until
``trials`` trials are complete: raising ``trials`` adds trials, and a finished trial is
never run again.  A trial left running by a killed process already has its parameters in
the study; it is evaluated and told under its own number before any new trial is asked.
A lock file (``DIR/.tune.lock``) refuses a second process on the same folder.

**Determinism.**  A trial's runs are deterministic (the engine is bit for bit).  The
sampler is created afresh for every trial, seeded by ``SeedSequence([seed, k])`` where ``k``
is the number of complete trials before it, and optuna's samplers draw from the trials
stored in the study (failed ones ignored), which are the same however often the tune was
interrupted.  So the ``k``-th complete trial has the same parameters and value in a resumed
tune as in an uninterrupted one (a test checks it, killing a real process).  A sampler kept
across trials would not have that property: its random state would restart from the seed
at every resume.  A process killed inside optuna's ``ask``, before a trial's parameters
were all stored, leaves a trial that is marked failed on resume (an enqueued one, the
default, is enqueued again); the next trial is then drawn as that one would have been, one
trial number later.  CMA-ES also mixes the trial number into its own seed, so after such a
kill its later trials differ from an uninterrupted tune's.

**The default.**  When the controller's own gains lie within the ``[tune]`` ranges they are
trial 0 (enqueued), so the best trial is never worse on the training draws than the
default.  The default's training and validation values are kept in the study's attributes.
"""

from __future__ import annotations

import copy
import fcntl
import math
import os
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..analysis.derived import score
from ..engine.result import Status
from ..errors import InputError
from ..scenario import build
from ..sweep.runner import chunks, run_chunk
from ..sweep.spec import ControllerChoice, SweepSpec
from .spec import TuneSpec

STUDY_NAME = "tune"
DB_FILE = "study.db"
LOCK_FILE = ".tune.lock"

Progress = Callable[[int, int, float, float], None]
"""Called after each trial as ``progress(complete, trials, value, best)``."""


@dataclass(frozen=True)
class TuneOutcome:
    """What :func:`run_tune` did and found.

    ``default_*`` and ``best_*`` are per-run values (training and validation draws).
    """

    study: Any
    default_params: dict[str, float]
    default_train: np.ndarray
    default_validation: np.ndarray
    best_number: int
    best_params: dict[str, float]
    best_train: np.ndarray
    best_validation: np.ndarray
    resumed: int
    ran: int
    wall: float


def storage_url(out: Path) -> str:
    """The SQLAlchemy URL of ``out/study.db``."""
    return f"sqlite:///{(out / DB_FILE).resolve()}"


def statistic(spec: TuneSpec, values: np.ndarray) -> float:
    """The objective's statistic over per-run values."""
    q = spec.objective.percentile
    if q is not None:
        return float(np.percentile(values, q))
    return float(np.median(values) if spec.objective.statistic == "median" else np.mean(values))


def run_value(spec: TuneSpec, row: dict[str, Any]) -> float:
    """The objective of one run (a table row of the sweep runner); see the spec's docs."""
    if row["status"] != Status.COMPLETED.value:
        return spec.objective.penalty
    duration = float(row["t_end"])  # a completed run ends at its duration
    total = sum(w * score(row, name, duration) for name, w in spec.objective.metrics.items())
    return float(total) if math.isfinite(total) else spec.objective.penalty


class Evaluator:
    """Evaluates gain sets over the training or validation draws (threads, or Dask)."""

    def __init__(self, spec: TuneSpec, workers: int, client: Any = None) -> None:
        self.spec = spec
        self.workers = workers
        self.client = client
        runs = list(spec.sweep.runs())
        self.train = [r for r in runs if r.sample < spec.samples]
        self.validation = [r for r in runs if r.sample >= spec.samples]

    def sweep_for(self, params: dict[str, float]) -> SweepSpec:
        """The draws' sweep spec with the controller's options at ``params``."""
        spec = self.spec
        ctrl = spec.controller
        choice = ControllerChoice(ctrl.name, ctrl.kind, spec.options(params), ctrl.settings)
        sw = spec.sweep
        doc = choice.apply(copy.deepcopy(sw.base), str(spec.path))
        try:
            resolved = build(doc, str(sw.scenario_path), sw.scenario_path.parent).resolved
        except InputError:  # the runs will say so, one row each
            resolved = sw.resolved_by_controller[ctrl.name]
        return replace(sw, controllers=(choice,), resolved_by_controller={ctrl.name: resolved})

    def values(self, params: dict[str, float], which: str) -> np.ndarray:
        """Per-run objective values of ``params`` over ``which`` ("train" or "validation")."""
        runs = self.train if which == "train" else self.validation
        sweep = self.sweep_for(params)
        size = max(1, min(sweep.chunk, math.ceil(len(runs) / self.workers)))
        work = list(chunks(runs, size))
        rows: list[dict[str, Any]] = []
        if self.client is not None:
            futures = [self.client.submit(run_chunk, sweep, c, pure=False) for c in work]
            for fut in futures:
                rows += fut.result()
        else:
            with ThreadPoolExecutor(self.workers, thread_name_prefix="jibsway-tune") as pool:
                for part in pool.map(lambda c: run_chunk(sweep, c), work):
                    rows += part
        order = {r.run_id: i for i, r in enumerate(runs)}
        rows.sort(key=lambda row: order[row["run_id"]])
        return np.array([run_value(self.spec, row) for row in rows])


def make_sampler(spec: TuneSpec, k: int) -> Any:
    """The sampler of the trial after ``k`` complete ones, seeded by ``SeedSequence([seed, k])``."""
    import optuna

    seed = int(np.random.SeedSequence([spec.seed, k]).generate_state(1)[0])
    if spec.sampler == "cmaes":
        return optuna.samplers.CmaEsSampler(seed=seed, warn_independent_sampling=False)
    return optuna.samplers.TPESampler(seed=seed)


def distributions(spec: TuneSpec) -> dict[str, Any]:
    """optuna's distribution of each tuned option."""
    import optuna

    return {
        r.key: optuna.distributions.FloatDistribution(r.low, r.high, log=r.log) for r in spec.ranges
    }


@contextmanager
def _locked(out: Path) -> Iterator[None]:
    out.mkdir(parents=True, exist_ok=True)
    fh = (out / LOCK_FILE).open("a")
    try:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            raise InputError(
                "--out", f"another jibsway tune is running in {out}", "command line"
            ) from None
        yield
    finally:
        fh.close()


def open_study(spec: TuneSpec, out: Path, fresh: bool) -> tuple[Any, bool]:
    """The study of ``out`` (created if missing); refuses one of another spec.

    Returns the study and whether it is new.
    """
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    db = out / DB_FILE
    if fresh and (db.is_symlink() or db.exists()):
        db.unlink()
    if db.is_symlink() or (db.exists() and not db.is_file()):
        raise InputError(
            "--out",
            f"{db} is a symbolic link or not a regular file; the study must be a file of the "
            "folder (use --fresh to replace it)",
            "command line",
        )
    try:
        storage = optuna.storages.RDBStorage(storage_url(out))
        names = [s.study_name for s in optuna.get_all_study_summaries(storage)]
        if names and STUDY_NAME not in names:
            raise InputError(
                "--out", f"{db} holds another optuna study ({names[0]!r})", "command line"
            )
        new = STUDY_NAME not in names
        study = optuna.create_study(
            study_name=STUDY_NAME,
            storage=storage,
            load_if_exists=True,
            direction="minimize",
            sampler=make_sampler(spec, 0),
        )
    except InputError:
        raise
    except Exception as err:  # sqlite's and SQLAlchemy's errors, optuna's schema checks
        first = (str(err).splitlines() or [""])[0][:200]
        raise InputError(
            "--out",
            f"{db} cannot be opened as an optuna study ({type(err).__name__}: {first}); use "
            "--fresh to start over, or another folder",
            "command line",
        ) from None
    if new:
        from .. import __version__

        study.set_user_attr("digest", spec.digest())
        study.set_user_attr("spec", str(spec.path))
        study.set_user_attr("jibsway_version", __version__)
    elif study.user_attrs.get("digest") != spec.digest():
        raise InputError(
            "--out",
            f"{db} holds a tune of another spec, base scenario or jibsway; use --fresh to "
            "start over, or another folder",
            "command line",
        )
    return study, new


def run_tune(
    spec: TuneSpec,
    out: Path,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    fresh: bool = False,
    progress: Progress | None = None,
) -> TuneOutcome:
    """Run the tune of ``spec`` in ``out`` until ``spec.trials`` trials are complete."""
    from optuna.trial import TrialState

    from ..sweep.runner import _connect

    client = _connect(scheduler) if scheduler else None
    started = time.perf_counter()
    try:
        with _locked(out):
            study, _ = open_study(spec, out, fresh)
            ev = Evaluator(spec, workers or os.cpu_count() or 1, client)
            default = spec.defaults
            attrs = study.user_attrs
            if "default_train" not in attrs:
                study.set_user_attr("default_train", ev.values(default, "train").tolist())
                study.set_user_attr("default_validation", ev.values(default, "validation").tolist())
                attrs = study.user_attrs
            default_train = np.array(attrs["default_train"])
            done = _complete(study)
            resumed = done
            ran = 0
            dists = distributions(spec)
            # a trial a killed process left running: same number, same parameters
            for t in study.get_trials(
                deepcopy=False, states=(TrialState.RUNNING, TrialState.WAITING)
            ):
                if t.state == TrialState.WAITING:
                    continue
                if set(t.params) != set(dists):  # killed inside ask
                    study._storage.set_trial_state_values(t._trial_id, TrialState.FAIL)
                    fixed = t.system_attrs.get("fixed_params")
                    if fixed is not None:  # an enqueued trial (the default): enqueue it again
                        study.enqueue_trial(fixed, user_attrs=dict(t.user_attrs))
                    continue
                _finish(study, spec, ev, t.number, t.params)
                ran += 1
                _report(progress, study, spec)
            if not study.trials and all(r.inside for r in spec.ranges):
                study.enqueue_trial(default, user_attrs={"default": True})
            while _complete(study) < spec.trials:
                study.sampler = make_sampler(spec, _complete(study))
                trial = study.ask(dists)
                if trial.user_attrs.get("default"):  # the default's runs are known
                    trial.set_user_attr("train_values", default_train.tolist())
                    study.tell(trial, statistic(spec, default_train))
                else:
                    _finish(study, spec, ev, trial.number, trial.params)
                ran += 1
                _report(progress, study, spec)
            best = study.best_trial
            best_params = {k: float(v) for k, v in best.params.items()}
            best_train = np.array(best.user_attrs["train_values"])
            best_validation = ev.values(best_params, "validation")
    finally:
        if client is not None:
            client.close()
    return TuneOutcome(
        study=study,
        default_params=default,
        default_train=default_train,
        default_validation=np.array(study.user_attrs["default_validation"]),
        best_number=best.number,
        best_params=best_params,
        best_train=best_train,
        best_validation=best_validation,
        resumed=resumed,
        ran=ran,
        wall=time.perf_counter() - started,
    )


def _complete(study: Any) -> int:
    from optuna.trial import TrialState

    return len(study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)))


def _finish(study: Any, spec: TuneSpec, ev: Evaluator, number: int, params: dict[str, Any]) -> None:
    values = ev.values({k: float(v) for k, v in params.items()}, "train")
    trial_id = study._storage.get_trial_id_from_study_id_trial_number(study._study_id, number)
    study._storage.set_trial_user_attr(trial_id, "train_values", values.tolist())
    study.tell(number, statistic(spec, values))


def _report(progress: Progress | None, study: Any, spec: TuneSpec) -> None:
    if progress is None:
        return
    from optuna.trial import TrialState

    last = study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
    latest = max(last, key=lambda t: (t.datetime_complete, t.number))
    progress(len(last), spec.trials, float(latest.value), float(study.best_value))


def trial_rows(study: Any) -> Sequence[dict[str, Any]]:
    """Every trial: number, state, value and parameters (for ``tune.json``)."""
    return [
        {
            "number": t.number,
            "state": t.state.name.lower(),
            "value": t.value,
            "params": dict(t.params),
            "default": bool(t.user_attrs.get("default", False)),
        }
        for t in study.get_trials(deepcopy=False)
    ]
