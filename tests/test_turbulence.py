"""Turbulent wind (Kaimal, IEC 61400-1; Dryden, MIL-HDBK-1797) and drag on the payload and
the rope."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.optimize import brentq
from scipy.signal import welch

from jibsway.cli import main
from jibsway.controllers import PDController
from jibsway.engine import CraneSystem, SimulationOptions, simulate
from jibsway.engine.contract import make_model
from jibsway.model import kernels
from jibsway.model.friction import Friction
from jibsway.model.params import PlantParams
from jibsway.model.reference import AxisReference, Reference
from jibsway.model.state import CraneState
from jibsway.model.turbulence import add_drag, record_grid, spectra, synthesize, wind_velocity
from jibsway.model.wind import Wind
from jibsway.reproduce.robustness import effects_dir
from jibsway.scenario import load

TURBULENCE = effects_dir() / "turbulence.toml"
U, SIGMA, SCALE = 9.0, 1.8, 11.3  # the shipped scenario's wind


def kaimal(f: np.ndarray, sigma: float, scale: float, speed: float) -> np.ndarray:
    """IEC 61400-1's Kaimal spectrum, written out here from the standard."""
    return 4 * sigma**2 * (scale / speed) / (1 + 6 * f * scale / speed) ** (5 / 3)


# IEC 61400-1: sigma_v = 0.8 sigma_u, sigma_w = 0.5 sigma_u; L = 8.1, 2.7, 0.66 Lambda_1
IEC = [(1.0, 8.1), (0.8, 2.7), (0.5, 0.66)]


@pytest.fixture(scope="module")
def hour():
    """An hour of the three components on the 20 Hz grid (f_max = 10 Hz)."""
    n, dt = record_grid(3600.0, 10.0)
    assert (n, dt) == (72000, 0.05)
    return synthesize(spectra(U, SIGMA, SCALE), n, dt, seed=20240611), n, dt


