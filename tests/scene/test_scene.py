"""Tests of resolver.scene: obstacles, the arm's capsules, clearance and certified obstacle arcs.

Every numeric check has an independent route in tests/scene_helpers.py: the capsules come from
the design document's circle formulas (conftest.reference_circle), distances from projection,
the normal equations, golden-section line searches and separating axes. Dense sampling of α
checks the certificates in both directions.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import coal
import numpy as np
import pytest
from conftest import flange_of, poe_fk, poe_points, pose_with_wrist
from scene_helpers import (
    ARMS,
    TOOL_MODEL,
    RefArm,
    arc_samples,
    box_mesh,
    make_obstacle,
    point_near_moving_links,
    random_pose,
    random_rotation,
    random_spec,
    random_unit,
    ref_axis_distance,
    ref_meets_box,
    ref_point_segment,
    ref_segment_segment,
    rigid,
)

import resolver as rs

TOL = 1e-9
MARGIN = 0.02
TWO_PI = 2.0 * math.pi
DENSE = 8192
PER_ARC = 2000
ARM_CHOICE = ("iiwa14",) * 6 + ("iiwa7",) * 2 + ("custom",) * 2


def _arm(rng) -> tuple[str, rs.Arm]:
    name = ARM_CHOICE[int(rng.integers(len(ARM_CHOICE)))]
    return name, ARMS[name]


def _dense(rng, count=DENSE) -> np.ndarray:
    """count α evenly spaced over the circle with a random sub-sample offset."""
    return -math.pi + (np.arange(count) + rng.uniform()) * (TWO_PI / count)


def _arc_minima(scene, arm, T, arcs: rs.ArcSet, per_arc=PER_ARC) -> np.ndarray:
    """Minimum clearance (scene.clearances) over per_arc samples inside each arc of ``arcs``."""
    pieces = arcs.arcs
    if not pieces:
        return np.empty(0)
    samples = np.concatenate([arc_samples(lo, hi, per_arc) for lo, hi in pieces])
    d, _ = scene.clearances(arm, T, samples)
    return d.reshape(len(pieces), per_arc).min(axis=1)


# ---------------------------------------------------------------- 1. closed forms


def _placements(kind: str, seed: int, count: int):
    """Random poses with one obstacle of ``kind`` near the links, and 12 α each: 6 uniform and
    6 near the α the obstacle was placed at, so that many of them penetrate."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(count):
        _, arm = _arm(rng)
        T = random_pose(arm, rng)
        ref = RefArm(arm, T)
        spec = random_spec(rng, kind, point_near_moving_links(ref, rng, 0.2))
        alphas = np.concatenate(
            [rng.uniform(-math.pi, math.pi, 6), rng.uniform(-math.pi, math.pi) + rng.normal(size=6)]
        )
        out.append((arm, T, ref, spec, alphas))
    return out


def _link_surface_distance(ref: RefArm, alpha: float, link: str, point: np.ndarray) -> float:
    """Distance from a point to the capsule axis of ``link`` at α, less the link radius."""
    segments = {name: (p0[0], p1[0], r) for name, p0, p1, r in ref.moving([alpha])}
    segments.update({name: (p0, p1, r) for name, p0, p1, r in ref.fixed})
    p0, p1, r = segments[link]
    return float(ref_point_segment(p0, p1, point)[0]) - r


def _check_witness(ref, spec, alpha, c: rs.Clearance, expected: dict[str, float]):
    """The witness of scene.clearance: its distance, its link (the closest one), the two
    points on the two surfaces, |p_link − p_obstacle| = |clearance|."""
    w = c.witness
    assert isinstance(c, float)
    assert w.distance == float(c)
    assert w.obstacle == "ob"
    ordered = sorted(expected.values())
    if len(ordered) < 2 or ordered[1] - ordered[0] > 1e-9:
        assert w.link == min(expected, key=expected.get)
    gap = float(np.linalg.norm(w.point_on_link - w.point_on_obstacle))
    assert abs(gap - abs(float(c))) <= 1e-9, (gap, float(c))
    # The link point lies on the link's surface ...
    assert abs(_link_surface_distance(ref, alpha, w.link, w.point_on_link)) <= 1e-9
    # ... and the obstacle point on the obstacle's surface.
    if spec[0] == "sphere":
        assert abs(np.linalg.norm(w.point_on_obstacle - spec[2]) - spec[1]) <= 1e-9
    elif spec[0] == "capsule":
        half = 0.5 * spec[2] * spec[3][:3, 2]
        a, b = spec[3][:3, 3] - half, spec[3][:3, 3] + half
        assert abs(ref_point_segment(a, b, w.point_on_obstacle)[0] - spec[1]) <= 1e-9
    elif spec[0] == "box" and float(c) > 0.0:
        local = (w.point_on_obstacle - spec[2][:3, 3]) @ spec[2][:3, :3]
        excess = np.abs(local) - 0.5 * spec[1]
        assert excess.max() <= 1e-9 and excess.max() >= -1e-9  # on the boundary


def _check_scalar_query(scene, arm, T, ref, spec, alpha):
    """The scalar clearance at one α equals the nearest link's closed form, with its witness."""
    c = scene.clearance(arm, T, alpha)
    per_link = {k: float(v[0]) for k, v in ref.link_clearances(spec, [alpha]).items()}
    assert abs(float(c) - min(per_link.values())) <= TOL
    _check_witness(ref, spec, alpha, c, per_link)


@pytest.mark.parametrize("kind", ["sphere", "capsule"])
@pytest.mark.slow
def test_clearance_matches_closed_forms(kind):
    """scene.clearances and scene.clearance against the reference over all capsules (base,
    upper arm, forearm, hand, tools), with many penetrating placements."""
    placements = _placements(kind, 100 + len(kind), 320)
    samples = penetrating = deep = 0
    worst = 0.0
    for arm, T, ref, spec, alphas in placements:
        scene = rs.Scene([make_obstacle(spec, "ob")])
        expected = ref.clearance([spec], alphas)
        d, _ = scene.clearances(arm, T, alphas)
        worst = max(worst, float(np.abs(d - expected).max()))
        samples += alphas.size
        penetrating += int((expected < 0.0).sum())
        moving = ref.moving(alphas)
        axis = np.minimum(*(ref_axis_distance(spec, p0, p1) for _, p0, p1, _ in moving))
        deep += int((axis < 0.0).sum())
        _check_scalar_query(scene, arm, T, ref, spec, float(alphas[6]))
    assert worst <= TOL, f"max |clearance − closed form| = {worst:.3g} m"
    assert samples >= 3800
    assert penetrating >= 400, penetrating
    assert deep >= 50, deep  # link axes inside the obstacle too


@pytest.mark.slow
def test_clearance_matches_closed_forms_for_boxes():
    """Boxes: line search outside, separating axes inside, for link axes outside and inside
    the box. Placements where the box meets the axis of a link that does not move with α are
    left to the xfail test below."""
    placements = _placements("box", 103, 320)
    samples = penetrating = axis_inside = 0
    worst = 0.0
    for arm, T, ref, spec, alphas in placements:
        if any(ref_meets_box(spec, p0[None], p1[None])[0] for _, p0, p1, _ in ref.fixed):
            continue
        for _, p0, p1, _ in ref.moving(alphas):
            axis_inside += int(ref_meets_box(spec, p0, p1).sum())
        scene = rs.Scene([make_obstacle(spec, "ob")])
        expected = ref.clearance([spec], alphas)
        d, _ = scene.clearances(arm, T, alphas)
        worst = max(worst, float(np.abs(d - expected).max()))
        samples += alphas.size
        penetrating += int((expected < 0.0).sum())
        _check_scalar_query(scene, arm, T, ref, spec, float(alphas[6]))
    assert worst <= TOL, f"max |clearance − closed form| = {worst:.3g} m"
    assert samples >= 2500
    assert penetrating >= 300, penetrating
    assert axis_inside >= 100, axis_inside


