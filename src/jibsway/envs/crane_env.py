"""``TowerCraneEnv``: the tower crane as a Gymnasium environment, stepped by the compiled engine."""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any, cast

import gymnasium
import numpy as np
from gymnasium import spaces

from .._io import resolve
from .._validate import nonnegative, positive, shown
from ..controllers import REGISTRY
from ..controllers.hosted import HostController, HostRun, HostStepper
from ..controllers.python import HeldCommand
from ..controllers.residual import ResidualController
from ..engine.contract import make_data, make_model
from ..engine.events import collect
from ..engine.host import HostStepError, host_command, host_sample
from ..engine.plan import fixed_step, route
from ..engine.rk4 import log_final, run_rk4
from ..engine.status import STATUS_EVENT, STATUS_OF_CODE, STATUS_OK, refine
from ..engine.system import CraneSystem
from ..errors import InputError
from ..model.devices import INPUT_NAMES, STATE_NAMES
from ..model.drives import DRIVE_AXES
from ..scenario import Scenario, build, read_toml
from ..scenario.shipped import locate
from ..scenario.vary import Vary
from . import DEFAULT_CONTROL_DT, DEFAULT_SCENARIO
from ._kernels import N_OBS, observe
from .spaces import observation_bounds

REWARD_WEIGHTS: dict[str, float] = {"tracking": 1.0, "swing": 1.0, "effort": 0.01, "stop": 10.0}
"""Default reward weights (see :class:`TowerCraneEnv`)."""

OBSERVATION_NAMES = (
    *(f"y_{n}" for n in STATE_NAMES),
    *(f"r_{a}" for a in ("alpha", "x", "l")),
    *(f"r_{a}_dot" for a in ("alpha", "x", "l")),
    *(f"r_{a}_ddot" for a in ("alpha", "x", "l")),
)


def _read_scenario(
    scenario: str | Path | Mapping[str, Any] | None,
) -> tuple[dict[str, Any], str, Path | None]:
    """The raw scenario document, its source name and the folder relative paths start from."""
    if scenario is None:
        return read_toml(DEFAULT_SCENARIO), str(DEFAULT_SCENARIO), DEFAULT_SCENARIO.parent
    if isinstance(scenario, str | Path):
        path = locate(scenario, "scenario")  # a file, or a shipped name ("paper/fig2")
        return read_toml(path), str(path), resolve(path, "scenario", str(path)).parent
    if isinstance(scenario, Mapping):
        return copy.deepcopy(dict(scenario)), "<dict>", None
    raise InputError(
        "scenario", f"must be a path or a scenario table (dict), got {type(scenario).__name__}"
    )


def _weights(table: Any, source: str) -> dict[str, float]:
    if table is None:
        return {}
    if not isinstance(table, Mapping):
        raise InputError("reward", "must be a table of weights", source)
    out = {}
    for key, value in table.items():
        if key not in REWARD_WEIGHTS:
            allowed = ", ".join(REWARD_WEIGHTS)
            raise InputError(f"reward.{key}", f"unknown key; allowed: {allowed}", source)
        try:
            out[key] = nonnegative(f"reward.{key}", value)
        except InputError as err:
            raise err.with_source(source) from None
    return out


def _uses_seed(system: CraneSystem) -> bool:
    """True when the scenario's ``seed`` changes the run (noise or gusts are on)."""
    return (
        system.sensor.noisy
        or any(p.kind == "noise" for p in system.disturbance.parts)
        or (system.wind.enabled and system.wind.gust_rms > 0)
        or (system.wind.turbulent and system.wind.sigma > 0)
    )


DTYPES = (np.dtype(np.float32), np.dtype(np.float64))
"""The dtypes the spaces may take: float32 (the default, what RL libraries train in) or
float64 (the engine's own numbers, bit for bit)."""


def _dtype(dtype: Any) -> np.dtype[Any]:
    """``dtype`` as one of :data:`DTYPES`, or the one-line refusal."""
    refused = InputError("dtype", f"must be numpy.float32 or numpy.float64, got {shown(dtype, 80)}")
    if dtype is None or isinstance(dtype, np.ndarray | int | float):  # np.dtype(None) is float64
        raise refused
    try:
        got = np.dtype(dtype)
    except (TypeError, ValueError):
        raise refused from None
    if got not in DTYPES:
        raise refused
    return got


SPEED_NAMES = ("v_alpha", "v_x", "v_l")
"""The action's entry on a speed-mode axis: the speed set-point [rad/s, m/s, m/s]."""


