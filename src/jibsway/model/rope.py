"""The hoist rope: rigid (the paper's model) or elastic and unilateral.

:class:`Rope` is the scenario's ``[rope]`` section as a validated frozen object.  With
``model = "elastic"`` the payload hangs on a rope of axial stiffness ``EA`` [N], spring
constant ``k = EA / l`` (``l`` the paid-out, unstretched length), damping
``c = 2 zeta sqrt(k m)`` (``zeta`` the damping ratio of the payload's axial mode), that
pulls only when stretched::

    T = max(0, k (r - l) + c (r_dot - l_dot))   if r > l,   else 0

(``r`` the payload's distance from the trolley), so slack, free flight and the snatch
when it tightens are modelled.  The plant then has two states of its own,
``p = [r, r_dot]`` at the end of the state (:mod:`jibsway.model.plants`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._validate import choice, nonnegative, positive
from ..errors import InputError
from .plants import (
    N_ROPE_PARAMS,
    PLANT_ELASTIC,
    PLANT_IDS,
    PLANT_RIGID,
    R_DRUM,
    R_EA,
    R_RMIN,
    R_ZETA,
    n_states,
)

ROPE_MODELS = tuple(PLANT_IDS)
"""The ``[rope] model`` values: ``"rigid"`` (the default) and ``"elastic"``."""
R_MIN_FRACTION = 0.01
"""The run stops when the payload comes closer to the trolley than this fraction of the
initial paid-out length: the model has no hook block to meet the trolley with."""


@dataclass(frozen=True)
class Rope:
    """The hoist rope (scenario ``[rope]``).

    Parameters
    ----------
    model
        ``"rigid"`` (the paper's rope of length ``l``) or ``"elastic"`` (see the module).
    stiffness_EA
        Axial stiffness ``E A`` of the rope [N] (elastic: required, > 0).
    damping_ratio
        Damping ratio ``zeta`` of the payload's axial mode (elastic; >= 0, default 0).
    drum_mass
        The hoist drum's inertia reflected to the rope [kg] (elastic: required, > 0).  A
        massless force source in series with a spring makes the spring irrelevant (the
        force reaches the payload unchanged, whatever the stretch), so the drum needs an
        inertia for the rope's axial mode to exist; a ``[drives.l]`` train's reflected
        inertia adds to it.
    """

    model: str = "rigid"
    stiffness_EA: float | None = None
    damping_ratio: float = 0.0
    drum_mass: float | None = None

    def __post_init__(self) -> None:
        choice("rope.model", self.model, ROPE_MODELS)
        object.__setattr__(
            self, "damping_ratio", nonnegative("rope.damping_ratio", self.damping_ratio)
        )
        for key in ("stiffness_EA", "drum_mass"):
            value = getattr(self, key)
            if value is None:
                if self.model == "elastic":
                    raise InputError(f"rope.{key}", 'is required with model = "elastic" (> 0)')
                continue
            object.__setattr__(self, key, positive(f"rope.{key}", value))

    @property
    def elastic(self) -> bool:
        """The elastic rope (else the rigid one)."""
        return self.model == "elastic"

    @property
    def plant_model(self) -> int:
        """The plant's id (:data:`jibsway.model.plants.PLANT_IDS`)."""
        return PLANT_IDS[self.model]

    @property
    def n_states(self) -> int:
        """The states the rope adds at the end of the state (``np``)."""
        return n_states(self.plant_model)

    def to_array(self, l0: float) -> np.ndarray:
        """``rope_params`` (:data:`jibsway.model.plants.ROPE_PARAMS`) for a run starting
        with the paid-out length ``l0`` [m]; zeros for the rigid rope."""
        out = np.zeros(N_ROPE_PARAMS)
        if self.plant_model == PLANT_RIGID:
            return out
        assert self.stiffness_EA is not None and self.drum_mass is not None
        out[R_EA] = self.stiffness_EA
        out[R_ZETA] = self.damping_ratio
        out[R_DRUM] = self.drum_mass
        out[R_RMIN] = R_MIN_FRACTION * l0
        return out

    def initial(self, l0: float, l_dot0: float, m: float, g: float) -> np.ndarray:
        """The rope's initial states ``p`` (np): the hanging payload in static equilibrium,
        ``r0 = l0 + m g / k`` with ``k = EA / l0``, moving with the drum."""
        if self.plant_model != PLANT_ELASTIC:
            return np.zeros(self.n_states)
        assert self.stiffness_EA is not None
        return np.array([l0 + m * g * l0 / self.stiffness_EA, l_dot0])

    def axial_frequency(self, l_short: float, m: float, drum: float) -> float:
        """The fastest axial mode [rad/s], ``omega^2 = k (1/m + 1/m_d)`` at ``k = EA / l``
        for the shortest paid-out length ``l_short`` [m], payload mass ``m`` and drum
        inertia ``drum`` [kg] (0 for the rigid rope)."""
        if not self.elastic:
            return 0.0
        assert self.stiffness_EA is not None
        return math.sqrt(self.stiffness_EA / l_short * (1.0 / m + 1.0 / drum))

    def to_dict(self) -> dict[str, object]:
        """The section as a scenario writes it (keys that are set)."""
        out: dict[str, object] = {"model": self.model}
        if self.elastic:
            out["stiffness_EA"] = self.stiffness_EA
            out["damping_ratio"] = self.damping_ratio
            out["drum_mass"] = self.drum_mass
        return out


def rope_tensions(
    l: np.ndarray, l_dot: np.ndarray, r: np.ndarray, r_dot: np.ndarray, rp: np.ndarray, m: float
) -> np.ndarray:
    """The elastic rope's tension [N] at paid-out lengths ``l`` [m], drum speeds ``l_dot``
    [m/s] and payload distances ``r`` [m], ``r_dot`` [m/s] (arrays of one shape), from
    ``rp`` (:data:`jibsway.model.plants.ROPE_PARAMS`) and the payload mass ``m`` [kg]:
    :func:`rope_tension`, vectorized."""
    k = rp[R_EA] / l
    c = 2.0 * rp[R_ZETA] * np.sqrt(k * m)
    pull = np.maximum(k * (r - l) + c * (r_dot - l_dot), 0.0)
    return np.where(r > l, pull, 0.0)
