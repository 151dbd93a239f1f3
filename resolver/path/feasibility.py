"""The feasibility map: per waypoint, the α that joint limits and obstacles leave, with causes."""

from __future__ import annotations

import threading
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import InvalidInput
from ..model.arcs import ArcSet
from ..model.arm import Arm
from ..model.config import Config
from ..model.joint_arcs import JointArcs, joint_arcs_along
from ..model.joint_functions import PathFunctions
from ..model.pose import as_pose_array
from ..scene.results import ObstacleArcs
from ..scene.scene import Scene
from ..validate import brief
from .options import Progress, ResolveOptions

JOINT_CHUNK = 1000
"""Waypoints whose joint-limit arcs are computed together (see limits.joint_arcs_along)."""
OBSTACLE_CHUNK = 250
"""Waypoints whose obstacle arcs are certified together (see Scene.obstacle_arcs_along)."""


class ForbiddenCauses(Mapping):
    """The forbidden arcs of one waypoint by cause, the joints' complements and the obstacles'
    arcs re-measured on first use: most maps are built for the corridor and never read cause
    by cause.

    ``obstacles`` holds each obstacle's forbidden arcs in the arm's fixed reference, and
    ``offset`` (rad) the angle of the waypoint's transported reference in it.
    """

    def __init__(
        self, joints: JointArcs, obstacles: Mapping[str, ArcSet], offset: float = 0.0
    ) -> None:
        self._joints = joints
        self._obstacles = obstacles
        self._offset = offset
        self._all: dict[str, ArcSet] | None = None

    def _items(self) -> dict[str, ArcSet]:
        if self._all is None:
            per_joint = self._joints.per_joint
            joints = {f"joint {j + 1}": ~s for j, s in enumerate(per_joint) if not s.is_full}
            turned = {name: s.turned(-self._offset) for name, s in self._obstacles.items()}
            self._all = {**joints, **turned}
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


class DeferredWaypoints(Sequence):
    """The waypoints of a map built on first use: a resolve that certified obstacle arcs only
    near its trajectory (see :mod:`resolver.path.lazy_obstacles`) hands its caller the whole
    map, finished only if the caller reads it."""

    def __init__(self, build: Callable[[], tuple[Waypoint, ...]]) -> None:
        self._build: Callable[[], tuple[Waypoint, ...]] | None = build
        self._built: tuple[Waypoint, ...] = ()
        self._lock = threading.Lock()

    def _waypoints(self) -> tuple[Waypoint, ...]:
        with self._lock:  # two threads reading one result certify it once
            if self._build is not None:
                self._built = self._build()
                self._build = None
        return self._built

    def __getitem__(self, index):
        return self._waypoints()[index]

    def __len__(self) -> int:
        return len(self._waypoints())

    def __iter__(self) -> Iterator[Waypoint]:
        return iter(self._waypoints())

    def __reduce__(self):
        # Pickled (a batch worker's result, a copy) as the finished tuple: the builder holds
        # the path's scene, which does not travel.
        return (tuple, (self._waypoints(),))

    def __repr__(self) -> str:
        state = "not built yet" if self._build is not None else f"{len(self._built)} waypoints"
        return f"DeferredWaypoints({state})"


@dataclass(frozen=True)
class FeasibilityMap:
    """Per waypoint, the feasible α and the causes of the forbidden ones, for one configuration.

    α is measured from the transported reference ``e1`` (N, 3). ``waypoints`` is a tuple, or
    for a resolve result a :class:`DeferredWaypoints` that finishes certifying on first read.
    """

    config: Config
    waypoints: Sequence[Waypoint]
    e1: np.ndarray

    def __len__(self) -> int:
        return len(self.waypoints)


