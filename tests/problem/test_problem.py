"""Tests of resolver.problem and resolver.tasks: problem files, pose forms, path generators and
the error messages for malformed files.

Poses are checked against rotations written out here from their textbook formulas (elementary
rotation matrices, the quaternion-to-matrix formula, Rodrigues' formula), not against scipy.
"""

from __future__ import annotations

import copy
import json
import math
import textwrap
from pathlib import Path

import numpy as np
import pytest
import yaml

import resolver as rs
from resolver.problem import tasks
from resolver.problem.fields import ProblemError
from resolver.problem.load import Expectation, Problem, load_problem, parse_problem

DOWN = [180, 0, 0]


def rot_x(deg: float) -> np.ndarray:
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def rot_y(deg: float) -> np.ndarray:
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rot_z(deg: float) -> np.ndarray:
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def rot_axis(axis, angle: float) -> np.ndarray:
    """Rodrigues' formula: rotation by ``angle`` rad about the unit vector ``axis``."""
    k = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K


def quat_matrix(w: float, x: float, y: float, z: float) -> np.ndarray:
    """The textbook rotation matrix of the unit quaternion w + xi + yj + zk."""
    n = math.sqrt(w * w + x * x + y * y + z * z)
    w, x, y, z = w / n, x / n, y / n, z / n
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def homogeneous(R: np.ndarray, p) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = p
    return T


def pose(position, rpy=DOWN) -> dict:
    return {"position": list(position), "rpy_deg": list(rpy)}


def base_problem() -> dict:
    """A small valid problem: a 3-pose waypoint task in front of an iiwa 14."""
    return {
        "schema_version": 1,
        "name": "unit",
        "description": "A small valid problem for the tests.",
        "arm": {"preset": "iiwa14"},
        "scene": [{"type": "sphere", "name": "ball", "radius": 0.05, "center": [0.3, 0.6, 0.9]}],
        "task": {
            "waypoints": [
                {"t": 0.0, **pose([0.5, -0.05, 0.4])},
                {"t": 0.5, **pose([0.5, 0.0, 0.4])},
                {"t": 1.0, **pose([0.5, 0.05, 0.4])},
            ]
        },
    }


def line_problem(**line) -> dict:
    data = base_problem()
    spec = {"start": pose([0.5, -0.1, 0.4]), "end": pose([0.5, 0.1, 0.4]), "samples": 5}
    spec.update(line)
    data["task"] = {"line": spec}
    return data


def errors_of(data: dict, base_dir: str | Path = ".") -> str:
    with pytest.raises(ProblemError) as info:
        parse_problem(data, base_dir)
    return str(info.value)


# ---------------------------------------------------------------- pose forms


def test_every_pose_form_gives_the_independent_matrix():
    p = [0.45, -0.12, 0.38]
    R = rot_z(30) @ rot_y(-20) @ rot_x(150)  # fixed-axis roll 150, pitch -20, yaw 30
    # The same rotation as a quaternion, from the trace formula (w is large here).
    w = 0.5 * math.sqrt(1 + np.trace(R))
    x, y, z = (
        (R[2, 1] - R[1, 2]) / (4 * w),
        (R[0, 2] - R[2, 0]) / (4 * w),
        (R[1, 0] - R[0, 1]) / (4 * w),
    )
    assert np.allclose(quat_matrix(w, x, y, z), R, atol=1e-14)
    expected = homogeneous(R, p)
    data = base_problem()
    data["task"]["waypoints"] = [
        {"t": 0.0, "matrix": expected.tolist()},
        {"t": 1.0, "position": p, "rpy_deg": [150, -20, 30]},
        {"t": 2.0, "position": p, "quat": [w, x, y, z], "order": "wxyz"},
        {"t": 3.0, "position": p, "quat": [x, y, z, w], "order": "xyzw"},
        # Quaternions are normalised, and q and -q are the same rotation.
        {"t": 4.0, "position": p, "quat": [-2 * w, -2 * x, -2 * y, -2 * z], "order": "wxyz"},
    ]
    problem = parse_problem(data)
    assert problem.poses.shape == (5, 4, 4)
    for T in problem.poses:
        assert np.abs(T - expected).max() < 1e-12
    assert np.array_equal(problem.times, [0, 1, 2, 3, 4])


