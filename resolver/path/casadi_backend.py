"""Refinement of α(t) by a nonlinear program on the exact closed form, with CasADi and IPOPT.

The OSQP backend (:mod:`resolver.qp`) linearises q(α) at every step; this backend states the
problem exactly and lets IPOPT solve it, warm-started from the OSQP solution:

    minimise    Σ_k ‖W^½ s² a_k‖² + ε Σ_k ‖W^½ s v_k‖² + λ Σ_k (α_k − target_k)²
    subject to  lo_k ≤ α_k ≤ hi_k                                  (corridor, variable bounds)
                lower + margin ≤ q_k(α_k) ≤ upper − margin           (joint positions, rad)
                |v_k| ≤ vmax  and, if given, |a_k| ≤ amax           (rad/s, rad/s²)
                |link(α_k) − obstacle|² ≥ (r_link + r_obstacle + margin)²   (spheres, capsules)

with exactly the finite differences and weights of :class:`resolver.qp.PathCost`, so the two
backends' costs compare directly. q(α) is the closed form of :class:`resolver.limits.PathFunctions`
(atan2 of sinusoids for joints 1, 3, 5, 7; σ·acos of a sinusoid for joints 2 and 6; joint 4
constant). Each atan2 is turned by the warm start's joint value, ``q = ref + atan2(sin(q − ref),
cos(q − ref))``, so the joint values come out unwrapped along the path without a branch cut
nearby.

Obstacles: the corridor bounds already keep α on certified obstacle-free arcs (with the obstacle
margin) of every obstacle kind. Sphere and Capsule obstacles near the path additionally get the
exact squared-distance constraints above, from the upper-arm (S–E) and forearm (E–W) segments
(for a capsule, one per candidate pair of closest points, see :func:`_segment_segment_candidates`),
E(α) = M + R (cos α e1 + sin α e2) in the base frame. Box, Cylinder, Mesh and Plane obstacles
that shape the corridor's edges go through an outer loop (:class:`WitnessSource`): after each
solve their clearance is measured at α, and where it falls below the margin it is linearised at
the nearest obstacle's witness, d + d'·(α − α*) ≥ margin, and IPOPT runs again. The witnesses
come from :meth:`resolver.scene.Scene.clearances`: closed forms for boxes, cylinders and planes,
python-fcl for meshes. Self-collision relies on the corridor bounds alone.

One ``nlpsol`` is built per problem structure (N, acceleration limits or not, obstacle slots per
waypoint, IPOPT settings) and cached; everything else, the path included, is a parameter, so
the same solver serves every path of that size. The waypoint kernel is one small SX graph,
mapped over the path in an MX graph, so its derivatives are formed once rather than once per
waypoint (``NLPOptions.expand`` inlines everything instead). IPOPT's status is mapped onto a
short status, and a converged result is re-checked in closed form before it replaces the warm
start.
"""

from __future__ import annotations

import math
import threading
import time
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

from ..errors import InvalidInput
from ..model.joint_functions import PathFunctions
from ..scene import distance as dist
from .casadi_clearance import (
    WITNESS_ROUNDS,
    ClearanceSlots,
    LinearRows,
    WitnessSource,
    _point_segment_sq,
    _segment_segment_candidates,
)
from .cost import PathCost, unwrap_q
from .options import NLPOptions
from .result import BackendStatus

TWO_PI = 2.0 * math.pi
MOVING = (0, 1, 2, 4, 5, 6)
"""Joints that move with α (joint 4 is constant in α, its rows are data)."""
CHECK_TOL = 1e-9
"""Exact re-check tolerance (rad, rad/s, rad/s²), as the trajectory's final check."""
CACHE_SIZE = 8
CANDIDATES = 5
"""Point-pair candidates per link-capsule distance (see :func:`_segment_segment_candidates`)."""
STATUSES = tuple(s.value for s in BackendStatus)

# Rows of the per-waypoint data matrix (rows × N).
_TAN = 0  # 4 joints × (numerator, denominator) × (sin, cos, 1), turned by the reference
_COS = 24  # C2, C6 × (sin, cos, 1)
_OFFSET = 30  # 7 joint offsets: the references of joints 1, 3, 5, 7, q4, whole turns of 2, 6
_TARGET = 37
_GEOMETRY = 38  # M, R e1, R e2, S, W: 5 × 3 rows, base frame, m
_ROWS = 53
# Globals: joint weights (7), σ2, σ6, s, ε, λ, objective scale.
_GLOBALS = 13

