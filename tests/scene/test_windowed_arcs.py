"""Scene.obstacle_arcs_within: obstacle arcs certified only inside a window of α per pose,
against the whole circle's certificate and against dense sampling of the clearance from FK."""

from __future__ import annotations

import numpy as np
import pytest
from trajectory_helpers import blind_line

import resolver as rs
from resolver.scene.certify import ARC_TOL, _knots_within

MARGIN = 0.02
HALF_WIDTH = 0.5  # rad


def _wall_at_elbow(arm: rs.Arm, pose: np.ndarray, alpha: float) -> rs.Box:
    """A thin wall facing the elbow of ``pose`` at ``alpha`` from just beyond it, so that it
    forbids the α around ``alpha`` and leaves the rest of the circle."""
    circle = arm.circle(pose)
    elbow = circle.elbow(alpha)
    out = (elbow - circle.center) / np.linalg.norm(elbow - circle.center)
    side = np.cross(circle.axis, out)
    frame = np.eye(4)
    frame[:3, :3] = np.column_stack([out, side, np.cross(out, side)])
    frame[:3, 3] = elbow + 0.06 * out
    return rs.Box(name="wall", size=[0.03, 0.5, 0.5], pose=frame)


@pytest.fixture(scope="module")
def wall_case():
    arm, poses, _, blind = blind_line(9, 3.0)
    alphas = np.asarray(arm.arm_angle(blind.q))
    scene = rs.Scene([_wall_at_elbow(arm, poses[4], float(alphas[4]))])
    windows = np.column_stack([alphas - HALF_WIDTH, alphas + HALF_WIDTH])
    return arm, poses, scene, alphas, windows


def test_inside_the_window_the_arcs_are_those_of_the_whole_circle(wall_case):
    arm, poses, scene, _, windows = wall_case
    inside = scene.obstacle_arcs_within(arm, poses, MARGIN, windows)
    whole = scene.obstacle_arcs_along(arm, poses, MARGIN)
    assert any("wall" in arcs.forbidden_by for arcs in inside)  # it forbids α in some window
    assert sum(not arcs.certified.is_full for arcs in inside) >= 3
    for k, (lo, hi) in enumerate(windows):
        window = rs.ArcSet([(lo, hi)])
        # A box is sampled: the window, not more (the whole circle if it is not near at all).
        assert inside[k].certified in (window, rs.ArcSet.full()), k
        found = inside[k].forbidden_by.get("wall", rs.ArcSet.empty()) & window
        expected = whole[k].forbidden_by.get("wall", rs.ArcSet.empty()) & window
        assert found.isclose(expected, 10 * ARC_TOL), (k, found, expected)
        assert (inside[k].free & window).isclose(whole[k].free & window, 10 * ARC_TOL), k


def test_window_arcs_hold_against_dense_sampling(wall_case):
    """Free α of the window are clear by FK; α inside a forbidden arc are too close."""
    arm, poses, scene, _, windows = wall_case
    inside = scene.obstacle_arcs_within(arm, poses, MARGIN, windows)
    checked_close = 0
    for k, (lo, hi) in enumerate(windows):
        forbidden = inside[k].forbidden_by.get("wall", rs.ArcSet.empty())
        alphas = np.linspace(lo, hi, 801)
        q = np.array([arm.ik(poses[k], a, 0) for a in alphas])
        clearance = scene.clearance_along(arm, q)
        banned = forbidden.contains(alphas)
        assert (inside[k].free.contains(alphas) == ~banned).all(), k
        assert (clearance[~banned] >= MARGIN - 1e-9).all(), k
        # Away from the ends (where the certifier's tolerance lies), forbidden means close.
        deep = forbidden.shrink(10 * ARC_TOL).contains(alphas)
        assert (clearance[deep] < MARGIN + 1e-9).all(), k
        checked_close += int(deep.sum())
    assert checked_close > 0


