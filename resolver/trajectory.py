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

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from enum import Enum
from typing import TYPE_CHECKING

import numpy as np

from .arcs import ArcSet
from .circle import circle_axes, transport_reference
from .config import Config, as_config
from .errors import Infeasible, InvalidInput, Unreachable
from .limits import joint_arcs_along, path_functions
from .nlp import NLPOptions
from .pose import as_pose_array
from .qp import CostWeights, PathCost, smooth, unwrap_q

if TYPE_CHECKING:
    from .arm import Arm
    from .scene import ObstacleArcs, Scene

TWO_PI = 2.0 * math.pi
CHECK_TOL = 1e-9
SOLVERS = ("osqp", "casadi")
JOINT_CHUNK = 1000
"""Waypoints whose joint-limit arcs are computed together (see limits.joint_arcs_along)."""
OBSTACLE_CHUNK = 250
"""Waypoints whose obstacle arcs are certified together (see Scene.obstacle_arcs_along)."""

Progress = Callable[[str, int, int], None]
"""A progress callback: (stage, done, total), e.g. ("feasibility, Config(...)", 500, 2000)."""


class Status(Enum):
    """Why a :class:`Resolution` is what it is."""

    SOLVED = "solved"
    UNREACHABLE = "unreachable"
    NO_FEASIBLE_ALPHA = "no feasible alpha"
    CORRIDOR_DISCONNECTED = "corridor disconnected"
    TOO_FAST = "too fast for the velocity limits"
    SOLVER_FAILED = "solver failed"
    CHECK_FAILED = "exact check failed"


CENTERING_WEIGHT = 1e-2


