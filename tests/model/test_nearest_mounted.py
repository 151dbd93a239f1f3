"""ik_nearest, ik_nearest_batch and ik_sample on mounted arms (a turned and shifted base, joint
zero offsets): poses and obstacles in the user's base frame, seeds, results and limits in the
user's joint values.

Checked against independent routes: FK closure through the user-frame ``arm.fk`` (and, for the
URDF arm, FK composed from the URDF's own joint transforms), the user's limits, dense α
sampling through the user-frame ``arm.ik_batch``, the unmounted twin's answer less the offsets,
and closed-form sphere distances to ``arm.collision_capsules``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import urdf_helpers as uh
from scipy.spatial.transform import Rotation

import resolver as rs

DENSE = 8192
TOL = 1e-9
TEXT = uh.offset_rotated()
URDF_FK = uh.UrdfFK(TEXT, "world", "tool0")


def _offset_iiwa() -> rs.Arm:
    """The iiwa 14 on a turned and shifted base, with the brief's joint offsets; joint 7's
    limits exceed ±π (a multi-turn joint: results take the winding nearest the seed)."""
    p = rs.Arm.iiwa14()
    base = np.eye(4)
    base[:3, :3] = Rotation.from_rotvec([0.3, -0.5, 0.9]).as_matrix()
    base[:3, 3] = [0.2, -0.1, 0.4]
    upper = p.upper.copy()
    upper[6] = np.radians(300.0)
    return rs.Arm(d_bs=p.d_bs, d_se=p.d_se, d_ew=p.d_ew, d_wf=p.d_wf, signs=p.signs,
                  lower=p.lower, upper=upper, velocity=p.velocity, collision=p.collision,
                  base=base, offsets=[0.1, 0.0, 0.2, 0.0, 0.0, 0.0, 0.3])  # fmt: skip


ARMS = {"urdf": rs.Arm.from_urdf(TEXT), "iiwa": _offset_iiwa()}


@pytest.fixture(params=sorted(ARMS))
def arm(request) -> rs.Arm:
    return ARMS[request.param]


def _pairs(arm: rs.Arm, count: int, seed: int):
    """(pose, seed, q) triples in the user's frame: the pose of a valid q, and a seed near it
    (even k) or anywhere within the limits (odd k)."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(count):
        q = rng.uniform(arm.lower * 0.9, arm.upper * 0.9)
        near = q + rng.normal(0.0, 0.3, 7)
        far = rng.uniform(arm.lower, arm.upper)
        out.append((arm.fk(q), near if k % 2 == 0 else far, q))
    return out


def _moves(arm: rs.Arm, Q: np.ndarray, seed: np.ndarray) -> np.ndarray:
    """Per-joint moves (M, 7) from the seed in user values: plain differences, and for a joint
    whose user limits exceed ±π the nearest winding inside them."""
    D = Q - seed
    for j in range(7):
        if arm.lower[j] >= -math.pi and arm.upper[j] <= math.pi:
            continue
        cands = Q[:, j, None] + 2.0 * math.pi * np.arange(-3, 4)[None, :]
        inside = (cands >= arm.lower[j] - 1e-12) & (cands <= arm.upper[j] + 1e-12)
        d = np.where(inside, cands - seed[j], np.inf)
        D[:, j] = d[np.arange(len(d)), np.abs(d).argmin(axis=1)]
    return D


def _metric(D: np.ndarray, kind: str) -> np.ndarray:
    W = np.abs(D)
    return W.max(axis=1) if kind == "linf" else np.sqrt((W * W).sum(axis=1))


