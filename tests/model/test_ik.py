"""Tests of resolver.ik: closed-form IK at α, all 8 configurations, batches, arm_angle, config.

Closure is measured with the independent product-of-exponentials FK (conftest.poe_fk); α is
compared with the angle computed from independent elbow and wrist points and the design's
reference basis (conftest.reference_alpha).
"""

from __future__ import annotations

import itertools
import math
import re

import numpy as np
import pytest
from conftest import (
    ARM_FACTORIES,
    ARM_NAMES,
    PI,
    max_abs,
    poe_fk,
    poe_points,
    pose,
    pose_with_wrist,
    random_q,
    reference_alpha,
    reference_circle,
    wrap,
)
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

import resolver as rs

CLOSURE = 1e-10
SEEDS = {name: 1000 + 7 * i for i, name in enumerate(ARM_NAMES)}


def closure_errors(arm: rs.Arm, Q: np.ndarray, Ts: np.ndarray) -> np.ndarray:
    """Max abs entry of the 4x4 difference between the independent FK of each row and Ts."""
    return np.abs(poe_fk(arm, Q) - Ts).max(axis=(1, 2))


def in_range(Q) -> bool:
    Q = np.asarray(Q)
    return bool(np.all(Q > -PI) and np.all(Q <= PI))


def numbers_in(message: str) -> list[float]:
    return [float(x) for x in re.findall(r"-?\d+(?:\.\d+)?(?:e[-+]?\d+)?", message)]


# ---------------------------------------------------------------- 1. FK∘IK closure


@pytest.mark.parametrize("name", ARM_NAMES)
def test_closure_of_ik_at_random_alpha_and_config(name):
    arm = ARM_FACTORIES[name]()
    rng = np.random.default_rng(SEEDS[name])
    N = 10_000
    Q = random_q(arm, rng, N)
    Ts = poe_fk(arm, Q)
    alphas = rng.uniform(-PI, PI, N)
    cfgs = rng.integers(0, 8, N)
    sol = np.empty((N, 7))
    for i in range(N):
        sol[i] = arm.ik(Ts[i], alphas[i], int(cfgs[i]))
    assert np.isfinite(sol).all()
    assert in_range(sol)
    assert closure_errors(arm, sol, Ts).max() <= CLOSURE
    # The requested configuration is the one returned (no joint is exactly 0 here).
    got = (sol[:, 1] < 0) + 2 * (sol[:, 3] < 0) + 4 * (sol[:, 5] < 0)
    np.testing.assert_array_equal(got, cfgs)


@pytest.mark.parametrize("name", ARM_NAMES)
def test_closure_of_ik_all_at_random_alpha(name):
    arm = ARM_FACTORIES[name]()
    rng = np.random.default_rng(SEEDS[name] + 1)
    N = 10_000
    Q = random_q(arm, rng, N)
    Ts = poe_fk(arm, Q)
    alphas = rng.uniform(-PI, PI, N)
    sol = np.empty((N, 8, 7))
    for i in range(N):
        sol[i] = arm.ik_all(Ts[i], alphas[i])
    assert np.isfinite(sol).all()
    assert in_range(sol)
    err = closure_errors(arm, sol.reshape(-1, 7), np.repeat(Ts, 8, axis=0))
    assert err.max() <= CLOSURE


# ---------------------------------------------------------------- 2. round trip


def regular_mask(arm: rs.Arm, Q: np.ndarray, tol: float = 1e-3) -> np.ndarray:
    """Rows away from the q2/q4/q6 singularities and from n ∥ reference."""
    S, _, W = poe_points(arm, Q)
    n = (W - S) / np.linalg.norm(W - S, axis=1)[:, None]
    off_reference = np.linalg.norm(np.cross(n, np.asarray(arm.reference)), axis=1) > tol
    return (np.abs(np.sin(Q[:, [1, 3, 5]])) > tol).all(axis=1) & off_reference


