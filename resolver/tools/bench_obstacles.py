"""The mesh and point-cloud rows of ``resolver bench obstacles`` (issue 17).

Certified arcs beside a 5,000-triangle fixture mesh and beside a 100,000-point scan, against
the 10-obstacle cell timed in the same run; ``resolve`` at N = 1,000 among the mesh; and
python-fcl as a comparison backend only: its distances to the same mesh next to coal's, since
its GJK errors are what made mesh certificates unsound.
"""

from __future__ import annotations

import time

import numpy as np
import trimesh

from ..model.arm import Arm
from ..model.collision import MOVING_LINKS
from ..path.resolve import resolve
from ..scene.fcl_backend import fcl_distances, fcl_object
from ..scene.obstacles import Mesh, PointCloud
from ..scene.scene import Scene
from .bench_table import Row, median_per_call

MARGIN = 0.02


def ring_mesh(center: np.ndarray, sections: tuple[int, int] = (100, 25)) -> Mesh:
    """A closed torus fixture (major radius 0.15 m, minor 0.05 m; 100 × 25 × 2 = 5,000
    triangles), centred at ``center`` (3,), m."""
    ring = trimesh.creation.torus(
        major_radius=0.15, minor_radius=0.05, major_sections=sections[0],
        minor_sections=sections[1],
    )  # fmt: skip
    pose = np.eye(4)
    pose[:3, 3] = center
    return Mesh(ring.vertices, ring.faces, pose, convex=False, name="fixture")


def scan_wall(arm: Arm, T: np.ndarray, points: int, seed: int) -> PointCloud:
    """A wavy 0.6 m × 0.6 m scanned wall of ``points`` points, 0.1 m beyond the elbow circle."""
    c = arm.circle(T)
    rng = np.random.default_rng(seed)
    uv = rng.uniform(-0.3, 0.3, (points, 2))
    u = np.cross(c.e1, c.axis)
    base = c.elbow(-0.6) + 0.1 * c.e1
    pts = base + uv[:, :1] * u + uv[:, 1:] * c.axis + 0.01 * np.sin(9 * uv[:, 1:]) * c.e1
    return PointCloud(pts, 0.005, name="scan")


def _near_fixture(arm: Arm, T: np.ndarray, rng) -> Mesh:
    c = arm.circle(T)
    return ring_mesh(c.elbow(rng.uniform(-np.pi, np.pi)) + 0.12 * c.e2)


def mesh_rows(arm: Arm, poses: np.ndarray, t_cell: float, quick: bool) -> list[Row]:
    """Certified arcs per pose beside a fixture mesh and a scan, as multiples of ``t_cell``
    (s per pose, the 10-obstacle cell at the same poses)."""
    rng = np.random.default_rng(17)
    count = 3 if quick else min(len(poses), 10)
    poses = poses[:count]
    meshes = [(T, Scene([_near_fixture(arm, T, rng)])) for T in poses]
    clouds = [(T, Scene([scan_wall(arm, T, 100_000, i)])) for i, T in enumerate(poses)]
    forbidden: list[float] = []

    def certified(cases):
        def run() -> None:
            forbidden.clear()
            for T, scene in cases:
                forbidden.append((~scene.obstacle_arcs(arm, T, MARGIN).free).measure)

        return run

    repeats = 1 if quick else 3
    t_mesh = median_per_call(certified(meshes), count, repeats)
    mesh_forbidden = float(np.median(forbidden))
    t_cloud = median_per_call(certified(clouds), count, repeats)
    cloud_forbidden = float(np.median(forbidden))
    rows = [
        Row(
            "certified arcs, 5,000-triangle fixture mesh near",
            t_mesh * 1e3,
            "ms per pose",
            3.0 * t_cell * 1e3,
            note=f"{t_mesh / t_cell:.1f}x the 10-obstacle cell (target ≤ 3x); median "
            f"{np.degrees(mesh_forbidden):.0f}° forbidden",
        ),
        Row(
            "certified arcs, 100,000-point cloud near",
            t_cloud * 1e3,
            "ms per pose",
            3.0 * t_cell * 1e3,
            note=f"{t_cloud / t_cell:.1f}x the 10-obstacle cell (target ≤ 3x); median "
            f"{np.degrees(cloud_forbidden):.0f}° forbidden",
        ),
    ]
    return rows + fcl_rows(arm, poses[0], meshes[0][1])


def fcl_rows(arm: Arm, T: np.ndarray, scene: Scene) -> list[Row]:
    """python-fcl next to coal on the moving links at 64 α of one pose (comparison only)."""
    mesh = scene.obstacles[0]
    cfg_alphas = np.linspace(-np.pi, np.pi, 64, endpoint=False)
    c = arm.circle(T)
    E = c.elbow(cfg_alphas).reshape(-1, 3)
    S, W = np.broadcast_to(c.shoulder, E.shape), np.broadcast_to(c.wrist, E.shape)
    target = fcl_object(mesh)
    worst = 0.0
    t_fcl = t_coal = 0.0
    for link, (p0, p1) in zip(MOVING_LINKS, ((S, E), (E, W)), strict=True):
        r = arm.collision.radius(link)
        t0 = time.perf_counter()
        d_fcl = fcl_distances(mesh, target, p0, p1, r, link)[0]
        t1 = time.perf_counter()
        d_coal = mesh.capsule_distances(p0, p1, r, None, link)
        t2 = time.perf_counter()
        t_fcl, t_coal = t_fcl + t1 - t0, t_coal + t2 - t1
        clear = d_coal > 0.0
        worst = max(worst, float(np.abs(d_fcl - d_coal)[clear].max(initial=0.0)))
    queries = 2 * cfg_alphas.size
    return [
        Row(
            "comparison: python-fcl on that mesh",
            t_fcl / queries * 1e6,
            "µs per query",
            note=f"coal {t_coal / queries * 1e6:.0f} µs; python-fcl differs from coal by up to "
            f"{worst:.1e} m on clear capsules (not used for certificates)",
        )
    ]


def resolve_row(arm: Arm, poses: np.ndarray, times: np.ndarray, quick: bool) -> Row:
    """``resolve`` at N = len(poses) with a 5,000-triangle fixture next to the path's elbow."""
    mid = poses[len(poses) // 2]
    c = arm.circle(mid)
    scene = Scene([ring_mesh(c.elbow(0.8) + 0.14 * c.e2)])
    results = []

    def solve() -> None:
        results.append(resolve(arm, poses, times, scene=scene))

    t = median_per_call(solve, 1, 1)
    res = results[-1]
    return Row(
        f"resolve, N = {len(poses):,}, among a 5,000-triangle mesh",
        t,
        "s",
        2.0,
        note=f"{res.status.value}, min clearance {np.min(res.clearance):.3f} m",
    )
