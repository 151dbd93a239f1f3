"""Baselines for :func:`resolver.resolve`, each measured by the same exact check.

- :func:`pseudo_inverse`: the resolved-rate method of the seed's eq. 6, ω = J⁺v + (I − J⁺J)φ,
  with φ the negative gradient of a joint-limit measure, integrated from a start q.
- :func:`grid_dp`: the classical grid method, a dynamic program over a uniform α grid with the
  smoothing objective of :class:`resolver.qp.PathCost` and the same limits and margins.
- :func:`fixed_alpha`: one α for the whole path.
- :func:`greedy`: at each waypoint the feasible α nearest to the previous one.

Every baseline returns a :class:`resolver.Resolution` from :func:`resolver.verify.measure`, so
FK drift, limit violations, clearance and cost mean the same thing as in ``resolve``. Its
report starts with the method and what the check found wrong.

α is measured as in ``resolve``: from the arm's reference at the first pose, carried along the
path by parallel transport (:func:`resolver.verify.transported_reference`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np

from ..errors import InvalidInput
from ..model.arm import Arm
from ..model.config import Config, as_config
from ..model.ik import ik_batch
from ..model.joint_functions import path_functions
from ..path.check import arm_angles, diagnosis, measure, transported_reference
from ..path.corridor import (
    Corridor,
    CorridorBreak,
    find_corridor,
    max_alpha_steps,
    preference_targets,
    reference_offsets,
)
from ..path.cost import PathCost
from ..path.feasibility import FeasibilityMap, build_feasibility, check_path_inputs
from ..path.options import ResolveOptions
from ..path.resolve import start_joints
from ..path.result import Resolution, Status, failure_resolution
from ..scene.scene import Scene

TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class ProblemSetup:
    """What every method of one problem is measured against, built as ``resolve`` builds it.

    Attributes:
        poses: (N, 4, 4) TCP poses, base frame (m).
        times: (N,) times, s.
        config: the configuration.
        scene: obstacles or None.
        options: margins and cost weights.
        e1: (N, 3) transported α reference.
        feasibility: per waypoint the feasible α (joint limits with the joint margin ∩
            certified obstacle arcs with the obstacle margin), transported α.
        corridor: the channel ``resolve`` would smooth in, or None when there is none.
        steps: (N-1,) the largest α step the joint speed limits could allow, rad.
        cost: the smoothing objective, with ``resolve``'s preference targets when the
            corridor exists and without a preference term otherwise.
    """

    poses: np.ndarray
    times: np.ndarray
    config: Config
    scene: Scene | None
    options: ResolveOptions
    e1: np.ndarray
    feasibility: FeasibilityMap
    corridor: Corridor | None
    steps: np.ndarray
    cost: PathCost

    @property
    def targets(self) -> np.ndarray | None:
        """(N,) the preferred α of the cost, rad, or None."""
        return self.cost.targets if self.cost.lam else None


def setup_problem(
    arm: Arm,
    poses: np.ndarray,
    times: np.ndarray,
    *,
    config: Config | int,
    scene: Scene | None = None,
    options: ResolveOptions | None = None,
) -> ProblemSetup:
    """The reference α, feasibility map, corridor and cost of ``resolve`` for one
    configuration (without a start q).

    Raises:
        InvalidInput: malformed poses, times, config, scene or options.
        Unreachable: a pose is out of reach.
    """

    P, t = check_path_inputs(arm, poses, times)
    cfg = as_config(config, "config")
    options = options or ResolveOptions()
    if not isinstance(options, ResolveOptions):
        raise InvalidInput(f"options: expected a ResolveOptions, got {type(options).__name__}")
    if scene is not None and not isinstance(scene, Scene):
        raise InvalidInput(f"scene: expected a Scene or None, got {type(scene).__name__}")
    path_functions(arm, P, cfg)  # raises Unreachable naming the first pose out of reach
    e1 = transported_reference(arm, P)
    feasibility = build_feasibility(arm, P, cfg, e1, scene, options, reference_offsets(arm, P, e1))
    steps = max_alpha_steps(arm, P, t)
    corridor = None
    if not any(w.arcs.is_empty for w in feasibility.waypoints):
        try:
            corridor = find_corridor(feasibility, steps, None)
        except CorridorBreak:
            corridor = None
    targets = None if corridor is None else preference_targets(arm, P, e1, corridor, options)
    cost = PathCost(t, options.cost_weights(t), targets)
    return ProblemSetup(P, t, cfg, scene, options, e1, feasibility, corridor, steps, cost)


def _use_setup(
    arm: Arm, poses, times, config, scene, options, setup: ProblemSetup | None
) -> ProblemSetup:
    if setup is None:
        return setup_problem(arm, poses, times, config=config, scene=scene, options=options)
    if not isinstance(setup, ProblemSetup):
        raise InvalidInput(f"setup: expected a ProblemSetup or None, got {type(setup).__name__}")
    P, _ = check_path_inputs(arm, poses, times)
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
    """The result with a report that starts with the method and what went wrong."""
    found = diagnosis(arm, setup.poses, res)
    lines = res.report.split("\n")
    first = lines[0].replace("resolve:", f"{method}:", 1)
    head = [first] + ([f"  {method}: {found}"] if found else [])
    return replace(res, report="\n".join(head + lines[1:]))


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
    return _from_alpha(label, arm, setup, np.full(len(setup.times), value), {})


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
                arm,
                setup.poses,
                setup.times,
                Status.NO_FEASIBLE_ALPHA,
                report,
                timings,
                setup.config,
                setup.feasibility,
            )
            return _labelled("greedy", arm, setup, res)
        step = waypoint.arcs.nearest(previous) - previous
        alpha[k] = previous = previous + (step + math.pi) % TWO_PI - math.pi
    return _from_alpha("greedy", arm, setup, alpha, timings)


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
    alpha = _near_targets(arm_angles(arm, P, Q, setup.e1), setup)
    return _checked("pseudo-inverse", arm, setup, Q, alpha, timings, stage)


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
    k), and only the α steps the speed limits could allow (``ProblemSetup.steps``, an upper
    bound) are enumerated. The preference term measures α to its target the short way round
    the circle.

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
    bins = int(bins)
    started = time.perf_counter()
    setup = _use_setup(arm, poses, times, config, scene, options, setup)
    timings = {"setup": time.perf_counter() - started}
    stage = time.perf_counter()
    h = TWO_PI / bins
    if alpha_start is None:
        grid = -math.pi + h * np.arange(bins)
    else:
        start = _finite(alpha_start, "alpha_start")
        grid = _wrapped(start + h * np.arange(bins))
    functions = path_functions(arm, setup.poses, setup.config, setup.e1)
    N = len(setup.times)
    # Joint values at every node: (N, bins, 7), one vectorised call per grid angle.
    nodes = np.stack([functions.q(np.full(N, a)) for a in grid], axis=1)
    low = arm.lower + setup.options.joint_margin
    high = arm.upper - setup.options.joint_margin
    node_ok = ((nodes >= low) & (nodes <= high)).all(axis=2)
    if setup.scene is not None and len(setup.scene):
        node_ok &= np.array([w.arcs.contains(grid) for w in setup.feasibility.waypoints])
    if alpha_start is not None:
        node_ok[0, 1:] = False  # the start state fixes the first node
    node_cost = np.where(node_ok, 0.0, math.inf)
    cost = setup.cost
    if cost.lam:
        gap = (grid[None, :] - cost.targets[:, None] + math.pi) % TWO_PI - math.pi
        node_cost = node_cost + cost.lam * gap**2
    timings["grid"] = time.perf_counter() - stage

    stage = time.perf_counter()
    band = min(int(np.ceil(float(setup.steps.max()) / h - 1e-9)), bins // 2)
    offsets = np.arange(-band, band + 1)
    path = _grid_path(arm, nodes, node_cost, cost, offsets)
    timings["dp"] = time.perf_counter() - stage
    if isinstance(path, int):
        k = path
        if not node_ok[k].any():
            status, why = Status.NO_FEASIBLE_ALPHA, "no grid α is feasible there"
        else:
            status = Status.CORRIDOR_DISCONNECTED
            why = f"no feasible grid α there is reachable from waypoint {k - 1} within the limits"
        report = f"grid of {bins} α: waypoint {k}: {why}"
        res = failure_resolution(
            arm,
            setup.poses,
            setup.times,
            status,
            report,
            timings,
            setup.config,
            setup.feasibility,
        )
        return _labelled(f"grid DP-{bins}", arm, setup, res)
    first, steps = path
    alpha = grid[first] + h * np.concatenate([[0.0], np.cumsum(offsets[steps])])
    return _from_alpha(f"grid DP-{bins}", arm, setup, alpha, timings)


def _wrapped(x: np.ndarray) -> np.ndarray:
    return (x + math.pi) % TWO_PI - math.pi


def _grid_path(
    arm: Arm, Q: np.ndarray, node_cost: np.ndarray, cost: PathCost, offsets: np.ndarray
) -> tuple[int, np.ndarray] | int:
    """The DP over (bin at k−1, step to k) states.

    Args:
        Q: (N, bins, 7) joint values at the nodes, rad.
        node_cost: (N, bins) node terms, inf where infeasible.
        offsets: (D,) the allowed bin steps.

    Returns:
        (first bin, (N−1,) indices into ``offsets`` of the steps) of the optimum, or the first
        waypoint no feasible path reaches.
    """
    N, bins, _ = Q.shape
    D = offsets.size
    rows = np.arange(bins)
    ahead = (rows[:, None] + offsets[None, :]) % bins  # bin after a step from bin i
    behind = (rows[:, None] - offsets[None, :]) % bins  # bin before a step into bin j
    columns = np.arange(D)[None, :]
    w = cost.w
    s2 = cost.scale**2
    vmax = arm.velocity
    amax = arm.acceleration

    def edges(k: int) -> tuple[np.ndarray, np.ndarray]:
        """Joint steps (bins, D, 7) from bin i at k−1 by each offset, and their edge cost."""
        delta = _wrapped(Q[k][ahead] - Q[k - 1][:, None, :])
        dt = cost.dt[k - 1]
        speed_ok = (np.abs(delta) <= vmax * dt).all(axis=2)
        velocity = cost.eps * s2 * (w * delta * delta).sum(axis=2) / (dt * dt)
        return delta, np.where(speed_ok, velocity, math.inf) + node_cost[k][ahead]

    delta, edge = edges(1)
    value = node_cost[0][:, None] + edge  # U_1[i, e]: path to waypoint 1 ending with step e
    if not np.isfinite(value).any():
        return 0 if not np.isfinite(node_cost[0]).any() else 1
    choice = np.empty((N, bins, D), dtype=np.int16)
    for k in range(1, N - 1):
        # Acceleration at k couples the step into k (d, seen from bin j at k) with the step
        # out of k (e): Σ w (−cm Δ_in + cp Δ_out)², expanded so the cross term is one matmul.
        into = delta[behind, columns]  # (bins j, D d, 7)
        reach = value[behind, columns]
        out, edge = edges(k + 1)  # out[j, e]: step from bin j at k
        cm, cp = cost.cm[k - 1], cost.cp[k - 1]
        s4 = s2 * s2
        wi = w * into
        total = (
            reach[:, :, None]
            + (s4 * cm * cm) * (wi * into).sum(axis=2)[:, :, None]
            + (s4 * cp * cp) * (w * out * out).sum(axis=2)[:, None, :]
            - (2.0 * s4 * cm * cp) * np.matmul(wi, out.transpose(0, 2, 1))
        )
        if amax is not None:
            acc = -cm * into[:, :, None, :] + cp * out[:, None, :, :]
            total = np.where((np.abs(acc) <= amax).all(axis=3), total, math.inf)
        best = np.argmin(total, axis=1)  # (bins j, D e): the best step into j
        choice[k + 1] = best
        value = np.take_along_axis(total, best[:, None, :], axis=1)[:, 0, :] + edge
        delta = out
        if not np.isfinite(value).any():
            return k + 1
    i, e = np.unravel_index(int(np.argmin(value)), value.shape)
    steps = np.empty(N - 1, dtype=np.int64)
    for k in range(N - 1, 0, -1):
        # State (i = bin at k−1, e = step into k); its predecessor steps into i by choice[k].
        steps[k - 1] = e
        if k > 1:
            e = int(choice[k][i, e])
            i = int((i - offsets[e]) % bins)
    return int(i), steps
