"""The paper's claims C1-C11 (Section 5), one function each: runs in, a verdict out.

Each ``cN_...(rep, controller)`` judges claim N on the runs of :func:`run_all` for
``controller`` (the published RASMC, or a variant of :data:`VARIANTS` in its place) and
returns a :class:`Claim`: the paper's numbers, the measured ones and a verdict
(``reproduced``, ``partly``, ``not reproduced``).  :data:`CLAIMS` lists them in order;
:func:`evaluate_claims` runs them all.  Nothing is typed in: every number is measured.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..analysis.metrics import metric
from ..engine import SimulationResult
from .probes import signal
from .runs import Reproduction, Run
from .text import (
    E_S_KEYS,
    fmt,
    fmt_es,
    fmt_time,
    max_tc,
    max_tr,
    never_or_above,
    pcts,
    saving,
    unsettled,
)

PAPER_GAINS = {
    "k11": 31.62,
    "k12": 24.89,
    "k13": -0.41,
    "k14": 0.92,
    "k21": 31.62,
    "k22": 16.83,
    "k23": 1.33,
    "k24": 2.00,
    "k31": 22.36,
    "k32": 6.76,
}

OTHERS = ("smc", "lqr", "asrc")

# Section 5.2: reductions by RASMC against (SMC, LQR, ASRC) in percent
PAPER_TR_SAVING = (15.64, 68.91, 15.22)

PAPER_TC_SAVING = (46.69, 62.15, 31.49)

PAPER_TH1_REDUCTION = (53.06, 67.14, 74.25)

PAPER_TH2_REDUCTION = (51.47, 69.72, 59.26)

PAPER_TR_MAX = {"rasmc": 5.07, "smc": 6.01, "lqr": 16.31, "asrc": 5.98}

ADAPTED = 0.05  # C8: an estimate has adapted when its range reaches 5 % of its initial guess


@dataclass(frozen=True)
class Claim:
    """One claim of the paper with what the runs measured."""

    key: str
    text: str
    paper: str
    measured: str
    verdict: str  # "reproduced" | "partly" | "not reproduced"
    why: str = ""


def _rows(rep: Reproduction, controller: str) -> dict[str, dict[str, float]]:
    """fig2's Table 2 rows by controller, with ``controller`` in the place of "rasmc"."""
    rows = {k: r.metrics for k, r in rep.fig2.items()}
    return {**rows, "rasmc": rows[controller]}


def _ordering(
    rows: dict[str, dict[str, float]], metric: Callable[[dict[str, float]], float]
) -> list[float]:
    ours = metric(rows["rasmc"])
    return [saving(ours, metric(rows[o])) for o in OTHERS]


def c1_reaching_time(rep: Reproduction, controller: str = "rasmc") -> Claim:
    """C1: RASMC has the smallest largest reaching time (Section 5.2).

    Three parts: RASMC reaches first; its time is within 20 % of 5.07 s; each rival's time
    is within 20 % of the paper's (which checks the savings).  A rival that never reaches
    within the run has no time to check, so the verdict is then at most "partly".
    """
    rows = _rows(rep, controller)
    tr = {k: max_tr(rows[k]) for k in ("rasmc", *OTHERS)}
    sav = _ordering(rows, max_tr)
    best = all(s > 0 for s in sav)  # NaN (neither reaches) is not a saving
    close = math.isfinite(tr["rasmc"]) and abs(tr["rasmc"] - 5.07) / 5.07 < 0.2
    never = [o.upper() for o in OTHERS if math.isnan(tr[o])]
    rivals = not never and all(abs(tr[o] - PAPER_TR_MAX[o]) / PAPER_TR_MAX[o] < 0.2 for o in OTHERS)
    if never:
        why = (
            f"Checkable: that RASMC reaches first ({'yes' if best else 'no'}) and its own time "
            f"({'within' if close else 'not within'} 20 % of 5.07 s).  Not checkable: the "
            f"times of {', '.join(never)} and the savings against them, because they never "
            f"reach within the {fmt(rep.duration, 's')} run, so the verdict is at most "
            "'partly'."
        )
        inside = [o for o in OTHERS if o.upper() in never and PAPER_TR_MAX[o] < rep.duration]
        if inside:
            why += "  The paper's " + ", ".join(
                f"{o.upper()} {PAPER_TR_MAX[o]:g} s" for o in inside
            )
            why += " would have fallen within the run: here those rivals are slower than printed."
    else:
        why = f"The rivals' times are {'' if rivals else 'not '}within 20 % of the paper's."
    return Claim(
        "C1",
        "RASMC reaches the target fastest (largest reaching time over the three axes)",
        "RASMC 5.07 s; SMC 6.01, LQR 16.31, ASRC 5.98 s; savings 15.64 %, 68.91 %, 15.22 %",
        f"RASMC {fmt_time(tr['rasmc'])}; SMC {fmt_time(tr['smc'])}, "
        f"LQR {fmt_time(tr['lqr'])}, ASRC {fmt_time(tr['asrc'])}; savings {pcts(sav)}",
        "reproduced"
        if best and close and rivals
        else ("partly" if best or close else "not reproduced"),
        why,
    )


