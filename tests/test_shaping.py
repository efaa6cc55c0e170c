"""Input shapers (ZV, ZVD, EI) on the references: closed forms, the linear pendulum, fig2."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from jibsway.cli import main
from jibsway.engine import simulate
from jibsway.errors import InputError
from jibsway.model.reference import AxisReference, Move, Reference
from jibsway.model.shaper import Shaper
from jibsway.reproduce import scenario_dir
from jibsway.scenario import build, load

G = 9.8


def published(kind: str, omega: float, zeta: float, v: float = 0.05) -> tuple[list, list]:
    """Times and amplitudes from the published formulas (Singer & Seering 1990; Singhose,
    Seering & Singer 1994), written out here independently of the package."""
    wd = omega * math.sqrt(1 - zeta**2)
    td = 2 * math.pi / wd
    k = math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2))
    if kind == "zv":
        return [0, td / 2], [1 / (1 + k), k / (1 + k)]
    if kind == "zvd":
        d = 1 + 2 * k + k * k
        return [0, td / 2, td], [1 / d, 2 * k / d, k * k / d]
    return [0, td / 2, td], [(1 + v) / 4, (1 - v) / 2, (1 + v) / 4]


def ei_curve_fit(v: float, z: float) -> tuple[list, float]:
    """The polynomial curve fit of damped EI shapers of the input-shaping literature."""
    a1 = 0.24968 + 0.24961 * v + 0.80008 * z + 1.23328 * v * z + 0.49599 * z**2 + 3.17316 * v * z**2
    a3 = 0.25149 + 0.21474 * v - 0.83249 * z + 1.41498 * v * z + 0.85181 * z**2 - 4.90094 * v * z**2
    t2 = (
        0.49990
        + 0.46159 * v * z
        + 4.26169 * v * z**2
        + 1.75601 * v * z**3
        + 8.57843 * v**2 * z
        - 108.644 * v**2 * z**2
        + 336.989 * v**2 * z**3
    )
    return [a1, 1 - a1 - a3, a3], t2


@pytest.mark.parametrize("omega", [1.3, math.sqrt(G)])
@pytest.mark.parametrize("zeta", [0.0, 0.05, 0.2])
@pytest.mark.parametrize("kind", ["zv", "zvd"])
def test_zv_and_zvd_impulses_equal_the_closed_forms(kind, zeta, omega):
    times, amps = published(kind, omega, zeta)
    got = Shaper(kind, omega, zeta).impulses
    np.testing.assert_allclose([t for t, _ in got], times, rtol=1e-14, atol=0)
    np.testing.assert_allclose([a for _, a in got], amps, rtol=1e-14)


@pytest.mark.parametrize("v", [0.02, 0.05, 0.1])
def test_undamped_ei_equals_its_closed_form(v):
    times, amps = published("ei", 2.0, 0.0, v)
    got = Shaper("ei", 2.0, 0.0, v).impulses
    np.testing.assert_allclose([t for t, _ in got], times, rtol=1e-14)
    np.testing.assert_allclose([a for _, a in got], amps, rtol=1e-14)


@pytest.mark.parametrize("zeta", [0.02, 0.1, 0.2, 0.3])
def test_damped_ei_agrees_with_the_published_curve_fit(zeta):
    """The constraint solution against the literature's fit (a fit: about 1e-3 apart)."""
    fit_amps, fit_t2 = ei_curve_fit(0.05, zeta)
    shaper = Shaper("ei", 3.0, zeta, 0.05)
    td = shaper.damped_period
    got = shaper.impulses
    np.testing.assert_allclose([a for _, a in got], fit_amps, atol=3e-3)
    assert got[1][0] / td == pytest.approx(fit_t2, abs=2e-3)
    assert got[2][0] == pytest.approx(td, rel=1e-14)


def cycloid_reference(impulses: tuple, t_d: float = 1.5) -> Reference:
    """A 1 m trolley move of ``t_d`` s, shaped by ``impulses``; the other axes still."""
    still = AxisReference(0.0)
    return Reference(still, AxisReference(0.0, (Move(1.0, t_d, 0.5),), impulses), still)


