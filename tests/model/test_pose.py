"""Tests of resolver.pose: pose validation (through the public entry points) and quaternions.

Quaternions are checked against the textbook rotation-matrix formula written out in the test.
"""

from __future__ import annotations

import re

import numpy as np
import pytest
from conftest import max_abs
from hypothesis import given, settings
from hypothesis import strategies as st

import resolver as rs

ARM = rs.Arm.iiwa14()
GOOD = ARM.fk([0.3, 0.5, -0.2, 1.0, 0.4, 0.6, 0.1])

SINGLE = {
    "ik": lambda T: ARM.ik(T, 0.2, 0),
    "ik_all": lambda T: ARM.ik_all(T, 0.2),
    "circle": lambda T: ARM.circle(T),
}


def numbers_in(message: str) -> list[float]:
    return [float(x) for x in re.findall(r"-?\d+(?:\.\d+)?(?:e[-+]?\d+)?", message)]


def check_single(method: str, T, *needles: str) -> str:
    with pytest.raises(rs.InvalidInput) as info:
        SINGLE[method](T)
    message = str(info.value)
    assert message.startswith("T"), message
    for needle in needles:
        assert needle in message, message
    return message


def check_batch(T, *needles: str) -> str:
    """The bad pose sits at index 2 of 4; the message must name it."""
    Ts = np.array([GOOD, GOOD, T, GOOD])
    with pytest.raises(rs.InvalidInput) as info:
        ARM.ik_batch(Ts, 0.2, 0)
    message = str(info.value)
    assert message.startswith("poses[2]"), message
    for needle in needles:
        assert needle in message, message
    return message


# ---------------------------------------------------------------- validation


@pytest.mark.parametrize("method", list(SINGLE))
@pytest.mark.parametrize("value", [np.nan, np.inf, -np.inf])
def test_non_finite_pose_is_rejected(method, value):
    T = GOOD.copy()
    T[1, 3] = value
    check_single(method, T, "non-finite")
    T = GOOD.copy()
    T[0, 1] = value
    check_single(method, T, "non-finite")


@pytest.mark.parametrize("value", [np.nan, np.inf])
def test_non_finite_pose_in_batch_is_rejected(value):
    T = GOOD.copy()
    T[2, 0] = value
    check_batch(T, "non-finite")


@pytest.mark.parametrize("method", list(SINGLE))
@pytest.mark.parametrize("shape", [(3, 4), (4, 3), (16,), (4, 4, 1)])
def test_pose_of_wrong_shape_is_rejected(method, shape):
    T = np.zeros(shape)
    message = check_single(method, T, "4x4")
    if len(shape) == 2:
        assert str(shape) in message


def test_pose_batch_of_wrong_shape_is_rejected():
    with pytest.raises(rs.InvalidInput, match=r"^poses.*\(2, 3, 4\)"):
        ARM.ik_batch(np.zeros((2, 3, 4)), 0.0, 0)


@pytest.mark.parametrize("method", list(SINGLE))
@pytest.mark.parametrize("bad", ["abc", None, [[1, 2], [3]], {"a": 1}])
def test_non_numeric_pose_is_rejected(method, bad):
    check_single(method, bad)


@pytest.mark.parametrize("method", list(SINGLE))
@pytest.mark.parametrize("column", [0, 1, 2])
def test_non_orthonormal_rotation_is_rejected_with_its_deviation(method, column):
    T = GOOD.copy()
    T[:3, column] *= 1.01
    R = T[:3, :3]
    deviation = np.abs(R.T @ R - np.eye(3)).max()  # 1.01² - 1 = 0.0201
    message = check_single(method, T, "orthonormal")
    assert any(abs(v - deviation) <= 1e-3 * deviation for v in numbers_in(message)), message
    message = check_batch(T, "orthonormal")
    assert any(abs(v - deviation) <= 1e-3 * deviation for v in numbers_in(message)), message


@pytest.mark.parametrize("method", list(SINGLE))
def test_skewed_rotation_is_rejected(method):
    T = GOOD.copy()
    T[:3, 1] = T[:3, 1] + 0.01 * T[:3, 0]
    check_single(method, T, "orthonormal")


@pytest.mark.parametrize("method", list(SINGLE))
def test_slightly_inexact_rotation_is_accepted(method):
    T = GOOD.copy()
    T[:3, 0] *= 1.0 + 1e-9
    SINGLE[method](T)  # must not raise
    assert ARM.ik_batch(np.array([T, GOOD]), 0.2, 0).ok.all()


@pytest.mark.parametrize("method", list(SINGLE))
def test_reflection_is_rejected(method):
    T = GOOD.copy()
    T[:3, 2] *= -1.0  # columns stay orthonormal, det = -1
    assert np.linalg.det(T[:3, :3]) == pytest.approx(-1.0)
    check_single(method, T, "reflection")
    check_batch(T, "reflection")


@pytest.mark.parametrize("method", list(SINGLE))
@pytest.mark.parametrize("bottom", [(0, 0, 0, 2), (0.1, 0, 0, 1), (0, 0, 0, 0)])
def test_wrong_bottom_row_is_rejected(method, bottom):
    T = GOOD.copy()
    T[3] = bottom
    check_single(method, T, "bottom row")
    check_batch(T, "bottom row")


