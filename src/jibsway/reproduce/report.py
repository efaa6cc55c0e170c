"""Table 2 and REPORT.md of a reproduction.  Every number is read from the runs."""

from __future__ import annotations

import math

import numpy as np

from .. import __version__
from ..analysis.metrics import (
    HOLD,
    METRIC_NAMES,
    SETTLED_FLOOR,
    SETTLED_SPEED,
    SETTLING_BAND,
    TIME_NAMES,
)
from ..controllers.rasmc import RASMC
from ..identify.calibration import COMMAND
from ..model.affine import affine_form
from ..model.params import PlantParams
from .claims import ADAPTED, Claim, evaluate_claims
from .probes import at_time, closed_loop_poles, lyapunov, prefix_metrics, signal, slew_swing
from .runs import ABLATIONS, CALIBRATION_PLANTS, VARIANTS, Reproduction, Run
from .text import E_S_KEYS, fmt, fmt_es, fmt_time, max_tr, unsettled

NOT_SETTLED = " (not settled)"
SETTLED_RULE = (
    f"an axis has settled when, over the last {HOLD:g} s of the run, it stays within its "
    f"{100 * SETTLING_BAND:g} % band (the band of t_r) of its final value and its speed stays "
    f"below {SETTLED_SPEED:g} of that band per second and below {SETTLED_SPEED:g} of its final "
    f"error per second (an error under {100 * SETTLED_FLOOR:g} % of the band counting as "
    f"{100 * SETTLED_FLOOR:g} % of it), so that the error would take at least "
    f"{1 / SETTLED_SPEED:g} s to change by its own size; only then is its final error a "
    "steady-state error, which may still lie outside the target's band (a stall)"
)

TABLE2_COLUMNS = METRIC_NAMES[: METRIC_NAMES.index("theta2m_deg") + 1]  # the paper's own


def table2_columns(rep: Reproduction) -> list[str]:
    """Table 2's columns first, then every extra metric."""
    extra = [k for k in next(iter(rep.fig2.values())).metrics if k not in TABLE2_COLUMNS]
    return ["controller", *TABLE2_COLUMNS, *extra]


def table2_csv(rep: Reproduction) -> str:
    """``table2.csv``: one row per controller; NaN means the axis never settled in the run."""
    cols = table2_columns(rep)
    lines = [",".join(cols)]
    for name, run in rep.fig2.items():
        lines.append(",".join([name] + [repr(float(run.metrics[c])) for c in cols[1:]]))
    return "\n".join(lines) + "\n"


def _md_table(header: list[str], rows: list[list[str]]) -> str:
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(out) + "\n"


NEVER_CELL = "never"  # a time (t_r, t_c) not reached within the run: NaN in the numbers


def _cell(x: float, time: bool = False) -> str:
    if math.isnan(x):
        return NEVER_CELL if time else "n/a"
    return f"{x:.4g}"


_AXIS_OF = {key: axis for axis, key in E_S_KEYS.items()}


def _mcell(m: dict[str, float], key: str) -> str:
    """A metric cell; a final error of an axis that has not settled is marked."""
    text = _cell(m[key], time=key in TIME_NAMES)
    return text + NOT_SETTLED if key in _AXIS_OF and unsettled(m, _AXIS_OF[key]) else text


def table2_md(rep: Reproduction) -> str:
    """``table2.md``: Table 2's columns ("never": the axis never settled in the run;
    "(not settled)": a final error that is not a steady-state error)."""
    header = ["controller", *TABLE2_COLUMNS]
    rows = [
        [name, *(_mcell(run.metrics, c) for c in TABLE2_COLUMNS)] for name, run in rep.fig2.items()
    ]
    return (
        "# Table 2, reproduced\n\n"
        "t_r: 2 % settling time of each axis; t_c: 2 % settling time of each input (our reading "
        "of the undefined 'computational time'); e_s: final error; theta_m: largest swing.  "
        f"An e_s marked '(not settled)' is a snapshot at the end of the run: {SETTLED_RULE} "
        "(columns settled_alpha, settled_x, settled_l of table2.csv).\n\n" + _md_table(header, rows)
    )


def _verdict_table(claims: list[Claim], variants: dict[str, list[Claim]]) -> str:
    header = ["claim", "verdict (as published)", *(f"verdict ({v})" for v in variants)]
    rows = []
    for i, c in enumerate(claims):
        rows.append([f"{c.key}: {c.text}", c.verdict, *(v[i].verdict for v in variants.values())])
    return _md_table(header, rows)


def _ablation_table(rep: Reproduction) -> str:
    changes = {name: change for name, (_, change) in ABLATIONS.items()}
    return _runs_table(rep.ablations, changes, "RASMC on fig2")


def _runs_table(runs: dict[str, Run], changes: dict[str, str], title: str) -> str:
    header = [
        title,
        "change",
        "max t_r [s]",
        "e_s alpha [deg]",
        "e_s x [m]",
        "e_s l [m]",
        "theta1m [deg]",
        "theta2m [deg]",
    ]
    rows = []
    for name, run in runs.items():
        m = run.metrics
        rows.append(
            [
                name,
                changes.get(name, ""),
                fmt_time(max_tr(m), ""),
                _mcell(m, "e_s_alpha_deg"),
                _mcell(m, "e_s_x_m"),
                _mcell(m, "e_s_l_m"),
                _cell(m["theta1m_deg"]),
                _cell(m["theta2m_deg"]),
            ]
        )
    return _md_table(header, rows)


