"""The plant of a scenario linearized at an operating point: A, B, eigenvalues, LQR gain.

Built on :func:`jibsway.model.linearize.linearize` (central differences of the compiled
dynamics) and :func:`jibsway.model.linearize.lqr` (scipy's Riccati solver), the same
functions the ``lqr`` controller designs with.  With python-control installed (the
``control`` extra), :meth:`LinearModel.to_statespace` gives a ``control.StateSpace``;
python-control is imported only there.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import InputError, install_hint
from ..model.devices import INPUT_NAMES, STATE_NAMES
from ..model.linearize import PAPER_STATE_NAMES, PAPER_STATE_ORDER, linearize, lqr
from ..scenario import Scenario

POINT_KEYS = ("alpha", "x", "l", "theta1", "theta2")
"""Keys of an operating point, in file units: alpha, theta1, theta2 in deg; x, l in m."""
ANGLE_KEYS = {"alpha", "theta1", "theta2"}
ORDERS = ("state", "paper")
MODELS = ("plant", "nominal")


@dataclass(frozen=True)
class LinearModel:
    """``dx/dt = A (x - x_op) + B (u - u_op)`` of a scenario's crane, and its LQR gain.

    Attributes
    ----------
    A, B
        (10, 10) and (10, 3), in the state order ``state_names`` (SI, rad).
    x_op, u_op
        Operating state (at rest) and the input that holds it there (N m, N, N).
    eigenvalues
        Eigenvalues of A [1/s].
    state_names, input_names
        Names of the rows of A and B; ``[alpha, x, l, theta1, theta2, rates]`` in the
        ``"state"`` order, the paper's ``[e_a, de_a, e_x, de_x, ...]`` in ``"paper"``.
    Q, R
        LQR weights (full matrices) when given, else ``None``.
    K
        LQR gain (3, 10), ``u - u_op = -K (x - x_op)``, when Q and R are given.
    """

    A: np.ndarray
    B: np.ndarray
    x_op: np.ndarray
    u_op: np.ndarray
    eigenvalues: np.ndarray
    state_names: tuple[str, ...]
    input_names: tuple[str, ...] = INPUT_NAMES
    Q: np.ndarray | None = None
    R: np.ndarray | None = None
    K: np.ndarray | None = None

    @property
    def closed_loop_eigenvalues(self) -> np.ndarray | None:
        """Eigenvalues of ``A - B K`` (``None`` without a gain)."""
        return None if self.K is None else np.linalg.eigvals(self.A - self.B @ self.K)

    def to_statespace(self) -> Any:
        """``control.StateSpace(A, B, I, 0)`` with named states, inputs and outputs.

        Raises
        ------
        ImportError
            When python-control is not installed (``pip install ".[control]"`` in a clone).
        """
        try:
            import control
        except ImportError as exc:
            raise ImportError(
                "python-control is not installed: " + install_hint("control")
            ) from exc
        n = self.A.shape[0]
        return control.ss(
            self.A,
            self.B,
            np.eye(n),
            np.zeros((n, self.B.shape[1])),
            states=list(self.state_names),
            inputs=list(self.input_names),
            outputs=[f"y_{s}" for s in self.state_names],
        )

    @property
    def statespace(self) -> Any:
        """:meth:`to_statespace`, or ``None`` when python-control is not installed."""
        try:
            return self.to_statespace()
        except ImportError:
            return None


def operating_point(scenario: Scenario, point: Mapping[str, Any] | None = None) -> np.ndarray:
    """``q_op`` (SI): the scenario's target ``(alpha, x, l)``, hanging straight down, with
    the keys of ``point`` (file units: degrees for angles) replacing its entries."""
    q = np.zeros(5)
    q[:3] = scenario.system.reference.targets()
    for key, value in (point or {}).items():
        if key not in POINT_KEYS:
            raise InputError(f"point.{key}", f"unknown key; allowed: {', '.join(POINT_KEYS)}")
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise InputError(f"point.{key}", f"must be a number, got {value!r}")
        v = float(value)
        if not math.isfinite(v):
            raise InputError(f"point.{key}", f"must be finite, got {value!r}")
        q[POINT_KEYS.index(key)] = math.radians(v) if key in ANGLE_KEYS else v
    if not q[2] > 0:
        raise InputError("point.l", f"rope length must be > 0 m, got {q[2]:g}")
    for i, key in ((3, "theta1"), (4, "theta2")):
        # only the hanging payload is at rest: anywhere else f(x_op, u_op) != 0, and
        # A (x - x_op) + B (u - u_op) would leave out the drift
        if q[i] != 0.0:
            raise InputError(
                f"point.{key}",
                "must be 0: the crane is at rest (an operating point) only with the payload "
                "hanging straight down",
            )
    return q


def _weights(name: str, values: Any, n: int, strict: bool) -> np.ndarray:
    """A diagonal (n entries) or a full (n, n) weight matrix, validated."""
    m = np.asarray(values, dtype=np.float64)
    if m.ndim == 1:
        if m.size != n:
            raise InputError(name, f"needs {n} diagonal entries, got {m.size}")
        m = np.diag(m)
    if m.shape != (n, n) or not np.all(np.isfinite(m)):
        raise InputError(name, f"must be {n} finite diagonal entries or an {n}x{n} matrix")
    if not np.allclose(m, m.T):
        raise InputError(name, "must be symmetric")
    eig = np.linalg.eigvalsh(m)
    if strict and not np.all(eig > 0):
        raise InputError(name, "must be positive definite")
    if not strict and not np.all(eig >= -1e-12 * max(1.0, float(np.max(np.abs(eig))))):
        raise InputError(name, "must be positive semidefinite")
    return m


def linearize_scenario(
    scenario: Scenario,
    point: Mapping[str, Any] | None = None,
    Q: Sequence[float] | np.ndarray | None = None,
    R: Sequence[float] | np.ndarray | None = None,
    *,
    order: str = "state",
    model: str = "plant",
    friction: bool = False,
) -> LinearModel:
    """Linearize a scenario's crane at rest at an operating point; LQR gain from Q and R.

    Parameters
    ----------
    scenario
        A loaded scenario (:func:`jibsway.scenario.load`).
    point
        Operating point keys ``alpha, x, l, theta1, theta2`` in file units (degrees for
        angles); missing keys come from the scenario's target, swing angles 0.
    Q, R
        LQR weights: diagonals (10 and 3 entries) or full matrices, in the state order
        ``order``.  Giving one of them sets the other to the identity.
    order
        ``"state"`` (``[q, qd]``) or ``"paper"`` (the paper's LQR order, for its Q).
    model
        ``"plant"`` (the scenario's true parameters) or ``"nominal"`` (the controller's).
    friction
        Include the scenario's friction; off by default, as for the paper's LQR.
    """
    if order not in ORDERS:
        raise InputError("order", f"must be one of {', '.join(ORDERS)}, got {order!r}")
    if model not in MODELS:
        raise InputError("model", f"must be one of {', '.join(MODELS)}, got {model!r}")
    q_op = operating_point(scenario, point)
    system = scenario.system
    params = system.plant if model == "plant" else system.controller.nominal
    try:
        lin = linearize(q_op, params, friction=system.friction if friction else None)
    except ValueError as exc:
        raise InputError("point", str(exc)) from None
    names: tuple[str, ...] = STATE_NAMES
    if order == "paper":
        lin = lin.reordered(PAPER_STATE_ORDER)
        names = PAPER_STATE_NAMES
    K = Qm = Rm = None
    if Q is not None or R is not None:
        Qm = _weights("Q", np.ones(10) if Q is None else Q, 10, strict=False)
        Rm = _weights("R", np.ones(3) if R is None else R, 3, strict=True)
        try:
            K = lqr(lin.A, lin.B, Qm, Rm)
        except (np.linalg.LinAlgError, ValueError) as exc:
            raise InputError("Q", f"no stabilizing LQR solution for these weights: {exc}") from None
    return LinearModel(
        A=lin.A,
        B=lin.B,
        x_op=lin.x_op,
        u_op=lin.u_op,
        eigenvalues=np.linalg.eigvals(lin.A),
        state_names=names,
        Q=Qm,
        R=Rm,
        K=K,
    )
