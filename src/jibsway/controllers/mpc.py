"""``mpc``: linear model predictive control with input limits and a swing bound (Clarabel).

Sources: J. B. Rawlings, D. Q. Mayne and M. M. Diehl, *Model Predictive Control: Theory,
Computation, and Design*, 2nd ed., Nob Hill, 2017, Chapters 1-2 (the linear-quadratic MPC
regulator, its terminal cost from the Riccati equation, tracking); E. C. Kerrigan and J. M.
Maciejowski, "Soft constraints and exact penalty functions in model predictive control",
UKACC Control, 2000 (the soft swing bound); P. J. Goulart and Y. Chen, "Clarabel: an
interior-point solver for conic programs with quadratic objectives", arXiv:2405.12762, 2024
(the solver).  The labels (M1)-(M7) are this module's.

Model and period.  The nominal plant linearized at rest, in the LQR's state order,
augmented with the integrals of the three position errors as :mod:`.lqi` does, and
discretized exactly for a zero-order hold at the control period ``Ts`` (``period``):

    (M1) x_{k+1} = A_d x_k + B_d v_k,   [A_d B_d; 0 I] = expm([A B; 0 0] Ts),  v = u - u_op
    (M2) z_{k+1} = z_k + Ts E eps_k                      (integrals, updated likewise)

``model = "reference"`` (default) linearizes each stage of the horizon at the configuration
the reference plans for its time (a linear time-varying model): the fig2 move pays out the
rope from 0.5 m to 1 m, and a model fixed at the target predicts the swing at the long
rope's frequency (3.5 rad/s with the trolley held) while the payload swings at 4.9 rad/s
early in the move; with horizons of 1.5-2 s that misprediction made the soft swing bound
fail (measured: 1.85 deg against a 1 deg bound with ``model = "target"``, N = 50).
``model = "target"`` is the time-invariant model at the target, as the paper's LQR uses.
The reference is previewed over the horizon (the host hands the planned reference over,
:class:`~jibsway.controllers.hosted.HostRun`).  With ``xr_k`` the reference state
(positions and rates of the three axes, swing zero) and ``v_ff,k`` the input that moves the
model's actuated rates along it over one period (the three actuated rows of (M1) solved
for ``v``), the error ``xi = [x - xr; z]`` obeys

    (M3) xi_{k+1} = A_k xi_k + B_k delta_k + c_k,   delta = v - v_ff,
         c_k = [A_d,k xr_k + B_d,k v_ff,k - xr_{k+1}; 0]   (what the reference cannot
         follow: the swing that moving the crane excites, known ahead, so the MPC acts
         before it)

    (M4) min  sum_{k<N} (xi_k' Q xi_k + delta_k' R delta_k) + xi_N' P_N xi_N
              + sum_{k=1..N} (rho2 |s_k|^2 + rho1 1's_k)
    (M5) s.t. (M3), xi_0 = measured,
              |u_op + v_ff,k + delta_k| <= u_max                      (input limits)
              |theta_i,k| <= theta_max + s_i,k,  s >= 0,  i = 1, 2     (soft swing bound)
    (M6) P_N from the discrete algebraic Riccati equation of the target's (A, B, Q, R)

(M6) makes the unconstrained problem on a time-invariant model the infinite-horizon LQR,
so with no bound active the first move is ``-K_d xi_0`` (a test checks it), and the closed
loop is stable whatever ``N``.  The terminal weight is the target's, where the move ends:
weighting each horizon's end with the Riccati solution of its own stage model changed no
fig2 metric by more than 2 % and made the run 4 times as slow (measured: 7.4 s against
1.9 s, almost all of it in 126 Riccati solves), so it is not done.  The slack makes every
problem feasible; ``rho1 = swing_penalty / theta_max`` is large, so the bound is exact
whenever it can be met.  ``Q`` and ``R`` default to the :mod:`.lqi` weights, and ``u_max``
to the largest inputs of their Bryson's rule around the holding input, so that ``mpc``
against ``lqi`` shows what the constraints, the sampling and the preview change.  The
command is ``u = u_op + v_ff,0 + delta_0``; the integral (M2) skips an axis whose command
sits at its limit with the error pushing further (the conditional integration of
:mod:`.lqi`):

    (M7) z_i += Ts e_i  unless |u_i| >= u_max_i and e_i u_i < 0

The QP is sparse (states and inputs are both variables).  Clarabel (interior point) solves
it: the weights of Bryson's rule span six decades, and on this conditioning OSQP (ADMM)
needed hundreds to thousands of iterations per sample at a 1e-6 tolerance (measured on the
fig2 task: median 3850, some at the 20,000 limit), where Clarabel needs 9 to 15.  The solver
is set up once per run; each sample updates the stage models and the right-hand side.  A
solve that does not end ``Solved`` (or ``AlmostSolved``, reduced accuracy) stops the run with
a message naming the time.
"""

