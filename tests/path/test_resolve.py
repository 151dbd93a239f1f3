"""resolve(): exact checks of every solved trajectory, optimality against a dynamic program,
the seed's Fig. 8, obstacles, failure statuses and their reports, q_start and bad inputs.

Every ok Resolution goes through ``check_trajectory``, which recomputes FK closure, joint
limits, finite-difference speeds, the configuration and (with a scene) the clearance from the
joint values with the tests' own kinematics and distances.
"""

from __future__ import annotations

import dataclasses
import math
import re

import numpy as np
import pytest
from conftest import poe_points, wrap
from trajectory_helpers import (
    TOL,
    Solid,
    box,
    check_trajectory,
    clearance,
    dp_optimum,
    elbow_on_circle,
    highest_elbow_alpha,
    iiwa_with_limits,
    link_segments,
    narrow_wrist_arm,
    nearest_in_arcs,
    shoulder_wrist,
    wrist_bend,
    wrist_pose,
)

import resolver as rs
from resolver.model.circle import circle_axes, transport_reference
from resolver.model.joint_functions import path_functions
from resolver.path import corridor as corridors
from resolver.path import feasibility
from resolver.path.context import path_frame
from resolver.path.cost import CostWeights, PathCost
from resolver.path.resolve import _rank_configs
from resolver.tools.bench import line_path

TAU = 2.0 * math.pi
IIWA = rs.Arm.iiwa14()


def fig8_arm() -> rs.Arm:
    """|q6| ≤ 90° as in the seed; q2, q4 as the iiwa; joints 1, 3, 5, 7 turn freely, so the
    wrist limit is the only one that cuts the circle."""
    limits = np.array([TAU, math.radians(120), TAU, math.radians(120), TAU, math.pi / 2, TAU])
    return iiwa_with_limits("fig8", -limits, limits)