def c2_computational_time(rep: Reproduction, controller: str = "rasmc") -> Claim:
    """C2: RASMC's "computational time" (read as input settling time) is the shortest."""
    rows = _rows(rep, controller)
    tc = {k: max_tc(rows[k]) for k in ("rasmc", *OTHERS)}
    sav = _ordering(rows, max_tc)
    good = all(s > 0 for s in sav)
    return Claim(
        "C2",
        "RASMC's 'computational time' (read as input settling time) is the shortest",
        "savings 46.69 %, 62.15 %, 31.49 % against SMC, LQR, ASRC",
        f"RASMC {fmt_time(tc['rasmc'])}; SMC {fmt_time(tc['smc'])}, "
        f"LQR {fmt_time(tc['lqr'])}, ASRC {fmt_time(tc['asrc'])}; savings {pcts(sav)}",
        "partly" if good else "not reproduced",
        "The paper never defines t_c; only the ordering can be checked under any reading, so "
        "the verdict is at best 'partly'."
        if good
        else "",
    )


def c3_steady_state_error(rep: Reproduction, controller: str = "rasmc") -> Claim:
    """C3: RASMC's steady-state error is at most 0.006 deg / 0.002 m, 10x below the others."""
    rows = _rows(rep, controller)
    r = rows["rasmc"]
    small = r["e_s_alpha_deg"] <= 0.006 and r["e_s_x_m"] <= 0.002 and r["e_s_l_m"] <= 0.002
    # a final error is a steady-state error only if the run has settled
    small = small and not any(unsettled(r, a) for a in E_S_KEYS)
    ratios = []
    for o in OTHERS:
        for key in ("e_s_alpha_deg", "e_s_x_m", "e_s_l_m"):
            ratios.append(rows[o][key] / max(r[key], 1e-15))
    order = min(ratios) >= 10
    return Claim(
        "C3",
        "RASMC's steady-state error is at most 0.006 deg / 0.002 m, 10x below the others",
        "<= 0.006 deg (jib), <= 0.002 m (trolley, rope)",
        f"{fmt_es(r, 'alpha', 'deg')}, {fmt_es(r, 'x', 'm')}, {fmt_es(r, 'l', 'm')}; "
        f"smallest ratio other/RASMC over the 9 pairs {fmt(min(ratios), '', 3)}",
        "reproduced" if small and order else ("partly" if small or order else "not reproduced"),
    )


def c4_largest_swing(rep: Reproduction, controller: str = "rasmc") -> Claim:
    """C4: RASMC has the smallest largest swing, by the paper's percentages."""
    rows = _rows(rep, controller)
    r = rows["rasmc"]
    red1 = [100.0 * (1 - r["theta1m_deg"] / rows[o]["theta1m_deg"]) for o in OTHERS]
    red2 = [100.0 * (1 - r["theta2m_deg"] / rows[o]["theta2m_deg"]) for o in OTHERS]
    allred = all(v > 0 for v in red1 + red2)
    return Claim(
        "C4",
        "RASMC has the smallest largest swing",
        "theta1m smaller by 53.06 %, 67.14 %, 74.25 %; theta2m by 51.47 %, 69.72 %, 59.26 %",
        f"theta1m {fmt(r['theta1m_deg'], 'deg')}, smaller by {pcts(red1)}; "
        f"theta2m {fmt(r['theta2m_deg'], 'deg')}, smaller by {pcts(red2)}",
        "reproduced"
        if allred
        and all(
            abs(a - b) < 20
            for a, b in zip(red1 + red2, PAPER_TH1_REDUCTION + PAPER_TH2_REDUCTION, strict=True)
        )
        else ("partly" if allred or any(v > 0 for v in red1 + red2) else "not reproduced"),
    )


