"""``none``: zero inputs (the crane left to itself)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._jit import kernel
from . import kinds
from .base import IO_U, Controller


@dataclass(frozen=True)
class NoController(Controller):
    """Applies ``T = Fx = Fl = 0``: the payload falls freely on an unbraked hoist."""

    kind = "none"
    kind_id = kinds.NONE
    kernel = "none_eval"

    def params_array(self) -> np.ndarray:
        return np.zeros(1)


@kernel
def none_eval(
    cp: np.ndarray,
    io: np.ndarray,
) -> None:
    for i in range(3):
        io[IO_U + i] = 0.0
