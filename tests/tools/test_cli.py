"""Tests of the ``resolver`` command line (resolver.tools.cli.main), run in-process with capsys.

Solutions printed by the CLI are checked with the independent FK (conftest.poe_fk) against a
pose built by hand in the test.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from conftest import max_abs, poe_fk

import resolver as rs
from resolver.tools.cli import main

BASE_ARGS = ["ik", "--position", "0.5", "0.1", "0.5", "--rpy", "180", "0", "0", "--alpha", "30"]


def expected_pose() -> np.ndarray:
    # Roll 180° about base x: x stays, y and z flip.
    T = np.diag([1.0, -1.0, -1.0, 1.0])
    T[:3, 3] = [0.5, 0.1, 0.5]
    return T


def run_json(capsys, argv) -> dict:
    code = main(argv)
    out = capsys.readouterr().out
    assert code == 0
    return json.loads(out)


def test_ik_json_gives_eight_fk_correct_solutions(capsys):
    data = run_json(capsys, [*BASE_ARGS, "--json"])
    arm = rs.Arm.iiwa14()
    assert data["arm"] == "iiwa14"
    assert data["alpha"] == pytest.approx(math.radians(30.0), abs=1e-15)
    T = expected_pose()
    assert max_abs(np.array(data["pose"]), T) <= 1e-15
    solutions = data["solutions"]
    assert len(solutions) == 8
    Q = np.array([s["q"] for s in solutions])
    assert Q.shape == (8, 7)
    assert np.abs(poe_fk(arm, Q) - T).max() <= 1e-10
    for i, s in enumerate(solutions):
        cfg = rs.Config.from_index(i)
        assert s["index"] == i
        assert s["config"] == {"shoulder": cfg.shoulder, "elbow": cfg.elbow, "wrist": cfg.wrist}
        assert np.sign(Q[i, [1, 3, 5]]).tolist() == [cfg.shoulder, cfg.elbow, cfg.wrist]
        assert s["fk_error"] <= 1e-10
        inside = bool(np.all(Q[i] >= arm.lower) and np.all(Q[i] <= arm.upper))
        assert s["within_limits"] == inside
    # All 8 share the elbow at α = 30°.
    _, E, _ = arm.joint_points(Q)
    assert max_abs(E, arm.circle(T).elbow(math.radians(30.0))) <= 1e-12


def test_ik_text_table_has_eight_rows(capsys):
    assert main(BASE_ARGS) == 0
    out = capsys.readouterr().out
    rows = [line.split() for line in out.splitlines() if line.strip()[:1].isdigit()]
    assert [int(r[0]) for r in rows] == list(range(8))
    data = run_json(capsys, [*BASE_ARGS, "--json"])
    for row, solution in zip(rows, data["solutions"], strict=True):
        degrees = np.array([float(v) for v in row[4:11]])
        assert max_abs(degrees, np.degrees(solution["q"])) <= 1e-3
    assert "iiwa14" in out


def test_quaternion_and_matrix_give_the_same_solutions(capsys):
    reference = run_json(capsys, [*BASE_ARGS, "--json"])["solutions"]
    quat = ["ik", "--position", "0.5", "0.1", "0.5", "--alpha", "30", "--json"]
    wxyz = run_json(capsys, [*quat, "--quat", "0", "1", "0", "0", "--order", "wxyz"])
    xyzw = run_json(capsys, [*quat, "--quat", "1", "0", "0", "0", "--order", "xyzw"])
    matrix = [str(v) for v in expected_pose().ravel()]
    by_matrix = run_json(capsys, ["ik", "--matrix", *matrix, "--alpha", "30", "--json"])
    Q = np.array([s["q"] for s in reference])
    for other in (wxyz, xyzw, by_matrix):
        assert max_abs(np.array([s["q"] for s in other["solutions"]]), Q) <= 1e-9


def test_iiwa7_arm(capsys):
    data = run_json(capsys, ["ik", "--arm", "iiwa7", "--position", "0.4", "0.0", "0.6", "--json"])
    assert data["arm"] == "iiwa7"
    T = np.array(data["pose"])
    Q = np.array([s["q"] for s in data["solutions"]])
    assert np.abs(poe_fk(rs.Arm.iiwa7(), Q) - T).max() <= 1e-10


def test_unreachable_pose_exits_1(capsys):
    code = main(["ik", "--position", "2.0", "0.0", "0.5", "--rpy", "180", "0", "0"])
    captured = capsys.readouterr()
    assert code == 1
    assert "too far" in captured.err
    assert "Traceback" not in captured.err


def test_quat_without_order_exits_2(capsys):
    code = main(["ik", "--position", "0.5", "0.1", "0.5", "--quat", "0", "1", "0", "0"])
    captured = capsys.readouterr()
    assert code == 2
    assert "--order" in captured.err


def test_invalid_matrix_exits_2(capsys):
    matrix = expected_pose()
    matrix[:3, 0] *= 1.01
    code = main(["ik", "--matrix", *[str(v) for v in matrix.ravel()]])
    captured = capsys.readouterr()
    assert code == 2
    assert "orthonormal" in captured.err


def test_zero_quaternion_exits_2(capsys):
    code = main(["ik", "--quat", "0", "0", "0", "0", "--order", "wxyz"])
    assert code == 2
    assert "quaternion" in capsys.readouterr().err


def test_unknown_arm_is_an_argparse_error(capsys):
    with pytest.raises(SystemExit) as info:
        main(["ik", "--arm", "iiwa99"])
    assert info.value.code == 2
    assert "iiwa99" in capsys.readouterr().err
