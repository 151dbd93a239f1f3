"""``resolver bench qp``: the QP backends on the SQP's real subproblems.

The subproblems are recorded while the SQP smooths the robustness battery's paths (the
speed-free stage and the stage with the limits, from the smoothest path and from a start
that breaks the limits, as resolve runs them), then every backend solves every recorded
subproblem from scratch: time, iterations, caps, failures, constraint violation and the
objective against the first backend.
"""

from __future__ import annotations

import math
import time

import numpy as np
import scipy.sparse as sp

from ..errors import ResolverError
from ..path.context import build_context, path_frame
from ..path.corridor import initial_alpha
from ..path.qp_backends import QP_SOLVERS, QPBackend, QPProblem, QPSolution, make_backend
from ..path.sqp import smooth
from .battery import battery
from .bench_table import Row

UNLIMITED = np.full(7, 1e20)


class Recorder:
    """A backend that solves with another and keeps every subproblem."""

    def __init__(self, inner: QPBackend) -> None:
        self.inner = inner
        self.problems: list[QPProblem] = []

    def solve(self, problem: QPProblem, warm: np.ndarray | None) -> QPSolution:
        self.problems.append(problem)
        return self.inner.solve(problem, warm)


def record(count: int, max_waypoints: int, eps: float) -> list[QPProblem]:
    """The subproblems of the SQP on ``count`` battery paths (configuration 0..7, the first
    with a corridor)."""
    problems: list[QPProblem] = []
    for case in battery(count=count, seed=7, max_waypoints=max_waypoints):
        try:
            frame = path_frame(case.arm, case.poses, case.times, case.scene)
        except ResolverError:
            continue
        for cfg in range(8):
            ctx = build_context(frame, cfg)
            if ctx.corridor is None:
                continue
            lo, hi = ctx.corridor.lo, ctx.corridor.hi
            start = initial_alpha(ctx.corridor, ctx.targets, None)
            arm = frame.arm
            recorder = Recorder(make_backend("osqp", eps))
            free = smooth(ctx.functions, ctx.cost, lo, hi, start, UNLIMITED, None,
                          max_iterations=30, backend=recorder)  # fmt: skip
            for alpha0 in (free.alpha, start):
                smooth(ctx.functions, ctx.cost, lo, hi, alpha0, arm.velocity, arm.acceleration,
                       max_iterations=30, backend=recorder)  # fmt: skip
            # The banded solver takes most steps; only the subproblems it passed on count.
            problems += recorder.problems
            break
    return problems


def _violation(problem: QPProblem, x: np.ndarray) -> float:
    Ax = problem.A @ x
    return float(np.maximum(np.maximum(problem.lower - Ax, Ax - problem.upper), 0.0).max())


def _objective(problem: QPProblem, x: np.ndarray) -> float:
    P = problem.P + sp.triu(problem.P, k=1).T
    return float(0.5 * x @ (P @ x) + problem.q @ x)


def suite_qp(quick: bool = False) -> list[Row]:
    """Every backend of :data:`QP_SOLVERS` on the recorded subproblems (a row saying so for
    each that is not installed)."""
    eps = 1e-6
    problems = record(8 if quick else 24, 300 if quick else 1000, eps)
    rows = [Row("recorded subproblems", len(problems), "count")]
    reference: dict[int, float] = {}
    for name in QP_SOLVERS:
        try:
            make_backend(name, eps)
        except ResolverError as exc:  # a backend qpsolvers offers but this machine lacks
            rows.append(Row(f"{name}, per subproblem", math.nan, "ms", note=str(exc)))
            continue
        times, iterations, capped, failed, violation, gap = [], [], 0, 0, 0.0, 0.0
        for i, problem in enumerate(problems):
            backend = make_backend(name, eps)
            started = time.perf_counter()
            solution = backend.solve(problem, None)
            times.append(time.perf_counter() - started)
            iterations.append(solution.iterations)
            capped += solution.capped
            if solution.x is None:
                failed += 1
                continue
            violation = max(violation, _violation(problem, solution.x))
            value = _objective(problem, solution.x)
            if i in reference:
                gap = max(gap, abs(value - reference[i]) / max(1.0, abs(reference[i])))
            else:
                reference[i] = value
        median = float(np.median(times)) * 1e3 if times else math.nan
        note = (
            f"p90 {np.percentile(times, 90) * 1e3:.1f} ms, max {max(times) * 1e3:.1f} ms, "
            f"iterations ≤ {max(iterations)}, capped {capped}, no solution {failed}, "
            f"violation ≤ {violation:.1e}, objective gap ≤ {gap:.1e}"
        )
        rows.append(Row(f"{name}, per subproblem", median, "ms", note=note))
    return rows
