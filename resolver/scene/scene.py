"""The Scene: named obstacles in the arm's base frame and the clearance queries on them."""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from ..errors import InvalidInput
from ..model.arcs import ArcSet
from ..model.collision import SELF_PAIRS
from ..model.pose import as_pose_array
from ..validate import brief
from . import distance as dist
from .fcl_backend import fcl_object
from .obstacles import Obstacle
from .path_arcs import PathArcs
from .path_clearance import path_minimum
from .pose_context import PoseContext, clearance_margin, finite_angle
from .results import Clearance, ObstacleArcs
from .stacked import stacked_distances
from .table import ObstacleTable

if TYPE_CHECKING:
    from ..model.arm import Arm


ALONG_CACHE = 64
"""Answers of :meth:`Scene.obstacle_arcs_along` kept (one per chunk of a path's waypoints)."""


class Scene:
    """A set of named obstacles in the arm's base frame.

    Args:
        obstacles: :class:`Sphere`, :class:`Box`, :class:`Capsule`, :class:`Cylinder`,
            :class:`Mesh`, :class:`PointCloud` or :class:`Plane` instances; unnamed ones are named
            ``<kind>_<index>``. Names must be unique.
    """

    def __init__(self, obstacles: Sequence[Obstacle] = ()) -> None:
        if isinstance(obstacles, (Obstacle, str, bytes, dict)) or not hasattr(
            obstacles, "__iter__"
        ):
            raise InvalidInput(
                "obstacles: expected a list of Sphere, Box, Capsule, Cylinder, Mesh or Plane, "
                f"got {type(obstacles).__name__}"
            )
        obstacles = list(obstacles)
        named = []
        for i, o in enumerate(obstacles):
            if not isinstance(o, Obstacle):
                raise InvalidInput(
                    f"obstacles[{i}]: expected a Sphere, Box, Capsule, Cylinder, Mesh, "
                    f"PointCloud or Plane, got {type(o).__name__}"
                )
            if o.name is None:
                object.__setattr__(o, "name", f"{o.kind}_{i}")
            named.append(o)
        counts = Counter(o.name for o in named)
        dupes = sorted(n for n, c in counts.items() if c > 1)
        if dupes:
            raise InvalidInput(f"obstacles: names must be unique, repeated: {dupes}")
        self.obstacles: tuple[Obstacle, ...] = tuple(named)
        self.table = ObstacleTable.of(named)
        self._fcl_objects: dict[int, object] = {}
        # Recent obstacle_arcs_along answers (per chunk of a path): the arcs do not depend on
        # the configuration, and resolve(config="auto") asks the same questions for each of 8.
        self._along: dict[tuple, tuple] = {}

    def __len__(self) -> int:
        return len(self.obstacles)

    def __repr__(self) -> str:
        return f"Scene({', '.join(f'{o.kind} {o.name!r}' for o in self.obstacles)})"

    def moved(self, transform: np.ndarray) -> Scene:
        """The same obstacles, same names, moved by the rigid ``transform`` (4×4): the scene as
        seen from another frame when ``transform`` maps this frame's points into it (for an
        arm's model frame, ``arm.base⁻¹``)."""
        return Scene([o.moved(transform) for o in self.obstacles])

    def obstacle(self, name: str) -> Obstacle:
        for o in self.obstacles:
            if o.name == name:
                return o
        names = [o.name for o in self.obstacles]
        raise InvalidInput(f"obstacle: no obstacle named {brief(name)}, expected one of {names}")

    # ------------------------------------------------------------ public queries

    def clearance(self, arm: Arm, T: np.ndarray, alpha: float, cfg: object = None) -> Clearance:
        """Signed minimum clearance (m) of the arm's capsules at TCP pose T and redundancy angle
        α, with its witness. The capsule geometry is the same for all 8 configurations, so
        ``cfg`` is accepted for symmetry with the IK calls and otherwise ignored."""
        ctx = PoseContext(self, arm, T)
        a = finite_angle(alpha)
        return Clearance(ctx.witness(a))

    def clearances(
        self, arm: Arm, T: np.ndarray, alphas: np.ndarray, cfg: object = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Vectorised clearance over M angles: ``(distance (M,), d distance / dα (M,))``."""
        ctx = PoseContext(self, arm, T)
        a = np.asarray(alphas, dtype=float).ravel()
        if not np.isfinite(a).all():
            raise InvalidInput("alphas: expected finite angles in rad")
        return ctx.profile(a)

    def free_arcs(self, arm: Arm, T: np.ndarray, cfg: object = None, margin: float = 0.0) -> ArcSet:
        """The certified set of α whose clearance is ≥ margin (m); see :meth:`obstacle_arcs`."""
        return self.obstacle_arcs(arm, T, margin).free

    def obstacle_arcs(
        self,
        arm: Arm,
        T: np.ndarray,
        margin: float = 0.0,
        hint: ObstacleArcs | None = None,
    ) -> ObstacleArcs:
        """Certified free arcs, the arcs each obstacle forbids, and the reason when a link that
        does not move with α already collides.

        Args:
            arm: the arm.
            T: (4, 4) TCP pose in the base frame (m).
            margin: clearance (m) an α needs to count as free.
            hint: the result for a nearby pose (the previous waypoint of a path). Its
                free/forbidden transitions seed the sampling, so that they are pinned down in
                fewer rounds; the result is certified exactly as without it.
        """
        margin = clearance_margin(margin)
        if hint is not None and not isinstance(hint, ObstacleArcs):
            raise InvalidInput(
                f"hint: expected the ObstacleArcs of a nearby pose or None, got "
                f"{type(hint).__name__}"
            )
        return PoseContext(self, arm, T).obstacle_arcs(margin, hint)

    def pose_view(self, arm: Arm, T: np.ndarray) -> PoseContext:
        """Everything about TCP pose T that does not depend on α, for several queries at that
        pose: ``pose_view(arm, T).free_within(margin, within)`` gives the certified free α
        (rad) of an :class:`ArcSet` ``within`` at clearance ≥ margin (m), a
        :class:`~resolver.scene.results.FreeWithin`. That is the certificate of
        :meth:`obstacle_arcs` restricted to ``within``, for callers that need no more
        (``ik_nearest`` needs the joint-limit arcs): only that set is sampled, and only the
        transitions of the smallest clearance over all obstacles are located, to the same
        tolerance.

        Raises:
            Unreachable: the pose is out of reach.
        """
        return PoseContext(self, arm, T)

    def obstacle_arcs_along(
        self, arm: Arm, poses: np.ndarray, margin: float = 0.0
    ) -> list[ObstacleArcs]:
        """:meth:`obstacle_arcs` at each of N TCP poses (N, 4, 4), certified the same way but
        computed together: every refinement round evaluates all poses' undecided intervals in
        one vectorised call, so the cost per pose is the arithmetic, not numpy's per-call
        overhead. Poses where a link that does not move with α comes within the margin, and
        scenes with meshes or arms with self-collision pairs, take the single-pose route.

        Raises:
            Unreachable: a pose is out of reach (naming its index).
        """
        margin = clearance_margin(margin)
        poses = as_pose_array(poses, "poses")
        key = (id(arm), arm.collision, poses.shape, poses.tobytes(), margin)
        known = self._along.get(key)
        if known is not None and known[0] is arm:
            return list(known[1])
        found = PathArcs(self, arm, poses, margin).run()
        if len(self._along) >= ALONG_CACHE:
            self._along.clear()
        self._along[key] = (arm, tuple(found))
        return found

    def obstacle_arcs_within(
        self, arm: Arm, poses: np.ndarray, margin: float, windows: np.ndarray
    ) -> list[ObstacleArcs]:
        """:meth:`obstacle_arcs_along`, certified only inside a window of α per TCP pose
        (N, 4, 4): ``windows`` (N, 2) holds one arc (lo, hi) per pose (rad, the arm's fixed
        reference, counter-clockwise, 0 < hi − lo < 2π). Each result's ``certified`` says what
        it covers: the window, or the whole circle where that came at no extra cost (every
        near obstacle with closed-form arcs, or a pose certified on its own because a fixed
        link comes within the margin). Inside it, the arcs are those of the whole circle's
        certificate.

        For solving near a known trajectory, where certifying whole circles would spend most
        of the effort on α that no trajectory nearby reaches.

        Raises:
            InvalidInput: ``windows`` is not (N, 2) finite with 0 < hi − lo < 2π.
            Unreachable: a pose is out of reach (naming its index).
        """
        margin = clearance_margin(margin)
        poses = as_pose_array(poses, "poses")
        w = np.asarray(windows, dtype=float)
        if w.shape != (len(poses), 2) or not np.isfinite(w).all():
            raise InvalidInput(
                f"windows: expected a finite ({len(poses)}, 2) array of arcs (lo, hi) in rad, "
                f"got {brief(windows)}"
            )
        width = w[:, 1] - w[:, 0]
        bad = ~((width > 0.0) & (width < 2.0 * np.pi))
        if bad.any():
            k = int(np.flatnonzero(bad)[0])
            raise InvalidInput(
                f"windows[{k}]: expected 0 < hi − lo < 2π rad, got ({w[k, 0]!r}, {w[k, 1]!r})"
            )
        return PathArcs(self, arm, poses, margin, w).run()

    def clearance_along(self, arm: Arm, q: np.ndarray) -> np.ndarray:
        """Signed minimum clearance (m) of all the arm's capsules at each of N joint vectors
        q (N, 7), computed from forward kinematics (not from α), vectorised over N."""
        Q = np.atleast_2d(np.asarray(q, dtype=float))
        S, E, W = arm.joint_points(Q)
        flange = arm.fk(Q)
        if arm.tool is not None:
            flange = flange @ np.linalg.inv(arm.tool)
        model = arm.collision
        links = {
            "base": (np.broadcast_to(arm.base[:3, 3], S.shape), S, model.base),
            "upper_arm": (S, E, model.upper_arm),
            "forearm": (E, W, model.forearm),
            "hand": (W, flange[:, :3, 3], model.hand),
        }
        for tool in model.tool:
            R, p = flange[:, :3, :3], flange[:, :3, 3]
            links[tool.name] = (p + R @ np.array(tool.p0), p + R @ np.array(tool.p1), tool.radius)
        N = len(Q)
        best = np.full(N, np.inf)
        params = self.table.params
        # All links in one call per obstacle: the calls, not the rows, cost at small N.
        p0 = np.concatenate([a for a, _, _ in links.values()])
        p1 = np.concatenate([b for _, b, _ in links.values()])
        radii = np.repeat([r for _, _, r in links.values()], N)
        waypoint = np.tile(np.arange(N), len(links))
        # Cylinders after the other closed forms: their exact line search is needed only where
        # the enveloping capsule (a lower bound) comes closer than everything else. Meshes and
        # clouds last, since what is already known saves their queries too.
        order = sorted(
            range(len(self.obstacles)),
            key=lambda i: (not self.obstacles[i].closed_form, self.obstacles[i].kind == "cylinder"),
        )
        ends = (p0.reshape(len(links), N, 3), p1.reshape(len(links), N, 3))
        link_radii = np.array([r for _, _, r in links.values()])
        # The other closed forms of one kind in one call for all their obstacles.
        for kind in sorted({o.kind for o in self.obstacles if _stackable(o)}):
            indices = [i for i in order if self.obstacles[i].kind == kind]
            count = len(indices)
            fid = np.repeat(indices, p0.shape[0])
            a, b = np.tile(p0, (count, 1)), np.tile(p1, (count, 1))
            d = stacked_distances(kind, params[kind], fid, a, b) - np.tile(radii, count)
            best = np.minimum(best, d.reshape(-1, N).min(axis=0))
        for index in order:
            obstacle = self.obstacles[index]
            if _stackable(obstacle):
                continue
            fid = np.full(p0.shape[0], index)
            if obstacle.kind == "cylinder":
                cylinders = params["cylinder"]
                d = stacked_distances("cylinder", cylinders, fid, p0, p1, signed=False) - radii
                rows = np.flatnonzero(d < best[waypoint])
                d[rows] = stacked_distances("cylinder", cylinders, fid[rows], p0[rows], p1[rows])
                d[rows] -= radii[rows]
            else:
                # Exact minima over the links, skipping the queries that cannot be one.
                sphere = (self.table.centers[index], float(self.table.radii[index]))
                best = path_minimum(
                    *ends,
                    link_radii,
                    sphere,
                    best,
                    _rows_query(obstacle, p0, p1, radii, N, "/".join(links)),
                )
                continue
            best = np.minimum(best, d.reshape(-1, N).min(axis=0))
        if model.self_collision:
            for a, b in SELF_PAIRS:
                (a0, a1, ra), (b0, b1, rb) = links[a], links[b]
                d = dist.segment_segment(a0, a1, b0, b1)[0] - ra - rb
                best = np.minimum(best, d)
        return best

    # ------------------------------------------------------------ python-fcl, for comparison

    def fcl_object(self, index: int):
        """The python-fcl object of obstacle ``index``, built on first use: only the
        comparison in ``resolver bench obstacles`` uses it (its GJK errors break certificates)."""
        obj = self._fcl_objects.get(index)
        if obj is None:
            obj = self._fcl_objects[index] = fcl_object(self.obstacles[index])
        return obj


def _stackable(obstacle) -> bool:
    """Whether an obstacle's exact distance is a closed form evaluated alongside the others of
    its kind (cylinders take a bound first, meshes and clouds their backends)."""
    return obstacle.closed_form and obstacle.kind != "cylinder"


def _rows_query(obstacle, p0: np.ndarray, p1: np.ndarray, radii: np.ndarray, N: int, name: str):
    """The exact clearances of (link, waypoint) rows of ``obstacle``, from capsule rows stacked
    link after link (N waypoints each)."""

    def query(link: np.ndarray, at: np.ndarray) -> np.ndarray:
        rows = link * N + at
        return obstacle.capsule_distances(p0[rows], p1[rows], radii[rows], None, name)

    return query
