"""Every shipped scenario gives the numbers recorded in ``tests/golden/outputs.npz``.

The record was made before the engine's next redesign, by ``tests/golden/record.py``.  A
case is checked bit for bit (SHA-256 of the full state, input, controller-state and signal
arrays), and its status, message and length exactly.  A change that alters the scalar
arithmetic on purpose must say so here: list the case in ``TOLERANT`` with the relative
tolerance and the reason; it is then compared sample by sample on the recorded decimated
trajectory and the last sample instead.
"""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

HERE = Path(__file__).resolve().parent
_spec = importlib.util.spec_from_file_location("golden_record", HERE / "golden" / "record.py")
assert _spec is not None and _spec.loader is not None
record = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(record)

STORE = np.load(HERE / "golden" / "outputs.npz")
META: dict[str, dict] = json.loads(bytes(STORE["__meta__"]).decode())

# case name -> (relative tolerance, why the arithmetic changed); empty: everything exact
TOLERANT: dict[str, tuple[float, str]] = {}

# Not the engine's arithmetic but the machine's: these cases' numbers go through LAPACK
# (scipy.linalg's Riccati solver for the LQR and LQI gains, the MPC's prediction matrices)
# or numpy's vectorized loops (the error norms of scipy's DOP853), whose OpenBLAS and SIMD
# kernels are picked per CPU.  On the AMD Zen 5 this project's machines became in 2026-12,
# the gains differ from the recording machine's in the last bits, and the closed loop
# carries that on: measured, at most 7e-15 (lqr), 3e-9 (lqi, with delay), 9e-11 (mpc)
# and 2e-13 (dop853) in |got - record| / (1 + |record|).  The tolerances keep 30x or more.
_PLATFORM = {"lqr": 1e-12, "lqi": 1e-7, "mpc": 1e-8, "rasmc-dop853": 1e-11}
for _name in META:
    _case = _name.rsplit("/", 1)[1]
    if _case in _PLATFORM:
        TOLERANT[_name] = (_PLATFORM[_case], "LAPACK and numpy's SIMD kernels differ per CPU")


def test_the_record_covers_every_shipped_scenario():
    recorded = {m["path"] for m in META.values()}
    expected = {path for _, path, _ in record.cases()}
    assert recorded == expected
    assert len(META) == len(record.cases())


def test_naming_the_published_variant_changes_nothing():
    for fig in ("fig2", "fig6", "fig7"):
        explicit = META[f"paper/{fig}/rasmc-published"]["sha256"]
        assert explicit == META[f"paper/{fig}/rasmc"]["sha256"]


@pytest.mark.parametrize("name", sorted(META))
def test_shipped_scenario_gives_the_recorded_numbers(name):
    meta = META[name]
    result = record.run(meta["path"], meta["sets"])
    assert result.status.value == meta["status"]
    assert result.message == meta["message"]
    assert result.t.size == meta["samples"]
    if name not in TOLERANT:
        got = record.digest(result)
        if got != meta["sha256"]:
            worst = _worst_relative_difference(name, result)
            pytest.fail(
                f"{name}: output differs from the record (largest relative difference {worst:.3g})"
            )
        return
    rtol, _why = TOLERANT[name]
    for key, a in record.arrays(result).items():
        np.testing.assert_allclose(a[-1], STORE[f"{name}|{key}|last"], rtol=rtol, atol=rtol)
        np.testing.assert_allclose(
            a[:: record.DECIMATE], STORE[f"{name}|{key}|every"], rtol=rtol, atol=rtol
        )


def _worst_relative_difference(name: str, result) -> float:
    worst = 0.0
    for key, a in record.arrays(result).items():
        ref = STORE[f"{name}|{key}|every"]
        got = a[:: record.DECIMATE]
        if got.shape != ref.shape:
            return float("inf")
        scale = np.maximum(np.abs(ref), 1e-12)
        if got.size:
            worst = max(worst, float(np.max(np.abs(got - ref) / scale)))
    return worst
