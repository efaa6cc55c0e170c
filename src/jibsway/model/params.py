"""Plant parameters (Table 1) as a validated frozen object."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from .._validate import positive


@dataclass(frozen=True)
class PlantParams:
    """Physical parameters of the tower crane.

    Parameters
    ----------
    m
        Payload mass [kg].
    Mt
        Trolley mass [kg].
    J0
        Rotational inertia of the jib about the slew axis [kg m^2].
    g
        Gravitational acceleration [m/s^2].

    Notes
    -----
    Defaults are the paper's Table 1.
    """

    m: float = 1.0
    Mt: float = 3.6
    J0: float = 6.8
    g: float = 9.8

    def __post_init__(self) -> None:
        for name in ("m", "Mt", "J0", "g"):
            object.__setattr__(self, name, positive(name, getattr(self, name)))

    def to_array(self) -> np.ndarray:
        """The kernel parameter vector ``[m, Mt, J0, g]``."""
        return np.array([self.m, self.Mt, self.J0, self.g], dtype=np.float64)

    def to_dict(self) -> dict[str, float]:
        """Plain dictionary of the parameters."""
        return asdict(self)
