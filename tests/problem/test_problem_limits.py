"""Issue 19, items 6, 7, 11 and 12 (CSV numbers): a small file cannot ask for unbounded work,
data files stay inside the problem's folder, and no error message repeats foreign content."""

from __future__ import annotations

import json
import os
import textwrap
import threading
import time
from pathlib import Path

import pytest

import resolver as rs
from resolver.problem import tasks
from resolver.problem.fields import ProblemError, show_value
from resolver.problem.limits import Limits
from resolver.problem.load import load_problem

HEAD = """\
schema_version: 1
name: t
description: limits
arm: {preset: iiwa14}
"""
LINE = """\
task:
  line:
    start: {position: [0.5, -0.2, 0.4], rpy_deg: [180, 0, 0]}
    end: {position: [0.5, 0.2, 0.4], rpy_deg: [180, 0, 0]}
    duration: 2.0
    samples: %s
"""
CSV_TASK = """\
task:
  csv: {file: %s}
"""
CSV_TEXT = "t,x,y,z,qw,qx,qy,qz\n" + "".join(
    f"{0.1 * k},0.5,{-0.2 + 0.01 * k},0.4,0,1,0,0\n" for k in range(10)
)


def write(folder: Path, text: str, name: str = "p.yaml") -> Path:
    path = folder / name
    path.write_text(text)
    return path


def quickly(fn, seconds: float = 20.0):
    """Run fn in a thread; fail (not hang) if it takes longer than ``seconds``."""
    out: dict = {}

    def run():
        try:
            out["value"] = fn()
        except BaseException as exc:
            out["error"] = exc

    worker = threading.Thread(target=run, daemon=True)
    worker.start()
    worker.join(seconds)
    assert not worker.is_alive(), f"still running after {seconds} s"
    if "error" in out:
        raise out["error"]
    return out["value"]


def problem_error(path: Path, limits: Limits | None = None) -> str:
    args = () if limits is None else (limits,)
    with pytest.raises(ProblemError) as info:
        quickly(lambda: load_problem(path, *args))
    return str(info.value)


# ---------------------------------------------------------------- item 6


def test_an_alias_bomb_is_refused_before_it_is_built(tmp_path):
    bomb = "".join(f"l{k}: &l{k} [{', '.join([f'*l{k - 1}'] * 9)}]\n" for k in range(1, 10))
    text = "x: &l0 [lol]\n" + bomb
    assert len(text) < 1200
    body = textwrap.indent(text, "  ")
    path = write(tmp_path, HEAD.replace("description: limits", "description:\n" + body) + LINE % 10)
    started = time.perf_counter()
    message = problem_error(path)
    assert "Limits.nodes" in message
    assert len(message) < 400
    assert time.perf_counter() - started < 10.0


def test_a_recursive_alias_is_refused(tmp_path):
    path = write(tmp_path, HEAD + "extra: &a [*a]\n" + LINE % 10)
    assert "recursive alias" in problem_error(path)


@pytest.mark.parametrize("suffix", [".yaml", ".json"])
@pytest.mark.slow
def test_deep_nesting_is_refused(tmp_path, suffix):
    depth = 100_000
    text = "[" * depth + "]" * depth
    if suffix == ".json":
        text = '{"schema_version": 1, "name": ' + text + "}"
    path = write(tmp_path, text, "p" + suffix)
    message = problem_error(path)
    assert "nested" in message


@pytest.mark.parametrize("samples", ["50000000", str(2**63), str(10**400)])
def test_huge_sample_counts_are_refused_before_allocating(tmp_path, samples):
    path = write(tmp_path, HEAD + LINE % samples)
    message = problem_error(path)
    assert "task.line.samples" in message and "Limits.waypoints" in message
    assert len(message) < 300


def test_a_via_point_typo_is_refused_before_allocating(tmp_path):
    text = HEAD + textwrap.dedent(
        """\
        task:
          via:
            speed: 0.1
            dt: 0.004
            points:
              - {position: [0.5, -0.2, 0.4], rpy_deg: [180, 0, 0]}
              - {position: [550000.0, 0.2, 0.4], rpy_deg: [180, 0, 0]}
        """
    )
    message = problem_error(write(tmp_path, text))
    assert "task.via.points" in message and "Limits.waypoints" in message


def test_a_tiny_dt_is_refused(tmp_path):
    text = HEAD + textwrap.dedent(
        """\
        task:
          via:
            speed: 0.1
            dt: 1.0e-7
            points:
              - {position: [0.5, -0.2, 0.4], rpy_deg: [180, 0, 0]}
              - {position: [0.5, 0.2, 0.4], rpy_deg: [180, 0, 0]}
        """
    )
    assert "Limits.waypoints" in problem_error(write(tmp_path, text))


def test_limits_are_configurable(tmp_path):
    path = write(tmp_path, HEAD + LINE % 500)
    assert len(load_problem(path).times) == 500
    assert "Limits.waypoints" in problem_error(path, Limits(waypoints=100))
    assert "Limits.file_bytes" in problem_error(path, Limits(file_bytes=100))
    scene = "scene:\n" + "".join(
        f"  - {{type: sphere, name: s{k}, radius: 0.01, center: [2, {k}, 0]}}\n" for k in range(5)
    )
    path = write(tmp_path, HEAD + scene + LINE % 10)
    assert "Limits.obstacles" in problem_error(path, Limits(obstacles=4))
    with pytest.raises(rs.InvalidInput, match=r"Limits\.waypoints"):
        Limits(waypoints=0)
    with pytest.raises(rs.InvalidInput, match=r"Limits\.data_outside"):
        Limits(data_outside="yes")