def test_batch_counts_the_bad_poses():
    Ts = np.array([GOOD] * 5)
    Ts[1, 0, 3] = np.nan
    Ts[3, 0, 3] = np.nan
    with pytest.raises(rs.InvalidInput, match=r"poses\[1\].*2 of 5"):
        ARM.ik_batch(Ts, 0.0, 0)


def test_errors_from_bad_poses_are_resolver_errors():
    T = GOOD.copy()
    T[3, 3] = 2.0
    for call in SINGLE.values():
        with pytest.raises(rs.ResolverError):
            call(T)


# ---------------------------------------------------------------- quaternions


def rotation_from_wxyz(w, x, y, z) -> np.ndarray:
    """The textbook rotation matrix of a quaternion (normalised first)."""
    n = np.sqrt(w * w + x * x + y * y + z * z)
    w, x, y, z = w / n, x / n, y / n, z / n
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


components = st.floats(-2.0, 2.0, allow_nan=False)
positions = st.tuples(*[st.floats(-3.0, 3.0, allow_nan=False)] * 3)


@given(components, components, components, components, positions)
@settings(derandomize=True, deadline=None, max_examples=200)
def test_pose_from_quaternion_matches_formula(w, x, y, z, position):
    norm = np.sqrt(w * w + x * x + y * y + z * z)
    if norm < 1e-3:
        return
    expected = np.eye(4)
    expected[:3, :3] = rotation_from_wxyz(w, x, y, z)
    expected[:3, 3] = position
    got_wxyz = rs.pose_from_quaternion(position, [w, x, y, z], order="wxyz")
    got_xyzw = rs.pose_from_quaternion(position, [x, y, z, w], order="xyzw")
    assert got_wxyz.shape == (4, 4)
    assert max_abs(got_wxyz, expected) <= 1e-12
    assert max_abs(got_xyzw, expected) <= 1e-12
    # q and -q are the same rotation.
    assert max_abs(rs.pose_from_quaternion(position, [-w, -x, -y, -z], "wxyz"), expected) <= 1e-12


def test_pose_from_quaternion_orders_differ():
    # The same four numbers mean different rotations in the two orders.
    q = [0.9, 0.1, 0.3, -0.2]
    a = rs.pose_from_quaternion([0, 0, 0], q, "wxyz")
    b = rs.pose_from_quaternion([0, 0, 0], q, "xyzw")
    assert max_abs(a, b) > 0.1
    assert max_abs(a[:3, :3], rotation_from_wxyz(*q)) <= 1e-12
    assert max_abs(b[:3, :3], rotation_from_wxyz(q[3], q[0], q[1], q[2])) <= 1e-12


def test_pose_from_quaternion_is_accepted_by_ik():
    T = rs.pose_from_quaternion([0.5, 0.1, 0.5], [0.0, 1.0, 0.0, 0.0], "wxyz")
    expected = np.diag([1.0, -1.0, -1.0, 1.0])
    expected[:3, 3] = [0.5, 0.1, 0.5]
    assert max_abs(T, expected) <= 1e-15
    q = ARM.ik(T, 0.3, 0)
    assert max_abs(ARM.fk(q), T) <= 1e-10


def test_pose_from_quaternion_without_order_is_rejected():
    with pytest.raises(rs.InvalidInput, match="order"):
        rs.pose_from_quaternion([0, 0, 0], [1, 0, 0, 0])


@pytest.mark.parametrize("order", [None, "WXYZ", "zyxw", "", 1])
def test_pose_from_quaternion_with_invalid_order_is_rejected(order):
    with pytest.raises(rs.InvalidInput, match="order") as info:
        rs.pose_from_quaternion([0, 0, 0], [1, 0, 0, 0], order=order)
    assert "wxyz" in str(info.value) and "xyzw" in str(info.value)


@pytest.mark.parametrize("order", ["wxyz", "xyzw"])
def test_zero_quaternion_is_rejected(order):
    with pytest.raises(rs.InvalidInput, match="quaternion"):
        rs.pose_from_quaternion([0, 0, 0], [0, 0, 0, 0], order=order)


@pytest.mark.parametrize("quat", [[1, 0, 0], [1, 0, 0, 0, 0], [[1, 0], [0, 0]]])
def test_quaternion_of_wrong_length_is_rejected(quat):
    with pytest.raises(rs.InvalidInput, match="quaternion"):
        rs.pose_from_quaternion([0, 0, 0], quat, order="wxyz")


@pytest.mark.parametrize("quat", [[np.nan, 0, 0, 1], [np.inf, 0, 0, 1], ["a", 0, 0, 1]])
def test_non_finite_quaternion_is_rejected(quat):
    with pytest.raises(rs.InvalidInput, match="quaternion"):
        rs.pose_from_quaternion([0, 0, 0], quat, order="wxyz")


@pytest.mark.parametrize("position", [[0, 0], [0, 0, 0, 0], [0, np.nan, 0], "abc"])
def test_bad_position_is_rejected(position):
    with pytest.raises(rs.InvalidInput, match="position"):
        rs.pose_from_quaternion(position, [1, 0, 0, 0], order="wxyz")
