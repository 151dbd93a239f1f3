"""The Lipschitz certifier: free and forbidden arcs of α from clearance bounds.

Only the upper arm and the forearm move with α, every one of their points at most R (the
circle's radius) per radian, so each clearance is R-Lipschitz in α. Between two samples a and b
with clearances d_a and d_b, the clearance stays above ``(d_a + d_b − R·|b − a|) / 2`` and
below ``(d_a + d_b + R·|b − a|) / 2``; intervals are split until one of those bounds decides
them, so every returned free arc is proven clear and every forbidden arc holds a sampled α
that is too close.

Near a free/forbidden transition the Lipschitz bound needs intervals that shrink in
proportion to their distance from it. On the clear side a second bound does better. Every
point of a moving link moves on a circle of radius ρ ≤ R (|ṗ| ≤ R, |p̈| ≤ R per radian), and
the distance to any closed set is semiconcave with constant 1/δ where it is at least δ, so
each point's clearance f satisfies f'' ≤ R²/δ + R =: K. The clearance, their minimum over
the links' points, then lies above min(d_a, d_b) − K·w²/8 on [a, b]: at each α it equals
some point's f, which is at least d_a and d_b at the ends and bends by at most K. δ is the
Lipschitz bound inside plus the thinner link's radius (it must be positive). The bound is
quadratic in w, so intervals of width ~√(ε) clear a point ε above the margin, not ~ε.

Spheres and point clouds need no sampling: each sphere's (each point's) forbidden α for a link
is one arc in closed form (:mod:`resolver.scene.sphere_arcs`), so their forbidden arcs come
exact from the evaluator.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ..model.arcs import ArcSet
from .evaluator import BatchEvaluator, LowerEnvelope
from .results import ObstacleArcs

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


def certify(
    evaluator: BatchEvaluator | LowerEnvelope,
    margin: float,
    seeds: list[np.ndarray] | None = None,
    within: Sequence[Sequence[tuple[float, float]]] | None = None,
) -> list[list]:
    """Forbidden intervals per function (obstacle or self pair), by certified splitting,
    merged into sorted disjoint lists within [−π, π]; with ``within`` (per function, sorted
    disjoint intervals, rad), only the α in a function's intervals are sampled for it and its
    forbidden intervals lie in them (closed forms, which need no samples, come whole: see
    ``evaluator.closed_form``). ``seeds`` (per function, rad) add first-round samples on the
    whole circle (:func:`hint_angles`); they are not used with ``within``.

    All functions are refined together, so each round costs one vectorised evaluation.
    Values are exact clearances, or lower bounds above each sample's cutoff
    ``margin + R·w/2`` (R its function's rate, w the wider interval beside it): such a sample
    certifies its intervals exactly as the exact value would, so "clear" is proven and "too
    close" holds for the obstacle itself. Every kind has an exact distance; nothing is padded.
    """
    count = len(evaluator.names)
    if count == 0:
        return []
    found: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
    # Functions with exact forbidden arcs in closed form (spheres, clouds) skip the sampling.
    closed = evaluator.closed_arcs(margin)
    pieces = [(f, lo, hi) for f, arcs in closed.items() for lo, hi in arcs]
    if pieces:
        table = np.array(pieces, dtype=float)  # one conversion, not one per function
        found.append((table[:, 0].astype(np.int64), table[:, 1], table[:, 2]))
    todo = [f for f in range(count) if f not in closed and (within is None or within[f])]
    if not todo:
        return _merge_per_function(count, found)
    lipschitz = evaluator.lipschitz  # per function: the circle's radius at its pose
    link_radius = float(np.min(evaluator.radii))
    edges = np.linspace(-math.pi, math.pi, INITIAL_SAMPLES + 1)
    if within is None:
        knots = [edges] * len(todo)
        if seeds is not None:
            knots = [np.unique(np.concatenate([edges, seeds[f]])) for f in todo]
        sizes = np.array([k.size for k in knots])
        fids = np.repeat(np.array(todo, dtype=np.int64), sizes)
        angles = np.concatenate(knots)
    else:
        fids, angles, sizes = _knots_within(edges, todo, within)
    # Intervals as parallel arrays: function id, ends, and the values at both ends.
    inner = np.ones(angles.size, dtype=bool)
    inner[np.cumsum(sizes) - 1] = False  # none from one run of knots to the next
    fid = fids[inner]
    a = angles[inner]
    b = angles[1:][inner[:-1]]
    # Each knot's wider neighbouring interval (none across the ends of its run).
    gaps = np.where(inner[:-1], np.diff(angles), 0.0)
    beside = np.maximum(np.append(gaps, 0.0), np.insert(gaps, 0, 0.0))
    values = evaluator.lower_bounds(fids, angles, _cutoff(margin, lipschitz[fids], beside))
    va, vb = values[inner], values[1:][inner[:-1]]
    steps = np.arange(1, SPLIT) / SPLIT
    budget = MAX_EVALUATIONS * evaluator.poses
    while fid.size:
        width = b - a
        rate = lipschitz[fid]
        swing = rate * width
        floor = 0.5 * (va + vb - swing)  # the Lipschitz bound of the clearance inside
        clear = floor >= margin
        # The semiconcave bound, decisive near a transition (see the module docstring).
        reach = floor + link_radius
        with np.errstate(divide="ignore"):
            bend = np.where(reach > 0.0, rate * rate / reach + rate, np.inf)
        clear |= np.minimum(va, vb) - 0.125 * bend * width * width >= margin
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
                knots = np.empty((aa.size, inner.shape[1] + 2))  # column_stack costs more
                knots[:, 0], knots[:, 1:-1], knots[:, -1] = aa, inner, bb
                groups.append((fa, vaa, vbb, knots))
        beside = []
        for _, _, _, knots in groups:
            widths = np.diff(knots, axis=1)
            beside.append(np.maximum(widths[:, :-1], widths[:, 1:]).ravel())
        news_fid = np.concatenate([np.repeat(g[0], g[3].shape[1] - 2) for g in groups])
        news = evaluator.lower_bounds(
            news_fid,
            np.concatenate([g[3][:, 1:-1].ravel() for g in groups]),
            _cutoff(margin, lipschitz[news_fid], np.concatenate(beside)),
        )
        parts, start = [], 0
        for fa, vaa, vbb, knots in groups:
            inner = knots.shape[1] - 2
            new = news[start : start + fa.size * inner].reshape(fa.size, inner)
            start += fa.size * inner
            vals = np.empty_like(knots)
            vals[:, 0], vals[:, 1:-1], vals[:, -1] = vaa, new, vbb
            parts.append(
                (
                    np.repeat(fa, inner + 1),
                    knots[:, :-1].ravel(),
                    knots[:, 1:].ravel(),
                    vals[:, :-1].ravel(),
                    vals[:, 1:].ravel(),
                )
            )
        fid, a, b, va, vb = (np.concatenate(column) for column in zip(*parts, strict=True))
    return _merge_per_function(count, found)


def _cutoff(margin: float, lipschitz: np.ndarray, beside: np.ndarray) -> np.ndarray:
    """Per sample, the clearance (m) above which a lower bound serves as well as the exact
    value: ``margin + R·w/2`` (R its function's rate, m/rad; w the wider of the intervals
    beside it, rad). A bound above it proves those intervals clear wherever the exact value
    would (their other ends' cutoffs are as high), and splitting only narrows them. Any cutoff
    at or above the margin keeps the certificates sound: "clear" from a lower bound holds for
    the exact value, and "too close" is never decided on a bound above the margin, as the
    R-Lipschitz clearance cannot fall far enough below it across one interval."""
    return margin + 0.5 * lipschitz * beside


def hint_angles(names: Sequence[str], hint: ObstacleArcs | None) -> list[np.ndarray] | None:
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


def _knots_within(
    edges: np.ndarray, todo: list[int], within: Sequence[Sequence[tuple[float, float]]]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The first-round knots of functions certified only in their ``within`` intervals: per
    interval a run of its two ends with the uniform ``edges`` between them, so that every
    first-round interval lies in one of them. Returns the function id and angle (rad) of each
    knot and the length of each run."""
    pieces = [(f, lo, hi) for f in todo for lo, hi in within[f]]
    owner = np.array([f for f, _, _ in pieces], dtype=np.int64)
    lo = np.array([x for _, x, _ in pieces])
    hi = np.array([x for _, _, x in pieces])
    first = np.searchsorted(edges, lo, side="right")  # the first edge above lo
    sizes = np.searchsorted(edges, hi, side="left") - first + 2
    run = np.repeat(np.arange(sizes.size), sizes)
    position = np.arange(run.size) - np.repeat(np.cumsum(sizes) - sizes, sizes)
    inside = edges[np.minimum(first[run] + position - 1, edges.size - 1)]
    angles = np.where(position == 0, lo[run], np.where(position == sizes[run] - 1, hi[run], inside))
    return owner[run], angles, sizes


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
