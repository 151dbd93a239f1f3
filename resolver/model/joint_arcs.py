"""The exact arcs of α that joint limits allow.

Every joint is a closed-form function of α (:mod:`resolver.model.joint_functions`). Each limit
is then the sign of one sinusoid, and the α where a sinusoid is ≥ 0 is one arc with
closed-form ends (``a sin α + b cos α = r cos(α − φ)``):

- tangent joint, window [lo, hi] of width ≤ π: q is inside exactly when the direction (D, N)
  is left of the direction lo and right of hi, i.e. ``N cos lo − D sin lo ≥ 0`` and
  ``N cos hi − D sin hi ≤ 0``; for a wider window, when either holds. A singular α, where
  N = D = 0 and q jumps by π, is an end of both arcs.
- cosine joint: σ acos(C) in the window ⇔ C between the cosines of the window's ends, after the
  window is reflected for σ = −1 and cut to [0, π].

So the feasible set is an intersection of arcs whose ends are the roots of
``a sin α + b cos α + c = 0``, computed with one atan2 and one acos each: no sampling.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import InvalidInput
from ..validate import finite_number
from .arcs import ArcSet
from .circle import flange_rows, model_circle
from .config import Config, as_config
from .geometry import ArmModel
from .interval_rows import (
    Rows,
    full_rows,
    intersect_rows,
    mask_rows,
    nonnegative_rows,
    row_lists,
    union_rows,
)
from .joint_functions import (
    JointFunctions,
    PathFunctions,
    branch_coefficients,
    functions_from_coefficients,
    path_functions,
    pose_frame,
    sinusoids,
)
from .mounting import model_array

TWO_PI = 2.0 * math.pi
COSINE_JOINTS = (1, 5)
TANGENT_JOINTS = (0, 2, 4, 6)
"""Joints of the form atan2(N(α), D(α)); the cosine joints are σ acos(C(α)), joint 4 is fixed."""


class JointArcs:
    """The α that joint limits allow for one pose and configuration, joint by joint.

    Attributes:
        arcs: α (rad) keeping every joint within its limits (less the margin).
        per_joint: seven sets, the α allowed by each joint alone (built on first access when
            they come from :func:`joint_arcs_along`, where most are never asked for).
        reason: '' when ``arcs`` is not empty, else which joint or joints leave nothing.
    """

    __slots__ = ("_per_joint", "arcs", "reason")

    def __init__(self, arcs: ArcSet, per_joint: tuple[ArcSet, ...] | _RowSets, reason: str):
        self.arcs = arcs
        self.reason = reason
        self._per_joint = per_joint

    @property
    def per_joint(self) -> tuple[ArcSet, ...]:
        if isinstance(self._per_joint, _RowSets):
            self._per_joint = self._per_joint.arc_sets()
        return self._per_joint

    def __repr__(self) -> str:
        return (
            f"JointArcs(arcs={self.arcs!r}, per_joint={self.per_joint!r}, reason={self.reason!r})"
        )


class _RowSets:
    """Pose k's seven per-joint sets inside the interval rows of a whole path."""

    __slots__ = ("k", "sets")

    def __init__(self, sets: list[Rows], k: int) -> None:
        self.sets = sets
        self.k = k

    def arc_sets(self) -> tuple[ArcSet, ...]:
        k = self.k
        return tuple(ArcSet.from_normalized(row_lists((lo[k : k + 1], hi[k : k + 1]))[0])
                     for lo, hi in self.sets)  # fmt: skip


