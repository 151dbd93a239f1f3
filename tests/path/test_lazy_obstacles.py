"""Lazy obstacle certification: resolve certifies obstacle arcs only where its trajectory
comes close, and its results match those of the whole map."""

from __future__ import annotations

import pickle

import numpy as np
import pytest
from trajectory_helpers import blind_line

import resolver as rs
from resolver.path import lazy_obstacles
from resolver.path import resolve as resolve_module
from resolver.path.check import Screened, check_alpha
from resolver.path.context import build_context, path_frame
from resolver.path.feasibility import DeferredWaypoints, PartialMap
from resolver.path.resolve import _resolve_config
from resolver.scene.certify import ARC_TOL

MARGIN = rs.ResolveOptions().obstacle_margin


@pytest.fixture(scope="module")
def line():
    return blind_line(120, 6.0)


def _sphere_on_elbow(blind: rs.Resolution, k: int, radius: float = 0.06) -> rs.Scene:
    """A ball where the obstacle-blind trajectory's elbow passes at waypoint k."""
    return rs.Scene([rs.Sphere(name="ball", radius=radius, center=blind.elbow[k])])


def _whole_map_resolution(arm, poses, times, scene):
    """The same configuration solved on the whole map, certified at every waypoint first."""
    frame = path_frame(arm, poses, times, scene)
    timings: dict[str, float] = {}
    return _resolve_config(frame, rs.Config.from_index(0), "osqp", timings, None, None)[0]


def test_a_far_obstacle_is_never_certified_and_changes_nothing(line, monkeypatch):
    arm, poses, times, blind = line
    far = rs.Scene([rs.Sphere(name="far", radius=0.05, center=[-0.6, 0.0, 0.3])])
    certified = []
    original = lazy_obstacles.resolve_lazily

    def spy(frame, solve):
        result = original(frame, solve)
        certified.append(len(frame.obstacle_arcs))
        return result

    monkeypatch.setattr(resolve_module, "resolve_lazily", spy)
    r = rs.resolve(arm, poses, times, scene=far, config=0)
    assert r.ok
    assert certified == [0]
    np.testing.assert_allclose(r.q, blind.q, atol=1e-12)
    # Clearance from FK, independent of any arc.
    assert far.clearance_along(arm, r.q).min() >= MARGIN


def test_an_obstacle_on_the_blind_trajectory_is_avoided(line):
    arm, poses, times, blind = line
    scene = _sphere_on_elbow(blind, 60)
    assert scene.clearance_along(arm, blind.q).min() < MARGIN  # the blind path collides
    r = rs.resolve(arm, poses, times, scene=scene, config=0)
    assert r.ok, r.report
    assert scene.clearance_along(arm, r.q).min() >= MARGIN - 1e-9
    whole = _whole_map_resolution(arm, poses, times, scene)
    assert whole.ok
    # The lazy rounds reach the optimum of the whole map, or one at least as smooth.
    assert r.cost <= whole.cost * (1 + 1e-6)


def test_the_map_of_a_lazy_result_is_the_whole_map(line):
    arm, poses, times, blind = line
    scene = _sphere_on_elbow(blind, 60)
    r = rs.resolve(arm, poses, times, scene=scene, config=0)
    assert isinstance(r.feasibility.waypoints, DeferredWaypoints)
    frame = path_frame(arm, poses, times, scene)
    whole = build_context(frame, rs.Config.from_index(0)).feasibility
    assert len(r.feasibility.waypoints) == len(whole.waypoints) == len(poses)
    for lazy, full in zip(r.feasibility.waypoints, whole.waypoints, strict=True):
        # Certified in other batches, the arcs' ends may differ within the certifier's
        # tolerance (its cutoffs depend on the batch), not more.
        np.testing.assert_allclose(
            np.reshape(lazy.arcs.intervals, (-1, 2)),
            np.reshape(full.arcs.intervals, (-1, 2)),
            atol=10 * ARC_TOL,
        )
        assert set(lazy.forbidden_by) == set(full.forbidden_by)
    # Read cause by cause, the ball forbids α somewhere: the map holds its arcs.
    assert any("ball" in w.forbidden_by for w in r.feasibility.waypoints)


