"""Tests of resolver.arm: construction and validation, presets, FK, joint points, Jacobian.

FK is checked against an independent product-of-exponentials implementation (conftest.poe_fk),
the Jacobian against central finite differences of FK.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import (
    ARM_FACTORIES,
    custom_tool,
    max_abs,
    poe_fk,
    poe_points,
    random_q,
)
from scipy.spatial.transform import Rotation

import resolver as rs

BASE = dict(d_bs=0.36, d_se=0.42, d_ew=0.40, d_wf=0.126)


def make(**overrides) -> rs.Arm:
    kwargs = dict(BASE)
    kwargs.update(overrides)
    return rs.Arm(**kwargs)


# ---------------------------------------------------------------- presets


def test_iiwa14_preset_matches_the_design_table():
    arm = rs.Arm.iiwa14()
    assert (arm.d_bs, arm.d_se, arm.d_ew, arm.d_wf) == (0.360, 0.420, 0.400, 0.126)
    np.testing.assert_array_equal(arm.signs, [1, 1, 1, -1, 1, 1, 1])
    limits = np.array([170, 120, 170, 120, 170, 120, 175]) * math.pi / 180
    np.testing.assert_allclose(arm.upper, limits, rtol=0, atol=1e-15)
    np.testing.assert_allclose(arm.lower, -limits, rtol=0, atol=1e-15)
    speeds = np.array([85, 85, 100, 75, 130, 135, 135]) * math.pi / 180
    np.testing.assert_allclose(arm.velocity, speeds, rtol=0, atol=1e-15)
    assert arm.lower.shape == arm.upper.shape == arm.velocity.shape == (7,)


def test_iiwa7_preset_matches_the_design_table():
    arm = rs.Arm.iiwa7()
    assert (arm.d_bs, arm.d_se, arm.d_ew, arm.d_wf) == (0.340, 0.400, 0.400, 0.126)
    np.testing.assert_array_equal(arm.signs, [1, 1, 1, -1, 1, 1, 1])
    limits = np.array([170, 120, 170, 120, 170, 120, 175]) * math.pi / 180
    np.testing.assert_allclose(arm.upper, limits, rtol=0, atol=1e-15)
    np.testing.assert_allclose(arm.lower, -limits, rtol=0, atol=1e-15)
    speeds = np.array([98, 98, 100, 130, 140, 180, 180]) * math.pi / 180
    np.testing.assert_allclose(arm.velocity, speeds, rtol=0, atol=1e-15)


def test_arm_arrays_are_read_only():
    arm = rs.Arm.iiwa14()
    with pytest.raises(ValueError):
        arm.lower[0] = 0.0
    with pytest.raises(ValueError):
        arm.velocity[0] = 0.0


# ---------------------------------------------------------------- forward kinematics


@pytest.mark.parametrize("name", list(ARM_FACTORIES))
def test_fk_matches_product_of_exponentials(name):
    arm = ARM_FACTORIES[name]()
    rng = np.random.default_rng(8)
    Q = random_q(arm, rng, 3000)
    # Also far outside the limits: FK itself has no limits.
    Q = np.vstack([Q, rng.uniform(-2 * math.pi, 2 * math.pi, (500, 7))])
    ref = poe_fk(arm, Q)
    assert max_abs(arm.fk(Q), ref) <= 1e-12
    for i in range(0, len(Q), 17):
        T = arm.fk(Q[i])
        assert T.shape == (4, 4)
        assert max_abs(T, ref[i]) <= 1e-12


@pytest.mark.parametrize("name", list(ARM_FACTORIES))
def test_fk_batch_equals_per_row_fk(name):
    arm = ARM_FACTORIES[name]()
    Q = random_q(arm, np.random.default_rng(81), 400)
    batch = arm.fk(Q)
    assert batch.shape == (400, 4, 4)
    rows = np.array([arm.fk(q) for q in Q])
    assert max_abs(batch, rows) <= 1e-12
    # Lists and tuples are accepted like arrays.
    assert max_abs(arm.fk(Q[0].tolist()), rows[0]) <= 1e-15
    assert max_abs(arm.fk(tuple(Q[1])), rows[1]) <= 1e-15


def test_fk_zero_pose_points_straight_up():
    for arm in (rs.Arm.iiwa14(), rs.Arm.iiwa7()):
        expected = np.eye(4)
        expected[2, 3] = arm.d_bs + arm.d_se + arm.d_ew + arm.d_wf
        assert max_abs(arm.fk(np.zeros(7)), expected) <= 1e-15


def test_fk_by_hand_for_a_single_joint():
    # Only q2 = 90°: the arm above the shoulder lies along base +x (Ry(+90°) maps z to x).
    arm = rs.Arm.iiwa14()
    T = arm.fk([0, math.pi / 2, 0, 0, 0, 0, 0])
    reach = arm.d_se + arm.d_ew + arm.d_wf
    np.testing.assert_allclose(T[:3, 3], [reach, 0, arm.d_bs], atol=1e-15)
    np.testing.assert_allclose(T[:3, 2], [1, 0, 0], atol=1e-15)
    # Joint 4 turns about -y on the iiwa: q4 = +90° bends the forearm towards -x.
    T = arm.fk([0, 0, 0, math.pi / 2, 0, 0, 0])
    np.testing.assert_allclose(
        T[:3, 3], [-(arm.d_ew + arm.d_wf), 0, arm.d_bs + arm.d_se], atol=1e-15
    )


def test_tool_transform_is_applied_after_the_flange():
    tool = custom_tool()
    bare = make(name="bare")
    tooled = make(tool=tool, name="tooled")
    Q = random_q(bare, np.random.default_rng(3), 200)
    assert max_abs(tooled.fk(Q), bare.fk(Q) @ tool) <= 1e-14
    assert max_abs(tooled.fk(Q[0]), bare.fk(Q[0]) @ tool) <= 1e-14


@pytest.mark.parametrize("name", list(ARM_FACTORIES))
def test_joint_points_match_product_of_exponentials(name):
    arm = ARM_FACTORIES[name]()
    Q = random_q(arm, np.random.default_rng(9), 500)
    S, E, W = arm.joint_points(Q)
    Sr, Er, Wr = poe_points(arm, Q)
    assert S.shape == E.shape == W.shape == (500, 3)
    assert max_abs(S, Sr) <= 1e-15
    assert max_abs(E, Er) <= 1e-12
    assert max_abs(W, Wr) <= 1e-12
    # Link lengths are preserved.
    np.testing.assert_allclose(np.linalg.norm(E - S, axis=1), arm.d_se, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(W - E, axis=1), arm.d_ew, atol=1e-12)
    s, e, w = arm.joint_points(Q[5])
    assert s.shape == e.shape == w.shape == (3,)
    assert max_abs(e, Er[5]) <= 1e-12 and max_abs(w, Wr[5]) <= 1e-12


# ---------------------------------------------------------------- Jacobian


def _fd_jacobian(arm: rs.Arm, q: np.ndarray, h: float = 1e-6) -> np.ndarray:
    J = np.zeros((6, 7))
    R0 = arm.fk(q)[:3, :3]
    for i in range(7):
        dq = np.zeros(7)
        dq[i] = h
        Tp, Tm = arm.fk(q + dq), arm.fk(q - dq)
        J[:3, i] = (Tp[:3, 3] - Tm[:3, 3]) / (2 * h)
        dR = (Tp[:3, :3] - Tm[:3, :3]) / (2 * h)
        Omega = dR @ R0.T
        Omega = 0.5 * (Omega - Omega.T)  # skew part
        J[3:, i] = [Omega[2, 1], Omega[0, 2], Omega[1, 0]]
    return J


@pytest.mark.parametrize("name", list(ARM_FACTORIES))
def test_jacobian_matches_finite_differences(name):
    arm = ARM_FACTORIES[name]()
    rng = np.random.default_rng(21)
    for q in random_q(arm, rng, 40):
        J = arm.jacobian(q)
        assert J.shape == (6, 7)
        assert max_abs(J, _fd_jacobian(arm, q)) <= 1e-6


def test_jacobian_angular_rows_are_the_signed_joint_axes_at_zero():
    arm = make(signs=(-1, 1, -1, 1, 1, -1, 1))
    J = arm.jacobian(np.zeros(7))
    z, y = [0, 0, 1], [0, 1, 0]
    axes = np.array([z, y, z, y, z, y, z]) * np.array([-1, 1, -1, 1, 1, -1, 1])[:, None]
    np.testing.assert_allclose(J[3:].T, axes, atol=1e-15)
    # Joints along the TCP's own axis do not move it.
    np.testing.assert_allclose(J[:3, [0, 2, 4, 6]], 0.0, atol=1e-15)


# ---------------------------------------------------------------- bad input


LENGTHS = ("d_bs", "d_se", "d_ew", "d_wf")


@pytest.mark.parametrize("length", LENGTHS)
@pytest.mark.parametrize("value", [-0.1, 0.0, float("nan"), float("inf")])
def test_bad_length_is_rejected_naming_the_field(length, value):
    with pytest.raises(rs.InvalidInput, match=length):
        make(**{length: value})


@pytest.mark.parametrize("length", LENGTHS)
def test_non_numeric_length_is_rejected(length):
    with pytest.raises(rs.InvalidInput, match=length):
        make(**{length: "0.4"})


@pytest.mark.parametrize("bad", [0, 2])
def test_sign_other_than_plus_minus_one_is_rejected(bad):
    signs = [1, 1, 1, -1, 1, 1, 1]
    signs[3] = bad
    with pytest.raises(rs.InvalidInput, match="signs"):
        make(signs=signs)


def test_wrong_number_of_signs_is_rejected():
    with pytest.raises(rs.InvalidInput, match="signs"):
        make(signs=[1] * 6)


@pytest.mark.parametrize("gap", [0.0, 0.5])
def test_lower_not_below_upper_is_rejected(gap):
    lower = -np.ones(7)
    upper = np.ones(7)
    lower[2] = upper[2] + gap
    with pytest.raises(rs.InvalidInput, match="lower") as info:
        make(lower=lower, upper=upper)
    assert "upper" in str(info.value) and "joint 3" in str(info.value)


@pytest.mark.parametrize("field", ["lower", "upper", "velocity"])
def test_wrong_shape_of_a_limit_vector_is_rejected(field):
    value = {"lower": -np.ones(6), "upper": np.ones(6), "velocity": np.ones(6)}[field]
    with pytest.raises(rs.InvalidInput, match=field) as info:
        make(**{field: value})
    assert "(7,)" in str(info.value)


@pytest.mark.parametrize("field", ["lower", "upper", "velocity"])
def test_non_finite_limit_vector_is_rejected(field):
    value = np.ones(7) if field != "lower" else -np.ones(7)
    value[4] = np.nan
    with pytest.raises(rs.InvalidInput, match=field):
        make(**{field: value})


@pytest.mark.parametrize("bad", [0.0, -1.0])
def test_non_positive_velocity_is_rejected(bad):
    velocity = np.ones(7)
    velocity[5] = bad
    with pytest.raises(rs.InvalidInput, match="velocity") as info:
        make(velocity=velocity)
    assert "joint 6" in str(info.value)


def test_non_positive_acceleration_is_rejected():
    with pytest.raises(rs.InvalidInput, match="acceleration"):
        make(acceleration=np.r_[np.ones(6), 0.0])


def test_non_orthonormal_tool_is_rejected():
    tool = custom_tool()
    tool[:3, 1] *= 1.01
    with pytest.raises(rs.InvalidInput, match="tool") as info:
        make(tool=tool)
    assert "orthonormal" in str(info.value)


def test_reflecting_tool_is_rejected():
    tool = np.diag([1.0, 1.0, -1.0, 1.0])
    with pytest.raises(rs.InvalidInput, match="tool"):
        make(tool=tool)


def test_tool_of_wrong_shape_is_rejected():
    with pytest.raises(rs.InvalidInput, match="tool"):
        make(tool=np.eye(3))


def test_zero_reference_is_rejected():
    with pytest.raises(rs.InvalidInput, match="reference"):
        make(reference=(0.0, 0.0, 0.0))


def test_reference_of_wrong_shape_is_rejected():
    with pytest.raises(rs.InvalidInput, match="reference"):
        make(reference=(0.0, 1.0))


def test_non_numeric_reference_is_rejected():
    with pytest.raises(rs.InvalidInput, match="reference"):
        make(reference="abc")


def test_errors_are_resolver_errors_and_value_errors():
    assert issubclass(rs.InvalidInput, rs.ResolverError)
    assert issubclass(rs.Unreachable, rs.ResolverError)
    assert issubclass(rs.Infeasible, rs.ResolverError)
    assert issubclass(rs.ResolverError, ValueError)


@pytest.mark.parametrize("method", ["fk", "jacobian", "joint_points", "arm_angle", "config_of"])
@pytest.mark.parametrize(
    "q", [np.zeros(6), np.r_[np.zeros(6), np.nan], "abcdefg", [0.0] * 6 + [None]]
)
def test_bad_joint_vector_is_rejected_naming_q(method, q):
    arm = rs.Arm.iiwa14()
    with pytest.raises(rs.InvalidInput, match=r"^q[:\[]"):
        getattr(arm, method)(q)


def test_bad_joint_batch_is_rejected_naming_q():
    arm = rs.Arm.iiwa14()
    Q = np.zeros((5, 7))
    Q[3, 2] = np.inf
    for method in ("fk", "joint_points", "arm_angle"):
        with pytest.raises(rs.InvalidInput, match=r"q\[3\]"):
            getattr(arm, method)(Q)
        with pytest.raises(rs.InvalidInput, match=r"^q:"):
            getattr(arm, method)(np.zeros((5, 6)))


def test_within_limits():
    arm = rs.Arm.iiwa14()
    q = np.zeros(7)
    assert arm.within_limits(q)
    q[3] = math.radians(121)
    assert not arm.within_limits(q)
    Q = np.zeros((3, 7))
    Q[1, 6] = -math.radians(176)
    np.testing.assert_array_equal(arm.within_limits(Q), [True, False, True])


def test_custom_reference_is_normalised():
    arm = make(reference=(0.0, 3.0, 4.0))
    np.testing.assert_allclose(arm.reference, [0.0, 0.6, 0.8], atol=1e-15)


def test_rotation_only_tool_keeps_tcp_position():
    tool = np.eye(4)
    tool[:3, :3] = Rotation.from_rotvec([0.0, 0.0, 0.9]).as_matrix()
    arm = make(tool=tool)
    bare = make()
    q = np.array([0.3, -0.4, 0.5, 1.0, -0.2, 0.7, 0.1])
    np.testing.assert_allclose(arm.fk(q)[:3, 3], bare.fk(q)[:3, 3], atol=1e-15)
