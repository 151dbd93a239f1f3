"""resolver.qp: the smoothing objective, the banded box QP and the SQP over α."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import lsq_linear, minimize

import resolver as rs
from resolver.model.joint_functions import path_functions
from resolver.path import box_qp as bq
from resolver.path import sqp as qp
from resolver.path.cost import CostWeights, PathCost
from resolver.path.qp_backends import make_backend
from resolver.tools.bench import line_path


def _hand_cost(t, q, alpha, w, eps, lam, targets):
    """The objective term by term, straight from the module docstring, with plain loops."""
    N = len(t)
    h = np.diff(t)
    s = sum(h) / len(h)
    total = 0.0
    for k in range(1, N - 1):
        for j in range(7):
            # Second derivative of the parabola through the three samples.
            a = 2.0 * ((q[k + 1, j] - q[k, j]) / h[k] - (q[k, j] - q[k - 1, j]) / h[k - 1])
            a /= h[k - 1] + h[k]
            total += w[j] * (s * s * a) ** 2
    for k in range(N - 1):
        for j in range(7):
            total += eps * w[j] * (s * (q[k + 1, j] - q[k, j]) / h[k]) ** 2
    if targets is not None:
        for k in range(N):
            total += lam * (alpha[k] - targets[k]) ** 2
    return total


# ---------------------------------------------------------------- PathCost


def test_path_cost_matches_a_hand_computation_on_a_tiny_case():
    t = np.array([0.0, 0.1, 0.35, 0.5, 0.9])
    q = np.arange(35, dtype=float).reshape(5, 7) ** 1.5 / 50.0
    q[2] -= 0.3
    alpha = np.array([0.1, -0.2, 0.3, 0.0, 0.5])
    targets = np.array([0.0, 0.1, 0.2, 0.3, 0.4])
    w = np.array([1.0, 2.0, 0.5, 1.5, 0.1, 3.0, 1.0])
    cost = PathCost(t, CostWeights(w, 0.01, 0.3), targets)
    expected = _hand_cost(t, q, alpha, w, 0.01, 0.3, targets)
    assert cost.value(q, alpha) == pytest.approx(expected, rel=1e-13)


def test_path_cost_three_waypoints_by_hand():
    # One joint moves: q = 0, 1, 4 at t = 0, 1, 3 (steps 1 and 2, s = 1.5).
    t = np.array([0.0, 1.0, 3.0])
    q = np.zeros((3, 7))
    q[:, 2] = [0.0, 1.0, 4.0]
    # a = 2 (3/2 − 1/1) / 3 = 1/3; (s² a)² = (2.25/3)² = 0.5625.
    # velocities 1 and 1.5: ε s² (1 + 2.25) = 0.1 · 2.25 · 3.25 = 0.73125.
    # λ ((0.5 − 0)² + (0 − 0)² + (−1 − 1)²) = 2 · 4.25 = 8.5.
    cost = PathCost(t, CostWeights(np.ones(7), 0.1, 2.0), np.array([0.0, 0.0, 1.0]))
    assert cost.value(q, np.array([0.5, 0.0, -1.0])) == pytest.approx(
        0.5625 + 0.73125 + 8.5, rel=1e-14
    )
    # Without targets λ plays no part.
    plain = PathCost(t, CostWeights(np.ones(7), 0.1, 2.0), None)
    assert plain.value(q, np.array([0.5, 0.0, -1.0])) == pytest.approx(0.5625 + 0.73125)


def test_path_cost_finite_differences_are_exact_for_quadratics():
    rng = np.random.default_rng(11)
    t = np.cumsum(rng.uniform(0.05, 0.2, 12))
    b = rng.normal(size=7)
    c = rng.normal(size=7)
    q = 0.5 * b * t[:, None] ** 2 + c * t[:, None]
    cost = PathCost(t, CostWeights(np.ones(7), 0.0, 0.0), None)
    np.testing.assert_allclose(cost.accelerations(q), np.broadcast_to(b, (10, 7)), atol=1e-9)
    # Velocities are the slopes of the chords: the derivative at each step's midpoint.
    mid = 0.5 * (t[1:] + t[:-1])
    np.testing.assert_allclose(cost.velocities(q), b * mid[:, None] + c, atol=1e-12)
    # A linear motion has no acceleration cost; only ε ‖s v‖² remains.
    line = c * t[:, None]
    eps_cost = PathCost(t, CostWeights(np.ones(7), 0.25, 0.0), None)
    s = np.mean(np.diff(t))
    expected = 0.25 * (len(t) - 1) * s * s * float(c @ c)
    assert eps_cost.value(line, np.zeros(len(t))) == pytest.approx(expected, rel=1e-12)


def test_path_cost_uniform_times_use_the_plain_second_difference():
    rng = np.random.default_rng(12)
    t = np.linspace(0.0, 2.0, 9)
    q = rng.normal(size=(9, 7))
    cost = PathCost(t, CostWeights(np.ones(7), 0.0, 0.0), None)
    second = q[2:] - 2.0 * q[1:-1] + q[:-2]
    s = t[1] - t[0]
    np.testing.assert_allclose(cost.accelerations(q) * s * s, second, atol=1e-12)
    assert cost.value(q, np.zeros(9)) == pytest.approx(float((second**2).sum()), rel=1e-12)


# ---------------------------------------------------------------- the banded box QP


def _pentadiagonal_problem(rng, N, active="mixed"):
    """½ xᵀPx + linᵀx with P = AᵀA, A upper triangular with two superdiagonals."""
    A = np.diag(rng.uniform(0.5, 2.0, N))
    A += np.diag(rng.uniform(-0.8, 0.8, N - 1), 1)
    A += np.diag(rng.uniform(-0.8, 0.8, N - 2), 2)
    b = rng.normal(0.0, 2.0, N)
    P = A.T @ A
    lin = -A.T @ b
    if active == "none":
        lower, upper = np.full(N, -1e3), np.full(N, 1e3)
    elif active == "all":
        x_free = np.linalg.solve(P, -lin)
        lower = x_free + rng.uniform(0.1, 0.5, N)
        upper = lower + rng.uniform(0.1, 0.5, N)
    else:
        lower = rng.uniform(-1.0, 0.0, N)
        upper = lower + rng.uniform(0.0, 1.5, N)
        fixed = rng.random(N) < 0.1
        upper[fixed] = lower[fixed]
    upper = np.maximum(upper, lower)
    return A, b, P, lin, lower, upper


def _smoothness_least_squares(N, ridge):
    """A = [second differences; ridge·I] (the SQP's smoothness cost, nearly singular without
    the ridge) and P = AᵀA."""
    A = np.vstack([np.diff(np.eye(N), 2, axis=0), ridge * np.eye(N)])
    return A, A.T @ A


def _bvls_reference(A, b, lower, upper):
    """The box-constrained least squares min ‖Ax − b‖² by scipy's BVLS (which wants
    lower < upper: variables whose bounds coincide are substituted)."""
    fixed = lower == upper
    reference = lower.copy()
    if (~fixed).any():
        rest = lsq_linear(
            A[:, ~fixed],
            b - A[:, fixed] @ lower[fixed],
            bounds=(lower[~fixed], upper[~fixed]),
            method="bvls",
            tol=1e-15,
        )
        reference[~fixed] = rest.x
    return reference


def _assert_kkt(P, lin, lower, upper, x, tol):
    """The KKT conditions of the box QP, the certificate of its optimum: x in the box, the
    gradient zero where x is free and pushing outward where it is held."""
    assert (x >= lower).all() and (x <= upper).all()
    grad = P @ x + lin
    tol = tol * max(1.0, float(np.abs(lin).max()))
    at_lower, at_upper = x <= lower + 1e-12, x >= upper - 1e-12
    free = ~at_lower & ~at_upper
    box = upper > lower  # a pinned variable's multiplier may have either sign
    assert np.abs(grad[free]).max(initial=0.0) <= tol
    assert (grad[at_lower & box] >= -tol).all() and (grad[at_upper & box] <= tol).all()


@pytest.mark.parametrize("seed", range(12))
@pytest.mark.parametrize("active", ["mixed", "none", "all"])
def test_box_qp_matches_scipy_bounded_least_squares(seed, active):
    rng = np.random.default_rng(100 + seed)
    N = int(rng.integers(3, 40))
    A, b, P, lin, lower, upper = _pentadiagonal_problem(rng, N, active)
    diag = np.diag(P).copy()
    off1 = np.diag(P, 1).copy()
    off2 = np.diag(P, 2).copy()
    assert np.allclose(np.triu(P, 3), 0.0)
    x = bq.box_qp(diag, off1, off2, lin, lower, upper)
    assert x is not None
    np.testing.assert_allclose(x, _bvls_reference(A, b, lower, upper), atol=1e-8)
    _assert_kkt(P, lin, lower, upper, x, 1e-8)


@pytest.mark.parametrize("seed", range(8))
@pytest.mark.parametrize("start", ["warm", "peaks"])
def test_each_primal_active_set_start_is_exact_where_it_settles(seed, start):
    """The warm start (from a random guess of the active set) and the peaks-only additions
    each reach BVLS's solution whenever they settle, and most do."""
    rng = np.random.default_rng(300 + seed)
    settled = 0
    for _ in range(6):
        N = int(rng.integers(5, 60))
        A, b, P, lin, lower, upper = _pentadiagonal_problem(rng, N, "mixed")
        bands = np.diag(P).copy(), np.diag(P, 1).copy(), np.diag(P, 2).copy()
        if start == "warm":
            guess_lower = rng.random(N) < 0.2
            guess = (guess_lower, ~guess_lower & (rng.random(N) < 0.2))
            x = bq._primal_active_set(*bands, lin, lower, upper, active=guess)
        else:
            x = bq._primal_active_set(*bands, lin, lower, upper, peaks_only=True)
        if x is None:
            continue
        settled += 1
        np.testing.assert_allclose(x, _bvls_reference(A, b, lower, upper), atol=1e-8)
    assert settled >= 4


