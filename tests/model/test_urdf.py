"""Arms from URDF: each test description's forward kinematics, IK and joint-limit arcs checked
against an independent forward kinematics of the URDF itself (tests/urdf_helpers.UrdfFK, which
reads the XML with ElementTree and composes the joint transforms)."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
import urdf_helpers as uh

import resolver as rs
from resolver.model.urdf import describe, read_urdf

CASES = {
    # name: (URDF text, base link, tip link)
    "iiwa14_ros": (uh.iiwa14_ros, "world", "iiwa_link_ee"),
    "iiwa7_offset_wrist": (uh.iiwa7_offset_wrist, "link_0", "flange"),
    "sia10f_like": (uh.sia10f_like, "link_0", "flange"),
    "offset_rotated": (uh.offset_rotated, "world", "tool0"),
}


def _case(name: str):
    make, base, tip = CASES[name]
    text = make()
    return text, rs.Arm.from_urdf(text), uh.UrdfFK(text, base, tip)


def _wrapped_gap(a: np.ndarray, b: np.ndarray) -> float:
    d = np.remainder(a - b + math.pi, 2.0 * math.pi) - math.pi
    return float(np.abs(d).max())


@pytest.mark.parametrize("name", sorted(CASES))
def test_fk_matches_the_urdf_at_1000_random_joint_vectors(name):
    _, arm, fk = _case(name)
    rng = np.random.default_rng(15)
    Q = rng.uniform(arm.lower, arm.upper, (1000, 7))
    reference = fk.many(Q)
    assert np.abs(arm.fk(Q) - reference).max() <= 1e-10
    single = max(
        float(np.abs(arm.fk(q) - T).max()) for q, T in zip(Q[:200], reference[:200], strict=True)
    )
    assert single <= 1e-10


@pytest.mark.parametrize("name", sorted(CASES))
def test_ik_all_round_trips_through_the_urdf_fk(name):
    _, arm, fk = _case(name)
    rng = np.random.default_rng(7)
    Q = rng.uniform(0.9 * arm.lower, 0.9 * arm.upper, (150, 7))
    worst_closure = worst_own = 0.0
    for q in Q:
        T = fk(q)
        alpha = arm.arm_angle(q)
        solutions = arm.ik_all(T, alpha)
        for row in solutions:
            worst_closure = max(worst_closure, float(np.abs(fk(row) - T).max()))
        own = solutions[arm.config_of(q).index]
        worst_own = max(worst_own, _wrapped_gap(own, q))
        assert _wrapped_gap(arm.ik(T, alpha, arm.config_of(q)), q) <= 1e-9
    assert worst_closure <= 1e-10
    assert worst_own <= 1e-9


@pytest.mark.parametrize("name", sorted(CASES))
def test_ik_batch_round_trips_through_the_urdf_fk(name):
    _, arm, fk = _case(name)
    rng = np.random.default_rng(8)
    Q = rng.uniform(0.9 * arm.lower, 0.9 * arm.upper, (300, 7))
    Ts = fk.many(Q)
    cfg = rs.Config(1, 1, 1)
    res = arm.ik_batch(Ts, rng.uniform(-math.pi, math.pi, 300), cfg)
    assert res.ok.all()
    assert max(float(np.abs(fk(q) - T).max()) for q, T in zip(res.q, Ts, strict=True)) <= 1e-10
    assert all(arm.config_of(q) == cfg for q in res.q)


@pytest.mark.parametrize("name", ["offset_rotated", "sia10f_like", "iiwa7_offset_wrist"])
def test_feasible_arcs_agree_with_dense_sampling_in_urdf_joint_coordinates(name):
    text, arm, fk = _case(name)
    lower, upper = uh.urdf_limits(text)
    rng = np.random.default_rng(3)
    grid = np.linspace(-math.pi, math.pi, 2001)
    step = grid[1] - grid[0]
    checked = 0
    for q in rng.uniform(0.8 * lower, 0.8 * upper, (6, 7)):
        T = fk(q)
        for index in range(8):
            arcs = arm.feasible_arcs(T, index)
            res = arm.ik_batch(np.repeat(T[None], grid.size, axis=0), grid, index)
            inside = ((res.q >= lower) & (res.q <= upper)).all(axis=1)
            claimed = np.array([a in arcs for a in grid])
            ends = np.array([e for lo_hi in arcs.intervals for e in lo_hi])
            for a in grid[inside != claimed]:
                # Only grid points next to an arc end may disagree.
                assert ends.size and np.min(np.abs(ends - a)) <= step
            checked += 1
            # And the solutions really reach T through the URDF's own FK.
            sample = res.q[::200]
            assert max(float(np.abs(fk(x) - T).max()) for x in sample) <= 1e-10
    assert checked == 48


def test_iiwa14_description_equals_the_preset():
    text, arm, _ = _case("iiwa14_ros")
    preset = rs.Arm.iiwa14()
    rng = np.random.default_rng(14)
    Q = rng.uniform(preset.lower, preset.upper, (1000, 7))
    assert np.abs(arm.fk(Q) - preset.fk(Q)).max() <= 1e-12
    # The flange is the tip link: with a tool on both, the TCPs agree too.
    tool = np.eye(4)
    tool[:3, 3] = [0.01, -0.02, 0.15]
    tool[:3, :3] = uh.rot((1, 2, 3), 0.4)
    with_tool = rs.Arm.from_urdf(text, tool=tool)
    assert np.abs(with_tool.fk(Q) - rs.Arm.iiwa14(tool=tool).fk(Q)).max() <= 1e-12
    # The same constants, so the preset's code path (no base, no offsets, no tool) runs.
    assert arm.geometry.base_rows is None and arm.geometry.offsets is None and arm.tool is None
    assert np.allclose([arm.d_bs, arm.d_se, arm.d_ew, arm.d_wf], [0.36, 0.42, 0.40, 0.126])
    assert np.array_equal(arm.signs, preset.signs)
    assert np.allclose(arm.lower, preset.lower) and np.allclose(arm.upper, preset.upper)
    assert np.allclose(arm.velocity, preset.velocity)
    assert arm.name == "iiwa14"


def test_offsets_and_rotated_base_are_recovered():
    _, arm, _ = _case("offset_rotated")
    # Joints 2-6 carry the built-in turns; joint 1's goes into the base, joint 7's into the tool.
    assert np.allclose(arm.offsets[1:6], uh.OFFSETS[1:6], atol=1e-12)
    assert arm.offsets[0] == 0.0 and arm.offsets[6] == 0.0
    assert np.array_equal(arm.signs, uh.OFFSET_SIGNS)
    assert np.allclose([arm.d_bs, arm.d_se, arm.d_ew, arm.d_wf][:3], uh.OFFSET_LENGTHS[:3])
    assert np.allclose(arm.base[:3, 3], uh.MOUNT[0])
    assert arm.geometry.base_rows is not None


def test_circle_and_joint_points_are_in_the_base_link_frame():
    _, arm, fk = _case("offset_rotated")
    rng = np.random.default_rng(2)
    for q in rng.uniform(0.8 * arm.lower, 0.8 * arm.upper, (20, 7)):
        S, E, W = arm.joint_points(q)
        # Independent: the URDF's joint frames; joint 4's frame is on the elbow axis, etc.
        frames = uh.joint_frames(uh.offset_rotated(), "world", "tool0", q)
        assert _line_distance(S, frames[0]) <= 1e-10 and _line_distance(S, frames[1]) <= 1e-10
        assert _line_distance(E, frames[3]) <= 1e-10 and _line_distance(E, frames[2]) <= 1e-10
        assert _line_distance(W, frames[5]) <= 1e-10 and _line_distance(W, frames[6]) <= 1e-10
        circle = arm.circle(fk(q))
        assert np.allclose(circle.elbow(arm.arm_angle(q)), E, atol=1e-10)
        assert np.allclose(circle.shoulder, S, atol=1e-12) and np.allclose(circle.wrist, W)


def _line_distance(point: np.ndarray, frame: tuple[np.ndarray, np.ndarray]) -> float:
    origin, axis = frame
    w = point - origin
    return float(np.linalg.norm(w - (w @ axis) * axis))


def test_jacobian_matches_finite_differences_of_the_urdf_fk():
    _, arm, fk = _case("offset_rotated")
    q = np.array([0.3, -0.4, 0.9, 1.0, -0.6, 0.7, 0.2])
    J = arm.jacobian(q)
    h = 1e-6
    for i in range(7):
        dq = np.zeros(7)
        dq[i] = h
        Tp, Tm = fk(q + dq), fk(q - dq)
        v = (Tp[:3, 3] - Tm[:3, 3]) / (2 * h)
        dR = (Tp[:3, :3] - Tm[:3, :3]) / (2 * h) @ fk(q)[:3, :3].T
        w = np.array([dR[2, 1], dR[0, 2], dR[1, 0]])
        assert np.allclose(J[:3, i], v, atol=1e-7) and np.allclose(J[3:, i], w, atol=1e-7)


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (uh.panda_like, "the axis of joint 4 misses the upper arm (the axis of joint 3) by "
         "82.5 mm"),
        (uh.drifted_wrist, "joints 5–7 do not meet in one point: the axis of joint 7 misses the "
         "wrist by 12.0 mm"),
        (uh.tilted_elbow, "joint 4's axis is not perpendicular to the upper arm (84.2°)"),
    ],
)  # fmt: skip
def test_non_srs_arms_are_rejected_with_the_reason(make, message):
    with pytest.raises(rs.InvalidInput) as err:
        rs.Arm.from_urdf(make())
    assert message in str(err.value)


def test_tolerance_decides():
    # 12 mm drift passes a 13 mm tolerance, and the drift is what the model then misses by.
    text = uh.drifted_wrist(0.012)
    arm = rs.Arm.from_urdf(text, tolerance=(0.013, 1e-6))
    fk = uh.UrdfFK(text, "link_0", "flange")
    q = np.array([0.0, 0.3, 0.0, 0.5, 0.0, 0.4, 1.0])  # joint 7 turns about the drifted axis
    assert 1e-4 < np.abs(arm.fk(q) - fk(q)).max() <= 0.03
    with pytest.raises(rs.InvalidInput, match="misses the wrist"):
        rs.Arm.from_urdf(uh.drifted_wrist(2e-6))
    rs.Arm.from_urdf(uh.drifted_wrist(5e-7))  # below the default 1e-6 m
    with pytest.raises(rs.InvalidInput, match="tolerance"):
        rs.Arm.from_urdf(text, tolerance=-1.0)


def test_source_may_be_a_path(tmp_path):
    path = uh.write(tmp_path, "arm.urdf", uh.iiwa7_offset_wrist())
    assert np.allclose(
        rs.Arm.from_urdf(path).fk(np.ones(7)), rs.Arm.from_urdf(str(path)).fk(np.ones(7))
    )


def test_bad_sources_say_what_is_wrong(tmp_path):
    with pytest.raises(rs.InvalidInput, match="no such file"):
        rs.Arm.from_urdf(str(tmp_path / "missing.urdf"))
    xacro = uh.write(tmp_path, "arm.urdf.xacro", '<robot xmlns:xacro="x"><xacro:macro/></robot>')
    with pytest.raises(rs.InvalidInput, match="xacro"):
        rs.Arm.from_urdf(xacro)
    with pytest.raises(rs.InvalidInput, match="xacro"):
        rs.Arm.from_urdf('<robot name="r" xmlns:xacro="http://www.ros.org/wiki/xacro"></robot>')
    with pytest.raises(rs.InvalidInput, match="source"):
        rs.Arm.from_urdf(42)
    with pytest.raises(rs.InvalidInput, match=r"not well-formed XML: .*line 1"):
        rs.Arm.from_urdf('<robot name="x"><link name="a"/><joint name="j" type="revolute">')
    with pytest.raises(rs.InvalidInput, match="defines no <link>"):
        rs.Arm.from_urdf('<robot name="x"></robot>')
    with pytest.raises(rs.InvalidInput, match="link 'b' is not defined"):
        rs.Arm.from_urdf(
            '<robot name="x"><link name="a"/><joint name="j" type="fixed"><parent link="a"/>'
            '<child link="b"/></joint></robot>'
        )
    with pytest.raises(rs.InvalidInput, match="needs <limit lower"):
        rs.Arm.from_urdf(uh.iiwa14_ros().replace("<limit lower", "<limitx lower", 1))


def test_missing_velocity_names_the_joint_unless_given():
    pattern = r'(<joint name="joint_3".*?velocity=")[^"]*'
    text = re.sub(pattern, r"\g<1>0.0", uh.iiwa7_offset_wrist(), count=1, flags=re.S)
    assert text != uh.iiwa7_offset_wrist()
    with pytest.raises(rs.InvalidInput, match=r"joint 3 \('joint_3'\).*velocity"):
        rs.Arm.from_urdf(text)
    arm = rs.Arm.from_urdf(text, velocity=1.2)
    assert np.array_equal(arm.velocity, np.full(7, 1.2))


def test_chain_choice_and_continuous_joints():
    text = uh.sia10f_like()
    # A second leaf below joint 7 (a camera) makes the default tip ambiguous.
    extra = (
        '  <link name="camera"/>\n  <joint name="cam" type="fixed"><parent link="link_7"/>'
        '<child link="camera"/><origin xyz="0.05 0 0" rpy="0 0 0"/></joint>\n</robot>'
    )
    two = text.replace("</robot>", extra)
    with pytest.raises(rs.InvalidInput, match=r"several leaves.*camera.*flange"):
        rs.Arm.from_urdf(two)
    arm = rs.Arm.from_urdf(two, tip_link="camera")
    fk = uh.UrdfFK(two, "link_0", "camera")
    q = np.array([0.1, 0.2, -0.3, 0.4, 0.5, -0.6, 0.7])
    assert np.abs(arm.fk(q) - fk(q)).max() <= 1e-12
    with pytest.raises(rs.InvalidInput, match="no link 'nowhere'"):
        rs.Arm.from_urdf(two, tip_link="nowhere")
    with pytest.raises(rs.InvalidInput, match="has 3 revolute joints"):
        rs.Arm.from_urdf(two, tip_link="link_3")
    # A continuous joint 7: unbounded, so it never limits α.
    cont = text.replace(
        '<joint name="joint_7" type="revolute">', '<joint name="joint_7" type="continuous">'
    )
    arm = rs.Arm.from_urdf(cont)
    assert arm.upper[6] >= 2 * math.pi and arm.lower[6] <= -2 * math.pi
    T = arm.fk(np.array([0.2, 0.5, 0.1, 1.0, 0.3, 0.8, 3.0]))
    assert arm.joint_arcs(T, 0).per_joint[6] == rs.ArcSet.full()


def test_describe_reports_what_was_found():
    report = describe(read_urdf(uh.offset_rotated()))
    for part in ("j1 -> j2", "d_se 0.42", "+1, -1, +1, +1, -1, +1, -1", "22.9183", "scaled"):
        assert part in report


def test_unmounted_twin_reads_model_values_past_pi_as_angles():
    # Zero offsets move the twin's limits past ±π (joint 4's to [−1.7, 3.9] rad): a model value
    # of 3.5 rad is the elbow at −2.78 rad, and α and the configuration must say so.
    _, arm, _ = _case("offset_rotated")
    twin = arm.unmounted()
    rng = np.random.default_rng(3)
    Q = rng.uniform(0.95 * arm.lower, 0.95 * arm.upper, (300, 7))
    model = Q + arm.offsets
    assert (np.abs(model[:, [1, 3, 5]]) > math.pi).any(axis=1).sum() > 50
    assert np.abs(twin.arm_angle(model) - arm.arm_angle(Q)).max() <= 1e-9
    for q, m in zip(Q, model, strict=True):
        assert twin.config_of(m) == arm.config_of(q)
        assert math.isclose(twin.arm_angle(m), arm.arm_angle(q), abs_tol=1e-9)


def test_unmounted_twin_resolves_a_path_that_maps_back_through_the_urdf_fk():
    _, arm, fk = _case("offset_rotated")
    twin = arm.unmounted()
    assert twin.geometry.base_rows is None and twin.geometry.offsets is None
    # Model values q + offsets away from the shoulder and wrist singularities (q2, q6 ≠ 0).
    q0 = np.array([0.3, 0.3, 0.9, 0.6, -0.6, 1.6, 0.2])
    q1 = np.array([0.5, 0.5, 0.7, 0.8, -0.4, 1.5, 0.5])
    times = np.linspace(0.0, 3.0, 61)
    s = (1 - np.cos(np.pi * times / 3.0)) / 2  # eased from q0's pose to q1's position
    start, goal = fk(q0), fk(q1)
    poses = np.repeat(start[None], times.size, axis=0)
    poses[:, :3, 3] = start[:3, 3] + s[:, None] * (goal[:3, 3] - start[:3, 3])
    res = rs.resolve(twin, np.linalg.inv(arm.base) @ poses, times, q_start=q0 + arm.offsets)
    assert res.ok, res.report
    q = res.q - arm.offsets
    assert max(float(np.abs(fk(x) - P).max()) for x, P in zip(q, poses, strict=True)) <= 1e-9
    assert (q >= arm.lower - 1e-12).all() and (q <= arm.upper + 1e-12).all()
    assert np.allclose(arm.arm_angle(q), twin.arm_angle(res.q), atol=1e-9)