@pytest.mark.parametrize("name", ARM_NAMES)
def test_round_trip_ik_of_fk_is_q(name):
    arm = ARM_FACTORIES[name]()
    rng = np.random.default_rng(SEEDS[name] + 2)
    Q = random_q(arm, rng, 10_000)
    Q = Q[regular_mask(arm, Q)]
    assert len(Q) > 9_000
    Ts = poe_fk(arm, Q)
    alphas = arm.arm_angle(Q)
    worst = 0.0
    for i in range(len(Q)):
        cfg = arm.config_of(Q[i])
        worst = max(worst, max_abs(arm.ik(Ts[i], alphas[i], cfg), Q[i]))
    assert worst <= 1e-9


@pytest.mark.parametrize("name", ARM_NAMES)
def test_arm_angle_matches_independent_geometry(name):
    arm = ARM_FACTORIES[name]()
    rng = np.random.default_rng(SEEDS[name] + 3)
    Q = random_q(arm, rng, 5_000)
    Q = Q[regular_mask(arm, Q)]
    alphas = arm.arm_angle(Q)
    assert alphas.shape == (len(Q),)
    assert in_range(alphas)
    assert max_abs(wrap(alphas - reference_alpha(arm, Q)), 0.0) <= 1e-9
    singles = np.array([arm.arm_angle(q) for q in Q[:500]])
    assert isinstance(arm.arm_angle(Q[0]), float)
    assert max_abs(singles, alphas[:500]) <= 1e-12


@pytest.mark.parametrize("name", ARM_NAMES)
def test_arm_angle_of_ik_is_alpha(name):
    arm = ARM_FACTORIES[name]()
    rng = np.random.default_rng(SEEDS[name] + 4)
    Q = random_q(arm, rng, 1_000)
    Q = Q[regular_mask(arm, Q)]
    Ts = poe_fk(arm, Q)
    alphas = rng.uniform(-PI, PI, len(Q))
    sols = np.array([arm.ik_all(T, a) for T, a in zip(Ts, alphas, strict=True)])
    got = arm.arm_angle(sols.reshape(-1, 7)).reshape(-1, 8)
    assert max_abs(wrap(got - alphas[:, None]), 0.0) <= 1e-9


# ---------------------------------------------------------------- 3. ik_all


@pytest.mark.parametrize("name", ARM_NAMES)
def test_ik_all_rows(name):
    arm = ARM_FACTORIES[name]()
    rng = np.random.default_rng(SEEDS[name] + 5)
    Q = random_q(arm, rng, 300)
    Q = Q[regular_mask(arm, Q)]
    Ts = poe_fk(arm, Q)
    alphas = rng.uniform(-PI, PI, len(Q))
    for T, alpha in zip(Ts, alphas, strict=True):
        sols = arm.ik_all(T, alpha)
        assert sols.shape == (8, 7)
        assert closure_errors(arm, sols, np.broadcast_to(T, (8, 4, 4))).max() <= CLOSURE
        for i, j in itertools.combinations(range(8), 2):
            assert max_abs(sols[i], sols[j]) > 1e-6
        for i in range(8):
            cfg = rs.Config.from_index(i)
            assert arm.config_of(sols[i]) == cfg
            assert arm.config_of(sols[i]).index == i
            assert max_abs(arm.ik(T, alpha, i), sols[i]) <= 1e-12
            assert max_abs(arm.ik(T, alpha, cfg), sols[i]) <= 1e-12
        _, E, _ = arm.joint_points(sols)
        assert max_abs(E, E[0]) <= 1e-12
        assert max_abs(E[0], arm.circle(T).elbow(alpha)) <= 1e-12


def test_ik_all_stays_in_half_open_range_when_a_joint_is_near_zero():
    arm = rs.Arm.iiwa14()
    T = arm.fk([0.3, 0.5, 0.0, 1.0, 0.0, 0.6, 0.0])
    sols = arm.ik_all(T, 0.0)
    assert in_range(sols)
    for i in range(8):
        assert max_abs(sols[i], arm.ik(T, 0.0, i)) <= 1e-12


