"""What the Lipschitz certifier needs from mesh and cloud distances, along a real elbow circle.

As α turns, the upper arm and forearm of an SRS arm move at most R·|Δα| (R the circle's
radius); exact clearances are then Lipschitz in α with constant R, and an arc between two
samples both clear by more than R·|Δα|/2 cannot hide a collision. A small certifier built on
that rule, fed coarse samples of these distances (exact, or lower bounds with a cutoff), must
never call free an α where dense sampling (8,192 α) finds a collision.
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

import resolver as rs
from resolver.scene.mesh_backend import MeshGeometry
from resolver.scene.point_cloud import PointCloudGeometry

MOVING = ("upper_arm", "forearm")
N_DENSE = 8192
N_COARSE = 128  # every 64th dense α


def _arm_capsules(arm, T, cfg, alphas):
    """The moving links' capsules at each α: ends (A·2, 3) each, radii (A·2,)."""
    rows = []
    for alpha in alphas:
        q = arm.ik(T, alpha, cfg)
        rows.extend(c for c in arm.collision_capsules(q) if c[0] in MOVING)
    p0 = np.array([c[1] for c in rows])
    p1 = np.array([c[2] for c in rows])
    return p0, p1, np.array([c[3] for c in rows])


def _clearance(geometry, capsules, cutoff=None):
    p0, p1, r = capsules
    return geometry.capsule_distances(p0, p1, r, cutoff).reshape(-1, len(MOVING)).min(axis=1)


def _obstacles():
    ring = trimesh.creation.torus(
        major_radius=0.15, minor_radius=0.05, major_sections=100, minor_sections=25
    )
    place = np.eye(4)
    place[:3, 3] = [0.35, 0.3, 0.55]
    rng = np.random.default_rng(21)
    uv = rng.uniform(-0.5, 0.5, (100_000, 2))
    wall = np.column_stack([uv[:, 0] + 0.35, 0.30 + 0.02 * np.sin(9 * uv[:, 1]), uv[:, 1] + 0.5])
    return {
        "ring mesh": MeshGeometry(ring.vertices, ring.faces, pose=place, name="ring"),
        "wall cloud": PointCloudGeometry(wall, 0.005, name="wall"),
    }


OBSTACLES = _obstacles()


@pytest.fixture(scope="module")
def circle():
    arm = rs.Arm.iiwa14()
    q = np.radians([10, 40, -20, -70, 30, 60, 0])
    T, cfg = arm.fk(q), arm.config_of(q)
    dense = np.linspace(-np.pi, np.pi, N_DENSE + 1)[:-1]
    coarse = dense[:: N_DENSE // N_COARSE]
    return (
        _arm_capsules(arm, T, cfg, dense),
        _arm_capsules(arm, T, cfg, coarse),
        arm.circle(T).radius,
    )


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(OBSTACLES))
@pytest.mark.parametrize("cutoff", [None, 0.05])
def test_certified_free_alphas_are_free_at_8192_samples(circle, name, cutoff):
    dense, coarse, R = circle
    geometry = OBSTACLES[name]
    exact = _clearance(geometry, dense)
    assert (exact <= 0.0).any() and (exact > 0.0).any(), "the obstacle should cut the circle"
    # Exact clearances are R-Lipschitz where positive (the overlap values are only bounds).
    step = 2.0 * np.pi / N_DENSE
    both = (exact > 0.0) & (np.roll(exact, -1) > 0.0)
    jump = np.abs(np.roll(exact, -1) - exact)[both]
    assert jump.max() <= R * step + 1e-9

    values = _clearance(geometry, coarse, cutoff)
    gap = 2.0 * np.pi / N_COARSE
    certified = (values > R * gap / 2.0) & (np.roll(values, -1) > R * gap / 2.0)
    assert certified.sum() >= 10, "the test should certify some arcs"
    # Every dense α of a certified coarse interval (from its first sample up to the next
    # coarse sample) is collision free.
    inside = certified[np.arange(N_DENSE) // (N_DENSE // N_COARSE)]
    assert (exact[inside] > 0.0).all()
