"""Exact forbidden arcs of α for spheres, in closed form: the certificates of point clouds.

A moving link is the segment from a fixed end F (the shoulder for the upper arm, the wrist for
the forearm) to the elbow E(α) = M + cos α·(R e1) + sin α·(R e2), of constant length
l = |E(α) − F|. For a point y, with v = y − F, the foot of y along the link is at
t(α) = v·(E(α) − F)/l = C + A cos α + B sin α, a sinusoid in α, and the squared distance from y
to the segment is a non-increasing function of t alone: |v|² for t ≤ 0, |v|² − t² for
0 ≤ t ≤ l and |v|² − 2lt + l² for t ≥ l. So the link comes within ``reach`` of y exactly where
t(α) exceeds one threshold τ, and that set is a single arc of α (empty or the whole circle at
the extremes), found with one ``arccos``: no sampling, no Lipschitz bound, exact to rounding.

:func:`tree_forbidden_arcs` applies this to every point of a cloud through its box tree: a
node's bounding sphere (centre c, radius h) gives an arc where every point of the node is
certainly too close (reach − h: an inner arc) and one outside which none of them can be
(reach + h: an outer arc). A node whose outer arcs lie inside the union of the inner arcs found
so far cannot change the answer and is dropped with all its points; only the nodes near the
ends of the forbidden set are refined down to their points.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from resolver.scene.aabb_tree import AABBTree

PAD = 1e-12
"""Rounding allowance (m): the arcs returned are those where the clearance is below the margin
plus PAD, so rounding in the closed form can never shrink a forbidden arc."""

FIRST_LEVEL = 4
"""The tree level the descent starts from (2⁴ nodes): above it a node's sphere is too wide to
prune much, and each level tested costs a round of numpy calls."""

LEVEL_STRIDE = 2
"""Levels descended between tests (a fan-out of 4): fewer, larger vectorised steps."""

Link = tuple[np.ndarray, float]
"""A moving link: its fixed end F (3,) in m, base frame, and its capsule radius in m."""


def sphere_arcs(
    centres: np.ndarray,
    reach: np.ndarray,
    fixed_end: np.ndarray,
    center: np.ndarray,
    re1: np.ndarray,
    re2: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The arcs of α where the segment F–E(α) comes closer than ``reach`` to each point.

    Args:
        centres: (n, 3) points, base frame, m.
        reach: (n,) distances, m; a point with reach ≤ 0 has no arc.
        fixed_end: (n, 3) or (3,) the end of each point's link that does not move with α
            (F), m.
        center, re1, re2: the circle's centre M and its radius times e1 and e2, m, so
            that E(α) = M + cos α·re1 + sin α·re2: (3,) each, or (n, 3), one circle per
            point.

    Returns:
        ``(index, lo, hi)``: for each point that has an arc, its row in ``centres`` and the
        open arc (lo, hi) in rad, with lo ∈ [−2π, π] and lo ≤ hi ≤ lo + 2π (the whole
        circle as (−π, π)); not yet wrapped into [−π, π] (see :func:`union`).
    """
    axis = center - fixed_end
    # |E(α) − F|², the same for every α (F lies on the circle's axis).
    l2 = np.einsum("...i,...i->...", axis, axis) + np.einsum("...i,...i->...", re1, re1)
    length = np.sqrt(l2)
    v = centres - fixed_end
    C = np.einsum("ij,ij->i", v, np.broadcast_to(axis, v.shape)) / length
    A = np.einsum("ij,ij->i", v, np.broadcast_to(re1, v.shape)) / length
    B = np.einsum("ij,ij->i", v, np.broadcast_to(re2, v.shape)) / length
    q = np.einsum("ij,ij->i", v, v) - reach * reach
    with np.errstate(invalid="ignore"):
        tau = np.where(q <= l2, np.sqrt(q), (q + l2) / (2.0 * length))
    amp = np.hypot(A, B)
    positive = reach > 0.0
    full = positive & ((q < 0.0) | (tau < C - amp))
    rows = np.flatnonzero(positive & ~full & (tau < C + amp))
    # Within [-1, 1) by the tests above (amp > 0 there); the clip only guards rounding.
    kappa = np.clip((tau[rows] - C[rows]) / amp[rows], -1.0, 1.0)
    half = np.arccos(kappa)
    mid = np.arctan2(B[rows], A[rows])
    every = np.flatnonzero(full)
    index = np.concatenate([every, rows])
    lo = np.concatenate([np.full(every.size, -math.pi), mid - half])
    hi = np.concatenate([np.full(every.size, math.pi), mid + half])
    return index, lo, hi