def _action_names(system: CraneSystem) -> tuple[str, str, str]:
    """Each axis's action: its input (``T``, ``Fx``, ``Fl``) or, on a speed-mode drive, its
    speed set-point (:data:`SPEED_NAMES`)."""
    names = [
        SPEED_NAMES[i] if d is not None and d.mode == "speed" else INPUT_NAMES[i]
        for i, d in enumerate(system.actuator.drives)
    ]
    return (names[0], names[1], names[2])


def _default_limit(system: CraneSystem, source: str) -> tuple[float, ...]:
    """The action bounds a scenario implies: the actuator's saturation on a force axis, the
    drive's speed limit at the axis (``speed_max / k``) on a speed-mode one; each finite."""
    out = []
    for i, drive in enumerate(system.actuator.drives):
        if drive is not None and drive.mode == "speed":
            v = drive.speed_max / drive.k
            if not math.isfinite(v):
                raise InputError(
                    f"drives.{DRIVE_AXES[i]}.speed_max",
                    "a speed-mode action space needs a finite speed limit; set it or "
                    "pass action_limit=[...]",
                    source,
                )
        else:
            v = system.actuator.max_abs[i]
            if not math.isfinite(v):
                raise InputError(
                    f"actuator.{INPUT_NAMES[i]}_max",
                    "the action space needs finite actuator limits; set them or "
                    "pass action_limit=[T, Fx, Fl]",
                    source,
                )
        out.append(v)
    return tuple(out)


def _effort_scale(system: CraneSystem, limit: np.ndarray, weight: float, source: str) -> np.ndarray:
    """What the reward's effort term divides the applied input by: the action bound on a
    force axis; on a speed-mode axis (whose action is a speed) the drive's largest force at
    the axis, ``k torque_max`` [N m, N] (any finite number when the effort weighs 0)."""
    out = limit.copy()
    for i, drive in enumerate(system.actuator.drives):
        if drive is None or drive.mode != "speed":
            continue
        f = drive.k * drive.torque_max
        if not math.isfinite(f):
            if weight > 0.0:
                raise InputError(
                    f"drives.{DRIVE_AXES[i]}.torque_max",
                    "the reward's effort term divides the drive's force by its limit; "
                    "set it or reward effort = 0",
                    source,
                )
            f = 1.0
        out[i] = f
    return out


def _action(action: Any, names: tuple[str, ...] = INPUT_NAMES) -> np.ndarray:
    """``action`` as 3 finite float64 numbers, or the one-line refusal (no traceback for a
    dict, a string or a complex number; shown without the value's own line breaks)."""
    refused = InputError(
        "action",
        f"must be 3 finite real numbers [{', '.join(names)}], got {shown(action, 80)}",
    )
    try:
        a = np.asarray(action)
    except (TypeError, ValueError):
        raise refused from None
    # a complex action would lose its imaginary part, a bool or string array is no command;
    # clipping would pass NaN through, and broadcasting would accept a scalar
    if a.dtype.kind not in "iuf" or a.shape != (3,):
        raise refused
    a = a.astype(np.float64)
    if not np.all(np.isfinite(a)):
        raise refused
    return a


