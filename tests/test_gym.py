"""The Gymnasium environment: registration, API conformance, determinism, and that its
steps are the engine's own computation (checked against simulate() runs of other
controllers, never against the environment's own numbers)."""

from __future__ import annotations

import math
import subprocess
import sys
import textwrap
import warnings
from pathlib import Path

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")

from gymnasium.utils.env_checker import check_env  # noqa: E402

from jibsway.engine import simulate  # noqa: E402
from jibsway.envs import ENV_ID  # noqa: E402
from jibsway.envs.crane_env import DEFAULT_SCENARIO, TowerCraneEnv  # noqa: E402
from jibsway.errors import InputError  # noqa: E402
from jibsway.scenario import build, read_toml  # noqa: E402

LIMITS = {"T_max": 10.0, "Fx_max": 15.0, "Fl_max": 30.0}


def run_fresh(code: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)],
        capture_output=True,
        text=True,
        timeout=300,
    )


def rollout(env, seed: int, n: int | None = None) -> tuple[np.ndarray, np.ndarray, list]:
    """Observations and rewards of one episode with actions from a seeded action space."""
    obs, _ = env.reset(seed=seed)
    env.action_space.seed(seed)
    observations, rewards, infos = [obs], [], []
    while n is None or len(rewards) < n:
        obs, r, term, trunc, info = env.step(env.action_space.sample())
        observations.append(obs)
        rewards.append(r)
        infos.append(info)
        if term or trunc:
            break
    return np.array(observations), np.array(rewards), infos


# ----------------------------------------------------------------------------- registration


