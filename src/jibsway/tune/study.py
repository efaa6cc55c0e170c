"""Running a tune: optuna trials, each evaluated over the training draws by the batched engine.

**Storage.**  The study lives in ``DIR/study.db`` (optuna's RDB storage on SQLite).  Open it
with ``optuna-dashboard sqlite:///DIR/study.db`` (optuna-dashboard takes the URL; given the
bare file name it asks for the URL) or ``optuna.load_study(study_name="tune",
storage="sqlite:///DIR/study.db")``.  A trial is written when it is asked (its parameters)
and when it is told (its value and the value of every training run), so a tune killed at any
moment keeps every finished trial.  The database is in SQLite's write-ahead-log mode with
``synchronous = NORMAL`` (:class:`StudyConnection`): optuna commits about 18 times per
trial, and in the default mode each commit waits for the disk (an fsync; measured, 18 ms a
commit, a third of a tune's time).  A commit is then written to ``study.db-wal`` without
waiting, which keeps it through a killed process (not through a power cut, which can lose
the last trials but not damage the file); the log is folded back into ``study.db`` and
removed when the tune ends.

**Resume.**  Running the same command again opens the study, checks that it belongs to the
same spec (a hash of everything but ``trials``; ``--fresh`` starts over), and continues until
``trials`` trials are complete: raising ``trials`` adds trials, and a finished trial is
never run again.  A trial left running by a killed process already has its parameters in
the study; it is evaluated and told under its own number before any new trial is asked.
The folder is locked for the whole command (:func:`jibsway.output.output_folder`): a
second command into it, or a tune into another command's folder, is refused before any
trial runs.  A study of another spec is refused by the digests of the two specs.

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

**Nothing from the folder is unpickled.**  optuna's CMA-ES stores its state as pickles in
the trials' system attributes and unpickles them on the next trial, so a planted
``study.db`` could run code.  Here CMA-ES stores no state: before each trial it rebuilds
the state from the stored trials (their parameters, values and generation numbers), by
the same updates, in the same order, as optuna's own sampler made them, so the trials are
the same, bit for bit, as with optuna's persisted state.

**The default.**  When the controller's own gains lie within the ``[tune]`` ranges they are
trial 0 (enqueued), so the best trial is never worse on the training draws than the
default.  The default's training and validation values are kept in the study's attributes.
"""

from __future__ import annotations

import copy
import math
import os
import sqlite3
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..analysis.metrics import score
from ..analysis.verdict import cause_of_row, failed
from ..campaign.runner import block_chunks, lane_widths, run_chunk
from ..campaign.spec import ControllerChoice, SweepSpec
from ..errors import InputError
from ..scenario import build
from .spec import TuneSpec

STUDY_NAME = "tune"
DB_FILE = "study.db"
TUNE_FILES = ("tune.json", "tuned.toml", "summary.md", "history.png")
"""The files a tune writes beside its study (``DB_FILE``)."""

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


LOG_FILES = (f"{DB_FILE}-wal", f"{DB_FILE}-shm")
"""SQLite's write-ahead log and its index beside the study, while a tune runs (or after a
killed one: the next tune reads them back)."""


def storage_url(out: Path) -> str:
    """The SQLAlchemy URL of ``out/study.db``."""
    return f"sqlite:///{(out / DB_FILE).resolve()}"


class StudyConnection(sqlite3.Connection):
    """The study's SQLite connection: write-ahead log, ``synchronous = NORMAL`` (a commit
    does not wait for the disk; see the module docstring)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.execute("PRAGMA journal_mode=WAL")
        self.execute("PRAGMA synchronous=NORMAL")


def close_study(study: Any) -> None:
    """Close the study's connections, so that SQLite folds its log back into ``study.db``."""
    backend = getattr(study._storage, "_backend", study._storage)
    engine = getattr(backend, "engine", None)
    if engine is not None:
        backend.scoped_session.remove()
        engine.dispose()


def statistic(spec: TuneSpec, values: np.ndarray) -> float:
    """The objective's statistic over per-run values."""
    q = spec.objective.percentile
    if q is not None:
        return float(np.percentile(values, q))
    return float(np.median(values) if spec.objective.statistic == "median" else np.mean(values))


