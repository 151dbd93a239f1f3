"""The valid IK solution nearest to a seed joint vector, exact over α and all configurations.

A planner's question "which joint state reaching T is nearest to q_seed?" has an exact answer
here: for each configuration the valid set is a union of arcs of α (joint limits with a margin,
:func:`resolver.limits.feasible_arcs`, intersected with a scene's certified free arcs), and on
each arc every joint, hence the distance to the seed, is a closed-form function of α
(:mod:`resolver.model.seed_distance`).

For the L∞ metric the minimum is certified cell by cell, for the L2 metric located from
sampled brackets (:mod:`resolver.model.seed_minimum`).

Configurations are visited in order of closed-form lower bounds: joint 4 is constant in α;
joints 2 and 6 range over their cosines; the tangent joints range over the angle span of an
ellipse, shared by the 8 configurations through the π-turn identity. A configuration is
skipped once its bound reaches the best distance found, or searched only on its level set at
that distance (closed-form arcs like the limit arcs) and skipped when that is empty.

The scene is duck-typed: this layer imports nothing from the scene layer. With
``pose_view(arm, T)`` (a :class:`resolver.Scene`), only the joint-limit arcs are certified,
lazily: first the level sets near the answer without obstacles, the rest only when the
obstacles block all of those (:func:`_search_lazily`). Otherwise ``obstacle_arcs(arm, T,
margin)``, which also names the obstacles, or ``free_arcs(arm, T, cfg, margin=...)`` gives
the free arcs of the whole circle. The arm's collision capsules are the same in all 8
configurations, so the free arcs are computed once per pose and intersected with each
configuration's limit arcs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from ..errors import Infeasible
from ..validate import finite_number
from . import seed_distance as _sd
from .arcs import ArcSet
from .config import Config, as_config
from .joint_arcs import check_margin, intersect_intervals, joint_sets
from .joint_functions import branch_coefficients, pose_frame, sinusoids
from .seed_minimum import minimise_linf, minimise_sampled

if TYPE_CHECKING:
    from resolver.arm import Arm

PI = math.pi
TRIAL_SCALE, TRIAL_PAD = 1.5, 0.1
"""With a scene, the first certified set is the level set at TRIAL_SCALE·d + TRIAL_PAD (rad),
d the distance without obstacles (see _search_lazily)."""


@dataclass(frozen=True)
class NearestIK:
    """The nearest valid IK solution to a seed.

    Attributes:
        q: (7,) joint values, rad (read-only). Joints whose limits lie within ±π are in
            (−π, π]; a joint whose limits exceed ±π takes the winding nearest the seed.
        alpha: redundancy angle α of q, rad, in [−π, π].
        config: the configuration of q.
        distance: the seed metric from q_seed to q (rad; weighted if weights were given).
        metric: ``"linf"`` or ``"l2"``.
    """

    q: np.ndarray
    alpha: float
    config: Config
    distance: float
    metric: str


@dataclass
class _Branch:
    """One configuration at one pose: its lower bound, then (lazily) sinusoids and limit arcs."""

    config: Config
    bound: float
    const: float  # the metric's share of joint 4 (linf: w|Δq4|; l2: (wΔq4)²)
    fn: _sd.Sinusoids | None = None
    arcs: ArcSet | None = None


def ik_nearest(
    arm: Arm,
    T: np.ndarray,
    q_seed: np.ndarray,
    *,
    scene: object = None,
    margin: float = 0.0,
    obstacle_margin: float = 0.02,
    config: Config | int | None = None,
    metric: str = "linf",
    weights: np.ndarray | None = None,
) -> NearestIK:
    """The valid joint state reaching TCP pose T nearest to ``q_seed``.

    Args:
        arm: the arm.
        T: (4, 4) TCP pose in the base frame (m).
        q_seed: (7,) seed joint values, rad (need not be within limits).
        scene: optional obstacles (a :class:`resolver.Scene`, or any object with its
            ``pose_view``, ``obstacle_arcs`` or ``free_arcs`` method).
        margin: joint margin, rad: every joint stays in [lower + margin, upper − margin].
        obstacle_margin: clearance the arm keeps from the scene's obstacles, m.
        config: restrict to one configuration (a :class:`Config`, index 0..7 or sign triple);
            None searches all 8.
        metric: ``"linf"`` (largest single-joint move) or ``"l2"`` (Euclidean), rad.
        weights: optional (7,) positive per-joint weights of the moves.

    Returns:
        :class:`NearestIK`.

    Raises:
        Unreachable: the pose is out of reach.
        Infeasible: reachable, but no α of the configuration(s) keeps the joints within their
            limits (naming the joints) or clears the obstacles (naming them).
        InvalidInput: a malformed pose, seed, margin, configuration, metric or weights.
    """
    margin = check_margin(margin)
    clearance = finite_number(obstacle_margin, "obstacle_margin", "a finite clearance in m")
    m = _sd.make_metric(arm, q_seed, metric, weights, margin)
    configs = Config.all() if config is None else (as_config(config, "config"),)
    pose = _Pose(arm, T, m, configs, margin)
    free, details = None, None
    if scene is None:
        best = pose.search(None)
    elif hasattr(scene, "pose_view"):
        best, free, details = _search_lazily(arm, T, scene, clearance, pose)
    else:
        free, details = _free(arm, T, scene, clearance)
        best = pose.search(free)
    if best is None:
        if free is not None and not pose.limit_arcs().is_empty:
            raise Infeasible(obstacle_reason(arm, T, details, pose.branches, clearance))
        raise Infeasible(limit_reason(arm, T, [b.config for b in pose.branches], margin))
    branch, alpha, value = best
    q, _, _ = _sd.evaluate(branch.fn, alpha)
    offsets = _sd.joint_offsets(m, q)
    for j in m.wide:  # report the winding the distance was measured to
        q[j] = m.seed[j] + offsets[j]
    out = np.array(q)
    out.setflags(write=False)
    return NearestIK(q=out, alpha=alpha, config=branch.config, distance=value, metric=m.kind)


# ---------------------------------------------------------------- per configuration


class _Pose:
    """One pose's configurations, ordered by their lower bounds, searched lazily."""

    def __init__(self, arm: Arm, T, m: _sd.Metric, configs, margin: float) -> None:
        self.arm, self.m, self.margin = arm, m, margin
        self.rows, self.geometry, self.e1, self.e2 = pose_frame(arm, T)  # Unreachable
        self.coef: dict[int, tuple] = {1: self._coefficients(1)}
        plus = self.coef[1]
        # Joints 2 and 6 (z3·z and z4·z_flange) do not depend on the elbow sign, and joint 4
        # flips sign with it: the bounds of all 8 configurations come from one branch.
        s4, c4 = plus[10]
        sg4 = arm.geometry.signs[3]
        q4 = {1: sg4 * math.atan2(s4, c4), -1: sg4 * math.atan2(-s4, c4)}
        lows = _joint_lows(m, q4, {1: plus[2], 5: plus[7]})
        # The tangent joints' ranges over the whole circle, from configuration 0: the others
        # are the same functions of α turned by π (Rz(a) Ry(b) Rz(c) = Rz(a+π) Ry(−b) Rz(c+π)).
        tangent, _, _ = sinusoids(arm, plus, _PLUS)
        for j in (0, 2, 4, 6):
            span = None if j in m.wide else _angle_span(*tangent[j])
            if span is not None:
                lows[j] = (_span_distance(span, False, m.seed[j], m.lo[j], m.hi[j]),
                           _span_distance(span, True, m.seed[j], m.lo[j], m.hi[j]))  # fmt: skip
        # Weighted, and for L2 squared: per joint, the bound with its flag False or True.
        w = m.weights
        linf = m.kind == "linf"
        t0, t1, t2, t3, t4, t5, t6 = (
            tuple(w[j] * x if linf else (w[j] * x) ** 2 for x in lows[j]) for j in range(7)
        )
        branches = []
        for cfg in configs:
            # The flags: joint 1 and 2 by the shoulder sign, 4 by the elbow's, 6 and 7 by the
            # wrist's, and the turned tangent joints 3 and 5 by a change of sign between them.
            sh, el, wr = cfg.shoulder < 0, cfg.elbow < 0, cfg.wrist < 0
            if linf:
                bound = max(t0[sh], t1[sh], t2[sh != el], t3[el], t4[el != wr], t5[wr], t6[wr])
            else:
                bound = math.sqrt(
                    t0[sh] + t1[sh] + t2[sh != el] + t3[el] + t4[el != wr] + t5[wr] + t6[wr]
                )
            branches.append(_Branch(cfg, bound, t3[el]))
        branches.sort(key=lambda b: b.bound)
        self.branches = branches
        # The joints measured by a plain difference that move with α (joint 4 is constant).
        self.plain = [j for j in (0, 1, 2, 4, 5, 6) if j not in m.wide]

    def _coefficients(self, elbow: int) -> tuple:
        t4 = self.arm.geometry.signs[3] * elbow
        return branch_coefficients(self.arm, self.rows, self.geometry, self.e1, self.e2, t4)

    def _functions(self, branch: _Branch) -> tuple:
        """Set the branch's sinusoids; return its elbow branch's coefficients."""
        elbow = branch.config.elbow
        if elbow not in self.coef:
            self.coef[elbow] = self._coefficients(elbow)
        coef = self.coef[elbow]
        if branch.fn is None:
            tangent, cosine, q4 = sinusoids(self.arm, coef, branch.config)
            branch.fn = _sd.sinusoids_of(tangent, cosine, q4)
        return coef

    def _prepare(self, branch: _Branch) -> None:
        """Sinusoids and exact limit arcs, as resolver.limits.feasible_arcs builds them."""
        coef = self._functions(branch)
        windows = self.arm.limit_windows(self.margin)
        sets = joint_sets(self.arm, coef, branch.config, windows)
        branch.arcs = ArcSet.from_normalized(intersect_intervals(sets))

    def level_arcs(self, value: float) -> ArcSet:
        """The α (rad) where some configuration is within its limits and its L∞ distance (and
        so its L2 distance) may be below ``value``: the union of the level sets."""
        out = ArcSet.empty()
        for branch in self.branches:
            if branch.bound < value:
                out = out | ArcSet.from_normalized(self._nearer(branch, value, None))
        return out

    def limit_arcs(self) -> ArcSet:
        """The α (rad) that some configuration's joint limits allow."""
        allowed = ArcSet.empty()
        for branch in self.branches:
            if branch.arcs is None:
                self._prepare(branch)
            allowed = allowed | branch.arcs
        return allowed

    def _nearer(self, branch: _Branch, value: float, free: ArcSet | None) -> list:
        """The α (intervals) of the branch where every joint is within its limits and, for
        each joint measured by a plain difference, within value / w_j (rad) of the seed (∩
        free): the only α where the L∞ distance can be below ``value``, a closed-form level
        set like the limit arcs themselves. L2 ≥ L∞, so it also holds every α where the L2
        distance is below ``value``."""
        coef = self._functions(branch)
        m = self.m
        # A hair wider than the level set, so that round-off never drops an α that ties.
        radius = [value / w * (1.0 + 1e-12) + 1e-12 for w in m.weights]
        windows = self.arm.limit_windows(self.margin).within(m.seed, radius, self.plain)
        intervals = intersect_intervals(joint_sets(self.arm, coef, branch.config, windows))
        if free is not None and intervals:
            intervals = intersect_intervals([intervals, free.intervals])
        return intervals

    def search(self, free: ArcSet | None):
        """The best (branch, α, distance) over the arcs (∩ free), or None if all are empty.

        Once a distance is found, a later configuration is searched only within its level set
        at that distance (:meth:`_nearer`), and skipped when that is empty."""
        best = None
        for branch in self.branches:
            if best is not None and branch.bound >= best[2]:
                break  # sorted by bound: no later configuration can do better
            if best is None:
                if branch.arcs is None:
                    self._prepare(branch)
                intervals = (branch.arcs if free is None else branch.arcs & free).intervals
            else:
                intervals = self._nearer(branch, best[2], free)
                if intervals and self.m.kind == "l2":
                    # The L2 minimiser samples the whole arcs, as without the level set.
                    if branch.arcs is None:
                        self._prepare(branch)
                    intervals = (branch.arcs if free is None else branch.arcs & free).intervals
            if not intervals:
                continue
            found = _minimise_on(self.m, branch, intervals)
            if found is not None and (best is None or found[1] < best[2]):
                best = (branch, found[0], found[1])
        return best


