"""Problem files with an arm from a URDF: ``arm: {urdf: path, tip_link: ..., tool: ...}``."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import urdf_helpers as uh

import resolver as rs
from resolver.problem.fields import ProblemError
from resolver.problem.load import load_problem, parse_problem

PROBLEMS = Path(__file__).resolve().parents[2] / "problems"
TASK = {
    "via": {
        "points": [
            {"position": [0.45, 0.0, 0.6], "rpy_deg": [0, 90, 0]},
            {"position": [0.6, 0.0, 0.6], "rpy_deg": [0, 90, 0]},
        ],
        "speed": 0.1,
        "dt": 0.1,
    }
}


def _problem(arm: dict) -> dict:
    return {"schema_version": 1, "name": "p", "description": "d", "arm": arm, "task": TASK}


def test_the_curated_urdf_problem_reads_its_arm_from_the_data_folder():
    problem = load_problem(PROBLEMS / "sia10f_urdf_shelf_insert.yaml")
    arm = problem.arm
    assert arm.name == "sia10f_like"
    assert np.array_equal(arm.signs, [1, 1, 1, -1, -1, -1, -1])
    # The tool is the tip link's 0.10 m; through the URDF's own FK.
    fk = uh.UrdfFK((PROBLEMS / "data" / "sia10f_like.urdf").read_text(), "link_0", "flange")
    q = np.array([0.2, -0.4, 0.3, 1.1, -0.5, 0.6, 0.7])
    tcp = fk(q)
    tcp[:3, 3] += tcp[:3, 2] * 0.10
    assert np.abs(arm.fk(q) - tcp).max() <= 1e-12
    assert [t.name for t in arm.collision.tool] == ["gripper"]


def test_urdf_path_is_relative_to_the_problem_file(tmp_path):
    (tmp_path / "robots").mkdir()
    uh.write(tmp_path / "robots", "arm.urdf", uh.sia10f_like())
    problem = parse_problem(_problem({"urdf": "robots/arm.urdf", "name": "mine"}), tmp_path)
    assert problem.arm.name == "mine"
    with pytest.raises(ProblemError, match=r"arm.*no such file"):
        parse_problem(_problem({"urdf": "robots/arm.urdf"}), tmp_path / "elsewhere")


def test_urdf_arm_fields_are_checked(tmp_path):
    uh.write(tmp_path, "arm.urdf", uh.sia10f_like())
    uh.write(tmp_path, "panda.urdf", uh.panda_like())
    cases = [
        ({"urdf": "arm.urdf", "preset": "iiwa14"}, "arm.preset"),
        ({"urdf": "arm.urdf", "d_se": 0.4}, "arm.d_se"),
        ({"urdf": "arm.urdf", "lower_deg": {1: -10}}, "arm.lower_deg"),
        ({"preset": "iiwa14", "tip_link": "flange"}, "arm.tip_link"),
        ({"urdf": "panda.urdf"}, "misses the upper arm"),
        ({"urdf": "arm.urdf", "tip_link": "nowhere"}, "no link 'nowhere'"),
    ]
    for arm, message in cases:
        with pytest.raises(ProblemError) as err:
            parse_problem(_problem(arm), tmp_path)
        assert message in str(err.value), (arm, str(err.value))


def test_velocity_override_needs_all_joints(tmp_path):
    uh.write(tmp_path, "arm.urdf", uh.sia10f_like())
    speeds = {j: 90.0 for j in range(1, 8)}
    problem = parse_problem(_problem({"urdf": "arm.urdf", "velocity_deg_s": speeds}), tmp_path)
    assert np.allclose(problem.arm.velocity, np.radians(90.0))
    with pytest.raises(ProblemError, match="velocity_deg_s"):
        parse_problem(_problem({"urdf": "arm.urdf", "velocity_deg_s": {1: 90.0}}), tmp_path)
    assert isinstance(problem.arm, rs.Arm)


def _sphere_gap(arm: rs.Arm, q: np.ndarray, center: np.ndarray, radius: float) -> float:
    """Closed-form clearance (m) of a sphere to the capsules of ``arm.collision_capsules(q)``
    (user's base frame)."""
    best = np.inf
    for _, p0, p1, r in arm.collision_capsules(q):
        u = p1 - p0
        s = float(np.clip((center - p0) @ u / (u @ u), 0.0, 1.0)) if u @ u else 0.0
        best = min(best, float(np.linalg.norm(center - (p0 + s * u))) - r - radius)
    return best


def test_the_curated_mounted_urdf_problem_resolves_in_the_user_frame():
    # problems/tilted_mount_urdf_offsets.yaml: the test URDF with a turned base and joint zero
    # offsets. Its trajectory is checked through the URDF's own FK and limits, and against the
    # same problem solved by hand on arm.unmounted() in the model frame.
    text = (PROBLEMS / "data" / "offset_rotated.urdf").read_text()
    assert text == uh.offset_rotated()
    problem = load_problem(PROBLEMS / "tilted_mount_urdf_offsets.yaml")
    arm = problem.arm
    assert not np.allclose(arm.base, np.eye(4)) and np.abs(arm.offsets).max() > 1.0
    res = problem.solve()
    assert res.ok, res.report
    fk = uh.UrdfFK(text, "world", "tool0")
    closure = max(float(np.abs(fk(q) - P).max()) for q, P in zip(res.q, problem.poses, strict=True))
    assert closure <= 1e-9
    lower, upper = uh.urdf_limits(text)
    assert (res.q >= lower - 1e-12).all() and (res.q <= upper + 1e-12).all()
    assert np.abs(res.q[0] - problem.q_start).max() <= 1e-9
    lamp = problem.scene.obstacle("lamp")
    gaps = [_sphere_gap(arm, q, lamp.center, lamp.radius) for q in res.q]
    assert min(gaps) >= problem.options.obstacle_margin - 1e-9
    inv = np.linalg.inv(arm.base)
    ball = rs.Sphere(lamp.radius, inv[:3, :3] @ lamp.center + inv[:3, 3], name="lamp")
    by_hand = rs.resolve(
        arm.unmounted(), inv @ problem.poses, problem.times, scene=rs.Scene([ball]),
        q_start=problem.q_start + arm.offsets, options=problem.options,
    )  # fmt: skip
    assert by_hand.ok, by_hand.report
    assert np.abs(by_hand.q - arm.offsets - res.q).max() <= 1e-7


def test_a_problem_file_with_a_mounted_urdf_arm_resolves(tmp_path):
    uh.write(tmp_path, "offsets.urdf", uh.offset_rotated())
    arm = rs.Arm.from_urdf(uh.offset_rotated())
    start = arm.fk(np.array([0.3, -0.4, 0.9, 1.0, -0.6, 0.7, 0.2]))
    goal = start.copy()
    goal[:3, 3] += [0.05, 0.05, 0.0]
    task = {
        "via": {
            "points": [{"matrix": start.tolist()}, {"matrix": goal.tolist()}],
            "speed": 0.1,
            "dt": 0.05,
        }
    }
    spec = {**_problem({"urdf": "offsets.urdf"}), "task": task}
    problem = parse_problem(spec, tmp_path)
    res = problem.solve()
    assert res.ok, res.report
    assert np.abs(arm.fk(res.q) - problem.poses).max() <= 1e-9
