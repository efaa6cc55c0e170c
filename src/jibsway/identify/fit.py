"""The fit of ``jibsway identify``: weighted least squares over simulated runs.

**Residuals.**  With ``[data]``, each record's commands are replayed through the plant (the
replay controller, RK4 at the base's ``dt`` in continuous mode, from the base's initial
state, for as long as the record lasts) and the simulated states are interpolated linearly
at the sample times; a residual is ``(simulated - measured) / noise`` per measured value.
With ``[[targets]]``, each controller runs its scenario through the batched engine
(:func:`jibsway.engine.batch.run_many`) and a residual is ``(metric - value) / sigma``,
where a time never reached counts as the run's duration
(:func:`jibsway.analysis.metrics.score`).

**Failed runs.**  A run that diverges, stops on an event, or whose values the scenario
refuses gives every residual it owes (the samples after it stopped, or all its targets) the
value ``penalty`` (default 1000 noise levels or sigmas).  Such a step raises the cost far
above any fit, so the trust region rejects it and shrinks: a fit never crashes on one.

**Minimizer.**  ``scipy.optimize.least_squares``, bounded trust-region reflective
(``method="trf"``), with the variables scaled by the Jacobian's column norms
(``x_scale="jac"``).  The Jacobian is forward differences with the step ``diff_step`` times
the parameter's scale (its start's magnitude, or 1 % of its range if that is smaller;
backward at an upper bound), all its runs in one batch over the worker threads.

**Growing horizon** (``[data]`` only).  Replayed open loop, a plant with wrong parameters
drifts away from the record (a payload 30 % too light under the recorded hoist force rises
into the trolley within a second), and a fit of the whole record from such a start sees
only penalties.  Each start is therefore fitted to the first 1/32 of every record, then,
from there, to the first 1/16, 1/8, 1/4, 1/2 and all of it (``horizons`` in ``[data]``).

**Starts.**  Start 0 is the base scenario's values.  Starts 1, 2, ... are drawn uniformly
within the bounds (log-uniformly when the lower bound is positive and the range spans a
factor of 10 or more) from ``numpy.random.default_rng(SeedSequence(seed))``, in parameter
order, so the same spec gives the same starts.  The fit with the lowest cost is kept.

**Uncertainty.**  At the best fit the Jacobian is taken again with central differences.
With ``[data]`` the residual variance is ``s^2 = sum(r^2) / (N - p)`` (1 when there are no
more residuals than parameters); with ``[[targets]]`` it is 1: a target's sigma is its
tolerance, and a misfit there is the model's, not noise to be estimated.  The covariance
``s^2 (J^T J)^-1`` is computed from the singular value decomposition of the scaled Jacobian
``J_s = J diag(scale)``, whose columns are the residuals' change per 100 % change of a
parameter.  Along a right singular vector ``v_k`` (a combination of relative changes of the
parameters) the standard error is ``s / sigma_k``.  A direction is **unidentifiable** when
that standard error exceeds :data:`REL_SE_LIMIT` (30 %: changing the combination by 30 % of
the parameters' values moves the fit by less than one standard error) or its singular value
is below :data:`SINGULAR` times the largest (numerically singular).  Every parameter with a
component of at least :data:`MEMBER` in such a direction is flagged, and the direction is
named by its combination; so is every parameter whose own standard error exceeds
:data:`REL_SE_LIMIT` of its scale (small shares of several such directions add up).  The
standard error of a parameter in a numerically singular direction is infinite, and its
correlations are undefined (NaN).
"""

from __future__ import annotations

import math
import os
import threading
import time
import warnings
from collections.abc import Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from ..analysis.metrics import score
from ..controllers.replay import ReplayController
from ..engine import SimulationResult, simulate
from ..engine.result import Status
from ..engine.system import CraneSystem, SimulationOptions
from ..errors import InputError, JibswayWarning
from ..model.devices import STATE_NAMES
from ..scenario import build
from .adequacy import FitCheck, check_fit, held_fixed
from .data import Record
from .spec import IdentifySpec, Parameter, Target

REL_SE_LIMIT = 0.3
SINGULAR = 1e-12
MEMBER = 0.3
_BOUND_TOL = 1e-6  # of the range: a value this close to a bound is at the bound


