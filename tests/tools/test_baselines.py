"""Baselines and the shared exact checker, each against a route of its own.

- the checker (resolver.verify.check_trajectory) reproduces resolve's verdict and catches
  planted violations;
- the pseudo-inverse integrator tracks a short path, and its steps satisfy J q̇ = v with a
  finite-difference Jacobian of the tests' own FK;
- the grid DP equals a brute-force enumeration of every grid sequence, with the cost written
  out here, and its result passes the tests' independent check (FK, limits, clearance);
- fixed and greedy α do what they say, bad arguments raise InvalidInput naming the field;
- the comparison runs end to end on a tiny problem (not timed).
"""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
import pytest
import urdf_helpers as uh
from conftest import poe_fk, poe_points, reference_circle, wrap
from scipy.spatial.transform import Rotation
from trajectory_helpers import Solid, nearest_in_arcs
from trajectory_helpers import check_trajectory as independent_check

import resolver as rs
from resolver.path import check as verify
from resolver.tools import baselines as bl
from resolver.tools import compare
from resolver.tools.bench import line_path
from resolver.tools.cli import main

TAU = 2.0 * math.pi
ARM = rs.Arm.iiwa14()


@pytest.fixture(scope="module")
def short_line():
    """The first 2 s (200 waypoints) of the benchmark line: 0.13 m with a turning hand."""
    poses, times = line_path(ARM, 1000, 10.0)
    return poses[:200], times[:200]


@pytest.fixture(scope="module")
def solved(short_line):
    poses, times = short_line
    return rs.resolve(ARM, poses, times, config=0)


# ---------------------------------------------------------------- the shared checker


def test_checker_reproduces_resolve(short_line, solved):
    poses, times = short_line
    setup = bl.setup_problem(ARM, poses, times, config=0)
    res = verify.check_trajectory(
        ARM, poses, times, solved.q, config=solved.config, alpha=solved.alpha, cost=setup.cost
    )
    assert res.ok and res.status is rs.Status.SOLVED
    assert res.violations == solved.violations
    assert res.cost == pytest.approx(solved.cost, rel=1e-12)
    # Only the SQP's own result reports SQP iterations.
    assert f"{solved.iterations} SQP iterations" in solved.report
    assert "SQP" not in res.report
    # α measured from the joint values alone agrees with resolve's α.
    measured = verify.check_trajectory(ARM, poses, times, solved.q)
    assert np.abs(wrap(measured.alpha - solved.alpha)).max() < 1e-9


def test_checker_catches_planted_violations(short_line, solved):
    poses, times = short_line
    q = solved.q.copy()
    q[50:60, 2] = ARM.upper[2] + 0.01  # past joint 3's limit: FK, position and speed break
    res = verify.check_trajectory(ARM, poses, times, q, config=0)
    assert not res.ok and res.status is rs.Status.CHECK_FAILED
    assert res.violations.position == pytest.approx(0.01, abs=1e-12)
    assert res.violations.fk > 1e-3
    assert res.violations.velocity > 0
    # A 2π jump of joint 7 is the same pose but a real speed violation.
    q = solved.q.copy()
    q[100:, 6] -= TAU
    res = verify.check_trajectory(ARM, poses, times, q, config=0)
    assert res.violations.fk < 1e-9 and res.violations.velocity > 100.0


# ---------------------------------------------------------------- pseudo-inverse


def _twists(poses: np.ndarray, times: np.ndarray) -> np.ndarray:
    """Per step, (linear m/s, angular rad/s) taking pose k to pose k+1, from the tests' side."""
    dt = np.diff(times)[:, None]
    linear = (poses[1:, :3, 3] - poses[:-1, :3, 3]) / dt
    relative = np.einsum("nij,nkj->nik", poses[1:, :3, :3], poses[:-1, :3, :3])
    return np.hstack([linear, Rotation.from_matrix(relative).as_rotvec() / dt])


