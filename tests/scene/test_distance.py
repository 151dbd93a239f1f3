"""resolver.distance against independent closed forms, and python-fcl against both.

References (tests/scene_helpers.py): point–segment by projection; segment–segment from the 2×2
normal equations plus the four end-point cases; segment–box and segment–cylinder outside by
golden-section search of the (convex) point-to-solid distance along the segment (and dense
sampling), the box inside by a separating-axis computation, checked in turn against many random
directions. Segments meeting the box are told apart by slab
clipping, not by any distance.
"""

from __future__ import annotations

import fcl
import numpy as np
import pytest
from scene_helpers import (
    box_mesh,
    box_overlap,
    line_minimum,
    norm,
    point_box,
    point_cylinder,
    random_rotation,
    random_unit,
    ref_point_segment,
    ref_segment_box,
    ref_segment_segment,
    rigid,
    sat_depth,
    segment_meets_box,
)
from scipy.spatial.transform import Rotation

import resolver as rs
from resolver.scene import distance as dist
from resolver.scene.stacked import stacked_distances

TOL = 1e-9


def _random_segments(rng, K, scale=0.5, length=0.6):
    p0 = rng.normal(size=(K, 3)) * scale
    return p0, p0 + rng.normal(size=(K, 3)) * length


# ---------------------------------------------------------------- point


def test_segment_point_matches_projection():
    rng = np.random.default_rng(11)
    K = 2000
    p0, p1 = _random_segments(rng, K)
    p1[:100] = p0[:100]  # degenerate segments (points)
    c = rng.normal(size=(K, 3)) * 0.6
    t_on = rng.uniform(0.0, 1.0, 200)
    c[100:300] = p0[100:300] + t_on[:, None] * (p1[100:300] - p0[100:300])  # on the segment
    ref, _, foot = ref_point_segment(p0, p1, c)

    d, on_seg, on_solid = dist.segment_point(p0, p1, c)
    assert np.abs(d - ref).max() <= TOL
    assert np.abs(on_seg - foot).max() <= TOL
    assert np.array_equal(on_solid, c)
    assert np.abs(dist.segment_point_distance(p0, p1, c) - ref).max() <= TOL
    # One point for all segments, as the sphere obstacle calls it.
    d1, _, on1 = dist.segment_point(p0, p1, c[0])
    assert np.abs(d1 - ref_point_segment(p0, p1, c[0])[0]).max() <= TOL
    assert np.array_equal(on1, np.broadcast_to(c[0], on1.shape))


# ---------------------------------------------------------------- segment pairs


def _segment_pairs(rng):
    """General, nearly crossing, crossing, parallel, collinear, nearly parallel and degenerate
    pairs."""
    groups = []
    K = 1000
    groups.append((*_random_segments(rng, K), *_random_segments(rng, K)))
    # q passes within a few mm of (or exactly through) a point of p.
    K = 700
    p0, p1 = _random_segments(rng, K)
    s = rng.uniform(0.0, 1.0, K)
    hit = p0 + s[:, None] * (p1 - p0) + random_unit(rng, K) * rng.uniform(0, 0.005, K)[:, None]
    hit[:200] = p0[:200] + s[:200, None] * (p1[:200] - p0[:200])
    direction = random_unit(rng, K) * rng.uniform(0.05, 0.5, K)[:, None]
    u = rng.uniform(0.0, 1.0, K)[:, None]
    groups.append((p0, p1, hit - u * direction, hit + (1 - u) * direction))
    # Exactly parallel, offset or collinear, overlapping or not.
    K = 500
    p0, p1 = _random_segments(rng, K)
    offset = random_unit(rng, K) * rng.uniform(0.0, 0.3, K)[:, None]
    offset[:100] = 0.0
    a, b = rng.uniform(-0.5, 1.5, (2, K))
    q0 = p0 + a[:, None] * (p1 - p0) + offset
    q1 = p0 + b[:, None] * (p1 - p0) + offset
    groups.append((p0, p1, q0, q1))
    # Nearly parallel (1e-5 .. 1e-3 rad).
    K = 300
    p0, p1 = _random_segments(rng, K)
    angle = 10.0 ** rng.uniform(-5, -3, K)
    axis = np.cross(p1 - p0, random_unit(rng, K))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    turn = Rotation.from_rotvec(axis * angle[:, None]).as_matrix()
    d = np.einsum("kij,kj->ki", turn, p1 - p0)
    q0 = p0 + random_unit(rng, K) * 0.1 + rng.uniform(-0.3, 0.3, K)[:, None] * (p1 - p0)
    groups.append((p0, p1, q0, q0 + d * rng.uniform(0.3, 1.5, K)[:, None]))
    # Degenerate: one or both segments are points.
    K = 200
    p0, p1 = _random_segments(rng, K)
    q0, q1 = _random_segments(rng, K)
    p1[:100] = p0[:100]
    q1[50:150] = q0[50:150]
    groups.append((p0, p1, q0, q1))
    return tuple(np.concatenate(parts) for parts in zip(*groups, strict=True))