def test_ik_all_stays_in_half_open_range_when_the_elbow_is_folded():
    arm = rs.Arm.iiwa14()
    T = arm.fk([0.7, 0.5, -0.4, PI, 0.3, 0.6, 0.2])
    sols = arm.ik_all(T, 0.0)
    assert in_range(sols)


# ---------------------------------------------------------------- 4. batches


@pytest.mark.parametrize("name", ARM_NAMES)
def test_ik_batch_equals_loop(name):
    arm = ARM_FACTORIES[name]()
    rng = np.random.default_rng(SEEDS[name] + 6)
    N = 400
    Q = random_q(arm, rng, N)
    Ts = poe_fk(arm, Q)
    alphas = rng.uniform(-PI, PI, N)
    for cfg in range(8):
        res = arm.ik_batch(Ts, alphas, cfg)
        loop = np.array([arm.ik(T, a, cfg) for T, a in zip(Ts, alphas, strict=True)])
        assert res.q.shape == (N, 7)
        assert res.ok.all()
        assert res.reason == [""] * N
        assert (res.status == rs.IKStatus.OK).all()
        assert max_abs(res.q, loop) <= 1e-12
        assert in_range(res.q)
        scalar = arm.ik_batch(Ts, 0.25, rs.Config.from_index(cfg))
        loop = np.array([arm.ik(T, 0.25, cfg) for T in Ts])
        assert max_abs(scalar.q, loop) <= 1e-12


def unreachable_poses(arm: rs.Arm, rng: np.random.Generator):
    """(too_far, too_close) TCP poses with their wrist distances."""
    lo, hi = abs(arm.d_se - arm.d_ew), arm.d_se + arm.d_ew
    S = np.array([0.0, 0.0, arm.d_bs])
    R = Rotation.from_rotvec(rng.normal(size=3)).as_matrix()
    n = rng.normal(size=3)
    n /= np.linalg.norm(n)
    far = pose_with_wrist(arm, S + (hi + 0.05) * n, R)
    close = pose_with_wrist(arm, S + 0.5 * lo * n, R)
    return (far, hi + 0.05), (close, 0.5 * lo)


@pytest.mark.parametrize("name", ARM_NAMES)
def test_ik_batch_marks_unreachable_rows(name):
    arm = ARM_FACTORIES[name]()
    rng = np.random.default_rng(SEEDS[name] + 7)
    Q = random_q(arm, rng, 6)
    good = list(poe_fk(arm, Q))
    (far, L_far), (close, L_close) = unreachable_poses(arm, rng)
    Ts = np.array([good[0], far, good[1], close, good[2], far, good[3], good[4], close, good[5]])
    alphas = rng.uniform(-PI, PI, len(Ts))
    res = arm.ik_batch(Ts, alphas, 5)
    bad_far, bad_close = [1, 5], [3, 8]
    expected_ok = np.ones(len(Ts), bool)
    expected_ok[bad_far + bad_close] = False
    np.testing.assert_array_equal(res.ok, expected_ok)
    assert np.isnan(res.q[~expected_ok]).all()
    assert np.isfinite(res.q[expected_ok]).all()
    for i in np.flatnonzero(expected_ok):
        assert max_abs(res.q[i], arm.ik(Ts[i], alphas[i], 5)) <= 1e-12
        assert res.reason[i] == ""
    for i in bad_far:
        assert "too far" in res.reason[i]
        assert res.status[i] == rs.IKStatus.TOO_FAR
        assert res.distance[i] == pytest.approx(L_far, abs=1e-12)
    for i in bad_close:
        assert "too close" in res.reason[i]
        assert res.status[i] == rs.IKStatus.TOO_CLOSE
        assert res.distance[i] == pytest.approx(L_close, abs=1e-12)


