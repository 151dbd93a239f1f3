"""Trajectory redundancy resolution: feasibility map, corridor search, smoothing, exact check.

``resolve`` turns N TCP poses with times into a joint trajectory of one configuration:

1. α is measured at each waypoint from a reference e1 carried along the path by parallel
   transport, so a smooth α is a smooth elbow and no waypoint is singular.
2. Feasibility map: per waypoint, the exact joint-limit arcs (with the joint margin)
   intersected with the certified obstacle-free arcs (with the obstacle margin).
3. Corridor: the feasible arcs form channels over (waypoint, α). A dynamic program over arcs,
   where consecutive arcs connect when the elbow could move between them within the joint
   speed limits, picks the channel with the widest bottleneck.
4. Smoothing: sequential QP in α with OSQP (:mod:`resolver.qp`), inside the corridor.
5. Exact check of the result: FK closure, position, velocity (and acceleration) limits by finite
   differences, clearance, and one configuration throughout. The solver's own status is never
   the last word.
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from ..errors import InvalidInput, Unreachable
from ..model.arcs import ArcSet
from ..model.arm import Arm
from ..model.circle import circle_axes, transport_reference
from ..model.config import Config, as_config
from ..model.joint_functions import path_functions
from ..model.joint_values import joint_floats
from ..scene.obstacles import Capsule, Sphere
from ..scene.scene import Scene
from ..validate import brief
from . import casadi_backend
from .casadi_clearance import WitnessSource, clearance_slots, corridor_neighbours
from .check import check_alpha
from .corridor import (
    CorridorBreak,
    _wrap,
    find_corridor,
    initial_alpha,
    max_alpha_steps,
    preference_targets,
    reference_offsets,
)
from .cost import PathCost
from .feasibility import build_feasibility, check_path_inputs
from .options import SOLVERS, Progress, ResolveOptions
from .result import CHECK_TOL, Resolution, Status, failure_resolution
from .sqp import smooth

# ---------------------------------------------------------------- resolve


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
        arm: the arm.
        poses: (N, 4, 4) TCP poses in the base frame (m).
        times: (N,) strictly increasing times, s.
        scene: obstacles, or None.
        config: a :class:`Config`, its index, or ``"auto"`` to try the configurations and keep
            the best feasible one.
        q_start: optional (7,) start joint values; they fix the configuration and the first α,
            and the first pose must equal ``fk(q_start)`` within 1e-6.
        solver: ``"osqp"`` (sequential QP) or ``"casadi"`` (the OSQP result refined by IPOPT
            on the exact closed form, :mod:`resolver.nlp`; the OSQP α is kept if IPOPT fails).
        options: :class:`ResolveOptions`.
        progress: optional callback ``(stage, done, total)``, called per chunk of waypoints
            while each configuration's feasibility map is built (the long stage) and once as
            each later stage starts (``"smoothing, …"``, ``"exact check, …"``).

    Returns:
        A :class:`Resolution`; ``ok`` is True only when the exact check passed. Infeasible and
        unreachable problems come back with ``ok = False``, a status and a report; call
        :meth:`Resolution.raise_for_status` to turn that into an exception.

    Raises:
        InvalidInput: malformed poses, times, configuration, q_start, solver or options.
    """
    started = time.perf_counter()
    options = ResolveOptions() if options is None else options
    if not isinstance(options, ResolveOptions):
        raise InvalidInput(f"options: expected a ResolveOptions, got {type(options).__name__}")
    if not isinstance(solver, str) or solver not in SOLVERS:
        raise InvalidInput(f"solver: expected one of {SOLVERS}, got {brief(solver)}")

    if scene is not None and not isinstance(scene, Scene):
        raise InvalidInput(f"scene: expected a Scene or None, got {type(scene).__name__}")
    if progress is not None and not callable(progress):
        raise InvalidInput(
            f"progress: expected a callable (stage, done, total) or None, got "
            f"{type(progress).__name__}"
        )
    P, t = check_path_inputs(arm, poses, times)
    configs = _candidate_configs(arm, config, q_start, P)
    alpha_start_fixed = None
    if q_start is not None:
        alpha_start_fixed = float(arm.arm_angle(q_start))
    timings = {"check": time.perf_counter() - started}

    # Unreachable waypoints are reported before anything else.
    try:
        axes = circle_axes(arm, P)
        path_functions(arm, P, configs[0])
    except Unreachable as exc:
        explicit = not (isinstance(config, str) and config == "auto")
        cfg = configs[0] if explicit or q_start is not None else None
        return failure_resolution(
            arm, P, t, Status.UNREACHABLE, f"waypoint unreachable: {exc}", timings, cfg
        )
    e1_start = arm.circle(P[0]).e1
    e1 = transport_reference(axes, e1_start)
    offsets = reference_offsets(arm, P, e1)

    attempts = []
    for cfg in configs:
        attempt = _resolve_config(
            arm, P, t, e1, offsets, cfg, scene, options, alpha_start_fixed, solver, timings,
            progress,
        )  # fmt: skip
        attempts.append(attempt)
        if attempt.ok and not (isinstance(config, str) and config == "auto"):
            break
    solved = [a for a in attempts if a.ok]
    if solved:
        best = min(solved, key=lambda a: a.cost)
    else:
        best = attempts[0] if len(attempts) == 1 else _most_informative(attempts)
    best.timings["total"] = time.perf_counter() - started
    return best