def run_value(spec: TuneSpec, row: dict[str, Any]) -> float:
    """The objective of one run (a table row of the sweep runner); see the spec's docs."""
    if failed(cause_of_row(row)):  # not a physical lift: stopped, or a limit crossed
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
        # once per study: whether the lanes run the controller depends on its kind and the
        # scenario, not on the gains a trial sets (and only the chunking follows from it)
        self.widths = lane_widths(spec.sweep)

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
        widths = self.widths
        # a worker's share rounded up to whole lane blocks: one full block on one core
        # costs what a half-filled block costs on each of two, and the other core is free
        width = widths[self.spec.controller.name]
        share = width * math.ceil(math.ceil(len(runs) / self.workers) / width)
        work = block_chunks(runs, max(1, min(sweep.chunk, share)), widths)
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


def make_sampler(spec: TuneSpec, k: int, replay: CmaReplay | None = None) -> Any:
    """The sampler of the trial after ``k`` complete ones, seeded by ``SeedSequence([seed, k])``.

    ``replay`` carries the rebuilt CMA-ES state from one trial's sampler to the next (only
    a shortcut: without it each sampler rebuilds the state from the first trial).
    """
    import optuna

    seed = int(np.random.SeedSequence([spec.seed, k]).generate_state(1)[0])
    if spec.sampler == "cmaes":
        cls = _replayed_cmaes()
        return cls(replay or CmaReplay(), seed=seed, warn_independent_sampling=False)
    return optuna.samplers.TPESampler(seed=seed)


class CmaReplay:
    """The CMA-ES state after the generations told so far, and the trials told."""

    def __init__(self) -> None:
        self.told: list[tuple[Any, ...]] = []
        self.optimizer: Any = None


# optuna's CmaEsSampler methods that read and write its pickled state; the sampler below
# replaces them, so an optuna whose methods differ is refused rather than left to unpickle
_CMA_HOOKS = {
    "_restore_optimizer": ["self", "completed_trials"],
    "_split_optimizer_str": ["self", "optimizer_str"],
    "_init_optimizer": ["self", "trans", "direction"],
}
_CMA_CLASS: list[type] = []


def _replayed_cmaes() -> type:
    """optuna's CmaEsSampler that neither stores nor unpickles its state (module docstring)."""
    if _CMA_CLASS:
        return _CMA_CLASS[0]
    import inspect

    import optuna
    from optuna.study import StudyDirection

    base = optuna.samplers.CmaEsSampler
    for name, params in _CMA_HOOKS.items():
        fn = getattr(base, name, None)
        if fn is None or list(inspect.signature(fn).parameters) != params:
            raise InputError(
                "sampler",
                f'"cmaes" needs optuna 4.4 or later (its CmaEsSampler.{name}); this is optuna '
                f'{optuna.__version__}: upgrade it, or use "tpe"',
            )
    try:
        from optuna._transform import _SearchSpaceTransform
    except ImportError:
        raise InputError(
            "sampler", f'"cmaes" needs optuna 4.4 or later; this is optuna {optuna.__version__}'
        ) from None

    class ReplayedCmaEs(base):  # type: ignore[misc,valid-type]
        def __init__(self, replay: CmaReplay, **kwargs: Any) -> None:
            super().__init__(**kwargs)
            self._replay = replay
            self._space: tuple[dict[str, Any], Any] | None = None

        def sample_relative(self, study: Any, trial: Any, search_space: dict[str, Any]) -> Any:
            self._space = (search_space, study.direction)
            return super().sample_relative(study, trial, search_space)

        def _split_optimizer_str(self, optimizer_str: str) -> dict[str, str]:
            return {}  # no chunk of the pickled state is stored

        def _restore_optimizer(self, completed_trials: list[Any]) -> Any:
            # optuna restores the state stored at the last tell: after as many tells as
            # the highest generation of a complete trial (each tell starts a generation)
            key = self._attr_key_generation
            gens = [(_generation(t, key), t) for t in completed_trials]
            told = max((g for g, _ in gens if g is not None), default=0)
            if told == 0 or self._space is None:
                return None  # optuna builds a new state (and draws its seed)
            space, direction = self._space
            trans = _SearchSpaceTransform(space, transform_step=True, transform_0_1=True)
            rng = self._cma_rng.rng
            state = rng.get_state()  # a restored state draws no seed: keep the stream
            fresh = self._init_optimizer(trans, direction)
            rng.set_state(state)
            # a generation's solutions are its first population_size complete trials
            batches = []
            for g in range(told):
                batch = [t for k, t in gens if k == g][: fresh.population_size]
                if len(batch) < fresh.population_size:
                    break
                batches.append(batch)
            tags = [tuple((t.number, t.value) for t in b) for b in batches]
            replay = self._replay
            if replay.optimizer is not None and tags[: len(replay.told)] == replay.told:
                optimizer, start = copy.deepcopy(replay.optimizer), len(replay.told)
            else:
                optimizer, start = fresh, 0
            sign = 1.0 if direction == StudyDirection.MINIMIZE else -1.0
            for batch in batches[start:]:
                optimizer.tell([(trans.transform(t.params), sign * t.value) for t in batch])
                # optuna's state went through a pickle after each tell, which keeps the
                # covariance's upper triangle; a copy does the same (the class's getstate)
                optimizer = copy.deepcopy(optimizer)
            replay.told, replay.optimizer = tags, copy.deepcopy(optimizer)
            return optimizer

    _CMA_CLASS.append(ReplayedCmaEs)
    return ReplayedCmaEs


