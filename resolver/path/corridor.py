"""The corridor: a channel of feasible α through the waypoints, within the joint speed limits.

The feasible arcs form channels over (waypoint, α). A dynamic program over arcs, where
consecutive arcs connect when the elbow could move between them within the joint speed limits,
picks the channel with the widest bottleneck.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..model.arcs import ArcSet
from ..model.arm import Arm
from ..model.circle import check_reach_along, flange_arrays
from ..model.kinematics import ARRAY_OPS, circle_geometry, reference_basis
from .feasibility import FeasibilityMap

TWO_PI = 2.0 * math.pi

# ---------------------------------------------------------------- corridor


@dataclass(frozen=True)
class Corridor:
    """The chosen channel: per waypoint the unwrapped interval [lo_k, hi_k] of α (rad)."""

    lo: np.ndarray
    hi: np.ndarray
    bottleneck: float


class CorridorBreak(Exception):
    """Internal: where no channel continues (waypoint index and a description)."""

    def __init__(self, index: int, message: str) -> None:
        super().__init__(message)
        self.index = index


def _arc_list(arcs: ArcSet) -> list[tuple[float, float]]:
    """True arcs as (centre, half-width); the full circle is (0, π)."""
    if arcs.is_full:
        return [(0.0, math.pi)]
    out = []
    for lo, hi in arcs.arcs:
        width = (hi - lo) % TWO_PI
        out.append((_wrap(lo + 0.5 * width), 0.5 * width))
    return out


def _wrap(a: float) -> float:
    return (a + math.pi) % TWO_PI - math.pi


def find_corridor(
    feasibility: FeasibilityMap, steps: np.ndarray, alpha_start: float | None
) -> Corridor:
    """The channel with the widest bottleneck, by dynamic programming over arcs.

    Args:
        steps: (N-1,) the largest α change the joint speed limits could allow between waypoints.
        alpha_start: if given, the channel must start in the arc containing it.

    Raises:
        CorridorBreak: no channel reaches the last waypoint.
    """
    nodes = [_arc_list(w.arcs) for w in feasibility.waypoints]
    if not nodes[0]:
        raise CorridorBreak(0, "no feasible α at waypoint 0")
    # Scores are (hops, bottleneck): fewest transitions between arcs that do not overlap
    # (each forces α across forbidden values within one step), then the widest bottleneck.
    hops = [0] * len(nodes[0])
    widths = [min(2 * h, TWO_PI) for _, h in nodes[0]]
    if alpha_start is not None:
        for j, (c, h) in enumerate(nodes[0]):
            if not abs(_wrap(alpha_start - c)) <= h + 1e-9:
                hops[j], widths[j] = math.inf, -1.0
        if all(h == math.inf for h in hops):
            raise CorridorBreak(
                0, f"the start α = {math.degrees(alpha_start):.2f}° is not feasible"
            )
    back: list[list[int]] = [[-1] * len(nodes[0])]
    single = np.array([len(n) == 1 for n in nodes])
    step_list = steps.tolist()
    k = 1
    while k < len(nodes):
        if single[k] and single[k - 1]:
            # A run of waypoints with one arc each: every transition is forced, so the run
            # adds its hops and narrows the bottleneck at once.
            end = k
            while end + 1 < len(nodes) and single[end + 1]:
                end += 1
            score = _run_score(nodes, steps, k, end, (hops[0], widths[0]))
            hops, widths = [score[0]], [score[1]]
            back += [[0]] * (end - k + 1)
            k = end + 1
            continue
        hops, widths, chosen_back = _advance(nodes[k - 1], nodes[k], hops, widths, step_list[k - 1])
        if chosen_back is None:
            raise CorridorBreak(k, f"no feasible arc at waypoint {k} connects to waypoint {k - 1}")
        back.append(chosen_back)
        k += 1
    score = list(zip(hops, widths, strict=True))
    # Backtrack from the best final arc, then unwrap the intervals along the channel.
    j = min(range(len(score)), key=lambda i: (score[i][0], -score[i][1]))
    bottleneck = score[j][1]
    chosen = [0] * len(nodes)
    for k in range(len(nodes) - 1, -1, -1):
        chosen[k] = j
        j = back[k][j]
    lo = np.empty(len(nodes))
    hi = np.empty(len(nodes))
    previous = alpha_start if alpha_start is not None else nodes[0][chosen[0]][0]
    for k, j in enumerate(chosen):
        c, h = nodes[k][j]
        # A full circle follows the previous α; an arc is unwrapped next to it.
        c = previous if h >= math.pi else previous + _wrap(c - previous)
        lo[k], hi[k] = c - h, c + h
        previous = c
    return Corridor(lo, hi, float(bottleneck))


def _advance(
    previous: list[tuple[float, float]],
    arcs: list[tuple[float, float]],
    hops: list[float],
    widths: list[float],
    step: float,
) -> tuple[list[float], list[float], list[int] | None]:
    """One step of the dynamic program of :func:`find_corridor`: each arc's best (hops,
    bottleneck) over the ``previous`` waypoint's arcs it can be reached from within ``step``
    (rad), with the first such arc that gives it; None for the arcs when none is reached."""
    new_hops, new_widths, new_back = [], [], []
    reached = False
    inf, pi, tau = math.inf, math.pi, TWO_PI
    for c, h in arcs:
        own = min(2 * h, tau)
        best_hops, best_width, arg = inf, -1.0, -1
        for j, (cp, hp) in enumerate(previous):
            count = hops[j]
            if count == inf:
                continue
            gap = abs((c - cp + pi) % tau - pi) - h - hp
            if gap > step:
                continue
            if gap > 0.0:
                count += 1
            width = widths[j]
            if own < width:
                width = own
            if count < best_hops or (count == best_hops and width > best_width):
                best_hops, best_width, arg = count, width, j
        reached = reached or arg >= 0
        new_hops.append(best_hops)
        new_widths.append(best_width)
        new_back.append(arg)
    return new_hops, new_widths, (new_back if reached else None)


def _run_score(
    nodes: list[list[tuple[float, float]]],
    steps: np.ndarray,
    first: int,
    last: int,
    score: tuple[float, float],
) -> tuple[float, float]:
    """The (hops, bottleneck) score at waypoint ``last`` after the forced transitions of
    waypoints ``first``..``last``, each with one arc, as the loop of :func:`find_corridor`
    would find it one waypoint at a time.

    Raises:
        CorridorBreak: at the first waypoint of the run that its predecessor cannot reach.
    """
    arcs = np.array([nodes[k][0] for k in range(first - 1, last + 1)])
    centre, half = arcs[:, 0], arcs[:, 1]
    turn = np.abs((np.diff(centre) + math.pi) % TWO_PI - math.pi)
    gap = turn - half[1:] - half[:-1]
    broken = np.flatnonzero(gap > steps[first - 1 : last])
    if broken.size:
        k = first + int(broken[0])
        raise CorridorBreak(k, f"no feasible arc at waypoint {k} connects to waypoint {k - 1}")
    hops, width = score
    narrowest = float(np.minimum(2.0 * half[1:], TWO_PI).min())
    return hops + int((gap > 0.0).sum()), min(width, narrowest)


PathGeometry = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]
"""Per waypoint: the axis n (N, 3), the fixed-reference basis e1, e2 (N, 3) and R (N,), m."""


def path_geometry(arm: Arm, P: np.ndarray, check: bool = False) -> PathGeometry:
    """The :data:`PathGeometry` of N poses (model frame); with ``check``,
    :class:`~resolver.errors.Unreachable` naming the first pose out of reach."""
    geometry = circle_geometry(ARRAY_OPS, arm.geometry.lengths, flange_arrays(arm, P))
    if check:
        check_reach_along(arm, geometry)
    e1, e2 = reference_basis(ARRAY_OPS, geometry[0], arm.geometry.reference, arm.geometry.fallback)
    return np.stack(geometry[0], -1), np.stack(e1, -1), np.stack(e2, -1), geometry[3]


def reference_offsets(
    arm: Arm, P: np.ndarray, e1: np.ndarray, geometry: PathGeometry | None = None
) -> np.ndarray:
    """Per waypoint, the angle of the transported e1 in the fixed reference basis, rad
    (``geometry``: the poses' own, when the caller has it)."""
    _, f1, f2, _ = path_geometry(arm, P) if geometry is None else geometry
    return np.arctan2((e1 * f2).sum(1), (e1 * f1).sum(1))


def max_alpha_steps(
    arm: Arm, P: np.ndarray, t: np.ndarray, geometry: PathGeometry | None = None
) -> np.ndarray:
    """An upper bound on how far α can move between waypoints within the joint speed limits
    (``geometry``: the poses' own, when the caller has it).

    The elbow moves R per radian of α and E = S + d_se u(q1, q2), so |du/dt| = R α̇ / d_se is
    at most |q̇1| + |q̇2|: α̇ ≤ (v1 + v2) d_se / R.
    """
    radii = (path_geometry(arm, P) if geometry is None else geometry)[3]
    R = np.maximum(np.minimum(radii[:-1], radii[1:]), 1e-9)
    return np.minimum(np.diff(t) * (arm.velocity[0] + arm.velocity[1]) * arm.d_se / R, math.pi)


def preference_targets(arm, P, e1, corridor, options):
    pref = options.preference
    if pref == "smooth":
        return 0.5 * (corridor.lo + corridor.hi)
    if pref == "elbow_up":
        # α of the highest elbow: the reference vector's direction in the transported basis,
        # both in the model frame (where path_geometry measures n).
        n = path_geometry(arm, P)[0]
        e2 = np.cross(n, e1)
        v = np.array(arm.geometry.reference)
        raw = np.arctan2(e2 @ v, e1 @ v)
    else:
        raw = np.full(len(P), float(pref))
    # Unwrap next to the corridor and clip into it.
    centre = 0.5 * (corridor.lo + corridor.hi)
    raw = centre + (raw - centre + math.pi) % TWO_PI - math.pi
    return np.clip(raw, corridor.lo, corridor.hi)


def initial_alpha(
    corridor: Corridor, targets: np.ndarray | None, alpha_start: float | None
) -> np.ndarray:
    """A start inside the corridor: the targets (or the corridor's middle) clamped into it or,
    from a given ``alpha_start``, that α held and clamped into each interval, so that no jump
    at waypoint 1 towards a far target breaks the speed limits there."""
    if alpha_start is not None:
        alpha = np.empty(corridor.lo.size)
        previous = alpha_start
        for k in range(alpha.size):
            alpha[k] = previous = min(max(previous, corridor.lo[k]), corridor.hi[k])
        return alpha
    wish = targets if targets is not None else 0.5 * (corridor.lo + corridor.hi)
    return np.clip(wish, corridor.lo, corridor.hi)


def corridor_around(feasibility: FeasibilityMap, alpha: np.ndarray) -> Corridor:
    """The channel of feasible arcs that holds a given α path (N,) (unwrapped, transported
    reference): at each waypoint the arc containing α_k, unwrapped next to it."""
    lo = np.empty(alpha.size)
    hi = np.empty(alpha.size)
    for k, (a, waypoint) in enumerate(zip(alpha, feasibility.waypoints, strict=True)):
        arcs = waypoint.arcs
        if arcs.is_full:
            lo[k], hi[k] = a - math.pi, a + math.pi
            continue
        start, end = arcs.arc_containing(_wrap(float(a)))
        width = (end - start) % TWO_PI
        below = (_wrap(float(a)) - start) % TWO_PI  # how far α lies past the arc's start
        if below > width:  # on an end within the arcs' tolerance
            below = 0.0 if below > 0.5 * (TWO_PI + width) else width
        lo[k], hi[k] = a - below, a - below + width
    bottleneck = float((hi - lo).min())
    return Corridor(lo, hi, bottleneck)
