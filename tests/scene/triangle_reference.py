"""Reference: exact distances between line segments and triangles, vectorised over pairs.

An independent route for the coal backend on meshes no closed form covers (brute force over
every triangle); it shares nothing with coal.

For M pairs of a segment p0-p1 and a triangle (a, b, c), all (M, 3) in one frame (m). Two
convex sets that do not meet have a closest pair with one point on a boundary feature: an end
of the segment against the triangle (its interior: the height over the plane, when the foot
falls inside), or the segment against one of the three edges (segment-segment, in closed
form). The segment meets the triangle when it crosses the plane inside it; the distance is
then 0. The minimum of those candidates is the exact distance, to rounding.
"""

from __future__ import annotations

import numpy as np

from resolver.scene.distance import segment_segment_distance


def _dot(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    return np.add.reduce(x * y, -1)


def _inside(point, a, e0, e1, d00, d01, d11, den):
    """Whether points lie in their triangles (a + s e0 + t e1, s, t ≥ 0, s + t ≤ 1), and the
    plane coordinates (s, t)."""
    w = point - a
    d20, d21 = _dot(w, e0), _dot(w, e1)
    s = (d11 * d20 - d01 * d21) / den
    t = (d00 * d21 - d01 * d20) / den
    return (s >= 0.0) & (t >= 0.0) & (s + t <= 1.0), s, t


def _setup(p0, p1, a, b, c):
    e0, e1 = b - a, c - a
    n = np.cross(e0, e1)
    nn = np.sqrt(_dot(n, n))
    flat = nn == 0.0  # degenerate triangle: its edges carry the distance
    unit = n / np.where(flat, 1.0, nn)[:, None]
    d00, d01, d11 = _dot(e0, e0), _dot(e0, e1), _dot(e1, e1)
    den = np.where(flat, 1.0, d00 * d11 - d01 * d01)
    h0, h1 = _dot(p0 - a, unit), _dot(p1 - a, unit)
    return e0, e1, unit, flat, d00, d01, d11, den, h0, h1


def segment_triangle_distance(p0, p1, a, b, c) -> np.ndarray:
    """Exact distances (M,) between segments p0-p1 and triangles (a, b, c), all (M, 3)."""
    e0, e1, unit, flat, d00, d01, d11, den, h0, h1 = _setup(p0, p1, a, b, c)
    best = segment_segment_distance(p0, p1, a, b)
    best = np.minimum(best, segment_segment_distance(p0, p1, b, c))
    best = np.minimum(best, segment_segment_distance(p0, p1, c, a))
    for p, h in ((p0, h0), (p1, h1)):
        foot = p - h[:, None] * unit
        inside = _inside(foot, a, e0, e1, d00, d01, d11, den)[0] & ~flat
        best = np.where(inside, np.minimum(best, np.abs(h)), best)
    crosses = _crossing(p0, p1, a, e0, e1, flat, d00, d01, d11, den, h0, h1)[0]
    return np.where(crosses, 0.0, best)


def _crossing(p0, p1, a, e0, e1, flat, d00, d01, d11, den, h0, h1):
    """Whether each segment crosses its triangle's plane inside it, and where."""
    span = h0 - h1
    opposite = ((h0 <= 0.0) & (h1 >= 0.0)) | ((h0 >= 0.0) & (h1 <= 0.0))
    ok = opposite & (span != 0.0) & ~flat
    t = np.where(ok, h0 / np.where(span != 0.0, span, 1.0), 0.0)
    x = p0 + t[:, None] * (p1 - p0)
    return ok & _inside(x, a, e0, e1, d00, d01, d11, den)[0], x