def test_box_around_the_hand_reports_the_penetration_depth():
    arm = rs.Arm.iiwa14()
    q = np.array([0.3, 0.8, -0.2, -1.2, 0.4, 0.9, 0.1])
    T = arm.fk(q)
    ref = RefArm(arm, T)
    _, W, flange, _ = ref.fixed[1]
    spec = ("box", np.array([0.05, 0.05, 0.05]), rigid(np.eye(3), 0.5 * (W + flange)))
    c = rs.Scene([make_obstacle(spec, "ob")]).clearance(arm, T, 0.3)
    expected = ref.link_clearances(spec, [0.3])["hand"][0]  # −(SAT depth + 0.075)
    assert expected < -0.1
    assert abs(float(c) - expected) <= TOL, f"got {float(c):.6f} m, expected {expected:.6f} m"


def test_plane_clearance_matches_end_heights():
    rng = np.random.default_rng(104)
    worst, samples = 0.0, 0
    for _ in range(150):
        _, arm = _arm(rng)
        T = random_pose(arm, rng)
        ref = RefArm(arm, T)
        n = random_unit(rng, 1)[0] * rng.uniform(0.5, 2.0)  # not unit: the offset scales
        through = point_near_moving_links(ref, rng, 0.2)
        spec = ("plane", n, float(n @ through))
        alphas = rng.uniform(-math.pi, math.pi, 8)
        d, _ = rs.Scene([make_obstacle(spec, "ob")]).clearances(arm, T, alphas)
        worst = max(worst, float(np.abs(d - ref.clearance([spec], alphas)).max()))
        samples += alphas.size
    assert worst <= TOL
    assert samples >= 1000


def _along_reference(arm, Q, specs):
    """Clearance of every capsule (and, with the flag, every self pair) at joint values Q
    (N, 7), from the independent product-of-exponentials kinematics."""
    S, E, W = poe_points(arm, Q)
    F = flange_of(arm, poe_fk(arm, Q))
    model = arm.collision
    links = {
        "base": (np.zeros_like(S), np.broadcast_to([0.0, 0.0, arm.d_bs], S.shape), model.base),
        "upper_arm": (S, E, model.upper_arm),
        "forearm": (E, W, model.forearm),
        "hand": (W, F[:, :3, 3], model.hand),
    }
    for t in model.tool:
        links[t.name] = (
            np.einsum("kij,j->ki", F[:, :3, :3], t.p0) + F[:, :3, 3],
            np.einsum("kij,j->ki", F[:, :3, :3], t.p1) + F[:, :3, 3],
            t.radius,
        )
    best = np.full(len(Q), np.inf)
    meets = np.zeros(len(Q), dtype=bool)
    for spec in specs:
        for p0, p1, r in links.values():
            axis = ref_axis_distance(spec, p0, p1)
            best = np.minimum(best, axis - r)
            if spec[0] == "box":
                meets |= ref_meets_box(spec, p0, p1)
            elif spec[0] == "cylinder":
                meets |= axis <= 0.0  # the reference measures 0 inside, no depth
    if model.self_collision:
        for a, b in (("forearm", "base"), ("hand", "base"), ("hand", "upper_arm")):
            (a0, a1, ra), (b0, b1, rb) = links[a], links[b]
            best = np.minimum(best, ref_segment_segment(a0, a1, b0, b1)[0] - ra - rb)
    return best, meets


@pytest.mark.parametrize("name", ["iiwa14", "custom"])
@pytest.mark.slow
def test_clearance_along_matches_closed_forms(name):
    """Scene.clearance_along (clearance from joint values through FK) against the reference
    over all capsules; rows where a box or cylinder meets a link axis are left out (the
    reference has no depth for them). Together, cylinders take the exact search only where
    their enveloping capsule comes closer than the rest, which must not change the minimum."""
    rng = np.random.default_rng(105 + len(name))
    arm = ARMS[name]
    checked = 0
    for flag in (False, True):
        model = rs.CollisionModel(
            base=arm.collision.base,
            upper_arm=arm.collision.upper_arm,
            forearm=arm.collision.forearm,
            hand=arm.collision.hand,
            tool=arm.collision.tool,
            self_collision=flag,
        )
        a = dataclasses.replace(arm, collision=model)
        for _ in range(8):
            Q = rng.uniform(a.lower, a.upper, (64, 7))
            ref = RefArm(a, a.fk(Q[0]))
            specs = [
                random_spec(rng, kind, point_near_moving_links(ref, rng, 0.3))
                for kind in ("sphere", "capsule", "box", "cylinder")
            ]
            n = random_unit(rng, 1)[0]
            specs.append(("plane", n, float(n @ ref.W) - 0.3))
            for j, sp in enumerate(specs):
                scene = rs.Scene([make_obstacle(sp, f"o{j}")])
                expected, meets = _along_reference(a, Q, [sp])
                got = scene.clearance_along(a, Q)
                assert got.shape == (64,)
                if (~meets).any():
                    assert np.abs(got - expected)[~meets].max() <= TOL, sp[0]
                checked += int((~meets).sum())
            # All together: the minimum over the obstacles.
            scene = rs.Scene([make_obstacle(sp, f"o{j}") for j, sp in enumerate(specs)])
            expected, meets = _along_reference(a, Q, specs)
            got = scene.clearance_along(a, Q)
            if (~meets).any():
                assert np.abs(got - expected)[~meets].max() <= TOL
    assert checked >= 3000


def test_clearance_along_agrees_with_clearance_at_the_ik_solution():
    arm = ARMS["custom"]
    rng = np.random.default_rng(106)
    done = 0
    for _ in range(30):
        T = random_pose(arm, rng)
        ref = RefArm(arm, T)
        specs = [
            random_spec(rng, k, point_near_moving_links(ref, rng, 0.2))
            for k in ("sphere", "capsule")
        ]
        scene = rs.Scene([make_obstacle(sp, f"o{j}") for j, sp in enumerate(specs)])
        alpha = float(rng.uniform(-math.pi, math.pi))
        try:
            q = arm.ik(T, alpha, rs.Config.from_index(int(rng.integers(8))))
        except rs.Unreachable:
            continue
        along = scene.clearance_along(arm, q[None])[0]
        assert abs(along - float(scene.clearance(arm, T, alpha))) <= 1e-9
        done += 1
    assert done >= 15


def test_clearance_along_reports_box_penetration_depth():
    arm = rs.Arm.iiwa14()
    q = np.array([0.3, 0.8, -0.2, -1.2, 0.4, 0.9, 0.1])
    ref = RefArm(arm, arm.fk(q))
    _, W, flange, _ = ref.fixed[1]
    spec = ("box", np.array([0.05, 0.05, 0.05]), rigid(np.eye(3), 0.5 * (W + flange)))
    expected, meets = _along_reference(arm, q[None], [spec])
    assert meets[0] and expected[0] < -0.1
    got = rs.Scene([make_obstacle(spec, "ob")]).clearance_along(arm, q[None])[0]
    assert abs(got - expected[0]) <= TOL, f"got {got:.6f} m, expected {expected[0]:.6f} m"


# ---------------------------------------------------------------- 3. certification


@dataclass
class Case:
    arm: rs.Arm
    T: np.ndarray
    specs: list
    scene: rs.Scene
    singles: dict
    arcs: rs.ObstacleArcs


