"""Obstacles, clearance of the arm's capsules, and certified obstacle arcs of α.

Distances:

- sphere, capsule, box, cylinder and half-space obstacles use the exact closed forms of
  :mod:`resolver.distance` (for cylinders, a golden-section search of a convex function),
  vectorised over many α at once; the certificates take a cylinder through its enveloping
  capsule, a cheaper lower bound;
- meshes go through python-fcl (GJK/EPA with ``GST_INDEP``, signed distance on), whose
  distances are widened by ``FCL_ALLOWANCE`` in every certificate.

Certification. Only the upper arm and the forearm move with α, every one of their points at
most R (the circle's radius) per radian, so each clearance is R-Lipschitz in α. Between two
samples a and b with clearances d_a and d_b, the clearance stays above
``(d_a + d_b − R·|b − a|) / 2`` and below ``(d_a + d_b + R·|b − a|) / 2``; intervals are split
until one of those bounds decides them, so every returned free arc is proven clear and every
forbidden arc holds a sampled α that is too close.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from . import distance as dist
from .arcs import ArcSet
from .collision import MOVING_LINKS, SELF_PAIRS, fixed_capsules
from .errors import InvalidInput, ResolverError
from .pose import as_pose_array
from .validate import finite_number

if TYPE_CHECKING:
    from .arm import Arm

FCL_ALLOWANCE = 2e-3
"""Error allowance (m) on python-fcl distances (meshes) in certificates. GJK was seen to
over-estimate capsule–convex-mesh distances by more than this (tests/test_scene.py, a strict
xfail); scenes with meshes are certified no better than their FCL distances."""

ARC_TOL = 1e-6
"""Free/forbidden transitions are located to this many rad."""

GRAZE_TOL = 1e-9
"""Intervals whose ends are both clear are split down to this width (rad) before they count as
clear on the samples alone; the clearance inside then dips at most R·GRAZE_TOL/2 below them."""

INITIAL_SAMPLES = 24
SPLIT = 4
GRADED = 8
"""Samples on each side of an estimated free/forbidden transition, spaced geometrically from
``CROSSING_STEP`` out to the interval's ends."""
CROSSING_STEP = 0.4 * ARC_TOL
HINT_LADDER = CROSSING_STEP * 2.0 ** np.arange(0, 18)
"""Offsets (rad) of the first-round samples around a transition hinted by a nearby pose."""
MAX_EVALUATIONS = 200_000
"""Per pose; past it, undecided intervals count as too close (never seen outside contrived
clearances that hug the margin over a wide arc)."""


class CollisionQueryError(ResolverError):
    """python-fcl failed on a query (it raises near touching contact); the message names the
    link and the obstacle."""


# ---------------------------------------------------------------- obstacles


def _pose(value: object, field: str) -> np.ndarray:
    from .pose import pose_rows

    if value is None:
        return np.eye(4)
    rows = pose_rows(value, field)
    return np.array([*rows, 0.0, 0.0, 0.0, 1.0]).reshape(4, 4)


def _positive(value: object, field: str) -> float:
    ok = isinstance(value, (int, float, np.floating, np.integer)) and not isinstance(value, bool)
    if not ok or not math.isfinite(value) or value <= 0.0:
        raise InvalidInput(f"{field}: expected a positive finite size in m, got {value!r}")
    return float(value)


def _vector(value: object, size: int, field: str) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InvalidInput(f"{field}: expected {size} finite numbers, got {value!r}") from None
    if arr.shape != (size,) or not np.isfinite(arr).all():
        raise InvalidInput(f"{field}: expected {size} finite numbers, got {value!r}")
    return arr


@dataclass(frozen=True, eq=False)
class Obstacle:
    """Base of all obstacles. ``name`` labels it in messages and reports."""

    name: str | None = field(default=None, kw_only=True)

    kind = "obstacle"
    exact = True

    def bounding_sphere(self) -> tuple[np.ndarray, float]:
        """Centre (3,) and radius (m) of a sphere containing the obstacle."""
        raise NotImplementedError

    def segment_distance(self, p0: np.ndarray, p1: np.ndarray):
        """Exact signed distance from K segments (base frame), see :mod:`resolver.distance`."""
        raise NotImplementedError

    def fcl_geometry(self):
        raise NotImplementedError

    def _label(self) -> str:
        return self.name or self.kind


@dataclass(frozen=True, eq=False)
class Sphere(Obstacle):
    """A solid sphere: radius (m) and centre (3,) in the base frame."""

    radius: float
    center: np.ndarray
    kind = "sphere"

    def __post_init__(self) -> None:
        object.__setattr__(self, "radius", _positive(self.radius, f"{self._label()}.radius"))
        object.__setattr__(self, "center", _vector(self.center, 3, f"{self._label()}.center"))

    def bounding_sphere(self):
        return self.center, self.radius

    def segment_distance(self, p0, p1):
        d, on_seg, c = dist.segment_point(p0, p1, self.center)
        direction = _unit(on_seg - c)
        return d - self.radius, on_seg, c + self.radius * direction

    def fcl_geometry(self):
        import fcl

        return fcl.Sphere(self.radius), _translation(self.center)


@dataclass(frozen=True, eq=False)
class Box(Obstacle):
    """A solid box: full edge lengths ``size`` (3,) in m, centred at ``pose`` (4×4)."""

    size: np.ndarray
    pose: np.ndarray | None = None
    kind = "box"

    def __post_init__(self) -> None:
        size = _vector(self.size, 3, f"{self._label()}.size")
        if (size <= 0.0).any():
            raise InvalidInput(
                f"{self._label()}.size: expected positive edge lengths in m, got {size}"
            )
        object.__setattr__(self, "size", size)
        object.__setattr__(self, "pose", _pose(self.pose, f"{self._label()}.pose"))

    def bounding_sphere(self):
        return self.pose[:3, 3], 0.5 * float(np.linalg.norm(self.size))

    def segment_distance(self, p0, p1):
        R, t = self.pose[:3, :3], self.pose[:3, 3]
        d, on_seg, on_box = dist.segment_box((p0 - t) @ R, (p1 - t) @ R, 0.5 * self.size)
        return d, on_seg @ R.T + t, on_box @ R.T + t

    def fcl_geometry(self):
        import fcl

        return fcl.Box(*self.size), self.pose


@dataclass(frozen=True, eq=False)
class _AxialSolid(Obstacle):
    """A solid around a segment of ``length`` (m) along the local z of ``pose``, centred at the
    pose's origin, with ``radius`` (m)."""

    radius: float
    length: float
    pose: np.ndarray | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "radius", _positive(self.radius, f"{self._label()}.radius"))
        object.__setattr__(self, "length", _positive(self.length, f"{self._label()}.length"))
        object.__setattr__(self, "pose", _pose(self.pose, f"{self._label()}.pose"))

    def axis_segment(self) -> tuple[np.ndarray, np.ndarray]:
        """Ends (3,) of the axis segment in the base frame, m."""
        half = 0.5 * self.length * self.pose[:3, 2]
        return self.pose[:3, 3] - half, self.pose[:3, 3] + half


@dataclass(frozen=True, eq=False)
class Capsule(_AxialSolid):
    """A solid capsule: radius (m), length of its axis segment (m) along the local z of
    ``pose``, centred at the pose's origin."""

    kind = "capsule"

    def bounding_sphere(self):
        return self.pose[:3, 3], 0.5 * self.length + self.radius

    def segment_distance(self, p0, p1):
        a, b = self.axis_segment()
        d, on_seg, on_axis = dist.segment_segment(p0, p1, a, b)
        direction = _unit(on_seg - on_axis)
        return d - self.radius, on_seg, on_axis + self.radius * direction

    def fcl_geometry(self):
        import fcl

        return fcl.Capsule(self.radius, self.length), self.pose


