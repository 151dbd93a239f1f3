"""Exact signed distances from line segments to primitive solids, vectorised over segments.

Each function takes K segments as arrays ``p0, p1`` of shape (K, 3) (m, in the solid's own frame
where it has one) and returns ``(distance, on_segment, on_solid)``: the signed distance (negative
when the segment enters the solid, then minus the penetration depth), and the witness points
(K, 3) on the segment and on the solid's surface. A capsule of radius r around the segment is
then ``distance − r`` away.

python-fcl answers these pairs by GJK, whose error we measured up to 3e-4 m for capsule-sphere
pairs; the closed forms here are exact to rounding, which the certified obstacle arcs rely on.
"""

from __future__ import annotations

import numpy as np


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.einsum("...i,...i->...", a, b)


def segment_point(p0: np.ndarray, p1: np.ndarray, c: np.ndarray):
    """Distance from K segments to points c (K, 3) or (3,); the solid is the point itself."""
    d = p1 - p0
    dd = _dot(d, d)
    t = np.clip(_dot(c - p0, d) / np.where(dd > 0.0, dd, 1.0), 0.0, 1.0)
    on_segment = p0 + t[..., None] * d
    c = np.broadcast_to(c, on_segment.shape)
    return np.linalg.norm(c - on_segment, axis=-1), on_segment, c.copy()