_IPOPT_STATUS = {
    "Solve_Succeeded": "converged",
    "Solved_To_Acceptable_Level": "converged",
    "Maximum_Iterations_Exceeded": "max_iterations",
    "Maximum_CpuTime_Exceeded": "max_iterations",
    "Maximum_WallTime_Exceeded": "max_iterations",
    "Infeasible_Problem_Detected": "infeasible",
}


@dataclass(frozen=True)
class NLPResult:
    """Outcome of :func:`refine`.

    Attributes:
        alpha: (N,) the α to use, rad: the cheaper of IPOPT's and the warm start when
            ``status == "converged"``, else the warm start.
        status: one of ``STATUSES``: ``"converged"`` (IPOPT succeeded and the exact re-check
            passed; α is IPOPT's, or the warm start's if that costs no more), ``"rejected"``
            (IPOPT claimed success but the exact re-check failed),
            ``"max_iterations"``, ``"infeasible"`` or ``"solver_error"`` (including
            exceptions raised by CasADi).
        iterations: IPOPT iterations.
        cost: the exact objective at ``alpha``.
        return_status: IPOPT's own return status, or the exception's message.
        build_time: s spent building solvers (0 when they came from the cache).
        solve_time: s spent in IPOPT.
        witness_rounds: re-solves the witness loop added (see :class:`WitnessSource`).
    """

    alpha: np.ndarray
    status: BackendStatus
    iterations: int
    cost: float
    return_status: str
    build_time: float = 0.0
    solve_time: float = 0.0
    witness_rounds: int = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "status", BackendStatus(self.status))


@dataclass(frozen=True)
class _Compiled:
    solver: object
    objective: object
    lock: threading.Lock
    """Held for a call of ``solver`` and the read of its ``stats()``: a CasADi Function keeps
    its work arrays and IPOPT's statistics in the object, so two threads in one solver
    corrupt each other's memory (a segfault)."""


_CACHE: OrderedDict[tuple, _Compiled] = OrderedDict()
_CACHE_LOCK = threading.Lock()
"""Guards ``_CACHE`` and ``_BUILD_COUNT``; builds happen under it too, so a structure is
built once however many threads ask for it at the same time."""
_BUILD_COUNT = 0


def cache_info() -> tuple[int, int]:
    """(solvers in the cache, solvers built since import): builds count cache misses."""
    return len(_CACHE), _BUILD_COUNT


def clear_cache() -> None:
    """Forget the cached solvers."""
    with _CACHE_LOCK:
        _CACHE.clear()


# ---------------------------------------------------------------- obstacle slots


def _waypoint_function(spheres: int, capsules: int):
    """q (7) and the squared link-obstacle distances (2·(spheres + capsules)) of one
    waypoint, from its α and its column of data: the SX kernel mapped over the path."""
    import casadi as ca

    alpha = ca.SX.sym("alpha")
    D = ca.SX.sym("data", _ROWS + 3 * spheres + 6 * capsules)
    sigma = ca.SX.sym("sigma", 2)
    sn, cs = ca.sin(alpha), ca.cos(alpha)

    def sinusoid(r):
        return D[r] * sn + D[r + 1] * cs + D[r + 2]

    rows = [None] * 7
    for i, j in enumerate((0, 2, 4, 6)):
        num, den = sinusoid(_TAN + 6 * i), sinusoid(_TAN + 6 * i + 3)
        rows[j] = D[_OFFSET + j] + ca.atan2(num, den)
    for i, j in enumerate((1, 5)):
        C = ca.fmin(ca.fmax(sinusoid(_COS + 3 * i), -1.0), 1.0)
        rows[j] = D[_OFFSET + j] + sigma[i] * ca.acos(C)
    rows[3] = D[_OFFSET + 3]
    M, Re1, Re2, S, W = (D[_GEOMETRY + 3 * i : _GEOMETRY + 3 * i + 3] for i in range(5))
    E = M + Re1 * cs + Re2 * sn
    links = ((S, E), (E, W))  # upper arm, forearm
    sq = []
    for j in range(spheres):
        centre = D[_ROWS + 3 * j : _ROWS + 3 * j + 3]
        sq += [_point_segment_sq(ca, p0, p1, centre) for p0, p1 in links]
    base = _ROWS + 3 * spheres
    for j in range(capsules):
        q0, q1 = D[base + 6 * j : base + 6 * j + 3], D[base + 6 * j + 3 : base + 6 * j + 6]
        for p0, p1 in links:
            sq += _segment_segment_candidates(ca, p0, p1, q0, q1)
    return ca.Function("waypoint", [alpha, D, sigma], [ca.vertcat(*rows), ca.vertcat(*sq)])


