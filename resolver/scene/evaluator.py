"""Batched clearance bounds of the moving links to many (obstacle, pose, α) rows at once."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..model.collision import MOVING_LINKS
from . import distance as dist
from .link_history import LinkHistory
from .obstacles import Capsule, Cylinder, PointCloud, Sphere
from .sphere_arcs import PAD, sphere_arcs, union_per_owner
from .stacked import stacked_distances
from .table import SceneView


@dataclass(frozen=True)
class CircleBatch:
    """The α-independent geometry of P poses, rows in the base frame (m): the circle's centre,
    its reference vectors scaled by the radius (R e1, R e2), the shoulder and the wrist."""

    center: np.ndarray
    re1: np.ndarray
    re2: np.ndarray
    shoulder: np.ndarray
    wrist: np.ndarray
    radius: np.ndarray

    @classmethod
    def of(cls, circle) -> CircleBatch:
        R = circle.radius
        return cls(
            circle.center[None],
            (R * circle.e1)[None],
            (R * circle.e2)[None],
            circle.shoulder[None],
            circle.wrist[None],
            np.array([R]),
        )


class BatchEvaluator:
    """Clearance lower bounds of the moving links to many (function, α) rows at once.

    A function is one obstacle (or moving self-collision pair) at one pose. Every function
    that is a distance to a segment (capsules, cylinders through their enveloping capsule, the
    fixed links of the self pairs) shares one vectorised segment-segment call per evaluation;
    spheres, boxes and planes get one call per kind, and meshes one backend call per
    (obstacle, moving link) for the rows whose minimum over the links is not already settled
    by bounds (see ``_backend_links``). Every value is exact, or (above the caller's
    ``cutoff``) a lower bound that is itself above the cutoff: no padding. Spheres and point
    clouds need no samples in certify: :meth:`closed_arcs` gives their forbidden arcs exactly
    (widened by 1e-12 m against rounding).

    Attributes:
        names: per function, the obstacle's (or self pair's) name.
        pose: per function, the index of its pose.
        lipschitz: per function, the rate (m/rad) at which its clearance can change with α:
            the circle's radius, since no point of the moving links moves faster.
        radii: (2,) the radii of the moving links (upper arm, forearm), m.
        poses: how many poses the functions belong to.
    """

    def __init__(
        self,
        scene: SceneView,
        model,
        circles: CircleBatch,
        pose: np.ndarray,
        indices: Sequence[int],
        self_pairs: Sequence[tuple[str, str, tuple]] = (),
    ):
        self.scene = scene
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
                # A capsule of zero length for the distances; certify takes its forbidden
                # arcs in closed form (see closed_arcs).
                kinds.append("segment")
                ends[f] = (o.center, o.center)
                reach[f] = o.radius
            elif isinstance(o, PointCloud):
                kinds.append("arcs")  # forbidden arcs in closed form: see closed_arcs
            else:
                kinds.append(o.kind if o.closed_form else "backend")
        self.sphere = np.array(
            [isinstance(o, Sphere) for o in obstacles] + [False] * len(self_pairs), dtype=bool
        )
        pose = list(np.asarray(pose, dtype=np.int64))
        for name, moving, (q0, q1, rq) in self_pairs:
            self.names.append(name)
            kinds.append("segment")
            ends = np.concatenate([ends, np.array([[q0, q1]])])
            reach = np.append(reach, rq)
            links = np.concatenate([links, np.array([[link == moving for link in MOVING_LINKS]])])
            pose.append(0)
        self.pose = np.array(pose, dtype=np.int64)
        self.kind_names = sorted(set(kinds))
        self.kind_of = np.array([self.kind_names.index(k) for k in kinds], dtype=np.int64)
        self.ends, self.reach, self.links = ends, reach, links
        self.radii = np.array([model.radius(link) for link in MOVING_LINKS])
        self.params = scene.table.params
        self.global_index = np.array(self.indices, dtype=np.int64)
        self.circles = circles
        self.lipschitz = np.maximum(circles.radius[self.pose], 1e-12)
        self.poses = len(circles.radius)
        self.queries = np.zeros(self.poses, dtype=np.int64)
        self.history = LinkHistory(self.lipschitz, len(MOVING_LINKS))

    @property
    def closed_form(self) -> np.ndarray:
        """Per function, whether :meth:`closed_arcs` gives its forbidden arcs (no sampling)."""
        arcs = self.kind_names.index("arcs") if "arcs" in self.kind_names else -1
        return self.sphere | (self.kind_of == arcs)

    def closed_arcs(self, margin: float) -> dict[int, list[tuple[float, float]]]:
        """The forbidden intervals (rad, sorted, disjoint, within [−π, π]) of the functions
        whose forbidden set has a closed form, keyed by function id: spheres and point clouds,
        where each sphere's (each point's) forbidden α for a link is one arc
        (:mod:`resolver.scene.sphere_arcs`). They are exact, so those functions need no
        sampling; ``margin`` in m."""
        out = self._sphere_arcs(margin)
        if "arcs" not in self.kind_names:
            return out
        c = self.circles
        for f in np.flatnonzero(self.kind_of == self.kind_names.index("arcs")).tolist():
            k = int(self.pose[f])
            links = ((c.shoulder[k], float(self.radii[0])), (c.wrist[k], float(self.radii[1])))
            cloud = self.scene.obstacles[int(self.global_index[f])]
            out[f], tests = cloud.geometry.forbidden_arcs(
                links, c.center[k], c.re1[k], c.re2[k], margin
            )
            self.queries[k] += tests
        return out

    def _sphere_arcs(self, margin: float) -> dict[int, list[tuple[float, float]]]:
        """The forbidden intervals of every sphere function, all poses at once: per moving
        link one arc where its capsule comes within ``margin`` (m) of the sphere."""
        fids = np.flatnonzero(self.sphere)
        if not fids.size:
            return {}
        c, k = self.circles, self.pose[fids]
        rows = np.concatenate([k, k])  # upper arms, then forearms
        reach = margin + PAD + self.reach[fids]
        index, lo, hi = sphere_arcs(
            np.tile(self.ends[fids, 0], (2, 1)),
            np.concatenate([reach + self.radii[0], reach + self.radii[1]]),
            np.concatenate([c.shoulder[k], c.wrist[k]]),
            c.center[rows],
            c.re1[rows],
            c.re2[rows],
        )
        self.queries += 2 * np.bincount(k, minlength=self.poses)
        owners, starts, ends = union_per_owner(np.tile(np.arange(fids.size), 2)[index], lo, hi)
        out: dict[int, list[tuple[float, float]]] = {int(f): [] for f in fids}
        for j, a, b in zip(owners.tolist(), starts.tolist(), ends.tolist(), strict=True):
            out[int(fids[j])].append((a, b))
        return out

    def lower_bounds(
        self, fid: np.ndarray, alphas: np.ndarray, cutoff: float | np.ndarray | None = None
    ) -> np.ndarray:
        """Lower bounds (m) of the clearance of rows (function id, α, rad): exact values at or
        below ``cutoff`` (m, one for all rows or one per row; None: everywhere), and above it
        possibly a cheaper bound that is itself above ``cutoff`` (meshes and clouds use it,
        with the largest of per-row cutoffs, and boxes their axis-gap bound)."""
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
        # One cutoff per row, for both links (backends take the largest: one per call).
        per_row = None if cutoff is None else np.broadcast_to(cutoff, (2, K)).ravel()
        out = np.empty(2 * K)
        kinds = self.kind_of[fid2]
        for code, kind in enumerate(self.kind_names):
            if kind == "backend":
                rows = np.flatnonzero(kinds[:K] == code)
                if rows.size:
                    both = self._backend_links(
                        fid[rows],
                        alphas[rows],
                        (p0[rows], p1[rows]),
                        (E[rows], p1[K + rows]),
                        None if cutoff is None else float(np.max(cutoff)),
                    )
                    out[rows] = both[:, 0] + self.radii[0]
                    out[K + rows] = both[:, 1] + self.radii[1]
                continue
            if len(self.kind_names) == 1:
                out = self._kind_distances(kind, fid2, p0, p1, link, per_row)
                break
            rows = np.flatnonzero(kinds == code)
            if rows.size:
                out[rows] = self._kind_distances(
                    kind,
                    fid2[rows],
                    p0[rows],
                    p1[rows],
                    link[rows],
                    None if per_row is None else per_row[rows],
                )
        out -= self.radii[link]
        return np.minimum(out[:K], out[K:])

    def _backend_links(self, fid, alphas, upper, fore, cutoff) -> np.ndarray:
        """Per-link capsule clearances (K, 2), m, of rows of backend functions (meshes), as
        :meth:`lower_bounds` promises them: the link that earlier samples bound lower is
        queried first; the other only where its Lipschitz bound from those samples
        (:class:`LinkHistory`) neither reaches the first link's value nor clears the cutoff,
        since otherwise the minimum over the links is already known (or above the cutoff).
        ``upper``, ``fore``: the (p0, p1) ends of each link's segment, (K, 3) each."""
        limit = math.inf if cutoff is None else cutoff
        bound = self.history.bounds(fid, alphas)
        # And the obstacle's bounding sphere (centre c, radius ρ): no point of it is nearer
        # than |segment − c| − ρ, which decides links far from it from the first round on.
        index = self.global_index[fid]
        centre, rho = self.scene.table.centers[index], self.scene.table.radii[index]
        for li, (p0, p1) in enumerate((upper, fore)):
            far = dist.segment_point_distance(p0, p1, centre) - rho - self.radii[li]
            bound[:, li] = np.maximum(bound[:, li], far)
        value = bound.copy()
        rows = np.arange(fid.size)
        first = np.argmin(bound, axis=1)
        second = 1 - first
        ask = bound[rows, first] <= limit
        self._query_links(fid, (upper, fore), value, rows[ask], first[ask], cutoff)
        rest = bound[rows, second]
        again = ask & (rest < value[rows, first]) & (rest <= limit)
        self._query_links(fid, (upper, fore), value, rows[again], second[again], cutoff)
        self.history.add(fid, alphas, value)
        skipped = 2 - ask.astype(np.int64) - again
        self.queries -= np.bincount(self.pose[fid], weights=skipped, minlength=self.poses).astype(
            np.int64
        )
        return value

    def _query_links(self, fid, ends, value, rows, links, cutoff) -> None:
        """value[rows, links] = the capsule clearances from the backend, one call per obstacle
        and link for the rows of every pose at once (the calls, not the rows, cost)."""
        index = self.global_index[fid[rows]]
        for i in np.unique(index).tolist():
            obstacle = self.scene.obstacles[i]
            for li, name in enumerate(MOVING_LINKS):
                pick = rows[(index == i) & (links == li)]
                if pick.size:
                    p0, p1 = ends[li]
                    value[pick, li] = obstacle.capsule_distances(
                        p0[pick], p1[pick], float(self.radii[li]), cutoff, name
                    )

    def _kind_distances(self, kind, fid, p0, p1, link, cutoff=None):
        """Distances from the link axes (not yet less the link radius) to each row's function;
        ``cutoff`` (m) per row, or None."""
        if kind == "segment":
            ends = self.ends[fid]
            d = dist.segment_segment_distance(p0, p1, ends[:, 0], ends[:, 1]) - self.reach[fid]
            return np.where(self.links[fid, link], d, np.inf)
        if kind == "arcs":
            # Clouds' distances, for callers other than certify (which takes closed_arcs).
            d = np.empty(fid.size)
            index = self.global_index[fid]
            # One backend call per obstacle and link for the rows of every pose at once: the
            # calls, not the rows, cost when many poses share a mesh.
            for i in np.unique(index):
                obstacle = self.scene.obstacles[int(i)]
                for li in range(len(MOVING_LINKS)):
                    pick = np.flatnonzero((index == i) & (link == li))
                    if pick.size:
                        # The capsule carries the link radius; add it back here.
                        r = float(self.radii[li])
                        limit = None if cutoff is None else float(np.max(cutoff[pick]))
                        d[pick] = obstacle.capsule_distances(
                            p0[pick], p1[pick], r, limit, MOVING_LINKS[li]
                        )
                        d[pick] += r
            return d
        # Inside a box only "≤ 0" matters for the certificates, so the depth is skipped; above
        # the cutoff (less the link radius: these are axis distances) a bound will do.
        rows = self.global_index[fid]
        exact_below = None if cutoff is None else cutoff + self.radii[link]
        return stacked_distances(
            kind, self.params[kind], rows, p0, p1, signed=False, exact_below=exact_below
        )


