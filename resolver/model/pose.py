"""Homogeneous poses: validation and construction.

A pose is a 4×4 homogeneous transform in the base frame (translation in m). Rotations must be
orthonormal with determinant +1 to within :data:`ORTHONORMAL_TOL`; an accepted rotation that is
off by more than :data:`EXACT_TOL` (a pose written with 6 decimals) is replaced by the nearest
rotation matrix (its polar factor, by SVD), so the joint values found for it pass the exact FK
check (1e-9) against the pose as used. The returned pose, not the one given, is the reference:
it differs from it by at most about ``ORTHONORMAL_TOL``.

Entries must be real numbers: booleans, complex numbers and strings are refused, not converted.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ..errors import InvalidInput
from ..validate import brief

ORTHONORMAL_TOL = 1e-5
"""Largest accepted deviation |RᵀR − I| (max abs entry) of a pose's rotation block. Entries
rounded to 6 decimals (errors ≤ 5e-7) deviate by up to about 1.8e-6, so such a pose is always
accepted; the deviation then costs nothing, since accepted rotations are re-orthonormalised."""
EXACT_TOL = 1e-13
"""Deviation |RᵀR − I| above which an accepted rotation is re-orthonormalised."""

QUATERNION_ORDERS = ("wxyz", "xyzw")


def pose_rows(T: object, field: str = "T") -> list[float]:
    """Validate one pose and return its top 3 rows as 12 plain floats (row-major), the rotation
    re-orthonormalised if it is off by more than ``EXACT_TOL`` (see the module docstring).

    This is the fast path used by the single-pose IK: plain floats avoid numpy's per-call cost.

    Raises:
        InvalidInput: wrong shape, non-finite entries, a bottom row other than (0, 0, 0, 1), or a
            rotation that is not orthonormal with det +1 within ``ORTHONORMAL_TOL``.
    """
    try:
        if isinstance(T, np.ndarray) and T.shape == (4, 4) and T.dtype == np.float64:
            rows = T.tolist()
        else:
            if isinstance(T, np.ndarray) and T.dtype.kind not in "fiu":
                raise TypeError  # bool, complex, text: not a pose, whatever float() makes of it
            rows = [[_real(v) for v in r] for r in T]  # type: ignore[union-attr]
        (r00, r01, r02, px), (r10, r11, r12, py), (r20, r21, r22, pz), bottom = rows
    except (TypeError, ValueError, OverflowError):
        shape = np.shape(np.asarray(T, dtype=object))
        raise InvalidInput(
            f"{field}: expected a 4x4 homogeneous transform, got an array of shape {shape}"
        ) from None
    flat = [r00, r01, r02, px, r10, r11, r12, py, r20, r21, r22, pz]
    # One sum catches any NaN or inf; a finite sum that overflowed is re-checked entry by entry.
    if not math.isfinite(sum(flat)) and not all(math.isfinite(v) for v in flat):
        raise InvalidInput(f"{field}: pose has a non-finite entry (NaN or inf): {rows}")
    if bottom != [0.0, 0.0, 0.0, 1.0]:
        raise InvalidInput(f"{field}: bottom row must be (0, 0, 0, 1), got {tuple(bottom)}")
    # Entries of RᵀR − I, summed as squares first (cheap); a reflection passes this test, so the
    # determinant's sign is checked too.
    d0 = r00 * r00 + r10 * r10 + r20 * r20 - 1.0
    d1 = r01 * r01 + r11 * r11 + r21 * r21 - 1.0
    d2 = r02 * r02 + r12 * r12 + r22 * r22 - 1.0
    d3 = r00 * r01 + r10 * r11 + r20 * r21
    d4 = r00 * r02 + r10 * r12 + r20 * r22
    d5 = r01 * r02 + r11 * r12 + r21 * r22
    if not d0 * d0 + d1 * d1 + d2 * d2 + d3 * d3 + d4 * d4 + d5 * d5 <= ORTHONORMAL_TOL**2:
        dev = max(abs(d0), abs(d1), abs(d2), abs(d3), abs(d4), abs(d5))
        if not dev <= ORTHONORMAL_TOL:
            raise InvalidInput(
                f"{field}: rotation is not orthonormal: max |RᵀR − I| = {dev:.3g}, "
                f"expected ≤ {ORTHONORMAL_TOL:g}"
            )
    # With orthonormal columns det = ±1, so the sign of z · (x × y) tells a reflection.
    if (
        r02 * (r10 * r21 - r20 * r11)
        + r12 * (r20 * r01 - r00 * r21)
        + r22 * (r00 * r11 - r10 * r01)
        < 0.0
    ):
        raise InvalidInput(f"{field}: rotation is a reflection (det = -1), expected det +1")
    if d0 * d0 + d1 * d1 + d2 * d2 + d3 * d3 + d4 * d4 + d5 * d5 > EXACT_TOL**2:
        R = _nearest_rotation(np.array([[r00, r01, r02], [r10, r11, r12], [r20, r21, r22]]))
        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = R.tolist()
        flat = [r00, r01, r02, px, r10, r11, r12, py, r20, r21, r22, pz]
    return flat


_NOT_REAL = (bool, np.bool_, complex, np.complexfloating, str, bytes)


def _real(value: object) -> float:
    """A real number as a float; bools and complex numbers are refused (TypeError)."""
    if isinstance(value, _NOT_REAL):
        raise TypeError
    return float(value)  # type: ignore[arg-type]


def _nearest_rotation(R: np.ndarray) -> np.ndarray:
    """The rotation(s) nearest R (..., 3, 3) in the Frobenius norm: the polar factor U Vᵀ."""
    U, _, Vt = np.linalg.svd(R)
    return U @ Vt


def compose_rows(a: list[float], b: list[float]) -> list[float]:
    """Top rows of the product of two homogeneous transforms, each given by its 12 top entries."""
    out = []
    for r in range(3):
        a0, a1, a2, a3 = a[4 * r : 4 * r + 4]
        for c in range(4):
            v = a0 * b[c] + a1 * b[4 + c] + a2 * b[8 + c]
            out.append(v + a3 if c == 3 else v)
    return out


def as_pose_array(Ts: object, field: str = "poses") -> np.ndarray:
    """Validate N poses at once and return them as a float64 array of shape (N, 4, 4).

    A single (4, 4) pose is accepted and returned as shape (1, 4, 4).

    Raises:
        InvalidInput: wrong shape, non-finite entries, bad bottom rows or a non-orthonormal
            rotation; the message names the first bad index and how many are bad.
    """
    try:
        raw = Ts if isinstance(Ts, np.ndarray) else np.asarray(Ts, dtype=object)
        if raw.dtype.kind == "O":
            # Nested lists: numpy would turn True into 1 and "1" into 1.0; look at the types.
            kinds = set(map(type, raw.ravel().tolist()))
            if any(issubclass(k, _NOT_REAL) for k in kinds):
                raise TypeError
            raw = raw.astype(np.float64)
        if raw.dtype.kind not in "fiu":
            raise TypeError
        arr = np.asarray(raw, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        kind = f" of {Ts.dtype}" if isinstance(Ts, np.ndarray) else ""
        raise InvalidInput(
            f"{field}: expected an array of 4x4 poses of real numbers, got "
            f"{type(Ts).__name__}{kind}"
        ) from None
    if arr.ndim == 2:
        arr = arr[None]
    if arr.ndim != 3 or arr.shape[1:] != (4, 4):
        raise InvalidInput(f"{field}: expected shape (N, 4, 4), got {arr.shape}")
    if not np.isfinite(arr.sum()):
        finite = np.isfinite(arr).all(axis=(1, 2))
        _report_bad(field, ~finite, "has a non-finite entry (NaN or inf)")
    bottom = arr[:, 3, :]
    bottom_ok = (bottom[:, 0] == 0.0) & (bottom[:, 1] == 0.0) & (bottom[:, 2] == 0.0)
    bottom_ok &= bottom[:, 3] == 1.0
    _report_bad(field, ~bottom_ok, "has a bottom row other than (0, 0, 0, 1)")
    c = arr[:, :3, :3].transpose(2, 1, 0)  # c[j][i]: row i of column j, as (N,) arrays
    x, y, z = c[0], c[1], c[2]

    def dot(u, v):
        return u[0] * v[0] + u[1] * v[1] + u[2] * v[2]

    dev = np.abs(dot(x, x) - 1.0)
    for term in (dot(y, y) - 1.0, dot(z, z) - 1.0, dot(x, y), dot(x, z), dot(y, z)):
        np.maximum(dev, np.abs(term), out=dev)
    _report_bad(
        field,
        ~(dev <= ORTHONORMAL_TOL),
        "rotation is not orthonormal",
        lambda i: f"max |RᵀR − I| = {dev[i]:.3g}, expected ≤ {ORTHONORMAL_TOL:g}",
    )
    triple = z[0] * (x[1] * y[2] - x[2] * y[1]) + z[1] * (x[2] * y[0] - x[0] * y[2])
    triple += z[2] * (x[0] * y[1] - x[1] * y[0])
    _report_bad(field, triple < 0.0, "rotation is a reflection (det < 0)")
    off = dev > EXACT_TOL
    if off.any():
        arr = arr.copy()  # the caller's array is not written
        arr[off, :3, :3] = _nearest_rotation(arr[off, :3, :3])
    return arr


def _report_bad(field: str, bad: np.ndarray, what: str, detail=None) -> None:
    if not bad.any():
        return
    first = int(np.flatnonzero(bad)[0])
    extra = f": {detail(first)}" if detail else ""
    raise InvalidInput(f"{field}[{first}]: {what}{extra} ({int(bad.sum())} of {bad.size} bad)")


def pose_from_quaternion(
    position: Sequence[float], quaternion: Sequence[float], order: str | None = None
) -> np.ndarray:
    """Build a 4×4 pose from a position (m) and a unit quaternion whose order is named.

    Args:
        position: (3,) translation in m, base frame.
        quaternion: (4,) quaternion; normalised here, but must not be near zero.
        order: ``"wxyz"`` (scalar first) or ``"xyzw"`` (scalar last). There is no default,
            because guessing the order silently produces a wrong pose.
    """
    from scipy.spatial.transform import Rotation

    if not isinstance(order, str) or order not in QUATERNION_ORDERS:
        raise InvalidInput(
            f"order: name the quaternion order, one of {QUATERNION_ORDERS}; got {brief(order)}"
        )
    p = _finite_vector(position, 3, "position")
    quat = _finite_vector(quaternion, 4, "quaternion")
    norm = float(np.linalg.norm(quat))
    if norm < 1e-9:
        raise InvalidInput(f"quaternion: expected a non-zero quaternion, got norm {norm:.3g}")
    xyzw = quat if order == "xyzw" else np.roll(quat, -1)
    T = np.eye(4)
    T[:3, :3] = Rotation.from_quat(xyzw / norm).as_matrix()
    T[:3, 3] = p
    return T


def _finite_vector(value: object, size: int, field: str) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        raise InvalidInput(f"{field}: expected {size} numbers, got {brief(value)}") from None
    if arr.shape != (size,):
        raise InvalidInput(f"{field}: expected {size} numbers, got shape {arr.shape}")
    if not np.isfinite(arr).all():
        raise InvalidInput(f"{field}: expected finite numbers, got {arr.tolist()}")
    return arr
