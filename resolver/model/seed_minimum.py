"""The minimum of the seed distance over arcs of α for one configuration at one pose.

On each arc every joint, hence the distance to the seed, is a closed-form function of α
(:mod:`resolver.model.seed_distance`). For the L∞ metric the minimum is certified: the arcs
are cut at every α where a joint is stationary and sampled at least every ``CELL_STEP``; on each
cell between two samples every joint is monotone, so each weighted move w_j |Δ_j| is
quasiconvex and so is their maximum. Its minimum on a cell is found by a safeguarded Newton
iteration (:func:`bracketed`) to ``ALPHA_TOL``, and the joints' values at the cell's ends bound
it from below, so cells are refined in order of their bounds until the bound reaches the best
value. For the L2 metric (a sum of squares is not quasiconvex per cell) the sampled local
minima, with extra samples around the shoulder and wrist singular α, are refined the same way.
"""

from __future__ import annotations

import itertools
import math

import numpy as np

from . import seed_distance as _sd

PI = math.pi
GRID_STEP = 2.0 * math.pi / 64
"""Largest sampling step (rad) used to bracket the L2 minima on an arc."""
CELL_STEP = 2.0 * math.pi / 32
"""Largest L∞ cell (rad): any width is certified (the cuts make each cell quasiconvex), and
narrower cells only tighten the bounds that skip them; measured fastest on ``bench ik``."""
ALPHA_TOL = 1e-10
"""Bracket width or Newton step (rad) at which a minimum is taken as located."""
MAX_ITERATIONS = 80
SLOPE_TOL = 1e-9
"""Slope (rad/rad) below which a cell end's slope decides nothing (it is a stationary cut)."""


def _grids(pieces) -> list[np.ndarray]:
    out = []
    for lo, hi in pieces:
        count = max(2, math.ceil((hi - lo) / GRID_STEP)) + 1
        out.append(lo + ((hi - lo) / (count - 1)) * np.arange(count))
    return out


def minimise_linf(m: _sd.Metric, fn: _sd.Sinusoids, intervals) -> tuple[float, float] | None:
    """The L∞ minimum over the intervals, certified cell by cell.

    The intervals are cut at every α where a joint is stationary (and where a wide joint's
    nearest winding changes), so on each cell between two samples every joint is monotone
    and the envelope is quasiconvex: its minimum there is found by the slope-sign bracket, and
    the joints' ranges at the cell's ends bound it from below. Cells are refined in order of
    their bounds until the bound reaches the best value found.
    """
    breaks = _sd.stationary_alphas(m, fn)
    if m.wide:
        breaks += _sd.winding_breaks(m, fn)
    # Samples: a uniform grid, the intervals' ends and the cuts, per interval; the cells
    # across a gap between two intervals and the empty cells (repeated points) are no cells.
    xs: list[float] = []
    across = set()
    for lo, hi in intervals:
        first, last = math.ceil((lo + PI) / CELL_STEP), math.floor((hi + PI) / CELL_STEP)
        grid = (-PI + CELL_STEP * k for k in range(first, last + 1))
        pts = [lo, hi, *(x for x in grid if lo < x < hi), *(x for x in breaks if lo < x < hi)]
        pts.sort()
        if xs:
            across.add(len(xs) - 1)
        xs.extend(pts)
    values, bounds = _sd.linf_samples(m, fn, np.array(xs))
    best_value = min(values)
    if not math.isfinite(best_value):
        return None
    best_alpha = xs[values.index(best_value)]
    cells = sorted((b, k) for k, b in enumerate(bounds) if b < best_value)
    for bound, k in cells:
        if bound >= best_value:
            break
        if k in across or xs[k + 1] <= xs[k]:
            continue
        alpha, value = _cell(m, fn, xs[k], xs[k + 1], values[k], values[k + 1])
        if value < best_value:
            best_alpha, best_value = alpha, value
    return best_alpha, best_value


def _cell(m, fn, a: float, b: float, va: float, vb: float) -> tuple[float, float]:
    """The minimum of a quasiconvex envelope on [a, b], from its lower end."""
    x = a if va <= vb else b
    value, left, right, pieces = _sd.components(m, fn, x)
    # The ends are cuts at stationary α, so a slope of about 0 there is no verdict.
    if (x == a and right > SLOPE_TOL) or (x == b and left < -SLOPE_TOL):
        return x, value  # rising away from the lower end: it is the cell's minimum
    return bracketed(m, fn, a, b, x, value, left, right, pieces)