@dataclass(frozen=True)
class StartResult:
    """One least-squares start: where it began and ended."""

    x0: np.ndarray
    x: np.ndarray
    cost: float
    status: int
    message: str
    nfev: int
    njev: int


@dataclass(frozen=True)
class Estimate:
    """A fitted parameter.

    ``stderr`` is in the key's file units (inf when the data cannot determine it).
    """

    key: str
    value: float
    stderr: float
    start: float
    low: float
    high: float
    at_bound: bool
    identifiable: bool
    reliable: bool = True  # False when the model does not explain the data (FitCheck)

    @property
    def relative_stderr(self) -> float:
        """``stderr / |value|`` (inf at a value of 0)."""
        return self.stderr / abs(self.value) if self.value != 0 else math.inf


@dataclass(frozen=True)
class Direction:
    """A direction of parameter space the data cannot determine.

    ``coefficients`` are of relative changes (a component per parameter, the largest 1).
    """

    coefficients: dict[str, float]
    singular_value: float
    relative_stderr: float

    @property
    def text(self) -> str:
        """The combination in spec order, e.g. ``a.f1 - 0.50 b.f2`` (terms of at least 0.1)."""
        out = ""
        for key, c in self.coefficients.items():
            if abs(c) < 0.1:
                continue
            mag = "" if abs(abs(c) - 1.0) < 5e-3 else f"{abs(c):.2f} "
            if not out:
                out = f"{'-' if c < 0 else ''}{mag}{key}"
            else:
                out += f" {'-' if c < 0 else '+'} {mag}{key}"
        return out


@dataclass(frozen=True)
class SignalFit:
    """How one record's signal is fitted: its noise level and the residuals' RMS."""

    record: str
    signal: str
    noise: float
    estimated: bool
    samples: int
    rms_residual: float  # of the weighted residuals (about 1 for a good fit)


@dataclass(frozen=True)
class TargetFit:
    """One target: the value asked for, and the model's value at the start and the fit."""

    label: str
    controller: str
    other: str | None
    metric: str
    scenario: str
    value: float
    sigma: float
    start: float
    fitted: float


@dataclass(frozen=True)
class Curves:
    """Measured and simulated signals of one record (for the figure, not for the JSON)."""

    record: Record
    fitted: np.ndarray  # (n, len(signals)) at the sample times
    start: np.ndarray