def _fd_jacobian(q: np.ndarray, h: float = 1e-6) -> np.ndarray:
    """Geometric Jacobian (6, 7) at the TCP by central differences of the POE FK."""
    J = np.zeros((6, 7))
    for i in range(7):
        step = np.zeros(7)
        step[i] = h
        plus, minus = poe_fk(ARM, q + step), poe_fk(ARM, q - step)
        J[:3, i] = (plus[:3, 3] - minus[:3, 3]) / (2 * h)
        turn = plus[:3, :3] @ minus[:3, :3].T
        J[3:, i] = Rotation.from_matrix(turn).as_rotvec() / (2 * h)
    return J


def test_pseudo_inverse_tracks_a_short_path(short_line, solved):
    poses, times = short_line
    res = bl.pseudo_inverse(ARM, poses, times, solved.q[0])
    drift = np.linalg.norm(poe_fk(ARM, res.q)[:, :3, 3] - poses[:, :3, 3], axis=1)
    assert drift.max() <= 1e-3
    assert res.violations.position == 0.0 and res.violations.velocity == 0.0
    # The pure method drifts a little, and the exact check says so.
    assert not res.ok and "FK drift" in res.report
    # Every step realises the path's twist: J(q_k) (q_{k+1} − q_k) / dt = v_k.
    v = _twists(poses, times)
    rates = np.diff(res.q, axis=0) / np.diff(times)[:, None]
    for k in (0, 60, 130, 198):
        np.testing.assert_allclose(_fd_jacobian(res.q[k]) @ rates[k], v[k], atol=1e-6)


def test_pseudo_inverse_feedback_and_null_space(short_line, solved):
    poses, times = short_line
    pure = bl.pseudo_inverse(ARM, poses, times, solved.q[0], gain=0.0)
    closed = bl.pseudo_inverse(ARM, poses, times, solved.q[0], gain=0.0, feedback=20.0)
    assert closed.violations.fk < 0.1 * pure.violations.fk
    # The null-space term pulls the joints towards the middle of their ranges.
    pulled = bl.pseudo_inverse(ARM, poses, times, solved.q[0], gain=20.0)
    mid, span = 0.5 * (ARM.lower + ARM.upper), ARM.upper - ARM.lower

    def measure(q):
        return (((q - mid) / span) ** 2).sum()

    assert measure(pulled.q[-1]) < measure(pure.q[-1])


# ---------------------------------------------------------------- grid DP


def _brute_force(poses, times, setup, bins, margin):
    """Min of resolve's objective over every sequence of grid α, written out independently."""
    N = len(times)
    grid = -math.pi + TAU / bins * np.arange(bins)
    # Transported α → the arm's fixed α per pose, from the tests' own circle basis.
    offsets = []
    for T, e1 in zip(poses, setup.e1, strict=True):
        circle = reference_circle(ARM, T)
        offsets.append(math.atan2(e1 @ circle["e2"], e1 @ circle["e1"]))
    nodes = np.array(
        [
            [ARM.ik(T, a + off, setup.config) for a in grid]
            for T, off in zip(poses, offsets, strict=True)
        ]
    )
    low, high = ARM.lower + margin, ARM.upper - margin
    within = ((nodes >= low) & (nodes <= high)).all(axis=2)
    seqs = np.array(list(itertools.product(range(bins), repeat=N)))
    q = nodes[np.arange(N), seqs]  # (S, N, 7)
    in_limits = within[np.arange(N), seqs].all(axis=1)
    dt = np.diff(times)
    step = wrap(np.diff(q, axis=1))  # (S, N-1, 7)
    feasible = in_limits & (np.abs(step) <= ARM.velocity * dt[:, None]).all(axis=(1, 2))
    vel = step / dt[:, None]
    acc = 2.0 * (vel[:, 1:] - vel[:, :-1]) / (dt[:-1] + dt[1:])[:, None]
    s = float(np.mean(dt))
    w = np.ones(7)
    options = setup.options
    cost = (w * (acc * s * s) ** 2).sum(axis=(1, 2))
    cost += options.velocity_weight * (w * (vel * s) ** 2).sum(axis=(1, 2))
    targets = setup.cost.targets
    cost += options.centering_weight * s**4 * (wrap(grid[seqs] - targets) ** 2).sum(axis=1)
    cost = np.where(feasible, cost, np.inf)
    best = int(np.argmin(cost))
    return cost[best], grid[seqs[best]], in_limits.sum(), feasible.sum()


