"""Exact joint-limit arcs: checked against dense sampling through the closed-form IK."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import resolver as rs

TWO_PI = 2.0 * math.pi
SAMPLES = 4096

CUSTOM = rs.Arm(
    d_bs=0.30,
    d_se=0.45,
    d_ew=0.35,
    d_wf=0.10,
    signs=(-1, 1, -1, 1, 1, -1, 1),
    lower=np.radians([-150, -100, -200, -30, -90, -60, -300]),
    upper=np.radians([100, 130, 160, 140, 170, 110, 300]),
    tool=np.array([[0, -1, 0, 0.02], [1, 0, 0, 0.0], [0, 0, 1, 0.08], [0, 0, 0, 1.0]]),
    name="custom",
)
ARMS = {"iiwa14": rs.Arm.iiwa14(), "iiwa7": rs.Arm.iiwa7(), "custom": CUSTOM}


def within_windows(arm: rs.Arm, Q: np.ndarray, margin: float = 0.0) -> np.ndarray:
    """Joint-limit check in any winding: (q − lower − m) mod 2π ≤ upper − lower − 2m."""
    width = arm.upper - arm.lower - 2 * margin
    inside = ((Q - arm.lower - margin) % TWO_PI <= width) | (width >= TWO_PI)
    return inside.all(axis=-1)


def circular_distance(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.abs((a - b + math.pi) % TWO_PI - math.pi)


def sampled_agreement(arm, T, cfg, arcs, margin=0.0, offset=0.0):
    """Count samples where IK's limit check and the arcs disagree, away from arc ends."""
    alphas = np.linspace(-math.pi, math.pi, SAMPLES, endpoint=False) + offset
    res = arm.ik_batch(np.broadcast_to(T, (SAMPLES, 4, 4)), alphas, cfg)
    assert res.ok.all()
    truth = within_windows(arm, res.q, margin)
    claimed = arcs.contains(alphas)
    ends = np.array(arcs.boundaries)
    # Only a sample where the two disagree can count, so only those are measured to the ends.
    differ = alphas[truth != claimed]
    if ends.size and differ.size:
        near_end = circular_distance(differ[:, None], ends[None, :]).min(axis=1) <= 1e-6
    else:
        near_end = np.zeros(differ.size, bool)
    return int((~near_end).sum())


def distance_to_limit(arm, q, margin=0.0):
    """Per joint, the circular distance of q to its nearest limit (after the margin)."""
    lo = arm.lower + margin
    hi = arm.upper - margin
    return np.minimum(circular_distance(q, lo), circular_distance(q, hi))


# What the poses reach, measured on the 2,000 poses this test once drew (800, 600, 600): the
# joints whose limits bound some arc end (joint 4, the elbow, is constant along α) and the
# numbers of intervals in a configuration's arcs (0 is empty; "full" a circle without ends).
# All of it was reached within the first 120 poses of each arm, so the poses below (1,000 in
# all, each drawn from the same uniform joint values) still reach every one of these cases:
# the test asserts that they do, so the smaller count cannot silently check less.
REACHED = {
    "iiwa14": ({1, 2, 3, 5, 6, 7}, set(range(8))),
    "iiwa7": ({1, 2, 3, 5, 6, 7}, set(range(8))),
    "custom": ({1, 2, 5, 6}, {0, 1, 2, 3, 4, "full"}),
}


@pytest.mark.slow
@pytest.mark.parametrize(
    ("name", "poses", "seed"), [("iiwa14", 400, 1), ("iiwa7", 300, 2), ("custom", 300, 3)]
)
def test_dense_sampling_agrees_with_exact_arcs(name, poses, seed):
    """1,000 poses in all × 8 configurations × 4,096 α through ik, plus arc ends at limits."""
    arm = ARMS[name]
    rng = np.random.default_rng(seed)
    Q = rng.uniform(arm.lower, arm.upper, (poses, 7))
    Ts = arm.fk(Q)
    disagreements = 0
    worst_end = 0.0
    bounding, counts = set(), set()
    for T, offset in zip(Ts, rng.uniform(0, TWO_PI / SAMPLES, poses), strict=True):
        all8 = arm.feasible_arcs_all(T)
        for cfg in range(8):
            arcs = arm.feasible_arcs(T, cfg)
            assert arcs == all8[cfg]
            disagreements += sampled_agreement(arm, T, cfg, arcs, offset=offset)
            full = not arcs.is_empty and not arcs.boundaries
            counts.add("full" if full else len(arcs.intervals))
            for end in arcs.boundaries:
                q = arm.ik(T, end, cfg)
                distance = distance_to_limit(arm, q)
                worst_end = max(worst_end, float(distance.min()))
                bounding.add(int(np.argmin(distance)) + 1)
    assert disagreements == 0
    assert worst_end <= 1e-9
    assert (bounding, counts) == REACHED[name]


