"""``render_mode="rgb_array"`` of the environment: the frames ``jibsway animate`` draws.

Kept apart from the stepping (``crane_env.py``): the environment hands over its
trajectory so far, and :class:`EnvRenderer` draws the crane at the current sample in 3-D
beside the swing angles and the trolley force up to now
(:class:`jibsway.view.animate.CraneFigure`).  matplotlib is imported on the first
frame only.  The scene's box is the scenario's world (its rope and trolley limits and its
reference), fixed for the environment's life, so the frames of a video line up.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from ..scenario import Scenario
    from ..view.animate import CraneFigure
    from ..view.data import ViewRun

FRAME_RATE = 50.0
"""Samples per second of the curves drawn (the crane is drawn at the current sample)."""


class EnvRenderer:
    """RGB frames of one environment's episodes.

    Parameters
    ----------
    scenario
        The environment's scenario (its box and its target).
    name
        The title of the frames.
    """

    def __init__(self, scenario: Scenario, name: str) -> None:
        self._scenario = scenario
        self._name = name
        self._figure: CraneFigure | None = None
        self._geometry: dict[str, float] | None = None

    def _world(self, duration: float) -> dict[str, float]:
        """The scene box: the reference's slew range at the rope and trolley limits."""
        from ..view.data import ViewRun, scene_geometry

        sc = self._scenario
        t = np.linspace(0.0, duration, 101)
        ref = sc.system.reference.evaluate(t)[:, :3]
        limits = sc.system.limits
        q_ref = np.column_stack([ref, np.zeros((t.size, 2))])
        q_far = q_ref.copy()
        q_far[:, 1] = limits.x_max
        q_far[:, 2] = limits.l_max
        q = np.concatenate([q_ref, q_far])
        t2 = np.concatenate([t, t])
        world = ViewRun("world", t2, q, np.zeros((q.shape[0], 3)), x_max=limits.x_max)
        return scene_geometry([world])

    def reset(self, scenario: Scenario) -> None:
        """A new episode (its scenario may differ: ``[vary]``)."""
        self._scenario = scenario

    def frame(self, t: np.ndarray, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The frame at the last of the samples ``t`` (true states ``x``, applied ``u``)."""
        from ..view.animate import CraneFigure

        run = self._run(t, x, u)
        duration = float(self._scenario.options.duration)
        if self._figure is None:
            self._geometry = self._world(duration)
            self._figure = CraneFigure([run], self._name, (0.0, duration), self._geometry)
        else:
            self._figure.set_runs([run])
        return self._figure.frame(float(t[-1]))

    def _run(self, t: np.ndarray, x: np.ndarray, u: np.ndarray) -> ViewRun:
        from ..view.data import ViewRun

        sc = self._scenario
        target = np.asarray(sc.system.reference.targets(), dtype=np.float64)
        run = ViewRun(self._name, t, x[:, :5], u, target=target, x_max=sc.system.limits.x_max)
        return run.downsample(FRAME_RATE) if t.size > 2 else run

    def close(self) -> None:
        """Free the figure."""
        if self._figure is not None:
            self._figure.close()
            self._figure = None
