"""ik_nearest and ik_nearest_batch against independent routes: dense α sampling through
arm.ik_batch, FK closure, the joint limits and the scene's closed-form clearance."""

from __future__ import annotations

import math

import numpy as np
import pytest
from marks import quick_first

import resolver as rs
from resolver.scene.certify import ARC_TOL

DENSE = 8192
TOL = 1e-9


@pytest.fixture(scope="module")
def arm() -> rs.Arm:
    return rs.Arm.iiwa14()


def _pairs(arm: rs.Arm, count: int, seed: int):
    """(pose, seed) pairs: half with a seed near the pose's own solution, half random."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(count):
        q = rng.uniform(arm.lower * 0.95, arm.upper * 0.95)
        near = q + rng.normal(0.0, 0.3, 7)
        far = rng.uniform(arm.lower, arm.upper)
        out.append((arm.fk(q), near if k % 2 == 0 else far))
    return out


def _moves(arm: rs.Arm, Q: np.ndarray, seed: np.ndarray, margin: float) -> np.ndarray:
    """Per-joint moves (M, 7) from the seed, written here from the issue's definition: plain
    differences, and for a joint whose limits exceed ±π the nearest winding inside the limits."""
    D = Q - seed
    lo, hi = arm.lower + margin, arm.upper - margin
    for j in range(7):
        if arm.lower[j] >= -math.pi and arm.upper[j] <= math.pi:
            continue
        cands = Q[:, j, None] + 2.0 * math.pi * np.arange(-3, 4)[None, :]
        inside = (cands >= lo[j] - 1e-12) & (cands <= hi[j] + 1e-12)
        d = np.where(inside, cands - seed[j], np.inf)
        D[:, j] = d[np.arange(len(d)), np.abs(d).argmin(axis=1)]
    return D


def _metric(D: np.ndarray, kind: str, weights=None) -> np.ndarray:
    W = np.abs(D) * (1.0 if weights is None else np.asarray(weights))
    return W.max(axis=1) if kind == "linf" else np.sqrt((W * W).sum(axis=1))


def _dense_best(arm, T, seed, margin=0.0, kind="linf", weights=None, configs=range(8), free=None):
    """The best valid sample among DENSE α per configuration, through arm.ik_batch."""
    alphas = np.linspace(-math.pi, math.pi, DENSE, endpoint=False)
    poses = np.broadcast_to(T, (DENSE, 4, 4))
    best = math.inf
    for c in configs:
        Q = arm.ik_batch(poses, alphas, c).q
        D = _moves(arm, Q, seed, margin)
        lo, hi = arm.lower + margin, arm.upper - margin
        fixed = [j for j in range(7) if arm.lower[j] >= -math.pi and arm.upper[j] <= math.pi]
        ok = ((Q[:, fixed] >= lo[fixed]) & (Q[:, fixed] <= hi[fixed])).all(axis=1)
        ok &= np.isfinite(D).all(axis=1)
        if free is not None:
            ok &= free.contains(alphas)
        if ok.any():
            best = min(best, float(_metric(D[ok], kind, weights).min()))
    return best


class _Mask:
    """The α of the dense grid a boolean mask keeps, for _dense_best's ``free``."""

    def __init__(self, keep: np.ndarray) -> None:
        self.keep = keep

    def contains(self, alphas: np.ndarray) -> np.ndarray:
        assert alphas.size == self.keep.size
        return self.keep


def _check_solution(arm, T, seed, r, margin=0.0, kind="linf", weights=None):
    assert np.abs(arm.fk(r.q) - T).max() <= 1e-10
    lo, hi = arm.lower + margin, arm.upper - margin
    assert np.all(r.q >= lo - TOL) and np.all(r.q <= hi + TOL)
    assert arm.config_of(r.q) == r.config
    recomputed = float(_metric(_moves(arm, r.q[None], seed, margin), kind, weights)[0])
    assert r.distance == pytest.approx(recomputed, abs=1e-12)


@pytest.mark.parametrize("kind", ["linf", "l2"])
def test_dense_sampling_never_finds_a_nearer_valid_solution(arm, kind):
    for T, seed in _pairs(arm, 10, seed=3):
        r = arm.ik_nearest(T, seed, metric=kind)
        _check_solution(arm, T, seed, r, kind=kind)
        assert _dense_best(arm, T, seed, kind=kind) >= r.distance - TOL


