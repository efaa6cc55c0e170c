"""Looking into the runs of the reproduction: logged signals, the Lyapunov function (34),
states at a time, metrics of a prefix, the slew swing and closed-loop poles."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..analysis.metrics import table2_row
from ..controllers.rasmc import RASMC
from ..engine import SimulationResult
from ..model import kernels
from ..model.params import PlantParams
from .runs import Run


def signal(result: SimulationResult, name: str) -> np.ndarray:
    """A controller signal of ``result``: ``result.column(name)`` without building the table."""
    return result.signals[:, result.signal_names.index(name)]


def lyapunov(run: Run) -> np.ndarray | None:
    """V of (34) along a RASMC run, from the run's logged signals and the plant's true values.

    The published law: ``V = 1/2 S^T S`` plus the estimation terms of (34); the consistent
    variant: ``1/2 sigma^T sigma`` plus the same terms (``docs/rasmc-consistent.md``).  The
    true values are the plant's friction coefficients and payload mass, and ``D = 0``, so V
    is defined only where the proof's assumptions hold: no disturbance or wind, friction (9)
    with the controller's epsilon, the controller's model equal to the plant, continuous
    mode.  None otherwise.
    """
    sc = run.scenario
    ctrl = sc.controller
    system = sc.system
    fr = system.friction
    axes = (fr.alpha, fr.x, fr.l)
    if (
        not isinstance(ctrl, RASMC)
        or system.disturbance.parts
        or system.wind.enabled
        or ctrl.nominal != system.plant
        or sc.options.mode != "continuous"
        or any(a.fs != a.f1 or a.epsilon != ctrl.friction_epsilon for a in axes)
    ):
        return None
    r = run.result
    if ctrl.variant == "consistent":
        V = signal(r, "V_sigma").copy()
    else:
        S = np.column_stack(
            [signal(r, n) for n in ("S_alpha", "S_x", "S_l", "S_theta1", "S_theta2")]
        )
        V = 0.5 * np.sum(S**2, axis=1)
    on = 1.0 if fr.enabled else 0.0
    for i, a in enumerate(axes):
        V += 0.5 * ctrl.phi1[i] * (on * a.f1 - signal(r, f"f{i + 1}1_hat")) ** 2
        V += 0.5 * ctrl.phi2[i] * (on * a.f2 - signal(r, f"f{i + 1}2_hat")) ** 2
    for i in range(5):
        V += 0.5 * ctrl.phid[i] * signal(r, f"d{i + 1}_hat") ** 2
    V += 0.5 * ctrl.phim * (system.plant.m - signal(r, "m_hat")) ** 2
    return V


def at_time(run: Run, t: float) -> dict[str, float]:
    """Errors to the target, speeds, ``|S|`` and the disturbance estimates at time ``t``.

    The sample at or just before ``t``; angles in degrees (a report boundary).
    """
    r = run.result
    k = min(int(np.searchsorted(r.t, t + 1e-9)) - 1, r.t.size - 1)
    err = r.x[k, :3] - run.scenario.system.reference.targets()
    S = np.array([signal(r, n)[k] for n in ("S_alpha", "S_x", "S_l", "S_theta1", "S_theta2")])
    out = {
        "t": float(r.t[k]),
        "e_alpha_deg": math.degrees(err[0]),
        "e_x_m": float(err[1]),
        "e_l_m": float(err[2]),
        "alpha_dot_deg_s": math.degrees(r.x[k, 5]),
        "x_dot_m_s": float(r.x[k, 6]),
        "S_norm": float(np.linalg.norm(S)),
    }
    for i in range(1, 6):
        out[f"d{i}_hat"] = float(signal(r, f"d{i}_hat")[k])
    return out


def prefix_metrics(run: Run, t_end: float) -> dict[str, float]:
    """Table 2's metrics of the first ``t_end`` seconds of ``run`` (the run cut there)."""
    r = run.result
    n = int(np.searchsorted(r.t, t_end + 1e-9))
    cut = dataclasses.replace(
        r,
        t=r.t[:n],
        x=r.x[:n],
        u=r.u[:n],
        u_cmd=r.u_cmd[:n],
        z=r.z[:n],
        signals=r.signals[:n],
    )
    return table2_row(cut, run.scenario.system.reference)


def slew_swing(run: Run, after: float) -> tuple[float, float, float]:
    """After ``after``: the first time the slew error changes sign, then its largest
    magnitude after that crossing [deg] and when (NaN when it never crosses)."""
    r = run.result
    e = r.x[:, 0] - run.scenario.system.reference.targets()[0]
    idx = np.flatnonzero(r.t >= after)
    if idx.size < 2:
        return (math.nan, math.nan, math.nan)
    sign = np.sign(e[idx])
    flips = np.flatnonzero(sign[1:] != sign[:-1])
    if flips.size == 0:
        return (math.nan, math.nan, math.nan)
    k0 = idx[flips[0] + 1]
    k1 = k0 + int(np.argmax(np.abs(e[k0:])))
    return float(r.t[k0]), math.degrees(abs(float(e[k1]))), float(r.t[k1])


def closed_loop_poles(
    controller: RASMC, plant: PlantParams, target: np.ndarray, lam: np.ndarray
) -> np.ndarray:
    """Eigenvalues of a RASMC closed loop linearized at rest at ``target`` (alpha, x, l).

    The estimates are frozen at the true values (no friction in plant or controller, D = 0,
    ``m_hat = m``) and ``Lambda_hat = diag(lam)``: what is left is how the crane moves once
    the adaptation is done.  For the consistent variant three eigenvalues are the reaching
    law's ``-(mu_j + gamma_j)``, and the other seven are its zero dynamics, the motion with
    ``sigma = 0`` that ``V-dot <= 0`` says nothing about.  Central differences (step 1e-6)
    on ``[q, qd]``.
    """
    p = plant.to_array()
    ref = np.concatenate([target, np.zeros(6)])
    z = np.concatenate([lam, np.zeros(11), [plant.m]])
    M = np.empty((5, 5))
    h = np.empty(5)

    def field(y: np.ndarray) -> np.ndarray:
        u = controller.evaluate(0.0, y, ref, z).u
        kernels.mass_matrix(y[:5], p, M)
        kernels.bias(y[:5], y[5:], p, h)
        tau = np.zeros(5)
        tau[:3] = u
        return np.concatenate([y[5:], np.linalg.solve(M, tau - h)])

    y0 = np.concatenate([target, np.zeros(7)])
    J = np.empty((10, 10))
    step = 1e-6
    for j in range(10):
        d = np.zeros(10)
        d[j] = step
        J[:, j] = (field(y0 + d) - field(y0 - d)) / (2 * step)
    ev = np.linalg.eigvals(J)
    return ev[np.argsort(-ev.real)]
