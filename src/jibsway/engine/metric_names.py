"""The names and criteria of the Table 2 metrics, shared by their two forms.

:mod:`jibsway.analysis.metrics` defines the metrics with numpy (and re-exports these names);
:mod:`jibsway.engine.metrics_kernel` computes them in compiled code inside the batched
engine, below the analysis layer.  Both read the names and criteria from here.  No numba:
importing the numpy metrics does not load the compiler.
"""

from __future__ import annotations

# the keys of table2_row, in order: Table 2's columns first, then the extra metrics
METRIC_NAMES: tuple[str, ...] = (
    "t_r_alpha",
    "t_r_x",
    "t_r_l",
    "t_c_alpha",
    "t_c_x",
    "t_c_l",
    "e_s_alpha_deg",
    "e_s_x_m",
    "e_s_l_m",
    "theta1m_deg",
    "theta2m_deg",
    "theta1_residual_deg",
    "theta2_residual_deg",
    "overshoot_alpha_deg",
    "overshoot_x_m",
    "overshoot_l_m",
    *(f"{u}_{m}" for u in ("T", "Fx", "Fl") for m in ("peak", "rms", "effort", "chattering")),
    "settled_alpha",
    "settled_x",
    "settled_l",
)

SETTLING_BAND = 0.02  # 2 %: the usual settling criterion
HOLD = 1.0  # an input must stay settled this long [s] before the end to count as settled
SETTLED_SPEED = 0.1  # settled: at most a tenth of the band per second over the last HOLD,
# and a tenth of the final error per second (an error below SETTLED_FLOOR of the band counts
# as that much): the final error must be steady relative to itself, not only to the band
SETTLED_FLOOR = 0.01
