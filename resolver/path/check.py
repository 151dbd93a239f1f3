"""The exact check of a joint trajectory, shared by :func:`resolver.resolve` and the baselines.

Whatever produced the joint values (the closed form at an optimised α, a grid search, or a
Jacobian integrator), they are measured the same way: FK closure against the poses, position
limits, velocity limits (and acceleration limits, if the arm has them) by finite differences,
clearance through forward kinematics, one configuration throughout, and the smoothing objective
of :class:`resolver.qp.PathCost`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..errors import InvalidInput
from ..model.arm import Arm
from ..model.circle import circle_axes, model_circle, transport_reference
from ..model.config import Config, as_config
from ..model.ik import ik_batch
from ..scene.scene import Scene
from ..validate import brief
from .cost import CostWeights, PathCost, unwrap_q
from .feasibility import FeasibilityMap, check_path_inputs
from .mount import Mount
from .options import ResolveOptions
from .result import (
    CHECK_TOL,
    Resolution,
    Status,
    Violations,
    failure_resolution,
    trajectory_report,
)

TWO_PI = 2.0 * math.pi
SAME_JOINTS = 1e-12
"""rad: joint values this close (IK's and the closed form's agree to ~1e-15 on the battery)
share a clearance measured at either: a link moves by about 1e-12 m, far below CHECK_TOL."""


@dataclass(frozen=True)
class Screened:
    """A clearance measured before the exact check: the joints q (N, 7), rad, it was measured
    at (from the closed form), the clearance (N,), m, and its largest excess over the obstacle
    margin, m."""

    q: np.ndarray
    clearance: np.ndarray
    excess: float


def transported_reference(arm: Arm, poses: np.ndarray) -> np.ndarray:
    """The reference e1 (N, 3) that :func:`resolver.resolve` measures α from: the arm's
    reference at the first pose, carried along the path by parallel transport (model frame,
    the base frame unless the arm has a base transform)."""
    return transport_reference(circle_axes(arm, poses), model_circle(arm, poses[0]).e1)


def arm_angles(arm: Arm, poses: np.ndarray, q: np.ndarray, e1: np.ndarray) -> np.ndarray:
    """Unwrapped α (N,) of joint values q (N, 7), rad, measured from e1 (N, 3) about each
    pose's shoulder-wrist axis; for an arm in its model frame (as the path layer holds it,
    see :mod:`resolver.path.mount`).

    The elbow of q is projected on the plane of the pose's circle, so joint values whose FK
    drifted off the poses still get the α their elbow is nearest to.
    """
    n = circle_axes(arm, poses)
    e2 = np.cross(n, e1)
    shoulder = np.array([0.0, 0.0, arm.d_bs])
    # (E − M)·e1 = (E − S)·e1 because e1 and e2 are normal to n, and M lies on the axis.
    arm_vector = arm.joint_points(q)[1] - shoulder
    return np.unwrap(np.arctan2((arm_vector * e2).sum(1), (arm_vector * e1).sum(1)))


def default_cost(times: np.ndarray, options: ResolveOptions) -> PathCost:
    """The smoothing objective of ``options`` without the preference term (no targets)."""
    weights = CostWeights(
        joints=np.asarray(options.joint_weights, dtype=float),
        velocity=options.velocity_weight,
        preference=0.0,
    )
    return PathCost(times, weights, None)


def check_trajectory(
    arm: Arm,
    poses: np.ndarray,
    times: np.ndarray,
    q: np.ndarray,
    *,
    config: Config | int | None = None,
    scene: Scene | None = None,
    options: ResolveOptions | None = None,
    alpha: np.ndarray | None = None,
    e1: np.ndarray | None = None,
    cost: PathCost | None = None,
    feasibility: FeasibilityMap | None = None,
    iterations: int = 0,
    timings: dict[str, float] | None = None,
) -> Resolution:
    """The exact check of any joint trajectory, as a :class:`Resolution`.

    Args:
        arm: the arm (with a base transform or joint offsets, everything below is in the
            user's base frame and joint coordinates).
        poses: (N, 4, 4) TCP poses the trajectory must follow, base frame (m).
        times: (N,) strictly increasing times, s.
        q: (N, 7) joint values in rad, as commanded: they are not wrapped or shifted, so a 2π
            jump counts as a velocity violation.
        config: the configuration the trajectory must keep; default that of q[0].
        scene: obstacles, or None; clearance must be ≥ ``options.obstacle_margin``.
        options: the margins and cost weights (default :class:`ResolveOptions`).
        alpha: (N,) the redundancy angles to report, rad; default measured from q.
        e1: (N, 3) the α reference; default the transported reference of ``resolve``.
        cost: the objective to evaluate; default :func:`default_cost`.
        feasibility: a feasibility map to attach to the result, or None.
        iterations: solver iterations to report.
        timings: a dict of stage times (s) to attach; a new one by default.

    Returns:
        A :class:`Resolution` whose ``ok`` is True only when every check passes with 1e-9
        (m, rad, rad/s); ``violations`` holds the largest excess of each check.

    Raises:
        InvalidInput: malformed poses, times, q, config, scene or options.
    """

    P, t = check_path_inputs(arm, poses, times)
    try:
        Q = np.asarray(q, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise InvalidInput(
            f"q: expected ({{len(P)}}, 7) joint values in rad, got {brief(q)}"
        ) from None
    if Q.shape != (len(P), 7):
        raise InvalidInput(f"q: expected shape ({len(P)}, 7) to match the poses, got {Q.shape}")
    if not np.isfinite(Q).all():
        k = int(np.flatnonzero(~np.isfinite(Q).all(axis=1))[0])
        raise InvalidInput(f"q[{k}]: expected finite joint values in rad, got {Q[k]}")
    options = options or ResolveOptions()
    if not isinstance(options, ResolveOptions):
        raise InvalidInput(f"options: expected a ResolveOptions, got {type(options).__name__}")
    if scene is not None and not isinstance(scene, Scene):
        raise InvalidInput(f"scene: expected a Scene or None, got {type(scene).__name__}")
    cfg = arm.config_of(Q[0]) if config is None else as_config(config, "config")
    mount = Mount.of(arm)
    if not mount.plain:
        # Measured in the model frame, as resolve measures its own results, then mapped back.
        res = check_trajectory(
            mount.model, mount.poses(P), t, mount.joints(Q), config=cfg,
            scene=mount.scene(scene), options=options, alpha=alpha,
            e1=None if e1 is None else mount.vectors(e1), cost=cost, iterations=iterations,
            timings=timings,
        )  # fmt: skip
        return replace(mount.resolution(res), feasibility=feasibility)
    if e1 is None:
        e1 = transported_reference(arm, P)
    if alpha is None:
        alpha = arm_angles(arm, P, Q, e1)
    else:
        alpha = np.asarray(alpha, dtype=float)
        if alpha.shape != (len(P),) or not np.isfinite(alpha).all():
            raise InvalidInput(f"alpha: expected ({len(P)},) finite angles in rad")
    cost = cost if cost is not None else default_cost(t, options)
    return measure(
        arm, P, t, Q, cfg, alpha, scene, options, feasibility, cost, iterations, timings or {}
    )


def check_alpha(
    arm: Arm,
    poses: np.ndarray,
    times: np.ndarray,
    alpha: np.ndarray,
    e1: np.ndarray,
    config: Config,
    scene: Scene | None,
    options: ResolveOptions,
    feasibility: FeasibilityMap | None,
    cost: PathCost,
    iterations: int,
    timings: dict[str, float],
    q_start: np.ndarray | None = None,
    screened: Screened | None = None,
) -> Resolution:
    """The exact check of the closed-form trajectory at α (N,) from e1 (N, 3), in config.

    Inputs are trusted (already validated): this is the path of ``resolve`` and of the α-based
    baselines. The joint values come from batch IK, are unwrapped along the path and shifted by
    whole turns into the limits (or, with ``q_start``, onto the start state's winding), then go
    through :func:`measure`. ``screened``: a clearance already measured at α, taken where its
    joints are IK's to :data:`SAME_JOINTS` (whole turns aside), instead of measured again.
    """

    res = ik_batch(arm, poses, alpha, config, e1=e1)
    if not res.ok.all():
        k = int(np.flatnonzero(~res.ok)[0])
        report = f"waypoint {k}: {res.reason[k]}"
        return failure_resolution(
            arm, poses, times, Status.UNREACHABLE, report, timings, config, feasibility
        )
    q = wind_into_limits(arm, res.q, q_start)
    clearance = None
    if screened is not None:
        turn = np.remainder(res.q - screened.q + math.pi, TWO_PI) - math.pi
        if float(np.abs(turn).max()) <= SAME_JOINTS:
            clearance = screened.clearance
    return measure(
        arm, poses, times, q, config, alpha, scene, options, feasibility, cost, iterations,
        timings, clearance,
    )  # fmt: skip


def measure(
    arm: Arm,
    P: np.ndarray,
    t: np.ndarray,
    q: np.ndarray,
    cfg: Config,
    alpha: np.ndarray,
    scene: Scene | None,
    options: ResolveOptions,
    feasibility: FeasibilityMap | None,
    cost: PathCost,
    iterations: int,
    timings: dict[str, float],
    clearance: np.ndarray | None = None,
) -> Resolution:
    """The checks themselves, on validated inputs (see :func:`check_trajectory`);
    ``clearance`` (N,), m, when already measured at these joints."""
    fk_error = float(np.abs(arm.fk(q) - P).max())
    position = float(np.maximum(np.maximum(arm.lower - q, q - arm.upper), 0.0).max())
    step = np.abs(np.diff(q, axis=0)) / np.diff(t)[:, None]
    velocity = float(np.maximum(step - arm.velocity, 0.0).max())
    acc_violation = 0.0
    if arm.acceleration is not None:
        acc = np.abs(cost.accelerations(q))
        acc_violation = float(np.maximum(acc - arm.acceleration, 0.0).max())
    if clearance is None:
        clearance = np.full(len(P), math.inf)
        if scene is not None and len(scene):
            # From the joint values through FK: independent of the α geometry of the arcs.
            clearance = scene.clearance_along(arm, q)
    clear_violation = (
        float(np.maximum(options.obstacle_margin - clearance, 0.0).max()) if scene else 0.0
    )
    # The configuration is the geometric branch: the signs of q2, q4, q6 taken in (−π, π]
    # (a model arm's limits, moved by a URDF's zero offsets, may pass ±π).
    branch = q[:, [1, 3, 5]]
    branch = np.where(
        np.abs(branch) > math.pi, np.remainder(branch + math.pi, TWO_PI) - math.pi, branch
    )
    signs = np.sign(branch)
    own = np.array([cfg.shoulder, cfg.elbow, cfg.wrist])
    flips = int(((signs != own) & (np.abs(branch) > 1e-9)).any(axis=1).sum())
    violations = Violations(
        fk=fk_error,
        position=position,
        velocity=velocity,
        acceleration=acc_violation,
        clearance=clear_violation,
        config_changes=flips,
    )
    ok = (
        fk_error <= CHECK_TOL
        and position <= CHECK_TOL
        and velocity <= CHECK_TOL
        and acc_violation <= CHECK_TOL
        and clear_violation <= CHECK_TOL
        and flips == 0
    )
    qd, qdd = finite_differences(q, t)
    margin = np.minimum(q - arm.lower, arm.upper - q).min(axis=1)
    value = cost.value(q, alpha)
    smoothness = cost.smoothness(q)
    status = Status.SOLVED if ok else Status.CHECK_FAILED
    report = trajectory_report(
        arm, cfg, t, alpha, q, margin, clearance, violations, status, (smoothness, value),
        iterations,
    )  # fmt: skip
    return Resolution(
        ok=ok,
        status=status,
        q=q,
        qd=qd,
        qdd=qdd,
        t=t,
        alpha=alpha,
        elbow=arm.joint_points(q)[1],
        config=cfg,
        clearance=clearance,
        joint_margin=margin,
        feasibility=feasibility,
        report=report,
        violations=violations,
        iterations=iterations,
        timings=timings,
        cost=value,
        smoothness=smoothness,
    )


def diagnosis(arm: Arm, poses: np.ndarray, resolution: Resolution) -> str:
    """One line on what the exact check found wrong with a trajectory ('' when it passed).

    FK drift is given as the largest TCP position error (m) and orientation error (rad).
    """
    if resolution.ok or not np.isfinite(resolution.q).all():
        return ""
    v = resolution.violations
    found = []
    if v.fk > CHECK_TOL:
        T = arm.fk(resolution.q)
        drift = float(np.linalg.norm(T[:, :3, 3] - poses[:, :3, 3], axis=1).max())
        # Rotation angle of R_fk R_poseᵀ from its trace.
        trace = np.einsum("nij,nij->n", T[:, :3, :3], poses[:, :3, :3])
        turn = float(np.arccos(np.clip(0.5 * (trace - 1.0), -1.0, 1.0)).max())
        found.append(f"FK drift up to {drift:.3g} m and {math.degrees(turn):.3g}°")
    if v.position > CHECK_TOL:
        over = np.maximum(arm.lower - resolution.q, resolution.q - arm.upper)
        k, j = np.unravel_index(int(np.argmax(over)), over.shape)
        count = int((over > CHECK_TOL).any(axis=1).sum())
        found.append(
            f"position limits exceeded at {count} waypoint(s), worst joint {j + 1} by "
            f"{math.degrees(v.position):.3g}° at waypoint {k}"
        )
    if v.velocity > CHECK_TOL:
        speed = np.abs(np.diff(resolution.q, axis=0)) / np.diff(resolution.t)[:, None]
        ratio = speed / arm.velocity
        k, j = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
        found.append(
            f"velocity limits exceeded, worst joint {j + 1} at {ratio[k, j]:.3g}× its limit "
            f"between waypoints {k} and {k + 1}"
        )
    if v.acceleration > CHECK_TOL:
        found.append(f"acceleration limits exceeded by {v.acceleration:.3g} rad/s²")
    if v.clearance > CHECK_TOL:
        k = int(np.argmin(resolution.clearance))
        found.append(
            f"clearance {resolution.clearance[k]:.4f} m at waypoint {k}, below the margin by "
            f"{v.clearance:.3g} m"
        )
    if v.config_changes:
        found.append(f"configuration changes at {v.config_changes} waypoint(s)")
    return "; ".join(found)


def finite_differences(q: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The reported velocities (rad/s) and accelerations (rad/s²) at the N waypoints, derived
    so that they satisfy whatever the exact check enforced.

    The check bounds the forward differences s_k = (q_{k+1} − q_k)/h_k. The velocity at an
    interior waypoint is the second-order central difference for non-uniform times, which is
    the convex combination (h_k s_{k−1} + h_{k−1} s_k)/(h_{k−1} + h_k); at the ends it is the
    adjacent s. So |qd| never exceeds the largest checked |s| (np.gradient's second-order ends
    extrapolate, and reached 1.036× a limit that the differences kept at 0.971×). The
    acceleration at an interior waypoint is the second divided difference
    2 (s_k − s_{k−1})/(h_{k−1} + h_k), the one the acceleration check and the cost use; at the
    ends, that of the adjacent waypoint.
    """
    if len(q) < 2:
        return np.zeros_like(q), np.zeros_like(q)
    h = np.diff(t)[:, None]
    s = np.diff(q, axis=0) / h
    qd = np.empty_like(q)
    qd[0], qd[-1] = s[0], s[-1]
    span = h[:-1] + h[1:]
    qd[1:-1] = (h[1:] * s[:-1] + h[:-1] * s[1:]) / span
    qdd = np.empty_like(q)
    if len(q) >= 3:
        qdd[1:-1] = 2.0 * (s[1:] - s[:-1]) / span
        qdd[0], qdd[-1] = qdd[1], qdd[-2]
    else:
        qdd[:] = 0.0
    return qd, qdd


def wind_into_limits(arm: Arm, q: np.ndarray, q_start: np.ndarray | None = None) -> np.ndarray:
    """Unwrapped joints shifted by whole turns so that they sit inside the limits, or, with
    ``q_start``, so that the first row lies on the start state's winding (a joint whose
    limits exceed ±π can reach a pose on more than one turn; the robot is on that one)."""
    q = unwrap_q(q)
    if q_start is not None:
        return q + TWO_PI * np.round((q_start - q[0]) / TWO_PI)
    mid = 0.5 * (arm.lower + arm.upper)
    turns = np.round((mid - q.mean(axis=0)) / TWO_PI)
    return q + TWO_PI * turns
