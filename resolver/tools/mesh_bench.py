"""Measurements of the mesh and point-cloud distance backends: exactness and cost per call.

Two tables, printed as Markdown:

1. **exactness**: capsules against a box-shaped mesh (convex, and as a solid triangle mesh and a
   soup of two separated boxes) at many random placements, the error against the closed-form
   segment-box distance, for coal (through :class:`MeshGeometry`) and for python-fcl (GJK, as
   the scene used it), with the time per query.
2. **cost per call**: K capsules (link-sized, near the obstacle) against ten boxes in closed
   form, a 5,000-triangle mesh, and a 100,000-point cloud, with and without a cutoff; medians.
3. **one pose, many α**: the iiwa 14's link capsules at N α of one pose (what a certification
   round asks), against the same kinds of obstacle placed beside the elbow's circle.

Wire as ``resolver bench mesh`` with :func:`add_arguments` and :func:`run`. Timings are medians
on this machine; they are not tests.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from resolver.model.arm import Arm
from resolver.scene.distance import segment_box, segment_box_distance
from resolver.scene.mesh_backend import MeshGeometry
from resolver.scene.point_cloud import PointCloudGeometry

HALF = np.array([0.2, 0.1, 0.3])
SHIFT = np.array([0.7, 0.0, 0.0])


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``resolver bench mesh``."""
    parser.add_argument("--placements", type=int, default=5000, help="capsules in table 1")
    parser.add_argument("--capsules", type=int, default=100, help="K, capsules per call")
    parser.add_argument("--repeats", type=int, default=15, help="calls per median in table 2")
    parser.add_argument("--alphas", type=int, default=64, help="α samples in table 3")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--no-fcl", action="store_true", help="skip python-fcl in table 1")


def run(args: argparse.Namespace) -> int:
    """Print both tables; returns the exit code 0."""
    rng = np.random.default_rng(args.seed)
    print(exactness_table(rng, args.placements, with_fcl=not args.no_fcl))
    print()
    print(cost_table(rng, args.capsules, args.repeats))
    print()
    print(arm_table(rng, args.alphas, args.repeats))
    return 0


# ---------------------------------------------------------------------------- table 1


