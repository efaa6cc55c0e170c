"""One source for every offset a controller kernel reads: named fields, computed addresses.

Every float array a compiled controller reads or writes is laid out by a declaration
here, with the model layer's :class:`~jibsway.model.layout.Layout` (the plants declare
theirs with it too); kernels read the addresses as module constants
(``P_K = LAYOUT["k"]``), which numba compiles in, so a named layout costs nothing at run
time.

:class:`Layout`
    the named fields of one region, from a start address (from :mod:`jibsway.model.layout`);
:class:`ParamLayout`
    a controller's parameter vector ``cp`` (with :meth:`ParamLayout.pack`);
:data:`IO`
    the head of the ``io`` array every controller kernel shares (time, measured state,
    reference, command); :class:`KernelIo` the rest of it, per kind: internal state,
    its derivative, logged signals and scratch.

Every controller with a model of the plant puts it first in ``cp``: the field ``nominal``
(``PlantParams.to_array``: m, Mt, J0, g) at offset :data:`P_NOM` = 0 in all of them.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

# the class and its field types live in the model layer; re-exported under their old names
from ..model.layout import Field as Field
from ..model.layout import Layout as Layout
from ..model.layout import Shape as Shape

NOMINAL_MODEL = Layout(
    "cp.nominal",
    ("m", 1, "payload mass [kg]"),
    ("Mt", 1, "trolley mass [kg]"),
    ("J0", 1, "jib inertia [kg m^2]"),
    ("g", 1, "gravity [m/s^2]"),
)
"""The nominal model ``PlantParams.to_array()``, first in every ``cp`` that has one."""
P_NOM = NOMINAL_MODEL.start
"""Offset of the nominal model ``[m, Mt, J0, g]`` in every ``cp`` layout that has one."""
P_NOM_END = NOMINAL_MODEL.end
"""Address after the nominal model: ``cp[P_NOM:P_NOM_END]`` is ``[m, Mt, J0, g]``."""
P_NOM_M = NOMINAL_MODEL["m"]
P_NOM_G = NOMINAL_MODEL["g"]
NOMINAL: Field = ("nominal", NOMINAL_MODEL.size, "the controller's plant model m, Mt, J0, g")


class ParamLayout(Layout):
    """The named blocks ``(name, shape[, doc])`` of a parameter vector ``cp``, in order."""

    def __init__(self, *blocks: Field, owner: str = "cp") -> None:
        super().__init__(owner, *blocks)
        self.blocks = blocks
        if "nominal" in self.offsets and self.offsets["nominal"] != P_NOM:
            raise ValueError(f"the nominal model must come first (offset {P_NOM})")

    def pack(self, **values: float | Iterable[float]) -> np.ndarray:
        """``cp`` from one value (a number or an array of the block's size) per block."""
        if set(values) != set(self.offsets):
            missing = sorted(set(self.offsets) - set(values))
            unknown = sorted(set(values) - set(self.offsets))
            raise ValueError(f"blocks missing {missing}, unknown {unknown}")
        out = np.empty(self.size)
        for name, size in self.sizes().items():
            v = np.asarray(values[name], dtype=np.float64).ravel()
            if v.size != size:
                raise ValueError(f"block {name!r} has {size} entries, got {v.size}")
            start = self.offsets[name]
            out[start : start + size] = v
        return out


IO = Layout(
    "io",
    ("t", 1, "evaluation time [s]"),
    ("t_sample", 1, "time of the current sample: the RK4 step's start, or the control sample [s]"),
    ("y", 10, "measured state [q (5), qd (5)], SI, rad"),
    ("ref", 9, "reference [r (3), r_dot (3), r_ddot (3)], SI, rad"),
    ("u", 3, "out: the command [T, Fx, Fl] [N m, N, N]"),
)
"""The head of every controller's ``io`` array; the kind's own part (:class:`KernelIo`)
starts at ``IO.end``."""
IO_T = IO["t"]
IO_TS = IO["t_sample"]
IO_Y = IO["y"]
IO_REF = IO["ref"]
IO_U = IO["u"]
IO_Z = IO.end
Y = Layout(
    "io.y",
    ("q", 5, "alpha, x, l, theta1, theta2 [rad, m, m, rad, rad]"),
    ("qd", 5, "their rates"),
    start=IO_Y,
)
"""The measured state's parts (a coordinate's index in ``q`` is its DOF: 0 alpha ... 4 theta2)."""
IO_Q = Y["q"]
IO_QD = Y["qd"]
REF = Layout(
    "io.ref",
    ("r", 3, "reference of the actuated axes alpha, x, l"),
    ("r_dot", 3, "its rate"),
    ("r_ddot", 3, "its acceleration"),
    start=IO_REF,
)
"""The reference's parts."""
IO_R = REF["r"]
IO_RD = REF["r_dot"]
IO_RDD = REF["r_ddot"]


class KernelIo:
    """A kind's part of ``io``, after the head :data:`IO`: in this order its internal state
    ``z``, the state's derivative (out, the same fields), its logged signals (out) and its
    scratch (kernels cannot allocate).

    Parameters
    ----------
    owner
        The kind (names the regions: ``owner.z``, ``owner.dz``, ``owner.sig``, ``owner.scratch``).
    state, signals, scratch
        The fields of each region (empty: none).

    Attributes
    ----------
    z, dz, sig, scratch
        The four regions as :class:`Layout` s, at their addresses in ``io``.
    local_scratch
        The scratch's fields from 0: a kernel slices its scratch out of ``io`` first.
    nz, nsig, n_scratch
        Their sizes; ``length`` the whole ``io`` array's.
    """

    def __init__(
        self,
        owner: str,
        state: Iterable[Field] = (),
        signals: Iterable[Field] = (),
        scratch: Iterable[Field] = (),
    ) -> None:
        self.z = Layout(f"{owner}.z", *state, start=IO_Z)
        self.dz = self.z.shifted(f"{owner}.dz", self.z.end)
        self.sig = Layout(f"{owner}.sig", *signals, start=self.dz.end)
        self.scratch = Layout(f"{owner}.scratch", *scratch, start=self.sig.end)
        self.local_scratch = self.scratch.shifted(f"{owner}.scratch", 0)
        self.nz = self.z.size
        self.nsig = self.sig.size
        self.n_scratch = self.scratch.size
        self.length = self.scratch.end

    def regions(self) -> tuple[Layout, ...]:
        """Head, state, derivative, signals and scratch, in address order."""
        return (IO, self.z, self.dz, self.sig, self.scratch)


def io_size(n_states: int, n_signals: int, n_scratch: int = 0) -> int:
    """Length of the ``io`` array of a controller with these sizes."""
    return IO_Z + 2 * n_states + n_signals + n_scratch
