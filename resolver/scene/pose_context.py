"""Everything about one TCP pose that does not depend on α: broad phase, witnesses, profiles."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from ..errors import InvalidInput
from ..model.arcs import ArcSet
from ..model.circle import flange_rows
from ..model.collision import MOVING_LINKS, SELF_PAIRS, fixed_capsules
from ..model.mounting import base_matrix, rows_to_user
from ..validate import finite_number
from . import distance as dist
from .certify import certify, hint_angles
from .evaluator import BatchEvaluator, CircleBatch, LowerEnvelope
from .obstacles import Plane, unit_vectors
from .results import FreeWithin, ObstacleArcs, Witness
from .stacked import broadcast_points, segment_fraction, stacked_distances
from .table import SceneView

if TYPE_CHECKING:
    from ..model.arm import Arm


def finite_angle(alpha: object) -> float:
    return finite_number(alpha, "alpha", "a finite angle in rad")


def clearance_margin(margin: object) -> float:
    return finite_number(margin, "margin", "a finite clearance margin ≥ 0 m", minimum=0.0)


class PoseContext:
    """Everything about one TCP pose that does not depend on α."""

    def __init__(self, scene: SceneView, arm: Arm, T: np.ndarray) -> None:
        circle = arm.circle(T)
        # The circle is in the user's base frame (where the obstacles are); so must the flange be.
        rows = rows_to_user(arm.geometry, flange_rows(arm, T))
        flange = np.array([*rows, 0.0, 0.0, 0.0, 1.0]).reshape(4, 4)
        self.scene = scene
        self.model = arm.collision
        self.circle = circle
        self.S, self.W = circle.shoulder, circle.wrist
        self.R = circle.radius
        self.fixed = fixed_capsules(self.model, arm.d_bs, self.W, flange, base_matrix(arm.geometry))
        self.queries = 0
        # Broad phase: every moving point lies within ρ of the circle's centre.
        rho = max(
            float(np.linalg.norm(self.S - circle.center)),
            float(np.linalg.norm(self.W - circle.center)),
            self.R,
        )
        self.reach = rho + max(self.model.upper_arm, self.model.forearm)
        self.gap = np.linalg.norm(scene.table.centers - circle.center, axis=1) - scene.table.radii
        self._screened: dict[float, tuple] = {}  # per margin: free_within's α-free part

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
        centers = scene.table.centers[candidates]
        finite = np.isfinite(scene.table.radii[candidates])
        rel = centers - circle.center
        alpha = np.arctan2(rel @ circle.e2, rel @ circle.e1)  # the meridian through each centre
        E = self.elbows(alpha)
        S = np.broadcast_to(self.S, E.shape)
        W = np.broadcast_to(self.W, E.shape)
        to_cones = np.minimum(
            dist.segment_point_distance(S, E, centers), dist.segment_point_distance(E, W, centers)
        )
        bound = np.where(finite, to_cones - scene.table.radii[candidates] - radius, -np.inf)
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
        """Exact signed distance (K,) and witness points for one link vs obstacle, and the error
        allowance (0 m: every kind is exact, kept for the callers' bookkeeping)."""
        obstacle = self.scene.obstacles[index]
        self.queries += p0.shape[0]
        if obstacle.closed_form:
            d, on_seg, on_obs = obstacle.segment_distance(p0, p1)
            direction = unit_vectors(on_obs - on_seg)
            # Inside, the witness direction points out of the obstacle, towards the link.
            direction = np.where((d < 0.0)[:, None], -direction, direction)
            return d - radius, on_seg + radius * direction, on_obs, 0.0
        return (*obstacle.closest_points(p0, p1, radius, link), 0.0)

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
                pa = segments[a] if a in segments else broadcast_points(fixed[a][:2], alphas.size)
                pb = segments[b] if b in segments else broadcast_points(fixed[b][:2], alphas.size)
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
                gap = dist.segment_point_distance(p0, p1, scene.table.centers[obstacle])
                rows = rows[~(gap - scene.table.radii[obstacle] - radius >= within)]
            d = np.full(links * count, np.inf)
            kinds = scene.table.kinds[obstacle[rows]]
            for kind in set(kinds):
                pick = rows[kinds == kind]
                if kind == "backend":
                    # Exact below ``within``; above it a lower bound is all "< within" needs.
                    # One call per obstacle for all its fixed links: the calls, not the rows,
                    # cost.
                    for i in np.unique(obstacle[pick]).tolist():
                        at = pick[obstacle[pick] == i]
                        names = " or ".join(self.fixed[row // count][0] for row in at.tolist())
                        d[at] = scene.obstacles[i].capsule_distances(
                            p0[at], p1[at], radius[at], within, names
                        )
                else:
                    # Depths inside boxes only matter for the exact answer, not for "< within".
                    d[pick] = stacked_distances(
                        kind,
                        scene.table.params[kind],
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
            weight = segment_fraction(self.S, E, on_link)
        else:
            weight = 1.0 - segment_fraction(E, np.broadcast_to(self.W, E.shape), on_link)
        normal = unit_vectors(on_link - on_obs)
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

    def evaluator(self, near: Sequence[int]) -> BatchEvaluator:
        """The near obstacles and, if enabled, the moving self pairs of this pose."""
        fixed = {name: (p0, p1, r) for name, p0, p1, r in self.fixed}
        pairs = []
        if self.model.self_collision:
            for a, b in SELF_PAIRS:
                if a in MOVING_LINKS or b in MOVING_LINKS:
                    moving, other = (a, b) if a in MOVING_LINKS else (b, a)
                    pairs.append((f"self:{a}~{b}", moving, fixed[other]))
        return BatchEvaluator(
            self.scene,
            self.model,
            CircleBatch.of(self.circle),
            np.zeros(len(near), dtype=np.int64),
            near,
            pairs,
        )

    def _fixed_reason(self, margin: float) -> tuple[str, str]:
        """('', '') or (the obstacle, why) when a link that does not move with α is too close."""
        fixed = self.fixed_witness(within=margin)
        if fixed is None or fixed.distance >= margin:
            return "", ""
        return fixed.obstacle, (
            f"{fixed.link} is {fixed.distance:.4f} m from {fixed.obstacle!r} (margin "
            f"{margin:.4f} m) and does not move with α"
        )

    def free_within(self, margin: float, within: ArcSet) -> FreeWithin:
        """The certified free α of ``within``, certifying only there and only the smallest
        clearance over the obstacles (:class:`resolver.scene.evaluator.LowerEnvelope`).

        The fixed links' check and the broad phase are done once per margin, so asking for
        several sets at one pose costs only their certification.

        Args:
            margin: clearance (m) an α needs to count as free.
            within: the α (rad) to certify.
        """
        margin = clearance_margin(margin)
        if not isinstance(within, ArcSet):
            raise InvalidInput(f"within: expected an ArcSet of α, got {type(within).__name__}")
        screened = self._screened.get(margin)
        if screened is None:
            obstacle, reason = self._fixed_reason(margin)
            near = self.near(margin)
            screened = (obstacle, reason, near, None if reason else self.evaluator(near))
            self._screened[margin] = screened
        obstacle, reason, near, evaluator = screened
        names = tuple(self.scene.obstacles[i].name for i in near)
        if reason:
            return FreeWithin(ArcSet.empty(), (obstacle,), reason, names)
        if within.is_empty or not evaluator.names:
            return FreeWithin(within, (), "", names)
        envelope = LowerEnvelope(evaluator, margin)
        forbidden = certify(envelope, margin, within=[within.intervals])[0]
        free = within - ArcSet.from_normalized(forbidden) if forbidden else within
        blockers = tuple(n for n in evaluator.names if n in envelope.blockers)
        return FreeWithin(free, blockers, "", names)

    def obstacle_arcs(self, margin: float, hint: ObstacleArcs | None = None) -> ObstacleArcs:
        obstacle, reason = self._fixed_reason(margin)
        near = self.near(margin)
        names = tuple(self.scene.obstacles[i].name for i in near)
        if reason:
            return ObstacleArcs(
                ArcSet.empty(), {obstacle: ArcSet.full()}, reason, names, self.queries
            )
        evaluator = self.evaluator(near)
        forbidden_by: dict[str, ArcSet] = {}
        free = ArcSet.full()
        seeds = hint_angles(evaluator.names, hint)
        certified = certify(evaluator, margin, seeds)
        for name, forbidden in zip(evaluator.names, certified, strict=True):
            if forbidden:
                arcs = ArcSet.from_normalized(forbidden)
                forbidden_by[name] = arcs
                free = free - arcs
        self.queries += int(evaluator.queries[0])
        return ObstacleArcs(free, forbidden_by, "", names, self.queries)