from __future__ import annotations

import functools
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from .._validate import choice, entries, integer, positive
from ..errors import InputError, install_hint
from ..model.linearize import PAPER_STATE_NAMES, linearize
from ..model.params import PlantParams
from . import kinds
from .hosted import HostControlError, HostController, HostRun
from .lqi import INTEGRAL_NAMES, Q_DEFAULT, R_DEFAULT, R_LARGEST

# the LQI's largest acceptable inputs (Bryson's rule) around the holding input (0, 0, m g):
# 5 N m, 10 N and 9.8 + 10 N, rounded up
U_MAX_DEFAULT = (R_LARGEST[0], R_LARGEST[1], 20.0)
PAPER_TARGET = (math.radians(45.0), 0.8, 1.0)
NX = 13  # [e_a, de_a, e_x, de_x, e_l, de_l, th1, dth1, th2, dth2, z_a, z_x, z_l]
NU = 3
SWING = (6, 8)  # th1, th2 in NX
ACT_POS = (0, 2, 4)
ACT_RATE = (1, 3, 5)
MAX_HORIZON = 1000
MODELS = ("reference", "target")


def discretize(A: np.ndarray, B: np.ndarray, Ts: float) -> tuple[np.ndarray, np.ndarray]:
    """(M1): the exact zero-order-hold discretization of ``dx/dt = A x + B u``."""
    from scipy.linalg import expm

    n, m = B.shape
    blk = np.zeros((n + m, n + m))
    blk[:n, :n] = A
    blk[:n, n:] = B
    E = expm(blk * Ts)
    return E[:n, :n], E[:n, n:]


@dataclass(frozen=True)
class StageModel:
    """One stage's model: ``Ad, Bd`` of (M1) (10 states) and ``A, B`` of (M3) (13)."""

    Ad: np.ndarray
    Bd: np.ndarray
    A: np.ndarray
    B: np.ndarray


def stage_model(q_op: Sequence[float], nominal: PlantParams, Ts: float) -> StageModel:
    """(M1)-(M3) at rest at ``q_op = (alpha, x, l)`` for the period ``Ts``.

    Cached (the arrays are read-only): a sweep's runs along one reference linearize it once.
    """
    alpha, x, length = (float(v) for v in q_op)
    return _stage_model(alpha, x, length, nominal, float(Ts))


@functools.lru_cache(maxsize=4096)  # about 3 KB each
def _stage_model(
    alpha: float, x: float, length: float, nominal: PlantParams, Ts: float
) -> StageModel:
    lin = linearize(np.array([alpha, x, length, 0.0, 0.0]), nominal).reordered()
    Ad, Bd = discretize(lin.A, lin.B, Ts)
    A = np.zeros((NX, NX))
    A[:10, :10] = Ad
    for i, j in enumerate(ACT_POS):
        A[10 + i, j] = Ts  # (M2)
        A[10 + i, 10 + i] = 1.0
    B = np.zeros((NX, NU))
    B[:10] = Bd
    for arr in (Ad, Bd, A, B):
        arr.flags.writeable = False
    return StageModel(Ad, Bd, A, B)


def terminal_weight(m: StageModel, Q: np.ndarray, R: np.ndarray) -> np.ndarray:
    """(M6): the discrete Riccati solution of ``(A, B, Q, R)``."""
    from scipy.linalg import solve_discrete_are

    P = solve_discrete_are(m.A, m.B, Q, R)
    return np.asarray(0.5 * (P + P.T))