def _dense_best(arm: rs.Arm, T, seed, kind: str, keep=None, count: int = DENSE) -> float:
    """The best valid sample of ``count`` α per configuration through the user-frame IK;
    ``keep`` (optional) filters the joint states (M, 7) further (bool (M,))."""
    alphas = np.linspace(-math.pi, math.pi, count, endpoint=False)
    poses = np.broadcast_to(T, (count, 4, 4))
    fixed = [j for j in range(7) if arm.lower[j] >= -math.pi and arm.upper[j] <= math.pi]
    best = math.inf
    for c in range(8):
        Q = arm.ik_batch(poses, alphas, c).q
        D = _moves(arm, Q, seed)
        ok = ((Q[:, fixed] >= arm.lower[fixed]) & (Q[:, fixed] <= arm.upper[fixed])).all(axis=1)
        ok &= np.isfinite(D).all(axis=1)
        if keep is not None:
            ok[ok] &= keep(Q[ok])
        if ok.any():
            best = min(best, float(_metric(D[ok], kind).min()))
    return best


def _check(arm: rs.Arm, T, seed, r, kind: str = "linf") -> None:
    """FK closure in the user's frame, the user's limits, config and distance recomputed."""
    assert np.abs(arm.fk(r.q) - T).max() <= 1e-10
    if arm is ARMS["urdf"]:
        assert np.abs(URDF_FK(r.q) - T).max() <= 1e-10
    assert arm.within_limits(r.q, -TOL)
    assert arm.config_of(r.q) == r.config
    assert r.alpha == pytest.approx(float(arm.arm_angle(r.q)), abs=1e-9)
    assert r.distance == pytest.approx(float(_metric(_moves(arm, r.q[None], seed), kind)[0]),
                                       abs=1e-12)  # fmt: skip


def _twin(arm: rs.Arm, T, seed, **options):
    """The answer of the unmounted twin at base⁻¹ · T from seed + offsets (model frame and
    values), and its q mapped back by hand: q − offsets."""
    r = arm.unmounted().ik_nearest(np.linalg.inv(arm.base) @ T, seed + arm.offsets, **options)
    return r, r.q - arm.offsets


class _Row:
    """Row i of a NearestIKBatch, read as a NearestIK by _check."""

    def __init__(self, b, i: int) -> None:
        self.q, self.alpha, self.distance = b.q[i], float(b.alpha[i]), float(b.distance[i])
        self.config = rs.Config.from_index(int(b.config[i]))


def _sphere_clearance(arm: rs.Arm, q, center, radius: float) -> float:
    """Closed-form distance of a sphere to every capsule of ``arm.collision_capsules(q)``
    (user's base frame), less both radii, m."""
    best = math.inf
    for _, p0, p1, r in arm.collision_capsules(q):
        u = p1 - p0
        s = 0.0 if not u @ u else min(max(float((center - p0) @ u / (u @ u)), 0.0), 1.0)
        best = min(best, float(np.linalg.norm(center - (p0 + s * u))) - r - radius)
    return best


def _spheres_clearance(arm: rs.Arm, q, spheres) -> float:
    """min over ``spheres`` [(center, radius)] of :func:`_sphere_clearance`, the same closed
    form for all the spheres at once: the capsules of q are computed once, not per sphere."""
    centers = np.array([c for c, _ in spheres], dtype=float)
    radii = np.array([rad for _, rad in spheres], dtype=float)
    best = math.inf
    for _, p0, p1, r in arm.collision_capsules(q):
        u = p1 - p0
        uu = float(u @ u)
        s = np.zeros(len(centers)) if not uu else np.clip((centers - p0) @ u / uu, 0.0, 1.0)
        gaps = np.linalg.norm(centers - (p0 + s[:, None] * u), axis=1) - r - radii
        best = min(best, float(gaps.min()))
    return best


def test_the_arms_are_really_mounted(arm):
    assert not np.allclose(arm.base[:3, :3], np.eye(3)) and np.linalg.norm(arm.base[:3, 3]) > 0.1
    assert np.abs(arm.offsets).max() > 0.25


