"""A small seeded battery of unseen paths: every verdict of resolve confronted with an
independent route (resolver.tools.robustness); the large one is `resolver bench robustness`."""

import numpy as np
import pytest

import resolver as rs
from resolver.tools.battery import battery
from resolver.tools.robustness import audit, validate

CASES = battery(count=12, seed=3, max_waypoints=140)


@pytest.mark.slow
@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_every_verdict_survives_its_independent_check(case):
    found = audit(case, seed=1)
    assert not found.invalid, found.invalid
    assert not found.false_infeasible, found.false_infeasible
    assert not found.q_start_failures, found.q_start_failures
    assert not found.stretch_failures, found.stretch_failures
    assert found.capped == 0


def test_the_issue_reproducer_solves_from_its_own_first_state():
    # A min-jerk line with the tool down: resolve from r.q[0] once failed as "too fast".
    from scipy.spatial.transform import Rotation

    arm = rs.Arm.iiwa14()
    n = 150
    s = np.linspace(0, 1, n)
    s = s**3 * (10 - 15 * s + 6 * s * s)
    P = np.tile(np.eye(4), (n, 1, 1))
    P[:, :3, :3] = Rotation.from_euler("y", 180, degrees=True).as_matrix()
    P[:, :3, 3] = np.array([0.45, -0.45, 0.30]) + s[:, None] * np.array([0.0, 0.9, 0.0])
    t = np.linspace(0, 3.0, n)
    a = rs.resolve(arm, P, t)
    assert a.ok, a.report
    b = rs.resolve(arm, P, t, q_start=a.q[0])
    assert b.ok, b.report
    assert b.smoothness <= 1.01 * a.smoothness
    assert np.abs(b.q[0] - a.q[0]).max() <= 1e-9
    assert not validate(arm, P, t, b.q, None, rs.ResolveOptions())
    assert all(report.capped == 0 for report in (*a.backends, *b.backends))


def test_a_start_outside_the_limits_is_refused():
    arm = rs.Arm.iiwa14()
    q = np.radians([175.0, 30, 0, -60, 0, 60, 0])  # joint 1 past its 170°
    T = arm.fk(q)
    poses = np.stack([T, T, T])
    with pytest.raises(rs.InvalidInput, match="q_start: joint 1"):
        rs.resolve(arm, poses, [0.0, 0.5, 1.0], q_start=q)


def test_a_stretch_that_the_verdict_names_makes_the_path_solve():
    # Too fast where joint 4 alone needs more time: a proof, and the stretch given works.
    arm = rs.Arm.iiwa14()
    from resolver.tools.bench import line_path

    poses, t = line_path(arm, 40, 0.8)
    res = rs.resolve(arm, poses, t, config=0)
    assert res.status is rs.Status.TOO_FAST
    factor = max(f for _, _, f in res.stretch)
    again = rs.resolve(arm, poses, t * factor * (1 + 1e-9), config=0)
    assert again.ok, again.report


def test_a_re_solve_from_the_first_state_stays_as_smooth_on_a_walls_sweep():
    # A sweep along walls (seed 2, path 38): from r.q[0] the trajectory is within 0.006 rad of
    # r's and as smooth to 2e-4, yet its centering pull, measured from the middle of its own
    # corridor, was 9× r's (its cost 1.065× r's): costs compare across calls by smoothness.
    case = battery(count=39, seed=2, max_waypoints=400)[38]
    r = rs.resolve(case.arm, case.poses, case.times, scene=case.scene)
    assert r.ok, r.report
    again = rs.resolve(case.arm, case.poses, case.times, scene=case.scene, q_start=r.q[0])
    assert again.ok, again.report
    assert np.abs(again.alpha - r.alpha).max() < 0.05
    assert again.smoothness <= 1.001 * r.smoothness


def test_a_start_held_the_wrong_way_round_a_speed_limit_still_solves():
    # A circle (seed 6, path 7) where joint 7's speed limit binds: from r.q[0], the SQP from
    # the free optimum and from the start held at α₀ both stall on the far side of the limit
    # and the grid DP-360 finds no path; from the targets' own path, entered at α₀, it solves.
    case = battery(count=8, seed=6, max_waypoints=400)[7]
    r = rs.resolve(case.arm, case.poses, case.times)
    assert r.ok, r.report
    again = rs.resolve(case.arm, case.poses, case.times, q_start=r.q[0])
    assert again.ok, again.report
    assert np.abs(again.q[0] - r.q[0]).max() <= 1e-9
    assert not validate(case.arm, case.poses, case.times, again.q, None, rs.ResolveOptions())
    assert again.smoothness <= 1.05 * r.smoothness