def c5_lqr(rep: Reproduction, controller: str = "rasmc") -> Claim:
    """C5: LQR barely positions under friction and leaves the payload at the wrong height."""
    rows = _rows(rep, controller)
    q = rows["lqr"]
    t_d = rep.fig2["lqr"].scenario.system.reference.end_time
    # "barely positions under friction": the jib and trolley, not the rope (C5's other half)
    tr_ax = metric(q, "positioning_time_s")  # NaN: never
    slow = never_or_above(tr_ax, 2 * t_d)  # "after very long time": more than twice the move
    big = q["e_s_l_m"] > 0.1
    # "leaves the payload at the wrong height": a lasting error, so a settled one
    height = big and not unsettled(q, "l")
    why = ""
    if big and not height:
        why = (
            f"LQR's payload is {fmt(q['e_s_l_m'], 'm')} off its height at the end of the run "
            f"and {_trend(rep.fig2['lqr'], 2)}; the rope has not settled, so where the payload "
            "is left is beyond the run, and that part of the claim is not judged reproduced."
        )
    return Claim(
        "C5",
        "LQR barely positions under friction and leaves the payload at the wrong height",
        "LQR reaching time 16.31 s; the payload is left at an unexpected height",
        f"LQR reaching time of jib and trolley {fmt_time(tr_ax)}; rope error "
        f"{fmt_es(q, 'l', 'm')} "
        f"(alpha {fmt_es(q, 'alpha', 'deg')}, x {fmt_es(q, 'x', 'm')})",
        "reproduced" if slow and height else ("partly" if slow or height else "not reproduced"),
        why,
    )


def c6_smc(rep: Reproduction, controller: str = "rasmc") -> Claim:
    """C6: SMC overshoots, and its outputs settle only at about 15 s."""
    rows = _rows(rep, controller)
    s = rows["smc"]
    ref = rep.fig2["smc"].scenario.system.reference
    move = np.abs(ref.targets() - ref.starts())
    over = max(
        s["overshoot_alpha_deg"] / math.degrees(move[0]),
        s["overshoot_x_m"] / move[1],
        s["overshoot_l_m"] / move[2],
    )
    late = never_or_above(max_tc(s), 10.0)
    return Claim(
        "C6",
        "SMC overshoots, and its outputs settle only at about 15 s",
        "evident overshoot; outputs not near zero until about 15 s",
        f"largest overshoot {fmt(100 * over, '% of the move')}; inputs settle at "
        f"{fmt_time(max_tc(s))}",
        "reproduced"
        if over > 0.02 and late
        else ("partly" if over > 0.02 or late else "not reproduced"),
    )


def c7_asrc(rep: Reproduction, controller: str = "rasmc") -> Claim:
    """C7: ASRC leaves an error in l, starts with a large force, swings early and underdamped."""
    rows = _rows(rep, controller)
    r = rows["rasmc"]
    a = rows["asrc"]
    # a steady-state error in l: ASRC's rope must have settled (a shrinking snapshot is none)
    l_big = a["e_s_l_m"] > max(0.01, 10 * r["e_s_l_m"])
    l_err = l_big and not unsettled(a, "l")
    l_text = "yes" if l_err else "no"
    if l_big and not l_err:
        l_text = f"no: {_trend(rep.fig2['asrc'], 2)}"
    swing_a = _first_swing(rep.fig2["asrc"].result)
    swing_r = _first_swing(rep.fig2[controller].result)
    early = not math.isnan(swing_a) and (math.isnan(swing_r) or swing_a < swing_r)
    big = bool(
        np.all(_early_peak(rep.fig2["asrc"].result) > _early_peak(rep.fig2[controller].result))
    )
    under = a["theta1_residual_deg"] + a["theta2_residual_deg"] > (
        r["theta1_residual_deg"] + r["theta2_residual_deg"]
    )
    n = sum([l_err, early, big, under])
    return Claim(
        "C7",
        "ASRC leaves an error in l, starts with a large force, swings early and underdamped",
        "steady-state error in l; large initial force; underdamped swing that starts early",
        f"steady-state rope error: {fmt_es(a, 'l', 'm')} "
        f"({l_text}); "
        "larger force in the "
        f"first 0.5 s: {'yes' if big else 'no'}; "
        f"swing > 0.1 deg earlier: {'yes' if early else 'no'}; "
        f"more residual swing after t_d: {'yes' if under else 'no'}",
        "reproduced" if n == 4 else ("partly" if n >= 2 else "not reproduced"),
        _c7_cause(rep, a),
    )