def _appendix_b_check() -> str:
    """Gamma of (12) from our model against Appendix B's printed a_1, at one state."""
    q = np.array([0.3, 0.6, 0.9, 0.2, -0.15])
    qd = np.array([0.4, 0.3, -0.2, 0.5, 0.6])
    p = PlantParams()
    gamma, _ = affine_form(q, qd, p)
    a1 = -2 * p.Mt * qd[0] * qd[1] * q[1] / (p.Mt * q[1] ** 2 + p.J0)
    return (
        f"At q = {q.tolist()}, qd = {qd.tolist()} (Table 1), Gamma_1 of (11)-(12) is "
        f"{gamma[0]:.6f}, while Appendix B's a_1 = -2 Mt alpha_dot x_dot x / (Mt x^2 + J0) gives "
        f"{a1:.6f}.  Appendix B's expression is what -M^-1 (C qd + G) gives with the *full* G "
        "(the payload falling freely does not load the trolley), not (11)'s split.  The "
        "controllers use the split of (11), which is (8) rearranged."
    )


def _c9_text(rep: Reproduction) -> str:
    ab = {k: r.metrics for k, r in rep.fig6_ablations.items()}
    if not ab:
        return ""
    full = ab["all disturbances"]
    parts = {k: v for k, v in ab.items() if k.startswith("without part")}
    worst = min(parts, key=lambda k: parts[k]["e_s_alpha_deg"])
    part = rep.fig6_ablations[worst].change.removeprefix("the ").removesuffix(" off")
    undisturbed = rep.fig2["rasmc"].metrics
    text = (
        f"Under all of fig6's disturbances RASMC ends {fmt_es(full, 'alpha', 'deg')} off in "
        f"slew (undisturbed: {fmt_es(undisturbed, 'alpha', 'deg')}).  Removing one part at a "
        f"time, the largest change comes from removing the {part}: "
        f"{fmt_es(parts[worst], 'alpha', 'deg')}.  With (31) off the error is "
        f"{fmt_es(ab['no disturbance estimate'], 'alpha', 'deg')}."
    )
    if "theta" in part:
        text += (
            "  A lasting load on a swing DOF has no input to balance it: at rest the payload "
            "must hang off vertical under it, and a law that drives theta to zero, as S_theta "
            "and D_hat do, can do so only by accelerating the jib or the trolley, for as long "
            "as the load lasts.  Some tilt has to be accepted, and nothing in (15)-(32) accepts it."
        )
    return text


def _events_text(rep: Reproduction) -> str:
    groups = {"fig2": rep.fig2, "fig6": rep.fig6, "fig7": rep.fig7}
    lines = []
    for group, runs in groups.items():
        for name, run in runs.items():
            for e in run.result.events:
                lines.append(
                    f"- {group} {name}: {e.name} ({e.action}) first at "
                    f"{fmt(e.time, 's')}, value {fmt(e.value)}, for {e.steps} steps"
                )
    return "\n".join(lines) if lines else "No run crossed a limit."


def _f1_ratio(rep: Reproduction) -> str:
    low = next(iter(rep.low_friction.values())).scenario.system.friction.x.f1
    default = rep.fig2["rasmc"].scenario.system.friction.x.f1
    return f"{low / default:.3g}x"


def _method(rep: Reproduction) -> str:
    o = rep.fig2["rasmc"].scenario.options
    return f"{o.method.upper()} at dt = {o.dt:g} s in {o.mode} mode"


def _vec(values: list[float]) -> str:
    return "[" + ", ".join(fmt(v, "", 3) for v in values) + "]"


def _d_hat(values: dict[str, float]) -> list[float]:
    return [values[f"d{i}_hat"] for i in range(1, 6)]