def _bounding_radius(spec) -> float:
    if spec[0] == "sphere":
        return spec[1]
    if spec[0] in ("capsule", "cylinder"):
        return (
            math.hypot(0.5 * spec[2], spec[1]) if spec[0] == "cylinder" else 0.5 * spec[2] + spec[1]
        )
    return 0.5 * float(np.linalg.norm(spec[1]))  # box, box mesh


def _clear_of_fixed_links(rng, ref, kind, tries=3, spread=0.25):
    """A random obstacle near the moving links, redrawn (up to ``tries`` times) while its
    bounding sphere comes within the margin of a link that does not move; the last draw is
    kept either way, so a few poses still have a fixed-link collision."""
    for _ in range(tries):
        spec = random_spec(rng, kind, point_near_moving_links(ref, rng, spread))
        center = spec[2] if kind == "sphere" else spec[-1][:3, 3]
        gap = min(
            float(ref_point_segment(p0, p1, center)[0]) - r - _bounding_radius(spec)
            for _, p0, p1, r in ref.fixed
        )
        if gap >= MARGIN + 0.005:
            break
    return spec


@pytest.fixture(scope="module")
def certified():
    """500 random poses, each with 1-4 spheres, boxes and capsules placed around the elbow's
    circle, and their certified arcs at MARGIN."""
    rng = np.random.default_rng(2024)
    cases = []
    for _ in range(500):
        _, arm = _arm(rng)
        T = random_pose(arm, rng)
        ref = RefArm(arm, T)
        kinds = [("sphere", "box", "capsule")[int(rng.integers(3))] for _ in range(4)]
        specs = [_clear_of_fixed_links(rng, ref, k) for k in kinds[: int(rng.integers(1, 5))]]
        obstacles = [make_obstacle(s, f"{s[0]}{j}") for j, s in enumerate(specs)]
        scene = rs.Scene(obstacles)
        singles = {o.name: rs.Scene([o]) for o in obstacles}
        cases.append(Case(arm, T, specs, scene, singles, scene.obstacle_arcs(arm, T, MARGIN)))
    return cases


@pytest.mark.slow
def test_free_arcs_are_clear_and_forbidden_arcs_collide(certified):
    # Every other case of the 500 (the dense clearances are most of the time): each is drawn
    # like the others, and the 250 still reach every kind of case the 500 did, which the last
    # assertion checks: each arm, a fixed-link collision, empty, full and partial free arcs,
    # each obstacle kind forbidding an arc, and an obstacle forbidding two separate arcs (3 of
    # the 500 cases: 274, 276 and 339).
    rng = np.random.default_rng(7)
    checked = partial = arcs_checked = 0
    reached = set()
    for case in certified[::2]:
        arcs = case.arcs
        reached.add(case.arm.name)
        if arcs.fixed_collision:
            assert arcs.free.is_empty
            reached.add("fixed collision")
            continue
        reached.add("empty" if arcs.free.is_empty else "full" if arcs.free.is_full else "partial")
        checked += 1
        partial += not (arcs.free.is_empty or arcs.free.is_full)
        alphas = _dense(rng)
        d, _ = case.scene.clearances(case.arm, case.T, alphas)
        inside = arcs.free.contains(alphas)
        if inside.any():
            assert d[inside].min() >= MARGIN - TOL, (
                f"α = {alphas[inside][np.argmin(d[inside])]:.9f} in {arcs.free} has clearance "
                f"{d[inside].min():.9f} m"
            )
        # Outside the free arcs, a clear sample has a colliding α within 1e-6 rad (ARC_TOL):
        # the certificate is not conservative by more than that.
        lost = alphas[~inside & (d >= MARGIN)]
        if lost.size:
            window = (lost[:, None] + np.linspace(-1e-6, 1e-6, 201)[None, :]).ravel()
            near, _ = case.scene.clearances(case.arm, case.T, window)
            assert (near.reshape(lost.size, -1).min(axis=1) < MARGIN).all()
        minima = _arc_minima(case.scene, case.arm, case.T, ~arcs.free)
        assert (minima < MARGIN).all(), f"a forbidden arc of {~arcs.free} is clear"
        arcs_checked += minima.size
        for name, forbidden in arcs.forbidden_by.items():
            single = case.singles[name]
            minima = _arc_minima(single, case.arm, case.T, forbidden)
            assert (minima < MARGIN).all(), f"an arc {name!r} forbids is clear of it"
            arcs_checked += minima.size
            reached.add(f"{name.rstrip('0123456789')} forbids")
            if minima.size >= 2:
                reached.add("two forbidden arcs")
    assert checked >= 190, checked
    assert partial >= 140, partial  # the obstacles really cut the circle
    assert arcs_checked >= 500
    assert reached == {
        *("iiwa14", "iiwa7", "custom", "fixed collision", "empty", "full", "partial"),
        *("sphere forbids", "box forbids", "capsule forbids", "two forbidden arcs"),
    }, reached


@pytest.mark.slow
def test_hinted_certification_is_as_sound_as_without(certified):
    """A hint from a nearby pose (the previous waypoint of a path) only moves the samples: the
    free arcs stay clear on dense sampling, every forbidden arc still holds a collision, and
    the sets agree with the unhinted ones to the transition tolerance."""
    rng = np.random.default_rng(9)
    checked = 0
    for case in certified[:200]:
        if case.arcs.fixed_collision:
            continue
        nearby = case.T.copy()
        nearby[:3, 3] += rng.normal(0.0, 0.003, 3)
        hint = case.scene.obstacle_arcs(case.arm, nearby, MARGIN)
        arcs = case.scene.obstacle_arcs(case.arm, case.T, MARGIN, hint=hint)
        alphas = _dense(rng)
        # Only the samples in the free arcs are checked here (the forbidden arcs by
        # _arc_minima), so only they are measured.
        free = alphas[arcs.free.contains(alphas)]
        d, _ = case.scene.clearances(case.arm, case.T, free)
        assert d.min(initial=np.inf) >= MARGIN - TOL
        assert (_arc_minima(case.scene, case.arm, case.T, ~arcs.free) < MARGIN).all()
        assert arcs.free.isclose(case.arcs.free, 4e-6), f"{arcs.free} vs {case.arcs.free}"
        checked += 1
    assert checked >= 150


@pytest.mark.slow
def test_free_within_a_set_is_the_certificate_restricted_to_it(certified):
    """pose_view(arm, T).free_within(margin, within): the free α lie in ``within`` and are
    clear on dense sampling, a clear sample of ``within`` left out has a colliding α within
    1e-6 rad, each blocker comes too close somewhere in ``within``, and the set agrees with
    obstacle_arcs' free arcs ∩ within to the transition tolerance."""
    rng = np.random.default_rng(12)
    checked = 0
    for case in certified[:200]:
        lo = rng.uniform(-math.pi, math.pi)
        within = rs.ArcSet([(lo, lo + rng.uniform(0.3, 4.0))])
        if rng.uniform() < 0.5:  # two pieces
            within = within | rs.ArcSet([(lo + 4.5, lo + 4.5 + rng.uniform(0.1, 1.0))])
        view = case.scene.pose_view(case.arm, case.T)
        got = view.free_within(MARGIN, within)
        assert view.free_within(MARGIN, rs.ArcSet.empty()).free.is_empty
        if case.arcs.fixed_collision:
            assert got.free.is_empty and got.fixed_collision == case.arcs.fixed_collision
            continue
        assert (got.free - within).measure <= 1e-12
        expected = case.arcs.free & within
        gap = (got.free - expected).measure + (expected - got.free).measure
        assert gap <= 4e-6 * (1 + len(expected.arcs) + len(got.free.arcs))
        # Only the dense samples in ``within`` or in the free set are checked, so only they
        # are measured.
        alphas = _dense(rng)
        in_within = within.contains(alphas)
        used = in_within | got.free.contains(alphas)
        alphas, in_within = alphas[used], in_within[used]
        d, _ = case.scene.clearances(case.arm, case.T, alphas)
        inside = got.free.contains(alphas)
        assert d[inside].min(initial=np.inf) >= MARGIN - TOL
        lost = alphas[in_within & ~inside & (d >= MARGIN)]
        if lost.size:
            window = (lost[:, None] + np.linspace(-1e-6, 1e-6, 201)[None, :]).ravel()
            near, _ = case.scene.clearances(case.arm, case.T, window)
            assert (near.reshape(lost.size, -1).min(axis=1) < MARGIN).all()
        for name in got.blockers:
            alone, _ = case.singles[name].clearances(case.arm, case.T, alphas[in_within])
            assert alone.min() < MARGIN
        checked += 1
    assert checked >= 150


