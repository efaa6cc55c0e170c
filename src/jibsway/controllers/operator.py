"""``operator``: an operator's joystick speeds to speed-mode drives, with an anti-sway assist.

The command of each axis is the reference's speed ``r_dot`` (the operator's joystick, see
the reference's ``profile``; a reference shaper on it is the shaping assist), meant for
drives in ``mode = "speed"`` (:mod:`jibsway.model.drives`).  With ``sway_damping``
``zeta > 0`` a sway feedback joins the trolley's and the slew's speed commands, as
industrial anti-sway systems add theirs::

    v_x     = r_dot_x     + 2 zeta sqrt(g l) theta1
    v_alpha = r_dot_alpha + 2 zeta sqrt(g l) theta2 / max(x, x_min)

With a stiff speed loop (``x_dot`` follows ``v_x``) the swing obeys
``theta1'' = -(g / l) theta1 - x'' / l``, and ``x'' = 2 zeta sqrt(g l) theta1'``
gives ``theta1'' + 2 zeta omega theta1' + omega^2 theta1 = 0`` with
``omega = sqrt(g / l)``: damping ratio ``zeta`` at every rope length (the same for the
tangential swing ``theta2`` at radius ``x``).  The hoist's command is its speed alone.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._jit import kernel
from .._validate import nonnegative, positive
from . import kinds
from .base import Controller
from .layout import IO_Q, IO_RD, IO_U, NOMINAL, P_NOM_G, KernelIo, ParamLayout

LAYOUT = ParamLayout(
    NOMINAL,
    ("sway_damping", 1, "damping ratio the sway feedback adds (0: none)"),
    ("x_min", 1, "smallest radius the slew's feedback divides by [m]"),
    owner="operator.cp",
)
P_ZETA = LAYOUT["sway_damping"]
P_XMIN = LAYOUT["x_min"]
KERNEL_IO = KernelIo("operator", signals=[("assist", 2, "sway feedback on (alpha, x) speeds")])
SIG_ASSIST = KERNEL_IO.sig["assist"]


@dataclass(frozen=True)
class OperatorController(Controller):
    """Joystick speeds ``r_dot`` as speed commands, plus a sway feedback (see the module).

    Parameters
    ----------
    sway_damping
        Damping ratio ``zeta`` >= 0 the assist adds to the swing (0: the operator alone).
    x_min
        Smallest radius [m] > 0 the slew's feedback divides by.
    """

    kind = "operator"
    kind_id = kinds.OPERATOR
    kernel = "operator_eval"
    sway_damping: float = 0.0
    x_min: float = 0.1

    def __post_init__(self) -> None:
        object.__setattr__(self, "sway_damping", nonnegative("sway_damping", self.sway_damping))
        object.__setattr__(self, "x_min", positive("x_min", self.x_min))

    @property
    def signal_names(self) -> tuple[str, ...]:
        return ("assist_alpha", "assist_x")

    def params_array(self) -> np.ndarray:
        return LAYOUT.pack(
            nominal=self.nominal.to_array(), sway_damping=self.sway_damping, x_min=self.x_min
        )


@kernel
def operator_eval(cp: np.ndarray, io: np.ndarray) -> None:
    zeta = cp[P_ZETA]
    gain = 0.0
    if zeta != 0.0:
        gain = 2.0 * zeta * math.sqrt(cp[P_NOM_G] * max(io[IO_Q + 2], 0.0))
    va = gain * io[IO_Q + 4] / max(io[IO_Q + 1], cp[P_XMIN])
    vx = gain * io[IO_Q + 3]
    io[IO_U] = io[IO_RD] + va
    io[IO_U + 1] = io[IO_RD + 1] + vx
    io[IO_U + 2] = io[IO_RD + 2]
    io[SIG_ASSIST] = va
    io[SIG_ASSIST + 1] = vx