def _generation(trial: Any, key: str) -> int | None:
    g = trial.system_attrs.get(key)
    return g if isinstance(g, int) and not isinstance(g, bool) and g >= 0 else None


def check_sampler(spec: TuneSpec) -> None:
    """Refuse, before any work, a sampler this optuna cannot give (see :func:`make_sampler`)."""
    if spec.sampler == "cmaes":
        try:
            _replayed_cmaes()
        except InputError as err:
            raise err.with_source(str(spec.path)) from None


def distributions(spec: TuneSpec) -> dict[str, Any]:
    """optuna's distribution of each tuned option."""
    import optuna

    return {
        r.key: optuna.distributions.FloatDistribution(r.low, r.high, log=r.log) for r in spec.ranges
    }


def open_study(spec: TuneSpec, out: Path, fresh: bool) -> tuple[Any, bool]:
    """The study of ``out`` (created if missing); refuses one of another spec.

    Returns the study and whether it is new.
    """
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    db = out / DB_FILE
    files = (db, *(out / name for name in LOG_FILES))
    if fresh:
        for path in files:  # a killed tune's log goes with its study
            if path.is_symlink() or path.exists():
                path.unlink()
    for path in files:
        if path.is_symlink() or (path.exists() and not path.is_file()):
            raise InputError(
                "--out",
                f"{path} is a symbolic link or not a regular file; the study must be a file "
                "of the folder (use --fresh to replace it)",
                "command line",
            )
    try:
        storage = optuna.storages.RDBStorage(
            storage_url(out), engine_kwargs={"connect_args": {"factory": StudyConnection}}
        )
        summaries = {x.study_name: x for x in optuna.get_all_study_summaries(storage)}
        if summaries and STUDY_NAME not in summaries:
            other = next(iter(summaries))
            raise InputError(
                "--out", f"{db} holds another optuna study ({other!r})", "command line"
            )
        ours = summaries.get(STUDY_NAME)
        # a study a process killed before it took its digest (no trial yet) is new
        new = ours is None or (ours.n_trials == 0 and "digest" not in ours.user_attrs)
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
        return study, new
    held = study.user_attrs.get("digest")
    if held != spec.digest():
        what = f"spec digest {held}" if isinstance(held, str) else "no spec digest"
        raise InputError(
            "--out",
            f"{db} holds a tune of another spec, base scenario or jibsway ({what}; this "
            f"one's is {spec.digest()}); use --fresh to start over, or another folder",
            "command line",
        )
    _check_stored(study, spec, db)
    return study, new


