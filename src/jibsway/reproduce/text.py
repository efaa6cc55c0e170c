"""How the reproduction writes numbers: times never reached, final errors not settled.

A time never reached within the run is NaN in the numbers (:func:`max_tr`, the metrics)
and "never" in the text (:func:`fmt_time`); a final error of an axis that has not settled
is marked "(not settled)" (:func:`fmt_es`).
"""

from __future__ import annotations

import math

from ..analysis.metrics import metric

E_S_KEYS = {"alpha": "e_s_alpha_deg", "x": "e_s_x_m", "l": "e_s_l_m"}


def unsettled(m: dict[str, float], axis: str) -> bool:
    """True when the run's ``axis`` has not settled (``metrics.settled``): its final error
    is then a snapshot, not a steady-state error."""
    return m.get(f"settled_{axis}", 1.0) == 0.0


def fmt_es(m: dict[str, float], axis: str, unit: str = "", digits: int = 3) -> str:
    """A final error for the report, marked "(not settled)" when the axis has not settled."""
    text = fmt(m[E_S_KEYS[axis]], unit, digits)
    return f"{text} (not settled)" if unsettled(m, axis) else text


def max_tr(m: dict[str, float]) -> float:
    """The largest reaching time (``reaching_time_s``); NaN when an axis never settles."""
    return metric(m, "reaching_time_s")


def max_tc(m: dict[str, float]) -> float:
    """The largest input settling time (``input_settling_time_s``); NaN: never."""
    return metric(m, "input_settling_time_s")


def never_or_above(x: float, limit: float) -> bool:
    """A time (NaN: never reached within the run) that is later than ``limit``."""
    return math.isnan(x) or x > limit


def saving(ours: float, theirs: float) -> float:
    """Percent saved on a time (NaN: never reached); NaN ("n/a") unless both reach, and
    +inf when only ours does."""
    if math.isnan(theirs) and not math.isnan(ours):
        return math.inf
    if math.isnan(ours) or theirs <= 0:
        return math.nan
    return 100.0 * (theirs - ours) / theirs


NEVER = "never (not within the run)"


def fmt_time(x: float, unit: str = "s", digits: int = 3) -> str:
    """A time for the report; NaN, a time never reached within the run, is "never"."""
    return NEVER if math.isnan(x) else fmt(x, unit, digits)


def fmt(x: float, unit: str = "", digits: int = 3) -> str:
    """A number for the report; infinities say what they mean."""
    if isinstance(x, float) and math.isinf(x):
        return "inf" if x > 0 else "-inf"
    if isinstance(x, float) and math.isnan(x):
        return "n/a"
    return f"{x:.{digits}g}{(' ' + unit) if unit else ''}"


def pcts(values: list[float]) -> str:
    def one(v: float) -> str:
        if math.isnan(v):
            return "n/a"
        if math.isinf(v):
            return "n/a (only RASMC reaches)"
        return fmt(v, "%", 4)

    return ", ".join(one(v) for v in values)