def _mechanism_text(rep: Reproduction) -> str:
    """Why the published law does not position, in the words the runs support."""
    run = rep.fig2["rasmc"]
    ctrl = run.scenario.controller
    assert isinstance(ctrl, RASMC)
    phid = ctrl.phid
    r = run.result
    swing = np.maximum(np.abs(signal(r, "d4_hat")), np.abs(signal(r, "d5_hat")))
    k = int(np.argmax(swing))
    which = "d4_hat" if abs(signal(r, "d4_hat")[k]) >= abs(signal(r, "d5_hat")[k]) else "d5_hat"
    end = at_time(run, rep.duration)
    text = (
        f"The mechanism: (46) sets phi_d4 = phi_d5 = {phid[3]:g}, so the swing disturbance "
        f"estimates adapt {phid[0] / phid[3]:,.0f} times faster than those of the actuated axes "
        f"(phi_d = {phid[0]:g}).  The swing DOF have no input of their own, so the law can act "
        "on them only through the pseudo-inverse of Phi, (Phi^T Phi)^-1 Phi^T, which spends slew "
        "torque and trolley force on them.  Phi has three columns and S five entries; "
        "Phi (Phi^T Phi)^-1 Phi^T is a rank-3 projection, not the identity that the step from "
        "(35) to (37) in the proof of Theorem 1 takes it to be, so the input cannot impose the "
        "reaching law (16) on all five components of S at once.  During the move the swing "
        "components of S feed the fast estimates: "
        f"|{which}| reaches {fmt(float(swing[k]), 'N m')} at {fmt(float(r.t[k]), 's')}, although "
        f"the run has no disturbance at all.  At {fmt(end['t'], 's')} the estimates are d_hat = "
        f"{_vec(_d_hat(end))} and the jib still turns at {fmt(end['alpha_dot_deg_s'], 'deg/s')}."
    )
    long = rep.long.get("rasmc")
    if long is None:
        return text
    t_long = float(long.result.t[-1])
    last = at_time(long, t_long)
    t0, peak, tp = slew_swing(long, run.scenario.system.reference.end_time)
    if abs(last["e_alpha_deg"]) < 0.1 * abs(end["e_alpha_deg"]):
        text += (
            "  This is not a compromise that the law settles into, and S is not kept away from "
            f"zero: the {fmt(t_long, 's')} run (see 'What a 15 s snapshot hides') shows the "
            f"estimates unwinding, to d_hat = {_vec(_d_hat(last))} at {fmt(t_long, 's')}, and the "
            "jib following them through a slow swing about its target"
        )
        if math.isfinite(t0):
            text += (
                f": the slew error changes sign at {fmt(t0, 's')}, reaches "
                f"{fmt(peak, 'deg')} on the other side at {fmt(tp, 's')}"
            )
        text += (
            f", and is {fmt(last['e_alpha_deg'], 'deg')} at {fmt(t_long, 's')}"
            + (
                NOT_SETTLED.replace(")", ", still turning)")
                if unsettled(long.metrics, "alpha")
                else ""
            )
            + ", with |S| "
            f"down from {fmt(end['S_norm'])} at {fmt(end['t'], 's')} to {fmt(last['S_norm'])}.  "
            "The published law is slow, not stalled: its 15 s errors are snapshots of a "
            "transient that the fast swing estimates drive."
        )
    else:
        text += (
            f"  The {fmt(t_long, 's')} run ends {fmt(last['e_alpha_deg'], 'deg')} off in slew "
            f"with d_hat = {_vec(_d_hat(last))}: the estimates and the jib settle into a "
            "compromise that keeps S away from zero."
        )
    return text


def _snapshot_times(short: float, long: float) -> list[float]:
    times = [short, short * 4 / 3, short * 5 / 3, 2 * short, long]
    return sorted({round(x, 6) for x in times if x <= long + 1e-9})


def _axis_story(long: Run, short: float, axis: str, index: int) -> str:
    """At ``short``: settled (at the target, or stalled off it), or moving; and later?"""
    early = prefix_metrics(long, short)
    late = long.metrics
    t_long = float(long.result.t[-1])
    first = at_time(long, short)
    key = {"alpha": "e_alpha_deg", "x": "e_x_m", "l": "e_l_m"}[axis]
    unit = "deg" if axis == "alpha" else "m"
    if not unsettled(early, axis):
        if math.isfinite(early[f"t_r_{axis}"]):
            return f"{axis} has settled at its target by {fmt(short, 's')}"
        return (
            f"{axis} has stalled {fmt(abs(first[key]), unit)} off its target by "
            f"{fmt(short, 's')}: a steady-state error"
        )
    text = f"{axis} has not settled at {fmt(short, 's')}"
    speed = {"alpha": "alpha_dot_deg_s", "x": "x_dot_m_s"}.get(axis)
    if speed is not None:
        text += f" (moving at {fmt(abs(first[speed]), unit + '/s')})"
    if not unsettled(late, axis) and math.isfinite(late[f"t_r_{axis}"]):
        return (
            f"{text}; it enters its target's band for good at {fmt(late[f't_r_{axis}'], 's')} "
            f"and has settled by {fmt(t_long, 's')}: a slow transient, not a stall"
        )
    last = at_time(long, t_long)
    if not unsettled(late, axis):
        return f"{text}; it stalls {fmt(abs(last[key]), unit)} off its target by {fmt(t_long, 's')}"
    return (
        f"{text}; still moving at {fmt(t_long, 's')}, its error {fmt(abs(first[key]), unit)} "
        f"at {fmt(short, 's')} and {fmt(abs(last[key]), unit)} at {fmt(t_long, 's')}"
    )


def _snapshot_text(rep: Reproduction) -> str:
    if not rep.long:
        return ""
    t_long = float(next(iter(rep.long.values())).result.t[-1])
    header = [
        "run",
        "t [s]",
        "e alpha [deg]",
        "e x [m]",
        "e l [m]",
        "alpha_dot [deg/s]",
        "x_dot [m/s]",
        "|S|",
        "d4_hat [N m]",
        "d5_hat [N m]",
    ]
    rows = []
    for name, run in rep.long.items():
        for t in _snapshot_times(rep.duration, t_long):
            a = at_time(run, t)
            rows.append(
                [
                    name,
                    fmt(a["t"], "", 4),
                    fmt(a["e_alpha_deg"]),
                    fmt(a["e_x_m"]),
                    fmt(a["e_l_m"]),
                    fmt(a["alpha_dot_deg_s"]),
                    fmt(a["x_dot_m_s"]),
                    fmt(a["S_norm"]),
                    fmt(a["d4_hat"]),
                    fmt(a["d5_hat"]),
                ]
            )
    lines = [
        "## What a 15 s snapshot hides",
        "",
        f"Every e_s above is the error at the end of a {fmt(rep.duration, 's')} run.  It is a "
        f"steady-state error only if the run has settled: {SETTLED_RULE}.  An e_s marked "
        f"'(not settled)' is not one.  To tell a slow transient from a stall, fig2 is run again "
        f"for {fmt(t_long, 's')}:",
        "",
        _md_table(header, rows),
    ]
    for name, run in rep.long.items():
        short = rep.fig2.get(name)
        n = int(np.searchsorted(run.result.t, rep.duration + 1e-9))
        same = short is not None and np.array_equal(run.result.x[:n], short.result.x)
        stories = [
            _axis_story(run, rep.duration, ax, i) for i, ax in enumerate(("alpha", "x", "l"))
        ]
        m = run.metrics
        lines.append(
            f"- {name}: {'; '.join(stories)}.  At {fmt(t_long, 's')} it is "
            f"{fmt_es_all(m)} off (largest reaching time over the long run: "
            f"{fmt_time(max_tr(m))}).  Its first {fmt(rep.duration, 's')} are the "
            f"{fmt(rep.duration, 's')} run bit for bit: {'yes' if same else 'no'}."
        )
    return "\n".join(lines) + "\n"


