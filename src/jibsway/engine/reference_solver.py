"""The accuracy reference: scipy's adaptive DOP853 on the same compiled right-hand side.

Slow (the right-hand side is called from Python) but tight: it is what RK4's order of
convergence and the engine's zero-order-hold handling are measured against.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import replace
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp

from ..controllers.base import IO_U, IO_Z
from ..model.disturbance import disturbance_eval
from ..model.kernels import friction
from ..model.plants import PLANT_RIGID
from ..model.reference import reference_eval
from ..model.turbulence import wind_velocity
from .contract import CraneModel, make_data, make_result, make_workspace
from .events import collect
from .plan import check_reference_solver_support
from .result import SimulationResult, Status
from .rk4 import C_UHOLD, actuate, check_events, control, plant_derivative, stage_input
from .system import CraneSystem, Progress, SimulationOptions


def controller_outputs(
    model: CraneModel, t: float, x: np.ndarray, z: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Controller command, state derivative and signals at one instant (a fresh workspace)."""
    nz = z.size
    w = make_workspace(nz, model.ctrl_nio)
    reference_eval(t, model.ref_moves, model.ref_count, model.ref_start, w.refs[0])
    X = np.concatenate([x[:10], z])
    w.y[:] = X[:10]
    control(model, w, t, t, 0, X)
    io = w.io
    return (
        io[IO_U : IO_U + 3].copy(),
        io[IO_Z + nz : IO_Z + 2 * nz].copy(),
        io[IO_Z + 2 * nz : IO_Z + 2 * nz + model.ctrl_nsig].copy(),
    )