def test_rpy_is_fixed_axis_roll_pitch_yaw():
    data = base_problem()
    data["task"]["waypoints"][0].update(position=[0.5, 0, 0.4], rpy_deg=[0, 90, 0])
    data["task"]["waypoints"][1].update(rpy_deg=[0, 0, 90])
    data["task"]["waypoints"][2].update(rpy_deg=[90, 90, 0])
    P = parse_problem(data).poses
    assert np.allclose(P[0][:3, 2], [1, 0, 0], atol=1e-15)  # pitch 90: tool z along base x
    assert np.allclose(P[1][:3, 0], [0, 1, 0], atol=1e-15)  # yaw 90: tool x along base y
    # Roll first about x, then pitch about the fixed y: R = Ry(90) Rx(90).
    assert np.allclose(P[2][:3, :3], rot_y(90) @ rot_x(90), atol=1e-15)


def test_pointing_down_is_rpy_180_0_0():
    problem = parse_problem(base_problem())
    assert np.allclose(problem.poses[0][:3, 2], [0, 0, -1], atol=1e-15)


# ---------------------------------------------------------------- generators


def test_line_by_speed_has_the_ends_times_and_speed():
    start = homogeneous(rot_x(180), [0.5, -0.2, 0.3])
    end = homogeneous(rot_x(180) @ rot_z(60), [0.6, 0.2, 0.4])
    P, t = tasks.line(start, end, 21, speed=0.1)
    length = math.dist([0.5, -0.2, 0.3], [0.6, 0.2, 0.4])
    assert P.shape == (21, 4, 4) and t.shape == (21,)
    assert np.array_equal(P[0], start) and np.array_equal(P[-1], end)
    assert t[0] == 0.0 and t[-1] == pytest.approx(length / 0.1, rel=1e-12)
    steps = np.linalg.norm(np.diff(P[:, :3, 3], axis=0), axis=1)
    assert np.allclose(steps / np.diff(t), 0.1, rtol=1e-12)
    # Slerp: halfway is half the relative rotation (about the tool z axis here).
    assert np.allclose(P[10][:3, :3], rot_x(180) @ rot_z(30), atol=1e-12)


def test_line_by_duration_allows_a_pure_rotation():
    start = homogeneous(rot_y(90), [0.5, 0.0, 0.5])
    end = homogeneous(np.eye(3), [0.5, 0.0, 0.5])
    P, t = tasks.line(start, end, 5, duration=4.0)
    assert np.array_equal(t, [0, 1, 2, 3, 4])
    assert np.allclose(P[:, :3, 3], [0.5, 0.0, 0.5])
    for k in range(5):
        assert np.allclose(P[k][:3, :3], rot_y(90 - 22.5 * k), atol=1e-12)
    with pytest.raises(rs.InvalidInput, match="speed: the line has zero length"):
        tasks.line(start, end, 5, speed=0.1)


def test_arc_rotates_position_and_orientation_together():
    center, axis = np.array([0.55, 0.0, 0.3]), np.array([0.0, 0.0, 1.0])
    start = homogeneous(rot_y(20) @ rot_x(180), [0.40, 0.0, 0.30])
    P, t = tasks.arc(start, center, axis, math.radians(300), 61, 30.0)
    assert np.allclose(t, np.linspace(0, 30, 61)) and np.array_equal(P[0], start)
    for k, Tk in enumerate(P):
        turn = rot_axis(axis, math.radians(300) * k / 60)
        assert np.allclose(Tk[:3, 3], center + turn @ (start[:3, 3] - center), atol=1e-12)
        assert np.allclose(Tk[:3, :3], turn @ start[:3, :3], atol=1e-12)
    radius = np.linalg.norm(P[:, :2, 3] - center[:2], axis=1)
    assert np.allclose(radius, 0.15, atol=1e-12)
    # A tilted axis and a negative angle turn the other way about it.
    P2, _ = tasks.arc(start, center, [1, 1, 1], -1.0, 3, 1.0)
    assert np.allclose(P2[-1][:3, :3], rot_axis([1, 1, 1], -1.0) @ start[:3, :3], atol=1e-12)