def minimise_sampled(m: _sd.Metric, fn: _sd.Sinusoids, intervals):
    """The L2 minimum over the intervals: sampled brackets refined by Newton (a sum of
    squares has no per-cell quasiconvexity to certify it; see the notes)."""
    pieces = _split(intervals, _sd.winding_breaks(m, fn) if m.wide else ())
    # Extra samples around the shoulder's and the wrist's singular α, where joints turn fast.
    extra = np.concatenate([math.atan2(c[0], c[1]) + _sd.CLUSTER for c, _ in fn.cosine])
    extra = (extra + PI) % _sd.TWO_PI - PI
    grids = []
    for (lo, hi), grid in zip(pieces, _grids(pieces), strict=True):
        inside = extra[(extra > lo) & (extra < hi)]
        grids.append(np.sort(np.concatenate([grid, inside])) if inside.size else grid)
    xs = np.concatenate(grids) if len(grids) > 1 else grids[0]
    values = _sd.grid_values(m, fn, xs).tolist()
    best_value = min(values)
    if not math.isfinite(best_value):
        return None
    best_alpha = float(xs[values.index(best_value)])
    # Local minima of the samples within each piece, with their rise to the neighbours.
    minima = []
    start = 0
    inf = math.inf
    for g in grids:
        last = start + g.size - 1
        for i in range(start, last + 1):
            vi = values[i]
            left = values[i - 1] if i > start else inf
            right = values[i + 1] if i < last else inf
            if vi <= left and vi <= right:
                rise = max(x - vi if x != inf else 0.0 for x in (left, right))
                minima.append((vi, rise, i, start, last))
        start = last + 1
    minima.sort()
    for vi, rise, i, first, last in minima:
        if vi - best_value > 3.0 * rise:
            break  # sorted: no later minimum is closer either
        alpha, value = _refine(m, fn, xs, i, first, last)
        if value < best_value:
            best_alpha, best_value = alpha, value
    return best_alpha, best_value


def _split(intervals, breaks) -> list[tuple[float, float]]:
    """Intervals cut at the given α (the winding breaks of wide joints)."""
    if not breaks:
        return list(intervals)
    out = []
    for lo, hi in intervals:
        cuts = sorted(b for b in breaks if lo < b < hi)
        edges = [lo, *cuts, hi]
        out.extend((a, b) for a, b in itertools.pairwise(edges) if b - a > 1e-12)
    return out


def _refine(m, fn, xs: np.ndarray, i: int, first: int, last: int) -> tuple[float, float]:
    """Locate the local minimum around sample i (samples first..last are one piece): (α, value)."""
    x = float(xs[i])
    value, left, right, pieces = _sd.components(m, fn, x)
    best = (x, value)
    # Falling to the right, rising to the left, or both (the sample sits on a local maximum
    # between two close minima, as happens at kinks): each side is its own bracket. At the
    # piece's last (first) sample, falling out of the arc means the end itself binds.
    if right < 0.0 and i < last:
        found = bracketed(m, fn, x, float(xs[i + 1]), x, value, left, right, pieces)
        best = min(best, found, key=lambda r: r[1])
    if left > 0.0 and i > first:
        found = bracketed(m, fn, float(xs[i - 1]), x, x, value, left, right, pieces)
        best = min(best, found, key=lambda r: r[1])
    return best


def bracketed(m, fn, lo, hi, x, value, left, right, pieces) -> tuple[float, float]:
    """Safeguarded Newton on the envelope's slope in [lo, hi]; x is the last point evaluated.

    The slope is negative at lo and positive at hi (or that end is the arc's own end); each
    step either shrinks the bracket by Newton's proposal or bisects it. An x inside the
    bracket shrinks it first, so that a bisection never lands on x again.
    """
    best_x, best_v = x, value
    if lo < x < hi:  # (at an end, the slope outside the bracket says nothing)
        if right < 0.0:
            lo = x
        elif left > 0.0:
            hi = x
    step_prev = hi - lo
    for _ in range(MAX_ITERATIONS):
        delta = _newton_step(m, pieces, value, left, right)
        target = x + delta if delta is not None else math.nan
        if not (lo < target < hi) or abs(delta) > step_prev:
            target = 0.5 * (lo + hi)
        step_prev = abs(target - x)
        x = target
        value, left, right, pieces = _sd.components(m, fn, x)
        if value < best_v:
            best_x, best_v = x, value
        if left <= 0.0 <= right:
            break
        if right < 0.0:
            lo = x
        else:
            hi = x
        if hi - lo <= ALPHA_TOL or step_prev <= 0.1 * ALPHA_TOL:
            break
    return best_x, best_v


def _newton_step(m, pieces, value, left, right) -> float | None:
    """Newton's proposal from the current point: the stationary point of the active piece or
    its crossing with the nearest piece rising the other way (the kink of the envelope)."""
    if m.kind == "l2":
        _, F1, F2 = pieces[0]
        return -F1 / F2 if F2 > 0.0 and math.isfinite(F1) and math.isfinite(F2) else None
    top = max(range(len(pieces)), key=lambda k: pieces[k][0])
    g, g1, g2 = pieces[top]
    if not math.isfinite(g1) or g1 == 0.0:
        return None
    options = []
    if g2 > 0.0 and math.isfinite(g2):
        options.append(-g1 / g2)
    for k, (h, h1, _) in enumerate(pieces):
        if k == top or not math.isfinite(h1) or h1 * g1 >= 0.0:
            continue  # only a piece rising where the top one falls forms the kink
        d = (h - g) / (g1 - h1)
        if d * g1 <= 0.0:  # in the descent direction
            options.append(d)
    options = [d for d in options if d * g1 <= 0.0 and math.isfinite(d)]
    if not options:
        return None
    return min(options, key=abs)
