"""Exact capsule distances to point clouds (a depth-camera or lidar scan), through a box tree.

Each point of a :class:`PointCloudGeometry` is a solid sphere of the cloud's radius, so the
signed distance from a capsule (segment p0-p1, radius r) is ``min_p |segment − p| − r − ρ``,
and its negative is the exact penetration depth of the deepest sphere.

The minimum is found exactly without visiting every point, by branch and bound in an
:class:`~resolver.scene.aabb_tree.AABBTree` of the points, all K capsules at once. A k-d tree
queried for the points near samples of the segment (scipy's ``cKDTree``) was tried first: to
stay exact its balls must reach the best distance plus half the sample spacing, which gathered
thousands of candidates per capsule near a dense scan (0.25–0.45 s for 100 capsules against
10⁵ points, against tens of milliseconds here on the same loaded machine).

The certified arcs of α need no distances at all: :meth:`PointCloudGeometry.forbidden_arcs`
gives them exactly, each point's arc in closed form, through the same tree.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence

import numpy as np

from resolver.errors import InvalidInput
from resolver.model.pose import pose_rows
from resolver.scene.aabb_tree import AABBTree
from resolver.scene.capsule_input import check_capsules
from resolver.scene.distance import segment_point_distance
from resolver.scene.sphere_arcs import Link, tree_forbidden_arcs

DEFAULT_MAX_POINTS = 5_000_000
"""Largest cloud :func:`load_point_cloud` accepts unless told otherwise."""


class PointCloudGeometry:
    """A point cloud obstacle: every point a sphere of ``radius``.

    Args:
        points: (P, 3) point positions in m, in the cloud's frame.
        radius: the radius of each point's sphere, m (≥ 0): the sensor's noise or the voxel
            size the scan was filtered with.
        pose: (4, 4) pose of the cloud's frame in the base frame; identity when omitted.
        name: the name used in error messages.

    Raises:
        InvalidInput: an empty cloud, a wrong shape, non-finite points, a negative radius.
    """

    def __init__(
        self,
        points: np.ndarray,
        radius: float,
        pose: np.ndarray | None = None,
        name: str = "point_cloud",
    ) -> None:
        self.name = str(name)
        pts = _check_points(points, self.name)
        self.radius = _non_negative(radius, f"{self.name}.radius", "a radius in m, ≥ 0")
        if pose is not None:
            rows = pose_rows(pose, f"{self.name}.pose")
            T = np.array([*rows, 0.0, 0.0, 0.0, 1.0]).reshape(4, 4)
            pts = pts @ T[:3, :3].T + T[:3, 3]
        self.points = np.ascontiguousarray(pts)
        self._tree = AABBTree(self.points, self.points)

    def __len__(self) -> int:
        return int(self.points.shape[0])

    def capsule_distances(
        self,
        p0: np.ndarray,
        p1: np.ndarray,
        radius: np.ndarray | float,
        cutoff: float | None = None,
    ) -> np.ndarray:
        """Signed distances (m) from K capsules (ends p0, p1 (K, 3) in the base frame, radii
        (K,) or scalar) to the cloud: exact, negative by the depth of the deepest point sphere.

        With ``cutoff``, a capsule farther than ``cutoff`` from every point sphere may get a
        lower bound of its distance (above ``cutoff``) instead of the exact value.
        """
        p0, p1, r = check_capsules(p0, p1, radius, self.name)
        if p0.shape[0] == 0:
            return np.empty(0)
        pad = r + self.radius
        points = self.points

        def item_distance(seg: np.ndarray, item: np.ndarray) -> np.ndarray:
            return segment_point_distance(p0[seg], p1[seg], points[item])

        limit = None if cutoff is None else float(cutoff) + pad
        return self._tree.segment_distances(p0, p1, item_distance, limit) - pad

    def forbidden_arcs(
        self,
        links: Sequence[Link],
        center: np.ndarray,
        re1: np.ndarray,
        re2: np.ndarray,
        margin: float,
    ) -> tuple[list[tuple[float, float]], int]:
        """The α (rad) at which a moving link comes closer than ``margin`` (m) to the cloud,
        exactly, as sorted disjoint intervals within [−π, π], and the closed-form tests it took
        (:func:`resolver.scene.sphere_arcs.tree_forbidden_arcs`).

        Args:
            links: per moving link, its end that does not move with α (3,) and its capsule
                radius, base frame, m.
            center, re1, re2: the circle's centre and its radius times e1 and e2 (3,) each,
                base frame, m: the elbow is at ``center + cos α·re1 + sin α·re2``.
            margin: the clearance (m) below which an α is forbidden.
        """
        return tree_forbidden_arcs(
            self._tree, self.points, self.radius, links, center, re1, re2, margin
        )

    def closest_points(
        self, p0: np.ndarray, p1: np.ndarray, radius: np.ndarray | float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Signed distances (K,) with witnesses (base frame): the point of each capsule's
        surface nearest the cloud and the nearest point of the nearest point's sphere, (K, 3)
        each (the segment point and the cloud point themselves when they overlap). Checks
        every point for every capsule, O(K·P): for reports on a few capsules, not for hot
        paths."""
        p0, p1, r = check_capsules(p0, p1, radius, self.name)
        K = p0.shape[0]
        signed = self.capsule_distances(p0, p1, r)
        on_capsule = np.empty((K, 3))
        on_cloud = np.empty((K, 3))
        for k in range(K):
            n = len(self.points)
            d = segment_point_distance(
                np.broadcast_to(p0[k], (n, 3)), np.broadcast_to(p1[k], (n, 3)), self.points
            )
            c = self.points[int(np.argmin(d))]
            u = p1[k] - p0[k]
            uu = float(u @ u)
            x = p0[k] + (min(max(float((c - p0[k]) @ u) / uu, 0.0), 1.0) if uu else 0.0) * u
            gap = float(np.linalg.norm(c - x))
            if signed[k] > 0.0 and gap > 0.0:
                on_capsule[k] = x + (r[k] / gap) * (c - x)
                on_cloud[k] = c + (self.radius / gap) * (x - c)
            else:
                on_capsule[k], on_cloud[k] = x, c
        return signed, on_capsule, on_cloud


