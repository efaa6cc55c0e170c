"""The one declaration class of float-array layouts (model/layout.py): its addresses, its
refusals, and the plants' and controllers' layouts built with it."""

from __future__ import annotations

import math

import pytest

from jibsway.controllers import layout as controllers_layout
from jibsway.model import plants, rigging
from jibsway.model.layout import Layout


def test_a_layout_computes_addresses_from_shapes_and_refuses_bad_fields():
    layout = Layout("owner", ("a", 2), ("m", (3, 4), "a matrix"), ("b", 1), start=10)
    assert (layout["a"], layout["m"], layout["b"]) == (10, 12, 24)
    assert (layout.size, layout.end) == (15, 25)
    assert layout.slot("m") == slice(12, 24)
    assert layout.table()[1] == ("owner.m", 12, (3, 4), "a matrix")
    assert layout.shifted("copy", 0)["b"] == 14
    assert "m" in layout and "z" not in layout
    with pytest.raises(ValueError, match="repeated"):
        Layout("owner", ("a", 2), ("a", 1))
    with pytest.raises(ValueError, match="empty"):
        Layout("owner", ("a", (3, 0)))
    with pytest.raises(ValueError, match="empty"):
        Layout("owner", ("a", 0))


def test_the_controllers_layout_is_the_model_layers_class():
    # one class: the controllers' old public names are the model layer's objects
    assert controllers_layout.Layout is Layout
    assert isinstance(controllers_layout.IO, Layout)
    assert isinstance(plants.HOOK_SCRATCH, Layout)


def test_the_plant_addresses_are_those_the_compiled_plants_were_built_on():
    """The computed addresses equal the ones counted by hand from the fields' sizes (the
    elastic rope's and the hook's kernels and the engine's workspace read them)."""
    assert (plants.P_R, plants.P_RD, plants.N_ELASTIC_STATES) == (0, 1, 2)
    hook = (plants.P_PHI1, plants.P_PHI2, plants.P_PHI1D, plants.P_PHI2D)
    assert (*hook, plants.N_HOOK_STATES) == (0, 1, 2, 3, 4)
    rope = (plants.R_EA, plants.R_ZETA, plants.R_DRUM, plants.R_RMIN, plants.R_HOOK)
    assert (*rope, plants.R_SLING, plants.N_ROPE_PARAMS) == (0, 1, 2, 3, 4, 5, 6)
    assert (plants.S_XP, plants.S_UP, plants.S_TD, plants.N_ELASTIC_SCRATCH) == (0, 10, 13, 18)
    # p 6, q 7, qd 7, tau 7, rhs 7, qdd 7, M 7x7, L 7x7, J 3x7, Jh 3x5, fric 3
    scratch = (rigging.S_P, rigging.S_Q, rigging.S_QD, rigging.S_TAU, rigging.S_RHS)
    scratch += (rigging.S_QDD, rigging.S_M, rigging.S_L, rigging.S_J, rigging.S_JH)
    scratch += (rigging.S_FRIC,)
    assert scratch == (0, 6, 13, 20, 27, 34, 41, 90, 139, 160, 175)
    assert plants.N_HOOK_SCRATCH == rigging.N_SCRATCH == 178
    assert plants.HOOK_SCRATCH.shapes["M"] == (7, 7)
    assert plants.state_names(plants.PLANT_HOOK) == ("phi1", "phi2", "phi1_dot", "phi2_dot")


def test_the_drive_table_and_the_carry_are_laid_out_by_name():
    """The engine's drive table and carry: addresses counted by hand from the fields
    (15 one-float columns; five 3-wide carry parts; the carry's u_prev 3, t_prev 1, u_hold 3,
    u_cmd 3), and a drive written into its row by name: every value where its name says,
    computed here from the drive's own keys."""
    from jibsway.engine import contract
    from jibsway.model import drives
    from jibsway.model.devices import Actuator

    assert (drives.A_MAX, drives.A_RATE, drives.A_MODE, drives.A_INERTIA) == (0, 1, 2, 3)
    assert (drives.A_BDAMP, drives.N_ACT) == (14, 15)
    carry = (drives.D_RAMPED, drives.D_INTEG, drives.D_TORQUE, drives.D_BRAKE, drives.D_LOCK)
    assert (*carry, drives.N_DRIVE_CARRY) == (0, 3, 6, 9, 12, 15)
    engine = (contract.C_UPREV, contract.C_TPREV, contract.C_UHOLD, contract.C_UCMD)
    assert (*engine, contract.C_SIG) == (0, 3, 4, 7, 10)

    hoist = drives.Drive(
        axis="l", mode="speed", rotor_inertia=0.3, gear_ratio=24.0, radius=0.3,
        efficiency=0.9, torque_max=200.0, speed_max=250.0, kp=4.0, ki=20.0, ramp=0.5,
        brake_torque=300.0, brake_speed=1.0, brake_stiffness=5e4, brake_damping=7.0,
    )  # fmt: skip
    table = Actuator(
        max_abs=(1.0, 2.0, math.inf), max_rate=(4.0, 5.0, math.inf), drives=(None, None, hoist)
    )
    row = table.to_array()[2]
    want = {
        drives.A_MAX: math.inf, drives.A_RATE: math.inf, drives.A_MODE: drives.MODE_SPEED,
        drives.A_INERTIA: 0.3 * (24.0 / 0.3) ** 2, drives.A_K: 80.0, drives.A_ETA: 0.9,
        drives.A_TMAX: 200.0, drives.A_WMAX: 250.0, drives.A_KP: 4.0, drives.A_KI: 20.0,
        drives.A_RAMP: 0.5, drives.A_BRAKE: 300.0, drives.A_BSPEED: 1.0,
        drives.A_BSTIFF: 5e4, drives.A_BDAMP: 7.0,
    }  # fmt: skip
    assert {i: float(row[i]) for i in range(drives.N_ACT)} == pytest.approx(want, rel=1e-15)
    assert not table.to_array()[0, drives.A_MODE :].any()  # an ideal source: zeros