def residual_swing(ref: Reference, omega: float, zeta: float = 0.0) -> float:
    """Swing amplitude left after the move, from an independent linear pendulum:
    ``theta'' + 2 zeta omega theta' + omega^2 theta = -a(t) / l`` with ``l = g / omega^2``."""
    length = G / omega**2

    def rhs(t: float, y: np.ndarray) -> list[float]:
        a = ref.evaluate(t)[0, 7]
        return [y[1], -2 * zeta * omega * y[1] - omega**2 * y[0] - a / length]

    t_end = ref.end_time + 1e-9
    sol = solve_ivp(rhs, (0.0, t_end), [0.0, 0.0], rtol=1e-11, atol=1e-13, max_step=0.01)
    th, thd = sol.y[:, -1]
    wd = omega * math.sqrt(1 - zeta**2)
    # amplitude of the free (damped) oscillation from t_end on, at t_end
    return math.hypot(th, (thd + zeta * omega * th) / wd)


@pytest.fixture(scope="module")
def unshaped_residual():
    omega = math.sqrt(G)
    base = residual_swing(cycloid_reference(((0.0, 1.0),)), omega)
    assert base > 0.01  # the move excites the pendulum: the ratios below mean something
    return omega, base


def test_zv_leaves_no_residual_vibration_at_its_design_frequency(unshaped_residual):
    omega, base = unshaped_residual
    shaped = residual_swing(cycloid_reference(Shaper("zv", omega).impulses), omega)
    assert shaped < 1e-6 * base
    damped = Shaper("zv", omega, 0.1)
    base_d = residual_swing(cycloid_reference(((0.0, 1.0),)), omega, 0.1)
    assert residual_swing(cycloid_reference(damped.impulses), omega, 0.1) < 1e-6 * base_d


@pytest.mark.parametrize("ratio", [0.8, 0.86, 0.93, 1.0, 1.07, 1.14, 1.2])
def test_zvd_residual_follows_its_published_sensitivity(unshaped_residual, ratio):
    """``V = cos^2(pi r / 2)``: at most 5 % within +-14 % of the design frequency."""
    omega, _ = unshaped_residual
    impulses = Shaper("zvd", omega).impulses
    actual = omega * ratio
    base = residual_swing(cycloid_reference(((0.0, 1.0),)), actual)
    shaped = residual_swing(cycloid_reference(impulses), actual)
    expected = math.cos(math.pi * ratio / 2) ** 2
    assert shaped / base == pytest.approx(expected, abs=1e-6)
    if abs(ratio - 1) <= 0.14:
        assert shaped / base <= 0.05


@pytest.mark.parametrize("length_ratio", [0.8, 0.9, 1.1, 1.2])
def test_zvd_stays_within_5_percent_over_20_percent_of_rope_length(unshaped_residual, length_ratio):
    omega, _ = unshaped_residual
    impulses = Shaper("zvd", omega).impulses
    actual = omega / math.sqrt(length_ratio)  # omega = sqrt(g / l)
    base = residual_swing(cycloid_reference(((0.0, 1.0),)), actual)
    assert residual_swing(cycloid_reference(impulses), actual) / base <= 0.05


@pytest.mark.parametrize("ratio", [0.805, 0.85, 0.9, 0.95, 1.0, 1.05, 1.1, 1.15, 1.195])
def test_ei_stays_within_its_tolerance_over_its_insensitivity_band(unshaped_residual, ratio):
    omega, _ = unshaped_residual
    impulses = Shaper("ei", omega, 0.0, 0.05).impulses
    actual = omega * ratio
    base = residual_swing(cycloid_reference(((0.0, 1.0),)), actual)
    assert residual_swing(cycloid_reference(impulses), actual) / base <= 0.05 + 1e-6