def uneven_times(N: int, duration: float, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    t = np.concatenate([[0.0], np.cumsum(rng.uniform(0.5, 1.5, N - 1))])
    return t * duration / t[-1]


def mid_alpha(arcs: rs.ArcSet) -> float:
    lo, hi = max(arcs.arcs, key=lambda a: (a[1] - a[0]) % TAU)
    return lo + 0.5 * ((hi - lo) % TAU)


def report_names_waypoint(report: str, k: int) -> bool:
    return re.search(rf"(waypoint {k}\b|poses\[{k}\])", report) is not None


# ---------------------------------------------------------------- every solved path is exact


@pytest.mark.parametrize("config", [0, 2, 6])
@pytest.mark.parametrize("uniform", [True, False])
def test_line_path_passes_the_independent_exact_check(config, uniform):
    poses, t = line_path(IIWA, 60, 6.0)
    if not uniform:
        t = uneven_times(60, 6.0, seed=config)
    res = rs.resolve(IIWA, poses, t, config=config)
    check_trajectory(IIWA, res, poses, t)
    assert res.config == rs.Config.from_index(config)
    # The reported margins, velocities and clearance are those of the joint values.
    margin = np.minimum(res.q - IIWA.lower, IIWA.upper - res.q).min(axis=1)
    np.testing.assert_allclose(res.joint_margin, margin, atol=1e-12)
    assert np.isinf(res.clearance).all()
    if uniform:
        central = (res.q[2:] - res.q[:-2]) / (2.0 * (t[1] - t[0]))
        np.testing.assert_allclose(res.qd[1:-1], central, atol=1e-9)
    assert res.report.startswith("resolve: solved")
    assert res.violations.worst() <= TOL and res.violations.config_changes == 0


def test_the_exact_check_itself_catches_broken_trajectories():
    poses, t = line_path(IIWA, 30, 3.0)
    res = rs.resolve(IIWA, poses, t, config=0)
    check_trajectory(IIWA, res, poses, t)

    def broken(match, q=None, times=None, solids=None, **changes):
        q = res.q if q is None else q
        times = t if times is None else times
        bad = dataclasses.replace(res, q=q, t=times, **changes)
        with pytest.raises(AssertionError, match=match):
            check_trajectory(IIWA, bad, poses, times, solids)

    nudged = res.q.copy()
    nudged[7, 2] += 1e-7
    broken("FK closure", q=nudged)
    broken("velocity limit", times=t / 20.0)
    broken("joint 2 changes sign", config=rs.Config.from_index(1))  # not q's configuration
    broken("alpha", alpha=res.alpha + 1e-3)  # α that is not the elbow's
    elbow = poe_points(IIWA, res.q[12])[1]
    probe = Solid("sphere", "probe", radius=0.05, p0=tuple(np.add(elbow, [0.0, 0.0, 0.14])))
    broken("clearance", solids=[probe])  # 0 m from the upper arm's capsule, margin 0.02 m
    upper = IIWA.upper.copy()
    upper[0] = res.q[:, 0].max() - 1e-3
    limits = iiwa_with_limits("tight", IIWA.lower, upper)
    with pytest.raises(AssertionError, match="position limits"):
        check_trajectory(limits, res, poses, t)


def _reversed_ranking(frame):
    return _rank_configs(frame)[::-1]


def test_auto_returns_the_first_ranked_configuration_that_solves(monkeypatch):
    """config="auto" against each configuration solved on its own: the one returned is the
    first in the ranking that solves, every one ranked before it fails, and it is the same
    trajectory as asking for that configuration. The ranking is also turned around, so that
    configurations which fail come first and auto must pass over them."""
    from resolver.path import resolve as resolve_module

    limits = iiwa_with_limits("narrow", IIWA.lower, np.radians([170, 120, 170, 120, 170, 40, 175]))
    passed_over = 0
    for arm, reverse in ((IIWA, False), (limits, False), (limits, True)):
        if reverse:
            monkeypatch.setattr(resolve_module, "_rank_configs", _reversed_ranking)
        poses, t = line_path(arm, 30, 3.0)
        auto = rs.resolve(arm, poses, t)
        check_trajectory(arm, auto, poses, t)
        ranked = [
            cfg
            for cfg, _ in resolve_module._rank_configs(path_frame(arm, poses, t, None, None, None))
        ]
        position = ranked.index(auto.config)
        for cfg in ranked[:position]:
            assert not rs.resolve(arm, poses, t, config=cfg).ok
        passed_over += position
        alone = rs.resolve(arm, poses, t, config=auto.config)
        assert alone.cost == pytest.approx(auto.cost, rel=1e-12)
        np.testing.assert_allclose(alone.q, auto.q, atol=1e-12)
    assert passed_over > 0  # some configuration that fails was ranked first


def test_an_alpha_path_costs_the_same_in_every_configuration():
    """What auto's rule rests on: for the same α, the 8 configurations' joints differ by
    constant half turns and signs, so the smoothness cost of an α path is the same in each."""
    poses, t = line_path(IIWA, 40, 2.0)
    e1 = transport_reference(circle_axes(IIWA, poses), IIWA.circle(poses[0]).e1)
    alpha = np.linspace(-0.4, 0.9, len(t)) + 0.2 * np.sin(np.linspace(0, 6, len(t)))
    cost = PathCost(t, CostWeights(np.ones(7), 1e-4, 0.0), None)
    values, Qs = [], []
    for i in range(8):
        q = np.unwrap(path_functions(IIWA, poses, rs.Config.from_index(i), e1).q(alpha), axis=0)
        Qs.append(q)
        values.append(cost.value(q, alpha))
    for q in Qs[1:]:
        delta = q - Qs[0]
        same = np.abs(delta - delta[0]).max(axis=0) < 1e-9
        negated = np.abs(q + Qs[0] - (q + Qs[0])[0]).max(axis=0) < 1e-9
        assert (same | negated).all()  # each joint: a constant shift, or a reflection
    assert max(values) - min(values) <= 1e-9 * max(values)


def test_raise_for_status_returns_the_solved_resolution():
    poses, t = line_path(IIWA, 20, 3.0)
    res = rs.resolve(IIWA, poses, t, config=0)
    assert res.raise_for_status() is res


# ---------------------------------------------------------------- optimality by dynamic programming


def _dp_case(arm, poses, t, options, config=0):
    res = rs.resolve(arm, poses, t, config=config, options=options)
    check_trajectory(arm, res, poses, t)
    corridor = corridors.find_corridor(
        res.feasibility, corridors.max_alpha_steps(arm, poses, t), None
    )
    lo, hi = corridor.lo, corridor.hi
    assert (res.alpha >= lo - 1e-9).all() and (res.alpha <= hi + 1e-9).all()
    # The corridor is made of the feasible arcs: every interval lies inside one of them.
    for k, w in enumerate(res.feasibility.waypoints):
        for a in np.linspace(lo[k], hi[k], 7):
            assert a in w.arcs
    # The same objective, with targets computed here: the corridor's middle for "smooth"
    # (weight: centering_weight times the mean step to the 4th, like the accelerations), the
    # highest elbow clipped into the corridor for elbow_up.
    centre = 0.5 * (lo + hi)
    if options.preference == "smooth":
        targets, lam = centre, options.centering_weight * float(np.mean(np.diff(t))) ** 4
    else:
        top = highest_elbow_alpha(arm, poses, res.feasibility.e1)
        targets = np.clip(centre + wrap(top - centre), lo, hi)
        lam = options.preference_weight
    weights = CostWeights(np.asarray(options.joint_weights, float), options.velocity_weight, lam)
    cost = PathCost(t, weights, targets)
    assert res.cost == pytest.approx(cost.value(res.q, res.alpha), rel=1e-12)
    # The smoothness is the same objective without any pull towards targets.
    joints_only = CostWeights(weights.joints, weights.velocity, 0.0)
    assert res.smoothness == pytest.approx(
        PathCost(t, joints_only, None).value(res.q, res.alpha), rel=1e-12
    )
    assert res.smoothness <= res.cost
    functions = path_functions(arm, poses, res.config, res.feasibility.e1)
    dp = dp_optimum(functions, cost, lo, hi, arm.velocity)
    # The DP's own path is a real trajectory inside the same constraints.
    assert (dp.alpha >= lo).all() and (dp.alpha <= hi).all()
    fake = dataclasses.replace(res, q=dp.q, alpha=dp.alpha, elbow=poe_points(arm, dp.q)[1])
    check_trajectory(arm, fake, poses, t)
    assert cost.value(dp.q, dp.alpha) == pytest.approx(dp.cost, rel=1e-9)
    return res, dp


@pytest.mark.parametrize(
    ("N", "duration", "uniform", "options"),
    [
        (30, 3.0, True, rs.ResolveOptions()),
        (30, 3.0, True, rs.ResolveOptions(preference="elbow_up")),
        (50, 4.0, False, rs.ResolveOptions(centering_weight=1e-3)),
        (50, 4.0, False, rs.ResolveOptions(preference="elbow_up")),
        (30, 3.0, False, rs.ResolveOptions(preference="elbow_up", preference_weight=1.0)),
    ],
    ids=[
        "smooth-30-uniform",
        "elbow_up-30-uniform",
        "smooth-50-uneven",
        "elbow_up-50-uneven",
        "elbow_up-30-uneven-strong",
    ],
)
@pytest.mark.slow
def test_resolve_is_no_worse_than_a_dense_dynamic_program(N, duration, uniform, options):
    poses, t = line_path(IIWA, N, duration)
    if not uniform:
        t = uneven_times(N, duration, seed=N)
    res, dp = _dp_case(IIWA, poses, t, options)
    assert res.cost <= dp.cost * (1.0 + 1e-6)
    # And the DP is a real competitor, not a strawman: it gets within 0.1 %.
    assert dp.cost <= res.cost * (1.0 + 1e-3)


def test_the_report_names_the_smoothness_and_the_objective_with_a_preference():
    poses, t = line_path(IIWA, 30, 3.0)
    up = rs.resolve(IIWA, poses, t, config=0, options=rs.ResolveOptions(preference="elbow_up"))
    assert up.ok, up.report
    assert up.smoothness < 0.999 * up.cost  # the elbow's pull is part of the objective
    line = up.report.splitlines()[1]
    assert f"smoothness cost {up.smoothness:.6g} " in line
    assert f"(objective with the preference {up.cost:.6g})" in line


def test_resolve_is_optimal_when_a_speed_limit_binds():
    poses, t = line_path(IIWA, 30, 1.6)  # joint 1 runs at its limit on the optimum
    options = rs.ResolveOptions(preference="elbow_up")
    res = rs.resolve(IIWA, poses, t, config=0, options=options)
    assert res.violations.velocity <= TOL  # the path meets the limits ...
    assert res.ok, res.report  # ... so it is solved
    res, dp = _dp_case(IIWA, poses, t, options)
    assert res.cost <= dp.cost * (1.0 + 1e-6)


# ---------------------------------------------------------------- the seed's Fig. 8


def fig8_path(arm: rs.Arm, N: int = 100):
    """The wrist stays put, the hand turns from horizontal (+y) towards vertical (up), about
    the horizontal x axis."""
    turn = np.radians(np.linspace(0.0, 80.0, N))
    poses = np.array(
        [wrist_pose(arm, [0.5, 0.15, 0.55], [0.0, math.cos(a), math.sin(a)]) for a in turn]
    )
    return poses, np.linspace(0.0, 10.0, N)


@pytest.mark.parametrize("weight", [1e-2, 1e3], ids=["default-weight", "strong-weight"])
def test_fig8_elbow_follows_the_highest_feasible_state(weight):
    arm = fig8_arm()
    poses, t = fig8_path(arm)
    options = rs.ResolveOptions(preference="elbow_up", preference_weight=weight)
    res = rs.resolve(arm, poses, t, config=6, options=options)
    check_trajectory(arm, res, poses, t)
    fm = res.feasibility
    top = highest_elbow_alpha(arm, poses, fm.e1)
    # The highest elbow really is highest: no α on the circle lifts it further.
    grid = np.linspace(-math.pi, math.pi, 721)
    heights = np.stack([elbow_on_circle(arm, poses, fm.e1, np.full(len(t), a)) for a in grid])
    assert (
        heights[..., 2].max(axis=0) <= elbow_on_circle(arm, poses, fm.e1, top)[:, 2] + 1e-12
    ).all()
    wanted = np.array([nearest_in_arcs(w.arcs, a) for w, a in zip(fm.waypoints, top, strict=True)])
    height = elbow_on_circle(arm, poses, fm.e1, wanted)[:, 2]
    elbow = poe_points(arm, res.q)[1]
    assert np.abs(elbow[:, 2] - height).max() <= 1e-3  # within 1 mm everywhere
    if weight >= 1e3:
        assert np.abs(wrap(res.alpha - wanted)).max() <= 1e-3
    # Both phases occur: the top is feasible first, then the wrist limit forbids it.
    blocked = np.array([a not in w.arcs for w, a in zip(fm.waypoints, top, strict=True)])
    assert blocked.any() and (~blocked).any()
    assert not blocked[0] and blocked[-1]
    # Independently of the arcs: at the top the wrist bends past 90° exactly where it is
    # blocked, and where it is blocked the resolved wrist sits on its limit.
    bend_top = wrist_bend(arm, poses, elbow_on_circle(arm, poses, fm.e1, top))
    np.testing.assert_array_equal(bend_top > math.pi / 2, blocked)
    bend = wrist_bend(arm, poses, elbow)
    np.testing.assert_allclose(bend, np.abs(res.q[:, 5]), atol=1e-9)
    binding = np.abs(np.abs(res.q[:, 5]) - math.pi / 2) <= 1e-9
    assert binding.sum() >= 10
    assert blocked[binding].all()  # the limit binds only where the top is forbidden
    if weight >= 1e3:  # then the elbow rides the limit soon after it starts binding
        riding = np.abs(np.abs(res.q[:, 5]) - math.pi / 2) <= 1e-7
        assert riding[blocked & (np.cumsum(blocked) > 3)].all()
    assert "joint 6" in fm.waypoints[-1].forbidden_by
    assert top[-1] in fm.waypoints[-1].forbidden_by["joint 6"]


# ---------------------------------------------------------------- obstacles: a gap in a wall


def wall(gap: float) -> list[Solid]:
    return [
        box("wall_left", [0.75, 0.3 + gap / 2, 0.6], [0.1, 0.6, 1.0]),
        box("wall_right", [0.75, -0.3 - gap / 2, 0.6], [0.1, 0.6, 1.0]),
    ]


def through_the_wall(N: int = 40):
    """The hand points along +x and the TCP moves from x = 0.6 to 0.9 m, through the wall."""
    xs = np.linspace(0.6, 0.9, N)
    poses = np.array(
        [wrist_pose(IIWA, [x - IIWA.d_wf, 0.0, 0.5], [1, 0, 0], x_hint=(0, 0, -1)) for x in xs]
    )
    return poses, np.linspace(0.0, 4.0, N)


def test_path_through_a_gap_between_two_boxes():
    poses, t = through_the_wall()
    solids = wall(0.4)
    scene = rs.Scene([s.to_resolver() for s in solids])
    res = rs.resolve(IIWA, poses, t, scene=scene, config=0)
    check_trajectory(IIWA, res, poses, t, solids, margin=0.02)
    d = clearance(IIWA, res.q, solids)
    assert d.min() >= 0.02 - TOL
    # The forearm really goes through the gap: at the last pose the wrist is beyond the wall.
    _, E, W = poe_points(IIWA, res.q[-1])
    assert E[0] < 0.7 < W[0]  # the wall's near face is at x = 0.7 m


def test_closing_the_gap_makes_the_path_infeasible_and_names_the_obstacle():
    poses, t = through_the_wall()
    solids = wall(0.12)  # narrower than the hand: 2 · (0.075 + 0.02) m
    scene = rs.Scene([s.to_resolver() for s in solids])
    res = rs.resolve(IIWA, poses, t, scene=scene, config=0)
    assert not res.ok
    assert res.status in (rs.Status.NO_FEASIBLE_ALPHA, rs.Status.CORRIDOR_DISCONNECTED)
    assert "wall_left" in res.report or "wall_right" in res.report
    with pytest.raises(rs.Infeasible):
        res.raise_for_status()
    # Which waypoint: the first where the hand, which does not move with α, is too close.
    hand = next(seg for seg in link_segments(IIWA, _any_q(poses)) if seg[0] == "hand")
    _, p0, p1, radius = hand
    hand_clear = np.minimum(*(s.distance(p0, p1) - radius for s in solids))
    first = int(np.flatnonzero(hand_clear < 0.02)[0])
    assert report_names_waypoint(res.report, first), res.report


def _any_q(poses):
    """Joint values at some α for each pose (the hand does not depend on α)."""
    return np.array([IIWA.ik_all(T, 0.3)[0] for T in poses])


# ---------------------------------------------------------------- broken corridors


def jumping_hand(arm: rs.Arm, N: int = 24, jump: int = 12):
    """The wrist stays put; between waypoints jump-1 and jump the hand tips by 90°."""
    pitch = [-30 + 0.5 * k if k < jump else 60 + 0.5 * k for k in range(N)]
    poses = np.array(
        [
            wrist_pose(arm, [0.5, 0.1, 0.5], [math.cos(a), 0.0, math.sin(a)], x_hint=(0, 1, 0))
            for a in np.radians(pitch)
        ]
    )
    return poses, np.linspace(0.0, 1.0, N)


def _feasible_wrist_samples(arm, poses, e1, k, limit, samples=3600):
    alphas = np.linspace(-math.pi, math.pi, samples, endpoint=False)
    P = np.repeat(poses[k : k + 1], samples, axis=0)
    bend = wrist_bend(arm, P, elbow_on_circle(arm, P, np.repeat(e1[k : k + 1], samples, 0), alphas))
    return alphas[bend <= limit]


def test_disconnected_corridor_names_the_waypoint():
    arm = narrow_wrist_arm()
    poses, t = jumping_hand(arm)
    res = rs.resolve(arm, poses, t, config=0)
    assert res.status is rs.Status.CORRIDOR_DISCONNECTED
    assert not res.ok and np.isnan(res.q).all()
    assert report_names_waypoint(res.report, 12), res.report
    assert "joint 6" in res.report
    # Independently: the α whose wrist bend is within 30° at waypoints 11 and 12 are two
    # non-empty sets far apart, farther than the elbow can travel in one step at full speed.
    e1 = res.feasibility.e1
    before = _feasible_wrist_samples(arm, poses, e1, 11, math.radians(30))
    after = _feasible_wrist_samples(arm, poses, e1, 12, math.radians(30))
    assert before.size and after.size
    gap = np.abs(wrap(before[:, None] - after[None, :])).min()
    _, _, _, _, R = shoulder_wrist(arm, poses)
    # The elbow is d_se from the shoulder and moves at most d_se (|q̇1| + |q̇2|), i.e. R α̇.
    reach = arm.d_se * (arm.velocity[0] + arm.velocity[1]) * (t[12] - t[11]) / R[11:13].min()
    assert gap > 2 * reach
    # Every earlier waypoint is fine on its own.
    assert all(not w.arcs.is_empty for w in res.feasibility.waypoints)
    with pytest.raises(rs.Infeasible):
        res.raise_for_status()


def _clear_and_feasible(arm, T, e1, solids, margin, limit, samples=2880):
    """Per sampled α: (clear by more than the margin, wrist within the limit), independently."""
    alphas = np.linspace(-math.pi, math.pi, samples, endpoint=False)
    P = np.repeat(T[None], samples, axis=0)
    E = elbow_on_circle(arm, P, np.repeat(e1[None], samples, 0), alphas)
    S, W, _, _, _ = shoulder_wrist(arm, P)
    flange = P[:, :3, 3]
    links = [
        (np.zeros_like(S), S, arm.collision.base),
        (S, E, arm.collision.upper_arm),
        (E, W, arm.collision.forearm),
        (W, flange, arm.collision.hand),
    ]
    d = np.full(samples, np.inf)
    for p0, p1, r in links:
        for s in solids:
            d = np.minimum(d, s.distance(p0, p1) - r)
    return d, wrist_bend(arm, P, E) <= limit


def ball_scenario():
    """The narrow-wrist arm sweeps sideways; a ball sits just outside the middle waypoint's
    only feasible arc, at its middle."""
    arm = narrow_wrist_arm()
    ys = np.linspace(-0.3, 0.3, 30)
    poses = np.array([wrist_pose(arm, [0.5, y, 0.45], [1, 0, -0.3], x_hint=(0, 1, 0)) for y in ys])
    t = np.linspace(0.0, 3.0, 30)
    free = rs.resolve(arm, poses, t, config=0)
    k = 15
    arcs = free.feasibility.waypoints[k].arcs
    e1 = free.feasibility.e1
    S, _, n, a, _ = shoulder_wrist(arm, poses[k : k + 1])
    E = elbow_on_circle(arm, poses[k : k + 1], e1[k : k + 1], np.array([mid_alpha(arcs)]))[0]
    out = E - (S + a[:, None] * n)[0]
    ball = Solid("sphere", "ball", radius=0.2, p0=tuple(E + 0.1 * out / np.linalg.norm(out)))
    return arm, poses, t, free, arcs, ball


def test_obstacle_blocking_the_only_arc_mid_path_names_the_waypoint():
    arm, poses, t, free, arcs, ball = ball_scenario()
    check_trajectory(arm, free, poses, t)
    assert len(arcs.arcs) == 1
    res = rs.resolve(arm, poses, t, scene=rs.Scene([ball.to_resolver()]), config=0)
    assert res.status is rs.Status.NO_FEASIBLE_ALPHA
    assert "ball" in res.report
    match = re.search(r"first at waypoint (\d+)", res.report)
    assert match, res.report
    first = int(match.group(1))
    assert 0 < first < 29
    # Independently: nothing is both clear and within the wrist limit at that waypoint, and
    # something is at every waypoint before it.
    for j in range(first + 1):
        d, wrist_ok = _clear_and_feasible(
            arm, poses[j], res.feasibility.e1[j], [ball], 0.02, math.radians(30)
        )
        if j < first:
            assert ((d > 0.02 + 1e-6) & wrist_ok).any(), j
        else:
            assert not ((d > 0.02 + 1e-6) & wrist_ok).any()


def test_no_feasible_alpha_reason_calls_only_obstacles_obstacles():
    arm, poses, t, _, _, ball = ball_scenario()
    res = rs.resolve(arm, poses, t, scene=rs.Scene([ball.to_resolver()]), config=0)
    assert res.status is rs.Status.NO_FEASIBLE_ALPHA
    named = re.search(r"obstacles ([^\n]*) forbid", res.report)
    assert named, res.report
    assert "joint" not in named.group(1)


# ---------------------------------------------------------------- too fast


def _q4_speed_ratio(arm, poses, t):
    """|q̇4| / limit from the poses alone: q4 fixes the shoulder-wrist distance."""
    S, W, _, _, _ = shoulder_wrist(arm, poses)
    L = np.linalg.norm(W - S, axis=1)
    inner = np.arccos((arm.d_se**2 + arm.d_ew**2 - L**2) / (2 * arm.d_se * arm.d_ew))
    q4 = math.pi - inner
    return np.abs(np.diff(q4)) / np.diff(t) / arm.velocity[3]


def test_too_fast_reports_the_stretch_and_stretching_solves_it():
    poses, t = line_path(IIWA, 40, 0.8)
    need = _q4_speed_ratio(IIWA, poses, t)
    assert need.max() > 1.0  # the elbow joint alone cannot keep up, whatever α does
    res = rs.resolve(IIWA, poses, t, config=0)
    assert res.status is rs.Status.TOO_FAST
    assert not res.ok and res.stretch
    with pytest.raises(rs.Infeasible):
        res.raise_for_status()
    # The ranges and factors are those of the returned joint values.
    ratio = (np.abs(np.diff(res.q, axis=0)) / np.diff(t)[:, None] / IIWA.velocity).max(axis=1)
    covered = np.zeros(len(t) - 1, dtype=bool)
    for first, last, factor in res.stretch:
        assert 0 <= first < last <= len(t) - 1
        assert factor > 1.0
        assert factor == pytest.approx(ratio[first:last].max(), rel=1e-12)
        covered[first:last] = True
        assert f"waypoints {first}–{last}" in res.report
    assert (ratio[~covered] <= 1.0 + TOL).all()
    assert (ratio[covered] > 1.0).all()
    factor = max(f for _, _, f in res.stretch)
    assert factor >= need.max() * (1 - 1e-9)  # never less than what joint 4 alone needs
    slower = t * factor * 1.05
    again = rs.resolve(IIWA, poses, slower, config=0)
    check_trajectory(IIWA, again, poses, slower)


# ---------------------------------------------------------------- unreachable


def test_unreachable_waypoint_is_named():
    poses, t = line_path(IIWA, 20, 3.0)
    poses[7, :3, 3] = [1.5, 0.2, 0.6]
    S, W, _, _, _ = shoulder_wrist(IIWA, poses)
    L = np.linalg.norm(W - S, axis=1)
    assert L[7] > IIWA.d_se + IIWA.d_ew and (np.delete(L, 7) < IIWA.d_se + IIWA.d_ew).all()
    res = rs.resolve(IIWA, poses, t, config=0)
    assert res.status is rs.Status.UNREACHABLE
    assert not res.ok
    assert report_names_waypoint(res.report, 7), res.report
    assert np.isnan(res.q).all() and np.isnan(res.alpha).all()
    with pytest.raises(rs.Unreachable, match=r"7"):
        res.raise_for_status()


def test_unreachable_too_close_with_auto():
    poses, t = line_path(IIWA, 10, 2.0)
    poses[4, :3, 3] = [0.0, 0.0, IIWA.d_bs + IIWA.d_wf + 1e-3]  # wrist at the shoulder
    poses[4, :3, :3] = np.eye(3)
    res = rs.resolve(IIWA, poses, t)
    assert res.status is rs.Status.UNREACHABLE
    assert report_names_waypoint(res.report, 4), res.report


# ---------------------------------------------------------------- q_start


def test_q_start_fixes_the_configuration_and_the_first_alpha():
    poses, t = line_path(IIWA, 40, 4.0)
    arcs = IIWA.feasible_arcs(poses[0], 2)
    alpha0 = mid_alpha(arcs) + 0.1
    q0 = IIWA.ik(poses[0], alpha0, 2)
    res = rs.resolve(IIWA, poses, t, q_start=q0)
    check_trajectory(IIWA, res, poses, t)
    assert np.abs(res.q[0] - q0).max() <= 1e-9
    assert res.config == rs.Config(1, -1, 1)
    assert abs(float(wrap(res.alpha[0] - alpha0))) <= 1e-9
    # Without q_start the same configuration starts elsewhere.
    free = rs.resolve(IIWA, poses, t, config=2)
    check_trajectory(IIWA, free, poses, t)
    assert abs(float(wrap(free.alpha[0] - alpha0))) > 1e-3
    # Consistent config and q_start are fine.
    same = rs.resolve(IIWA, poses, t, q_start=q0, config=2)
    check_trajectory(IIWA, same, poses, t)
    np.testing.assert_allclose(same.q, res.q, atol=1e-12)


def test_q_start_off_the_first_pose_raises_with_the_mismatch():
    poses, t = line_path(IIWA, 20, 3.0)
    q0 = IIWA.ik(poses[0], -1.0, 0)
    q0[3] += 1e-3
    mismatch = float(np.abs(IIWA.fk(q0) - poses[0]).max())
    assert mismatch > 1e-6
    with pytest.raises(rs.InvalidInput, match="q_start") as info:
        rs.resolve(IIWA, poses, t, q_start=q0)
    assert f"{mismatch:.3g}" in str(info.value)


def test_q_start_within_tolerance_is_accepted():
    poses, t = line_path(IIWA, 20, 3.0)
    q0 = IIWA.ik(poses[0], -1.0, 0)
    nudged = poses.copy()
    nudged[0, :3, 3] += 2e-7  # fk(q_start) is 2e-7 m off poses[0]: within 1e-6
    res = rs.resolve(IIWA, nudged, t, q_start=q0)
    check_trajectory(IIWA, res, nudged, t)
    assert np.abs(res.q[0] - q0).max() <= 1e-6


def test_config_contradicting_q_start_raises():
    poses, t = line_path(IIWA, 20, 3.0)
    q0 = IIWA.ik(poses[0], -1.0, 0)
    with pytest.raises(rs.InvalidInput, match="config"):
        rs.resolve(IIWA, poses, t, q_start=q0, config=1)
    with pytest.raises(rs.InvalidInput, match="config"):
        rs.resolve(IIWA, poses, t, q_start=q0, config=rs.Config(1, 1, -1))


# ---------------------------------------------------------------- bad inputs


def _bad_cases():
    poses, t = line_path(IIWA, 10, 1.0)
    nan_pose = poses.copy()
    nan_pose[3, 0, 0] = np.nan
    nan_time = t.copy()
    nan_time[2] = np.nan
    repeated = t.copy()
    repeated[4] = repeated[3]
    backwards = t.copy()
    backwards[6] = backwards[5] - 0.01
    tilted = poses.copy()
    tilted[2, :3, :3] *= 1.01
    return [
        ("poses-nan", dict(poses=nan_pose), r"poses\[3\]"),
        ("poses-shape", dict(poses=poses[:, :3, :]), "poses"),
        ("poses-not-rotation", dict(poses=tilted), r"poses\[2\]"),
        ("times-repeated", dict(times=repeated), r"times.*increasing"),
        ("times-backwards", dict(times=backwards), r"times\[6\]"),
        ("times-length", dict(times=t[:-1]), "times"),
        ("times-2d", dict(times=t[:, None]), "times"),
        ("times-nan", dict(times=nan_time), "times"),
        ("two-waypoints", dict(poses=poses[:2], times=t[:2]), "3 waypoints"),
        ("solver", dict(solver="cvxpy"), "solver"),
        ("options-type", dict(options={"joint_margin": 0.1}), "options"),
    ]


@pytest.mark.parametrize(("kwargs", "field"), [c[1:] for c in _bad_cases()],
                         ids=[c[0] for c in _bad_cases()])  # fmt: skip
def test_bad_inputs_raise_invalid_input_naming_the_field(kwargs, field):
    poses, t = line_path(IIWA, 10, 1.0)
    args = dict(poses=poses, times=t)
    args.update(kwargs)
    P, times = args.pop("poses"), args.pop("times")
    with pytest.raises(rs.InvalidInput, match=field):
        rs.resolve(IIWA, P, times, **args)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        (dict(joint_margin=-0.1), "joint_margin"),
        (dict(obstacle_margin=-0.01), "obstacle_margin"),
        (dict(velocity_weight=math.inf), "velocity_weight"),
        (dict(preference_weight=-1.0), "preference_weight"),
        (dict(centering_weight=-1e-3), "centering_weight"),
        (dict(preference="up"), "preference"),
        (dict(preference=math.nan), "preference"),
        (dict(joint_weights=(1.0,) * 6), "joint_weights"),
        (dict(joint_weights=(1.0,) * 6 + (-1.0,)), "joint_weights"),
        (dict(max_iterations=0), "max_iterations"),
        (dict(tolerance=0.0), "tolerance"),
        (dict(qp_eps=-1.0), "qp_eps"),
    ],
)
def test_bad_options_raise_invalid_input_naming_the_field(kwargs, field):
    with pytest.raises(rs.InvalidInput, match=rf"ResolveOptions\.{field}"):
        rs.ResolveOptions(**kwargs)


