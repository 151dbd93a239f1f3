"""The problem-file commands of the CLI: solve, check and arcs, with their exit codes."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import resolver as rs
from resolver.tools.cli import main

PROBLEMS = Path(__file__).resolve().parents[2] / "problems"


@pytest.mark.slow
def test_solve_writes_outputs_and_a_plot(tmp_path, capsys):
    out_json = tmp_path / "fig8.json"
    out_ros = tmp_path / "fig8.ros.json"
    figure = tmp_path / "fig8.png"
    code = main(
        [
            "solve",
            str(PROBLEMS / "fig8_wrist_vertical.yaml"),
            "-o",
            str(out_json),
            "-o",
            str(out_ros),
            "--plot",
            str(figure),
        ]
    )
    printed = capsys.readouterr().out
    assert code == 0
    assert "resolve: solved" in printed
    data = json.loads(out_json.read_text())
    problem = rs.load_problem(PROBLEMS / "fig8_wrist_vertical.yaml")
    q = np.array(data["q"])
    # The written joints reach the problem's poses (checked through FK here).
    assert np.abs(problem.arm.fk(q) - problem.poses).max() <= 1e-9
    assert len(json.loads(out_ros.read_text())["points"]) == len(problem.times)
    assert figure.stat().st_size > 10_000


def test_long_problems_show_progress_on_stderr(tmp_path, capsys, monkeypatch):
    """A problem past the threshold gets rich progress bars, one per stage, on stderr; the
    report still goes to stdout. The threshold is lowered so a small problem qualifies."""
    import resolver.tools.cli as cli

    monkeypatch.setattr(cli, "PROGRESS_FROM", 10)
    code = main(["solve", str(PROBLEMS / "fig8_wrist_vertical.yaml")])
    captured = capsys.readouterr()
    assert code == 0
    assert "resolve: solved" in captured.out
    for stage in ("feasibility", "smoothing", "exact check"):
        assert stage in captured.err, captured.err
    assert "resolve: solved" not in captured.err


def test_solve_of_the_infeasible_problem_exits_1_with_its_cause(capsys):
    code = main(["solve", str(PROBLEMS / "infeasible_blocked_reach.yaml")])
    printed = capsys.readouterr().out
    assert code == 1
    assert "no feasible α" in printed and "duct_top" in printed


@pytest.mark.parametrize(
    ("content", "path"),
    [
        ("schema_version: 1\nname: x\n", "description"),
        ("schema_version: 2\n", "schema_version"),
        ("schema_version: 1\nname: [unclosed\n", "line"),
    ],
)
def test_bad_files_exit_2_naming_the_field(tmp_path, capsys, content, path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(content)
    for command in ("check", "solve"):
        assert main([command, str(bad)]) == 2
        assert path in capsys.readouterr().err


def test_check_summarises_a_valid_file(capsys):
    assert main(["check", str(PROBLEMS / "window_between_boxes.yaml")]) == 0
    printed = capsys.readouterr().out
    assert "valid" in printed and "150 waypoints" in printed


def test_arcs_lists_feasible_arcs_and_their_causes(capsys):
    path = PROBLEMS / "window_between_boxes.yaml"
    assert main(["arcs", str(path), "--waypoint", "10"]) == 0
    printed = capsys.readouterr().out
    problem = rs.load_problem(path)
    T = problem.poses[10]
    free = problem.scene.obstacle_arcs(problem.arm, T, problem.options.obstacle_margin).free
    expected = problem.arm.feasible_arcs(T, problem.config, problem.options.joint_margin) & free
    assert f"feasible {expected}" in printed
    assert "left_wall forbids" in printed
    assert main(["arcs", str(path), "--waypoint", "100000"]) == 2
    assert "--waypoint" in capsys.readouterr().err
