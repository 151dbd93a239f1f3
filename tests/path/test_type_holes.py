"""Issue 19, item 12: the type holes of the issue, each an InvalidInput naming the field."""

from __future__ import annotations

import math

import numpy as np
import pytest

import resolver as rs
from resolver.tools.bench import line_path

ARM = rs.Arm.iiwa14()
POSES, TIMES = line_path(ARM, 20, 2.0)


@pytest.mark.parametrize(
    "make, field",
    [
        (lambda: rs.Config(2, 1, 1), "Config.shoulder"),
        (lambda: rs.Config(1, True, 1), "Config.elbow"),
        (lambda: rs.Config(1, 1, 0.5), "Config.wrist"),
        (lambda: rs.resolve("iiwa14", POSES, TIMES), "arm"),
        (lambda: rs.Scene(None), "obstacles"),
        (lambda: rs.Scene(5), "obstacles"),
        (lambda: rs.Scene(rs.Sphere(0.1, [1, 0, 0])), "obstacles"),
        (lambda: rs.resolve(ARM, POSES, TIMES * 1e-202), "times"),
        (lambda: rs.resolve(ARM, POSES, TIMES * 1e-12), "times"),
        (lambda: rs.resolve(ARM, POSES, TIMES * 1e80), "times"),
        (lambda: rs.resolve(ARM, POSES, TIMES + 0j), "times"),
        (lambda: rs.resolve(ARM, POSES, np.arange(20) > 3), "times"),
        (lambda: rs.ResolveOptions(max_iterations=True), "max_iterations"),
        (lambda: rs.ResolveOptions(joint_margin=True), "joint_margin"),
        (lambda: rs.ResolveOptions(obstacle_margin=10**400), "obstacle_margin"),
        (lambda: rs.ResolveOptions(tolerance=math.inf), "tolerance"),
        (lambda: rs.ResolveOptions(joint_weights=[True] * 7), "joint_weights"),
        (lambda: rs.NLPOptions(tolerance=True), "tolerance"),
        (lambda: rs.Arm(d_bs=10**400, d_se=0.4, d_ew=0.4, d_wf=0.1), "d_bs"),
        (lambda: ARM.fk(np.ones(7, dtype=bool)), "q"),
        (lambda: ARM.fk([True, 0, 0, 0, 0, 0, 0]), "q"),
        (lambda: ARM.fk(np.ones((3, 7), dtype=complex)), "q"),
        (lambda: ARM.ik(POSES[0], 10**400, rs.Config()), "alpha"),
    ],
)
def test_type_holes_raise_invalid_input(make, field):
    with pytest.raises(rs.InvalidInput, match=field):
        make()


def test_valid_configs_and_their_repr():
    assert repr(rs.Config(1, -1, 1)) == "Config(shoulder=+, elbow=-, wrist=+, index=2)"
    assert rs.Config(np.int64(-1), 1, 1).index == 1
    assert [c.index for c in rs.Config.all()] == list(range(8))


def test_a_slow_path_inside_the_time_bounds_still_solves():
    res = rs.resolve(ARM, POSES, TIMES * 1e3, config=0)  # 2000 s: slow and fine
    assert res.ok, res.report