def test_peaks_only_settles_a_trust_region_overshoot_in_a_few_rounds(monkeypatch):
    """A smoothness-like P whose unconstrained minimum is a wide bump far past the upper
    bound (a trust region the Newton step overshoots along 100 variables): the optimum
    touches the bound at a few points, which adding the worst violation of each run finds in
    a few banded solves, where adding every violated bound peels the stretch two variables a
    round."""
    N = 150
    A, P = _smoothness_least_squares(N, 1e-3)
    s = np.linspace(0.0, 1.0, N)
    bump = 3.0 * np.exp(-(((s - 0.5) / 0.25) ** 2))
    b = A @ bump  # the unconstrained minimum is the bump itself
    lin = -A.T @ b
    lower, upper = np.full(N, -0.5), np.full(N, 0.5)
    assert (bump > upper).sum() >= 80
    calls = []
    solve = bq._solve_with_fixed
    monkeypatch.setattr(bq, "_solve_with_fixed", lambda *a: calls.append(1) or solve(*a))
    bands = np.diag(P).copy(), np.diag(P, 1).copy(), np.diag(P, 2).copy()
    x = bq._primal_active_set(*bands, lin, lower, upper, peaks_only=True)
    assert x is not None and len(calls) <= 6
    # KKT, the certificate of a convex QP's optimum (BVLS itself stops short on a P this
    # ill-conditioned, cond ~ 1e7): the gradient vanishes where x is free and pushes outward
    # where it is held.
    grad = P @ x + lin
    held = x >= upper - 1e-12
    assert np.abs(grad[~held]).max() <= 1e-12 and (grad[held] <= 0.0).all()
    assert (x >= lower).all() and 1 <= held.sum() <= 10  # it touches the bound at points
    calls.clear()
    assert bq._primal_active_set(*bands, lin, lower, upper, max_rounds=20) is None
    assert len(calls) == 20  # the plain additions were still peeling