def segment_point_distance(p0: np.ndarray, p1: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Distances only, as :func:`segment_point` (the lean form used on hot paths)."""
    d = p1 - p0
    w = c - p0
    dd = np.add.reduce(d * d, -1)
    t = np.minimum(np.maximum(np.add.reduce(w * d, -1) / np.where(dd > 0.0, dd, 1.0), 0.0), 1.0)
    r = w - t[..., None] * d
    return np.sqrt(np.add.reduce(r * r, -1))


def segment_segment(p0: np.ndarray, p1: np.ndarray, q0: np.ndarray, q1: np.ndarray):
    """Closest points between K segment pairs (p0, p1) and (q0, q1); distance ≥ 0.

    The minimum is attained either at the lines' common perpendicular (when its feet fall
    inside both segments) or with an end of one segment; all five candidates are evaluated,
    so nearly parallel pairs need no special tolerance.
    """
    q0 = np.broadcast_to(q0, p0.shape)
    q1 = np.broadcast_to(q1, p0.shape)
    u, v, w0 = p1 - p0, q1 - q0, p0 - q0
    a, b, c = _dot(u, u), _dot(u, v), _dot(v, v)
    d, e = _dot(u, w0), _dot(v, w0)
    denom = a * c - b * b
    ok = denom > 0.0
    s = np.clip(np.where(ok, (b * e - c * d) / np.where(ok, denom, 1.0), 0.0), 0.0, 1.0)
    t = np.clip(np.where(ok, (a * e - b * d) / np.where(ok, denom, 1.0), 0.0), 0.0, 1.0)
    candidates = [(s, t)]
    # Each end of one segment against the other segment.
    safe_a = np.where(a > 0.0, a, 1.0)
    safe_c = np.where(c > 0.0, c, 1.0)
    for s_end in (0.0, 1.0):
        t_best = np.clip((b * s_end + e) / safe_c, 0.0, 1.0) * (c > 0.0)
        candidates.append((np.full_like(s, s_end), t_best))
    for t_end in (0.0, 1.0):
        s_best = np.clip((b * t_end - d) / safe_a, 0.0, 1.0) * (a > 0.0)
        candidates.append((s_best, np.full_like(s, t_end)))
    best = np.full(s.shape, np.inf)
    on_p = np.empty_like(p0)
    on_q = np.empty_like(p0)
    for sc, tc in candidates:
        pp = p0 + sc[..., None] * u
        qq = q0 + tc[..., None] * v
        dist = np.linalg.norm(pp - qq, axis=-1)
        better = dist < best
        best = np.where(better, dist, best)
        on_p = np.where(better[..., None], pp, on_p)
        on_q = np.where(better[..., None], qq, on_q)
    return best, on_p, on_q


def segment_segment_distance(
    p0: np.ndarray, p1: np.ndarray, q0: np.ndarray, q1: np.ndarray
) -> np.ndarray:
    """Distances only between K segment pairs, as :func:`segment_segment` (the hot-path form).

    The squared distance is a convex quadratic over (s, t) ∈ [0, 1]²: from the lines' common
    perpendicular, clamp s, let t follow, and if t leaves [0, 1] clamp it and let s follow;
    that reaches the minimum. It needs the perpendicular to be well defined, so pairs within
    about 1e-3 rad of parallel take the five candidates of :func:`_five_candidates` instead.
    The distance comes from the residual vector, so it keeps full precision near contact.
    Plain ufuncs throughout: on the few hundred rows of a certification round, numpy's
    Python-level wrappers would cost more than the arithmetic.
    """
    add, mul, lo, hi = np.add.reduce, np.multiply, np.maximum, np.minimum
    u, v, w = p1 - p0, q1 - q0, p0 - q0
    a, b, c = add(mul(u, u), -1), add(mul(u, v), -1), add(mul(v, v), -1)
    d, e = add(mul(u, w), -1), add(mul(v, w), -1)
    denom = a * c - b * b
    ok = denom > 1e-6 * a * c
    safe_a = np.where(a > 0.0, a, 1.0)
    safe_c = np.where(c > 0.0, c, 1.0)
    # Against a point (c = 0) the best s is the projection; a point p (a = 0) has s = 0.
    s = np.where(c > 0.0, (b * e - c * d) / np.where(ok, denom, 1.0), -d / safe_a)
    s = hi(lo(s, 0.0), 1.0)
    ok |= (a == 0.0) | (c == 0.0)
    t = (b * s + e) / safe_c
    t_clamped = hi(lo(t, 0.0), 1.0)
    s = np.where(t == t_clamped, s, hi(lo((b * t_clamped - d) / safe_a, 0.0), 1.0))
    r = w + s[..., None] * u - t_clamped[..., None] * v
    out = np.sqrt(add(mul(r, r), -1))
    if not ok.all():
        bad = ~ok
        out[bad] = _five_candidates(u[bad], v[bad], w[bad], a[bad], b[bad], c[bad], d[bad], e[bad])
    return out


def _five_candidates(u, v, w, a, b, c, d, e) -> np.ndarray:
    """Segment-segment distances from the five candidates of :func:`segment_segment` (the
    clamped perpendicular and the best point against each end), ranked by the quadratic
    form of the squared distance; robust for nearly parallel and degenerate pairs."""
    lo, hi = np.maximum, np.minimum
    denom = a * c - b * b
    ok = denom > 0.0
    safe_a = np.where(a > 0.0, a, 1.0)
    safe_c = np.where(c > 0.0, c, 1.0)
    safe_denom = np.where(ok, denom, 1.0)
    s = np.empty((5, *a.shape))
    t = np.empty((5, *a.shape))
    s[0] = hi(lo(np.where(ok, (b * e - c * d) / safe_denom, 0.0), 0.0), 1.0)
    t[0] = hi(lo(np.where(ok, (a * e - b * d) / safe_denom, 0.0), 0.0), 1.0)
    s[1], t[1] = 0.0, hi(lo(e / safe_c, 0.0), 1.0)
    s[2], t[2] = 1.0, hi(lo((b + e) / safe_c, 0.0), 1.0)
    s[3], t[3] = hi(lo(-d / safe_a, 0.0), 1.0), 0.0
    s[4], t[4] = hi(lo((b - d) / safe_a, 0.0), 1.0), 1.0
    # |w + s u − t v|² less the constant w·w.
    f = s * (a * s - 2.0 * b * t + 2.0 * d) + t * (c * t - 2.0 * e)
    best = np.argmin(f, axis=0)
    rows = np.arange(a.size).reshape(a.shape)
    s, t = s[best, rows], t[best, rows]
    r = w + s[..., None] * u - t[..., None] * v
    return np.sqrt(np.add.reduce(r * r, -1))


def segment_box(p0: np.ndarray, p1: np.ndarray, half: np.ndarray):
    """Signed distance from K segments to the box |x_i| ≤ half_i (box frame); half is (3,) or
    one box per segment (K, 3). :func:`segment_box_distance` is the distance-only form that
    gives 0, not minus the depth, to segments meeting the box.

    Outside, the squared distance along the segment, f(t), is a convex piecewise quadratic whose
    pieces change where a coordinate crosses a face plane, so f' is piecewise linear and
    non-decreasing: the minimiser is where f' changes sign, found exactly by linear
    interpolation between the two knots that bracket it. Inside, the penetration depth is the
    smallest overlap over the separating axes of a box and a segment: the 3 face normals and
    the 3 products of the segment with the edges.
    """
    half = np.broadcast_to(np.asarray(half, dtype=float), p0.shape)
    d = p1 - p0
    K = p0.shape[0]
    with np.errstate(divide="ignore", invalid="ignore"):
        crossings = np.concatenate([(half - p0) / d, (-half - p0) / d], axis=1)
    crossings = np.where(np.isfinite(crossings), np.clip(crossings, 0.0, 1.0), 0.0)
    knots = np.sort(np.concatenate([np.zeros((K, 1)), crossings, np.ones((K, 1))], axis=1), 1)
    x = p0[:, None, :] + knots[..., None] * d[:, None, :]  # (K, 8, 3)
    excess = np.abs(x) - half[:, None, :]
    pull = np.where(excess > 0.0, np.copysign(excess, x), 0.0)  # signed distance to the face
    slope = (pull * d[:, None, :]).sum(-1)  # f'(t) / 2 at each knot, non-decreasing in t
    rows = np.arange(K)
    first = np.argmax(slope >= 0.0, axis=1)  # first knot where f' ≥ 0 (the end if none)
    first = np.where((slope >= 0.0).any(axis=1), first, knots.shape[1] - 1)
    prev = np.maximum(first - 1, 0)
    s0, s1 = slope[rows, prev], slope[rows, first]
    t0, t1 = knots[rows, prev], knots[rows, first]
    # f' is linear between the two knots; its zero is the minimiser (or the knot itself).
    span = s1 - s0
    t = np.where(span > 0.0, t0 - s0 * (t1 - t0) / np.where(span > 0.0, span, 1.0), t1)
    t = np.where(first == 0, knots[:, 0], np.clip(t, t0, t1))
    on_segment = p0 + t[:, None] * d
    on_box = np.clip(on_segment, -half, half)
    dist = np.linalg.norm(on_segment - on_box, axis=1)

    # Whether the segment meets the box is decided by slab clipping, not by the rounded distance.
    with np.errstate(divide="ignore", invalid="ignore"):
        t_a = (-half - p0) / d
        t_b = (half - p0) / d
    parallel = d == 0.0
    inside_slab = np.abs(p0) <= half
    enter = np.where(parallel, np.where(inside_slab, -np.inf, np.inf), np.minimum(t_a, t_b))
    leave = np.where(parallel, np.where(inside_slab, np.inf, -np.inf), np.maximum(t_a, t_b))
    t_in = np.maximum(enter.max(axis=1), 0.0)
    t_out = np.minimum(leave.min(axis=1), 1.0)
    inside = t_in <= t_out
    dist = np.where(inside, 0.0, dist)
    if inside.any():
        depth, seg_pt, box_pt = _box_penetration(p0[inside], d[inside], half[inside])
        dist[inside] = -depth
        on_segment[inside] = seg_pt
        on_box[inside] = box_pt
    return dist, on_segment, on_box


def segment_box_slab_bound(p0: np.ndarray, p1: np.ndarray, half: np.ndarray) -> np.ndarray:
    """A lower bound (m) of the distance from K segments to boxes (box frame, half sizes
    (K, 3)): the largest gap, over the three axes, between the segment's and the box's
    extents along that axis (no point pair can be closer than along one coordinate). A few
    array operations, against the knot sort of :func:`segment_box_distance`."""
    below = np.minimum(p0, p1) - half
    above = -half - np.maximum(p0, p1)
    return np.maximum(np.maximum(below, above).max(axis=1), 0.0)


def segment_box_faces(p0: np.ndarray, p1: np.ndarray, half: np.ndarray) -> np.ndarray:
    """Whether each of K segments (box frame, half sizes (K, 3)) lies within the box's extent
    on two axes or more. Every point of such a segment is nearest to the box across the face
    of the third axis (or inside), so :func:`segment_box_slab_bound` is its exact distance:
    for a wall facing a link, the common case, the knot sort is not needed."""
    within = (np.abs(p0) <= half) & (np.abs(p1) <= half)
    return within.sum(axis=1) >= 2


def segment_box_distance(p0: np.ndarray, p1: np.ndarray, half: np.ndarray) -> np.ndarray:
    """Distances only from K segments to boxes (box frame, half sizes (K, 3)), 0 for segments
    that meet the box (an upper bound of their signed distance, much cheaper than the depth):
    lean, for hot paths."""
    d = p1 - p0
    K = p0.shape[0]
    knots = np.empty((K, 7))
    with np.errstate(divide="ignore", invalid="ignore"):
        np.divide(half - p0, d, out=knots[:, :3])
        np.divide(-half - p0, d, out=knots[:, 3:6])
    knots[~(knots > 0.0)] = 0.0  # also NaN and −inf, from d = 0
    knots[knots > 1.0] = 1.0
    knots[:, 6] = 1.0
    knots.sort(axis=1)  # 0 is in there: every row has a knot at its start
    x = p0[:, None, :] + knots[..., None] * d[:, None, :]
    excess = np.maximum(np.abs(x) - half[:, None, :], 0.0)
    slope = np.add.reduce(np.copysign(excess, x) * d[:, None, :], -1)
    rising = slope >= 0.0
    first = np.where(rising.any(axis=1), np.argmax(rising, axis=1), 6)
    rows = np.arange(K)
    prev = np.maximum(first - 1, 0)
    s0, s1 = slope[rows, prev], slope[rows, first]
    t0, t1 = knots[rows, prev], knots[rows, first]
    span = s1 - s0
    t = np.where(span > 0.0, t0 - s0 * (t1 - t0) / np.where(span > 0.0, span, 1.0), t1)
    t = np.minimum(np.maximum(t, t0), t1)
    gap = np.maximum(np.abs(p0 + t[:, None] * d) - half, 0.0)
    return np.sqrt(np.add.reduce(gap * gap, -1))


def _box_penetration(p0: np.ndarray, d: np.ndarray, half: np.ndarray):
    """Penetration depth of segments that meet the box, with witness points."""
    axes = [np.broadcast_to(np.eye(3)[i], p0.shape) for i in range(3)]
    for i in range(3):
        cross = np.cross(d, np.eye(3)[i])
        norm = np.linalg.norm(cross, axis=-1, keepdims=True)
        # A segment along an edge gives no axis; reuse the face normal, harmless in the min.
        axes.append(np.where(norm > 1e-12, cross / np.where(norm > 1e-12, norm, 1.0), axes[i]))
    best_depth = np.full(p0.shape[0], np.inf)
    best_axis = np.zeros_like(p0)
    for u in axes:
        box_radius = _dot(np.abs(u), half)
        a0, a1 = _dot(p0, u), _dot(p0 + d, u)
        lo, hi = np.minimum(a0, a1), np.maximum(a0, a1)
        push_plus = box_radius - lo  # move the segment along +u until it clears the box
        push_minus = hi + box_radius
        depth = np.minimum(push_plus, push_minus)
        sign = np.where(push_plus <= push_minus, 1.0, -1.0)
        better = depth < best_depth
        best_depth = np.where(better, depth, best_depth)
        best_axis = np.where(better[:, None], sign[:, None] * u, best_axis)
    # Witnesses: the segment end deepest against the axis, and that point pushed out by depth.
    a0, a1 = _dot(p0, best_axis), _dot(p0 + d, best_axis)
    seg_pt = np.where((a0 <= a1)[:, None], p0, p0 + d)
    return best_depth, seg_pt, seg_pt + best_depth[:, None] * best_axis


GRID_POINTS = 17
GRID_ROUNDS = 13
"""The line search of :func:`segment_cylinder`: each round samples the bracket at
``GRID_POINTS`` points and keeps the two intervals beside the best one, shrinking it 8-fold,
so after ``GRID_ROUNDS`` rounds it is 8⁻¹³ ≈ 2e-12 of the segment (the distance exact to about
1e-12 m on arm-sized segments). Few rounds of many points suit the small batches of the
online tracker, where numpy's per-call cost dominates; a golden-section search needs 64."""


