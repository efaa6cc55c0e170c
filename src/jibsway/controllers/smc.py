"""``smc``: the paper's comparison sliding mode controller (47).

``U_a = (Phi^T Phi)^-1 Phi^T (-Gamma + q_r_ddot - Theta e_dot - I S - H tanh(S))`` with the
fixed surface ``S = e_dot + Theta e``.  The paper gives ``Theta`` (the zeta values) but does
not restate ``I`` and ``H`` for it: (46)'s ``mu = 280`` and ``gamma = 80`` are used.  Like the
paper's, it has no friction, gravity or disturbance compensation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._jit import kernel
from .._validate import positive
from ..errors import InputError
from ..model.affine import affine_terms
from ..model.kernels import SHARED
from . import kinds
from .base import Controller
from .layout import IO_Q, IO_QD, IO_U, NOMINAL, P_NOM, P_NOM_END, KernelIo, ParamLayout
from .sliding import (
    N_SCRATCH,
    SC_CS,
    SC_E,
    SC_ED,
    SC_GAMMA,
    SC_H,
    SC_MINV,
    SC_RDD,
    SC_S,
    SC_V,
    SC_X,
    SCRATCH_FIELDS,
    pinv_apply,
    tracking_errors,
)

KERNEL_IO = KernelIo("smc", signals=[("S", 5, "sliding surface")], scratch=SCRATCH_FIELDS)
SIG_S = KERNEL_IO.sig["S"]
SCR = KERNEL_IO.scratch.start

LAYOUT = ParamLayout(
    NOMINAL,
    ("zeta", 5, "surface slopes Theta = diag(zeta)"),
    ("mu", 5, "reaching-law gains I"),
    ("gamma", 5, "reaching-law gains H"),
    owner="smc.cp",
)
P_ZETA = LAYOUT["zeta"]
P_MU = LAYOUT["mu"]
P_GAM = LAYOUT["gamma"]


@dataclass(frozen=True)
class SMC(Controller):
    """Sliding mode control (47) with a constant surface.

    Parameters
    ----------
    zeta
        ``Theta = diag(zeta)``: 0.8, 0.8, 0.9, 2.5, 2.9 as printed.
    mu, gamma
        ``I`` and ``H``; not restated for (47) in the paper, so (46)'s values.
    """

    kind = "smc"
    kind_id = kinds.SMC
    kernel = "smc_eval"
    zeta: tuple[float, ...] = (0.8, 0.8, 0.9, 2.5, 2.9)
    mu: tuple[float, ...] = (280.0,) * 5
    gamma: tuple[float, ...] = (80.0,) * 5

    def __post_init__(self) -> None:
        for name in ("zeta", "mu", "gamma"):
            v = tuple(getattr(self, name))
            if len(v) != 5:
                raise InputError(name, f"must have 5 entries, got {len(v)}")
            object.__setattr__(
                self, name, tuple(positive(f"{name}[{i}]", x) for i, x in enumerate(v))
            )

    @property
    def signal_names(self) -> tuple[str, ...]:
        return ("S_alpha", "S_x", "S_l", "S_theta1", "S_theta2")

    @property
    def n_scratch(self) -> int:
        return N_SCRATCH

    def fastest_rate(self) -> float:
        return max(self.mu)  # the reaching law -I S

    def params_array(self) -> np.ndarray:
        return LAYOUT.pack(
            nominal=self.nominal.to_array(), zeta=self.zeta, mu=self.mu, gamma=self.gamma
        )


@kernel
def smc_eval(cp: np.ndarray, io: np.ndarray, cm: np.ndarray) -> None:
    """Evaluate on ``io``; ``cm`` (3, 5, 5) is matrix scratch (no reshape of ``io`` per call)."""
    sc = io[SCR : SCR + N_SCRATCH]
    M = cm[0]
    Minv = sc[SC_MINV : SC_MINV + 25]
    gam = sc[SC_GAMMA : SC_GAMMA + 5]
    e = sc[SC_E : SC_E + 5]
    ed = sc[SC_ED : SC_ED + 5]
    S = sc[SC_S : SC_S + 5]
    v = sc[SC_V : SC_V + 5]
    rdd = sc[SC_RDD : SC_RDD + 5]
    x = sc[SC_X : SC_X + 3]
    tracking_errors(io, e, ed, rdd)
    affine_terms(
        io[IO_Q : IO_Q + 5],
        io[IO_QD : IO_QD + 5],
        cp[P_NOM:P_NOM_END],
        M,
        Minv,
        sc[SC_H : SC_H + 5],
        gam,
        sc[SC_CS : SC_CS + 2],
        cm[SHARED],
    )
    for i in range(5):
        zeta = cp[P_ZETA + i]
        S[i] = ed[i] + zeta * e[i]
        # (47)
        v[i] = -gam[i] + rdd[i] - zeta * ed[i] - cp[P_MU + i] * S[i] - cp[P_GAM + i] * np.tanh(S[i])
    pinv_apply(Minv, v, x)
    for j in range(3):
        io[IO_U + j] = x[j]
    for i in range(5):
        io[SIG_S + i] = S[i]
