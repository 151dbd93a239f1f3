"""Obstacles around an arm with a base transform and joint offsets (an arm read from a URDF).

Obstacles are given in the user's base frame. The same arm without base and offsets (its model
frame as the base frame) in the same scene expressed in the model frame must see exactly the
same clearances, witnesses (mapped by the base) and certified free arcs.
"""

from __future__ import annotations

import math

import numpy as np
import urdf_helpers as uh
from scene_helpers import box_mesh

import resolver as rs


def _pair():
    """(URDF arm with base and offsets, the identity-based twin, base B, offsets)."""
    arm = rs.Arm.from_urdf(uh.offset_rotated())
    B = arm.base
    twin = rs.Arm(
        d_bs=arm.d_bs,
        d_se=arm.d_se,
        d_ew=arm.d_ew,
        d_wf=arm.d_wf,
        signs=arm.signs,
        lower=arm.lower + arm.offsets,
        upper=arm.upper + arm.offsets,
        velocity=arm.velocity,
        tool=arm.tool,
        collision=arm.collision,
        # α = 0 towards the same direction: the user's +z seen from the model frame.
        reference=B[:3, :3].T @ np.array([0.0, 0.0, 1.0]),
    )
    return arm, twin, B, arm.offsets


def _pose(R: np.ndarray, p) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = p
    return T


def _obstacles(M: np.ndarray) -> list:
    """Four obstacles near the arm, placed by M (4, 4)."""
    slab = _pose(uh.rot((1, 0, 0), 0.3), [0.1, -0.45, 0.6])
    post = _pose(uh.rot((0, 1, 0), 0.2), [-0.4, 0.1, 0.5])
    drum = _pose(uh.rot((1, 1, 0), 0.9), [0.2, 0.45, 0.35])
    return [
        rs.Sphere(0.07, (M @ [0.35, 0.25, 0.75, 1.0])[:3], name="ball"),
        rs.Box([0.3, 0.5, 0.04], M @ slab, name="slab"),
        rs.Capsule(0.05, 0.6, M @ post, name="post"),
        rs.Cylinder(0.08, 0.3, M @ drum, name="drum"),
    ]


def _scenes(B: np.ndarray):
    """The same four obstacles in the model frame (for the twin) and in the user frame."""
    model = rs.Scene(_obstacles(np.eye(4)))
    user = rs.Scene(_obstacles(B))
    return model, user


def test_clearance_and_arcs_match_the_twin_in_the_model_frame():
    arm, twin, B, off = _pair()
    model_scene, user_scene = _scenes(B)
    rng = np.random.default_rng(5)
    Q = rng.uniform(0.7 * arm.lower, 0.7 * arm.upper, (12, 7))
    compared = forbidden = 0
    closest = []
    for q in Q:
        T_user = arm.fk(q)
        T_model = twin.fk(q + off)
        assert np.abs(B @ T_model - T_user).max() <= 1e-12
        cfg = arm.config_of(q)
        assert twin.config_of(q + off) == cfg
        alpha = arm.arm_angle(q)
        assert math.isclose(alpha, twin.arm_angle(q + off), abs_tol=1e-12)
        for a in (alpha, alpha + 1.0, alpha - 2.0):
            mine = user_scene.clearance(arm, T_user, a, cfg)
            theirs = model_scene.clearance(twin, T_model, a, cfg)
            assert abs(float(mine) - float(theirs)) <= 1e-9
            w, v = mine.witness, theirs.witness
            assert (w.link, w.obstacle) == (v.link, v.obstacle)
            assert np.allclose(w.point_on_link, B[:3, :3] @ v.point_on_link + B[:3, 3], atol=1e-9)
            compared += 1
            closest.append(float(mine))
        mine = user_scene.free_arcs(arm, T_user, cfg, margin=0.02)
        theirs = model_scene.free_arcs(twin, T_model, cfg, margin=0.02)
        assert ((mine - theirs) | (theirs - mine)).measure <= 1e-6
        forbidden += mine.measure < 2 * math.pi - 1e-9
    assert compared == 36
    # The scene is close enough to matter: some clearances are small and some arcs forbidden.
    assert min(closest) < 0.1 and forbidden > 0