@pytest.mark.parametrize("kind", ["zv", "zvd", "ei"])
def test_shaped_reference_is_the_convolution_and_its_derivatives_are_consistent(kind):
    """Two moves in sequence whose shifted copies overlap; finite differences of r."""
    shaper = Shaper(kind, 2.5, 0.05)
    moves = (Move(1.0, 2.0), Move(-0.5, 1.0, t_start=2.5))
    shaped = Reference(
        AxisReference(0.0), AxisReference(0.2, moves, shaper.impulses), AxisReference(0.5)
    )
    plain = Reference(AxisReference(0.0), AxisReference(0.2, moves), AxisReference(0.5))
    t = np.linspace(0.0, 8.0, 801)
    got = shaped.evaluate(t)
    conv = sum(a * plain.evaluate(t - ti) for ti, a in shaper.impulses)
    np.testing.assert_allclose(got, conv, atol=1e-14)
    # central differences, away from the instants where a copy starts or ends (the jerk jumps)
    kinks = np.array(
        [m.t_start + e + ti for m in moves for e in (0, m.t_d) for ti, _ in shaper.impulses]
    )
    smooth = np.min(np.abs(t[:, None] - kinks[None, :]), axis=1) > 1e-3
    h = 1e-5
    up, down = shaped.evaluate(t + h), shaped.evaluate(t - h)
    fd_v = (up[:, 1] - down[:, 1]) / (2 * h)
    fd_a = (up[:, 4] - down[:, 4]) / (2 * h)
    np.testing.assert_allclose(fd_v[smooth], got[smooth, 4], atol=1e-7)
    np.testing.assert_allclose(fd_a[smooth], got[smooth, 7], atol=1e-6)
    assert smooth.sum() > 700
    assert shaped.end_time == pytest.approx(3.5 + shaper.duration)
    after = shaped.evaluate(shaped.end_time + 1e-9)[0]
    assert after[1] == pytest.approx(-0.5, abs=1e-14) and after[4] == after[7] == 0.0
    assert np.array_equal(got[:, [0, 2, 3, 5, 6, 8]], plain.evaluate(t)[:, [0, 2, 3, 5, 6, 8]])


def fig2_pd(*sets: str):
    scen = load(scenario_dir() / "fig2.toml", ['controller.kind="pd"', *sets])
    return scen, simulate(scen.system, scen.options)


def residual_amplitude(result, after: float) -> float:
    """Largest swing ``sqrt(theta1^2 + theta2^2)`` [deg] from ``after`` on."""
    mask = result.t >= after
    return float(np.degrees(np.hypot(result.x[mask, 3], result.x[mask, 4]).max()))


def test_the_closed_loop_rings_at_the_pendulum_frequency_of_the_final_rope():
    """The reason for the default design frequency: pd on fig2 rings at sqrt(g / l)."""
    _, result = fig2_pd()
    mask = result.t > 6.0
    swing = result.x[mask, 4] - result.x[mask, 4].mean()
    crossings = result.t[mask][np.flatnonzero(np.diff(np.sign(swing)) != 0)]
    period = 2 * np.mean(np.diff(crossings))
    assert period == pytest.approx(2 * math.pi * math.sqrt(1.0 / G), rel=0.02)


def test_pd_with_each_shaper_completes_fig2_and_cuts_the_residual_swing():
    _, base = fig2_pd()
    runs = {kind: fig2_pd(f'reference.shaper="{kind}"') for kind in ("zv", "zvd", "ei")}
    after = max(scen.system.reference.end_time for scen, _ in runs.values())
    reference = residual_amplitude(base, after)
    assert reference > 0.5  # pd does nothing about swing: there is swing to remove
    for kind, (scen, result) in runs.items():
        assert result.status.value == "completed", kind
        assert scen.system.reference.end_time > 5.0
        limit = 0.7 if kind == "zv" else 0.5
        assert residual_amplitude(result, after) < limit * reference, kind


def test_default_design_is_the_swing_frequency_at_the_final_rope_length():
    sc = load(scenario_dir() / "fig2.toml", ['reference.shaper="zv"'])
    for axis in ("alpha", "x", "l"):
        times = [t for t, _ in getattr(sc.system.reference, axis).impulses]
        assert times[1] == pytest.approx(math.pi / math.sqrt(G / 1.0), rel=1e-12)