def fmt_es_all(m: dict[str, float]) -> str:
    """The three final errors with units, each marked when not settled."""
    parts = [
        _cell(m["e_s_alpha_deg"]) + " deg",
        _cell(m["e_s_x_m"]) + " m",
        _cell(m["e_s_l_m"]) + " m",
    ]
    return ", ".join(
        p + (NOT_SETTLED if unsettled(m, ax) else "") for p, ax in zip(parts, E_S_KEYS, strict=True)
    )


def _ratio(a: float, b: float) -> str:
    return fmt(a / b, "x") if b > 0 and math.isfinite(a) else "n/a"


def _consistent_text(rep: Reproduction) -> str:
    name = "rasmc-consistent"
    if name not in rep.fig2:
        return ""
    header = [
        "run",
        "max t_r [s]",
        "t_r alpha, x, l [s]",
        "e_s alpha [deg]",
        "e_s x [m]",
        "e_s l [m]",
        "theta1m, theta2m [deg]",
        "effort T, Fx, Fl",
        "peak T, Fx, Fl",
    ]
    rows = [["paper (RASMC, Section 5)", "5.07", "n/a", "<= 0.006", "<= 0.002", "<= 0.002"]]
    rows[0] += ["n/a", "n/a", "n/a"]
    runs = [(f"fig2 {k}", rep.fig2[k]) for k in ("rasmc", "rasmc-tuned", name) if k in rep.fig2]
    runs += [
        (f"{g} {name}", getattr(rep, g)[name]) for g in ("fig6", "fig7") if name in getattr(rep, g)
    ]
    for label, run in runs:
        m = run.metrics
        rows.append(
            [
                label,
                fmt_time(max_tr(m), ""),
                ", ".join(_cell(m[f"t_r_{a}"], time=True) for a in ("alpha", "x", "l")),
                _mcell(m, "e_s_alpha_deg"),
                _mcell(m, "e_s_x_m"),
                _mcell(m, "e_s_l_m"),
                f"{_cell(m['theta1m_deg'])}, {_cell(m['theta2m_deg'])}",
                ", ".join(_cell(m[f"{u}_effort"]) for u in ("T", "Fx", "Fl")),
                ", ".join(_cell(m[f"{u}_peak"]) for u in ("T", "Fx", "Fl")),
            ]
        )
    c = rep.fig2[name].metrics
    tr = max_tr(c)
    met = (
        tr <= 6.0 and c["e_s_alpha_deg"] <= 0.02 and c["e_s_x_m"] <= 0.002 and c["e_s_l_m"] <= 0.002
    )
    lines = [
        "## RASMC re-derived: the consistent variant",
        "",
        f"`{name}`: {VARIANTS[name][2]}.  The derivation, and the step where it departs from "
        "the paper, is `docs/rasmc-consistent.md`.  On the paper's runs (effort: the integral "
        "of u^2 dt, in N^2 m^2 s, N^2 s, N^2 s; peaks in N m, N, N):",
        "",
        _md_table(header, rows),
        f"The targets on fig2 (every axis in its 2 % band by 6 s, final errors within "
        f"0.02 deg and 0.002 m): **{'met' if met else 'missed'}**, with a largest reaching time "
        f"of {fmt(tr, 's')} and final errors of {fmt_es_all(c)}.  Against the paper's "
        f"RASMC: the reaching time is {fmt(100 * (tr / 5.07 - 1), '%')} above 5.07 s, and the "
        f"slew error is {_ratio(c['e_s_alpha_deg'], 0.006)} the paper's 0.006 deg (trolley "
        f"and rope: {_ratio(c['e_s_x_m'], 0.002)} and {_ratio(c['e_s_l_m'], 0.002)} of 0.002 m).",
    ]
    if "rasmc-tuned" in rep.fig2:
        t = rep.fig2["rasmc-tuned"].metrics
        pub = rep.fig2["rasmc"].metrics
        lines[-1] += (
            f"  What it costs, against `rasmc-tuned`: largest swing "
            f"{_ratio(c['theta1m_deg'], t['theta1m_deg'])} (theta1) and "
            f"{_ratio(c['theta2m_deg'], t['theta2m_deg'])} (theta2); effort "
            f"{_ratio(c['T_effort'], t['T_effort'])} (T), {_ratio(c['Fx_effort'], t['Fx_effort'])} "
            f"(Fx), {_ratio(c['Fl_effort'], t['Fl_effort'])} (Fl).  Against the published law, "
            f"which does not position: swing {_ratio(c['theta1m_deg'], pub['theta1m_deg'])} "
            f"and {_ratio(c['theta2m_deg'], pub['theta2m_deg'])}; effort "
            f"{_ratio(c['T_effort'], pub['T_effort'])}, "
            f"{_ratio(c['Fx_effort'], pub['Fx_effort'])}, "
            f"{_ratio(c['Fl_effort'], pub['Fl_effort'])}."
        )
    run = rep.fig2[name]
    fr = run.scenario.system.friction
    f1 = [signal(run.result, f"f{i}1_hat") for i in (1, 2, 3)]
    moved = max(abs(float(f[-1] - f[0])) / max(abs(float(f[0])), 1e-12) for f in f1)
    lines += [
        "",
        f"Its friction estimates {'hardly move' if moved < ADAPTED else 'move'} "
        f"(at most {fmt(100 * moved, '%')}): f_i1_hat go from "
        f"{_vec([float(f[0]) for f in f1])} to {_vec([float(f[-1]) for f in f1])} (the plant: "
        f"{_vec([fr.alpha.f1, fr.x.f1, fr.l.f1])}), because (C2) and (C3) are driven by sigma, "
        "which the reaching law holds near zero; the friction it does not compensate acts on "
        "sigma as a bounded disturbance, and (9) has no force at standstill.  The mass estimate "
        f"(C5) goes from {fmt(float(signal(run.result, 'm_hat')[0]), 'kg')} to "
        f"{fmt(float(signal(run.result, 'm_hat')[-1]), 'kg')} (the plant: "
        f"{fmt(run.scenario.system.plant.m, 'kg')}).  "
        + (
            "Friction estimates that stay at their initial guesses have not converged to "
            "anything, so C8's rule does not count them as converging; reaching the true values "
            "is more than V-dot <= 0 promises anyway (docs/rasmc-consistent.md, section 4)."
            if moved < ADAPTED
            else "C8's 'converge' holds for them in the sense of its rule (they move, then "
            "stop moving), not in the sense of reaching the true values, which V-dot <= 0 does "
            "not promise (docs/rasmc-consistent.md, section 4)."
        ),
        "",
        _zero_dynamics_text(rep),
    ]
    return "\n".join(lines) + "\n"


