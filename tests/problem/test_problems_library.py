"""The curated problems in problems/: each loads, and solves (or fails as its ``expect`` says).

The whole library takes about 10 s; the 2,000-waypoint seam is the largest at a few seconds.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import resolver as rs
from resolver.problem.load import load_problem

PROBLEMS = Path(__file__).resolve().parents[2] / "problems"
FILES = sorted(p for p in PROBLEMS.iterdir() if p.suffix in (".yaml", ".yml", ".json"))
REQUIRED = (
    "fig8_wrist_vertical",
    "table_wiping_under_shelf",
    "window_between_boxes",
    "bin_picking_past_pole",
    "seam_welding_2000",
    "infeasible_blocked_reach",
)

_solved: dict[str, tuple] = {}


def solve(name: str):
    """Load and solve a problem once per test session."""
    if name not in _solved:
        problem = load_problem(PROBLEMS / f"{name}.yaml")
        _solved[name] = (problem, problem.solve())
    return _solved[name]


def test_the_library_is_complete():
    stems = {p.stem for p in FILES}
    assert set(REQUIRED) <= stems
    assert len(FILES) >= 7
    presets = {load_problem(p).arm.name for p in FILES}
    assert {"iiwa7", "iiwa14"} <= presets
    assert any(s.startswith("iiwa7_") for s in stems)
    assert any(s.startswith("iiwa14_") for s in stems)


@pytest.mark.parametrize("path", FILES, ids=[p.stem for p in FILES])
def test_problem_meets_its_expectation(path):
    problem, result = solve(path.stem)
    assert problem.name == path.stem
    assert problem.description.strip()
    assert problem.expect.unmet(result) == ""
    if problem.expect.status is rs.Status.SOLVED:
        assert result.ok
        assert np.isfinite(result.q).all()
        # The returned joints reproduce every pose: resolve's exact check, repeated here.
        assert np.abs(problem.arm.fk(result.q) - problem.poses).max() < 1e-9
        assert (result.q >= problem.arm.lower - 1e-9).all()
        assert (result.q <= problem.arm.upper + 1e-9).all()
        if problem.scene is not None:
            margin = problem.options.obstacle_margin
            assert (problem.scene.clearance_along(problem.arm, result.q) >= margin - 1e-6).all()
    else:
        assert not result.ok


def test_fig8_the_wrist_limit_binds_and_the_elbow_drops():
    problem, result = solve("fig8_wrist_vertical")
    assert np.allclose(np.degrees([problem.arm.lower[5], problem.arm.upper[5]]), [-90, 90])
    q6 = np.degrees(np.abs(result.q[:, 5]))
    assert q6.max() <= 90 + 1e-9
    # The smoothing keeps q6 within a tenth of a degree of its limit once it gets there.
    at_limit = q6 > 89.9
    assert at_limit[-1] and not at_limit[0]
    first = int(np.argmax(at_limit))
    assert at_limit[first:].all()
    # Before the wrist limit binds the elbow stays high; afterwards it has to come down.
    assert np.ptp(result.elbow[:first, 2]) < 0.05
    assert result.elbow[-1, 2] < result.elbow[0, 2] - 0.2


def test_shelf_and_window_constrain_the_elbow():
    _, result = solve("table_wiping_under_shelf")
    assert all("shelf" in w.forbidden_by for w in result.feasibility.waypoints)
    _, result = solve("window_between_boxes")
    walls = [w for w in result.feasibility.waypoints if "left_wall" in w.forbidden_by]
    assert len(walls) == len(result.feasibility.waypoints)


def test_seam_welding_has_2000_waypoints():
    problem, result = solve("seam_welding_2000")
    assert len(problem.times) == 2000 and result.ok
