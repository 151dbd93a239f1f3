"""Tests of resolver.output: every format written, read back and compared with the result.

The files are also checked with the plain tools a user would reach for (json, numpy.loadtxt),
not only through read_result, so that a writer and reader sharing one mistake cannot pass.
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

import resolver as rs
from resolver.errors import InvalidInput
from resolver.tools.bench import line_path, workcell
from resolver.tools.output import CSV_HEADER, FORMATS, read_result, write_result

ARRAYS = ("t", "q", "qd", "qdd", "alpha", "clearance")


def strict_loads(text: str):
    """json.loads that refuses the non-standard NaN, Infinity and -Infinity tokens."""

    def reject(token: str):
        raise ValueError(f"non-standard JSON token {token}")

    return json.loads(text, parse_constant=reject)


@pytest.fixture(scope="module")
def arm() -> rs.Arm:
    return rs.Arm.iiwa14()


@pytest.fixture(scope="module")
def solved(arm) -> rs.Resolution:
    res = rs.resolve(arm, *line_path(arm, 100, 4.0), config=0)
    assert res.ok
    return res


@pytest.fixture(scope="module")
def solved_scene(arm) -> rs.Resolution:
    res = rs.resolve(arm, *line_path(arm, 100, 4.0), scene=workcell(), config=0)
    assert res.ok and np.isfinite(res.clearance).all()
    return res


@pytest.fixture(scope="module")
def failed(arm) -> rs.Resolution:
    poses, times = line_path(arm, 20, 4.0)
    poses = poses.copy()
    poses[:, :3, 3] *= 3.0  # about 2 m from the shoulder: beyond the 0.82 m reach
    res = rs.resolve(arm, poses, times, config=0)
    assert res.status is rs.Status.UNREACHABLE and np.isnan(res.q).all()
    return res


@pytest.fixture(params=["solved", "solved_scene", "failed"])
def result(request) -> rs.Resolution:
    return request.getfixturevalue(request.param)


def expected_config(res: rs.Resolution) -> dict | None:
    cfg = res.config
    if cfg is None:
        return None
    return {"shoulder": cfg.shoulder, "elbow": cfg.elbow, "wrist": cfg.wrist, "index": cfg.index}


# ---------------------------------------------------------------- round trips


@pytest.mark.parametrize("suffix", [".json", ".npz"])
def test_full_formats_round_trip(result, suffix, tmp_path):
    path = write_result(result, tmp_path / f"result{suffix}")
    data = read_result(path)
    for name in ARRAYS:
        expected = np.asarray(getattr(result, name))
        assert data[name].shape == expected.shape, name
        np.testing.assert_allclose(data[name], expected, rtol=0, atol=0, err_msg=name)
    assert data["schema_version"] == 1
    assert data["status"] == result.status.value
    assert data["config"] == expected_config(result)
    assert data["ok"] is bool(result.ok)
    assert data["report"] == result.report


def test_json_fields_are_plain_json(solved, arm, tmp_path):
    path = write_result(solved, tmp_path / "result.json", arm)
    data = strict_loads(path.read_text(encoding="utf-8"))
    assert data["schema_version"] == 1
    assert data["status"] == "solved" and data["ok"] is True
    assert data["config"] == {"shoulder": 1, "elbow": 1, "wrist": 1, "index": 0}
    assert data["arm"] == "iiwa14"
    assert np.array(data["q"]).shape == (100, 7)
    # Without obstacles the clearance is inf everywhere, which JSON writes as null.
    assert data["clearance"] == [None] * 100
    np.testing.assert_array_equal(read_result(path)["clearance"], np.full(100, math.inf))


def test_csv_round_trip(result, tmp_path):
    path = write_result(result, tmp_path / "result.csv")
    assert path.read_text().splitlines()[0] == CSV_HEADER == "t,q1,q2,q3,q4,q5,q6,q7,alpha"
    table = np.loadtxt(path, delimiter=",", skiprows=1)
    assert table.shape == (len(result.t), 9)
    expected = np.column_stack([result.t, result.q, result.alpha])
    np.testing.assert_array_equal(table, expected)
    data = read_result(path)
    np.testing.assert_array_equal(data["t"], result.t)
    np.testing.assert_array_equal(data["q"], result.q)
    np.testing.assert_array_equal(data["alpha"], result.alpha)


def test_npz_is_loadable_without_pickle(solved_scene, arm, tmp_path):
    path = write_result(solved_scene, tmp_path / "result.npz", arm)
    with np.load(path, allow_pickle=False) as npz:
        np.testing.assert_array_equal(npz["q"], solved_scene.q)
        np.testing.assert_array_equal(npz["clearance"], solved_scene.clearance)
        assert str(npz["status"]) == "solved"
    assert read_result(path)["arm"] == "iiwa14"


# ---------------------------------------------------------------- ROS


def test_ros_joint_trajectory(solved, tmp_path):
    path = write_result(solved, tmp_path / "result.ros.json")
    msg = strict_loads(path.read_text(encoding="utf-8"))
    assert set(msg) == {"joint_names", "points"}
    assert msg["joint_names"] == [f"iiwa_joint_{i}" for i in range(1, 8)]
    points = msg["points"]
    assert len(points) == len(solved.t)
    stamps = []
    for point in points:
        stamp = point["time_from_start"]
        assert isinstance(stamp["sec"], int) and isinstance(stamp["nanosec"], int)
        assert 0 <= stamp["nanosec"] < 1_000_000_000
        stamps.append(stamp["sec"] + stamp["nanosec"] * 1e-9)
    stamps = np.array(stamps)
    assert (np.diff(stamps) > 0).all()
    np.testing.assert_allclose(stamps, solved.t - solved.t[0], rtol=0, atol=1e-9)
    np.testing.assert_array_equal([p["positions"] for p in points], solved.q)
    np.testing.assert_array_equal([p["velocities"] for p in points], solved.qd)
    np.testing.assert_array_equal([p["accelerations"] for p in points], solved.qdd)
    back = read_result(path)
    np.testing.assert_allclose(back["t"], solved.t - solved.t[0], rtol=0, atol=1e-9)
    np.testing.assert_array_equal(back["qd"], solved.qd)


def test_ros_joint_names_follow_the_arm(solved, arm, tmp_path):
    msg = read_result(write_result(solved, tmp_path / "result.ros.json", arm))
    assert msg["joint_names"] == [f"iiwa14_joint_{i}" for i in range(1, 8)]


def test_ros_times_are_relative_and_carry_into_seconds(solved, tmp_path):
    # A start at 10 s, and a step that rounds up to a whole second in nanoseconds.
    t = 10.0 + solved.t.copy()
    t[1] = 10.0 + 0.9999999999996
    t[2:] += 1.0
    res = dataclasses.replace(solved, t=t)
    msg = strict_loads(write_result(res, tmp_path / "shifted.ros.json").read_text())
    first, second = (p["time_from_start"] for p in msg["points"][:2])
    assert first == {"sec": 0, "nanosec": 0}
    assert second == {"sec": 1, "nanosec": 0}
    stamps = np.array(
        [[p["time_from_start"][k] for k in ("sec", "nanosec")] for p in msg["points"]]
    )
    np.testing.assert_allclose(stamps[:, 0] + stamps[:, 1] * 1e-9, t - t[0], rtol=0, atol=1e-9)


# ---------------------------------------------------------------- failed results


@pytest.mark.parametrize("suffix", [".json", ".ros.json"])
def test_failed_result_writes_nulls_not_nan(failed, suffix, tmp_path):
    path = write_result(failed, tmp_path / f"failed{suffix}")
    text = path.read_text(encoding="utf-8")
    for token in ("NaN", "Infinity"):
        assert token not in text
    data = strict_loads(text)  # raises on any NaN or Infinity token
    if suffix == ".json":
        assert data["q"][0] == [None] * 7
        assert data["alpha"] == [None] * len(failed.t)
        assert data["status"] == "unreachable" and data["ok"] is False
        # The configuration that was asked for survives an unreachable path.
        assert data["config"] == {"shoulder": 1, "elbow": 1, "wrist": 1, "index": 0}
    else:
        assert data["points"][0]["positions"] == [None] * 7
    back = read_result(path)
    assert np.isnan(back["q"]).all() and back["q"].shape == (len(failed.t), 7)


# ---------------------------------------------------------------- errors


@pytest.mark.parametrize("name", ["result.txt", "result", "result.json.gz", "result.yaml"])
def test_unknown_extension_is_invalid_input(solved, name, tmp_path):
    with pytest.raises(InvalidInput) as err:
        write_result(solved, tmp_path / name)
    message = str(err.value)
    assert name in message
    for suffix in FORMATS:
        assert suffix in message
    with pytest.raises(InvalidInput, match="expected a name ending in"):
        read_result(tmp_path / name)
    assert not (tmp_path / name).exists()


def test_extension_is_case_insensitive(solved, tmp_path):
    msg = read_result(write_result(solved, tmp_path / "RESULT.ROS.JSON"))
    assert len(msg["joint_names"]) == 7
    path = write_result(solved, tmp_path / "RESULT.NPZ")
    assert path.exists() and sorted(p.name for p in tmp_path.iterdir()) == [
        "RESULT.NPZ",
        "RESULT.ROS.JSON",
    ]
    np.testing.assert_array_equal(read_result(path)["q"], solved.q)


def test_other_schema_version_is_rejected(solved, tmp_path):
    path = write_result(solved, tmp_path / "result.json")
    data = json.loads(path.read_text(encoding="utf-8"))
    data["schema_version"] = 2
    path.write_text(json.dumps(data), encoding="utf-8")
    with pytest.raises(InvalidInput, match="schema_version 2"):
        read_result(path)


def test_malformed_files_are_invalid_input(tmp_path):
    (tmp_path / "bad.json").write_text("{not json")
    with pytest.raises(InvalidInput, match="not valid JSON"):
        read_result(tmp_path / "bad.json")
    (tmp_path / "bad.ros.json").write_text('{"joint_names": []}')
    with pytest.raises(InvalidInput, match="JointTrajectory"):
        read_result(tmp_path / "bad.ros.json")
    (tmp_path / "bad.csv").write_text("a,b\n1,2\n")
    with pytest.raises(InvalidInput, match="header"):
        read_result(tmp_path / "bad.csv")