def start_joints(arm: Arm, q_start: object, first_pose: np.ndarray) -> np.ndarray:
    """q_start (7,) as floats, checked to reach the first pose within 1e-6.

    Raises:
        InvalidInput: q_start is malformed, or ``fk(q_start)`` misses the first pose.
    """

    q0 = np.array(joint_floats(q_start, "q_start"))
    mismatch = float(np.abs(arm.fk(q0) - first_pose).max())
    if mismatch > 1e-6:
        raise InvalidInput(
            f"q_start: fk(q_start) differs from poses[0] by {mismatch:.3g} (max entry), "
            "expected ≤ 1e-6"
        )
    return q0


def _candidate_configs(arm: Arm, config, q_start, P) -> list[Config]:
    if q_start is not None:
        q0 = start_joints(arm, q_start, P[0])
        own = arm.config_of(q0)
        explicit = not (isinstance(config, str) and config == "auto")
        if explicit and as_config(config, "config") != own:
            raise InvalidInput(f"config: {as_config(config)} contradicts q_start's {own}")
        return [own]
    if isinstance(config, str) and config == "auto":
        return _rank_configs(arm, P)
    return [as_config(config, "config")]


def _rank_configs(arm: Arm, P: np.ndarray) -> list[Config]:
    """All 8 configurations, those feasible over more sampled waypoints first."""
    sample = P[np.unique(np.linspace(0, len(P) - 1, min(len(P), 12)).astype(int))]
    measure = np.zeros(8)
    for T in sample:
        try:
            for i, arcs in enumerate(arm.feasible_arcs_all(T)):
                measure[i] += arcs.measure if not arcs.is_empty else -10.0
        except Unreachable:
            break
    order = np.argsort(-measure, kind="stable")
    return [Config.from_index(int(i)) for i in order]