@settings(
    derandomize=True, deadline=None, max_examples=60, suppress_health_check=[HealthCheck.too_slow]
)
@given(
    seed=st.integers(0, 2**32 - 1),
    margin=st.floats(0.0, 0.3),
    cfg=st.integers(0, 7),
)
def test_margin_shrinks_the_windows(seed, margin, cfg):
    arm = rs.Arm.iiwa14()
    rng = np.random.default_rng(seed)
    T = arm.fk(rng.uniform(arm.lower, arm.upper))
    arcs = arm.feasible_arcs(T, cfg, margin=margin)
    assert sampled_agreement(arm, T, cfg, arcs, margin=margin) == 0
    assert (arcs - arm.feasible_arcs(T, cfg)).measure <= 1e-12
    for end in arcs.boundaries:
        assert distance_to_limit(arm, arm.ik(T, end, cfg), margin).min() <= 1e-9


def test_joint_functions_match_ik_and_their_derivative():
    arm = CUSTOM
    rng = np.random.default_rng(7)
    alphas = np.linspace(-math.pi, math.pi, 1000, endpoint=False) + 1e-3
    for _ in range(40):
        T = arm.fk(rng.uniform(arm.lower, arm.upper))
        cfg = int(rng.integers(8))
        functions = arm.joint_functions(T, cfg)
        Q = functions.q(alphas)
        Q_ik = arm.ik_batch(np.broadcast_to(T, (alphas.size, 4, 4)), alphas, cfg).q
        assert circular_distance(Q, Q_ik).max() <= 1e-9
        h = 1e-6
        fd = ((functions.q(alphas + h) - functions.q(alphas - h) + math.pi) % TWO_PI - math.pi) / (
            2 * h
        )
        dq = functions.dq(alphas)
        # Away from the vertical tangents of acos and the near-singular swings of atan2.
        curvature = np.abs(functions.dq(alphas + 1e-4) - functions.dq(alphas - 1e-4))
        regular = np.isfinite(dq) & (curvature < 10.0)
        assert regular.mean() > 0.9
        assert np.abs(fd - dq)[regular].max() <= 1e-5
        np.testing.assert_array_equal(functions.q(0.3), functions.q(np.array([0.3]))[0])


def test_path_functions_second_derivative_matches_finite_differences():
    """PathFunctions.ddq against central differences of its own dq and, independently, of the
    IK joint values (second differences of q, unwrapped)."""
    from resolver.model.joint_functions import path_functions

    arm = CUSTOM
    rng = np.random.default_rng(8)
    Q = rng.uniform(arm.lower, arm.upper, (400, 7)) * 0.9
    poses = arm.fk(Q)
    for cfg in (0, 5):
        functions = path_functions(arm, poses, cfg)
        alphas = rng.uniform(-math.pi, math.pi, len(poses))
        ddq = functions.ddq(alphas)
        h = 1e-5
        from_dq = (functions.dq(alphas + h) - functions.dq(alphas - h)) / (2 * h)
        H = 1e-4
        grid = [alphas - H, alphas, alphas + H]
        q = [arm.ik_batch(poses, a, cfg).q for a in grid]
        turn = lambda x: (x + math.pi) % TWO_PI - math.pi  # noqa: E731
        from_ik = (turn(q[2] - q[1]) - turn(q[1] - q[0])) / H**2
        # Away from the vertical tangents of acos and the near-singular swings of atan2.
        regular = np.isfinite(ddq) & (np.abs(ddq) < 50.0)
        assert regular.mean() > 0.9
        assert np.abs(from_dq - ddq)[regular].max() <= 1e-5 * max(1.0, np.abs(ddq).max())
        assert np.abs(from_ik - ddq)[regular].max() <= 1e-3


def test_all_eight_share_work_but_equal_single_calls():
    arm = rs.Arm.iiwa7()
    rng = np.random.default_rng(11)
    for _ in range(50):
        T = arm.fk(rng.uniform(arm.lower, arm.upper))
        assert arm.feasible_arcs_all(T, margin=0.05) == [
            arm.feasible_arcs(T, c, margin=0.05) for c in range(8)
        ]


