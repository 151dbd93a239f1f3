"""Lazy obstacle certification: certify obstacle arcs only where the trajectory comes close.

Certifying every waypoint's obstacle arcs over the whole circle is most of a resolve's time
among obstacles, yet a smooth trajectory usually passes near an obstacle at few waypoints, and
moves little once they are certified. So a configuration is first solved on a partial map
(:class:`~resolver.path.feasibility.PartialMap`): its waypoints hold their joint-limit arcs
and, where certified so far, their obstacle arcs too, on the whole circle or inside a window
of α (such a waypoint then holds only the α of its window).

1. Solve on the partial map (no obstacle arcs at first) and measure the clearance at every
   waypoint, by FK of the joints; only a trajectory that keeps the margin (and the speed
   limits) goes on to the exact check, which reuses that clearance where its IK gives the
   same joints.
2. If it passed and no α lies on the edge of its window, the trajectory is valid for the
   whole problem (the check is the same) and a local optimum of it too: near it, the whole
   map differs from the partial one only where no obstacle arcs were certified, and there it
   only removes α, none of which the trajectory uses. Done.
3. If only the clearance failed, or α lies on window edges, certify more: the waypoints where
   the clearance came within ``LAZY_SLACK`` of the margin, with ``LAZY_SPREAD`` of their
   neighbours (the trajectory moves there once they are certified), get a window of
   ±``LAZY_WINDOW`` around the trajectory's α; those whose α lies on their window's edge get
   the whole circle. Go back to 1.
4. Anything else (no α, a broken corridor, a speed or solver failure), nothing new to certify,
   or ``LAZY_ROUNDS`` rounds spent: certify every waypoint and solve on the whole map.

Every verdict of infeasibility is therefore made on the whole map, worded as without the
lazy rounds. A result solved on a partial map carries the whole map as a
:class:`~resolver.path.feasibility.DeferredWaypoints`, certified if it is ever read.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace

import numpy as np

from .context import PathContext, PathFrame, deferred_map
from .feasibility import PartialMap
from .result import CHECK_TOL, Resolution

LAZY_ROUNDS = 3
"""Solves on a partial map before every waypoint is certified."""
LAZY_SLACK = 0.02
"""m: waypoints whose clearance came within this of the obstacle margin get certified."""
LAZY_SPREAD = 0.02
"""Each certified waypoint brings this fraction of the path's waypoints on either side (at
least ``LAZY_MIN_SPREAD``)."""
LAZY_MIN_SPREAD = 3
LAZY_WINDOW = 0.5
"""rad: half the width of the window of α certified around the trajectory at a waypoint.
Between rounds the trajectory moves by hundredths of a radian where it meets an obstacle;
a window took under half the samples of the whole circle on the battery."""
EDGE_TOL = 1e-7
"""rad: an α this close to its window's edge counts as stopped by it."""

Solve = Callable[[PartialMap | None], tuple[Resolution, PathContext]]
"""Solves one configuration on a partial map (None: the whole map)."""


def resolve_lazily(frame: PathFrame, solve: Solve) -> tuple[Resolution, PathContext]:
    """``solve`` on partial maps first, then on the whole map if they do not settle it (see the
    module docstring). Without obstacles this is one call of ``solve(None)``."""
    if frame.scene is None or not len(frame.scene):
        return solve(None)
    N = len(frame.poses)
    partial = PartialMap.none(N)
    spread = max(LAZY_MIN_SPREAD, math.ceil(LAZY_SPREAD * N))
    for _ in range(LAZY_ROUNDS):
        attempt, ctx = solve(partial)
        pressed = _on_window_edges(partial, attempt.alpha)
        if attempt.ok and not pressed.any():
            return replace(attempt, feasibility=deferred_map(frame, ctx.config)), ctx
        if not attempt.ok and not _only_clearance_failed(attempt):
            break
        close = np.zeros(N, dtype=bool)
        if not attempt.ok:
            close = attempt.clearance < frame.options.obstacle_margin + LAZY_SLACK
        partial = _widened(partial, _spread(close, spread), attempt.alpha, pressed)
        if partial is None:
            break
    return solve(None)


def _on_window_edges(partial: PartialMap, alpha: np.ndarray) -> np.ndarray:
    """(N,) the waypoints whose α (rad, transported reference) lies on (or past) an edge of a
    window the partial map confines it to: the window, not the problem, may be what stops it."""
    out = np.zeros(alpha.size, dtype=bool)
    if not partial.found or not np.isfinite(alpha).all():
        return out
    ks = np.fromiter(partial.found, dtype=np.int64)
    lo, hi = partial.windows[ks, 0], partial.windows[ks, 1]
    past_start = np.remainder(alpha[ks] - lo, 2.0 * math.pi)
    out[ks] = (past_start <= EDGE_TOL) | (past_start >= hi - lo - EDGE_TOL)
    return out


def _widened(
    partial: PartialMap, wanted: np.ndarray, alpha: np.ndarray, pressed: np.ndarray
) -> PartialMap | None:
    """The next round's partial map: a window around ``alpha`` (rad, transported reference)
    at the ``wanted`` waypoints without obstacle arcs, the whole circle at the ``pressed``
    ones; None when there is neither."""
    fresh = wanted & ~partial.windowed & ~partial.certified
    if not (fresh | pressed).any():
        return None
    windows = partial.windows.copy()
    windows[fresh, 0] = alpha[fresh] - LAZY_WINDOW
    windows[fresh, 1] = alpha[fresh] + LAZY_WINDOW
    return PartialMap(partial.certified | pressed, windows, partial.found)


def _only_clearance_failed(attempt: Resolution) -> bool:
    """Whether the exact check failed on clearance alone (a trajectory that keeps every
    other limit): the failure a partial map can mend by certifying more waypoints."""
    v = attempt.violations
    return (
        np.isfinite(attempt.q).all()
        and v.clearance > CHECK_TOL
        and max(v.fk, v.position, v.velocity, v.acceleration) <= CHECK_TOL
        and v.config_changes == 0
    )


def _spread(mask: np.ndarray, width: int) -> np.ndarray:
    """``mask`` widened by ``width`` entries on either side."""
    hits = np.flatnonzero(mask)
    change = np.zeros(mask.size + 1, dtype=int)
    np.add.at(change, np.maximum(hits - width, 0), 1)
    np.add.at(change, np.minimum(hits + width + 1, mask.size), -1)
    return np.cumsum(change[:-1]) > 0