@dataclass(frozen=True)
class FitResult:
    """What :func:`fit` found (see the module docstring)."""

    spec: IdentifySpec
    x: np.ndarray
    cost: float
    n_residuals: int
    residual_variance: float
    estimates: tuple[Estimate, ...]
    covariance: np.ndarray
    correlation: np.ndarray
    singular_values: np.ndarray
    unidentifiable: tuple[Direction, ...]
    starts: tuple[StartResult, ...]
    best: int
    runs: int
    wall: float
    cpu: float
    signals: tuple[SignalFit, ...] = ()
    targets: tuple[TargetFit, ...] = ()
    curves: tuple[Curves, ...] = field(default=(), repr=False)
    check: FitCheck = field(default_factory=lambda: FitCheck(adequate=None))

    @property
    def fit(self) -> FitCheck:
        """Whether the model explains the data (:mod:`jibsway.identify.adequacy`)."""
        return self.check

    @property
    def status(self) -> str:
        """``converged`` when the best start met a tolerance, else ``max_nfev``."""
        return "converged" if self.starts[self.best].status > 0 else "max_nfev"

    @property
    def values(self) -> dict[str, float]:
        """The fitted values by key."""
        return {e.key: e.value for e in self.estimates}

    def document(self) -> dict[str, Any]:
        """The base scenario (as written, with ``[set]``) with the fitted values."""
        return self.spec.document(self.x)

    def to_json(self) -> dict[str, Any]:
        """The content of ``identify.json``."""
        keys = self.spec.keys
        out: dict[str, Any] = {
            "spec": str(self.spec.path),
            "scenario": str(self.spec.scenario_path),
            "kind": self.spec.kind,
            "status": self.status,
            "message": self.starts[self.best].message,
            "parameters": {
                e.key: {
                    "value": e.value,
                    "stderr": e.stderr,
                    "relative_stderr": e.relative_stderr,
                    "start": e.start,
                    "bounds": [e.low, e.high],
                    "at_bound": e.at_bound,
                    "identifiable": e.identifiable,
                    "stderr_reliable": e.reliable,
                }
                for e in self.estimates
            },
            "fit": self.check.to_json(),
            "cost": self.cost,
            "n_residuals": self.n_residuals,
            "residual_variance": self.residual_variance,
            "correlation": {"keys": list(keys), "matrix": self.correlation.tolist()},
            "singular_values": self.singular_values.tolist(),
            "unidentifiable": [
                {
                    "combination": d.text,
                    "coefficients": d.coefficients,
                    "singular_value": d.singular_value,
                    "relative_stderr": d.relative_stderr,
                }
                for d in self.unidentifiable
            ],
            "starts": [
                {
                    "x0": dict(zip(keys, s.x0.tolist(), strict=True)),
                    "x": dict(zip(keys, s.x.tolist(), strict=True)),
                    "cost": s.cost,
                    "status": s.status,
                    "message": s.message,
                    "nfev": s.nfev,
                    "njev": s.njev,
                }
                for s in self.starts
            ],
            "best_start": self.best,
            "runs": self.runs,
            "wall_s": self.wall,
            "cpu_s": self.cpu,
            "settings": {
                "starts": self.spec.starts,
                "seed": self.spec.seed,
                "penalty": self.spec.penalty,
                "diff_step": self.spec.diff_step,
                "max_nfev": self.spec.max_nfev,
                "rel_se_limit": REL_SE_LIMIT,
            },
        }
        if self.signals:
            out["signals"] = [s.__dict__ for s in self.signals]
        if self.targets:
            out["targets"] = [t.__dict__ for t in self.targets]
        return out


# --------------------------------------------------------------------------- runs


def simulate_record(
    spec: IdentifySpec,
    x: Sequence[float] | np.ndarray,
    record: Record,
    until: float | None = None,
) -> SimulationResult:
    """Replay ``record``'s commands through the plant of ``spec`` at the values ``x``, up to
    its last sample (or the first step at or after ``until``).

    Raises :class:`InputError` if the scenario refuses the values.
    """
    return simulate(*_replay(spec, x, record, until))


def _replay(
    spec: IdentifySpec, x: Sequence[float] | np.ndarray, record: Record, until: float | None
) -> tuple[CraneSystem, SimulationOptions]:
    doc = spec.document(x)
    doc["controller"] = {"kind": "none"}
    sc = build(doc, str(spec.scenario_path), spec.scenario_path.parent)
    replay = ReplayController(
        nominal=sc.system.controller.nominal, file=str(record.path), table=record.replay_table
    )
    system = replace(sc.system, controller=replay)
    dt = sc.options.dt
    end = record.t[-1] if until is None else min(until, record.t[-1])
    steps = max(1, math.ceil(end / dt - 1e-9))
    options = SimulationOptions(duration=steps * dt, dt=dt, mode="continuous", method="rk4")
    return system, options


def check_replays(spec: IdentifySpec) -> None:
    """Refuse, before any run, a record whose replay cannot run at all (its size: the
    memory a run of its duration needs); one :class:`InputError` naming the record."""
    from ..engine.memory import check_run

    x0 = [p.start for p in spec.parameters]
    for rec in spec.records:
        try:
            system, options = _replay(spec, x0, rec, None)
            check_run(system, options)
            system.controller.check_run(options.dt, options.duration, options.dt)
        except InputError as err:
            raise InputError(
                "data.files",
                f"{rec.path.name} cannot be replayed to its last sample at t = {rec.t[-1]:g} s "
                f"({err.key}: {err.allowed})",
                str(spec.path),
            ) from None