def test_grid_dp_equals_brute_force():
    poses, times = line_path(ARM, 4, 1.2)  # 0.4 s steps: the speed limits bind on some
    options = rs.ResolveOptions(joint_margin=0.05)
    setup = bl.setup_problem(ARM, poses, times, config=0, options=options)
    bins = 12
    expected, alphas, in_limits, feasible = _brute_force(poses, times, setup, bins, 0.05)
    # Both kinds of constraint cut something: limits (with the margin) and speeds.
    assert 0 < feasible < in_limits < bins ** len(times)
    res = bl.grid_dp(ARM, poses, times, config=0, bins=bins, options=options)
    assert res.ok, res.report
    assert res.cost == pytest.approx(expected, rel=1e-9)
    assert np.abs(wrap(res.alpha - alphas)).max() < 1e-12


@pytest.fixture(scope="module")
def small_line():
    return line_path(ARM, 40, 4.0)


@pytest.mark.slow
def test_grid_dp_respects_limits_and_clearance(small_line):
    poses, times = small_line
    free = bl.grid_dp(ARM, poses, times, config=0, bins=360)
    independent_check(ARM, free, poses, times)
    # A ball just off the elbow of the free path at mid-course forces a detour.
    k = 20
    S, E, W = poe_points(ARM, free.q[k])
    out = E - 0.5 * (S + W)
    ball = Solid("sphere", "ball", radius=0.08, p0=tuple(E + 0.1 * out / np.linalg.norm(out)))
    scene = rs.Scene([ball.to_resolver()])
    res = bl.grid_dp(ARM, poses, times, config=0, bins=360, scene=scene)
    independent_check(ARM, res, poses, times, solids=[ball], margin=0.02)
    assert scene.clearance_along(ARM, free.q).min() < 0.02  # the ball mattered


@pytest.mark.slow
def test_resolve_is_at_least_as_good_as_the_grid(small_line):
    poses, times = small_line
    dp = bl.grid_dp(ARM, poses, times, config=0)
    res = rs.resolve(ARM, poses, times, config=0)
    assert res.ok and dp.ok
    assert res.cost <= dp.cost * (1.0 + 1e-9)


# ---------------------------------------------------------------- fixed and greedy


def test_fixed_alpha_keeps_one_angle_and_reports_violations(small_line):
    poses, times = small_line
    res = bl.fixed_alpha(ARM, poses, times, config=0, alpha=0.0)
    np.testing.assert_array_equal(res.alpha, np.zeros(len(times)))
    # α = 0 is the highest elbow here, which puts joint 3 past its limit everywhere.
    assert not res.ok and res.violations.position > 0.1
    assert "position limits exceeded" in res.report and res.report.startswith("fixed α = 0°")
    at = -1.1
    res = bl.fixed_alpha(ARM, poses, times, config=0, alpha=at)
    np.testing.assert_allclose(wrap(res.alpha - at), 0.0, atol=1e-15)
    assert np.abs(poe_fk(ARM, res.q) - poses).max() < 1e-9


def test_greedy_takes_the_nearest_feasible_alpha(small_line):
    poses, times = small_line
    setup = bl.setup_problem(ARM, poses, times, config=0)
    res = bl.greedy(ARM, poses, times, config=0, alpha_start=0.5, setup=setup)
    previous = 0.5
    for k, waypoint in enumerate(setup.feasibility.waypoints):
        expected = nearest_in_arcs(waypoint.arcs, previous)
        assert abs(wrap(res.alpha[k] - expected)) < 1e-12
        assert waypoint.arcs.contains(res.alpha[k])
        previous = res.alpha[k]
    assert res.violations.position <= 1e-9


