"""The crane's state vector ``[alpha, x, l, theta1, theta2, and their rates]`` (SI)."""

from __future__ import annotations

import math
from dataclasses import astuple, dataclass

import numpy as np

from .._validate import positive, real
from ..errors import InputError

THETA2_LIMIT = math.radians(89.0)


@dataclass(frozen=True)
class CraneState:
    """A state of the crane in SI units (angles in rad).

    Defaults are the paper's Table 1 initial values (alpha0 = 15 deg, x0 = 0.3 m,
    l0 = 0.5 m), at rest and hanging straight down.
    """

    alpha: float = math.radians(15.0)
    x: float = 0.3
    l: float = 0.5
    theta1: float = 0.0
    theta2: float = 0.0
    alpha_dot: float = 0.0
    x_dot: float = 0.0
    l_dot: float = 0.0
    theta1_dot: float = 0.0
    theta2_dot: float = 0.0

    def __post_init__(self) -> None:
        for name in self.__dataclass_fields__:
            object.__setattr__(self, name, real(name, getattr(self, name)))
        positive("l", self.l)
        if not abs(self.theta2) < THETA2_LIMIT:
            raise InputError("theta2", "must satisfy |theta2| < 89 deg (the model's domain)")

    def to_array(self) -> np.ndarray:
        """``[q (5), qd (5)]``."""
        return np.array(astuple(self), dtype=np.float64)

    @classmethod
    def from_array(cls, x: np.ndarray) -> CraneState:
        """Build from ``[q (5), qd (5)]``."""
        return cls(*(float(v) for v in np.asarray(x).ravel()[:10]))