def test_ik_batch_rejects_wrong_alphas_shape():
    arm = rs.Arm.iiwa14()
    Ts = arm.fk(np.zeros((3, 7)) + 0.3)
    for alphas in (np.zeros(2), np.zeros((3, 1)), np.zeros(4)):
        with pytest.raises(rs.InvalidInput, match="alphas"):
            arm.ik_batch(Ts, alphas, 0)


def test_ik_batch_rejects_non_finite_alpha():
    arm = rs.Arm.iiwa14()
    Ts = arm.fk(np.zeros((3, 7)) + 0.3)
    with pytest.raises(rs.InvalidInput, match=r"alphas\[1\]"):
        arm.ik_batch(Ts, [0.0, np.nan, 0.0], 0)


def test_ik_batch_rejects_non_numeric_alphas():
    arm = rs.Arm.iiwa14()
    Ts = arm.fk(np.zeros((3, 7)) + 0.3)
    with pytest.raises(rs.InvalidInput, match="alphas"):
        arm.ik_batch(Ts, "x", 0)


@pytest.mark.parametrize("cfg", [8, -1, "x", (1, 0, 1), True])
def test_ik_batch_rejects_bad_config(cfg):
    arm = rs.Arm.iiwa14()
    Ts = arm.fk(np.zeros((2, 7)) + 0.3)
    with pytest.raises(rs.InvalidInput, match="cfg"):
        arm.ik_batch(Ts, 0.0, cfg)


# ---------------------------------------------------------------- 5. singular cases


def check_pose_solutions(arm: rs.Arm, T: np.ndarray, alphas, tol: float = 1e-9) -> None:
    """ik (every configuration), ik_all and ik_batch at each α: finite and FK-closed."""
    for alpha in alphas:
        sols = np.array([arm.ik(T, alpha, c) for c in range(8)])
        assert np.isfinite(sols).all() and in_range(sols)
        assert closure_errors(arm, sols, np.broadcast_to(T, (8, 4, 4))).max() <= tol
        every = arm.ik_all(T, alpha)
        # (ik_all's range (-pi, pi] is checked separately, in the half-open-range tests below.)
        assert np.isfinite(every).all()
        assert max_abs(wrap(every - sols), 0.0) <= 1e-9
        assert closure_errors(arm, every, np.broadcast_to(T, (8, 4, 4))).max() <= tol
    for c in range(8):
        res = arm.ik_batch(np.broadcast_to(T, (len(alphas), 4, 4)), np.asarray(alphas), c)
        assert res.ok.all() and np.isfinite(res.q).all()
        assert closure_errors(arm, res.q, np.broadcast_to(T, (len(alphas), 4, 4))).max() <= tol


ALPHAS = np.linspace(-PI, PI, 9)[1:]


@pytest.mark.parametrize("name", ARM_NAMES)
@pytest.mark.parametrize("q2", [0.0, 1e-14])
def test_shoulder_singularity_keeps_q1_hint(name, q2):
    arm = ARM_FACTORIES[name]()
    q = np.array([0.7, q2, -0.4, 1.1, 0.3, -0.8, 0.2])
    T = arm.fk(q)
    # The upper arm is along base z: the elbow is straight above the shoulder.
    _, E, _ = poe_points(arm, q)
    np.testing.assert_allclose(E, [0.0, 0.0, arm.d_bs + arm.d_se], atol=1e-13)
    alpha = arm.arm_angle(q)
    assert wrap(alpha - arm.circle(T).angle_of(E)) == pytest.approx(0.0, abs=1e-9)
    cfg = arm.config_of(q)
    r = arm.ik(T, alpha, cfg, q_hint=q)
    assert closure_errors(arm, r[None], T[None])[0] <= 1e-9
    assert r[0] == pytest.approx(q[0], abs=1e-15)
    assert max_abs(r, q) <= 1e-9
    hint = np.array([-1.2, 0, 0, 0, 0, 0, 0])
    r = arm.ik(T, alpha, cfg, q_hint=hint)
    assert r[0] == pytest.approx(-1.2, abs=1e-15)
    assert closure_errors(arm, r[None], T[None])[0] <= 1e-9
    r = arm.ik(T, alpha, cfg)
    assert r[0] == 0.0
    assert np.isfinite(r).all()
    assert closure_errors(arm, r[None], T[None])[0] <= 1e-9
    check_pose_solutions(arm, T, ALPHAS)


