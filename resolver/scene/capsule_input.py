"""Validation of capsule batches, the query shape of every obstacle distance backend."""

from __future__ import annotations

import numpy as np

from resolver.errors import InvalidInput


def check_capsules(
    p0: object, p1: object, radius: object, name: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """K capsules as float arrays: ends (K, 3) and radii (K,) (a scalar radius is broadcast).

    Raises:
        InvalidInput: naming the obstacle ``name``, for wrong shapes, non-finite ends, or
            radii that are negative or not finite.
    """
    try:
        a = np.asarray(p0, dtype=float)
        b = np.asarray(p1, dtype=float)
        r = np.asarray(radius, dtype=float)
    except (TypeError, ValueError):
        raise InvalidInput(f"{name}: capsule ends and radii must be numeric arrays") from None
    if a.ndim != 2 or a.shape[1] != 3 or b.shape != a.shape:
        raise InvalidInput(
            f"{name}: expected capsule ends p0, p1 of shape (K, 3), got {a.shape} and {b.shape}"
        )
    if r.ndim == 0:
        r = np.full(a.shape[0], float(r))
    if r.shape != (a.shape[0],):
        raise InvalidInput(f"{name}: expected radius of shape ({a.shape[0]},), got {r.shape}")
    if not (np.isfinite(a).all() and np.isfinite(b).all()):
        raise InvalidInput(f"{name}: capsule ends p0, p1 must be finite (m)")
    if r.size and (not np.isfinite(r).all() or (r < 0.0).any()):
        raise InvalidInput(f"{name}: capsule radii must be finite and ≥ 0 m, got min {r.min()}")
    return a, b, r
