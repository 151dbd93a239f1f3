"""The SQP's box-constrained step: min ½ xᵀPx + linᵀx subject to lower ≤ x ≤ upper, with P
symmetric pentadiagonal (the smoothness cost of α over N waypoints), solved exactly by active
sets on banded Cholesky factorisations.

P is given by its bands: ``diag`` (N,), ``off1`` (N−1,) and ``off2`` (N−2,). Every method
here holds some variables at a bound and solves the banded system of the others; where it
settles, its answer satisfies the KKT conditions to rounding. P is strongly ill-conditioned
(cond ~ 1e7: a smoothness cost barely resists shifting a whole profile), which is why the
steps are not left to iterative solvers' tolerances.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg.lapack import dpbsv

PEAK_ROUNDS = 15
"""Rounds the primal active sets that add one bound per violated run may take (they settle
in two or three where they suit the QP, and rarely at all past a dozen)."""

WARM_ROUNDS = 10
"""Rounds the primal active sets started from the previous step's bounds may take."""


def box_qp(diag, off1, off2, lin, lower, upper, active=None) -> np.ndarray | None:
    """The minimiser of ½ xᵀPx + linᵀx subject to lower ≤ x ≤ upper, or None if P is not
    positive definite.

    Tried in turn, each exact when it settles:
    1. the primal active sets started from ``active`` (the bounds the previous SQP step held,
       (at_lower, at_upper) masks): near convergence the set changes little, and this
       settles in one banded solve;
    2. the primal active sets that add only the worst violation of each run of violated
       bounds: where the unconstrained step overshoots the trust region along a long
       stretch, the solution touches the bound at a few points only;
    3. the dual active sets (Goldfarb and Idnani), which cannot cycle on a positive definite
       P and settle in about one banded solve per bound of the solution.
    """
    step = None
    if active is not None:
        step = _primal_active_set(
            diag, off1, off2, lin, lower, upper, max_rounds=WARM_ROUNDS, active=active
        )
    if step is None:
        step = _primal_active_set(
            diag, off1, off2, lin, lower, upper, max_rounds=PEAK_ROUNDS, peaks_only=True
        )
    if step is None:
        step = _dual_active_set(diag, off1, off2, lin, lower, upper)
    return step


def banded_solve(diag, off1, off2, rhs) -> np.ndarray | None:
    """Solve the symmetric pentadiagonal system, or None if it is not positive definite."""
    N = diag.size
    bands = np.zeros((3, N))
    bands[0, 2:] = off2
    bands[1, 1:] = off1
    bands[2] = diag
    # LAPACK's banded Cholesky solve itself: the active sets call it hundreds of times on
    # short paths, where scipy's checking wrapper cost three times the solve.
    _, x, info = dpbsv(bands, rhs, lower=0, overwrite_ab=1)
    return x if info == 0 else None


def pentadiagonal_times(diag, off1, off2, x: np.ndarray) -> np.ndarray:
    """P·x for the symmetric pentadiagonal P with diagonal ``diag`` and off-diagonals
    ``off1``, ``off2``."""
    y = diag * x
    y[:-1] += off1 * x[1:]
    y[1:] += off1 * x[:-1]
    y[:-2] += off2 * x[2:]
    y[2:] += off2 * x[:-2]
    return y


def _primal_active_set(
    diag, off1, off2, lin, lower, upper, max_rounds: int = 50, active=None, peaks_only=False
):
    """:func:`box_qp` by a primal active-set method: variables at a bound are fixed, the rest
    solve the banded system, violated bounds join the set (all of them, or with
    ``peaks_only`` the worst of each run) and bounds whose multiplier has the wrong sign leave
    it. ``active`` = (at_lower, at_upper) is the first set held. Exact when it terminates;
    None if it does not within ``max_rounds`` or a reduced system is not positive
    definite."""
    N = diag.size
    at_lower = np.zeros(N, dtype=bool) if active is None else active[0].copy()
    at_upper = np.zeros(N, dtype=bool) if active is None else active[1] & ~active[0]
    for _ in range(max_rounds):
        fixed = at_lower | at_upper
        x = _solve_with_fixed(diag, off1, off2, lin, lower, upper, at_lower, at_upper)
        if x is None:
            return None
        if peaks_only:
            low = _peak_of_each_run(np.where(fixed, 0.0, lower - x))
            high = _peak_of_each_run(np.where(fixed, 0.0, x - upper))
        else:
            low = ~fixed & (x < lower - 1e-13)
            high = ~fixed & (x > upper + 1e-13)
        if low.any() or high.any():
            at_lower |= low
            at_upper |= high
            continue
        grad = pentadiagonal_times(diag, off1, off2, x) + lin  # multipliers of the bounds held
        release = (at_lower & (grad < -1e-12)) | (at_upper & (grad > 1e-12))
        if not release.any():
            return np.clip(x, lower, upper)
        at_lower &= ~release
        at_upper &= ~release
    return None