def test_per_joint_breakdown_intersects_to_the_whole():
    arm = rs.Arm.iiwa14()
    rng = np.random.default_rng(5)
    for _ in range(50):
        T = arm.fk(rng.uniform(arm.lower, arm.upper))
        cfg = int(rng.integers(8))
        breakdown = arm.joint_arcs(T, cfg)
        total = rs.ArcSet.full()
        for joint_set in breakdown.per_joint:
            total = total & joint_set
        assert total.isclose(breakdown.arcs, 1e-12)
        assert breakdown.arcs == arm.feasible_arcs(T, cfg)
        assert (breakdown.reason == "") == (not breakdown.arcs.is_empty)


# ---------------------------------------------------------------- edge cases


def _search(arm, predicate, seed, tries=5_000):
    rng = np.random.default_rng(seed)
    for _ in range(tries):
        T = arm.fk(rng.uniform(arm.lower, arm.upper))
        for cfg in range(8):
            if predicate(T, cfg):
                return T, cfg
    raise AssertionError("no pose found")


def test_whole_circle_feasible():
    # With the iiwa's ±170° on both q1 and q3 a full circle is impossible: q1 turns fully when
    # the circle encircles the base z axis, q3 when it is tilted enough, and one of the two always
    # holds. The custom arm's q3 spans a full turn.
    arm = CUSTOM
    T, cfg = _search(arm, lambda T, c: arm.feasible_arcs(T, c).is_full, seed=21)
    alphas = np.linspace(-math.pi, math.pi, SAMPLES, endpoint=False)
    Q = arm.ik_batch(np.broadcast_to(T, (SAMPLES, 4, 4)), alphas, cfg).q
    assert within_windows(arm, Q).all()


def test_nothing_feasible_names_joint_4():
    arm = rs.Arm.iiwa14()
    q = np.radians([10, 30, 0, 150, 0, 20, 0])  # the elbow bent past its 120° limit
    T = arm.fk(q)
    for cfg in range(8):
        breakdown = arm.joint_arcs(T, cfg)
        assert breakdown.arcs.is_empty
        assert arm.feasible_arcs(T, cfg).is_empty
        assert "joint 4 needs" in breakdown.reason
        assert "150.0°" in breakdown.reason and "120.0°" in breakdown.reason


def test_nothing_feasible_from_two_joints_together():
    arm = rs.Arm.iiwa14()
    rng = np.random.default_rng(3)
    for _ in range(5000):
        T = arm.fk(rng.uniform(arm.lower, arm.upper))
        cfg = int(rng.integers(8))
        b = arm.joint_arcs(T, cfg)
        if b.arcs.is_empty and not any(s.is_empty for s in b.per_joint):
            assert "leave no common arc" in b.reason
            alphas = np.linspace(-math.pi, math.pi, SAMPLES, endpoint=False)
            Q = arm.ik_batch(np.broadcast_to(T, (SAMPLES, 4, 4)), alphas, cfg).q
            assert not arm.within_limits(Q).any()
            return
    raise AssertionError("no pose found")


def test_narrow_feasible_arc_is_found():
    """A window that q6 reaches only near its maximum: the arc is far below 0.01° wide."""
    base = rs.Arm.iiwa14()
    T = base.fk(np.radians([20, 50, 10, -80, 40, 70, 10]))
    cfg = 0
    alphas = np.linspace(-math.pi, math.pi, 20001)
    q6 = base.joint_functions(T, cfg).q(alphas)[:, 5]
    peak = alphas[np.argmax(q6)]
    # Refine the maximum of q6(α) by golden-section search on the closed form.
    lo, hi = peak - 1e-3, peak + 1e-3
    f = base.joint_functions(T, cfg)
    for _ in range(100):
        m1, m2 = lo + 0.382 * (hi - lo), lo + 0.618 * (hi - lo)
        if f.q(m1)[5] < f.q(m2)[5]:
            lo = m1
        else:
            hi = m2
    q6_max = float(f.q(0.5 * (lo + hi))[5])
    lower = np.array(base.lower)
    upper = np.array(base.upper)
    lower[5], upper[5] = q6_max - 1e-9, q6_max + 0.5
    lower[:5] = lower[6] = -math.pi
    upper[:5] = upper[6] = math.pi
    arm = rs.Arm(base.d_bs, base.d_se, base.d_ew, base.d_wf, lower=lower, upper=upper)
    arcs = arm.feasible_arcs(T, cfg)
    assert len(arcs.arcs) == 1
    lo, hi = arcs.arcs[0]
    width = (hi - lo) % TWO_PI
    assert 0.0 < width < math.radians(0.01)
    # A 4,096-sample grid would almost surely miss it; IK confirms it exactly.
    assert arm.within_limits(arm.ik(T, 0.5 * (lo + hi), cfg))
    assert not arm.within_limits(arm.ik(T, lo - 1e-6, cfg))
    assert not arm.within_limits(arm.ik(T, hi + 1e-6, cfg))
    assert abs(arm.ik(T, lo, cfg)[5] - lower[5]) <= 1e-9


