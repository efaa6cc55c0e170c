"""Turbulent wind and aerodynamic drag on the payload and the rope.

The wind speed follows the Kaimal spectrum of IEC 61400-1 (ed. 3, 2005, Annex B), the
standard model of turbulence in the atmospheric surface layer::

    S_k(f) = 4 sigma_k^2 (L_k / U) / (1 + 6 f L_k / U)^(5/3)     [m^2/s^2 per Hz, one-sided]

for the longitudinal (u, along the mean wind), lateral (v) and vertical (w) components,
with ``sigma_v = 0.8 sigma_u``, ``sigma_w = 0.5 sigma_u`` and integral scales
``L_u = 8.1 Lambda_1``, ``L_v = 2.7 Lambda_1``, ``L_w = 0.66 Lambda_1`` (``Lambda_1 = 0.7 z``
below 60 m height).  Kaimal is the default: a crane stands in the surface layer, for which
Kaimal's spectrum was measured, and the payload swings at 0.3-1 Hz, in the inertial
subrange, where Kaimal has Kolmogorov's -5/3 slope and Dryden's rational spectrum falls
as -2.

``spectrum = "dryden"`` takes the Dryden spectra instead (:class:`Dryden`; MIL-F-8785C,
section 3.7.2.1, and MIL-HDBK-1797, appendix A, eq. for the Dryden form), the rational
spectra of flight-dynamics and control work, whose shaping filters are first- and
second-order: in the along-wind form, with the mean wind speed ``U`` in place of the
aircraft's airspeed (Taylor's frozen turbulence), one-sided in Hz::

    S_u(f) = 4 sigma_u^2 (L_u / U) / (1 + (2 pi f L_u / U)^2)
    S_v(f) = 2 sigma_v^2 (L_v / U) (1 + 3 (2 pi f L_v / U)^2) / (1 + (2 pi f L_v / U)^2)^2

(``S_w`` as ``S_v`` with ``sigma_w, L_w``).  They are the handbook's
``Phi_u(Omega) = sigma_u^2 (2 L_u / pi) / (1 + (L_u Omega)^2)`` and
``Phi_v(Omega) = sigma_v^2 (L_v / pi) (1 + 3 (L_v Omega)^2) / (1 + (L_v Omega)^2)^2``
over the spatial frequency ``Omega = 2 pi f / U`` [rad/m], times ``2 pi / U``; each
integrates to its ``sigma^2``.  The components keep IEC's ratios of ``sigma`` and ``L``
above (only the spectral shape changes); ``length_scale`` is then Dryden's ``L_u`` (the
handbook's low-altitude ``L_u = h / (0.177 + 0.000823 h)^1.2`` [ft] is 152 m at
h = 30 m, near IEC's 170 m).

Synthesis.  Each component is a stationary Gaussian process sampled on its own grid of
step ``1 / (2 f_max)`` (``f_max`` the highest frequency kept, 10 Hz by default: ten times
the swing frequencies), over a record of whole 10-minute blocks (IEC's averaging period
for the mean speed and the intensity) that covers the run.  Its Fourier coefficients at
``f_k = k / T`` are independent complex normals with ``E|X_k|^2 = S(f_k) / T``, drawn from
a generator seeded by the scenario; an inverse FFT gives the record, and a periodic
cubic spline through it gives the speed at any time.  The realization therefore depends on
the seed, the spectrum, ``f_max`` and the number of 10-minute blocks, never on ``dt``.  The
variance kept is ``sum_k S(f_k) / T`` (:meth:`Kaimal.band_variance`); the part of
``sigma^2`` above ``f_max`` (:meth:`Kaimal.tail_variance`,
``sigma^2 (1 + 6 f_max L / U)^(-2/3)``; :meth:`Dryden.tail_variance`) is left out.

Drag.  The air velocity ``w`` is that at the payload, and the drag uses the velocity of the
air relative to the body (quasi-steady, as for any bluff body much smaller than the gusts):

    payload  F = 1/2 rho Cd_p A_p |w - v_p| (w - v_p),   v_p = J_p(q) qd
    rope     F = 1/2 rho Cd_r d l |u_n| u_n,   u_n the part of w - v_m normal to the rope

The rope's force is taken at its midpoint ``m`` (velocity ``v_m``, Jacobian
``(J_trolley + J_p) / 2``): exact for a straight rope at rest in a uniform wind, whose
load is uniform along it; the normal component only, by the cross-flow principle for
cables.  Both enter as generalized forces ``J^T F``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._jit import kernel
from .kernels import payload_jacobian

BLOCK = 600.0  # s: IEC 61400-1's 10-minute averaging period, the length of a record block
SIGMA_RATIOS = (1.0, 0.8, 0.5)  # sigma_u, sigma_v, sigma_w over sigma_u (IEC 61400-1)
SCALE_RATIOS = (1.0, 2.7 / 8.1, 0.66 / 8.1)  # L_u, L_v, L_w over L_u (IEC 61400-1)
HEADER = 2  # rows of the table before the spline coefficients
EDGE_TOL = 1e-9  # as disturbance.EDGE_TOL: the wind's start on a grid time


SPECTRA = ("kaimal", "dryden")
"""The spectra of ``wind.spectrum``."""


class _Band:
    """The variance a record keeps of a spectrum ``psd``."""

    def psd(self, f: np.ndarray) -> np.ndarray:  # pragma: no cover - each spectrum's own
        raise NotImplementedError

    def band_variance(self, n: int, dt: float) -> float:
        """The variance a record of ``n`` samples at ``dt`` keeps (its Fourier bins)."""
        f = np.arange(1, n // 2) / (n * dt)
        return float(np.sum(self.psd(f)) / (n * dt))


@dataclass(frozen=True)
class Kaimal(_Band):
    """The Kaimal spectrum of one component: ``sigma`` [m/s], ``scale`` L [m], ``speed`` U."""

    sigma: float
    scale: float
    speed: float

    def psd(self, f: np.ndarray) -> np.ndarray:
        """One-sided spectral density [m^2/s^2 per Hz] at ``f`` [Hz]."""
        tau = self.scale / self.speed
        return 4.0 * self.sigma**2 * tau / (1.0 + 6.0 * np.asarray(f) * tau) ** (5.0 / 3.0)

    def tail_variance(self, f: float) -> float:
        """The variance above ``f`` [Hz]: ``sigma^2 (1 + 6 f L / U)^(-2/3)``."""
        return float(self.sigma**2 * (1.0 + 6.0 * f * self.scale / self.speed) ** (-2.0 / 3.0))


@dataclass(frozen=True)
class Dryden(_Band):
    """The Dryden spectrum of one component in the along-wind form (module docstring):
    ``sigma`` [m/s], ``scale`` L [m], ``speed`` U [m/s]; ``lateral`` for the v and w
    components' second-order form, else the longitudinal first-order one.

    MIL-F-8785C (1980), 3.7.2.1, and MIL-HDBK-1797 (1997), appendix A:
    ``S_u(f) = 4 sigma^2 tau / (1 + (2 pi f tau)^2)`` and
    ``S_v(f) = 2 sigma^2 tau (1 + 3 (2 pi f tau)^2) / (1 + (2 pi f tau)^2)^2`` with
    ``tau = L / U`` [m^2/s^2 per Hz, one-sided].
    """

    sigma: float
    scale: float
    speed: float
    lateral: bool = False

    def psd(self, f: np.ndarray) -> np.ndarray:
        """One-sided spectral density [m^2/s^2 per Hz] at ``f`` [Hz]."""
        tau = self.scale / self.speed
        x2 = (2.0 * np.pi * np.asarray(f) * tau) ** 2
        if self.lateral:
            return 2.0 * self.sigma**2 * tau * (1.0 + 3.0 * x2) / (1.0 + x2) ** 2
        return 4.0 * self.sigma**2 * tau / (1.0 + x2)

    def tail_variance(self, f: float) -> float:
        """The variance above ``f`` [Hz]: with ``x = 2 pi f L / U``,
        ``sigma^2 (1 - 2 atan(x) / pi)`` (longitudinal) or
        ``sigma^2 (1 - (2 atan(x) - x / (1 + x^2)) / pi)`` (lateral)."""
        x = 2.0 * math.pi * f * self.scale / self.speed
        kept = 2.0 * math.atan(x) - (x / (1.0 + x * x) if self.lateral else 0.0)
        return float(self.sigma**2 * (1.0 - kept / math.pi))


Spectrum = Kaimal | Dryden


def spectra(
    speed: float, sigma: float, length_scale: float, spectrum: str = "kaimal"
) -> tuple[Spectrum, Spectrum, Spectrum]:
    """The u, v, w spectra for a longitudinal ``sigma`` and scale ``L_u``, with IEC
    61400-1's ratios between the components: Kaimal's (``spectrum = "kaimal"``) or
    Dryden's (``"dryden"``; v and w in the lateral form)."""
    pairs = zip(SIGMA_RATIOS, SCALE_RATIOS, strict=True)
    if spectrum == "dryden":
        return tuple(  # type: ignore[return-value]
            Dryden(sigma * rs, length_scale * rl, speed, lateral=c > 0)
            for c, (rs, rl) in enumerate(pairs)
        )
    if spectrum != "kaimal":
        raise ValueError(f"spectrum must be one of {SPECTRA}, got {spectrum!r}")
    return tuple(Kaimal(sigma * rs, length_scale * rl, speed) for rs, rl in pairs)  # type: ignore[return-value]


