"""The map between the user's frames and joint coordinates and the model's.

An arm read from a URDF rarely has its first joint at the origin of the user's base frame, nor
its joint zeros where the model's chain has them. Two constants bridge that:

- ``base``: the pose (4×4) of the model frame (the frame in which the chain of the design
  document starts, joint 1 about its z axis) in the user's base frame. Poses go in as
  ``base⁻¹ · T`` and come out as ``base · T_model``; points and vectors likewise.
- ``offsets``: per joint, model value = user value + offset (rad). Joint limits, and every joint
  value a caller sees, are in the user's coordinates.

With the identity base and zero offsets (the presets) :class:`~resolver.model.geometry.ArmGeometry`
stores None for both and every function here returns its input unchanged, so those arms run the
same floating-point operations as before either existed.
"""

from __future__ import annotations

import math

import numpy as np

from .geometry import ArmGeometry
from .pose import compose_rows

PI = math.pi
TWO_PI = 2.0 * math.pi


def model_values(geometry: ArmGeometry, values: list[float]) -> list[float]:
    """User joint values (7 floats, rad) to model values: q + offsets."""
    off = geometry.offsets
    if off is None:
        return values
    return [v + o for v, o in zip(values, off, strict=True)]


def user_values(geometry: ArmGeometry, q: list[float]) -> list[float]:
    """Model joint values (7 floats, rad, in (−π, π]) to user values q − offsets, wrapped back
    into (−π, π]."""
    off = geometry.offsets
    if off is None:
        return q
    return [_wrap(v - o) for v, o in zip(q, off, strict=True)]


def model_array(geometry: ArmGeometry, Q: np.ndarray) -> np.ndarray:
    """User joint values (N, 7) or (7,) to model values."""
    if geometry.offsets is None:
        return Q
    return Q + np.asarray(geometry.offsets)


def user_array(geometry: ArmGeometry, Q: np.ndarray) -> np.ndarray:
    """Model joint values (N, 7) (NaN rows allowed) to user values, wrapped into (−π, π]."""
    if geometry.offsets is None:
        return Q
    out = np.remainder(Q - np.asarray(geometry.offsets) + PI, TWO_PI) - PI
    return np.where(out <= -PI, out + TWO_PI, out)


def rows_to_model(geometry: ArmGeometry, rows: list[float]) -> list[float]:
    """A pose's top rows (12 floats) from the user's base frame into the model frame."""
    if geometry.base_inv_rows is None:
        return rows
    return compose_rows(geometry.base_inv_rows, rows)


def rows_to_user(geometry: ArmGeometry, rows: list[float]) -> list[float]:
    """A pose's top rows (12 floats) from the model frame into the user's base frame."""
    if geometry.base_rows is None:
        return rows
    return compose_rows(geometry.base_rows, rows)


def base_matrix(geometry: ArmGeometry) -> np.ndarray | None:
    """The 4×4 base transform, or None for the identity."""
    if geometry.base_rows is None:
        return None
    return np.array([*geometry.base_rows, 0.0, 0.0, 0.0, 1.0]).reshape(4, 4)


def poses_to_model(geometry: ArmGeometry, T: np.ndarray) -> np.ndarray:
    """Poses (..., 4, 4) from the user's base frame into the model frame."""
    if geometry.base_inv_rows is None:
        return T
    inv = np.array([*geometry.base_inv_rows, 0.0, 0.0, 0.0, 1.0]).reshape(4, 4)
    return inv @ T


def poses_to_user(geometry: ArmGeometry, T: np.ndarray) -> np.ndarray:
    """Poses (..., 4, 4) from the model frame into the user's base frame."""
    base = base_matrix(geometry)
    return T if base is None else base @ T


def points_to_user(geometry: ArmGeometry, p: np.ndarray) -> np.ndarray:
    """Points (..., 3), m, from the model frame into the user's base frame."""
    base = base_matrix(geometry)
    if base is None:
        return p
    return np.asarray(p) @ base[:3, :3].T + base[:3, 3]


def vectors_to_user(geometry: ArmGeometry, v: np.ndarray) -> np.ndarray:
    """Free vectors (..., 3) from the model frame into the user's base frame (rotation only)."""
    base = base_matrix(geometry)
    if base is None:
        return v
    return np.asarray(v) @ base[:3, :3].T


def rotations_to_user(geometry: ArmGeometry, R: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) from the model frame into the user's base frame."""
    base = base_matrix(geometry)
    return R if base is None else base[:3, :3] @ R


def is_plain(geometry: ArmGeometry) -> bool:
    """True when the model frame is the user's base frame and every joint offset is zero."""
    return geometry.base_rows is None and geometry.offsets is None


def _wrap(angle: float) -> float:
    r = (angle + PI) % TWO_PI - PI
    return PI if r <= -PI else r