def test_segment_segment_matches_normal_equations():
    rng = np.random.default_rng(12)
    p0, p1, q0, q1 = _segment_pairs(rng)
    assert len(p0) >= 2500
    ref, _, _ = ref_segment_segment(p0, p1, q0, q1)
    d, on_p, on_q = dist.segment_segment(p0, p1, q0, q1)
    err = np.abs(d - ref)
    assert err.max() <= TOL, f"max error {err.max():.3g} m at pair {int(err.argmax())}"
    # The witnesses lie on their segments and are |d| apart.
    assert np.abs(norm(on_p - on_q) - d).max() <= 1e-12
    assert ref_point_segment(p0, p1, on_p)[0].max() <= 1e-12
    assert ref_point_segment(q0, q1, on_q)[0].max() <= 1e-12
    # One fixed segment against many, as the capsule obstacle calls it.
    d1 = dist.segment_segment(p0, p1, q0[0], q1[0])[0]
    assert np.abs(d1 - ref_segment_segment(p0, p1, q0[0], q1[0])[0]).max() <= TOL
    # The distance-only form of the hot paths agrees with the same reference.
    lean = dist.segment_segment_distance(p0, p1, q0, q1)
    assert np.abs(lean - ref).max() <= TOL, f"max error {np.abs(lean - ref).max():.3g} m"


def test_segment_segment_nearly_parallel_below_1e_7_rad():
    """Within 1e-7 rad of parallel the far ends are closest; a tolerance that treats such
    pairs as parallel (s = 0) would be off by angle × length (5e-8 m here)."""
    p0, p1 = np.array([[0.0, 0.0, 0.0]]), np.array([[1.0, 0.0, 0.0]])
    eps = np.array([1e-7, 5e-8, 1e-8])
    q0 = np.tile([0.0, 0.1, 0.0], (3, 1))
    q1 = np.column_stack([np.ones(3), 0.1 - eps, np.zeros(3)])
    P0, P1 = np.repeat(p0, 3, 0), np.repeat(p1, 3, 0)
    ref = ref_segment_segment(P0, P1, q0, q1)[0]
    assert np.abs(ref - (0.1 - eps)).max() <= 1e-15  # the far ends are closest
    for d in (
        dist.segment_segment(P0, P1, q0, q1)[0],
        dist.segment_segment_distance(P0, P1, q0, q1),
    ):
        assert np.abs(d - ref).max() <= TOL, f"got {d}, expected {ref}"


# ---------------------------------------------------------------- boxes


def _box_cases(rng, K):
    half = rng.uniform(0.02, 0.3, (K, 3))
    p0, p1 = _random_segments(rng, K, scale=0.35, length=0.4)
    # A third of them through a random interior point, so that many meet the box.
    m = K // 3
    inner = rng.uniform(-1.0, 1.0, (m, 3)) * half[:m]
    direction = random_unit(rng, m) * rng.uniform(0.01, 0.6, m)[:, None]
    u = rng.uniform(0.0, 1.0, m)[:, None]
    p0[:m], p1[:m] = inner - u * direction, inner + (1 - u) * direction
    return p0, p1, half