def test_entry_point_registers_without_importing_jibsway():
    # what gymnasium 0.26-0.29 do on import: call every "gymnasium.envs" entry point in the
    # namespace of its name; gymnasium 1.x no longer does, see the next test
    proc = run_fresh(
        """
        import sys
        from importlib.metadata import entry_points
        import gymnasium
        from gymnasium.envs.registration import namespace
        assert not any(m.startswith("jibsway") for m in sys.modules)
        (ep,) = [e for e in entry_points(group="gymnasium.envs") if e.name == "jibsway"]
        with namespace(ep.name):
            ep.load()()
        env = gymnasium.make("jibsway/TowerCrane-v0")
        obs, _ = env.reset(seed=0)
        obs, r, term, trunc, info = env.step(env.action_space.sample())
        print(type(env.unwrapped).__name__, obs.shape)
        """
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["TowerCraneEnv", "(19,)"]


def test_make_with_module_prefix_in_a_fresh_process():
    proc = run_fresh(
        """
        import sys
        import gymnasium
        assert not any(m.startswith("jibsway") for m in sys.modules)
        env = gymnasium.make(
            "jibsway.envs:jibsway/TowerCrane-v0", base_controller="pd", control_dt=0.02
        )
        obs, _ = env.reset(seed=3)
        env.step(env.action_space.sample())
        print(type(env.unwrapped).__name__, env.unwrapped.control_dt)
        """
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["TowerCraneEnv", "0.02"]


def test_core_does_not_import_gymnasium_or_control():
    proc = run_fresh(
        """
        import sys
        import jibsway, jibsway.engine, jibsway.scenario, jibsway.controllers
        import jibsway.analysis.linear, jibsway.analysis.linear_cli
        print(sorted(m for m in ("gymnasium", "control") if m in sys.modules))
        """
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "[]"


# ----------------------------------------------------------------------------- API


def _checked_warnings(env) -> list[str]:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env)
    return [str(w.message) for w in caught]


def test_check_env_normalized_has_no_warnings():
    env = gymnasium.make(ENV_ID, base_controller="rasmc", normalize_actions=True)
    assert _checked_warnings(env.unwrapped) == []


def test_check_env_physical_units_only_recommends_normalizing():
    env = gymnasium.make(ENV_ID, normalize_actions=False)  # N m and N, as the class by default
    assert env.action_space.high.tolist() == TowerCraneEnv().action_space.high.tolist()
    messages = _checked_warnings(env.unwrapped)
    assert len(messages) == 1 and "normalized space" in messages[0]


def test_the_registered_id_normalizes_actions_so_check_env_is_silent():
    env = gymnasium.make(ENV_ID)
    assert (
        env.action_space.low.tolist() == [-1.0] * 3 and env.action_space.high.tolist() == [1.0] * 3
    )
    assert _checked_warnings(env.unwrapped) == []
    physical = gymnasium.make(ENV_ID, normalize_actions=False)
    assert physical.action_space.high.tolist() == [10.0, 15.0, 30.0]  # the scenario's limits


# ----------------------------------------------------------------------------- the id


def test_make_after_import_jibsway_in_a_fresh_process():
    # gymnasium 1.x has no plugins: `import jibsway` must be enough, in either order,
    # without importing gymnasium itself
    proc = run_fresh(
        """
        import sys, importlib.util
        import jibsway
        assert "gymnasium" not in sys.modules
        assert importlib.util.find_spec("gymnasium") is not None  # a probe does not spend it
        import gymnasium
        env = gymnasium.make("jibsway/TowerCrane-v0")
        env.reset(seed=0)
        env.step(env.action_space.sample())
        print(type(env.unwrapped).__name__, env.spec.max_episode_steps)
        """
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["TowerCraneEnv", "1500"]
    proc = run_fresh(
        """
        import gymnasium
        import jibsway
        print(type(gymnasium.make("jibsway/TowerCrane-v0").unwrapped).__name__)
        """
    )
    assert proc.returncode == 0 and proc.stdout.strip() == "TowerCraneEnv", proc.stderr


def test_import_jibsway_where_gymnasium_is_not_installed():
    proc = run_fresh(
        """
        import sys, importlib.abc
        class NoGym(importlib.abc.MetaPathFinder):
            def find_spec(self, name, path, target=None):
                if name == "gymnasium" or name.startswith("gymnasium."):
                    raise ModuleNotFoundError(f"No module named {name!r}")
        sys.meta_path.insert(0, NoGym())
        import jibsway
        from jibsway.scenario import load
        try:
            import gymnasium
        except ModuleNotFoundError as exc:
            print("no gymnasium:", exc.name if exc.name else exc)
        print("gymnasium" in sys.modules)
        """
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.splitlines()[-1] == "False"
    assert "JibswayWarning" not in proc.stderr and "Traceback" not in proc.stderr


def test_import_jibsway_stays_light():
    proc = run_fresh(
        """
        import sys, time
        t = time.perf_counter()
        import jibsway
        heavy = ("gymnasium", "matplotlib", "numba", "tqdm", "platformdirs")
        print(time.perf_counter() - t, sorted(m for m in sys.modules if m.startswith(heavy)))
        """
    )
    assert proc.returncode == 0, proc.stderr
    _took, modules = proc.stdout.split(maxsplit=1)
    assert modules.strip() == "[]"


# ----------------------------------------------------------------------------- dtypes


def test_spaces_pass_stable_baselines3s_checks_without_torch():
    """The conditions of stable-baselines3's ``check_env`` (stable_baselines3/common/
    env_checker.py, release 2.9.2), replicated here so that no torch is needed: each
    ``warnings.warn`` or ``assert`` there is named beside its check."""
    env = gymnasium.make(ENV_ID)
    obs_space, act_space = env.observation_space, env.action_space
    # check_env: "Your action space has dtype ..., we recommend using np.float32"
    assert act_space.dtype == np.dtype(np.float32)
    # check_env: "We recommend you to use a symmetric and normalized Box action space"
    assert not (
        np.any(np.abs(act_space.low) != np.abs(act_space.high))
        or np.any(act_space.low != -1)
        or np.any(act_space.high != 1)
    )
    # check_env: "Continuous action space must have a finite lower and upper bound"
    assert np.all(np.isfinite(np.array([act_space.low, act_space.high])))
    # _check_box_obs: a 1-D observation is neither an image nor "unconventional"
    assert len(obs_space.shape) == 1
    # _check_obs, on reset's and step's observation: shape, np.can_cast to the space's
    # dtype, within the bounds, Box.contains
    obs, info = env.reset(seed=0)
    observations = [obs]
    env.action_space.seed(0)
    rewards = []
    for _ in range(10):  # _check_nan: ten random steps through VecCheckNan
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        observations.append(obs)
        rewards.append(reward)
        assert isinstance(reward, float) and isinstance(terminated, bool)
        assert isinstance(truncated, bool) and isinstance(info, dict)
        if terminated or truncated:  # as sb3's vector env does
            observations.append(env.reset()[0])
    for obs in observations:
        assert isinstance(obs, np.ndarray) and obs.shape == obs_space.shape
        assert np.can_cast(obs.dtype, obs_space.dtype)
        assert not (np.any(obs < obs_space.low) or np.any(obs > obs_space.high))
        assert obs_space.contains(obs)
        assert np.all(np.isfinite(obs))  # VecCheckNan raises on NaN or inf
    assert np.all(np.isfinite(rewards))
    # and the observation is float32 itself (sb3's buffers are the space's dtype)
    assert observations[0].dtype == np.dtype(np.float32)


def test_gymnasiums_checker_passes_with_warnings_as_errors():
    env = gymnasium.make(ENV_ID, base_controller="pd")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)
    wide = gymnasium.make(ENV_ID, base_controller="pd", dtype=np.float64)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(wide.unwrapped)


def test_float32_observations_are_the_float64_ones_rounded():
    """The dtype changes what is handed out, not the run: the same episode in both dtypes
    integrates the same float64 trajectory and gives the same rewards."""
    doc = {"duration": 0.5, "actuator": LIMITS, "sensor": {"noise": {"x": 1e-3}}}
    single = TowerCraneEnv(doc, base_controller="pd")
    double = TowerCraneEnv(doc, base_controller="pd", dtype=np.float64)
    assert single.observation_space.dtype == np.float32 == single.action_space.dtype
    assert double.observation_space.dtype == np.float64 == double.action_space.dtype
    actions = np.random.default_rng(4).uniform(-1.0, 1.0, (50, 3)) * [1.0, 1.5, 3.0]
    runs = []
    for env in (single, double):  # the same actions (a space's samples depend on its dtype)
        obs, _ = env.reset(seed=4)
        observations, rewards = [obs], []
        for a in actions:
            obs, r, term, trunc, _ = env.step(a)
            observations.append(obs)
            rewards.append(r)
        assert trunc and not term
        runs.append((np.array(observations), np.array(rewards)))
    (o32, r32), (o64, r64) = runs
    assert o32.dtype == np.float32 and o64.dtype == np.float64 and len(o32) == 51
    assert np.array_equal(o32, o64.astype(np.float32))
    assert np.max(np.abs(o32 - o64)) > 0.0  # rounded: the dtypes differ somewhere
    assert r32.tobytes() == r64.tobytes()
    assert single.trajectory().tobytes() == double.trajectory().tobytes()
    # the bounds are the float64 bounds rounded to float32
    assert np.array_equal(
        single.observation_space.high, double.observation_space.high.astype(np.float32)
    )
    assert np.array_equal(
        single.observation_space.low, double.observation_space.low.astype(np.float32)
    )


def test_a_float32_action_bound_above_the_limit_is_clipped_at_the_limit():
    # 0.3 rounds up in float32 (0.30000001192...): a sample at the Box's edge must command
    # the limit itself (no actuator saturation here, so only the env's clip acts; the low
    # edge, since a pushing rope, Fl > 0, stops the run)
    env = TowerCraneEnv({"duration": 0.1}, action_limit=[0.3, 0.3, 0.3])
    exact = TowerCraneEnv({"duration": 0.1}, action_limit=[0.3, 0.3, 0.3], dtype=np.float64)
    assert float(env.action_space.low[0]) < -0.3
    env.reset(seed=0)
    exact.reset(seed=0)
    for _ in range(5):
        env.step(env.action_space.low)
        exact.step(np.array([-0.3, -0.3, -0.3]))
    assert env.trajectory().shape[0] == 51
    assert env.trajectory().tobytes() == exact.trajectory().tobytes()


@pytest.mark.parametrize("dtype", ["int32", np.float16, "bogus", 0.0, None, np.zeros(2)])
def test_other_dtypes_are_refused_in_one_line(dtype):
    with pytest.raises(InputError, match=r"^dtype: must be numpy\.float32 or numpy\.float64, got"):
        TowerCraneEnv(None, dtype=dtype)


def test_registration_ends_episodes_where_the_env_does():
    env = gymnasium.make(ENV_ID, base_controller="pd")
    assert env.spec.max_episode_steps == 1500 == env.unwrapped.max_episode_steps
    env.reset(seed=0)
    steps, info = 0, {}
    while True:
        _, _, term, trunc, info = env.step(np.zeros(3))
        steps += 1
        if term or trunc:
            break
    # the env's own end (its scenario's 15 s) and gymnasium's TimeLimit agree
    assert steps == 1500 and trunc and not term
    assert info["t"] == pytest.approx(15.0) and info["status"] == "completed"
    # a longer scenario says how long its episodes are, for max_episode_steps=
    longer = TowerCraneEnv({"duration": 20.0, "actuator": LIMITS}, control_dt=0.02)
    assert longer.max_episode_steps == 1000


# ----------------------------------------------------------------------------- bounds


def test_observation_bounds_are_the_scenarios_limits():
    # the default scenario stops at the rope, trolley and swing limits; float64, so that
    # the bounds are compared unrounded
    env = TowerCraneEnv(dtype=np.float64)
    low, high = env.observation_space.low, env.observation_space.high
    step = 2 * 100.0 * 0.001  # twice max_rate * dt: one integration step past a limit
    names = list(env.observation_names)
    assert high[names.index("y_x")] == pytest.approx(1.5 + step)
    assert low[names.index("y_x")] == pytest.approx(0.05 - step)
    assert high[names.index("y_l")] == pytest.approx(2.0 + step)
    assert low[names.index("y_l")] == pytest.approx(0.0)  # the rope's domain (l > 0)
    assert high[names.index("y_theta1")] == pytest.approx(math.radians(30.0) + step)
    # theta2: the swing limit (30 deg) is tighter than the engine's own domain stop at 89 deg
    assert high[names.index("y_theta2")] == pytest.approx(math.radians(30.0) + step)
    assert low[names.index("y_theta2")] == pytest.approx(-math.radians(30.0) - step)
    # the reference of the paper's task: alpha 15 -> 45 deg, x 0.3 -> 0.8 m, l 0.5 -> 1 m
    assert low[names.index("r_alpha")] == pytest.approx(math.radians(15.0), abs=1e-8)
    assert high[names.index("r_alpha")] == pytest.approx(math.radians(45.0), abs=1e-8)
    assert high[names.index("r_x")] == pytest.approx(0.8, abs=1e-8)
    # the cycloid's peak speed, 2 (x_d - x_0) / t_d, bounds r_x_dot
    assert high[names.index("r_x_dot")] == pytest.approx(2 * 0.5 / 5.0, rel=1e-4)
    assert np.isfinite(low).all() and np.isfinite(high).all()
    # with sensor noise the measured state has no bound (float32's range); the reference does
    noisy = TowerCraneEnv({"actuator": LIMITS, "sensor": {"noise": {"x": 0.01}}})
    assert noisy.observation_space.high[names.index("y_x")] == np.finfo(np.float32).max
    assert noisy.observation_space.high[names.index("r_x")] == pytest.approx(0.8, abs=1e-8)


@pytest.mark.slow
def test_every_observation_of_wild_episodes_lies_in_the_space():
    env = gymnasium.make(ENV_ID)
    space = env.observation_space
    ended = 0
    for seed in range(6):
        obs, _ = env.reset(seed=seed)
        env.action_space.seed(seed)
        assert space.contains(obs)
        for _ in range(1500):
            obs, _, term, trunc, _ = env.step(env.action_space.sample())
            assert space.contains(obs), (seed, obs)
            if term or trunc:
                ended += term
                break
    assert ended >= 3  # random full-force actions hit the limits: the bounds were tested there


# ----------------------------------------------------------------------------- render


def test_render_rgb_array_draws_the_crane_as_it_moves():
    env = gymnasium.make(ENV_ID, base_controller="pd", render_mode="rgb_array")
    env.reset(seed=0)
    first = env.render()
    for _ in range(150):  # 1.5 s of the move
        env.step(np.zeros(3))
    later = env.render()
    env.close()
    assert first.dtype == np.uint8 and first.ndim == 3 and first.shape[2] == 3
    assert first.shape == later.shape and first.shape[0] > 200
    assert len(np.unique(first.reshape(-1, 3), axis=0)) > 20  # a drawing, not a blank
    assert np.abs(first.astype(int) - later.astype(int)).sum() > 0
    assert env.unwrapped.metadata["render_fps"] == 100  # real time at control_dt = 10 ms
    plain = gymnasium.make(ENV_ID)
    plain.reset(seed=0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # gymnasium says that no render mode was given
        assert plain.render() is None  # no render mode, no frame
    with pytest.raises(InputError, match="render_mode"):
        TowerCraneEnv(render_mode="human")


def test_record_video_writes_a_video(tmp_path):
    pytest.importorskip("moviepy")
    from gymnasium.wrappers import RecordVideo

    env = gymnasium.make(ENV_ID, base_controller="pd", render_mode="rgb_array", control_dt=0.05)
    env = RecordVideo(
        env, str(tmp_path / "videos"), episode_trigger=lambda k: True, disable_logger=True
    )
    env.reset(seed=0)
    for _ in range(20):
        *_, term, trunc, _ = env.step(np.zeros(3))
        if term or trunc:
            break
    env.close()
    videos = sorted((tmp_path / "videos").glob("*.mp4"))
    assert len(videos) == 1 and videos[0].stat().st_size > 1000
    assert videos[0].read_bytes()[4:8] == b"ftyp"


def test_action_bounds_are_the_actuator_limits():
    doc = {"actuator": {"T_max": 3.0, "Fx_max": 4.5, "Fl_max": 11.0}}
    env = TowerCraneEnv(doc)
    assert np.array_equal(env.action_space.high, [3.0, 4.5, 11.0])
    assert np.array_equal(env.action_space.low, [-3.0, -4.5, -11.0])
    assert env.observation_space.shape == (19,)
    with pytest.raises(InputError, match=r"actuator.T_max"):
        TowerCraneEnv({})  # no saturation: no bounded action space
    env = TowerCraneEnv({}, action_limit=[1.0, 2.0, 3.0])
    assert np.array_equal(env.action_space.high, [1.0, 2.0, 3.0])


def test_normalized_action_is_scaled_by_the_limits():
    doc = {"duration": 0.3, "actuator": LIMITS}
    a = TowerCraneEnv(doc, normalize_actions=True)
    b = TowerCraneEnv(doc)
    a.reset(seed=0)
    b.reset(seed=0)
    for _ in range(10):
        a.step(np.array([0.5, -0.25, -0.4]))
        b.step(np.array([5.0, -3.75, -12.0]))
    assert np.array_equal(a.trajectory(), b.trajectory())


def test_bad_arguments_are_input_errors():
    with pytest.raises(InputError, match="base_controller"):
        TowerCraneEnv(base_controller="bogus")
    with pytest.raises(InputError, match=r"reward.speed"):
        TowerCraneEnv(reward={"speed": 1.0})
    with pytest.raises(InputError, match="control_dt"):
        TowerCraneEnv(control_dt=0.0105)
    with pytest.raises(InputError, match="vary"):
        TowerCraneEnv(vary={"plant.m": {"uniform": [2.0, 1.0]}})


# ----------------------------------------------------------------------------- determinism


def _varied_doc() -> dict:
    doc = read_toml(DEFAULT_SCENARIO)
    doc["sensor"] = {"noise": {"x": 1e-3, "theta1": 0.1}}
    doc["vary"] = {
        "plant.m": {"uniform": [0.5, 2.0]},
        "initial.theta1": {"normal": [0.0, 2.0], "min": -5.0, "max": 5.0},
        "reference.x.target": {"grid": [0.6, 0.8, 1.0]},
    }
    doc["duration"] = 2.0
    return doc


def test_same_seed_same_episode_bit_for_bit():
    env = TowerCraneEnv(_varied_doc(), base_controller="pd")
    o1, r1, _ = rollout(env, seed=11)
    o2, r2, _ = rollout(env, seed=11)
    other = TowerCraneEnv(_varied_doc(), base_controller="pd")  # a second instance too
    o3, r3, _ = rollout(other, seed=11)
    assert o1.tobytes() == o2.tobytes() == o3.tobytes()
    assert r1.tobytes() == r2.tobytes() == r3.tobytes()
    o4, r4, _ = rollout(env, seed=12)
    assert o4.shape[0] > 1 and not np.array_equal(o4[0], o1[0])  # theta1_0 was drawn
    assert not np.array_equal(r4, r1[: len(r4)])


def test_reset_draws_vary_from_the_seed():
    env = TowerCraneEnv(_varied_doc())
    masses = set()
    for seed in range(8):
        _, info = env.reset(seed=seed)
        m = env.scenario.system.plant.m
        assert m == info["vary"]["plant.m"] and 0.5 <= m <= 2.0
        assert info["vary"]["reference.x.target"] in (0.6, 0.8, 1.0)
        masses.add(m)
    assert len(masses) == 8
    env.reset(seed=3)
    m3 = env.scenario.system.plant.m
    env.reset(seed=5)
    env.reset(seed=3)
    assert env.scenario.system.plant.m == m3


# ----------------------------------------------------------------------------- the engine


@pytest.mark.parametrize(
    ("kind", "extra"),
    [("rasmc", {}), ("pd", {"mode": "sampled", "control_dt": 0.01}), ("lqr", {})],
)
def test_zero_residual_is_the_base_controllers_own_run(kind, extra):
    # simulate() runs the scenario's controller itself, in one call; the environment runs
    # it wrapped in the residual kind, in 10-step chunks.  Chunked calls and adding +0.0
    # change no bit, so the trajectories must be identical (no sensor effects: the
    # observation is the state).
    doc = {**read_toml(DEFAULT_SCENARIO), **extra, "duration": 3.0}
    doc["controller"] = {"kind": kind}
    sc = build(doc)
    expected = simulate(sc.system, sc.options)
    assert expected.ok
    env = TowerCraneEnv(doc, base_controller=kind, control_dt=0.01, dtype=np.float64)
    obs, _ = env.reset(seed=0)
    observed = [obs]
    while True:
        obs, _, term, trunc, _ = env.step(np.zeros(3))
        observed.append(obs)
        if term or trunc:
            break
    assert trunc and not term
    got = np.array(observed)[:, :10]
    assert got.shape == expected.x[::10].shape
    assert np.array_equal(got, expected.x[::10])
    assert np.array_equal(env.trajectory(), expected.x)
    ref = sc.system.reference.evaluate(expected.t[::10])
    assert np.allclose(np.array(observed)[:, 10:], np.asarray(ref).reshape(-1, 9), atol=1e-12)


def test_pure_action_is_a_replayed_command(tmp_path: Path):
    # the same commands as a replay CSV through simulate(): an independent path
    rng = np.random.default_rng(5)
    actions = rng.uniform(-1, 1, (100, 3)) * [2.0, 3.0, 4.0] + [0.0, 0.0, -9.8]
    dt, every = 1e-3, 10
    rows = "".join(
        ",".join(f"{v:.17g}" for v in ((j * every) * dt, *a)) + "\n" for j, a in enumerate(actions)
    )
    (tmp_path / "u.csv").write_text("t,T,Fx,Fl\n" + rows)
    doc = {"duration": 1.0, "actuator": LIMITS}
    sc = build({**doc, "controller": {"kind": "replay", "file": str(tmp_path / "u.csv")}})
    expected = simulate(sc.system, sc.options)
    env = TowerCraneEnv(doc)
    env.reset(seed=0)
    for a in actions:
        env.step(a)
    assert np.array_equal(env.trajectory(), expected.x)


def test_reward_is_the_documented_formula():
    w = {"tracking": 2.0, "swing": 30.0, "effort": 0.5, "stop": 0.0}
    doc = {"duration": 1.0, "actuator": LIMITS, "initial": {"theta1": 3.0}}
    env = TowerCraneEnv(doc, reward=w)
    env.reset(seed=0)
    sc = env.scenario
    u = np.array([1.0, -2.0, -9.0])
    h = 0.01
    for j in range(1, 20):
        _, r, *_ = env.step(u)
        x = env.state
        ref = np.asarray(sc.system.reference.evaluate(j * h)).ravel()[:3]
        expected = -h * (
            2.0 * np.sum((x[:3] - ref) ** 2)
            + 30.0 * (x[3] ** 2 + x[4] ** 2)
            + 0.5 * np.sum((u / [10.0, 15.0, 30.0]) ** 2)
        )
        assert r == pytest.approx(expected, rel=1e-12)


def test_terminates_on_a_stop_event_with_the_penalty():
    doc = {"actuator": LIMITS, "events": {"trolley_range": "stop"}, "limits": {"x_max": 0.4}}
    env = TowerCraneEnv(doc, reward={"stop": 7.0})
    env.reset(seed=0)
    for _ in range(1000):
        obs, r, term, trunc, info = env.step(np.array([0.0, 15.0, -9.8]))
        if term or trunc:
            break
    assert term and not trunc
    assert info["status"] == "stopped_by_event"
    assert [e["event"] for e in info["events"] if e["action"] == "stop"] == ["trolley_range"]
    assert env.state[1] > 0.4 and obs[1] == np.float32(env.state[1])
    # the run stops at the sample where the limit is first seen, as simulate() does
    assert info["t"] == info["events"][0]["first_time_s"]
    assert r <= -7.0
    with pytest.raises(gymnasium.error.ResetNeeded):
        env.step(np.zeros(3))
    sc = build({**doc, "controller": {"kind": "none"}})
    assert sc.system.limits.actions[2] == "stop"


def test_truncates_at_the_scenario_duration():
    env = TowerCraneEnv({"duration": 0.5, "actuator": LIMITS}, base_controller="pd")
    env.reset(seed=0)
    flags = []
    while True:
        _, _, term, trunc, info = env.step(np.zeros(3))
        flags.append((term, trunc))
        if term or trunc:
            break
    assert len(flags) == 50 and flags[-1] == (False, True)
    assert not any(t or tr for t, tr in flags[:-1])
    assert info["t"] == pytest.approx(0.5) and info["status"] == "completed"


def test_sampled_scenario_steps_at_its_control_dt():
    doc = {"mode": "sampled", "control_dt": 0.005, "duration": 0.1, "actuator": LIMITS}
    env = TowerCraneEnv(doc)
    env.reset(seed=0)
    n = 0
    while True:
        *_, term, trunc, _ = env.step(np.zeros(3))
        n += 1
        if term or trunc:
            break
    assert env.control_dt == 0.005 and n == 20
    assert math.isclose(env.scenario.options.duration, 0.1)


@pytest.mark.parametrize(
    ("vary", "needle"),
    [
        ({"controller.kind": {"choice": ["pd", "lqr"]}}, "cannot vary controller.kind"),
        ({"seed": {"grid": [1, 2]}}, "cannot vary seed"),
        ({"dt": {"choice": [0.001, 0.002]}}, "cannot vary dt"),
        ({"plant.zzz": {"uniform": [1.0, 2.0]}}, "plant.zzz"),
    ],
)
def test_bad_vary_is_refused_when_the_env_is_made(vary, needle):
    with pytest.raises(InputError, match=needle) as err:
        TowerCraneEnv(None, vary=vary)
    assert err.value.source == "vary="


@pytest.mark.parametrize(
    "action",
    [[math.nan, 0.0, 0.0], [1.0, 2.0, 3.0, 4.0], 5.0, [1j, 0.0, 0.0], ["1", "2", "3"],
     [[1.0], [2.0], [3.0]], [True, False, True]],
)  # fmt: skip
def test_bad_actions_are_refused_not_clipped(action):
    env = TowerCraneEnv(None)
    env.reset(seed=0)
    with pytest.raises(InputError, match="action: must be 3 finite real numbers") as err:
        env.step(np.asarray(action))
    assert "\n" not in err.value.line()  # one line, even for a (3, 1) array


@pytest.mark.parametrize("action", [{"T": 1.0}, "abc", None])
def test_actions_of_no_array_kind_are_refused_in_one_line(action):
    env = TowerCraneEnv(None)
    env.reset(seed=0)
    with pytest.raises(InputError, match="action: must be 3 finite real numbers"):
        env.step(action)


@pytest.mark.parametrize(
    ("kwargs", "key"),
    [({"reseed": np.array([1.0, 2.0])}, "reseed"),
     ({"action_limit": np.array(0.5)}, "action_limit"),
     ({"action_limit": [[1.0, 2.0, 3.0]]}, "action_limit"),
     ({"base_controller": np.array(["pd"])}, "base_controller"),
     ({"render_mode": np.array(["rgb_array"])}, "render_mode")],
)  # fmt: skip
def test_make_keywords_of_the_wrong_type_are_refused_in_one_line(kwargs, key):
    with pytest.raises(InputError, match=f"^{key}: "):
        TowerCraneEnv(None, **kwargs)


# ----------------------------------------------------------------------------- speed mode

SPEED_SCENARIO = "operator/operator_assist"  # speed drives on all three axes


def _speed_doc(**top) -> dict:
    from jibsway.scenario.shipped import locate

    doc = read_toml(locate(SPEED_SCENARIO, "scenario"))
    doc.update(top)
    return doc


def test_speed_mode_action_bounds_are_the_drives_speed_limits():
    doc = _speed_doc()
    d = doc["drives"]
    env = TowerCraneEnv(doc)
    # speed_max [rad/s at the motor] over k = gear_ratio / radius [motor rad per axis unit]
    expected = [
        d["alpha"]["speed_max"] / d["alpha"]["gear_ratio"],  # 100 / 100 = 1 rad/s
        d["x"]["speed_max"] * d["x"]["radius"] / d["x"]["gear_ratio"],  # 0.6 m/s
        d["l"]["speed_max"] * d["l"]["radius"] / d["l"]["gear_ratio"],
    ]
    assert expected[0] == 1.0 and expected[1] == pytest.approx(0.6, rel=1e-15)
    assert env.action_names == ("v_alpha", "v_x", "v_l")
    np.testing.assert_allclose(env.action_space.high, expected, rtol=1e-7)  # float32 rounding
    np.testing.assert_allclose(env.action_space.low, -np.array(expected), rtol=1e-7)
    # a mixed crane: ideal slew and hoist keep their actuator limits, a force-mode trolley
    # drive too; only the speed-mode axis changes units
    mixed = _speed_doc(actuator={"T_max": 3.0, "Fl_max": 11.0})
    del mixed["drives"]["alpha"], mixed["drives"]["l"]
    env = TowerCraneEnv(mixed, dtype=np.float64)
    assert env.action_names == ("T", "v_x", "Fl")
    assert env.action_space.high.tolist() == [3.0, expected[1], 11.0]
    forced = _speed_doc(actuator={"T_max": 3.0, "Fx_max": 4.5, "Fl_max": 11.0})
    forced["drives"] = {"x": {"mode": "force", "gear_ratio": 10.0, "radius": 0.02}}
    env = TowerCraneEnv(forced, dtype=np.float64)
    assert env.action_names == ("T", "Fx", "Fl")
    assert env.action_space.high.tolist() == [3.0, 4.5, 11.0]
    env = TowerCraneEnv(doc, action_limit=[0.5, 0.2, 0.1], dtype=np.float64)
    assert env.action_space.high.tolist() == [0.5, 0.2, 0.1]


def test_a_speed_mode_axis_without_a_speed_limit_is_refused_in_one_line():
    doc = _speed_doc()
    del doc["drives"]["x"]["speed_max"]
    with pytest.raises(InputError) as err:
        TowerCraneEnv(doc)
    line = err.value.line()
    assert "drives.x.speed_max: " in line and "action_limit" in line and "\n" not in line
    TowerCraneEnv(doc, action_limit=[1.0, 0.6, 0.6])  # bounds given: accepted
    doc = _speed_doc()
    del doc["drives"]["l"]["torque_max"]  # the effort term has nothing to divide by
    with pytest.raises(InputError, match=r"drives\.l\.torque_max: .*effort"):
        TowerCraneEnv(doc)
    TowerCraneEnv(doc, reward={"effort": 0.0})


SPEED_STEPS = 150  # 1.5 s at 10 ms


@pytest.fixture(scope="module")
def speed_episode(tmp_path_factory):
    """Random speed set-points on every axis through the env (float64), and the same
    set-points replayed as a command file through simulate(): an independent path."""
    rng = np.random.default_rng(7)
    actions = rng.uniform(-1, 1, (SPEED_STEPS, 3)) * [0.2, 0.3, 0.05]
    actions[50:] = [0.0, 0.1, 0.0]  # the last 1 s at one trolley speed, the rest braked
    dt, every = 1e-3, 10
    rows = "".join(
        ",".join(f"{v:.17g}" for v in ((j * every) * dt, *a)) + "\n" for j, a in enumerate(actions)
    )
    path = tmp_path_factory.mktemp("speed") / "v.csv"
    path.write_text("t,T,Fx,Fl\n" + rows)
    doc = _speed_doc(duration=SPEED_STEPS * every * dt)
    sc = build({**doc, "controller": {"kind": "replay", "file": str(path)}})
    expected = simulate(sc.system, sc.options)
    weights = {"tracking": 0.0, "swing": 0.0, "effort": 1.0, "stop": 0.0}
    env = TowerCraneEnv(doc, reward=weights, dtype=np.float64)
    env.reset(seed=0)
    rewards = [env.step(a)[1] for a in actions]
    return doc, actions, expected, env, np.array(rewards)


def test_a_speed_mode_action_is_the_drives_speed_set_point(speed_episode):
    doc, actions, expected, env, _ = speed_episode
    assert expected.ok
    assert np.array_equal(env.trajectory(), expected.x)
    # and it is a speed: the trolley runs at the commanded 0.1 m/s once the loop has settled
    # (measured: within 8.3e-4 m/s over the last 0.4 s, the swing of 0.02 rad pulling on it)
    x_dot = env.trajectory()[-400:, 6]
    assert np.max(np.abs(x_dot - 0.1)) < 2e-3
    # normalized actions are scaled by the speed limits (a / high * high: measured exact
    # here; allowed an ulp's worth of difference in the set-point's rounding)
    norm = TowerCraneEnv(doc, normalize_actions=True, dtype=np.float64)
    norm.reset(seed=0)
    for a in actions[:20]:
        norm.step(a / env.action_space.high)
    assert np.allclose(norm.trajectory(), expected.x[:201], rtol=0, atol=1e-12)


def test_speed_mode_effort_is_the_drives_force_over_its_limit(speed_episode):
    doc, _, expected, _, rewards = speed_episode
    d = doc["drives"]
    # the largest force at each axis: k torque_max, k = gear_ratio / radius
    f_max = np.array([d[a]["gear_ratio"] / d[a].get("radius", 1.0) * d[a]["torque_max"] for a in d])
    assert list(d) == ["alpha", "x", "l"]
    u = expected.u[: SPEED_STEPS * 10 : 10]  # the force applied at the start of each step
    want = -0.01 * np.sum((u / f_max) ** 2, axis=1)
    np.testing.assert_allclose(rewards, want, rtol=1e-12, atol=0)
    assert np.max(np.abs(u[:, 1])) > 0.1 * f_max[1]  # the trolley's drive did work


def test_a_drawn_speed_limit_scales_the_normalized_action_and_clips_the_raw_one():
    """``[vary]`` draws the trolley drive's ``speed_max`` (50-150 rad/s at the motor, k =
    gear_ratio / radius = 500 rad/m: 0.1-0.3 m/s at the trolley, the base's 300 rad/s is
    0.6 m/s).  Normalized, half the action is half the drawn limit; raw, a command of the
    base's limit is clipped at the drawn one.  The Box is the same every episode."""
    doc = _speed_doc(duration=2.0, friction={"enabled": False})
    d = doc["drives"]["x"]
    k = d["gear_ratio"] / d["radius"]
    vary = {"drives.x.speed_max": {"uniform": [50.0, 150.0]}}
    cases = [(True, 0.5, 0.5), (False, 0.6, 1.0)]  # normalized?, action, share of the limit
    for normalize, action, share in cases:
        env = TowerCraneEnv(doc, vary=vary, normalize_actions=normalize, dtype=np.float64)
        space = (env.action_space.low.copy(), env.action_space.high.copy())
        drawn = []
        for seed in (1, 2, 3):
            _, info = env.reset(seed=seed)
            assert np.array_equal(env.action_space.low, space[0])
            assert np.array_equal(env.action_space.high, space[1])
            v_max = info["vary"]["drives.x.speed_max"] / k  # the drawn limit [m/s]
            drawn.append(v_max)
            for _ in range(200):
                env.step(np.array([0.0, action, 0.0]))
            # the trolley at share * v_max once ramp (0.5 m/s^2: 0.6 s at most) and loop
            # have settled (measured over the last 0.4 s, the payload's swing pulling on
            # it: within 6.9e-4 m/s normalized, 1.8e-3 m/s raw at the limit); the base's
            # scale would give min(0.3 m/s, v_max), 0.06-0.1 m/s off
            x_dot = env.trajectory()[-400:, 6]
            assert np.max(np.abs(x_dot - share * v_max)) < 4e-3, (normalize, v_max)
        assert max(drawn) - min(drawn) > 0.02  # the draws differed
