"""The corridor's shortcut over runs of single-arc waypoints against the plain dynamic program
over arcs, waypoint by waypoint, on random feasibility maps."""

from __future__ import annotations

import math

import numpy as np
import pytest

import resolver as rs
from resolver.path import corridor as corridors
from resolver.path import feasibility

TWO_PI = 2.0 * math.pi


def _wrap(a: float) -> float:
    return (a + math.pi) % TWO_PI - math.pi


def reference_corridor(fm: rs.FeasibilityMap, steps: np.ndarray, alpha_start: float | None):
    """The widest-bottleneck channel with the fewest hops, arc by arc at every waypoint:
    (lo, hi, bottleneck), or the index where no arc connects."""
    nodes = []
    for w in fm.waypoints:
        if w.arcs.is_full:
            nodes.append([(0.0, math.pi)])
            continue
        nodes.append(
            [
                (_wrap(lo + 0.5 * ((hi - lo) % TWO_PI)), 0.5 * ((hi - lo) % TWO_PI))
                for lo, hi in w.arcs.arcs
            ]
        )
    bad = (math.inf, -1.0)
    score = [(0, min(2 * h, TWO_PI)) for _, h in nodes[0]]
    if alpha_start is not None:
        score = [
            s if abs(_wrap(alpha_start - c)) <= h + 1e-9 else bad
            for s, (c, h) in zip(score, nodes[0], strict=True)
        ]
    back = [[-1] * len(nodes[0])]
    for k in range(1, len(nodes)):
        new_score, new_back = [], []
        for c, h in nodes[k]:
            best, arg = bad, -1
            for j, (cp, hp) in enumerate(nodes[k - 1]):
                if score[j][0] == math.inf:
                    continue
                gap = abs(_wrap(c - cp)) - h - hp
                if gap > steps[k - 1]:
                    continue
                value = (score[j][0] + (gap > 0.0), min(score[j][1], min(2 * h, TWO_PI)))
                if value[0] < best[0] or (value[0] == best[0] and value[1] > best[1]):
                    best, arg = value, j
            new_score.append(best)
            new_back.append(arg)
        if all(s == bad for s in new_score):
            return k
        score, back = new_score, [*back, new_back]
    j = min(range(len(score)), key=lambda i: (score[i][0], -score[i][1]))
    bottleneck = score[j][1]
    chosen = [0] * len(nodes)
    for k in range(len(nodes) - 1, -1, -1):
        chosen[k] = j
        j = back[k][j]
    lo, hi = np.empty(len(nodes)), np.empty(len(nodes))
    previous = alpha_start if alpha_start is not None else nodes[0][chosen[0]][0]
    for k, j in enumerate(chosen):
        c, h = nodes[k][j]
        c = previous if h >= math.pi else previous + _wrap(c - previous)
        lo[k], hi[k] = c - h, c + h
        previous = c
    return lo, hi, bottleneck


def random_map(rng: np.random.Generator, N: int) -> rs.FeasibilityMap:
    """Runs of waypoints with one drifting arc, broken by waypoints with two or three arcs
    and the occasional full circle."""
    waypoints = []
    centre = rng.uniform(-math.pi, math.pi)
    for _ in range(N):
        centre = _wrap(centre + rng.normal(0.0, 0.05))
        kind = rng.random()
        half = rng.uniform(0.05, 1.0)
        arcs = rs.ArcSet([(centre - half, centre + half)])
        if kind < 0.05:
            arcs = rs.ArcSet.full()
        elif kind > 0.75:
            # Other arcs beside the drifting one, some touching or across ±π.
            for _ in range(int(rng.integers(1, 3))):
                middle = rng.uniform(-math.pi, math.pi)
                width = rng.uniform(0.05, 0.8)
                arcs = arcs | rs.ArcSet([(middle - width, middle + width)])
        waypoints.append(feasibility.Waypoint(arcs, arcs, {}, ""))
    return rs.FeasibilityMap(rs.Config(), tuple(waypoints), np.zeros((N, 3)))


@pytest.mark.parametrize("seed", range(40))
def test_runs_of_single_arcs_give_the_arc_by_arc_corridor(seed):
    rng = np.random.default_rng(seed)
    N = int(rng.integers(3, 120))
    fm = random_map(rng, N)
    steps = rng.uniform(0.0, 0.3, N - 1)
    alpha_start = None
    if seed % 2:
        first = fm.waypoints[0].arcs
        lo, hi = first.arcs[0]
        alpha_start = _wrap(lo + 0.5 * ((hi - lo) % TWO_PI))
    if seed % 4 == 0:
        # A waypoint whose only arc lies across the circle: a break, often inside a run.
        m = N // 2
        lo, hi = fm.waypoints[max(m - 1, 0)].arcs.intervals[0]
        far = rs.ArcSet([(lo + math.pi + 0.8, lo + math.pi + 0.9)])
        waypoints = list(fm.waypoints)
        waypoints[m] = feasibility.Waypoint(far, far, {}, "")
        fm = rs.FeasibilityMap(fm.config, tuple(waypoints), fm.e1)
    expected = reference_corridor(fm, steps, alpha_start)
    if isinstance(expected, int):
        with pytest.raises(corridors.CorridorBreak) as info:
            corridors.find_corridor(fm, steps, alpha_start)
        assert info.value.index == expected
        return
    found = corridors.find_corridor(fm, steps, alpha_start)
    np.testing.assert_allclose(found.lo, expected[0], atol=1e-12)
    np.testing.assert_allclose(found.hi, expected[1], atol=1e-12)
    assert found.bottleneck == pytest.approx(expected[2], abs=1e-12)