def _path_scene(rng, arm, poses, count=8):
    """Obstacles of every kind around the elbow circles of a few of the poses, a floor, and
    (to exercise the single-pose route) one sphere at a fixed link of one pose."""
    specs = []
    for j in range(count):
        ref = RefArm(arm, poses[int(rng.integers(len(poses)))])
        kind = ("sphere", "box", "capsule", "cylinder")[j % 4]
        specs.append(random_spec(rng, kind, point_near_moving_links(ref, rng, 0.2)))
    obstacles = [make_obstacle(spec, f"{spec[0]}{j}") for j, spec in enumerate(specs)]
    obstacles.append(rs.Plane([0.0, 0.0, 1.0], -0.4, name="floor"))
    wrist = arm.circle(poses[0]).wrist
    obstacles.append(rs.Sphere(0.03, wrist + np.array([0.0, 0.0, 0.05]), name="at_the_hand"))
    return rs.Scene(obstacles)


def test_obstacle_arcs_along_a_path_equal_the_single_pose_ones():
    """The batched path computation gives each pose the arcs, causes and fixed-link verdict
    of the single-pose one (the same samples, so to rounding), and stays certified on dense
    sampling."""
    rng = np.random.default_rng(31)
    checked = fixed = 0
    for trial in range(6):
        _, arm = _arm(rng)
        q0 = rng.uniform(arm.lower, arm.upper) * 0.7
        step = rng.normal(0.0, 0.004, 7)  # rad per waypoint: a smooth joint-space path
        poses = arm.fk(q0 + np.arange(40)[:, None] * step)
        scene = _path_scene(rng, arm, poses)
        along = scene.obstacle_arcs_along(arm, poses, MARGIN)
        assert len(along) == len(poses)
        for k, T in enumerate(poses):
            alone = scene.obstacle_arcs(arm, T, MARGIN)
            got = along[k]
            assert got.free.isclose(alone.free, 1e-9), (trial, k, got.free, alone.free)
            assert got.forbidden_by.keys() == alone.forbidden_by.keys()
            assert got.fixed_collision == alone.fixed_collision
            assert got.near == alone.near
            fixed += bool(got.fixed_collision)
            if k % 8 == 0 and not got.fixed_collision:
                alphas = _dense(rng, 2048)
                d, _ = scene.clearances(arm, T, alphas)
                inside = got.free.contains(alphas)
                assert d[inside].min(initial=np.inf) >= MARGIN - TOL
            checked += 1
    assert checked == 240
    assert fixed >= 1  # the sphere at the hand took the single-pose route somewhere


def test_obstacle_arcs_along_meshes_and_self_collision_take_the_single_pose_route():
    arm = rs.Arm.iiwa14()
    poses = arm.fk(np.radians([[10, 50, 0, -80, 0, 40, 0], [12, 50, 0, -80, 0, 40, 0]]))
    circle = arm.circle(poses[0])
    vertices, faces = box_mesh([0.1, 0.1, 0.1])
    mesh_pose = np.eye(4)
    mesh_pose[:3, 3] = circle.elbow(0.5) + 0.1 * circle.axis
    scene = rs.Scene([rs.Mesh(vertices, faces, mesh_pose, convex=True, name="crate")])
    for model_arm in (arm, dataclasses.replace(arm, collision=dataclasses.replace(
        arm.collision, self_collision=True))):  # fmt: skip
        along = scene.obstacle_arcs_along(model_arm, poses, MARGIN)
        for k, T in enumerate(poses):
            alone = scene.obstacle_arcs(model_arm, T, MARGIN)
            assert along[k].free.isclose(alone.free, 1e-9)


def test_obstacle_arcs_along_names_the_unreachable_pose():
    arm = rs.Arm.iiwa14()
    poses = arm.fk(np.zeros((3, 7)))
    poses[2, :3, 3] = [3.0, 0.0, 0.5]
    scene = rs.Scene([rs.Sphere(0.05, [0.5, 0.0, 0.5])])
    with pytest.raises(rs.Unreachable, match=r"poses\[2\]"):
        scene.obstacle_arcs_along(arm, poses, MARGIN)


def test_hint_of_the_wrong_type_is_invalid_input():
    arm = rs.Arm.iiwa14()
    T = arm.fk(np.full(7, 0.3))
    scene = rs.Scene([rs.Sphere(0.05, [0.4, 0.0, 0.9])])
    with pytest.raises(rs.InvalidInput, match="hint"):
        scene.obstacle_arcs(arm, T, 0.02, hint=rs.ArcSet.full())


def test_free_arcs_against_the_independent_reference(certified):
    """The same certificate checked with the reference distances instead of scene.clearances
    (fewer samples: the box line search is slow)."""
    rng = np.random.default_rng(8)
    checked = 0
    for case in certified[:60]:
        if case.arcs.fixed_collision:
            continue
        ref = RefArm(case.arm, case.T)
        alphas = _dense(rng, 1024)
        d = ref.clearance(case.specs, alphas)
        inside = case.arcs.free.contains(alphas)
        assert (d[inside] >= MARGIN - TOL).all()
        # Outside the free arcs, a clear sample has a colliding α within 1e-6 rad.
        for a in alphas[~inside & (d >= MARGIN)]:
            window = a + np.linspace(-1e-6, 1e-6, 101)
            assert ref.clearance(case.specs, window).min() < MARGIN
        checked += 1
    assert checked >= 50


@pytest.mark.slow
def test_free_arc_ends_are_true_transitions(certified):
    """Each end of a free arc: clear on a fine sampling of the 2e-6 rad inside it, and some α
    within 2e-6 rad outside it collides."""
    ends = 0
    window = 2e-6
    fine = np.linspace(0.0, window, 401)
    for case in certified[:250]:
        free = case.arcs.free
        if case.arcs.fixed_collision or free.is_full or free.is_empty:
            continue
        blocks = []
        for lo, hi in free.arcs:
            length = (hi - lo) % TWO_PI
            for end, inward in ((lo, 1.0), (hi, -1.0)):
                inner = fine[fine <= length]
                blocks.append((end + inward * inner, end - inward * fine, length >= window))
        alphas = np.concatenate([np.concatenate([a, b]) for a, b, _ in blocks])
        d, _ = case.scene.clearances(case.arm, case.T, alphas)
        k = 0
        for inner, outer, long_enough in blocks:
            di, do = d[k : k + inner.size], d[k + inner.size : k + inner.size + outer.size]
            k += inner.size + outer.size
            assert di.min() >= MARGIN - TOL
            if long_enough:
                assert di[-1] >= MARGIN  # the clearance 2e-6 rad inside the arc
            assert do.min() < MARGIN, "no collision within 2e-6 rad outside a free arc's end"
            ends += 1
    assert ends >= 300, ends