def test_margin_weights_and_one_configuration(arm):
    weights = np.array([2.0, 1.0, 1.5, 1.0, 0.5, 1.0, 0.25])
    for T, seed in _pairs(arm, 6, seed=4):
        r = arm.ik_nearest(T, seed, margin=0.1, weights=weights)
        _check_solution(arm, T, seed, r, margin=0.1, weights=weights)
        assert _dense_best(arm, T, seed, margin=0.1, weights=weights) >= r.distance - TOL
        cfg = rs.Config.from_index(5)
        try:
            one = arm.ik_nearest(T, seed, config=cfg, metric="l2")
        except rs.Infeasible:
            assert arm.feasible_arcs(T, cfg).is_empty
            continue
        assert one.config == cfg
        _check_solution(arm, T, seed, one, kind="l2")
        assert _dense_best(arm, T, seed, kind="l2", configs=[5]) >= one.distance - TOL
        assert one.distance >= arm.ik_nearest(T, seed, metric="l2").distance - TOL


def test_the_seed_itself_is_found(arm):
    q = np.radians([10, 40, -20, -70, 30, 60, 0])
    r = arm.ik_nearest(arm.fk(q), q)
    assert r.distance < 1e-9
    assert np.abs(r.q - q).max() < 1e-9
    assert r.alpha == pytest.approx(arm.arm_angle(q), abs=1e-9)


def test_obstacle_at_the_nearest_elbow_moves_the_answer(arm):
    for T, seed in _pairs(arm, 8, seed=5)[:4]:
        plain = arm.ik_nearest(T, seed)
        _, elbow, _ = arm.joint_points(plain.q)
        scene = rs.Scene([rs.Sphere(0.04, elbow, name="lamp")])
        try:
            r = arm.ik_nearest(T, seed, scene=scene, obstacle_margin=0.02)
        except rs.Infeasible as err:
            assert "lamp" in str(err)
            continue
        _check_solution(arm, T, seed, r)
        assert float(scene.clearance(arm, T, r.alpha, r.config)) >= 0.02 - 1e-9
        assert r.distance >= plain.distance - TOL
        free = scene.free_arcs(arm, T, margin=0.02)
        assert _dense_best(arm, T, seed, free=free) >= r.distance - TOL


@pytest.mark.slow
def test_a_point_cloud_at_the_nearest_elbow_against_dense_sampling(arm):
    """A cloud's forbidden arcs have a closed form where a path is certified; the planner
    queries certify one lower envelope of all obstacles instead, which samples clouds too."""
    rng = np.random.default_rng(21)
    alphas = np.linspace(-math.pi, math.pi, DENSE, endpoint=False)
    for T, seed in _pairs(arm, 8, seed=9)[:3]:
        plain = arm.ik_nearest(T, seed)
        _, elbow, _ = arm.joint_points(plain.q)
        cloud = rs.PointCloud(elbow + rng.normal(0.0, 0.04, (500, 3)), 0.005, name="scan")
        scene = rs.Scene([cloud])
        clear, _ = scene.clearances(arm, T, alphas)
        try:
            r = arm.ik_nearest(T, seed, scene=scene, obstacle_margin=0.02)
        except rs.Infeasible:
            assert _dense_best(arm, T, seed, free=_Mask(clear >= 0.02 + 1e-6)) == math.inf
            continue
        _check_solution(arm, T, seed, r)
        assert float(scene.clearance(arm, T, r.alpha, r.config)) >= 0.02 - 1e-9
        assert r.distance >= plain.distance - TOL
        assert _dense_best(arm, T, seed, free=_Mask(clear >= 0.02 + 1e-6)) >= r.distance - TOL