@pytest.mark.parametrize("seed", range(10))
@pytest.mark.parametrize("active", ["mixed", "all"])
def test_dual_active_set_settles_every_problem_at_its_optimum(seed, active):
    """Goldfarb and Idnani's method alone, on random well-posed problems (against BVLS) and
    on smoothness-like ill-conditioned ones (against KKT, where BVLS itself stops short)."""
    rng = np.random.default_rng(500 + seed)
    N = int(rng.integers(3, 80))
    A, b, P, lin, lower, upper = _pentadiagonal_problem(rng, N, active)
    bands = np.diag(P).copy(), np.diag(P, 1).copy(), np.diag(P, 2).copy()
    x = bq._dual_active_set(*bands, lin, lower, upper)
    np.testing.assert_allclose(x, _bvls_reference(A, b, lower, upper), atol=1e-8)
    _assert_kkt(P, lin, lower, upper, x, 1e-10)
    # Squared second differences with a tiny ridge, a random target far outside a box.
    N = int(rng.integers(50, 400))
    D = np.diff(np.eye(N), 2, axis=0)
    P = D.T @ D + 10.0 ** rng.uniform(-8, -4) * np.eye(N)
    target = np.cumsum(np.cumsum(rng.normal(0.0, 0.05, N)))
    lin = -P @ target
    radius = rng.uniform(0.05, 0.5)
    lower, upper = np.full(N, -radius), np.full(N, radius)
    lower[: int(rng.integers(0, 5))] = 0.0  # some α already on its corridor bound
    bands = np.diag(P).copy(), np.diag(P, 1).copy(), np.diag(P, 2).copy()
    x = bq._dual_active_set(*bands, lin, lower, upper)
    _assert_kkt(P, lin, lower, upper, x, 1e-9)