def test_a_target_alpha_preference_is_accepted_and_pulls():
    poses, t = line_path(IIWA, 30, 3.0)
    near = rs.resolve(IIWA, poses, t, config=0, options=rs.ResolveOptions(preference=-1.0))
    far = rs.resolve(IIWA, poses, t, config=0, options=rs.ResolveOptions(preference=-1.8))
    check_trajectory(IIWA, near, poses, t)
    check_trajectory(IIWA, far, poses, t)
    assert near.alpha.mean() > far.alpha.mean()


def test_bad_config_names_the_config_argument():
    poses, t = line_path(IIWA, 10, 1.0)
    with pytest.raises(rs.InvalidInput, match="config"):
        rs.resolve(IIWA, poses, t, config=9)


def test_bad_q_start_names_q_start():
    poses, t = line_path(IIWA, 10, 1.0)
    with pytest.raises(rs.InvalidInput, match="q_start"):
        rs.resolve(IIWA, poses, t, q_start=np.zeros(6))


def test_bad_scene_raises_invalid_input():
    poses, t = line_path(IIWA, 10, 1.0)
    with pytest.raises(rs.InvalidInput, match="scene"):
        rs.resolve(IIWA, poses, t, scene="table", config=0)


# ---------------------------------------------------------------- the corridor search