@dataclass(frozen=True, eq=False)
class Cylinder(_AxialSolid):
    """A solid cylinder: radius and length (m) along the local z of ``pose``, centred there.

    Distances are exact (:func:`resolver.distance.segment_cylinder`; python-fcl's GJK was
    seen centimetres off on these pairs); the certified arcs use its enveloping capsule, whose
    distance is a cheaper lower bound."""

    kind = "cylinder"

    def bounding_sphere(self):
        return self.pose[:3, 3], math.hypot(0.5 * self.length, self.radius)

    def segment_distance(self, p0, p1):
        R, t = self.pose[:3, :3], self.pose[:3, 3]
        d, on_seg, on_cyl = dist.segment_cylinder(
            (p0 - t) @ R, (p1 - t) @ R, self.radius, 0.5 * self.length
        )
        return d, on_seg @ R.T + t, on_cyl @ R.T + t

    def fcl_geometry(self):
        import fcl

        return fcl.Cylinder(self.radius, self.length), self.pose


@dataclass(frozen=True, eq=False)
class Mesh(Obstacle):
    """A triangle mesh: vertices (V, 3) in m and faces (F, 3) of vertex indices, placed by
    ``pose``. With ``convex=True`` its convex hull is used (signed distance works); otherwise a
    BVH triangle soup, whose penetration python-fcl cannot measure, so any contact counts as
    a collision (clearance reported as −``FCL_ALLOWANCE``)."""

    vertices: np.ndarray
    faces: np.ndarray
    pose: np.ndarray | None = None
    convex: bool = True
    kind = "mesh"
    exact = False

    def __post_init__(self) -> None:
        label = self._label()
        try:
            v = np.asarray(self.vertices, dtype=float)
            f = np.asarray(self.faces)
        except (TypeError, ValueError):
            raise InvalidInput(f"{label}: vertices and faces must be numeric arrays") from None
        if v.ndim != 2 or v.shape[1] != 3 or v.shape[0] < 4 or not np.isfinite(v).all():
            raise InvalidInput(
                f"{label}.vertices: expected at least 4 finite points of shape (V, 3), got "
                f"shape {v.shape}"
            )
        if (
            f.ndim != 2
            or f.shape[1] != 3
            or f.shape[0] < 1
            or not np.issubdtype(f.dtype, np.integer)
        ):
            raise InvalidInput(
                f"{label}.faces: expected integer triangles (F, 3), got shape {f.shape}"
            )
        if f.min() < 0 or f.max() >= v.shape[0]:
            raise InvalidInput(f"{label}.faces: vertex index out of range 0..{v.shape[0] - 1}")
        object.__setattr__(self, "vertices", v)
        object.__setattr__(self, "faces", f.astype(np.int64))
        object.__setattr__(self, "pose", _pose(self.pose, f"{label}.pose"))
        if self.convex:
            from scipy.spatial import ConvexHull, QhullError

            try:
                ConvexHull(v)
            except QhullError:
                raise InvalidInput(
                    f"{label}.vertices: a convex mesh needs vertices that span a volume, these "
                    "are flat or degenerate (use convex=False for a surface)"
                ) from None

    def bounding_sphere(self):
        world = self.vertices @ self.pose[:3, :3].T + self.pose[:3, 3]
        center = 0.5 * (world.min(axis=0) + world.max(axis=0))
        return center, float(np.linalg.norm(world - center, axis=1).max())

    def fcl_geometry(self):
        import fcl

        if self.convex:
            from scipy.spatial import ConvexHull

            hull = ConvexHull(self.vertices)
            faces = np.column_stack([np.full(len(hull.simplices), 3), hull.simplices]).ravel()
            return fcl.Convex(self.vertices, len(hull.simplices), faces), self.pose
        model = fcl.BVHModel()
        model.beginModel(len(self.vertices), len(self.faces))
        model.addSubModel(self.vertices, self.faces)
        model.endModel()
        return model, self.pose


@dataclass(frozen=True, eq=False)
class Plane(Obstacle):
    """The solid half-space {x : normal·x ≤ offset} (a table or floor); normal in the base frame,
    offset in m. The base column's capsule starts at the base origin, so a surface the robot
    stands on must sit below it (offset ≤ −(base radius + margin) for normal +z)."""

    normal: np.ndarray
    offset: float = 0.0
    kind = "plane"

    def __post_init__(self) -> None:
        n = _vector(self.normal, 3, f"{self._label()}.normal")
        norm = float(np.linalg.norm(n))
        if norm < 1e-9:
            raise InvalidInput(f"{self._label()}.normal: expected a non-zero vector, got {n}")
        offset = self.offset
        if not isinstance(offset, (int, float, np.floating)) or not math.isfinite(offset):
            raise InvalidInput(
                f"{self._label()}.offset: expected a finite offset in m, got {offset!r}"
            )
        object.__setattr__(self, "normal", n / norm)
        object.__setattr__(self, "offset", float(offset) / norm)

    def bounding_sphere(self):
        return np.zeros(3), math.inf

    def segment_distance(self, p0, p1):
        return dist.segment_halfspace(p0, p1, self.normal, self.offset)

    def fcl_geometry(self):
        import fcl

        return fcl.Halfspace(self.normal, self.offset), np.eye(4)


def _unit(v: np.ndarray) -> np.ndarray:
    norm = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(norm > 0.0, norm, 1.0)