def cylinder_signed(x: np.ndarray, radius: np.ndarray, half_length: np.ndarray) -> np.ndarray:
    """Signed distance from points x (..., 3) to the solid cylinder ρ ≤ radius, |z| ≤
    half_length (its own frame, axis z): outside the distance to the surface, inside minus
    the distance to the nearest face."""
    radial = np.hypot(x[..., 0], x[..., 1]) - radius
    axial = np.abs(x[..., 2]) - half_length
    outside = np.hypot(np.maximum(radial, 0.0), np.maximum(axial, 0.0))
    return np.where((radial > 0.0) | (axial > 0.0), outside, np.maximum(radial, axial))


def segment_cylinder(p0: np.ndarray, p1: np.ndarray, radius, half_length):
    """Signed distance from K segments to solid cylinders (own frame, axis z, centred at the
    origin; radius and half-length scalars or (K,)), with witness points.

    The signed distance to a convex solid is a convex function of the point, so along a
    segment it has one minimum, which lies beside the best of any set of samples: a refined
    grid search (``GRID_ROUNDS``) finds it. Outside, that minimum is the distance. A segment
    that enters the cylinder gets minus the depth of its deepest point, which is no deeper
    than the true penetration depth (moving the segment out must move that point out): an
    upper bound of the signed distance, like the box's lean form.
    """
    d = p1 - p0
    K = p0.shape[0]
    radius = np.broadcast_to(np.asarray(radius, dtype=float), (K,))
    half_length = np.broadcast_to(np.asarray(half_length, dtype=float), (K,))

    rows = np.arange(K)
    lo, hi = np.zeros(K), np.ones(K)
    steps = np.linspace(0.0, 1.0, GRID_POINTS)
    last = GRID_POINTS - 1
    for _ in range(GRID_ROUNDS):
        ts = lo[:, None] + (hi - lo)[:, None] * steps  # the ends of [0, 1] in the first round
        values = cylinder_signed(
            p0[:, None, :] + ts[..., None] * d[:, None, :], radius[:, None], half_length[:, None]
        )
        best = np.argmin(values, axis=1)
        t, distance = ts[rows, best], values[rows, best]
        lo, hi = ts[rows, np.maximum(best - 1, 0)], ts[rows, np.minimum(best + 1, last)]
    on_segment = p0 + t[:, None] * d
    return distance, on_segment, _cylinder_nearest(on_segment, radius, half_length)


