"""Point-cloud capsule distances against brute force over every point, and cloud files."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

import resolver as rs
from resolver.scene.point_cloud import PointCloudGeometry, load_point_cloud


def _brute(p0, p1, r, points, rho):
    """min over all points of |segment − point| − r − ρ, by projection onto each segment."""
    out = np.empty(len(p0))
    for k in range(len(p0)):
        d = p1[k] - p0[k]
        dd = d @ d
        t = np.zeros(len(points)) if dd == 0.0 else np.clip((points - p0[k]) @ d / dd, 0, 1)
        out[k] = np.linalg.norm(points - (p0[k] + t[:, None] * d), axis=1).min()
    return out - r - rho


def _scan(rng, n):
    """A wavy 0.8 m x 0.8 m surface scan and a blob of points above it."""
    xy = rng.uniform(-0.4, 0.4, (n, 2))
    z = 0.5 + 0.05 * np.sin(8 * xy[:, 0]) * np.cos(6 * xy[:, 1])
    surface = np.column_stack([xy[:, 0] + 0.5, xy[:, 1], z])
    blob = rng.normal([0.5, 0.0, 0.8], 0.05, (n // 10, 3))
    return np.vstack([surface, blob])


def _capsules(rng, K):
    p0 = rng.uniform([0.0, -0.6, 0.2], [1.0, 0.6, 1.0], (K, 3))
    p1 = p0 + rng.normal(size=(K, 3)) * 0.2
    p1[:10] = p0[:10]  # spheres
    return p0, p1, rng.uniform(0.0, 0.1, K)


@pytest.mark.parametrize("n", [1, 7, 3000, 100_000])
def test_distances_match_brute_force(n):
    rng = np.random.default_rng(n)
    points = _scan(rng, n) if n > 10 else rng.uniform(0.3, 0.7, (n, 3))
    cloud = PointCloudGeometry(points, 0.004)
    p0, p1, r = _capsules(rng, 40 if n == 100_000 else 300)
    d = cloud.capsule_distances(p0, p1, r)
    ref = _brute(p0, p1, r, points, 0.004)
    np.testing.assert_allclose(d, ref, atol=1e-12, rtol=0.0)
    if n > 10:
        assert (ref < 0.0).sum() >= 3 and (ref > 0.05).sum() >= 3  # both regimes were tried


def test_cutoff_gives_lower_bounds_above_it_and_exact_values_below():
    rng = np.random.default_rng(9)
    points = _scan(rng, 5000)
    cloud = PointCloudGeometry(points, 0.0)
    p0, p1, r = _capsules(rng, 400)
    ref = _brute(p0, p1, r, points, 0.0)
    cut = cloud.capsule_distances(p0, p1, r, cutoff=0.08)
    low = ref <= 0.08
    np.testing.assert_allclose(cut[low], ref[low], atol=1e-12, rtol=0.0)
    assert (cut[~low] > 0.08).all() and (cut[~low] <= ref[~low] + 1e-12).all()
    assert (np.abs(cut - ref) > 1e-9).any()  # some capsules were bounded, not computed


def test_pose_places_the_points():
    rng = np.random.default_rng(10)
    points = rng.normal(size=(500, 3)) * 0.2
    T = np.eye(4)
    T[:3, :3] = Rotation.from_rotvec([0.3, -0.2, 0.9]).as_matrix()
    T[:3, 3] = [0.4, -0.1, 0.6]
    cloud = PointCloudGeometry(points, 0.01, pose=T)
    np.testing.assert_allclose(cloud.points, points @ T[:3, :3].T + T[:3, 3])
    p0, p1, r = _capsules(rng, 50)
    np.testing.assert_allclose(
        cloud.capsule_distances(p0, p1, r), _brute(p0, p1, r, cloud.points, 0.01), atol=1e-12
    )


def test_npy_and_ply_files_load(tmp_path):
    rng = np.random.default_rng(11)
    points = rng.uniform(-1, 1, (200, 3))
    np.save(tmp_path / "scan.npy", points)
    trimesh.PointCloud(points).export(tmp_path / "scan.ply")
    a = load_point_cloud(tmp_path / "scan.npy", radius=0.01)
    b = load_point_cloud(str(tmp_path / "scan.ply"), radius=0.01)
    np.testing.assert_array_equal(a.points, points)
    np.testing.assert_allclose(b.points, points, atol=1e-6)  # PLY may store float32
    assert len(a) == 200 and a.name == "scan.npy"


def test_bad_cloud_files_name_the_file(tmp_path):
    with pytest.raises(rs.InvalidInput, match=r"missing\.npy: point cloud file not found"):
        load_point_cloud(tmp_path / "missing.npy", 0.01)
    (tmp_path / "scan.txt").write_text("1 2 3\n")
    with pytest.raises(rs.InvalidInput, match=r"scan\.txt: expected a point cloud file"):
        load_point_cloud(tmp_path / "scan.txt", 0.01)
    (tmp_path / "junk.npy").write_bytes(b"not an array")
    with pytest.raises(rs.InvalidInput, match=r"junk\.npy: not a readable \.npy"):
        load_point_cloud(tmp_path / "junk.npy", 0.01)
    (tmp_path / "junk.ply").write_bytes(b"\x00\x01garbage")
    with pytest.raises(rs.InvalidInput, match=r"junk\.ply: "):
        load_point_cloud(tmp_path / "junk.ply", 0.01)
    np.save(tmp_path / "empty.npy", np.zeros((0, 3)))
    with pytest.raises(rs.InvalidInput, match=r"empty\.npy: the point cloud is empty"):
        load_point_cloud(tmp_path / "empty.npy", 0.01)
    np.save(tmp_path / "flat.npy", np.zeros((5, 2)))
    with pytest.raises(rs.InvalidInput, match=r"flat\.npy: expected points of shape \(P, 3\)"):
        load_point_cloud(tmp_path / "flat.npy", 0.01)
    bad = np.zeros((5, 3))
    bad[3, 1] = np.nan
    np.save(tmp_path / "nan.npy", bad)
    with pytest.raises(rs.InvalidInput, match=r"nan\.npy: .*1 points are not finite, first row 3"):
        load_point_cloud(tmp_path / "nan.npy", 0.01)
    np.save(tmp_path / "big.npy", np.zeros((50, 3)))
    with pytest.raises(rs.InvalidInput, match=r"big\.npy: 50 points, more than the limit of 10"):
        load_point_cloud(tmp_path / "big.npy", 0.01, max_points=10)


@pytest.mark.parametrize(
    ("points", "radius", "match"),
    [
        (np.zeros((0, 3)), 0.01, r"scan\.points: expected at least one point"),
        (np.zeros((4, 2)), 0.01, r"scan\.points: expected at least one point"),
        ("abc", 0.01, r"scan\.points: expected a numeric"),
        (np.zeros((4, 3)), -0.01, r"scan\.radius: expected a radius in m, ≥ 0, got -0\.01"),
        (np.zeros((4, 3)), float("nan"), r"scan\.radius"),
        (np.zeros((4, 3)), "1", r"scan\.radius"),
    ],
)
def test_bad_clouds_raise_invalid_input(points, radius, match):
    with pytest.raises(rs.InvalidInput, match=match):
        PointCloudGeometry(points, radius, name="scan")


def test_bad_capsules_raise_invalid_input():
    cloud = PointCloudGeometry(np.zeros((3, 3)), 0.0, name="scan")
    with pytest.raises(rs.InvalidInput, match=r"scan: expected capsule ends"):
        cloud.capsule_distances(np.zeros((2, 3)), np.zeros((2, 2)), 0.1)
    with pytest.raises(rs.InvalidInput, match=r"scan: capsule radii"):
        cloud.capsule_distances(np.zeros((1, 3)), np.zeros((1, 3)), -1.0)
    assert cloud.capsule_distances(np.zeros((0, 3)), np.zeros((0, 3)), 0.1).shape == (0,)


def test_closest_points_are_witnesses_of_the_distance():
    rng = np.random.default_rng(12)
    points = _scan(rng, 2000)
    cloud = PointCloudGeometry(points, 0.004)
    p0, p1, r = _capsules(rng, 30)
    d, on_capsule, on_cloud = cloud.closest_points(p0, p1, r)
    np.testing.assert_array_equal(d, cloud.capsule_distances(p0, p1, r))
    clear = d > 0.0
    assert clear.sum() > 10
    np.testing.assert_allclose(
        np.linalg.norm(on_capsule - on_cloud, axis=1)[clear], d[clear], atol=1e-12
    )
    # The cloud witness is on some point's sphere.
    gap = np.linalg.norm(on_cloud[:, None, :] - points[None], axis=2).min(axis=1)
    np.testing.assert_allclose(gap[clear], 0.004, atol=1e-12)