def _two_arc_map(N: int, narrow_last: bool = False) -> rs.FeasibilityMap:
    """Every waypoint has two arcs, split by forbidden gaps around 0 and around π; with
    ``narrow_last`` the first arc of the last waypoint is narrower."""
    waypoints = []
    for k in range(N):
        lo = -2.5 if narrow_last and k == N - 1 else -3.0
        arcs = rs.ArcSet([(lo, -0.1), (0.1, 3.0)])
        waypoints.append(feasibility.Waypoint(arcs, arcs, {}, ""))
    return rs.FeasibilityMap(rs.Config(), tuple(waypoints), np.zeros((N, 3)))


def test_corridor_break_names_the_waypoint():
    fm = _two_arc_map(5)
    empty = feasibility.Waypoint(rs.ArcSet.empty(), rs.ArcSet.empty(), {}, "nothing")
    fm = rs.FeasibilityMap(fm.config, (*fm.waypoints[:3], empty, fm.waypoints[4]), fm.e1)
    with pytest.raises(corridors.CorridorBreak) as info:
        corridors.find_corridor(fm, np.full(4, 0.05), None)
    assert info.value.index == 3


def test_corridor_never_hops_across_a_forbidden_gap():
    fm = _two_arc_map(4, narrow_last=True)
    corridor = corridors.find_corridor(fm, np.full(3, 0.5), None)  # steps wider than the 0.2 gap
    for k in range(3):
        overlap = min(corridor.hi[k], corridor.hi[k + 1]) - max(corridor.lo[k], corridor.lo[k + 1])
        assert overlap > 0, (k, corridor)