def test_segment_box_separated_matches_convex_line_search():
    rng = np.random.default_rng(13)
    p0, p1, half = _box_cases(rng, 6000)
    meets = segment_meets_box(p0, p1, half)
    p0, p1, half = p0[~meets], p1[~meets], half[~meets]
    assert len(p0) >= 2000
    ref, _ = line_minimum(lambda x: point_box(x, half[:, None, :] if x.ndim == 3 else half), p0, p1)
    d, on_seg, on_box = dist.segment_box(p0, p1, half)
    err = np.abs(d - ref)
    assert err.max() <= TOL, f"max error {err.max():.3g} m"
    lean = dist.segment_box_distance(p0, p1, half)
    assert np.abs(lean - ref).max() <= TOL, f"max error {np.abs(lean - ref).max():.3g} m (lean)"
    # Witnesses: on the segment, on the box, |d| apart, and on_box is on_seg's nearest box point.
    assert np.abs(norm(on_seg - on_box) - d).max() <= 1e-12
    assert ref_point_segment(p0, p1, on_seg)[0].max() <= 1e-12
    assert (np.abs(on_box) <= half + 1e-12).all()
    assert np.abs(point_box(on_seg, half) - d).max() <= 1e-12


def test_segment_box_slab_bound_is_a_lower_bound_and_tight_off_a_face():
    """The axis-gap bound never exceeds the line-search distance, is 0 for segments meeting
    the box, and equals the distance for segments whose nearest points face each other
    across one face (both ends beyond it, within the box's extent on the other axes)."""
    rng = np.random.default_rng(14)
    p0, p1, half = _box_cases(rng, 6000)
    ref, _ = line_minimum(lambda x: point_box(x, half[:, None, :] if x.ndim == 3 else half), p0, p1)
    meets = segment_meets_box(p0, p1, half)
    ref[meets] = 0.0
    bound = dist.segment_box_slab_bound(p0, p1, half)
    assert (bound <= ref + 1e-12).all()
    assert (bound[meets] == 0.0).all()
    # Segments hovering over the +z face, inside its x-y extent.
    K = 500
    half = rng.uniform(0.05, 0.5, (K, 3))
    xy = lambda: rng.uniform(-1.0, 1.0, (K, 2)) * half[:, :2]  # noqa: E731
    height = lambda: half[:, 2:] + rng.uniform(0.01, 0.3, (K, 1))  # noqa: E731
    p0, p1 = np.hstack([xy(), height()]), np.hstack([xy(), height()])
    exact = dist.segment_box_distance(p0, p1, half)
    np.testing.assert_allclose(dist.segment_box_slab_bound(p0, p1, half), exact, atol=1e-12)


def test_segments_facing_a_face_have_the_slab_bound_as_their_distance():
    """Where a segment lies within the box's extent on two axes, the axis-gap bound is the
    line-search distance (0 where the segment meets the box); and the stacked routes, which
    take that shortcut, agree with the kernels that do not."""
    rng = np.random.default_rng(15)
    p0, p1, half = _box_cases(rng, 6000)
    # Half of them squeezed into the extent on two random axes, so the shortcut is common.
    squeeze = np.flatnonzero(rng.uniform(size=len(p0)) < 0.5)
    for k in squeeze:
        for axis in rng.choice(3, 2, replace=False):
            p0[k, axis], p1[k, axis] = rng.uniform(-1.0, 1.0, 2) * half[k, axis]
    faces = dist.segment_box_faces(p0, p1, half)
    assert 2000 <= faces.sum() <= 5500
    ref, _ = line_minimum(lambda x: point_box(x, half[:, None, :] if x.ndim == 3 else half), p0, p1)
    ref[segment_meets_box(p0, p1, half)] = 0.0
    bound = dist.segment_box_slab_bound(p0, p1, half)
    assert np.abs(bound[faces] - ref[faces]).max() <= TOL
    # The stacked routes, in a box turned and moved off the origin.
    R = Rotation.from_euler("xyz", [0.3, -0.7, 1.1]).as_matrix()
    t = np.array([0.2, -0.1, 0.4])
    params = {"R": np.tile(R, (len(p0), 1, 1)), "t": np.tile(t, (len(p0), 1)), "h": half}
    rows = np.arange(len(p0))
    world0, world1 = p0 @ R.T + t, p1 @ R.T + t
    signed = stacked_distances("box", params, rows, world0, world1)
    np.testing.assert_allclose(signed, dist.segment_box(p0, p1, half)[0], atol=1e-12)
    lean = stacked_distances("box", params, rows, world0, world1, signed=False)
    np.testing.assert_allclose(lean, dist.segment_box_distance(p0, p1, half), atol=1e-12)


