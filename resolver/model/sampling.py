"""Uniform samples of the valid IK solutions of one pose (goal sampling for planners).

The valid set of a TCP pose is, per configuration, a union of arcs of α: the exact joint-limit
arcs (:meth:`resolver.Arm.feasible_arcs`) intersected with a scene's certified free arcs. The
samples are uniform over the disjoint union of those arcs across all 8 configurations by α
measure: pick an arc with probability proportional to its length, then α uniform on it. Each
joint state is the closed-form IK at that α, so it reaches the pose exactly.

The scene is duck-typed (``free_arcs(arm, T, cfg, margin=...)``, optionally
``obstacle_arcs`` to name the obstacles when nothing is free): this layer imports nothing
from the scene layer.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..errors import Infeasible, InvalidInput
from ..validate import finite_number
from .arcs import ArcSet
from .config import Config
from .nearest import obstacle_reason

if TYPE_CHECKING:
    from resolver.arm import Arm


def valid_arcs(
    arm: Arm,
    T: np.ndarray,
    *,
    scene: object = None,
    margin: float = 0.0,
    obstacle_margin: float = 0.02,
) -> list[ArcSet]:
    """The valid α (rad) of each of the 8 configurations, in index order: joint limits less
    ``margin`` (rad) ∩ the scene's certified free arcs at ``obstacle_margin`` (m).

    Raises:
        Unreachable: the pose is out of reach.
    """
    margin = finite_number(margin, "margin", "a finite joint margin ≥ 0 rad", minimum=0.0)
    return _with_scene(arm, T, arm.feasible_arcs_all(T, margin), scene, obstacle_margin)


def _with_scene(arm: Arm, T, arcs: list[ArcSet], scene, obstacle_margin) -> list[ArcSet]:
    clearance = finite_number(obstacle_margin, "obstacle_margin", "a finite clearance in m")
    if scene is None or all(a.is_empty for a in arcs):
        return arcs
    # The arm's capsules are the same in all 8 configurations: one free set serves all.
    free = scene.free_arcs(arm, T, None, margin=clearance)
    return [a & free for a in arcs]


def ik_sample(
    arm: Arm,
    T: np.ndarray,
    n: int,
    *,
    scene: object = None,
    margin: float = 0.0,
    obstacle_margin: float = 0.02,
    rng: np.random.Generator | int | None = None,
) -> np.ndarray:
    """n joint states (n, 7), rad, reaching TCP pose T, uniform over the valid set by α measure
    across all configurations.

    Args:
        arm: the arm.
        T: (4, 4) TCP pose in the base frame (m).
        n: number of samples, ≥ 0.
        scene: optional obstacles (a :class:`resolver.Scene` or an object with its
            ``free_arcs``).
        margin: joint margin, rad.
        obstacle_margin: clearance kept from the obstacles, m.
        rng: a numpy Generator, a seed, or None for fresh entropy.

    Returns:
        (n, 7) joint values in (−π, π] (a joint whose limits exceed ±π is moved by whole turns
        into its limits).

    Raises:
        Unreachable: the pose is out of reach.
        Infeasible: the valid set is empty (naming the joints or the obstacles).
        InvalidInput: a malformed pose, count, margin or rng.
    """
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0:
        raise InvalidInput(f"n: expected a non-negative integer number of samples, got {n!r}")
    generator = _generator(rng)
    margin = finite_number(margin, "margin", "a finite joint margin ≥ 0 rad", minimum=0.0)
    limit_arcs = arm.feasible_arcs_all(T, margin)
    arcs = _with_scene(arm, T, limit_arcs, scene, obstacle_margin)
    pieces = [(i, lo, hi) for i, a in enumerate(arcs) for lo, hi in a.intervals]
    if not pieces:
        raise Infeasible(_empty_reason(arm, T, scene, limit_arcs, margin, obstacle_margin))
    lengths = np.array([hi - lo for _, lo, hi in pieces])
    total = float(lengths.sum())
    # Inverse-CDF over the concatenated arcs: u in [0, total) lands in one piece.
    u = generator.random(int(n)) * total
    edges = np.concatenate([[0.0], np.cumsum(lengths)])
    which = np.clip(np.searchsorted(edges, u, side="right") - 1, 0, len(pieces) - 1)
    out = np.empty((int(n), 7))
    for k, (cfg_index, lo, hi) in enumerate(pieces):
        rows = np.flatnonzero(which == k)
        if rows.size == 0:
            continue
        alphas = np.clip(lo + (u[rows] - edges[k]), lo, hi)
        out[rows] = arm.joint_functions(T, Config.from_index(cfg_index)).q(alphas)
    return _inside_windings(arm, out, margin)


def _inside_windings(arm: Arm, Q: np.ndarray, margin: float) -> np.ndarray:
    """For joints whose limits exceed ±π, move each value by whole turns into its limits."""
    lo, hi = arm.lower + margin, arm.upper - margin
    for j in np.flatnonzero((arm.lower < -np.pi) | (arm.upper > np.pi)).tolist():
        values = Q[:, j].copy()
        placed = (values >= lo[j]) & (values <= hi[j])
        for k in (1, -1, 2, -2):
            shifted = Q[:, j] + 2.0 * np.pi * k
            fits = ~placed & (shifted >= lo[j]) & (shifted <= hi[j])
            values[fits] = shifted[fits]
            placed |= fits
        Q[:, j] = values
    return Q


def _generator(rng: object) -> np.random.Generator:
    if rng is None or (isinstance(rng, (int, np.integer)) and not isinstance(rng, bool)):
        return np.random.default_rng(rng)
    if isinstance(rng, np.random.Generator):
        return rng
    raise InvalidInput(f"rng: expected a numpy Generator, an integer seed or None, got {rng!r}")


def _empty_reason(arm: Arm, T, scene, limit_arcs, margin: float, obstacle_margin: float) -> str:
    if all(a.is_empty for a in limit_arcs):
        parts = [
            f"config {i}: {arm.joint_arcs(T, i, margin).reason}" for i in range(len(limit_arcs))
        ]
        return (
            f"T: no configuration keeps every joint within its limits less the margin "
            f"{margin:g} rad at any α: " + "; ".join(parts)
        )
    details = getattr(scene, "obstacle_arcs", None)
    result = None if details is None else details(arm, T, obstacle_margin)
    return obstacle_reason(arm, T, result, limit_arcs, obstacle_margin)
