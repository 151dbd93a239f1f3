"""Smoothing of α(t) by sequential quadratic programming.

Variables are the redundancy angles α_k of the N waypoints (rad). Each iteration linearises the
closed-form joints q_k(α_k) ≈ q_k + g_k δ_k (Gauss-Newton, g_k = dq/dα), adds the curvature of
q_k(α_k) (diagonal, since q_k depends on α_k alone: Newton's Hessian at the cost of one more
closed form) and solves a banded QP in the steps δ:

    minimise  Σ_k ‖W^½ (dt̄² a_k)‖² + ε Σ_k ‖W^½ dt̄ v_k‖² + λ Σ_k (α_k − target_k)²
    subject to corridor bounds lo_k ≤ α_k ≤ hi_k, a trust region |δ_k| ≤ ρ,
               |v_k,i| ≤ vmax_i and, optionally, |a_k,i| ≤ amax_i,

with v_k and a_k the finite-difference joint velocities and accelerations (non-uniform times;
dt̄² a_k is the plain second difference q_{k+1} − 2q_k + q_{k−1} when the times are uniform).
Where no speed or acceleration row binds, the step is a box-constrained QP with a
pentadiagonal P, solved exactly by :mod:`resolver.path.box_qp`; the rest go to a QP backend
(:mod:`resolver.path.qp_backends`, QPALM by default). Steps are accepted on the exact cost, and
every result is re-checked against the exact closed form by the caller.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ..errors import InvalidInput
from ..model.joint_functions import PathFunctions
from .box_qp import box_qp
from .cost import PathCost, unwrap_q
from .qp_backends import QPBackend, QPProblem, make_backend
from .result import BackendStatus

BANDED = "solved (banded active set)"
"""Status of a step that the banded active-set solver found, with no speed row binding."""

EXTRAPOLATION = (2.0, 4.0, 8.0, 16.0, 32.0)
"""Multiples of an accepted step tried along its direction (see :func:`_iterate`)."""

RELAXATION = (0.5, 0.0)
"""How much of a violated speed row a softened QP still demands (see :meth:`SmoothingQP.solve`)."""

STALL_WINDOW = 15
STALL_PROGRESS = 0.01
STALL_EXCESS = 1e-6
"""An SQP whose largest excess over a limit (rad per step) stays above 1e-6 and has not shrunk
by 1 % in 15 iterations stops with status 'infeasible': from there it does not find the
limits' inside."""

TIGHTEN_ROUNDS = 3
"""Tightenings in a row that leave the largest excess as it was (within 1 %) end the iteration
with status 'infeasible': the steps no longer move α, so further ones change nothing."""

STALL = 1e-9
"""An accepted step that lowers the merit by less than this fraction ends the iteration."""

TAIL = 1e-5
TAIL_WINDOW = 3
"""Within the limits, the iteration also ends once its merit converges linearly with so short
a tail that what is left is below 1e-5 of the merit. With D1 and D2 the relative merit drops
summed over the two last windows of 3 accepted steps and ρ = D2 / D1 < 1 their ratio, the
windows to come can lower the merit by at most about D2 ρ / (1 − ρ). (Steps alternate in
kind, so single drops are too noisy for a rate.) The smoothness cost is nearly flat along
some profiles, where the SQP converges linearly at ρ ≈ 0.9 per step and would otherwise spend
most of its iterations on the last 0.1 %."""

SETTLED_RATE = 1e-2
"""See :func:`_settled`."""

MAX_SLOPE = 1e2
"""|dq/dα| is clipped here: the linearisation is meaningless past it (near q2 or q6 = 0)."""


