"""Issue 19, items 10 and 12 (poses): a rotation accepted within 1e-6 of orthonormal is made
exact, so a pose written with 6 decimals passes the 1e-9 FK check; entries must be real."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import resolver as rs
from resolver.model.pose import as_pose_array, pose_rows
from resolver.problem import tasks

ARM = rs.Arm.iiwa14()


def rounded_pose(rpy, p, decimals=6) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("xyz", rpy, degrees=True).as_matrix()
    T[:3, 3] = p
    return np.round(T, decimals)


def orthonormality(R: np.ndarray) -> float:
    return float(np.abs(R.T @ R - np.eye(3)).max())


def test_a_six_decimal_pose_is_made_orthonormal_and_ik_closes_on_it():
    T = rounded_pose([170, 10, 35], [0.5, 0.1, 0.45])
    assert 1e-9 < orthonormality(T[:3, :3]) < 1e-6
    rows = np.array([*pose_rows(T), 0, 0, 0, 1]).reshape(4, 4)
    assert orthonormality(rows[:3, :3]) < 1e-14
    assert np.abs(rows - T).max() < 2e-6  # the nearest rotation: within the rounding
    fixed = as_pose_array(T)[0]
    np.testing.assert_allclose(fixed, rows, atol=1e-15)
    q = ARM.ik(T, 0.3, rs.Config(1, 1, 1))
    assert np.abs(ARM.fk(q) - fixed).max() < 1e-10


def test_the_callers_array_is_not_modified():
    T = rounded_pose([170, 10, 35], [0.5, 0.1, 0.45])
    before = T.copy()
    as_pose_array(np.stack([T, T]))
    np.testing.assert_array_equal(T, before)


def test_a_path_of_six_decimal_poses_passes_the_exact_check():
    start = rounded_pose([180, 0, 0], [0.5, -0.2, 0.4])
    end = rounded_pose([170, 5, 20], [0.5, 0.2, 0.4])
    poses, times = tasks.line(start, end, 40, duration=4.0)
    poses = np.round(poses, 6)  # the poses as a 6-decimal file holds them
    res = rs.resolve(ARM, poses, times, config=0)
    assert res.ok, res.report


@pytest.mark.parametrize(
    "bad",
    [
        np.eye(4, dtype=bool),
        np.eye(4, dtype=complex),
        np.eye(4).astype(str),
        [[True, False, False, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]],
        [[1 + 0j, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]],
        [["1", 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]],
    ],
)
def test_poses_of_bools_complex_numbers_or_text_are_refused(bad):
    with pytest.raises(rs.InvalidInput, match="T"):
        pose_rows(bad)
    with pytest.raises(rs.InvalidInput, match="poses"):
        as_pose_array(bad)
    with pytest.raises(rs.InvalidInput):
        ARM.ik(bad, 0.0, rs.Config(1, 1, 1))


def test_integer_poses_are_still_accepted():
    T = np.eye(4, dtype=int)
    assert pose_rows(T)[0] == 1.0
    assert as_pose_array(T).dtype == np.float64