def _limit_window(arm: ArmModel, margin: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per joint: the lowest allowed value, the window's width and whether it is the full turn."""
    # The arcs are computed on model joint values: the user's window moved by the offsets.
    lo = model_array(arm.geometry, arm.lower) + margin
    width = arm.upper - arm.lower - 2.0 * margin
    return lo, width, width >= TWO_PI


# ---------------------------------------------------------------- arcs in plain floats
# Intervals are lists of (lo, hi) within [−π, π], sorted and disjoint, as ArcSet.intervals.

_FULL = [(-math.pi, math.pi)]
_TOL = ArcSet.TOL


def _centred(phi: float, half: float) -> list[tuple[float, float]]:
    """Intervals of the arc [φ − half, φ + half], 0 < half < π."""
    lo = (phi - half + math.pi) % TWO_PI - math.pi
    hi = lo + 2.0 * half
    if hi <= math.pi:
        return [(lo, hi)]
    return [(-math.pi, hi - TWO_PI), (lo, math.pi)]


def _nonnegative(a: float, b: float, c: float) -> list[tuple[float, float]]:
    """Intervals where ``a sin α + b cos α + c ≥ 0``."""
    r = math.hypot(a, b)
    if r <= 1e-15 + 1e-12 * abs(c):
        return _FULL if c >= 0.0 else []
    ratio = -c / r
    if ratio <= -1.0:
        return _FULL
    if ratio >= 1.0:
        return []
    return _centred(math.atan2(a, b), math.acos(ratio))


def intersect_intervals(sets: list[list[tuple[float, float]]]) -> list[tuple[float, float]]:
    """Intersection of interval lists, by a sweep over their ends (each list is disjoint)."""
    need = len(sets)
    events = []
    for intervals in sets:
        if not intervals:
            return []
        for lo, hi in intervals:
            events.append((lo, 0))
            events.append((hi, 1))
    events.sort()  # at equal angles starts come first: closed arcs that touch do meet
    out = []
    depth = 0
    start = 0.0
    for x, kind in events:
        if kind == 0:
            depth += 1
            if depth == need:
                start = x
        else:
            if depth == need and x - start > _TOL:
                if out and start - out[-1][1] <= _TOL:
                    out[-1] = (out[-1][0], x)
                else:
                    out.append((start, x))
            depth -= 1
    return out


def _union(a: list[tuple[float, float]], b: list[tuple[float, float]]) -> list[tuple[float, float]]:
    out: list[tuple[float, float]] = []
    for lo, hi in sorted(a + b):
        if out and lo - out[-1][1] <= _TOL:
            if hi > out[-1][1]:
                out[-1] = (out[-1][0], hi)
        else:
            out.append((lo, hi))
    return out


def _tangent_set(num, den, lo: float, width: float) -> list[tuple[float, float]]:
    """α with atan2(N, D) in the window [lo, lo + width] (mod 2π), width < 2π."""
    cl, sl = math.cos(lo), math.sin(lo)
    hi = lo + width
    ch, sh = math.cos(hi), math.sin(hi)
    left_of_lo = _nonnegative(
        num[0] * cl - den[0] * sl, num[1] * cl - den[1] * sl, num[2] * cl - den[2] * sl
    )
    right_of_hi = _nonnegative(
        den[0] * sh - num[0] * ch, den[1] * sh - num[1] * ch, den[2] * sh - num[2] * ch
    )
    if width <= math.pi:
        return intersect_intervals([left_of_lo, right_of_hi])
    return _union(left_of_lo, right_of_hi)


def _cosine_set(arg, bands: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """α with acos(C) in one of the bands [θa, θb] ⊂ [0, π]."""
    out: list[tuple[float, float]] = []
    a, b, c = arg
    for theta_lo, theta_hi in bands:
        parts = []
        if theta_hi < math.pi:
            parts.append(_nonnegative(a, b, c - math.cos(theta_hi)))
        if theta_lo > 0.0:
            parts.append(_nonnegative(-a, -b, math.cos(theta_lo) - c))
        band = intersect_intervals(parts) if parts else _FULL
        out = _union(out, band) if out else band
    return out


class LimitWindows:
    """The joint windows of an arm at one margin, prepared for the per-joint sets.

    ``bands[j][σ]`` lists the ranges of acos(C) in [0, π] for the cosine joints j = 1, 5 with
    configuration sign σ; the window is reflected for σ = −1.
    """

    def __init__(self, arm: ArmModel, margin: float) -> None:
        lo, width, full = _limit_window(arm, margin)
        self.lo = lo.tolist()
        self.width = width.tolist()
        self.full = full.tolist()
        self.empty = [w < 0.0 for w in self.width]
        half_turn = ArcSet([(0.0, math.pi)])
        self.bands = {}
        for j in COSINE_JOINTS:
            hi = self.lo[j] + self.width[j]
            if self.full[j] or self.empty[j]:
                self.bands[j] = {1: [(0.0, math.pi)], -1: [(0.0, math.pi)]}
                continue
            self.bands[j] = {
                1: (ArcSet([(self.lo[j], hi)]) & half_turn).intervals,
                -1: (ArcSet([(-hi, -self.lo[j])]) & half_turn).intervals,
            }

    def within(self, centre: list[float], radius: list[float], joints) -> LimitWindows:
        """These windows cut, for each joint j in ``joints``, to [centre_j − radius_j,
        centre_j + radius_j] (rad): the seed ball of a distance bound. Only for joints whose
        windows lie within [−π, π] (no winding), so the cut window is one plain interval; the
        other joints keep their windows. The per-joint sets of the result are the α where the
        joint is both within its limits and within radius_j of centre_j."""
        out = LimitWindows.__new__(LimitWindows)  # the windows copied, then cut
        out.lo, out.width, out.full = self.lo[:], self.width[:], self.full[:]
        out.empty, out.bands = self.empty[:], dict(self.bands)
        for j in joints:
            lo = max(self.lo[j], centre[j] - radius[j])
            hi = min(self.lo[j] + self.width[j], centre[j] + radius[j])
            out.lo[j], out.width[j], out.full[j], out.empty[j] = lo, hi - lo, False, hi < lo
            if j in COSINE_JOINTS:
                # acos(C) within [lo, hi] for σ = +1, within [−hi, −lo] for σ = −1, cut to [0, π].
                plus, minus = (max(lo, 0.0), hi), (max(-hi, 0.0), -lo)
                out.bands[j] = {
                    1: [plus] if plus[0] <= plus[1] else [],
                    -1: [minus] if minus[0] <= minus[1] else [],
                }
        return out


def joint_sets(arm: ArmModel, coef, config: Config, windows: LimitWindows) -> list:
    """The seven per-joint interval lists of one configuration."""
    tangent, cosine, q4 = sinusoids(arm, coef, config)
    sets = []
    for j in range(7):
        if windows.empty[j]:
            sets.append([])
        elif windows.full[j]:
            sets.append(_FULL)
        elif j == 3:
            inside = (q4 - windows.lo[3]) % TWO_PI <= windows.width[3]
            sets.append(_FULL if inside else [])
        elif j in tangent:
            num, den = tangent[j]
            sets.append(_tangent_set(num, den, windows.lo[j], windows.width[j]))
        else:
            arg, sigma = cosine[j]
            sets.append(_cosine_set(arg, windows.bands[j][sigma]))
    return sets


def feasible_arcs(
    arm: ArmModel,
    T: np.ndarray,
    cfg: Config | int = 0,
    margin: float = 0.0,
    e1: np.ndarray | None = None,
) -> ArcSet:
    """The α (rad) at which configuration cfg reaches T with every joint in
    ``[lower + margin, upper − margin]`` (any winding, for limits wider than ±π).

    ``e1`` optionally measures α from another reference than the arm's (a unit vector normal
    to the shoulder-wrist axis, such as a transported one).

    Raises:
        Unreachable: the pose is out of reach.
        InvalidInput: a malformed pose, configuration or margin.
    """
    config = cfg if type(cfg) is Config else as_config(cfg)
    windows = arm.limit_windows(check_margin(margin))
    rows, geometry, e1, e2 = pose_frame(arm, T, e1)
    coef = branch_coefficients(arm, rows, geometry, e1, e2, arm.geometry.signs[3] * config.elbow)
    return ArcSet.from_normalized(intersect_intervals(joint_sets(arm, coef, config, windows)))


def feasible_arcs_all(arm: ArmModel, T: np.ndarray, margin: float = 0.0) -> list[ArcSet]:
    """:func:`feasible_arcs` for all 8 configurations, in index order, sharing the work."""
    windows = arm.limit_windows(check_margin(margin))
    rows, geometry, e1, e2 = pose_frame(arm, T)
    sg3 = arm.geometry.signs[3]
    coef = {el: branch_coefficients(arm, rows, geometry, e1, e2, sg3 * el) for el in (1, -1)}
    # Joint sets depend on one or two branch signs each, so 14 distinct sets serve all 8.
    cache: dict = {}
    out = []
    for config in Config.all():
        key = config.elbow
        if (key, config.shoulder, config.wrist) not in cache:
            cache[key, config.shoulder, config.wrist] = joint_sets(arm, coef[key], config, windows)
        out.append(
            ArcSet.from_normalized(intersect_intervals(cache[key, config.shoulder, config.wrist]))
        )
    return out


def joint_arcs(
    arm: ArmModel,
    T: np.ndarray,
    cfg: Config | int = 0,
    margin: float = 0.0,
    e1: np.ndarray | None = None,
) -> JointArcs:
    """Per-joint breakdown of :func:`feasible_arcs`, with a reason when nothing is feasible."""
    config = as_config(cfg)
    windows = arm.limit_windows(check_margin(margin))
    rows, geometry, e1, e2 = pose_frame(arm, T, e1)
    coef = branch_coefficients(arm, rows, geometry, e1, e2, arm.geometry.signs[3] * config.elbow)
    sets = joint_sets(arm, coef, config, windows)
    per_joint = tuple(ArcSet.from_normalized(s) for s in sets)
    arcs = ArcSet.from_normalized(intersect_intervals(sets))
    reason = ""
    if arcs.is_empty:
        functions = functions_from_coefficients(arm, coef, config)
        reason = _reason(arm, functions, list(per_joint), margin)
    return JointArcs(arcs=arcs, per_joint=per_joint, reason=reason)


def joint_arcs_along(
    arm: ArmModel,
    poses: np.ndarray,
    cfg: Config | int = 0,
    margin: float = 0.0,
    e1: np.ndarray | None = None,
    functions: PathFunctions | None = None,
) -> list[JointArcs]:
    """:func:`joint_arcs` at each of N TCP poses (N, 4, 4), α measured from ``e1`` (N, 3) or
    the arm's reference: the sinusoids, their arcs and the intersections are computed for all
    poses at once (:mod:`resolver.model.interval_rows`); each pose's per-joint sets are made
    into ArcSets only when asked for. ``functions``: the poses' q(α) in that reference and
    configuration, when the caller has them already.

    Raises:
        Unreachable: naming the first pose out of reach.
        InvalidInput: a malformed configuration or margin.
    """
    config = as_config(cfg)
    margin = check_margin(margin)
    windows = arm.limit_windows(margin)
    if functions is None:
        functions = path_functions(arm, poses, config, e1)
    N = functions.q4.size
    sets: list[Rows] = []  # per joint, the interval rows of the N poses
    for j in range(7):
        if windows.empty[j] or windows.full[j]:
            sets.append(mask_rows(np.full(N, not windows.empty[j])))
        elif j == 3:
            sets.append(mask_rows((functions.q4 - windows.lo[3]) % TWO_PI <= windows.width[3]))
        elif j in TANGENT_JOINTS:
            i = TANGENT_JOINTS.index(j)
            num, den = functions.tangent[:, 2 * i], functions.tangent[:, 2 * i + 1]
            lo, width = windows.lo[j], windows.width[j]
            hi = lo + width
            # As _tangent_set: atan2(N, D) is past lo and short of hi.
            left = nonnegative_rows(num * math.cos(lo) - den * math.sin(lo))
            right = nonnegative_rows(den * math.sin(hi) - num * math.cos(hi))
            sets.append(
                intersect_rows(left, right) if width <= math.pi else union_rows(left, right)
            )
        else:
            # As _cosine_set: acos(C) in one of the joint's bands.
            arg = functions.cosine[:, COSINE_JOINTS.index(j)]
            sigma = config.shoulder if j == 1 else config.wrist
            joint: Rows | None = None
            for theta_lo, theta_hi in windows.bands[j][sigma]:
                band = full_rows(N)
                if theta_hi < math.pi:
                    band = nonnegative_rows(arg - np.array([0.0, 0.0, math.cos(theta_hi)]))
                if theta_lo > 0.0:
                    below = nonnegative_rows(np.array([0.0, 0.0, math.cos(theta_lo)]) - arg)
                    band = below if theta_hi >= math.pi else intersect_rows(band, below)
                joint = band if joint is None else union_rows(joint, band)
            sets.append(joint)
    feasible = sets[0]
    for joint_rows in sets[1:]:
        feasible = intersect_rows(feasible, joint_rows)
    out: list[JointArcs] = []
    for k, arcs in enumerate(row_lists(feasible)):
        if not arcs:  # rare: the single-pose routine words the reason
            reference = None if e1 is None else e1[k]
            out.append(joint_arcs(arm, poses[k], config, margin, e1=reference))
            continue
        out.append(JointArcs(ArcSet.from_normalized(arcs), _RowSets(sets, k), ""))
    return out


def check_margin(margin: object) -> float:
    return finite_number(margin, "margin", "a finite joint margin ≥ 0 rad", minimum=0.0)


def _reason(
    arm: ArmModel, functions: JointFunctions, per_joint: list[ArcSet], margin: float
) -> str:
    """Name the joint(s) that leave no feasible α."""
    lo_deg = np.degrees(arm.lower + margin)
    hi_deg = np.degrees(arm.upper - margin)
    empty = [j for j, s in enumerate(per_joint) if s.is_empty]
    if empty:
        parts = []
        samples = functions.q(np.linspace(-math.pi, math.pi, 721))
        for j in empty:
            if j == 3:
                parts.append(
                    f"joint 4 needs {math.degrees(float(functions.q(0.0)[3])):.1f}°, "
                    f"limits [{lo_deg[3]:.1f}°, {hi_deg[3]:.1f}°]"
                )
            else:
                values = np.degrees(samples[:, j])
                parts.append(
                    f"joint {j + 1} stays within [{values.min():.1f}°, {values.max():.1f}°] for "
                    f"every α, limits [{lo_deg[j]:.1f}°, {hi_deg[j]:.1f}°]"
                )
        return "; ".join(parts)
    for i in range(7):
        for j in range(i + 1, 7):
            if (per_joint[i] & per_joint[j]).is_empty:
                return f"joint {i + 1} and joint {j + 1} leave no common arc"
    return "the joints' allowed arcs have no common α"


def seed_wrist_forbidden_arc(arm: ArmModel, T: np.ndarray, limit: float = math.pi / 2) -> ArcSet:
    """The seed paper's construction (eqs. 20-25) of the α that break |q6| ≤ limit.

    With the shoulder-wrist axis n, the hand direction h at angle φ to it (eq. 22), κ the
    direction of h projected on the circle's plane and c = L − a the distance from the circle's
    centre to the wrist (eq. 24), the forearm is f = (c·n − R·w(α)) / d_ew and

        f·h = (c cos φ − R sin φ cos(α − κ)) / d_ew.

    |q6| ≤ π/2 means f·h ≥ 0, i.e. R cos(α − κ) ≤ h_r = c·tan ψ with ψ = π/2 − φ (eqs. 23, 25),
    so α in [κ − δ, κ + δ], δ = acos(h_r / R) (eq. 21), is forbidden. For a tighter limit,
    h_r = (c cos φ − d_ew cos(limit)) / sin φ.

    Returns:
        The forbidden α: the arc [κ − δ, κ + δ], the full circle or the empty set.
    """
    if not 0.0 < limit <= math.pi / 2:
        raise InvalidInput(f"limit: the construction needs 0 < limit ≤ π/2 rad, got {limit}")
    circle = model_circle(arm, T)  # in the model frame, as the flange rows
    rows = flange_rows(arm, T)
    hand = np.array([rows[2], rows[6], rows[10]])
    cos_phi = float(np.clip(hand @ circle.axis, -1.0, 1.0))
    sin_phi = math.sqrt(1.0 - cos_phi * cos_phi)
    kappa = math.atan2(float(hand @ circle.e2), float(hand @ circle.e1))
    c = circle.distance - float((circle.center - circle.shoulder) @ circle.axis)
    R = circle.radius
    if sin_phi < 1e-15 or R < 1e-15:
        # The forearm-hand angle does not depend on α.
        angle = math.acos(max(-1.0, min(1.0, c * cos_phi / arm.d_ew)))
        return ArcSet.full() if angle > limit else ArcSet.empty()
    if limit == math.pi / 2:
        psi = math.pi / 2 - math.acos(cos_phi)
        h_r = c * math.tan(psi)
    else:
        h_r = (c * cos_phi - arm.d_ew * math.cos(limit)) / sin_phi
    if h_r >= R:
        return ArcSet.empty()
    if h_r <= -R:
        return ArcSet.full()
    delta = math.acos(h_r / R)
    return ArcSet([(kappa - delta, kappa + delta)])
