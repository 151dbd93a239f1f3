"""Baselines for :func:`resolver.resolve`, each measured by the same exact check.

- :func:`pseudo_inverse`: the resolved-rate method of the seed's eq. 6, ω = J⁺v + (I − J⁺J)φ,
  with φ the negative gradient of a joint-limit measure, integrated from a start q.
- :func:`grid_dp`: the classical grid method, a dynamic program over a uniform α grid with the
  smoothing objective of :class:`resolver.path.cost.PathCost` and the same limits and margins.
- :func:`fixed_alpha`: one α for the whole path.
- :func:`greedy`: at each waypoint the feasible α nearest to the previous one.

Every baseline returns a :class:`resolver.Resolution` from :func:`resolver.path.check.measure`, so
FK drift, limit violations, clearance and cost mean the same thing as in ``resolve``. Its
report starts with the method and what the check found wrong.

α is measured as in ``resolve``: from the arm's reference at the first pose, carried along the
path by parallel transport (:func:`resolver.path.check.transported_reference`).
"""

from __future__ import annotations

import math
import time
from dataclasses import replace

import numpy as np

from ..errors import InvalidInput
from ..model.arm import Arm
from ..model.config import Config, as_config
from ..model.ik import ik_batch
from ..path.check import arm_angles, diagnosis, measure
from ..path.context import PathContext, build_context, path_frame, start_joints
from ..path.feasibility import check_path_inputs
from ..path.grid import grid_alpha
from ..path.options import ResolveOptions
from ..path.result import Resolution, Status, failure_resolution
from ..scene.scene import Scene

TWO_PI = 2.0 * math.pi


ProblemSetup = PathContext
"""What every method of one problem is measured against: the :class:`PathContext` that
``resolve`` builds for the configuration (the name the baselines have always used)."""


def setup_problem(
    arm: Arm,
    poses: np.ndarray,
    times: np.ndarray,
    *,
    config: Config | int,
    scene: Scene | None = None,
    options: ResolveOptions | None = None,
) -> PathContext:
    """The reference α, feasibility map, corridor and cost of ``resolve`` for one
    configuration (without a start q): the same :func:`resolver.path.context.build_context`.

    Raises:
        InvalidInput: malformed poses, times, config, scene or options.
        Unreachable: a pose is out of reach.
    """
    frame = path_frame(arm, poses, times, scene, options)
    return build_context(frame, as_config(config, "config"))


def _use_setup(
    arm: Arm, poses, times, config, scene, options, setup: ProblemSetup | None
) -> ProblemSetup:
    if setup is None:
        return setup_problem(arm, poses, times, config=config, scene=scene, options=options)
    if not isinstance(setup, ProblemSetup):
        raise InvalidInput(f"setup: expected a ProblemSetup or None, got {type(setup).__name__}")
    P, _ = check_path_inputs(arm, poses, times)
    P = setup.frame.mount.poses(P)  # a setup holds them in the arm's model frame
    if P.shape != setup.poses.shape or not np.array_equal(P, setup.poses):
        raise InvalidInput("setup: built for other poses than the ones given")
    if as_config(config, "config") != setup.config:
        raise InvalidInput(f"config: {as_config(config)} differs from the setup's {setup.config}")
    return setup


def _finite(value: object, field: str, minimum: float | None = None) -> float:
    ok = isinstance(value, (int, float, np.floating)) and not isinstance(value, bool)
    if ok and math.isfinite(float(value)) and (minimum is None or float(value) >= minimum):
        return float(value)
    bound = "" if minimum is None else f" ≥ {minimum:g}"
    raise InvalidInput(f"{field}: expected a finite number{bound}, got {value!r}")


def _near_targets(alpha: np.ndarray, setup: ProblemSetup) -> np.ndarray:
    """Unwrapped α shifted by whole turns next to the cost's targets, where the preference
    term measures it."""
    targets = setup.targets
    if targets is None:
        return alpha
    return alpha + TWO_PI * np.round((targets[0] - alpha[0]) / TWO_PI)


def _labelled(method: str, arm: Arm, setup: ProblemSetup, res: Resolution) -> Resolution:
    """The result with a report that starts with the method and what went wrong, mapped
    from the setup's model frame (``arm`` is ``setup.frame.arm``) into the caller's."""
    found = diagnosis(arm, setup.poses, res)
    lines = res.report.split("\n")
    first = lines[0].replace("resolve:", f"{method}:", 1)
    head = [first] + ([f"  {method}: {found}"] if found else [])
    return setup.frame.mount.resolution(replace(res, report="\n".join(head + lines[1:])))