def test_line_path_config_4_is_solved_when_a_solution_exists():
    poses, t = line_path(IIWA, 60, 10.0)
    arcs = IIWA.feasible_arcs(poses[0], 4)
    left = min(arcs.arcs, key=lambda a: a[0])
    q0 = IIWA.ik(poses[0], 0.5 * (left[0] + left[1]), 4)
    witness = rs.resolve(IIWA, poses, t, q_start=q0)
    check_trajectory(IIWA, witness, poses, t)  # a solution exists in configuration 4
    res = rs.resolve(IIWA, poses, t, config=4)
    assert res.status is not rs.Status.TOO_FAST, res.report
    check_trajectory(IIWA, res, poses, t)


def test_fig8_with_iiwa_limits_is_solved_when_a_solution_exists():
    from scipy.spatial.transform import Rotation

    from resolver.model.ik import ik_batch

    limits = np.radians([170.0, 120.0, 170.0, 120.0, 170.0, 90.0, 175.0])
    arm = iiwa_with_limits("iiwa, |q6| ≤ 90°", -limits, limits)
    s = np.linspace(0.0, 1.0, 60)
    poses = np.repeat(np.eye(4)[None], 60, axis=0)
    for k, f in enumerate(s):
        R = Rotation.from_euler("ZY", [15.0, 90.0 - 80.0 * f], degrees=True).as_matrix()
        poses[k, :3, :3] = R
        poses[k, :3, 3] = np.array([0.6, 0.1, 0.55]) + arm.d_wf * R[:, 2]
    t = 10.0 * s
    options = rs.ResolveOptions(preference="elbow_up")
    res = rs.resolve(arm, poses, t, config=6, options=options)
    # A witness: keep the elbow at α = 0.3 rad, or at the nearest feasible α, all along.
    alpha = np.array([w.arcs.nearest(0.3) for w in res.feasibility.waypoints])
    q = np.unwrap(ik_batch(arm, poses, alpha, 6, e1=res.feasibility.e1).q, axis=0)
    witness = dataclasses.replace(
        res, ok=True, status=rs.Status.SOLVED, q=q, alpha=alpha, elbow=poe_points(arm, q)[1],
        config=rs.Config.from_index(6),
    )  # fmt: skip
    check_trajectory(arm, witness, poses, t)
    assert res.ok, res.report
    check_trajectory(arm, res, poses, t)


