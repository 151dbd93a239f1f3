"""Certified obstacle arcs along a whole path, every refinement round vectorised over poses."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..errors import Unreachable
from ..model.arcs import ArcSet
from ..model.circle import MIN_WRIST_DISTANCE, REACH_TOL, flange_arrays
from ..model.kinematics import ARRAY_OPS, circle_geometry, reference_basis
from ..model.mounting import points_to_user, rotations_to_user, vectors_to_user
from . import distance as dist
from .certify import certify
from .evaluator import BatchEvaluator, CircleBatch
from .results import ObstacleArcs
from .stacked import stacked_distances
from .table import SceneView

if TYPE_CHECKING:
    from ..model.arm import Arm


class PathArcs:
    """The batched computation behind :meth:`Scene.obstacle_arcs_along` and
    :meth:`Scene.obstacle_arcs_within`.

    ``windows``, when given, is an (N, 2) array of arcs (lo, hi) of α (rad, the arm's fixed
    reference, hi − lo < 2π) to certify, one per pose: a pose with an obstacle to sample is
    then certified inside its window only. Poses whose near obstacles all have closed forms,
    and those that take the single-pose route, come whole (``ObstacleArcs.certified``).
    """

    def __init__(
        self,
        scene: SceneView,
        arm: Arm,
        poses: np.ndarray,
        margin: float,
        windows: np.ndarray | None = None,
    ) -> None:
        self.scene, self.arm, self.poses, self.margin = scene, arm, poses, margin
        self.windows = None if windows is None else [ArcSet([(lo, hi)]) for lo, hi in windows]
        self.model = arm.collision
        rows = flange_arrays(arm, poses)
        n, L, a, R, (far, near) = circle_geometry(ARRAY_OPS, arm.geometry.lengths, rows)
        bad = ~((far >= -REACH_TOL) & (near >= -REACH_TOL) & (L >= MIN_WRIST_DISTANCE))
        if bad.any():
            k = int(np.flatnonzero(bad)[0])
            try:
                arm.circle(poses[k])  # the single-pose message says how far out of reach
            except Unreachable as exc:
                raise Unreachable(f"poses[{k}]: {exc}") from None
        e1, e2 = reference_basis(ARRAY_OPS, n, arm.geometry.reference, arm.geometry.fallback)
        # Computed in the model frame; obstacles are in the user's base frame, so everything
        # below is turned into it (a no-op for an arm without a base transform).
        g = arm.geometry
        self.axis = vectors_to_user(g, np.stack(n, -1))
        self.e1, self.e2 = (
            vectors_to_user(g, np.stack(e1, -1)),
            vectors_to_user(g, np.stack(e2, -1)),
        )
        S = arm.shoulder
        self.R = np.asarray(R, dtype=float)
        self.center = S + np.asarray(a)[:, None] * self.axis
        self.wrist = S + np.asarray(L)[:, None] * self.axis
        flange = np.stack(rows, -1).reshape(-1, 3, 4)
        self.flange_rotation = rotations_to_user(g, flange[:, :, :3])
        self.flange_position = points_to_user(g, flange[:, :, 3])
        self.circles = CircleBatch(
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
        # Meshes and clouds share the vectorised route: their backend answers all poses' rows
        # of a round in one call per link.
        single = self.model.self_collision
        alone = np.ones(N, dtype=bool) if single else self._fixed_links_close()
        pose, index = self._near(~alone)
        evaluator = BatchEvaluator(scene, self.model, self.circles, pose, index)
        out: list[ObstacleArcs | None] = [None] * N
        windows, within = [ArcSet.full()] * N, None
        if self.windows is not None:
            sampled = np.zeros(N, dtype=bool)
            sampled[pose[~evaluator.closed_form]] = True
            windows = [
                w if s else ArcSet.full() for w, s in zip(self.windows, sampled, strict=True)
            ]
            within = [list(windows[k].pieces) for k in pose.tolist()]
        forbidden = certify(evaluator, self.margin, within=within)
        closed = evaluator.closed_form
        starts = np.searchsorted(pose, np.arange(N + 1))
        for k in np.flatnonzero(~alone):
            lo, hi = starts[k], starts[k + 1]
            window = windows[k]
            forbidden_by = {}
            for f in range(lo, hi):
                arcs = ArcSet.from_normalized(forbidden[f])
                if closed[f] and not window.is_full:
                    arcs = arcs & window  # the closed forms came whole; the rest lie in it
                if not arcs.is_empty:
                    forbidden_by[evaluator.names[f]] = arcs
            free = window - ArcSet.union(forbidden_by.values())
            names = tuple(evaluator.names[lo:hi])
            queries = int(evaluator.queries[k])
            out[k] = ObstacleArcs(free, forbidden_by, "", names, queries, window)
        for k in np.flatnonzero(alone):
            out[k] = scene.obstacle_arcs(self.arm, self.poses[k], self.margin)
        return out

    def _fixed_links_close(self) -> np.ndarray:
        """Per pose, whether a link that does not move with α may be within the margin of an
        obstacle, from lower bounds (cylinders through their enveloping capsule): those poses
        take the single-pose route, which finds the exact witness for the report. Meshes and
        clouds answer with the margin as their cutoff (exact below it, a bound above)."""
        scene, model, margin = self.scene, self.model, self.margin
        N, count = len(self.poses), len(scene)
        p, Rf = self.flange_position, self.flange_rotation
        links = [
            (
                np.tile(points_to_user(self.arm.geometry, np.zeros(3)), (N, 1)),
                np.tile(self.arm.shoulder, (N, 1)),
                model.base,
            ),
            (self.wrist, p, model.hand),
        ]
        for tool in model.tool:
            links.append((p + Rf @ np.array(tool.p0), p + Rf @ np.array(tool.p1), tool.radius))
        close = np.zeros(N, dtype=bool)
        for p0, p1, radius in links:
            k = np.repeat(np.arange(N), count)
            o = np.tile(np.arange(count), N)
            a, b = p0[k], p1[k]
            gap = dist.segment_point_distance(a, b, scene.table.centers[o]) - scene.table.radii[o]
            keep = np.flatnonzero(~(gap - radius >= margin))
            k, o, a, b = k[keep], o[keep], a[keep], b[keep]
            d = np.full(keep.size, np.inf)
            kinds = scene.table.kinds[o]
            for kind in set(kinds):
                pick = np.flatnonzero(kinds == kind)
                if kind == "backend":
                    for i in np.unique(o[pick]):
                        rows = pick[o[pick] == i]
                        obstacle = scene.obstacles[int(i)]
                        # Distances of capsules, so add the radius back as for the closed forms.
                        d[rows] = obstacle.capsule_distances(
                            a[rows], b[rows], radius, margin, "fixed links"
                        )
                        d[rows] += radius
                    continue
                d[pick] = stacked_distances(
                    kind, scene.table.params[kind], o[pick], a[pick], b[pick], signed=False
                )
            close[k[d - radius < margin]] = True
        return close

    def _near(self, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(pose, obstacle) pairs that some α could bring within the margin, sorted by pose and
        obstacle: the broad phase of :meth:`PoseContext.near`, for all poses at once."""
        scene, model, margin = self.scene, self.model, self.margin
        ks = np.flatnonzero(poses)
        S = self.arm.shoulder
        center, R, W = self.center[ks], self.R[ks], self.wrist[ks]
        rho = np.maximum.reduce(
            [np.linalg.norm(S - center, axis=1), np.linalg.norm(W - center, axis=1), R]
        )
        radius = max(model.upper_arm, model.forearm)
        gap = (
            np.linalg.norm(scene.table.centers[None] - center[:, None], axis=2) - scene.table.radii
        )
        k, o = np.nonzero(~(gap > (rho + radius + margin)[:, None]))
        if not k.size:
            return np.empty(0, np.int64), np.empty(0, np.int64)
        pose = ks[k]
        c = scene.table.centers[o]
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
        bound = to_cones - scene.table.radii[o] - radius
        planes = np.flatnonzero(~np.isfinite(scene.table.radii[o]))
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