def simulate_dop853(
    system: CraneSystem,
    options: SimulationOptions,
    model: CraneModel,
    progress: Progress | None,
) -> SimulationResult:
    """Integrate with DOP853 and report on the ``dt`` grid (same layout as RK4)."""
    check_reference_solver_support(system)
    a = model
    n = options.n_steps
    dt = options.dt
    data = make_data(model, n + 1)
    out_x, out_z, out_u, out_ucmd, out_sig = (
        data.out_x,
        data.out_z,
        data.out_u,
        data.out_ucmd,
        data.out_sig,
    )
    carry = data.carry
    w = data.ws
    sampled = model.opt_sampled
    limit = options.theta2_limit

    dist = w.dists
    wbuf = np.empty(5)

    segment = [0.0, 0.0]  # start and end of the piece being integrated

    def rhs(t: float, X: np.ndarray) -> np.ndarray:
        X = np.ascontiguousarray(X)
        dX = np.empty_like(X)
        reference_eval(t, a.ref_moves, a.ref_count, a.ref_start, w.refs[0])
        # inside a piece every jump is behind us: left limit at its end, hold from its start
        left = t >= segment[1]
        disturbance_eval(t, a.dist_parts, a.dist_comps, wbuf, left)
        dist[0, :5] = wbuf
        disturbance_eval(t, a.wind_parts, a.wind_comps, wbuf, left)
        dist[0, 5] = wbuf[0]
        wind_velocity(t, a.wind_table, left, wbuf)
        dist[0, 6:9] = wbuf[:3]
        w.y[:] = X[:10]
        stage_input(model, data, t, segment[0], 0, X, dX)
        plant_derivative(model, w, X, 0, dX)
        return dX

    def rope(t: float, X: np.ndarray) -> float:
        return float(X[2])

    def swing(t: float, X: np.ndarray) -> float:
        return float(limit - abs(X[4]))

    rope.terminal = True  # type: ignore[attr-defined]
    swing.terminal = True  # type: ignore[attr-defined]

    X = np.concatenate([a.init_x, a.init_z])
    grid = np.arange(n + 1) * dt
    t_end = grid[-1]
    # Integrate piecewise between the instants where an input jumps (replay rows,
    # disturbance windows and pulse edges, control samples), so the reference stays
    # accurate across discontinuities instead of stepping over them.
    every = options.control_every
    sample_times = {k * dt for k in range(0, n, every)} if sampled else set()
    cuts = (
        set(system.controller.breakpoints())
        | set(system.disturbance.breakpoints(t_end))
        | set(system.wind.magnitude().breakpoints(t_end))
        | ({system.wind.start} if system.wind.turbulent else set())
    )

    def snap(c: float) -> float:
        # an edge an ulp off the grid (0.009 vs 9 * 0.001) is the grid point, not a new piece
        k = round(c / dt)
        return k * dt if abs(c - k * dt) <= 1e-9 * max(1.0, abs(c)) else c

    edges = sorted({0.0, t_end} | sample_times | {snap(c) for c in cuts if 0.0 < c < t_end})
    status = Status.COMPLETED
    fail = (0.0, 0, 0.0)
    last = 0
    for ta, tb in itertools.pairwise(edges):
        segment[0], segment[1] = ta, tb
        if ta in sample_times:
            k = round(ta / dt)
            u, zdot, s = controller_outputs(a, ta, X[:10], X[10:])
            app = np.empty(3)
            actuate(_io_with(u), carry, math.inf, a.drive_table, app)
            carry[C_UHOLD : C_UHOLD + 3] = app
            k_end = min(n, k + every)
            out_u[k:k_end] = app
            out_ucmd[k:k_end] = u
            out_sig[k:k_end] = s
            X[10:] = X[10:] + options.control_dt * zdot
        lo = int(np.searchsorted(grid, ta + 1e-12 * dt, side="right"))
        hi = int(np.searchsorted(grid, tb + 1e-9 * dt, side="right"))
        idx = np.arange(lo, hi)
        on_grid = hi > lo and abs(grid[hi - 1] - tb) <= 1e-9 * dt
        t_eval = np.clip(grid[idx] if on_grid else np.concatenate([grid[idx], [tb]]), ta, tb)
        sol = solve_ivp(
            rhs,
            (ta, tb),
            X,
            method="DOP853",
            t_eval=t_eval,
            rtol=options.rtol,
            atol=options.atol,
            events=(rope, swing),
        )
        ys: Any = sol.y.T
        got = min(ys.shape[0], idx.size)
        out_x[lo : lo + got] = ys[:got, :10]
        out_z[lo : lo + got] = ys[:got, 10:]
        finite = np.all(np.isfinite(ys), axis=1)
        if not np.all(finite):
            bad = int(np.argmin(finite))
            qty = int(np.argmin(np.isfinite(ys[bad])))
            status, fail, last = Status.NONFINITE, (t_eval[bad], qty, ys[bad, qty]), lo + bad - 1
            break
        if sol.status == 1:
            hit_rope = sol.t_events[0].size > 0
            which = Status.ROPE_LENGTH if hit_rope else Status.SWING_LIMIT
            qty = 2 if hit_rope else 4
            t_ev = sol.t_events[0 if hit_rope else 1][0]
            y_ev = sol.y_events[0 if hit_rope else 1][0]
            status, fail, last = which, (float(t_ev), qty, float(y_ev[qty])), lo + got - 1
            break
        if sol.status < 0:
            status, fail, last = Status.SOLVER_FAILED, (ta, 0, 0.0), lo + got - 1
            break
        X = ys[-1].copy()
        last = hi - 1
        if progress is not None:
            progress(tb, t_end)
    last = max(last, 0)
    m = last + 1
    if not sampled:
        for i in range(m):
            u, _, s = controller_outputs(a, i * dt, out_x[i], out_z[i])
            actuate(_io_with(u), carry, math.inf, a.drive_table, out_u[i])
            out_ucmd[i] = u
            out_sig[i] = s
    elif last == n:
        u, _, s = controller_outputs(a, n * dt, out_x[n], out_z[n])
        if n % options.control_every == 0:
            actuate(_io_with(u), carry, math.inf, a.drive_table, out_u[n])
            out_ucmd[n] = u
            out_sig[n] = s
        else:
            out_u[n] = out_u[n - 1]
            out_ucmd[n] = out_ucmd[n - 1]
            out_sig[n] = out_sig[n - 1]
    # the limits, checked on the output grid as the RK4 engine checks them at each step
    ev_def = model.event_table
    ev_out = data.ev_out
    fric = np.empty(3)
    for i in range(m):
        friction(np.ascontiguousarray(out_x[i, 5:8]), a.friction_params, fric)
        disturbance_eval(i * dt, a.dist_parts, a.dist_comps, wbuf, False)
        dist[0, :5] = wbuf
        hit = check_events(i * dt, out_x[i], out_u[i], fric, dist, ev_def, ev_out, PLANT_RIGID)
        if hit >= 0:
            m, status, fail = i + 1, Status.EVENT_STOP, (i * dt, hit, ev_out[hit, 1])
            break
    data.fail[:] = fail
    result = make_result(system, model, data, m, status)
    return replace(result, events=collect(system.limits, ev_out))


def _io_with(u: np.ndarray) -> np.ndarray:
    """An ``io`` array holding only the command ``u`` (what :func:`rk4.actuate` reads)."""
    io = np.zeros(IO_U + 3)
    io[IO_U : IO_U + 3] = u
    return io