@pytest.mark.parametrize("kind", ["linf", "l2"])
def test_nearest_against_dense_sampling_and_the_twin(arm, kind):
    for T, seed, _ in _pairs(arm, 6, seed=11):
        r = arm.ik_nearest(T, seed, metric=kind)
        _check(arm, T, seed, r, kind)
        assert _dense_best(arm, T, seed, kind) >= r.distance - TOL
        twin, q = _twin(arm, T, seed, metric=kind)
        assert twin.distance == pytest.approx(r.distance, abs=1e-12)
        assert twin.config == r.config
        # The L2 minimum is flat: its α is found to ~1e-8 (the slope's sign), the L∞ kink exactly.
        assert np.abs(q - r.q).max() <= (1e-9 if kind == "linf" else 1e-6)


def test_the_seed_is_its_own_nearest(arm):
    for T, _, q in _pairs(arm, 8, seed=12):
        r = arm.ik_nearest(T, q)
        assert r.distance <= 1e-9
        assert np.abs(r.q - q).max() <= 1e-9
        b = arm.ik_nearest_batch(T[None], q[None])
        assert b.ok[0] and b.distance[0] <= 1e-9 and np.abs(b.q[0] - q).max() <= 1e-9


def test_a_multi_turn_joint_takes_the_winding_nearest_the_seed():
    arm = ARMS["iiwa"]
    rng = np.random.default_rng(13)
    for _ in range(4):
        q = rng.uniform(arm.lower * 0.9, arm.upper * 0.9)
        T = arm.fk(q)
        seed = q + rng.normal(0.0, 0.2, 7)
        seed[6] = rng.uniform(-5.0, 5.0)  # past ±π: only a winding gets near
        r = arm.ik_nearest(T, seed)
        _check(arm, T, seed, r)
        assert _dense_best(arm, T, seed, "linf") >= r.distance - TOL


@pytest.mark.parametrize("kind", ["linf", "l2"])
def test_batch_equals_the_single_pose_answers(arm, kind):
    pairs = _pairs(arm, 12, seed=14)
    Ts = np.array([T for T, _, _ in pairs])
    seeds = np.array([s for _, s, _ in pairs])
    Ts[3, :3, 3] += 5.0  # out of reach
    b = arm.ik_nearest_batch(Ts, seeds, metric=kind)
    assert not b.ok[3] and "too far" in b.reason[3] and np.isnan(b.q[3]).all()
    assert b.ok.sum() == len(pairs) - 1
    for i in np.flatnonzero(b.ok):
        single = arm.ik_nearest(Ts[i], seeds[i], metric=kind)
        # L∞ ties (joint 4's constant move may dominate a whole arc): the distances agree.
        assert b.distance[i] == pytest.approx(single.distance, abs=TOL)
        _check(arm, Ts[i], seeds[i], _Row(b, i), kind)
        assert np.abs(arm.fk(b.q[i]) - Ts[i]).max() <= 1e-10
        assert arm.within_limits(b.q[i], -TOL)


@pytest.mark.slow
def test_a_scene_in_the_user_frame_is_cleared(arm):
    """Spheres at the elbows of the answers without obstacles (user's base frame) move the
    answers; each stays clear by the margin, and no dense sample that clears it is nearer."""
    margin = 0.02
    pairs = _pairs(arm, 4, seed=15)
    Ts = np.array([T for T, _, _ in pairs])
    seeds = np.array([s for _, s, _ in pairs])
    spheres = [
        (arm.joint_points(arm.ik_nearest(T, s).q)[1], 0.05) for T, s in zip(Ts, seeds, strict=True)
    ]
    scene = rs.Scene([rs.Sphere(r, c, name=f"ball{k}") for k, (c, r) in enumerate(spheres)])
    b = arm.ik_nearest_batch(Ts, seeds, scene=scene, obstacle_margin=margin)
    moved = 0
    for i, (T, seed) in enumerate(zip(Ts, seeds, strict=True)):
        try:
            r = arm.ik_nearest(T, seed, scene=scene, obstacle_margin=margin)
        except rs.Infeasible as err:
            assert not b.ok[i] and b.reason[i] == f"T[{i}]: {str(err)[3:]}"
            continue
        _check(arm, T, seed, r)
        clear = min(_sphere_clearance(arm, r.q, c, rad) for c, rad in spheres)
        assert clear >= margin - 1e-9
        assert _spheres_clearance(arm, r.q, spheres) == pytest.approx(clear, abs=1e-12)
        # The batch certifies its free arcs apart from the single query: ends agree to 1e-6 rad.
        assert b.ok[i] and b.distance[i] == pytest.approx(r.distance, abs=1e-6)
        assert min(_sphere_clearance(arm, b.q[i], c, rad) for c, rad in spheres) >= margin - 1e-9
        moved += r.distance > arm.ik_nearest(T, seed).distance + 1e-6

        def clears(Q, m=margin):
            return np.array([_spheres_clearance(arm, x, spheres) >= m + 1e-4 for x in Q])

        # Coarser than the others (the clearance per sample is in Python): 1,024 α.
        assert _dense_best(arm, T, seed, "linf", keep=clears, count=1024) >= r.distance - TOL
    assert moved >= 1