_PLUS = Config(1, 1, 1)


def _angle_span(num: tuple, den: tuple) -> tuple[float, float] | None:
    """The values of atan2(N(α), D(α)) over every α as an arc (start, width) of width < π, or
    None when they cover the whole turn (the ellipse (D, N)(α) encloses the origin).

    (D, N)(α) = C + U cos α + V sin α; its polar angle is stationary where
    (C + U cos α + V sin α) × (V cos α − U sin α) = 0, i.e.
    −(C×U) sin α + (C×V) cos α + U×V = 0: a sinusoid with closed-form roots.
    """
    (na, nb, nc), (da, db, dc) = num, den
    cu = dc * nb - nc * db
    cv = dc * na - nc * da
    uv = db * na - nb * da
    r = math.hypot(cu, cv)
    if r <= 1e-12 * (1.0 + abs(uv)) or abs(uv) >= r * (1.0 - 1e-12):
        return None  # no two distinct stationary angles: the origin is inside (or on) it
    phi = math.atan2(-cu, cv)
    half = math.acos(-uv / r)
    ends = []
    for alpha in (phi + half, phi - half):
        s, c = math.sin(alpha), math.cos(alpha)
        ends.append(math.atan2(na * s + nb * c + nc, da * s + db * c + dc))
    s, c = math.sin(phi), math.cos(phi)  # between the roots: a point inside the span
    inner = math.atan2(na * s + nb * c + nc, da * s + db * c + dc)
    start, end = ends
    width = (end - start) % _sd.TWO_PI
    if (inner - start) % _sd.TWO_PI > width:
        start, width = end, _sd.TWO_PI - width
    if width >= PI - 1e-9:
        return None  # not a proper outside view: be safe
    return start - 1e-12, width + 2e-12