def test_a_lazy_result_pickles_with_its_whole_map(line):
    """Batch workers send results back pickled: the deferred map travels finished."""
    arm, poses, times, blind = line
    scene = _sphere_on_elbow(blind, 60)
    r = rs.resolve(arm, poses, times, scene=scene, config=0)
    copy = pickle.loads(pickle.dumps(r))
    assert isinstance(copy.feasibility.waypoints, tuple)
    assert len(copy.feasibility.waypoints) == len(poses)
    for a, b in zip(copy.feasibility.waypoints, r.feasibility.waypoints, strict=True):
        assert a.arcs.intervals == b.arcs.intervals
    np.testing.assert_array_equal(copy.q, r.q)


def test_infeasible_verdicts_come_from_the_whole_map(line):
    arm, poses, times, _ = line
    k = 60
    # Balls all round the elbow circle of waypoint k: no α is clear there.
    circle = arm.circle(poses[k])
    centers = circle.elbow(np.linspace(-np.pi, np.pi, 16, endpoint=False))
    ring = rs.Scene(
        [rs.Sphere(name=f"ball {i}", radius=0.05, center=c) for i, c in enumerate(centers)]
    )
    r = rs.resolve(arm, poses, times, scene=ring, config=0)
    assert r.status is rs.Status.NO_FEASIBLE_ALPHA
    assert "ball" in r.report
    # The verdict's map is the whole one, built before the verdict (no deferred part).
    assert isinstance(r.feasibility.waypoints, tuple)
    assert r.feasibility.waypoints[k].arcs.is_empty
    # Independently, by dense sampling: every α at waypoint k is too close.
    for alpha in np.linspace(-np.pi, np.pi, 721):
        q = arm.ik(poses[k], alpha, 0)
        assert ring.clearance_along(arm, q[None])[0] < MARGIN


def _wall_on_elbow(blind: rs.Resolution, k: int) -> rs.Scene:
    """A thin wall across the obstacle-blind elbow's way at waypoint k, facing it."""
    out = blind.elbow[k] - blind.elbow[k - 1]
    out /= np.linalg.norm(out)
    side = np.cross(out, [0.0, 0.0, 1.0])
    side /= np.linalg.norm(side)
    frame = np.eye(4)
    frame[:3, :3] = np.column_stack([out, side, np.cross(out, side)])
    frame[:3, 3] = blind.elbow[k]
    return rs.Scene([rs.Box(name="wall", size=[0.03, 0.3, 0.3], pose=frame)])


def test_a_wall_is_certified_in_windows_and_the_result_is_the_whole_maps(line, monkeypatch):
    """A box (a sampled obstacle) on the blind trajectory: the lazy rounds certify it in
    windows of α around the trajectory, and reach a trajectory valid by FK whose cost is
    that of the whole map's optimum or better."""
    arm, poses, times, blind = line
    scene = _wall_on_elbow(blind, 60)
    assert scene.clearance_along(arm, blind.q).min() < MARGIN
    partials = []
    original = lazy_obstacles.resolve_lazily

    def spy(frame, solve):
        def recorded(partial):
            partials.append(partial)
            return solve(partial)

        return original(frame, recorded)

    monkeypatch.setattr(resolve_module, "resolve_lazily", spy)
    r = rs.resolve(arm, poses, times, scene=scene, config=0)
    assert r.ok, r.report
    assert scene.clearance_along(arm, r.q).min() >= MARGIN - 1e-9
    windowed = [x for x in partials if x is not None and x.found]
    assert windowed, "no round certified in windows"
    assert not windowed[-1].certified.all()  # not every waypoint on the whole circle
    assert all(not arcs.certified.is_full for arcs in windowed[-1].found.values())
    whole = _whole_map_resolution(arm, poses, times, scene)
    assert whole.ok
    assert r.cost <= whole.cost * (1 + 1e-6)


