"""Mesh files (STL, OBJ, PLY) written with trimesh into tmp_path, read back as obstacles."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

import resolver as rs
from resolver.scene.distance import segment_box
from resolver.scene.mesh_file import load_mesh, read_mesh

HALF = np.array([0.2, 0.1, 0.3])


def _box_file(tmp_path, suffix, scale=1.0):
    mesh = trimesh.creation.box(extents=2.0 * HALF * scale)
    path = tmp_path / f"fixture{suffix}"
    mesh.export(path)
    return path


@pytest.mark.parametrize("suffix", [".stl", ".obj", ".ply"])
def test_box_files_give_the_closed_form_distances(tmp_path, suffix):
    mesh = load_mesh(_box_file(tmp_path, suffix))
    assert mesh.watertight and mesh.kind == "solid" and mesh.n_triangles == 12
    assert mesh.name == f"fixture{suffix}"
    rng = np.random.default_rng(1)
    p0 = rng.uniform(-0.6, 0.6, (500, 3))
    p1 = p0 + rng.normal(size=(500, 3)) * 0.2
    # STL and PLY store float32: compare with the box the file holds, not the one written.
    half = np.abs(mesh.vertices).max(axis=0)
    np.testing.assert_allclose(half, HALF, atol=1e-7)
    exact = segment_box(p0, p1, half)[0] - 0.05
    d = mesh.capsule_distances(p0, p1, 0.05)
    clear = exact > 0.0
    assert np.abs(d - exact)[clear].max() <= 1e-9
    assert (d[~clear] <= 0.0).all()


def test_scale_and_pose(tmp_path):
    path = _box_file(tmp_path, ".stl", scale=1000.0)  # a file in mm
    T = np.eye(4)
    T[:3, 3] = [1.0, 0.0, 0.5]
    mesh = load_mesh(path, pose=T, scale=0.001, convex=True)
    assert mesh.kind == "convex"
    np.testing.assert_allclose(np.abs(mesh.vertices).max(axis=0), HALF, atol=1e-6)
    p = np.array([[1.0, 0.0, 0.5 + 0.3 + 0.2]])  # 0.2 m above the top face
    assert mesh.capsule_distances(p, p, 0.05)[0] == pytest.approx(0.15, abs=1e-6)
    v, f = read_mesh(path, scale=0.001)
    assert v.shape[1] == 3 and f.shape == (12, 3)


def test_open_mesh_file_is_a_surface_and_cannot_be_solid(tmp_path):
    mesh = trimesh.creation.box(extents=2.0 * HALF)
    open_mesh = trimesh.Trimesh(mesh.vertices, mesh.faces[2:], process=False)
    path = tmp_path / "shell.stl"
    open_mesh.export(path)
    assert load_mesh(path).kind == "surface"
    with pytest.raises(rs.InvalidInput, match=r"shell\.stl: shell\.stl\.solid: solid=True needs"):
        load_mesh(path, solid=True)


def test_bad_mesh_files_name_the_file(tmp_path):
    with pytest.raises(rs.InvalidInput, match=r"nothing\.stl: mesh file not found"):
        load_mesh(tmp_path / "nothing.stl")
    (tmp_path / "part.step").write_text("ISO-10303-21;")
    with pytest.raises(rs.InvalidInput, match=r"part\.step: expected a mesh file \.stl"):
        load_mesh(tmp_path / "part.step")
    (tmp_path / "empty.stl").write_bytes(b"")
    with pytest.raises(rs.InvalidInput, match=r"empty\.stl: the file is empty"):
        load_mesh(tmp_path / "empty.stl")
    (tmp_path / "junk.obj").write_text("this is not a mesh\n")
    with pytest.raises(rs.InvalidInput, match=r"junk\.obj: "):
        load_mesh(tmp_path / "junk.obj")
    (tmp_path / "junk.stl").write_bytes(b"\x01\x02\x03 definitely not an STL")
    with pytest.raises(rs.InvalidInput, match=r"junk\.stl: "):
        load_mesh(tmp_path / "junk.stl")
    trimesh.PointCloud(np.random.default_rng(0).normal(size=(20, 3))).export(tmp_path / "pts.ply")
    with pytest.raises(rs.InvalidInput, match=r"pts\.ply: the file holds no triangles"):
        load_mesh(tmp_path / "pts.ply")
    (tmp_path / "nan.obj").write_text("v 0 0 0\nv 1 0 0\nv nan 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\n")
    with pytest.raises(rs.InvalidInput, match=r"nan\.obj: 1 vertices are not finite"):
        load_mesh(tmp_path / "nan.obj")
    big = trimesh.creation.icosphere(subdivisions=3)  # 1,280 triangles
    big.export(tmp_path / "big.stl")
    with pytest.raises(rs.InvalidInput, match=r"big\.stl: 1280 triangles, more than the limit"):
        load_mesh(tmp_path / "big.stl", max_triangles=1000)
    with pytest.raises(rs.InvalidInput, match=r"scale: expected a positive finite factor"):
        load_mesh(tmp_path / "big.stl", scale=-1.0)
