"""The exact minimum clearance per waypoint to one expensive obstacle (a mesh, a cloud), with the
link queries that cannot be that minimum skipped.

Along a path each link is a segment whose ends move from waypoint to waypoint; every point of
it moves no more than the farther end, and a distance to a fixed set changes no faster than the
point that moves, so a link's clearance at waypoint k is at least its exact value at waypoint j
less the ends' travel between them. With the obstacle's bounding sphere as a first bound, each
waypoint queries its likeliest nearest link, every :data:`SEED_STRIDE`-th waypoint also the
others, and the rest only where their bound does not already exceed the waypoint's minimum so
far. Only positive bounds skip a query, so a collision is never hidden and its depth is never
taken from a bound.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .distance import segment_point_distance

SEED_STRIDE = 8
"""Every how many waypoints each link is queried whatever its bound, to seed the path bounds."""

Query = Callable[[np.ndarray, np.ndarray], np.ndarray]
"""``(link index (M,), waypoint index (M,)) -> exact signed clearances (M,)`` in m."""


def path_minimum(
    p0: np.ndarray,
    p1: np.ndarray,
    radii: np.ndarray,
    sphere: tuple[np.ndarray, float],
    best: np.ndarray,
    query: Query,
) -> np.ndarray:
    """Per waypoint, min(best, the exact minimum clearance over the links), m.

    Args:
        p0, p1: (L, N, 3) each link's segment ends at each waypoint, base frame, m.
        radii: (L,) the links' capsule radii, m.
        sphere: the obstacle's bounding sphere, centre (3,) and radius, m.
        best: (N,) the minimum so far over other obstacles (inf where none), m.
        query: the exact clearances of (link, waypoint) rows.
    """
    L, N = p0.shape[:2]
    centre, rho = sphere
    bound = (
        segment_point_distance(
            p0.reshape(-1, 3), p1.reshape(-1, 3), np.broadcast_to(centre, (L * N, 3))
        ).reshape(L, N)
        - rho
        - radii[:, None]
    )
    value = np.full((L, N), np.nan)
    best = best.copy()
    waypoints = np.arange(N)

    def ask(link: np.ndarray, at: np.ndarray) -> None:
        if at.size:
            value[link, at] = query(link, at)
            np.minimum.at(best, at, value[link, at])

    ask(np.argmin(bound, axis=0), waypoints)
    seeds = waypoints[::SEED_STRIDE]
    link, at = np.nonzero(np.isnan(value[:, seeds]) & ~_settled(bound[:, seeds], best[seeds]))
    ask(link, seeds[at])
    bound = np.maximum(bound, _path_bounds(p0, p1, value))
    link, at = np.nonzero(np.isnan(value) & ~_settled(bound, best))
    ask(link, at)
    return best


def _settled(bound: np.ndarray, best: np.ndarray) -> np.ndarray:
    """Whether a positive lower bound already reaches the waypoint's minimum so far."""
    return (bound > 0.0) & (bound >= best)


def _path_bounds(p0: np.ndarray, p1: np.ndarray, value: np.ndarray) -> np.ndarray:
    """(L, N) lower bounds from the nearest queried waypoint on either side of each link's
    sequence, less the travel of the segment's ends in between (−inf with none)."""
    step = np.maximum(
        np.linalg.norm(np.diff(p0, axis=1), axis=2), np.linalg.norm(np.diff(p1, axis=1), axis=2)
    )
    travel = np.concatenate([np.zeros((p0.shape[0], 1)), np.cumsum(step, axis=1)], axis=1)
    known = ~np.isnan(value)
    out = np.full(value.shape, -np.inf)
    for link in range(value.shape[0]):
        at = np.flatnonzero(known[link])
        if not at.size:
            continue
        k = np.arange(value.shape[1])
        right = np.searchsorted(at, k)  # the first queried waypoint at or after k
        left = right - 1
        has_left, has_right = left >= 0, right < at.size
        j = at[np.maximum(left, 0)]
        from_left = value[link, j] - (travel[link] - travel[link, j])
        j = at[np.minimum(right, at.size - 1)]
        from_right = value[link, j] - (travel[link, j] - travel[link])
        out[link] = np.maximum(
            np.where(has_left, from_left, -np.inf), np.where(has_right, from_right, -np.inf)
        )
    return out
