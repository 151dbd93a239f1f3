"""Tests of resolver.circle: the redundancy circle, α on it, and the transported reference.

The circle is compared with the design document's formulas computed directly in the test
(conftest.reference_circle) and with independent elbow and wrist points (conftest.poe_points);
transport_reference with a step-by-step transport built from scipy rotations.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from conftest import (
    ARM_FACTORIES,
    ARM_NAMES,
    PI,
    custom_arm,
    max_abs,
    poe_fk,
    poe_points,
    random_q,
    reference_circle,
    wrap,
)
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

import resolver as rs

SEEDS = {name: 2000 + 11 * i for i, name in enumerate(ARM_NAMES)}


def random_poses(arm: rs.Arm, seed: int, n: int):
    rng = np.random.default_rng(seed)
    Q = random_q(arm, rng, n)
    # Keep the elbow away from stretched, so the radius is well conditioned for the reference.
    Q = Q[np.abs(np.sin(Q[:, 3])) > 1e-2]
    return Q, poe_fk(arm, Q)


@pytest.mark.parametrize("name", ARM_NAMES)
def test_circle_matches_design_formulas(name):
    arm = ARM_FACTORIES[name]()
    _, Ts = random_poses(arm, SEEDS[name], 300)
    for T in Ts:
        c = arm.circle(T)
        ref = reference_circle(arm, T)
        assert isinstance(c, rs.Circle)
        assert max_abs(c.shoulder, ref["S"]) <= 1e-15
        assert max_abs(c.wrist, ref["W"]) <= 1e-12
        assert c.distance == pytest.approx(ref["L"], abs=1e-12)
        assert max_abs(c.axis, ref["n"]) <= 1e-12
        assert max_abs(c.center, ref["M"]) <= 1e-12
        assert c.radius == pytest.approx(ref["R"], abs=1e-10)
        assert max_abs(c.e1, ref["e1"]) <= 1e-12
        assert max_abs(c.e2, ref["e2"]) <= 1e-12


@pytest.mark.parametrize("name", ARM_NAMES)
def test_elbow_lies_on_both_spheres_for_every_alpha(name):
    arm = ARM_FACTORIES[name]()
    _, Ts = random_poses(arm, SEEDS[name] + 1, 200)
    alphas = np.linspace(-PI, PI, 721)
    for T in Ts:
        c = arm.circle(T)
        E = c.elbow(alphas)
        assert E.shape == (len(alphas), 3)
        np.testing.assert_allclose(np.linalg.norm(E - c.shoulder, axis=1), arm.d_se, atol=1e-12)
        np.testing.assert_allclose(np.linalg.norm(E - c.wrist, axis=1), arm.d_ew, atol=1e-12)
        # The circle is in the plane normal to the axis through the centre, radius R.
        np.testing.assert_allclose((E - c.center) @ c.axis, 0.0, atol=1e-12)
        np.testing.assert_allclose(np.linalg.norm(E - c.center, axis=1), c.radius, atol=1e-12)
        assert c.elbow(0.3).shape == (3,)


@pytest.mark.parametrize("name", ARM_NAMES)
def test_basis_is_orthonormal_and_right_handed(name):
    arm = ARM_FACTORIES[name]()
    _, Ts = random_poses(arm, SEEDS[name] + 2, 300)
    for T in Ts:
        c = arm.circle(T)
        B = np.array([c.e1, c.e2, c.axis])
        assert max_abs(B @ B.T, np.eye(3)) <= 1e-12
        assert np.linalg.det(B) == pytest.approx(1.0, abs=1e-12)
        assert max_abs(np.cross(c.axis, c.e1), c.e2) <= 1e-12


@pytest.mark.parametrize("name", ARM_NAMES)
def test_angle_of_inverts_elbow(name):
    arm = ARM_FACTORIES[name]()
    _, Ts = random_poses(arm, SEEDS[name] + 3, 100)
    rng = np.random.default_rng(SEEDS[name] + 3)
    for T in Ts:
        c = arm.circle(T)
        for alpha in rng.uniform(-PI, PI, 20):
            got = c.angle_of(c.elbow(alpha))
            assert -PI < got <= PI
            assert wrap(got - alpha) == pytest.approx(0.0, abs=1e-9)
        assert abs(c.angle_of(c.elbow(PI))) == pytest.approx(PI, abs=1e-9)


@pytest.mark.parametrize("name", ARM_NAMES)
def test_circle_elbow_at_arm_angle_is_the_joint_elbow(name):
    arm = ARM_FACTORIES[name]()
    Q, Ts = random_poses(arm, SEEDS[name] + 4, 300)
    _, E, W = poe_points(arm, Q)
    for q, T, e, w in zip(Q, Ts, E, W, strict=True):
        c = arm.circle(T)
        assert max_abs(c.wrist, w) <= 1e-12
        assert max_abs(c.elbow(arm.arm_angle(q)), e) <= 1e-10


@pytest.mark.parametrize("name", ARM_NAMES)
def test_alpha_zero_is_the_highest_elbow(name):
    arm = ARM_FACTORIES[name]()
    _, Ts = random_poses(arm, SEEDS[name] + 5, 100)
    alphas = np.linspace(-PI, PI, 20001)
    checked = 0
    for T in Ts:
        c = arm.circle(T)
        z = c.elbow(alphas)[:, 2]
        if np.ptp(z) < 1e-3:  # the axis is nearly vertical: the height barely changes
            continue
        checked += 1
        assert abs(alphas[np.argmax(z)]) <= 2 * (2 * PI / 20000)
        assert c.elbow(0.0)[2] >= z.max() - 1e-12
    assert checked >= 80


def test_alpha_zero_points_towards_a_custom_reference():
    v = np.array([1.0, 0.5, 0.2])
    arm = custom_arm(reference=v)
    v = v / np.linalg.norm(v)
    _, Ts = random_poses(arm, 77, 100)
    alphas = np.linspace(-PI, PI, 20001)
    checked = 0
    for T in Ts:
        c = arm.circle(T)
        ref = reference_circle(arm, T, reference=v)
        assert max_abs(c.e1, ref["e1"]) <= 1e-12
        height = c.elbow(alphas) @ v
        if np.ptp(height) < 1e-3:
            continue
        checked += 1
        assert abs(alphas[np.argmax(height)]) <= 2 * (2 * PI / 20000)
    assert checked >= 80


def test_alpha_turns_right_handed_about_the_axis():
    arm = rs.Arm.iiwa14()
    T = poe_fk(arm, np.array([0.2, 0.7, -0.3, 1.2, 0.4, -0.5, 0.1]))
    c = arm.circle(T)
    d = 1e-6
    velocity = (c.elbow(d) - c.elbow(-d)) / (2 * d)
    expected = np.cross(c.axis, c.elbow(0.0) - c.center)
    assert max_abs(velocity, expected) <= 1e-8


def test_unreachable_circle_raises():
    arm = rs.Arm.iiwa14()
    T = np.eye(4)
    T[:3, 3] = [1.5, 0.0, 0.5]
    with pytest.raises(rs.Unreachable, match="too far"):
        arm.circle(T)


def test_bad_pose_for_circle_raises_invalid_input():
    arm = rs.Arm.iiwa14()
    T = np.eye(4)
    T[0, 3] = np.nan
    with pytest.raises(rs.InvalidInput, match="T"):
        arm.circle(T)


# ---------------------------------------------------------------- transport_reference


def random_path(rng: np.random.Generator, n: int, step: float = 0.05) -> np.ndarray:
    axes = [rng.normal(size=3)]
    axes[0] /= np.linalg.norm(axes[0])
    for _ in range(n - 1):
        a = axes[-1] + step * rng.normal(size=3)
        axes.append(a / np.linalg.norm(a))
    return np.array(axes)


def transport_by_scipy(axes: np.ndarray, e1_start: np.ndarray) -> np.ndarray:
    """Independent parallel transport: rotate by the minimal rotation between axes."""
    e = e1_start - (e1_start @ axes[0]) * axes[0]
    out = [e / np.linalg.norm(e)]
    for a, b in itertools.pairwise(axes):
        cross = np.cross(a, b)
        s = np.linalg.norm(cross)
        angle = math.atan2(s, float(a @ b))
        rotvec = np.zeros(3) if s == 0 else cross / s * angle
        out.append(Rotation.from_rotvec(rotvec).apply(out[-1]))
    return np.array(out)


def test_transport_keeps_unit_normal_rows():
    rng = np.random.default_rng(31)
    for _ in range(20):
        axes = random_path(rng, 200)
        out = rs.transport_reference(axes, rng.normal(size=3))
        assert out.shape == axes.shape
        np.testing.assert_allclose(np.linalg.norm(out, axis=1), 1.0, atol=1e-12)
        np.testing.assert_allclose(np.sum(out * axes, axis=1), 0.0, atol=1e-12)


def test_transport_matches_independent_transport():
    rng = np.random.default_rng(32)
    for _ in range(20):
        axes = random_path(rng, 200)
        e0 = rng.normal(size=3)
        assert max_abs(rs.transport_reference(axes, e0), transport_by_scipy(axes, e0)) <= 1e-10


@given(
    st.floats(0.05, 3.0),
    st.floats(-PI, PI),
    st.integers(2, 60),
)
@settings(derandomize=True, deadline=None, max_examples=60)
def test_transport_about_a_fixed_axis_is_the_rotation(total, start, steps):
    # Axes turning about a fixed unit u normal to them (a great circle): parallel transport
    # is the same rotation applied to e1.
    u = np.array([1.0, -2.0, 0.5])
    u /= np.linalg.norm(u)
    n0 = np.cross(u, [0.0, 0.0, 1.0])
    n0 /= np.linalg.norm(n0)
    angles = start + np.linspace(0.0, total, steps)
    rots = Rotation.from_rotvec(angles[:, None] * u[None, :])
    axes = rots.apply(n0)
    e_start = rots[0].apply(u)  # normal to axes[0]
    out = rs.transport_reference(axes, e_start)
    assert max_abs(out, np.broadcast_to(u, out.shape)) <= 1e-12
    e_start = rots[0].apply(np.cross(u, n0))
    out = rs.transport_reference(axes, e_start)
    expected = rots.apply(np.cross(u, n0))
    assert max_abs(out, expected) <= 1e-12


def test_transport_rejects_reversed_axes():
    axes = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, -1.0]])
    with pytest.raises(rs.InvalidInput, match="axes"):
        rs.transport_reference(axes, [1.0, 0.0, 0.0])


def test_transport_rejects_start_parallel_to_the_axis():
    axes = np.array([[0.0, 0.0, 1.0], [0.0, 0.1, 0.995]])
    with pytest.raises(rs.InvalidInput, match="e1_start"):
        rs.transport_reference(axes, [0.0, 0.0, 2.0])
