"""Per-link Lipschitz bounds from earlier samples, and the mesh evaluation that skips a link's
coal query where they settle the minimum: against evaluating both links exactly everywhere."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

import resolver as rs
from resolver.scene.certify import ARC_TOL, certify
from resolver.scene.evaluator import BatchEvaluator, CircleBatch
from resolver.scene.link_history import LinkHistory
from resolver.scene.pose_context import PoseContext

MARGIN = 0.02


def test_bounds_are_below_every_lipschitz_function_through_the_samples():
    rng = np.random.default_rng(0)
    rate = np.array([0.3, 0.1, 0.5])
    phase = rng.uniform(-np.pi, np.pi, (3, 2))

    def f(fid, alpha):  # rate-Lipschitz in α per function, one column per link
        return 0.05 + rate[fid][:, None] * np.sin(alpha[:, None] + phase[fid])

    history = LinkHistory(rate)
    assert np.isneginf(history.bounds(np.array([0, 1]), np.array([0.0, 1.0]))).all()
    for _ in range(4):
        fid = rng.integers(0, 3, 50)
        alpha = rng.uniform(-np.pi, np.pi, 50)
        history.add(fid, alpha, f(fid, alpha))
    fid = rng.integers(0, 3, 2000)
    alpha = rng.uniform(-np.pi, np.pi, 2000)
    bound = history.bounds(fid, alpha)
    assert (bound <= f(fid, alpha) + 1e-15).all()
    # At a sampled angle the bound is the sample itself.
    seen = np.flatnonzero(history.fid == 2)[0]
    at = history.bounds(np.array([2]), history.alpha[seen : seen + 1])
    np.testing.assert_allclose(at[0], history.value[seen])


class _Both(BatchEvaluator):
    """Both moving links queried exactly at every row: the evaluation before the skipping."""

    def _backend_links(self, fid, alphas, upper, fore, cutoff):
        value = np.empty((fid.size, 2))
        rows = np.arange(fid.size)
        for li in range(2):
            self._query_links(fid, (upper, fore), value, rows, np.full(fid.size, li), cutoff)
        return value


def _ring_scene(rng, arm, T):
    ring = trimesh.creation.torus(
        major_radius=0.15, minor_radius=0.05, major_sections=60, minor_sections=16
    )
    c = arm.circle(T)
    pose = np.eye(4)
    pose[:3, :3] = trimesh.transformations.random_rotation_matrix(rng.uniform(size=3))[:3, :3]
    offset = rng.normal(size=3)
    pose[:3, 3] = c.elbow(rng.uniform(-np.pi, np.pi)) + rng.uniform(0.12, 0.2) * offset / (
        np.linalg.norm(offset)
    )
    return rs.Scene([rs.Mesh(ring.vertices, ring.faces, pose, convex=False, name="ring")])


def _placements(count, seed):
    rng = np.random.default_rng(seed)
    arm = rs.Arm.iiwa14()
    out = []
    while len(out) < count:
        T = arm.fk(rng.uniform(arm.lower, arm.upper) * 0.8)
        if arm.circle(T).radius > 0.15:
            out.append((rng, arm, T, _ring_scene(rng, arm, T)))
    return out


def _evaluators(scene, arm, T):
    near = PoseContext(scene, arm, T).near(MARGIN)
    args = (scene, arm.collision, CircleBatch.of(arm.circle(T)), np.zeros(len(near), int), near)
    return BatchEvaluator(*args), _Both(*args)


@pytest.mark.parametrize("cutoff", [None, 0.05])
def test_skipping_gives_the_exact_minimum_over_the_links(cutoff):
    checked = 0
    for rng, arm, T, scene in _placements(4, 1):
        staged, both = _evaluators(scene, arm, T)
        if not staged.names:
            continue
        for _ in range(3):  # later rounds have a history to skip from
            alphas = np.sort(rng.uniform(-np.pi, np.pi, 60))
            fid = np.zeros(60, dtype=np.int64)
            got = staged.lower_bounds(fid, alphas, cutoff)
            ref = both.lower_bounds(fid, alphas, None)
            limit = np.inf if cutoff is None else cutoff
            exact = ref <= limit
            np.testing.assert_allclose(got[exact], ref[exact], atol=1e-9, rtol=0)
            assert (got[~exact] >= limit).all() and (got[~exact] <= ref[~exact] + 1e-9).all()
            checked += int(exact.sum())
        assert staged.queries[0] < both.queries[0]  # some link queries were skipped
    assert checked > 100


def test_certified_arcs_with_skipping_match_both_links_exact_and_dense_sampling():
    alphas = np.linspace(-np.pi, np.pi, 2048, endpoint=False)
    partitions = 0
    for _, arm, T, scene in _placements(4, 2):
        staged, both = _evaluators(scene, arm, T)
        if not staged.names:
            continue
        free = ~rs.ArcSet([iv for f in certify(staged, MARGIN) for iv in f])
        ref = ~rs.ArcSet([iv for f in certify(both, MARGIN) for iv in f])
        transitions = 2 * len(ref.intervals)
        assert ((free - ref) | (ref - free)).measure <= 2 * transitions * ARC_TOL + 1e-12
        c = arm.circle(T)
        E = c.elbow(alphas).reshape(-1, 3)
        S, W = np.broadcast_to(c.shoulder, E.shape), np.broadcast_to(c.wrist, E.shape)
        mesh = scene.obstacles[0].geometry
        d = np.minimum(
            mesh.capsule_distances(S, E, arm.collision.upper_arm),
            mesh.capsule_distances(E, W, arm.collision.forearm),
        )
        inside = free.contains(alphas)
        assert not (inside & (d < MARGIN - 1e-9)).any()
        partitions += not free.is_empty and not free.is_full
    assert partitions >= 2
