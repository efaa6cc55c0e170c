"""The metrics of :func:`jibsway.analysis.metrics.table2_row`, compiled, for batched runs.

The batched engine (:mod:`jibsway.engine.batch`) computes these for every run right after
it is simulated, in the same compiled loop, so no trajectory has to leave the worker: the
metrics below the run paths, in the engine layer.  The numpy functions in
:mod:`~jibsway.analysis.metrics` stay the definition; a test checks that this kernel
gives the same numbers (to rounding: numpy sums pairwise, this kernel in order).
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import kernel
from .metric_names import HOLD, METRIC_NAMES, SETTLED_FLOOR, SETTLED_SPEED, SETTLING_BAND

N_METRICS = len(METRIC_NAMES)
# the kernel leaves these in radians; to_row converts them with numpy, as metrics.py does
DEGREE_FIELDS = tuple(i for i, n in enumerate(METRIC_NAMES) if n.endswith("_deg"))
SETTLED = METRIC_NAMES.index("settled_alpha")  # then settled_x, settled_l


@kernel
def time_after(dt: float, m: int, last: int) -> float:
    """:func:`~jibsway.analysis.metrics.settling_time` of ``m`` samples whose last one
    outside the band is sample ``last`` (-1: none): the time of the sample after it."""
    if last < 0:
        return 0.0
    if last + 1 >= m:
        return math.nan
    return (last + 1) * dt


@kernel
def _settling(dt: float, m: int, y: np.ndarray, col: int, final: float, band: float) -> float:
    """:func:`~jibsway.analysis.metrics.settling_time` on column ``col`` of ``y[:m]``."""
    last = -1
    for k in range(m - 1, -1, -1):
        if abs(y[k, col] - final) > band:
            last = k
            break
    return time_after(dt, m, last)


@kernel
def band_of(target: float, start: float) -> float:
    """The 2 % settling band of an axis moved from ``start`` to ``target`` (SI)."""
    move = abs(target - start)
    return SETTLING_BAND * move if move > 0 else SETTLING_BAND


@kernel
def input_metrics(dt: float, m: int, u: np.ndarray, row: np.ndarray) -> None:
    """The metrics of the inputs ``u[:m]`` (``t_c``, peak, rms, effort, chattering) into
    their places in ``row``: what needs the whole input series (``t_c``'s band and final
    value are known only at the end)."""
    t_end = (m - 1) * dt
    for i in range(3):
        peak = 0.0
        sq = 0.0
        tv = 0.0
        for k in range(m):
            a = abs(u[k, i])
            peak = max(peak, a)
            if k > 0:
                sq += 0.5 * dt * (u[k - 1, i] * u[k - 1, i] + u[k, i] * u[k, i])
                tv += abs(u[k, i] - u[k - 1, i])
        ts = _settling(dt, m, u, i, u[m - 1, i], SETTLING_BAND * max(peak, 1e-12))
        row[3 + i] = ts if ts <= t_end - HOLD else math.nan  # t_c
        row[16 + 4 * i] = peak
        if t_end > 0.0:
            row[17 + 4 * i] = math.sqrt(sq / t_end)
        else:
            row[17 + 4 * i] = math.sqrt(u[0, i] * u[0, i])
        row[18 + 4 * i] = sq
        row[19 + 4 * i] = tv


@kernel
def settled_limit(band: float, es: float) -> float:
    """:func:`~jibsway.analysis.metrics.settled_speed`: the largest speed of a settled axis
    of band ``band`` and final error ``es`` (axis units per s)."""
    return SETTLED_SPEED * min(band, max(es, SETTLED_FLOOR * band))


@kernel
def table2_metrics(
    dt: float,
    m: int,
    x: np.ndarray,
    u: np.ndarray,
    targets: np.ndarray,
    starts: np.ndarray,
    ref_end: float,
    row: np.ndarray,
) -> None:
    """Fill ``row`` (:data:`N_METRICS`) from the first ``m`` samples (``t_k = k dt``).

    Angles stay in radians here (see :data:`DEGREE_FIELDS` and :func:`to_row`).
    """
    t_end = (m - 1) * dt
    input_metrics(dt, m, u, row)
    for i in range(3):
        band = band_of(targets[i], starts[i])
        row[i] = _settling(dt, m, x, i, targets[i], band)  # t_r
        es = abs(x[m - 1, i] - targets[i])
        row[6 + i] = es
        d = 1.0 if targets[i] >= starts[i] else -1.0
        ov = 0.0
        for k in range(m):
            ov = max(ov, d * (x[k, i] - targets[i]))
        row[13 + i] = ov
        # settled (metrics.settled): the last HOLD seconds within the band of the final
        # value, and slower than SETTLED_SPEED of the band and of the final error per second
        limit = settled_limit(band, es)
        ok = t_end >= HOLD - 1e-12
        k = m - 1
        while ok and k >= 0 and k * dt >= t_end - HOLD - 1e-12:
            if abs(x[k, i] - x[m - 1, i]) > band or abs(x[k, 5 + i]) > limit:
                ok = False
            k -= 1
        row[SETTLED + i] = 1.0 if ok else 0.0
    for j in range(2):
        big = 0.0
        late = -math.inf
        for k in range(m):
            a = abs(x[k, 3 + j])
            big = max(big, a)
            if k * dt >= ref_end - 1e-12:
                late = max(late, a)
        row[9 + j] = big
        row[11 + j] = late if late > -math.inf else math.nan


def to_row(values: np.ndarray) -> dict[str, float]:
    """The kernel's row as :func:`~jibsway.analysis.metrics.table2_row` gives it."""
    v = np.array(values, dtype=np.float64)
    v[list(DEGREE_FIELDS)] = np.degrees(v[list(DEGREE_FIELDS)])
    return {k: float(x) for k, x in zip(METRIC_NAMES, v, strict=True)}