def test_via_samples_every_corner_at_constant_speed():
    corners = [[0.45, -0.3, 0.15], [0.45, 0.3, 0.15], [0.55, 0.3, 0.15], [0.55, -0.3, 0.15]]
    yaws = [0, 0, 90, 90]
    points = [homogeneous(rot_x(180) @ rot_z(y), c) for c, y in zip(corners, yaws, strict=True)]
    P, t = tasks.via(points, 0.1, samples_per_segment=10)
    assert len(P) == 31
    for k, T in enumerate(points):
        assert np.allclose(P[10 * k], T, atol=1e-12)
    assert np.allclose(t[[10, 20, 30]], [6.0, 7.0, 13.0])
    steps = np.linalg.norm(np.diff(P[:, :3, 3], axis=0), axis=1)
    assert np.allclose(steps / np.diff(t), 0.1)
    assert np.allclose(P[15][:3, :3], rot_x(180) @ rot_z(45), atol=1e-12)  # slerp per segment
    P, t = tasks.via(points, 0.1, dt=0.25)
    assert np.diff(t).max() <= 0.25 + 1e-12
    assert np.isclose(t[-1], 13.0)
    assert min(np.abs(t - 7.0).min(), np.abs(t - 6.0).min()) < 1e-12  # corners kept
    with pytest.raises(rs.InvalidInput, match=r"points\[1\]: has the position of points\[0\]"):
        tasks.via([points[0], points[0]], 0.1, dt=0.1)


def write_csv(path: Path, header: str, rows) -> None:
    path.write_text(
        header + "\n" + "\n".join(",".join(f"{v:.12g}" for v in r) for r in rows) + "\n"
    )


def test_csv_reads_back_in_either_quaternion_order(tmp_path):
    rng = np.random.default_rng(7)
    quats = rng.normal(size=(6, 4))  # w, x, y, z; not normalised on purpose
    positions = rng.uniform(0.3, 0.6, size=(6, 3))
    times = np.cumsum(rng.uniform(0.1, 0.5, size=6))
    expected = [homogeneous(quat_matrix(*q), p) for q, p in zip(quats, positions, strict=True)]
    wxyz = np.column_stack([times, positions, quats])
    xyzw = np.column_stack([times, positions, quats[:, 1:], quats[:, :1]])
    write_csv(tmp_path / "a.csv", "t,x,y,z,qw,qx,qy,qz", wxyz)
    write_csv(tmp_path / "b.csv", "t, x, y, z, qx, qy, qz, qw", xyzw)
    for name, columns in (("a.csv", "t,x,y,z,qw,qx,qy,qz"), ("b.csv", "t,x,y,z,qx,qy,qz,qw")):
        data = base_problem()
        data["task"] = {"csv": {"file": name, "columns": columns}}
        problem = parse_problem(data, tmp_path)
        assert np.allclose(problem.times, times, rtol=1e-11)
        assert np.allclose(problem.poses, expected, atol=1e-10)


def test_csv_errors_name_the_file_and_line(tmp_path):
    write_csv(tmp_path / "p.csv", "t,x,y,z,qw,qx,qy,qz", [[0, 0.5, 0, 0.4, 1, 0, 0, 0]] * 3)
    with pytest.raises(rs.InvalidInput, match="line 3: t = 0 s does not increase"):
        tasks.read_csv(tmp_path / "p.csv")
    with pytest.raises(
        rs.InvalidInput, match=r"columns: the header of p\.csv has them in the order"
    ):
        tasks.read_csv(tmp_path / "p.csv", "t,x,y,z,qx,qy,qz,qw")
    (tmp_path / "q.csv").write_text("t,x,y,z,qw,qx,qy,qz\n0,0.5,0,0.4,1,0,0,zero\n")
    with pytest.raises(rs.InvalidInput, match=r"q\.csv line 2: expected numbers"):
        tasks.read_csv(tmp_path / "q.csv")


# ---------------------------------------------------------------- arm, solve, expect


def test_preset_limit_overrides_in_degrees():
    data = base_problem()
    data["arm"] = {
        "preset": "iiwa14",
        "lower_deg": {6: -90},
        "upper_deg": {"6": 90},  # JSON keys are text
        "velocity_deg_s": [50, 50, 50, 50, 50, 50, 50],
        "acceleration_deg_s2": [200] * 7,
    }
    arm = parse_problem(data).arm
    preset = rs.Arm.iiwa14()
    assert arm.name == "iiwa14" and arm.d_bs == preset.d_bs
    assert np.allclose(arm.lower, np.r_[preset.lower[:5], -math.pi / 2, preset.lower[6]])
    assert np.allclose(arm.upper, np.r_[preset.upper[:5], math.pi / 2, preset.upper[6]])
    assert np.allclose(arm.velocity, np.radians(50))
    assert np.allclose(arm.acceleration, np.radians(200))
    assert arm.collision == preset.collision