@pytest.mark.parametrize(
    ("kind", "trial"),
    quick_first(
        [("linf", None), ("l2", None), ("linf", (1.0, 0.0)), ("l2", (0.7, 0.0))], unpack=True
    ),
)
@pytest.mark.slow
def test_cluttered_scenes_against_dense_sampling_of_the_clearance(arm, kind, trial, monkeypatch):
    """ik_nearest with a scene certifies the arcs lazily (the level sets near the answer
    without obstacles first, the rest of the joint-limit arcs only when needed). Dense α
    sampling with the closed-form clearance never finds a valid α nearer; an α clear by
    R·1e-6 m (the transition tolerance) more than the margin is never left out of the
    certified set, so the reference counts only those. (No cylinders: they are certified
    through their enveloping capsules, which forbids a little more.) Other first level sets
    than the default make the second stage run more often."""
    from resolver.model import nearest
    from resolver.tools.bench import cluttered_cell

    if trial is not None:
        monkeypatch.setattr(nearest, "TRIAL_SCALE", trial[0])
        monkeypatch.setattr(nearest, "TRIAL_PAD", trial[1])

    alphas = np.linspace(-math.pi, math.pi, DENSE, endpoint=False)
    found = blocked = 0
    for k, (T, seed) in enumerate(_pairs(arm, 24, seed=12)):
        cell = cluttered_cell(arm, T, count=8, seed=k)
        scene = rs.Scene([o for o in cell.obstacles if o.kind != "cylinder"])
        clear, _ = scene.clearances(arm, T, alphas)
        free = _Mask(clear >= 0.02 + 1e-6)
        try:
            r = arm.ik_nearest(T, seed, scene=scene, obstacle_margin=0.02, metric=kind)
        except rs.Infeasible as err:
            assert "obstacle margin" in str(err)
            assert _dense_best(arm, T, seed, free=free) == math.inf
            blocked += 1
            continue
        _check_solution(arm, T, seed, r, kind=kind)
        assert float(scene.clearance(arm, T, r.alpha, r.config)) >= 0.02 - 1e-9
        assert _dense_best(arm, T, seed, kind=kind, free=free) >= r.distance - TOL
        found += 1
    assert found >= 5 and blocked >= 3, (found, blocked)


def test_a_clear_scene_keeps_the_answer(arm):
    T, seed = _pairs(arm, 2, seed=6)[0]
    far = rs.Scene([rs.Sphere(0.05, [3.0, 3.0, 3.0], name="far")])
    assert arm.ik_nearest(T, seed, scene=far).distance == arm.ik_nearest(T, seed).distance


def test_no_valid_solution_says_why(arm):
    q = np.radians([10, 40, -20, -100, 30, 60, 0])
    T = arm.fk(q)
    with pytest.raises(rs.Infeasible, match="joint 4"):
        arm.ik_nearest(T, q, margin=0.5)  # |q4| = 100° > 120° − 28.6°
    _, _, wrist = arm.joint_points(q)
    scene = rs.Scene([rs.Sphere(0.05, wrist, name="lamp")])
    with pytest.raises(rs.Infeasible, match="lamp"):
        arm.ik_nearest(T, q, scene=scene)
    far = np.eye(4)
    far[:3, 3] = [2.0, 0.0, 0.5]
    with pytest.raises(rs.Unreachable):
        arm.ik_nearest(far, q)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"metric": "l3"}, "metric"),
        ({"weights": [1, 1, 1, -1, 1, 1, 1]}, "weights"),
        ({"margin": -0.1}, "margin"),
        ({"obstacle_margin": float("nan")}, "obstacle_margin"),
        ({"config": 9}, "config"),
    ],
)
def test_bad_input_names_the_field(arm, kwargs, field):
    q = np.zeros(7)
    q[3] = 0.5
    with pytest.raises(rs.InvalidInput, match=field):
        arm.ik_nearest(arm.fk(q), q, **kwargs)


def test_bad_seed_names_the_field(arm):
    with pytest.raises(rs.InvalidInput, match="q_seed"):
        arm.ik_nearest(np.eye(4), [0.0] * 6)


def test_a_joint_with_limits_beyond_pi_takes_the_nearest_winding():
    wide = rs.Arm(
        d_bs=0.36, d_se=0.42, d_ew=0.4, d_wf=0.126,
        lower=np.radians([-170, -120, -170, -120, -170, -120, -350]),
        upper=np.radians([170, 120, 170, 120, 170, 120, 300]),
    )  # fmt: skip
    rng = np.random.default_rng(7)
    for _ in range(6):
        q = rng.uniform(wide.lower * 0.9, wide.upper * 0.9)
        q[6] = math.remainder(q[6], 2 * math.pi)
        T = wide.fk(q)
        seed = q + rng.normal(0, 0.3, 7)
        seed[6] = rng.uniform(-6.0, 5.0)  # far outside (−π, π]: only a winding gets near
        r = wide.ik_nearest(T, seed)
        assert np.abs(wide.fk(r.q) - T).max() <= 1e-10
        assert wide.lower[6] - TOL <= r.q[6] <= wide.upper[6] + TOL
        _check_solution(wide, T, seed, r)
        assert _dense_best(wide, T, seed) >= r.distance - TOL


