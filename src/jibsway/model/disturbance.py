"""Disturbance D on all five DOF, built from parts a user combines per DOF.

Each part acts on one DOF inside its time window ``[start, end)`` and the parts add up.
Values are generalized forces: N m on alpha, theta1 and theta2; N on x and l.

Kinds
-----
constant  ``value``
step      ``amplitude`` from ``start`` on (a constant that switches on at ``start``)
sine      ``amplitude sin(2 pi frequency (t - start) + phase) + offset``
pulse     ``amplitude`` for ``width`` seconds at the beginning of every ``period``
noise     band-limited noise with RMS ``rms`` between ``f_low`` and ``f_high`` [Hz]: a sum of
          ``components`` sinusoids with seeded random frequencies and phases, so it is a
          smooth, exactly reproducible function of time (the integrator may evaluate it
          anywhere, and the adaptive reference solver sees the same signal as RK4)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .._jit import kernel
from .._validate import choice, integer, nonnegative, positive, real
from ..errors import InputError

DOFS = ("alpha", "x", "l", "theta1", "theta2")
EDGE_TOL = 1e-9  # relative tolerance on window and pulse edges [s per s]
MAX_PULSES = 100_000
MAX_COMPONENTS = 10_000
KINDS = ("constant", "step", "sine", "pulse", "noise")
_KIND_ID = {k: i for i, k in enumerate(KINDS)}
# the kind column of the parts table, by name (the kernel branches on these)
D_CONSTANT = _KIND_ID["constant"]
D_STEP = _KIND_ID["step"]
D_SINE = _KIND_ID["sine"]
D_PULSE = _KIND_ID["pulse"]
D_NOISE = _KIND_ID["noise"]


@dataclass(frozen=True)
class DisturbancePart:
    """One additive disturbance part on one DOF.

    Parameters
    ----------
    dof
        One of ``alpha, x, l, theta1, theta2``.
    kind
        One of ``constant, step, sine, pulse, noise`` (see the module docstring).
    start, end
        Time window ``[start, end)`` in seconds; ``end`` may be ``inf``.
    value, amplitude, frequency, phase, offset, period, width, rms, f_low, f_high, components
        Shape parameters; each kind reads only its own (SI units, ``phase`` in rad).
    seed
        Seed of the noise kind; the scenario loader derives it from the scenario seed.
    """

    dof: str
    kind: str
    start: float = 0.0
    end: float = math.inf
    value: float = 0.0
    amplitude: float = 0.0
    frequency: float = 1.0
    phase: float = 0.0
    offset: float = 0.0
    period: float = 1.0
    width: float = 0.1
    rms: float = 0.0
    f_low: float = 0.1
    f_high: float = 2.0
    components: int = 64
    seed: int = 0

    def __post_init__(self) -> None:
        choice("dof", self.dof, DOFS)
        choice("kind", self.kind, KINDS)
        start = nonnegative("start", self.start)
        end = real("end", self.end, allow_inf=True)
        if not end > start:
            raise InputError("end", f"must be > start ({start:g} s), got {end:g}")
        for name in ("value", "amplitude", "phase", "offset"):
            real(name, getattr(self, name))
        for name in ("frequency", "period", "width", "f_low", "f_high"):
            positive(name, getattr(self, name))
        nonnegative("rms", self.rms)
        if self.kind == "pulse" and self.width > self.period:
            raise InputError("width", f"must be <= period ({self.period:g} s)")
        if self.kind == "noise" and not self.f_high > self.f_low:
            raise InputError("f_high", f"must be > f_low ({self.f_low:g} Hz)")
        integer("components", self.components, minimum=1)
        if self.components > MAX_COMPONENTS:
            raise InputError("components", f"must be <= {MAX_COMPONENTS}, got {self.components}")
        integer("seed", self.seed, minimum=0)


@dataclass(frozen=True)
class Disturbance:
    """A sum of :class:`DisturbancePart` s; empty means D = 0."""

    parts: tuple[DisturbancePart, ...] = field(default_factory=tuple)

    def tables(self) -> tuple[np.ndarray, np.ndarray]:
        """``(parts (P, 8), components (C, 3))`` for :func:`disturbance_eval`."""
        rows = []
        comps: list[tuple[float, float, float]] = []
        for part in self.parts:
            k = _KIND_ID[part.kind]
            a = b = c = d = 0.0
            if part.kind == "constant":
                a = part.value
            elif part.kind == "step":
                a = part.amplitude
            elif part.kind == "sine":
                a, b, c, d = part.amplitude, part.frequency, part.phase, part.offset
            elif part.kind == "pulse":
                a, b, c = part.amplitude, part.period, part.width
            else:
                rng = np.random.default_rng(part.seed)
                n = part.components
                freqs = rng.uniform(part.f_low, part.f_high, n)
                phases = rng.uniform(0.0, 2.0 * math.pi, n)
                amp = part.rms * math.sqrt(2.0 / n)
                a, b = float(len(comps)), float(n)
                comps.extend(
                    (amp, 2.0 * math.pi * f, ph) for f, ph in zip(freqs, phases, strict=True)
                )
            rows.append((DOFS.index(part.dof), k, part.start, part.end, a, b, c, d))
        parts = np.array(rows, dtype=np.float64).reshape(-1, 8)
        components = np.array(comps, dtype=np.float64).reshape(-1, 3)
        return parts, components

    def breakpoints(self, t_end: float) -> tuple[float, ...]:
        """Times up to ``t_end`` where D jumps: window edges and pulse edges."""
        out: set[float] = set()
        for part in self.parts:
            end = min(part.end, t_end)
            out.add(part.start)
            if math.isfinite(part.end):
                out.add(part.end)
            if part.kind == "pulse":
                if (end - part.start) / part.period > MAX_PULSES:
                    raise InputError("period", f"gives more than {MAX_PULSES} pulses in the run")
                k = 0
                while part.start + k * part.period < end:
                    out.add(part.start + k * part.period)
                    out.add(part.start + k * part.period + part.width)
                    k += 1
        return tuple(sorted(x for x in out if x <= t_end))

    def evaluate(self, t: np.ndarray | float) -> np.ndarray:
        """D at times ``t``: shape (len(t), 5)."""
        ts = np.atleast_1d(np.asarray(t, dtype=np.float64))
        parts, comps = self.tables()
        out = np.empty((ts.size, 5))
        buf = np.empty(5)
        for i, ti in enumerate(ts):
            disturbance_eval(ti, parts, comps, buf, False)
            out[i] = buf
        return out


@kernel(force_inline=True)
def disturbance_eval(
    t: float, parts: np.ndarray, comps: np.ndarray, out: np.ndarray, left: bool
) -> None:
    """D(t) into ``out`` (5,); with ``left`` the limit from below, D(t-).

    The integrator asks for the left limit at the end of a step, so a window or pulse
    that starts exactly on a step boundary acts from that boundary on, not one stage early.
    Edges are compared with a tolerance of ``EDGE_TOL * max(1, |t|)``: grid times are
    ``k * dt`` and miss a decimal edge such as 0.009 s by an ulp, either way.
    """
    disturbance_sum(t, parts, comps, comps, False, out, left)


@kernel(force_inline=True)
def disturbance_sum(
    t: float,
    parts: np.ndarray,
    comps: np.ndarray,
    sums: np.ndarray,
    given: bool,
    out: np.ndarray,
    left: bool,
) -> None:
    """:func:`disturbance_eval`; with ``given`` the value of each noise part ``j`` at ``t``,
    its sum of sinusoids, is read from ``sums[j, 0]`` (evaluated by the caller in the same
    order: the lanes sum their runs' noise together) instead of summed here."""
    for i in range(5):
        out[i] = 0.0
    tol = EDGE_TOL * max(1.0, abs(t))
    for j in range(parts.shape[0]):
        start = parts[j, 2]
        end = parts[j, 3]
        if left:
            if t <= start + tol or t > end + tol:
                continue
        elif t < start - tol or t >= end - tol:
            continue
        dof = int(parts[j, 0])
        kind = int(parts[j, 1])
        a = parts[j, 4]
        b = parts[j, 5]
        c = parts[j, 6]
        tau = max(t - start, 0.0)
        if kind == D_CONSTANT or kind == D_STEP:  # noqa: SIM109 (plain compares compile)
            v = a
        elif kind == D_SINE:
            v = a * math.sin(2.0 * math.pi * b * tau + c) + parts[j, 7]
        elif kind == D_PULSE:
            phase = tau % b
            if phase > b - tol:  # on the edge that starts the next pulse
                phase -= b
            if left and phase <= tol:
                phase = b  # the limit from below at a pulse start is the gap before it
            on = phase <= c + tol if left else phase < c - tol
            v = a if on else 0.0
        else:  # D_NOISE
            v = 0.0
            first = int(a)
            for k in range(first, first + (0 if given else int(b))):
                v += comps[k, 0] * math.sin(comps[k, 1] * t + comps[k, 2])
            v = sums[j, 0] if given else v
        out[dof] += v