def test_custom_arm_with_tool_and_collision_model():
    limits = [150, 110, 150, 110, 150, 110, 160]
    data = base_problem()
    data["arm"] = {
        "name": "lab_arm",
        "d_bs": 0.3,
        "d_se": 0.45,
        "d_ew": 0.38,
        "d_wf": 0.15,
        "signs": [1, 1, 1, -1, 1, 1, 1],
        "lower_deg": [-v for v in limits],
        "upper_deg": limits,
        "velocity_deg_s": [90] * 7,
        "tool": {"position": [0, 0, 0.12], "rpy_deg": [0, 0, 45]},
        "collision": {
            "forearm": 0.07,
            "self_collision": True,
            "tool_capsules": [
                {"name": "gripper", "p0": [0, 0, 0], "p1": [0, 0, 0.1], "radius": 0.03}
            ],
        },
    }
    data["task"]["waypoints"] = [{"t": k, **pose([0.45, 0.1 * k, 0.5])} for k in range(3)]
    arm = parse_problem(data).arm
    tool = homogeneous(rot_z(45), [0, 0, 0.12])
    reference = rs.Arm(
        d_bs=0.3,
        d_se=0.45,
        d_ew=0.38,
        d_wf=0.15,
        signs=[1, 1, 1, -1, 1, 1, 1],
        lower=-np.radians(limits),
        upper=np.radians(limits),
        velocity=np.full(7, math.radians(90)),
        tool=tool,
    )
    q = np.radians([10, 40, -20, -70, 30, 60, 5])
    assert np.abs(arm.fk(q) - reference.fk(q)).max() < 1e-15
    assert arm.name == "lab_arm"
    assert arm.collision.forearm == 0.07 and arm.collision.self_collision
    assert arm.collision.upper_arm == rs.CollisionModel().upper_arm
    assert arm.collision.tool == (rs.ToolCapsule("gripper", (0, 0, 0), (0, 0, 0.1), 0.03),)


def test_every_obstacle_type_builds():
    cube = [[x, y, z] for x in (0, 0.1) for y in (0, 0.1) for z in (0, 0.1)]
    data = base_problem()
    at = {"position": [0.2, -0.6, 0.5], "rpy_deg": [0, 0, 0]}
    data["scene"] = [
        {"type": "sphere", "name": "s", "radius": 0.05, "center": [0.2, 0.6, 0.9]},
        {"type": "box", "name": "b", "size": [0.1, 0.2, 0.3], "pose": at},
        {"type": "capsule", "name": "c", "radius": 0.03, "length": 0.4, "pose": at},
        {"type": "cylinder", "name": "y", "radius": 0.03, "length": 0.4, "pose": at},
        {"type": "plane", "name": "floor", "normal": [0, 0, 1], "offset": -0.2},
        {"type": "mesh", "name": "m", "vertices": cube, "faces": [[0, 1, 2], [1, 3, 2]]},
    ]
    scene = parse_problem(data).scene
    kinds = [(o.kind, o.name) for o in scene.obstacles]
    assert kinds == [
        ("sphere", "s"),
        ("box", "b"),
        ("capsule", "c"),
        ("cylinder", "y"),
        ("plane", "floor"),
        ("mesh", "m"),
    ]
    assert np.allclose(scene.obstacle("b").pose[:3, 3], [0.2, -0.6, 0.5])
    assert scene.obstacle("m").convex


def test_solve_section_maps_to_resolve_arguments():
    data = base_problem()
    data["solve"] = {
        "config": {"shoulder": 1, "elbow": -1, "wrist": 1},
        "solver": "osqp",
        "options": {
            "joint_margin_deg": 2.0,
            "obstacle_margin": 0.03,
            "preference": {"target_alpha_deg": 45},
            "preference_weight": 0.1,
            "centering_weight": 0,
            "max_iterations": 12,
        },
    }
    data["expect"] = {"status": "corridor disconnected", "report_contains": "waypoint"}
    problem = parse_problem(data)
    assert problem.config == rs.Config(1, -1, 1)
    assert problem.solver == "osqp" and problem.q_start is None
    assert problem.options == rs.ResolveOptions(
        joint_margin=math.radians(2.0),
        obstacle_margin=0.03,
        preference=math.radians(45),
        preference_weight=0.1,
        centering_weight=0.0,
        max_iterations=12,
    )
    assert problem.expect == Expectation(rs.Status.CORRIDOR_DISCONNECTED, "waypoint")
    data["solve"] = {"config": 5, "options": {"preference": "elbow_up"}}
    problem = parse_problem(data)
    assert problem.config == rs.Config.from_index(5)
    assert problem.options == rs.ResolveOptions(preference="elbow_up")
    assert problem.expect.status is rs.Status.CORRIDOR_DISCONNECTED
    del data["solve"], data["expect"]
    problem = parse_problem(data)
    assert problem.config == "auto" and problem.options == rs.ResolveOptions()
    assert problem.expect == Expectation(rs.Status.SOLVED, None)