@pytest.mark.parametrize("kind", ["linf", "l2"])
def test_wide_joint_4_and_limits_past_minus_pi_single_and_batch(kind):
    """Joint 4 (constant in α) with limits beyond ±π, and joint 6 with its lower limit below
    −π: every answer is within the limits (the winding measured to, not wrapped back) and the
    batch equals the single-pose answer."""
    wide = rs.Arm(
        d_bs=0.36, d_se=0.42, d_ew=0.4, d_wf=0.126,
        lower=np.radians([-170, -120, -170, -200, -170, -215, -175]),
        upper=np.radians([170, 120, 170, 130, 170, 110, 175]),
    )  # fmt: skip
    rng = np.random.default_rng(21)
    Ts, seeds = [], []
    for _ in range(8):
        q = rng.uniform(wide.lower * 0.9, wide.upper * 0.9)
        Ts.append(wide.fk(q))
        seeds.append(q + rng.normal(0.0, 0.3, 7))
    Ts, seeds = np.array(Ts), np.array(seeds)
    b = wide.ik_nearest_batch(Ts, seeds, metric=kind)
    assert b.ok.all()
    for i in range(len(Ts)):
        r = wide.ik_nearest(Ts[i], seeds[i], metric=kind)
        _check_solution(wide, Ts[i], seeds[i], r, kind=kind)
        assert _dense_best(wide, Ts[i], seeds[i], kind=kind) >= r.distance - TOL
        assert b.distance[i] == pytest.approx(r.distance, abs=TOL)
        assert wide.within_limits(b.q[i], -TOL)
        assert np.abs(wide.fk(b.q[i]) - Ts[i]).max() <= 1e-10


@pytest.mark.parametrize("kind", ["linf", "l2"])
def test_batch_equals_the_single_pose_answer(arm, kind):
    pairs = _pairs(arm, 40, seed=8)
    Ts = np.array([T for T, _ in pairs])
    seeds = np.array([s for _, s in pairs])
    Ts[7, :3, 3] = [2.0, 0.0, 0.5]  # out of reach
    b = arm.ik_nearest_batch(Ts, seeds, metric=kind)
    assert not b.ok[7] and "too far" in b.reason[7] and np.isnan(b.q[7]).all()
    for i in np.flatnonzero(b.ok):
        single = arm.ik_nearest(Ts[i], seeds[i], metric=kind)
        assert b.distance[i] == pytest.approx(single.distance, abs=TOL)
        assert np.abs(arm.fk(b.q[i]) - Ts[i]).max() <= 1e-10
        assert arm.within_limits(b.q[i], -TOL)
        assert arm.config_of(b.q[i]).index == b.config[i]
    assert b.ok.sum() == len(pairs) - 1


@pytest.mark.parametrize("plain", [0, 10**6])
def test_batch_brackets_vectorised_or_in_plain_floats_equal_the_single_pose_answer(
    arm, plain, monkeypatch
):
    """The batch refines its brackets vectorised, or (few of them) one by one in plain floats
    from the cell's midpoint (seed_minimum.bracketed): all of them either way here, on the
    benchmark's pairs (one of which once stopped a plain bracket at its midpoint)."""
    from resolver.model import nearest_batch
    from resolver.tools.bench_ik import make_pairs

    monkeypatch.setattr(nearest_batch, "PLAIN_BRACKETS", plain)
    Ts, seeds = make_pairs(arm, 200, 0)
    b = arm.ik_nearest_batch(Ts, seeds)
    single = np.array([arm.ik_nearest(T, s).distance for T, s in zip(Ts, seeds, strict=True)])
    assert b.ok.all()
    assert np.abs(b.distance - single).max() <= TOL