def _poles(ev: np.ndarray) -> str:
    out = []
    for v in ev:
        if abs(v.imag) < 1e-9:
            out.append(fmt(float(v.real), "", 3))
        elif v.imag > 0:
            out.append(f"{fmt(float(v.real), '', 3)} +- {fmt(float(v.imag), '', 3)}j")
    return ", ".join(out)


def _zero_dynamics_text(rep: Reproduction) -> str:
    """What V-dot <= 0 leaves open: the motion with sigma = 0, linearized at the target."""
    run = rep.fig2["rasmc-consistent"]
    ctrl = run.scenario.controller
    assert isinstance(ctrl, RASMC)
    target = run.scenario.system.reference.targets()
    plant = run.scenario.system.plant
    lam_end = np.array([signal(run.result, f"lambda_{i}")[-1] for i in range(1, 6)])
    ev0 = closed_loop_poles(ctrl, plant, target, np.array(ctrl.lambda0))
    ev1 = closed_loop_poles(ctrl, plant, target, lam_end)
    reach = [v for v in ev1 if v.real < -50]
    slow = [v for v in ev1 if v.real >= -50]
    published = RASMC(nominal=ctrl.nominal, law="full")
    same = np.allclose(closed_loop_poles(published, plant, target, lam_end), ev1, rtol=1e-6)
    slowest = max(v.real for v in slow)
    return (
        "V-dot <= 0 makes sigma -> 0 (given bounded trajectories), which leaves S in the "
        "two-dimensional null space of Phi^T; the motion there, the zero dynamics, is not "
        "governed by V.  Linearized at the target with the estimates converged (true friction, "
        "D = 0, m_hat = m) and Lambda_hat as at the end of this fig2 run "
        f"({_vec(list(lam_end))}), the closed loop has the reaching law's "
        f"{_poles(np.array(reach))} 1/s and the zero dynamics' {_poles(np.array(slow))} 1/s "
        f"(with Lambda_hat(0): {_poles(ev0[ev0.real >= -50])}).  "
        + (
            "All lie in the left half-plane, so near the target e -> 0; the slowest, "
            f"{fmt(slowest, '1/s')} (a time constant of {fmt(-1 / slowest, 's')}), sets the "
            "final creep of the long run below."
            if slowest < 0
            else f"One lies at {fmt(slowest, '1/s')}: at the target the zero dynamics are not "
            "asymptotically stable, and e need not go to zero."
        )
        + "  This is a property of the surface slopes k of (46), "
        "checked here numerically, not something the Lyapunov argument gives.  The published "
        "un-reduced law (24) has "
        + ("the same linearization at this point" if same else "a different linearization")
        + ": the two differ in their adaptation laws, above all in (31), whose D_hat the "
        "published law drives with all five components of S and the consistent one with sigma."
    )


