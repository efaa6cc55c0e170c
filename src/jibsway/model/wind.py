"""Wind on the payload, in one of two models.

``model = "force"`` (the default): a horizontal force with a mean and seeded gusts.  The
force acts on the payload in the world frame, along ``direction`` (measured from the
world x axis, the jib's direction at alpha = 0), with magnitude ``mean + gust(t)`` from
``start`` on.  The gust is band-limited noise like the disturbance kind ``noise`` (a sum of
sinusoids with seeded frequencies and phases), so the signal is smooth and exactly
reproducible.  The engine maps it to generalized forces with the payload's Jacobian,
``Q = J_p(q)^T F``, so its effect on the slew, trolley, hoist and swing follows from where
the payload is.

``model = "turbulent"``: the air moves at ``speed`` [m/s] along ``direction`` with
turbulence of standard deviation ``sigma`` and integral scale ``length_scale``, of
Kaimal's spectrum (IEC 61400-1; ``spectrum = "kaimal"``, the default) or Dryden's
(MIL-F-8785C / MIL-HDBK-1797 in the along-wind form; ``spectrum = "dryden"``), and drags
the payload and the rope through their drag coefficients and areas, with the air's
velocity relative to theirs (:mod:`jibsway.model.turbulence`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._validate import boolean, choice, integer, nonnegative, positive, real
from ..errors import InputError
from .disturbance import MAX_COMPONENTS, Disturbance, DisturbancePart
from .turbulence import SPECTRA, record_grid, spectra, still_air_table, synthesize, wind_table

MODELS = ("force", "turbulent")
MAX_RECORD = 2_000_000  # samples of a turbulent record per component (190 MB of table)
MAX_SPEED = 150.0  # m/s
MIN_SPEED = 0.1  # m/s: the least mean speed that turbulence is defined on
MAX_SCALE = 10_000.0  # m


@dataclass(frozen=True)
class Wind:
    """Wind on the payload; off unless ``enabled``.

    ``model = "force"`` reads ``mean``, ``gust_rms`` [N], ``f_low``, ``f_high`` [Hz] and
    ``components``; ``model = "turbulent"`` reads ``speed``, ``sigma`` [m/s],
    ``length_scale`` [m], ``spectrum`` (``"kaimal"`` or ``"dryden"``), ``f_max`` [Hz],
    ``air_density`` [kg/m^3], ``payload_cd``, ``payload_area`` [m^2], ``rope_cd`` and
    ``rope_diameter`` [m].  Both read
    ``direction`` [rad from the world x axis: where the force points, where the air
    goes], ``start`` [s] and ``seed``.
    """

    enabled: bool = False
    mean: float = 0.0
    gust_rms: float = 0.0
    f_low: float = 0.05
    f_high: float = 1.0
    components: int = 32
    direction: float = math.pi / 2  # across the jib at alpha = 0
    start: float = 0.0
    seed: int = 0
    model: str = "force"
    speed: float = 0.0
    sigma: float = 0.0
    length_scale: float = 170.1  # IEC 61400-1: 8.1 * 0.7 z at z = 30 m
    f_max: float = 10.0
    air_density: float = 1.225  # ISA, sea level, 15 degC
    payload_cd: float = 1.05  # a cube face-on
    payload_area: float = 0.0025  # a 5 cm cube: 1 kg of steel
    rope_cd: float = 1.2  # a circular cylinder (a rope) in cross-flow
    rope_diameter: float = 0.002
    spectrum: str = "kaimal"

    def __post_init__(self) -> None:
        boolean("enabled", self.enabled)
        choice("model", self.model, MODELS)
        choice("spectrum", self.spectrum, SPECTRA)
        for name in ("speed", "sigma", "air_density", "payload_cd", "payload_area", "rope_cd"):
            nonnegative(name, getattr(self, name))
        nonnegative("rope_diameter", self.rope_diameter)
        positive("length_scale", self.length_scale)
        positive("f_max", self.f_max)
        for name in ("speed", "sigma"):  # beyond the strongest gust measured (113 m/s): a typo
            if getattr(self, name) > MAX_SPEED:
                raise InputError(name, f"must be <= {MAX_SPEED:g} m/s, got {getattr(self, name):g}")
        if self.length_scale > MAX_SCALE:
            raise InputError("length_scale", f"must be <= {MAX_SCALE:g} m (the boundary layer)")
        if self.sigma > 0 and not self.speed >= MIN_SPEED:
            raise InputError(
                "sigma",
                f"turbulence needs a mean speed of at least {MIN_SPEED:g} m/s (for L / U)",
            )
        real("mean", self.mean)
        nonnegative("gust_rms", self.gust_rms)
        positive("f_low", self.f_low)
        positive("f_high", self.f_high)
        if not self.f_high > self.f_low:
            raise InputError("f_high", f"must be > f_low ({self.f_low:g} Hz)")
        integer("components", self.components, minimum=1)
        if self.components > MAX_COMPONENTS:
            raise InputError("components", f"must be <= {MAX_COMPONENTS}")
        real("direction", self.direction)
        nonnegative("start", self.start)
        integer("seed", self.seed, minimum=0)

    @property
    def turbulent(self) -> bool:
        """True for the turbulent-wind-and-drag model, switched on."""
        return self.enabled and self.model == "turbulent"

    def magnitude(self) -> Disturbance:
        """The force magnitude as a signal (on slot 0 of a disturbance table)."""
        if not self.enabled or self.model != "force":
            return Disturbance()
        parts = [DisturbancePart(dof="alpha", kind="constant", value=self.mean, start=self.start)]
        if self.gust_rms > 0:
            parts.append(
                DisturbancePart(
                    dof="alpha",
                    kind="noise",
                    rms=self.gust_rms,
                    f_low=self.f_low,
                    f_high=self.f_high,
                    components=self.components,
                    seed=self.seed,
                    start=self.start,
                )
            )
        return Disturbance(tuple(parts))

    def unit(self) -> np.ndarray:
        """World-frame direction of the force."""
        return np.array([math.cos(self.direction), math.sin(self.direction), 0.0])

    def record_size(self, duration: float) -> int:
        """Samples per component of the turbulent record of a run of ``duration`` s."""
        return record_grid(max(duration - self.start, 0.0), self.f_max)[0]

    def table(self, duration: float) -> np.ndarray:
        """The turbulent wind's table for :func:`~jibsway.model.turbulence.wind_velocity`
        and :func:`~jibsway.model.turbulence.add_drag` (no wind and no drag unless
        :attr:`turbulent`)."""
        if not self.turbulent:
            return still_air_table()
        n, dt = record_grid(max(duration - self.start, 0.0), self.f_max)
        if n > MAX_RECORD:
            raise InputError("f_max", f"gives {n} wind samples per component; at most {MAX_RECORD}")
        fluct = np.zeros((n, 3))
        if self.sigma > 0:
            comps = spectra(self.speed, self.sigma, self.length_scale, self.spectrum)
            fluct = synthesize(comps, n, dt, self.seed)
        along = self.unit()
        across = np.array([-along[1], along[0], 0.0])
        up = np.array([0.0, 0.0, 1.0])
        air = np.outer(self.speed + fluct[:, 0], along)
        air += np.outer(fluct[:, 1], across) + np.outer(fluct[:, 2], up)
        k_payload = 0.5 * self.air_density * self.payload_cd * self.payload_area
        k_rope = 0.5 * self.air_density * self.rope_cd * self.rope_diameter
        return wind_table(air, dt, self.start, k_payload, k_rope)