def _build(
    N: int, accel: bool, spheres: int, capsules: int, linear: int, options: NLPOptions
) -> _Compiled:
    """The nlpsol of one problem structure; all path data enter through the parameter p.

    The SX waypoint kernel is mapped over the N waypoints inside an MX graph; the finite
    differences, the objective and the constraint vector are matrix expressions on its (7, N)
    output. Derivatives are then taken once on the kernel and mapped, which keeps the build
    short; ``options.expand`` inlines the whole problem as one SX graph instead, for faster
    IPOPT iterations at several times the build cost.
    """
    import casadi as ca

    x = ca.MX.sym("alpha", N)
    D = ca.MX.sym("data", _ROWS + 3 * spheres + 6 * capsules, N)
    inv_dt = ca.MX.sym("inv_dt", 1, N - 1)
    cm, c0, cp = (ca.MX.sym(name, 1, N - 2) for name in ("cm", "c0", "cp"))
    G = ca.MX.sym("globals", _GLOBALS)
    alpha = x.T
    Q, sq = _waypoint_function(spheres, capsules).map(N)(alpha, D, ca.repmat(G[7:9], 1, N))

    # The finite differences of PathCost: v_k on (k, k+1), a_k on (k−1, k, k+1).
    vel = (Q[:, 1:] - Q[:, :-1]) * ca.repmat(inv_dt, 7, 1)
    acc = (
        Q[:, : N - 2] * ca.repmat(cm, 7, 1)
        + Q[:, 1 : N - 1] * ca.repmat(c0, 7, 1)
        + Q[:, 2:] * ca.repmat(cp, 7, 1)
    )
    w, s, eps, lam, fscale = G[0:7], G[9], G[10], G[11], G[12]
    J = (
        s**4 * ca.dot(w, ca.sum2(acc * acc))
        + eps * s**2 * ca.dot(w, ca.sum2(vel * vel))
        + lam * ca.sumsqr(alpha - D[_TARGET, :])
    )
    moving = list(MOVING)
    g = [ca.vec(Q[moving, :]), ca.vec(vel[moving, :])]
    if accel:
        g.append(ca.vec(acc[moving, :]))
    if spheres or capsules:
        g.append(ca.vec(sq))
    lin = ca.MX.sym("linear", linear, N)
    if linear:
        g.append(ca.vec(lin * ca.repmat(alpha, linear, 1)))
    p = ca.vertcat(ca.vec(D), inv_dt.T, cm.T, c0.T, cp.T, G, ca.vec(lin))
    settings = {
        "expand": options.expand,
        "print_time": False,
        "error_on_fail": False,
        "ipopt.print_level": 0,
        "ipopt.sb": "yes",
        "ipopt.max_iter": options.max_iterations,
        "ipopt.tol": options.tolerance,
        "ipopt.acceptable_tol": 1e2 * options.tolerance,
        # Exact limits: no relaxed bounds, and the constraint violation as tight as the check.
        "ipopt.bound_relax_factor": 0.0,
        "ipopt.constr_viol_tol": 1e-11,
        # A warm start at the OSQP optimum: do not push it far into the interior.
        "ipopt.mu_init": 1e-8,
        "ipopt.bound_push": 1e-10,
        "ipopt.bound_frac": 1e-10,
        "ipopt.hessian_approximation": options.hessian,
    }
    problem = {"x": x, "p": p, "f": fscale * J, "g": ca.vertcat(*g)}
    solver = ca.nlpsol("resolver_alpha", "ipopt", problem, settings)
    objective = ca.Function("resolver_objective", [x, p], [J])
    return _Compiled(solver, objective, threading.Lock())


def _solver_for(key: tuple) -> tuple[_Compiled, float]:
    """The cached solver of a structure, built on a miss: (solver, build time in s)."""
    global _BUILD_COUNT
    with _CACHE_LOCK:
        compiled = _CACHE.get(key)
        if compiled is not None:
            _CACHE.move_to_end(key)
            return compiled, 0.0
        started = time.perf_counter()
        compiled = _build(*key)
        _BUILD_COUNT += 1
        _CACHE[key] = compiled
        while len(_CACHE) > CACHE_SIZE:
            _CACHE.popitem(last=False)
        return compiled, time.perf_counter() - started


# ---------------------------------------------------------------- problem data