def _from_alpha(
    method: str, arm: Arm, setup: ProblemSetup, alpha: np.ndarray, timings: dict[str, float]
) -> Resolution:

    stage = time.perf_counter()
    alpha = _near_targets(alpha, setup)
    P, t, cfg = setup.poses, setup.times, setup.config
    res = ik_batch(arm, P, alpha, cfg, e1=setup.e1)
    if not res.ok.all():
        k = int(np.flatnonzero(~res.ok)[0])
        report = f"waypoint {k}: {res.reason[k]}"
        failed = failure_resolution(
            arm, P, t, Status.UNREACHABLE, report, timings, cfg, setup.feasibility
        )
        return _labelled(method, arm, setup, failed)
    return _checked(method, arm, setup, _commanded(arm, res.q), alpha, timings, stage)


def _checked(method, arm, setup, q, alpha, timings, stage) -> Resolution:
    """The shared exact check of joint values q (N, 7) at α, labelled with the method."""
    result = measure(
        arm,
        setup.poses,
        setup.times,
        q,
        setup.config,
        alpha,
        setup.scene,
        setup.options,
        setup.feasibility,
        setup.cost,
        0,
        timings,
    )
    timings["check"] = time.perf_counter() - stage
    return _labelled(method, arm, setup, result)


def _commanded(arm: Arm, q: np.ndarray) -> np.ndarray:
    """Closed-form joints (N, 7) in (−π, π] as a robot would be commanded them.

    A value within the limits is kept as it is (unique, since the iiwa's limits are below π):
    unwrapping a jump across a forbidden arc would push the rest of the path past a limit it
    never broke. A value outside the limits continues the previous waypoint's value the short
    way round, so a joint resting near ±π does not flip by 2π.
    """
    out = q.copy()
    outside = (q < arm.lower) | (q > arm.upper)
    # A first value outside may have a turn inside: limits moved past ±π by zero offsets.
    first = arm.lower + np.remainder(q[0] - arm.lower, TWO_PI)
    turned = outside[0] & (first <= arm.upper)
    out[0, turned] = first[turned]
    for k in np.flatnonzero(outside[1:].any(axis=1)) + 1:
        j = outside[k]
        out[k, j] = out[k - 1, j] + (q[k, j] - out[k - 1, j] + math.pi) % TWO_PI - math.pi
    return out


# ---------------------------------------------------------------- fixed and greedy α


def fixed_alpha(
    arm: Arm,
    poses: np.ndarray,
    times: np.ndarray,
    *,
    config: Config | int,
    alpha: float = 0.0,
    scene: Scene | None = None,
    options: ResolveOptions | None = None,
    setup: ProblemSetup | None = None,
) -> Resolution:
    """The closed form at one transported α for the whole path.

    Args:
        arm: the arm.
        poses: (N, 4, 4) TCP poses, base frame (m).
        times: (N,) strictly increasing times, s.
        config: the configuration.
        alpha: the redundancy angle, rad, from the transported reference (0: the elbow towards
            the arm's reference vector at the first pose, i.e. as high as it goes by default).
        scene, options: obstacles and margins of the check.
        setup: a :class:`ProblemSetup` of the same poses, to skip building it.

    Returns:
        The checked :class:`Resolution`; joint-limit, speed and clearance violations are
        reported, not avoided.

    Raises:
        InvalidInput: a malformed argument, named in the message.
    """
    value = _finite(alpha, "alpha")
    setup = _use_setup(arm, poses, times, config, scene, options, setup)
    label = f"fixed α = {math.degrees(value):g}°"
    return _from_alpha(label, setup.frame.arm, setup, np.full(len(setup.times), value), {})


