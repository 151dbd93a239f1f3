"""Closed-form distances for many obstacles of one kind at once, from stacked parameters."""

from __future__ import annotations

import numpy as np

from . import distance as dist


def stacked_parameters(kind: str, obstacles: list) -> dict[str, np.ndarray]:
    """Stacked parameters of the obstacles of one kind, one row per function (NaN elsewhere)."""

    def stack(get, shape):
        return np.array([get(o) if o is not None else np.full(shape, np.nan) for o in obstacles])

    if kind == "sphere":
        return {"c": stack(lambda o: o.center, 3), "r": stack(lambda o: o.radius, ())}
    if kind == "capsule":
        return {
            "a": stack(lambda o: o.axis_segment()[0], 3),
            "b": stack(lambda o: o.axis_segment()[1], 3),
            "r": stack(lambda o: o.radius, ()),
        }
    if kind == "box":
        return {
            "R": stack(lambda o: o.pose[:3, :3], (3, 3)),
            "t": stack(lambda o: o.pose[:3, 3], 3),
            "h": stack(lambda o: 0.5 * o.size, 3),
        }
    if kind == "plane":
        return {"n": stack(lambda o: o.normal, 3), "d": stack(lambda o: o.offset, ())}
    if kind == "cylinder":
        return {
            "R": stack(lambda o: o.pose[:3, :3], (3, 3)),
            "t": stack(lambda o: o.pose[:3, 3], 3),
            "h": stack(lambda o: 0.5 * o.length, ()),
            "a": stack(lambda o: o.axis_segment()[0], 3),
            "b": stack(lambda o: o.axis_segment()[1], 3),
            "r": stack(lambda o: o.radius, ()),
        }
    raise AssertionError(kind)


def stacked_distances(
    kind: str,
    params,
    fid: np.ndarray,
    p0: np.ndarray,
    p1: np.ndarray,
    signed: bool = True,
    exact_below: np.ndarray | None = None,
):
    """Signed distances from segments to the obstacle of each row (one kind), no witnesses.

    With ``signed=False``, cheaper values that still decide "within a margin or not": a
    segment inside a box gets 0 instead of minus its depth, and a cylinder the distance to its
    enveloping capsule (a lower bound, off only near the flat ends). With ``exact_below``
    (m, per row) too, a box row whose axis-gap lower bound exceeds it gets that bound (itself
    above ``exact_below``) instead of the exact distance.
    """
    if kind == "sphere":
        return dist.segment_point_distance(p0, p1, params["c"][fid]) - params["r"][fid]
    if kind == "capsule":
        d = dist.segment_segment_distance(p0, p1, params["a"][fid], params["b"][fid])
        return d - params["r"][fid]
    if kind == "box":
        R, t = params["R"][fid], params["t"][fid]
        local0 = np.einsum("kji,kj->ki", R, p0 - t)
        local1 = np.einsum("kji,kj->ki", R, p1 - t)
        half = params["h"][fid]
        if signed:
            # Facing segments clear of the box have the bound as their distance; the others,
            # and those inside (whose depth is wanted), take the exact route.
            out = dist.segment_box_slab_bound(local0, local1, half)
            exact = np.flatnonzero(~dist.segment_box_faces(local0, local1, half) | (out <= 0.0))
            out[exact] = dist.segment_box(local0[exact], local1[exact], half[exact])[0]
            return out
        out = dist.segment_box_slab_bound(local0, local1, half)
        # The bound is exact where the segment faces one face, and will do above exact_below.
        sort = ~dist.segment_box_faces(local0, local1, half)
        if exact_below is not None:
            sort &= out <= exact_below
        near = np.flatnonzero(sort)
        out[near] = dist.segment_box_distance(local0[near], local1[near], half[near])
        return out
    if kind == "plane":
        n, offset = params["n"][fid], params["d"][fid]
        h0 = np.einsum("ki,ki->k", p0, n)
        h1 = np.einsum("ki,ki->k", p1, n)
        return np.minimum(h0, h1) - offset
    if kind == "cylinder":
        if not signed:
            d = dist.segment_segment_distance(p0, p1, params["a"][fid], params["b"][fid])
            return d - params["r"][fid]
        R, t = params["R"][fid], params["t"][fid]
        local0 = np.einsum("kji,kj->ki", R, p0 - t)
        local1 = np.einsum("kji,kj->ki", R, p1 - t)
        return dist.segment_cylinder(local0, local1, params["r"][fid], params["h"][fid])[0]
    raise AssertionError(kind)


def segment_fraction(a: np.ndarray, b: np.ndarray, p: np.ndarray) -> np.ndarray:
    """The parameter t of p on segments a→b (clamped to [0, 1])."""
    d = b - a
    dd = np.einsum("ki,ki->k", d, d)
    return np.clip(np.einsum("ki,ki->k", p - a, d) / np.where(dd > 0.0, dd, 1.0), 0.0, 1.0)


def broadcast_points(points, K):
    return tuple(np.broadcast_to(p, (K, 3)) for p in points)


def cross_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross products of (K, 3) arrays (np.cross is slow on small batches)."""
    return np.column_stack(
        [
            a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1],
            a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2],
            a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0],
        ]
    )