def sampled(result: SimulationResult, record: Record, rows: int | None = None) -> np.ndarray:
    """The simulated signals at the record's first ``rows`` sample times (default: all);
    NaN after the run stopped."""
    cols = [STATE_NAMES.index(s) for s in record.signals]
    t = record.t[:rows]
    out = np.full((t.size, len(cols)), np.nan)
    valid = t <= result.t[-1] + 1e-9
    for j, c in enumerate(cols):
        out[valid, j] = np.interp(t[valid], result.t, result.x[:, c])
    return out


class _Problem:
    """Residuals of a spec, evaluated in batches on worker threads; counts its runs."""

    def __init__(self, spec: IdentifySpec, workers: int) -> None:
        self.spec = spec
        self.workers = workers
        self.pool = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="jibsway-fit")
        self.runs = 0
        self._lock = threading.Lock()
        self._cache: dict[bytes, np.ndarray] = {}
        self.horizon = 1.0  # the share of each record fitted (data: see HORIZONS)
        if spec.kind == "data":
            self.n = sum(r.n_measured for r in spec.records)
        else:
            self.n = len(spec.targets)
            self.pairs = sorted({(c, t.scenario) for t in spec.targets for c in _who(t)})

    def close(self) -> None:
        self.pool.shutdown(wait=True)

    def _count(self, n: int) -> None:
        with self._lock:
            self.runs += n

    def residuals(self, xs: Sequence[np.ndarray]) -> list[np.ndarray]:
        """The residual vector at each of ``xs``."""
        if self.spec.kind == "data":
            jobs = [(x, r) for x in xs for r in self.spec.records]
            parts = list(self.pool.map(lambda job: self._record(*job), jobs))
            k = len(self.spec.records)
            return [np.concatenate(parts[i * k : (i + 1) * k]) for i in range(len(xs))]
        return self._targets(xs)[0]

    def __call__(self, x: np.ndarray) -> np.ndarray:
        key = np.asarray(x, dtype=float).tobytes()
        if key not in self._cache:
            if len(self._cache) > 64:
                self._cache.clear()
            self._cache[key] = self.residuals([np.asarray(x, dtype=float)])[0]
        return self._cache[key].copy()

    # ---- data

    def set_horizon(self, share: float) -> None:
        """Fit only the samples up to ``share`` of each record's duration."""
        self.horizon = share
        self._cache.clear()

    def _record(self, x: np.ndarray, record: Record) -> np.ndarray:
        self._count(1)
        until = self.horizon * record.t[-1]
        rows = int(np.searchsorted(record.t, until * (1 + 1e-12), side="right"))
        values = record.values[:rows]
        mask = np.isfinite(values)
        try:
            result = simulate_record(self.spec, x, record, until)
        except InputError:
            return np.full(int(mask.sum()), self.spec.penalty)
        sim = sampled(result, record, rows)
        r = (sim - values) / record.noise
        out = r[mask]
        # the samples up to a stop are compared; every later one (NaN) is a penalty
        out[~np.isfinite(out)] = self.spec.penalty
        return out

    # ---- targets

    def _targets(self, xs: Sequence[np.ndarray]) -> tuple[list[np.ndarray], list[dict[str, float]]]:
        from ..analysis.metrics import table2_row
        from ..engine.batch import run_many

        spec = self.spec
        items = [(i, pair) for i in range(len(xs)) for pair in self.pairs]
        systems, options, where = [], [], []
        for j, (i, (name, scenario)) in enumerate(items):
            try:
                doc = spec.controller(name).apply(spec.document(xs[i], scenario), str(spec.path))
                sc = build(doc, str(scenario), scenario.parent)
            except InputError:
                continue
            systems.append(sc.system)
            options.append(sc.options)
            where.append(j)
        self._count(len(systems))
        size = max(1, math.ceil(len(systems) / self.workers))
        chunks = [range(k, min(k + size, len(systems))) for k in range(0, len(systems), size)]
        done = self.pool.map(
            lambda c: run_many([systems[k] for k in c], [options[k] for k in c], table2_row), chunks
        )
        outcomes = [o for chunk in done for o in chunk]
        values: list[dict[tuple[str, Any], dict[str, float] | None]] = [
            {pair: None for pair in self.pairs} for _ in xs
        ]
        durations = {}
        for j, out, opt in zip(where, outcomes, options, strict=True):
            i, pair = items[j]
            durations[pair] = opt.duration
            if out.status is Status.COMPLETED:
                values[i][pair] = out.metrics
        residuals, simulated = [], []
        for i in range(len(xs)):
            r = np.empty(len(spec.targets))
            sim: dict[str, float] = {}
            for k, t in enumerate(spec.targets):
                runs = {}
                for c in _who(t):
                    m = values[i][(c, t.scenario)]
                    runs[c] = None if m is None else (m, durations[(c, t.scenario)])
                v = target_value(t, runs)
                sim[t.label] = v
                r[k] = (v - t.value) / t.sigma if math.isfinite(v) else spec.penalty
            residuals.append(r)
            simulated.append(sim)
        return residuals, simulated

    def target_values(self, x: np.ndarray) -> dict[str, float]:
        """Each target's simulated value at ``x`` (NaN for a failed run)."""
        return self._targets([x])[1][0]

    # ---- Jacobian

    def jacobian(self, x: np.ndarray, central: bool = False) -> np.ndarray:
        """Finite-difference Jacobian at ``x``, every run of it in one batch."""
        params = self.spec.parameters
        f0 = self(x)
        points: list[np.ndarray] = []
        plan: list[tuple[int, int, float]] = []  # (column, kind, h): kind 1 forward, -1, 0 central
        for j, p in enumerate(params):
            h = self.spec.diff_step * p.scale
            up = x[j] + h <= p.high
            down = x[j] - h >= p.low
            if central and up and down:
                points += [_moved(x, j, h), _moved(x, j, -h)]
                plan.append((j, 0, h))
            elif up:
                points.append(_moved(x, j, h))
                plan.append((j, 1, h))
            else:
                points.append(_moved(x, j, -h))
                plan.append((j, -1, h))
        values = iter(self.residuals(points))
        J = np.empty((f0.size, len(params)))
        for j, kind, h in plan:
            if kind == 0:
                J[:, j] = (next(values) - next(values)) / (2 * h)
            elif kind == 1:
                J[:, j] = (next(values) - f0) / h
            else:
                J[:, j] = (f0 - next(values)) / h
        return J


