"""ik_sample: exact, valid, and uniform over the valid arcs by α measure (KS and χ² tests with
fixed seeds)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

import resolver as rs


@pytest.fixture(scope="module")
def arm() -> rs.Arm:
    return rs.Arm.iiwa14()


@pytest.fixture(scope="module")
def pose(arm) -> np.ndarray:
    return arm.fk(np.radians([10, 40, -20, -70, 30, 60, 0]))


def _positions(arm, T, Q, arcs_per_config):
    """Each sample's position in the concatenated valid arcs, as a fraction of their measure:
    uniform on [0, 1] exactly when the samples are uniform by α measure."""
    pieces = [(c, lo, hi) for c, a in enumerate(arcs_per_config) for lo, hi in a.intervals]
    lengths = np.array([hi - lo for _, lo, hi in pieces])
    starts = np.concatenate([[0.0], np.cumsum(lengths)])
    alphas = arm.arm_angle(Q)
    out = np.empty(len(Q))
    for k, q in enumerate(Q):
        c = arm.config_of(q).index
        hits = [i for i, (ci, lo, hi) in enumerate(pieces)
                if ci == c and lo - 1e-9 <= alphas[k] <= hi + 1e-9]  # fmt: skip
        assert hits, "sample outside every valid arc of its configuration"
        i = hits[0]
        out[k] = (starts[i] + alphas[k] - pieces[i][1]) / starts[-1]
    return out, pieces, lengths


def test_samples_are_exact_valid_and_uniform_by_alpha_measure(arm, pose):
    margin = 0.05
    Q = arm.ik_sample(pose, 4000, margin=margin, rng=np.random.default_rng(11))
    assert Q.shape == (4000, 7)
    assert np.abs(arm.fk(Q) - pose).max() <= 1e-10
    assert arm.within_limits(Q, margin - 1e-9).all()
    arcs = arm.feasible_arcs_all(pose, margin)
    u, _, _ = _positions(arm, pose, Q, arcs)
    assert stats.kstest(u, "uniform").pvalue > 0.01
    # χ² over configurations: counts against each configuration's share of the measure.
    measure = np.array([a.measure for a in arcs])
    used = measure > 0
    counts = np.bincount([arm.config_of(q).index for q in Q], minlength=8)
    assert counts[~used].sum() == 0
    expected = measure[used] / measure.sum() * len(Q)
    assert stats.chisquare(counts[used], expected).pvalue > 0.01


def test_a_skewed_sampler_would_fail_the_test(arm, pose):
    """The KS check can fail: samples bunched towards each arc's start are rejected."""
    arcs = arm.feasible_arcs_all(pose, 0.0)
    rng = np.random.default_rng(12)
    rows = []
    for c, a in enumerate(arcs):
        for lo, hi in a.intervals:
            alphas = lo + (hi - lo) * rng.random(300) ** 2
            rows.append(arm.joint_functions(pose, c).q(alphas))
    u, _, _ = _positions(arm, pose, np.vstack(rows), arcs)
    assert stats.kstest(u, "uniform").pvalue < 1e-3


def test_samples_clear_the_scene(arm, pose):
    scene = rs.Scene([rs.Sphere(0.1, [0.3, 0.3, 0.8], name="lamp")])
    Q = arm.ik_sample(pose, 200, scene=scene, obstacle_margin=0.03, rng=3)
    free = scene.free_arcs(arm, pose, margin=0.03)
    for q in Q[:50]:
        alpha = float(arm.arm_angle(q))
        assert alpha in free
        assert float(scene.clearance(arm, pose, alpha)) >= 0.03 - 1e-9
    assert np.abs(arm.fk(Q) - pose).max() <= 1e-10


def test_fixed_seed_repeats_and_zero_samples(arm, pose):
    a = arm.ik_sample(pose, 5, rng=7)
    b = arm.ik_sample(pose, 5, rng=7)
    assert np.array_equal(a, b)
    assert arm.ik_sample(pose, 0, rng=1).shape == (0, 7)


def test_empty_valid_set_and_bad_input(arm, pose):
    q = np.radians([10, 40, -20, -100, 30, 60, 0])
    with pytest.raises(rs.Infeasible, match="joint 4"):
        arm.ik_sample(arm.fk(q), 3, margin=0.5)
    _, _, wrist = arm.joint_points(q)
    with pytest.raises(rs.Infeasible, match="lamp"):
        arm.ik_sample(arm.fk(q), 3, scene=rs.Scene([rs.Sphere(0.05, wrist, name="lamp")]))
    with pytest.raises(rs.InvalidInput, match="n:"):
        arm.ik_sample(pose, -1)
    with pytest.raises(rs.InvalidInput, match="rng"):
        arm.ik_sample(pose, 2, rng="seed")
    far = np.eye(4)
    far[:3, 3] = [2.0, 0.0, 0.5]
    with pytest.raises(rs.Unreachable):
        arm.ik_sample(far, 2)
    assert math.isfinite(arm.ik_sample(pose, 1, rng=0)[0, 0])