def _lyapunov_text(rep: Reproduction) -> str:
    """Does V (34) decrease along the runs, as (37) says?"""
    pub = lyapunov(rep.fig2["rasmc"])
    if pub is None:
        return ""
    t = rep.fig2["rasmc"].result.t
    k = int(np.argmax(pub))
    grows = float(np.mean(np.diff(pub) > 0))
    text = (
        "(37) says that V of (34) never increases.  Computed along the runs from their logged "
        "S (or sigma) and estimates, with the plant's true friction coefficients and mass and "
        f"D = 0: along the published RASMC's fig2 run V rises from {fmt(float(pub[0]))} to "
        f"{fmt(float(pub[k]))} at {fmt(float(t[k]), 's')}, and it increases on "
        f"{fmt(100 * grows, '%')} of the steps."
    )
    full = rep.ablations.get("full law (24)")
    vf = lyapunov(full) if full is not None else None
    if vf is not None:
        text += (
            f"  With the un-reduced law (24), where the only step left between (35) and (37) "
            f"is P = I, it rises to {fmt(float(np.max(vf)))}.  tests/test_rasmc_consistent.py "
            "shows, at states of that run, that the difference from (37) is exactly the term "
            "S^T (I - P) w that the step drops."
        )
    con_run = rep.fig2.get("rasmc-consistent")
    vc = lyapunov(con_run) if con_run is not None else None
    if con_run is not None and vc is not None:
        vdot = signal(con_run.result, "V_dot")
        rise = float(np.max(np.diff(vc)))
        text += (
            f"  The consistent variant: V goes from {fmt(float(vc[0]))} to "
            f"{fmt(float(vc[-1]))}; "
            + (
                f"it decreases on every step (the smallest decrease is {fmt(-rise)})"
                if rise < 0
                else f"its largest increase over one step is {fmt(rise)}"
            )
            + ", and its logged V_dot = -sigma^T I sigma - sigma^T H tanh(sigma) is at most "
            f"{fmt(float(np.max(vdot)))}."
        )
    return text


def _low_f1(rep: Reproduction) -> str:
    if not rep.low_friction:
        return "n/a"
    fr = next(iter(rep.low_friction.values())).scenario.system.friction
    return f"{fr.alpha.f1:g} N m, {fr.x.f1:g} N and {fr.l.f1:g} N"


def _friction_text(rep: Reproduction) -> str:
    if not rep.low_friction:
        return ""
    low = dict(rep.fig2)
    low.update(rep.low_friction)
    changed = []
    base = {c.key: c.verdict for c in evaluate_claims(rep)}
    swapped = Reproduction(low, rep.ablations, rep.fig6, rep.fig7, rep.lqr_gains, rep.duration)
    for c in evaluate_claims(swapped):
        if c.key in ("C1", "C2", "C3", "C4", "C5", "C6", "C7") and c.verdict != base[c.key]:
            changed.append(f"{c.key}: {base[c.key]} -> {c.verdict}")
    text = "Re-judging C1-C7 on these runs: "
    text += "; ".join(changed) if changed else "no verdict changes"
    return text + ".  A verdict that changes depends on a plant parameter the paper does not state."


def _miss(value: float, target: float, sigma: float) -> float:
    return (value - target) / sigma


def _shown(x: float, duration: float, time: bool) -> str:
    if time and math.isnan(x):
        return f"never (within {duration:g} s)"
    return fmt(x, "s" if time else "", 4)