def _cylinder_nearest(x: np.ndarray, radius: np.ndarray, half_length: np.ndarray) -> np.ndarray:
    """The nearest point of the cylinder's surface to points x (K, 3) in its frame."""
    rho = np.hypot(x[:, 0], x[:, 1])
    safe = np.where(rho > 0.0, rho, 1.0)
    ux = np.where(rho > 0.0, x[:, 0] / safe, 1.0)
    uy = np.where(rho > 0.0, x[:, 1] / safe, 0.0)
    z = x[:, 2]
    inside = (rho <= radius) & (np.abs(z) <= half_length)
    # Outside: clamp the radius and the height. Inside: out through the nearest face.
    r_out = np.minimum(rho, radius)
    z_out = np.clip(z, -half_length, half_length)
    to_side = radius - rho
    to_cap = half_length - np.abs(z)
    side = inside & (to_side <= to_cap)
    r_near = np.where(side, radius, r_out)
    z_near = np.where(inside & ~side, np.copysign(half_length, z), z_out)
    return np.stack([r_near * ux, r_near * uy, z_near], axis=1)


def segment_halfspace(p0: np.ndarray, p1: np.ndarray, normal: np.ndarray, offset: float):
    """Signed distance from segments to the solid half-space n·x ≤ offset (n unit)."""
    h0 = p0 @ normal - offset
    h1 = p1 @ normal - offset
    first = h0 <= h1
    dist = np.where(first, h0, h1)
    on_segment = np.where(first[:, None], p0, p1)
    return dist, on_segment, on_segment - dist[:, None] * normal