@dataclass(frozen=True)
class PartialMap:
    """Where a lazy round's map holds obstacle arcs (see :mod:`resolver.path.lazy_obstacles`).

    Attributes:
        certified: (N,) waypoints whose obstacle arcs are certified on the whole circle.
        windows: (N, 2) per waypoint an arc (lo, hi) of α (rad, transported reference) to
            certify the obstacle arcs in, NaN where there is none; the map holds no α outside
            a window (unless its certificate came whole, see ``ObstacleArcs.certified``).
            Elsewhere it holds the joint-limit arcs only.
        found: the windows' certificates that did not come whole, by waypoint (arm's fixed
            reference); shared by the rounds, as a window never changes.
    """

    certified: np.ndarray
    windows: np.ndarray
    found: dict[int, ObstacleArcs]

    @classmethod
    def none(cls, N: int) -> PartialMap:
        """No obstacle arcs anywhere."""
        return cls(np.zeros(N, dtype=bool), np.full((N, 2), np.nan), {})

    @property
    def windowed(self) -> np.ndarray:
        """(N,) the waypoints with a window."""
        return np.isfinite(self.windows[:, 0])


# ---------------------------------------------------------------- input checks


MIN_TIME_STEP = 1e-9
"""s: the shortest time between waypoints; below it the finite differences lose all precision
(1e-200 s made OSQP fail on non-finite data)."""
MAX_TIME_SPAN = 1e9
"""s: the longest path (about 32 years); past it squared time steps overflow."""


def check_path_inputs(arm: Arm, poses, times) -> tuple[np.ndarray, np.ndarray]:
    if not isinstance(arm, Arm):
        raise InvalidInput(f"arm: expected an rs.Arm (e.g. rs.Arm.iiwa14()), got {brief(arm)}")
    P = as_pose_array(poses, "poses")
    try:
        raw = np.asarray(times)
        if raw.dtype.kind not in "fiu":
            raise TypeError  # bool or complex times are a mistake, not seconds
        t = raw.astype(float)
    except (TypeError, ValueError, OverflowError):
        raise InvalidInput(f"times: expected {len(P)} times in s, got {brief(times)}") from None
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
    if steps.min() < MIN_TIME_STEP or t[-1] - t[0] > MAX_TIME_SPAN:
        k = int(np.argmin(steps))
        raise InvalidInput(
            f"times: expected steps ≥ {MIN_TIME_STEP:g} s over a span ≤ {MAX_TIME_SPAN:g} s, got "
            f"a step of {steps[k]:.3g} s after times[{k}] and a span of {t[-1] - t[0]:.3g} s"
        )
    return P, t


# ---------------------------------------------------------------- feasibility map