def test_q_start_in_degrees_and_solve(tmp_path):
    arm = rs.Arm.iiwa14()
    q0 = [10.0, 40.0, 0.0, -80.0, 0.0, 60.0, 0.0]
    T0 = arm.fk(np.radians(q0))
    data = line_problem(speed=0.05, samples=20)
    data["task"]["line"]["start"] = {"matrix": T0.tolist()}
    data["task"]["line"]["end"] = pose(T0[:3, 3] + [0, 0.1, 0.05], [180, 0, -170])
    data["solve"] = {"q_start_deg": q0}
    problem = parse_problem(data)
    assert isinstance(problem, Problem)
    assert np.allclose(problem.q_start, np.radians(q0))
    result = problem.solve()
    assert result.ok, result.report
    assert np.allclose(result.q[0], np.radians(q0), atol=1e-9)
    assert problem.expect.unmet(result) == ""
    assert "expected status 'no feasible alpha'" in Expectation(rs.Status.NO_FEASIBLE_ALPHA).unmet(
        result
    )


def test_yaml_and_json_files_load_alike(tmp_path):
    data = line_problem(speed=0.1, samples=7)
    data["arm"]["lower_deg"] = {6: -100}
    (tmp_path / "p.yaml").write_text(yaml.safe_dump(data))
    (tmp_path / "p.json").write_text(json.dumps(data))
    a, b = load_problem(tmp_path / "p.yaml"), load_problem(tmp_path / "p.json")
    assert a.source == tmp_path / "p.yaml" and b.source == tmp_path / "p.json"
    assert np.array_equal(a.poses, b.poses) and np.array_equal(a.times, b.times)
    assert np.array_equal(a.arm.lower, b.arm.lower)


def test_yaml_reads_exponents_without_a_dot_as_numbers(tmp_path):
    text = yaml.safe_dump(line_problem(speed=0.1, samples=7)).replace("speed: 0.1", "speed: 1e-1")
    (tmp_path / "p.yaml").write_text(text + "solve:\n  options: {obstacle_margin: 2e-2}\n")
    problem = load_problem(tmp_path / "p.yaml")
    assert problem.options.obstacle_margin == 0.02
    assert problem.times[-1] == pytest.approx(2.0)


# ---------------------------------------------------------------- malformed problems


def mutate(change):
    def build():
        data = base_problem()
        change(data)
        return data

    return build


def set_key(path: str, value):
    """A change that sets a dotted path (integers index lists) in the problem dict."""

    def change(data):
        *parents, last = path.split(".")
        node = data
        for part in parents:
            node = node[int(part)] if part.isdigit() else node[part]
        node[int(last) if last.isdigit() else last] = value

    return change


def drop_key(path: str):
    def change(data):
        *parents, last = path.split(".")
        node = data
        for part in parents:
            node = node[int(part)] if part.isdigit() else node[part]
        del node[last]

    return change