def test_arc_crossing_pi():
    arm = rs.Arm.iiwa14()

    def crosses(T, cfg):
        return any(lo > hi for lo, hi in arm.feasible_arcs(T, cfg).arcs)

    T, cfg = _search(arm, crosses, seed=4)
    arcs = arm.feasible_arcs(T, cfg)
    assert math.pi in arcs and -math.pi in arcs
    assert arcs.intervals[0][0] == -math.pi and arcs.intervals[-1][1] == math.pi
    assert arm.within_limits(arm.ik(T, math.pi, cfg))
    assert sampled_agreement(arm, T, cfg, arcs) == 0


def _singular_pose(arm, q1_side):
    """A pose whose upper arm is vertical at α*, turned about base z so that q1 is q1_side on
    one side of α* (and q1_side − π on the other)."""
    rng = np.random.default_rng(8)
    for _ in range(1000):
        q = rng.uniform(arm.lower, arm.upper) * 0.8
        q[1] = 0.0
        T = arm.fk(q)
        a_star = arm.arm_angle(q)
        cfg = arm.config_of(q)
        side = arm.ik(T, a_star + 1e-5, cfg)[0]
        turn = q1_side - side
        Rz = np.eye(4)
        Rz[:2, :2] = [[math.cos(turn), -math.sin(turn)], [math.sin(turn), math.cos(turn)]]
        T = Rz @ T
        near = [arm.ik(T, a_star + d, cfg) for d in (-1e-4, 1e-4)]
        # Every joint but q1 well inside its limits on both sides of α*.
        if all((distance_to_limit(arm, qq)[1:] > 0.05).all() for qq in near) and all(
            arm.within_limits(np.r_[0.0, qq[1:]]) for qq in near
        ):
            return T, a_star, cfg
    raise AssertionError("no singular pose found")


def test_singular_alpha_inside_the_limits():
    arm = rs.Arm.iiwa14()
    T, a_star, cfg = _singular_pose(arm, math.radians(60))
    arcs = arm.feasible_arcs(T, cfg)
    # q1 jumps from 60° to −120° across α*: both inside ±170°, so α* is interior.
    assert all(a in arcs for a in (a_star - 1e-3, a_star, a_star + 1e-3))
    assert min(circular_distance(np.array(arcs.boundaries), a_star), default=1.0) > 1e-4
    assert sampled_agreement(arm, T, cfg, arcs) == 0


def test_singular_alpha_outside_the_limits():
    arm = rs.Arm.iiwa14()
    T, a_star, cfg = _singular_pose(arm, math.radians(178))
    arcs = arm.feasible_arcs(T, cfg)
    # q1 is 178° (forbidden) on one side of α* and −2° (allowed) on the other: α* is an end.
    inside = [a in arcs for a in (a_star - 1e-4, a_star + 1e-4)]
    assert inside.count(True) == 1
    assert circular_distance(np.array(arcs.boundaries), a_star).min() <= 1e-9
    assert sampled_agreement(arm, T, cfg, arcs) == 0


def test_stretched_elbow_pose():
    arm = rs.Arm.iiwa14()
    q = np.radians([30, 40, 20, 0, -30, 50, 10])  # q4 = 0: R = 0
    T = arm.fk(q)
    assert arm.circle(T).radius <= 1e-7
    for cfg in range(8):
        arcs = arm.feasible_arcs(T, cfg)
        assert sampled_agreement(arm, T, cfg, arcs) == 0
        for end in arcs.boundaries:
            assert distance_to_limit(arm, arm.ik(T, end, cfg)).min() <= 1e-9
    # α still turns the arm plane, so q3 sweeps a full turn and its limits cut the circle.
    assert not arm.feasible_arcs(T, arm.config_of(q)).is_full


