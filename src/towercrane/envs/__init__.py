"""Gymnasium environments (optional extra: ``pip install towercrane[gym]``).

``towercrane/TowerCrane-v0`` is :class:`towercrane.envs.crane_env.TowerCraneEnv`.
``import towercrane`` never imports this package or gymnasium.

How it gets registered
----------------------
Importing this package registers the id.  The package also declares the entry point
``towercrane = "towercrane.envs:register_envs"`` in the group ``gymnasium.envs``, the
plugin mechanism of gymnasium 0.26 - 0.29, which called it on ``import gymnasium`` (the
entry point's name is the namespace).  Gymnasium 1.0 removed that mechanism, so with
gymnasium 1.x use the module prefix that ``gymnasium.make`` imports by itself::

    gymnasium.make("towercrane.envs:towercrane/TowerCrane-v0", scenario="my.toml")

or ``import towercrane.envs`` once before ``gymnasium.make("towercrane/TowerCrane-v0")``.
"""

from __future__ import annotations

ENV_ID = "towercrane/TowerCrane-v0"
ENTRY_POINT = "towercrane.envs.crane_env:TowerCraneEnv"


def register_envs() -> None:
    """Register ``towercrane/TowerCrane-v0`` with gymnasium (idempotent)."""
    import gymnasium
    from gymnasium.envs.registration import registry

    if ENV_ID in registry:  # registering twice would warn
        return
    # under gymnasium 0.x's plugin loader the namespace is the entry point's name,
    # "towercrane", the same as the id's
    gymnasium.register(id=ENV_ID, entry_point=ENTRY_POINT)


register_envs()

__all__ = ["ENV_ID", "register_envs"]