def _who(t: Target) -> tuple[str, ...]:
    return (t.controller,) if t.other is None else (t.controller, t.other)


def target_value(t: Target, runs: Mapping[str, tuple[Mapping[str, float], float] | None]) -> float:
    """``t``'s value from the runs of its controllers: ``runs[name]`` is ``(metrics,
    duration)`` of a completed run, or None for a failed one (the value is then NaN)."""
    values = []
    for name in _who(t):
        run = runs.get(name)
        if run is None:
            return math.nan
        values.append(score(run[0], t.metric, run[1]))
    if t.other is None:
        return values[0]
    return values[0] / values[1] if values[1] != 0 else math.nan


def _moved(x: np.ndarray, j: int, h: float) -> np.ndarray:
    y = np.array(x, dtype=float)
    y[j] += h
    return y


# --------------------------------------------------------------------------- the fit


def starting_points(spec: IdentifySpec) -> list[np.ndarray]:
    """The starts of the module docstring: the base's values, then seeded random draws."""
    params = spec.parameters
    out = [np.array([p.start for p in params])]
    rng = np.random.default_rng(np.random.SeedSequence(spec.seed))
    for _ in range(spec.starts - 1):
        x = np.empty(len(params))
        for j, p in enumerate(params):
            if p.low > 0 and p.high / p.low >= 10:
                x[j] = math.exp(rng.uniform(math.log(p.low), math.log(p.high)))
            else:
                x[j] = rng.uniform(p.low, p.high)
        out.append(x)
    return out