@dataclass(frozen=True)
class SQPResult:
    """Outcome of :func:`smooth`.

    Attributes:
        alpha: (N,) the optimised α.
        iterations: SQP iterations taken.
        status: 'converged', 'max_iterations', 'infeasible' (the QP's constraints cannot all be
            met, e.g. velocity limits at these times) or 'solver_error'.
        cost: the exact objective at ``alpha``.
        qp_status: OSQP's status string of the last solve.
        capped: QP solves that stopped at their iteration cap.
    """

    alpha: np.ndarray
    iterations: int
    status: BackendStatus
    cost: float
    qp_status: str
    capped: int = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "status", BackendStatus(self.status))


class SmoothingQP:
    """The banded QP of one problem (N waypoints, one configuration), set up once."""

    def __init__(
        self,
        N: int,
        cost: PathCost,
        velocity: np.ndarray,
        acceleration: np.ndarray | None,
        backend: QPBackend,
    ) -> None:
        if N < 3:
            raise InvalidInput(f"poses: smoothing needs at least 3 waypoints, got {N}")
        self.N = N
        self.cost = cost
        self.vmax = velocity
        self.amax = acceleration
        # P: upper triangle of a pentadiagonal matrix, entries (k, k), (k, k+1), (k, k+2).
        rows, cols = [], []
        for off in range(3):
            idx = np.arange(N - off)
            rows.append(idx)
            cols.append(idx + off)
        self._p_rows = np.concatenate(rows)
        self._p_cols = np.concatenate(cols)
        # A: identity, then 7 velocity rows per step, then 7 acceleration rows per interior k.
        k = np.arange(N - 1)
        joint = np.arange(7)
        vel_rows = (k[:, None] * 7 + joint).ravel()
        a_rows = [np.arange(N), vel_rows, vel_rows]
        a_cols = [np.arange(N), np.repeat(k, 7), np.repeat(k + 1, 7)]
        self._m_vel = 7 * (N - 1)
        offset = N + self._m_vel
        if acceleration is not None:
            ki = np.arange(N - 2)
            acc_rows = (ki[:, None] * 7 + joint).ravel()
            for shift in range(3):
                a_rows.append(acc_rows + self._m_vel)
                a_cols.append(np.repeat(ki + shift, 7))
            offset += 7 * (N - 2)
        self._a_rows = np.concatenate([a_rows[0], *(r + N for r in a_rows[1:])])
        self._a_cols = np.concatenate(a_cols)
        self.m = offset
        self._sparse: tuple | None = None  # CSC patterns, built when a backend is first needed
        self.backend = backend
        self.capped = 0  # subproblems that stopped at the backend's iteration cap
        self.rows_bind = False  # once a banded step broke a row, the backend solves the rest
        self.active: tuple[np.ndarray, np.ndarray] | None = None  # last box QP's bounds held

    def solve(
        self,
        q: np.ndarray,
        g: np.ndarray,
        alpha: np.ndarray,
        lo: np.ndarray,
        hi: np.ndarray,
        radius: float,
        tighten: np.ndarray,
        h: np.ndarray | None = None,
        relax: float = 1.0,
    ):
        """One QP for the step δ at α, given q(α) (unwrapped), g = dq/dα and optionally
        h = d²q/dα², which adds the curvature of q(α) to the Gauss-Newton model.

        ``relax`` < 1 softens the speed and acceleration rows that the current α violates:
        each such row then asks for only ``1 − relax`` of the way back to its limit being
        given up (0 keeps the step from making the violation worse), so a start that breaks
        the limits still has a feasible QP that leads back inside them.

        Returns (δ or None, the backend's status word).
        """
        N, c = self.N, self.cost
        g = _clipped(g, MAX_SLOPE)
        s = c.scale
        w = c.w
        # Acceleration residuals r_k = s² a_k, whose Jacobian blocks on (k-1, k, k+1) are
        # s² c_k g (c = cm, c0, cp), and velocity residuals u_k = s v_k, whose blocks on
        # (k, k+1) are ∓(s/dt_k) g. Their products in P reduce to the weighted inner
        # products of g's rows with each other (lags 0, 1, 2) and with the residuals: one
        # einsum each, instead of a product array per pair of blocks.
        acc0 = c.accelerations(q) * s * s
        vel0 = c.velocities(q) * s
        gw = g * w
        lag0 = _rows_dot(gw, g)
        lag1 = _rows_dot(gw[:-1], g[1:])
        lag2 = _rows_dot(gw[:-2], g[2:])
        s4 = 2.0 * s**4
        cm, c0, cp = c.cm, c.c0, c.cp
        u2 = 2.0 * c.eps * (s / c.dt) ** 2
        diag = np.zeros(N)
        diag[:-2] += s4 * cm * cm * lag0[:-2]
        diag[1:-1] += s4 * c0 * c0 * lag0[1:-1]
        diag[2:] += s4 * cp * cp * lag0[2:]
        diag[:-1] += u2 * lag0[:-1]
        diag[1:] += u2 * lag0[1:]
        off1 = -u2 * lag1
        off1[:-1] += s4 * cm * c0 * lag1[:-1]
        off1[1:] += s4 * c0 * cp * lag1[1:]
        off2 = s4 * cm * cp * lag2
        lin = _against_residuals(c, gw, acc0, vel0)
        if h is not None:
            # Newton's term Σ_i ∂F/∂q_ki · q''_ki: each q_k depends on α_k alone, so it is
            # diagonal. Gauss-Newton alone models the nearly flat directions of the
            # smoothness cost (a shift of the whole profile) so poorly that the SQP crawls
            # along them. Only its positive part is kept, so P stays positive semi-definite.
            curvature = _against_residuals(c, _clipped(h, MAX_SLOPE**2) * w, acc0, vel0)
        if c.lam:
            diag += 2.0 * c.lam
            lin += 2.0 * c.lam * (alpha - c.targets)
        # P stays definite where q is flat in α, by a shift of 1e-12 of the diagonal, but below
        # the centering term's 2λ (down to 1e-15 of it): on short time steps λ, which scales
        # with their fourth power, is far smaller, and 1e-12 made the flat profile direction
        # ten times too stiff, so the SQP crawled along it.
        top = max(1.0, float(diag.max()))
        diag += 1e-12 * top if not c.lam else min(1e-12 * top, max(0.2 * c.lam, 1e-15 * top))

        dq0 = np.diff(q, axis=0)
        vlim = self.vmax[None, :] * c.dt[:, None] - tighten[: self._m_vel].reshape(N - 1, 7)
        a_data = [np.ones(N), -g[:-1].ravel(), g[1:].ravel()]
        lower = [np.maximum(lo - alpha, -radius), (-vlim - dq0).ravel()]
        upper = [np.minimum(hi - alpha, radius), (vlim - dq0).ravel()]
        if self.amax is not None:
            a_data += [c.cm[:, None] * g[:-2], c.c0[:, None] * g[1:-1], c.cp[:, None] * g[2:]]
            a_data[3:] = [x.ravel() for x in a_data[3:]]
            alim = self.amax[None, :] - tighten[self._m_vel :].reshape(N - 2, 7)
            acc = c.accelerations(q)
            lower.append((-alim - acc).ravel())
            upper.append((alim - acc).ravel())
        lower = np.concatenate(lower)
        upper = np.concatenate(upper)
        if relax < 1.0:
            rows = slice(N, None)  # the α bounds hold at δ = 0 already (α stays in them)
            lower[rows] = np.where(lower[rows] > 0.0, relax * lower[rows], lower[rows])
            upper[rows] = np.where(upper[rows] < 0.0, relax * upper[rows], upper[rows])
        if (lower > upper).any():
            return None, "infeasible"
        # Most steps touch no constraint: then the QP's solution is the Newton step of the
        # banded (pentadiagonal) system, exact and far cheaper than OSQP's iterations, which
        # also stall in the nearly flat directions of a smoothness cost.
        # With q(α)'s curvature the model is Newton's, but it may be indefinite: then its
        # positive part only, which keeps P positive semi-definite for OSQP as well.
        models = (
            [diag]
            if h is None
            else [
                diag + np.maximum(curvature, -0.5 * diag),
                diag + np.maximum(curvature, 0.0),
            ]
        )
        for model in models if not self.rows_bind else ():
            step = box_qp(model, off1, off2, lin, lower[:N], upper[:N], self.active)
            if step is not None:
                self.active = (step <= lower[:N], step >= upper[:N])
                rows = self._rows_times(a_data, step)
                if (rows >= lower - 1e-12).all() and (rows <= upper + 1e-12).all():
                    return step, BANDED
                # Speed or acceleration rows bind: the QP backend takes the next steps too.
                self.rows_bind = True
                break
        diag = models[-1]
        p_perm, a_perm, p_structure, a_structure = self._sparsity()
        p_data = np.concatenate([diag, off1, off2])[p_perm]
        a_data = np.concatenate(a_data)[a_perm]
        # The smoothness cost is tiny (~1e-7) against O(1) bounds: scaled to O(1), the
        # backends' tolerances mean the same on every path and none crawls to its cap.
        scale = 1.0 / max(float(np.abs(p_data).max()), 1e-300)
        problem = QPProblem(
            P=sp.csc_matrix((p_data * scale, *p_structure), shape=(N, N)),
            q=lin * scale,
            A=sp.csc_matrix((a_data, *a_structure), shape=(self.m, N)),
            lower=lower,
            upper=upper,
        )
        solution = self.backend.solve(problem, None)
        self.capped += solution.capped
        if solution.x is None:
            return None, solution.status
        return solution.x, solution.detail

    def _sparsity(self) -> tuple:
        """The CSC orders and patterns of P and A, built on first use: most SQP runs take
        only banded steps and never need them (1.5 ms of a 14 ms run at N = 150)."""
        if self._sparse is None:
            N, m = self.N, self.m
            self._sparse = (
                _csc_permutation(self._p_rows, self._p_cols, (N, N)),
                _csc_permutation(self._a_rows, self._a_cols, (m, N)),
                _csc_structure(self._p_rows, self._p_cols, (N, N)),
                _csc_structure(self._a_rows, self._a_cols, (m, N)),
            )
        return self._sparse

    def _rows_times(self, a_parts, x: np.ndarray) -> np.ndarray:
        """A·x from the unpermuted COO parts of A (identity, velocity, acceleration blocks)."""
        values = np.concatenate(a_parts)
        out = np.zeros(self.m)
        np.add.at(out, self._a_rows, values * x[self._a_cols])
        return out


