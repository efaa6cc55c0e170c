"""jibsway identify: the output folder held for the whole fit, bounded and well-decoded
record files, fits whose replays fail, and whether the fitted model explains the data."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import tracemalloc
from pathlib import Path

import numpy as np
import pytest
from test_identify import make_record, spec_for, write

import jibsway.identify.fit as fit_module
from jibsway.cli import main
from jibsway.errors import InputError, JibswayWarning
from jibsway.identify.adequacy import NOISE_ESTIMATE_VAR, check_fit, ljung_box
from jibsway.identify.data import MAX_FIELD_CHARS, MAX_RECORD_BYTES, estimate_noise, read_record
from jibsway.identify.fit import fit
from jibsway.identify.spec import load_spec
from jibsway.output import LOCK_FILE, write_files

GOOD = "t,T,Fx,Fl,alpha,x\n0,0,0,-9.8,0.26,0.3\n0.01,0,0,-9.8,0.26,0.3\n0.02,0,0,-9.8,0.26,0.3\n"
FIT_M = '"plant.m" = [0.3, 3.0]'


def one_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]


def refused(tmp: Path, capsys, spec: Path, out: Path | None = None) -> str:
    """identify SPEC exits 2 with one line and writes nothing."""
    out = out or tmp / "never"
    existed = out.exists()
    assert main(["identify", str(spec), "--out", str(out)]) == 2
    line = one_line(capsys)
    if not existed:
        assert not out.exists()
    return line


# --------------------------------------------------------------------------- the folder


def test_a_folder_of_another_command_is_refused_before_the_fit(tmp_path, capsys, monkeypatch):
    out = tmp_path / "run"
    write_files(out, {"trajectory.csv": "t\n0\n"}, command="simulate")
    record = write(tmp_path / "rec.csv", GOOD)
    spec = spec_for(tmp_path, record, FIT_M, 1.0)

    def no_fit(*args, **kwargs):
        raise AssertionError("the fit ran before the folder was refused")

    monkeypatch.setattr(fit_module, "fit", no_fit)
    line = refused(tmp_path, capsys, spec, out)
    assert "holds the output of `jibsway simulate`" in line
    assert sorted(p.name for p in out.iterdir()) == sorted(
        ["trajectory.csv", "jibsway-complete.json", LOCK_FILE]
    )


def test_the_folder_is_locked_while_the_fit_runs(tmp_path, capsys, monkeypatch):
    record = make_record(tmp_path, 21, duration=1.0, **{"plant.m": 1.3})
    spec = spec_for(tmp_path, record, FIT_M, 1.0, starts=1)
    out = tmp_path / "out"
    scenario = write(tmp_path / "quick.toml", "duration = 0.05\n")
    real_fit = fit_module.fit
    seen: dict[str, object] = {}

    def fit_with_a_rival(*args, **kwargs):
        # another process tries to write a run into the folder in the middle of the fit
        cmd = ["simulate", str(scenario), "--out", str(out), "-q", "--no-view"]
        proc = subprocess.run(
            [sys.executable, "-m", "jibsway.cli", *cmd],
            capture_output=True,
            text=True,
            timeout=600,
            env={**os.environ, "PYTHONWARNINGS": "ignore"},
        )
        seen["code"], seen["err"] = proc.returncode, proc.stderr
        return real_fit(*args, **kwargs)

    monkeypatch.setattr(fit_module, "fit", fit_with_a_rival)
    assert main(["identify", str(spec), "--out", str(out), "-q"]) == 0
    assert seen["code"] == 2, seen["err"]
    assert "being written by another jibsway command (`jibsway identify`" in str(seen["err"])
    assert (out / "identify.json").is_file() and not (out / "trajectory.csv").exists()


def test_a_record_name_that_makes_a_bad_file_name_is_refused_before_the_fit(
    tmp_path, capsys, monkeypatch
):
    record = write(tmp_path / "run:1.csv", GOOD)
    spec = spec_for(tmp_path, record, FIT_M, 1.0)

    def no_fit(*args, **kwargs):
        raise AssertionError("the fit ran before the name was refused")

    monkeypatch.setattr(fit_module, "fit", no_fit)
    line = refused(tmp_path, capsys, spec)
    assert "data.files:" in line and "simulated_run:1.csv" in line and "':'" in line


# --------------------------------------------------------------------------- record files


def test_a_field_over_the_csv_modules_limit_is_one_line(tmp_path, capsys):
    for size in (131_073, MAX_FIELD_CHARS + 1):
        text = GOOD.replace("0.26", "1" * size, 1)
        record = write(tmp_path / "rec.csv", text)
        line = refused(tmp_path, capsys, spec_for(tmp_path, record, FIT_M, 1.0))
        assert str(record) in line and "line 2" in line
        assert f"longer than {MAX_FIELD_CHARS} characters" in line


@pytest.mark.timeout(300)
def test_a_record_header_of_100000_columns_is_read_in_linear_work(tmp_path):
    # the duplicate-column check counted every name in the whole header: 20,000 columns
    # took 13 s, 100,000 would take several minutes; a bound for a hang, not a speed check
    extra = [f"c{i}" for i in range(100_000)]
    head = "t,T,Fx,Fl,alpha,x," + ",".join(extra)
    rows = ["0,0,0,-9.8,0.26,0.3,", "0.01,0,0,-9.8,0.26,0.3,", "0.02,0,0,-9.8,0.26,0.3,"]
    zeros = ",".join("0" for _ in extra)
    path = write(tmp_path / "wide.csv", "\n".join([head, *(r + zeros for r in rows)]) + "\n")
    rec = read_record(path)
    assert rec.values[0, 0] == 0.26
    with pytest.raises(InputError, match="c7: the column appears more than once"):
        read_record(write(tmp_path / "dup.csv", GOOD.replace("x\n", "x,c7,c7\n", 1)))


def test_a_field_at_the_limit_is_read(tmp_path):
    # leading zeros keep the number; the cell has exactly MAX_FIELD_CHARS characters
    cell = "0" * (MAX_FIELD_CHARS - 4) + "0.26"
    rec = read_record(write(tmp_path / "rec.csv", GOOD.replace("0.26", cell, 1)))
    assert rec.values[0, 0] == 0.26


def test_a_huge_sparse_record_is_refused_by_its_size_without_reading_it(tmp_path, capsys):
    record = tmp_path / "huge.csv"
    with record.open("wb") as fh:
        fh.write(GOOD.encode())
    os.truncate(record, 2 * 2**30)  # sparse: no disk, and no memory if never read
    assert record.stat().st_size > MAX_RECORD_BYTES
    spec = spec_for(tmp_path, record, FIT_M, 1.0)
    tracemalloc.start()
    try:
        line = refused(tmp_path, capsys, spec)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert str(record) in line and f"{2 * 2**30:,} bytes" in line
    assert f"at most {MAX_RECORD_BYTES:,}" in line
    assert peak < 50 * 2**20  # the file was not read


def test_a_utf8_byte_order_mark_is_read(tmp_path):
    plain = read_record(write(tmp_path / "a.csv", GOOD))
    path = tmp_path / "b.csv"
    path.write_bytes(b"\xef\xbb\xbf" + GOOD.encode())
    marked = read_record(path)
    assert marked.signals == plain.signals == ("alpha", "x")
    np.testing.assert_array_equal(marked.values, plain.values)
    np.testing.assert_array_equal(marked.t, plain.t)


@pytest.mark.parametrize(
    ("encoding", "words"),
    [
        ("utf-16", "is UTF-16 text"),
        ("utf-16-le", "UTF-16 or UTF-32"),
        ("utf-32", "is UTF-32 text"),
        ("latin-1", "line 1: byte 0xe9 is not UTF-8"),
    ],
)
def test_other_encodings_are_one_clear_line(tmp_path, capsys, encoding, words):
    record = tmp_path / "rec.csv"
    record.write_bytes(
        GOOD.replace("x\n", "x,température\n").replace("0.3\n", "0.3,20\n").encode(encoding)
    )
    line = refused(tmp_path, capsys, spec_for(tmp_path, record, FIT_M, 1.0))
    assert str(record) in line and words in line and "UTF-8" in line


def test_csv_errors_and_nul_bytes_are_one_line(tmp_path, capsys):
    for text, words in (
        (GOOD.replace("0.26", '"0.26', 1), "line"),  # an unclosed quote runs to the end
        (GOOD + "0.03,0,0,-9.8,0.2\x006,0.3\n", "line 5: a NUL byte"),
    ):
        record = write(tmp_path / "rec.csv", text)
        line = refused(tmp_path, capsys, spec_for(tmp_path, record, FIT_M, 1.0))
        assert str(record) in line and words in line


# --------------------------------------------------------------------------- failed replays


def test_a_record_that_cannot_be_replayed_is_refused_before_the_fit(tmp_path, capsys):
    text = GOOD + "1e7,0,0,-9.8,0.26,0.3\n"
    record = write(tmp_path / "rec.csv", text)
    line = refused(tmp_path, capsys, spec_for(tmp_path, record, FIT_M, 1.0, starts=1))
    assert str(tmp_path / "spec.toml") in line and "data.files:" in line
    assert "rec.csv cannot be replayed to its last sample at t = 1e+07 s" in line


def test_a_fit_whose_replays_all_fail_fails(tmp_path, capsys):
    # 100 kN on a 3.6 kg trolley: above 100 m/s within milliseconds, a diverged run that
    # stops, at every payload mass within the bounds; no replay reaches the record's end
    rows = ["t,T,Fx,Fl,alpha,x,l"]
    rows += [f"{k / 100:.2f},0,1e5,-9.8,0.2618,0.3,0.5" for k in range(301)]
    record = write(tmp_path / "rec.csv", "\n".join(rows) + "\n")
    spec = spec_for(tmp_path, record, FIT_M, 3.0, starts=1)
    line = refused(tmp_path, capsys, spec)
    assert str(spec) in line and "the replay of rec.csv at the fitted values stopped" in line


# --------------------------------------------------------------------------- the tests


def test_the_whiteness_test_on_known_sequences():
    # +1, -1, ... (20 values, mean 0): rho_1 = -19/20, rho_2 = 18/20, so with 2 lags
    # Q = 20 * 22 * (0.9025 / 19 + 0.81 / 18) = 40.7, and chi-square(2) has P(X > q) = e^(-q/2)
    q, lags, p = ljung_box(np.array([1.0, -1.0] * 10), lags=2)
    assert lags == 2 and q == pytest.approx(40.7, rel=1e-12)
    assert p == pytest.approx(math.exp(-40.7 / 2), rel=1e-9)
    # white noise: the p-values are uniform (5 % below 0.05, within 3 binomial sigmas);
    # a slowly varying error (AR(1), 0.5 per step) is always found
    rng = np.random.default_rng(0)
    ps = np.array([ljung_box(rng.normal(size=800))[2] for _ in range(1000)])
    assert abs(np.mean(ps < 0.05) - 0.05) < 3 * math.sqrt(0.05 * 0.95 / 1000)
    e = rng.normal(size=800)
    for k in range(1, e.size):
        e[k] += 0.5 * e[k - 1]
    assert ljung_box(e)[2] < 1e-6
    assert math.isnan(ljung_box(np.ones(100))[2])  # nothing to test


def test_the_noise_estimates_scatter_is_the_one_the_chi_square_test_allows_for():
    rng = np.random.default_rng(5)
    n = 600
    est = np.array([estimate_noise(rng.normal(0, 3e-4, n)) for _ in range(3000)])
    measured = n * np.var((est / 3e-4) ** 2)
    assert measured == pytest.approx(NOISE_ESTIMATE_VAR, rel=0.1)


def test_check_fit_calls_white_noise_of_the_right_size_adequate_and_other_residuals_not():
    rng = np.random.default_rng(2)
    names, sd = ("alpha", "x"), 2e-4
    slow = np.sin(np.arange(800) / 80)

    def share_adequate(scale: float, est: bool, trend: float = 0.0) -> float:
        """Of 200 fits: the residuals are the noise (times ``scale``) plus a slow error of
        ``trend`` noise levels, weighted by the true noise or by its estimate from the
        noisy samples, as a fit weights them."""
        calls = []
        for _ in range(200):
            residuals, levels = [], []
            for _ in names:
                e = rng.normal(0.0, sd, 800)
                level = estimate_noise(e) if est else sd
                residuals.append((scale * e + trend * sd * slow) / level)
                levels.append(level)
            calls.append(bool(check_fit(names, residuals, levels, (est, est), 2).adequate))
        return float(np.mean(calls))

    # a right model: at most about 2 % of fits are called inadequate
    assert share_adequate(1.0, False) >= 0.95
    assert share_adequate(1.0, True) >= 0.95
    # residuals 20 % larger than the given noise; a slow error of half a noise level
    assert share_adequate(1.2, False) == 0.0
    assert share_adequate(1.0, True, trend=0.5) == 0.0
    assert share_adequate(1.0, False, trend=0.5) == 0.0


# --------------------------------------------------------------------------- records

TRUE = {"plant.m": 1.3, "friction.alpha.f1": 2.5, "friction.x.f1": 3.2, "friction.l.f1": 1.6}
FIT4 = """
"friction.alpha.f1" = [0.5, 6.0]
"friction.x.f1" = [1.0, 10.0]
"friction.l.f1" = [0.5, 6.0]
"plant.m" = [0.3, 3.0]
"""


@pytest.mark.slow
def test_a_well_specified_record_is_an_adequate_fit(tmp_path, capsys, recwarn):
    record = make_record(tmp_path, 31, duration=3.0, **TRUE)
    spec = spec_for(tmp_path, record, FIT4, 3.0, starts=1)
    out = tmp_path / "out"
    assert main(["identify", str(spec), "--out", str(out)]) == 0
    assert "does not explain" not in capsys.readouterr().err
    block = json.loads((out / "identify.json").read_text())["fit"]
    assert block["adequate"] is True
    assert block["chi2_reduced"] == pytest.approx(1.0, abs=0.15)
    assert block["p_value"] > 0.01
    assert set(block["noise"]) == {"alpha", "x", "l", "theta1", "theta2"}
    assert set(block["noise_source"].values()) == {"estimated"}
    for name, sd in block["noise"].items():
        assert sd == pytest.approx(2e-4, rel=0.15), name
        assert block["residual_rms"][name] == pytest.approx(2e-4, rel=0.2), name
    assert "scaled by sqrt(chi2_reduced)" in block["stderr"]
    params = json.loads((out / "identify.json").read_text())["parameters"]
    assert all(p["stderr_reliable"] for p in params.values())


@pytest.mark.slow
def test_a_record_with_another_quadratic_friction_is_an_inadequate_fit(tmp_path, capsys):
    # the truth has f2 = 1.5 on every axis, the base (and so the fit) 0.5
    truth = {**TRUE, **{f"friction.{a}.f2": 1.5 for a in ("alpha", "x", "l")}}
    record = make_record(tmp_path, 32, duration=3.0, **truth)
    spec = spec_for(tmp_path, record, FIT4, 3.0, starts=1)
    with pytest.warns(JibswayWarning, match="does not explain the data") as caught:
        result = fit(load_spec(spec), workers=2)
    (w,) = caught
    assert "friction.alpha.f2" in str(w.message) and "friction.x.f2" in str(w.message)
    check = result.fit
    assert check.adequate is False and check.p_value < 1e-6
    assert check.misfits and set(check.misfits) <= {"alpha", "x", "l", "theta1", "theta2"}
    # the reason to say so: the values are further from the truth than their errors say
    worst = max(abs(e.value - TRUE[e.key]) / e.stderr for e in result.estimates)
    assert worst > 5
    assert not any(e.reliable for e in result.estimates)
    # the command line: one warning line, the block says why
    out = tmp_path / "out"
    assert main(["identify", str(spec), "--out", str(out), "-q"]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("jibsway: warning: the fitted model does not")
    doc = json.loads((out / "identify.json").read_text())
    assert doc["fit"]["adequate"] is False
    assert doc["fit"]["misfit"] and "friction.l.f2" in doc["fit"]["suggest_fitting"]
    assert "NOT the distance to the truth" in doc["fit"]["stderr"]
    assert not any(p["stderr_reliable"] for p in doc["parameters"].values())
