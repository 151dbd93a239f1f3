"""resolve, check_trajectory and Tracker on an arm with a base transform and joint zero offsets.

The arm is the test URDF whose zero has every joint turned off the model's and whose base is
turned and shifted (tests/urdf_helpers.offset_rotated). Poses, obstacles, q_start and the
returned joints are in the user's base frame and the URDF's joint coordinates; every check here
is made there, independently of the mapping: forward kinematics composed from the URDF's own
joint transforms, the URDF's limits, and closed-form sphere distances to the arm's capsules.
Then the same problem is solved by hand on ``arm.unmounted()`` with the poses and obstacles
moved into the model frame, and must give the same trajectory less the offsets.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import urdf_helpers as uh

import resolver as rs
from resolver.path.check import check_trajectory
from resolver.path.options import ResolveOptions

TEXT = uh.offset_rotated()
ARM = rs.Arm.from_urdf(TEXT)
URDF_FK = uh.UrdfFK(TEXT, "world", "tool0")
LOWER, UPPER = uh.urdf_limits(TEXT)
TIMES = np.linspace(0.0, 3.0, 61)
# Joint 4 at 2.4 rad is 3.5 rad in the model (its offset is 1.1 rad), past π: the elbow's sign
# and α must be read from the angle, not from the value.
Q0 = np.array([0.4, -1.2, 0.5, 2.4, 0.6, 1.0, 0.3])
Q1 = np.array([0.7, -1.0, 0.3, 2.2, 0.4, 1.1, 0.6])
MARGIN = ResolveOptions().obstacle_margin


def _poses(q0: np.ndarray = Q0, q1: np.ndarray = Q1) -> np.ndarray:
    """From the URDF pose at q0 along a straight eased line to q1's TCP position, hand fixed
    (user's base frame)."""
    s = (1.0 - np.cos(np.pi * TIMES / TIMES[-1])) / 2.0
    start, goal = URDF_FK(q0), URDF_FK(q1)
    poses = np.repeat(start[None], TIMES.size, axis=0)
    poses[:, :3, 3] = start[:3, 3] + s[:, None] * (goal[:3, 3] - start[:3, 3])
    return poses


POSES = _poses()


def _closure(q: np.ndarray, poses: np.ndarray) -> float:
    """Largest entry of URDF-FK(q_k) − pose_k over the rows."""
    return max(float(np.abs(URDF_FK(x) - P).max()) for x, P in zip(q, poses, strict=True))


def _within_urdf_limits(q: np.ndarray, tol: float = 1e-12) -> bool:
    return bool(((q >= LOWER - tol) & (q <= UPPER + tol)).all())


def _sphere_clearance(q: np.ndarray, center: np.ndarray, radius: float) -> np.ndarray:
    """Per row of q, the closed-form distance of the sphere to every capsule of
    ``arm.collision_capsules`` (user's base frame), less both radii."""
    out = []
    for x in q:
        best = math.inf
        for _, p0, p1, r in ARM.collision_capsules(x):
            u = p1 - p0
            s = 0.0 if not u @ u else min(max(float((center - p0) @ u / (u @ u)), 0.0), 1.0)
            best = min(best, float(np.linalg.norm(center - (p0 + s * u))) - r - radius)
        out.append(best)
    return np.array(out)


@pytest.fixture(scope="module")
def free():
    """The path solved without obstacles, from Q0."""
    res = rs.resolve(ARM, POSES, TIMES, q_start=Q0)
    assert res.ok, res.report
    return res


def test_the_fixture_is_really_mounted():
    assert not np.allclose(ARM.base, np.eye(4))
    assert np.abs(ARM.offsets).max() > 1.0
    # The model values of the start pass ±π, where the twin's limits were moved.
    assert Q0[3] + ARM.offsets[3] > math.pi


def test_resolve_follows_the_user_poses_through_the_urdf_fk(free):
    assert _closure(free.q, POSES) <= 1e-9
    assert _within_urdf_limits(free.q)
    assert np.abs(free.q[0] - Q0).max() <= 1e-9
    # Continuous: no row wrapped on its own (limits are the user's, offsets not folded away).
    assert np.abs(np.diff(free.q, axis=0)).max() < 0.05
    assert free.config == ARM.config_of(Q0)
    assert all(ARM.config_of(x) == free.config for x in free.q)
    # The other fields in the user's frame: elbows from the URDF arm's own joint points, and
    # each α puts the elbow there on the circle, measured from the returned reference e1.
    assert np.abs(free.elbow - ARM.joint_points(free.q)[1]).max() <= 1e-9
    for k in (0, 30, 60):
        circle = ARM.circle(POSES[k])
        e1 = free.feasibility.e1[k]
        assert abs(float(e1 @ circle.axis)) <= 1e-12
        e2 = np.cross(circle.axis, e1)
        a = free.alpha[k]
        elbow = circle.center + circle.radius * (math.cos(a) * e1 + math.sin(a) * e2)
        assert np.abs(elbow - free.elbow[k]).max() <= 1e-9


def test_resolve_matches_the_twin_solved_by_hand_in_the_model_frame(free):
    twin = ARM.unmounted()
    by_hand = rs.resolve(twin, np.linalg.inv(ARM.base) @ POSES, TIMES, q_start=Q0 + ARM.offsets)
    assert by_hand.ok, by_hand.report
    assert by_hand.config == free.config
    assert np.abs(by_hand.q - ARM.offsets - free.q).max() <= 1e-9
    assert np.abs(by_hand.alpha - free.alpha).max() <= 1e-9
    assert (
        np.abs(ARM.base[:3, :3] @ by_hand.elbow.T + ARM.base[:3, 3:] - free.elbow.T).max() <= 1e-9
    )


def test_auto_configuration_without_q_start_matches_the_twin():
    res = rs.resolve(ARM, POSES, TIMES)
    assert res.ok, res.report
    assert _closure(res.q, POSES) <= 1e-9
    assert _within_urdf_limits(res.q)
    twin = rs.resolve(ARM.unmounted(), np.linalg.inv(ARM.base) @ POSES, TIMES)
    assert twin.config == res.config
    assert np.abs(twin.q - ARM.offsets - res.q).max() <= 1e-9
    again = rs.resolve(ARM, POSES, TIMES, q_start=res.q[0])
    assert again.ok, again.report
    assert np.abs(again.q[0] - res.q[0]).max() <= 1e-9


def test_q_start_is_read_and_refused_in_the_user_coordinates(free):
    again = rs.resolve(ARM, POSES, TIMES, q_start=free.q[0])
    assert again.ok, again.report
    assert np.abs(again.q - free.q).max() <= 1e-7
    outside = Q0.copy()
    outside[3] = 2.9  # past the URDF's 2.8 rad, though 4.0 rad lies within the twin's limits
    with pytest.raises(rs.InvalidInput, match=r"q_start: joint 4 is 166\.158°, outside its limits"):
        rs.resolve(ARM, POSES, TIMES, q_start=outside)
    with pytest.raises(rs.InvalidInput, match=r"q_start: fk\(q_start\) differs from poses\[0\]"):
        rs.resolve(ARM, POSES, TIMES, q_start=Q1)


def test_obstacles_in_the_user_frame_are_kept_clear(free):
    # A ball where the free path's forearm passes at mid-path: the free path collides with it.
    k = 30
    _, E, W = ARM.joint_points(free.q[k])
    center = 0.5 * (E + W)
    radius = 0.05
    assert _sphere_clearance(free.q, center, radius).min() < 0.0
    scene = rs.Scene([rs.Sphere(radius, center, name="ball")])
    res = rs.resolve(ARM, POSES, TIMES, scene=scene, config=free.config)
    assert res.ok, res.report
    assert _closure(res.q, POSES) <= 1e-9
    assert _within_urdf_limits(res.q)
    independent = _sphere_clearance(res.q, center, radius)
    assert independent.min() >= MARGIN - 1e-9
    # The reported clearance is the closed form's (self-collision pairs may only lower it).
    assert np.all(res.clearance <= independent + 1e-9)
    assert np.abs(res.clearance - independent).min() <= 1e-9
    # By hand: the twin in the same ball, placed in the model frame.
    inv = np.linalg.inv(ARM.base)
    ball = rs.Sphere(radius, inv[:3, :3] @ center + inv[:3, 3], name="ball")
    twin = rs.resolve(
        ARM.unmounted(), inv @ POSES, TIMES, scene=rs.Scene([ball]), config=free.config
    )
    assert twin.ok, twin.report
    assert np.abs(twin.q - ARM.offsets - res.q).max() <= 1e-7
    assert np.abs(twin.clearance - res.clearance).max() <= 1e-7


def test_boxes_and_planes_in_the_user_frame_through_the_casadi_refinement(free):
    # The CasADi backend adds its own obstacle rows (sphere, capsule slots; box witnesses).
    k = 30
    _, E, W = ARM.joint_points(free.q[k])
    post = np.eye(4)
    post[:3, :3] = uh.rot((1.0, 0.0, 0.0), 0.4)
    post[:3, 3] = 0.5 * (E + W)
    box = rs.Box([0.06, 0.06, 0.06], post, name="block")
    floor = rs.Plane(ARM.base[:3, 2], float(ARM.base[:3, 2] @ ARM.base[:3, 3]) - 0.2)
    scene = rs.Scene([box, floor])
    res = rs.resolve(ARM, POSES, TIMES, scene=scene, config=free.config, solver="casadi")
    assert res.ok, res.report
    assert _closure(res.q, POSES) <= 1e-9
    assert _within_urdf_limits(res.q)
    assert scene.clearance_along(ARM, res.q).min() >= MARGIN - 1e-9
    assert scene.clearance_along(ARM, free.q).min() < MARGIN


def test_check_trajectory_measures_in_the_user_frame(free):
    res = check_trajectory(ARM, POSES, TIMES, free.q)
    assert res.ok, res.report
    assert res.config == free.config
    assert np.array_equal(res.q, free.q)
    assert np.abs(res.alpha - free.alpha).max() <= 1e-9
    assert np.abs(res.elbow - free.elbow).max() <= 1e-12
    # α measured from a reference the caller gives in the user frame (resolve's own).
    given = check_trajectory(ARM, POSES, TIMES, free.q, e1=free.feasibility.e1)
    assert np.abs(given.alpha - free.alpha).max() <= 1e-9
    # A joint pushed past the URDF's limit (not the twin's) is a position violation.
    bad = free.q.copy()
    bad[:, 3] += UPPER[3] - bad[:, 3].max() + 0.01
    broken = check_trajectory(ARM, POSES, TIMES, bad)
    assert not broken.ok
    assert broken.violations.position == pytest.approx(0.01, abs=1e-9)
    assert broken.violations.fk > 1e-3


def test_tracker_follows_the_user_poses_and_matches_the_twin():
    tracker = rs.Tracker(ARM, q_start=Q0)
    twin = rs.Tracker(ARM.unmounted(), q_start=Q0 + ARM.offsets)
    inv = np.linalg.inv(ARM.base)
    assert tracker.config == ARM.config_of(Q0)
    assert np.abs(tracker.q - Q0).max() <= 1e-15  # (q + offsets) − offsets
    dt = float(TIMES[1] - TIMES[0])
    rows = []
    for P in POSES[1:]:
        step = tracker.step(P, dt)
        other = twin.step(inv @ P, dt)
        assert step.status is rs.TrackerStatus.OK, step.message
        assert np.abs(step.q - (other.q - ARM.offsets)).max() <= 1e-12
        assert step.alpha == other.alpha
        rows.append(step.q)
    q = np.array(rows)
    assert _closure(q, POSES[1:]) <= 1e-9
    assert _within_urdf_limits(q)
    assert np.array_equal(tracker.q, q[-1])
    assert tracker.feasible_arcs(POSES[-1]).measure == pytest.approx(
        twin.feasible_arcs(inv @ POSES[-1]).measure, abs=1e-12
    )


def test_tracker_keeps_obstacles_in_the_user_frame_clear(free):
    _, E, W = ARM.joint_points(free.q[30])
    center, radius = 0.5 * (E + W), 0.05
    scene = rs.Scene([rs.Sphere(radius, center, name="ball")])
    tracker = rs.Tracker(ARM, scene=scene, q_start=Q0, obstacle_margin=MARGIN)
    inv = np.linalg.inv(ARM.base)
    ball = rs.Sphere(radius, inv[:3, :3] @ center + inv[:3, 3], name="ball")
    twin = rs.Tracker(
        ARM.unmounted(), scene=rs.Scene([ball]), q_start=Q0 + ARM.offsets, obstacle_margin=MARGIN
    )
    dt = float(TIMES[1] - TIMES[0])
    rows, statuses = [], set()
    for P in POSES[1:]:
        step = tracker.step(P, dt)
        other = twin.step(inv @ P, dt)
        assert step.status is other.status
        assert np.abs(step.q - (other.q - ARM.offsets)).max() <= 1e-9
        statuses.add(step.status)
        rows.append(step.q)
    # The ball sits on the forearm's way: the tracker, greedy, jumps past it (the twin too).
    assert not statuses & {rs.TrackerStatus.INFEASIBLE, rs.TrackerStatus.UNREACHABLE}
    q = np.array(rows)
    assert _closure(q, POSES[1:]) <= 1e-9
    assert _within_urdf_limits(q)
    assert _sphere_clearance(q, center, radius).min() >= MARGIN - 1e-9
    # The ball was in the way: holding the start α would have hit it.
    assert _sphere_clearance(free.q, center, radius).min() < 0.0


def test_a_joint_limit_verdict_quotes_the_user_joint_values():
    # Joint 4 at 0.9 rad is 2.0 rad in the model; with the elbow flipped it would be −2.0 rad
    # there, −3.1 rad (−177.6°) in the URDF's values: past the URDF's ±2.8 rad for every α.
    q = Q0.copy()
    q[3] = 0.9
    poses = _poses(q, q)
    flipped = rs.Config(ARM.config_of(q).shoulder, -ARM.config_of(q).elbow, ARM.config_of(q).wrist)
    res = rs.resolve(ARM, poses, TIMES, config=flipped)
    assert res.status is rs.Status.NO_FEASIBLE_ALPHA
    assert "joint 4 needs -177.6°, limits [-160.4°, 160.4°]" in res.report, res.report
    assert all("160.4°" in w.reason for w in res.feasibility.waypoints)