def _span_distance(span, turned: bool, seed: float, lo: float, hi: float) -> float:
    """Plain distance from the seed value to the joint values that an arc of angles (start,
    width), turned by π if ``turned``, leaves within the limits [lo, hi]: the arc's points in
    (−π, π] cut to the limits (inf when none is within them)."""
    start, width = span
    if turned:
        start += PI
    start = math.remainder(start, _sd.TWO_PI)
    end = start + width
    pieces = [(start, end)] if end <= PI else [(start, PI), (-PI, end - _sd.TWO_PI)]
    best = math.inf
    for a, b in pieces:
        a, b = max(a, lo), min(b, hi)
        if a <= b:
            best = min(best, max(a - seed, seed - b, 0.0))
    return best


def _joint_lows(m: _sd.Metric, q4: dict, cosines: dict) -> list[tuple[float, float]]:
    """Per-joint lower bounds on the moves (rad) over every α: per joint, the bound for its
    configuration flag False and True (joints 2 and 6: shoulder and wrist sign negative; joint
    4: elbow sign negative; the tangent joints get their limits' bound for both).

    Every joint lies within its limits less the margin; joint 4 is constant (its value per
    elbow sign); joints 2 and 6 are σ acos(C) with C within c ± hypot(a, b), and C does not
    depend on the elbow sign. Joints whose limits exceed ±π get 0 (any winding may be near).
    """
    s, lo, hi, wide = m.seed, m.lo, m.hi, m.wide
    out = []
    for j in range(7):
        low = 0.0 if j in wide else max(lo[j] - s[j], s[j] - hi[j], 0.0)
        out.append((low, low))
    for j in (1, 5):
        if j in wide:
            continue
        a, b, c = cosines[j]
        r = math.hypot(a, b)
        near = math.acos(max(-1.0, min(1.0, c + r)))
        far = math.acos(max(-1.0, min(1.0, c - r)))  # |C| may pass 1 by round-off
        low = out[j][0]
        out[j] = (max(low, near - s[j], s[j] - far), max(low, -far - s[j], s[j] + near))
    fours = []
    for elbow in (1, -1):
        value = q4[elbow]
        value = value + _sd.TWO_PI if value <= -PI else value
        if 3 in wide:
            d4 = _sd.joint_offsets(m, [0.0, 0.0, 0.0, value, 0.0, 0.0, 0.0])[3]
            fours.append(math.inf if math.isnan(d4) else abs(d4))
        else:
            fours.append(abs(value - s[3]))
    out[3] = (fours[0], fours[1])
    return out