def test_a_round_that_comes_too_close_reports_the_clearance_of_its_joints(line, monkeypatch):
    """The first lazy round, blind to the wall, skips the exact check: its miss carries the
    clearance measured by FK at its own joints, which is what says where to certify."""
    arm, poses, times, blind = line
    scene = _wall_on_elbow(blind, 60)
    attempts = []
    original = lazy_obstacles.resolve_lazily

    def spy(frame, solve):
        def recorded(partial):
            result = solve(partial)
            attempts.append(result[0])
            return result

        return original(frame, recorded)

    monkeypatch.setattr(resolve_module, "resolve_lazily", spy)
    r = rs.resolve(arm, poses, times, scene=scene, config=0)
    assert r.ok, r.report
    miss = attempts[0]
    assert not miss.ok and miss.status is rs.Status.CHECK_FAILED
    np.testing.assert_allclose(miss.clearance, scene.clearance_along(arm, miss.q), atol=1e-12)
    # Its joints reach the poses (FK closure).
    assert np.abs(arm.fk(miss.q) - poses).max() < 1e-9
    assert miss.violations.clearance == pytest.approx(MARGIN - miss.clearance.min())
    assert miss.violations.velocity == miss.violations.fk == 0.0


def test_the_check_measures_again_a_clearance_screened_at_other_joints(line):
    """A clearance screened at joints that are not IK's (here: deliberately wrong values at
    joints moved by 1e-6 rad) is measured again; at IK's own joints it is taken as it is."""
    arm, poses, times, blind = line
    scene = _wall_on_elbow(blind, 60)
    frame = path_frame(arm, poses, times, scene)
    ctx = build_context(frame, rs.Config.from_index(0))
    alpha = 0.5 * (ctx.corridor.lo + ctx.corridor.hi)
    q = ctx.functions.q(alpha)
    wrong = np.full(len(poses), -1.0)
    args = (arm, poses, times, alpha, frame.e1, ctx.config, scene, frame.options,
            ctx.feasibility, ctx.cost, 0, {})  # fmt: skip
    moved = check_alpha(*args, screened=Screened(q + 1e-6, wrong, 1.0))
    np.testing.assert_allclose(moved.clearance, scene.clearance_along(arm, moved.q), atol=1e-12)
    same = check_alpha(*args, screened=Screened(q, wrong, 1.0))
    np.testing.assert_array_equal(same.clearance, wrong)


def test_widened_windows_fresh_waypoints_and_certifies_the_pressed_ones():
    N = 6
    first = PartialMap.none(N)
    alpha = np.array([0.0, 3.1, -3.1, 1.0, 2.0, 0.5])
    wanted = np.array([True, True, True, False, False, False])
    none = np.zeros(N, dtype=bool)
    second = lazy_obstacles._widened(first, wanted, alpha, none)
    w = lazy_obstacles.LAZY_WINDOW
    np.testing.assert_allclose(second.windows[:3, 0], alpha[:3] - w)
    np.testing.assert_allclose(second.windows[:3, 1], alpha[:3] + w)
    assert np.isnan(second.windows[3:]).all()
    assert not second.certified.any()
    # Wanted again, windowed waypoints get nothing new; pressed ones get the whole circle.
    pressed = np.array([False, True, False, False, False, False])
    third = lazy_obstacles._widened(second, wanted, alpha, pressed)
    assert third.certified.tolist() == pressed.tolist()
    np.testing.assert_array_equal(third.windows, second.windows)
    assert lazy_obstacles._widened(third, wanted, alpha, none) is None


def test_on_window_edges_sees_alpha_stopped_by_a_window_across_pi():
    w = lazy_obstacles.LAZY_WINDOW
    partial = PartialMap.none(4)
    partial.windows[:3] = [[3.0 - w, 3.0 + w], [0.0 - w, 0.0 + w], [1.0 - w, 1.0 + w]]
    partial.found.update({0: None, 1: None})  # waypoint 2's window came whole
    alpha = np.array([3.0 + w - 2 * np.pi, -w + 1e-3, 1.0 + w, 0.0])
    edges = lazy_obstacles._on_window_edges(partial, alpha)
    assert edges.tolist() == [True, False, False, False]
    alpha[1] = -w
    assert lazy_obstacles._on_window_edges(partial, alpha).tolist() == [True, True, False, False]


@pytest.mark.parametrize("width", [0, 1, 3, 10])
def test_spread_widens_a_mask_like_a_loop(width):
    rng = np.random.default_rng(width)
    mask = rng.random(40) < 0.1
    expected = np.zeros_like(mask)
    for k in np.flatnonzero(mask):
        expected[max(k - width, 0) : k + width + 1] = True
    np.testing.assert_array_equal(lazy_obstacles._spread(mask, width), expected)