def _calibrated_text(rep: Reproduction) -> list[str]:
    """The section "Plant friction calibrated to the paper's baselines", from the runs."""
    c = rep.calibrated
    if c is None:
        return []
    cal = c.calibration
    plants = CALIBRATION_PLANTS
    duration = next(iter(c.baselines[plants[1]].values())).scenario.options.duration
    shown = {p: c.values(p, shown=True) for p in plants}
    scored = {p: c.values(p) for p in plants}
    misses = [_miss(v, t.value, t.sigma) for v, t in zip(scored[plants[1]], c.targets, strict=True)]
    rows = []
    for i, t in enumerate(c.targets):
        time = t.metric in TIME_NAMES
        rows.append(
            [
                f"{t.label}" + (" (ratio)" if t.other else ""),
                fmt(t.value, "s" if time else "", 4),
                *(_shown(shown[p][i], duration, time) for p in plants),
                f"{misses[i]:+.1f}",
            ]
        )
    coeff = []
    for key, value in cal.values.items():
        par = cal.parameters.get(key, {})
        se = par.get("stderr")
        coeff.append(
            [
                f"`{key}`",
                fmt(float(par.get("start", math.nan))),
                fmt(value, "", 4),
                fmt(float(se)) if isinstance(se, float) else str(se),
                "yes" if par.get("identifiable") else "no",
            ]
        )
    matched = [t.label for t, m in zip(c.targets, misses, strict=True) if abs(m) <= 2]
    missed = [
        f"{t.label} ({_shown(shown[plants[1]][i], duration, t.metric in TIME_NAMES)} against "
        f"{fmt(t.value, '', 4)})"
        for i, (t, m) in enumerate(zip(c.targets, misses, strict=True))
        if abs(m) > 2
    ]
    finding = (
        f"The calibrated plant matches {len(matched)} of the {len(c.targets)} numbers within "
        f"two sigmas{': ' + ', '.join(matched) if matched else ''}."
    )
    if missed:
        finding += f"  It misses {', '.join(missed)}."
    never = [
        t.label
        for i, t in enumerate(c.targets)
        if t.metric in TIME_NAMES and all(math.isnan(shown[p][i]) for p in plants)
    ]
    if never:
        finding += (
            f"  {', '.join(never)}: never reached within {duration:g} s on any of the three "
            "plants, not even without friction, so no friction gives the paper's value."
        )
    finding += (
        "  No friction in the fitted ranges matches all of the baselines' numbers: that is a "
        "finding about the paper's plant or its baselines, and the verdicts below are judged "
        "on the best fit."
        if missed
        else "  The fitted friction matches every number the paper gives for its baselines."
    )
    base = {x.key: x.verdict for x in evaluate_claims(rep)}
    calib = {x.key: x.verdict for x in evaluate_claims(c.rep)}
    variants = [v for v in VARIANTS if v in rep.fig2 and v in c.rep.fig2]
    header = ["claim", "default friction", "calibrated friction"]
    verdicts = []
    for x in evaluate_claims(rep):
        verdicts.append([f"{x.key}: {x.text}", base[x.key], calib[x.key]])
    for v in variants:
        header += [f"{v}, default", f"{v}, calibrated"]
        vb = {x.key: x.verdict for x in evaluate_claims(rep, v)}
        vc = {x.key: x.verdict for x in evaluate_claims(c.rep, v)}
        for row in verdicts:
            key = row[0].split(":", 1)[0]
            row += [vb[key], vc[key]]
    changed = [f"{k}: {base[k]} -> {calib[k]}" for k in base if calib[k] != base[k]]
    return [
        "## Plant friction calibrated to the paper's baselines",
        "",
        "The paper prints the gains of SMC (47), LQR (48)-(50) and ASRC (51)-(53) in full, so "
        "their numbers depend on the plant alone.  `jibsway identify` fitted the plant's "
        "friction to them (`scenarios/identify/paper_baselines.toml`): the three reaching times "
        "(of the jib and the trolley: the rope of SMC and of LQR never settles at any "
        "friction, so the paper's finite times cannot include it) and the four ratios between "
        "the baselines' largest swings that C4 implies.  The fit's result ships as "
        "`paper_baselines.json` (regenerate it with "
        f"`{COMMAND}`); it ended with status {cal.status}, cost {fmt(cal.cost, '', 6)}"
        + (
            f", and it leaves these directions unidentified: {'; '.join(cal.unidentifiable)}"
            if cal.unidentifiable
            else ""
        )
        + ".",
        "",
        _md_table(["coefficient", "default", "calibrated", "standard error", "identified"], coeff),
        f"Each target on three plants, from this command's runs (fig2, {duration:g} s); the "
        "miss is (calibrated - paper) / sigma:",
        "",
        _md_table(["target", "paper", *plants, "miss [sigma]"], rows),
        finding,
        "",
        f"C1-C11 judged again with fig2, fig6 and fig7 on the calibrated plant "
        f"({fmt(rep.duration, 's')} per run, like the rest of this report):",
        "",
        _md_table(header, verdicts),
        "Changes of the published RASMC's verdicts: "
        + ("; ".join(changed) if changed else "none")
        + ".",
        "",
    ]


