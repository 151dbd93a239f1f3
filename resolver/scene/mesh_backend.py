"""Exact signed distances from capsules (segment-swept spheres) to triangle meshes, with coal.

A :class:`MeshGeometry` holds one mesh, placed in the base frame by a pose, and answers
:meth:`MeshGeometry.capsule_distances` for K capsules at once. coal (the maintained successor
of FCL) measures the distance d from each capsule's segment to the mesh; the capsule of radius
r is then d − r away. Against the closed-form segment-box distance coal is exact to rounding
(about 4e-16 m), where python-fcl's GJK over-estimated by 5e-4 m to 0.12 m.

Three kinds of mesh, decided at construction:

- **convex** (``convex=True``): the convex hull of the vertices, a solid. coal's GJK/EPA gives
  the exact signed distance of the segment, minus its penetration depth when it enters the
  hull; less r, that is exactly the capsule's.
- **solid** (watertight, the default for a watertight mesh): the closed volume. Outside, the
  distance to the surface is exact. A capsule that cuts the surface gets d − r ≤ 0 (d ≤ 0, coal's
  depth of the segment against one triangle, when the segment itself crosses). A capsule wholly
  inside gets ``−(d + r)``, d the distance from its segment to the surface. Both are negative
  and no deeper than the true penetration depth (an upper bound of the signed distance, the
  convention of the lean box and cylinder distances): any overlap is reported as a collision,
  never as a positive distance.
- **surface** (an open mesh, or ``solid=False``): only the triangles count, d − r (negative
  when the capsule cuts a triangle, again a bound of the depth).

Whether a capsule clear of the surface of a solid lies inside it is decided from the closest
point coal returns, by the sign against the angle-weighted pseudo-normal of the closest
feature (face, edge or vertex; Bærentzen and Aanæs 2005), which is exact for a closed,
consistently oriented mesh. When that sign is unclear (a knife edge, a degenerate triangle) the
generalized winding number of the point decides it.

coal and trimesh are imported here at module top: load this module only when meshes are used.
"""

from __future__ import annotations

import math

import coal
import numpy as np
import trimesh
from scipy.spatial import ConvexHull, QhullError

from resolver.errors import InvalidInput
from resolver.model.pose import pose_rows
from resolver.scene.aabb_tree import AABBTree
from resolver.scene.capsule_input import check_capsules
from resolver.scene.results import CollisionQueryError

FEATURE_TOL = 1e-9
"""Barycentric coordinate below which the closest point counts as on an edge or a vertex."""

SIGN_TOL = 0.05
"""Smallest |cos| between the offset to the closest point and the feature's pseudo-normal that
decides inside or outside; below it the winding number decides."""

GJK_TOLERANCE = 1e-12
"""coal's GJK and EPA stopping tolerance. At its default of 1e-6 distances were off by up to
6e-7 m on a box-shaped mesh; from 1e-9 down they agree with the closed form to 6e-16 m."""

RAY_DIRECTIONS = tuple(
    np.array(u) / np.linalg.norm(u)
    for u in ([0.5413, 0.2945, 0.7877], [-0.3178, 0.8846, 0.3414], [0.7191, -0.4527, -0.5271])
)
"""Directions of the parity rays: generic, so no face, edge or axis is parallel to them."""

RAY_EDGE_TOL = 1e-9
"""A ray that meets a triangle within this barycentric margin of its edges is unclear (it may
be counted twice or not at all there) and is cast again along the next direction."""

_CAPSULE_CACHE_LIMIT = 256