class TowerCraneEnv(gymnasium.Env[np.ndarray, np.ndarray]):
    """The 5-DOF tower crane of a scenario file as a Gymnasium environment.

    One :meth:`step` advances the compiled RK4 engine (:func:`jibsway.engine.rk4.run_rk4`)
    over ``control_dt``; between steps the engine keeps its state, so an episode with a
    zero residual is the same computation as :func:`jibsway.engine.simulate`.

    Parameters
    ----------
    scenario
        A scenario file, a scenario document (the dict a TOML file reads as), or ``None``
        for ``scenarios/gym/tower_crane_v0.toml`` (the paper's task with actuator limits).
        Two extra top-level tables are read and removed before the scenario is built:
        ``[vary]`` (see below) and ``[reward]`` (weights, see below).
    base_controller
        ``None``: the action is the drive command ``[T, Fx, Fl]`` (N m, N, N), with a
        speed set-point in place of the input on each axis whose drive is in
        ``mode = "speed"`` (``[drives.*]``: ``v_alpha`` [rad/s], ``v_x``, ``v_l`` [m/s]).  A
        controller kind (``"rasmc"``, ``"pd"``, ``"lqr"``, ...): the action is a residual
        added to that controller's command, before saturation and rate limits.  The
        controller's options are the scenario's ``[controller]`` table when its ``kind``
        is this one, its defaults otherwise.
    control_dt
        Time per step [s], a whole multiple of the scenario's ``dt``.  Default: the
        scenario's ``control_dt`` in ``mode = "sampled"`` (the base controller then samples
        at the same instants as the agent), 10 ms in continuous mode (the base controller
        runs at every RK4 stage and the action is held over the step).
    vary
        A ``[vary]`` table (:mod:`jibsway.scenario.vary` syntax) used instead of the
        scenario's own.  Every :meth:`reset` draws all its keys (one value of each grid)
        from the environment's generator.
    reward
        Reward weights, over the scenario's ``[reward]`` table, over
        :data:`REWARD_WEIGHTS`.
    action_limit
        Bounds of the action Box, one per axis in that axis's action units; default the
        scenario's actuator saturation ``[T_max, Fx_max, Fl_max]`` on a force axis and the
        drive's speed limit at the axis, ``speed_max / k`` (``k = gear_ratio / radius``;
        rad/s, m/s), on a speed-mode axis, each of which must then be finite.
    normalize_actions
        Actions in ``[-1, 1]^3``, scaled by the bounds (what most RL libraries expect).
        Without ``action_limit`` the bounds that scale are the episode's: with ``[vary]``
        drawing a drive's ``speed_max`` (or ``gear_ratio``, ``radius``, an actuator
        saturation), action 1 is the drawn scenario's limit, so the Box stays
        ``[-1, 1]^3`` and every draw's whole range is reachable.  Unnormalized, the Box
        is the base scenario's bounds (a Gymnasium space cannot change between episodes)
        and a command is clipped at the drawn limit within it: a draw above the base's
        limit is then not reachable beyond it; pass ``action_limit`` (the widest draw) or
        use ``normalize_actions``.
    dtype
        The dtype of both spaces and of the observations: ``numpy.float32`` (default; what
        stable-baselines3 and most RL libraries train in, so their checkers are silent) or
        ``numpy.float64`` (the engine's numbers unrounded).  The engine integrates in float64
        either way; only the observation handed out is rounded to float32, each entry to
        the nearest float32 (about 7 significant digits: 6e-8 relative).  Actions of either
        dtype are accepted and used in float64.
    reseed
        Each reset sets the scenario's ``seed`` from the environment's generator, so sensor
        noise, noise disturbances and gusts differ per episode and follow
        ``reset(seed=...)``.  ``False`` keeps the file's seed.  Seeds given explicitly in
        the file (``sensor.seed``, ``wind.seed``, a part's ``seed``) win either way.

    Notes
    -----
    *Action*: a Box of shape (3,), :attr:`action_names`: ``[T, Fx, Fl]`` (a speed-mode
    axis's speed set-point in its place) or their residuals, bounded by ``action_limit`` (or
    ``[-1, 1]^3`` with ``normalize_actions``); values outside are clipped to the bounds in
    float64 (not to their float32 roundings).  The actuator's saturation and rate limits
    still act on the sum, and a speed-mode drive its ramp, speed loop and torque limit.

    *Observation*: 19 numbers of ``dtype``, :data:`OBSERVATION_NAMES`: the measured state
    ``[q (5), qd (5)]`` through the scenario's sensor model (noise, quantization, delay; SI,
    rad) at the current sample, then the reference ``[r, r_dot, r_ddot]`` of
    ``(alpha, x, l)``.  :attr:`state` and :meth:`trajectory` give the true state in float64.

    *Reward* of a step that ends at sample ``k`` after ``h`` seconds::

        -h (w_tracking |q_a - r|^2 + w_swing (theta1^2 + theta2^2) + w_effort |u / u_lim|^2)
        - w_stop  (only on the step that terminates)

    with ``q_a = [alpha, x, l]`` and the swing angles the *true* state at ``k`` (rad, m),
    ``u`` the input applied at the start of the step (after saturation; on a driven axis the
    drive's force ``k tau_m`` at the axis) and ``u_lim`` the action bounds on a force axis,
    the drive's largest force ``k torque_max`` on a speed-mode axis (whose action is a
    speed: the effort stays a force over its limit).  The return of an episode is thus a
    time integral that does not depend on ``control_dt``.

    *Episode end*: ``terminated`` when the engine stops the run (a limit configured to
    ``stop`` in ``[events]``, a non-finite state, the rope or swing domain), checked as
    :func:`~jibsway.engine.simulate` does: at the start of each integration step, with
    the input applied there; ``truncated`` at the scenario's ``duration``.  A limit
    crossed in the last integration step of a step is therefore reported by the next
    step, which then takes no time (the run ends at the sample where it was seen).  The final
    ``info`` has ``status`` and ``events`` (the limits crossed, as in ``metrics.json``).

    *Determinism*: ``reset(seed=s)`` followed by the same actions gives bit-identical
    observations and rewards.
    """

    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": 30}  # noqa: RUF012

    def __init__(
        self,
        scenario: str | Path | Mapping[str, Any] | None = None,
        *,
        base_controller: str | None = None,
        control_dt: float | None = None,
        vary: Mapping[str, Any] | None = None,
        reward: Mapping[str, float] | None = None,
        action_limit: Sequence[float] | None = None,
        normalize_actions: bool = False,
        reseed: bool = True,
        render_mode: str | None = None,
        dtype: Any = np.float32,
    ) -> None:
        if not (
            render_mode is None or (isinstance(render_mode, str) and render_mode == "rgb_array")
        ):
            raise InputError(
                "render_mode", f'must be None or "rgb_array", got {shown(render_mode, 80)}'
            )
        doc, source, base_dir = _read_scenario(scenario)
        file_vary = doc.pop("vary", None)
        file_reward = doc.pop("reward", None)
        self._source = source
        self._base_dir = base_dir
        self._vary = Vary.from_table(vary if vary is not None else file_vary, source)
        w = {**REWARD_WEIGHTS, **_weights(file_reward, source), **_weights(reward, "reward=")}
        self.reward_weights: dict[str, float] = w
        self._weights = np.array([w["tracking"], w["swing"], w["effort"]])
        self._stop_penalty = w["stop"]

        table = doc.get("controller", {})
        if not isinstance(table, dict):
            raise InputError("controller", "must be a table", source)
        if base_controller is None:
            doc["controller"] = {"kind": "none"}
        elif not isinstance(base_controller, str) or base_controller not in REGISTRY:
            listed = ", ".join(f'"{k}"' for k in REGISTRY)
            raise InputError("base_controller", f"must be None or one of {listed}")
        elif table.get("kind", "pd") != base_controller:
            doc["controller"] = {"kind": base_controller}
        self.base_controller = base_controller
        self._doc = doc
        if not isinstance(reseed, bool | np.bool_):
            raise InputError("reseed", f"must be True or False, got {shown(reseed, 80)}")
        self._reseed = bool(reseed)

        base = build(doc, source, base_dir)  # refuse a bad scenario now, not at reset
        route(base.system, base.options).check_memory(source=source)  # one that cannot fit
        self._resolved = base.resolved
        vary_source = "vary=" if vary is not None else source
        self._vary.refuse(
            {
                "controller": "the controller is base_controller's",
                "seed": "reset(seed=...) seeds every episode",
                "method": "the environment steps the compiled RK4 engine",
                "mode": "the environment sets how the controller is sampled",
                "dt": "the step is fixed for the environment's life",
                "control_dt": "the environment's step is fixed for its life",
            },
            vary_source,
        )
        if self._vary.distributions:  # every key must exist: check now, not at the first reset
            try:
                build(self._vary.apply(doc, self._vary.central(), self._resolved), source, base_dir)
            except InputError as err:
                raise InputError(err.key, err.allowed, vary_source) from None
        if not fixed_step(base.options):
            raise InputError(
                "method", 'the environment steps the compiled engine: use "rk4"', source
            )
        if control_dt is None:
            sampled = base.options.mode == "sampled"
            control_dt = base.options.control_dt if sampled else DEFAULT_CONTROL_DT
        self.control_dt = positive("control_dt", control_dt)
        replace(base.options, control_dt=self.control_dt)  # a whole multiple of dt?

        self.action_names = _action_names(base.system)
        if action_limit is None:
            limit = _default_limit(base.system, source)
        else:
            if (
                not isinstance(action_limit, Sequence | np.ndarray)
                or getattr(action_limit, "ndim", 1) != 1
                or len(action_limit) != 3
            ):
                raise InputError(
                    "action_limit", f"needs 3 entries [{', '.join(self.action_names)}]"
                )
            limit = tuple(positive(f"action_limit[{i}]", v) for i, v in enumerate(action_limit))
        # without action_limit the scale follows each episode's drawn scenario (reset)
        self._drawn_limit = action_limit is None
        self._u_scale = np.array(limit, dtype=np.float64)
        self._effort_scale = _effort_scale(base.system, self._u_scale, w["effort"], source)
        if not isinstance(normalize_actions, bool):
            raise InputError(
                "normalize_actions", f"must be True or False, got {normalize_actions!r}"
            )
        self._normalize = normalize_actions
        self._dtype = _dtype(dtype)
        bound = np.ones(3) if self._normalize else self._u_scale
        # the clip uses the float64 bounds: a float32 bound may lie an ulp outside the limit
        self._low = -bound
        self._high = bound.copy()
        t = self._dtype.type
        # the bounds are cast here (gymnasium warns when it lowers their precision itself);
        # rounding to nearest is monotonic, so an observation within the float64 bounds is
        # within their float32 roundings once rounded too
        self.action_space = spaces.Box(t(-bound), t(bound), shape=(3,), dtype=t)
        low, high = observation_bounds(base, N_OBS, bool(self._vary.distributions))
        self.observation_space = spaces.Box(t(low), t(high), shape=(N_OBS,), dtype=t)
        self.observation_names = OBSERVATION_NAMES
        self.render_mode = render_mode
        # a video plays in real time: one frame per step
        self.metadata = {**type(self).metadata, "render_fps": round(1.0 / self.control_dt)}
        every = max(1, round(self.control_dt / base.options.dt))
        self.max_episode_steps = math.ceil(base.options.n_steps / every)  # for gymnasium.make
        self._renderer: Any = None

        self._cached: tuple[dict[str, Any], Scenario] | None = None
        self._scenario: Scenario = base
        self._done = True
        self._k = 0
        self._n = 0
        self._out_x = np.zeros((1, 10))

    # ------------------------------------------------------------------ episodes

    @property
    def scenario(self) -> Scenario:
        """The scenario of the current episode (after ``[vary]`` and the seed)."""
        return self._scenario

    @property
    def state(self) -> np.ndarray:
        """The true state ``[q, qd]`` at the current sample (a copy)."""
        return self._out_x[self._k].copy()

    def trajectory(self) -> np.ndarray:
        """True states of the episode so far, one row per integration step (a copy)."""
        return self._out_x[: self._k + 1].copy()

    def _episode_scenario(self, doc: dict[str, Any]) -> Scenario:
        """Build ``doc``, reusing the last build when only a seed that does not matter moved."""
        unseeded = {k: v for k, v in doc.items() if k != "seed"}
        if self._cached is not None:
            last_doc, last = self._cached
            if last_doc == doc or (last_doc == unseeded and not _uses_seed(last.system)):
                return last
        sc = build(doc, self._source, self._base_dir)
        self._cached = (doc if _uses_seed(sc.system) else unseeded, sc)
        return sc

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode; draws ``[vary]`` and the episode's seed from the generator."""
        super().reset(seed=seed)
        if options:
            raise InputError("options", f"reset takes no options, got {sorted(options)}")
        rng = self.np_random
        values = self._vary.draw_all(rng) if self._vary.distributions else {}
        doc = self._vary.apply(self._doc, values, self._resolved) if values else self._doc
        if self._reseed:  # drawn after [vary], always, so the stream does not depend on caching
            doc = {**doc, "seed": int(rng.integers(0, 2**31))}
        sc = self._episode_scenario(doc)
        self._scenario = sc
        if self._drawn_limit and values:
            # [vary] may move a speed limit or a saturation: the Box stays, the scale moves
            self._u_scale = np.array(_default_limit(sc.system, self._source), dtype=np.float64)
            effort = self.reward_weights["effort"]
            self._effort_scale = _effort_scale(sc.system, self._u_scale, effort, self._source)
        opts = replace(sc.options, control_dt=self.control_dt)
        base = host = sc.system.controller
        hosted = route(sc.system, opts).path == "host"
        if hosted:  # python, mpc: its command goes into cp each step
            base = HeldCommand(nominal=host.nominal)
        system = replace(sc.system, controller=ResidualController(base=base))
        route(system, opts).check_memory(source=self._source)  # before the episode's arrays
        model = make_model(system, opts)
        n = opts.n_steps
        dt = opts.dt
        data = make_data(model, n + 1)
        self._model = model
        self._data = data
        self._limits = system.limits
        self._cp = model.ctrl_params  # the engine reads the residual from its last three entries
        every = opts.control_every
        out_x = data.out_x
        out_u = data.out_u
        self._out_x = out_x
        self._out_u = out_u  # for render()
        self._dt = dt
        self._every = every
        self._n = n
        self._k = 0
        self._done = False
        self._host: tuple[HostController, HostStepper] | None = None
        if hosted:
            held = cast(HostController, host)
            self._host = (held, held.stepper())
            run = HostRun(dt, self.control_dt, n * dt, system.reference)
            self._host[1].reset(run)  # a failing reset is the caller's error, as at build
        obs = np.empty(N_OBS)
        observe(0, 0, 0.0, model, data, obs, self._effort_scale, self._weights)
        return self._handed(obs), {"t": 0.0, "vary": values}

    def _base_command(self, k: int) -> str | None:
        """A host base controller's command at sample ``k`` into ``cp[:3]``; else why not."""
        assert self._host is not None
        ctrl, stepper = self._host
        t = k * self._dt
        host_sample(k, t, self._model, self._data)  # into the workspace's y and buf9
        y, ref = self._data.ws.y, self._data.ws.buf9
        try:
            self._cp[:3] = host_command(stepper, ctrl, t, y, ref)[:3]
        except HostStepError as f:
            return f"stopped at t = {t:.4f} s: controller {ctrl.label()} failed: {f}"
        return None

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Hold ``action`` for ``control_dt`` (or until the run stops)."""
        if self._done:
            raise gymnasium.error.ResetNeeded("the episode has ended: call reset()")
        a = _action(action, self.action_names)
        u = np.minimum(np.maximum(a, self._low), self._high)
        if self._normalize:
            u = u * self._u_scale
        elif self._drawn_limit:  # the episode's own limit, within the Box's
            u = np.minimum(np.maximum(u, -self._u_scale), self._u_scale)
        self._cp[-3:] = u
        k = self._k
        failed = self._base_command(k) if self._host is not None else None
        if failed is not None:  # the base controller gave no command: the episode ends
            self._done = True
            obs = np.empty(N_OBS)
            observe(
                k, k, k * self._dt, self._model, self._data, obs, self._effort_scale, self._weights
            )
            stop = {"t": k * self._dt, "status": "controller_failed", "message": failed}
            return self._handed(obs), -self._stop_penalty, True, False, stop
        k_end = min(self._n, k + self._every)
        status, last = run_rk4(k, k_end, self._model, self._data)
        terminated = status != STATUS_OK
        truncated = False
        if not terminated and last == self._n:
            # as simulate() does: the limits are checked at the final sample too
            hit = log_final(last, self._model, self._data)
            if hit >= 0:
                status = STATUS_EVENT
                self._data.fail[1] = float(hit)  # which event: its status (refine)
                terminated = True
            else:
                truncated = True
        t = last * self._dt
        obs = np.empty(N_OBS)
        rate = observe(last, k, t, self._model, self._data, obs, self._effort_scale, self._weights)
        reward = -rate * (last - k) * self._dt
        if terminated:
            reward -= self._stop_penalty
        self._k = last
        info: dict[str, Any] = {"t": t}
        if terminated or truncated:
            self._done = True
            info["status"] = refine(STATUS_OF_CODE[status], int(self._data.fail[1])).value
            info["events"] = [e.to_dict() for e in collect(self._limits, self._data.ev_out)]
        return self._handed(obs), float(reward), terminated, truncated, info

    def _handed(self, obs: np.ndarray) -> np.ndarray:
        """The float64 observation ``obs`` in the spaces' dtype.  A value beyond float32's
        range becomes +-inf (it lies outside the Box in float64 already) without numpy's
        overflow warning."""
        if self._dtype == obs.dtype:
            return obs
        with np.errstate(over="ignore"):
            return obs.astype(self._dtype)

    # ------------------------------------------------------------------ rendering

    def render(self) -> np.ndarray | None:
        """``render_mode="rgb_array"``: the crane at the current sample, as ``animate`` draws
        it (3-D view, swing angles and trolley force so far), shape (384, 768, 3), uint8.

        ``None`` without a render mode.  See :mod:`jibsway.envs.render`.
        """
        if self.render_mode != "rgb_array":
            return None
        from .render import EnvRenderer

        if self._renderer is None:
            self._renderer = EnvRenderer(self._scenario, Path(self._source).stem)
        self._renderer.reset(self._scenario)
        k = self._k
        t = np.arange(k + 1) * self._scenario.options.dt
        u = self._out_u[: k + 1] if hasattr(self, "_out_u") else np.zeros((k + 1, 3))
        return np.asarray(self._renderer.frame(t, self._out_x[: k + 1], u))

    def close(self) -> None:
        """Free the renderer's figure."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