MALFORMED = {
    "unknown key": (
        set_key("arm.colour", "orange"),
        "arm.colour: unknown key; expected one of preset, name,",
    ),
    "misspelt key": (
        set_key("scene.0.radus", 0.1),
        "scene[0].radus: unknown key; did you mean 'radius'?",
    ),
    "wrong schema_version": (
        set_key("schema_version", 2),
        "schema_version: expected 1 (the only version this library reads), got 2",
    ),
    "missing schema_version": (drop_key("schema_version"), "schema_version: required key"),
    "quat with 3 numbers": (
        set_key("task.waypoints.1", {"t": 0.5, "position": [0.5, 0, 0.4], "quat": [1, 0, 0]}),
        "task.waypoints[1].quat: needs 4 numbers, got 3",
    ),
    "quat without order": (
        set_key("task.waypoints.0", {"t": 0, "position": [0.5, 0, 0.4], "quat": [0, 1, 0, 0]}),
        "task.waypoints[0].order: required with quat: 'wxyz' (scalar first) or 'xyzw'",
    ),
    "bad quaternion order": (
        set_key(
            "task.waypoints.0",
            {"t": 0, "position": [0.5, 0, 0.4], "quat": [0, 1, 0, 0], "order": "wzyx"},
        ),
        "task.waypoints[0].order: expected 'wxyz' or 'xyzw', got \"wzyx\"",
    ),
    "zero quaternion": (
        set_key(
            "task.waypoints.0",
            {"t": 0, "position": [0.5, 0, 0.4], "quat": [0, 0, 0, 0], "order": "wxyz"},
        ),
        "task.waypoints[0].quat: expected a non-zero quaternion",
    ),
    "pose without orientation": (
        set_key("task.waypoints.2", {"t": 1, "position": [0.5, 0, 0.4]}),
        "task.waypoints[2]: expected a pose: matrix; position + quat + order;",
    ),
    "matrix not a rotation": (
        set_key(
            "task.waypoints.0",
            {"t": 0, "matrix": [[1, 0, 0, 0.5], [0, 1, 0, 0], [0, 0, 2, 0.4], [0, 0, 0, 1]]},
        ),
        "task.waypoints[0].matrix: rotation is not orthonormal",
    ),
    "matrix with 3 rows": (
        set_key(
            "task.waypoints.0", {"t": 0, "matrix": [[1, 0, 0, 0.5], [0, 1, 0, 0], [0, 0, 1, 0.4]]}
        ),
        "task.waypoints[0].matrix: needs 4 rows of 4 numbers, got 3 rows",
    ),
    "negative radius": (
        set_key("scene.0.radius", -0.05),
        "scene[0].radius: expected a number > 0, got -0.05",
    ),
    "number as text": (
        set_key("scene.0.radius", "0.05"),
        'scene[0].radius: expected a number, got "0.05"',
    ),
    "missing description": (drop_key("description"), "description: required key is missing"),
    "empty description": (set_key("description", ""), "description: expected non-empty text"),
    "unknown preset": (
        set_key("arm.preset", "iiwa15"),
        "arm.preset: expected 'iiwa14' or 'iiwa7', got \"iiwa15\"",
    ),
    "non-increasing waypoint times": (
        set_key("task.waypoints.2.t", 0.5),
        "task.waypoints[2].t: times must increase: got 0.5 s after 0.5 s at waypoint 1",
    ),
    "bad obstacle type": (
        set_key("scene.0.type", "cone"),
        "scene[0].type: expected one of 'sphere', 'box', 'capsule', 'cylinder', 'plane', 'mesh', "
        "'point_cloud', got 'cone'",
    ),
    "obstacle without type": (drop_key("scene.0.type"), "scene[0].type: required key is missing"),
    "repeated obstacle name": (
        lambda d: d["scene"].append(dict(d["scene"][0])),
        "scene[1].name: 'ball' is already scene[0]'s name",
    ),
    "bad config value": (
        set_key("solve", {"config": 8}),
        "solve.config: expected 'auto', an index 0..7 or {shoulder: ±1, elbow: ±1, wrist: ±1}, "
        "got 8",
    ),
    "bad preference": (
        set_key("solve", {"options": {"preference": "elbow_down"}}),
        "solve.options.preference: expected 'smooth', 'elbow_up' or {target_alpha_deg: <degrees>}",
    ),
    "bad solver": (
        set_key("solve", {"solver": "ipopt"}),
        "solve.solver: expected 'osqp', got \"ipopt\"",
    ),
    "bad expected status": (
        set_key("expect", {"status": "fine"}),
        "expect.status: expected one of 'solved', 'unreachable',",
    ),
    "lower limit above upper": (
        set_key("arm.upper_deg", {6: -130}),
        "arm.upper_deg: joint 6 needs lower < upper, got lower -120° and upper -130°",
    ),
    "joint number out of range": (
        set_key("arm.lower_deg", {8: -90}),
        "arm.lower_deg: expected joint numbers 1..7",
    ),
    "custom arm without a length": (
        set_key(
            "arm",
            {
                "d_bs": 0.3,
                "d_ew": 0.4,
                "d_wf": 0.1,
                "signs": [1] * 7,
                "lower_deg": [-90] * 7,
                "upper_deg": [90] * 7,
                "velocity_deg_s": [90] * 7,
            },
        ),
        "arm.d_se: required for a custom arm (or give a preset)",
    ),
    "preset with a length": (
        set_key("arm.d_bs", 0.4),
        "arm.d_bs: not allowed with preset 'iiwa14'",
    ),
    "two tasks": (
        set_key(
            "task.line",
            {
                "start": pose([0.5, 0, 0.4]),
                "end": pose([0.5, 0.1, 0.4]),
                "duration": 1,
                "samples": 5,
            },
        ),
        "task: expected exactly one of waypoints, line, arc, via, csv, got waypoints and line",
    ),
    "line with speed and duration": (
        lambda d: d.update(line_problem(speed=0.1, duration=2.0)),
        "task.line: expected exactly one of speed, duration, got speed and duration",
    ),
    "zero-length line at a speed": (
        lambda d: d.update(line_problem(speed=0.1, end=pose([0.5, -0.1, 0.4]))),
        "task.line.speed: the line has zero length, so give a duration (s) instead",
    ),
    "too few samples": (
        lambda d: d.update(line_problem(duration=1.0, samples=1)),
        "task.line.samples: expected a number ≥ 2, got 1",
    ),
    "too few waypoints": (
        lambda d: d["task"]["waypoints"].pop(),
        "task: resolve needs at least 3 poses, the task gives 2",
    ),
    "missing csv file": (
        set_key("task", {"csv": {"file": "nowhere.csv"}}),
        "task.csv.file: not found: nowhere.csv",
    ),
    "bad csv columns": (
        set_key("task", {"csv": {"file": "p.csv", "columns": "t,x,y,z,qw,qx,qy"}}),
        "task.csv.columns: expected each of t,x,y,z,qw,qx,qy,qz exactly once",
    ),
    "q_start far from the first pose": (
        set_key("solve", {"q_start_deg": [0, 30, 0, -60, 0, 60, 0]}),
        "solve.q_start_deg: fk(q_start) differs from the task's first pose by",
    ),
    "partial acceleration without preset values": (
        set_key("arm.acceleration_deg_s2", {1: 100}),
        "arm.acceleration_deg_s2: needs all 7 joints: there are no preset values to change",
    ),
    "matrix and position": (
        set_key("task.waypoints.0", {"t": 0, "matrix": np.eye(4).tolist(), "position": [0, 0, 0]}),
        "task.waypoints[0].position: not allowed with matrix",
    ),
    "negative tool capsule radius": (
        set_key(
            "arm.collision",
            {"tool_capsules": [{"name": "g", "p0": [0, 0, 0], "p1": [0, 0, 0.1], "radius": -1}]},
        ),
        "arm.collision.tool_capsules[0].radius: expected a number ≥ 0, got -1",
    ),
    "via with one point": (
        set_key("task", {"via": {"points": [pose([0.5, 0, 0.4])], "speed": 0.1, "dt": 0.1}}),
        "task.via.points: expected at least 2 items, got 1",
    ),
    "missing task": (drop_key("task"), "task: required key is missing"),
    "not a mapping": (
        lambda d: d.update(arm="iiwa14"),
        'arm: expected a mapping of keys, got "iiwa14"',
    ),
}


