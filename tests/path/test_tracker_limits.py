"""Issue 19, item 3 and the Tracker's type holes: a commanded q is always within the limits it
was checked against, compared as it is (not modulo 2π), and bad arguments fail at once."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

import resolver as rs

ARM = rs.Arm.iiwa14()


def _within(q: np.ndarray) -> bool:
    return bool(np.all(q >= ARM.lower - 1e-9) and np.all(q <= ARM.upper + 1e-9))


def test_after_too_fast_the_next_ok_step_is_within_the_limits():
    # The reproducer: q1 jumps from 150° to -150° on a ±170° joint. The old tracker wound q1 to
    # 224.9° (continuous with 150°) and then called it OK because its check was modulo 2π.
    tracker = rs.Tracker(ARM, q_start=np.radians([150, 40, 0, -70, 0, 60, 0]))
    target = ARM.fk(np.radians([-150, 40, 0, -70, 0, 60, 0]))
    first = tracker.step(target, 0.004)
    assert first.status is rs.TrackerStatus.TOO_FAST
    assert _within(first.q)
    # The robot has to turn q1 through 0, about 285°: the excess says so, not 75°.
    excess = float(re.search(r"([0-9.]+)× faster", first.message).group(1))
    assert excess > 285.0 / (85.0 * 0.004)
    for _ in range(3):
        step = tracker.step(target, 0.004)
        assert step.status is rs.TrackerStatus.OK
        assert _within(step.q), np.degrees(step.q)
        assert np.allclose(ARM.fk(step.q), target, atol=1e-9)


def test_random_jumps_never_report_values_outside_the_limits():
    rng = np.random.default_rng(19)
    tracker = rs.Tracker(ARM, q_start=np.radians([150, 40, 0, -70, 0, 60, 0]))
    config = tracker.config
    for _ in range(60):
        q = rng.uniform(ARM.lower * 0.95, ARM.upper * 0.95)
        q[1], q[3], q[5] = (
            abs(q[1]) * config.shoulder,
            abs(q[3]) * config.elbow * ARM.geometry.signs[3],
            abs(q[5]) * config.wrist,
        )
        if ARM.config_of(q) != config:
            continue
        T = ARM.fk(q)
        for _ in range(2):
            step = tracker.step(T, 0.004)
            if step.status in (rs.TrackerStatus.OK, rs.TrackerStatus.RATE_LIMITED):
                assert _within(step.q), (step.status, np.degrees(step.q))
            if step.status is rs.TrackerStatus.OK:
                assert np.allclose(ARM.fk(step.q), T, atol=1e-8)


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"obstacle_margin": "x"}, "obstacle_margin"),
        ({"obstacle_margin": math.nan}, "obstacle_margin"),
        ({"obstacle_margin": -0.01}, "obstacle_margin"),
        ({"obstacle_margin": True}, "obstacle_margin"),
        ({"scene": [rs.Sphere(0.1, [0.5, 0, 0.5])]}, "scene"),
        ({"scene": "table"}, "scene"),
    ],
)
def test_bad_tracker_arguments_raise_at_construction(kwargs, field):
    with pytest.raises(rs.InvalidInput, match=field):
        rs.Tracker(ARM, q_start=np.radians([10, 40, 0, -70, 0, 60, 0]), **kwargs)


def test_a_string_arm_is_refused():
    with pytest.raises(rs.InvalidInput, match="arm"):
        rs.Tracker("iiwa14", config=0)


@pytest.mark.parametrize("dt", [True, False])
def test_a_bool_time_step_is_refused(dt):
    tracker = rs.Tracker(ARM, q_start=np.radians([10, 40, 0, -70, 0, 60, 0]))
    with pytest.raises(rs.InvalidInput, match="dt"):
        tracker.step(ARM.fk(tracker.q), dt)