def _cylinder_cases(rng, K):
    """Segments around cylinders (radius, half-length) in the cylinder frame, a third of them
    through the solid."""
    radius = rng.uniform(0.02, 0.15, K)
    half = rng.uniform(0.05, 0.3, K)
    p0, p1 = _random_segments(rng, K, scale=0.3, length=0.3)
    m = K // 3
    inner = rng.uniform(-0.7, 0.7, (m, 3)) * np.stack([radius, radius, half], 1)[:m]
    direction = random_unit(rng, m) * rng.uniform(0.01, 0.5, m)[:, None]
    u = rng.uniform(0.0, 1.0, m)[:, None]
    p0[:m], p1[:m] = inner - u * direction, inner + (1 - u) * direction
    return p0, p1, radius, half


@pytest.mark.slow
def test_segment_cylinder_against_a_line_search_and_dense_sampling():
    """Separated: the distance equals the reference line search of the point-to-cylinder
    distance to 1e-9 m and is bracketed by dense sampling (the distance along the segment is
    |p1 − p0|-Lipschitz). Meeting the solid: minus the depth of the deepest point, again
    bracketed by sampling. Witnesses: on the segment, on the surface, d apart."""
    rng = np.random.default_rng(17)
    p0, p1, radius, half = _cylinder_cases(rng, 6000)
    d, on_seg, on_cyl = dist.segment_cylinder(p0, p1, radius, half)
    ts = np.linspace(0.0, 1.0, 2001)
    points = p0[:, None, :] + ts[None, :, None] * (p1 - p0)[:, None, :]
    rho = np.hypot(points[..., 0], points[..., 1])
    depth = np.minimum(radius[:, None] - rho, half[:, None] - np.abs(points[..., 2]))
    outside = point_cylinder(points, radius[:, None], half[:, None])
    sampled = np.where(depth >= 0.0, -depth, outside).min(axis=1)
    slack = 0.5 * norm(p1 - p0) / 2000 + 1e-12
    assert (d <= sampled + 1e-12).all() and (d >= sampled - slack).all()
    apart = d > 0.0
    meets = depth.max(axis=1) > 0.0
    assert apart.sum() >= 2000 and (~apart).sum() >= 1000
    assert not (apart & meets).any()
    r_apart, h_apart = radius[apart], half[apart]
    ref, _ = line_minimum(
        lambda x: point_cylinder(
            x, *((r_apart[:, None], h_apart[:, None]) if x.ndim == 3 else (r_apart, h_apart))
        ),
        p0[apart],
        p1[apart],
    )
    assert np.abs(d[apart] - ref).max() <= TOL
    assert np.abs(norm(on_seg - on_cyl)[apart] - d[apart]).max() <= 1e-12
    assert ref_point_segment(p0, p1, on_seg)[0].max() <= 1e-12
    surface = np.abs(np.hypot(on_cyl[:, 0], on_cyl[:, 1]) - radius) <= 1e-12
    surface |= np.abs(np.abs(on_cyl[:, 2]) - half) <= 1e-12
    assert surface.all()


def test_segment_cylinder_closed_form_placements():
    """Parallel to the axis beside the side (ρ − r), above the cap along a radius (z − h),
    and past the rim (the hypotenuse)."""
    r, h = 0.1, 0.2
    p0 = np.array([[0.3, 0.0, -0.1], [-0.05, 0.0, 0.5], [0.4, 0.0, 0.6]])
    p1 = np.array([[0.3, 0.0, 0.1], [0.05, 0.0, 0.5], [0.5, 0.0, 0.7]])
    d, _, _ = dist.segment_cylinder(p0, p1, r, h)
    np.testing.assert_allclose(d, [0.2, 0.3, np.hypot(0.3, 0.4)], atol=1e-14)