def unwrapped_q(functions: PathFunctions, alpha: np.ndarray, lower, upper) -> np.ndarray:
    """Joint values (N, 7) at α made continuous along the path and shifted by whole turns so
    that their mean sits nearest the middle of the limits (as the trajectory's final check)."""
    q = unwrap_q(functions.q(alpha))
    mid = 0.5 * (np.asarray(lower) + np.asarray(upper))
    return q + TWO_PI * np.round((mid - q.mean(axis=0)) / TWO_PI)


def parameters(
    functions: PathFunctions,
    cost: PathCost,
    alpha0: np.ndarray,
    joint_lower: np.ndarray,
    joint_upper: np.ndarray,
    clearance: ClearanceSlots | None = None,
    objective_scale: float = 1.0,
    linear: LinearRows | None = None,
) -> np.ndarray:
    """The parameter vector p of the solver for this path, with the atan2 references and the
    whole turns of the joints taken from the joint values at ``alpha0`` (rad)."""
    N = alpha0.size
    q0 = unwrapped_q(functions, alpha0, joint_lower, joint_upper)
    data = np.zeros((N, _ROWS))
    for i, j in enumerate((0, 2, 4, 6)):
        num, den = functions.tangent[:, 2 * i], functions.tangent[:, 2 * i + 1]
        c, s = np.cos(q0[:, j])[:, None], np.sin(q0[:, j])[:, None]
        # sin(q − ref) and cos(q − ref), up to the same positive factor: still sinusoids.
        data[:, _TAN + 6 * i : _TAN + 6 * i + 3] = num * c - den * s
        data[:, _TAN + 6 * i + 3 : _TAN + 6 * i + 6] = den * c + num * s
        data[:, _OFFSET + j] = q0[:, j]
    sn, cs = np.sin(alpha0), np.cos(alpha0)
    for i, j in enumerate((1, 5)):
        rows = functions.cosine[:, i]
        data[:, _COS + 3 * i : _COS + 3 * i + 3] = rows
        value = rows[:, 0] * sn + rows[:, 1] * cs + rows[:, 2]
        own = functions.cosine_sign[i] * np.arccos(np.clip(value, -1.0, 1.0))
        data[:, _OFFSET + j] = TWO_PI * np.round((q0[:, j] - own) / TWO_PI)
    data[:, _OFFSET + 3] = q0[:, 3]
    if cost.targets is not None:
        data[:, _TARGET] = cost.targets
    if clearance is not None:
        data[:, _GEOMETRY : _GEOMETRY + 15] = clearance.geometry.reshape(N, 15)
        spheres = clearance.spheres.reshape(N, -1)
        capsules = clearance.capsules.reshape(N, -1)
    else:
        spheres = capsules = np.zeros((N, 0))
    G = np.concatenate(
        [
            cost.w,
            functions.cosine_sign,
            [cost.scale, cost.eps, cost.lam, objective_scale],
        ]
    )
    return np.concatenate(
        [
            np.hstack([data, spheres, capsules]).ravel(),
            1.0 / cost.dt,
            cost.cm,
            cost.c0,
            cost.cp,
            G,
            np.zeros(0) if linear is None else linear.gradient.ravel(),
        ]
    )


def objective(
    functions: PathFunctions,
    cost: PathCost,
    alpha: np.ndarray,
    joint_lower: np.ndarray,
    joint_upper: np.ndarray,
) -> float:
    """The CasADi objective at α (rad), references taken at α itself: equals
    ``cost.value(q, α)`` for the unwrapped q (a check of the graph against the numpy cost)."""
    alpha = np.asarray(alpha, dtype=float)
    compiled, _ = _solver_for((alpha.size, False, 0, 0, 0, NLPOptions()))
    p = parameters(functions, cost, alpha, joint_lower, joint_upper)
    with compiled.lock:
        return float(compiled.objective(alpha, p))


def _bounds(N, velocity, acceleration, lower, upper, clearance, rows):
    moving = list(MOVING)
    lbg = [np.tile(lower[moving], N), np.tile(-velocity[moving], N - 1)]
    ubg = [np.tile(upper[moving], N), np.tile(velocity[moving], N - 1)]
    if acceleration is not None:
        lbg.append(np.tile(-acceleration[moving], N - 2))
        ubg.append(np.tile(acceleration[moving], N - 2))
    if clearance is not None and sum(clearance.counts):
        # Per waypoint the sphere rows, then the capsule rows: the kernel's output order.
        capsules = np.repeat(clearance.capsule_bounds.reshape(N, -1), CANDIDATES, axis=1)
        least = np.hstack([clearance.sphere_bounds.reshape(N, -1), capsules])
        lbg.append(least.ravel())
        ubg.append(np.full(least.size, np.inf))
    if rows.count:
        lbg.append(rows.bound.ravel())
        ubg.append(np.full(rows.bound.size, np.inf))
    return np.concatenate(lbg), np.concatenate(ubg)