@pytest.mark.parametrize("name", ARM_NAMES)
def test_elbow_stretched(name):
    arm = ARM_FACTORIES[name]()
    q = np.array([0.7, 0.5, -0.4, 0.0, 0.3, -0.8, 0.2])
    T = arm.fk(q)
    c = arm.circle(T)
    assert c.distance == pytest.approx(arm.d_se + arm.d_ew, abs=1e-12)
    assert c.radius <= 1e-7
    S, E, W = poe_points(arm, q)
    # The elbow is on the shoulder-wrist line.
    assert max_abs(E, S + arm.d_se * (W - S) / np.linalg.norm(W - S)) <= 1e-12
    elbows = []
    for alpha in ALPHAS:
        for cfg in range(8):
            r = arm.ik(T, alpha, cfg)
            assert np.isfinite(r).all()
            assert abs(r[3]) <= 1e-6
            assert closure_errors(arm, r[None], T[None])[0] <= 1e-9
            elbows.append(poe_points(arm, r)[1])
    # The elbow does not move with α: it stays on the shoulder-wrist line.
    assert max_abs(np.array(elbows), E) <= 1e-7
    check_pose_solutions(arm, T, ALPHAS)


@pytest.mark.parametrize("name", ARM_NAMES)
def test_wrist_on_the_reach_boundary(name):
    # Beyond the reach by less than the tolerance: accepted, with radius exactly 0.
    arm = ARM_FACTORIES[name]()
    rng = np.random.default_rng(3)
    n = np.array([0.3, -0.5, 0.8])
    n /= np.linalg.norm(n)
    R = Rotation.from_rotvec(rng.normal(size=3)).as_matrix()
    W = np.array([0.0, 0.0, arm.d_bs]) + (arm.d_se + arm.d_ew + 5e-13) * n
    T = pose_with_wrist(arm, W, R)
    assert arm.circle(T).radius == 0.0
    check_pose_solutions(arm, T, ALPHAS)


@pytest.mark.parametrize("name", ARM_NAMES)
@pytest.mark.parametrize("q6", [0.0, 1e-14])
def test_wrist_singularity_keeps_q5_hint(name, q6):
    arm = ARM_FACTORIES[name]()
    q = np.array([0.7, 0.5, -0.4, 1.0, 0.3, q6, 0.2])
    T = arm.fk(q)
    alpha, cfg = arm.arm_angle(q), arm.config_of(q)
    r = arm.ik(T, alpha, cfg, q_hint=q)
    assert r[4] == pytest.approx(q[4], abs=1e-15)
    assert max_abs(r, q) <= 1e-9
    assert closure_errors(arm, r[None], T[None])[0] <= 1e-9
    hint = np.array([0, 0, 0, 0, 1.1, 0, 0])
    r = arm.ik(T, alpha, cfg, q_hint=hint)
    assert r[4] == pytest.approx(1.1, abs=1e-15)
    assert closure_errors(arm, r[None], T[None])[0] <= 1e-9
    r = arm.ik(T, alpha, cfg)
    assert r[4] == 0.0
    assert closure_errors(arm, r[None], T[None])[0] <= 1e-9
    check_pose_solutions(arm, T, ALPHAS)