def _translation(p: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = p
    return T


# ---------------------------------------------------------------- results


@dataclass(frozen=True)
class Witness:
    """Where the minimum clearance is attained.

    Attributes:
        distance: signed clearance, m (negative when penetrating).
        link: the arm's link (or tool capsule) name.
        obstacle: the obstacle's name, or ``"self:<link>"`` for a self-collision pair.
        point_on_link, point_on_obstacle: the two nearest surface points (3,), base frame.
        derivative: d(distance)/dα in m/rad (0 for links that do not move with α), from the
            velocity of the witness point on the circle along the contact normal. Exact where
            the witness is unique; for a segment inside a box it holds the separating axis
            and the deepest end fixed, so it is only approximate there.
    """

    distance: float
    link: str
    obstacle: str
    point_on_link: np.ndarray
    point_on_obstacle: np.ndarray
    derivative: float


class Clearance(float):
    """A signed clearance in m that also carries its :class:`Witness` as ``.witness``."""

    witness: Witness

    def __new__(cls, witness: Witness) -> Clearance:
        obj = super().__new__(cls, witness.distance)
        obj.witness = witness
        return obj

    def __repr__(self) -> str:
        w = self.witness
        return f"Clearance({float(self):.6g} m, {w.link} ~ {w.obstacle})"


@dataclass(frozen=True)
class ObstacleArcs:
    """Certified obstacle arcs of α for one TCP pose.

    Attributes:
        free: the α whose clearance to every obstacle is at least the margin.
        forbidden_by: for each obstacle (and self-collision pair) that forbids something, the
            arcs it forbids.
        fixed_collision: '' or why the whole circle is forbidden: a link that does not move
            with α (base column, hand, tool) is too close to an obstacle.
        near: names of the obstacles the broad phase kept.
        queries: how many link-obstacle distances were computed (FCL or closed form).
    """

    free: ArcSet
    forbidden_by: dict[str, ArcSet]
    fixed_collision: str
    near: tuple[str, ...]
    queries: int


# ---------------------------------------------------------------- scene


class Scene:
    """A set of named obstacles in the arm's base frame.

    Args:
        obstacles: :class:`Sphere`, :class:`Box`, :class:`Capsule`, :class:`Cylinder`,
            :class:`Mesh` or :class:`Plane` instances; unnamed ones are named
            ``<kind>_<index>``. Names must be unique.
    """

    def __init__(self, obstacles: Sequence[Obstacle] = ()) -> None:
        obstacles = list(obstacles)
        named = []
        for i, o in enumerate(obstacles):
            if not isinstance(o, Obstacle):
                raise InvalidInput(
                    f"obstacles[{i}]: expected a Sphere, Box, Capsule, Cylinder, Mesh or Plane, "
                    f"got {type(o).__name__}"
                )
            if o.name is None:
                object.__setattr__(o, "name", f"{o.kind}_{i}")
            named.append(o)
        names = [o.name for o in named]
        dupes = sorted({n for n in names if names.count(n) > 1})
        if dupes:
            raise InvalidInput(f"obstacles: names must be unique, repeated: {dupes}")
        self.obstacles: tuple[Obstacle, ...] = tuple(named)
        spheres = [o.bounding_sphere() for o in named]
        self._centers = np.array([c for c, _ in spheres]).reshape(-1, 3)
        self._radii = np.array([r for _, r in spheres], dtype=float)
        self._fcl_objects: dict[int, object] = {}
        # Stacked parameters of the closed-form kinds, indexed by obstacle number: built once,
        # so a query's cost grows with the obstacles it touches, not with the scene.
        self._kind_of = np.array([o.kind if o.exact else "fcl" for o in named], dtype=object)
        self._params = {
            kind: _exact_parameters(kind, [o if o.kind == kind else None for o in named])
            for kind in {o.kind for o in named if o.exact}
        }

    def __len__(self) -> int:
        return len(self.obstacles)

    def __repr__(self) -> str:
        return f"Scene({', '.join(f'{o.kind} {o.name!r}' for o in self.obstacles)})"

    def obstacle(self, name: str) -> Obstacle:
        for o in self.obstacles:
            if o.name == name:
                return o
        names = [o.name for o in self.obstacles]
        raise InvalidInput(f"obstacle: no obstacle named {name!r}, expected one of {names}")

    # ------------------------------------------------------------ public queries

    def clearance(self, arm: Arm, T: np.ndarray, alpha: float, cfg: object = None) -> Clearance:
        """Signed minimum clearance (m) of the arm's capsules at TCP pose T and redundancy angle
        α, with its witness. The capsule geometry is the same for all 8 configurations, so
        ``cfg`` is accepted for symmetry with the IK calls and otherwise ignored."""
        ctx = _PoseContext(self, arm, T)
        a = _finite_angle(alpha)
        return Clearance(ctx.witness(a))

    def clearances(
        self, arm: Arm, T: np.ndarray, alphas: np.ndarray, cfg: object = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Vectorised clearance over M angles: ``(distance (M,), d distance / dα (M,))``."""
        ctx = _PoseContext(self, arm, T)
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
        margin = _margin(margin)
        if hint is not None and not isinstance(hint, ObstacleArcs):
            raise InvalidInput(
                f"hint: expected the ObstacleArcs of a nearby pose or None, got "
                f"{type(hint).__name__}"
            )
        return _PoseContext(self, arm, T).obstacle_arcs(margin, hint)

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
        margin = _margin(margin)
        return _PathArcs(self, arm, as_pose_array(poses, "poses"), margin).run()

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
            "base": (np.zeros_like(S), S, model.base),
            "upper_arm": (S, E, model.upper_arm),
            "forearm": (E, W, model.forearm),
            "hand": (W, flange[:, :3, 3], model.hand),
        }
        for tool in model.tool:
            R, p = flange[:, :3, :3], flange[:, :3, 3]
            links[tool.name] = (p + R @ np.array(tool.p0), p + R @ np.array(tool.p1), tool.radius)
        N = len(Q)
        best = np.full(N, np.inf)
        params = self._params
        fcl_context = _AlongContext(self)
        # All links in one call per obstacle: the calls, not the rows, cost at small N.
        p0 = np.concatenate([a for a, _, _ in links.values()])
        p1 = np.concatenate([b for _, b, _ in links.values()])
        radii = np.repeat([r for _, _, r in links.values()], N)
        waypoint = np.tile(np.arange(N), len(links))
        # Cylinders last: their exact line search is needed only where the enveloping capsule
        # (a lower bound) comes closer than everything else.
        order = sorted(
            range(len(self.obstacles)), key=lambda i: self.obstacles[i].kind == "cylinder"
        )
        for index in order:
            obstacle = self.obstacles[index]
            fid = np.full(p0.shape[0], index)
            if obstacle.kind == "cylinder":
                cylinders = params["cylinder"]
                d = _exact_distances("cylinder", cylinders, fid, p0, p1, signed=False) - radii
                rows = np.flatnonzero(d < best[waypoint])
                d[rows] = _exact_distances("cylinder", cylinders, fid[rows], p0[rows], p1[rows])
                d[rows] -= radii[rows]
            elif obstacle.exact:
                d = _exact_distances(obstacle.kind, params[obstacle.kind], fid, p0, p1) - radii
            else:
                d = np.concatenate([
                    fcl_context._fcl_distances(index, a, b, r, name)[0]
                    for name, (a, b, r) in links.items()
                ])  # fmt: skip
            best = np.minimum(best, d.reshape(-1, N).min(axis=0))
        if model.self_collision:
            for a, b in SELF_PAIRS:
                (a0, a1, ra), (b0, b1, rb) = links[a], links[b]
                d = dist.segment_segment(a0, a1, b0, b1)[0] - ra - rb
                best = np.minimum(best, d)
        return best

    # ------------------------------------------------------------ FCL plumbing

    def _fcl_object(self, index: int):
        obj = self._fcl_objects.get(index)
        if obj is None:
            import fcl

            geometry, pose = self.obstacles[index].fcl_geometry()
            obj = fcl.CollisionObject(geometry, fcl.Transform(pose[:3, :3], pose[:3, 3]))
            self._fcl_objects[index] = obj
        return obj


class _PathArcs:
    """The batched computation behind :meth:`Scene.obstacle_arcs_along`."""

    def __init__(self, scene: Scene, arm: Arm, poses: np.ndarray, margin: float) -> None:
        from .circle import MIN_WRIST_DISTANCE, REACH_TOL, flange_arrays
        from .errors import Unreachable
        from .kinematics import ARRAY_OPS, circle_geometry, reference_basis

        self.scene, self.arm, self.poses, self.margin = scene, arm, poses, margin
        self.model = arm.collision
        rows = flange_arrays(arm, poses)
        n, L, a, R, (far, near) = circle_geometry(ARRAY_OPS, arm._lengths, rows)
        bad = ~((far >= -REACH_TOL) & (near >= -REACH_TOL) & (L >= MIN_WRIST_DISTANCE))
        if bad.any():
            k = int(np.flatnonzero(bad)[0])
            try:
                arm.circle(poses[k])  # the single-pose message says how far out of reach
            except Unreachable as exc:
                raise Unreachable(f"poses[{k}]: {exc}") from None
        e1, e2 = reference_basis(ARRAY_OPS, n, arm._reference, arm._fallback)
        self.axis = np.stack(n, -1)
        self.e1, self.e2 = np.stack(e1, -1), np.stack(e2, -1)
        S = arm.shoulder
        self.R = np.asarray(R, dtype=float)
        self.center = S + np.asarray(a)[:, None] * self.axis
        self.wrist = S + np.asarray(L)[:, None] * self.axis
        flange = np.stack(rows, -1).reshape(-1, 3, 4)
        self.flange_rotation, self.flange_position = flange[:, :, :3], flange[:, :, 3]
        self.circles = _Circles(
            self.center,
            self.R[:, None] * self.e1,
            self.R[:, None] * self.e2,
            np.broadcast_to(S, self.center.shape),
            self.wrist,
            self.R,
        )

    def run(self) -> list[ObstacleArcs]:
        scene, N = self.scene, len(self.poses)
        if not len(scene):
            return [ObstacleArcs(ArcSet.full(), {}, "", (), 0) for _ in range(N)]
        single = self.model.self_collision or any(not o.exact for o in scene.obstacles)
        alone = np.ones(N, dtype=bool) if single else self._fixed_links_close()
        pose, index = self._near(~alone)
        evaluator = _BatchEvaluator(scene, self.model, self.circles, pose, index)
        out: list[ObstacleArcs | None] = [None] * N
        forbidden = _certify(evaluator, self.margin)
        starts = np.searchsorted(pose, np.arange(N + 1))
        for k in np.flatnonzero(~alone):
            lo, hi = starts[k], starts[k + 1]
            forbidden_by = {}
            free = ArcSet.full()
            for f in range(lo, hi):
                if forbidden[f]:
                    arcs = ArcSet._from_intervals(forbidden[f])
                    forbidden_by[evaluator.names[f]] = arcs
                    free = free - arcs
            names = tuple(evaluator.names[lo:hi])
            out[k] = ObstacleArcs(free, forbidden_by, "", names, int(evaluator.queries[k]))
        for k in np.flatnonzero(alone):
            out[k] = scene.obstacle_arcs(self.arm, self.poses[k], self.margin)
        return out

    def _fixed_links_close(self) -> np.ndarray:
        """Per pose, whether a link that does not move with α may be within the margin of an
        obstacle, from lower bounds (cylinders through their enveloping capsule): those poses
        take the single-pose route, which finds the exact witness for the report. Meshes never
        get here (their scenes take the single-pose route throughout)."""
        scene, model, margin = self.scene, self.model, self.margin
        N, count = len(self.poses), len(scene)
        p, Rf = self.flange_position, self.flange_rotation
        links = [
            (np.zeros((N, 3)), np.tile([0.0, 0.0, self.arm.d_bs], (N, 1)), model.base),
            (self.wrist, p, model.hand),
        ]
        for tool in model.tool:
            links.append((p + Rf @ np.array(tool.p0), p + Rf @ np.array(tool.p1), tool.radius))
        close = np.zeros(N, dtype=bool)
        for p0, p1, radius in links:
            k = np.repeat(np.arange(N), count)
            o = np.tile(np.arange(count), N)
            a, b = p0[k], p1[k]
            gap = dist.segment_point_distance(a, b, scene._centers[o]) - scene._radii[o]
            keep = np.flatnonzero(~(gap - radius >= margin))
            k, o, a, b = k[keep], o[keep], a[keep], b[keep]
            d = np.full(keep.size, np.inf)
            kinds = scene._kind_of[o]
            for kind in set(kinds):
                pick = np.flatnonzero(kinds == kind)
                d[pick] = _exact_distances(
                    kind, scene._params[kind], o[pick], a[pick], b[pick], signed=False
                )
            close[k[d - radius < margin]] = True
        return close

    def _near(self, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(pose, obstacle) pairs that some α could bring within the margin, sorted by pose and
        obstacle: the broad phase of :meth:`_PoseContext.near`, for all poses at once."""
        scene, model, margin = self.scene, self.model, self.margin
        ks = np.flatnonzero(poses)
        S = self.arm.shoulder
        center, R, W = self.center[ks], self.R[ks], self.wrist[ks]
        rho = np.maximum.reduce(
            [np.linalg.norm(S - center, axis=1), np.linalg.norm(W - center, axis=1), R]
        )
        radius = max(model.upper_arm, model.forearm)
        gap = np.linalg.norm(scene._centers[None] - center[:, None], axis=2) - scene._radii
        k, o = np.nonzero(~(gap > (rho + radius + margin)[:, None]))
        if not k.size:
            return np.empty(0, np.int64), np.empty(0, np.int64)
        pose = ks[k]
        c = scene._centers[o]
        rel = c - self.center[pose]
        # The meridian through each centre: the nearest point of both cones the links sweep.
        alpha = np.arctan2((rel * self.e2[pose]).sum(1), (rel * self.e1[pose]).sum(1))
        E = self.center[pose] + self.R[pose, None] * (
            np.cos(alpha)[:, None] * self.e1[pose] + np.sin(alpha)[:, None] * self.e2[pose]
        )
        Sk = np.broadcast_to(S, E.shape)
        to_cones = np.minimum(
            dist.segment_point_distance(Sk, E, c),
            dist.segment_point_distance(E, self.wrist[pose], c),
        )
        bound = to_cones - scene._radii[o] - radius
        planes = np.flatnonzero(~np.isfinite(scene._radii[o]))
        for j in planes:
            obstacle = scene.obstacles[o[j]]
            nrm, kk = obstacle.normal, pose[j]
            axis = self.axis[kk]
            lowest = min(
                float(S @ nrm),
                float(self.wrist[kk] @ nrm),
                float(self.center[kk] @ nrm)
                - self.R[kk] * float(np.linalg.norm(nrm - (nrm @ axis) * axis)),
            )
            bound[j] = lowest - obstacle.offset - radius
        keep = bound < margin
        return pose[keep], o[keep]


def _finite_angle(alpha: object) -> float:
    return finite_number(alpha, "alpha", "a finite angle in rad")


def _margin(margin: object) -> float:
    return finite_number(margin, "margin", "a finite clearance margin ≥ 0 m", minimum=0.0)


class _AlongContext:
    """The FCL plumbing of :class:`_PoseContext` without a pose (for clearance_along)."""

    def __init__(self, scene: Scene) -> None:
        self.scene = scene

    def _fcl_distances(self, index, p0, p1, radius, link):
        return _PoseContext._fcl_distances(self, index, p0, p1, radius, link)


class _PoseContext:
    """Everything about one TCP pose that does not depend on α."""

    def __init__(self, scene: Scene, arm: Arm, T: np.ndarray) -> None:
        from .circle import flange_rows

        circle = arm.circle(T)
        rows = flange_rows(arm, T)
        flange = np.array([*rows, 0.0, 0.0, 0.0, 1.0]).reshape(4, 4)
        self.scene = scene
        self.model = arm.collision
        self.circle = circle
        self.S, self.W = circle.shoulder, circle.wrist
        self.R = circle.radius
        self.fixed = fixed_capsules(self.model, arm.d_bs, self.W, flange)
        self.queries = 0
        # Broad phase: every moving point lies within ρ of the circle's centre.
        rho = max(
            float(np.linalg.norm(self.S - circle.center)),
            float(np.linalg.norm(self.W - circle.center)),
            self.R,
        )
        self.reach = rho + max(self.model.upper_arm, self.model.forearm)
        self.gap = np.linalg.norm(scene._centers - circle.center, axis=1) - scene._radii

    def near(self, margin: float) -> list[int]:
        """Obstacles that some α could bring within the margin; the rest cost no query.

        First a ball around the circle's centre holding every moving point. Then, for what is
        left, the exact distance from each obstacle's bounding sphere to the two cones the
        moving links sweep: a cone about the axis n is nearest to a point along the meridian
        through that point, so one segment distance per cone gives the minimum over all α.
        Half-spaces get their exact minimum over α in closed form.
        """
        candidates = np.flatnonzero(~(self.gap > self.reach + margin))
        if not candidates.size:
            return []
        scene, circle = self.scene, self.circle
        radius = max(self.model.upper_arm, self.model.forearm)
        centers = scene._centers[candidates]
        finite = np.isfinite(scene._radii[candidates])
        rel = centers - circle.center
        alpha = np.arctan2(rel @ circle.e2, rel @ circle.e1)  # the meridian through each centre
        E = self.elbows(alpha)
        S = np.broadcast_to(self.S, E.shape)
        W = np.broadcast_to(self.W, E.shape)
        to_cones = np.minimum(
            dist.segment_point_distance(S, E, centers), dist.segment_point_distance(E, W, centers)
        )
        bound = np.where(finite, to_cones - scene._radii[candidates] - radius, -np.inf)
        for j, index in enumerate(candidates):
            obstacle = scene.obstacles[index]
            if isinstance(obstacle, Plane):
                n = obstacle.normal
                lowest = min(
                    float(self.S @ n),
                    float(self.W @ n),
                    float(circle.center @ n)
                    - self.R * float(np.linalg.norm(n - (n @ circle.axis) * circle.axis)),
                )
                bound[j] = lowest - obstacle.offset - radius
        return [int(i) for i in candidates[bound < margin]]

    # -------------------------------------------------------- distances

    def elbows(self, alphas: np.ndarray) -> np.ndarray:
        return self.circle.elbow(alphas).reshape(-1, 3)

    def _moving_segments(self, alphas: np.ndarray):
        E = self.elbows(alphas)
        S = np.broadcast_to(self.S, E.shape)
        W = np.broadcast_to(self.W, E.shape)
        return {"upper_arm": (S, E), "forearm": (E, W)}

    def _link_obstacle(self, index: int, p0: np.ndarray, p1: np.ndarray, radius: float, link: str):
        """Signed distance (K,), witness points and an error allowance for one link vs obstacle."""
        obstacle = self.scene.obstacles[index]
        self.queries += p0.shape[0]
        if obstacle.exact:
            d, on_seg, on_obs = obstacle.segment_distance(p0, p1)
            direction = _unit(on_obs - on_seg)
            # Inside, the witness direction points out of the obstacle, towards the link.
            direction = np.where((d < 0.0)[:, None], -direction, direction)
            return d - radius, on_seg + radius * direction, on_obs, 0.0
        return (*self._fcl_distances(index, p0, p1, radius, link), FCL_ALLOWANCE)

    def _fcl_distances(self, index, p0, p1, radius, link):
        """python-fcl signed distances from capsules around K segments to one obstacle."""
        import fcl

        obstacle = self.scene.obstacles[index]
        target = self.scene._fcl_object(index)
        request = fcl.DistanceRequest(
            enable_nearest_points=True,
            enable_signed_distance=True,
            gjk_solver_type=fcl.GJKSolverType.GST_INDEP,
        )
        K = p0.shape[0]
        d = np.empty(K)
        on_link = np.empty((K, 3))
        on_obs = np.empty((K, 3))
        lengths = np.linalg.norm(p1 - p0, axis=1)
        rotations = _frames_along(p1 - p0)
        centers = 0.5 * (p0 + p1)
        capsules: dict[float, object] = {}
        for k in range(K):
            # Link lengths repeat (d_se, d_ew), so one FCL object per length is moved around.
            key = round(float(lengths[k]), 12)
            capsule = capsules.get(key)
            if capsule is None:
                geometry = fcl.Capsule(radius, max(float(lengths[k]), 1e-9))
                capsule = capsules[key] = fcl.CollisionObject(geometry, fcl.Transform())
            capsule.setRotation(rotations[k])
            capsule.setTranslation(centers[k])
            result = fcl.DistanceResult()  # a reused result keeps the old minimum
            try:
                d[k] = fcl.distance(capsule, target, request, result)
            except RuntimeError as exc:
                raise CollisionQueryError(
                    f"python-fcl failed on {link} vs {obstacle.name!r}: {exc}"
                ) from None
            on_link[k], on_obs[k] = result.nearest_points
            if isinstance(obstacle, Mesh) and not obstacle.convex and d[k] <= 0.0:
                d[k] = -FCL_ALLOWANCE  # BVH meshes report 0 when penetrating
        return d, on_link, on_obs

    def moving_clearance(self, alphas: np.ndarray, indices: Sequence[int]):
        """Per obstacle, the signed clearance of the moving links at each α.

        Returns ``(d, allowance, witness)``: d (O, K) m, allowance (O,) m, and the witness data
        (link index, point on link, point on obstacle) of the closer moving link.
        """
        segments = self._moving_segments(alphas)
        K = alphas.size
        count = len(indices)
        best = np.full((count, K), np.inf)
        allowance = np.zeros(count)
        link_of = np.zeros((count, K), dtype=np.int8)
        on_link = np.zeros((count, K, 3))
        on_obs = np.zeros((count, K, 3))
        for oi, index in enumerate(indices):
            for li, link in enumerate(MOVING_LINKS):
                p0, p1 = segments[link]
                d, pl, po, allow = self._link_obstacle(index, p0, p1, self.model.radius(link), link)
                better = d < best[oi]
                best[oi] = np.where(better, d, best[oi])
                link_of[oi] = np.where(better, li, link_of[oi])
                on_link[oi] = np.where(better[:, None], pl, on_link[oi])
                on_obs[oi] = np.where(better[:, None], po, on_obs[oi])
                allowance[oi] = max(allowance[oi], allow)
        return best, allowance, (link_of, on_link, on_obs)

    def self_clearance(self, alphas: np.ndarray):
        """Per moving self-collision pair, the signed clearance at each α (P, K), with names."""
        if not self.model.self_collision:
            return np.zeros((0, alphas.size)), []
        segments = self._moving_segments(alphas)
        fixed = {name: (p0, p1, r) for name, p0, p1, r in self.fixed}
        rows, names = [], []
        for a, b in SELF_PAIRS:
            if a in MOVING_LINKS or b in MOVING_LINKS:
                pa = segments[a] if a in segments else _broadcast(fixed[a][:2], alphas.size)
                pb = segments[b] if b in segments else _broadcast(fixed[b][:2], alphas.size)
                d, _, _ = dist.segment_segment(pa[0], pa[1], pb[0], pb[1])
                rows.append(d - self.model.radius(a) - self.model.radius(b))
                names.append(f"self:{a}~{b}")
                self.queries += alphas.size
        return np.array(rows).reshape(len(rows), alphas.size), names

    def fixed_witness(self, within: float | None = None) -> Witness | None:
        """The closest approach of the links that do not move with α (and the fixed self pair).

        With ``within`` (m), only approaches closer than that are exact; otherwise the answer
        may be None or any witness at least ``within`` away. Distances of every (link,
        obstacle) pair the bounding spheres let through are computed in one call per kind, and
        witness points only for the closest pair.
        """
        scene = self.scene
        count = len(scene.obstacles)
        candidates: list[tuple[Witness | None, float]] = []
        if count and self.fixed:
            links = len(self.fixed)
            p0 = np.repeat(np.array([f[1] for f in self.fixed]), count, axis=0)
            p1 = np.repeat(np.array([f[2] for f in self.fixed]), count, axis=0)
            radius = np.repeat([f[3] for f in self.fixed], count)
            obstacle = np.tile(np.arange(count), links)
            rows = np.arange(links * count)
            if within is not None:
                gap = dist.segment_point_distance(p0, p1, scene._centers[obstacle])
                rows = rows[~(gap - scene._radii[obstacle] - radius >= within)]
            d = np.full(links * count, np.inf)
            kinds = scene._kind_of[obstacle[rows]]
            for kind in set(kinds):
                pick = rows[kinds == kind]
                if kind == "fcl":
                    for row in pick:
                        name = self.fixed[row // count][0]
                        d[row] = self._link_obstacle(
                            int(obstacle[row]), p0[row][None], p1[row][None], radius[row], name
                        )[0][0]
                else:
                    # Depths inside boxes only matter for the exact answer, not for "< within".
                    d[pick] = _exact_distances(
                        kind,
                        scene._params[kind],
                        obstacle[pick],
                        p0[pick],
                        p1[pick],
                        signed=within is None,
                    )
                    d[pick] -= radius[pick]
            self.queries += rows.size
            if rows.size:
                row = int(np.argmin(d))
                if within is None or d[row] < within:
                    name, i = self.fixed[row // count][0], int(obstacle[row])
                    value, pl, po, _ = self._link_obstacle(
                        i, p0[row][None], p1[row][None], radius[row], name
                    )
                    witness = Witness(
                        float(value[0]), name, scene.obstacles[i].name, pl[0], po[0], 0.0
                    )
                    candidates.append((witness, witness.distance))
        if self.model.self_collision:
            fixed = {name: (p0, p1, r) for name, p0, p1, r in self.fixed}
            for a, b in SELF_PAIRS:
                if a in fixed and b in fixed:
                    d, pa, pb = dist.segment_segment(
                        fixed[a][0][None], fixed[a][1][None], fixed[b][0][None], fixed[b][1][None]
                    )
                    value = float(d[0]) - fixed[a][2] - fixed[b][2]
                    candidates.append((Witness(value, a, f"self:{b}", pa[0], pb[0], 0.0), value))
        if not candidates:
            return None
        return min(candidates, key=lambda c: c[1])[0]

    def witness(self, alpha: float) -> Witness:
        a = np.array([alpha])
        best = self.fixed_witness()
        if self.scene.obstacles:
            everything = list(range(len(self.scene.obstacles)))
            d, _, (link_of, on_link, on_obs) = self.moving_clearance(a, everything)
            oi = int(np.argmin(d[:, 0]))
            if best is None or d[oi, 0] < best.distance:
                link = MOVING_LINKS[link_of[oi, 0]]
                best = Witness(
                    float(d[oi, 0]),
                    link,
                    self.scene.obstacles[everything[oi]].name,
                    on_link[oi, 0],
                    on_obs[oi, 0],
                    float(self._derivative(a, link, on_link[oi], on_obs[oi], d[oi])[0]),
                )
        selfd, names = self.self_clearance(a)
        for row, name in zip(selfd, names, strict=True):
            if best is None or row[0] < best.distance:
                link = name.split(":")[1].split("~")[0]
                best = Witness(
                    float(row[0]), link, name, np.full(3, np.nan), np.full(3, np.nan), math.nan
                )
        if best is None:
            return Witness(math.inf, "", "", np.full(3, np.nan), np.full(3, np.nan), 0.0)
        return best

    def _derivative(self, alphas, link, on_link, on_obs, d):
        """d(clearance)/dα from the witness: the link point's velocity along the normal."""
        E = self.elbows(alphas)
        dE = np.cross(self.circle.axis, E - self.circle.center)  # dE/dα
        if link == "upper_arm":
            weight = _fraction(self.S, E, on_link)
        else:
            weight = 1.0 - _fraction(E, np.broadcast_to(self.W, E.shape), on_link)
        normal = _unit(on_link - on_obs)
        normal = np.where((d < 0.0)[:, None], -normal, normal)
        return np.einsum("ki,ki->k", normal, weight[:, None] * dE)

    def profile(self, alphas: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        K = alphas.size
        d = np.full(K, np.inf)
        dd = np.zeros(K)
        fixed = self.fixed_witness()
        if fixed is not None:
            d[:] = fixed.distance
        if self.scene.obstacles:
            everything = list(range(len(self.scene.obstacles)))
            per, _, (link_of, on_link, on_obs) = self.moving_clearance(alphas, everything)
            oi = np.argmin(per, axis=0)
            cols = np.arange(K)
            moving = per[oi, cols]
            for li, link in enumerate(MOVING_LINKS):
                pick = (link_of[oi, cols] == li) & (moving < d)
                if pick.any():
                    deriv = self._derivative(
                        alphas[pick],
                        link,
                        on_link[oi, cols][pick],
                        on_obs[oi, cols][pick],
                        moving[pick],
                    )
                    d[pick] = moving[pick]
                    dd[pick] = deriv
        selfd, _ = self.self_clearance(alphas)
        if selfd.size:
            worst = selfd.min(axis=0)
            pick = worst < d
            d[pick] = worst[pick]
            dd[pick] = np.nan  # self pairs: no witness derivative
        return d, dd

    # -------------------------------------------------------- certification

    def obstacle_arcs(self, margin: float, hint: ObstacleArcs | None = None) -> ObstacleArcs:
        fixed = self.fixed_witness(within=margin)
        near = self.near(margin)
        names = tuple(self.scene.obstacles[i].name for i in near)
        if fixed is not None and fixed.distance < margin:
            reason = (
                f"{fixed.link} is {fixed.distance:.4f} m from {fixed.obstacle!r} (margin "
                f"{margin:.4f} m) and does not move with α"
            )
            return ObstacleArcs(
                ArcSet.empty(), {fixed.obstacle: ArcSet.full()}, reason, names, self.queries
            )
        evaluator = _BatchEvaluator.at_pose(self, near)
        forbidden_by: dict[str, ArcSet] = {}
        free = ArcSet.full()
        seeds = _hint_angles(evaluator.names, hint)
        certified = _certify(evaluator, margin, seeds)
        for name, forbidden in zip(evaluator.names, certified, strict=True):
            if forbidden:
                arcs = ArcSet._from_intervals(forbidden)
                forbidden_by[name] = arcs
                free = free - arcs
        self.queries += int(evaluator.queries[0])
        return ObstacleArcs(free, forbidden_by, "", names, self.queries)


def _certify(
    evaluator: _BatchEvaluator, margin: float, seeds: list[np.ndarray] | None = None
) -> list[list]:
    """Forbidden intervals per function (obstacle or self pair), by certified splitting,
    merged into sorted disjoint lists within [−π, π].

    All functions are refined together, so each round costs one vectorised evaluation.
    Values are lower bounds of the clearance (FCL ones less ``FCL_ALLOWANCE``, which pads
    those obstacles), so "clear" is proven and "too close" holds for the padded obstacle.
    """
    count = len(evaluator.names)
    if count == 0:
        return []
    found: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
    lipschitz = evaluator.lipschitz  # per function: the circle's radius at its pose
    edges = np.linspace(-math.pi, math.pi, INITIAL_SAMPLES + 1)
    knots = [edges] * count
    if seeds is not None:
        knots = [np.unique(np.concatenate([edges, extra])) for extra in seeds]
    sizes = np.array([k.size for k in knots])
    fids = np.repeat(np.arange(count), sizes)
    angles = np.concatenate(knots)
    values = evaluator.lower_bounds(fids, angles)
    # Intervals as parallel arrays: function id, ends, and the values at both ends.
    inner = np.ones(angles.size, dtype=bool)
    inner[np.cumsum(sizes) - 1] = False  # no interval from one function's π to the next
    fid = fids[inner]
    a = angles[inner]
    b = angles[1:][inner[:-1]]
    va, vb = values[inner], values[1:][inner[:-1]]
    steps = np.arange(1, SPLIT) / SPLIT
    budget = MAX_EVALUATIONS * evaluator.poses
    while fid.size:
        width = b - a
        swing = lipschitz[fid] * width
        clear = 0.5 * (va + vb - swing) >= margin
        close = 0.5 * (va + vb + swing) < margin
        colliding_end = (va < margin) | (vb < margin)
        close |= colliding_end & (width <= ARC_TOL) & ~clear
        # Both ends clear and the interval tiny: the dip inside is below R·GRAZE_TOL/2.
        clear |= ~colliding_end & (width <= GRAZE_TOL)
        split = ~(clear | close)
        bracket = split & ((va < margin) != (vb < margin)) & (width > 4.0 * CROSSING_STEP)
        uniform = split & ~bracket
        budget -= int(uniform.sum()) * (SPLIT - 1) + int(bracket.sum()) * 2 * (GRADED + 1)
        if budget < 0:
            close |= split  # out of budget: what is undecided counts as too close
            split[:] = uniform[:] = bracket[:] = False
        found.append((fid[close], a[close], b[close]))
        if not split.any():
            break
        groups = []
        for pick, inner_of in ((uniform, None), (bracket, margin)):
            if pick.any():
                fa, aa, bb, vaa, vbb = fid[pick], a[pick], b[pick], va[pick], vb[pick]
                if inner_of is None:
                    inner = aa[:, None] + (bb - aa)[:, None] * steps
                else:
                    inner = _graded_points(aa, bb, vaa - inner_of, vbb - inner_of)
                groups.append((fa, aa, bb, vaa, vbb, inner))
        news = evaluator.lower_bounds(
            np.concatenate([np.repeat(g[0], g[5].shape[1]) for g in groups]),
            np.concatenate([g[5].ravel() for g in groups]),
        )
        parts, start = [], 0
        for fa, aa, bb, vaa, vbb, inner in groups:
            new = news[start : start + inner.size].reshape(inner.shape)
            start += inner.size
            pieces = inner.shape[1] + 1
            knots = np.empty((aa.size, pieces + 1))  # column_stack costs more at this size
            knots[:, 0], knots[:, 1:-1], knots[:, -1] = aa, inner, bb
            vals = np.empty_like(knots)
            vals[:, 0], vals[:, 1:-1], vals[:, -1] = vaa, new, vbb
            parts.append(
                (
                    np.repeat(fa, pieces),
                    knots[:, :-1].ravel(),
                    knots[:, 1:].ravel(),
                    vals[:, :-1].ravel(),
                    vals[:, 1:].ravel(),
                )
            )
        fid, a, b, va, vb = (np.concatenate(column) for column in zip(*parts, strict=True))
    return _merge_per_function(count, found)


def _hint_angles(names: Sequence[str], hint: ObstacleArcs | None) -> list[np.ndarray] | None:
    """Per function, extra first-round samples: a geometric ladder either side of each
    free/forbidden transition of the hint, so a transition that moved a little between
    neighbouring poses is bracketed tightly, with graded samples around it, from the start."""
    if hint is None:
        return None
    out = []
    for name in names:
        forbidden = hint.forbidden_by.get(name)
        ends = (
            np.array([x for arc in forbidden.intervals for x in arc])
            if forbidden is not None
            else np.empty(0)
        )
        ends = ends[np.abs(ends) < math.pi - HINT_LADDER[-1]]  # ±π is a cut, not a transition
        ladder = (ends[:, None] + np.concatenate([-HINT_LADDER, HINT_LADDER])).ravel()
        out.append(ladder)
    return out


def _graded_points(a: np.ndarray, b: np.ndarray, fa: np.ndarray, fb: np.ndarray) -> np.ndarray:
    """Sample angles (I, 2·GRADED + 2) inside intervals [a, b] whose ends lie on either side of
    the margin (fa, fb: clearance less margin, opposite signs): two points ``CROSSING_STEP``
    either side of the secant estimate of the crossing, and geometric steps out to both ends.

    Near a crossing the clearance is about s·|α − α_c|, so Lipschitz certificates need
    sub-intervals whose width grows in proportion to the distance from α_c; uniform splitting
    would spend a round per factor of six on each transition instead.
    """
    w = b - a
    root = a + w * np.clip(fa / (fa - fb), 0.0, 1.0)
    root = np.clip(root, a + 2.0 * CROSSING_STEP, b - 2.0 * CROSSING_STEP)
    j = np.arange(GRADED + 1) / (GRADED + 1)
    left = (root - a - CROSSING_STEP) / CROSSING_STEP
    right = (b - root - CROSSING_STEP) / CROSSING_STEP
    # Offsets CROSSING_STEP·g^j with g chosen so that the last step just reaches the end.
    below = root[:, None] - CROSSING_STEP * np.power(left[:, None], j[::-1])
    above = root[:, None] + CROSSING_STEP * np.power(right[:, None], j)
    return np.concatenate([below, above], axis=1)


def _merge_per_function(count: int, found) -> list[list[tuple[float, float]]]:
    """Sorted, merged interval lists per function id from (fid, a, b) batches."""
    out: list[list[tuple[float, float]]] = [[] for _ in range(count)]
    if not found:
        return out
    fid = np.concatenate([f for f, _, _ in found])
    a = np.concatenate([x for _, x, _ in found])
    b = np.concatenate([x for _, _, x in found])
    # Splitting can leave zero-width pieces (repeated knots); they carry no measure, and
    # without them the pieces of one function are a partition of [−π, π] that never overlaps.
    keep = b > a
    fid, a, b = fid[keep], a[keep], b[keep]
    if not fid.size:
        return out
    order = np.lexsort((a, fid))
    fid, a, b = fid[order], a[order], b[order]
    # So a run continues while each piece starts where the previous one ended.
    starts = np.ones(fid.size, dtype=bool)
    starts[1:] = (fid[1:] != fid[:-1]) | (a[1:] - b[:-1] > ArcSet.TOL)
    first = np.flatnonzero(starts)
    last = np.append(first[1:], fid.size) - 1
    for f, lo, hi in zip(fid[first].tolist(), a[first].tolist(), b[last].tolist(), strict=True):
        out[f].append((lo, hi))
    return out


@dataclass(frozen=True)
class _Circles:
    """The α-independent geometry of P poses, rows in the base frame (m): the circle's centre,
    its reference vectors scaled by the radius (R e1, R e2), the shoulder and the wrist."""

    center: np.ndarray
    re1: np.ndarray
    re2: np.ndarray
    shoulder: np.ndarray
    wrist: np.ndarray
    radius: np.ndarray

    @classmethod
    def of(cls, circle) -> _Circles:
        R = circle.radius
        return cls(
            circle.center[None],
            (R * circle.e1)[None],
            (R * circle.e2)[None],
            circle.shoulder[None],
            circle.wrist[None],
            np.array([R]),
        )


class _BatchEvaluator:
    """Clearance lower bounds of the moving links to many (function, α) rows at once.

    A function is one obstacle (or moving self-collision pair) at one pose. Every function
    that is a distance to a segment (capsules, cylinders through their enveloping capsule, the
    fixed links of the self pairs) shares one vectorised segment-segment call per evaluation;
    spheres, boxes and planes get one call per kind, and only meshes go through FCL.

    Attributes:
        names: per function, the obstacle's (or self pair's) name.
        pose: per function, the index of its pose.
        lipschitz: per function, the rate (m/rad) at which its clearance can change with α:
            the circle's radius, since no point of the moving links moves faster.
        poses: how many poses the functions belong to.
    """

    def __init__(
        self,
        scene: Scene,
        model,
        circles: _Circles,
        pose: np.ndarray,
        indices: Sequence[int],
        self_pairs: Sequence[tuple[str, str, tuple]] = (),
        ctx: _PoseContext | None = None,
    ):
        self.ctx = ctx  # the single-pose context, for FCL (meshes); None on paths
        self.indices = list(indices)
        obstacles = [scene.obstacles[i] for i in self.indices]
        self.names = [o.name for o in obstacles]
        kinds = []
        # Per function: the segment (a, b) and radius of segment-like ones, and which of the
        # two moving links it concerns (self pairs concern one).
        ends = np.full((len(obstacles), 2, 3), np.nan)
        reach = np.full(len(obstacles), np.nan)
        links = np.ones((len(obstacles), 2), dtype=bool)
        for f, o in enumerate(obstacles):
            if isinstance(o, (Capsule, Cylinder)):
                # A cylinder is certified through its enveloping capsule: the distance to that
                # is a lower bound, conservative only near the flat ends, and far cheaper than
                # the cylinder's own line search.
                kinds.append("segment")
                ends[f] = o.axis_segment()
                reach[f] = o.radius
            elif isinstance(o, Sphere):
                # A sphere is a capsule of zero length: one call fewer per evaluation.
                kinds.append("segment")
                ends[f] = (o.center, o.center)
                reach[f] = o.radius
            else:
                kinds.append(o.kind if o.exact else "fcl")
        pose = list(np.asarray(pose, dtype=np.int64))
        for name, moving, (q0, q1, rq) in self_pairs:
            self.names.append(name)
            kinds.append("segment")
            ends = np.concatenate([ends, np.array([[q0, q1]])])
            reach = np.append(reach, rq)
            links = np.concatenate([links, np.array([[link == moving for link in MOVING_LINKS]])])
            pose.append(0)
        self.pose = np.array(pose, dtype=np.int64)
        self.allowance = np.array([FCL_ALLOWANCE if k == "fcl" else 0.0 for k in kinds])
        self.kind_names = sorted(set(kinds))
        self.kind_of = np.array([self.kind_names.index(k) for k in kinds], dtype=np.int64)
        self.ends, self.reach, self.links = ends, reach, links
        self.radii = np.array([model.radius(link) for link in MOVING_LINKS])
        self.params = scene._params
        self.global_index = np.array(self.indices, dtype=np.int64)
        self.circles = circles
        self.lipschitz = np.maximum(circles.radius[self.pose], 1e-12)
        self.poses = len(circles.radius)
        self.queries = np.zeros(self.poses, dtype=np.int64)

    @classmethod
    def at_pose(cls, ctx: _PoseContext, near: Sequence[int]) -> _BatchEvaluator:
        """The near obstacles and, if enabled, the moving self pairs of one pose."""
        fixed = {name: (p0, p1, r) for name, p0, p1, r in ctx.fixed}
        pairs = []
        if ctx.model.self_collision:
            for a, b in SELF_PAIRS:
                if a in MOVING_LINKS or b in MOVING_LINKS:
                    moving, other = (a, b) if a in MOVING_LINKS else (b, a)
                    pairs.append((f"self:{a}~{b}", moving, fixed[other]))
        return cls(
            ctx.scene,
            ctx.model,
            _Circles.of(ctx.circle),
            np.zeros(len(near), dtype=np.int64),
            near,
            pairs,
            ctx,
        )

    def lower_bounds(self, fid: np.ndarray, alphas: np.ndarray) -> np.ndarray:
        """Lower bounds (m) of the clearance of rows (function id, α): exact values, and FCL
        values less their allowance."""
        K = fid.size
        if self.poses == 1:
            pose = None
            self.queries[0] += 2 * K
        else:
            pose = self.pose[fid]
            self.queries += 2 * np.bincount(pose, minlength=self.poses)
        c = self.circles
        # One pose broadcasts its row; several gather theirs.
        at = 0 if self.poses == 1 else pose
        # Both moving links stacked: rows 0..K-1 the upper arm S-E, rows K..2K-1 the forearm E-W.
        p0 = np.empty((2 * K, 3))
        p1 = np.empty((2 * K, 3))
        E = p1[:K]
        np.multiply(np.cos(alphas)[:, None], c.re1[at], out=E)
        E += np.sin(alphas)[:, None] * c.re2[at]
        E += c.center[at]
        p0[:K] = c.shoulder[at]
        p0[K:] = E
        p1[K:] = c.wrist[at]
        link = np.zeros(2 * K, dtype=np.int64)
        link[K:] = 1
        fid2 = np.concatenate([fid, fid])
        out = np.empty(2 * K)
        kinds = self.kind_of[fid2]
        for code, kind in enumerate(self.kind_names):
            if len(self.kind_names) == 1:
                out = self._kind_distances(kind, fid2, p0, p1, link)
                break
            rows = np.flatnonzero(kinds == code)
            if rows.size:
                out[rows] = self._kind_distances(kind, fid2[rows], p0[rows], p1[rows], link[rows])
        out -= self.radii[link]
        return np.minimum(out[:K], out[K:]) - self.allowance[fid]

    def _kind_distances(self, kind, fid, p0, p1, link):
        """Distances from the link axes (not yet less the link radius) to each row's function."""
        if kind == "segment":
            ends = self.ends[fid]
            d = dist.segment_segment_distance(p0, p1, ends[:, 0], ends[:, 1]) - self.reach[fid]
            return np.where(self.links[fid, link], d, np.inf)
        if kind == "fcl":
            ctx = self.ctx
            d = np.empty(fid.size)
            for f in np.unique(fid):
                index = self.indices[f]
                for li, name in enumerate(MOVING_LINKS):
                    pick = np.flatnonzero((fid == f) & (link == li))
                    if pick.size:
                        # The FCL capsule carries the link radius; add it back here.
                        r = self.radii[li]
                        d[pick] = ctx._fcl_distances(index, p0[pick], p1[pick], r, name)[0] + r
            return d
        # Inside a box only "≤ 0" matters for the certificates, so the depth is skipped.
        rows = self.global_index[fid]
        return _exact_distances(kind, self.params[kind], rows, p0, p1, signed=False)


def _exact_parameters(kind: str, obstacles: list) -> dict[str, np.ndarray]:
    """Stacked parameters of the obstacles of one kind, one row per function (NaN elsewhere)."""

    def stack(get, shape):
        return np.array([get(o) if o is not None else np.full(shape, np.nan) for o in obstacles])

    if kind == "sphere":
        return {"c": stack(lambda o: o.center, 3), "r": stack(lambda o: o.radius, ())}
    if kind == "capsule":
        return {
            "a": stack(lambda o: o.axis_segment()[0], 3),
            "b": stack(lambda o: o.axis_segment()[1], 3),
            "r": stack(lambda o: o.radius, ()),
        }
    if kind == "box":
        return {
            "R": stack(lambda o: o.pose[:3, :3], (3, 3)),
            "t": stack(lambda o: o.pose[:3, 3], 3),
            "h": stack(lambda o: 0.5 * o.size, 3),
        }
    if kind == "plane":
        return {"n": stack(lambda o: o.normal, 3), "d": stack(lambda o: o.offset, ())}
    if kind == "cylinder":
        return {
            "R": stack(lambda o: o.pose[:3, :3], (3, 3)),
            "t": stack(lambda o: o.pose[:3, 3], 3),
            "h": stack(lambda o: 0.5 * o.length, ()),
            "a": stack(lambda o: o.axis_segment()[0], 3),
            "b": stack(lambda o: o.axis_segment()[1], 3),
            "r": stack(lambda o: o.radius, ()),
        }
    raise AssertionError(kind)


def _exact_distances(
    kind: str, params, fid: np.ndarray, p0: np.ndarray, p1: np.ndarray, signed: bool = True
):
    """Signed distances from segments to the obstacle of each row (one kind), no witnesses.

    With ``signed=False``, cheaper values that still decide "within a margin or not": a
    segment inside a box gets 0 instead of minus its depth, and a cylinder the distance to its
    enveloping capsule (a lower bound, off only near the flat ends).
    """
    if kind == "sphere":
        return dist.segment_point_distance(p0, p1, params["c"][fid]) - params["r"][fid]
    if kind == "capsule":
        d = dist.segment_segment_distance(p0, p1, params["a"][fid], params["b"][fid])
        return d - params["r"][fid]
    if kind == "box":
        R, t = params["R"][fid], params["t"][fid]
        local0 = np.einsum("kji,kj->ki", R, p0 - t)
        local1 = np.einsum("kji,kj->ki", R, p1 - t)
        if not signed:
            return dist.segment_box_distance(local0, local1, params["h"][fid])
        return dist.segment_box(local0, local1, params["h"][fid])[0]
    if kind == "plane":
        n, offset = params["n"][fid], params["d"][fid]
        h0 = np.einsum("ki,ki->k", p0, n)
        h1 = np.einsum("ki,ki->k", p1, n)
        return np.minimum(h0, h1) - offset
    if kind == "cylinder":
        if not signed:
            d = dist.segment_segment_distance(p0, p1, params["a"][fid], params["b"][fid])
            return d - params["r"][fid]
        R, t = params["R"][fid], params["t"][fid]
        local0 = np.einsum("kji,kj->ki", R, p0 - t)
        local1 = np.einsum("kji,kj->ki", R, p1 - t)
        return dist.segment_cylinder(local0, local1, params["r"][fid], params["h"][fid])[0]
    raise AssertionError(kind)


def _fraction(a: np.ndarray, b: np.ndarray, p: np.ndarray) -> np.ndarray:
    """The parameter t of p on segments a→b (clamped to [0, 1])."""
    d = b - a
    dd = np.einsum("ki,ki->k", d, d)
    return np.clip(np.einsum("ki,ki->k", p - a, d) / np.where(dd > 0.0, dd, 1.0), 0.0, 1.0)


def _broadcast(points, K):
    return tuple(np.broadcast_to(p, (K, 3)) for p in points)


def _frames_along(axes: np.ndarray) -> np.ndarray:
    """Rotations (K, 3, 3) whose z columns point along the given (K, 3) axes."""
    norm = np.linalg.norm(axes, axis=1, keepdims=True)
    z = np.where(norm > 1e-12, axes / np.where(norm > 1e-12, norm, 1.0), [0.0, 0.0, 1.0])
    helper = np.where(np.abs(z[:, :1]) < 0.9, [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
    x = _cross_rows(helper, z)
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    return np.stack([x, _cross_rows(z, x), z], axis=2)


def _cross_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross products of (K, 3) arrays (np.cross is slow on small batches)."""
    return np.column_stack(
        [
            a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1],
            a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2],
            a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0],
        ]
    )


def _fcl_capsule(p0: np.ndarray, p1: np.ndarray, radius: float):
    """A python-fcl capsule object around the segment p0-p1."""
    import fcl

    length = float(np.linalg.norm(p1 - p0))
    geometry = fcl.Capsule(radius, max(length, 1e-9))
    # python-fcl's CollisionObject holds a reference to its geometry.
    return fcl.CollisionObject(
        geometry, fcl.Transform(_frames_along((p1 - p0)[None])[0], 0.5 * (p0 + p1))
    )
