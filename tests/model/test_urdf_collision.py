"""Link capsules of a URDF arm from its collision cylinders, checked by sampling the solids."""

from __future__ import annotations

import math

import numpy as np
import urdf_helpers as uh

import resolver as rs
from resolver.model.urdf import read_urdf


def _segment_distance(points: np.ndarray, p0: np.ndarray, p1: np.ndarray) -> np.ndarray:
    d = p1 - p0
    t = np.clip((points - p0) @ d / (d @ d), 0.0, 1.0)
    return np.linalg.norm(points - (p0 + t[:, None] * d), axis=1)


def _cylinder_points(radius, length, xyz, rpy, link_origin, count=20000, seed=0):
    """Random points filling a cylinder, plus its two rims, in the base frame."""
    rng = np.random.default_rng(seed)
    r = radius * np.sqrt(rng.uniform(0, 1, count))
    t = rng.uniform(0, 2 * math.pi, count)
    z = rng.uniform(-length / 2, length / 2, count)
    rim = np.linspace(0, 2 * math.pi, 4000, endpoint=False)
    local = np.concatenate([
        np.stack([r * np.cos(t), r * np.sin(t), z], axis=-1),
        np.stack([radius * np.cos(rim), radius * np.sin(rim), np.full(rim.size, length / 2)], -1),
        np.stack([radius * np.cos(rim), radius * np.sin(rim), np.full(rim.size, -length / 2)], -1),
    ])  # fmt: skip
    R = uh.rot((0, 0, 1), rpy[2]) @ uh.rot((0, 1, 0), rpy[1]) @ uh.rot((1, 0, 0), rpy[0])
    return local @ R.T + np.asarray(xyz) + np.asarray(link_origin)


def test_capsules_cover_the_collision_cylinders_tightly():
    # link_3's frame sits at joint 3 (0, 0, 0.5); link_5's at joint 5 (0, 0, 0.9).
    upper = (0.07, 0.25, (0.02, 0.0, 0.05), (0.2, 0.0, 0.0))
    fore = (0.06, 0.2, (0.0, -0.03, 0.0), (0.0, 0.3, 0.1))
    found = read_urdf(uh.sia10f_like({"link_3": upper, "link_5": fore}))
    arm = rs.Arm(**found.arm_kwargs)
    S, E, W = arm.joint_points(np.zeros(7))
    for name, spec, origin, (p0, p1) in (
        ("upper_arm", upper, (0, 0, 0.5), (S, E)),
        ("forearm", fore, (0, 0, 0.9), (E, W)),
    ):
        radius = arm.collision.radius(name)
        d = _segment_distance(_cylinder_points(*spec, origin), p0, p1)
        assert d.max() <= radius + 1e-12  # covers
        assert d.max() >= radius - 1e-3  # and is tight (the rim padding is < 0.3 mm)
    assert "from the URDF's collision geometry: upper_arm" in found.collision_note
    assert "scaled" in found.collision_note  # base and hand keep the defaults
    scale = (arm.d_se + arm.d_ew) / 0.82
    assert math.isclose(arm.collision.base, 0.10 * scale)


def test_meshes_are_not_read_and_say_so():
    found = read_urdf(uh.sia10f_like({"link_3": "mesh"}))
    assert "upper_arm (a mesh: not read)" in found.collision_note
    arm = rs.Arm(**found.arm_kwargs)
    assert math.isclose(arm.collision.upper_arm, 0.09 * (arm.d_se + arm.d_ew) / 0.82)