def test_forbidden_by_breaks_the_forbidden_set_down_per_obstacle(certified):
    checked = 0
    for case in certified[:300]:
        arcs = case.arcs
        if arcs.fixed_collision:
            continue
        union = rs.ArcSet.empty()
        for forbidden in arcs.forbidden_by.values():
            union = union | forbidden
        assert union.isclose(~arcs.free, 1e-9)
        assert set(arcs.forbidden_by) <= set(case.singles)
        for name, single in case.singles.items():
            alone = single.obstacle_arcs(case.arm, case.T, MARGIN)
            assert not alone.fixed_collision
            assert (~alone.free).isclose(arcs.forbidden_by.get(name, rs.ArcSet.empty()), 1e-9)
            assert alone.forbidden_by.get(name, rs.ArcSet.empty()).isclose(~alone.free, 1e-9)
        checked += 1
    assert checked >= 250


@pytest.mark.slow
def test_certified_arcs_with_cylinder_and_convex_mesh():
    """A cylinder (exact distances, certified through its enveloping capsule) and a convex
    box-shaped mesh (coal), checked against the reference distances (line searches to the
    solid cylinder and box): no allowance, since both backends are exact."""
    rng = np.random.default_rng(31)
    checked = partial = 0
    for _ in range(30):
        _, arm = _arm(rng)
        T = random_pose(arm, rng)
        ref = RefArm(arm, T)
        specs = [
            _clear_of_fixed_links(rng, ref, "cylinder", tries=6, spread=0.2),
            _clear_of_fixed_links(rng, ref, "boxmesh", tries=6, spread=0.2),
        ]
        if ref.fixed_clearance(specs) < MARGIN + 0.005:
            continue
        names = [f"{spec[0]}{j}" for j, spec in enumerate(specs)]
        scene = rs.Scene([make_obstacle(spec, n) for spec, n in zip(specs, names, strict=True)])
        arcs = scene.obstacle_arcs(arm, T, MARGIN)
        assert not arcs.fixed_collision
        alphas = _dense(rng)
        d = ref.clearance(specs, alphas, fixed=False)
        inside = arcs.free.contains(alphas)
        assert (d[inside] >= MARGIN - TOL).all()
        # Every forbidden arc, of the whole and of each obstacle, holds an α too close to it.
        checks = [(~arcs.free, specs)]
        checks += [(arcs.forbidden_by[n], [specs[names.index(n)]]) for n in arcs.forbidden_by]
        for forbidden, which in checks:
            for lo, hi in forbidden.arcs:
                got = ref.clearance(which, arc_samples(lo, hi, PER_ARC), fixed=False)
                assert got.min() < MARGIN + TOL
        checked += 1
        partial += not (arcs.free.is_empty or arcs.free.is_full)
    assert checked >= 20, checked
    assert partial >= 10, partial


# A pose and a convex box-shaped mesh found by random search: at this α python-fcl put the
# forearm 8.5e-3 m farther from the mesh than it is (true clearance 0.034 m); coal is exact.
FCL_Q = np.array(
    [
        1.761933248422836,
        -0.28116016839099567,
        2.666736917129178,
        1.3667038588234037,
        0.37416813059695775,
        -0.7224497306436404,
        -0.6945951713018865,
    ]
)
FCL_ALPHA = 0.06443948775763886
FCL_MESH_SIZE = np.array([0.03649517527957653, 0.11280410966747091, 0.08700420219233274])
FCL_MESH_POSE = np.array(
    [
        [-0.7758517352130959, 0.12931581687892063, -0.6175204486264121, -0.1280460538081678],
        [0.5981804326530087, -0.16040488901113545, -0.7851435802274539, 0.04333425984709598],
        [-0.2005847824683798, -0.97854365824232, 0.04709622018644358, 0.7946193504329294],
        [0.0, 0.0, 0.0, 1.0],
    ]
)


def test_convex_mesh_clearance_exact_where_python_fcl_was_off_by_8_mm():
    """Formerly a strict xfail (python-fcl 8.5e-3 m too far, beyond its 2e-3 m allowance)."""
    arm = rs.Arm.iiwa14()
    T = arm.fk(FCL_Q)
    spec = ("boxmesh", FCL_MESH_SIZE, FCL_MESH_POSE)
    expected = RefArm(arm, T).clearance([spec], [FCL_ALPHA])[0]
    assert 0.034 < expected < 0.0342
    got = float(rs.Scene([make_obstacle(spec, "mesh")]).clearance(arm, T, FCL_ALPHA))
    assert abs(got - expected) <= TOL, f"got {got:.12f} m, expected {expected:.12f} m"


# ---------------------------------------------------------------- 5. derivative


@pytest.mark.slow
def test_witness_derivative_matches_finite_differences():
    rng = np.random.default_rng(55)
    h = 1e-6
    checked = 0
    kinds = ("sphere", "capsule", "box")
    for _ in range(1500):
        if checked >= 120:
            break
        _, arm = _arm(rng)
        T = random_pose(arm, rng)
        ref = RefArm(arm, T)
        specs = [
            random_spec(rng, kinds[j % 3], point_near_moving_links(ref, rng, 0.3))
            for j in range(1 + int(rng.integers(3)))
        ]
        scene = rs.Scene([make_obstacle(s, f"ob{j}") for j, s in enumerate(specs)])
        alpha = float(rng.uniform(-math.pi, math.pi))
        c = scene.clearance(arm, T, alpha)
        w = c.witness
        if not (float(c) > 1e-3 and w.link in ("upper_arm", "forearm")):
            continue
        around = [scene.clearance(arm, T, alpha + s).witness for s in (-1e-4, 1e-4)]
        if any((x.link, x.obstacle) != (w.link, w.obstacle) for x in around):
            continue
        fd = float(scene.clearance(arm, T, alpha + h)) - float(scene.clearance(arm, T, alpha - h))
        fd /= 2.0 * h
        assert abs(w.derivative - fd) <= 1e-6 * max(1.0, abs(fd)), (w, fd)
        _, dd = scene.clearances(arm, T, np.array([alpha]))
        assert abs(dd[0] - w.derivative) <= 1e-12
        checked += 1
    assert checked >= 120


def test_derivative_of_a_link_that_does_not_move_is_zero():
    arm = rs.Arm.iiwa14()
    T = arm.fk(np.array([0.3, 0.8, -0.2, -1.2, 0.4, 0.9, 0.1]))
    ref = RefArm(arm, T)
    _, W, flange, _ = ref.fixed[1]
    tip = flange + 0.1 * (flange - W) / np.linalg.norm(flange - W)
    scene = rs.Scene([rs.Sphere(0.03, tip, name="ball")])
    c = scene.clearance(arm, T, 1.0)
    assert c.witness.link == "hand"
    assert c.witness.derivative == 0.0
    d, dd = scene.clearances(arm, T, np.array([1.0, 2.0]))
    assert np.array_equal(dd, [0.0, 0.0])
    assert np.abs(d - (0.1 - 0.03 - arm.collision.hand)).max() <= TOL


# ---------------------------------------------------------------- 6. fixed links


def _iiwa_pose():
    arm = rs.Arm.iiwa14()
    return arm, arm.fk(np.array([0.2, 0.7, 0.1, -1.3, 0.2, 0.8, 0.0]))


def test_obstacle_touching_the_base_column_forbids_the_whole_circle():
    arm, T = _iiwa_pose()
    ball = rs.Sphere(0.05, [0.13, 0.0, 0.2], name="ball")
    scene = rs.Scene([ball])
    arcs = scene.obstacle_arcs(arm, T, MARGIN)
    assert arcs.free.is_empty
    assert "base" in arcs.fixed_collision and "ball" in arcs.fixed_collision
    assert arcs.forbidden_by == {"ball": rs.ArcSet.full()}
    assert scene.free_arcs(arm, T, margin=MARGIN).is_empty
    expected = 0.13 - 0.05 - arm.collision.base
    for alpha in (-2.0, 0.0, 1.5):
        c = scene.clearance(arm, T, alpha)
        assert abs(float(c) - expected) <= TOL
        assert (c.witness.link, c.witness.obstacle) == ("base", "ball")