def _dual_active_set(diag, off1, off2, lin, lower, upper):
    """:func:`box_qp` by Goldfarb and Idnani's dual method, specialised to bounds.

    From the unconstrained minimum, the most violated bound is enforced by raising its
    multiplier μ_p along the direction z that keeps the bounds already held: P z = n_p on the
    free variables (n_p = ±e_p), z = 0 on the held ones, whose multipliers then change by
    v_i = ±(Pz)_i per unit of μ_p. The step ends either at the bound (it joins the set) or
    where a held multiplier reaches zero (that bound leaves, and μ_p grows on). Every
    multiplier stays ≥ 0 and the objective rises with every step, so no set repeats. The
    final set is handed to the primal active sets, whose one banded solve makes x exact.
    None if a reduced system is not positive definite, or (never seen) 4N + 20 steps did not
    settle it.
    """
    N = diag.size
    held = np.zeros(N)  # +1 held at the lower bound, −1 at the upper, 0 free
    multiplier = np.zeros(N)
    x = banded_solve(diag.copy(), off1, off2, -lin)
    if x is None:
        return None
    enforcing = -1
    for _ in range(4 * N + 20):
        if enforcing < 0:
            below = np.where(held == 0.0, lower - x, 0.0)
            above = np.where(held == 0.0, x - upper, 0.0)
            low, high = int(np.argmax(below)), int(np.argmax(above))
            if max(below[low], above[high]) <= 1e-13:
                active = (held > 0.0, held < 0.0)
                return _primal_active_set(diag, off1, off2, lin, lower, upper, 5, active)
            enforcing, side = (low, 1.0) if below[low] >= above[high] else (high, -1.0)
            bound = lower[enforcing] if side > 0.0 else upper[enforcing]
            pushed = 0.0  # μ of the bound being enforced
        fixed = held != 0.0
        normal = np.zeros(N)
        normal[enforcing] = side
        z = _reduced_solve(diag, off1, off2, normal, fixed)
        if z is None:
            return None
        rate = np.where(fixed, held * pentadiagonal_times(diag, off1, off2, z), 0.0)
        shrinking = fixed & (rate < 0.0)
        to_release = np.inf
        if shrinking.any():
            ratios = np.where(shrinking, -multiplier / np.where(shrinking, rate, -1.0), np.inf)
            leaving = int(np.argmin(ratios))
            to_release = float(ratios[leaving])
        # side·z_p = (P_FF⁻¹)_pp > 0: the violation falls linearly in the step.
        to_bound = side * (bound - x[enforcing]) / (side * z[enforcing])
        if to_bound <= to_release:
            x += to_bound * z
            multiplier += to_bound * rate
            x[enforcing] = bound
            held[enforcing] = side
            multiplier[enforcing] = pushed + to_bound
            enforcing = -1
        else:
            x += to_release * z
            multiplier += to_release * rate
            pushed += to_release
            held[leaving] = 0.0
            multiplier[leaving] = 0.0
    return None


def _peak_of_each_run(excess: np.ndarray) -> np.ndarray:
    """Mask of the largest ``excess`` (> 1e-13) in each run of consecutive violated rows."""
    violated = np.flatnonzero(excess > 1e-13)
    out = np.zeros(excess.size, dtype=bool)
    if not violated.size:
        return out
    starts = np.concatenate([[0], np.flatnonzero(np.diff(violated) > 1) + 1])
    values = excess[violated]
    peaks = np.maximum.reduceat(values, starts)
    run = np.repeat(np.arange(starts.size), np.diff(np.append(starts, violated.size)))
    out[violated[values == peaks[run]]] = True
    return out


def _solve_with_fixed(diag, off1, off2, lin, lower, upper, at_lower, at_upper):
    """The minimiser of ½ xᵀPx + linᵀx with the variables ``at_lower`` / ``at_upper`` held at
    their bounds, or None if the reduced system is not positive definite."""
    fixed = at_lower | at_upper
    x_fixed = np.where(at_lower, lower, np.where(at_upper, upper, 0.0))
    # The held variables' coupling moves to the right-hand side.
    rhs = -lin - pentadiagonal_times(diag, off1, off2, x_fixed)
    free = _reduced_solve(diag, off1, off2, rhs, fixed)
    return None if free is None else np.where(fixed, x_fixed, free)


def _reduced_solve(diag, off1, off2, rhs, fixed):
    """P_FF y_F = rhs_F on the free variables F, y = 0 on the ``fixed`` ones (they become
    identity rows), or None if P_FF is not positive definite."""
    d, o1, o2, r = diag.copy(), off1.copy(), off2.copy(), rhs.copy()
    d[fixed] = 1.0
    r[fixed] = 0.0
    o1[fixed[:-1] | fixed[1:]] = 0.0
    o2[fixed[:-2] | fixed[2:]] = 0.0
    return banded_solve(d, o1, o2, r)
