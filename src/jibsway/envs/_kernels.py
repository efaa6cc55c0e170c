"""The environment's compiled observation and reward: one call per step after the engine's.

Kept free of gymnasium so that the kernel cache does not depend on it.
"""

from __future__ import annotations

import numpy as np

from .._jit import kernel
from ..engine.contract import CraneData, CraneModel
from ..engine.host import host_sample

N_OBS = 19  # measured [q (5), qd (5)] and reference [r (3), r_dot (3), r_ddot (3)]


@kernel
def observe(
    k: int,
    k_u: int,
    t: float,
    m: CraneModel,
    d: CraneData,
    obs: np.ndarray,
    u_scale: np.ndarray,
    weights: np.ndarray,
) -> float:
    """Fill ``obs`` at sample ``k`` (time ``t``) and return the reward rate there.

    The observation is what a controller would see at sample ``k``: the sensor model of
    the engine (:func:`jibsway.engine.rk4.measure`: delay, noise, quantization) applied
    to the logged trajectory ``d.out_x``, and the reference at ``t``, as the host path gives
    its controllers (:func:`jibsway.engine.host.host_sample`).  The reward rate is

        ``w0 |e|^2 + w1 (theta1^2 + theta2^2) + w2 |u / u_scale|^2``

    on the true state at ``k`` (``e = [alpha, x, l] - r``) and the input applied at
    sample ``k_u``; the caller multiplies it by the elapsed time and negates it.  Uses the
    engine's workspace ``d.ws`` as scratch (between steps it holds nothing the engine needs).
    """
    host_sample(k, t, m, d)
    X = d.ws.X
    y = d.ws.y
    ref = d.ws.buf9
    for i in range(10):
        obs[i] = y[i]
    for i in range(9):
        obs[10 + i] = ref[i]
    track = 0.0
    for i in range(3):
        e = X[i] - ref[i]
        track += e * e
    swing = X[3] * X[3] + X[4] * X[4]
    effort = 0.0
    for i in range(3):
        v = d.out_u[k_u, i] / u_scale[i]
        effort += v * v
    return weights[0] * track + weights[1] * swing + weights[2] * effort