def fit(spec: IdentifySpec, workers: int | None = None) -> FitResult:
    """Fit ``spec``'s parameters (module docstring); never raises on a failed run."""
    from scipy.optimize import least_squares

    started, cpu0 = time.perf_counter(), time.process_time()
    if spec.kind == "data":
        check_replays(spec)
    problem = _Problem(spec, workers or os.cpu_count() or 1)
    params = spec.parameters
    low = np.array([p.low for p in params])
    high = np.array([p.high for p in params])
    try:
        results = []
        for x0 in starting_points(spec):
            x_stage, nfev, njev = x0, 0, 0
            for share in spec.horizons if spec.kind == "data" else (1.0,):
                problem.set_horizon(share)
                res = least_squares(
                    problem,
                    x_stage,
                    jac=lambda x: problem.jacobian(np.asarray(x, dtype=float)),
                    bounds=(low, high),
                    method="trf",
                    x_scale="jac",
                    max_nfev=spec.max_nfev,
                )
                x_stage = np.asarray(res.x, dtype=float)
                nfev += int(res.nfev)
                njev += int(res.njev or 0)
            results.append(
                StartResult(
                    x0=x0,
                    x=x_stage,
                    cost=float(res.cost),
                    status=int(res.status),
                    message=str(res.message),
                    nfev=nfev,
                    njev=njev,
                )
            )
        best = min(range(len(results)), key=lambda i: (results[i].cost, i))
        x = results[best].x
        r = problem(x)
        J = problem.jacobian(x, central=True)
        analysis = _uncertainty(J, r, params, scale_of(params, x), spec.kind == "data")
        signals, targets, curves, check = _details(problem, x, np.array([p.start for p in params]))
    finally:
        problem.close()
    cov, corr, sv, directions, s2, flagged = analysis
    estimates = tuple(
        Estimate(
            key=p.key,
            value=float(x[j]),
            stderr=float(math.sqrt(cov[j, j])) if math.isfinite(cov[j, j]) else math.inf,
            start=p.start,
            low=p.low,
            high=p.high,
            at_bound=bool(min(x[j] - p.low, p.high - x[j]) <= _BOUND_TOL * (p.high - p.low)),
            identifiable=j not in flagged,
            reliable=check.adequate is not False,
        )
        for j, p in enumerate(params)
    )
    if check.warning:
        warnings.warn(check.warning, JibswayWarning, stacklevel=2)
    return FitResult(
        spec=spec,
        x=x,
        cost=float(0.5 * np.sum(r**2)),
        n_residuals=int(r.size),
        residual_variance=s2,
        estimates=estimates,
        covariance=cov,
        correlation=corr,
        singular_values=sv,
        unidentifiable=directions,
        starts=tuple(results),
        best=best,
        runs=problem.runs,
        wall=time.perf_counter() - started,
        cpu=time.process_time() - cpu0,
        signals=signals,
        targets=targets,
        curves=curves,
        check=check,
    )


def scale_of(params: Sequence[Parameter], x: np.ndarray) -> np.ndarray:
    """Per parameter, its magnitude at ``x`` (or 1 % of its range if that is smaller)."""
    return np.array([max(abs(v), 0.01 * (p.high - p.low)) for p, v in zip(params, x, strict=True)])


def _uncertainty(
    J: np.ndarray, r: np.ndarray, params: Sequence[Parameter], d: np.ndarray, estimate: bool
) -> tuple[np.ndarray, np.ndarray, np.ndarray, tuple[Direction, ...], float, set[int]]:
    n, p = J.shape
    s2 = float(np.sum(r**2) / (n - p)) if estimate and n > p else 1.0
    Js = J * d
    _, sv, vt = np.linalg.svd(Js, full_matrices=False)
    top = float(sv[0]) if sv.size and sv[0] > 0 else 0.0
    singular = sv <= SINGULAR * top if top > 0 else np.ones_like(sv, dtype=bool)
    inv2 = np.where(singular, 0.0, 1.0 / np.where(singular, 1.0, sv) ** 2)
    cov_s = s2 * (vt.T * inv2) @ vt  # the pseudo-inverse over the determined directions
    cov = cov_s * np.outer(d, d)
    # a parameter with a component in a singular direction is not determined at all
    undetermined = np.zeros(p, dtype=bool)
    for z in np.flatnonzero(singular):
        undetermined |= np.abs(vt[z]) > 1e-6
    for u in np.flatnonzero(undetermined):
        cov[u, :] = np.nan
        cov[:, u] = np.nan
        cov[u, u] = math.inf
    sd = np.sqrt(np.where(np.isfinite(np.diag(cov)), np.diag(cov), np.nan))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(sd, sd)
    corr[~np.isfinite(corr)] = np.nan
    for j in range(p):
        if not undetermined[j]:
            corr[j, j] = 1.0
    directions = []
    flagged: set[int] = set()
    for k in range(sv.size):
        rel_se = math.inf if singular[k] else math.sqrt(s2) / float(sv[k])
        if rel_se <= REL_SE_LIMIT:
            continue
        v = vt[k] / np.max(np.abs(vt[k]))
        members = np.flatnonzero(np.abs(v) >= MEMBER)
        v = v * np.sign(v[members[0]])  # the first member, in spec order, counts positive
        flagged |= {int(m) for m in members}
        directions.append(
            Direction(
                {params[j].key: float(v[j]) for j in range(p) if abs(v[j]) >= 0.01},
                float(sv[k]),
                rel_se,
            )
        )
    for j in range(p):
        if not sd[j] <= REL_SE_LIMIT * d[j]:  # NaN (undetermined) is flagged too
            flagged.add(j)
    return cov, corr, sv, tuple(directions), s2, flagged