def build_feasibility(
    arm: Arm,
    poses: np.ndarray,
    config: Config,
    e1: np.ndarray,
    scene: Scene | None,
    options: ResolveOptions,
    offsets: np.ndarray,
    progress: Progress | None = None,
    obstacle_cache: dict[int, ObstacleArcs] | None = None,
    reword: Callable[[np.ndarray, Config, float], str] | None = None,
    partial: PartialMap | None = None,
    joint_cache: dict[int, list[JointArcs]] | None = None,
    functions: PathFunctions | None = None,
) -> FeasibilityMap:
    """Joint-limit arcs ∩ certified obstacle arcs at every waypoint, in transported α.

    ``obstacle_cache`` holds the certified obstacle arcs per waypoint across calls: they do not
    depend on the configuration, so the other configurations of a path reuse them.

    ``partial``, when given, says where the obstacle arcs are needed: on the whole circle
    at its certified waypoints, inside the window of its windowed ones (which then hold only
    the α of their window); elsewhere the map holds the joint-limit arcs and whatever the cache
    already has. For the lazy rounds of :mod:`resolver.path.lazy_obstacles`.
    ``joint_cache`` keeps each configuration's joint-limit arcs (keyed by its index) for the
    later rounds and the deferred map of the same path. ``functions``: the path's q(α) in
    this configuration from ``e1``, when the caller has them already.

    ``reword(pose, config, margin)``, when given, words the reason of a waypoint whose joint
    limits leave no α (for an arm solved in its model frame: in the caller's joint values, see
    :meth:`resolver.path.mount.Mount.joint_reason`).

    Progress counts waypoints twice when there are obstacles: once for the joint arcs, found
    in chunks of ``JOINT_CHUNK`` waypoints, and once for the obstacle arcs, certified in chunks
    of ``OBSTACLE_CHUNK``; it is reported as each chunk starts, and at the end.
    """
    N = len(poses)
    stage = f"feasibility, {config}"
    obstacles = scene is not None and len(scene) > 0
    total = 2 * N if obstacles else N
    joints = None if joint_cache is None else joint_cache.get(config.index)
    if joints is None:
        joints = []
        for start in range(0, N, JOINT_CHUNK):
            if progress is not None:
                progress(stage, start, total)
            end = start + JOINT_CHUNK
            joints += joint_arcs_along(
                arm, poses[start:end], config, options.joint_margin, e1[start:end],
                None if functions is None else functions.rows(start, end),
            )  # fmt: skip
        if joint_cache is not None:
            joint_cache[config.index] = joints
    obstacle_arcs: dict[int, ObstacleArcs] = {} if obstacle_cache is None else obstacle_cache
    if obstacles:
        todo = [
            k
            for k, breakdown in enumerate(joints)
            if not breakdown.arcs.is_empty
            and k not in obstacle_arcs
            and (partial is None or partial.certified[k])
        ]
        for start in range(0, len(todo), OBSTACLE_CHUNK):
            if progress is not None:
                progress(stage, N + start * N // max(len(todo), 1), total)
            chunk = todo[start : start + OBSTACLE_CHUNK]
            found = scene.obstacle_arcs_along(arm, poses[chunk], options.obstacle_margin)
            obstacle_arcs.update(zip(chunk, found, strict=True))
        if partial is not None:
            _certify_windows(arm, poses, scene, options, offsets, joints, obstacle_arcs, partial)
    waypoints = []
    for k, breakdown in enumerate(joints):
        causes: Mapping[str, ArcSet] = {}  # the obstacles', in the fixed reference
        reason = breakdown.reason
        if reason and reword is not None:
            reason = reword(poses[k], config, options.joint_margin)
        arcs = breakdown.arcs
        obstacle = obstacle_arcs.get(k)
        if obstacle is not None:
            causes = obstacle.forbidden_by
            # Re-measured from the reference turned by +offset.
            arcs = arcs & obstacle.free.turned(-offsets[k])
            if arcs.is_empty:
                names = ", ".join(repr(n) for n in causes)
                reason = obstacle.fixed_collision or (
                    f"obstacles {names} forbid the arcs the joint limits leave"
                )
        elif partial is not None and k in partial.found:
            window = partial.found[k]
            causes = window.forbidden_by
            arcs = arcs & window.free.turned(-offsets[k])
            if arcs.is_empty:
                names = ", ".join(repr(n) for n in causes) or "none"
                reason = (
                    f"no α of the window {window.certified.turned(-offsets[k])} is both within "
                    f"the joint limits and clear (obstacles forbidding some: {names})"
                )
        forbidden_by = ForbiddenCauses(breakdown, causes, float(offsets[k]))
        waypoints.append(Waypoint(arcs, breakdown.arcs, forbidden_by, reason))
    if progress is not None:
        progress(stage, total, total)
    return FeasibilityMap(config, tuple(waypoints), e1)


def _certify_windows(
    arm: Arm,
    poses: np.ndarray,
    scene: Scene,
    options: ResolveOptions,
    offsets: np.ndarray,
    joints: list[JointArcs],
    certified: dict[int, ObstacleArcs],
    partial: PartialMap,
) -> None:
    """Certify the partial map's windows not yet certified (nor whole circles): into its
    ``found``, or into ``certified`` (the whole circles, shared) where a certificate came
    whole. Windows are turned from the transported reference into the arm's fixed one."""
    todo = [
        k
        for k in np.flatnonzero(partial.windowed).tolist()
        if not joints[k].arcs.is_empty and k not in certified and k not in partial.found
    ]
    for start in range(0, len(todo), OBSTACLE_CHUNK):
        chunk = todo[start : start + OBSTACLE_CHUNK]
        windows = partial.windows[chunk] + offsets[chunk, None]
        found = scene.obstacle_arcs_within(arm, poses[chunk], options.obstacle_margin, windows)
        for k, arcs in zip(chunk, found, strict=True):
            (certified if arcs.certified.is_full else partial.found)[k] = arcs