def _minimise_on(m: _sd.Metric, branch: _Branch, intervals) -> tuple[float, float] | None:
    """(α, distance) minimising the seed metric over intervals of α for one configuration."""
    if m.kind == "linf":
        found = minimise_linf(m, branch.fn, intervals)
        return None if found is None else (found[0], max(found[1], branch.const))
    found = minimise_sampled(m, branch.fn, intervals)
    return None if found is None else (found[0], math.sqrt(found[1] + branch.const))


# ---------------------------------------------------------------- reasons


def limit_reason(arm: Arm, T, configs: list[Config], margin: float) -> str:
    """Why no α of the configurations keeps every joint within its limits less ``margin``
    (rad) at TCP pose T (4, 4), per configuration, in ``arm``'s joint values and limits."""
    parts = []
    for cfg in sorted(configs, key=lambda c: c.index):
        reason = arm.joint_arcs(T, cfg, margin).reason or "no feasible α"
        parts.append(f"config {cfg.index}: {reason}")
    which = "no configuration" if len(configs) > 1 else f"config {configs[0].index}"
    return (
        f"T: {which} keeps every joint within its limits less the margin {margin:g} rad "
        f"at any α: " + "; ".join(parts)
    )


def _free(arm: Arm, T, scene, clearance: float):
    """The scene's certified free arcs at T, and its per-obstacle details when it gives them
    (``obstacle_arcs`` costs the same as ``free_arcs`` and also names the obstacles)."""
    details = getattr(scene, "obstacle_arcs", None)
    if details is not None:
        result = details(arm, T, clearance)
        return result.free, result
    return scene.free_arcs(arm, T, None, margin=clearance), None


