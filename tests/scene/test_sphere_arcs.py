"""Closed-form forbidden arcs of α for spheres and point clouds, against dense α sampling of the
exact distances, and the tree-culled cloud arcs against every point's arc without culling."""

from __future__ import annotations

import numpy as np
import pytest
from marks import quick_first

import resolver as rs
from resolver.scene.certify import ARC_TOL, certify
from resolver.scene.distance import segment_point_distance
from resolver.scene.evaluator import BatchEvaluator, CircleBatch
from resolver.scene.pose_context import PoseContext
from resolver.scene.sphere_arcs import PAD, covered, sphere_arcs, union, union_per_owner

ALPHAS = np.linspace(-np.pi, np.pi, 8192, endpoint=False)


def _circle(rng):
    """A random pose whose elbow circle is wide enough (R > 0.15 m) to sweep past things."""
    arm = rs.Arm.iiwa14()
    while True:
        T = arm.fk(rng.uniform(arm.lower, arm.upper) * 0.8)
        if arm.circle(T).radius > 0.15:
            return arm, T, arm.circle(T)


def _links(arm, c):
    return ((c.shoulder, arm.collision.upper_arm), (c.wrist, arm.collision.forearm))


def _inside(intervals, alphas):
    """Membership of alphas in open arcs (lo, hi) (lo ≤ hi, any lo), as sphere_arcs returns."""
    out = np.zeros(alphas.size, dtype=bool)
    for lo, hi in intervals:
        out |= (alphas - lo) % (2 * np.pi) < hi - lo
    return out


def _per_point_distances(points, fixed_end, c):
    """(points, α) distances from each point to the segment fixed_end–E(α), directly."""
    E = c.elbow(ALPHAS).reshape(-1, 3)
    P = np.repeat(points, ALPHAS.size, axis=0)
    a = np.broadcast_to(fixed_end, P.shape)
    b = np.tile(E, (len(points), 1))
    return segment_point_distance(a, b, P).reshape(len(points), ALPHAS.size)


@pytest.mark.parametrize("seed", quick_first(range(6), keep=2))
def test_each_sphere_arc_is_where_the_link_comes_within_reach(seed):
    rng = np.random.default_rng(seed)
    arm, _, c = _circle(rng)
    # Points near both cones the links sweep, on the axis, at the shoulder and far away.
    alpha = rng.uniform(-np.pi, np.pi, 200)
    t = rng.uniform(-0.2, 1.2, 200)[:, None]
    near = c.shoulder + t * (c.elbow(alpha).reshape(-1, 3) - c.shoulder)
    points = np.vstack(
        [
            near + rng.normal(0.0, 0.08, near.shape),
            c.shoulder + rng.uniform(-0.1, 1.1, (20, 1)) * (c.wrist - c.shoulder),
            c.shoulder + rng.normal(0.0, 0.02, (5, 3)),
            rng.uniform(-2.0, 2.0, (20, 3)),
        ]
    )
    reach = rng.uniform(0.0, 0.15, len(points))
    for fixed_end, _ in _links(arm, c):
        index, lo, hi = sphere_arcs(points, reach, fixed_end, c.center, *_re(c))
        d = _per_point_distances(points, fixed_end, c)
        forbidden = np.zeros_like(d, dtype=bool)
        for i, a, b in zip(index, lo, hi, strict=True):
            forbidden[i] = _inside([(a, b)], ALPHAS)
        clear = np.abs(d - reach[:, None]) > 1e-9  # away from the arc ends
        assert np.array_equal(forbidden[clear], (d < reach[:, None])[clear])
        assert forbidden.any() and (~forbidden).any() and forbidden.all(axis=1).any()


def _re(c):
    return c.radius * c.e1, c.radius * c.e2


