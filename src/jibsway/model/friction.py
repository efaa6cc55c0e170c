"""Friction (9) on the three actuated axes.

``F_i = f_i1 tanh(qd_i / epsilon_i) + f_i2 |qd_i| qd_i`` for i = slew, trolley, hoist.

The paper gives no plant values.  The defaults make friction the dominant resistance of the
paper's 5 s moves, the regime its comparison is about (its peak inertial forces are about
1 N or 1 N m, and C5 says LQR "barely positions under friction"):

* ``f1`` (Coulomb level): 2 N m on the slew, 4 N on the trolley, 2 N on the hoist;
* ``f2`` (quadratic drag): 0.5 in N s^2/m^2 (N m s^2/rad^2 on the slew);
* ``epsilon`` = 0.01 m/s (rad/s): tanh acts as a sign function above a few cm/s, as a
  Coulomb term should, yet the slope f1/epsilon near zero speed (200-400 N s/m) gives time
  constants of 5 ms or more (the hoist's ``m epsilon / f1`` is the shortest), so RK4 at
  dt = 1 ms stays inside its stability region (the engine's step check says so per run).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validate import boolean, nonnegative, positive

AXES = ("alpha", "x", "l")


@dataclass(frozen=True)
class AxisFriction:
    """Coefficients of (9) for one axis, and an optional Stribeck breakaway.

    ``fs`` is the breakaway (static) level, reached just above standstill, falling to the
    Coulomb level ``f1`` over the Stribeck speed ``vs``: the static friction the paper names
    (Section 6) as what its model cannot compensate.  ``fs = f1`` (default) is (9) exactly.
    """

    f1: float
    f2: float = 0.5
    epsilon: float = 0.01
    fs: float | None = None
    vs: float = 0.05

    def __post_init__(self) -> None:
        object.__setattr__(self, "f1", nonnegative("f1", self.f1))
        object.__setattr__(self, "f2", nonnegative("f2", self.f2))
        object.__setattr__(self, "epsilon", positive("epsilon", self.epsilon))
        fs = self.f1 if self.fs is None else nonnegative("fs", self.fs)
        object.__setattr__(self, "fs", fs)
        object.__setattr__(self, "vs", positive("vs", self.vs))


@dataclass(frozen=True)
class Friction:
    """Friction of the slew, trolley and hoist axes; ``enabled=False`` means none."""

    alpha: AxisFriction = AxisFriction(f1=2.0)
    x: AxisFriction = AxisFriction(f1=4.0)
    l: AxisFriction = AxisFriction(f1=2.0)
    enabled: bool = True

    def __post_init__(self) -> None:
        boolean("enabled", self.enabled)

    def to_array(self) -> np.ndarray:
        """Kernel vector ``[f1 (3), f2 (3), eps (3), fs (3), vs (3)]`` (zero friction if off)."""
        axes = (self.alpha, self.x, self.l)
        if not self.enabled:
            return np.array([0.0] * 6 + [1.0] * 3 + [0.0] * 3 + [1.0] * 3)
        return np.array(
            [a.f1 for a in axes]
            + [a.f2 for a in axes]
            + [a.epsilon for a in axes]
            + [a.fs if a.fs is not None else a.f1 for a in axes]
            + [a.vs for a in axes],
            dtype=np.float64,
        )