def _details(
    problem: _Problem, x: np.ndarray, x0: np.ndarray
) -> tuple[tuple[SignalFit, ...], tuple[TargetFit, ...], tuple[Curves, ...], FitCheck]:
    spec = problem.spec
    if spec.kind == "targets":
        at_fit = problem.target_values(x)
        at_start = problem.target_values(x0)
        targets = tuple(
            TargetFit(
                label=t.label,
                controller=t.controller,
                other=t.other,
                metric=t.metric,
                scenario=str(t.scenario),
                value=t.value,
                sigma=t.sigma,
                start=at_start[t.label],
                fitted=at_fit[t.label],
            )
            for t in spec.targets
        )
        return (), targets, (), FitCheck(adequate=None)
    signals = []
    curves = []
    names, weighted, noise, estimated = [], [], [], []
    several = len(spec.records) > 1
    for rec in spec.records:
        fitted = _fitted_curve(spec, x, rec)
        start = _curve(spec, x0, rec)
        problem._count(2)
        curves.append(Curves(rec, fitted, start))
        for j, name in enumerate(rec.signals):
            mask = np.isfinite(rec.values[:, j])
            r = (fitted[:, j] - rec.values[:, j]) / rec.noise[j]
            w = r[mask]
            signals.append(
                SignalFit(
                    record=str(rec.path),
                    signal=name,
                    noise=float(rec.noise[j]),
                    estimated=rec.estimated[j],
                    samples=int(mask.sum()),
                    rms_residual=float(np.sqrt(np.nanmean(w**2))) if w.size else math.nan,
                )
            )
            names.append(f"{rec.path.stem}:{name}" if several else name)
            weighted.append(r)
            noise.append(float(rec.noise[j]))
            estimated.append(rec.estimated[j])
    check = check_fit(
        names, weighted, noise, estimated, len(spec.parameters), held_fixed(spec.keys)
    )
    return tuple(signals), (), tuple(curves), check


def _fitted_curve(spec: IdentifySpec, x: np.ndarray, rec: Record) -> np.ndarray:
    """The replay at the best fit, which must reach the record's end: a fit whose replay
    fails has no result (one :class:`InputError` naming the record and why)."""
    where = f"the replay of {rec.path.name} at the fitted values"
    try:
        result = simulate_record(spec, x, rec)
    except InputError as err:
        raise InputError(
            "(fit)", f"{where} was refused: {err.key}: {err.allowed}", str(spec.path)
        ) from None
    if not result.ok or result.t[-1] < rec.t[-1] - 1e-9:
        raise InputError(
            "(fit)",
            f"{where} stopped at t = {result.t[-1]:.4g} s of {rec.t[-1]:.4g} s "
            f"({result.status.value}: {result.message}); the fit found no values within the "
            "bounds whose replay runs to the record's end",
            str(spec.path),
        )
    return sampled(result, rec)


def _curve(spec: IdentifySpec, x: np.ndarray, rec: Record) -> np.ndarray:
    try:
        return sampled(simulate_record(spec, x, rec), rec)
    except InputError:
        return np.full(rec.values.shape, np.nan)