def test_segment_box_one_box_for_all_segments_and_axis_aligned_segments():
    rng = np.random.default_rng(14)
    half = np.array([0.1, 0.2, 0.3])
    K = 3000
    # Coordinates on a grid through the faces and the centre, so that many segments are parallel
    # to axes, lie in face planes or run along edges.
    grid = np.array([-0.5, -0.3, -0.2, -0.15, -0.1, 0.0, 0.05, 0.1, 0.2, 0.3, 0.5])
    p0 = rng.choice(grid, (K, 3))
    p1 = np.where(rng.random((K, 3)) < 0.4, p0, rng.choice(grid, (K, 3)))
    meets = segment_meets_box(p0, p1, half)
    sep = ~meets
    ref = line_minimum(lambda x: point_box(x, half), p0[sep], p1[sep])[0]
    d = dist.segment_box(p0[sep], p1[sep], half)[0]
    assert np.abs(d - ref).max() <= TOL
    assert sep.sum() > 500


def test_segment_box_penetration_matches_separating_axes():
    """Segments meeting the box (by slab clipping): segment_box reports minus the SAT depth,
    and the depth is the minimum translation (no direction of 2,000 random ones separates with
    less)."""
    rng = np.random.default_rng(15)
    p0, p1, half = _box_cases(rng, 6000)
    meets = segment_meets_box(p0, p1, half)
    # A segment that crosses a face where the rounded closest point lands just outside it.
    p0 = np.concatenate([[[0.3, -0.1, 0.05]], p0[meets]])
    p1 = np.concatenate([[[-0.5, 0.2, 0.05]], p1[meets]])
    half = np.concatenate([[[0.1, 0.2, 0.3]], half[meets]])
    assert len(p0) >= 1500
    depth = sat_depth(p0, p1, half)
    assert abs(depth[0] - 0.2106740649530350) < 1e-12
    assert (depth >= 0.0).all()
    # Independent check of the reference depth: random directions never do better.
    dirs = random_unit(rng, 2000)
    sub = slice(0, 300)
    over = box_overlap(
        p0[sub, None, :], p1[sub, None, :], half[sub, None, :], dirs[None, :, :]
    ).min(axis=1)
    assert (over >= depth[sub] - 1e-12).all()

    d, on_seg, on_box = dist.segment_box(p0, p1, half)
    err = np.abs(d + depth)
    assert err.max() <= TOL, f"{int((err > TOL).sum())} of {len(d)} wrong, max {err.max():.3g} m"
    assert np.abs(norm(on_seg - on_box) - depth).max() <= 1e-12
    # The segment-side witness is a point of the segment.
    assert ref_point_segment(p0, p1, on_seg)[0].max() <= 1e-12
    # The distance-only form: 0 for every segment meeting the box.
    assert np.abs(dist.segment_box_distance(p0, p1, half)).max() <= 1e-15


def test_segment_box_signed_over_many_placements_in_the_box_frame():
    """Both sides at once against the signed reference (line search outside, −SAT depth
    inside)."""
    rng = np.random.default_rng(17)
    p0, p1, half = _box_cases(rng, 1500)
    ref, meets = ref_segment_box(p0, p1, half)
    d = dist.segment_box(p0, p1, half)[0]
    assert 0.2 < meets.mean() < 0.8
    assert np.abs(d - ref).max() <= TOL
    assert ((d < 0.0) == meets).all()


# ---------------------------------------------------------------- half-space


def test_segment_halfspace_matches_end_heights():
    rng = np.random.default_rng(18)
    K = 1000
    p0, p1 = _random_segments(rng, K)
    n = random_unit(rng, 1)[0]
    offset = 0.1
    h0, h1 = p0 @ n - offset, p1 @ n - offset
    d, on_seg, on_solid = dist.segment_halfspace(p0, p1, n, offset)
    assert np.abs(d - np.minimum(h0, h1)).max() <= 1e-12
    assert np.abs(on_solid @ n - offset).max() <= 1e-12  # on the boundary plane
    assert np.abs(norm(on_seg - on_solid) - np.abs(d)).max() <= 1e-12
    assert ref_point_segment(p0, p1, on_seg)[0].max() <= 1e-12