def test_batch_with_a_scene_equals_the_single_pose_answer(arm):
    pairs = _pairs(arm, 10, seed=9)
    Ts = np.array([T for T, _ in pairs])
    seeds = np.array([s for _, s in pairs])
    # Spheres at the elbows of three of the answers without obstacles, so that they bite.
    elbows = [arm.joint_points(arm.ik_nearest(Ts[i], seeds[i]).q)[1] for i in (0, 2, 4)]
    scene = rs.Scene([rs.Sphere(0.04, e, name=f"lamp{k}") for k, e in enumerate(elbows)])
    b = arm.ik_nearest_batch(Ts, seeds, scene=scene, obstacle_margin=0.02)
    moved = 0
    for i in range(len(pairs)):
        try:
            single = arm.ik_nearest(Ts[i], seeds[i], scene=scene, obstacle_margin=0.02)
        except rs.Infeasible as err:
            assert not b.ok[i] and b.reason[i] == f"T[{i}]: {str(err)[3:]}"
            continue
        assert b.ok[i]
        # The batch certifies spheres in closed form, the single pose by Lipschitz sampling,
        # whose forbidden arcs overshoot each transition by up to ARC_TOL: the batch is never
        # farther, and nearer by at most what that overshoot costs.
        assert b.distance[i] <= single.distance + TOL
        assert b.distance[i] >= single.distance - 10 * ARC_TOL
        moved += single.distance > arm.ik_nearest(Ts[i], seeds[i]).distance + 1e-6
        assert float(scene.clearance(arm, Ts[i], b.alpha[i])) >= 0.02 - 1e-9
        assert np.abs(arm.fk(b.q[i]) - Ts[i]).max() <= 1e-10
    assert moved >= 1  # the scene changes some answers, so the obstacles are exercised


def test_configuration_lower_bounds_hold_against_dense_sampling(arm):
    """White-box: the pruning bounds never exceed a configuration's dense-sampled minimum
    (over the whole circle, limits ignored except where the bound uses them)."""
    from resolver.model import nearest, seed_distance

    for T, seed in _pairs(arm, 12, seed=10):
        m = seed_distance.make_metric(arm, seed, "linf", None, 0.0)
        pose = nearest._Pose(arm, T, m, rs.Config.all(), 0.0)
        for branch in pose.branches:
            best = _dense_best(arm, T, seed, configs=[branch.config.index])
            assert branch.bound <= best + TOL


@pytest.mark.parametrize("kind", ["linf", "l2"])
def test_level_sets_hold_every_nearer_dense_sample(arm, kind):
    """White-box: a configuration searched after a first distance d is found is searched only
    on its level set at d (nearest._Pose._nearer); no dense sample within the limits and
    nearer than d (less 1e-9) lies outside it, for any configuration, margin or weights."""
    from resolver.model import nearest, seed_distance

    alphas = np.linspace(-math.pi, math.pi, DENSE, endpoint=False)
    rng = np.random.default_rng(11)
    for k, (T, seed) in enumerate(_pairs(arm, 8, seed=11)):
        margin, weights = (0.1, rng.uniform(0.5, 2.0, 7)) if k % 2 else (0.0, None)
        m = seed_distance.make_metric(arm, seed, kind, weights, margin)
        pose = nearest._Pose(arm, T, m, rs.Config.all(), margin)
        poses = np.broadcast_to(T, (DENSE, 4, 4))
        for branch in pose.branches:
            q = arm.ik_batch(poses, alphas, branch.config).q
            ok = ((q >= arm.lower + margin) & (q <= arm.upper - margin)).all(axis=1)
            dense = _metric(q - seed, kind, weights)
            for value in np.quantile(dense[ok], [0.02, 0.2, 0.6]) if ok.any() else [1.0]:
                level = rs.ArcSet.from_normalized(pose._nearer(branch, float(value), None))
                nearer = ok & (dense < value - TOL)
                assert level.contains(alphas[nearer]).all()


def test_batch_bad_input_names_the_field(arm):
    Ts = arm.fk(np.zeros((3, 7)))
    with pytest.raises(rs.InvalidInput, match="q_seeds"):
        arm.ik_nearest_batch(Ts, np.zeros((2, 7)))
    with pytest.raises(rs.InvalidInput, match="metric"):
        arm.ik_nearest_batch(Ts, np.zeros(7), metric="max")
    one = arm.ik_nearest_batch(Ts, np.zeros(7))  # one seed for all poses
    assert one.ok.all() and one.q.shape == (3, 7)
