"""``lqr``: the paper's linear-quadratic regulator (48)-(50).

By default the gain is not typed in: it is computed from the nominal model linearized at
the target (``jibsway.model.linearize``) with the scenario's ``Q`` and ``R``, and
recorded in ``controller.json``.  With the paper's Q and R it equals the printed gains to
two decimals (claim C11).  The law is
``u = -K [e_a, de_a, e_x, de_x, e_l, de_l, th1, dth1, th2, dth2]`` with ``e = q - q_r(t)``.

A gain designed elsewhere, for example with ``control.lqr`` on
``linearize_scenario(scenario, order="paper", model="nominal")``, is given as ``K``: 3 rows
(T, Fx, Fl) of 10 finite entries in that paper order, in place of ``Q`` and ``R`` (the two
ways exclude each other).  ``controller.json`` says which it was (``K_source``).

As printed, (50) has no gravity term, so the hoist settles where
``k31 e_l`` carries the payload (claim C5); ``gravity_feedforward = true`` adds the
operating-point input ``Fl = -m g`` for comparison.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .._jit import kernel
from .._validate import boolean, positive
from ..errors import InputError
from ..model.linearize import PAPER_STATE_NAMES, linearize, lqr
from ..model.params import PlantParams
from . import kinds
from .base import Controller
from .layout import IO_R, IO_RD, IO_U, IO_Y, NOMINAL, ParamLayout

PAPER_TARGET = (math.radians(45.0), 0.8, 1.0)
K_STATE_ORDER = PAPER_STATE_NAMES
LAYOUT = ParamLayout(
    NOMINAL,
    ("K", 30),  # the gain (3 x 10, row-major, columns in K_STATE_ORDER)
    ("gravity_feedforward", 1),
    ("mg", 1),  # m g of the nominal model
)
P_K = LAYOUT["K"]
P_GRAVITY = LAYOUT["gravity_feedforward"]
P_MG = LAYOUT["mg"]
"""Columns of ``K``: the paper's ``[e_a, de_a, e_x, de_x, e_l, de_l, th1, dth1, th2, dth2]``."""


def given_gain(value: Any) -> np.ndarray:
    """A given gain as a (3, 10) float array; :class:`InputError` unless 3 rows of 10 finite
    numbers."""
    allowed = (
        "must be 3 rows (T, Fx, Fl) of 10 finite numbers each, in the paper's state order "
        + ", ".join(K_STATE_ORDER)
    )
    if isinstance(value, np.ndarray):
        rows = value.tolist() if value.ndim == 2 else None
    else:
        rows = (
            [list(r) if isinstance(r, list | tuple) else None for r in value]
            if isinstance(value, list | tuple)
            else None
        )
    if rows is None or len(rows) != 3 or any(r is None or len(r) != 10 for r in rows):
        raise InputError("K", allowed)
    out = np.empty((3, 10))
    for i, row in enumerate(rows):
        for j, v in enumerate(row):
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise InputError(f"K[{i}][{j}]", f"must be a finite number, got {v!r}")
            out[i, j] = float(v)
    return out


def closed_loop_rate(A: np.ndarray, B: np.ndarray, K: np.ndarray) -> float:
    """The fastest pole of ``A - B K`` [1/s]: what the step check asks of a gain."""
    return float(np.max(np.abs(np.linalg.eigvals(A - B @ K))))


@functools.lru_cache(maxsize=64)
def design(
    nominal: tuple[float, ...],
    op: tuple[float, float, float],
    Q: tuple[float, ...],
    R: tuple[float, ...],
) -> tuple[np.ndarray, float]:
    """The LQR gain (3, 10, the paper's state order, read-only) on the nominal model ``(m,
    Mt, J0, g)`` linearized at rest at ``op`` ``(alpha, x, l)`` with the weights ``Q``,
    ``R``, and the closed loop's fastest rate [1/s].  Cached: a league or a sweep builds
    the same gain for every draw of one nominal model, and the Riccati solve is most of a
    build."""
    lin = linearize(np.array([op[0], op[1], op[2], 0.0, 0.0]), PlantParams(*nominal))
    paper = lin.reordered()
    K = lqr(paper.A, paper.B, np.diag(Q), np.diag(R))
    K.setflags(write=False)
    return K, closed_loop_rate(paper.A, paper.B, K)