def union(
    lo: np.ndarray, hi: np.ndarray, prior: tuple[np.ndarray, np.ndarray] | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """The union of arcs (lo, hi) (as :func:`sphere_arcs` returns them) and of ``prior`` (an
    earlier union), as sorted disjoint intervals within [−π, π]: ``(starts, ends)``."""
    lo, hi = _wrapped(lo, hi)
    if prior is not None:
        lo, hi = np.concatenate([prior[0], lo]), np.concatenate([prior[1], hi])
    if lo.size == 0:
        return lo, hi
    order = np.argsort(lo, kind="stable")
    lo, hi = lo[order], hi[order]
    reach = np.maximum.accumulate(hi)
    first = np.flatnonzero(np.r_[True, lo[1:] > reach[:-1]])
    last = np.r_[first[1:], lo.size] - 1
    return lo[first], reach[last]


def union_per_owner(
    owner: np.ndarray, lo: np.ndarray, hi: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`union` of the arcs of each owner (an integer per arc) at once: ``(owner, starts,
    ends)`` of sorted disjoint intervals within [−π, π], sorted by owner then start."""
    shift = np.where(lo < -math.pi, 2.0 * math.pi, 0.0)
    lo, hi = lo + shift, hi + shift
    wraps = hi > math.pi
    owner = np.concatenate([owner, owner[wraps]])
    lo = np.concatenate([lo, np.full(int(wraps.sum()), -math.pi)])
    hi = np.concatenate([np.minimum(hi, math.pi), hi[wraps] - 2.0 * math.pi])
    if lo.size == 0:
        return owner, lo, hi
    order = np.lexsort((lo, owner))
    owner, lo, hi = owner[order], lo[order], hi[order]
    # Each owner's arcs moved to a window of its own (width 8 > 2π), so one running maximum
    # serves them all; the ends returned are the arcs' own, not the shifted ones.
    spaced = hi + 8.0 * owner
    reach = np.maximum.accumulate(spaced)
    first = np.flatnonzero(np.r_[True, (lo[1:] + 8.0 * owner[1:]) > reach[:-1]])
    return owner[first], lo[first], np.maximum.reduceat(hi, first)


def covered(lo: np.ndarray, hi: np.ndarray, cover: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """Whether each arc (lo, hi) (as :func:`sphere_arcs` returns them) lies inside the union
    ``cover`` (sorted disjoint intervals within [−π, π]); bool (n,)."""
    starts, ends = cover
    if starts.size == 0:
        return np.zeros(lo.size, dtype=bool)
    shift = np.where(lo < -math.pi, 2.0 * math.pi, 0.0)  # start every arc within [−π, π]
    lo, hi = lo + shift, hi + shift
    wraps = hi > math.pi
    ok = _inside(lo, np.minimum(hi, math.pi), starts, ends)
    ok[wraps] &= _inside(
        np.full(int(wraps.sum()), -math.pi), hi[wraps] - 2.0 * math.pi, starts, ends
    )
    return ok


def tree_forbidden_arcs(
    tree: AABBTree,
    points: np.ndarray,
    radius: float,
    links: Sequence[Link],
    center: np.ndarray,
    re1: np.ndarray,
    re2: np.ndarray,
    margin: float,
) -> tuple[list[tuple[float, float]], int]:
    """The α (rad) at which some moving link's capsule comes closer than ``margin`` (m) to some
    sphere of radius ``radius`` (m) around the tree's ``points`` (n, 3), exactly (to within
    :data:`PAD`), as sorted disjoint intervals within [−π, π]; with the number of closed-form
    (sphere, link) tests it took. ``center``, ``re1``, ``re2``: the circle as for
    :func:`sphere_arcs`, base frame, m."""
    ends = np.array([end for end, _ in links], dtype=float).reshape(-1, 3)
    reaches = np.array([margin + r + radius for _, r in links], dtype=float)
    count = len(links)
    cover = (np.empty(0), np.empty(0))
    tests = 0
    last = len(tree.levels) - 1
    level = min(FIRST_LEVEL, last)
    nodes = np.arange(1 << level)
    while nodes.size:
        if level == last:
            # The points of the leaves left, each exactly (padded so rounding cannot shrink).
            counts = tree.leaf_ends[nodes] - tree.leaf_starts[nodes]
            offset = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
            items = tree.perm[np.repeat(tree.leaf_starts[nodes], counts) + offset]
            _, lo, hi = sphere_arcs(
                np.tile(points[items], (count, 1)),
                np.repeat(reaches + PAD, items.size),
                np.repeat(ends, items.size, axis=0),
                center,
                re1,
                re2,
            )
            tests += count * items.size
            cover = union(lo, hi, cover)
            break
        node_centre, node_half, starts, stops = tree.levels[level]
        n = nodes.size
        spread = np.sqrt(np.einsum("ij,ij->i", node_half[nodes], node_half[nodes]))
        spread = np.where(stops[nodes] > starts[nodes], spread, np.inf)  # empty: no inner arc
        # Rows: inner arcs of every (link, node), then outer arcs, link-major.
        reach = np.repeat(reaches, n)
        spread = np.tile(spread, count)
        index, lo, hi = sphere_arcs(
            np.tile(node_centre[nodes], (2 * count, 1)),
            np.concatenate([reach - spread - PAD, reach + spread + PAD]),
            np.tile(np.repeat(ends, n, axis=0), (2, 1)),
            center,
            re1,
            re2,
        )
        tests += 2 * count * n
        inner = index < count * n
        cover = union(lo[inner], hi[inner], cover)
        if _is_full(cover):
            break
        # Keep the nodes with an outer arc that the inner arcs do not already cover.
        outer = ~inner
        open_ = ~covered(lo[outer], hi[outer], cover)
        keep = np.zeros(n, dtype=bool)
        keep[(index[outer][open_] - count * n) % n] = True
        keep &= np.isfinite(spread[:n])
        jump = min(LEVEL_STRIDE, last - level)
        nodes = ((nodes[keep] << jump)[:, None] + np.arange(1 << jump)).ravel()
        level += jump
    return list(zip(cover[0].tolist(), cover[1].tolist(), strict=True)), tests


def _wrapped(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Arcs of :func:`sphere_arcs` as pieces within [−π, π] (an arc through ±π in two)."""
    shift = np.where(lo < -math.pi, 2.0 * math.pi, 0.0)
    lo, hi = lo + shift, hi + shift
    wraps = hi > math.pi
    return (
        np.concatenate([lo, np.full(int(wraps.sum()), -math.pi)]),
        np.concatenate([np.minimum(hi, math.pi), hi[wraps] - 2.0 * math.pi]),
    )


def _inside(lo, hi, starts, ends) -> np.ndarray:
    """Whether each interval [lo, hi] lies inside one of the sorted disjoint [starts, ends]."""
    j = np.searchsorted(starts, lo, side="right") - 1
    return (j >= 0) & (ends[np.maximum(j, 0)] >= hi)


def _is_full(cover: tuple[np.ndarray, np.ndarray]) -> bool:
    starts, ends = cover
    return starts.size == 1 and starts[0] <= -math.pi and ends[0] >= math.pi
