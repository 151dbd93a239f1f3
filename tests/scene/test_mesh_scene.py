"""Meshes and point clouds inside the Scene: exact clearances, certified arcs, solids.

The independent route for every check is the arm's own link capsules (IK, then
``arm.collision_capsules``) measured by the geometry backends directly, or the closed-form box.
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

import resolver as rs

MOVING = ("upper_arm", "forearm")
MARGIN = 0.02
TOL = 1e-9


def _pose(p, R=None):
    T = np.eye(4)
    T[:3, :3] = np.eye(3) if R is None else R
    T[:3, 3] = p
    return T


def _arm_pose():
    arm = rs.Arm.iiwa14()
    q = np.radians([10, 40, -20, -70, 30, 60, 0])
    return arm, arm.fk(q), arm.config_of(q)


def _dense_clearance(arm, T, cfg, obstacle, alphas):
    """Exact clearance of the moving links at each α, from IK and the link capsules."""
    rows = []
    for alpha in alphas:
        q = arm.ik(T, alpha, cfg)
        rows.extend(c for c in arm.collision_capsules(q) if c[0] in MOVING)
    p0 = np.array([c[1] for c in rows])
    p1 = np.array([c[2] for c in rows])
    r = np.array([c[3] for c in rows])
    d = obstacle.geometry.capsule_distances(p0, p1, r)
    return d.reshape(-1, len(MOVING)).min(axis=1)


def _ring(arm, T):
    """A 5,000-triangle torus next to the elbow circle."""
    ring = trimesh.creation.torus(
        major_radius=0.15, minor_radius=0.05, major_sections=100, minor_sections=25
    )
    c = arm.circle(T)
    return rs.Mesh(
        ring.vertices, ring.faces, _pose(c.elbow(0.9) + 0.12 * c.e2), convex=False, name="ring"
    )


def _wall(arm, T, n):
    c = arm.circle(T)
    rng = np.random.default_rng(5)
    uv = rng.uniform(-0.3, 0.3, (n, 2))
    normal = c.e1
    u = np.cross(normal, c.axis)
    base = c.elbow(-0.6) + 0.1 * c.e1
    pts = base + uv[:, :1] * u + uv[:, 1:] * c.axis + 0.01 * np.sin(9 * uv[:, 1:]) * normal
    return rs.PointCloud(pts, 0.005, name="wall")


@pytest.mark.parametrize("which", ["mesh", pytest.param("cloud", marks=pytest.mark.slow)])
def test_certified_free_arcs_are_free_at_8192_alphas(which):
    arm, T, cfg = _arm_pose()
    obstacle = _ring(arm, T) if which == "mesh" else _wall(arm, T, 20_000)
    scene = rs.Scene([obstacle])
    free = scene.free_arcs(arm, T, cfg, margin=MARGIN)
    assert not free.is_empty and not free.is_full, free  # a real partition to check
    alphas = np.linspace(-np.pi, np.pi, 8192, endpoint=False)
    d = _dense_clearance(arm, T, cfg, obstacle, alphas)
    inside = free.contains(alphas)
    assert inside.any() and (~inside).any()
    unsafe = inside & (d < MARGIN - TOL)
    assert not unsafe.any(), f"{unsafe.sum()} unsafe α, worst {d[inside].min():.3e} m"
    # And each forbidden arc holds a dense α that is too close (the arcs are not just padding).
    for lo, hi in (~free).arcs:
        span = (alphas - lo) % (2 * np.pi) <= (hi - lo) % (2 * np.pi)
        if span.sum() > 2:
            assert d[span].min() < MARGIN + 1e-6


def test_mesh_and_box_scenes_agree_at_5000_placements():
    """A box-shaped mesh (solid, as triangles) against the closed-form box, through the Scene."""
    rng = np.random.default_rng(3)
    arm = rs.Arm.iiwa14()
    box = trimesh.creation.box([0.2, 0.3, 0.25])
    checked = 0
    for _ in range(10):
        q = rng.uniform(arm.lower * 0.8, arm.upper * 0.8)
        T = arm.fk(q)
        c = arm.circle(T)
        R = trimesh.transformations.random_rotation_matrix(rng.uniform(size=3))[:3, :3]
        pose = _pose(c.elbow(rng.uniform(-np.pi, np.pi)) + rng.normal(size=3) * 0.15, R)
        mesh = rs.Scene([rs.Mesh(box.vertices, box.faces, pose, convex=False, name="m")])
        ref = rs.Scene([rs.Box([0.2, 0.3, 0.25], pose, name="m")])
        alphas = rng.uniform(-np.pi, np.pi, 500)
        dm, _ = mesh.clearances(arm, T, alphas)
        db, _ = ref.clearances(arm, T, alphas)
        clear = db > 0
        assert np.abs(dm - db)[clear].max(initial=0.0) <= TOL
        assert (dm[~clear] <= 0.0).all()
        checked += alphas.size
    assert checked >= 5000


def test_a_link_inside_a_closed_mesh_is_a_collision():
    """A closed mesh around the whole arm is a solid: negative clearance, nothing free. The
    same triangles counted as a surface only leave the arm clear inside."""
    arm, T, cfg = _arm_pose()
    room = trimesh.creation.box([3.0, 3.0, 3.0])
    solid = rs.Mesh(room.vertices, room.faces, _pose([0, 0, 0.5]), convex=False, name="block")
    assert solid.solid
    scene = rs.Scene([solid])
    assert float(scene.clearance(arm, T, 0.3)) < 0.0
    assert scene.free_arcs(arm, T, cfg, margin=MARGIN).is_empty
    shell = rs.Mesh(
        room.vertices, room.faces, _pose([0, 0, 0.5]), convex=False, solid=False, name="room"
    )
    assert float(rs.Scene([shell]).clearance(arm, T, 0.3)) > 0.5
    assert rs.Scene([shell]).free_arcs(arm, T, cfg, margin=MARGIN).is_full


def test_solid_true_on_an_open_mesh_is_refused():
    box = trimesh.creation.box([0.2, 0.2, 0.2])
    with pytest.raises(rs.InvalidInput, match=r"open\.solid.*watertight"):
        rs.Mesh(box.vertices, box.faces[:-1], convex=False, solid=True, name="open")


def test_path_route_equals_the_single_pose_route_with_meshes():
    arm = rs.Arm.iiwa14()
    q0 = np.radians([10, 40, -20, -70, 30, 60, 0])
    poses = arm.fk(q0 + np.linspace(0, 0.2, 6)[:, None] * np.array([1, 0.5, 0, 0.3, 0, 0, 0]))
    scene = rs.Scene([_ring(arm, poses[0]), _wall(arm, poses[0], 3000)])
    along = scene.obstacle_arcs_along(arm, poses, MARGIN)
    for T, arcs in zip(poses, along, strict=True):
        alone = scene.obstacle_arcs(arm, T, MARGIN)
        assert arcs.free.isclose(alone.free, 1e-6)


def test_clearance_along_uses_exact_mesh_and_cloud_distances():
    arm, T, cfg = _arm_pose()
    ring, wall = _ring(arm, T), _wall(arm, T, 3000)
    scene = rs.Scene([ring, wall])
    alphas = np.linspace(-np.pi, np.pi, 40)
    Q = np.array([arm.ik(T, a, cfg) for a in alphas])
    got = scene.clearance_along(arm, Q)
    expected = np.array([float(scene.clearance(arm, T, a)) for a in alphas])
    assert np.abs(got - expected).max() <= TOL


def test_scenes_with_meshes_and_clouds_pickle_for_process_pools():
    import pickle

    arm, T, _ = _arm_pose()
    scene = rs.Scene([_ring(arm, T), _wall(arm, T, 500)])
    before = float(scene.clearance(arm, T, 0.2))
    again = pickle.loads(pickle.dumps(scene))
    assert float(again.clearance(arm, T, 0.2)) == before


def test_repeated_path_queries_reuse_the_answer_and_a_new_margin_does_not():
    arm = rs.Arm.iiwa14()
    q0 = np.radians([10, 40, -20, -70, 30, 60, 0])
    poses = arm.fk(q0 + np.linspace(0, 0.2, 4)[:, None] * np.array([1, 0.5, 0, 0.3, 0, 0, 0]))
    scene = rs.Scene([_ring(arm, poses[0])])
    first = scene.obstacle_arcs_along(arm, poses, MARGIN)
    again = scene.obstacle_arcs_along(arm, poses.copy(), MARGIN)
    assert all(a is b for a, b in zip(first, again, strict=True))
    wider = scene.obstacle_arcs_along(arm, poses, 0.08)
    fresh = rs.Scene([_ring(arm, poses[0])]).obstacle_arcs_along(arm, poses, 0.08)
    for w, f, a in zip(wider, fresh, first, strict=True):
        assert w.free.isclose(f.free, 1e-9)
        assert (w.free - a.free).measure <= 1e-9  # a wider margin frees nothing new
    assert sum(a.free.measure - w.free.measure for a, w in zip(first, wider, strict=True)) > 0.01