def test_only_the_window_is_sampled(wall_case):
    """Outside its window a pose's sampled obstacle claims nothing: a window away from the
    wall finds no forbidden α, where the whole circle finds some."""
    arm, poses, scene, alphas, _ = wall_case
    whole = scene.obstacle_arcs_along(arm, poses[4:5], MARGIN)[0]
    assert "wall" in whole.forbidden_by
    across = alphas[4] + np.pi
    inside = scene.obstacle_arcs_within(
        arm, poses[4:5], MARGIN, np.array([[across - 0.3, across + 0.3]])
    )[0]
    assert "wall" not in inside.forbidden_by
    assert inside.free == inside.certified == rs.ArcSet([(across - 0.3, across + 0.3)])


def test_closed_forms_come_whole(wall_case):
    """A sphere needs no sampling: its certificate covers the whole circle, window or not."""
    arm, poses, _, alphas, windows = wall_case
    elbow = arm.circle(poses[4]).elbow(float(alphas[4]))
    ball = rs.Scene([rs.Sphere(name="ball", radius=0.05, center=elbow)])
    inside = ball.obstacle_arcs_within(arm, poses, MARGIN, windows)
    whole = ball.obstacle_arcs_along(arm, poses, MARGIN)
    for a, b in zip(inside, whole, strict=True):
        assert a.certified.is_full
        assert a.free.isclose(b.free, 1e-12)


def test_poses_with_nothing_near_come_whole(wall_case):
    arm, poses, _, _, windows = wall_case
    far = rs.Scene([rs.Sphere(name="far", radius=0.05, center=[-3.0, 0.0, 0.3])])
    for arcs in far.obstacle_arcs_within(arm, poses, MARGIN, windows):
        assert arcs.certified.is_full and arcs.free.is_full and not arcs.forbidden_by
    far_box = np.eye(4)
    far_box[:3, 3] = [-3.0, 0.0, 0.3]
    boxed = rs.Scene([rs.Box(name="far", size=[0.1, 0.1, 0.1], pose=far_box)])
    for arcs in boxed.obstacle_arcs_within(arm, poses, MARGIN, windows):
        assert arcs.certified.is_full and arcs.free.is_full and not arcs.forbidden_by


@pytest.mark.parametrize(
    ("windows", "match"),
    [
        (np.zeros((3, 2)), r"windows: expected a finite \(9, 2\)"),
        (np.full((9, 2), np.nan), r"windows: expected a finite \(9, 2\)"),
        (np.tile([0.0, 7.0], (9, 1)), r"windows\[0\]: expected 0 < hi − lo < 2π"),
        (np.tile([1.0, 1.0], (9, 1)), r"windows\[0\]: expected 0 < hi − lo < 2π"),
    ],
)
def test_bad_windows_are_refused(wall_case, windows, match):
    arm, poses, scene, _, _ = wall_case
    with pytest.raises(rs.InvalidInput, match=match):
        scene.obstacle_arcs_within(arm, poses, MARGIN, windows)


def test_first_round_knots_in_windows_are_each_intervals_ends_and_the_edges_between():
    rng = np.random.default_rng(4)
    edges = np.linspace(-np.pi, np.pi, 25)
    within = []
    for _ in range(30):
        cuts = np.sort(rng.uniform(-np.pi, np.pi, 2 * int(rng.integers(0, 3))))
        within.append([(float(lo), float(hi)) for lo, hi in cuts.reshape(-1, 2)])
    todo = [f for f in range(len(within)) if within[f]]
    fids, angles, sizes = _knots_within(edges, todo, within)
    runs = np.split(np.arange(angles.size), np.cumsum(sizes)[:-1])
    expected = [(f, lo, hi) for f in todo for lo, hi in within[f]]
    assert len(runs) == len(expected)
    for run, (f, lo, hi) in zip(runs, expected, strict=True):
        assert (fids[run] == f).all()
        inside = edges[(edges > lo) & (edges < hi)]
        np.testing.assert_array_equal(angles[run], np.concatenate([[lo], inside, [hi]]))
