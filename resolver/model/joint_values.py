"""Validation of joint-value input: one (7,) vector or a batch (N, 7), rad."""

from __future__ import annotations

import math

import numpy as np

from ..errors import InvalidInput
from ..validate import brief

NOT_REAL = (bool, np.bool_, complex, np.complexfloating, str, bytes)
"""Element types refused as numbers, although float() or numpy would convert them."""


def is_single(q: object) -> bool:
    """Whether q is one joint vector (7,), so the plain-float path applies."""
    if isinstance(q, np.ndarray):
        return q.ndim == 1
    return isinstance(q, (list, tuple)) and not (q and isinstance(q[0], (list, tuple, np.ndarray)))


def joint_floats(q: object, field: str = "q") -> list[float]:
    """Seven finite floats (rad) from a (7,) joint vector, or InvalidInput naming ``field``."""
    try:
        if isinstance(q, np.ndarray):
            if q.dtype.kind not in "fiu":
                raise TypeError  # bool, complex or text arrays are not joint values
            values = q.tolist()
        else:
            values = list(q)  # type: ignore[call-overload]
            if any(isinstance(v, NOT_REAL) for v in values):
                raise TypeError
        values = [float(v) for v in values]
    except (TypeError, ValueError, OverflowError):
        raise InvalidInput(f"{field}: expected 7 joint values in rad, got {brief(q)}") from None
    if len(values) != 7:
        raise InvalidInput(f"{field}: expected shape (7,), got {np.shape(q)}")
    if not all(math.isfinite(v) for v in values):
        raise InvalidInput(f"{field}: expected finite joint values, got {values}")
    return values


def joint_array(q: object, field: str = "q") -> np.ndarray:
    """An (N, 7) float array of finite joint values (rad) from (7,) or (N, 7) input."""
    try:
        raw = q if isinstance(q, np.ndarray) else np.asarray(q, dtype=object)
        if raw.dtype.kind == "O" and any(
            issubclass(k, NOT_REAL) for k in set(map(type, raw.ravel().tolist()))
        ):
            raise TypeError
        if raw.dtype.kind not in "fiuO":
            raise TypeError
        Q = np.asarray(raw, dtype=float)
    except (TypeError, ValueError, OverflowError):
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