def _box_mesh(shift=(0.0, 0.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
    import trimesh

    mesh = trimesh.creation.box(extents=2.0 * HALF)
    mesh.apply_translation(shift)
    return np.asarray(mesh.vertices), np.asarray(mesh.faces)


def _placements(rng, K: int, shift: float = 0.0):
    p0 = rng.uniform(-0.6, 0.6, (K, 3))
    p0[:, 0] += shift
    p1 = p0 + rng.normal(size=(K, 3)) * 0.25
    return p0, p1, rng.uniform(0.01, 0.1, K)


def exactness_table(rng, K: int, with_fcl: bool = True) -> str:
    """Max |error| (m) outside, overlap verdicts, and µs per query for each backend."""
    rows = []
    box = _box_mesh()
    v2, f2 = _box_mesh(SHIFT)
    soup = (np.vstack([box[0], v2]), np.vstack([box[1], f2 + len(box[0])]))
    cases = [("box, convex", box, True, 0.0), ("box, triangles", box, False, 0.0)]
    cases.append(("two-box soup", soup, False, 0.35))
    for label, (v, f), convex, shift in cases:
        p0, p1, r = _placements(rng, K, shift)
        exact = segment_box(p0, p1, HALF)[0]
        if label == "two-box soup":
            exact = np.minimum(exact, segment_box(p0 - SHIFT, p1 - SHIFT, HALF)[0])
        exact = exact - r
        clear = exact > 0.0
        mesh = MeshGeometry(v, f, convex=convex)
        start = time.perf_counter()
        d = mesh.capsule_distances(p0, p1, r)
        us = (time.perf_counter() - start) / K * 1e6
        rows.append(_row("coal 3", label, d, exact, clear, us))
        if with_fcl:
            start = time.perf_counter()
            d = _fcl_distances(v, f, convex, p0, p1, r)
            us = (time.perf_counter() - start) / K * 1e6
            rows.append(_row("python-fcl", label, d, exact, clear, us))
    head = (
        f"exactness: capsules vs box-shaped meshes, {K} placements each\n\n"
        "| backend | mesh | max abs error, clear (m) | overlaps reported ≤ 0 | µs / query |\n"
        "|---|---|---|---|---|"
    )
    return "\n".join([head, *rows])


def _row(backend, label, d, exact, clear, us) -> str:
    err = float(np.abs(d - exact)[clear].max())
    caught = int((d[~clear] <= 0.0).sum())
    return f"| {backend} | {label} | {err:.2e} | {caught} of {int((~clear).sum())} | {us:.1f} |"


def _fcl_distances(v, f, convex, p0, p1, r) -> np.ndarray:
    """python-fcl as resolver's scene queried it: GJK (GST_INDEP), signed distance on."""
    import fcl
    from scipy.spatial import ConvexHull

    if convex:
        hull = ConvexHull(v)
        flat = np.column_stack([np.full(len(hull.simplices), 3), hull.simplices]).ravel()
        geometry = fcl.Convex(v, len(hull.simplices), flat)
    else:
        geometry = fcl.BVHModel()
        geometry.beginModel(len(v), len(f))
        geometry.addSubModel(v, f)
        geometry.endModel()
    target = fcl.CollisionObject(geometry, fcl.Transform())
    request = fcl.DistanceRequest(
        enable_nearest_points=True,
        enable_signed_distance=True,
        gjk_solver_type=fcl.GJKSolverType.GST_INDEP,
    )
    out = np.empty(len(p0))
    for k in range(len(p0)):
        axis = p1[k] - p0[k]
        length = float(np.linalg.norm(axis))
        capsule = fcl.CollisionObject(
            fcl.Capsule(r[k], max(length, 1e-9)),
            fcl.Transform(_frame(axis / length), 0.5 * (p0[k] + p1[k])),
        )
        try:
            out[k] = fcl.distance(capsule, target, request, fcl.DistanceResult())
        except RuntimeError:
            out[k] = np.nan
    return out


def _frame(z: np.ndarray) -> np.ndarray:
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


# ---------------------------------------------------------------------------- table 2


def _link_capsules(rng, K: int, centre: np.ndarray, spread: float):
    """Arm-link-sized capsules (0.4 m, r = 0.06 m) scattered within ``spread`` of centre."""
    p0 = centre + rng.uniform(-spread, spread, (K, 3))
    axis = rng.normal(size=(K, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    return p0, p0 + 0.4 * axis, np.full(K, 0.06)


def _median_ms(call, repeats: int) -> float:
    call()  # warm caches (coal capsules, numpy)
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        call()
        times.append(time.perf_counter() - start)
    return float(np.median(times)) * 1e3


def cost_table(rng, K: int, repeats: int) -> str:
    """Median ms per call of K capsules against each obstacle kind, and the ratio to ten
    boxes in closed form."""
    import trimesh

    p0, p1, r = _link_capsules(rng, K, np.zeros(3), 0.5)

    # Ten boxes: one lean closed-form call over all 10 K (capsule, box) rows, as the scene does.
    centres = rng.uniform(-0.5, 0.5, (10, 3))
    halves = rng.uniform(0.05, 0.2, (10, 3))
    rot = np.array([_frame(u / np.linalg.norm(u)) for u in rng.normal(size=(10, 3))])

    def boxes():
        a = np.einsum("bji,kbj->kbi", rot, p0[:, None, :] - centres).reshape(-1, 3)
        b = np.einsum("bji,kbj->kbi", rot, p1[:, None, :] - centres).reshape(-1, 3)
        half = np.broadcast_to(halves, (K, 10, 3)).reshape(-1, 3)
        return (segment_box_distance(a, b, half) - np.repeat(r, 10)).reshape(K, 10).min(1)

    torus = trimesh.creation.torus(
        major_radius=0.3, minor_radius=0.1, major_sections=100, minor_sections=25
    )
    start = time.perf_counter()
    solid = MeshGeometry(torus.vertices, torus.faces)
    build_mesh = (time.perf_counter() - start) * 1e3
    hull = MeshGeometry(torus.vertices, torus.faces, convex=True)
    xy = rng.uniform(-0.5, 0.5, (100_000, 2))
    scan = np.column_stack([xy, 0.05 * np.sin(8 * xy[:, 0]) * np.cos(6 * xy[:, 1])])
    start = time.perf_counter()
    cloud = PointCloudGeometry(scan, 0.005)
    build_cloud = (time.perf_counter() - start) * 1e3

    base = _median_ms(boxes, repeats)
    cases = [
        ("10 boxes, closed form", base),
        (f"mesh, {solid.n_triangles} triangles, solid", None, solid, None),
        (f"mesh, {solid.n_triangles} triangles, solid, cutoff 0.05 m", None, solid, 0.05),
        (f"convex hull of it ({hull.n_triangles} triangles)", None, hull, None),
        (f"point cloud, {len(cloud)} points", None, cloud, None),
        (f"point cloud, {len(cloud)} points, cutoff 0.05 m", None, cloud, 0.05),
    ]
    lines = [
        f"cost per call: K = {K} link capsules (0.4 m, r = 0.06 m) within 0.5 m of the obstacle, "
        f"median of {repeats} (build: mesh {build_mesh:.0f} ms, cloud {build_cloud:.0f} ms)",
        "",
        "| obstacle | ms per call | µs per capsule | × 10 boxes |",
        "|---|---|---|---|",
        f"| {cases[0][0]} | {base:.2f} | {base / K * 1e3:.1f} | 1.0 |",
    ]
    for label, _, geometry, cutoff in cases[1:]:
        ms = _median_ms(lambda g=geometry, c=cutoff: g.capsule_distances(p0, p1, r, c), repeats)
        lines.append(f"| {label} | {ms:.2f} | {ms / K * 1e3:.1f} | {ms / base:.1f} |")
    return "\n".join(lines)


def arm_table(rng, n_alpha: int, repeats: int) -> str:
    """Median ms for the link capsules of the iiwa 14 at ``n_alpha`` α of one pose."""
    import trimesh

    arm = Arm.iiwa14()
    q = np.radians([10, 40, -20, -70, 30, 60, 0])
    T, cfg = arm.fk(q), arm.config_of(q)
    caps = [arm.collision_capsules(arm.ik(T, a, cfg)) for a in np.linspace(-np.pi, np.pi, n_alpha)]
    p0 = np.array([c[1] for row in caps for c in row])
    p1 = np.array([c[2] for row in caps for c in row])
    r = np.array([c[3] for row in caps for c in row])
    K = len(r)
    # Obstacles beside the elbow's circle, on the +y side: a fixture ring, a scanned wall.
    ring = trimesh.creation.torus(
        major_radius=0.15, minor_radius=0.05, major_sections=100, minor_sections=25
    )
    place = np.eye(4)
    place[:3, 3] = [0.35, 0.5, 0.5]
    mesh = MeshGeometry(ring.vertices, ring.faces, pose=place)
    uv = rng.uniform(-0.5, 0.5, (100_000, 2))
    wall = np.column_stack([uv[:, 0] + 0.35, 0.36 + 0.02 * np.sin(9 * uv[:, 1]), uv[:, 1] + 0.5])
    cloud = PointCloudGeometry(wall, 0.005)
    centres = np.array([0.35, 0.45, 0.5]) + rng.uniform(-0.3, 0.3, (10, 3))
    halves = rng.uniform(0.03, 0.1, (10, 3))

    def boxes():
        a = (p0[:, None, :] - centres).reshape(-1, 3)
        b = (p1[:, None, :] - centres).reshape(-1, 3)
        half = np.broadcast_to(halves, (K, 10, 3)).reshape(-1, 3)
        return (segment_box_distance(a, b, half) - np.repeat(r, 10)).reshape(K, 10).min(1)

    base = _median_ms(boxes, repeats)
    d_mesh = mesh.capsule_distances(p0, p1, r)
    d_cloud = cloud.capsule_distances(p0, p1, r)
    lines = [
        f"one pose, {n_alpha} α: K = {K} iiwa 14 link capsules; clearance to the ring "
        f"{d_mesh.min():.3f} .. {d_mesh.max():.3f} m, to the wall {d_cloud.min():.3f} .. "
        f"{d_cloud.max():.3f} m; median of {repeats}",
        "",
        "| obstacle | ms per call | × 10 boxes |",
        "|---|---|---|",
        f"| 10 boxes, closed form | {base:.2f} | 1.0 |",
    ]
    for label, geometry, cutoff in [
        (f"ring mesh, {mesh.n_triangles} triangles, solid", mesh, None),
        (f"ring mesh, {mesh.n_triangles} triangles, cutoff 0.05 m", mesh, 0.05),
        (f"wall cloud, {len(cloud)} points", cloud, None),
        (f"wall cloud, {len(cloud)} points, cutoff 0.05 m", cloud, 0.05),
    ]:
        ms = _median_ms(lambda g=geometry, c=cutoff: g.capsule_distances(p0, p1, r, c), repeats)
        lines.append(f"| {label} | {ms:.2f} | {ms / base:.1f} |")
    return "\n".join(lines)


def main() -> int:  # pragma: no cover - manual entry point until the CLI wires it
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_arguments(parser)
    return run(parser.parse_args())


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
