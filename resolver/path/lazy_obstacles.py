"""Lazy obstacle certification: certify obstacle arcs only where the trajectory comes close.

Certifying every waypoint's obstacle arcs over the whole circle is most of a resolve's time
among obstacles, yet a smooth trajectory usually passes near an obstacle at few waypoints. So
a configuration is first solved on a relaxation, a map whose waypoints hold their joint-limit
arcs and, at the waypoints certified so far, their obstacle arcs too:

1. Solve on the relaxation (no obstacle arcs at first) and run the exact check, which measures
   the clearance at every waypoint from the joint values.
2. If it passed, the trajectory is valid for the whole problem (the check is the same), and a
   local optimum of it too: the whole map only removes α, and none the trajectory uses. Done.
3. If only the clearance failed, certify the waypoints where it came within ``LAZY_SLACK`` of
   the margin, with ``LAZY_SPREAD`` of their neighbours (the trajectory moves there once they
   are certified), and go back to 1.
4. Anything else (no α, a broken corridor, a speed or solver failure), no new waypoint to
   certify, or ``LAZY_ROUNDS`` rounds spent: certify every waypoint and solve on the whole map.

Every verdict of infeasibility is therefore made on the whole map, worded as without the
lazy rounds. A result solved on a relaxation carries the whole map as a
:class:`~resolver.path.feasibility.DeferredWaypoints`, certified if it is ever read.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace

import numpy as np

from .context import PathContext, PathFrame, deferred_map
from .result import CHECK_TOL, Resolution

LAZY_ROUNDS = 3
"""Solves on a relaxation before every waypoint is certified."""
LAZY_SLACK = 0.02
"""m: waypoints whose clearance came within this of the obstacle margin get certified."""
LAZY_SPREAD = 0.02
"""Each certified waypoint brings this fraction of the path's waypoints on either side (at
least ``LAZY_MIN_SPREAD``)."""
LAZY_MIN_SPREAD = 3

Solve = Callable[[np.ndarray | None], tuple[Resolution, PathContext]]
"""Solves one configuration on the map certified at a mask of waypoints (None: all)."""


def resolve_lazily(frame: PathFrame, solve: Solve) -> tuple[Resolution, PathContext]:
    """``solve`` on relaxations first, then on the whole map if they do not settle it (see the
    module docstring). Without obstacles this is one call of ``solve(None)``."""
    if frame.scene is None or not len(frame.scene):
        return solve(None)
    N = len(frame.poses)
    certified = np.zeros(N, dtype=bool)
    spread = max(LAZY_MIN_SPREAD, math.ceil(LAZY_SPREAD * N))
    for _ in range(LAZY_ROUNDS):
        attempt, ctx = solve(certified.copy())
        if attempt.ok:
            return replace(attempt, feasibility=deferred_map(frame, ctx.config)), ctx
        if not _only_clearance_failed(attempt):
            break
        close = attempt.clearance < frame.options.obstacle_margin + LAZY_SLACK
        wanted = _spread(close, spread)
        if not (wanted & ~certified).any():
            break
        certified |= wanted
    return solve(None)


def _only_clearance_failed(attempt: Resolution) -> bool:
    """Whether the exact check failed on clearance alone (a trajectory that keeps every
    other limit): the failure a relaxation can mend by certifying more waypoints."""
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
