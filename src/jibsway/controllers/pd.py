"""``pd``: PD tracking of the three actuated axes plus gravity compensation on the hoist.

A smoke controller: ``u_i = -kp_i e_i - kd_i e_i_dot`` with ``e = q - r(t)`` and, on the
hoist, ``Fl += -m_hat g cos(theta1) cos(theta2)`` (the force that holds the payload, with
the nominal mass).  It does nothing about swing.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._jit import kernel
from .._validate import boolean, nonnegative
from ..errors import InputError
from ..model.kernels import SHARED, shared_sincos
from . import kinds
from .base import Controller, pd_pole_rate
from .layout import IO_Q, IO_QD, IO_R, IO_RD, IO_U, NOMINAL, P_NOM_G, P_NOM_M, KernelIo, ParamLayout

LAYOUT = ParamLayout(
    NOMINAL,
    ("kp", 3, "proportional gains (alpha, x, l) [N m/rad, N/m, N/m]"),
    ("kd", 3, "derivative gains (alpha, x, l) [N m s/rad, N s/m, N s/m]"),
    ("gravity_compensation", 1, "1.0: add -m g cos(theta1) cos(theta2) to Fl"),
    owner="pd.cp",
)
P_KP = LAYOUT["kp"]
P_KD = LAYOUT["kd"]
P_GRAVITY = LAYOUT["gravity_compensation"]
KERNEL_IO = KernelIo("pd", signals=[("e", 3, "position errors q - r (alpha, x, l)")])
SIG_E = KERNEL_IO.sig["e"]


@dataclass(frozen=True)
class PDController(Controller):
    """PD gains per actuated axis ``(alpha, x, l)``.

    Parameters
    ----------
    kp
        Proportional gains: N m/rad, N/m, N/m.
    kd
        Derivative gains: N m s/rad, N s/m, N s/m.
    gravity_compensation
        Add ``-m_hat g cos(theta1) cos(theta2)`` to ``Fl``.

    Notes
    -----
    The defaults give damping ratios of about 0.75 on the three axes with the paper's
    Table 1 (jib inertia about 9.7 kg m^2 at x = 0.8 m, trolley plus payload 4.6 kg,
    payload 1 kg), before friction adds its own damping.
    """

    kind = "pd"
    kind_id = kinds.PD
    kernel = "pd_eval"
    kp: tuple[float, float, float] = (40.0, 40.0, 40.0)
    kd: tuple[float, float, float] = (30.0, 20.0, 10.0)
    gravity_compensation: bool = True

    def __post_init__(self) -> None:
        for name in ("kp", "kd"):
            v = tuple(getattr(self, name))
            if len(v) != 3:
                raise InputError(name, f"must have 3 entries (alpha, x, l), got {len(v)}")
            object.__setattr__(
                self, name, tuple(nonnegative(f"{name}[{i}]", x) for i, x in enumerate(v))
            )
        boolean("gravity_compensation", self.gravity_compensation)

    @property
    def signal_names(self) -> tuple[str, ...]:
        return ("e_alpha", "e_x", "e_l")

    def fastest_rate(self) -> float:
        n = self.nominal
        return pd_pole_rate(self.kp, self.kd, (n.J0, n.Mt + n.m, n.m))

    def params_array(self) -> np.ndarray:
        return LAYOUT.pack(
            nominal=self.nominal.to_array(),
            kp=self.kp,
            kd=self.kd,
            gravity_compensation=float(self.gravity_compensation),
        )


@kernel
def pd_eval(cp: np.ndarray, io: np.ndarray, cm: np.ndarray) -> None:
    for i in range(3):
        e = io[IO_Q + i] - io[IO_R + i]
        ed = io[IO_QD + i] - io[IO_RD + i]
        io[IO_U + i] = -cp[P_KP + i] * e - cp[P_KD + i] * ed
        io[SIG_E + i] = e
    if cp[P_GRAVITY] != 0.0:  # m g C1 C2 with the nominal m and g
        m_g = cp[P_NOM_M] * cp[P_NOM_G]
        table = cm[SHARED]  # the plant's cosines of the same angles (model/kernels.py)
        c1 = shared_sincos(io[IO_Q + 3], table, 0)[1]
        c2 = shared_sincos(io[IO_Q + 4], table, 1)[1]
        io[IO_U + 2] -= m_g * c1 * c2
