"""python-fcl objects and capsule distances, kept only as a comparison backend for
``resolver bench obstacles``.

Its GJK over-estimated capsule–mesh distances by up to 0.12 m (NOTES-mesh.md, table 1) and a
fixed padding does not bound that, so nothing that certifies or checks uses it: meshes go
through coal (:mod:`resolver.scene.mesh_backend`), point clouds through a box tree."""

from __future__ import annotations

import numpy as np

from .obstacles import Mesh
from .results import CollisionQueryError
from .stacked import cross_rows

FCL_BVH_CONTACT = 0.0
"""What python-fcl reports for a capsule touching or inside a BVH (non-convex) mesh: it has no
penetration depth for those, so ≤ 0 reads as collision."""


def frames_along(axes: np.ndarray) -> np.ndarray:
    """Rotations (K, 3, 3) whose z columns point along the given (K, 3) axes."""
    norm = np.linalg.norm(axes, axis=1, keepdims=True)
    z = np.where(norm > 1e-12, axes / np.where(norm > 1e-12, norm, 1.0), [0.0, 0.0, 1.0])
    helper = np.where(np.abs(z[:, :1]) < 0.9, [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
    x = cross_rows(helper, z)
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    return np.stack([x, cross_rows(z, x), z], axis=2)


def fcl_capsule(p0: np.ndarray, p1: np.ndarray, radius: float):
    """A python-fcl capsule object around the segment p0-p1."""
    import fcl

    length = float(np.linalg.norm(p1 - p0))
    geometry = fcl.Capsule(radius, max(length, 1e-9))
    # python-fcl's CollisionObject holds a reference to its geometry.
    return fcl.CollisionObject(
        geometry, fcl.Transform(frames_along((p1 - p0)[None])[0], 0.5 * (p0 + p1))
    )


def fcl_distances(obstacle, target, p0: np.ndarray, p1: np.ndarray, radius: float, link: str):
    """python-fcl signed distances (m) from capsules around K segments (base frame) to one
    obstacle whose FCL object is ``target``: ``(d (K,), on_link (K, 3), on_obstacle (K, 3))``."""
    import fcl

    request = fcl.DistanceRequest(
        enable_nearest_points=True,
        enable_signed_distance=True,
        gjk_solver_type=fcl.GJKSolverType.GST_INDEP,
    )
    K = p0.shape[0]
    d = np.empty(K)
    on_link = np.empty((K, 3))
    on_obs = np.empty((K, 3))
    lengths = np.linalg.norm(p1 - p0, axis=1)
    rotations = frames_along(p1 - p0)
    centers = 0.5 * (p0 + p1)
    capsules: dict[float, object] = {}
    for k in range(K):
        # Link lengths repeat (d_se, d_ew), so one FCL object per length is moved around.
        key = round(float(lengths[k]), 12)
        capsule = capsules.get(key)
        if capsule is None:
            geometry = fcl.Capsule(radius, max(float(lengths[k]), 1e-9))
            capsule = capsules[key] = fcl.CollisionObject(geometry, fcl.Transform())
        capsule.setRotation(rotations[k])
        capsule.setTranslation(centers[k])
        result = fcl.DistanceResult()  # a reused result keeps the old minimum
        try:
            d[k] = fcl.distance(capsule, target, request, result)
        except RuntimeError as exc:
            raise CollisionQueryError(
                f"python-fcl failed on {link} vs {obstacle.name!r}: {exc}"
            ) from None
        on_link[k], on_obs[k] = result.nearest_points
        if isinstance(obstacle, Mesh) and not obstacle.convex and d[k] <= 0.0:
            d[k] = FCL_BVH_CONTACT  # BVH meshes report 0 when penetrating
    return d, on_link, on_obs


def fcl_object(obstacle):
    """A python-fcl collision object for ``obstacle``, placed at its pose."""
    import fcl

    geometry, pose = obstacle.fcl_geometry()
    return fcl.CollisionObject(geometry, fcl.Transform(pose[:3, :3], pose[:3, 3]))