def _check_stored(study: Any, spec: TuneSpec, db: Path) -> None:
    """Refuse a study whose stored values no tune of ``spec`` wrote (its digest is not a
    secret: a planted or damaged file can carry it), before any of them is used."""
    dists = distributions(spec)
    attrs = study.user_attrs
    why = ""
    for name, n in (("default_train", spec.samples), ("default_validation", spec.validation)):
        if name in attrs and not _run_values(attrs[name], n):
            why = f"its {name} is not {n} finite numbers"
    for t in study.get_trials(deepcopy=False):
        if why:
            break
        if set(t.distributions) - set(dists) or any(
            t.distributions[k] != dists[k] for k in t.distributions
        ):
            why = f"trial {t.number} has other parameters or ranges"
        elif t.state.name == "COMPLETE" and not (
            isinstance(t.value, float)
            and math.isfinite(t.value)
            and set(t.params) == set(dists)
            and _run_values(t.user_attrs.get("train_values"), spec.samples)
        ):
            why = f"trial {t.number} has no value of {spec.samples} training runs"
    if why:
        raise InputError(
            "--out",
            f"{db} is not a study this spec wrote ({why}); use --fresh to start over, or "
            "another folder",
            "command line",
        )


def _run_values(values: Any, n: int) -> bool:
    """Whether ``values`` are ``n`` per-run objective values (finite numbers)."""
    return (
        isinstance(values, list)
        and len(values) == n
        and all(
            isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
            for v in values
        )
    )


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

    from ..campaign.runner import connect_scheduler
    from ..output import output_folder

    started = time.perf_counter()
    client = None
    study = None
    # the folder is held from before the study is opened until the tune ends (the command
    # holds it already, with its output files, and this gives that hold back)
    with output_folder(out, "tune", (*TUNE_FILES, DB_FILE)):
        try:
            client = connect_scheduler(scheduler) if scheduler else None
            study, _ = open_study(spec, out, fresh)
            ev = Evaluator(spec, workers or os.cpu_count() or 1, client)
            default = spec.defaults
            attrs = study.user_attrs
            if "default_train" not in attrs or "default_validation" not in attrs:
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
                    if t.user_attrs.get("default") and fixed == default:
                        # the enqueued default: enqueue it again
                        study.enqueue_trial(fixed, user_attrs=dict(t.user_attrs))
                    continue
                _finish(study, spec, ev, t.number, t.params)
                ran += 1
                _report(progress, study, spec)
            if not study.trials and all(r.inside for r in spec.ranges):
                study.enqueue_trial(default, user_attrs={"default": True})
            replay = CmaReplay()
            # counted here, not read back from the storage twice a trial (a query each)
            complete = _complete(study)
            while complete < spec.trials:
                study.sampler = make_sampler(spec, complete, replay)
                trial = study.ask(dists)
                if trial.user_attrs.get("default"):  # the default's runs are known
                    trial.set_user_attr("train_values", default_train.tolist())
                    told = study.tell(trial, statistic(spec, default_train))
                else:
                    told = _finish(study, spec, ev, trial.number, trial.params)
                complete += told.state == TrialState.COMPLETE
                ran += 1
                _report(progress, study, spec)
            best = study.best_trial
            best_params = {k: float(v) for k, v in best.params.items()}
            best_train = np.array(best.user_attrs["train_values"])
            best_validation = ev.values(best_params, "validation")
        finally:
            if client is not None:
                client.close()
            if study is not None:
                close_study(study)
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


def _finish(study: Any, spec: TuneSpec, ev: Evaluator, number: int, params: dict[str, Any]) -> Any:
    """Evaluate trial ``number`` and tell it; returns the told (frozen) trial."""
    values = ev.values({k: float(v) for k, v in params.items()}, "train")
    trial_id = study._storage.get_trial_id_from_study_id_trial_number(study._study_id, number)
    study._storage.set_trial_user_attr(trial_id, "train_values", values.tolist())
    return study.tell(number, statistic(spec, values))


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