# ---------------------------------------------------------------- python-fcl cross-check


def _fcl_capsule(p0, p1, radius):
    z = (p1 - p0) / np.linalg.norm(p1 - p0)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    R = np.column_stack([x, np.cross(z, x), z])
    geometry = fcl.Capsule(radius, float(np.linalg.norm(p1 - p0)))
    return fcl.CollisionObject(geometry, fcl.Transform(R, 0.5 * (p0 + p1)))


def _fcl_distance(a, b, signed=True):
    """python-fcl's distance with the settings resolver uses (GST_INDEP, signed distance), or
    with a plain request (analytic sphere and capsule routines)."""
    if not signed:
        return fcl.distance(a, b, fcl.DistanceRequest(), fcl.DistanceResult())
    request = fcl.DistanceRequest(
        enable_nearest_points=True,
        enable_signed_distance=True,
        gjk_solver_type=fcl.GJKSolverType.GST_INDEP,
    )
    return fcl.distance(a, b, request, fcl.DistanceResult())


def _placement_batch(rng, kind, count, max_radius=0.1):
    """Random link capsules and obstacles 5 mm .. 0.3 m apart, with their reference distances
    (line searches of the closed-form point distances): a dict of the kept rows."""
    N = 4 * count
    c = rng.normal(size=(N, 3)) * 0.1
    R = np.array([random_rotation(rng) for _ in range(N)])
    p0 = c + rng.normal(size=(N, 3)) * 0.3
    p1 = p0 + random_unit(rng, N) * rng.uniform(0.1, 0.45, N)[:, None]
    r_link = rng.uniform(0.04, 0.1, N)
    r = rng.uniform(0.02, max_radius, N)
    length = rng.uniform(0.05, 0.4, N)
    size = rng.uniform(0.03, 0.3, (N, 3))
    l0 = np.einsum("kji,kj->ki", R, p0 - c)  # the link in the obstacle's frame
    l1 = np.einsum("kji,kj->ki", R, p1 - c)
    if kind == "sphere":
        ref = ref_point_segment(p0, p1, c)[0] - r
    elif kind == "capsule":
        half = 0.5 * length[:, None] * R[:, :, 2]
        ref = ref_segment_segment(p0, p1, c - half, c + half)[0] - r
    elif kind == "cylinder":
        ref = line_minimum(
            lambda x: point_cylinder(
                x,
                r[:, None] if x.ndim == 3 else r,
                0.5 * (length[:, None] if x.ndim == 3 else length),
            ),
            l0,
            l1,
        )[0]
    else:  # box, or a convex mesh of a box
        ref = line_minimum(
            lambda x: point_box(x, 0.5 * (size[:, None, :] if x.ndim == 3 else size)), l0, l1
        )[0]
    ref = ref - r_link
    keep = np.flatnonzero((ref >= 0.005) & (ref <= 0.3))[:count]
    assert len(keep) == count
    rows = dict(c=c, R=R, p0=p0, p1=p1, r_link=r_link, r=r, length=length, size=size, l0=l0, l1=l1)
    out = {key: value[keep] for key, value in rows.items()}
    out["ref"] = ref[keep]
    return out


def _separated_placements(rng, kind, count, max_radius=0.1):
    """Random link capsules and obstacles 5 mm .. 0.3 m apart: (fcl distance, reference) rows,
    queried through python-fcl one by one."""
    b = _placement_batch(rng, kind, count, max_radius)
    c, R, p0, p1, r_link, r = b["c"], b["R"], b["p0"], b["p1"], b["r_link"], b["r"]
    length, size, ref = b["length"], b["size"], b["ref"]
    out = []
    for k in range(count):
        if kind == "sphere":
            geometry = fcl.Sphere(r[k])
        elif kind == "capsule":
            geometry = fcl.Capsule(r[k], length[k])
        elif kind == "cylinder":
            geometry = fcl.Cylinder(r[k], length[k])
        elif kind == "box":
            geometry = fcl.Box(*size[k])
        else:
            vertices, faces = box_mesh(size[k])
            flat = np.column_stack([np.full(len(faces), 3), faces]).ravel()
            geometry = fcl.Convex(vertices, len(faces), flat)
        obstacle = fcl.CollisionObject(geometry, fcl.Transform(R[k], c[k]))
        link = _fcl_capsule(p0[k], p1[k], r_link[k])
        out.append((_fcl_distance(link, obstacle, kind not in ("sphere", "capsule")), ref[k]))
    return np.array(out)