def test_samples_reach_the_pose_within_the_user_limits_and_clear_the_scene(arm):
    T, _, q = _pairs(arm, 1, seed=16)[0]
    circle = arm.circle(T)
    elbow = arm.joint_points(q)[1]
    center = elbow + 0.1 * (elbow - circle.center) / np.linalg.norm(elbow - circle.center)
    scene = rs.Scene([rs.Sphere(0.05, center, name="ball")])
    for options in ({}, {"scene": scene, "obstacle_margin": 0.02}):
        Q = arm.ik_sample(T, 200, rng=3, **options)
        assert Q.shape == (200, 7)
        assert np.abs(arm.fk(Q) - T).max() <= 1e-10
        assert arm.within_limits(Q, -TOL).all()
        if options:
            clear = np.array([_sphere_clearance(arm, x, center, 0.05) for x in Q])
            assert clear.min() >= 0.02 - 1e-9


def test_no_valid_solution_quotes_the_user_limits(arm):
    """The reason is worded from the mounted arm's own joint arcs (user's values and limits),
    not the model twin's, in the single and the batch query alike."""
    T, seed, _ = _pairs(arm, 1, seed=17)[0]
    margin = 2.7
    with pytest.raises(rs.Infeasible) as err:
        arm.ik_nearest(T, seed, margin=margin)
    parts = [f"config {c}: {arm.joint_arcs(T, c, margin).reason}" for c in range(8)]
    expected = (
        f"T: no configuration keeps every joint within its limits less the margin {margin:g} "
        "rad at any α: " + "; ".join(parts)
    )
    assert str(err.value) == expected
    b = arm.ik_nearest_batch(T[None], seed[None], margin=margin)
    assert not b.ok[0] and b.reason[0] == f"T[0]: {expected[3:]}"


class _FreeArcsOnly:
    """A duck-typed scene with only ``free_arcs`` (user's base frame)."""

    def __init__(self, scene: rs.Scene) -> None:
        self.scene = scene

    def free_arcs(self, arm, T, cfg=None, margin=0.0):
        return self.scene.free_arcs(arm, T, cfg, margin=margin)


def test_a_scene_with_only_free_arcs_gives_the_same_answer(arm):
    T, seed, _ = _pairs(arm, 1, seed=18)[0]
    scene = rs.Scene([rs.Sphere(0.05, arm.joint_points(arm.ik_nearest(T, seed).q)[1])])
    full = arm.ik_nearest(T, seed, scene=scene)
    duck = arm.ik_nearest(T, seed, scene=_FreeArcsOnly(scene))
    _check(arm, T, seed, duck)
    assert duck.distance == pytest.approx(full.distance, abs=1e-6)
    b = arm.ik_nearest_batch(T[None], seed[None], scene=_FreeArcsOnly(scene))
    assert b.ok[0] and b.distance[0] == pytest.approx(full.distance, abs=1e-6)