def test_progress_reports_each_stage_up_to_its_total():
    arm = rs.Arm.iiwa14()
    poses, times = line_path(arm, 300, 3.0)
    calls = []
    res = rs.resolve(arm, poses, times, config=0, progress=lambda *c: calls.append(c))
    assert res.ok
    stages = [stage for stage, _, _ in calls]
    feasibility = [(done, total) for stage, done, total in calls if stage.startswith("feas")]
    assert feasibility == [(0, 300), (300, 300)]  # one chunk of joint arcs, then the end
    assert any(s.startswith("smoothing") for s in stages)
    assert stages[-1].startswith("exact check")


def test_progress_must_be_callable():
    arm = rs.Arm.iiwa14()
    poses, times = line_path(arm, 10, 1.0)
    with pytest.raises(rs.InvalidInput, match="progress"):
        rs.resolve(arm, poses, times, config=0, progress="yes")


def test_a_result_of_an_sqp_stopped_at_its_cap_says_so():
    arm = rs.Arm.iiwa14()
    poses, times = line_path(arm, 60, 6.0)
    capped = rs.resolve(arm, poses, times, config=0, options=rs.ResolveOptions(max_iterations=1))
    assert capped.ok and capped.iterations == 1 and capped.solver_status == "max_iterations"
    assert "SQP: stopped at its cap of 1 iteration(s)" in capped.report
    converged = rs.resolve(arm, poses, times, config=0)
    assert converged.ok and converged.cost < capped.cost and converged.solver_status == "converged"
    assert "stopped at its cap" not in converged.report