@dataclass(frozen=True)
class ResolveOptions:
    """Settings of :func:`resolve`.

    Attributes:
        joint_margin: rad kept from every joint limit.
        obstacle_margin: m of clearance kept from every obstacle.
        preference: ``"smooth"`` (default), ``"elbow_up"`` (keep the elbow as high as the
            constraints allow, as in the seed's Fig. 8), or a target α in rad.
        joint_weights: (7,) weights of the joints in the smoothness cost.
        velocity_weight: the small velocity term ε.
        preference_weight: λ, the pull towards the preferred α (for elbow_up or a target).
        centering_weight: with ``"smooth"``, the pull towards the middle of the corridor, per
            (rad/s²)² of the acceleration term: it enters the cost times s⁴ (s the mean time
            step), like the accelerations, so it stays a tie-breaker at every sampling rate.
            A smoothness cost hardly changes when the whole α profile shifts, so without it
            the optimum is nearly undetermined; with it, of equally smooth paths the one
            farthest from the corridor's edges wins.
        tolerance: SQP step tolerance, rad.
        max_iterations: SQP iteration cap.
        qp_eps: OSQP's absolute and relative tolerance.
        nlp: IPOPT's settings for ``solver="casadi"`` (:class:`resolver.nlp.NLPOptions`).
    """

    joint_margin: float = 0.0
    obstacle_margin: float = 0.02
    preference: str | float = "smooth"
    joint_weights: tuple[float, ...] = (1.0,) * 7
    velocity_weight: float = 1e-4
    preference_weight: float = 1e-2
    centering_weight: float = CENTERING_WEIGHT
    tolerance: float = 1e-7
    max_iterations: int = 30
    qp_eps: float = 1e-7
    nlp: NLPOptions = field(default_factory=NLPOptions)

    def __post_init__(self) -> None:
        for name in (
            "joint_margin",
            "obstacle_margin",
            "velocity_weight",
            "preference_weight",
            "centering_weight",
        ):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
                raise InvalidInput(
                    f"ResolveOptions.{name}: expected a finite value ≥ 0, got {value!r}"
                )
        pref = self.preference
        if isinstance(pref, str):
            if pref not in ("smooth", "elbow_up"):
                raise InvalidInput(
                    f"ResolveOptions.preference: expected 'smooth', 'elbow_up' or a target α in "
                    f"rad, got {pref!r}"
                )
        elif not isinstance(pref, (int, float)) or not math.isfinite(pref):
            raise InvalidInput(
                f"ResolveOptions.preference: expected a finite α in rad, got {pref!r}"
            )
        w = np.asarray(self.joint_weights, dtype=float)
        if w.shape != (7,) or (w < 0).any() or not np.isfinite(w).all():
            raise InvalidInput(
                f"ResolveOptions.joint_weights: expected 7 values ≥ 0, got {self.joint_weights!r}"
            )
        if not isinstance(self.max_iterations, int) or self.max_iterations < 1:
            raise InvalidInput(
                "ResolveOptions.max_iterations: expected an integer ≥ 1, got "
                f"{self.max_iterations!r}"
            )
        for name in ("tolerance", "qp_eps"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not value > 0:
                raise InvalidInput(
                    f"ResolveOptions.{name}: expected a positive number, got {value!r}"
                )
        if not isinstance(self.nlp, NLPOptions):
            raise InvalidInput(
                f"ResolveOptions.nlp: expected an NLPOptions, got {type(self.nlp).__name__}"
            )

    def cost_weights(self, times: np.ndarray) -> CostWeights:
        """The weights of the smoothing objective for waypoint times (N,) in s.

        The acceleration and velocity terms are scaled by powers of the mean time step s (see
        :class:`resolver.qp.PathCost`). A target preference keeps its weight λ as given, so
        that it dominates; the centering pull of ``"smooth"`` is scaled by s⁴ like the
        accelerations, so that it only breaks ties however finely the path is sampled.
        """
        if self.preference == "smooth":
            scale = float(np.mean(np.diff(times)))
            preference = self.centering_weight * scale**4
        else:
            preference = self.preference_weight
        return CostWeights(
            joints=np.asarray(self.joint_weights, dtype=float),
            velocity=self.velocity_weight,
            preference=preference,
        )


class _Causes(Mapping):
    """The forbidden arcs of one waypoint by cause, the joints' complements taken on first
    use: most maps are built for the corridor and never read cause by cause."""

    def __init__(self, per_joint: tuple[ArcSet, ...], obstacles: dict[str, ArcSet]) -> None:
        self._per_joint = per_joint
        self._obstacles = obstacles
        self._all: dict[str, ArcSet] | None = None

    def _items(self) -> dict[str, ArcSet]:
        if self._all is None:
            joints = {f"joint {j + 1}": ~s for j, s in enumerate(self._per_joint) if not s.is_full}
            self._all = {**joints, **self._obstacles}
        return self._all

    def __getitem__(self, key: str) -> ArcSet:
        return self._items()[key]

    def __iter__(self):
        return iter(self._items())

    def __len__(self) -> int:
        return len(self._items())

    def __repr__(self) -> str:
        return repr(self._items())


@dataclass(frozen=True)
class Waypoint:
    """The feasibility of one waypoint.

    Attributes:
        arcs: feasible α (transported reference), rad.
        joint_arcs: α allowed by the joint limits alone.
        forbidden_by: the cause of each forbidden arc: ``"joint i"`` or an obstacle's name.
        reason: '' or why nothing is feasible here.
    """

    arcs: ArcSet
    joint_arcs: ArcSet
    forbidden_by: Mapping[str, ArcSet]
    reason: str


@dataclass(frozen=True)
class FeasibilityMap:
    """Per waypoint, the feasible α and the causes of the forbidden ones, for one configuration.

    α is measured from the transported reference ``e1`` (N, 3).
    """

    config: Config
    waypoints: tuple[Waypoint, ...]
    e1: np.ndarray

    def __len__(self) -> int:
        return len(self.waypoints)


@dataclass(frozen=True)
class Violations:
    """The largest remaining violation of each constraint after the exact check (0 = none)."""

    fk: float = 0.0
    position: float = 0.0
    velocity: float = 0.0
    acceleration: float = 0.0
    clearance: float = 0.0
    config_changes: int = 0

    def worst(self) -> float:
        return max(self.fk, self.position, self.velocity, self.acceleration, self.clearance)


@dataclass(frozen=True)
class Resolution:
    """The result of :func:`resolve`.

    Attributes:
        ok: True when every waypoint passed the exact check.
        status: a :class:`Status`.
        q, qd, qdd: (N, 7) joint values, velocities and accelerations (rad, rad/s, rad/s²);
            NaN when nothing was solved.
        t: (N,) times, s.
        alpha: (N,) redundancy angles from the transported reference, rad.
        elbow: (N, 3) elbow positions, m.
        config: the configuration used.
        clearance: (N,) minimum obstacle clearance, m (inf without a scene).
        joint_margin: (N,) smallest distance of any joint to its limits, rad.
        feasibility: the feasibility map of the configuration (None if never built).
        report: a readable multi-line summary.
        violations: the exact check's largest remaining violations.
        iterations: SQP iterations.
        timings: seconds spent per stage.
        cost: the smoothing objective of the result.
        stretch: for TOO_FAST, (first, last, factor) ranges of waypoints and how much more
            time each needs.
        solver_status: the backends' own outcome: the SQP's (``"converged"``,
            ``"max_iterations"``, ``"infeasible"``, ...) and, with ``solver="casadi"``,
            ``"; IPOPT <status> (<IPOPT's return status>)"`` with a status of
            :data:`resolver.nlp.STATUSES` (when IPOPT did not converge, ``q`` is the SQP's
            and ``status`` says whether that passed the exact check); '' when no smoothing ran.
    """

    ok: bool
    status: Status
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    t: np.ndarray
    alpha: np.ndarray
    elbow: np.ndarray
    config: Config | None
    clearance: np.ndarray
    joint_margin: np.ndarray
    feasibility: FeasibilityMap | None
    report: str
    violations: Violations = field(default_factory=Violations)
    iterations: int = 0
    timings: dict[str, float] = field(default_factory=dict)
    cost: float = math.nan
    stretch: tuple[tuple[int, int, float], ...] = ()
    solver_status: str = ""

    def raise_for_status(self) -> Resolution:
        """Return self when ok, else raise :class:`Unreachable` or :class:`Infeasible`."""
        if self.ok:
            return self
        if self.status is Status.UNREACHABLE:
            raise Unreachable(self.report)
        raise Infeasible(self.report)


# ---------------------------------------------------------------- input checks


def _check_inputs(arm: Arm, poses, times) -> tuple[np.ndarray, np.ndarray]:
    P = as_pose_array(poses, "poses")
    try:
        t = np.asarray(times, dtype=float)
    except (TypeError, ValueError):
        raise InvalidInput(f"times: expected {len(P)} times in s, got {times!r}") from None
    if t.shape != (len(P),):
        raise InvalidInput(f"times: expected shape ({len(P)},) to match the poses, got {t.shape}")
    if not np.isfinite(t).all():
        raise InvalidInput("times: expected finite times in s")
    steps = np.diff(t)
    if (steps <= 0).any():
        k = int(np.flatnonzero(steps <= 0)[0])
        raise InvalidInput(
            f"times: expected strictly increasing times, but times[{k + 1}] = {t[k + 1]:.6g} s "
            f"≤ times[{k}] = {t[k]:.6g} s"
        )
    if len(P) < 3:
        raise InvalidInput(f"poses: expected at least 3 waypoints, got {len(P)}")
    return P, t


# ---------------------------------------------------------------- feasibility map


def _shift(arcs: ArcSet, offset: float) -> ArcSet:
    """The set turned by −offset (re-measured from a reference turned by +offset)."""
    if arcs.is_full or arcs.is_empty:
        return arcs
    return ArcSet([(lo - offset, hi - offset) for lo, hi in arcs.arcs])


def build_feasibility(
    arm: Arm,
    poses: np.ndarray,
    config: Config,
    e1: np.ndarray,
    scene: Scene | None,
    options: ResolveOptions,
    offsets: np.ndarray,
    progress: Progress | None = None,
) -> FeasibilityMap:
    """Joint-limit arcs ∩ certified obstacle arcs at every waypoint, in transported α.

    Progress counts waypoints twice when there are obstacles: once for the joint arcs, found
    in chunks of ``JOINT_CHUNK`` waypoints, and once for the obstacle arcs, certified in chunks
    of ``OBSTACLE_CHUNK``; it is reported as each chunk starts, and at the end.
    """
    N = len(poses)
    stage = f"feasibility, {config}"
    obstacles = scene is not None and len(scene) > 0
    total = 2 * N if obstacles else N
    joints = []
    for start in range(0, N, JOINT_CHUNK):
        if progress is not None:
            progress(stage, start, total)
        end = start + JOINT_CHUNK
        joints += joint_arcs_along(
            arm, poses[start:end], config, options.joint_margin, e1[start:end]
        )
    obstacle_arcs: dict[int, ObstacleArcs] = {}
    if obstacles:
        todo = [k for k, breakdown in enumerate(joints) if not breakdown.arcs.is_empty]
        for start in range(0, len(todo), OBSTACLE_CHUNK):
            if progress is not None:
                progress(stage, N + start * N // max(len(todo), 1), total)
            chunk = todo[start : start + OBSTACLE_CHUNK]
            found = scene.obstacle_arcs_along(arm, poses[chunk], options.obstacle_margin)
            obstacle_arcs.update(zip(chunk, found, strict=True))
    waypoints = []
    for k, breakdown in enumerate(joints):
        causes: dict[str, ArcSet] = {}  # the obstacles'; _Causes adds the joints' on demand
        reason = breakdown.reason
        arcs = breakdown.arcs
        obstacle = obstacle_arcs.get(k)
        if obstacle is not None:
            for name, forbidden in obstacle.forbidden_by.items():
                causes[name] = _shift(forbidden, offsets[k])
            arcs = arcs & _shift(obstacle.free, offsets[k])
            if arcs.is_empty:
                names = ", ".join(repr(n) for n in obstacle.forbidden_by)
                reason = obstacle.fixed_collision or (
                    f"obstacles {names} forbid the arcs the joint limits leave"
                )
        waypoints.append(
            Waypoint(arcs, breakdown.arcs, _Causes(breakdown.per_joint, causes), reason)
        )
    if progress is not None:
        progress(stage, total, total)
    return FeasibilityMap(config, tuple(waypoints), e1)


# ---------------------------------------------------------------- corridor


@dataclass(frozen=True)
class Corridor:
    """The chosen channel: per waypoint the unwrapped interval [lo_k, hi_k] of α (rad)."""

    lo: np.ndarray
    hi: np.ndarray
    bottleneck: float


class CorridorBreak(Exception):
    """Internal: where no channel continues (waypoint index and a description)."""

    def __init__(self, index: int, message: str) -> None:
        super().__init__(message)
        self.index = index


def _arc_list(arcs: ArcSet) -> list[tuple[float, float]]:
    """True arcs as (centre, half-width); the full circle is (0, π)."""
    if arcs.is_full:
        return [(0.0, math.pi)]
    out = []
    for lo, hi in arcs.arcs:
        width = (hi - lo) % TWO_PI
        out.append((_wrap(lo + 0.5 * width), 0.5 * width))
    return out


def _wrap(a: float) -> float:
    return (a + math.pi) % TWO_PI - math.pi


def find_corridor(
    feasibility: FeasibilityMap, steps: np.ndarray, alpha_start: float | None
) -> Corridor:
    """The channel with the widest bottleneck, by dynamic programming over arcs.

    Args:
        steps: (N-1,) the largest α change the joint speed limits could allow between waypoints.
        alpha_start: if given, the channel must start in the arc containing it.

    Raises:
        CorridorBreak: no channel reaches the last waypoint.
    """
    nodes = [_arc_list(w.arcs) for w in feasibility.waypoints]
    if not nodes[0]:
        raise CorridorBreak(0, "no feasible α at waypoint 0")
    # Scores are (hops, bottleneck): fewest transitions between arcs that do not overlap
    # (each forces α across forbidden values within one step), then the widest bottleneck.
    unreachable = (math.inf, -1.0)
    score = [(0, min(2 * h, TWO_PI)) for _, h in nodes[0]]
    if alpha_start is not None:
        score = [
            s if abs(_wrap(alpha_start - c)) <= h + 1e-9 else unreachable
            for s, (c, h) in zip(score, nodes[0], strict=True)
        ]
        if all(s == unreachable for s in score):
            raise CorridorBreak(
                0, f"the start α = {math.degrees(alpha_start):.2f}° is not feasible"
            )
    back: list[list[int]] = [[-1] * len(nodes[0])]
    for k in range(1, len(nodes)):
        new_score, new_back = [], []
        for c, h in nodes[k]:
            best, arg = unreachable, -1
            for j, (cp, hp) in enumerate(nodes[k - 1]):
                hops, width = score[j]
                if hops == math.inf:
                    continue
                gap = abs(_wrap(c - cp)) - h - hp
                if gap > steps[k - 1]:
                    continue
                value = (hops + (gap > 0.0), min(width, min(2 * h, TWO_PI)))
                if value[0] < best[0] or (value[0] == best[0] and value[1] > best[1]):
                    best, arg = value, j
            new_score.append(best)
            new_back.append(arg)
        if not nodes[k] or all(s == unreachable for s in new_score):
            raise CorridorBreak(k, f"no feasible arc at waypoint {k} connects to waypoint {k - 1}")
        score, back = new_score, [*back, new_back]
    # Backtrack from the best final arc, then unwrap the intervals along the channel.
    j = min(range(len(score)), key=lambda i: (score[i][0], -score[i][1]))
    bottleneck = score[j][1]
    chosen = [0] * len(nodes)
    for k in range(len(nodes) - 1, -1, -1):
        chosen[k] = j
        j = back[k][j]
    lo = np.empty(len(nodes))
    hi = np.empty(len(nodes))
    previous = alpha_start if alpha_start is not None else nodes[0][chosen[0]][0]
    for k, j in enumerate(chosen):
        c, h = nodes[k][j]
        # A full circle follows the previous α; an arc is unwrapped next to it.
        c = previous if h >= math.pi else previous + _wrap(c - previous)
        lo[k], hi[k] = c - h, c + h
        previous = c
    return Corridor(lo, hi, float(bottleneck))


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
    options = options or ResolveOptions()
    if not isinstance(options, ResolveOptions):
        raise InvalidInput(f"options: expected a ResolveOptions, got {type(options).__name__}")
    if solver not in SOLVERS:
        raise InvalidInput(f"solver: expected one of {SOLVERS}, got {solver!r}")
    from .scene import Scene

    if scene is not None and not isinstance(scene, Scene):
        raise InvalidInput(f"scene: expected a Scene or None, got {type(scene).__name__}")
    if progress is not None and not callable(progress):
        raise InvalidInput(
            f"progress: expected a callable (stage, done, total) or None, got "
            f"{type(progress).__name__}"
        )
    P, t = _check_inputs(arm, poses, times)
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
        return _failure(arm, P, t, Status.UNREACHABLE, f"waypoint unreachable: {exc}", timings, cfg)
    e1_start = arm.circle(P[0]).e1
    e1 = transport_reference(axes, e1_start)
    offsets = _offsets(arm, P, e1)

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
    from .arm import _q_floats

    try:
        q0 = np.array(_q_floats(q_start))
    except InvalidInput as exc:
        raise InvalidInput(f"q_start: {exc}") from None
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


def _path_geometry(arm: Arm, P: np.ndarray):
    """Per waypoint: the axis n (N, 3), the fixed-reference basis e1, e2 (N, 3) and R (N,)."""
    from .circle import flange_arrays
    from .kinematics import ARRAY_OPS, circle_geometry, reference_basis

    geometry = circle_geometry(ARRAY_OPS, arm._lengths, flange_arrays(arm, P))
    e1, e2 = reference_basis(ARRAY_OPS, geometry[0], arm._reference, arm._fallback)
    return np.stack(geometry[0], -1), np.stack(e1, -1), np.stack(e2, -1), geometry[3]


def _offsets(arm: Arm, P: np.ndarray, e1: np.ndarray) -> np.ndarray:
    """Per waypoint, the angle of the transported e1 in the fixed reference basis, rad."""
    _, f1, f2, _ = _path_geometry(arm, P)
    return np.arctan2((e1 * f2).sum(1), (e1 * f1).sum(1))


def _max_alpha_steps(arm: Arm, P: np.ndarray, t: np.ndarray) -> np.ndarray:
    """An upper bound on how far α can move between waypoints within the joint speed limits.

    The elbow moves R per radian of α and E = S + d_se u(q1, q2), so |du/dt| = R α̇ / d_se is
    at most |q̇1| + |q̇2|: α̇ ≤ (v1 + v2) d_se / R.
    """
    radii = _path_geometry(arm, P)[3]
    R = np.maximum(np.minimum(radii[:-1], radii[1:]), 1e-9)
    return np.minimum(np.diff(t) * (arm.velocity[0] + arm.velocity[1]) * arm.d_se / R, math.pi)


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
        return _failure(arm, P, t, Status.NO_FEASIBLE_ALPHA, report, timings, cfg, feasibility)
    stage = time.perf_counter()
    alpha_start = None if alpha_start_fixed is None else _wrap(alpha_start_fixed - offsets[0])
    steps = _max_alpha_steps(arm, P, t)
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
        return _failure(arm, P, t, Status.CORRIDOR_DISCONNECTED, report, timings, cfg, feasibility)
    timings["corridor"] = timings.get("corridor", 0.0) + time.perf_counter() - stage

    stage = time.perf_counter()
    if progress is not None:
        progress(f"smoothing, {cfg}", 0, 1)
    functions = path_functions(arm, P, cfg, e1)
    targets = _targets(arm, P, e1, corridor, options)
    cost = PathCost(t, options.cost_weights(t), targets)
    alpha0 = _initial_alpha(corridor, targets, alpha_start)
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
        from .nlp import WitnessSource, clearance_slots, corridor_neighbours, refine
        from .scene import Capsule, Scene, Sphere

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
        nlp = refine(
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
    resolution = _verify(
        arm, P, t, e1, cfg, alpha, scene, options, feasibility, cost, result.iterations, timings
    )
    timings["check"] = timings.get("check", 0.0) + time.perf_counter() - stage
    resolution = _replace(resolution, solver_status=status_detail)
    too_fast = resolution.violations.velocity > CHECK_TOL
    if not resolution.ok and (result.status == "infeasible" or too_fast):
        return _too_fast(arm, P, t, resolution, functions, corridor, timings)
    if not resolution.ok and status_detail not in ("converged",):
        return _replace(resolution, report=resolution.report + f"\nsolver: {status_detail}")
    if result.status == "max_iterations":
        # Feasible by the exact check, but not shown optimal: say so rather than stay silent.
        nlp_note = (
            f"\n  SQP: stopped at its cap of {options.max_iterations} iteration(s) before its "
            "step tolerance, so the cost may be above the optimum (ResolveOptions."
            "max_iterations, or solver='casadi')" + nlp_note
        )
    return _replace(resolution, report=resolution.report + nlp_note) if nlp_note else resolution


def _targets(arm, P, e1, corridor, options):
    pref = options.preference
    if pref == "smooth":
        return 0.5 * (corridor.lo + corridor.hi)
    if pref == "elbow_up":
        # α of the highest elbow: the reference vector's direction in the transported basis.
        n = _path_geometry(arm, P)[0]
        e2 = np.cross(n, e1)
        raw = np.arctan2(e2 @ arm.reference, e1 @ arm.reference)
    else:
        raw = np.full(len(P), float(pref))
    # Unwrap next to the corridor and clip into it.
    centre = 0.5 * (corridor.lo + corridor.hi)
    raw = centre + (raw - centre + math.pi) % TWO_PI - math.pi
    return np.clip(raw, corridor.lo, corridor.hi)


def _initial_alpha(corridor: Corridor, targets, alpha_start) -> np.ndarray:
    """A feasible start: the previous α clamped into each interval."""
    N = corridor.lo.size
    alpha = np.empty(N)
    previous = (
        alpha_start
        if alpha_start is not None
        else (targets[0] if targets is not None else 0.5 * (corridor.lo[0] + corridor.hi[0]))
    )
    for k in range(N):
        wish = targets[k] if targets is not None and k > 0 else previous
        alpha[k] = min(max(wish, corridor.lo[k]), corridor.hi[k])
        previous = alpha[k]
    return alpha


def _finite_differences(q: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Velocities and accelerations by (non-uniform) central differences; one-sided at the ends."""
    qd = np.gradient(q, t, axis=0, edge_order=2)
    qdd = np.gradient(qd, t, axis=0, edge_order=2)
    return qd, qdd


def _wind_into_limits(arm: Arm, q: np.ndarray) -> np.ndarray:
    """Unwrapped joints shifted by whole turns so that they sit inside the limits."""
    q = unwrap_q(q)
    mid = 0.5 * (arm.lower + arm.upper)
    turns = np.round((mid - q.mean(axis=0)) / TWO_PI)
    return q + TWO_PI * turns


def _verify(arm, P, t, e1, cfg, alpha, scene, options, feasibility, cost, iterations, timings):
    # The α → q → exact check path is shared with the baselines (resolver.verify).
    from .verify import check_alpha

    return check_alpha(
        arm, P, t, alpha, e1, cfg, scene, options, feasibility, cost, iterations, timings
    )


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
    return _replace(
        resolution, ok=False, status=Status.TOO_FAST, report=report, stretch=tuple(ranges)
    )


def _replace(resolution: Resolution, **changes) -> Resolution:
    from dataclasses import replace

    return replace(resolution, **changes)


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


def _failure(arm, P, t, status, report, timings, cfg=None, feasibility=None) -> Resolution:
    N = len(P)
    nan = np.full((N, 7), np.nan)
    header = f"resolve: {status.value}" + (f" ({cfg})" if cfg is not None else "")
    return Resolution(
        ok=False,
        status=status,
        q=nan,
        qd=nan.copy(),
        qdd=nan.copy(),
        t=t,
        alpha=np.full(N, np.nan),
        elbow=np.full((N, 3), np.nan),
        config=cfg,
        clearance=np.full(N, np.nan),
        joint_margin=np.full(N, np.nan),
        feasibility=feasibility,
        report=f"{header}\n{report}",
        timings=timings,
    )


def _degrees_within_tolerance(angle: float) -> float:
    """An angle in degrees for a report, where a joint sitting on its limit to within the
    check's tolerance reads 0 rather than −0.000."""
    return 0.0 if -CHECK_TOL <= angle <= 0.0 else math.degrees(angle)


def _report(arm, cfg, t, alpha, q, margin, clearance, violations, status, cost, iterations) -> str:
    qd = np.abs(np.diff(q, axis=0)) / np.diff(t)[:, None]
    peak = (qd / arm.velocity).max(axis=0)
    tightest = int(np.argmin(np.minimum(q - arm.lower, arm.upper - q).min(axis=0))) + 1
    v = violations
    lines = [
        f"resolve: {status.value} — {arm.name}, {cfg}, {len(t)} waypoints over "
        f"{t[-1] - t[0]:.3f} s",
        f"  α from {math.degrees(alpha.min()):.2f}° to {math.degrees(alpha.max()):.2f}°, "
        f"smoothness cost {cost:.6g}" + (f", {iterations} SQP iterations" if iterations else ""),
        # Baselines and imported trajectories come without SQP iterations.
        f"  joint margin ≥ {_degrees_within_tolerance(margin.min()):.3f}° (joint {tightest})",
        "  peak |q̇| / limit per joint: " + " ".join(f"{p:.2f}" for p in peak),
    ]
    if np.isfinite(clearance).any():
        lines.append(f"  clearance ≥ {clearance.min():.4f} m")
    lines.append(
        f"  exact check: FK {v.fk:.1e}, position {v.position:.1e} rad, velocity "
        f"{v.velocity:.1e} rad/s, acceleration {v.acceleration:.1e} rad/s², clearance "
        f"{v.clearance:.1e} m, configuration changes {v.config_changes}"
    )
    return "\n".join(lines)
