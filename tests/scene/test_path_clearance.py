"""Per-waypoint clearance along a path among meshes and clouds, with the link queries that cannot
be the minimum skipped: against querying every link at every waypoint."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

import resolver as rs


def _every_link(scene, arm, Q):
    """min over every capsule of the arm and every obstacle, each queried exactly."""
    best = np.full(len(Q), np.inf)
    for k, q in enumerate(Q):
        capsules = arm.collision_capsules(q)
        p0 = np.array([c[1] for c in capsules])
        p1 = np.array([c[2] for c in capsules])
        r = np.array([c[3] for c in capsules])
        for obstacle in scene.obstacles:
            best[k] = min(best[k], obstacle.geometry.capsule_distances(p0, p1, r).min())
    return best


def _path(rng, arm, n):
    """A smooth random joint path: a few random knots, interpolated."""
    knots = rng.uniform(arm.lower, arm.upper, (4, 7)) * 0.7
    s = np.linspace(0.0, 3.0, n)
    return np.array([np.interp(s, np.arange(4), knots[:, j]) for j in range(7)]).T


def _unit(rng):
    u = rng.normal(size=3)
    return u / np.linalg.norm(u)


@pytest.mark.slow
def test_skipped_queries_change_no_minimum():
    arm = rs.Arm.iiwa14()
    ring = trimesh.creation.torus(
        major_radius=0.15, minor_radius=0.05, major_sections=40, minor_sections=12
    )
    seen = []
    for seed in range(6):
        rng = np.random.default_rng(seed)
        Q = _path(rng, arm, 150)
        _, E, W = arm.joint_points(Q[75])
        pose = np.eye(4)
        pose[:3, 3] = E + 0.2 * _unit(rng)
        mesh = rs.Mesh(ring.vertices, ring.faces, pose, convex=False, name="ring")
        blob = rng.normal(W + 0.25 * _unit(rng), 0.03, (2000, 3))
        scene = rs.Scene([mesh, rs.PointCloud(blob, 0.01, name="cloud")])
        rows = []
        exact = mesh.geometry.capsule_distances

        def counted(p0, p1, radius, cutoff=None, exact=exact, rows=rows):
            rows.append(len(p0))
            return exact(p0, p1, radius, cutoff=cutoff)

        mesh.geometry.capsule_distances = counted
        got = scene.clearance_along(arm, Q)
        assert sum(rows) < 0.6 * 4 * len(Q)  # most of the 4 links' queries skipped
        ref = _every_link(scene, arm, Q)
        np.testing.assert_allclose(got, ref, atol=1e-9, rtol=0)
        seen.append(ref)
    seen = np.concatenate(seen)
    assert (seen < 0.0).any() and (seen > 0.05).any()  # collisions and clear waypoints both
