"""The certifier's evaluator on boxes: exact clearances at or below the cutoff, and above it
values that lie between the cutoff and the exact clearance (the axis-gap bound)."""

from __future__ import annotations

import functools

import numpy as np
from scipy.spatial.transform import Rotation

import resolver as rs
from resolver.model.arcs import ArcSet
from resolver.scene.certify import ARC_TOL, certify
from resolver.scene.evaluator import BatchEvaluator, CircleBatch
from resolver.scene.pose_context import PoseContext

MARGIN = 0.02


def _box_scenes(count: int, seed: int):
    """Poses with 1-3 boxes (thin walls and blocks) placed near the elbow's circle."""
    rng = np.random.default_rng(seed)
    arm = rs.Arm.iiwa14()
    out = []
    while len(out) < count:
        T = arm.fk(rng.uniform(arm.lower, arm.upper) * 0.8)
        circle = arm.circle(T)
        if circle.radius < 0.15:
            continue
        boxes = []
        for j in range(int(rng.integers(1, 4))):
            pose = np.eye(4)
            pose[:3, :3] = Rotation.random(random_state=rng).as_matrix()
            near = circle.elbow(rng.uniform(-np.pi, np.pi))
            pose[:3, 3] = near + rng.normal(0.0, 0.08, 3)
            size = rng.uniform(0.02, 0.6, 3)
            boxes.append(rs.Box(size, pose, name=f"box{j}"))
        out.append((rng, arm, T, rs.Scene(boxes)))
    return out


def _evaluators(count: int, seed: int):
    """Per scene of :func:`_box_scenes` with a box near the circle: its generator and a
    factory of fresh evaluators of its near boxes."""
    for rng, arm, T, scene in _box_scenes(count, seed):
        near = PoseContext(scene, arm, T).near(MARGIN)
        if near:
            circles = CircleBatch.of(arm.circle(T))
            at = np.zeros(len(near), int)
            yield rng, functools.partial(BatchEvaluator, scene, arm.collision, circles, at, near)


def test_box_bounds_are_exact_below_the_cutoff_and_between_it_and_exact_above():
    checked_exact = checked_bound = 0
    for rng, make in _evaluators(12, 3):
        evaluator = make()
        count = len(evaluator.names)
        fid = np.repeat(np.arange(count), 200)
        alphas = rng.uniform(-np.pi, np.pi, fid.size)
        exact = evaluator.lower_bounds(fid, alphas, None)
        for cutoff in (0.03, 0.08, 0.2):
            got = evaluator.lower_bounds(fid, alphas, cutoff)
            below = exact <= cutoff
            np.testing.assert_allclose(got[below], exact[below], atol=1e-12, rtol=0)
            assert (got[~below] > cutoff).all() and (got[~below] <= exact[~below] + 1e-12).all()
            checked_exact += int(below.sum())
            checked_bound += int((got[~below] < exact[~below] - 1e-9).sum())
    assert checked_exact > 500
    assert checked_bound > 100  # the bound was taken, not the exact value everywhere


def test_per_row_cutoffs_hold_row_by_row():
    checked = 0
    for rng, make in _evaluators(8, 5):
        evaluator = make()
        fid = np.repeat(np.arange(len(evaluator.names)), 300)
        alphas = rng.uniform(-np.pi, np.pi, fid.size)
        cutoff = rng.uniform(MARGIN, 0.2, fid.size)
        exact = evaluator.lower_bounds(fid, alphas, None)
        got = evaluator.lower_bounds(fid, alphas, cutoff)
        below = exact <= cutoff
        np.testing.assert_allclose(got[below], exact[below], atol=1e-12, rtol=0)
        assert (got[~below] > cutoff[~below]).all()
        assert (got[~below] <= exact[~below] + 1e-12).all()
        checked += int((got[~below] < exact[~below] - 1e-9).sum())
    assert checked > 100