KINDS = ("sphere", "capsule", "box", "cylinder", "mesh")


@pytest.mark.parametrize("kind", KINDS)
def test_fcl_agrees_with_closed_forms_on_separated_pairs(kind):
    """Sphere and capsule pairs through python-fcl's analytic routines; boxes, cylinders and
    convex meshes through GJK with resolver's settings."""
    rng = np.random.default_rng(19 + KINDS.index(kind))
    pairs = _separated_placements(rng, kind, 150)
    err = np.abs(pairs[:, 0] - pairs[:, 1])
    assert err.max() <= 1e-3, f"{kind}: max |fcl − closed form| = {err.max():.3g} m"
    if kind in ("sphere", "capsule"):
        assert err.max() <= TOL


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["cylinder", "mesh"])
def test_exact_backends_where_python_fcl_erred_by_centimetres(kind):
    """Formerly a strict xfail of python-fcl (capsule–cylinder and capsule–convex-mesh errors of
    centimetres, beyond the old 2e-3 m allowance). The same placements now go through what the
    scene uses: the closed-form cylinder distance, and coal for the box-shaped convex mesh,
    checked against the closed-form segment–box distance (exact) and the line search."""
    rng = np.random.default_rng(51)
    b = _placement_batch(rng, kind, 2000, max_radius=0.3)
    if kind == "cylinder":
        got = dist.segment_cylinder(b["l0"], b["l1"], b["r"], 0.5 * b["length"])[0] - b["r_link"]
        exact = None
    else:
        got = np.empty(len(b["ref"]))
        for k in range(len(got)):
            vertices, faces = box_mesh(b["size"][k])
            mesh = rs.Mesh(vertices, faces, rigid(b["R"][k], b["c"][k]), convex=True)
            got[k] = mesh.capsule_distances(
                b["p0"][k : k + 1], b["p1"][k : k + 1], b["r_link"][k], None
            )[0]
        exact = dist.segment_box_distance(b["l0"], b["l1"], 0.5 * b["size"]) - b["r_link"]
        assert np.abs(got - exact).max() <= TOL
    # The line search is a reference to about 1e-9 m; python-fcl was off by centimetres.
    assert np.abs(got - b["ref"]).max() <= 1e-8, np.abs(got - b["ref"]).max()


def test_segment_box_thin_plates_at_grazing_angles():
    """Closed forms stay exact for thin plates passed at grazing angles, where line searches
    and GJK are least robust."""
    rng = np.random.default_rng(26)
    K = 1000
    half = np.column_stack(
        [rng.uniform(0.001, 0.01, K), rng.uniform(0.1, 0.5, K), rng.uniform(0.1, 0.5, K)]
    )
    p0 = np.column_stack([rng.uniform(0.012, 0.05, K), rng.uniform(-1, 1, (K, 2))])
    p1 = p0 + np.column_stack([rng.uniform(-0.001, 0.001, K), rng.uniform(-0.5, 0.5, (K, 2))])
    meets = segment_meets_box(p0, p1, half)
    p0, p1, half = p0[~meets], p1[~meets], half[~meets]
    ref = line_minimum(lambda x: point_box(x, half[:, None, :] if x.ndim == 3 else half), p0, p1)
    assert len(p0) > 500
    assert np.abs(dist.segment_box(p0, p1, half)[0] - ref[0]).max() <= TOL


def test_errors_are_resolver_errors():
    assert issubclass(rs.CollisionQueryError, rs.ResolverError)
    assert issubclass(rs.ResolverError, ValueError)