def read_point_cloud(path: str | os.PathLike, max_points: int = DEFAULT_MAX_POINTS) -> np.ndarray:
    """The points (P, 3), float, of a ``.npy`` (a (P, 3) numeric array, m) or ``.ply`` file
    (its vertices), as stored (no pose applied).

    Raises:
        InvalidInput: naming the file, when it is missing, not a regular file, of another type,
            unreadable, empty, not (P, 3), or holds more than ``max_points`` points.
    """
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise InvalidInput(f"{path}: point cloud file not found")
    ext = os.path.splitext(path)[1].lower()
    if ext == ".npy":
        try:
            points = np.load(path, allow_pickle=False)
        except (OSError, ValueError) as exc:
            raise InvalidInput(f"{path}: not a readable .npy array ({exc})") from None
    elif ext == ".ply":
        points = _read_ply_points(path)
    else:
        raise InvalidInput(f"{path}: expected a point cloud file .npy or .ply, got {ext!r}")
    points = np.asarray(points)
    if points.dtype.kind not in "fiu":
        raise InvalidInput(f"{path}: expected numeric points, got dtype {points.dtype}")
    if points.ndim != 2 or points.shape[1] != 3:
        raise InvalidInput(f"{path}: expected points of shape (P, 3), got {points.shape}")
    if points.shape[0] == 0:
        raise InvalidInput(f"{path}: the point cloud is empty")
    if points.shape[0] > max_points:
        raise InvalidInput(
            f"{path}: {points.shape[0]} points, more than the limit of {max_points} "
            "(downsample the scan, or raise max_points)"
        )
    return points.astype(float)  # finiteness: checked where the points are used, with the row


def load_point_cloud(
    path: str | os.PathLike,
    radius: float,
    pose: np.ndarray | None = None,
    max_points: int = DEFAULT_MAX_POINTS,
    name: str | None = None,
) -> PointCloudGeometry:
    """A :class:`PointCloudGeometry` from a file read by :func:`read_point_cloud`.

    Raises:
        InvalidInput: as :func:`read_point_cloud`, and for a bad radius or pose (prefixed with
            the file).
    """
    points = read_point_cloud(path, max_points)
    label = name or os.path.basename(os.fspath(path))
    try:
        return PointCloudGeometry(points, radius, pose=pose, name=label)
    except InvalidInput as exc:
        raise InvalidInput(f"{os.fspath(path)}: {exc}") from None


def _read_ply_points(path: str) -> np.ndarray:
    import trimesh  # only for .ply files

    try:
        loaded = trimesh.load(path, process=False)
    except Exception as exc:  # trimesh raises many types on malformed files
        raise InvalidInput(
            f"{path}: not a readable PLY file ({type(exc).__name__}: {exc})"
        ) from None
    vertices = getattr(loaded, "vertices", None)
    if vertices is None:
        raise InvalidInput(f"{path}: the PLY file holds no vertices")
    return np.asarray(vertices)


def _check_points(points: object, name: str) -> np.ndarray:
    try:
        pts = np.asarray(points, dtype=float)
    except (TypeError, ValueError):
        raise InvalidInput(f"{name}.points: expected a numeric (P, 3) array in m") from None
    if pts.ndim != 2 or pts.shape[1] != 3 or pts.shape[0] < 1:
        raise InvalidInput(
            f"{name}.points: expected at least one point of shape (P, 3), got shape {pts.shape}"
        )
    bad = ~np.isfinite(pts).all(axis=1)
    if bad.any():
        row = int(np.flatnonzero(bad)[0])
        raise InvalidInput(
            f"{name}.points: {int(bad.sum())} points are not finite, first row {row}: "
            f"{pts[row].tolist()}"
        )
    return pts


def _non_negative(value: object, field: str, what: str) -> float:
    if isinstance(value, (str, bytes, bool)):
        raise InvalidInput(f"{field}: expected {what}, got {value!r}")
    try:
        number = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise InvalidInput(f"{field}: expected {what}, got {value!r}") from None
    if not math.isfinite(number) or number < 0.0:
        raise InvalidInput(f"{field}: expected {what}, got {value!r}")
    return number