def test_explicit_frequency_length_damping_and_per_axis_overrides():
    sc = build(
        {
            "reference": {
                "shaper": "zvd",
                "shaper_frequency": 0.5,
                "shaper_damping": 0.1,
                "x": {"shaper": "ei", "shaper_length": 0.8, "shaper_tolerance": 0.1},
                "l": {"shaper": "none"},
            }
        }
    )
    ref = sc.system.reference
    assert ref.alpha.impulses == Shaper("zvd", 2 * math.pi * 0.5, 0.1).impulses
    assert ref.x.impulses == Shaper("ei", math.sqrt(G / 0.8), 0.1, 0.1).impulses
    assert ref.l.impulses == ((0.0, 1.0),)
    again = build(sc.resolved)  # the resolved scenario loads back to the same references
    assert again.system.reference == ref


BAD = [
    ('[reference]\nshaper = "zvdd"\n', "reference.shaper: must be one of"),
    ('[reference.x]\nshaper = "posicast"\n', "reference.x.shaper: must be one of"),
    (
        '[reference]\nshaper = "zv"\nshaper_frequency = 0.0\n',
        "reference.shaper_frequency: must be > 0",
    ),
    (
        '[reference]\nshaper = "zv"\nshaper_frequency = -1.0\n',
        "reference.shaper_frequency: must be > 0",
    ),
    (
        '[reference]\nshaper = "zv"\nshaper_frequency = inf\n',
        "reference.shaper_frequency: must be finite",
    ),
    (
        '[reference]\nshaper = "zv"\nshaper_frequency = nan\n',
        "reference.shaper_frequency: must be a number",
    ),
    ('[reference]\nshaper = "ei"\nshaper_length = 0.0\n', "reference.shaper_length: must be > 0"),
    (
        '[reference]\nshaper = "zv"\nshaper_frequency = 0.02\n',
        "reference.shaper_frequency: gives a zv shaper of 25 s",
    ),
    (
        '[reference]\nshaper = "zvd"\nshaper_length = 60.0\n',
        "reference.shaper_length: gives a zvd shaper of 15.55 s",
    ),
    (
        '[reference]\nshaper = "zv"\nshaper_frequency = 0.5\nshaper_length = 1.0\n',
        "reference.shaper_length: give shaper_frequency or shaper_length, not both",
    ),
    (
        '[reference]\nshaper = "zv"\nshaper_damping = 1.0\n',
        "reference.shaper_damping: must be in [0, 1)",
    ),
    (
        '[reference.x]\nshaper = "ei"\nshaper_tolerance = 0.5\n',
        "reference.x.shaper_tolerance: must be in",
    ),
    (
        '[reference]\nshaper = "ei"\nshaper_damping = 0.9\n',
        "reference.shaper_damping: no EI shaper",
    ),
    ('[reference]\nshaper = "zv"\nshaper_bogus = 1\n', "reference.shaper_bogus: unknown key"),
]


@pytest.mark.parametrize(
    ("text", "message"), BAD, ids=[m.split(":")[0] + str(i) for i, (_, m) in enumerate(BAD)]
)
def test_bad_shaper_input_is_refused_before_anything_runs(tmp_path, capsys, text, message):
    scen = tmp_path / "bad.toml"
    scen.write_text("duration = 15.0\n" + text)
    out = tmp_path / "out"
    assert main(["simulate", str(scen), "--out", str(out), "-q"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(scen) in err and message in err, err
    assert not out.exists()


def test_shaper_refuses_what_it_cannot_design():
    with pytest.raises(InputError, match="shaper_frequency"):
        Shaper("zv", 0.0)
    with pytest.raises(InputError, match="shaper"):
        Shaper("zvdd", 1.0)


def test_the_view_draws_the_shaped_reference():
    from jibsway.view.data import ViewRun

    scen, result = fig2_pd('reference.shaper="zvd"', "duration=8.0")
    run = ViewRun.from_result("zvd", result, scen.resolved)
    np.testing.assert_array_equal(run.reference, scen.system.reference.evaluate(result.t)[:, :3])
    unshaped = load(scenario_dir() / "fig2.toml").system.reference.evaluate(result.t)[:, :3]
    assert np.abs(run.reference - unshaped).max() > 0.05