def report_md(rep: Reproduction) -> str:
    """REPORT.md: claim by claim, with evidence for what does not reproduce."""
    claims = evaluate_claims(rep)
    variants = {name: evaluate_claims(rep, name) for name in VARIANTS if name in rep.fig2}
    ab = {k: r.metrics for k, r in rep.ablations.items()}
    pub = ab["published"]
    nod = ab["no disturbance estimate"]
    nosw = ab["no swing disturbance estimate"]
    best = min(ab, key=lambda k: ab[k]["e_s_alpha_deg"])
    lines = [
        "# Reproduction report",
        "",
        f"jibsway {__version__}; scenarios `scenarios/paper/fig2.toml`, `fig6.toml` and "
        f"`fig7.toml`; {fmt(rep.duration, 's')} per run, {_method(rep)}.  Every "
        "number below comes from the runs of this command; `runs/` holds each run's resolved "
        "scenario, trajectory and metrics.",
        "",
        "## Verdicts",
        "",
        _verdict_table(claims, variants),
        *(f"`{v}` is a variant, not a replacement: {VARIANTS[v][2]}." for v in variants),
        "",
        f"An e_s marked '(not settled)' is the error at the end of a run that has not "
        f"settled, not a steady-state error ({SETTLED_RULE}).",
        "",
        "## Claim by claim (RASMC as published)",
        "",
    ]
    for c in claims:
        lines += [
            f"### {c.key}: {c.text}",
            "",
            f"- paper: {c.paper}",
            f"- measured: {c.measured}",
            f"- verdict: **{c.verdict}**",
        ]
        if c.why:
            lines.append(f"- note: {c.why}")
        lines.append("")
    for v, vclaims in variants.items():
        lines += [f"## Claim by claim ({v})", ""]
        for c in vclaims:
            lines += [f"- {c.key} ({c.verdict}): {c.measured}" + (f".  {c.why}" if c.why else "")]
        lines.append("")
    lines += [
        _consistent_text(rep),
        "## Is V-dot <= 0 along the runs?",
        "",
        _lyapunov_text(rep),
        "",
    ]
    lines += [
        "## Why RASMC as published does not position: evidence",
        "",
        "Ablations of the published RASMC on fig2, one change at a time:",
        "",
        _ablation_table(rep),
        f"As published, RASMC ends {fmt_es(pub, 'alpha', 'deg')} off in slew and "
        f"{fmt_es(pub, 'x', 'm')} in trolley position at {fmt(rep.duration, 's')}.  Switching "
        f"the disturbance estimate (31) off brings these to {fmt_es(nod, 'alpha', 'deg')} and "
        f"{fmt_es(nod, 'x', 'm')}; switching it off on the two swing DOF alone gives "
        f"{fmt_es(nosw, 'alpha', 'deg')} and {fmt_es(nosw, 'x', 'm')}.  The change with "
        f"the smallest final slew error is '{best}'.",
        "",
        _mechanism_text(rep),
        "",
        _snapshot_text(rep),
        "## C9: which disturbance moves RASMC, and does (31) help?",
        "",
        _runs_table(
            rep.fig6_ablations,
            {k: r.change for k, r in rep.fig6_ablations.items()},
            "RASMC on fig6",
        ),
        _c9_text(rep),
        "",
        "## How much the verdicts depend on the plant friction, which the paper does not give",
        "",
        f"fig2 with the Coulomb friction f1 lowered to {_low_f1(rep)} ({_f1_ratio(rep)} of the "
        "default), each controller as published:",
        "",
        _runs_table(rep.low_friction, {}, "fig2, f1 / 10"),
        _friction_text(rep),
        "",
        *_calibrated_text(rep),
        "## Limits crossed",
        "",
        _events_text(rep),
        "",
        "## How verdicts are decided",
        "",
        "A verdict is 'reproduced' when the claim's qualitative statement holds and its "
        "numbers are close, 'partly' when only some of its parts hold, and 'not reproduced' "
        "when none do.  The rules, per claim:",
        "",
        "- C1: RASMC's largest reaching time is below each other controller's, within 20 % "
        "of 5.07 s, and each other controller's is within 20 % of the paper's (which checks "
        "the savings).  Savings are n/a where a controller never reaches; a rival that never "
        "reaches within the run leaves its time and saving unchecked, so the verdict is then "
        "at most 'partly' (the claim's note says which parts were checkable).",
        "- C2: RASMC's largest input settling time is below each other controller's.  The "
        "verdict is at best 'partly', because t_c is undefined in the paper.",
        "- C3: RASMC's errors are at most 0.006 deg, 0.002 m and 0.002 m on axes that have "
        "settled, and each other controller's is at least 10x larger.",
        "- No verdict takes a final error for a steady-state error unless its axis has "
        f"settled: {SETTLED_RULE}.  C9 and C10 compare two runs at the same time, snapshots "
        "with snapshots, which needs no steady state.",
        "- C4: all six reductions are positive, and each is within 20 points of the paper's.",
        "- C5: LQR's jib or trolley takes more than twice t_d to reach (or never does), and "
        "its rope error exceeds 0.1 m on a rope that has settled ('leaves': a lasting error).",
        "- C6: SMC overshoots by more than 2 % of a move, and its inputs settle no earlier "
        "than 10 s (or not within the run).",
        "- C7: ASRC's rope has settled, with an error above 0.01 m and 10x RASMC's (a "
        "steady-state error: an error still shrinking is not one); its slew torque and trolley "
        "force in the first 0.5 s are both larger; its swing passes 0.1 deg earlier; and it "
        "has more residual swing after t_d.  All four give 'reproduced', two or three give "
        "'partly'.",
        "- C8: m_hat ends within 5 % of m; every friction estimate moves by at least 5 % of "
        "its initial guess (one that never leaves its guess has not converged to anything), "
        "and less than 5 % of its range over the last 3 s; and |e_i| and lambda_i are "
        "negatively correlated on all three axes.",
        "- C9, C10: the final errors stay within 2x (plus 0.01 deg or 0.002 m); the largest "
        "swing stays within 1.5x + 0.1 deg; and the reaching time stays finite and within "
        "1.2x + 0.2 s.  Positioning can only be 'unaffected' if it happens at all.",
        "- C11: every printed gain equals the computed gain rounded to two decimals.",
        "",
        "## Readings the paper leaves open",
        "",
        "- t_r (reaching time): the 2 % settling time of each axis around its target.",
        f"- settled (columns settled_alpha, settled_x, settled_l): {SETTLED_RULE}.",
        "- t_c ('computational time', never defined): the 2 % settling time of each input.  The "
        "paper reports it as a time that RASMC shortens, so it cannot be CPU time.",
        "- (31) is printed as D_hat = Pi_d^-1 (M^-1)^T S.  The Lyapunov argument (35)-(37) "
        "needs it as an update law, D_hat_dot = ..., and that is how it is integrated.",
        "- phi_m = 0.05, lambda_i(0) = 1, f_bar = half the plant's coefficients, m_bar = 0.5 kg "
        "(not given; see `jibsway.controllers.rasmc`).  Plant friction: the package defaults "
        "(not given; see docs/guide/model.md).",
        f"- Appendix B: {_appendix_b_check()}",
        "- ASRC (51)-(53): the printed update omega_hat_dot = -Gamma eta qd only decreases "
        "omega_hat while the axis moves, so eta^T omega_hat adds friction instead of "
        "compensating it.  It is implemented as printed.",
        "",
        "## Figures",
        "",
        "`figures/fig2_states.png`, `fig2_inputs.png` (the four controllers), "
        "`fig3_friction.png` (friction estimates), `fig4_mass.png` (mass estimate), "
        "`fig5_lambda.png` (adaptive gains), `fig6_disturbance.png` (RASMC under disturbance "
        "and its compensation), `fig7_uncertainty.png` (RASMC with the plant of fig7), "
        "`long_horizon.png` (the long fig2 runs) and `lyapunov.png` (V of (34) along fig2, "
        "published and consistent).",
        "",
    ]
    return "\n".join(lines)