@pytest.mark.parametrize("name", ARM_NAMES)
@pytest.mark.parametrize("sign", [1, -1])
def test_wrist_at_the_elbow_limit_distance(name, sign):
    arm = ARM_FACTORIES[name]()
    q4 = sign * math.radians(120.0)
    q = np.array([0.7, 0.5, -0.4, q4, 0.3, 0.6, 0.2])
    T = arm.fk(q)
    L = math.sqrt(arm.d_se**2 + arm.d_ew**2 + 2 * arm.d_se * arm.d_ew * math.cos(q4))
    c = arm.circle(T)
    assert c.distance == pytest.approx(L, abs=1e-12)
    assert c.radius == pytest.approx(reference_circle(arm, T)["R"], abs=1e-12)
    r = arm.ik(T, arm.arm_angle(q), arm.config_of(q))
    assert max_abs(r, q) <= 1e-9
    for alpha in ALPHAS:
        for cfg in range(8):
            assert abs(arm.ik(T, alpha, cfg)[3]) == pytest.approx(abs(q4), abs=1e-9)
    check_pose_solutions(arm, T, ALPHAS)


def test_elbow_fully_folded_iiwa14():
    arm = rs.Arm.iiwa14()
    q = np.array([0.7, 0.5, -0.4, PI, 0.3, 0.6, 0.2])
    T = arm.fk(q)
    c = arm.circle(T)
    assert c.distance == pytest.approx(abs(arm.d_se - arm.d_ew), abs=1e-12)
    assert c.radius <= 1e-6
    for alpha in ALPHAS:
        for cfg in range(8):
            r = arm.ik(T, alpha, cfg)
            assert abs(r[3]) == pytest.approx(PI, abs=1e-6)
    check_pose_solutions(arm, T, ALPHAS)
    # Slightly closer than fully folded is out of reach.
    S = np.array([0.0, 0.0, arm.d_bs])
    n = (c.wrist - S) / c.distance
    T_in = pose_with_wrist(arm, S + (abs(arm.d_se - arm.d_ew) - 1e-6) * n, T[:3, :3])
    with pytest.raises(rs.Unreachable, match="too close"):
        arm.ik(T_in, 0.0, 0)


def test_elbow_fully_folded_iiwa7_is_too_close():
    # d_se == d_ew: folding puts the wrist on the shoulder, where the axis is undefined.
    arm = rs.Arm.iiwa7()
    T = arm.fk([0.7, 0.5, -0.4, PI, 0.3, 0.6, 0.2])
    with pytest.raises(rs.Unreachable, match="too close"):
        arm.ik(T, 0.0, 0)


@pytest.mark.parametrize("name", ARM_NAMES)
@pytest.mark.parametrize("direction", [1.0, -1.0])
@pytest.mark.parametrize("offset", [0.0, 1e-12])
def test_shoulder_wrist_axis_parallel_to_reference(name, direction, offset):
    arm = ARM_FACTORIES[name]()
    rng = np.random.default_rng(17)
    S = np.array([0.0, 0.0, arm.d_bs])
    L = 0.25 if direction < 0 else 0.6
    W = S + direction * L * np.asarray(arm.reference) + [offset, 0.0, 0.0]
    for _ in range(3):
        T = pose_with_wrist(arm, W, Rotation.from_rotvec(rng.normal(size=3)).as_matrix())
        c = arm.circle(T)
        np.testing.assert_allclose(c.axis, direction * np.asarray(arm.reference), atol=1e-11)
        # The fallback basis is orthonormal and right-handed; with the default +z reference
        # it is a base axis normal to z.
        basis = np.array([c.e1, c.e2, c.axis])
        np.testing.assert_allclose(basis @ basis.T, np.eye(3), atol=1e-12)
        np.testing.assert_allclose(np.cross(c.axis, c.e1), c.e2, atol=1e-12)
        assert min(max_abs(np.abs(c.e1), [1, 0, 0]), max_abs(np.abs(c.e1), [0, 1, 0])) <= 1e-11
        for alpha in ALPHAS:
            for cfg in range(8):
                q = arm.ik(T, alpha, cfg)
                assert closure_errors(arm, q[None], T[None])[0] <= 1e-9
                a2 = arm.arm_angle(q)
                assert wrap(a2 - alpha) == pytest.approx(0.0, abs=1e-9)
                back = arm.ik(arm.fk(q), a2, arm.config_of(q))
                assert max_abs(wrap(back - q), 0.0) <= 1e-9
                assert max_abs(arm.joint_points(q)[1], c.elbow(alpha)) <= 1e-12
        check_pose_solutions(arm, T, ALPHAS[::2])