def test_fixed_link_within_the_margin_forbids_everything_only_at_that_margin():
    arm, T = _iiwa_pose()
    gap = 0.015
    scene = rs.Scene([rs.Sphere(0.05, [arm.collision.base + 0.05 + gap, 0.0, 0.15], name="b")])
    assert scene.obstacle_arcs(arm, T, MARGIN).fixed_collision
    relaxed = scene.obstacle_arcs(arm, T, 0.01)
    assert not relaxed.fixed_collision
    assert not relaxed.free.is_empty
    assert not relaxed.forbidden_by.get("b", rs.ArcSet.empty()).is_full


def test_obstacle_at_the_flange_forbids_the_whole_circle():
    arm, T = _iiwa_pose()
    F = flange_of(arm, T)
    scene = rs.Scene([rs.Sphere(0.06, F[:3, 3] + 0.05 * F[:3, 2], name="part")])
    arcs = scene.obstacle_arcs(arm, T, MARGIN)
    assert arcs.free.is_empty
    assert "hand" in arcs.fixed_collision and "part" in arcs.fixed_collision
    assert arcs.forbidden_by == {"part": rs.ArcSet.full()}


def test_obstacle_at_a_tool_capsule_forbids_the_whole_circle():
    arm = ARMS["custom"]
    rng = np.random.default_rng(61)
    T = random_pose(arm, rng)
    F = flange_of(arm, T)
    tip = F[:3, :3] @ np.array(TOOL_MODEL.tool[0].p1) + F[:3, 3]
    scene = rs.Scene([rs.Box([0.05, 0.05, 0.05], rigid(np.eye(3), tip + 0.03 * F[:3, 2]))])
    arcs = scene.obstacle_arcs(arm, T, MARGIN)
    assert arcs.free.is_empty
    assert "gripper" in arcs.fixed_collision and "box_0" in arcs.fixed_collision
    assert arcs.forbidden_by == {"box_0": rs.ArcSet.full()}


# ---------------------------------------------------------------- 8. broad phase


def _far_obstacles(rng, count=200):
    out = []
    for i in range(count):
        center = random_unit(rng, 1)[0] * rng.uniform(4.0, 6.0)  # surfaces > 3 m away
        R = random_rotation(rng)
        kind = i % 4
        if kind == 0:
            out.append(rs.Sphere(rng.uniform(0.05, 0.4), center, name=f"far{i}"))
        elif kind == 1:
            out.append(rs.Box(rng.uniform(0.1, 0.8, 3), rigid(R, center), name=f"far{i}"))
        elif kind == 2:
            out.append(rs.Capsule(0.1, 0.5, rigid(R, center), name=f"far{i}"))
        else:
            out.append(rs.Cylinder(0.1, 0.5, rigid(R, center), name=f"far{i}"))
    return out


def _with_far(certified, count):
    rng = np.random.default_rng(81)
    far = _far_obstacles(rng)
    picked = [c for c in certified if not c.arcs.fixed_collision][:count]
    return far, picked


def test_far_obstacles_change_no_arc_and_are_not_near(certified):
    far, picked = _with_far(certified, 25)
    far_names = {o.name for o in far}
    for case in picked:
        big = rs.Scene([*case.scene.obstacles, *far])
        arcs = big.obstacle_arcs(case.arm, case.T, MARGIN)
        assert arcs.free == case.arcs.free
        assert arcs.forbidden_by == case.arcs.forbidden_by
        assert arcs.fixed_collision == ""
        assert not far_names & set(arcs.near)
        assert set(arcs.near) == set(case.arcs.near)


def test_far_obstacles_cost_no_queries(certified):
    far, picked = _with_far(certified, 5)
    for case in picked:
        big = rs.Scene([*case.scene.obstacles, *far])
        arcs = big.obstacle_arcs(case.arm, case.T, MARGIN)
        again = case.scene.obstacle_arcs(case.arm, case.T, MARGIN)
        assert arcs.queries == again.queries, (arcs.queries, again.queries)


def test_broad_phase_keeps_every_obstacle_that_comes_within_the_margin():
    """Spheres 0.2 .. 1.2 m from the circle: those left out of ``near`` stay farther than the
    margin from the moving links at every sampled α, and the ones that do come within it are
    all kept."""
    rng = np.random.default_rng(82)
    dropped = kept = 0
    for _ in range(40):
        _, arm = _arm(rng)
        T = random_pose(arm, rng)
        ref = RefArm(arm, T)
        specs = [
            ("sphere", float(rng.uniform(0.02, 0.1)), point_near_moving_links(ref, rng, 1.2))
            for _ in range(10)
        ]
        scene = rs.Scene([make_obstacle(s, f"s{j}") for j, s in enumerate(specs)])
        arcs = scene.obstacle_arcs(arm, T, MARGIN)
        alphas = np.linspace(-math.pi, math.pi, 2048)
        for j, spec in enumerate(specs):
            close = ref.clearance([spec], alphas, fixed=False).min() < MARGIN
            if f"s{j}" not in arcs.near:
                assert not close
                dropped += 1
            else:
                kept += 1
    assert dropped >= 20 and kept >= 20


# ---------------------------------------------------------------- 9. bad input


def _skewed():
    T = np.eye(4)
    T[0, 1] = 0.01
    return T


