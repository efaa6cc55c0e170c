"""Compiled dispatch from a controller's ``kind_id`` to its kernel.

Generated from the kinds' declarations by :func:`jibsway.controllers.registry.dispatch_source`
(``python -m jibsway.controllers.registry`` writes it; a test checks it is current): do not
edit.  The engine calls only :func:`controller_eval`.

A ``kind`` of ``RESIDUAL_OFFSET + k`` evaluates kind ``k`` and adds the last three entries
of ``cp`` to its output (:mod:`jibsway.controllers.residual`): one branch after the
base kernels rather than a second copy of each, so the engine compiles no more kernels.
"""

from __future__ import annotations

import numpy as np

from .._jit import kernel
from ..model.kernels import SHARED
from . import kinds
from .asrc import asrc_eval
from .gslqi import gslqi_eval
from .hosted import host_eval
from .hsmc import hsmc_eval
from .kinds import RESIDUAL_OFFSET
from .layout import IO_U
from .lqi import lqi_eval
from .lqr import lqr_eval
from .none import none_eval
from .operator import operator_eval
from .pd import pd_eval
from .rasmc import rasmc_variant_eval
from .replay import replay_eval
from .smc import smc_eval

DISPATCHED = (
    kinds.REPLAY,
    kinds.PD,
    kinds.RASMC,
    kinds.SMC,
    kinds.LQR,
    kinds.ASRC,
    kinds.HSMC,
    kinds.LQI,
    kinds.MPC,
    kinds.PYTHON,
    kinds.GSLQI,
    kinds.OPERATOR,
    kinds.NONE,
)
"""The kind ids with a branch in :func:`controller_eval`."""


@kernel
def controller_eval(kind: int, cp: np.ndarray, io: np.ndarray, cm: np.ndarray) -> None:
    """Evaluate controller ``kind`` (:mod:`jibsway.controllers.kinds`) on its ``io`` array
    (see :mod:`jibsway.controllers.base`); ``cm`` is (3, 5, 5) matrix scratch
    (``jibsway.model.kernels.matrix_scratch``)."""
    if cm.shape[0] <= SHARED or cm.shape[1] < 5 or cm.shape[2] < 5:
        # the kernels index cm without bounds checks: a short one would be written past
        raise ValueError("cm must be matrix_scratch(): (3, 5, 5)")
    base = kind - RESIDUAL_OFFSET if kind >= RESIDUAL_OFFSET else kind
    if base == kinds.REPLAY:
        replay_eval(cp, io)
    elif base == kinds.PD:
        pd_eval(cp, io, cm)
    elif base == kinds.RASMC:
        rasmc_variant_eval(cp, io, cm)
    elif base == kinds.SMC:
        smc_eval(cp, io, cm)
    elif base == kinds.LQR:
        lqr_eval(cp, io)
    elif base == kinds.ASRC:
        asrc_eval(cp, io)
    elif base == kinds.HSMC:
        hsmc_eval(cp, io, cm)
    elif base == kinds.LQI:
        lqi_eval(cp, io)
    elif base == kinds.MPC or base == kinds.PYTHON:
        host_eval(cp, io)
    elif base == kinds.GSLQI:
        gslqi_eval(cp, io)
    elif base == kinds.OPERATOR:
        operator_eval(cp, io)
    elif base == kinds.NONE:
        none_eval(cp, io)
    else:  # a kind this file has no branch for: regenerate it
        for i in range(3):
            io[IO_U + i] = np.nan
    if kind >= RESIDUAL_OFFSET:
        n = cp.shape[0]
        for i in range(3):
            io[IO_U + i] += cp[n - 3 + i]
