"""Choosing α inside one configuration's corridor: the SQP in stages, the grid fallback and the
CasADi refinement, each reported in its own words.

1. The SQP without the speed limits. The smoothness cost does not depend on a uniform
   stretch of the times, so this path is also what any stretched version of the problem
   would give: when it breaks the limits, the factor by which it breaks them is a stretch that
   provably works (see :func:`speed_ratio`). When it keeps them, it is the answer.
2. Otherwise the SQP with the limits, warm-started from stage 1 and, if that fails, from the
   plain start.
3. Otherwise the grid dynamic program over every feasible arc (not only the corridor), which
   enumerates instead of linearising; its path, polished by the SQP inside the arcs that hold
   it, or as it is.
4. With ``solver="casadi"``, IPOPT on the exact closed form from the best SQP α.

Only when all of them fail to keep the limits does resolve call the path too fast.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from ..scene.obstacles import Capsule, Sphere
from ..scene.scene import Scene
from . import casadi_backend
from .casadi_clearance import WitnessSource, clearance_slots, corridor_neighbours
from .context import PathContext
from .corridor import Corridor, corridor_around, initial_alpha
from .cost import unwrap_q
from .grid import grid_alpha
from .result import BackendReport, BackendStatus
from .sqp import SQPResult, smooth

UNLIMITED = np.full(7, 1e20)
SPEED_TOL = 1e-10
"""rad per step: what the SQP's merit counts as no excess over a limit."""
GRID_BINS = 360


@dataclass(frozen=True)
class Smoothed:
    """What the smoothing stage chose.

    Attributes:
        alpha: (N,) the α to check, rad (transported reference).
        free_alpha: (N,) the smoothest α without speed limits (stage 1), rad.
        within_limits: whether ``alpha`` keeps the speed (and acceleration) limits.
        grid_failed: whether the grid DP found no path within the limits (None: not run).
        iterations: SQP iterations of the chosen α.
        status: the SQP's outcome for the chosen α.
        backends: every backend run, in order.
        notes: report lines on what ran beyond stage 1.
    """

    alpha: np.ndarray
    free_alpha: np.ndarray
    within_limits: bool
    grid_failed: bool | None
    iterations: int
    status: BackendStatus
    backends: tuple[BackendReport, ...]
    notes: str


def speed_ratio(ctx: PathContext, alpha: np.ndarray) -> np.ndarray:
    """Per step (N − 1,), how many times too fast α makes the fastest joint: the largest
    |Δq| / (q̇max Δt) and, with acceleration limits, the square root of |q̈| / q̈max (a time
    stretch by k divides speeds by k and accelerations by k²)."""
    arm, cost = ctx.frame.arm, ctx.cost
    q = unwrap_q(ctx.functions.q(alpha))
    ratio = (np.abs(np.diff(q, axis=0)) / (arm.velocity * cost.dt[:, None])).max(axis=1)
    if arm.acceleration is not None:
        acc = np.sqrt((np.abs(cost.accelerations(q)) / arm.acceleration).max(axis=1))
        ratio[:-1] = np.maximum(ratio[:-1], acc)
        ratio[1:] = np.maximum(ratio[1:], acc)
    return ratio


def smooth_context(
    ctx: PathContext,
    solver: str = "osqp",
    timings: dict[str, float] | None = None,
) -> Smoothed:
    """Stages 1 to 4 of the module docstring; ``ctx.corridor`` must exist. IPOPT's time goes
    into ``timings["nlp"]`` (s) when given.
    """
    corridor = ctx.corridor
    arm, options = ctx.frame.arm, ctx.options
    alpha_start = ctx.frame.alpha_start
    lo, hi = _bounds(corridor, alpha_start)
    alpha0 = initial_alpha(corridor, ctx.targets, lo[0] if alpha_start is not None else None)
    backends: list[BackendReport] = []
    notes: list[str] = []

    def run(start, low, high, velocity, acceleration) -> SQPResult:
        result = smooth(
            ctx.functions, ctx.cost, low, high, start, velocity, acceleration,
            max_iterations=options.max_iterations, tolerance=options.tolerance,
            eps=options.qp_eps, qp_solver=options.qp_solver,
        )  # fmt: skip
        backends.append(_report(result))
        return result

    free = run(alpha0, lo, hi, UNLIMITED, None)
    best, within = free, _within(ctx, free.alpha)
    if not within:
        # The limits bind: from the smoothest path first, which is nearest the optimum, and
        # only if that fails from stage 1's own start, which may lie in another channel. A
        # start held at the start α may lead the wrong way round an obstacle or a limit;
        # last, the targets' own path, entered from the start α.
        starts = [free.alpha, alpha0]
        if alpha_start is not None:
            towards = initial_alpha(corridor, ctx.targets, None)
            towards[0] = lo[0]
            starts.append(towards)
        for start in starts:
            limited = run(start, lo, hi, arm.velocity, arm.acceleration)
            if _within(ctx, limited.alpha):
                best, within = limited, True
                break
    grid_failed = None
    if not within:
        best, within, grid_failed = _grid_fallback(ctx, run, alpha_start, best, notes)
    # Without a path inside the limits, the smoothest one is reported: it is the one a
    # stretch of the times makes valid.
    alpha = best.alpha if within else free.alpha
    if solver == "casadi" and within:
        started = time.perf_counter()
        alpha = _refine(ctx, lo, hi, best, backends, notes)
        if timings is not None:
            timings["nlp"] = timings.get("nlp", 0.0) + time.perf_counter() - started
    if best.status == "max_iterations" and within:
        notes.append(
            f"SQP: stopped at its cap of {options.max_iterations} iteration(s) before its "
            "step tolerance, so the cost may be above the optimum (ResolveOptions."
            "max_iterations, or solver='casadi')"
        )
    return Smoothed(
        alpha, free.alpha, within, grid_failed, best.iterations, best.status, tuple(backends),
        "".join(f"\n  {n}" for n in notes),
    )  # fmt: skip