def test_batched_arcs_and_clearance_along_match_the_twin():
    arm, twin, B, off = _pair()
    model_scene, user_scene = _scenes(B)
    rng = np.random.default_rng(6)
    Q = rng.uniform(0.7 * arm.lower, 0.7 * arm.upper, (10, 7))
    mine = user_scene.obstacle_arcs_along(arm, arm.fk(Q), margin=0.02)
    theirs = model_scene.obstacle_arcs_along(twin, twin.fk(Q + off), margin=0.02)
    for a, b in zip(mine, theirs, strict=True):
        assert ((a.free - b.free) | (b.free - a.free)).measure <= 1e-6
        assert a.fixed_collision == b.fixed_collision
    d_user = user_scene.clearance_along(arm, Q)
    d_model = model_scene.clearance_along(twin, Q + off)
    assert np.abs(d_user - d_model).max() <= 1e-9


def test_capsules_follow_the_base():
    arm, twin, B, off = _pair()
    q = np.array([0.2, -0.5, 0.4, 0.9, -0.3, 0.6, 0.1])
    for (name, p0, p1, r), (name2, t0, t1, r2) in zip(
        arm.collision_capsules(q), twin.collision_capsules(q + off), strict=True
    ):
        assert name == name2 and r == r2
        assert np.allclose(p0, B[:3, :3] @ t0 + B[:3, 3], atol=1e-12)
        assert np.allclose(p1, B[:3, :3] @ t1 + B[:3, 3], atol=1e-12)


def _every_kind(M: np.ndarray) -> list:
    """One obstacle of each kind near the arm, placed by M (4, 4); the meshes non-convex (a
    solid) and convex, so both coal routes are moved."""
    vertices, faces = box_mesh([0.2, 0.1, 0.3])
    crate = _pose(uh.rot((0, 0, 1), 0.5), [-0.3, -0.3, 0.7])
    cloud = np.random.default_rng(2).uniform([-0.1, 0.3, 0.9], [0.1, 0.5, 1.0], (200, 3))
    floor = M @ [0.0, 0.0, -0.3, 1.0]
    return [
        *_obstacles(M),
        rs.Mesh(vertices, faces, M @ crate, convex=False, name="crate"),
        rs.Mesh(vertices, faces, M @ _pose(np.eye(3), [0.3, -0.2, 1.0]), name="hull"),
        rs.PointCloud(cloud @ M[:3, :3].T + M[:3, 3], 0.01, name="scan"),
        rs.Plane(M[:3, 2], float(M[:3, 2] @ floor[:3]), name="floor"),
    ]


def test_a_scene_moved_into_the_model_frame_measures_as_the_user_scene():
    arm, twin, B, off = _pair()
    user = rs.Scene(_every_kind(B))
    moved = user.moved(np.linalg.inv(B))
    built = rs.Scene(_every_kind(np.eye(4)))  # the same obstacles placed in the model frame
    assert [o.name for o in moved.obstacles] == [o.name for o in user.obstacles]
    assert [o.kind for o in moved.obstacles] == [o.kind for o in user.obstacles]
    rng = np.random.default_rng(8)
    Q = rng.uniform(0.7 * arm.lower, 0.7 * arm.upper, (40, 7))
    nearest = np.inf
    for original, mine, theirs in zip(
        user.obstacles, moved.obstacles, built.obstacles, strict=True
    ):
        d_user = rs.Scene([original]).clearance_along(arm, Q)
        d_moved = rs.Scene([mine]).clearance_along(twin, Q + off)
        d_built = rs.Scene([theirs]).clearance_along(twin, Q + off)
        assert np.abs(d_moved - d_user).max() <= 1e-9, original.name
        assert np.abs(d_moved - d_built).max() <= 1e-9, original.name
        nearest = min(nearest, float(d_user.min()))
    assert nearest < 0.05  # close enough to the arm to matter
    # The user's scene is left as it was, and a moved mesh shares its prepared geometry.
    mesh, moved_mesh = user.obstacle("crate"), moved.obstacle("crate")
    assert np.allclose(mesh.pose, B @ _pose(uh.rot((0, 0, 1), 0.5), [-0.3, -0.3, 0.7]))
    assert moved_mesh.geometry.faces is mesh.geometry.faces
    assert np.allclose(moved_mesh.pose, np.linalg.inv(B) @ mesh.pose, atol=1e-12)
