"""Issue 19, item 8: the velocities a result reports (qd, into JSON, NPZ and ROS files) satisfy
the limits the exact check enforced on the forward differences."""

from __future__ import annotations

import numpy as np

import resolver as rs
from resolver.path.check import finite_differences
from resolver.tools.bench import line_path

ARM = rs.Arm.iiwa14()


def test_interior_velocities_are_the_second_order_central_differences():
    rng = np.random.default_rng(8)
    t = np.cumsum(rng.uniform(0.01, 0.1, 50))
    q = rng.normal(size=(50, 7))
    qd, _ = finite_differences(q, t)
    # numpy's own non-uniform formula, an independent route for the interior.
    np.testing.assert_allclose(qd[1:-1], np.gradient(q, t, axis=0)[1:-1], rtol=1e-10, atol=1e-10)


def test_interior_accelerations_are_the_checked_second_differences():
    rng = np.random.default_rng(9)
    t = np.cumsum(rng.uniform(0.01, 0.1, 40))
    q = rng.normal(size=(40, 7))
    _, qdd = finite_differences(q, t)
    for k in range(1, 39):
        h0, h1 = t[k] - t[k - 1], t[k + 1] - t[k]
        expected = 2.0 * ((q[k + 1] - q[k]) / h1 - (q[k] - q[k - 1]) / h0) / (h0 + h1)
        np.testing.assert_allclose(qdd[k], expected, rtol=1e-9, atol=1e-9)


def test_velocities_never_exceed_the_largest_forward_difference():
    rng = np.random.default_rng(10)
    for _ in range(50):
        n = int(rng.integers(3, 30))
        t = np.cumsum(rng.uniform(1e-3, 1.0, n))
        q = rng.normal(size=(n, 7))
        qd, _ = finite_differences(q, t)
        bound = np.abs(np.diff(q, axis=0) / np.diff(t)[:, None]).max(axis=0)
        assert (np.abs(qd) <= bound * (1 + 1e-12)).all()


def test_the_end_velocity_does_not_overshoot_a_decelerating_start():
    # The forward differences are 0.97 and 0.90 of the limit: the old second-order end
    # extrapolated qd[0] to 1.005 of it.
    v = ARM.velocity[0]
    t = np.array([0.0, 0.01, 0.02, 0.03])
    q = np.zeros((4, 7))
    q[1:, 0] = np.cumsum([0.97 * v * 0.01, 0.90 * v * 0.01, 0.5 * v * 0.01])
    qd, _ = finite_differences(q, t)
    assert abs(qd[0, 0]) <= v
    np.testing.assert_allclose(qd[0, 0], 0.97 * v)


def test_a_solved_fast_path_reports_velocities_within_the_limits():
    for duration in (1.2, 0.9, 0.7):
        res = rs.resolve(ARM, *line_path(ARM, 60, duration), config=0)
        if not res.ok:
            continue
        ratio = np.abs(res.qd) / ARM.velocity
        steps = np.abs(np.diff(res.q, axis=0)) / np.diff(res.t)[:, None] / ARM.velocity
        assert ratio.max() <= steps.max() * (1 + 1e-12) <= 1 + 1e-9