class _ExactEverywhere:
    """An evaluator that ignores the cutoff: every sample gets its exact clearance."""

    def __init__(self, inner: BatchEvaluator) -> None:
        self.inner = inner
        self.names, self.lipschitz, self.poses = inner.names, inner.lipschitz, inner.poses
        self.radii = inner.radii

    def closed_arcs(self, margin):
        return self.inner.closed_arcs(margin)

    def lower_bounds(self, fid, alphas, cutoff=None):
        return self.inner.lower_bounds(fid, alphas, None)


def test_certificates_with_per_sample_cutoffs_match_exact_samples_and_dense_sampling():
    transitions = 0
    for _rng, evaluator in _evaluators(12, 9):
        fast = certify(evaluator(), MARGIN)
        exact = certify(_ExactEverywhere(evaluator()), MARGIN)
        dense = np.linspace(-np.pi, np.pi, 20_001)
        check = evaluator()
        for f, (got, ref) in enumerate(zip(fast, exact, strict=True)):
            got_set, ref_set = ArcSet(got), ArcSet(ref)
            count = len(ref_set.intervals)
            transitions += count
            assert (
                (got_set - ref_set) | (ref_set - got_set)
            ).measure <= 4 * count * ARC_TOL + 1e-12
            values = check.lower_bounds(np.full(dense.size, f), dense, None)
            # Every α left free is clear: no dense sample below the margin outside the arcs.
            assert not ((values < MARGIN) & ~got_set.contains(dense)).any(), f
    assert transitions > 10


def test_clearance_never_dips_below_the_semiconcave_bound():
    """On [a, b], the clearance stays above min(d_a, d_b) − K·w²/8, K = R²/δ + R (the bound
    certify uses on the clear side), checked densely; and it is worth having: on some
    intervals it is above the Lipschitz bound (d_a + d_b − R·w)/2."""
    checked = better = 0
    for rng, make in _evaluators(10, 11):
        evaluator = make()
        R, r = float(evaluator.lipschitz[0]), float(evaluator.radii.min())
        for f in range(len(evaluator.names)):
            a = rng.uniform(-np.pi, np.pi, 40)
            w = rng.uniform(1e-3, 0.8, 40)
            for lo, width in zip(a, w, strict=True):
                alphas = np.linspace(lo, lo + width, 401)
                d = evaluator.lower_bounds(np.full(alphas.size, f), alphas, None)
                delta = d.min() + r
                if delta <= 0.0:
                    continue
                bound = min(d[0], d[-1]) - (R * R / delta + R) * width * width / 8.0
                assert d.min() >= bound - 1e-12, (f, lo, width)
                checked += 1
                better += int(bound > 0.5 * (d[0] + d[-1] - R * width))
    assert checked > 300
    assert better > 100


def test_a_grazing_corner_is_not_cleared_between_samples():
    """A small cube just within the margin of the elbow at one α: its clearance dips below
    the margin over a narrow arc between the first samples, whose chord lies above it."""
    arm = rs.Arm.iiwa14()
    T = arm.fk(np.radians([10.0, 50.0, 0.0, -70.0, 0.0, 40.0, 0.0]))
    circle = arm.circle(T)
    alpha0 = 0.1  # between the first round's samples (every 15°)
    out = circle.elbow(alpha0) - circle.center
    out /= np.linalg.norm(out)
    reach = max(arm.collision.radius(link) for link in ("upper_arm", "forearm"))
    side = 0.002
    pose = np.eye(4)
    pose[:3, 3] = circle.elbow(alpha0) + out * (reach + MARGIN - 0.0005 + side / 2)
    scene = rs.Scene([rs.Box([side, side, side], pose, name="corner")])
    near = PoseContext(scene, arm, T).near(MARGIN)
    evaluator = BatchEvaluator(
        scene, arm.collision, CircleBatch.of(circle), np.zeros(len(near), int), near
    )
    forbidden = ArcSet(certify(evaluator, MARGIN)[0])
    dense = alpha0 + np.linspace(-0.3, 0.3, 60_001)
    values = evaluator.lower_bounds(np.zeros(dense.size, int), dense, None)
    assert (values < MARGIN).any()  # the cube does come too close
    assert forbidden.contains(dense[values < MARGIN]).all()
