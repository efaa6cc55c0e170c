"""Drives and sensors between controller and plant: saturation, rate limits, drive trains
(:mod:`jibsway.model.drives`), noise, delay.

All are off by default.  The controller is told nothing about them, as on a real drive.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._validate import integer, nonnegative, positive
from ..errors import InputError
from .drives import A_MAX, A_RATE, DRIVE_AXES, N_ACT, Drive

STATE_NAMES = (
    "alpha",
    "x",
    "l",
    "theta1",
    "theta2",
    "alpha_dot",
    "x_dot",
    "l_dot",
    "theta1_dot",
    "theta2_dot",
)
INPUT_NAMES = ("T", "Fx", "Fl")


@dataclass(frozen=True)
class Actuator:
    """Per-axis limits of the applied inputs ``[T, Fx, Fl]``.

    Parameters
    ----------
    max_abs
        Saturation ``|u_i| <= max_abs_i`` (N m, N, N); ``inf`` means none.
    max_rate
        Rate limit ``|du_i/dt| <= max_rate_i`` (N m/s, N/s, N/s); ``inf`` means none.  The
        drive starts at the first command (as if it were already holding the load).
    drives
        The drive train of each axis (:class:`~jibsway.model.drives.Drive`), or ``None`` for
        an ideal force/torque source (today's model).  Saturation and rate limit act on
        the command before the drive; a speed-mode axis takes neither (its drive has a
        torque limit and a ramp).
    """

    max_abs: tuple[float, float, float] = (math.inf, math.inf, math.inf)
    max_rate: tuple[float, float, float] = (math.inf, math.inf, math.inf)
    drives: tuple[Drive | None, Drive | None, Drive | None] = (None, None, None)

    def __post_init__(self) -> None:
        for name in ("max_abs", "max_rate"):
            v = tuple(getattr(self, name))
            object.__setattr__(
                self,
                name,
                tuple(positive(f"{name}[{i}]", x, allow_inf=True) for i, x in enumerate(v)),
            )
        drives = tuple(self.drives)
        if len(drives) != 3:
            raise ValueError("drives needs 3 entries (alpha, x, l)")
        for axis, drive, lim, rate in zip(
            DRIVE_AXES, drives, self.max_abs, self.max_rate, strict=True
        ):
            if drive is None:
                continue
            if drive.axis != axis:
                raise ValueError(f"drives[{axis}] is the drive of axis {drive.axis}")
            if drive.mode == "speed" and (math.isfinite(lim) or math.isfinite(rate)):
                name = INPUT_NAMES[DRIVE_AXES.index(axis)]
                raise InputError(
                    f"actuator.{name}_max" if math.isfinite(lim) else f"actuator.{name}_rate",
                    f"limits a force; drives.{axis} is in speed mode (use its torque_max and ramp)",
                )
        object.__setattr__(self, "drives", drives)

    @property
    def enabled(self) -> bool:
        """True when any limit is finite or any axis has a drive train (the commanded
        input then differs from the applied one)."""
        return any(math.isfinite(v) for v in (*self.max_abs, *self.max_rate)) or self.driven

    @property
    def driven(self) -> bool:
        """True when any axis has a drive train."""
        return any(d is not None for d in self.drives)

    def to_array(self) -> np.ndarray:
        """Kernel table (3, N_ACT), laid out by :data:`jibsway.model.drives.DRIVE_TABLE`:
        ``max_abs`` and ``max_rate`` per axis, then the drive's columns (zeros: an ideal
        source)."""
        out = np.zeros((3, N_ACT), dtype=np.float64)
        out[:, A_MAX] = self.max_abs
        out[:, A_RATE] = self.max_rate
        for i, drive in enumerate(self.drives):
            if drive is not None:
                drive.write_row(out[i])
        return out


@dataclass(frozen=True)
class Sensor:
    """Measurement model of the state the controller sees.

    Parameters
    ----------
    noise_std
        Standard deviation of white Gaussian noise on each of the ten states
        ``[alpha, x, l, theta1, theta2, alpha_dot, ...]`` (SI: rad, m, rad/s, m/s).  A new
        sample is drawn at every integration step (continuous mode) or control sample.
    delay_steps
        Measurement delay in integration steps (the scenario gives it in seconds).
    seed
        Seed of the noise.
    quantization
        Resolution of each measured state (SI), as an encoder's counts; 0 means none.
        Applied after the noise.
    """

    noise_std: tuple[float, ...] = (0.0,) * 10
    delay_steps: int = 0
    seed: int = 0
    quantization: tuple[float, ...] = (0.0,) * 10

    def __post_init__(self) -> None:
        v = tuple(self.noise_std)
        if len(v) != 10:
            raise ValueError("noise_std needs 10 entries")
        object.__setattr__(
            self, "noise_std", tuple(nonnegative(f"noise_std[{i}]", x) for i, x in enumerate(v))
        )
        integer("delay_steps", self.delay_steps, minimum=0)
        q = tuple(self.quantization)
        if len(q) != 10:
            raise ValueError("quantization needs 10 entries")
        object.__setattr__(
            self,
            "quantization",
            tuple(nonnegative(f"quantization[{i}]", x) for i, x in enumerate(q)),
        )
        integer("seed", self.seed, minimum=0)

    @property
    def quantized(self) -> bool:
        """True when any state is quantized."""
        return any(q > 0 for q in self.quantization)

    @property
    def noisy(self) -> bool:
        """True when any noise level is non-zero."""
        return any(s > 0 for s in self.noise_std)

    def noise_table(self, n_samples: int) -> np.ndarray:
        """Noise samples (n_samples, 10), or a single zero row when there is no noise."""
        if not self.noisy:
            return np.zeros((1, 10))
        rng = np.random.default_rng(self.seed)
        return rng.standard_normal((n_samples, 10)) * np.asarray(self.noise_std)