BAD = [
    (lambda: rs.Sphere(-0.1, [0, 0, 0]), r"sphere\.radius"),
    (lambda: rs.Sphere(0.0, [0, 0, 0]), r"sphere\.radius"),
    (lambda: rs.Sphere(math.nan, [0, 0, 0]), r"sphere\.radius"),
    (lambda: rs.Sphere(math.inf, [0, 0, 0]), r"sphere\.radius"),
    (lambda: rs.Sphere(True, [0, 0, 0]), r"sphere\.radius"),
    (lambda: rs.Sphere(0.1, [0, math.nan, 0]), r"sphere\.center"),
    (lambda: rs.Sphere(0.1, [0, 0]), r"sphere\.center"),
    (lambda: rs.Sphere(-1.0, [0, 0, 0], name="ball"), r"ball\.radius"),
    (lambda: rs.Box([0.1, 0.2], None), r"box\.size"),
    (lambda: rs.Box([0.1, 0.0, 0.2], None), r"box\.size"),
    (lambda: rs.Box([0.1, -0.1, 0.2], None), r"box\.size"),
    (lambda: rs.Box([0.1, math.nan, 0.2], None), r"box\.size"),
    (lambda: rs.Box([0.1, 0.1, 0.1], _skewed()), r"box\.pose.*orthonormal"),
    (lambda: rs.Box([0.1, 0.1, 0.1], np.eye(3)), r"box\.pose"),
    (lambda: rs.Capsule(-0.1, 0.2), r"capsule\.radius"),
    (lambda: rs.Capsule(0.1, 0.0), r"capsule\.length"),
    (lambda: rs.Capsule(0.1, math.nan), r"capsule\.length"),
    (lambda: rs.Capsule(0.1, 0.2, _skewed()), r"capsule\.pose"),
    (lambda: rs.Cylinder(0.0, 0.2), r"cylinder\.radius"),
    (lambda: rs.Cylinder(0.1, -0.2), r"cylinder\.length"),
    (lambda: rs.Cylinder(0.1, 0.2, _skewed()), r"cylinder\.pose"),
    (lambda: rs.Mesh(box_mesh([1, 1, 1])[0], np.zeros((0, 3), dtype=int)), r"mesh\.faces"),
    (lambda: rs.Mesh(box_mesh([1, 1, 1])[0][:3], [[0, 1, 2]]), r"mesh\.vertices"),
    (lambda: rs.Mesh(np.zeros((0, 3)), np.zeros((0, 3), dtype=int)), r"mesh\.(vertices|faces)"),
    (lambda: rs.Mesh(box_mesh([1, 1, 1])[0], [[0, 1, 8]]), r"mesh\.faces.*range"),
    (lambda: rs.Mesh(box_mesh([1, 1, 1])[0], [[0, 1, -1]]), r"mesh\.faces.*range"),
    (lambda: rs.Mesh(box_mesh([1, 1, 1])[0], [[0.0, 1.0, 2.0]]), r"mesh\.faces"),
    (lambda: rs.Mesh(box_mesh([1, 1, 1])[0] * math.nan, box_mesh([1, 1, 1])[1]), r"mesh\.vertices"),
    (lambda: rs.Mesh(*box_mesh([1, 1, 1]), pose=_skewed()), r"mesh\.pose"),
    (lambda: rs.Plane([0, 0, 0], 0.0), r"plane\.normal"),
    (lambda: rs.Plane([0, 0, math.nan], 0.0), r"plane\.normal"),
    (lambda: rs.Plane([0, 0, 1], math.nan), r"plane\.offset"),
    (
        lambda: rs.Scene(
            [rs.Sphere(0.1, [0, 0, 0], name="a"), rs.Sphere(0.2, [1, 0, 0], name="a")]
        ),
        r"unique.*'a'",
    ),
    (lambda: rs.Scene([rs.Sphere(0.1, [0, 0, 0]), "sphere"]), r"obstacles\[1\]"),
    (lambda: rs.Scene([rs.Sphere(0.1, [0, 0, 0]), None]), r"obstacles\[1\]"),
    (lambda: rs.ToolCapsule("t", (0, 0, 0), (0, 0, math.nan), 0.1), r"ToolCapsule\('t'\)\.p1"),
    (lambda: rs.ToolCapsule("t", (0, 0, 0), (0, 0, 1), -0.1), r"ToolCapsule\('t'\)\.radius"),
    (lambda: rs.CollisionModel(forearm=-0.1), r"CollisionModel\.forearm"),
    (
        lambda: rs.CollisionModel(tool=(rs.ToolCapsule("hand", (0, 0, 0), (0, 0, 1), 0.1),)),
        r"CollisionModel\.tool",
    ),
]


@pytest.mark.parametrize("make, field", BAD, ids=[f"bad{i}" for i in range(len(BAD))])
def test_bad_geometry_raises_invalid_input_naming_the_field(make, field):
    with pytest.raises(rs.InvalidInput, match=field):
        make()


@pytest.mark.parametrize(
    "call, field",
    [
        (lambda s, a, T: s.obstacle_arcs(a, T, -0.01), "margin"),
        (lambda s, a, T: s.obstacle_arcs(a, T, math.nan), "margin"),
        (lambda s, a, T: s.free_arcs(a, T, margin=-1.0), "margin"),
        (lambda s, a, T: s.clearance(a, T, math.nan), "alpha"),
        (lambda s, a, T: s.clearance(a, T, math.inf), "alpha"),
        (lambda s, a, T: s.clearance(a, T, "0.3"), "alpha"),
        (lambda s, a, T: s.clearances(a, T, np.array([0.0, math.nan])), "alphas"),
        (lambda s, a, T: s.obstacle("nope"), "nope"),
    ],
)
def test_bad_query_raises_invalid_input_naming_the_field(call, field):
    arm, T = _iiwa_pose()
    scene = rs.Scene([rs.Sphere(0.1, [0.5, 0.5, 0.5])])
    with pytest.raises(rs.InvalidInput, match=field):
        call(scene, arm, T)


def test_flat_convex_mesh_is_invalid_input():
    arm, T = _iiwa_pose()
    vertices = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]])
    with pytest.raises(rs.InvalidInput, match="panel"):
        panel = rs.Mesh(0.2 * vertices + 0.5, [[0, 1, 2], [0, 2, 3]], name="panel")
        rs.Scene([panel]).clearance(arm, T, 0.0)


def test_unnamed_obstacles_are_named_by_kind_and_index():
    scene = rs.Scene(
        [
            rs.Sphere(0.1, [1, 0, 0]),
            rs.Box([0.1, 0.1, 0.1], name="crate"),
            rs.Capsule(0.1, 0.2),
            rs.Cylinder(0.1, 0.2),
            rs.Mesh(*box_mesh([0.1, 0.1, 0.1])),
            rs.Plane([0, 0, 1], -1.0),
        ]
    )
    names = [o.name for o in scene.obstacles]
    assert names == ["sphere_0", "crate", "capsule_2", "cylinder_3", "mesh_4", "plane_5"]
    assert len(scene) == 6
    assert scene.obstacle("crate") is scene.obstacles[1]


# ---------------------------------------------------------------- 10. python-fcl pitfalls


def _forearm_pose():
    """A pose, an α and the forearm's axis there."""
    arm, T = _iiwa_pose()
    ref = RefArm(arm, T)
    _, E, W, _ = ref.moving([0.4])[1]
    return arm, T, ref, E[0], W[0]


def test_bvh_mesh_penetrating_a_link_counts_as_collision():
    arm, T, ref, E, W = _forearm_pose()
    mid = 0.5 * (E + W)
    vertices, faces = box_mesh([0.1, 0.1, 0.1])
    pose = rigid(random_rotation(np.random.default_rng(3)), mid)
    soup = rs.Mesh(vertices, faces, pose, convex=False, name="soup")
    hull = rs.Mesh(vertices, faces, pose, convex=True, name="hull")
    c_soup = rs.Scene([soup]).clearance(arm, T, 0.4)
    c_hull = rs.Scene([hull]).clearance(arm, T, 0.4)
    assert float(c_soup) <= 0.0
    assert float(c_hull) < -arm.collision.forearm  # signed: deeper than −r
    arcs = rs.Scene([soup]).obstacle_arcs(arm, T, MARGIN)
    assert 0.4 not in arcs.free
    assert "soup" in arcs.forbidden_by and 0.4 in arcs.forbidden_by["soup"]
    # Moved 0.3 m off the link along a normal, the soup is clear and measured.
    normal = np.cross(W - E, [0.0, 0.0, 1.0])
    normal /= np.linalg.norm(normal)
    away = rigid(pose[:3, :3], mid + 0.3 * normal)
    c_far = rs.Scene([rs.Mesh(vertices, faces, away, convex=False)]).clearance(arm, T, 0.4)
    expected = ref.clearance([("boxmesh", np.array([0.1, 0.1, 0.1]), away)], [0.4])[0]
    assert abs(float(c_far) - expected) <= TOL


def test_coal_runtime_error_becomes_collision_query_error(monkeypatch):
    arm, T, _, E, W = _forearm_pose()
    vertices, faces = box_mesh([0.1, 0.1, 0.2])  # meshes are the kind coal measures
    pillar = rs.Mesh(vertices, faces, rigid(np.eye(3), 0.5 * (E + W)), name="pillar")
    scene = rs.Scene([pillar])

    def boom(*args, **kwargs):
        raise RuntimeError("GJK did not converge")

    monkeypatch.setattr(coal, "distance", boom)
    calls = [
        lambda: scene.clearance(arm, T, 0.4),
        lambda: scene.clearances(arm, T, np.array([0.1, 0.4])),
        lambda: scene.obstacle_arcs(arm, T, MARGIN),
    ]
    for call in calls:
        with pytest.raises(rs.CollisionQueryError) as info:
            call()
        assert isinstance(info.value, rs.ResolverError)
        message = str(info.value)
        assert "pillar" in message
        assert any(link in message for link in ("base", "upper_arm", "forearm", "hand"))


