"""Link capsule radii from a URDF's collision geometry.

The model covers the arm with four capsules about fixed segments: the base column (base frame
origin to S), the upper arm (S to E), the forearm (E to W) and the hand (W to the flange). Each
segment is rigid with a pair of URDF links: the links after joint 0 or 1 move with the base
column, after 2 or 3 with the upper arm, after 4 or 5 with the forearm, after 6 or 7 with the
hand (the segment lies on the axis of the second joint of its pair, which therefore does not
move it). A capsule covers a convex solid exactly when it covers the solid's extreme points, so
the radius is the largest distance from the segment to a box's corners, a cylinder's two rim
circles or a sphere's surface, all in the zero pose.
"""

from __future__ import annotations

import math

import numpy as np

from .urdf_chain import UrdfChain

STAGES = {"base": (0, 1), "upper_arm": (2, 3), "forearm": (4, 5), "hand": (6, 7)}
"""Which links (by how many joints precede them) each capsule covers."""

RIM_SAMPLES = 720
"""Points per cylinder rim; the radius is padded by the largest gap a sample can leave."""


def capsule_radii(chain: UrdfChain, segments: dict) -> tuple[dict[str, float], list[str]]:
    """Radii (m) of the capsules whose links carry collision boxes, cylinders or spheres.

    Args:
        chain: the URDF chain, with its links' collision geometry in the zero pose.
        segments: per capsule name, its segment (p0, p1) in the base_link frame at zero, m.

    Returns:
        The radii found, and per capsule without usable geometry why it keeps its default
        (no geometry, or a mesh, which is not read).
    """
    radii: dict[str, float] = {}
    skipped = []
    for name, stages in STAGES.items():
        links = [link for link in chain.links if chain.stage.get(link) in stages]
        shapes = [g for link in links for g in chain.collision.get(link, [])]
        if not shapes:
            continue
        if any(kind == "mesh" for kind, _, _ in shapes):
            skipped.append(f"{name} (a mesh: not read)")
            continue
        p0, p1 = segments[name]
        radii[name] = max(_cover(kind, dims, pose, p0, p1) for kind, dims, pose in shapes)
    return radii, skipped


def _cover(kind: str, dims: tuple, pose: np.ndarray, p0: np.ndarray, p1: np.ndarray) -> float:
    """The smallest radius of a capsule about segment p0-p1 that holds the solid."""
    R, c = pose[:3, :3], pose[:3, 3]
    if kind == "sphere":
        return _distance(c[None], p0, p1)[0] + dims[0]
    if kind == "box":
        half = 0.5 * np.asarray(dims)
        corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        return float(_distance(c + (corners * half) @ R.T, p0, p1).max())
    radius, length = dims
    t = np.linspace(0.0, 2.0 * math.pi, RIM_SAMPLES, endpoint=False)
    ring = np.stack([radius * np.cos(t), radius * np.sin(t), np.zeros_like(t)], axis=-1)
    lift = np.array([0.0, 0.0, 0.5 * length])
    rims = np.concatenate([ring + lift, ring - lift])
    # Between neighbouring samples a point of the rim is at most half a chord away, and the
    # distance to the segment is 1-Lipschitz.
    pad = radius * math.sin(math.pi / RIM_SAMPLES)
    return float(_distance(c + rims @ R.T, p0, p1).max()) + pad


def _distance(points: np.ndarray, p0: np.ndarray, p1: np.ndarray) -> np.ndarray:
    d = p1 - p0
    t = np.clip(((points - p0) @ d) / max(float(d @ d), 1e-300), 0.0, 1.0)
    return np.linalg.norm(points - (p0 + t[:, None] * d), axis=1)
