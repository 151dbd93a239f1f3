"""Obstacle shapes in the arm's base frame: sphere, box, capsule, cylinder, mesh, half-space.

Every kind has an exact signed distance. Spheres, boxes, capsules, cylinders and half-spaces
have closed forms (:mod:`resolver.scene.distance`); meshes go through coal
(:mod:`resolver.scene.mesh_backend`) and point clouds through a box tree
(:mod:`resolver.scene.point_cloud`), both exact to rounding, so certificates need no padding.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field, replace

import numpy as np

from ..errors import InvalidInput
from ..model.pose import pose_rows
from ..validate import brief, finite_number
from . import distance as dist
from .mesh_backend import MeshGeometry
from .mesh_file import DEFAULT_MAX_TRIANGLES, read_mesh
from .point_cloud import DEFAULT_MAX_POINTS, PointCloudGeometry, read_point_cloud
from .results import CollisionQueryError

# ---------------------------------------------------------------- obstacles


def _pose(value: object, field: str) -> np.ndarray:
    if value is None:
        return np.eye(4)
    rows = pose_rows(value, field)
    return np.array([*rows, 0.0, 0.0, 0.0, 1.0]).reshape(4, 4)


def _positive(value: object, field: str) -> float:
    what = "a positive finite size in m"
    ok = isinstance(value, (int, float, np.floating, np.integer)) and not isinstance(value, bool)
    number = finite_number(value, field, what) if ok else math.nan
    if not number > 0.0:
        raise InvalidInput(f"{field}: expected {what}, got {brief(value)}")
    return number


def _vector(value: object, size: int, field: str) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise InvalidInput(f"{field}: expected {size} finite numbers, got {brief(value)}") from None
    if arr.shape != (size,) or not np.isfinite(arr).all():
        raise InvalidInput(f"{field}: expected {size} finite numbers, got {brief(value)}")
    return arr


@dataclass(frozen=True, eq=False)
class Obstacle:
    """Base of all obstacles. ``name`` labels it in messages and reports."""

    name: str | None = field(default=None, kw_only=True)

    kind = "obstacle"
    exact = True
    closed_form = True
    """False for kinds measured by a geometry backend (meshes, point clouds): those answer
    :meth:`capsule_distances` in batches instead of the stacked closed forms."""

    def bounding_sphere(self) -> tuple[np.ndarray, float]:
        """Centre (3,) and radius (m) of a sphere containing the obstacle."""
        raise NotImplementedError

    def segment_distance(self, p0: np.ndarray, p1: np.ndarray):
        """Exact signed distance from K segments (base frame), see :mod:`resolver.distance`."""
        raise NotImplementedError

    def fcl_geometry(self):
        raise NotImplementedError

    def moved(self, transform: np.ndarray) -> Obstacle:
        """The same obstacle, same name, moved by the rigid ``transform`` (4×4): a point x of
        it goes to ``transform · x``. Maps a scene from one base frame into another."""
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
        direction = unit_vectors(on_seg - c)
        return d - self.radius, on_seg, c + self.radius * direction

    def fcl_geometry(self):
        import fcl

        return fcl.Sphere(self.radius), _translation(self.center)

    def moved(self, transform: np.ndarray) -> Sphere:
        M = _pose(transform, "transform")
        return replace(self, center=M[:3, :3] @ self.center + M[:3, 3])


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

    def moved(self, transform: np.ndarray) -> Box:
        return replace(self, pose=_pose(transform, "transform") @ self.pose)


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

    def moved(self, transform: np.ndarray) -> _AxialSolid:
        return replace(self, pose=_pose(transform, "transform") @ self.pose)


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
        direction = unit_vectors(on_seg - on_axis)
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


class _BackendObstacle(Obstacle):
    """An obstacle whose exact distances come from a geometry object (``self.geometry``) with
    ``capsule_distances(p0, p1, radius, cutoff)`` and ``closest_points(p0, p1, radius)``."""

    closed_form = False
    cutoff_pays = True
    """Whether the backend's cutoff prefilter (box bounds for far capsules) is passed on; where
    it was measured to cost more than it saves, the exact value is computed instead."""

    def capsule_distances(
        self,
        p0: np.ndarray,
        p1: np.ndarray,
        radius: np.ndarray | float,
        cutoff: float | None,
        link: str = "link",
    ) -> np.ndarray:
        """Signed clearances (K,) in m of capsules around K segments (base frame) of
        ``radius`` (scalar or (K,), m): exact below ``cutoff`` (m), and above it possibly only
        a lower bound that is itself above ``cutoff`` (None: exact everywhere). ``link`` names
        the capsules in a :class:`CollisionQueryError`."""
        try:
            cut = cutoff if self.cutoff_pays else None
            return self.geometry.capsule_distances(p0, p1, radius, cutoff=cut)
        except CollisionQueryError as exc:
            raise CollisionQueryError(f"{link} vs {self._label()!r}: {exc}") from None

    def closest_points(
        self, p0: np.ndarray, p1: np.ndarray, radius: np.ndarray | float, link: str = "link"
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Exact signed clearances (K,) of capsules, with the witness on each capsule's surface
        and on the obstacle, (K, 3) each, base frame, m."""
        try:
            return self.geometry.closest_points(p0, p1, radius)
        except CollisionQueryError as exc:
            raise CollisionQueryError(f"{link} vs {self._label()!r}: {exc}") from None

    def segment_distance(self, p0, p1):
        return self.closest_points(p0, p1, 0.0)


