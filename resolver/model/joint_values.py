"""Validation of joint-value input: one (7,) vector or a batch (N, 7), rad."""

from __future__ import annotations

import math

import numpy as np

from ..errors import InvalidInput


def is_single(q: object) -> bool:
    """Whether q is one joint vector (7,), so the plain-float path applies."""
    if isinstance(q, np.ndarray):
        return q.ndim == 1
    return isinstance(q, (list, tuple)) and not (q and isinstance(q[0], (list, tuple, np.ndarray)))


def joint_floats(q: object, field: str = "q") -> list[float]:
    """Seven finite floats (rad) from a (7,) joint vector, or InvalidInput naming ``field``."""
    try:
        values = q.tolist() if isinstance(q, np.ndarray) else list(q)  # type: ignore[attr-defined]
        values = [float(v) for v in values]
    except (TypeError, ValueError):
        raise InvalidInput(f"{field}: expected 7 joint values in rad, got {q!r}") from None
    if len(values) != 7:
        raise InvalidInput(f"{field}: expected shape (7,), got {np.shape(q)}")
    if not all(math.isfinite(v) for v in values):
        raise InvalidInput(f"{field}: expected finite joint values, got {values}")
    return values


def joint_array(q: object, field: str = "q") -> np.ndarray:
    """An (N, 7) float array of finite joint values (rad) from (7,) or (N, 7) input."""
    try:
        Q = np.asarray(q, dtype=float)
    except (TypeError, ValueError):
        raise InvalidInput(
            f"{field}: expected joint values in rad, got {type(q).__name__}"
        ) from None
    if Q.ndim == 1:
        Q = Q[None]
    if Q.ndim != 2 or Q.shape[1] != 7:
        raise InvalidInput(f"{field}: expected shape (7,) or (N, 7), got {np.shape(q)}")
    bad = ~np.isfinite(Q).all(axis=1)
    if bad.any():
        raise InvalidInput(f"{field}[{int(np.flatnonzero(bad)[0])}]: expected finite joint values")
    return Q
