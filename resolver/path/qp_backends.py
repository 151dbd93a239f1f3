"""QP solvers behind the SQP's steps, one signature: a :class:`QPProblem` in, a
:class:`QPSolution` with status and iterations out.

The SQP scales every subproblem before it gets here (objective to O(1); see
:meth:`resolver.path.sqp.SmoothingQP.solve`), so one tolerance serves all backends.
``"osqp"`` keeps one OSQP object per path and updates it in place (its sparsity never changes);
the others go through qpsolvers. ``resolver bench qp`` measures them on captured subproblems.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
import scipy.sparse as sp

from ..errors import InvalidInput

QP_SOLVERS = ("osqp", "clarabel", "piqp", "proxqp", "qpalm", "daqp", "highs")
"""Backends :class:`resolver.ResolveOptions` accepts as ``qp_solver``."""

BOUND_INF = 1e12
"""Bounds beyond this magnitude mean "no bound"."""

MAX_ITERATIONS = 4000
"""Iteration cap of the iterative backends; reaching it is counted and reported, never silent."""


@dataclass(frozen=True)
class QPProblem:
    """minimise ½ xᵀPx + qᵀx subject to lower ≤ Ax ≤ upper.

    Attributes:
        P: (n, n) upper triangle of the positive semi-definite cost matrix, CSC.
        q: (n,) linear cost.
        A: (m, n) constraint matrix, CSC.
        lower, upper: (m,) bounds (−inf / +inf allowed).
    """

    P: sp.csc_matrix
    q: np.ndarray
    A: sp.csc_matrix
    lower: np.ndarray
    upper: np.ndarray


@dataclass(frozen=True)
class QPSolution:
    """Outcome of one QP.

    Attributes:
        x: (n,) the solution, or None when the backend found none.
        status: ``"solved"``, ``"infeasible"``, ``"max_iterations"`` or ``"error"``.
        detail: the backend's own status word.
        iterations: the backend's iterations (0 where it does not say).
    """

    x: np.ndarray | None
    status: str
    detail: str
    iterations: int

    @property
    def capped(self) -> bool:
        return self.status == "max_iterations"


class QPBackend(Protocol):
    """A QP solver for a sequence of subproblems with one sparsity pattern."""

    def solve(self, problem: QPProblem, warm: np.ndarray | None) -> QPSolution:
        """Solve ``problem``, warm-started from ``warm`` where the backend can use it."""
        ...


class OSQPBackend:
    """OSQP, set up on the first problem and updated in place for the next ones."""

    def __init__(self, eps: float) -> None:
        import osqp

        self._solver = osqp.OSQP()
        self._settings = dict(
            verbose=False,
            eps_abs=eps,
            eps_rel=eps,
            eps_prim_inf=1e-6,
            # Polishing prints to the C stdout whatever the verbosity, and the SQP re-checks
            # every step on the exact closed form anyway.
            polishing=False,
            warm_starting=True,
            max_iter=MAX_ITERATIONS,
            adaptive_rho=True,
        )
        self._ready = False

    def solve(self, problem: QPProblem, warm: np.ndarray | None) -> QPSolution:
        if not self._ready:
            self._solver.setup(
                problem.P, problem.q, problem.A, problem.lower, problem.upper, **self._settings
            )
            self._ready = True
        else:
            self._solver.update(
                q=problem.q, l=problem.lower, u=problem.upper, Px=problem.P.data, Ax=problem.A.data
            )
        result = self._solver.solve(raise_error=False)  # the status is read here
        detail = str(result.info.status)
        iterations = int(result.info.iter)
        if detail in ("solved", "solved inaccurate"):
            return QPSolution(np.asarray(result.x), "solved", detail, iterations)
        if "infeasible" in detail:
            return QPSolution(None, "infeasible", detail, iterations)
        if "maximum iterations" in detail:
            return QPSolution(None, "max_iterations", detail, iterations)
        return QPSolution(None, "error", detail, iterations)


class QPALMBackend:
    """QPALM through its own interface: the two-sided rows go in as they are (through
    qpsolvers they are split into twice as many one-sided ones), which halves its time on the
    SQP's subproblems."""

    def __init__(self, eps: float) -> None:
        import qpalm

        self._qpalm = qpalm
        self._settings = qpalm.Settings()
        self._settings.verbose = 0
        self._settings.eps_abs = eps
        self._settings.eps_rel = eps
        self._settings.max_iter = MAX_ITERATIONS

    def solve(self, problem: QPProblem, warm: np.ndarray | None) -> QPSolution:
        qpalm = self._qpalm
        n, m = problem.P.shape[0], problem.A.shape[0]
        data = qpalm.Data(n, m)
        data.Q = (problem.P + sp.triu(problem.P, k=1).T).tocsc()  # the full symmetric matrix
        data.q = problem.q
        data.A = problem.A
        data.bmin = np.maximum(problem.lower, -BOUND_INF)
        data.bmax = np.minimum(problem.upper, BOUND_INF)
        try:
            solver = qpalm.Solver(data, self._settings)
            if warm is not None:
                solver.warm_start(warm, None)
            solver.solve()
        except Exception as exc:  # a backend's own failure is a status, not a crash
            return QPSolution(None, "error", f"{type(exc).__name__}: {exc}", 0)
        info = solver.info
        detail, iterations = str(info.status), int(info.iter)
        x = np.asarray(solver.solution.x)
        if info.status_val == qpalm.Info.SOLVED and np.isfinite(x).all():
            return QPSolution(x.copy(), "solved", detail, iterations)
        if info.status_val == qpalm.Info.MAX_ITER_REACHED:
            return QPSolution(None, "max_iterations", detail, iterations)
        if info.status_val in (qpalm.Info.PRIMAL_INFEASIBLE, qpalm.Info.DUAL_INFEASIBLE):
            return QPSolution(None, "infeasible", detail, iterations)
        return QPSolution(None, "error", detail, iterations)


