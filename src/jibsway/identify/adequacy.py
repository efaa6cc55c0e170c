"""Whether the fitted model explains a record: the residuals against the noise.

A fit can converge, with small standard errors, to values far from the truth when the model
lacks something the record shows (a friction law it holds fixed at a wrong value): the
standard errors measure the spread of the best fit of a wrong model, not the distance to
the truth.  Two tests on the weighted residuals ``r = (simulated - measured) / noise`` at
the best fit tell such a fit apart:

**Chi-square.**  With the right model and noise, ``chi2 = sum(r^2)`` is chi-square with
``N - p`` degrees of freedom (``N`` residuals, ``p`` parameters); too large a value (upper
tail, ``scipy.stats.chi2``) says the residuals are larger than the noise.  When a signal's
noise is estimated from the record (:func:`~jibsway.identify.data.estimate_noise`), the
estimate scatters too: ``n var(sigma_hat^2 / sigma^2)`` is :data:`NOISE_ESTIMATE_VAR` for
white noise (a Monte Carlo of the estimator; a test measures it again), which adds
``nu^2 NOISE_ESTIMATE_VAR / n`` to the variance of that signal's ``chi2`` (``nu`` its
degrees of freedom).  The sum over the signals is then compared with a scaled chi-square of
the same mean and variance (Satterthwaite's approximation: ``c chi2(k)`` with ``c = V /
(2 m)`` and ``k = 2 m^2 / V`` for mean ``m`` and variance ``V``); with given noise levels
that is the plain chi-square.  The scatter of a residual and of the noise estimate are
positively correlated, which this ignores: the test is conservative for estimated noise.

**Whiteness.**  The model's errors are smooth in time, the noise is not: per signal, the
Ljung-Box statistic of the residuals (in time order, unmeasured samples left out) ``Q = n
(n + 2) sum_k rho_k^2 / (n - k)`` over the autocorrelations ``rho_k`` at lags ``k = 1 ..
h`` (``h = min(`` :data:`MAX_LAGS` ``, n // 5)``) is chi-square with ``h`` degrees of
freedom for white residuals.  A smooth error of half a noise level, which the chi-square
test cannot tell from a noise level 12 % too large, gives autocorrelations of about 0.1 at
every lag and a ``Q`` far in the tail.  It does not depend on the noise level at all.  A
signal with fewer than :data:`MIN_WHITENESS_SAMPLES` measured samples is not tested.

The fit is **adequate** unless the chi-square p-value is below :data:`LEVEL` or some
signal's whiteness p-value is below ``LEVEL / (number of signals)`` (Bonferroni: the
chance that a right model is called inadequate is about ``2 LEVEL``: for 5 signals of 801
white samples, 2.6 % with given noise levels, 1.3 % with estimated ones; the whiteness
test's chi-square approximation is a little liberal so far in its tail).  A signal
**misfits** when its own chi-square or its whiteness test is below ``LEVEL / (number of
signals)``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

LEVEL = 0.01
NOISE_ESTIMATE_VAR = 8.0
"""``n var(sigma_hat^2 / sigma^2)`` of :func:`~jibsway.identify.data.estimate_noise` on
white Gaussian noise of ``n`` samples (7.9 to 8.4 for n from 100 to 3200, 4000 draws each)."""
MAX_LAGS = 20
MIN_WHITENESS_SAMPLES = 20


@dataclass(frozen=True)
class SignalCheck:
    """The tests of one signal's residuals.

    Attributes
    ----------
    name
        The signal (``x``), or ``record:signal`` when the fit has several records.
    noise
        The noise standard deviation the residuals are weighted by (SI, rad).
    estimated
        Whether ``noise`` was estimated from the record (else given in the spec).
    residual_rms
        RMS of the residuals in the signal's units (SI, rad).
    chi2_reduced, p_value
        The signal's own chi-square test.
    ljung_box, lags, white_p
        The whiteness test (``white_p`` is NaN when not tested).
    """

    name: str
    noise: float
    estimated: bool
    samples: int
    residual_rms: float
    chi2_reduced: float
    p_value: float
    ljung_box: float
    lags: int
    white_p: float
    misfit: bool


@dataclass(frozen=True)
class FitCheck:
    """Whether the model explains the data (module docstring); ``adequate`` is None for
    a targets fit, whose sigmas are tolerances, not noise."""

    adequate: bool | None
    chi2: float = math.nan
    dof: float = math.nan
    chi2_reduced: float = math.nan
    p_value: float = math.nan
    signals: tuple[SignalCheck, ...] = ()
    fixed: tuple[str, ...] = ()  # the plant keys held fixed that could explain a misfit
    stderr_scale: float = 1.0

    @property
    def misfits(self) -> tuple[str, ...]:
        """The signals that misfit (all of them if only the whole fails the test)."""
        named = tuple(s.name for s in self.signals if s.misfit)
        return named or tuple(s.name for s in self.signals)

    @property
    def warning(self) -> str:
        """One line for an inadequate fit ('' otherwise)."""
        if self.adequate is not False:
            return ""
        hint = (
            f"; the parameters held fixed may be wrong: fit some of {', '.join(self.fixed)}"
            if self.fixed
            else "; the model lacks something the record shows"
        )
        return (
            f"the fitted model does not explain the data (chi2_reduced {self.chi2_reduced:.3g}, "
            f"p = {self.p_value:.2g}; misfit: {', '.join(self.misfits)}): the values are biased "
            f"and their standard errors too small{hint}"
        )

    def to_json(self) -> dict[str, Any]:
        """The ``fit`` block of ``identify.json``."""
        if self.adequate is None:
            return {
                "adequate": None,
                "tested": False,
                "why": "a targets fit: its sigmas are tolerances, not noise to test against",
                "stderr": "not scaled (a residual variance of 1)",
            }
        return {
            "adequate": self.adequate,
            "chi2": self.chi2,
            "dof": self.dof,
            "chi2_reduced": self.chi2_reduced,
            "p_value": self.p_value,
            "level": LEVEL,
            "residual_rms": {s.name: s.residual_rms for s in self.signals},
            "noise": {s.name: s.noise for s in self.signals},
            "noise_source": {s.name: "estimated" if s.estimated else "given" for s in self.signals},
            "signals": {
                s.name: {
                    "samples": s.samples,
                    "chi2_reduced": s.chi2_reduced,
                    "p_value": s.p_value,
                    "ljung_box_q": s.ljung_box,
                    "lags": s.lags,
                    "whiteness_p_value": s.white_p,
                    "misfit": s.misfit,
                }
                for s in self.signals
            },
            "misfit": list(self.misfits) if not self.adequate else [],
            "suggest_fitting": list(self.fixed) if not self.adequate else [],
            "stderr": (
                f"scaled by sqrt(chi2_reduced) = {self.stderr_scale:.4g}"
                + (
                    ""
                    if self.adequate
                    else "; NOT the distance to the truth: the model does not explain the data"
                )
            ),
            "tests": "chi-square on the weighted residuals (Satterthwaite's scaled chi-square "
            "for estimated noise), and Ljung-Box whiteness of each signal's residuals; "
            "inadequate when p < level, or a signal's whiteness p < level / signals",
        }


def ljung_box(r: np.ndarray, lags: int | None = None) -> tuple[float, int, float]:
    """Ljung-Box test of ``r`` (time order; NaN left out): ``(Q, lags, p-value)``.

    ``lags`` defaults to ``min(MAX_LAGS, n // 5)``; the p-value is NaN for fewer than
    :data:`MIN_WHITENESS_SAMPLES` values or a constant ``r``.
    """
    from scipy.stats import chi2

    v = r[np.isfinite(r)]
    n = v.size
    h = min(MAX_LAGS, n // 5) if lags is None else lags
    if n < MIN_WHITENESS_SAMPLES or h < 1:
        return math.nan, 0, math.nan
    d = v - v.mean()
    denom = float(np.dot(d, d))
    if denom == 0:
        return math.nan, 0, math.nan
    k = np.arange(1, h + 1)
    rho = np.array([np.dot(d[j:], d[:-j]) for j in k]) / denom
    q = float(n * (n + 2) * np.sum(rho**2 / (n - k)))
    return q, int(h), float(chi2.sf(q, h))


def _scaled_chi2_sf(value: float, mean: float, var: float) -> float:
    """P(X >= value) for the scaled chi-square of ``mean`` and ``var`` (module docstring)."""
    from scipy.stats import chi2

    if not (mean > 0 and var > 0):
        return math.nan
    c = var / (2.0 * mean)
    return float(chi2.sf(value / c, 2.0 * mean * mean / var))


def check_fit(
    names: Sequence[str],
    residuals: Sequence[np.ndarray],
    noise: Sequence[float],
    estimated: Sequence[bool],
    n_params: int,
    fixed: tuple[str, ...] = (),
) -> FitCheck:
    """Test the weighted residuals of each signal (time order, NaN where not measured).

    ``noise`` per signal (SI, rad), ``estimated`` whether it was estimated from the record;
    ``fixed`` the keys to suggest fitting when the fit is inadequate.
    """
    counts = [int(np.count_nonzero(np.isfinite(r))) for r in residuals]
    total = sum(counts)
    dof_all = max(total - n_params, 1)
    level = LEVEL / max(len(names), 1)
    chi2_all = 0.0
    var_all = 0.0
    checks = []
    for name, r, sd, est, n in zip(names, residuals, noise, estimated, counts, strict=True):
        w = r[np.isfinite(r)]
        chi2 = float(np.sum(w * w))
        nu = n * dof_all / total if total else 0.0
        var = 2.0 * nu + (nu * nu * NOISE_ESTIMATE_VAR / n if est and n else 0.0)
        chi2_all += chi2
        var_all += var
        p = _scaled_chi2_sf(chi2, nu, var)
        q, lags, white_p = ljung_box(r)
        misfit = (p < level) or (white_p < level)  # NaN compares False: not tested
        checks.append(
            SignalCheck(
                name=name,
                noise=float(sd),
                estimated=bool(est),
                samples=n,
                residual_rms=float(sd * math.sqrt(chi2 / n)) if n else math.nan,
                chi2_reduced=chi2 / nu if nu > 0 else math.nan,
                p_value=p,
                ljung_box=q,
                lags=lags,
                white_p=white_p,
                misfit=bool(misfit),
            )
        )
    p_all = _scaled_chi2_sf(chi2_all, dof_all, var_all)
    white = all(not (c.white_p < level) for c in checks)
    reduced = chi2_all / dof_all
    return FitCheck(
        adequate=bool(not (p_all < LEVEL) and white),
        chi2=chi2_all,
        dof=float(dof_all),
        chi2_reduced=reduced,
        p_value=p_all,
        signals=tuple(checks),
        fixed=fixed,
        stderr_scale=math.sqrt(reduced),
    )


def held_fixed(fitted: Sequence[str]) -> tuple[str, ...]:
    """Plant keys of the base scenario that the fit holds fixed and that shape a replay:
    the masses and inertia, and the friction coefficients of the axes whose friction is
    fitted (of every axis if none is)."""
    keys = [f"plant.{k}" for k in ("m", "Mt", "J0")]
    axes = [a for a in ("alpha", "x", "l") if any(k.startswith(f"friction.{a}.") for k in fitted)]
    for axis in axes or ["alpha", "x", "l"]:
        keys += [f"friction.{axis}.{c}" for c in ("f1", "f2", "fs")]
    return tuple(k for k in keys if k not in fitted)