def _clipped(x: np.ndarray, limit: float) -> np.ndarray:
    """x clipped to [−limit, limit], NaN as 0: np.nan_to_num's values, at a fraction of its
    cost."""
    out = np.clip(x, -limit, limit)
    out[np.isnan(out)] = 0.0
    return out


def _against_residuals(
    cost: PathCost, x: np.ndarray, acc0: np.ndarray, vel0: np.ndarray
) -> np.ndarray:
    """(N,) Σ_i ∂F/∂q_ki · x_ki for per-joint rows x (N, 7), F the smoothness cost at the
    residuals acc0 = s² a (N − 2, 7) and vel0 = s v (N − 1, 7): with x = W·dq/dα the gradient
    in α, with x = W·d²q/dα² the curvature of q(α) that Newton's model adds."""
    s = cost.scale
    s2 = 2.0 * s * s
    u1 = 2.0 * cost.eps * (s / cost.dt)
    out = np.zeros(x.shape[0])
    out[:-2] += s2 * cost.cm * _rows_dot(x[:-2], acc0)
    out[1:-1] += s2 * cost.c0 * _rows_dot(x[1:-1], acc0)
    out[2:] += s2 * cost.cp * _rows_dot(x[2:], acc0)
    out[:-1] -= u1 * _rows_dot(x[:-1], vel0)
    out[1:] += u1 * _rows_dot(x[1:], vel0)
    return out