@pytest.mark.parametrize("kind", list(MALFORMED))
def test_malformed_problem_names_the_field(kind):
    change, expected = MALFORMED[kind]
    message = errors_of(mutate(change)())
    assert f"  {expected}" in message, message


def test_all_errors_are_reported_at_once():
    data = base_problem()
    data["arm"]["preset"] = "iiwa15"
    data["arm"]["colour"] = "orange"
    data["scene"][0]["radius"] = -1
    data["task"]["waypoints"][1]["quat"] = [1, 0, 0]
    del data["description"]
    with pytest.raises(ProblemError) as info:
        parse_problem(data)
    paths = [path for path, _ in info.value.errors]
    assert sorted(paths) == sorted(
        ["description", "arm.preset", "arm.colour", "scene[0].radius", "task.waypoints[1].quat"]
    )
    assert str(info.value).startswith("invalid problem, 5 errors:")
    assert isinstance(info.value, rs.InvalidInput) and isinstance(info.value, rs.ResolverError)


def test_a_wrong_schema_version_is_the_only_error():
    data = base_problem()
    data["schema_version"] = 3
    data["arm"] = {"preset": "robot"}
    with pytest.raises(ProblemError) as info:
        parse_problem(data)
    assert info.value.errors == (
        ("schema_version", "expected 1 (the only version this library reads), got 3"),
    )


def test_library_geometry_errors_get_the_field_path():
    data = base_problem()
    data["scene"] = [
        {"type": "mesh", "name": "m", "vertices": [[0, 0, 0]] * 4, "faces": [[0, 1, 9]]}
    ]
    assert "  scene[0]: m.faces: vertex index out of range 0..3" in errors_of(data)
    data = base_problem()
    capsule = {"name": "hand", "p0": [0, 0, 0], "p1": [0, 0, 0.1], "radius": 0.02}
    data["arm"]["collision"] = {"tool_capsules": [capsule]}
    assert "  arm: CollisionModel.tool: capsule names must be unique" in errors_of(data)


