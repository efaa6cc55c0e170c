"""The one list of controller kind ids.

Every controller class takes its ``kind_id`` from here, the compiled dispatch
(:func:`jibsway.controllers.dispatch.controller_eval`) branches on these names, and
``tests/test_contract.py`` checks that the registry, the dispatch and the docs agree.

====  ============  ==============================================================
id    kind          kernel
====  ============  ==============================================================
0     ``none``      :func:`~jibsway.controllers.none.none_eval`
1     ``replay``    :func:`~jibsway.controllers.replay.replay_eval`
2     ``pd``        :func:`~jibsway.controllers.pd.pd_eval`
3     ``rasmc``     :func:`~jibsway.controllers.rasmc.rasmc_eval` (or the consistent variant)
4     ``smc``       :func:`~jibsway.controllers.smc.smc_eval`
5     ``lqr``       :func:`~jibsway.controllers.lqr.lqr_eval`
6     ``asrc``      :func:`~jibsway.controllers.asrc.asrc_eval`
7     ``hsmc``      :func:`~jibsway.controllers.hsmc.hsmc_eval`
8     ``lqi``       :func:`~jibsway.controllers.lqi.lqi_eval`
9     ``mpc``       host controller: :func:`~jibsway.controllers.hosted.host_eval`
10    ``python``    host controller: :func:`~jibsway.controllers.hosted.host_eval`
11    ``numba``     compiled into a copy of the loop (:mod:`jibsway.engine.userloop`)
12    ``gslqi``     :func:`~jibsway.controllers.gslqi.gslqi_eval`
64+k  residual      kind ``k`` plus a residual input (:mod:`jibsway.controllers.residual`)
====  ============  ==============================================================
"""

from __future__ import annotations

NONE = 0
REPLAY = 1
PD = 2
RASMC = 3
SMC = 4
LQR = 5
ASRC = 6
HSMC = 7
LQI = 8
MPC = 9
PYTHON = 10
NUMBA = 11
GSLQI = 12
RESIDUAL_OFFSET = 64  # kind RESIDUAL_OFFSET + k: kind k plus the residual in cp's last three

KIND_IDS: dict[str, int] = {
    "none": NONE,
    "replay": REPLAY,
    "pd": PD,
    "rasmc": RASMC,
    "smc": SMC,
    "lqr": LQR,
    "asrc": ASRC,
    "hsmc": HSMC,
    "lqi": LQI,
    "mpc": MPC,
    "python": PYTHON,
    "numba": NUMBA,
    "gslqi": GSLQI,
}
"""Kind name (scenario ``[controller] kind``) to id."""

HOST_KIND_IDS = (MPC, PYTHON)
"""Kinds whose command is computed in Python and read from ``cp`` by ``host_eval``."""