class _Blocked(NamedTuple):
    """What :func:`obstacle_reason` reads of the certificates of :func:`_search_lazily`."""

    fixed_collision: str
    blockers: tuple[str, ...]


def _search_lazily(arm: Arm, T, scene, clearance: float, pose: _Pose):
    """(best, free, details) with a scene that certifies given arcs (``pose_view``): the
    nearest candidates first.

    The answer without obstacles, at distance d, bounds it from below. First only the level
    sets at ``TRIAL_SCALE·d + TRIAL_PAD`` are certified (every α outside them is farther); if
    the best free α there is no farther than that, it is the answer. Otherwise the rest of the
    joint-limit arcs is certified too and searched with the first part.
    """
    plain = pose.search(None)
    if plain is None:
        return None, None, None  # the joint limits leave nothing: no obstacle to ask about
    view = scene.pose_view(arm, T)
    radius = TRIAL_SCALE * plain[2] + TRIAL_PAD
    first = view.free_within(clearance, pose.level_arcs(radius))
    if first.fixed_collision:
        return None, first.free, first
    if plain[1] in first.free:
        return plain, first.free, first  # the obstacles leave the answer without them
    best = pose.search(first.free)
    if best is not None and best[2] <= radius:
        return best, first.free, first
    rest = view.free_within(clearance, pose.limit_arcs() - pose.level_arcs(radius))
    free = first.free | rest.free
    blockers = first.blockers + tuple(n for n in rest.blockers if n not in first.blockers)
    return pose.search(free), free, _Blocked("", blockers)


def obstacle_reason(arm: Arm, T, details, branches, clearance: float) -> str:
    """Why no α within the joint limits is free: the obstacles forbidding those arcs."""
    allowed = ArcSet.empty()
    for b in branches:
        arcs = b if isinstance(b, ArcSet) else b.arcs
        if arcs is not None:
            allowed = allowed | arcs
    head = (
        f"T: every α within the joint limits ({allowed}) comes closer than the obstacle margin "
        f"{clearance:g} m to an obstacle"
    )
    if details is None:
        return head
    if details.fixed_collision:
        return f"{head}: {details.fixed_collision}"
    names = getattr(details, "blockers", None)  # found too close within the limit arcs
    if names is None:
        names = [
            n for n, forbidden in details.forbidden_by.items() if not (forbidden & allowed).is_empty
        ]
    return f"{head}: blocked by {', '.join(names) if names else 'the certified free arcs'}"