# ---------------------------------------------------------------- the exact re-check


def _exact_excess(
    functions, cost, alpha, lo, hi, velocity, acceleration, lower, upper, clearance, witnesses
) -> tuple[float, str]:
    """The largest violation of the NLP's constraints at α in closed form (numpy and
    :mod:`resolver.distance`, not the CasADi graph), and which constraint it is.

    ``witnesses``: None, or the :class:`WitnessSource` with its clearance (N,) at α, m.
    """

    q = unwrapped_q(functions, alpha, lower, upper)
    worst = {
        "corridor": float(np.maximum(np.maximum(lo - alpha, alpha - hi), 0.0).max()),
        "position": float(np.maximum(np.maximum(lower - q, q - upper), 0.0).max()),
        "velocity": float(np.maximum(np.abs(cost.velocities(q)) - velocity, 0.0).max()),
    }
    if acceleration is not None:
        acc = np.abs(cost.accelerations(q)) - acceleration
        worst["acceleration"] = float(np.maximum(acc, 0.0).max())
    if clearance is not None:
        geo = clearance.geometry
        E = geo[:, 0] + np.cos(alpha)[:, None] * geo[:, 1] + np.sin(alpha)[:, None] * geo[:, 2]
        links = ((geo[:, 3], E), (E, geo[:, 4]))
        gap = 0.0
        for j in range(clearance.counts[0]):
            for li, (p0, p1) in enumerate(links):
                d = dist.segment_point_distance(p0, p1, clearance.spheres[:, j])
                need = np.sqrt(np.maximum(clearance.sphere_bounds[:, j, li], 0.0))
                gap = max(gap, float(np.maximum(need - d, 0.0).max()))
        for j in range(clearance.counts[1]):
            ends = clearance.capsules[:, j]
            for li, (p0, p1) in enumerate(links):
                d = dist.segment_segment(p0, p1, ends[:, 0], ends[:, 1])[0]
                need = np.sqrt(np.maximum(clearance.capsule_bounds[:, j, li], 0.0))
                gap = max(gap, float(np.maximum(need - d, 0.0).max()))
        worst["clearance"] = gap
    if witnesses is not None:
        source, measured = witnesses  # the other obstacles and their clearance at α
        worst["clearance of the other obstacles"] = float(max(np.max(source.margin - measured), 0))
    name = max(worst, key=worst.get)
    return worst[name], name


# ---------------------------------------------------------------- front door