def _cloud(rng, c, n):
    """A wavy patch of n points and a blob, both beside the elbow circle."""
    alpha = rng.uniform(-np.pi, np.pi)
    out = (c.elbow(alpha) - c.center) / c.radius  # away from the axis, at α
    u = np.cross(out, c.axis)
    uv = rng.uniform(-0.15, 0.15, (n, 2))
    base = c.elbow(alpha) + rng.uniform(0.12, 0.22) * out
    patch = base + uv[:, :1] * u + uv[:, 1:] * c.axis + 0.02 * np.sin(20 * uv[:, :1]) * out
    blob = rng.normal(c.elbow(alpha + 2.0) + 0.15 * out, 0.03, (n // 10, 3))
    return np.vstack([patch, blob])


@pytest.mark.parametrize("seed", range(8))
def test_tree_culling_gives_the_union_of_every_points_arc(seed):
    rng = np.random.default_rng(100 + seed)
    arm, _, c = _circle(rng)
    points = _cloud(rng, c, 20_000)
    cloud = rs.PointCloud(points, 0.004).geometry
    links = _links(arm, c)
    got, tests = cloud.forbidden_arcs(links, c.center, *_re(c), 0.02)
    los, his = [], []
    for fixed_end, r in links:
        reach = np.full(len(points), 0.02 + r + 0.004 + PAD)
        _, lo, hi = sphere_arcs(points, reach, fixed_end, c.center, *_re(c))
        los.append(lo)
        his.append(hi)
    every = union(np.concatenate(los), np.concatenate(his))
    np.testing.assert_allclose(np.array(got).reshape(-1, 2), np.column_stack(every), atol=1e-12)
    assert tests < 2 * len(points)  # the tree did skip points


def test_union_and_cover_of_arcs_through_pi():
    lo = np.array([3.0, -1.0, -0.5, -4.0, -7.0])
    hi = np.array([3.5, 0.0, 0.2, -2.5, -6.5])  # the first and the fourth cross ±π
    starts, ends = union(lo, hi)
    expected = [(-np.pi, -2.5), (-1.0, 0.2), (-4.0 + 2 * np.pi, np.pi)]
    np.testing.assert_allclose(np.column_stack([starts, ends]), expected)
    lo = np.array([-0.9, 3.1, 3.1, -1.5])
    hi = np.array([0.1, 3.3, 4.0, -0.8])
    assert covered(lo, hi, (starts, ends)).tolist() == [True, True, False, False]


class _Sampled(BatchEvaluator):
    """The evaluator with the closed form switched off: clouds certified by Lipschitz sampling
    of their exact distances, the route the closed form replaced."""

    def closed_arcs(self, margin):
        return {}


@pytest.mark.parametrize("seed", quick_first(range(5)))
@pytest.mark.slow
def test_cloud_arcs_match_lipschitz_certificates_and_dense_sampling(seed):
    rng = np.random.default_rng(200 + seed)
    arm, T, c = _circle(rng)
    cloud = rs.PointCloud(_cloud(rng, c, 3000), 0.003, name="scan")
    scene = rs.Scene([cloud])
    margin = 0.02
    near = PoseContext(scene, arm, T).near(margin)
    args = (scene, arm.collision, CircleBatch.of(c), np.zeros(len(near), int), near)
    free = ~rs.ArcSet([iv for f in certify(BatchEvaluator(*args), margin) for iv in f])
    assert not free.is_empty and not free.is_full  # a real partition to check
    result = scene.obstacle_arcs(arm, T, margin)
    if not result.fixed_collision:  # unless a link that does not move with α collides already
        assert result.free == free
    # Against the sampled certificate: its forbidden arcs may overshoot each transition by at
    # most ARC_TOL, never undershoot.
    sampled = ~rs.ArcSet([iv for f in certify(_Sampled(*args), margin) for iv in f])
    assert (sampled - free).is_empty
    assert (free - sampled).measure <= 2 * len(free.intervals) * ARC_TOL + 1e-12
    # Against dense sampling of the exact clearance of both moving links.
    E = c.elbow(ALPHAS).reshape(-1, 3)
    S, W = np.broadcast_to(c.shoulder, E.shape), np.broadcast_to(c.wrist, E.shape)
    d = np.minimum(
        cloud.geometry.capsule_distances(S, E, arm.collision.upper_arm),
        cloud.geometry.capsule_distances(E, W, arm.collision.forearm),
    )
    inside = free.contains(ALPHAS)
    assert not (inside & (d < margin - 1e-9)).any()
    assert not (~inside & (d > margin + 1e-9)).any()


@pytest.mark.parametrize("seed", range(4))
def test_sphere_obstacle_arcs_match_lipschitz_certificates_and_dense_sampling(seed):
    """Sphere obstacles take the closed form too (one arc per moving link): against the
    Lipschitz certificate of their exact distances and dense sampling of the clearance."""
    rng = np.random.default_rng(300 + seed)
    arm, T, c = _circle(rng)
    balls = []
    for i in range(6):  # beside the circle, on it, inside it, across the links' reach
        alpha = rng.uniform(-np.pi, np.pi)
        out = (c.elbow(alpha) - c.center) / c.radius
        spot = c.elbow(alpha) + rng.uniform(-0.1, 0.25) * out + rng.uniform(-0.2, 0.2) * c.axis
        balls.append(
            rs.Sphere(name=f"ball {i}", radius=float(rng.uniform(0.01, 0.08)), center=spot)
        )
    scene = rs.Scene(balls)
    margin = 0.02
    near = PoseContext(scene, arm, T).near(margin)
    args = (scene, arm.collision, CircleBatch.of(c), np.zeros(len(near), int), near)
    closed = certify(BatchEvaluator(*args), margin)
    sampled = certify(_Sampled(*args), margin)
    for f in range(len(near)):
        exact, bound = rs.ArcSet(closed[f]), rs.ArcSet(sampled[f])
        # The sampled certificate's forbidden arcs overshoot each transition by ≤ ARC_TOL.
        assert (exact - bound).measure <= 1e-10  # PAD (1e-12 m) widens the closed form
        assert (bound - exact).measure <= 2 * (len(exact.intervals) + 1) * ARC_TOL
    free = ~rs.ArcSet([iv for f in closed for iv in f])
    assert not free.is_full
    E = c.elbow(ALPHAS).reshape(-1, 3)
    S, W = np.broadcast_to(c.shoulder, E.shape), np.broadcast_to(c.wrist, E.shape)
    d = np.full(ALPHAS.size, np.inf)
    for ball in balls:
        for a, b, r in ((S, E, arm.collision.upper_arm), (E, W, arm.collision.forearm)):
            far = segment_point_distance(a, b, np.broadcast_to(ball.center, a.shape))
            d = np.minimum(d, far - ball.radius - r)
    inside = free.contains(ALPHAS)
    assert not (inside & (d < margin - 1e-9)).any()
    assert not (~inside & (d > margin + 1e-9)).any()


def test_union_per_owner_is_the_union_of_each_owners_arcs():
    rng = np.random.default_rng(9)
    owner = rng.integers(0, 7, 60)
    lo = rng.uniform(-2 * np.pi, np.pi, 60)
    hi = lo + rng.uniform(0.0, 2.5, 60)
    owners, starts, ends = union_per_owner(owner, lo, hi)
    for j in range(7):
        mine = owner == j
        expected = np.column_stack(union(lo[mine], hi[mine])) if mine.any() else np.empty((0, 2))
        got = np.column_stack([starts[owners == j], ends[owners == j]])
        np.testing.assert_array_equal(got, expected.reshape(-1, 2))
