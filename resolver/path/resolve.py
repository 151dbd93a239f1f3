"""Trajectory redundancy resolution: feasibility map, corridor search, smoothing, exact check.

``resolve`` turns N TCP poses with times into a joint trajectory of one configuration:

1. α is measured at each waypoint from a reference e1 carried along the path by parallel
   transport, so a smooth α is a smooth elbow and no waypoint is singular
   (:mod:`resolver.path.context`).
2. Feasibility map: per waypoint, the exact joint-limit arcs (with the joint margin)
   intersected with the certified obstacle-free arcs (with the obstacle margin), certified
   first only where the trajectory comes close (:mod:`resolver.path.lazy_obstacles`).
3. Corridor: the feasible arcs form channels over (waypoint, α); a dynamic program over arcs
   picks the channel with the widest bottleneck (:mod:`resolver.path.corridor`).
4. Smoothing: the SQP in stages, with the grid DP as the fallback that enumerates
   (:mod:`resolver.path.smoothing`).
5. Exact check of the result: FK closure, position, velocity (and acceleration) limits by finite
   differences, clearance, and one configuration throughout (:mod:`resolver.path.check`). The
   solver's own status is never the last word.

Verdicts are claims about the problem only where they are proven or backed by an independent
route: unreachable and no feasible α are exact; a broken corridor is a bound on how fast α can
move; too fast means that neither the SQP nor the grid DP found a path within the limits, and
comes with a stretch of the times under which the smoothest path keeps them. Anything else is a
solver failure and says so, with the backend's own status.

With ``config="auto"`` the configurations are ranked by the room their joint limits leave for
α at sampled waypoints (the total feasible measure; those with a sampled waypoint without any
go last and need no map), and the first one in that order that solves is returned. The rule
rests on one fact: for the same α, the 8 configurations' joint values differ only by constant
half turns and signs (the two solutions of each spherical joint, and the elbow's sign), so an
α path costs the same smoothness in every configuration that admits it, and what tells them
apart is how much room their limits leave. After a speed failure, the grid DP over every
configuration at once (a relaxation) decides whether any other configuration is worth trying.
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from ..errors import InvalidInput, Unreachable
from ..model.arcs import ArcSet
from ..model.arm import Arm
from ..model.config import Config, as_config
from ..scene.scene import Scene
from ..validate import brief
from .check import Screened, check_alpha
from .context import PathContext, PathFrame, build_context, path_frame, start_joints
from .feasibility import PartialMap
from .grid import grid_alpha
from .lazy_obstacles import resolve_lazily
from .options import SOLVERS, Progress, ResolveOptions
from .result import CHECK_TOL, Resolution, Status, Violations, failure_resolution
from .smoothing import GRID_BINS, Smoothed, smooth_context, speed_ratio

RANK_SAMPLES = 24
"""Waypoints sampled to rank the configurations for ``config="auto"``."""


def resolve(
    arm: Arm,
    poses: np.ndarray,
    times: np.ndarray,
    *,
    scene: Scene | None = None,
    config: Config | int | str = "auto",
    q_start: np.ndarray | None = None,
    solver: str = "osqp",
    options: ResolveOptions | None = None,
    progress: Progress | None = None,
) -> Resolution:
    """A smooth joint trajectory that follows every pose exactly, in one configuration, inside
    the joint position and velocity limits and clear of the scene's obstacles.

    Args:
        arm: the arm; one with a base transform or joint offsets (from a URDF) is solved in its
            model frame and its result mapped back (:mod:`resolver.path.mount`).
        poses: (N, 4, 4) TCP poses in the (user's) base frame (m).
        times: (N,) strictly increasing times, s.
        scene: obstacles, or None.
        config: a :class:`Config`, its index, or ``"auto"`` to try the configurations in
            ranked order and return the first that solves (see the module docstring for the
            order and why).
        q_start: optional (7,) start joint values within the limits, in the arm's own
            coordinates (as ``r.q`` is); they fix the configuration and the first α, the first
            pose must equal ``fk(q_start)`` within 1e-6, and the result starts exactly at them.
        solver: ``"osqp"`` (sequential QP) or ``"casadi"`` (the SQP result refined by IPOPT
            on the exact closed form; the SQP α is kept if IPOPT fails).
        options: :class:`ResolveOptions`.
        progress: optional callback ``(stage, done, total)``, called per chunk of waypoints
            while each configuration's feasibility map is built (the long stage) and once as
            each later stage starts (``"smoothing, …"``, ``"exact check, …"``).

    Returns:
        A :class:`Resolution`; ``ok`` is True only when the exact check passed. Infeasible and
        unreachable problems come back with ``ok = False``, a status and a report; call
        :meth:`Resolution.raise_for_status` to turn that into an exception.

    Raises:
        InvalidInput: malformed arm, poses, times, configuration, q_start, solver or options.
    """
    started = time.perf_counter()
    if not isinstance(solver, str) or solver not in SOLVERS:
        raise InvalidInput(f"solver: expected one of {SOLVERS}, got {brief(solver)}")
    if progress is not None and not callable(progress):
        raise InvalidInput(
            f"progress: expected a callable (stage, done, total) or None, got "
            f"{type(progress).__name__}"
        )
    auto = isinstance(config, str)
    if auto and config != "auto":
        raise InvalidInput(f"config: expected a Config, an index 0..7 or 'auto', got {config!r}")
    explicit = None if auto else as_config(config, "config")
    timings: dict[str, float] = {}
    try:
        frame = path_frame(arm, poses, times, scene, options, q_start)
    except Unreachable as exc:
        P = np.asarray(poses, dtype=float)
        own = None if q_start is None else arm.config_of(start_joints(arm, q_start, P[0]))
        timings["check"] = time.perf_counter() - started
        t = np.asarray(times, dtype=float)
        return failure_resolution(
            arm, P, t, Status.UNREACHABLE, f"waypoint unreachable: {exc}", timings,
            explicit or own,
        )  # fmt: skip
    configs = _candidate_configs(frame, explicit)
    timings["check"] = time.perf_counter() - started

    attempts: list[Resolution] = []
    for index, (cfg, blocked) in enumerate(configs):
        if blocked is not None and attempts:
            # A sampled waypoint has no feasible α (exact): no map needed to say so.
            attempts.append(_blocked(frame, cfg, blocked, timings))
            continue
        attempt, ctx = resolve_lazily(
            frame,
            lambda partial, cfg=cfg: _resolve_config(
                frame, cfg, solver, timings, progress, partial
            ),
        )
        attempts.append(attempt)
        if attempt.ok:
            break
        if auto and attempt.status in (Status.SOLVER_FAILED, Status.TOO_FAST):
            rest = [c for c, b in configs[index + 1 :] if b is None]
            if rest and _no_config_keeps_the_limits(frame, ctx, rest, progress):
                attempts[-1] = replace(
                    attempt,
                    report=attempt.report + "\n  grid DP-360 over every configuration at once "
                    "(a relaxation) finds no path within the speed limits either",
                )
                break
    if attempts[-1].ok:
        best = attempts[-1]
    else:
        best = attempts[0] if len(attempts) == 1 else _most_informative(attempts)
    best.timings["total"] = time.perf_counter() - started
    return frame.mount.resolution(best)  # solved in the model frame, returned in the user's


def _candidate_configs(
    frame: PathFrame, explicit: Config | None
) -> list[tuple[Config, int | None]]:
    """The configurations to try, each with a sampled waypoint that has no feasible α for it
    (None when the sample found none)."""
    if frame.q_start is not None:
        own = frame.arm.config_of(frame.q_start)
        if explicit is not None and explicit != own:
            raise InvalidInput(f"config: {explicit} contradicts q_start's {own}")
        return [(own, None)]
    if explicit is not None:
        return [(explicit, None)]
    return _rank_configs(frame)


def _rank_configs(frame: PathFrame) -> list[tuple[Config, int | None]]:
    """All 8 configurations, by the α their joint limits leave at sampled waypoints: those
    with a sampled waypoint without feasible α go last."""
    P = frame.poses
    sample = np.unique(np.linspace(0, len(P) - 1, min(len(P), RANK_SAMPLES)).astype(int))
    measure = np.zeros(8)
    blocked: list[int | None] = [None] * 8
    for k in sample:
        for i, arcs in enumerate(frame.arm.feasible_arcs_all(P[k], frame.options.joint_margin)):
            if arcs.is_empty and blocked[i] is None:
                blocked[i] = int(k)
            measure[i] += arcs.measure
    order = np.lexsort((-measure, [b is not None for b in blocked]))
    return [(Config.from_index(int(i)), blocked[int(i)]) for i in order]


def _blocked(frame: PathFrame, cfg: Config, k: int, timings: dict) -> Resolution:
    reason = frame.mount.joint_reason(frame.poses[k], cfg, frame.options.joint_margin)
    report = f"no feasible α for {cfg} at waypoint {k} (of the sampled ones): {reason}"
    return failure_resolution(
        frame.arm, frame.poses, frame.times, Status.NO_FEASIBLE_ALPHA, report, timings, cfg
    )


def _resolve_config(
    frame: PathFrame,
    cfg: Config,
    solver: str,
    timings: dict,
    progress: Progress | None,
    partial: PartialMap | None = None,
) -> tuple[Resolution, PathContext]:
    """One configuration's resolution and its context, on the map certified where
    ``partial`` says (everywhere when None; see :mod:`resolver.path.lazy_obstacles`)."""
    arm, P, t = frame.arm, frame.poses, frame.times
    stage = time.perf_counter()
    ctx = build_context(frame, cfg, progress, partial)
    _add(timings, "feasibility", stage)
    feasibility = ctx.feasibility
    empty = ctx.empty_waypoints
    if empty:
        k = empty[0]
        report = (
            f"no feasible α at {len(empty)} waypoint(s) for {cfg}; first at waypoint {k}: "
            f"{feasibility.waypoints[k].reason}"
        )
        failed = failure_resolution(
            arm, P, t, Status.NO_FEASIBLE_ALPHA, report, timings, cfg, feasibility
        )
        return failed, ctx
    if ctx.corridor is None:
        k, message = ctx.corridor_break
        before = feasibility.waypoints[k - 1].arcs if k > 0 else ArcSet.empty()
        after = feasibility.waypoints[k]
        causes = ", ".join(sorted(after.forbidden_by)) or "the joint limits"
        report = (
            f"the feasible corridor breaks at waypoint {k} ({cfg}): {message}. Arcs before: "
            f"{before}; arcs after: {after.arcs}; forbidden there by {causes}"
        )
        failed = failure_resolution(
            arm, P, t, Status.CORRIDOR_DISCONNECTED, report, timings, cfg, feasibility
        )
        return failed, ctx

    stage = time.perf_counter()
    if progress is not None:
        progress(f"smoothing, {cfg}", 0, 1)
    nlp_before = timings.get("nlp", 0.0)
    smoothed = smooth_context(ctx, solver, timings)
    _add(timings, "smoothing", stage + timings.get("nlp", 0.0) - nlp_before)

    stage = time.perf_counter()
    screened = None
    if partial is not None and smoothed.within_limits:
        # A lazy round's trajectory that comes too close needs more obstacle arcs, not the
        # whole exact check: its clearance alone says where.
        screened = _screen_clearance(ctx, smoothed.alpha)
        if screened.excess > CHECK_TOL:
            _add(timings, "check", stage)
            return _clearance_miss(ctx, smoothed.alpha, screened, timings), ctx
    if progress is not None:
        progress(f"exact check, {cfg}", 0, 1)
    resolution = check_alpha(
        arm, P, t, smoothed.alpha, frame.e1, cfg, frame.scene, frame.options, feasibility,
        ctx.cost, smoothed.iterations, timings, q_start=frame.q_start, screened=screened,
    )  # fmt: skip
    _add(timings, "check", stage)
    status_detail = smoothed.status.value + "".join(
        f"; IPOPT {b.status.value} ({b.detail})" for b in smoothed.backends if b.backend == "ipopt"
    )
    resolution = replace(
        resolution,
        solver_status=status_detail,
        backends=smoothed.backends,
        report=resolution.report + smoothed.notes,
    )
    if not resolution.ok and not smoothed.within_limits:
        return _speed_verdict(ctx, resolution, smoothed), ctx
    return resolution, ctx


def _screen_clearance(ctx: PathContext, alpha: np.ndarray) -> Screened:
    """The clearance (m) of the closed-form joints at α (rad), from FK."""
    frame = ctx.frame
    q = ctx.functions.q(alpha)
    clearance = frame.scene.clearance_along(frame.arm, q)
    excess = float(np.maximum(frame.options.obstacle_margin - clearance, 0.0).max())
    return Screened(q, clearance, excess)


def _clearance_miss(
    ctx: PathContext, alpha: np.ndarray, screened: Screened, timings: dict
) -> Resolution:
    """A lazy round's failed trajectory, with the clearance that says where it came too close
    (see :mod:`resolver.path.lazy_obstacles`); never returned to the caller."""
    frame = ctx.frame
    report = (
        f"on the lazy rounds' partial map, the trajectory comes {screened.excess:.3g} m "
        "inside the obstacle margin"
    )
    failed = failure_resolution(
        frame.arm, frame.poses, frame.times, Status.CHECK_FAILED, report, timings, ctx.config,
        ctx.feasibility,
    )  # fmt: skip
    return replace(
        failed,
        q=screened.q,
        alpha=alpha,
        clearance=screened.clearance,
        violations=Violations(clearance=screened.excess),
    )


def _no_config_keeps_the_limits(
    frame: PathFrame, ctx: PathContext, others: list[Config], progress: Progress | None
) -> bool:
    """Whether the grid DP over the union of the configurations' feasible α finds no path
    within the limits: then no single configuration has one on the grid (see
    :func:`resolver.path.grid.grid_alpha`), and solving them one by one is moot."""
    contexts = [build_context(frame, cfg, progress) for cfg in others]
    return grid_alpha(ctx, GRID_BINS, frame.alpha_start, union=contexts).alpha is None


def _speed_verdict(ctx: PathContext, resolution: Resolution, smoothed: Smoothed) -> Resolution:
    """No path within the limits was found: say where the smoothest path breaks them and the
    stretch of the times that makes it keep them everywhere (its cost does not change under a
    uniform stretch, so the stretched problem's smoothest path is the same α).

    That is a proof of "too fast" only where joint 4 alone needs more time: it does not move
    with α, so no choice of α (in any configuration) can help. Otherwise it is a solver
    failure, reported with the stretch that works and each backend's own status.
    """
    ratio = speed_ratio(ctx, smoothed.free_alpha)
    ranges = _slow_ranges(ratio)
    q4 = ctx.functions.q4
    joint4 = np.abs(np.diff(q4)) / (ctx.frame.arm.velocity[3] * np.diff(ctx.times))
    proven = _slow_ranges(joint4)
    lines = [f"waypoints {a}–{b} need {f:.4g}× more time" for a, b, f in ranges]
    if ranges:
        overall = max(f for _, _, f in ranges)
        lines.append(f"stretched uniformly by {overall:.4g}×, the smoothest path keeps every limit")
    if proven:
        first, last, factor = max(proven, key=lambda r: r[2])
        head = (
            "the path is too fast for the joint velocity limits at these times: joint 4, which "
            f"no α moves, needs {factor:.4g}× more time at waypoints {first}–{last}"
        )
        status = Status.TOO_FAST
    else:
        tried = "; ".join(f"{b.backend} {b.status.value} ({b.detail})" for b in smoothed.backends)
        grid = {None: "not run", True: "no path within the limits", False: "no valid path"}
        head = (
            "no trajectory within the joint velocity limits was found at these times: a solver "
            f"failure, not a proof that none exists (tried: {tried}; grid DP-360: "
            f"{grid[smoothed.grid_failed]})"
        )
        status = Status.SOLVER_FAILED
    report = head + ":\n  " + "\n  ".join(lines or ["(no step of the smoothest path is too fast)"])
    return replace(
        resolution,
        ok=False,
        status=status,
        report=report + "\n" + resolution.report,
        stretch=tuple(ranges),
    )


def _slow_ranges(ratio: np.ndarray) -> list[tuple[int, int, float]]:
    """Runs of steps with ratio > 1: (first waypoint, last waypoint, largest ratio)."""
    slow = ratio > 1.0 + CHECK_TOL
    ranges = []
    k = 0
    while k < slow.size:
        if slow[k]:
            j = k
            while j + 1 < slow.size and slow[j + 1]:
                j += 1
            ranges.append((k, j + 1, float(ratio[k : j + 1].max())))
            k = j + 1
        else:
            k += 1
    return ranges


def _most_informative(attempts: list[Resolution]) -> Resolution:
    order = [
        Status.CHECK_FAILED,
        Status.SOLVER_FAILED,
        Status.TOO_FAST,
        Status.CORRIDOR_DISCONNECTED,
        Status.NO_FEASIBLE_ALPHA,
        Status.UNREACHABLE,
    ]
    return min(attempts, key=lambda a: order.index(a.status) if a.status in order else 99)


def _add(timings: dict, key: str, since: float) -> None:
    timings[key] = timings.get(key, 0.0) + time.perf_counter() - since