class LowerEnvelope:
    """The smallest clearance over all the functions of a one-pose :class:`BatchEvaluator`, as
    a single function for :func:`resolver.scene.certify.certify`.

    The minimum of R-Lipschitz clearances is R-Lipschitz, and the minimum of values that are
    exact at or below a cutoff (lower bounds above it) is again exact at or below it: the
    certificates hold unchanged, and only the envelope's own free/forbidden transitions are
    located, not those of an obstacle that another one already hides.

    Attributes:
        names: the one function's name, ``"scene"``.
        lipschitz: (1,) the largest rate of the functions, m/rad.
        radii: the moving links' radii, m, as the inner evaluator's.
        poses: 1.
        queries: the inner evaluator's counts of link distances.
        blockers: names of the functions found below ``margin`` at some evaluated α (exact
            values there): each of them certainly forbids that α.
    """

    def __init__(self, inner: BatchEvaluator, margin: float) -> None:
        self.inner = inner
        self.margin = margin
        self.names = ["scene"]
        self.lipschitz = np.array([float(inner.lipschitz.max())])
        self.radii = inner.radii
        self.poses = 1
        self.queries = inner.queries
        self.blockers: set[str] = set()

    def closed_arcs(self, margin: float) -> dict[int, list[tuple[float, float]]]:
        """None: the envelope samples every function (clouds too) through
        :meth:`lower_bounds`, since its own forbidden set has no closed form."""
        return {}

    def lower_bounds(
        self, fid: np.ndarray, alphas: np.ndarray, cutoff: float | None = None
    ) -> np.ndarray:
        """The envelope's lower bounds (m) at the angles (rad); ``fid`` is all zeros."""
        count, K = len(self.inner.names), alphas.size
        if cutoff is not None:
            cutoff = np.tile(np.broadcast_to(cutoff, K), count)
        values = self.inner.lower_bounds(
            np.repeat(np.arange(count), K), np.tile(alphas, count), cutoff
        ).reshape(count, K)
        for f in np.flatnonzero((values < self.margin).any(axis=1)).tolist():
            self.blockers.add(self.inner.names[f])
        return values.min(axis=0)