def c8_estimates(rep: Reproduction, controller: str = "rasmc") -> Claim:
    """C8: the friction and mass estimates converge; lambda_i small when the error is large."""
    return _estimates_claim(rep.fig2[controller])


def c9_disturbances(rep: Reproduction, controller: str = "rasmc") -> Claim:
    """C9: under fig6's disturbances on all five DOF, positioning and swing barely change."""
    return _robust_claim(
        "C9",
        "Under intense asynchronous disturbances on all five DOF, "
        "positioning and swing are almost unaffected",
        rep.fig2[controller],
        rep.fig6[controller],
    )


def c10_model_uncertainty(rep: Reproduction, controller: str = "rasmc") -> Claim:
    """C10: with fig7's plant (the controller keeps Table 1), no marked difference."""
    return _robust_claim(
        "C10",
        "With m = 0.8 kg, Mt = 5.6 kg, J0 = 4.8 kg m^2 in the plant only, no marked difference",
        rep.fig2[controller],
        rep.fig7[controller],
    )


def c11_lqr_gains(rep: Reproduction, controller: str = "rasmc") -> Claim:
    """C11: the LQR gains follow from Q, R and the model linearized at the target."""
    diffs = {k: round(rep.lqr_gains[k], 2) - v for k, v in PAPER_GAINS.items()}
    ok = all(abs(d) < 1e-9 for d in diffs.values())
    return Claim(
        "C11",
        "The LQR gains follow from Q, R and the model linearized at the target",
        ", ".join(f"{k} = {v:.2f}" for k, v in PAPER_GAINS.items()),
        ", ".join(f"{k} = {rep.lqr_gains[k]:.2f}" for k in PAPER_GAINS),
        "reproduced" if ok else "not reproduced",
    )


CLAIMS: tuple[Callable[[Reproduction, str], Claim], ...] = (
    c1_reaching_time,
    c2_computational_time,
    c3_steady_state_error,
    c4_largest_swing,
    c5_lqr,
    c6_smc,
    c7_asrc,
    c8_estimates,
    c9_disturbances,
    c10_model_uncertainty,
    c11_lqr_gains,
)
"""The claim functions, C1 to C11."""


def evaluate_claims(rep: Reproduction, controller: str = "rasmc") -> list[Claim]:
    """Verdicts on C1-C11 for ``controller`` (the published RASMC, or a variant)."""
    return [claim(rep, controller) for claim in CLAIMS]


def _c7_cause(rep: Reproduction, asrc: dict[str, float]) -> str:
    run = rep.extra.get("asrc without hoist friction")
    if run is None:
        return ""
    plant_m = run.scenario.system.plant.m
    nominal_m = run.scenario.controller.nominal.m
    off = run.metrics["e_s_l_m"]
    l_err = asrc["e_s_l_m"]
    same = "equals" if plant_m == nominal_m else "differs from"
    text = (
        f"In fig2 ASRC's nominal mass ({nominal_m:g} kg) {same} the plant's ({plant_m:g} "
        f"kg).  With the hoist friction off its rope error is {fmt_es(run.metrics, 'l', 'm')} "
        f"(with it: {fmt_es(asrc, 'l', 'm')})"
    )
    if plant_m == nominal_m and off < 0.1 * l_err:
        text += (
            ", so here the error comes from the hoist friction's slow creep, not from an "
            "unknown payload mass as the paper says"
        )
    return text + "."


def _trend(run: Run, axis: int) -> str:
    """How the error of actuated ``axis`` (0 alpha, 1 x, 2 l) moves at the end of ``run``."""
    r = run.result
    e = r.x[-1, axis] - run.scenario.system.reference.targets()[axis]
    v = r.x[-1, 5 + axis]
    unit = "m/s"
    speed = abs(v)
    if axis == 0:
        unit, speed = "deg/s", math.degrees(speed)
    way = "moving away from its target" if e * v > 0 else "closing on its target"
    return f"{way} at {fmt(speed, unit)}"


def _first_swing(result: SimulationResult, threshold_deg: float = 0.1) -> float:
    sw = np.degrees(np.maximum(np.abs(result.x[:, 3]), np.abs(result.x[:, 4])))
    idx = np.flatnonzero(sw > threshold_deg)
    return float(result.t[idx[0]]) if idx.size else math.nan  # NaN: it never swings