# ---------------------------------------------------------------- 6. unreachable


@pytest.mark.parametrize("name", ARM_NAMES)
@pytest.mark.parametrize("method", ["ik", "ik_all", "circle"])
def test_unreachable_messages(name, method):
    arm = ARM_FACTORIES[name]()
    (far, L_far), (close, L_close) = unreachable_poses(arm, np.random.default_rng(5))
    call = {
        "ik": lambda T: arm.ik(T, 0.3, 2),
        "ik_all": lambda T: arm.ik_all(T, 0.3),
        "circle": lambda T: arm.circle(T),
    }[method]
    lo, hi = abs(arm.d_se - arm.d_ew), arm.d_se + arm.d_ew
    for T, L, what, limit in ((far, L_far, "too far", hi), (close, L_close, "too close", lo)):
        with pytest.raises(rs.Unreachable) as info:
            call(T)
        message = str(info.value)
        assert what in message
        values = numbers_in(message)
        assert any(abs(v - L) <= 1e-5 * L for v in values), message
        assert any(abs(v - limit) <= 1e-5 * limit for v in values), message
        assert isinstance(info.value, rs.ResolverError)


def test_wrist_on_the_shoulder_is_too_close():
    arm = rs.Arm.iiwa7()
    T = pose_with_wrist(arm, [0.0, 0.0, arm.d_bs], np.eye(3))
    with pytest.raises(rs.Unreachable, match="too close"):
        arm.ik(T, 0.0, 0)
    res = arm.ik_batch(T[None], 0.0, 0)
    assert not res.ok[0] and "too close" in res.reason[0]


# ---------------------------------------------------------------- 7. bad input


@pytest.fixture
def pose_t():
    arm = rs.Arm.iiwa14()
    return arm, arm.fk([0.3, 0.5, -0.2, 1.0, 0.4, 0.6, 0.1])


@pytest.mark.parametrize("alpha", [float("nan"), float("inf"), "x", None, [0.1, 0.2]])
def test_bad_alpha_is_rejected(pose_t, alpha):
    arm, T = pose_t
    with pytest.raises(rs.InvalidInput, match="alpha"):
        arm.ik(T, alpha, 0)
    with pytest.raises(rs.InvalidInput, match="alpha"):
        arm.ik_all(T, alpha)


def test_numeric_string_alpha_is_rejected(pose_t):
    arm, T = pose_t
    with pytest.raises(rs.InvalidInput, match="alpha"):
        arm.ik(T, "0.5", 0)


@pytest.mark.parametrize("cfg", [8, -1, "x", (1, 0, 1), (1, 1), 2.5, None])
def test_bad_config_is_rejected(pose_t, cfg):
    arm, T = pose_t
    with pytest.raises(rs.InvalidInput, match="cfg"):
        arm.ik(T, 0.0, cfg)


def test_bool_config_is_rejected(pose_t):
    arm, T = pose_t
    with pytest.raises(rs.InvalidInput, match="cfg"):
        arm.ik(T, 0.0, True)


def test_config_forms_are_equivalent(pose_t):
    arm, T = pose_t
    for i, cfg in enumerate(rs.Config.all()):
        expected = arm.ik(T, 0.4, i)
        assert max_abs(arm.ik(T, 0.4, cfg), expected) == 0.0
        assert max_abs(arm.ik(T, 0.4, tuple(cfg)), expected) == 0.0
        assert max_abs(arm.ik(T, 0.4, list(cfg)), expected) == 0.0
        assert arm.config_of(expected) == cfg


