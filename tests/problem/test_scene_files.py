"""Problem files with mesh and point-cloud obstacles read from files beside them."""

from __future__ import annotations

import os
import textwrap
from pathlib import Path

import numpy as np
import pytest
import trimesh
import yaml

import resolver as rs
from resolver.problem.fields import ProblemError
from resolver.problem.load import load_problem

TASK = {
    "line": {
        "start": {"position": [0.5, 0.0, 0.5], "rpy_deg": [180, 0, 0]},
        "end": {"position": [0.5, 0.1, 0.5], "rpy_deg": [180, 0, 0]},
        "speed": 0.1,
        "samples": 5,
    }
}


def _problem(folder: Path, obstacle: dict) -> Path:
    data = {
        "schema_version": 1,
        "name": "files",
        "description": "obstacles from files",
        "arm": {"preset": "iiwa14"},
        "scene": [obstacle],
        "task": TASK,
    }
    path = folder / "problem.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def _box_stl(path: Path, size=(200.0, 200.0, 200.0)) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    trimesh.creation.box(size).export(path)


def _errors(path: Path) -> str:
    with pytest.raises(ProblemError) as info:
        load_problem(path)
    return str(info.value)


def test_mesh_file_relative_to_the_problem_with_scale_and_pose(tmp_path):
    _box_stl(tmp_path / "parts" / "block.stl")
    path = _problem(
        tmp_path,
        {
            "type": "mesh",
            "name": "block",
            "file": "parts/block.stl",
            "scale": 0.001,
            "pose": {"position": [0.6, 0.3, 0.2], "rpy_deg": [0, 0, 0]},
        },
    )
    mesh = load_problem(path).scene.obstacle("block")
    assert isinstance(mesh, rs.Mesh) and mesh.solid and not mesh.convex
    ref = rs.Box([0.2, 0.2, 0.2], np.array(load_problem(path).scene.obstacle("block").pose))
    p0, p1 = np.array([[0.6, 0.3, 0.5]]), np.array([[0.9, 0.3, 0.5]])
    d_mesh = mesh.capsule_distances(p0, p1, 0.0, None)[0]
    # STL stores float32: the box the file holds is the reference to rounding of float32.
    assert abs(d_mesh - ref.segment_distance(p0, p1)[0][0]) <= 1e-6


def test_point_cloud_file(tmp_path):
    np.save(tmp_path / "scan.npy", np.array([[0.6, 0.3, 0.2], [0.6, 0.35, 0.2]]))
    path = _problem(
        tmp_path, {"type": "point_cloud", "name": "scan", "file": "scan.npy", "radius": 0.01}
    )
    cloud = load_problem(path).scene.obstacle("scan")
    assert isinstance(cloud, rs.PointCloud) and len(cloud) == 2


@pytest.mark.parametrize("kind", ["mesh", "point_cloud"])
def test_files_outside_the_problem_folder_are_refused(tmp_path, kind):
    inner = tmp_path / "problems"
    inner.mkdir()
    outside = tmp_path / ("secret.stl" if kind == "mesh" else "secret.npy")
    if kind == "mesh":
        _box_stl(outside)
    else:
        np.save(outside, np.zeros((3, 3)))
    extra = {"radius": 0.01} if kind == "point_cloud" else {}
    cases = {
        str(outside): "absolute path",
        f"../{outside.name}": "leads out of the problem file's folder",
    }
    link = inner / ("link" + outside.suffix)
    os.symlink(outside, link)
    cases[link.name] = "leads out of the problem file's folder"
    (inner / "folder.stl").mkdir()
    cases["folder.stl"] = "not a regular file"
    cases["missing" + outside.suffix] = "not found"
    for name, expected in cases.items():
        path = _problem(inner, {"type": kind, "name": "x", "file": name, **extra})
        message = _errors(path)
        assert "scene[0]" in message and expected in message and name in message, message


def test_size_limits_are_configurable(tmp_path):
    _box_stl(tmp_path / "block.stl")  # 12 triangles
    path = _problem(
        tmp_path, {"type": "mesh", "name": "b", "file": "block.stl", "max_triangles": 10}
    )
    assert "more than" in _errors(path) and "10" in _errors(path)
    np.save(tmp_path / "scan.npy", np.zeros((20, 3)))
    obstacle = {"type": "point_cloud", "name": "s", "file": "scan.npy", "radius": 0.0}
    path = _problem(tmp_path, {**obstacle, "max_points": 19})
    assert "20 points, more than the limit of 19" in _errors(path)
    path = _problem(tmp_path, {**obstacle, "max_points": 20})
    assert len(load_problem(path).scene.obstacle("s")) == 20


def test_mesh_needs_one_source_and_solid_needs_a_closed_mesh(tmp_path):
    box = trimesh.creation.box([0.2, 0.2, 0.2])
    trimesh.Trimesh(box.vertices, box.faces[:-2]).export(tmp_path / "open.stl")
    path = _problem(tmp_path, {"type": "mesh", "name": "lid", "file": "open.stl", "solid": True})
    assert "watertight" in _errors(path)
    inline = {"vertices": box.vertices.tolist(), "faces": box.faces.tolist()}
    path = _problem(tmp_path, {"type": "mesh", "name": "m", "file": "open.stl", **inline})
    assert "exactly one of vertices, file" in _errors(path)
    path = _problem(tmp_path, {"type": "mesh", "name": "m", "file": "open.stl", "scale": -1})
    assert "scale" in _errors(path)


def test_a_bad_file_names_the_file(tmp_path):
    (tmp_path / "junk.stl").write_text(textwrap.dedent("not a mesh at all\n"))
    path = _problem(tmp_path, {"type": "mesh", "name": "m", "file": "junk.stl"})
    assert "junk.stl" in _errors(path)