class MeshGeometry:
    """A triangle mesh obstacle with exact capsule distances.

    Args:
        vertices: (V, 3) vertex positions in m, in the mesh's own frame.
        faces: (F, 3) integer vertex indices of the triangles.
        convex: use the convex hull of the vertices (a solid) instead of the triangles.
        solid: whether the mesh encloses a solid volume. ``None`` (default): solid when the
            mesh is watertight (every edge shared by exactly two triangles) or convex.
            ``True`` on a mesh that is not watertight raises :class:`InvalidInput`.
        pose: (4, 4) pose of the mesh frame in the base frame; identity when omitted.
        name: the name used in error messages.

    Raises:
        InvalidInput: bad shapes, non-finite vertices, out-of-range indices, a flat convex
            mesh, or ``solid=True`` for a mesh that is not watertight.
    """

    def __init__(
        self,
        vertices: np.ndarray,
        faces: np.ndarray,
        convex: bool = False,
        solid: bool | None = None,
        pose: np.ndarray | None = None,
        name: str = "mesh",
    ) -> None:
        self.name = str(name)
        v, f = _check_arrays(vertices, faces, self.name)
        self.pose = np.eye(4) if pose is None else _pose(pose, f"{self.name}.pose")
        self.convex = bool(convex)
        # trimesh merges duplicate vertices (an STL repeats them per triangle), which the
        # watertightness test and the edge pseudo-normals need.
        mesh = trimesh.Trimesh(v, f, process=True)
        self.watertight = bool(mesh.is_watertight)
        if self.convex:
            if solid is False:
                raise InvalidInput(
                    f"{self.name}.solid: a convex hull is a solid, got solid=False with "
                    "convex=True (use convex=False, solid=False for a surface)"
                )
            mesh = _hull(v, self.name)  # of every vertex given, as documented
            self.solid = True
        elif solid is None:
            self.solid = self.watertight
        elif solid:
            if not self.watertight:
                open_edges = _open_edge_count(mesh.faces)
                raise InvalidInput(
                    f"{self.name}.solid: solid=True needs a watertight mesh (every edge shared by "
                    f"exactly two triangles), this one has {open_edges} edges that are not; "
                    "use solid=False to count its surface only"
                )
            self.solid = True
        else:
            self.solid = False
        if self.solid and not self.convex:
            mesh = _outward(mesh)
        self.vertices = np.ascontiguousarray(mesh.vertices, dtype=float)
        self.faces = np.ascontiguousarray(mesh.faces, dtype=np.int64)
        tri = self.vertices[self.faces]
        self._tree = AABBTree(tri.min(axis=1), tri.max(axis=1), leaf_size=8)
        self._anchors = np.ascontiguousarray(tri[:, 0])  # a point on each triangle
        self._geometry = _coal_geometry(self.vertices, self.faces, self.convex)
        self._request = coal.DistanceRequest()
        self._request.enable_signed_distance = True
        self._request.gjk_tolerance = GJK_TOLERANCE
        self._request.epa_tolerance = GJK_TOLERANCE
        self._identity = coal.Transform3s()
        self._segments: dict[float, coal.Capsule] = {}
        if self.solid and not self.convex:
            self._normals = _pseudo_normals(self.vertices, self.faces)

    def __getstate__(self) -> dict:
        # coal objects do not pickle: keep the inputs and rebuild (for process pools).
        return {
            "vertices": self.vertices,
            "faces": self.faces,
            "convex": self.convex,
            "solid": self.solid,
            "pose": self.pose,
            "name": self.name,
            "watertight": self.watertight,
        }

    def __setstate__(self, state: dict) -> None:
        watertight = state.pop("watertight")
        self.__init__(**state)
        self.watertight = watertight  # of the original input, before hull or repair

    def moved(self, transform: np.ndarray) -> MeshGeometry:
        """The same mesh placed by ``transform · pose`` (transform a rigid 4×4): queries run
        in the mesh frame, so the trees, the coal object and the caches are shared."""
        # Not copy.copy: that goes through __getstate__/__setstate__, which rebuild everything.
        out = object.__new__(MeshGeometry)
        out.__dict__.update(self.__dict__)
        out.pose = np.asarray(transform, dtype=float) @ self.pose
        return out

    @property
    def n_triangles(self) -> int:
        """Number of triangles used (the hull's when convex)."""
        return int(self.faces.shape[0])

    @property
    def kind(self) -> str:
        """``"convex"``, ``"solid"`` or ``"surface"``: how distances are signed."""
        return "convex" if self.convex else ("solid" if self.solid else "surface")

    def capsule_distances(
        self,
        p0: np.ndarray,
        p1: np.ndarray,
        radius: np.ndarray | float,
        cutoff: float | None = None,
    ) -> np.ndarray:
        """Signed distances (m) from K capsules to the mesh.

        Args:
            p0, p1: (K, 3) segment ends in the base frame, m.
            radius: (K,) or scalar capsule radii, m (≥ 0; 0 gives the segment itself).
            cutoff: when given, a capsule that no leaf box of the triangle tree comes within
                ``cutoff`` of gets the box lower bound (above ``cutoff``) instead of the exact
                distance, or, when a parity ray finds it inside a solid, minus that bound less
                its radius: sound for certificates that only ask whether clearance > cutoff,
                and cheaper where many capsules are far from the surface.

        Returns:
            (K,) signed distances: exact outside; negative for any overlap (see the module
            docstring for the depth reported by each kind).
        """
        p0, p1, r = check_capsules(p0, p1, radius, self.name)
        K = p0.shape[0]
        out = np.empty(K)
        if K == 0:
            return out
        # Query in the mesh frame, where the coal object sits at the identity.
        R, t = self.pose[:3, :3], self.pose[:3, 3]
        a, b = (p0 - t) @ R, (p1 - t) @ R
        todo = np.arange(K)
        if cutoff is not None:
            limit = float(cutoff) + r
            bound = self._tree.far_bounds(a, b, limit, anchors=self._anchors)
            far = bound > limit
            out[far] = (bound - r)[far]
            if self.solid and far.any():
                # Far from the surface, the whole segment is on one side of it: inside, every
                # point is at least `bound` deep, so the capsule at least bound + r.
                rows = np.flatnonzero(far)
                # Only a point in the mesh's bounding box can be inside: cast rays from those.
                centre, half = self._tree.levels[0][0][0], self._tree.levels[0][1][0]
                boxed = np.all(np.abs(a[rows] - centre) <= half, axis=1)
                inside = np.zeros(rows.size, dtype=bool)
                inside[boxed] = self._ray_inside(a[rows[boxed]])
                out[rows[inside]] = -(bound + r)[rows[inside]]
            todo = todo[~far]
        if todo.size:
            out[todo] = self._exact(a[todo], b[todo], r[todo])
        return out

    def contains(self, points: np.ndarray) -> np.ndarray:
        """Whether points (P, 3) in the base frame lie inside the solid (bool (P,)), from the
        generalized winding number: exact away from the surface, O(P·F). Surfaces contain
        nothing."""
        pts = np.asarray(points, dtype=float).reshape(-1, 3)
        if not self.solid:
            return np.zeros(pts.shape[0], dtype=bool)
        R, t = self.pose[:3, :3], self.pose[:3, 3]
        return winding_number(self.vertices, self.faces, (pts - t) @ R) > 0.5

    def closest_points(
        self, p0: np.ndarray, p1: np.ndarray, radius: np.ndarray | float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Signed distances (K,) as :meth:`capsule_distances` (no cutoff), with witnesses in
        the base frame: the point of each capsule's surface nearest the mesh and the nearest
        point of the mesh's surface, (K, 3) each. For overlapping capsules the capsule
        witness is the segment point nearest the surface witness."""
        p0, p1, r = check_capsules(p0, p1, radius, self.name)
        R, t = self.pose[:3, :3], self.pose[:3, 3]
        a, b = (p0 - t) @ R, (p1 - t) @ R
        d, nearest, triangle = self._query(a, b)
        signed = self._signed(a, b, r, d, nearest, triangle)
        x = _closest_on_segment(a, b, nearest)
        offset = nearest - x
        gap = np.linalg.norm(offset, axis=1)
        clear = (signed > 0.0) & (gap > 0.0)
        step = np.where(clear, r / np.where(gap > 0.0, gap, 1.0), 0.0)
        on_capsule = x + step[:, None] * offset
        return signed, on_capsule @ R.T + t, nearest @ R.T + t

    # ------------------------------------------------------------------ internals

    def _ray_inside(self, points: np.ndarray) -> np.ndarray:
        """Whether points (mesh frame), away from the surface, lie inside the solid: the parity
        of a ray's crossings, cast along a fixed generic direction through the triangle tree.
        A ray that passes within rounding of an edge is cast again along another direction;
        after RAY_TRIES the winding number decides."""
        inside = np.zeros(points.shape[0], dtype=bool)
        todo = np.arange(points.shape[0])
        for direction in RAY_DIRECTIONS:
            if todo.size == 0:
                break
            ray, tri = self._tree.ray_candidates(points[todo], direction)
            hit, unclear = _ray_triangle(
                points[todo][ray], direction, self.vertices[self.faces[tri]]
            )
            crossings = np.bincount(ray[hit], minlength=todo.size)
            bad = np.zeros(todo.size, dtype=bool)
            bad[ray[unclear]] = True
            inside[todo[~bad]] = (crossings[~bad] % 2) == 1
            todo = todo[bad]
        if todo.size:
            inside[todo] = winding_number(self.vertices, self.faces, points[todo]) > 0.5
        return inside

    def _segment(self, length: float) -> coal.Capsule:
        # Link segments repeat their lengths, so coal objects are kept per length.
        segment = self._segments.get(length)
        if segment is None:
            if len(self._segments) >= _CAPSULE_CACHE_LIMIT:
                self._segments.clear()
            segment = self._segments[length] = coal.Capsule(0.0, length)
        return segment

    def _exact(self, a: np.ndarray, b: np.ndarray, r: np.ndarray) -> np.ndarray:
        """Signed distances in the mesh frame, one coal query per capsule; the nearest points
        only where the inside test of :meth:`_signed` may need them."""
        witness = self._boxed(a, b) if self.solid and not self.convex else None
        return self._signed(a, b, r, *self._query(a, b, witness))

    def _boxed(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Whether both ends of each segment (mesh frame) lie in the mesh's bounding box. Only
        such a segment, when clear of the surface, can lie inside the solid: one with a point
        outside the box has a point outside the solid, and being connected and clear of the
        surface it lies wholly on that side."""
        centre, half = self._tree.levels[0][0][0], self._tree.levels[0][1][0]
        return np.all(np.abs(a - centre) <= half, axis=1) & np.all(
            np.abs(b - centre) <= half, axis=1
        )

    def _query(self, a: np.ndarray, b: np.ndarray, witness: np.ndarray | None = None):
        """coal's distance d (K,) from each segment (mesh frame) to the mesh, the nearest
        mesh point (K, 3) and its triangle (K,): for every segment, or with ``witness`` (K,)
        bool only where it is true (NaN and −1 elsewhere).

        coal measures the segment itself (a capsule of radius 0) and the radius is taken off
        by the caller: the same distances (equal to rounding on the measured cases) at a third
        of the cost on a 5,000-triangle mesh, since coal's tree prunes far more against a thin
        shape. A capsule is the segment's r-neighbourhood, so for a convex solid the signed
        distance, depth included, is exactly the segment's less r.
        """
        K = a.shape[0]
        axis = b - a
        lengths = np.sqrt(np.add.reduce(axis * axis, -1))
        frames = _frames_along(axis, lengths)
        centers = 0.5 * (a + b)
        d = [0.0] * K
        nearest = np.full((K, 3), np.nan)
        triangle = np.full(K, -1, dtype=np.int64)
        wanted = (np.ones(K, dtype=bool) if witness is None else witness).tolist()
        geometry, request, identity = self._geometry, self._request, self._identity
        # Built before the loop, whose per-query Python work is a fifth of coal's own.
        segments = [self._segment(length) for length in lengths.tolist()]
        placements = list(map(coal.Transform3s, frames, centers))
        distance = coal.distance
        for k in range(K):
            result = coal.DistanceResult()  # a reused result keeps the old minimum
            try:
                d[k] = distance(geometry, identity, segments[k], placements[k], request, result)
            except RuntimeError as exc:
                raise CollisionQueryError(
                    f"coal failed on the segment from {a[k].tolist()} to {b[k].tolist()} "
                    f"(mesh frame) against {self.name!r}: {exc}"
                ) from None
            if wanted[k]:
                nearest[k] = result.getNearestPoint1()
                triangle[k] = result.b1
        return np.array(d), nearest, triangle

    def _signed(self, a, b, r, d, nearest, triangle) -> np.ndarray:
        """Capsule signed distances from the segments' distances d (see the module doc)."""
        out = d - r
        if not self.solid or self.convex:
            return out
        clear = np.flatnonzero((d > 0.0) & self._boxed(a, b))  # the rest are outside
        if clear.size:
            inside = self._inside(a[clear], b[clear], nearest[clear], triangle[clear])
            # Wholly inside: every point of the segment is at least d deep, so moving the
            # capsule out takes at least d + r.
            out[clear[inside]] = -(d[clear[inside]] + r[clear[inside]])
        return out

    def _inside(self, a, b, nearest, triangle) -> np.ndarray:
        """Whether segments clear of the surface lie inside the solid, from their closest
        surface points (mesh frame) and the triangles that hold them."""
        x = _closest_on_segment(a, b, nearest)
        offset = x - nearest
        normal = self._normals.at(self.vertices, self.faces, triangle, nearest)
        norm = np.linalg.norm(offset, axis=1) * np.linalg.norm(normal, axis=1)
        cos = np.einsum("ij,ij->i", offset, normal) / np.where(norm > 0.0, norm, 1.0)
        inside = cos < 0.0
        unclear = (np.abs(cos) < SIGN_TOL) | (norm == 0.0) | (triangle < 0)
        if unclear.any():
            inside[unclear] = winding_number(self.vertices, self.faces, x[unclear]) > 0.5
        return inside


class _PseudoNormals:
    """Angle-weighted pseudo-normals of faces, edges and vertices of an outward mesh."""

    def __init__(self, face: np.ndarray, edge: np.ndarray, vertex: np.ndarray) -> None:
        self.face = face  # (F, 3) unit face normals
        self.edge = edge  # (F, 3, 3): edge j of face f joins its vertices j and j + 1
        self.vertex = vertex  # (V, 3)

    def at(self, vertices, faces, triangle, point) -> np.ndarray:
        """Pseudo-normals (K, 3) of the feature of each triangle that holds each point."""
        tri = vertices[faces[triangle]]  # (K, 3, 3)
        lam = _barycentric(tri, point)
        small = lam < FEATURE_TOL
        count = small.sum(axis=1)
        normal = self.face[triangle].copy()
        rows = np.flatnonzero(count == 1)
        if rows.size:
            # On the edge opposite the vertex whose coordinate vanished.
            j = (np.argmax(small[rows], axis=1) + 1) % 3
            normal[rows] = self.edge[triangle[rows], j]
        rows = np.flatnonzero(count >= 2)
        if rows.size:
            corner = np.argmax(lam[rows], axis=1)
            normal[rows] = self.vertex[faces[triangle[rows], corner]]
        return normal


def _pseudo_normals(vertices: np.ndarray, faces: np.ndarray) -> _PseudoNormals:
    tri = vertices[faces]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area2 = np.linalg.norm(cross, axis=1)
    face = cross / np.where(area2 > 0.0, area2, 1.0)[:, None]  # degenerate faces: zero
    # Edges: sum the unit normals of the two faces that share each one.
    _, inverse = np.unique(_edge_keys(faces, len(vertices)), return_inverse=True)
    inverse = inverse.reshape(-1)
    edge_sum = np.zeros((inverse.max() + 1, 3))
    np.add.at(edge_sum, inverse, np.repeat(face, 3, axis=0))
    edge = edge_sum[inverse].reshape(-1, 3, 3)
    # Vertices: each incident face's normal weighted by its angle at the vertex.
    vertex = np.zeros_like(vertices)
    for j in range(3):
        u = tri[:, (j + 1) % 3] - tri[:, j]
        w = tri[:, (j + 2) % 3] - tri[:, j]
        angle = np.arctan2(np.linalg.norm(np.cross(u, w), axis=1), np.einsum("ij,ij->i", u, w))
        np.add.at(vertex, faces[:, j], angle[:, None] * face)
    return _PseudoNormals(face, edge, vertex)


def winding_number(vertices: np.ndarray, faces: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Generalized winding numbers (P,) of points (P, 3) with respect to the outward triangle
    mesh (vertices (V, 3), faces (F, 3)), all in one frame: the sum of the solid angles the
    triangles subtend (van Oosterom and Strackee's formula) over 4π. About 1 inside a closed
    mesh, 0 outside; exact to rounding away from the surface."""
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    tri = vertices[faces]
    out = np.empty(points.shape[0])
    chunk = max(1, 2_000_000 // max(1, faces.shape[0]))
    for start in range(0, points.shape[0], chunk):
        p = points[start : start + chunk, None, None, :]
        rel = tri[None] - p  # (P, F, 3, 3)
        length = np.linalg.norm(rel, axis=-1)
        u, v, w = rel[..., 0, :], rel[..., 1, :], rel[..., 2, :]
        lu, lv, lw = length[..., 0], length[..., 1], length[..., 2]
        det = np.einsum("pfi,pfi->pf", u, np.cross(v, w))
        den = (
            lu * lv * lw
            + np.einsum("pfi,pfi->pf", u, v) * lw
            + np.einsum("pfi,pfi->pf", u, w) * lv
            + np.einsum("pfi,pfi->pf", v, w) * lu
        )
        out[start : start + chunk] = np.arctan2(det, den).sum(axis=1) / (2.0 * math.pi)
    return out


def _ray_triangle(origin: np.ndarray, direction: np.ndarray, tri: np.ndarray):
    """Möller-Trumbore for M (origin, triangle) pairs and one direction: (hit, unclear) bools,
    hit for a crossing at t > 0, unclear when the crossing is within RAY_EDGE_TOL of an edge
    or the ray runs in the triangle's plane."""
    e1, e2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    p = np.cross(direction, e2)
    det = np.einsum("ij,ij->i", e1, p)
    scale = np.linalg.norm(e1, axis=1) * np.linalg.norm(e2, axis=1)
    flat = np.abs(det) <= 1e-12 * scale
    inv = 1.0 / np.where(flat, 1.0, det)
    s = origin - tri[:, 0]
    u = np.einsum("ij,ij->i", s, p) * inv
    q = np.cross(s, e1)
    v = (q @ direction) * inv
    t = np.einsum("ij,ij->i", e2, q) * inv
    w = 1.0 - u - v
    ahead = t > 0.0
    hit = ~flat & ahead & (u >= 0.0) & (v >= 0.0) & (w >= 0.0)
    near_edge = (np.minimum(np.minimum(np.abs(u), np.abs(v)), np.abs(w)) <= RAY_EDGE_TOL) & (
        (u >= -RAY_EDGE_TOL) & (v >= -RAY_EDGE_TOL) & (w >= -RAY_EDGE_TOL)
    )
    unclear = ahead & (near_edge | (flat & _in_plane(s, e1, e2, scale)))
    return hit & ~unclear, unclear


def _in_plane(s: np.ndarray, e1: np.ndarray, e2: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """Whether the ray origins lie in their triangles' planes (a flat ray could run along it)."""
    n = np.cross(e1, e2)
    return np.abs(np.einsum("ij,ij->i", s, n)) <= 1e-12 * scale * np.linalg.norm(s, axis=1)


def _barycentric(tri: np.ndarray, point: np.ndarray) -> np.ndarray:
    """Barycentric coordinates (K, 3) of points (K, 3) in triangles (K, 3, 3)."""
    e0, e1 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    w = point - tri[:, 0]
    d00 = np.einsum("ij,ij->i", e0, e0)
    d01 = np.einsum("ij,ij->i", e0, e1)
    d11 = np.einsum("ij,ij->i", e1, e1)
    d20 = np.einsum("ij,ij->i", w, e0)
    d21 = np.einsum("ij,ij->i", w, e1)
    den = d00 * d11 - d01 * d01
    den = np.where(den > 0.0, den, 1.0)
    l1 = (d11 * d20 - d01 * d21) / den
    l2 = (d00 * d21 - d01 * d20) / den
    return np.stack([1.0 - l1 - l2, l1, l2], axis=1)


def _closest_on_segment(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    d = b - a
    dd = np.einsum("ij,ij->i", d, d)
    t = np.clip(np.einsum("ij,ij->i", c - a, d) / np.where(dd > 0.0, dd, 1.0), 0.0, 1.0)
    return a + t[:, None] * d


def _frames_along(axis: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """Rotations (K, 3, 3) whose z columns point along the axes (coal's capsule axis)."""
    z = np.where(
        lengths[:, None] > 0.0, axis / np.where(lengths > 0.0, lengths, 1.0)[:, None], [0, 0, 1.0]
    )
    helper = np.where(np.abs(z[:, :1]) < 0.9, [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    return np.stack([x, np.cross(z, x), z], axis=2)


def _coal_geometry(vertices: np.ndarray, faces: np.ndarray, convex: bool):
    if not convex:
        model = coal.BVHModelOBBRSS()
        model.beginModel(len(faces), len(vertices))
        model.addVertices(np.ascontiguousarray(vertices, dtype=np.float64))
        model.addTriangles(np.ascontiguousarray(faces, dtype=np.int64))
        model.endModel()
        return model
    points = coal.StdVec_Vec3s()
    for p in vertices:
        points.append(p)
    triangles = coal.StdVec_Triangle()
    for i, j, k in faces.tolist():
        triangles.append(coal.Triangle(i, j, k))
    return coal.Convex(points, triangles)


def _hull(vertices: np.ndarray, name: str) -> trimesh.Trimesh:
    try:
        hull = ConvexHull(vertices)
    except QhullError:
        raise InvalidInput(
            f"{name}.vertices: a convex mesh needs vertices that span a volume, these are flat "
            "or degenerate (use convex=False for a surface)"
        ) from None
    return _outward(trimesh.Trimesh(vertices, hull.simplices, process=True))


def _outward(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """The mesh with every closed body's triangles wound counter-clockwise seen from outside."""
    mesh = mesh.copy()
    mesh.fix_normals(multibody=True)
    return mesh


def _edge_keys(faces: np.ndarray, n_vertices: int) -> np.ndarray:
    """One integer per face edge (F·3,), equal for the two directions of an edge; edge j of a
    face joins its vertices j and j + 1."""
    pairs = np.stack([faces, np.roll(faces, -1, axis=1)], axis=2).reshape(-1, 2)
    return pairs.min(axis=1) * np.int64(n_vertices) + pairs.max(axis=1)


def _open_edge_count(faces: np.ndarray) -> int:
    n = int(faces.max()) + 1 if faces.size else 0
    _, counts = np.unique(_edge_keys(faces, n), return_counts=True)
    return int((counts != 2).sum())


def _pose(value: object, field: str) -> np.ndarray:
    rows = pose_rows(value, field)
    return np.array([*rows, 0.0, 0.0, 0.0, 1.0]).reshape(4, 4)


def _check_arrays(vertices: object, faces: object, name: str) -> tuple[np.ndarray, np.ndarray]:
    try:
        v = np.asarray(vertices, dtype=float)
    except (TypeError, ValueError):
        raise InvalidInput(f"{name}.vertices: expected a numeric (V, 3) array in m") from None
    if v.ndim != 2 or v.shape[1] != 3 or v.shape[0] < 3:
        raise InvalidInput(
            f"{name}.vertices: expected at least 3 points of shape (V, 3), got shape {v.shape}"
        )
    bad = ~np.isfinite(v).all(axis=1)
    if bad.any():
        row = int(np.flatnonzero(bad)[0])
        raise InvalidInput(
            f"{name}.vertices: {int(bad.sum())} vertices are not finite, first row {row}: "
            f"{v[row].tolist()}"
        )
    f = np.asarray(faces)
    if f.ndim != 2 or f.shape[1] != 3 or f.shape[0] < 1 or not np.issubdtype(f.dtype, np.integer):
        raise InvalidInput(
            f"{name}.faces: expected integer triangles of shape (F, 3), got shape {f.shape} "
            f"and dtype {f.dtype}"
        )
    if f.min() < 0 or f.max() >= v.shape[0]:
        raise InvalidInput(
            f"{name}.faces: vertex index out of range 0..{v.shape[0] - 1}, got "
            f"{int(f.min())}..{int(f.max())}"
        )
    return v, f.astype(np.int64)