def test_peak_of_each_run_marks_one_maximum_per_run():
    excess = np.array([0.0, 0.2, 0.5, 0.1, 0.0, 0.0, 0.3, 0.0, 0.1, 0.4, 0.4, 1e-14])
    marked = bq._peak_of_each_run(excess)
    assert np.flatnonzero(marked).tolist() == [2, 6, 9, 10]  # ties mark both
    assert not bq._peak_of_each_run(np.zeros(5)).any()


@pytest.mark.slow
def test_box_qp_leaves_a_long_pressed_stretch_at_once():
    """A smoothness-like P (squared second differences, nearly singular) with x = 0 on the
    upper bound over a long stretch, most of which the gradient pushes against while the
    optimum leaves nearly all of it. The primal sets may cycle on such a P (it is no
    M-matrix); the dual active sets cannot, so every one settles, at its KKT point and never
    above the objective of scipy's bounded least squares (which, on one of these, stops at
    a point 3 % worse)."""
    N = 160
    A, P = _smoothness_least_squares(N, 1e-4)
    lower = np.full(N, -5.0)
    upper = np.full(N, 5.0)
    upper[20:140] = 0.0
    for seed in range(12):
        rng = np.random.default_rng(seed)
        s = np.linspace(0.0, 1.0, N - 2)
        curve = 1e-3 * np.sin(2 * np.pi * (rng.uniform(0.5, 2.0) * s + rng.uniform()))
        b = np.concatenate([curve, 1e-4 * np.linspace(1.0, 3.0, N)])
        lin = -A.T @ b
        assert (lin[20:140] < 0.0).sum() >= 40  # the gradient at 0 presses on the bound
        x = bq.box_qp(np.diag(P).copy(), np.diag(P, 1).copy(), np.diag(P, 2).copy(), lin,
                      lower, upper)  # fmt: skip
        _assert_kkt(P, lin, lower, upper, x, 1e-10)
        reference = lsq_linear(A, b, bounds=(lower, upper), method="bvls", tol=1e-15).x
        objective = 0.5 * x @ P @ x + lin @ x
        best = 0.5 * reference @ P @ reference + lin @ reference
        assert objective <= best + 1e-9 * abs(best)
        assert (np.abs(x[20:140]) < 1e-12).sum() <= 5  # it left the stretch