def test_multi_turn_limits_take_any_winding():
    arm = rs.Arm(
        0.36, 0.42, 0.40, 0.126,
        lower=np.radians([-170, -120, -270, -120, -170, -120, -350]),
        upper=np.radians([170, 120, 270, 120, 170, 120, 350]),
    )  # fmt: skip
    single_turn = rs.Arm.iiwa14()
    rng = np.random.default_rng(13)
    for _ in range(30):
        T = arm.fk(rng.uniform(arm.lower, arm.upper))
        cfg = int(rng.integers(8))
        arcs = arm.feasible_arcs(T, cfg)
        # Joints 3 and 7 span more than a turn, so they never forbid anything, and the set
        # contains what the single-turn iiwa limits allow.
        assert (single_turn.feasible_arcs(T, cfg) - arcs).measure <= 1e-12
        per_joint = arm.joint_arcs(T, cfg).per_joint
        assert per_joint[2].is_full and per_joint[6].is_full
        assert sampled_agreement(arm, T, cfg, arcs) == 0


def test_seed_wrist_construction_equals_the_general_joint_6_arc():
    """The seed's κ ± δ (eqs. 20-25) for |θ6| ≤ π/2 against the general method."""
    wide = rs.Arm(
        0.36, 0.42, 0.40, 0.126,
        lower=np.r_[[-math.pi] * 5, -math.pi / 2, -math.pi],
        upper=np.r_[[math.pi] * 5, math.pi / 2, math.pi],
    )  # fmt: skip
    rng = np.random.default_rng(17)
    forbidden_somewhere = 0
    for _ in range(300):
        T = wide.fk(rng.uniform(-2.0, 2.0, 7))
        seed_forbidden = rs.seed_wrist_forbidden_arc(wide, T)
        forbidden_somewhere += not seed_forbidden.is_empty
        for cfg in range(8):
            general = wide.joint_arcs(T, cfg).per_joint[5]
            assert general.isclose(~seed_forbidden, 1e-9)
    assert forbidden_somewhere > 50


def test_bad_margin_and_config():
    arm = rs.Arm.iiwa14()
    T = arm.fk(np.radians([10, 30, 0, 60, 0, 20, 0]))
    with pytest.raises(rs.InvalidInput, match="margin"):
        arm.feasible_arcs(T, 0, margin=-0.1)
    with pytest.raises(rs.InvalidInput, match="margin"):
        arm.feasible_arcs(T, 0, margin=float("nan"))
    with pytest.raises(rs.InvalidInput, match="cfg"):
        arm.feasible_arcs(T, 9)
    assert arm.feasible_arcs(T, 0, margin=3.0).is_empty
    far = np.eye(4)
    far[:3, 3] = [2.0, 0.0, 0.3]
    with pytest.raises(rs.Unreachable, match="too far"):
        arm.feasible_arcs(far, 0)


def _same_arcs(a: rs.ArcSet, b: rs.ArcSet, tol: float = 1e-12) -> bool:
    if a.is_full or b.is_full or a.is_empty or b.is_empty:
        return (a.is_full, a.is_empty) == (b.is_full, b.is_empty)
    ends_a, ends_b = np.array(a.intervals), np.array(b.intervals)
    return ends_a.shape == ends_b.shape and np.abs(ends_a - ends_b).max() <= tol


@pytest.mark.parametrize("name", sorted(ARMS))
def test_joint_arcs_along_a_path_equal_the_single_pose_ones(name):
    """The batched joint arcs against joint_arcs pose by pose: every configuration, two
    margins, α from a transported reference, empty waypoints (and their reasons) included."""
    from resolver.model.circle import circle_axes, transport_reference
    from resolver.model.joint_arcs import joint_arcs, joint_arcs_along

    arm = ARMS[name]
    rng = np.random.default_rng(7)
    poses = arm.fk(rng.uniform(arm.lower, arm.upper, (60, 7)))
    e1 = transport_reference(circle_axes(arm, poses), arm.circle(poses[0]).e1)
    empties = 0
    for margin in (0.0, 0.1):
        for cfg in range(8):
            batch = joint_arcs_along(arm, poses, cfg, margin, e1)
            for k, found in enumerate(batch):
                single = joint_arcs(arm, poses[k], cfg, margin, e1=e1[k])
                assert _same_arcs(found.arcs, single.arcs), (k, cfg, found.arcs, single.arcs)
                for mine, theirs in zip(found.per_joint, single.per_joint, strict=True):
                    assert _same_arcs(mine, theirs)
                assert found.reason == single.reason
                empties += found.arcs.is_empty
    assert empties > 0  # the reasons' path ran