def greedy(
    arm: Arm,
    poses: np.ndarray,
    times: np.ndarray,
    *,
    config: Config | int,
    alpha_start: float = 0.0,
    scene: Scene | None = None,
    options: ResolveOptions | None = None,
    setup: ProblemSetup | None = None,
) -> Resolution:
    """Per waypoint, the feasible α nearest to the previous waypoint's α.

    The first α is the feasible one nearest to ``alpha_start``. Each choice only looks at its
    own waypoint's arcs (joint limits with the joint margin, certified obstacle arcs with the
    obstacle margin), never at the speed limits, so a jump across a forbidden arc shows up as a
    velocity violation in the check.

    Args:
        alpha_start: rad, transported reference; see :func:`fixed_alpha` for the rest.

    Returns:
        The checked :class:`Resolution`, or one with status ``NO_FEASIBLE_ALPHA`` naming the
        first waypoint without a feasible α.

    Raises:
        InvalidInput: a malformed argument, named in the message.
    """
    previous = _finite(alpha_start, "alpha_start")
    started = time.perf_counter()
    setup = _use_setup(arm, poses, times, config, scene, options, setup)
    timings = {"setup": time.perf_counter() - started}
    alpha = np.empty(len(setup.times))
    for k, waypoint in enumerate(setup.feasibility.waypoints):
        if waypoint.arcs.is_empty:
            report = f"no feasible α at waypoint {k}: {waypoint.reason}"
            res = failure_resolution(
                setup.frame.arm,
                setup.poses,
                setup.times,
                Status.NO_FEASIBLE_ALPHA,
                report,
                timings,
                setup.config,
                setup.feasibility,
            )
            return _labelled("greedy", setup.frame.arm, setup, res)
        step = waypoint.arcs.nearest(previous) - previous
        alpha[k] = previous = previous + (step + math.pi) % TWO_PI - math.pi
    return _from_alpha("greedy", setup.frame.arm, setup, alpha, timings)


# ---------------------------------------------------------------- seed eq. 6


def pseudo_inverse(
    arm: Arm,
    poses: np.ndarray,
    times: np.ndarray,
    q_start: np.ndarray,
    *,
    gain: float = 1.0,
    feedback: float = 0.0,
    scene: Scene | None = None,
    options: ResolveOptions | None = None,
    setup: ProblemSetup | None = None,
) -> Resolution:
    """The resolved-rate method of the seed's eq. 6, integrated from ``q_start``.

    At every waypoint k, with J the geometric TCP Jacobian (base frame) at q_k,

        ω_k = J⁺ v_k + (I − J⁺J) φ(q_k),    q_{k+1} = q_k + ω_k (t_{k+1} − t_k),

    where v_k is the TCP twist (m/s; rad/s) that carries pose k to pose k+1 in one step and
    φ = −gain · ∇H the joint-limit avoidance term, H = Σ_i ((q_i − mid_i) / (upper_i −
    lower_i))². Nothing clips q to the limits: violations and the drift of the integration
    are the point of the baseline, and the exact check reports them.

    Args:
        arm: the arm.
        poses: (N, 4, 4) TCP poses, base frame (m).
        times: (N,) strictly increasing times, s.
        q_start: (7,) start joint values, rad; fk(q_start) must equal poses[0] within 1e-6.
            It also fixes the configuration the check expects.
        gain: the null-space gain, rad²/s (H is dimensionless, ∇H in 1/rad).
        feedback: K in 1/s of an optional pose-error term, v_k + K e_k with e_k the position
            (m) and rotation-vector (rad) error of fk(q_k) from pose k. The seed's method has
            none, hence the default 0.
        scene, options, setup: as in :func:`fixed_alpha`.

    Returns:
        The checked :class:`Resolution`; ``alpha`` is measured from the elbow of each q.

    Raises:
        InvalidInput: a malformed argument, named in the message.
    """
    from scipy.spatial.transform import Rotation

    k_null = _finite(gain, "gain", 0.0)
    k_pose = _finite(feedback, "feedback", 0.0)
    P, t = check_path_inputs(arm, poses, times)
    q = start_joints(arm, q_start, P[0])
    cfg = arm.config_of(q)
    started = time.perf_counter()
    dt = np.diff(t)
    # The twist of each step: translation and rotation vector of pose k → k+1, per second.
    linear = np.diff(P[:, :3, 3], axis=0) / dt[:, None]
    turns = Rotation.from_matrix(P[1:, :3, :3] @ np.transpose(P[:-1, :3, :3], (0, 2, 1)))
    angular = turns.as_rotvec() / dt[:, None]
    twist = np.hstack([linear, angular])
    mid = 0.5 * (arm.lower + arm.upper)
    span = arm.upper - arm.lower
    Q = np.empty((len(t), 7))
    Q[0] = q
    eye = np.eye(7)
    for k in range(len(t) - 1):
        J = arm.jacobian(Q[k])
        pinv = np.linalg.pinv(J)
        v = twist[k]
        if k_pose:
            current = arm.fk(Q[k])
            error_p = P[k, :3, 3] - current[:3, 3]
            error_r = Rotation.from_matrix(P[k, :3, :3] @ current[:3, :3].T).as_rotvec()
            v = v + k_pose * np.concatenate([error_p, error_r])
        phi = -k_null * 2.0 * (Q[k] - mid) / span**2
        omega = pinv @ v + (eye - pinv @ J) @ phi
        Q[k + 1] = Q[k] + omega * dt[k]
    timings = {"integration": time.perf_counter() - started}
    setup = _use_setup(arm, P, t, cfg, scene, options, setup)
    stage = time.perf_counter()
    # Integrated in the caller's frame and coordinates; measured in the setup's model frame.
    model, Q = setup.frame.arm, setup.frame.mount.joints(Q)
    alpha = _near_targets(arm_angles(model, setup.poses, Q, setup.e1), setup)
    return _checked("pseudo-inverse", model, setup, Q, alpha, timings, stage)