@dataclass(frozen=True)
class LQR(Controller):
    """LQR on the model linearized at ``operating_point``.

    Parameters
    ----------
    Q
        State weights in the paper's order; default ``diag(1000, 1, 1000, 1, 500, 1, 5, 1, 5, 1)``.
    R
        Input weights ``(T, Fx, Fl)``; default ``I``.
    operating_point
        ``(alpha, x, l)`` of the linearization [rad, m, m]; default: the scenario's target.
    gravity_feedforward
        Add the operating input ``Fl = -m g`` (not in the paper's (50)).
    K
        A given gain (3, 10) in the paper's state order (``K_STATE_ORDER``); ``None``
        (default) computes it from ``Q`` and ``R``, which a given gain makes unused.
    """

    kind = "lqr"
    kind_id = kinds.LQR
    kernel = "lqr_eval"
    Q: tuple[float, ...] = (1000.0, 1.0, 1000.0, 1.0, 500.0, 1.0, 5.0, 1.0, 5.0, 1.0)
    R: tuple[float, ...] = (1.0, 1.0, 1.0)
    operating_point: tuple[float, ...] = PAPER_TARGET
    gravity_feedforward: bool = False
    K: np.ndarray | None = field(default=None, repr=False, compare=False)

    def __post_init__(self) -> None:
        for name, n in (("Q", 10), ("R", 3), ("operating_point", 3)):
            v = tuple(getattr(self, name))
            if len(v) != n:
                raise InputError(name, f"must have {n} entries, got {len(v)}")
        object.__setattr__(self, "Q", tuple(positive(f"Q[{i}]", x) for i, x in enumerate(self.Q)))
        object.__setattr__(self, "R", tuple(positive(f"R[{i}]", x) for i, x in enumerate(self.R)))
        boolean("gravity_feedforward", self.gravity_feedforward)
        alpha, x, length = (float(v) for v in self.operating_point)
        if not length > 0:
            raise InputError("operating_point", "rope length must be > 0")
        given = self.K is not None
        nominal = tuple(float(v) for v in self.nominal.to_array())
        if given:
            K = given_gain(self.K)
            lin = linearize(np.array([alpha, x, length, 0.0, 0.0]), self.nominal).reordered()
            rate = closed_loop_rate(lin.A, lin.B, K)
        else:
            K, rate = design(nominal, (alpha, x, length), self.Q, self.R)
            K = K.copy()
        object.__setattr__(self, "_given", given)
        # the step check asks for the fastest closed-loop pole: keep it from this linearization
        object.__setattr__(self, "_rate", rate)
        object.__setattr__(self, "K", K)

    @classmethod
    def _build(
        cls,
        kwargs: dict[str, Any],
        nominal: PlantParams,
        base_dir: Path | None,
        target: np.ndarray | None,
    ) -> Controller:
        if "K" in kwargs:
            both = [k for k in ("Q", "R") if k in kwargs]
            if both:
                raise InputError(both[0], "cannot be set together with K: give either K or Q and R")
            kwargs = {**kwargs, "K": given_gain(kwargs["K"])}
        if "operating_point" not in kwargs and target is not None:
            kwargs = {**kwargs, "operating_point": tuple(float(v) for v in target)}
        return cls(nominal=nominal, **kwargs)

    @property
    def gain_given(self) -> bool:
        """True when ``K`` was given, False when it was computed from ``Q`` and ``R``."""
        return bool(self._given)  # type: ignore[attr-defined]

    def options(self) -> dict[str, Any]:
        out = super().options()
        if self.gain_given:  # the resolved scenario reruns the given gain, bit for bit
            assert self.K is not None
            out["K"] = self.K.tolist()
            del out["Q"], out["R"]
        else:
            out.pop("K")
        return out

    def describe(self) -> dict[str, Any]:
        assert self.K is not None
        d = super().describe()
        d["K_source"] = "given" if self.gain_given else "computed from Q and R"
        if self.gain_given:
            del d["Q"], d["R"]
            d["K"] = self.K.tolist()  # exactly what was given
        else:
            d["K"] = np.round(self.K, 12).tolist()
        d["K_state_order"] = list(K_STATE_ORDER)
        d["printed_gains"] = {
            "k11": self.K[0, 0],
            "k12": self.K[0, 1],
            "k13": self.K[0, 8],
            "k14": self.K[0, 9],
            "k21": self.K[1, 2],
            "k22": self.K[1, 3],
            "k23": self.K[1, 6],
            "k24": self.K[1, 7],
            "k31": self.K[2, 4],
            "k32": self.K[2, 5],
        }
        return d

    def fastest_rate(self) -> float:
        return float(self._rate)  # type: ignore[attr-defined]

    def params_array(self) -> np.ndarray:
        assert self.K is not None
        return LAYOUT.pack(
            nominal=self.nominal.to_array(),
            K=self.K,
            gravity_feedforward=float(self.gravity_feedforward),
            mg=self.nominal.m * self.nominal.g,
        )


@kernel
def lqr_eval(cp: np.ndarray, io: np.ndarray) -> None:
    # (48)-(50): u = -K [e_a, de_a, e_x, de_x, e_l, de_l, th1, dth1, th2, dth2]
    for j in range(3):
        u = 0.0
        for s in range(10):
            idx = s // 2 if s % 2 == 0 else 5 + s // 2  # PAPER_STATE_ORDER: paper -> [q, qd]
            val = io[IO_Y + idx]
            if idx < 3:
                val -= io[IO_R + idx]
            elif 5 <= idx < 8:
                val -= io[IO_RD + idx - 5]
            u -= cp[P_K + j * 10 + s] * val
        io[IO_U + j] = u
    if cp[P_GRAVITY] != 0.0:
        io[IO_U + 2] -= cp[P_MG]