def test_greedy_reports_a_waypoint_without_feasible_alpha(small_line):
    poses, times = small_line
    squeezed = dataclasses.replace(ARM, upper=0.05 * ARM.upper)  # q4 cannot reach the pose
    res = bl.greedy(squeezed, poses, times, config=0)
    assert res.status is rs.Status.NO_FEASIBLE_ALPHA and "waypoint 0" in res.report


# ---------------------------------------------------------------- bad inputs


@pytest.mark.parametrize(
    ("call", "field"),
    [
        (lambda P, t: bl.grid_dp(ARM, P, t, config=0, bins=2), "bins"),
        (lambda P, t: bl.grid_dp(ARM, P, t, config=0, bins=12.5), "bins"),
        (lambda P, t: bl.grid_dp(ARM, P, t, config=9), "config"),
        (lambda P, t: bl.fixed_alpha(ARM, P, t, config=0, alpha=math.nan), "alpha"),
        (lambda P, t: bl.fixed_alpha(ARM, P, t, config=0, alpha="up"), "alpha"),
        (lambda P, t: bl.greedy(ARM, P, t, config=0, alpha_start=math.inf), "alpha_start"),
        (lambda P, t: bl.greedy(ARM, P, t[::-1], config=0), "times"),
        (lambda P, t: bl.fixed_alpha(ARM, P, t, config=0, setup="yes"), "setup"),
        (lambda P, t: bl.pseudo_inverse(ARM, P, t, np.zeros(6)), "q_start"),
        (lambda P, t: bl.pseudo_inverse(ARM, P, t, np.zeros(7)), "q_start"),
        (lambda P, t: bl.pseudo_inverse(ARM, P, t, ARM.ik(P[0], 0, 0), gain=-1.0), "gain"),
        (lambda P, t: bl.pseudo_inverse(ARM, P, t, ARM.ik(P[0], 0, 0), feedback=None), "feedback"),
        (lambda P, t: verify.check_trajectory(ARM, P, t, np.zeros((3, 7))), "q"),
        (lambda P, t: verify.check_trajectory(ARM, P, t, np.zeros((40, 7)), config="x"), "config"),
    ],
)  # fmt: skip
def test_bad_inputs_name_the_field(small_line, call, field):
    poses, times = small_line
    with pytest.raises(rs.InvalidInput, match=rf"^{field}\b"):
        call(poses, times)


def test_setup_of_other_poses_is_rejected(small_line):
    poses, times = small_line
    setup = bl.setup_problem(ARM, poses[:20], times[:20], config=0)
    with pytest.raises(rs.InvalidInput, match="setup"):
        bl.fixed_alpha(ARM, poses, times, config=0, setup=setup)


# ---------------------------------------------------------------- the comparison


def _tiny_case() -> compare.Case:
    poses, times = line_path(ARM, 50, 2.0)
    return compare.Case("tiny line", ARM, poses, times, config=0)


@pytest.mark.slow
def test_comparison_on_a_tiny_problem():
    rows, _ = compare.compare_case(_tiny_case())
    methods = [r.method for r in rows]
    assert methods[0] == "resolve osqp"
    for name in ("DP-360", "pseudo-inverse", "fixed α = 0", "greedy"):
        assert name in methods
    dp = next(r for r in rows if r.method == "DP-360")
    assert dp.cost_ratio == 1.0 and dp.time_ratio == 1.0
    osqp = rows[0]
    # No violation beyond the checker's 1e-9; a limit met exactly may show rounding.
    assert osqp.ok and osqp.position[0] == 0 and osqp.velocity[0] == 0
    assert osqp.position[1] <= 1e-9 and osqp.velocity[1] <= 1e-9
    assert osqp.cost_ratio <= 1.0 + 1e-9
    fixed = next(r for r in rows if r.method == "fixed α = 0")
    assert fixed.position[0] == 50  # joint 3 past its limit at every waypoint
    casadi = next(r for r in rows if r.method == "resolve casadi")
    assert casadi.ok and casadi.first_seconds > 0.0
    table = compare.format_table(rows)
    assert "== tiny line ==" in table and "target for resolve osqp" in table
    assert "target for resolve casadi" in table
    for name in methods:
        assert name in table


