"""Run with ``JIBSWAY_LANES_EXACT=1``: the lane engine built with the C library's sin,
cos, tanh and exp repeats the scalar kernel's arithmetic to the bit.

tests/test_lanes.py starts this in a process of its own (the flag is read when the lanes
are compiled), and checks that it prints ``ok`` after each check.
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

test_lanes.check_exact_lanes_are_the_scalar_kernel_to_the_bit()
print("exact-bits ok", flush=True)
test_lanes.check_exact_failing_lanes_stop_as_the_scalar_kernel()
print("exact-failing ok", flush=True)
test_lanes_kinds.check_exact_generic_lanes_are_the_scalar_kernel_to_the_bit()
print("exact-generic ok", flush=True)