def _bounds(corridor: Corridor, alpha_start: float | None) -> tuple[np.ndarray, np.ndarray]:
    lo, hi = corridor.lo.copy(), corridor.hi.copy()
    if alpha_start is not None:
        # The corridor is unwrapped next to the start α; the start state fixes it.
        centre = 0.5 * (lo[0] + hi[0])
        start = centre + (alpha_start - centre + math.pi) % (2.0 * math.pi) - math.pi
        lo[0] = hi[0] = start
    return lo, hi


def _within(ctx: PathContext, alpha: np.ndarray) -> bool:
    return bool(speed_ratio(ctx, alpha).max() <= 1.0 + 1e-12)


def _grid_fallback(ctx, run, alpha_start, best, notes):
    """Stage 3: the grid DP, then the SQP inside the arcs that hold the grid path."""
    grid = grid_alpha(ctx, GRID_BINS, alpha_start)
    if grid.alpha is None:
        notes.append(
            f"grid DP-{GRID_BINS}: no path within the speed limits past waypoint "
            f"{grid.failed_at - 1}"
        )
        return best, False, True
    channel = corridor_around(ctx.feasibility, grid.alpha)
    lo, hi = _bounds(channel, None if alpha_start is None else float(grid.alpha[0]))
    polished = run(grid.alpha, lo, hi, ctx.frame.arm.velocity, ctx.frame.arm.acceleration)
    if _within(ctx, polished.alpha):
        notes.append(f"the SQP started from the grid DP-{GRID_BINS} path")
        return polished, True, False
    if _within(ctx, grid.alpha):
        notes.append(f"grid DP-{GRID_BINS} path; the SQP could not improve it within the limits")
        as_result = SQPResult(grid.alpha, 0, "converged", ctx.cost.value(
            unwrap_q(ctx.functions.q(grid.alpha)), grid.alpha), "grid")  # fmt: skip
        return as_result, True, False
    return best, False, False


def _refine(ctx, lo, hi, best, backends, notes) -> np.ndarray:
    """Stage 4: IPOPT on the exact closed form, warm-started from the SQP's α."""
    frame, options = ctx.frame, ctx.options
    arm, scene = frame.arm, frame.scene
    slots = witnesses = None
    if scene is not None and len(scene):
        margin = options.obstacle_margin
        near_edges = corridor_neighbours(ctx.feasibility, lo, hi)
        slots = clearance_slots(arm, frame.poses, frame.e1, scene, margin, near_edges)
        # α stays in the corridor, where only obstacles shaping its edges can come close.
        others = [
            o
            for o in scene.obstacles
            if not isinstance(o, (Sphere, Capsule)) and o.name in near_edges
        ]
        if others:
            witnesses = WitnessSource(arm, frame.poses, frame.offsets, Scene(others), margin)
    nlp = casadi_backend.refine(
        ctx.functions, ctx.cost, lo, hi, best.alpha, arm.velocity, arm.acceleration, arm.lower,
        arm.upper, options.joint_margin, slots, options=options.nlp, witnesses=witnesses,
    )  # fmt: skip
    capped = int(nlp.status is BackendStatus.MAX_ITERATIONS)
    backends.append(BackendReport("ipopt", nlp.status, nlp.return_status, nlp.iterations, capped))
    kept = "" if nlp.status == "converged" else "; kept the OSQP α"
    notes.append(f"IPOPT: {nlp.status} ({nlp.return_status}), {nlp.iterations} iterations{kept}")
    return nlp.alpha if nlp.status == "converged" else best.alpha


def _report(result: SQPResult) -> BackendReport:
    return BackendReport("sqp", result.status, result.qp_status, result.iterations, result.capped)