@dataclass(frozen=True, eq=False)
class Mesh(_BackendObstacle):
    """A triangle mesh: vertices (V, 3) in m and faces (F, 3) of vertex indices, placed by
    ``pose`` (4×4, base frame). Distances are exact (coal, :mod:`resolver.scene.mesh_backend`).

    With ``convex=True`` the convex hull of the vertices is used. Otherwise the triangles
    themselves: a watertight mesh is a solid by default (``solid=None``), so a link inside it or
    cutting its surface gets a negative clearance (no deeper than the true depth); an open mesh,
    or ``solid=False``, counts its surface only. ``solid=True`` on a mesh that is not
    watertight raises :class:`InvalidInput`.
    """

    vertices: np.ndarray
    faces: np.ndarray
    pose: np.ndarray | None = None
    convex: bool = True
    solid: bool | None = None
    kind = "mesh"
    # Certified arcs beside a 5,000-triangle torus: 72 ms a pose exact, 156 ms with the
    # prefilter, whose leaf-box bounds cost more than the coal queries they save.
    cutoff_pays = False

    def __post_init__(self) -> None:
        label = self._label()
        try:
            v = np.asarray(self.vertices, dtype=float)
            f = np.asarray(self.faces)
        except (TypeError, ValueError, OverflowError):
            raise InvalidInput(f"{label}: vertices and faces must be numeric arrays") from None
        if v.ndim != 2 or v.shape[1] != 3 or v.shape[0] < 3 or not np.isfinite(v).all():
            raise InvalidInput(
                f"{label}.vertices: expected at least 3 finite points of shape (V, 3), got "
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
        if not isinstance(self.convex, (bool, np.bool_)):
            raise InvalidInput(f"{label}.convex: expected true or false, got {self.convex!r}")
        if self.solid is not None and not isinstance(self.solid, (bool, np.bool_)):
            raise InvalidInput(
                f"{label}.solid: expected true, false or None (solid when watertight), got "
                f"{self.solid!r}"
            )
        object.__setattr__(self, "vertices", v)
        object.__setattr__(self, "faces", f.astype(np.int64))
        object.__setattr__(self, "pose", _pose(self.pose, f"{label}.pose"))
        geometry = MeshGeometry(
            v, f, convex=bool(self.convex), solid=self.solid, pose=self.pose, name=label
        )
        object.__setattr__(self, "geometry", geometry)
        object.__setattr__(self, "solid", geometry.solid)

    @classmethod
    def from_file(
        cls,
        path: str,
        pose: np.ndarray | None = None,
        scale: float = 1.0,
        convex: bool = False,
        solid: bool | None = None,
        *,
        max_triangles: int = DEFAULT_MAX_TRIANGLES,
        name: str | None = None,
    ) -> Mesh:
        """A mesh read from an STL, OBJ or PLY file (trimesh), its coordinates multiplied by
        ``scale`` (0.001 for a file in mm), placed by ``pose``.

        Raises:
            InvalidInput: naming the file: missing, not a mesh, empty, non-finite vertices,
                more than ``max_triangles`` triangles, or ``solid=True`` on an open mesh.
        """
        vertices, faces = read_mesh(path, scale=scale, max_triangles=max_triangles)
        label = name or str(path).replace("\\", "/").rsplit("/", 1)[-1]
        try:
            return cls(vertices, faces, pose, convex=convex, solid=solid, name=label)
        except InvalidInput as exc:
            raise InvalidInput(f"{path}: {exc}") from None

    def moved(self, transform: np.ndarray) -> Mesh:
        out = copy.copy(self)
        # The triangle tree and the coal object live in the mesh's own frame: only the pose
        # changes, so nothing is rebuilt (a large mesh takes seconds to prepare).
        geometry = self.geometry.moved(_pose(transform, "transform"))
        object.__setattr__(out, "pose", geometry.pose)
        object.__setattr__(out, "geometry", geometry)
        return out

    @property
    def n_triangles(self) -> int:
        """Triangles the distance queries use (those of the hull when convex)."""
        return self.geometry.n_triangles

    def bounding_sphere(self):
        world = self.vertices @ self.pose[:3, :3].T + self.pose[:3, 3]
        center = 0.5 * (world.min(axis=0) + world.max(axis=0))
        return center, float(np.linalg.norm(world - center, axis=1).max())

    def fcl_geometry(self):
        """python-fcl's object (for the comparison in ``resolver bench obstacles`` only)."""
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
class PointCloud(_BackendObstacle):
    """A point cloud (a depth-camera or lidar scan): points (P, 3) in m, each a solid sphere
    of ``radius`` (m, ≥ 0), placed by ``pose`` (4×4, base frame). Distances are exact (branch
    and bound in a box tree, :mod:`resolver.scene.point_cloud`), and so are its forbidden arcs
    of α, in closed form (:mod:`resolver.scene.sphere_arcs`)."""

    points: np.ndarray
    radius: float
    pose: np.ndarray | None = None
    kind = "point_cloud"

    def __post_init__(self) -> None:
        label = self._label()
        object.__setattr__(self, "pose", _pose(self.pose, f"{label}.pose"))
        geometry = PointCloudGeometry(self.points, self.radius, pose=self.pose, name=label)
        object.__setattr__(self, "geometry", geometry)
        object.__setattr__(self, "points", geometry.points)  # base frame from here on
        object.__setattr__(self, "pose", np.eye(4))
        object.__setattr__(self, "radius", geometry.radius)

    @classmethod
    def from_file(
        cls,
        path: str,
        radius: float,
        pose: np.ndarray | None = None,
        *,
        max_points: int = DEFAULT_MAX_POINTS,
        name: str | None = None,
    ) -> PointCloud:
        """A cloud read from ``.npy`` (a (P, 3) array, m) or ``.ply`` (its vertices).

        Raises:
            InvalidInput: naming the file: missing, unreadable, empty, not (P, 3), non-finite,
                more than ``max_points`` points; or a bad radius.
        """
        points = read_point_cloud(path, max_points)
        label = name or str(path).replace("\\", "/").rsplit("/", 1)[-1]
        try:
            return cls(points, radius, pose, name=label)
        except InvalidInput as exc:
            raise InvalidInput(f"{path}: {exc}") from None

    def __len__(self) -> int:
        return int(self.points.shape[0])

    def moved(self, transform: np.ndarray) -> PointCloud:
        # The box tree is built on the points in the base frame, so it is built again.
        return PointCloud(self.points, self.radius, transform, name=self.name)

    def bounding_sphere(self):
        lo, hi = self.points.min(axis=0), self.points.max(axis=0)
        center = 0.5 * (lo + hi)
        return center, float(np.linalg.norm(self.points - center, axis=1).max()) + self.radius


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
                f"{self._label()}.offset: expected a finite offset in m, got {brief(offset)}"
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

    def moved(self, transform: np.ndarray) -> Plane:
        # normal·x ≤ offset with x = Rᵀ(x' − t) becomes (R normal)·x' ≤ offset + (R normal)·t.
        M = _pose(transform, "transform")
        normal = M[:3, :3] @ self.normal
        return replace(self, normal=normal, offset=self.offset + float(normal @ M[:3, 3]))


def unit_vectors(v: np.ndarray) -> np.ndarray:
    norm = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(norm > 0.0, norm, 1.0)


def _translation(p: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = p
    return T