# ---------------------------------------------------------------- grid dynamic programming


def grid_dp(
    arm: Arm,
    poses: np.ndarray,
    times: np.ndarray,
    *,
    config: Config | int,
    bins: int = 360,
    scene: Scene | None = None,
    options: ResolveOptions | None = None,
    setup: ProblemSetup | None = None,
    alpha_start: float | None = None,
) -> Resolution:
    """The optimum of ``resolve``'s objective over α restricted to a uniform grid.

    The grid α_b = −π + 2πb/bins (transported reference) gives, at each waypoint, the joints
    of the closed form. A node is feasible when every joint is within its limits less the
    joint margin and, with a scene, α lies in the certified obstacle-free arcs (obstacle
    margin). An edge between consecutive waypoints is feasible when no joint exceeds its speed
    limit (and acceleration limit, if the arm has them). The cost is :class:`PathCost`: its
    acceleration term couples three waypoints, so the DP state is the pair (bin at k−1, bin at
    k), and only the α steps the speed limits could allow (upper bounds, see
    :mod:`resolver.path.grid`) are enumerated. The preference term measures α to its target
    the short way round the circle.

    Args:
        arm, poses, times, config, scene, options, setup: as in :func:`fixed_alpha`.
        bins: grid size (≥ 3); 360 is a 1° grid.
        alpha_start: optional α at the first waypoint (transported reference, rad), as a start
            joint state fixes it: the grid is then laid from it and the path starts there.

    Returns:
        The checked :class:`Resolution` of the best grid path, or one with status
        ``NO_FEASIBLE_ALPHA`` (a waypoint without a feasible node) or
        ``CORRIDOR_DISCONNECTED`` (no grid path within the speed limits) and the waypoint.

    Raises:
        InvalidInput: a malformed argument, named in the message.
    """
    if not isinstance(bins, (int, np.integer)) or isinstance(bins, bool) or bins < 3:
        raise InvalidInput(f"bins: expected an integer ≥ 3, got {bins!r}")
    started = time.perf_counter()
    setup = _use_setup(arm, poses, times, config, scene, options, setup)
    timings = {"setup": time.perf_counter() - started}
    stage = time.perf_counter()
    start = None if alpha_start is None else _finite(alpha_start, "alpha_start")
    path = grid_alpha(setup, int(bins), start)
    timings["dp"] = time.perf_counter() - stage
    if path.alpha is None:
        k = path.failed_at
        if path.no_node:
            status, why = Status.NO_FEASIBLE_ALPHA, "no grid α is feasible there"
        else:
            status = Status.CORRIDOR_DISCONNECTED
            why = f"no feasible grid α there is reachable from waypoint {k - 1} within the limits"
        report = f"grid of {bins} α: waypoint {k}: {why}"
        res = failure_resolution(
            setup.frame.arm, setup.poses, setup.times, status, report, timings, setup.config,
            setup.feasibility,
        )  # fmt: skip
        return _labelled(f"grid DP-{bins}", setup.frame.arm, setup, res)
    return _from_alpha(f"grid DP-{bins}", setup.frame.arm, setup, path.alpha, timings)