class QpsolversBackend:
    """Any solver qpsolvers offers, one call per subproblem."""

    def __init__(self, name: str, eps: float) -> None:
        import qpsolvers

        if name not in qpsolvers.available_solvers:
            raise InvalidInput(
                f"qp_solver: {name!r} is not installed; available: "
                f"{sorted(qpsolvers.available_solvers)}"
            )
        self.name = name
        self.eps = eps

    def solve(self, problem: QPProblem, warm: np.ndarray | None) -> QPSolution:
        import qpsolvers

        P = (problem.P + sp.triu(problem.P, k=1).T).tocsc()  # the full symmetric matrix
        # Two-sided rows as G x ≤ h for the solvers that take no ranges; bounds past
        # ±BOUND_INF (the SQP's "no limit") are left out: some backends fail on them.
        A = problem.A.tocsr()
        upper = np.flatnonzero(problem.upper < BOUND_INF)
        lower = np.flatnonzero(problem.lower > -BOUND_INF)
        G = sp.vstack([A[upper], -A[lower]]).tocsc()
        h = np.concatenate([problem.upper[upper], -problem.lower[lower]])
        qp = qpsolvers.Problem(P, problem.q, G, h)
        try:
            solution = qpsolvers.solve_problem(
                qp, solver=self.name, **_settings(self.name, self.eps)
            )
        except Exception as exc:  # a backend's own failure is a status, not a crash
            return QPSolution(None, "error", f"{type(exc).__name__}: {exc}", 0)
        iterations = _iterations(solution.extras)
        if solution.found and solution.x is not None and np.isfinite(solution.x).all():
            return QPSolution(np.asarray(solution.x), "solved", "found", iterations)
        capped = iterations >= MAX_ITERATIONS
        return QPSolution(
            None, "max_iterations" if capped else "infeasible", "not found", iterations
        )


def make_backend(name: str, eps: float) -> QPBackend:
    """The backend called ``name`` (one of :data:`QP_SOLVERS`) at tolerance ``eps``."""
    if name == "osqp":
        return OSQPBackend(eps)
    if name == "qpalm":
        return QPALMBackend(eps)
    if name not in QP_SOLVERS:
        raise InvalidInput(f"qp_solver: expected one of {QP_SOLVERS}, got {name!r}")
    return QpsolversBackend(name, eps)


def _settings(name: str, eps: float) -> dict:
    if name == "clarabel":
        return {"tol_gap_abs": eps, "tol_gap_rel": eps, "tol_feas": eps, "max_iter": 200}
    if name == "piqp":
        return {"eps_abs": eps, "eps_rel": eps, "max_iter": 250}
    if name == "proxqp":
        return {"eps_abs": eps, "eps_rel": 0.0, "max_iter": MAX_ITERATIONS}
    if name == "qpalm":
        return {"eps_abs": eps, "eps_rel": eps, "maxiter": MAX_ITERATIONS}
    if name == "highs":
        return {}
    return {}


def _iterations(extras: dict) -> int:
    for key in ("iter", "iterations", "num_iter", "iter_count"):
        value = extras.get(key) if isinstance(extras, dict) else None
        if isinstance(value, (int, np.integer)):
            return int(value)
    info = extras.get("info") if isinstance(extras, dict) else None
    for key in ("iter", "iterations", "iter_ext"):
        value = getattr(info, key, None)
        if isinstance(value, (int, np.integer)):
            return int(value)
    return 0