def record_grid(duration: float, f_max: float) -> tuple[int, float]:
    """``(n, dt)`` of the record: step ``1 / (2 f_max)``, whole 10-minute blocks."""
    step = 0.5 / f_max
    blocks = max(1, math.ceil(duration / BLOCK - 1e-12))
    n = math.ceil(blocks * BLOCK / step - 1e-9)
    return n + n % 2, step


def synthesize(components: tuple[Spectrum, ...], n: int, dt: float, seed: int) -> np.ndarray:
    """A record ``(n, len(components))`` of zero-mean fluctuations, one column each.

    Fourier coefficients ``X_k = (n / 2) sqrt(S(f_k) / T) (a_k - i b_k)`` for
    ``1 <= k < n / 2`` with ``a, b`` standard normal (drawn as ``(component, 2, bin)``),
    and zero mean and Nyquist bins, so that ``irfft`` returns
    ``sum_k sqrt(S(f_k) / T) (a_k cos + b_k sin)(2 pi f_k t)``.
    """
    rng = np.random.default_rng(seed)
    draws = rng.standard_normal((len(components), 2, n // 2 - 1))
    f = np.arange(1, n // 2) / (n * dt)
    out = np.empty((n, len(components)))
    for c, spec in enumerate(components):
        coef = np.zeros(n // 2 + 1, dtype=np.complex128)
        coef[1 : n // 2] = (
            (n / 2) * np.sqrt(spec.psd(f) / (n * dt)) * (draws[c, 0] - 1j * draws[c, 1])
        )
        out[:, c] = np.fft.irfft(coef, n)
    return out


def periodic_spline(values: np.ndarray, dt: float) -> np.ndarray:
    """Coefficients ``(n, 4, k)`` of the periodic cubic spline through ``values`` (n, k).

    On a uniform periodic grid the spline's second derivatives ``M`` solve the circulant
    system ``(M_{i-1} + 4 M_i + M_{i+1}) / 6 = (y_{i-1} - 2 y_i + y_{i+1}) / dt^2``, which
    the FFT diagonalizes; interval ``i`` then has
    ``y_i + b s + M_i s^2 / 2 + (M_{i+1} - M_i) s^3 / (6 dt)`` with
    ``b = (y_{i+1} - y_i) / dt - dt (2 M_i + M_{i+1}) / 6``.  (The same spline as scipy's
    ``CubicSpline(bc_type="periodic")``, a test checks, in O(n log n) without a solve.)
    """
    n = values.shape[0]
    theta = 2.0 * np.pi * np.arange(n // 2 + 1) / n
    gain = (6.0 / dt**2) * (2.0 * np.cos(theta) - 2.0) / (4.0 + 2.0 * np.cos(theta))
    m = np.fft.irfft(np.fft.rfft(values, axis=0) * gain[:, None], n, axis=0)
    y1, m1 = np.roll(values, -1, axis=0), np.roll(m, -1, axis=0)
    out = np.empty((n, 4, values.shape[1]))
    out[:, 0] = (m1 - m) / (6.0 * dt)
    out[:, 1] = 0.5 * m
    out[:, 2] = (y1 - values) / dt - dt * (2.0 * m + m1) / 6.0
    out[:, 3] = values
    return out


def wind_table(
    velocity: np.ndarray, dt: float, start: float, k_payload: float, k_rope: float
) -> np.ndarray:
    """The kernel's table: header rows, then the periodic cubic spline of ``velocity``.

    ``velocity`` (n, 3) is the world-frame air velocity on the grid from ``start``.  Rows:
    ``[dt, n, start]``, ``[k_payload, k_rope, 0]`` (``1/2 rho Cd A`` and ``1/2 rho Cd d``),
    then for interval ``i`` four rows ``c_0..c_3`` (3 components each) with
    ``w = ((c_0 s + c_1) s + c_2) s + c_3``, ``s`` the time into the interval.
    """
    n = velocity.shape[0]
    out = np.zeros((HEADER + 4 * n, 3))
    out[0] = (dt, float(n), start)
    out[1] = (k_payload, k_rope, 0.0)
    out[HEADER:] = periodic_spline(velocity, dt).reshape(4 * n, 3)
    return out


def still_air_table() -> np.ndarray:
    """The table of the force-based wind model: no turbulent wind, no drag."""
    return np.zeros((HEADER, 3))


@kernel(force_inline=True)
def wind_velocity(t: float, table: np.ndarray, left: bool, out: np.ndarray) -> None:
    """Air velocity at the payload (world frame) into ``out[:3]``; zero before the start.

    With ``left`` the limit from below at the start (the end of an RK4 step, as for the
    disturbances).
    """
    n = int(table[0, 1])
    tau = t - table[0, 2]
    tol = EDGE_TOL * max(1.0, abs(t))
    off = tau <= tol if left else tau < -tol
    if n == 0 or off:
        for c in range(3):
            out[c] = 0.0
        return
    h = table[0, 0]
    cells = math.floor(max(tau, 0.0) / h)
    s = max(tau, 0.0) - cells * h
    row = HEADER + 4 * (int(cells) % n)
    for c in range(3):
        out[c] = ((table[row, c] * s + table[row + 1, c]) * s + table[row + 2, c]) * s + table[
            row + 3, c
        ]


@kernel(force_inline=True)
def payload_drag(
    qd: np.ndarray, w0: float, w1: float, w2: float, kp: float, J: np.ndarray, tau: np.ndarray
) -> None:
    """Add the payload's generalized drag ``J^T F``, ``F = kp |u| u`` with ``u = w - J qd``
    the air's velocity relative to the payload, to ``tau`` (n).

    ``J`` (3, n) is the payload's Jacobian (filled by the caller: the rigid model's
    :func:`~jibsway.model.kernels.payload_jacobian`, n = 5, or the hook plant's, n = 7),
    ``qd`` (n) the velocities, ``(w0, w1, w2)`` the air velocity (world frame) [m/s] and
    ``kp`` ``1/2 rho Cd_p A_p`` [kg/m]."""
    n = J.shape[1]
    u0 = w0
    u1 = w1
    u2 = w2
    for i in range(n):
        u0 -= J[0, i] * qd[i]
        u1 -= J[1, i] * qd[i]
        u2 -= J[2, i] * qd[i]
    s = kp * math.sqrt(u0 * u0 + u1 * u1 + u2 * u2)
    for i in range(n):
        tau[i] += s * (J[0, i] * u0 + J[1, i] * u1 + J[2, i] * u2)


@kernel(force_inline=True)
def rope_drag(
    q: np.ndarray,
    qd: np.ndarray,
    w0: float,
    w1: float,
    w2: float,
    kr: float,
    J: np.ndarray,
    tau: np.ndarray,
) -> None:
    """Add the hoist rope's generalized drag (at its midpoint, the normal part only: see
    the module) to ``tau`` (5, the rope's coordinates ``[alpha, x, l, theta1, theta2]``).

    ``J`` (3, 5) is the Jacobian of the rope's lower end (the rigid model's payload, the
    hook plant's hook), filled by :func:`~jibsway.model.kernels.payload_jacobian`: its
    column 2, ``dp/dl``, is the rope's unit vector, and the trolley's Jacobian is
    ``[-x sin(alpha), x cos(alpha), 0]`` (alpha) and ``dp/dx`` (x).  ``kr`` is
    ``1/2 rho Cd_r d`` [kg/m^2]."""
    x = q[1]
    # rope midpoint: Jacobian (J_trolley + J_p) / 2; the trolley has only the alpha, x columns
    ta0 = -x * J[1, 1]  # d(trolley)/d(alpha) = [-x sin(alpha), x cos(alpha), 0]
    ta1 = x * J[0, 1]
    m0 = w0 - 0.5 * (ta0 * qd[0] + J[0, 1] * qd[1])
    m1 = w1 - 0.5 * (ta1 * qd[0] + J[1, 1] * qd[1])
    m2 = w2
    for i in range(5):
        m0 -= 0.5 * J[0, i] * qd[i]
        m1 -= 0.5 * J[1, i] * qd[i]
        m2 -= 0.5 * J[2, i] * qd[i]
    along = m0 * J[0, 2] + m1 * J[1, 2] + m2 * J[2, 2]
    n0 = m0 - along * J[0, 2]
    n1 = m1 - along * J[1, 2]
    n2 = m2 - along * J[2, 2]
    f = kr * q[2] * math.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
    f0 = f * n0
    f1 = f * n1
    f2 = f * n2
    tau[0] += 0.5 * (ta0 * f0 + ta1 * f1)
    tau[1] += 0.5 * (J[0, 1] * f0 + J[1, 1] * f1)
    for i in range(5):
        tau[i] += 0.5 * (J[0, i] * f0 + J[1, i] * f1 + J[2, i] * f2)


@kernel(force_inline=True)
def add_drag(
    q: np.ndarray,
    qd: np.ndarray,
    w0: float,
    w1: float,
    w2: float,
    table: np.ndarray,
    J: np.ndarray,
    tau: np.ndarray,
) -> None:
    """Add the generalized drag forces on the payload and the rope to ``tau`` (5) of the
    rigid model: :func:`payload_drag`, then :func:`rope_drag` (the hook plant calls the
    two itself, with its own payload Jacobian).

    ``(w0, w1, w2)`` is the air velocity (world frame); ``table`` the wind's table (its row
    1 ``[kp, kr]``); ``J`` is (3, 5) scratch, left holding the payload's Jacobian.
    """
    kp = table[1, 0]
    kr = table[1, 1]
    payload_jacobian(q, J)
    payload_drag(qd, w0, w1, w2, kp, J, tau)
    if kr == 0.0:
        return
    rope_drag(q, qd, w0, w1, w2, kr, J, tau)
