"""Interval lists of many waypoints at once, as padded arrays.

:mod:`resolver.model.joint_arcs` finds, per waypoint, the α where a sinusoid is ≥ 0 and then
intersects and unites those sets joint by joint. Along a path of N waypoints every such set has
at most a few intervals, so N of them fit in two (N, K) arrays ``lo`` and ``hi`` (rad): row k
holds waypoint k's intervals sorted by their start, within [−π, π], disjoint, with NaN in the
unused slots after them. The operations here are the per-waypoint ones of ``joint_arcs`` (the
same tolerance, the same merging of intervals that touch), run for all rows with numpy.
"""

from __future__ import annotations

import math

import numpy as np

from .arcs import ArcSet

TWO_PI = 2.0 * math.pi
TOL = ArcSet.TOL
Rows = tuple[np.ndarray, np.ndarray]
"""(lo, hi), each (N, K), rad; NaN where a row has fewer than K intervals."""


def full_rows(n: int) -> Rows:
    """Every row the whole circle."""
    return np.full((n, 1), -math.pi), np.full((n, 1), math.pi)


def mask_rows(inside: np.ndarray) -> Rows:
    """The whole circle where ``inside`` (N,) holds, else nothing."""
    lo = np.where(inside, -math.pi, np.nan)[:, None]
    return lo, np.where(inside, math.pi, np.nan)[:, None]


def nonnegative_rows(abc: np.ndarray) -> Rows:
    """Per row of coefficients (N, 3): the α where ``a sin α + b cos α + c ≥ 0``.

    One arc about atan2(a, b) of half-width acos(−c / √(a² + b²)), split in two where it
    crosses ±π; a flat sinusoid is the whole circle or nothing by the sign of c.
    """
    a, b, c = abc[:, 0], abc[:, 1], abc[:, 2]
    r = np.hypot(a, b)
    flat = r <= 1e-15 + 1e-12 * np.abs(c)
    ratio = -c / np.where(flat, 1.0, r)
    full = np.where(flat, c >= 0.0, ratio <= -1.0)
    empty = np.where(flat, c < 0.0, ratio >= 1.0)
    half = np.arccos(np.clip(ratio, -1.0, 1.0))
    start = (np.arctan2(a, b) - half + math.pi) % TWO_PI - math.pi
    end = start + 2.0 * half
    wraps = end > math.pi
    lo = np.full((len(abc), 2), np.nan)
    hi = np.full((len(abc), 2), np.nan)
    lo[:, 0] = np.where(wraps, -math.pi, start)
    hi[:, 0] = np.where(wraps, end - TWO_PI, end)
    lo[:, 1] = np.where(wraps, start, np.nan)
    hi[:, 1] = np.where(wraps, math.pi, np.nan)
    lo[full] = [-math.pi, np.nan]
    hi[full] = [math.pi, np.nan]
    lo[empty] = np.nan
    hi[empty] = np.nan
    return lo, hi


def intersect_rows(a: Rows, b: Rows) -> Rows:
    """Row by row, the intersection of two interval lists: pieces longer than TOL, merged
    where they touch (as :func:`resolver.model.joint_arcs.intersect_intervals`)."""
    lo = np.maximum(a[0][:, :, None], b[0][:, None, :]).reshape(len(a[0]), -1)
    hi = np.minimum(a[1][:, :, None], b[1][:, None, :]).reshape(len(a[0]), -1)
    keep = hi - lo > TOL  # False for NaN
    return _merge(np.where(keep, lo, np.nan), np.where(keep, hi, np.nan))


def union_rows(a: Rows, b: Rows) -> Rows:
    """Row by row, the union of two interval lists, merged where they touch."""
    return _merge(np.concatenate([a[0], b[0]], axis=1), np.concatenate([a[1], b[1]], axis=1))


def _merge(lo: np.ndarray, hi: np.ndarray) -> Rows:
    """Sort each row's intervals by start and merge those whose gap is ≤ TOL; NaN slots last."""
    order = np.argsort(lo, axis=1)  # NaN sorts last
    lo = np.take_along_axis(lo, order, axis=1)
    hi = np.take_along_axis(hi, order, axis=1)
    n, k = lo.shape
    out_lo = np.full((n, k), np.nan)
    out_hi = np.full((n, k), np.nan)
    count = np.zeros(n, dtype=int)
    rows = np.arange(n)
    cur_lo, cur_hi = lo[:, 0].copy(), hi[:, 0].copy()
    for j in range(1, k):
        x, y = lo[:, j], hi[:, j]
        valid = ~np.isnan(x)
        joins = valid & (x - cur_hi <= TOL)
        starts = valid & ~joins
        # A new interval closes the current one; it is written at the row's next free slot.
        out_lo[rows[starts], count[starts]] = cur_lo[starts]
        out_hi[rows[starts], count[starts]] = cur_hi[starts]
        count += starts
        cur_hi = np.where(joins, np.fmax(cur_hi, y), np.where(starts, y, cur_hi))
        cur_lo = np.where(starts, x, cur_lo)
    open_ = ~np.isnan(cur_lo)
    out_lo[rows[open_], count[open_]] = cur_lo[open_]
    out_hi[rows[open_], count[open_]] = cur_hi[open_]
    count += open_
    width = max(int(count.max(initial=0)), 1)
    return out_lo[:, :width], out_hi[:, :width]


def row_lists(rows: Rows) -> list[list[tuple[float, float]]]:
    """Each row as a plain list of (lo, hi) pairs, in the canonical order of ArcSet."""
    out = []
    for lo, hi in zip(rows[0].tolist(), rows[1].tolist(), strict=True):
        out.append([(x, y) for x, y in zip(lo, hi, strict=True) if x == x])  # x == x: not NaN
    return out