def _early_peak(result: SimulationResult, window: float = 0.5) -> np.ndarray:
    """Largest |T| [N m] and |Fx| [N] in the first ``window`` seconds."""
    mask = result.t <= window
    return np.max(np.abs(result.u[mask, :2]), axis=0)


def _series(run: Run, name: str) -> np.ndarray:
    return signal(run.result, name)


def _estimates_claim(run: Run) -> Claim:
    t = run.result.t
    last = t >= t[-1] - 3.0
    m_hat = _series(run, "m_hat")
    m_true = run.scenario.system.plant.m
    m_ok = abs(m_hat[-1] - m_true) / m_true < 0.05
    drift = []
    moved = []
    for name in ("f11_hat", "f21_hat", "f31_hat", "f12_hat", "f22_hat", "f32_hat"):
        f = _series(run, name)
        drift.append(float(np.ptp(f[last]) / max(np.ptp(f), 1e-12)))
        # an estimate that never leaves its initial guess has not converged to anything
        moved.append(bool(np.ptp(f) >= ADAPTED * max(abs(float(f[0])), 1e-12)))
    f_ok = max(drift) < 0.05 and all(moved)
    corr = []
    for i in range(3):
        e = np.abs(run.result.x[:, i] - run.scenario.system.reference.evaluate(t)[:, i])
        lam = _series(run, f"lambda_{i + 1}")
        corr.append(
            float(np.corrcoef(e, lam)[0, 1]) if np.std(lam) > 0 and np.std(e) > 0 else math.nan
        )
    lam_ok = all(c < 0 for c in corr if math.isfinite(c))
    n = sum([m_ok, f_ok, lam_ok])
    return Claim(
        "C8",
        "The friction and mass estimates converge; lambda_i is small when the error is "
        "large and large when it is small",
        "friction (Fig. 3) and mass (Fig. 4) estimates converge; lambda_i as in Fig. 5",
        f"m_hat {fmt(float(m_hat[0]), 'kg')} -> {fmt(float(m_hat[-1]), 'kg')} "
        f"(true {m_true:g} kg); "
        f"friction estimates that move by at least {fmt(100 * ADAPTED, '%')} of their "
        f"initial guess: {sum(moved)} of {len(moved)}; their movement over the last 3 s, as a "
        f"share of their whole range: up to {fmt(100 * max(drift), '%')}; correlation of "
        f"|e_i| with lambda_i: {', '.join(fmt(c, '', 2) for c in corr)}",
        "reproduced" if n == 3 else ("partly" if n >= 1 else "not reproduced"),
        (
            "Friction estimates that stay at their initial guesses show no convergence, "
            "whether or not they stop moving.  "
            if not all(moved)
            else ""
        )
        + "The final friction estimates need not equal the plant's coefficients: only their "
        "combination along the trajectory is identifiable."
        if not f_ok
        else "",
    )


def _robust_claim(key: str, text: str, nominal: Run, other: Run) -> Claim:
    a, b = nominal.metrics, other.metrics
    es = [(b[k], a[k]) for k in ("e_s_alpha_deg", "e_s_x_m", "e_s_l_m")]
    th = [(b[k], a[k]) for k in ("theta1m_deg", "theta2m_deg")]
    tra, trb = max_tr(a), max_tr(b)
    es_ok = all(
        x <= max(2 * y, y + {0: 0.01, 1: 0.002, 2: 0.002}[i]) for i, (x, y) in enumerate(es)
    )
    th_ok = all(x <= 1.5 * y + 0.1 for x, y in th)
    # positioning can only be "unaffected" if it happens at all
    tr_ok = math.isfinite(trb) and math.isfinite(tra) and trb <= 1.2 * tra + 0.2
    n = sum([es_ok, th_ok, tr_ok])
    return Claim(
        key,
        text,
        "no marked difference from the undisturbed / nominal run",
        f"final errors {', '.join(fmt_es(b, ax) for ax in E_S_KEYS)} "
        f"(vs {', '.join(fmt_es(a, ax) for ax in E_S_KEYS)}); "
        f"largest swing {', '.join(fmt(x, 'deg') for x, _ in th)} (vs "
        f"{', '.join(fmt(y, 'deg') for _, y in th)}); "
        f"reaching time {fmt_time(trb)} (vs {fmt_time(tra)})",
        "reproduced" if n == 3 else ("partly" if n >= 1 else "not reproduced"),
    )