@pytest.mark.parametrize("component", [0, 1, 2])
def test_realized_variance_matches_the_kaimal_target(hour, component):
    """The record is ``sum_k sqrt(S_k / T) (a_k cos + b_k sin)`` with a, b standard normal,
    so its variance is ``sum_k v_k e_k`` (``v_k = S_k / T``, ``e_k`` exponential with mean
    1): mean ``sum v_k``, standard deviation ``sqrt(sum v_k^2)``.  The test allows 4 of
    them.  The band kept plus Kaimal's tail above f_max is sigma^2."""
    x, n, dt = hour
    ratio, lratio = IEC[component]
    sigma, scale = SIGMA * ratio, SCALE * lratio / 8.1
    f = np.arange(1, n // 2) / (n * dt)
    v = kaimal(f, sigma, scale, U) / (n * dt)
    target, spread = v.sum(), math.sqrt(np.sum(v**2))
    assert abs(np.mean(x[:, component] ** 2) - target) < 4 * spread
    assert spread < 0.03 * target  # an hour is long enough for the check to mean something
    tail = sigma**2 * (1 + 6 * 10.0 * scale / U) ** (-2 / 3)
    assert target + tail == pytest.approx(sigma**2, rel=0.005)


@pytest.mark.parametrize("component", [0, 1, 2])
def test_welch_spectrum_matches_the_kaimal_target(hour, component):
    """Welch (Hann, 60 s segments, 50 % overlap) in octave bands from 0.1 to 6.4 Hz.

    Each Welch ordinate has relative standard deviation sqrt(2 / nu) with
    nu = 2 K / 1.056 (K segments; 1.056 is Hann's 50 %-overlap correction, Welch 1967);
    averaging M adjacent ordinates divides the variance by M / 1.944 (Hann makes
    neighbours correlated: 4/9 at one bin, 1/36 at two).  The test allows 4 standard
    deviations per band."""
    x, n, dt = hour
    ratio, lratio = IEC[component]
    sigma, scale = SIGMA * ratio, SCALE * lratio / 8.1
    nper = 1200
    f, psd = welch(x[:, component], fs=1 / dt, nperseg=nper)
    segments = 2 * n // nper - 1
    per_bin = math.sqrt(2 / (2 * segments / 1.056))
    edges = 0.1 * 2.0 ** np.arange(7)
    for lo, hi in itertools.pairwise(edges):
        band = (f >= lo) & (f < hi)
        m = int(band.sum())
        got = psd[band].mean() / kaimal(f[band], sigma, scale, U).mean()
        assert abs(got - 1) < 4 * per_bin * math.sqrt(1.944 / m), (lo, hi, got, m)


def table_of(*sets: str) -> np.ndarray:
    sc = load(TURBULENCE, ['controller.kind="pd"', *sets])
    return make_model(sc.system, sc.options).wind_table


def air(table: np.ndarray, times: np.ndarray) -> np.ndarray:
    out = np.empty((times.size, 3))
    buf = np.empty(5)
    for i, t in enumerate(times):
        wind_velocity(float(t), table, False, buf)
        out[i] = buf[:3]
    return out


def test_the_plant_sees_the_record_the_mean_wind_and_the_iec_ratios():
    wind = load(TURBULENCE).system.wind
    table = wind.table(15.0)
    n, dt = record_grid(15.0, wind.f_max)
    knots = air(table, np.arange(n) * dt)
    fluct = synthesize(spectra(wind.speed, wind.sigma, wind.length_scale), n, dt, wind.seed)
    along, across = wind.unit(), np.array([-wind.unit()[1], wind.unit()[0], 0.0])
    np.testing.assert_allclose(knots @ along, U + fluct[:, 0], atol=1e-12)
    np.testing.assert_allclose(knots @ across, fluct[:, 1], atol=1e-12)
    np.testing.assert_allclose(knots[:, 2], fluct[:, 2], atol=1e-12)
    assert wind.sigma == pytest.approx(0.2 * U) and wind.direction == pytest.approx(math.pi / 2)
    # between the knots: continuous with continuous slope (a cubic spline), by differences
    knot = np.arange(1, 200) * dt
    for eps in (1e-6, 1e-7):
        left, mid, right = air(table, knot - eps), air(table, knot), air(table, knot + eps)
        assert np.abs(right - left).max() < 100 * eps
        assert np.abs((right - mid) - (mid - left)).max() < 1e4 * eps**2 + 1e-12
    assert np.all(air(table, np.array([-1e-3])) == 0.0)  # still air before the start


def test_the_spline_is_scipys_periodic_cubic_spline():
    from scipy.interpolate import CubicSpline

    from jibsway.model.turbulence import periodic_spline

    y = np.random.default_rng(1).normal(size=(500, 3))
    dt = 0.05
    ref = CubicSpline(np.arange(501) * dt, np.vstack([y, y[:1]]), bc_type="periodic", axis=0)
    got = periodic_spline(y, dt)
    np.testing.assert_allclose(got, np.transpose(ref.c, (1, 0, 2)), rtol=1e-9, atol=1e-9)


def test_the_realization_does_not_depend_on_dt_and_the_runs_converge():
    assert np.array_equal(table_of("dt=0.001"), table_of("dt=0.0005"))
    t = np.arange(0, 15001) * 1e-3
    assert np.array_equal(air(table_of("dt=0.001"), t), air(table_of("dt=0.0005"), t))
    runs = []
    for dt in (2e-3, 1e-3, 5e-4):
        sc = load(TURBULENCE, ['controller.kind="pd"', "duration=6.0", f"dt={dt}"])
        runs.append(simulate(sc.system, sc.options).x)
    coarse = np.abs(runs[0] - runs[1][::2]).max()
    fine = np.abs(runs[1] - runs[2][::2]).max()
    assert fine < 1e-8 and coarse / fine > 8  # RK4: halving dt cuts the error ~16x


def test_the_seed_changes_the_realization_and_the_same_seed_repeats_it():
    assert np.array_equal(table_of("seed=5"), table_of("seed=5"))
    assert not np.array_equal(table_of("seed=5"), table_of("seed=6"))
    assert np.array_equal(table_of("seed=5", "wind.seed=77"), table_of("seed=6", "wind.seed=77"))
    sc = load(TURBULENCE, ['controller.kind="pd"', "duration=2.0"])
    a, b = simulate(sc.system, sc.options), simulate(sc.system, sc.options)
    assert np.array_equal(a.x, b.x) and np.array_equal(a.u, b.u)
    # a new random stream: the force-based gusts of the same seed stay what they were
    force = load(effects_dir() / "wind.toml").system.wind
    assert force.model == "force" and force.seed != load(TURBULENCE).system.wind.seed


def held_payload(wind: Wind, theta2: float = 0.0, theta1: float = 0.0):
    """Slew and trolley immovable, the hoist held stiffly, no friction: a pendulum."""
    big = 1e9
    plant = PlantParams(Mt=big, J0=big)
    initial = CraneState(alpha=0.0, x=0.8, l=1.0, theta1=theta1, theta2=theta2)
    ctrl = PDController(kp=(0.0, 0.0, 1e5), kd=(0.0, 0.0, 600.0), nominal=plant)
    hold = Reference(AxisReference(0.0), AxisReference(0.8), AxisReference(1.0))
    return CraneSystem(
        plant=plant,
        controller=ctrl,
        initial=initial,
        friction=Friction(enabled=False),
        reference=hold,
        wind=wind,
    )


def test_a_steady_wind_holds_the_payload_at_the_tilt_of_the_drag_formula():
    """Moments about the trolley: m g l sin(th) = F_p l cos(th) + F_r l / 2, with
    F_p = 1/2 rho Cd_p A U^2 and F_r = 1/2 rho Cd_r d l (U cos th)^2 (normal to the rope)."""
    rho, cdp, area, cdr, d, speed, m, g = 1.2, 1.1, 0.01, 1.2, 0.004, 12.0, 1.0, 9.8
    kp, kr = 0.5 * rho * cdp * area, 0.5 * rho * cdr * d

    def balance(th: float) -> float:
        return (
            m * g * math.sin(th)
            - kp * speed**2 * math.cos(th)
            - kr * speed**2 * math.cos(th) ** 2 / 2
        )

    tilt = brentq(balance, 0.0, 1.0)
    assert math.degrees(tilt) > 3  # a visible tilt
    wind = Wind(
        enabled=True,
        model="turbulent",
        speed=speed,
        direction=math.pi / 2,  # across the jib: theta2
        air_density=rho,
        payload_cd=cdp,
        payload_area=area,
        rope_cd=cdr,
        rope_diameter=d,
    )
    result = simulate(held_payload(wind, theta2=tilt), SimulationOptions(duration=4.0))
    assert result.ok
    assert np.abs(result.x[:, 4] - tilt).max() < 1e-4 * tilt  # it stays there: in balance
    assert np.abs(result.x[:, 3]).max() < 1e-9
    released = simulate(held_payload(wind), SimulationOptions(duration=4.0))
    assert released.x[:, 4].max() > 1.5 * tilt  # released from rest it swings past it


def test_still_air_damps_the_swing_through_the_relative_velocity():
    """Quadratic drag on a pendulum, ``s'' + w^2 s + (k / m) |s'| s' = 0`` along the arc: the
    averaged amplitude follows ``1 / A = 1 / A0 + 4 / (3 pi) (k / m) w t`` (Krylov-Bogoliubov)."""
    area, rho, cd = 0.2, 1.225, 1.05
    wind = Wind(enabled=True, model="turbulent", speed=0.0, payload_area=area, rope_diameter=0.0)
    theta0 = math.radians(10.0)
    system = held_payload(wind, theta1=theta0)
    result = simulate(system, SimulationOptions(duration=10.0))
    th = result.x[:, 3]
    peaks = np.flatnonzero((th[1:-1] > th[:-2]) & (th[1:-1] >= th[2:])) + 1
    p = system.plant.to_array()
    energy = [kernels.energy(x[:5].copy(), x[5:].copy(), p) for x in result.x[peaks]]
    assert np.all(np.diff(energy) < 0)  # drag only takes energy out
    k = 0.5 * rho * cd * area  # per kg of payload (m = 1)
    omega = math.sqrt(9.8 / 1.0)
    expected = 1 / (1 / theta0 + 4 / (3 * math.pi) * k * omega * result.t[peaks])
    np.testing.assert_allclose(th[peaks], expected, rtol=0.01)
    assert th[peaks[-1]] < 0.85 * theta0
    still = simulate(held_payload(Wind(), theta1=theta0), SimulationOptions(duration=10.0))
    assert np.abs(still.x[-2000:, 3]).max() > 0.999 * theta0


def _positions(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Payload and trolley in the world frame (the model's geometry, in numpy)."""
    a, x, l, t1, t2 = q
    rz = np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])
    payload = rz @ np.array(
        [x + l * math.sin(t1) * math.cos(t2), l * math.sin(t2), -l * math.cos(t1) * math.cos(t2)]
    )
    return payload, rz @ np.array([x, 0.0, 0.0])


def test_drag_forces_equal_an_independent_computation():
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = np.array(
            [
                rng.uniform(-3, 3),
                rng.uniform(0.1, 1.5),
                rng.uniform(0.3, 2),
                *rng.uniform(-0.6, 0.6, 2),
            ]
        )
        qd = rng.normal(0, 0.7, 5)
        w = rng.normal(0, 6, 3)
        kp, kr = rng.uniform(0, 0.05), rng.uniform(0, 0.01)
        h = 1e-6
        jp, jt = np.empty((3, 5)), np.empty((3, 5))
        for i in range(5):
            e = np.zeros(5)
            e[i] = h
            (pp, tp), (pm, tm) = _positions(q + e), _positions(q - e)
            jp[:, i], jt[:, i] = (pp - pm) / (2 * h), (tp - tm) / (2 * h)
        payload, trolley = _positions(q)
        u = w - jp @ qd
        force_p = kp * np.linalg.norm(u) * u
        along = (payload - trolley) / q[2]
        um = w - 0.5 * (jp + jt) @ qd
        un = um - (um @ along) * along
        force_r = kr * q[2] * np.linalg.norm(un) * un
        expected = jp.T @ force_p + 0.5 * (jp + jt).T @ force_r
        table = np.zeros((2, 3))
        table[1] = (kp, kr, 0.0)
        tau = np.zeros(5)
        add_drag(q, qd, *w, table, np.empty((3, 5)), tau)
        np.testing.assert_allclose(tau, expected, rtol=1e-7, atol=1e-9)


def test_dop853_agrees_with_rk4_in_a_turbulent_wind():
    sets = ['controller.kind="pd"', "duration=2.0"]
    rk4 = simulate(*_scenario(sets))
    ref = simulate(*_scenario([*sets, 'method="dop853"']))
    assert ref.ok and np.abs(rk4.x - ref.x).max() < 1e-7


def _scenario(sets: list[str]):
    sc = load(TURBULENCE, sets)
    return sc.system, sc.options


BAD = [
    ("speed = -1.0", "wind.speed: must be >= 0"),
    ("speed = 200.0", "wind.speed: must be <= 150 m/s"),
    ("turbulence_intensity = -0.1", "wind.turbulence_intensity: must be >= 0"),
    ("payload_area = -0.01", "wind.payload_area: must be >= 0"),
    ("rope_diameter = -0.002", "wind.rope_diameter: must be >= 0"),
    ("payload_cd = -1.0", "wind.payload_cd: must be >= 0"),
    ("air_density = -1.2", "wind.air_density: must be >= 0"),
    ("length_scale = 0.0", "wind.length_scale: must be > 0"),
    ("f_max = 0.0", "wind.f_max: must be > 0"),
    ("f_max = 1e6", "wind.f_max: must be in"),
    ("sigma = 1.0", "wind.sigma: give sigma or turbulence_intensity, not both"),
    ("mean = 0.3", "wind.mean: unknown key"),
    ("gust = 1.0", "wind.gust: unknown key"),
    ('model = "dryden"', 'wind.model: must be one of "force", "turbulent"'),
    ('spectrum = "karman"', 'wind.spectrum: must be one of "kaimal", "dryden"'),
]


@pytest.mark.parametrize(
    ("line", "message"), BAD, ids=[b[1].split(":")[0] + b[0].split()[0] for b in BAD]
)
def test_bad_wind_input_is_refused_before_anything_runs(tmp_path, capsys, line, message):
    text = TURBULENCE.read_text()
    key = line.split(" =")[0]
    lines = [ln for ln in text.splitlines() if not ln.startswith(f"{key} =")]
    at = lines.index("[wind]") + 1
    scen = tmp_path / "bad.toml"
    scen.write_text("\n".join([*lines[:at], line, *lines[at:]]) + "\n")
    out = tmp_path / "out"
    assert main(["simulate", str(scen), "--out", str(out), "-q"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(scen) in err and message in err, err
    assert not out.exists()


def test_turbulence_needs_a_mean_speed_and_the_force_model_keeps_its_keys(tmp_path, capsys):
    scen = tmp_path / "s.toml"
    scen.write_text('[wind]\nenabled = true\nmodel = "turbulent"\nspeed = 0.0\nsigma = 1.0\n')
    assert main(["simulate", str(scen), "--out", str(tmp_path / "o"), "-q"]) == 2
    assert (
        "wind.sigma: turbulence needs a mean speed of at least 0.1 m/s" in capsys.readouterr().err
    )
    scen.write_text("[wind]\nenabled = true\nspeed = 9.0\n")  # the force model has no speed
    assert main(["simulate", str(scen), "--out", str(tmp_path / "o"), "-q"]) == 2
    assert "wind.speed: unknown key" in capsys.readouterr().err
    resolved = load(effects_dir() / "wind.toml").resolved["wind"]
    assert resolved["model"] == "force" and "speed" not in resolved


def test_the_resolved_scenario_rebuilds_the_same_wind():
    from jibsway.scenario import build

    sc = load(TURBULENCE, ["seed=9"])
    again = build(sc.resolved)
    assert again.system.wind == sc.system.wind
    assert np.array_equal(again.system.wind.table(15.0), sc.system.wind.table(15.0))
    assert sc.resolved["wind"]["seed"] == again.resolved["wind"]["seed"]


# ----------------------------------------------------------------------------- Dryden


def dryden(f: np.ndarray, sigma: float, scale: float, speed: float, lateral: bool) -> np.ndarray:
    """MIL-HDBK-1797's Dryden spectra, written out here from the handbook: over the spatial
    frequency Omega [rad/m], Phi_u = sigma^2 (2 L / pi) / (1 + (L Omega)^2) and
    Phi_v = sigma^2 (L / pi) (1 + 3 (L Omega)^2) / (1 + (L Omega)^2)^2, one-sided; in the
    along-wind form Omega = 2 pi f / U, and a density per Hz is Phi (dOmega / df)."""
    omega = 2 * np.pi * np.asarray(f) / speed
    lo = scale * omega
    if lateral:
        phi = sigma**2 * (scale / np.pi) * (1 + 3 * lo**2) / (1 + lo**2) ** 2
    else:
        phi = sigma**2 * (2 * scale / np.pi) / (1 + lo**2)
    return phi * 2 * np.pi / speed


@pytest.fixture(scope="module")
def dryden_hour():
    """An hour of the three Dryden components on the 20 Hz grid (f_max = 10 Hz)."""
    n, dt = record_grid(3600.0, 10.0)
    return synthesize(spectra(U, SIGMA, SCALE, "dryden"), n, dt, seed=20240611), n, dt


def _component(c: int) -> tuple[float, float, bool]:
    ratio, lratio = IEC[c]
    return SIGMA * ratio, SCALE * lratio / 8.1, c > 0


@pytest.mark.parametrize("component", [0, 1, 2])
def test_the_dryden_spectra_are_the_handbooks_and_integrate_to_sigma_squared(component):
    sigma, scale, lateral = _component(component)
    spec = spectra(U, SIGMA, SCALE, "dryden")[component]
    f = np.geomspace(1e-4, 50.0, 200)
    assert np.allclose(spec.psd(f), dryden(f, sigma, scale, U, lateral), rtol=1e-12, atol=0)
    total = quad(lambda x: float(dryden(x, sigma, scale, U, lateral)), 0, np.inf, limit=200)[0]
    assert total == pytest.approx(sigma**2, rel=1e-6)
    above = quad(lambda x: float(dryden(x, sigma, scale, U, lateral)), 10.0, np.inf)[0]
    assert spec.tail_variance(10.0) == pytest.approx(above, rel=1e-6)


@pytest.mark.parametrize("component", [0, 1, 2])
def test_realized_variance_matches_the_dryden_sigma(dryden_hour, component):
    """As for Kaimal: the record's variance is ``sum_k v_k e_k`` (``v_k = S_k / T``),
    within 4 of its standard deviations ``sqrt(sum v_k^2)`` of ``sum v_k``; and that,
    with the handbook spectrum's variance above f_max (integrated here), is sigma^2
    within 0.5 % (the bins below 1 / T, an hour, hold the rest)."""
    x, n, dt = dryden_hour
    sigma, scale, lateral = _component(component)
    f = np.arange(1, n // 2) / (n * dt)
    v = dryden(f, sigma, scale, U, lateral) / (n * dt)
    target, spread = v.sum(), math.sqrt(np.sum(v**2))
    assert abs(np.mean(x[:, component] ** 2) - target) < 4 * spread
    assert spread < 0.03 * target
    tail = quad(lambda y: float(dryden(y, sigma, scale, U, lateral)), 10.0, np.inf)[0]
    assert target + tail == pytest.approx(sigma**2, rel=0.005)


@pytest.mark.parametrize("component", [0, 1, 2])
def test_welch_spectrum_matches_the_dryden_psd(dryden_hour, component):
    """Welch in octave bands from 0.1 to 6.4 Hz against the handbook's spectrum, with the
    Kaimal test's tolerance (4 standard deviations of the band mean); Kaimal's spectrum
    of the same sigma and L fails the same check (the test tells them apart)."""
    x, n, dt = dryden_hour
    sigma, scale, lateral = _component(component)
    nper = 1200
    f, psd = welch(x[:, component], fs=1 / dt, nperseg=nper)
    segments = 2 * n // nper - 1
    per_bin = math.sqrt(2 / (2 * segments / 1.056))
    edges = 0.1 * 2.0 ** np.arange(7)
    kaimal_off = 0
    for lo, hi in itertools.pairwise(edges):
        band = (f >= lo) & (f < hi)
        m = int(band.sum())
        tol = 4 * per_bin * math.sqrt(1.944 / m)
        got = psd[band].mean() / dryden(f[band], sigma, scale, U, lateral).mean()
        assert abs(got - 1) < tol, (lo, hi, got, m)
        other = psd[band].mean() / kaimal(f[band], sigma, scale, U).mean()
        kaimal_off += abs(other - 1) >= tol
    assert kaimal_off >= 2


def test_kaimal_stays_the_default_bit_for_bit_and_dryden_is_another_record():
    default = table_of()
    assert np.array_equal(default, table_of('wind.spectrum="kaimal"'))
    other = table_of('wind.spectrum="dryden"')
    assert other.shape == default.shape and not np.array_equal(other, default)
    assert load(TURBULENCE).resolved["wind"]["spectrum"] == "kaimal"