def test_consecutive_fcl_queries_are_independent():
    """A reused python-fcl result would keep the old minimum: a close pose then a far one
    (and back) must give each pose its own answer, the same as a fresh scene."""
    arm = rs.Arm.iiwa14()
    rng = np.random.default_rng(91)
    T_near, T_far = random_pose(arm, rng), random_pose(arm, rng)
    ref_near = RefArm(arm, T_near)
    _, E, W, _ = ref_near.moving([0.0])[1]
    center = 0.5 * (E[0] + W[0]) + np.array([0.0, 0.0, 0.2])
    spec = ("cylinder", 0.05, 0.2, rigid(np.eye(3), center))

    def fresh(T, alpha):
        return float(rs.Scene([make_obstacle(spec, "c")]).clearance(arm, T, alpha))

    scene = rs.Scene([make_obstacle(spec, "c")])
    sequence = [(T_near, 0.0), (T_far, 2.0), (T_near, 0.0), (T_far, -1.0), (T_near, 0.5)]
    for T, alpha in sequence:
        got = float(scene.clearance(arm, T, alpha))
        assert got == fresh(T, alpha)
        expected = RefArm(arm, T).clearance([spec], [alpha])[0]
        assert abs(got - expected) <= 1e-9  # exact: no python-fcl in cylinder distances
    values = [float(scene.clearance(arm, T, a)) for T, a in sequence]
    assert len({round(v, 9) for v in values}) >= 3  # the answers really differ


def test_collision_query_error_is_a_resolver_error():
    assert issubclass(rs.CollisionQueryError, rs.ResolverError)
    assert issubclass(rs.ResolverError, ValueError)


# ---------------------------------------------------------------- 11. self-collision


def _folded():
    """The wrist low next to the base with the hand pointing away (+x): for a quarter of the
    circle the forearm folds back through the base column; the hand stays clear of it."""
    R = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
    out = {}
    for flag in (False, True):
        model = rs.CollisionModel(
            base=0.10, upper_arm=0.09, forearm=0.08, hand=0.075, self_collision=flag
        )
        arm = rs.Arm.iiwa14(collision=model)
        out[flag] = arm
    T = pose_with_wrist(out[True], np.array([0.3, 0.0, 0.05]), R)
    return out, T


def _self_forearm_base(arm, T, alphas):
    ref = RefArm(arm, T)
    _, E, W, _ = ref.moving(alphas)[1]
    base = ref.fixed[0]
    d = ref_segment_segment(E, W, base[1], base[2])[0]
    return d - arm.collision.forearm - arm.collision.base


def test_forearm_folding_onto_the_base_is_a_self_collision():
    arms, T = _folded()
    arm = arms[True]
    alphas = np.linspace(-math.pi, math.pi, 4096, endpoint=False)
    ref = _self_forearm_base(arm, T, alphas)
    assert ref.min() < -0.1 and (ref < 0).mean() > 0.1
    worst = int(np.argmin(ref))
    empty = rs.Scene([])
    c = empty.clearance(arm, T, float(alphas[worst]))
    assert abs(float(c) - ref[worst]) <= TOL
    assert c.witness.obstacle == "self:forearm~base"
    assert c.witness.link == "forearm"
    d, _ = empty.clearances(arm, T, alphas)
    assert (d <= ref + TOL).all()
    arcs = empty.obstacle_arcs(arm, T, MARGIN)
    assert not arcs.fixed_collision
    assert "self:forearm~base" in arcs.forbidden_by
    forbidden = arcs.forbidden_by["self:forearm~base"]
    inside = forbidden.contains(alphas)
    # Both directions against the reference pair distance.
    assert (ref[~inside] >= MARGIN - TOL).all()
    for lo, hi in forbidden.arcs:
        a = arc_samples(lo, hi, PER_ARC)
        assert _self_forearm_base(arm, T, a).min() < MARGIN
    assert all(name.startswith("self:") for name in arcs.forbidden_by)
    union = rs.ArcSet.empty()
    for arc_set in arcs.forbidden_by.values():
        union = union | arc_set
    assert union.isclose(~arcs.free, 1e-9)

    # The same pose without self-collision checks: nothing is forbidden.
    off = arms[False]
    assert float(empty.clearance(off, T, float(alphas[worst]))) == math.inf
    plain = empty.obstacle_arcs(off, T, MARGIN)
    assert plain.free.is_full and plain.forbidden_by == {} and not plain.fixed_collision


def test_self_collision_flag_adds_to_obstacle_clearance():
    arms, T = _folded()
    ball = rs.Sphere(0.05, [0.8, 0.8, 0.8], name="ball")  # far from everything
    alphas = np.linspace(-math.pi, math.pi, 512, endpoint=False)
    d_on, dd_on = rs.Scene([ball]).clearances(arms[True], T, alphas)
    d_off, _ = rs.Scene([ball]).clearances(arms[False], T, alphas)
    ref = _self_forearm_base(arms[True], T, alphas)
    assert np.abs(np.minimum(d_off, ref) - d_on).max() <= TOL
    assert np.isnan(dd_on[ref < d_off]).all()  # self pairs carry no derivative


# ---------------------------------------------------------------- 12. collision_capsules


@pytest.mark.parametrize("name", ["iiwa14", "custom"])
def test_collision_capsules_match_independent_kinematics(name):
    arm = ARMS[name]
    model = arm.collision
    rng = np.random.default_rng(121)
    for _ in range(25):
        q = rng.uniform(arm.lower, arm.upper)
        caps = arm.collision_capsules(q)
        names = [c[0] for c in caps]
        assert names == ["base", "upper_arm", "forearm", "hand", *(t.name for t in model.tool)]
        S, E, W = poe_points(arm, q)
        F = flange_of(arm, poe_fk(arm, q))
        assert np.abs(W - (F[:3, 3] - arm.d_wf * F[:3, 2])).max() <= 1e-10
        expected = {
            "base": (np.zeros(3), np.array([0.0, 0.0, arm.d_bs]), model.base),
            "upper_arm": (S, E, model.upper_arm),
            "forearm": (E, W, model.forearm),
            "hand": (W, F[:3, 3], model.hand),
        }
        for t in model.tool:
            expected[t.name] = (
                F[:3, :3] @ np.array(t.p0) + F[:3, 3],
                F[:3, :3] @ np.array(t.p1) + F[:3, 3],
                t.radius,
            )
        for link, p0, p1, r in caps:
            e0, e1, er = expected[link]
            assert np.abs(p0 - e0).max() <= 1e-10, link
            assert np.abs(p1 - e1).max() <= 1e-10, link
            assert r == er


def test_capsules_at_ik_solutions_are_the_circle_geometry():
    """collision_capsules(ik(T, α)) puts the elbow at circle(T).elbow(α), the capsules scene
    clearance uses."""
    arm = ARMS["custom"]
    rng = np.random.default_rng(122)
    done = 0
    for _ in range(40):
        T = random_pose(arm, rng)
        alpha = float(rng.uniform(-math.pi, math.pi))
        try:
            q = arm.ik(T, alpha, rs.Config.from_index(int(rng.integers(8))))
        except rs.Unreachable:
            continue
        ref = RefArm(arm, T)
        caps = {c[0]: c for c in arm.collision_capsules(q)}
        assert np.abs(caps["upper_arm"][2] - ref.elbow(alpha)[0]).max() <= 1e-9
        for name, p0, p1, _ in ref.fixed:
            assert np.abs(caps[name][1] - p0).max() <= 1e-9
            assert np.abs(caps[name][2] - p1).max() <= 1e-9
        done += 1
    assert done >= 20