@pytest.mark.parametrize("hint", [np.zeros(6), np.r_[np.zeros(6), np.nan], np.zeros((7, 1))])
def test_bad_q_hint_is_rejected(pose_t, hint):
    arm, T = pose_t
    with pytest.raises(rs.InvalidInput, match="q_hint"):
        arm.ik(T, 0.0, 0, q_hint=hint)


def test_non_numeric_q_hint_is_rejected(pose_t):
    arm, T = pose_t
    with pytest.raises(rs.InvalidInput, match="q_hint"):
        arm.ik(T, 0.0, 0, q_hint=["a"] * 7)


def test_q_hint_does_not_change_regular_solutions(pose_t):
    arm, T = pose_t
    hint = np.array([2.0, -1.0, 0.5, -0.5, 1.5, 0.3, -2.0])
    for cfg in range(8):
        assert max_abs(arm.ik(T, 0.4, cfg, q_hint=hint), arm.ik(T, 0.4, cfg)) == 0.0


# ---------------------------------------------------------------- config


def test_config_index_round_trip():
    seen = set()
    for i in range(8):
        cfg = rs.Config.from_index(i)
        assert cfg.index == i
        assert rs.Config(cfg.shoulder, cfg.elbow, cfg.wrist) == cfg
        seen.add(cfg)
    assert len(seen) == 8
    assert rs.Config.all() == tuple(rs.Config.from_index(i) for i in range(8))
    assert rs.Config(shoulder=1, elbow=-1, wrist=1).index == 2
    assert rs.Config().index == 0
    assert rs.Config(-1, -1, -1).index == 7


@given(st.sampled_from([1, -1]), st.sampled_from([1, -1]), st.sampled_from([1, -1]))
@settings(derandomize=True, deadline=None, max_examples=20)
def test_config_index_formula(shoulder, elbow, wrist):
    cfg = rs.Config(shoulder=shoulder, elbow=elbow, wrist=wrist)
    assert cfg.index == (shoulder < 0) * 1 + (elbow < 0) * 2 + (wrist < 0) * 4
    assert rs.Config.from_index(cfg.index) == cfg


@pytest.mark.parametrize("index", [8, -1, True, 2.0, "1"])
def test_config_from_bad_index(index):
    with pytest.raises(rs.InvalidInput, match="index"):
        rs.Config.from_index(index)


def test_config_of_counts_zero_as_plus():
    arm = rs.Arm.iiwa14()
    assert arm.config_of(np.zeros(7)) == rs.Config(1, 1, 1)
    q = np.array([0.1, -0.2, 0.3, 0.0, 0.5, -1e-300, 0.7])
    assert arm.config_of(q) == rs.Config(shoulder=-1, elbow=1, wrist=-1)
    # Signs are of q as reported, whatever the arm's joint sign convention.
    q = np.array([0.0, 0.2, 0.0, -0.4, 0.0, 0.6, 0.0])
    assert ARM_FACTORIES["custom"]().config_of(q) == rs.Config(1, -1, 1)


def test_ik_accepts_list_pose(pose_t):
    arm, T = pose_t
    assert max_abs(arm.ik(T.tolist(), 0.2, 3), arm.ik(T, 0.2, 3)) == 0.0


def test_pose_helper_round_trip():
    # Guard for the test helpers themselves: pose_with_wrist places the wrist where asked.
    arm = ARM_FACTORIES["custom"]()
    W = np.array([0.2, -0.1, 0.6])
    T = pose_with_wrist(arm, W, Rotation.from_rotvec([0.1, 0.2, 0.3]).as_matrix())
    np.testing.assert_allclose(reference_circle(arm, T)["W"], W, atol=1e-15)
    assert pose(np.eye(3), [1, 2, 3])[2, 3] == 3
