"""``asrc``: the paper's third comparison controller, an adaptive regulation control (51)-(53).

A regulation law: errors are taken to the final target ``q_d``, not to the reference
trajectory.  Friction is compensated adaptively with ``eta^T omega_hat``; the payload weight
``m_p g`` uses the nominal mass.  The paper gives every gain but ``epsilon_alpha`` and
``epsilon_x``; they default to the plant's default friction epsilon, 0.01.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .._jit import kernel
from .._validate import positive
from ..errors import InputError
from ..model.params import PlantParams
from . import kinds
from .base import Controller, pd_pole_rate
from .layout import IO_Q, IO_QD, IO_U, NOMINAL, KernelIo, ParamLayout

PAPER_TARGET = (math.radians(45.0), 0.8, 1.0)
STATE = (
    ("omega_alpha", 2, "friction estimates of the slew"),
    ("omega_x", 2, "friction estimates of the trolley"),
    ("omega_l", 1, "friction estimate of the hoist"),
)
KERNEL_IO = KernelIo("asrc", state=STATE, signals=[("z", 5, "the internal state")])
NZ = KERNEL_IO.nz
Z0 = KERNEL_IO.z.start
ZD_A = KERNEL_IO.dz["omega_alpha"]
ZD_X = KERNEL_IO.dz["omega_x"]
ZD_L = KERNEL_IO.dz["omega_l"]
SIG_Z = KERNEL_IO.sig["z"]
LAYOUT = ParamLayout(
    NOMINAL,
    ("kp", 3),
    ("kd", 3),
    ("k_swing", 3),
    ("Gamma_alpha", 2),
    ("Gamma_x", 2),
    ("Gamma_l", 1),
    ("epsilon", 2),  # epsilon_alpha, epsilon_x
    ("target", 3),  # alpha_d, x_d, l_d
    ("mg", 1),  # m_p g of the nominal model
)
P_KP = LAYOUT["kp"]
P_KD = LAYOUT["kd"]
P_KSW = LAYOUT["k_swing"]
P_GA = LAYOUT["Gamma_alpha"]
P_GX = LAYOUT["Gamma_x"]
P_GL = LAYOUT["Gamma_l"]
P_EPS = LAYOUT["epsilon"]
P_TARGET = LAYOUT["target"]
P_MG = LAYOUT["mg"]


@dataclass(frozen=True)
class ASRC(Controller):
    """Adaptive regulation control (51)-(53) with the gains printed after (53).

    Parameters
    ----------
    kp, kd
        Proportional and damping gains per axis (alpha, x, l): (6, 6, 12) and (15, 15, 18).
    k_swing
        Swing-coupled damping ``k_alpha, k_x, k_l``: (200, 200, 200).
    Gamma_alpha, Gamma_x, Gamma_l
        Adaptation gains: diag(5, 5), diag(2, 2), 1.5.
    epsilon_alpha, epsilon_x
        ``tanh`` scales of ``eta`` (not given): 0.01.
    target
        ``(alpha_d, x_d, l_d)`` [rad, m, m]; default: the scenario's target.

    Notes
    -----
    The adaptive estimates start at ``omega_hat(0) = 0`` (the paper does not say).
    """

    kind = "asrc"
    kind_id = kinds.ASRC
    kernel = "asrc_eval"
    kp: tuple[float, ...] = (6.0, 6.0, 12.0)
    kd: tuple[float, ...] = (15.0, 15.0, 18.0)
    k_swing: tuple[float, ...] = (200.0, 200.0, 200.0)
    Gamma_alpha: tuple[float, ...] = (5.0, 5.0)
    Gamma_x: tuple[float, ...] = (2.0, 2.0)
    Gamma_l: float = 1.5
    epsilon_alpha: float = 0.01
    epsilon_x: float = 0.01
    target: tuple[float, ...] = PAPER_TARGET

    def __post_init__(self) -> None:
        for name, n in (
            ("kp", 3),
            ("kd", 3),
            ("k_swing", 3),
            ("Gamma_alpha", 2),
            ("Gamma_x", 2),
            ("target", 3),
        ):
            v = tuple(float(x) if not isinstance(x, bool) else x for x in getattr(self, name))
            if len(v) != n:
                raise InputError(name, f"must have {n} entries, got {len(v)}")
            if name != "target":
                v = tuple(positive(f"{name}[{i}]", x) for i, x in enumerate(v))
            object.__setattr__(self, name, v)
        for name in ("Gamma_l", "epsilon_alpha", "epsilon_x"):
            object.__setattr__(self, name, positive(name, getattr(self, name)))

    @classmethod
    def _build(
        cls,
        kwargs: dict[str, Any],
        nominal: PlantParams,
        base_dir: Path | None,
        target: np.ndarray | None,
    ) -> Controller:
        if "target" not in kwargs and target is not None:
            kwargs = {**kwargs, "target": tuple(float(v) for v in target)}
        return cls(nominal=nominal, **kwargs)

    @property
    def state_names(self) -> tuple[str, ...]:
        return ("omega_alpha1", "omega_alpha2", "omega_x1", "omega_x2", "omega_l")

    def fastest_rate(self) -> float:
        n = self.nominal
        return pd_pole_rate(self.kp, self.kd, (n.J0, n.Mt + n.m, n.m))

    @property
    def signal_names(self) -> tuple[str, ...]:
        return self.state_names

    def params_array(self) -> np.ndarray:
        return LAYOUT.pack(
            nominal=self.nominal.to_array(),
            kp=self.kp,
            kd=self.kd,
            k_swing=self.k_swing,
            Gamma_alpha=self.Gamma_alpha,
            Gamma_x=self.Gamma_x,
            Gamma_l=self.Gamma_l,
            epsilon=(self.epsilon_alpha, self.epsilon_x),
            target=self.target,
            mg=self.nominal.m * self.nominal.g,
        )


@kernel
def asrc_eval(cp: np.ndarray, io: np.ndarray) -> None:
    a_dot = io[IO_QD]
    x_dot = io[IO_QD + 1]
    l_dot = io[IO_QD + 2]
    swing = io[IO_QD + 3] ** 2 + io[IO_QD + 4] ** 2  # theta1_dot^2 + theta2_dot^2
    eta_a1 = math.tanh(a_dot / cp[P_EPS])
    eta_a2 = abs(a_dot) * a_dot
    eta_x1 = math.tanh(x_dot / cp[P_EPS + 1])
    eta_x2 = abs(x_dot) * x_dot
    w = io[Z0 : Z0 + NZ]
    # (51)
    io[IO_U + 0] = (
        -cp[P_KP] * (io[IO_Q] - cp[P_TARGET])
        - cp[P_KD] * a_dot
        + eta_a1 * w[0]
        + eta_a2 * w[1]
        - cp[P_KSW] * swing * a_dot
    )
    # (52)
    io[IO_U + 1] = (
        -cp[P_KP + 1] * (io[IO_Q + 1] - cp[P_TARGET + 1])
        - cp[P_KD + 1] * x_dot
        + eta_x1 * w[2]
        + eta_x2 * w[3]
        - cp[P_KSW + 1] * swing * x_dot
    )
    # (53)
    io[IO_U + 2] = (
        -cp[P_KP + 2] * (io[IO_Q + 2] - cp[P_TARGET + 2])
        - cp[P_KD + 2] * l_dot
        - cp[P_MG]
        + l_dot * w[4]
        - cp[P_KSW + 2] * swing * l_dot
    )
    # adaptation: omega_dot = -Gamma eta qd
    io[ZD_A] = -cp[P_GA] * eta_a1 * a_dot
    io[ZD_A + 1] = -cp[P_GA + 1] * eta_a2 * a_dot
    io[ZD_X] = -cp[P_GX] * eta_x1 * x_dot
    io[ZD_X + 1] = -cp[P_GX + 1] * eta_x2 * x_dot
    io[ZD_L] = -cp[P_GL] * l_dot * l_dot
    for i in range(NZ):
        io[SIG_Z + i] = w[i]