def _resolve_config(
    arm, P, t, e1, offsets, cfg, scene, options, alpha_start_fixed, solver, timings, progress=None
):
    stage = time.perf_counter()
    feasibility = build_feasibility(arm, P, cfg, e1, scene, options, offsets, progress)
    timings["feasibility"] = timings.get("feasibility", 0.0) + time.perf_counter() - stage
    empty = [k for k, w in enumerate(feasibility.waypoints) if w.arcs.is_empty]
    if empty:
        k = empty[0]
        report = (
            f"no feasible α at {len(empty)} waypoint(s) for {cfg}; first at waypoint {k}: "
            f"{feasibility.waypoints[k].reason}"
        )
        return failure_resolution(
            arm, P, t, Status.NO_FEASIBLE_ALPHA, report, timings, cfg, feasibility
        )
    stage = time.perf_counter()
    alpha_start = None if alpha_start_fixed is None else _wrap(alpha_start_fixed - offsets[0])
    steps = max_alpha_steps(arm, P, t)
    try:
        corridor = find_corridor(feasibility, steps, alpha_start)
    except CorridorBreak as exc:
        k = exc.index
        before = feasibility.waypoints[k - 1].arcs if k > 0 else ArcSet.empty()
        after = feasibility.waypoints[k]
        causes = ", ".join(sorted(after.forbidden_by)) or "the joint limits"
        report = (
            f"the feasible corridor breaks at waypoint {k} ({cfg}): {exc}. Arcs before: {before}; "
            f"arcs after: {after.arcs}; forbidden there by {causes}"
        )
        return failure_resolution(
            arm, P, t, Status.CORRIDOR_DISCONNECTED, report, timings, cfg, feasibility
        )
    timings["corridor"] = timings.get("corridor", 0.0) + time.perf_counter() - stage

    stage = time.perf_counter()
    if progress is not None:
        progress(f"smoothing, {cfg}", 0, 1)
    functions = path_functions(arm, P, cfg, e1)
    targets = preference_targets(arm, P, e1, corridor, options)
    cost = PathCost(t, options.cost_weights(t), targets)
    alpha0 = initial_alpha(corridor, targets, alpha_start)
    lo, hi = corridor.lo.copy(), corridor.hi.copy()
    if alpha_start is not None:
        lo[0] = hi[0] = alpha_start  # q_start fixes the first α

    def run(velocity, acceleration):
        return smooth(
            functions,
            cost,
            lo,
            hi,
            alpha0,
            velocity,
            acceleration,
            max_iterations=options.max_iterations,
            tolerance=options.tolerance,
            eps=options.qp_eps,
        )

    result = run(arm.velocity, arm.acceleration)
    if result.status == "infeasible":
        # Smoothest path without the speed limits, to say how much more time it needs.
        result = run(np.full(7, 1e20), None)
    alpha = result.alpha
    status_detail = result.status
    timings["smoothing"] = timings.get("smoothing", 0.0) + time.perf_counter() - stage
    nlp_note = ""
    if solver == "casadi" and result.status != "infeasible":
        # IPOPT on the exact closed form, warm-started from the SQP's α (resolver.nlp).

        stage = time.perf_counter()
        slots = witnesses = None
        if scene is not None and len(scene):
            margin = options.obstacle_margin
            near_edges = corridor_neighbours(feasibility, lo, hi)
            slots = clearance_slots(arm, P, e1, scene, margin, near_edges)
            # α stays in the corridor, where only obstacles shaping its edges can come close.
            others = [
                o
                for o in scene.obstacles
                if not isinstance(o, (Sphere, Capsule)) and o.name in near_edges
            ]
            if others:
                witnesses = WitnessSource(arm, P, offsets, Scene(others), margin)
        nlp = casadi_backend.refine(
            functions, cost, lo, hi, alpha, arm.velocity, arm.acceleration, arm.lower,
            arm.upper, options.joint_margin, slots, options=options.nlp, witnesses=witnesses,
        )  # fmt: skip
        timings["nlp"] = timings.get("nlp", 0.0) + time.perf_counter() - stage
        if nlp.status == "converged":
            alpha = nlp.alpha
        status_detail = f"{result.status}; IPOPT {nlp.status} ({nlp.return_status})"
        kept = "" if nlp.status == "converged" else "; kept the OSQP α"
        nlp_note = (
            f"\n  IPOPT: {nlp.status} ({nlp.return_status}), {nlp.iterations} iterations{kept}"
        )

    stage = time.perf_counter()
    if progress is not None:
        progress(f"exact check, {cfg}", 0, 1)
    resolution = check_alpha(
        arm, P, t, alpha, e1, cfg, scene, options, feasibility, cost, result.iterations, timings
    )
    timings["check"] = timings.get("check", 0.0) + time.perf_counter() - stage
    resolution = replace(resolution, solver_status=status_detail)
    too_fast = resolution.violations.velocity > CHECK_TOL
    if not resolution.ok and (result.status == "infeasible" or too_fast):
        return _too_fast(arm, P, t, resolution, functions, corridor, timings)
    if not resolution.ok and status_detail not in ("converged",):
        return replace(resolution, report=resolution.report + f"\nsolver: {status_detail}")
    if result.status == "max_iterations":
        # Feasible by the exact check, but not shown optimal: say so rather than stay silent.
        nlp_note = (
            f"\n  SQP: stopped at its cap of {options.max_iterations} iteration(s) before its "
            "step tolerance, so the cost may be above the optimum (ResolveOptions."
            "max_iterations, or solver='casadi')" + nlp_note
        )
    return replace(resolution, report=resolution.report + nlp_note) if nlp_note else resolution


def _too_fast(arm, P, t, resolution, functions, corridor, timings) -> Resolution:
    """Where the velocity limits cannot be met at these times, and by how much to stretch."""
    q = resolution.q
    if not np.isfinite(q).all():
        return resolution
    ratio = (np.abs(np.diff(q, axis=0)) / np.diff(t)[:, None] / arm.velocity).max(axis=1)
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
    lines = [f"waypoints {a}–{b} need {f:.2f}× more time" for a, b, f in ranges]
    report = (
        "the path is too fast for the joint velocity limits at these times:\n  "
        + "\n  ".join(
            lines or ["(no single step exceeds the limits; the optimiser did not converge)"]
        )
        + "\n"
        + resolution.report
    )
    return replace(
        resolution, ok=False, status=Status.TOO_FAST, report=report, stretch=tuple(ranges)
    )


def _most_informative(attempts: list[Resolution]) -> Resolution:
    order = [
        Status.CHECK_FAILED,
        Status.TOO_FAST,
        Status.CORRIDOR_DISCONNECTED,
        Status.NO_FEASIBLE_ALPHA,
        Status.SOLVER_FAILED,
        Status.UNREACHABLE,
    ]
    return min(attempts, key=lambda a: order.index(a.status) if a.status in order else 99)
