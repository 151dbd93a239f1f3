"""A balanced tree of axis-aligned boxes over points or triangles, for exact segment distances.

:class:`AABBTree` splits the items at the median of their centres along the longest axis of
each node, level by level, so the tree is a complete binary tree stored as arrays: node i of a
level has children 2i and 2i + 1 on the next one, and every node covers a contiguous range of
the item permutation. A query for K segments walks the levels for all segments at once
(branch and bound, vectorised, testing every ``LEVEL_STRIDE``-th level): a (segment, node) pair
survives while the closed-form distance from the segment to the node's box is no more than the
best exact distance found so far (the exact distances of each node's middle item keep that
bound tight), and the survivors at the leaves get the exact distance of every item they hold.
The result is the exact minimum, since a pruned box holds no item closer than that bound.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from resolver.scene.distance import segment_box_distance, segment_point_distance

LEAF_SIZE = 16
"""Items per leaf, at most; leaves hold between LEAF_SIZE / 2 and LEAF_SIZE."""

LEVEL_STRIDE = 2
"""Levels descended between box tests in a query (a fan-out of 2**LEVEL_STRIDE)."""

_ROUNDING = 1e-12  # box bounds are widened by this (m), so rounding cannot prune the best item

ItemDistance = Callable[[np.ndarray, np.ndarray], np.ndarray]
"""``(segment index (M,), item index (M,)) -> exact distance (M,)`` for M pairs, m."""


class AABBTree:
    """The tree over N items whose boxes are ``lo``, ``hi`` (N, 3) in m.

    Args:
        lo, hi: (N, 3) corners of each item's box; pass the same array twice for points.
        leaf_size: items per leaf at most.
    """

    def __init__(self, lo: np.ndarray, hi: np.ndarray, leaf_size: int = LEAF_SIZE) -> None:
        n = lo.shape[0]
        depth = max(0, int(np.ceil(np.log2(max(n, 1) / leaf_size))))
        perm = np.arange(n)
        points = lo is hi  # boxes of points: one array serves as corners and centres
        # The items' corners and centres in the current order, permuted along with perm.
        lo_p = lo
        hi_p = lo_p if points else hi
        centre_p = lo_p if points else 0.5 * (lo + hi)
        starts, ends = np.array([0]), np.array([n])
        # Per level: box centre, box half size, and each node's range of the permutation.
        self.levels: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []
        for level in range(depth + 1):
            sizes = ends - starts
            box_lo = np.minimum.reduceat(lo_p, starts, axis=0)
            box_hi = np.maximum.reduceat(hi_p, starts, axis=0)
            self.levels.append(
                (0.5 * (box_lo + box_hi), 0.5 * (box_hi - box_lo) + _ROUNDING, starts, ends)
            )
            if level == depth:
                break
            # Order each node's items along its longest axis, then split it at the middle.
            if points:
                c_lo, c_hi = box_lo, box_hi
            else:
                c_lo = np.minimum.reduceat(centre_p, starts, axis=0)
                c_hi = np.maximum.reduceat(centre_p, starts, axis=0)
            rows = np.arange(starts.size)
            axis = np.argmax(c_hi - c_lo, axis=1)
            extent = (c_hi - c_lo)[rows, axis]
            node = np.repeat(rows, sizes)
            # One sort for all nodes: the node index plus the position in the node, in [0, 0.5].
            rel = (centre_p[np.arange(n), axis[node]] - c_lo[rows, axis][node]) / np.maximum(
                extent[node], 1e-300
            )
            order = np.argsort(node + 0.5 * rel)
            perm = perm[order]
            lo_p = lo_p[order]
            hi_p = lo_p if points else hi_p[order]
            centre_p = lo_p if points else centre_p[order]
            mid = starts + sizes // 2
            starts = np.stack([starts, mid], axis=1).ravel()
            ends = np.stack([mid, ends], axis=1).ravel()
        self.perm = perm
        self.leaf_starts, self.leaf_ends = starts, ends
        self.size = n

    def _steps(self) -> list[tuple[int, int]]:
        """The levels a query tests and how many levels it then jumps: every LEVEL_STRIDE-th
        level and the leaves. Skipping levels trades more box tests per call for fewer numpy
        calls, whose fixed cost dominates on the few hundred pairs of a query."""
        last = len(self.levels) - 1
        tested = [*range(0, last, LEVEL_STRIDE), last]
        return [(a, b - a) for a, b in zip(tested, [*tested[1:], last], strict=True)]

    def segment_distances(
        self,
        p0: np.ndarray,
        p1: np.ndarray,
        item_distance: ItemDistance,
        cutoff: np.ndarray | None = None,
    ) -> np.ndarray:
        """Exact distances (K,) from K segments (p0, p1 (K, 3)) to the nearest item.

        Args:
            item_distance: the exact distance of (segment, item) pairs.
            cutoff: (K,) optional; a segment with no item within its cutoff gets a lower bound
                of its distance above the cutoff instead (a box distance).
        """
        K = p0.shape[0]
        best = np.full(K, np.inf)
        bound = np.full(K, np.inf)  # the smallest box distance pruned by the cutoff
        limit = np.full(K, np.inf) if cutoff is None else np.asarray(cutoff, dtype=float)
        seg = np.arange(K)  # stays sorted: filtering and repeating keep the order
        node = np.zeros(K, dtype=np.int64)
        steps = self._steps()
        for level, jump in steps:
            centre, half, starts, ends = self.levels[level]
            c = centre[node]
            lb = segment_box_distance(p0[seg] - c, p1[seg] - c, half[node])
            if jump:
                # The middle item of each node is a real item: its exact distance bounds the
                # minimum from above and lets far boxes be pruned early.
                middle = self.perm[(starts[node] + ends[node]) // 2]
                _min_into(best, seg, item_distance(seg, middle))
            keep = lb <= np.minimum(best[seg], limit[seg])
            cut = ~keep & (lb > limit[seg])
            if cut.any():
                _min_into(bound, seg[cut], lb[cut])
            seg, node = _children(seg[keep], node[keep], jump)
        if seg.size:  # every item of the surviving leaves, exactly
            counts = self.leaf_ends[node] - self.leaf_starts[node]
            pair_seg = np.repeat(seg, counts)
            offset = np.arange(pair_seg.size) - np.repeat(np.cumsum(counts) - counts, counts)
            items = self.perm[np.repeat(self.leaf_starts[node], counts) + offset]
            _min_into(best, pair_seg, item_distance(pair_seg, items))
        return np.where(best <= limit, best, np.minimum(best, bound))

    def far_bounds(
        self,
        p0: np.ndarray,
        p1: np.ndarray,
        limit: np.ndarray,
        anchors: np.ndarray | None = None,
    ) -> np.ndarray:
        """Lower bounds (K,) of the distance from K segments to the items, from boxes alone:
        a value above ``limit`` (K,) is a valid lower bound (no leaf box comes within the
        limit); segments found near get −inf (decide them exactly).

        Args:
            anchors: (N, 3) optional, a point on each item (a triangle's vertex): a segment
                within its limit of the anchor of a node's middle item is near, and stops
                descending early.
        """
        K = p0.shape[0]
        bound = np.full(K, np.inf)
        near = np.zeros(K, dtype=bool)
        seg = np.arange(K)
        node = np.zeros(K, dtype=np.int64)
        for level, jump in self._steps():
            centre, half, starts, ends = self.levels[level]
            c = centre[node]
            lb = segment_box_distance(p0[seg] - c, p1[seg] - c, half[node])
            keep = lb <= limit[seg]
            _min_into(bound, seg[~keep], lb[~keep])
            seg, node = seg[keep], node[keep]
            if not jump:
                break
            if anchors is not None and seg.size:
                point = anchors[self.perm[(starts[node] + ends[node]) // 2]]
                close = segment_point_distance(p0[seg], p1[seg], point) <= limit[seg]
                near[seg[close]] = True
                keep = ~near[seg]
                seg, node = seg[keep], node[keep]
            seg, node = _children(seg, node, jump)
        near[seg] = True
        return np.where(near, -np.inf, bound)

    def ray_candidates(
        self, origins: np.ndarray, direction: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """(ray index, item index) pairs whose leaf box the ray origin + t·direction, t ≥ 0,
        meets: every item the ray can hit is among them. ``origins`` (M, 3), one direction
        (3,) with no zero component."""
        inv = 1.0 / direction
        ray = np.arange(origins.shape[0])
        node = np.zeros(ray.size, dtype=np.int64)
        for level, jump in self._steps():
            centre, half = self.levels[level][:2]
            c, h = centre[node], half[node]
            t0 = (c - h - origins[ray]) * inv
            t1 = (c + h - origins[ray]) * inv
            enter = np.minimum(t0, t1).max(axis=1)
            leave = np.maximum(t0, t1).min(axis=1)
            keep = leave >= np.maximum(enter, 0.0)
            ray, node = _children(ray[keep], node[keep], jump)
        counts = self.leaf_ends[node] - self.leaf_starts[node]
        pair_ray = np.repeat(ray, counts)
        offset = np.arange(pair_ray.size) - np.repeat(np.cumsum(counts) - counts, counts)
        return pair_ray, self.perm[np.repeat(self.leaf_starts[node], counts) + offset]


def _children(seg: np.ndarray, node: np.ndarray, jump: int):
    """Each (segment, node) pair replaced by the pairs of its descendants ``jump`` levels
    down (the pairs themselves when jump is 0); segments stay sorted."""
    if jump == 0:
        return seg, node
    fan = 1 << jump
    return np.repeat(seg, fan), (node[:, None] * fan + np.arange(fan)).ravel()


def _min_into(target: np.ndarray, index: np.ndarray, values: np.ndarray) -> None:
    """target[index] = min(target[index], values), for sorted index with repeats."""
    if index.size == 0:
        return
    first = np.flatnonzero(np.r_[True, index[1:] != index[:-1]])
    rows = index[first]
    target[rows] = np.minimum(target[rows], np.minimum.reduceat(values, first))
