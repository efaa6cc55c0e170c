"""The classic RK4 method (Simulink's ode4) as a Butcher tableau, and the kernels that step it.

:data:`RK4` holds ``(c, a, b)``; :func:`check` proves it consistent (``a``'s rows sum to
``c``, ``b`` sums to 1) when the module is imported.  The kernels below read the tableau's
numbers through :data:`NODES`, :data:`SUBDIAGONAL`, :data:`WEIGHTS` and :data:`DENOMINATOR`,
which :func:`kernel_form` derives from it (and refuses for a tableau they cannot step):

* :func:`stage_time` and :func:`stage_state` give stage ``s``'s time and state;
* :func:`combine` takes the step ``X + dt / 6 (K0 + 2 K1 + 2 K2 + K3)``.

The compiled engine (:func:`jibsway.engine.rk4.run_rk4`) and the FMU (which carries their
source, :mod:`jibsway.interop.codegen`) step with these.  :func:`combine` writes the sum
out in the tableau's four terms, in that order, rather than looping over the stages:
the golden record's numbers depend on the order of the additions, and a weight of 1.0
multiplies exactly, so the bits are those of the plain formula.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .._jit import kernel


class Tableau(NamedTuple):
    """An explicit Runge-Kutta method: nodes ``c`` (s), rows ``a[i]`` (i entries each,
    the strictly lower triangle) and weights ``b`` (s)."""

    c: tuple[float, ...]
    a: tuple[tuple[float, ...], ...]
    b: tuple[float, ...]


RK4 = Tableau(
    c=(0.0, 0.5, 0.5, 1.0),
    a=((), (0.5,), (0.0, 0.5), (0.0, 0.0, 1.0)),
    b=(1.0 / 6.0, 1.0 / 3.0, 1.0 / 3.0, 1.0 / 6.0),
)
"""Classic RK4: ``c = (0, 1/2, 1/2, 1)``, ``a = diag(1/2, 1/2, 1)`` below the diagonal,
``b = (1, 2, 2, 1) / 6``."""

TOLERANCE = 1e-14  # the sums are of a few rounded fractions


def check(tab: Tableau) -> None:
    """Raise ``ValueError`` unless ``tab`` is a consistent explicit tableau: as many
    nodes as weights and rows, row ``i`` with ``i`` entries summing to ``c[i]``, and the
    weights summing to 1 (the method is at least of first order)."""
    n = len(tab.c)
    if n == 0 or len(tab.b) != n or len(tab.a) != n:
        raise ValueError(f"a tableau needs as many nodes, rows and weights, got {tab}")
    for i, row in enumerate(tab.a):
        if len(row) != i:
            raise ValueError(f"row {i} of a has {len(row)} entries, needs {i} (explicit method)")
        if abs(sum(row) - tab.c[i]) > TOLERANCE:
            raise ValueError(f"row {i} of a sums to {sum(row)!r}, not c[{i}] = {tab.c[i]!r}")
    if abs(sum(tab.b) - 1.0) > TOLERANCE:
        raise ValueError(f"the weights b sum to {sum(tab.b)!r}, not 1")


def kernel_form(
    tab: Tableau, denominator: float
) -> tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...]]:
    """``(nodes, subdiagonal, weights)`` for the kernels: the nodes ``c``, each stage's one
    coefficient ``a[s][s-1]`` (0 for the first), and ``b * denominator``.

    The kernels step a method whose stage ``s`` depends on stage ``s - 1`` alone (as
    classic RK4's), with whole weights over ``denominator``; anything else raises
    ``ValueError``.
    """
    check(tab)
    for i, row in enumerate(tab.a):
        if any(v != 0.0 for v in row[:-1]):
            raise ValueError(f"row {i} of a reaches back past the previous stage: {row}")
    weights = tuple(round(b * denominator) * 1.0 for b in tab.b)
    off = [abs(w - b * denominator) for w, b in zip(weights, tab.b, strict=True)]
    if max(off) > TOLERANCE * denominator:
        raise ValueError(f"the weights {tab.b} are not whole over {denominator!r}")
    sub = tuple(row[-1] if row else 0.0 for row in tab.a)
    return tuple(tab.c), sub, weights


DENOMINATOR = 6.0
NODES, SUBDIAGONAL, WEIGHTS = kernel_form(RK4, DENOMINATOR)
STAGES = len(NODES)
if STAGES != 4 or sorted(set(NODES)) != [0.0, 0.5, 1.0]:
    # combine's four terms and the engine's three evaluation times (t, t + dt/2, t + dt)
    raise ValueError(f"the kernels step four stages at t, t + dt/2 and t + dt, not {NODES}")


@kernel(force_inline=True)
def stage_time(s: int, t: float, t_next: float, dt: float) -> float:
    """Time of stage ``s`` of the step from ``t``: ``t + c_s dt``, and exactly ``t_next``
    (the grid's next time, ``(k + 1) dt``) at the node ``c = 1``."""
    if NODES[s] == 1.0:
        return t_next
    return t + NODES[s] * dt


@kernel(force_inline=True)
def stage_state(X: np.ndarray, K: np.ndarray, s: int, dt: float, n: int, Xs: np.ndarray) -> None:
    """Stage ``s``'s state into ``Xs[:n]``: ``X + a[s][s-1] dt K[s - 1]`` (``X`` at the
    first); ``K`` (4, >= n) holds the stage derivatives."""
    if s == 0:
        for i in range(n):
            Xs[i] = X[i]
    else:
        h = SUBDIAGONAL[s] * dt
        for i in range(n):
            Xs[i] = X[i] + h * K[s - 1, i]


@kernel(force_inline=True)
def combine(X: np.ndarray, K: np.ndarray, dt: float, n: int) -> None:
    """The step, in place: ``X[:n] += dt / 6 (K0 + 2 K1 + 2 K2 + K3)`` (the weights of
    :data:`RK4`, added in this order)."""
    h = dt / DENOMINATOR
    for i in range(n):
        X[i] = X[i] + h * (
            WEIGHTS[0] * K[0, i]
            + WEIGHTS[1] * K[1, i]
            + WEIGHTS[2] * K[2, i]
            + WEIGHTS[3] * K[3, i]
        )
