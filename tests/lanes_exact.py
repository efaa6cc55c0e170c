"""Run with ``JIBSWAY_LANES_EXACT=1``: the lane engine built with the C library's sin,
cos, tanh and exp repeats the scalar kernel's arithmetic to the bit.

    JIBSWAY_LANES_EXACT=1 python tests/lanes_exact.py                 # every form and kind
    JIBSWAY_LANES_EXACT=1 python tests/lanes_exact.py --one-per-form  # what the suite runs

The flag is read when the lanes are compiled, so the build is a process of its own, with
its own cache folder for the lanes (``_jit.LANE_MODULES``): each lane entry it meets
compiles there, while the scalar engine, which the flag does not change, is the plain
build's.  The flag changes the sin, cos, tanh and exp of the stages, the plant and the
controllers' lane code.  The full check builds ten entries: both SIMD controllers (pd,
rasmc) in their lean and full stages, the generic path of smc, lqi, hsmc and rasmc
(rasmc under every effect), and pd's generic path on the elastic rope and the hook plant
(tests/test_lanes_plants.py).  ``--one-per-form`` builds four, one per way the lanes compute
a controller: the hand-written SIMD form of rasmc (lean and full stages, its failing runs
too; its controller has a tanh, pd's none), the generated lane form of lqi (the generated
kind of the full check on the rigid rope) and the scalar controller called lane by lane
(rasmc, under every effect).  What it leaves out: pd's SIMD form, smc and hsmc lane by
lane, whose entries are rasmc's lane-by-lane code under another name, calling the scalar
controller the flag does not change, and the plants.

tests/test_lanes.py starts this with ``--one-per-form`` and checks that it prints ``ok``
after each check.
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from jibsway.engine import lanes

if not lanes.EXACT:
    raise SystemExit("set JIBSWAY_LANES_EXACT=1")

import test_lanes
import test_lanes_kinds
import test_lanes_plants

one_per_form = sys.argv[1:] == ["--one-per-form"]
if sys.argv[1:] and not one_per_form:
    raise SystemExit("usage: lanes_exact.py [--one-per-form]")
simd = ("rasmc",) if one_per_form else ("rasmc", "pd")
generic = ("lqi",) if one_per_form else ("smc", "lqi", "hsmc")

test_lanes.check_exact_lanes_are_the_scalar_kernel_to_the_bit(simd)
print("exact-bits ok", flush=True)
test_lanes.check_exact_failing_lanes_stop_as_the_scalar_kernel(simd)
print("exact-failing ok", flush=True)
test_lanes.check_exact_noise_in_lanes_is_the_scalar_kernel_to_the_bit()
print("exact-noise ok", flush=True)
test_lanes_kinds.check_exact_generic_lanes_are_the_scalar_kernel_to_the_bit(generic)
print("exact-generic ok", flush=True)
if not one_per_form:  # pd's generated lane form on the plants with states of their own
    test_lanes_plants.check_exact_plant_lanes_are_the_scalar_kernel_to_the_bit()
    print("exact-plants ok", flush=True)