def test_box_qp_unconstrained_is_the_banded_newton_step():
    rng = np.random.default_rng(7)
    _, _, P, lin, _, _ = _pentadiagonal_problem(rng, 25, "none")
    x = bq.box_qp(np.diag(P).copy(), np.diag(P, 1).copy(), np.diag(P, 2).copy(), lin,
                   np.full(25, -np.inf), np.full(25, np.inf))  # fmt: skip
    np.testing.assert_allclose(x, np.linalg.solve(P, -lin), atol=1e-10)


# ---------------------------------------------------------------- the SQP


def _small_problem(N=20, duration=4.0, times=None):
    arm = rs.Arm.iiwa14()
    poses, t = line_path(arm, N, duration)
    if times is not None:
        t = times
    res = rs.resolve(arm, poses, t, config=0)
    assert res.ok, res.report
    from resolver.path.corridor import find_corridor, max_alpha_steps

    corridor = find_corridor(res.feasibility, max_alpha_steps(arm, poses, t), None)
    functions = path_functions(arm, poses, 0, res.feasibility.e1)
    return arm, poses, t, res, corridor, functions


def _velocity_excess(functions, alpha, t, vmax):
    q = np.unwrap(functions.q(alpha), axis=0)
    return float((np.abs(np.diff(q, axis=0)) - vmax * np.diff(t)[:, None]).max())


def test_smooth_converges_and_meets_the_qp_constraints():
    arm, _, t, _, corridor, functions = _small_problem()
    targets = 0.5 * (corridor.lo + corridor.hi)
    cost = PathCost(t, CostWeights(np.ones(7), 1e-4, 1e-3), targets)
    start = np.clip(targets + 0.3, corridor.lo, corridor.hi)  # off the optimum, feasible
    result = qp.smooth(functions, cost, corridor.lo, corridor.hi, start, arm.velocity, None)
    assert result.status == "converged"
    assert 1 <= result.iterations <= 30
    assert (result.alpha >= corridor.lo - 1e-12).all()
    assert (result.alpha <= corridor.hi + 1e-12).all()
    assert _velocity_excess(functions, result.alpha, t, arm.velocity) <= 1e-10
    q = np.unwrap(functions.q(result.alpha), axis=0)
    assert result.cost == pytest.approx(cost.value(q, result.alpha), rel=1e-12)
    assert result.cost < cost.value(np.unwrap(functions.q(start), axis=0), start)

    # Independent optimiser on the exact objective, started at the SQP's answer: it finds
    # nothing noticeably better inside the bounds (the speed limits are far from binding).
    def objective(a):
        return cost.value(np.unwrap(functions.q(a), axis=0), a)

    other = minimize(
        objective,
        result.alpha,
        method="L-BFGS-B",
        bounds=list(zip(corridor.lo, corridor.hi, strict=True)),
        options=dict(ftol=1e-15, gtol=1e-12, maxiter=500),
    )
    assert result.cost <= other.fun * (1.0 + 1e-6)


def test_settled_needs_a_small_drop_far_below_the_one_before():
    assert qp._settled([0.5, 0.1, 1e-4, 1e-7])
    assert not qp._settled([0.5, 0.1, 2e-2])  # not small yet
    assert not qp._settled([1e-6, 2e-7])  # small, but not converging fast
    assert not qp._settled([1e-7])  # no rate from one drop