def test_unreachable_poses_are_left_to_solving():
    data = line_problem(duration=1.0, samples=5)
    data["task"]["line"]["end"] = pose([1.5, 0.0, 0.4])
    result = parse_problem(data).solve()
    assert result.status is rs.Status.UNREACHABLE


def test_yaml_syntax_error_names_the_line(tmp_path):
    path = tmp_path / "broken.yaml"
    path.write_text("schema_version: 1\nname: x\narm:\n  preset: iiwa14\n task: [\n")
    with pytest.raises(ProblemError) as info:
        load_problem(path)
    message = str(info.value)
    assert message.startswith(f"{path}: invalid problem, 1 error:")
    assert "  (file): invalid YAML at line 5, column 2:" in message


def test_repeated_yaml_key_is_an_error(tmp_path):
    path = tmp_path / "twice.yaml"
    text = yaml.safe_dump(base_problem(), sort_keys=False)
    path.write_text(text.replace("  preset: iiwa14\n", "  preset: iiwa14\n  preset: iiwa7\n"))
    line = text.splitlines().index("  preset: iiwa14") + 1
    with pytest.raises(
        ProblemError,
        match=rf"line {line + 1}, column 3: repeated key 'preset' "
        rf"\(first at line {line}, column 3\)",
    ):
        load_problem(path)


def test_repeated_key_in_a_flow_mapping_is_an_error(tmp_path):
    # Both keys stand on one line: the check must not compare line numbers only.
    path = tmp_path / "flow.yaml"
    text = yaml.safe_dump(base_problem(), sort_keys=False)
    text = text.replace("arm:\n  preset: iiwa14\n", "arm: {preset: iiwa14, preset: iiwa7}\n")
    assert "{preset: iiwa14, preset: iiwa7}" in text
    path.write_text(text)
    with pytest.raises(ProblemError, match=r"repeated key 'preset' \(first at line \d+, column"):
        load_problem(path)


def test_json_syntax_error_names_the_line(tmp_path):
    path = tmp_path / "broken.json"
    path.write_text('{"schema_version": 1,\n "name": "x"\n "arm": {}}')
    with pytest.raises(ProblemError, match=r"\(file\): invalid JSON at line 3, column 2"):
        load_problem(path)


def test_missing_problem_file(tmp_path):
    with pytest.raises(ProblemError, match=r"\(file\): not found: .*absent.yaml"):
        load_problem(tmp_path / "absent.yaml")


def test_empty_file_is_not_a_mapping(tmp_path):
    (tmp_path / "empty.yaml").write_text("# nothing\n")
    with pytest.raises(
        ProblemError, match=r"\(top level\): expected a mapping of keys, got nothing"
    ):
        load_problem(tmp_path / "empty.yaml")


def test_csv_path_is_relative_to_the_problem_file(tmp_path):
    (tmp_path / "data").mkdir()
    rows = [[k * 0.5, 0.5, 0.05 * k, 0.4, 0, 1, 0, 0] for k in range(4)]
    write_csv(tmp_path / "data" / "path.csv", "t,x,y,z,qw,qx,qy,qz", rows)
    data = base_problem()
    data["task"] = {"csv": {"file": "data/path.csv"}}
    (tmp_path / "p.yaml").write_text(yaml.safe_dump(data))
    problem = load_problem(tmp_path / "p.yaml")
    assert np.allclose(problem.poses[:, :3, 2], [0, 0, -1])  # quaternion (0, 1, 0, 0): down
    assert np.allclose(problem.times, [0, 0.5, 1.0, 1.5])
    data["task"]["csv"]["file"] = "path.csv"
    assert f"task.csv.file: not found: {tmp_path / 'path.csv'}" in errors_of(data, tmp_path)


def test_base_problem_is_valid_and_untouched_by_parsing():
    data = base_problem()
    before = copy.deepcopy(data)
    problem = parse_problem(data)
    assert data == before
    assert problem.name == "unit" and problem.scene is not None and len(problem.scene) == 1


def test_the_module_docstring_example_parses():
    import resolver.problem as module

    text = module.__doc__.split("A problem file reads::\n\n")[1].split("\n\n")[0]
    problem = parse_problem(yaml.safe_load(textwrap.dedent(text)))
    assert problem.name == "table_wiping" and len(problem.times) == 200
    assert problem.options.preference == "elbow_up"
