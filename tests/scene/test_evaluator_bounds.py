"""The certifier's evaluator on boxes: exact clearances at or below the cutoff, and above it
values that lie between the cutoff and the exact clearance (the axis-gap bound)."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

import resolver as rs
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


def test_box_bounds_are_exact_below_the_cutoff_and_between_it_and_exact_above():
    checked_exact = checked_bound = 0
    for rng, arm, T, scene in _box_scenes(12, 3):
        near = PoseContext(scene, arm, T).near(MARGIN)
        if not near:
            continue
        evaluator = BatchEvaluator(
            scene, arm.collision, CircleBatch.of(arm.circle(T)), np.zeros(len(near), int), near
        )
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