def refine(
    functions: PathFunctions,
    cost: PathCost,
    lo: np.ndarray,
    hi: np.ndarray,
    alpha0: np.ndarray,
    velocity: np.ndarray,
    acceleration: np.ndarray | None,
    joint_lower: np.ndarray,
    joint_upper: np.ndarray,
    joint_margin: float = 0.0,
    clearance: ClearanceSlots | None = None,
    options: NLPOptions | None = None,
    witnesses: WitnessSource | None = None,
) -> NLPResult:
    """Minimise the exact smoothing cost over α with IPOPT, from a feasible warm start.

    Args:
        functions: q(α) of the configuration along the path.
        cost: the objective and its finite differences (times in s).
        lo, hi: (N,) corridor bounds of α, rad (unwrapped, transported reference).
        alpha0: (N,) warm start inside the corridor, rad (the OSQP solution).
        velocity: (7,) joint speed limits, rad/s.
        acceleration: (7,) joint acceleration limits, rad/s², or None.
        joint_lower, joint_upper: (7,) joint limits, rad.
        joint_margin: rad kept from the joint limits.
        clearance: sphere and capsule constraints from :func:`clearance_slots`, or None.
        options: :class:`NLPOptions`.
        witnesses: the other obstacles, for the outer loop: after each solve their clearance
            is measured at α, and while some waypoint is closer than the margin, rows
            linearised at the witnesses are added and IPOPT runs again from there, at most
            ``WITNESS_ROUNDS`` times. Inside a certified corridor the first check passes.

    Returns:
        An :class:`NLPResult`; never raises for a solver failure (CasADi's exceptions become
        ``"solver_error"``), and its α is the warm start unless IPOPT converged to a point
        that passes the exact re-check at no higher cost.
    """
    options = options or NLPOptions()
    if not isinstance(options, NLPOptions):
        raise InvalidInput(f"options: expected an NLPOptions, got {type(options).__name__}")
    alpha0 = np.clip(np.asarray(alpha0, dtype=float), lo, hi)
    N = alpha0.size
    if N < 3 or lo.shape != (N,) or hi.shape != (N,):
        raise InvalidInput(
            f"alpha0, lo, hi: expected three (N,) arrays with N ≥ 3, got {alpha0.shape}, "
            f"{lo.shape}, {hi.shape}"
        )
    lower = np.asarray(joint_lower, dtype=float) + joint_margin
    upper = np.asarray(joint_upper, dtype=float) - joint_margin
    velocity = np.asarray(velocity, dtype=float)
    q0 = unwrapped_q(functions, alpha0, joint_lower, joint_upper)
    cost0 = cost.value(q0, alpha0)
    counts = (0, 0) if clearance is None else clearance.counts

    def fallback(status: str, message: str, iterations=0, build=0.0, solve=0.0) -> NLPResult:
        return NLPResult(alpha0, status, iterations, cost0, message, build, solve, rounds)

    rows = LinearRows.none(N)
    alpha, iterations, build_time, solve_time, rounds = alpha0, 0, 0.0, 0.0, 0
    while True:
        try:
            compiled, built = _solver_for(
                (N, acceleration is not None, *counts, rows.count, options)
            )
            build_time += built
            p = parameters(
                functions,
                cost,
                alpha0,
                joint_lower,
                joint_upper,
                clearance,
                1.0 / cost0 if cost0 > 1e-300 else 1.0,  # IPOPT's tolerances assume f of order 1
                rows,
            )
            lbg, ubg = _bounds(N, velocity, acceleration, lower, upper, clearance, rows)
            with compiled.lock:  # one call at a time per solver; stats() belong to it
                started = time.perf_counter()
                out = compiled.solver(x0=alpha, p=p, lbx=lo, ubx=hi, lbg=lbg, ubg=ubg)
                solve_time += time.perf_counter() - started
                stats = compiled.solver.stats()
        except RuntimeError as exc:  # CasADi reports its own and IPOPT's errors this way
            return fallback("solver_error", f"{type(exc).__name__}: {exc}", iterations,
                            build_time, solve_time)  # fmt: skip
        return_status = str(stats.get("return_status", "unknown"))
        iterations += int(stats.get("iter_count", 0))
        status = _IPOPT_STATUS.get(return_status, "solver_error")
        if status != "converged":
            return fallback(status, return_status, iterations, build_time, solve_time)
        alpha = np.asarray(out["x"], dtype=float).ravel()
        if not np.isfinite(alpha).all():
            return fallback("rejected", f"{return_status}, but α is not finite", iterations,
                            build_time, solve_time)  # fmt: skip
        if witnesses is None:
            break
        others = witnesses.clearance(functions, alpha)
        short = float(np.max(witnesses.margin - others))
        if short <= CHECK_TOL:
            break
        if rounds == WITNESS_ROUNDS:
            message = (
                f"{return_status}, but after {rounds} witness rounds the clearance is still "
                f"{short:.3g} m below the margin"
            )
            return fallback("rejected", message, iterations, build_time, solve_time)
        rows = rows.plus(*witnesses.rows(functions, alpha, others))
        rounds += 1
    excess, name = _exact_excess(
        functions, cost, alpha, lo, hi, velocity, acceleration, lower, upper, clearance,
        None if witnesses is None else (witnesses, others),
    )  # fmt: skip
    value = cost.value(unwrapped_q(functions, alpha, joint_lower, joint_upper), alpha)
    if excess > CHECK_TOL:
        message = f"{return_status}, but the exact {name} check fails by {excess:.3g}"
        return fallback("rejected", message, iterations, build_time, solve_time)
    if value > cost0:
        # No better than the warm start (typically by rounding): keep that if it is feasible.
        at_start = (
            None if witnesses is None else (witnesses, witnesses.clearance(functions, alpha0))
        )
        start_excess, _ = _exact_excess(
            functions, cost, alpha0, lo, hi, velocity, acceleration, lower, upper, clearance,
            at_start,
        )  # fmt: skip
        if start_excess <= CHECK_TOL:
            return fallback("converged", return_status, iterations, build_time, solve_time)
    return NLPResult(
        alpha, "converged", iterations, value, return_status, build_time, solve_time, rounds
    )