@pytest.mark.slow
def test_cli_compare(monkeypatch, capsys):
    monkeypatch.setattr(compare, "standard_cases", lambda quick: ([_tiny_case()], ["a note"]))
    assert main(["bench", "trajectory", "--compare", "--quick"]) == 0
    out = capsys.readouterr().out
    assert "DP-360" in out and "note: a note" in out
    assert main(["bench", "ik", "--compare"]) == 2
    assert "--compare" in capsys.readouterr().err


def test_verdicts_split_off_the_shared_map_when_the_time_target_is_missed():
    def row(method, seconds, map_seconds, first=math.nan):
        return compare.CompareRow(
            "p", method, True, "solved", (0, 0.0), (0, 0.0), 0.0, 0.05, 1.0, 1.0, 0.5,
            seconds, 1.0, cost_ratio=1.0, time_ratio=seconds / 2.0, first_seconds=first,
            map_seconds=map_seconds,
        )  # fmt: skip

    rows = [
        row("resolve osqp", 0.5, 0.4),
        row("resolve casadi", 1.0, 0.4, 2.5),
        row("DP-360", 2.0, 0.4),
    ]
    osqp, map_line, casadi = compare._verdicts(rows)
    assert "time ≤ 0.1 × DP-360 MISSES" in osqp and "time ratio 0.250" in osqp
    # Without the 0.4 s map: 0.1 s against 1.6 s.
    assert "the rest takes 0.100 s against 1.600 s (0.062×)" in map_line
    assert "MISSES (time ratio 0.500, first call 1.250)" in casadi
    rows[0] = row("resolve osqp", 0.1, 0.05)
    assert len(compare._verdicts(rows)) == 2  # target met: no split


# ---------------------------------------------------------------- an arm with base and offsets


def test_baselines_on_a_mounted_arm_match_its_twin_in_the_model_frame():
    # The URDF test arm with a turned base and joint zero offsets: each baseline takes and
    # returns the user's frame and joint values, and equals the same method run by hand on
    # arm.unmounted() with the poses moved into the model frame (less the offsets).
    text = uh.offset_rotated()
    arm = rs.Arm.from_urdf(text)
    twin, inv = arm.unmounted(), np.linalg.inv(arm.base)
    fk = uh.UrdfFK(text, "world", "tool0")
    q0 = np.array([0.4, -1.2, 0.5, 2.4, 0.6, 1.0, 0.3])  # joint 4 past π in the model
    times = np.linspace(0.0, 1.0, 21)
    poses = np.repeat(fk(q0)[None], times.size, axis=0)
    poses[:, :3, 3] += np.outer(times, [0.05, -0.03, 0.02])
    cfg = arm.config_of(q0)
    runs = {
        "grid": lambda a, P, q: bl.grid_dp(a, P, times, config=cfg, bins=90),
        "greedy": lambda a, P, q: bl.greedy(a, P, times, config=cfg),
        "fixed": lambda a, P, q: bl.fixed_alpha(a, P, times, config=cfg, alpha=0.3),
        "pinv": lambda a, P, q: bl.pseudo_inverse(a, P, times, q, feedback=5.0),
    }
    for name, run in runs.items():
        mine = run(arm, poses, q0)
        theirs = run(twin, inv @ poses, q0 + arm.offsets)
        assert mine.ok == theirs.ok and mine.status == theirs.status, name
        assert np.abs(mine.q - (theirs.q - arm.offsets)).max() <= 1e-9, name
        assert np.abs(mine.alpha - theirs.alpha).max() <= 1e-9, name
        if mine.ok:
            closure = max(
                float(np.abs(fk(x) - P).max()) for x, P in zip(mine.q, poses, strict=True)
            )
            assert closure <= 1e-9, name
            assert arm.within_limits(mine.q, -1e-12).all(), name
    assert bl.grid_dp(arm, poses, times, config=cfg, bins=90).ok
