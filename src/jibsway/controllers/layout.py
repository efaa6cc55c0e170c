"""One source for a controller's parameter vector ``cp``: its named blocks.

A :class:`ParamLayout` lists the blocks of ``cp`` in order; the offsets the kernel reads
(``P_K = LAYOUT["k"]``, module constants, which numba compiles in) and the packing of
``params_array`` (``LAYOUT.pack(k=..., mu=...)``, which refuses a missing, unknown or
wrongly sized block) both come from it, so no index is written twice.

Every controller with a model of the plant puts it first: the block ``nominal``
(``PlantParams.to_array``: m, Mt, J0, g) at offset :data:`P_NOM` = 0 in all of them.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

P_NOM = 0
"""Offset of the nominal model ``[m, Mt, J0, g]`` in every layout that has one."""
NOMINAL = ("nominal", 4)


class ParamLayout:
    """The named blocks ``(name, size)`` of a parameter vector, in order."""

    def __init__(self, *blocks: tuple[str, int]) -> None:
        self.blocks = blocks
        self.offsets: dict[str, int] = {}
        offset = 0
        for name, size in blocks:
            if name in self.offsets or size < 1:
                raise ValueError(f"block {name!r} repeated or empty")
            self.offsets[name] = offset
            offset += size
        if "nominal" in self.offsets and self.offsets["nominal"] != P_NOM:
            raise ValueError(f"the nominal model must come first (offset {P_NOM})")
        self.size = offset

    def __getitem__(self, name: str) -> int:
        """Offset of block ``name``."""
        return self.offsets[name]

    def pack(self, **values: float | Iterable[float]) -> np.ndarray:
        """``cp`` from one value (a number or a sequence of the block's size) per block."""
        if set(values) != set(self.offsets):
            missing = sorted(set(self.offsets) - set(values))
            unknown = sorted(set(values) - set(self.offsets))
            raise ValueError(f"blocks missing {missing}, unknown {unknown}")
        out = np.empty(self.size)
        for name, size in self.blocks:
            v = np.asarray(values[name], dtype=np.float64).ravel()
            if v.size != size:
                raise ValueError(f"block {name!r} has {size} entries, got {v.size}")
            start = self.offsets[name]
            out[start : start + size] = v
        return out
