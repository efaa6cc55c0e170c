"""Gymnasium environments (optional extra "gym": ``pip install ".[gym]"`` in a clone).

``jibsway/TowerCrane-v0`` is :class:`jibsway.envs.crane_env.TowerCraneEnv`.

How it gets registered
----------------------
After ``import jibsway``, ``gymnasium.make("jibsway/TowerCrane-v0")`` works:

- if gymnasium is already imported, ``import jibsway`` registers the id at once;
- otherwise ``import jibsway`` leaves a one-shot hook on ``sys.meta_path``
  (:mod:`jibsway._gym_hook`) that registers the id right after gymnasium's own import
  has finished.  ``import jibsway`` therefore never imports gymnasium, costs no more
  than before (the hook is a few microseconds; gymnasium's import takes a good part of a
  second), and works the same whether gymnasium is installed or not.

Importing this package registers the id as well, and ``gymnasium.make`` imports it by
itself for the module-prefixed id ``"jibsway.envs:jibsway/TowerCrane-v0"``.  The
package also declares the entry point ``jibsway = "jibsway.envs:register_envs"`` in
the group ``gymnasium.envs``: gymnasium 0.26 - 0.29 called it on ``import gymnasium``
(gymnasium 1.0 removed that mechanism, hence the hook).

The registration
----------------
``max_episode_steps`` is the default scenario's episode: 15 s at ``control_dt`` = 10 ms,
1500 steps (``gymnasium.make`` wraps the env in a ``TimeLimit`` of that length).  The env
also ends its episodes at its scenario's duration by itself; for a scenario with longer
episodes pass ``max_episode_steps=env.unwrapped.max_episode_steps`` (or ``-1``, no
``TimeLimit``) to ``gymnasium.make``.  The registered id normalizes actions to
``[-1, 1]^3`` (``normalize_actions=True``, what RL libraries expect, so ``check_env`` does
not warn); :class:`~jibsway.envs.crane_env.TowerCraneEnv` itself takes physical units
(N m, N; rad/s, m/s on a speed-mode drive's axis) unless told otherwise, and
``gymnasium.make(..., normalize_actions=False)`` does too (then both checkers recommend a
normalized Box, and say nothing else).  Both spaces and
the observations are float32 (``dtype=numpy.float32``, what stable-baselines3 asks for; its
``check_env`` is then silent on the registered id); ``dtype=numpy.float64`` hands out the
engine's numbers unrounded.  The engine integrates in float64 either way.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

ENV_ID = "jibsway/TowerCrane-v0"
ENTRY_POINT = "jibsway.envs.crane_env:TowerCraneEnv"
DEFAULT_CONTROL_DT = 0.01
"""The env's step in a continuous-mode scenario [s]."""
DEFAULT_SCENARIO = Path(__file__).resolve().parents[1] / "scenarios" / "gym" / "tower_crane_v0.toml"
"""The scenario used when ``scenario`` is not given."""


def default_episode_steps() -> int:
    """Steps of an episode of the default scenario (read with tomllib: no engine import)."""
    with DEFAULT_SCENARIO.open("rb") as fh:
        doc = tomllib.load(fh)
    duration = float(doc.get("duration", 15.0))
    step = DEFAULT_CONTROL_DT
    if doc.get("mode") == "sampled" and "control_dt" in doc:
        step = float(doc["control_dt"])
    return math.ceil(round(duration / step, 9))


def register_envs() -> None:
    """Register ``jibsway/TowerCrane-v0`` with gymnasium (idempotent)."""
    import gymnasium
    from gymnasium.envs.registration import registry

    if ENV_ID in registry:  # registering twice would warn
        return
    # under gymnasium 0.x's plugin loader the namespace is the entry point's name,
    # "jibsway", the same as the id's
    gymnasium.register(
        id=ENV_ID,
        entry_point=ENTRY_POINT,
        max_episode_steps=default_episode_steps(),
        kwargs={"normalize_actions": True},
    )


register_envs()

__all__ = ["DEFAULT_CONTROL_DT", "ENV_ID", "default_episode_steps", "register_envs"]