def test_stopping_once_settled_loses_less_than_the_tail_allows(monkeypatch):
    """The settled stop against the same SQP run on until its steps stall (no settled stop,
    no tail rule): a cost within TAIL / 100 of it, in no more iterations."""
    arm, _, t, _, corridor, functions = _small_problem()
    targets = 0.5 * (corridor.lo + corridor.hi)
    cost = PathCost(t, CostWeights(np.ones(7), 1e-4, 1e-3), targets)
    start = np.clip(targets + 0.3, corridor.lo, corridor.hi)

    def run():
        return qp.smooth(functions, cost, corridor.lo, corridor.hi, start, arm.velocity, None)

    settled = run()
    monkeypatch.setattr(qp, "_settled", lambda drops: False)
    monkeypatch.setattr(qp, "_short_tail", lambda drops: False)
    strict = run()
    assert settled.status == strict.status == "converged"
    assert settled.iterations < strict.iterations
    assert settled.cost <= strict.cost * (1.0 + 0.01 * qp.TAIL)


def test_smooth_with_acceleration_limits_meets_them():
    arm, _, t, _, corridor, functions = _small_problem(N=25, duration=3.0)
    centre = 0.5 * (corridor.lo + corridor.hi)
    cost = PathCost(t, CostWeights(np.ones(7), 1e-4, 1e-2), centre)
    free = qp.smooth(functions, cost, corridor.lo, corridor.hi, centre, arm.velocity, None)
    assert free.status == "converged"
    peak = np.abs(cost.accelerations(np.unwrap(functions.q(free.alpha), axis=0))).max(axis=0)
    amax = 1.5 * peak
    amax[2] = 0.7 * peak[2]  # joint 3 depends on α: the limit binds but can be met
    result = qp.smooth(functions, cost, corridor.lo, corridor.hi, centre, arm.velocity, amax)
    assert result.status == "converged", result
    q = np.unwrap(functions.q(result.alpha), axis=0)
    acc = np.abs(cost.accelerations(q))
    assert (acc <= amax + 1e-10).all()
    assert acc[:, 2].max() >= amax[2] * (1.0 - 1e-6)  # active, so it changed the answer
    assert result.cost > free.cost
    assert _velocity_excess(functions, result.alpha, t, arm.velocity) <= 1e-10
    assert (result.alpha >= corridor.lo - 1e-12).all()
    assert (result.alpha <= corridor.hi + 1e-12).all()


def test_smooth_reports_infeasible_speed_limits():
    _, _, t, res, corridor, functions = _small_problem()
    cost = PathCost(t, CostWeights(np.ones(7), 1e-4, 1e-3), None)
    slow = np.full(7, 1e-3)  # joint 4 alone moves faster than this whatever α does
    q4 = res.q[:, 3]
    assert (np.abs(np.diff(q4)) / np.diff(t)).max() > 10 * slow[3]
    start = 0.5 * (corridor.lo + corridor.hi)
    result = qp.smooth(functions, cost, corridor.lo, corridor.hi, start, slow, None)
    assert result.status == "infeasible"


def test_smoothing_qp_needs_three_waypoints():
    cost = PathCost(np.array([0.0, 1.0]), CostWeights(np.ones(7), 0.0, 0.0), None)
    with pytest.raises(rs.InvalidInput, match="3 waypoints"):
        qp.SmoothingQP(2, cost, np.ones(7), None, make_backend("qpalm", 1e-6))


def test_unwrap_q_removes_two_pi_jumps():
    q = np.zeros((4, 7))
    q[:, 0] = [3.0, -3.1, 3.05, -3.0]
    out = qp.unwrap_q(q)
    assert np.abs(np.diff(out[:, 0])).max() < 0.5
    np.testing.assert_allclose(np.cos(out), np.cos(q), atol=1e-15)
    assert math.isclose(out[0, 0], 3.0)