def _rows_dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise inner products of two (K, 7) arrays."""
    return np.einsum("ij,ij->i", a, b)


def _csc_permutation(rows: np.ndarray, cols: np.ndarray, shape) -> np.ndarray:
    """The order in which COO entries appear in the CSC data array of the same pattern."""
    marker = sp.csc_matrix((np.arange(1, rows.size + 1, dtype=float), (rows, cols)), shape=shape)
    return marker.data.astype(np.int64) - 1


def _csc_structure(rows: np.ndarray, cols: np.ndarray, shape):
    marker = sp.csc_matrix((np.ones(rows.size), (rows, cols)), shape=shape)
    return marker.indices, marker.indptr


def smooth(
    functions: PathFunctions,
    cost: PathCost,
    lo: np.ndarray,
    hi: np.ndarray,
    alpha0: np.ndarray,
    velocity: np.ndarray,
    acceleration: np.ndarray | None,
    max_iterations: int = 30,
    tolerance: float = 1e-7,
    eps: float = 1e-6,
    qp_solver: str = "qpalm",
    backend: QPBackend | None = None,
) -> SQPResult:
    """Sequential QP over α with a trust region, from a feasible start ``alpha0``.

    ``backend`` replaces the ``qp_solver`` named (for instance to record the subproblems).

    Steps are accepted when they lower ``cost + μ·(velocity/acceleration excess)`` on the exact
    closed form; rejected steps shrink the trust region. Rows whose exact value still exceeds a
    limit after convergence are tightened by the excess and the iteration continues.
    """
    N = alpha0.size
    backend = make_backend(qp_solver, eps) if backend is None else backend
    qp = SmoothingQP(N, cost, velocity, acceleration, backend)
    alpha = np.clip(alpha0, lo, hi)
    mu = 1e3 * max(1.0, cost.value(unwrap_q(functions.q(alpha)), alpha))

    def merit(a):
        q = unwrap_q(functions.q(a))
        excess = _excess(cost, q, velocity, acceleration)
        return cost.value(q, a) + mu * float(excess.sum()), q, excess

    return _iterate(
        qp, functions, cost, lo, hi, alpha, velocity, acceleration, merit, max_iterations,
        tolerance,
    )  # fmt: skip


def _iterate(
    qp, functions, cost, lo, hi, alpha, velocity, acceleration, merit, max_iterations, tolerance
):
    N = alpha.size
    radius = 0.5
    tighten = np.zeros(qp.m - N)
    current, q, excess = merit(alpha)
    status = "max_iterations"
    qp_status = ""
    iterations = 0
    history: list[float] = []  # the largest excess over the limits, per iteration
    drops: list[float] = []  # relative merit decrease of each accepted step
    tightened: list[float] = []  # the largest excess at each tightening since the last progress
    while iterations < max_iterations:
        iterations += 1
        history.append(float(excess.max()))
        stuck = (
            len(history) > STALL_WINDOW
            and history[-1] > STALL_EXCESS
            and history[-1] >= (1.0 - STALL_PROGRESS) * history[-1 - STALL_WINDOW]
        )
        if stuck:  # the limits stay broken and the excess has stopped shrinking
            status = "infeasible"
            break
        g, h = functions.derivatives(alpha)
        step, qp_status = qp.solve(q, g, alpha, lo, hi, radius, tighten, h)
        for relax in RELAXATION:
            if step is not None or qp_status != "infeasible":
                break
            # The linearised limits cannot all be met from here: ask for part of the way.
            step, qp_status = qp.solve(q, g, alpha, lo, hi, radius, tighten, h, relax)
        if step is None:
            status = "infeasible" if qp_status == "infeasible" else "solver_error"
            break
        trial_alpha = np.clip(alpha + step, lo, hi)
        trial, trial_q, trial_excess = merit(trial_alpha)
        longest = float(np.abs(step).max())
        small = longest < tolerance
        before = current
        stalled = settled = False
        inside = longest < 0.5 * radius
        if trial <= current + 1e-12 * abs(current) or small:
            start = alpha
            alpha, current, q, excess = trial_alpha, trial, trial_q, trial_excess
            if longest >= 0.9 * radius:
                radius = min(2.0 * radius, 2.0)
            if not small and qp_status == BANDED:
                # Where q(α) curves the model the wrong way the QP must be made convex, which
                # overestimates the curvature and shortens every step: go further along the
                # accepted direction while the exact merit keeps falling. Not when speed or
                # acceleration rows shaped the step (OSQP's steps): they bind along it.
                for factor in EXTRAPOLATION:
                    if factor * longest > radius:
                        break
                    far = np.clip(start + factor * step, lo, hi)
                    value, far_q, far_excess = merit(far)
                    if not value < current:
                        break
                    alpha, current, q, excess = far, value, far_q, far_excess
            # Steps that no longer lower the merit measurably are the QP solver's noise.
            stalled = before - current <= STALL * abs(before)
            drops.append((before - current) / max(abs(before), 1e-300))
            # A full Newton step inside the trust region that gained little against the one
            # before: the iteration is converging fast, and one more step only confirms it.
            settled = inside and _settled(drops)
        else:
            radius *= 0.25
        if (stalled or settled or _short_tail(drops)) and not small and excess.max() <= 1e-10:
            status = "converged"
            break
        if small or radius < 1e-9:
            if excess.max() <= 1e-10:
                status = "converged"
                break
            tightened.append(float(excess.max()))
            if (
                len(tightened) >= TIGHTEN_ROUNDS
                and tightened[-1] >= 0.99 * tightened[-TIGHTEN_ROUNDS]
            ):
                status = "infeasible"
                break
            # The linearisation let an exact limit slip: tighten those rows and go on.
            tighten += np.where(excess > 0.0, 1.1 * excess + 1e-10, 0.0)
            radius = max(radius, 1e-3)
    return SQPResult(alpha, iterations, status, cost.value(q, alpha), qp_status, qp.capped)


def _settled(drops: list[float]) -> bool:
    """Whether the last relative merit drop is below :data:`TAIL` and below
    :data:`SETTLED_RATE` of the one before: at that rate ρ the steps to come can lower the
    merit by at most about drop·ρ / (1 − ρ), a hundredth of TAIL."""
    if len(drops) < 2 or drops[-2] <= 0.0:
        return False
    return 0.0 <= drops[-1] <= TAIL and drops[-1] <= SETTLED_RATE * drops[-2]


def _short_tail(drops: list[float]) -> bool:
    """Whether the merit's relative drops shrink geometrically with a tail below
    :data:`TAIL` (see there)."""
    if len(drops) < 2 * TAIL_WINDOW:
        return False
    earlier = sum(drops[-2 * TAIL_WINDOW : -TAIL_WINDOW])
    latest = sum(drops[-TAIL_WINDOW:])
    if earlier <= 0.0 or latest >= earlier:
        return False
    rate = latest / earlier
    return latest * rate / (1.0 - rate) <= TAIL


def _excess(cost: PathCost, q: np.ndarray, velocity, acceleration) -> np.ndarray:
    """Exact excess over the velocity (and acceleration) limits, row by row as in the QP."""
    vel = np.abs(np.diff(q, axis=0)) - velocity[None, :] * cost.dt[:, None]
    parts = [np.maximum(vel, 0.0).ravel()]
    if acceleration is not None:
        acc = np.abs(cost.accelerations(q)) - acceleration[None, :]
        parts.append(np.maximum(acc, 0.0).ravel())
    return np.concatenate(parts)