class _Sparse:
    """A sparse matrix of fixed pattern (rows, cols) whose values change: ``csc(values)``."""

    def __init__(self, rows: np.ndarray, cols: np.ndarray, shape: tuple[int, int]) -> None:
        import scipy.sparse as sp

        ids = sp.csc_matrix((np.arange(1, rows.size + 1, dtype=np.float64), (rows, cols)), shape)
        if ids.nnz != rows.size:
            raise ValueError("duplicate entries in a sparse pattern")
        self.perm = ids.data.astype(np.int64) - 1
        self.indices = ids.indices.copy()
        self.indptr = ids.indptr.copy()
        self.shape = shape

    def data(self, values: np.ndarray) -> np.ndarray:
        """The CSC data array for ``values`` given in the pattern's order."""
        return np.ascontiguousarray(values[self.perm])

    def csc(self, values: np.ndarray) -> Any:
        """The matrix, explicit zeros kept (so that the pattern never changes)."""
        import scipy.sparse as sp

        return sp.csc_matrix((self.data(values), self.indices, self.indptr), self.shape)


@dataclass(frozen=True)
class MPCProblem:
    """The QP (M3)-(M6) of one controller, built from the models of its stages.

    Variables ``w = [xi_0 .. xi_N (13 each), delta_0 .. delta_{N-1} (3 each), s_1 .. s_N
    (2 each)]``, in the form ``min 1/2 w' P w + q' w  s.t.  l <= A_c w <= u`` (equality rows
    have ``l = u``); :class:`MPCStepper` hands it to the solver as cones.
    """

    Q: np.ndarray
    R: np.ndarray
    P: np.ndarray
    N: int
    u_op: np.ndarray
    u_max: np.ndarray
    theta_max: float
    rho1: float
    rho2: float

    @property
    def n_var(self) -> int:
        return NX * (self.N + 1) + NU * self.N + 2 * self.N

    @property
    def n_eq(self) -> int:
        """Rows of the initial condition and the dynamics (M3), which come first."""
        return NX * (self.N + 1)

    def ix(self, k: int) -> int:
        """Offset of ``xi_k``."""
        return NX * k

    def iu(self, k: int) -> int:
        """Offset of ``delta_k``."""
        return NX * (self.N + 1) + NU * k

    def islack(self, k: int) -> int:
        """Offset of ``s_k`` (k = 1..N)."""
        return NX * (self.N + 1) + NU * self.N + 2 * (k - 1)

    def cost_entries(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(M4) as the upper triangle ``(rows, cols, values)`` of the QP's ``P`` (times 2:
        the form halves it)."""
        rows: list[np.ndarray] = []
        cols: list[np.ndarray] = []
        vals: list[np.ndarray] = []
        for k in range(self.N):
            d = self.ix(k) + np.arange(NX)
            rows.append(d)
            cols.append(d)
            vals.append(2.0 * np.diag(self.Q))
        iu, ju = np.triu_indices(NX)
        rows.append(self.ix(self.N) + iu)
        cols.append(self.ix(self.N) + ju)
        vals.append(2.0 * self.P[iu, ju])
        for k in range(self.N):
            d = self.iu(k) + np.arange(NU)
            rows.append(d)
            cols.append(d)
            vals.append(2.0 * np.diag(self.R))
        d = self.islack(1) + np.arange(2 * self.N)
        rows.append(d)
        cols.append(d)
        vals.append(np.full(2 * self.N, 2.0 * self.rho2))
        return np.concatenate(rows), np.concatenate(cols), np.concatenate(vals)

    def linear_cost(self) -> np.ndarray:
        """``q`` of (M4): the exact-penalty term of the slacks."""
        q = np.zeros(self.n_var)
        q[self.islack(1) :] = self.rho1
        return q

    def constraint_entries(
        self, models: Sequence[StageModel], maskA: np.ndarray, maskB: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``A_c`` as ``(rows, cols, values)``: the initial state, the dynamics (M3) of stage
        ``k`` from ``models[k]`` (entries where ``maskA``/``maskB`` are set), inputs, swing
        rows and slacks, in that order; and ``stage (N, nA + nB)``, the positions in
        ``values`` of stage ``k``'s ``-A[maskA], -B[maskB]``, for updates."""
        N = self.N
        rows: list[np.ndarray] = []
        cols: list[np.ndarray] = []
        vals: list[np.ndarray] = []
        count = [0]

        def put(r0: int, c0: int, idx: tuple[np.ndarray, ...], v: np.ndarray) -> np.ndarray:
            rows.append(r0 + idx[0])
            cols.append(c0 + idx[1])
            vals.append(v)
            count[0] += v.size
            return np.arange(count[0] - v.size, count[0])

        eye_x = np.nonzero(np.eye(NX))
        eye_u = np.nonzero(np.eye(NU))
        ia = np.nonzero(maskA)
        ib = np.nonzero(maskB)
        put(0, self.ix(0), eye_x, np.ones(NX))
        r = NX
        stage = []
        for k in range(N):
            put(r, self.ix(k + 1), eye_x, np.ones(NX))
            pa = put(r, self.ix(k), ia, -models[k].A[ia])
            pb = put(r, self.iu(k), ib, -models[k].B[ib])
            stage.append(np.concatenate([pa, pb]))
            r += NX
        for k in range(N):
            put(r, self.iu(k), eye_u, np.ones(NU))
            r += NU
        for k in range(1, N + 1):
            for j, th in enumerate(SWING):
                for sign in (-1.0, 1.0):  # th - s <= theta_max, th + s >= -theta_max
                    put(r, 0, (np.array([0, 0]), np.array([self.ix(k) + th, self.islack(k) + j])),
                        np.array([1.0, sign]))  # fmt: skip
                    r += 1
        d = np.arange(2 * N)
        put(r, self.islack(1), (d, d), np.ones(2 * N))
        return np.concatenate(rows), np.concatenate(cols), np.concatenate(vals), np.array(stage)

    @property
    def n_rows(self) -> int:
        return self.n_eq + NU * self.N + 4 * self.N + 2 * self.N

    def reference_terms(
        self, xr: np.ndarray, models: Sequence[StageModel]
    ) -> tuple[np.ndarray, np.ndarray]:
        """``(v_ff (N, 3), c (N, 10))`` of (M3) from the previewed reference states ``xr``
        (N + 1, 10) (deviations from the target) and the stage models."""
        rows = list(ACT_RATE)
        v_ff = np.empty((self.N, NU))
        c = np.empty((self.N, 10))
        for k in range(self.N):
            m = models[k]
            pred = m.Ad @ xr[k]
            v_ff[k] = np.linalg.solve(m.Bd[rows], xr[k + 1][rows] - pred[rows])
            c[k] = pred + m.Bd @ v_ff[k] - xr[k + 1]
        return v_ff, c

    def bounds(
        self, xi0: np.ndarray, v_ff: np.ndarray, c: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """``l, u`` of the constraint rows for this sample."""
        N = self.N
        lo = np.empty(self.n_rows)
        hi = np.empty(self.n_rows)
        lo[:NX] = hi[:NX] = xi0
        r = NX
        for k in range(N):
            lo[r : r + 10] = hi[r : r + 10] = c[k]
            lo[r + 10 : r + NX] = hi[r + 10 : r + NX] = 0.0
            r += NX
        for k in range(N):
            base = self.u_op + v_ff[k]
            lo[r : r + NU] = -self.u_max - base
            hi[r : r + NU] = self.u_max - base
            r += NU
        for _ in range(2 * N):
            lo[r], hi[r] = -math.inf, self.theta_max
            lo[r + 1], hi[r + 1] = -self.theta_max, math.inf
            r += 2
        lo[r:] = 0.0
        hi[r:] = math.inf
        return lo, hi


@dataclass(frozen=True)
class MPC(HostController):
    """Model predictive control (M1)-(M7), sampled every ``period`` on the host path.

    Parameters
    ----------
    period
        Control period ``Ts`` [s]; a whole multiple of ``dt``, at most the run's duration.
    horizon
        Prediction horizon ``N`` in periods (>= 1).
    model
        ``"reference"``: each stage linearized at the configuration the reference plans
        for it; ``"target"``: one model, at the target.
    Q, R
        Weights of (M4) in the :mod:`.lqi` order; default the LQI's (Bryson's rule).
    u_max
        Input limits ``|T|, |Fx|, |Fl|`` [N m, N, N] of (M5); the holding input
        ``|Fl| = m g`` must lie inside.  Default: the LQI's largest acceptable inputs around
        the holding input, (5 N m, 10 N, 20 N).
    theta_max
        Swing bound of (M5) on ``theta1`` and ``theta2`` [rad].
    swing_penalty
        Exact-penalty weight: ``rho1 = swing_penalty / theta_max`` and
        ``rho2 = swing_penalty / theta_max^2`` (a cost of 1 is a state at its Bryson limit).
    operating_point
        ``(alpha, x, l)`` of the target model [rad, m, m]; default: the scenario's target.
    max_iter
        The solver's iteration limit (an interior-point method: 9 to 15 on the paper's figures).
    """

    kind = "mpc"
    kind_id = kinds.MPC
    computed = ("target_model", "terminal_P")
    computed_from = "the model and the options"
    at_target = "operating_point"
    period_key: ClassVar[str] = "controller.period"
    period: float = 0.04
    horizon: int = 25
    model: str = "reference"
    Q: tuple[float, ...] = Q_DEFAULT
    R: tuple[float, ...] = R_DEFAULT
    u_max: tuple[float, ...] = U_MAX_DEFAULT
    theta_max: float = math.radians(1.0)
    swing_penalty: float = 1000.0
    operating_point: tuple[float, ...] = PAPER_TARGET
    max_iter: int = 100
    target_model: StageModel | None = field(default=None, repr=False, compare=False)
    terminal_P: np.ndarray | None = field(default=None, repr=False, compare=False)

    def __post_init__(self) -> None:
        positive("period", self.period)
        integer("horizon", self.horizon, minimum=1)
        if self.horizon > MAX_HORIZON:
            raise InputError("horizon", f"must be <= {MAX_HORIZON} periods, got {self.horizon}")
        choice("model", self.model, MODELS)
        integer("max_iter", self.max_iter, minimum=1)
        positive("swing_penalty", self.swing_penalty)
        for name, n in (("Q", NX), ("R", NU), ("u_max", NU)):
            v = entries(name, getattr(self, name), n, positive_only=True)
            if not all(math.isfinite(x) for x in v):
                raise InputError(name, "must be finite")
            object.__setattr__(self, name, v)
        object.__setattr__(
            self, "operating_point", entries("operating_point", self.operating_point, 3)
        )
        th = positive("theta_max", self.theta_max)
        if not th < math.pi / 2:
            raise InputError("theta_max", f"must be < pi/2 rad (90 deg), got {th:g}")
        if not float(self.operating_point[2]) > 0:
            raise InputError("operating_point", "rope length must be > 0")
        u_op = self.nominal.m * self.nominal.g  # |Fl| holding the payload; T = Fx = 0
        if not u_op < self.u_max[2]:
            raise InputError(
                "u_max[2]",
                f"must exceed the holding input |Fl| = m g = {u_op:g} N (the payload could not "
                f"be held at rest), got {self.u_max[2]:g}",
            )
        target = stage_model(self.operating_point, self.nominal, self.period)
        object.__setattr__(self, "target_model", target)
        P = terminal_weight(target, np.diag(self.Q), np.diag(self.R))
        object.__setattr__(self, "terminal_P", P)

    def problem(self) -> MPCProblem:
        """The QP of (M4)-(M5) (its fixed parts; the stage models come per sample)."""
        assert self.terminal_P is not None
        return MPCProblem(
            Q=np.diag(self.Q),
            R=np.diag(self.R),
            P=self.terminal_P,
            N=self.horizon,
            u_op=np.array([0.0, 0.0, -self.nominal.m * self.nominal.g]),
            u_max=np.array(self.u_max),
            theta_max=float(self.theta_max),
            rho1=self.swing_penalty / self.theta_max,
            rho2=self.swing_penalty / self.theta_max**2,
        )

    def control_period(self, control_dt: float) -> float:
        return float(self.period)

    def describe(self) -> dict[str, Any]:
        d = super().describe()
        d.pop("target_model")
        d.pop("terminal_P")
        d["control_period_s"] = self.period
        d["horizon_s"] = self.period * self.horizon
        d["state_order"] = [*PAPER_STATE_NAMES, *INTEGRAL_NAMES]
        d["u_op"] = [0.0, 0.0, -self.nominal.m * self.nominal.g]
        d["unconstrained_gain_at_target"] = np.round(self.unconstrained_gain(), 12).tolist()
        d["solver"] = "clarabel"
        return d

    def unconstrained_gain(self) -> np.ndarray:
        """``K_d``, ``delta_0 = -K_d xi_0`` with no bound active on the target model (M6)."""
        m, P = self.target_model, self.terminal_P
        assert m is not None and P is not None
        R = np.diag(self.R)
        return np.asarray(np.linalg.solve(R + m.B.T @ P @ m.B, m.B.T @ P @ m.A))

    @property
    def signal_names(self) -> tuple[str, ...]:
        return ("mpc_iterations", "mpc_cost", "mpc_swing_slack", *INTEGRAL_NAMES)

    def fastest_rate(self) -> float:
        # designed in discrete time at its period: no continuous rate for the step check
        return 0.0

    def stepper(self) -> MPCStepper:
        return MPCStepper(self)


class MPCStepper:
    """The per-run state of :class:`MPC`: the models, the solver, the integrals, statistics."""

    def __init__(self, ctrl: MPC) -> None:
        self.ctrl = ctrl
        self.prob = ctrl.problem()
        self.solver: Any = None
        self.z = np.zeros(3)
        self.xr = np.zeros((1, 10))
        self.models: list[StageModel] = []
        self.Ts = ctrl.period
        self._signals = np.zeros(len(ctrl.signal_names))
        self.solve_times: list[float] = []
        self.iterations: list[int] = []

    def _models(self, ref: np.ndarray) -> list[StageModel]:
        """The model of each previewed sample (``ref`` rows are [r, r_dot, r_ddot])."""
        ctrl = self.ctrl
        assert ctrl.target_model is not None
        if ctrl.model == "target":
            return [ctrl.target_model] * ref.shape[0]
        cache: dict[tuple[float, float], StageModel] = {}
        out = []
        for row in ref:
            key = (float(row[1]), float(row[2]))  # the model does not depend on alpha
            if key not in cache:
                cache[key] = stage_model((0.0, *key), ctrl.nominal, self.Ts)
            out.append(cache[key])
        return out

    def reset(self, run: HostRun) -> None:
        """Preview the reference, linearize along it and set the solver up."""
        try:
            import clarabel
        except ImportError:
            raise HostControlError(
                'kind "mpc" needs the Clarabel solver: ' + install_hint("mpc")
            ) from None
        prob = self.prob
        N = prob.N
        self.Ts = run.period
        n = round(run.duration / self.Ts) + N + 1
        ref = run.reference.evaluate(np.arange(n) * self.Ts)
        op = np.asarray(self.ctrl.operating_point)
        xr = np.zeros((n, 10))
        xr[:, list(ACT_POS)] = ref[:, 0:3] - op
        xr[:, list(ACT_RATE)] = ref[:, 3:6]
        self.xr = xr
        self.models = self._models(ref)
        self.z = np.zeros(3)
        # the pattern of every stage matrix the run can need, so updates keep it
        scale_a = max(float(np.max(np.abs(m.A))) for m in self.models)
        scale_b = max(float(np.max(np.abs(m.B))) for m in self.models)
        self._maskA = np.any([np.abs(m.A) > 1e-13 * scale_a for m in self.models], axis=0)
        self._maskB = np.any([np.abs(m.B) > 1e-13 * scale_b for m in self.models], axis=0)
        neq = prob.n_eq
        lo, hi = prob.bounds(np.zeros(NX), np.zeros((N, NU)), np.zeros((N, 10)))
        self._up = np.isfinite(hi[neq:])  # which sides are bounds is the same every sample
        self._dn = np.isfinite(lo[neq:])
        pr, pc, pv = prob.cost_entries()
        P = _Sparse(pr, pc, (prob.n_var, prob.n_var)).csc(pv)
        ar, ac, av, self._stage_pos = prob.constraint_entries(
            self.models[:N], self._maskA, self._maskB
        )
        self._values = av
        ia, ib = np.nonzero(self._maskA), np.nonzero(self._maskB)
        self._stage_values = np.array([np.concatenate([-m.A[ia], -m.B[ib]]) for m in self.models])
        # Clarabel's form: equalities, then A w <= u and -A w <= -l rows
        up_row = np.cumsum(self._up) - 1
        dn_row = np.cumsum(self._dn) - 1
        n_up = int(self._up.sum())
        keep_eq = ar < neq
        ineq = ~keep_eq
        rin = ar - neq
        sel_up = ineq & self._up[np.where(ineq, rin, 0)]
        sel_dn = ineq & self._dn[np.where(ineq, rin, 0)]
        self._a_src = np.concatenate(
            [np.nonzero(keep_eq)[0], np.nonzero(sel_up)[0], np.nonzero(sel_dn)[0]]
        )
        self._a_sign = np.concatenate(
            [np.ones(keep_eq.sum()), np.ones(sel_up.sum()), -np.ones(sel_dn.sum())]
        )
        rows = np.concatenate(
            [ar[keep_eq], neq + up_row[rin[sel_up]], neq + n_up + dn_row[rin[sel_dn]]]
        )
        cols = np.concatenate([ac[keep_eq], ac[sel_up], ac[sel_dn]])
        self._A = _Sparse(rows, cols, (neq + n_up + int(self._dn.sum()), prob.n_var))
        cones = [clarabel.ZeroConeT(neq), clarabel.NonnegativeConeT(n_up + int(self._dn.sum()))]
        settings = clarabel.DefaultSettings()
        settings.verbose = False
        settings.max_iter = self.ctrl.max_iter
        settings.presolve_enable = False  # keeps the row layout, so the data can be updated
        self.solver = clarabel.DefaultSolver(
            P,
            prob.linear_cost(),
            self._A.csc(self._a_sign * av[self._a_src]),
            self._b(lo, hi),
            cones,
            settings,
        )
        self.solve_times = []
        self.iterations = []

    def _b(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        neq = self.prob.n_eq
        return np.concatenate([lo[:neq], hi[neq:][self._up], -lo[neq:][self._dn]])

    def step(self, t: float, y: np.ndarray, ref: np.ndarray) -> np.ndarray:
        """Solve (M4)-(M5) at the sample ``t`` and return ``u_op + v_ff,0 + delta_0``."""
        prob = self.prob
        N = prob.N
        k = round(t / self.Ts)
        models = self.models[k : k + N]
        v_ff, c = prob.reference_terms(self.xr[k : k + N + 1], models)
        xi0 = np.empty(NX)
        e = y[0:3] - ref[0:3]
        xi0[list(ACT_POS)] = e
        xi0[list(ACT_RATE)] = y[5:8] - ref[3:6]
        xi0[6], xi0[7], xi0[8], xi0[9] = y[3], y[8], y[4], y[9]
        xi0[10:] = self.z
        lo, hi = prob.bounds(xi0, v_ff, c)
        started = time.perf_counter()
        if self.ctrl.model == "target":
            self.solver.update(b=self._b(lo, hi))
        else:  # this sample's stage models into the dynamics rows
            av = self._values
            av[self._stage_pos] = self._stage_values[k : k + N]
            self.solver.update(A=self._A.data(self._a_sign * av[self._a_src]), b=self._b(lo, hi))
        sol = self.solver.solve()
        self.solve_times.append(time.perf_counter() - started)
        status = str(sol.status)
        if status not in ("Solved", "AlmostSolved"):
            raise HostControlError(
                f"the QP solve ended {status!r} after {sol.iterations} iterations"
            )
        self.iterations.append(int(sol.iterations))
        w = np.asarray(sol.x)
        delta = w[prob.iu(0) : prob.iu(0) + NU]
        u = prob.u_op + v_ff[0] + delta
        u = np.minimum(np.maximum(u, -prob.u_max), prob.u_max)  # within the solver's tolerance
        for i in range(3):
            limited = abs(u[i]) >= prob.u_max[i] * (1.0 - 1e-6)
            if not (limited and e[i] * u[i] < 0.0):  # (M7)
                self.z[i] += self.Ts * e[i]
        slack = float(np.max(w[prob.islack(1) :]))
        self._signals = np.array([sol.iterations, sol.obj_val, slack, *self.z])
        return u

    def signals(self) -> np.ndarray:
        """``mpc_iterations, mpc_cost, mpc_swing_slack, z_alpha, z_x, z_l`` after the step."""
        return self._signals

    def stats(self) -> dict[str, float]:
        """Solve times and iterations of the run so far."""
        if not self.solve_times:
            return {}
        ms = np.array(self.solve_times) * 1e3
        return {
            "qp_solves": float(ms.size),
            "qp_solve_ms_median": float(np.median(ms)),
            "qp_solve_ms_max": float(np.max(ms)),
            "qp_iterations_median": float(np.median(self.iterations)) if self.iterations else 0.0,
        }
