"""Tracker: tick-by-tick α along a pose stream, checked with the tests' own kinematics."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from conftest import poe_fk, reference_circle, wrap
from trajectory_helpers import (
    TOL,
    alpha_of_q,
    box,
    clearance,
    narrow_wrist_arm,
    shoulder_wrist,
    transported_references,
    wrist_bend,
    wrist_pose,
)

import resolver as rs
from resolver.tools.bench import line_path

TAU = 2.0 * math.pi
IIWA = rs.Arm.iiwa14()


def widest_middle(arcs: rs.ArcSet) -> float:
    lo, hi = max(arcs.arcs, key=lambda a: (a[1] - a[0]) % TAU)
    return lo + 0.5 * ((hi - lo) % TAU)


def start_on(poses, cfg=0, offset=0.0):
    q0 = IIWA.ik(poses[0], widest_middle(IIWA.feasible_arcs(poses[0], cfg)) + offset, cfg)
    return q0


def check_ticks(arm, poses, q, dts):
    """FK closure, joint limits, joint speeds and one configuration, independently."""
    assert np.abs(poe_fk(arm, q) - poses).max() <= TOL
    assert (q >= arm.lower - TOL).all() and (q <= arm.upper + TOL).all()
    speed = np.abs(np.diff(q, axis=0)) / np.asarray(dts)[:, None]
    assert (speed <= arm.velocity + TOL).all(), (speed / arm.velocity).max()
    signs = np.sign(np.where(np.abs(q[:, [1, 3, 5]]) < 1e-9, 1.0, q[:, [1, 3, 5]]))
    assert (signs == signs[0]).all()


# ---------------------------------------------------------------- following a path


def test_following_a_smooth_path_is_ok_exact_and_within_the_speeds():
    poses, t = line_path(IIWA, 200, 10.0)
    q0 = start_on(poses)
    tracker = rs.Tracker(IIWA, q_start=q0)
    steps = [tracker.step(T, float(dt)) for T, dt in zip(poses[1:], np.diff(t), strict=True)]
    assert all(s.status is rs.TrackerStatus.OK for s in steps)
    assert all(s.message == "" for s in steps)
    q = np.array([q0] + [s.q for s in steps])
    check_ticks(IIWA, poses, q, np.diff(t))
    # α is measured from e1 transported along the axes (computed here with scipy): the
    # previous α stays feasible, so the tracker keeps it, and the elbow is where it says.
    e1 = transported_references(IIWA, poses, reference_circle(IIWA, poses[0])["e1"])
    alpha = alpha_of_q(IIWA, q, e1)
    assert abs(float(wrap(alpha[0] - IIWA.arm_angle(q0)))) <= 1e-9
    np.testing.assert_allclose(wrap(alpha[1:] - np.array([s.alpha for s in steps])), 0, atol=1e-8)
    np.testing.assert_allclose(wrap(alpha - alpha[0]), 0.0, atol=1e-8)
    # The tracker's q is a copy: changing it does not change the tracker.
    steps[-1].q[:] = 0.0
    assert np.abs(tracker.q - q[-1]).max() == 0.0


def test_first_tick_without_q_start_takes_the_middle_of_the_widest_arc():
    poses, _ = line_path(IIWA, 5, 1.0)
    tracker = rs.Tracker(IIWA, config=2)
    step = tracker.step(poses[0], 0.01)
    assert step.status is rs.TrackerStatus.OK
    assert np.abs(poe_fk(IIWA, step.q) - poses[0]).max() <= TOL
    assert IIWA.config_of(step.q) == rs.Config.from_index(2)
    arcs = IIWA.feasible_arcs(poses[0], 2)
    assert abs(float(wrap(step.alpha - widest_middle(arcs)))) <= 1e-9
    e1 = reference_circle(IIWA, poses[0])["e1"][None]
    assert abs(float(wrap(alpha_of_q(IIWA, step.q[None], e1)[0] - step.alpha))) <= 1e-9
    assert step.alpha in step.arcs


def test_tracking_through_a_gap_keeps_the_clearance():
    xs = np.linspace(0.6, 0.9, 40)
    poses = np.array(
        [wrist_pose(IIWA, [x - IIWA.d_wf, 0.0, 0.5], [1, 0, 0], x_hint=(0, 0, -1)) for x in xs]
    )
    solids = [
        box("wall_left", [0.75, 0.45, 0.6], [0.1, 0.6, 1.0]),
        box("wall_right", [0.75, -0.45, 0.6], [0.1, 0.6, 1.0]),
    ]
    scene = rs.Scene([s.to_resolver() for s in solids])
    t = np.linspace(0.0, 4.0, 40)
    res = rs.resolve(IIWA, poses, t, scene=scene, config=0)
    assert res.ok, res.report
    tracker = rs.Tracker(IIWA, scene=scene, q_start=res.q[0], obstacle_margin=0.02)
    steps = [tracker.step(T, 0.1) for T in poses[1:]]
    assert all(s.status is not rs.TrackerStatus.INFEASIBLE for s in steps)
    ok = np.array([s.status is rs.TrackerStatus.OK for s in steps])
    q = np.array([s.q for s in steps])
    assert np.abs(poe_fk(IIWA, q) - poses[1:]).max() <= TOL
    d = clearance(IIWA, q, solids)
    assert (d[ok] >= 0.02 - TOL).all()
    assert ok.sum() >= 30


# ---------------------------------------------------------------- gaps, jumps and holds


def jumping_hand(arm, N=24, jump=12):
    pitch = [-30 + 0.5 * k if k < jump else 60 + 0.5 * k for k in range(N)]
    return np.array(
        [
            wrist_pose(arm, [0.5, 0.1, 0.5], [math.cos(a), 0.0, math.sin(a)], x_hint=(0, 1, 0))
            for a in np.radians(pitch)
        ]
    )


def test_a_feasibility_gap_is_reported_as_a_jump_or_rate_limit():
    arm = narrow_wrist_arm()
    poses = jumping_hand(arm)
    tracker = rs.Tracker(arm, config=0)
    dt = 0.05
    steps = [tracker.step(T, dt) for T in poses]
    statuses = [s.status for s in steps]
    assert all(s is rs.TrackerStatus.OK for s in statuses[:12]), statuses
    gap = steps[12]
    assert gap.status in (rs.TrackerStatus.JUMPED, rs.TrackerStatus.RATE_LIMITED)
    assert gap.message
    assert all(s is rs.TrackerStatus.OK for s in statuses[13:]), statuses
    # Independently: the α held before the gap bends the wrist past 30° at the new pose.
    q11 = steps[11].q
    bend_before = wrist_bend(arm, poses[12:13], _elbow_of(arm, q11))
    assert bend_before[0] > math.radians(30)
    assert np.abs(poe_fk(arm, gap.q) - poses[12]).max() <= TOL
    assert abs(gap.q[5]) <= math.radians(30) + TOL
    assert gap.alpha in gap.arcs
    ratio = float((np.abs(wrap(gap.q - q11)) / (arm.velocity * dt)).max())
    if gap.status is rs.TrackerStatus.JUMPED:
        assert ratio > 1.0
        number = float(re.search(r"([\d.]+)× faster", gap.message).group(1))
        assert number == pytest.approx(ratio, abs=0.01)
    else:
        assert ratio <= 1.0 + TOL


def _elbow_of(arm, q):
    from conftest import poe_points

    return poe_points(arm, q[None])[1]


def test_an_unreachable_pose_holds_the_previous_joint_values():
    poses, _ = line_path(IIWA, 10, 1.0)
    tracker = rs.Tracker(IIWA, q_start=start_on(poses))
    first = tracker.step(poses[1], 0.1)
    far = poses[2].copy()
    far[:3, 3] = [1.5, 0.0, 0.6]
    S, W, _, _, _ = shoulder_wrist(IIWA, far[None])
    assert np.linalg.norm(W - S) > IIWA.d_se + IIWA.d_ew
    held = tracker.step(far, 0.1)
    assert held.status is rs.TrackerStatus.UNREACHABLE
    assert "too far" in held.message
    np.testing.assert_array_equal(held.q, first.q)
    assert held.alpha == first.alpha
    # Back in reach, tracking goes on.
    again = tracker.step(poses[2], 0.2)
    assert again.status is rs.TrackerStatus.OK
    assert np.abs(poe_fk(IIWA, again.q) - poses[2]).max() <= TOL


def test_an_unreachable_first_pose_raises():
    far = np.eye(4)
    far[:3, 3] = [1.5, 0.0, 0.6]
    with pytest.raises(rs.Unreachable):
        rs.Tracker(IIWA, config=0).step(far, 0.01)


def test_infeasible_when_the_elbow_joint_cannot_bend_enough():
    poses, _ = line_path(IIWA, 10, 1.0)
    tracker = rs.Tracker(IIWA, q_start=start_on(poses))
    first = tracker.step(poses[1], 0.1)
    close = wrist_pose(IIWA, [0.3, 0.0, IIWA.d_bs + 0.1], [1.0, 0.0, 0.0], x_hint=(0, 0, -1))
    S, W, _, _, _ = shoulder_wrist(IIWA, close[None])
    L = float(np.linalg.norm(W - S))
    q4 = math.pi - math.acos((IIWA.d_se**2 + IIWA.d_ew**2 - L**2) / (2 * IIWA.d_se * IIWA.d_ew))
    assert q4 > IIWA.upper[3]  # needed for every α: the elbow angle fixes |q4|
    step = tracker.step(close, 0.1)
    assert step.status is rs.TrackerStatus.INFEASIBLE
    assert step.message
    assert step.arcs is not None and step.arcs.is_empty
    np.testing.assert_array_equal(step.q, first.q)


def test_infeasible_when_the_hand_is_inside_an_obstacle():
    poses, _ = line_path(IIWA, 10, 1.0)
    scene = rs.Scene([rs.Sphere(0.05, poses[3][:3, 3], name="blob")])  # around the TCP
    tracker = rs.Tracker(IIWA, scene=scene, q_start=start_on(poses))
    tracker.step(poses[1], 0.1)
    step = tracker.step(poses[3], 0.2)
    assert step.status is rs.TrackerStatus.INFEASIBLE
    assert step.arcs.is_empty


def test_a_pose_faster_than_the_joints_is_flagged():
    poses, _ = line_path(IIWA, 40, 1.0)
    tracker = rs.Tracker(IIWA, q_start=start_on(poses))
    step = tracker.step(poses[20], 1e-3)  # half the line in a millisecond
    assert step.status is not rs.TrackerStatus.OK
    assert step.message
    # Independently: joint 4 alone, fixed by the shoulder-wrist distance, cannot keep up.
    S, W, _, _, _ = shoulder_wrist(IIWA, poses[[0, 20]])
    L = np.linalg.norm(W - S, axis=1)
    q4 = np.pi - np.arccos((IIWA.d_se**2 + IIWA.d_ew**2 - L**2) / (2 * IIWA.d_se * IIWA.d_ew))
    assert abs(q4[1] - q4[0]) > IIWA.velocity[3] * 1e-3


# ---------------------------------------------------------------- inputs


@pytest.mark.parametrize("dt", [0.0, -0.01, math.nan, math.inf, "0.01", None])
def test_bad_dt_raises_invalid_input(dt):
    poses, _ = line_path(IIWA, 3, 1.0)
    tracker = rs.Tracker(IIWA, q_start=start_on(poses))
    with pytest.raises(rs.InvalidInput, match="dt"):
        tracker.step(poses[1], dt)


def test_constructor_needs_a_configuration_or_q_start():
    with pytest.raises(rs.InvalidInput, match="config"):
        rs.Tracker(IIWA)


def test_constructor_rejects_a_config_contradicting_q_start():
    poses, _ = line_path(IIWA, 3, 1.0)
    q0 = start_on(poses)
    assert IIWA.config_of(q0) == rs.Config.from_index(0)
    with pytest.raises(rs.InvalidInput, match="config"):
        rs.Tracker(IIWA, q_start=q0, config=3)
    rs.Tracker(IIWA, q_start=q0, config=0)  # consistent is fine