def test_mesh_sizes_are_bounded(tmp_path):
    faces = "".join("      - [0, 1, 2]\n" for _ in range(20))
    scene = (
        "scene:\n  - type: mesh\n    name: m\n    vertices: [[0, 0, 0], [1, 0, 0], [0, 1, 0]]\n"
        "    faces:\n" + faces
    )
    path = write(tmp_path, HEAD + scene + LINE % 10)
    message = problem_error(path, Limits(triangles=10))
    assert "scene[0].faces" in message and "Limits.triangles" in message


@pytest.mark.slow
def test_a_huge_value_in_a_message_is_cut(tmp_path):
    path = write(tmp_path, HEAD + "task: {line: " + json.dumps(["x" * 10**5] * 20) + "}\n")
    message = problem_error(path)
    assert len(message) < 2000
    assert show_value(list(range(10**6))).endswith("...")
    assert len(show_value(10**100_000)) < 60


# ---------------------------------------------------------------- item 7


@pytest.fixture
def csv_folder(tmp_path):
    inner = tmp_path / "problem"
    inner.mkdir()
    (inner / "data").mkdir()
    (inner / "data" / "path.csv").write_text(CSV_TEXT)
    (tmp_path / "secret.csv").write_text("SECRET-FIRST-LINE\nroot:x:0:0\n")
    return inner


def test_a_relative_csv_inside_the_folder_loads(csv_folder):
    path = write(csv_folder, HEAD + CSV_TASK % "data/path.csv")
    assert len(load_problem(path).times) == 10


@pytest.mark.parametrize("name", ["../secret.csv", "data/../../secret.csv", "ABSOLUTE"])
def test_csv_files_outside_the_folder_are_refused(csv_folder, name):
    name = str(csv_folder.parent / "secret.csv") if name == "ABSOLUTE" else name
    path = write(csv_folder, HEAD + CSV_TASK % json.dumps(name))
    message = problem_error(path)
    assert ("task.csv.file" in message and "outside" in message) or "absolute" in message
    assert "SECRET" not in message and "root:x" not in message


def test_a_symlink_leading_out_is_refused_and_allowed_on_request(csv_folder):
    (csv_folder / "link.csv").symlink_to(csv_folder.parent / "secret.csv")
    path = write(csv_folder, HEAD + CSV_TASK % "link.csv")
    message = problem_error(path)
    assert "outside" in message and "SECRET" not in message
    # Allowed: the header is still wrong, and its content is still not echoed.
    message = problem_error(path, Limits(data_outside=True))
    assert "task.csv.columns" in message and "SECRET" not in message


def test_non_regular_files_are_refused_without_hanging(csv_folder):
    os.mkfifo(csv_folder / "fifo.csv")
    path = write(csv_folder, HEAD + CSV_TASK % "fifo.csv")
    assert "not a regular file" in problem_error(path)
    (csv_folder / "zero.csv").symlink_to("/dev/zero")
    path = write(csv_folder, HEAD + CSV_TASK % "zero.csv")
    assert "not a regular file" in problem_error(path, Limits(data_outside=True))


def test_a_problem_file_that_is_a_device_or_fifo_is_refused(tmp_path):
    os.mkfifo(tmp_path / "p.yaml")
    assert "not a regular file" in problem_error(tmp_path / "p.yaml")
    assert "not a regular file" in problem_error(Path("/dev/zero"))


def test_a_header_mismatch_does_not_echo_the_file(tmp_path):
    (tmp_path / "h.csv").write_text("password=hunter2,b\n1,2\n")
    with pytest.raises(rs.InvalidInput) as info:
        tasks.read_csv(tmp_path / "h.csv")
    assert "hunter2" not in str(info.value)
    (tmp_path / "r.csv").write_text("t,x,y,z,qw,qx,qy,qz\n0,0.5,0,0.4,1,0,0,hunter2\n")
    with pytest.raises(rs.InvalidInput, match="column qz") as info:
        tasks.read_csv(tmp_path / "r.csv")
    assert "hunter2" not in str(info.value)


@pytest.mark.parametrize("cell", ["0.2_44", "1_0", "inf", "nan", "0x10", " ", "1e", "--1"])
def test_csv_numbers_must_be_plain_decimals(tmp_path, cell):
    (tmp_path / "n.csv").write_text(f"t,x,y,z,qw,qx,qy,qz\n0,{cell},0,0.4,1,0,0,0\n")
    with pytest.raises(rs.InvalidInput, match="line 2"):
        tasks.read_csv(tmp_path / "n.csv")


def test_csv_row_count_is_bounded(tmp_path):
    (tmp_path / "c.csv").write_text(CSV_TEXT)
    with pytest.raises(rs.InvalidInput, match=r"Limits\.waypoints"):
        tasks.read_csv(tmp_path / "c.csv", limits=Limits(waypoints=5))
    with pytest.raises(rs.InvalidInput, match=r"Limits\.data_bytes"):
        tasks.read_csv(tmp_path / "c.csv", limits=Limits(data_bytes=50))


# ---------------------------------------------------------------- item 11


@pytest.mark.slow
def test_a_scene_of_many_obstacles_is_built_in_linear_time():
    # names.count made this O(n²): 100,000 spheres took 449 s. Duplicates are still found.
    spheres = [rs.Sphere(0.01, [2.0, 0.001 * k, 0.0], name=f"s{k}") for k in range(100_000)]
    scene = quickly(lambda: rs.Scene(spheres), 60.0)
    assert len(scene) == 100_000
    with pytest.raises(rs.InvalidInput, match="s7"):
        rs.Scene([*spheres[:10], rs.Sphere(0.01, [2, 0, 0], name="s7")])
