"""The redundancy circle of the elbow and the reference that measures α on it.

For a TCP pose, the wrist W is fixed; the elbow lies on the circle where the sphere of radius
d_se about the shoulder S meets the sphere of radius d_ew about W. With ``n`` the unit axis from
S to W and ``(e1, e2)`` the reference basis normal to it,

    E(α) = M + R (cos α · e1 + sin α · e2),   M = S + a·n.

A fixed reference vector v gives ``e1 = normalize(v − (v·n) n)``; it is undefined when n ∥ v. Along
a path, :func:`transport_reference` carries e1 from pose to pose by the smallest rotation that
maps one axis onto the next, so α stays smooth and no pose is singular.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InvalidInput, Unreachable
from .geometry import ArmModel
from .kinematics import ARRAY_OPS, FLOAT_OPS, circle_geometry, reference_basis
from .mounting import points_to_user, poses_to_model, rows_to_model, vectors_to_user
from .pose import as_pose_array, compose_rows, pose_rows

REACH_TOL = 1e-12
"""Poses beyond the reach by less than this (m) are treated as on its boundary."""

MIN_WRIST_DISTANCE = 1e-9
"""Below this shoulder-wrist distance (m) the axis n is undefined."""


@dataclass(frozen=True)
class Circle:
    """The elbow's redundancy circle for one TCP pose; all vectors in the base frame, m.

    Attributes:
        center: M, the circle's centre.
        radius: R ≥ 0; 0 when the elbow is stretched or fully folded.
        axis: n, the unit vector from the shoulder to the wrist; α turns right-handed about it.
        e1: unit vector normal to n, where α = 0 puts the elbow.
        e2: ``n × e1``, where α = π/2 puts the elbow.
        shoulder: S.
        wrist: W.
        distance: L = |W − S|.
    """

    center: np.ndarray
    radius: float
    axis: np.ndarray
    e1: np.ndarray
    e2: np.ndarray
    shoulder: np.ndarray
    wrist: np.ndarray
    distance: float

    def elbow(self, alpha: float | np.ndarray) -> np.ndarray:
        """Elbow position(s) at α (rad): (3,) for a scalar, (M, 3) for (M,) angles."""
        a = np.asarray(alpha, dtype=float)
        points = self.center + self.radius * (
            np.cos(a)[..., None] * self.e1 + np.sin(a)[..., None] * self.e2
        )
        return points

    def angle_of(self, point: np.ndarray) -> float:
        """The α (rad, in (−π, π]) whose elbow is nearest to ``point`` (3,)."""
        d = np.asarray(point, dtype=float) - self.center
        return _wrap(float(np.arctan2(d @ self.e2, d @ self.e1)))


def flange_rows(arm: ArmModel, T: object, field: str = "T") -> list[float]:
    """Validate a TCP pose (user's base frame) and return the flange pose's top rows as 12
    floats, in the model frame: ``base⁻¹ · T · tool⁻¹``."""
    rows = pose_rows(T, field)
    if arm.geometry.base_inv_rows is not None:  # inline test: this is the single-IK hot path
        rows = rows_to_model(arm.geometry, rows)
    if arm.geometry.tool_inv_rows is not None:
        rows = compose_rows(rows, arm.geometry.tool_inv_rows)
    return rows


def flange_arrays(arm: ArmModel, Ts: object, field: str = "poses") -> list[np.ndarray]:
    """Validate N TCP poses (user's base frame) and return the flange poses' 12 top entries as
    (N,) arrays, in the model frame."""
    arr = poses_to_model(arm.geometry, as_pose_array(Ts, field))
    if arm.tool is not None:
        arr = arr @ np.linalg.inv(arm.tool)
    return list(arr[:, :3, :].reshape(-1, 12).T)


def check_reach(arm: ArmModel, geometry: tuple, field: str = "T") -> None:
    """Raise :class:`Unreachable` when a pose's wrist is out of the arm's reach."""
    _, L, _, _, (far, near) = geometry
    if far >= -REACH_TOL and near >= -REACH_TOL and L >= MIN_WRIST_DISTANCE:
        return
    lo, hi = arm.reach
    if far < -REACH_TOL:
        raise Unreachable(
            f"{field}: too far: the wrist is {L:.6g} m from the shoulder, beyond the reach "
            f"d_se + d_ew = {hi:.6g} m by {-far:.3g} m"
        )
    if near < -REACH_TOL or L < MIN_WRIST_DISTANCE:
        raise Unreachable(
            f"{field}: too close: the wrist is {L:.6g} m from the shoulder, closer than "
            f"|d_se − d_ew| = {lo:.6g} m"
            + ("" if L >= MIN_WRIST_DISTANCE else " (at the shoulder the axis is undefined)")
        )


def redundancy_circle(arm: ArmModel, T: np.ndarray) -> Circle:
    """The redundancy circle for TCP pose T (4, 4), measured with the arm's fixed reference; its
    points and vectors in the user's base frame (the frame T is given in).

    Raises:
        Unreachable: the wrist is out of reach.
        InvalidInput: T is not a valid pose.
    """
    c = model_circle(arm, T)
    g = arm.geometry
    if g.base_rows is None:
        return c
    return Circle(
        center=points_to_user(g, c.center),
        radius=c.radius,
        axis=vectors_to_user(g, c.axis),
        e1=vectors_to_user(g, c.e1),
        e2=vectors_to_user(g, c.e2),
        shoulder=points_to_user(g, c.shoulder),
        wrist=points_to_user(g, c.wrist),
        distance=c.distance,
    )


def model_circle(arm: ArmModel, T: np.ndarray) -> Circle:
    """:func:`redundancy_circle` in the model frame (the frame of the chain's first joint)."""
    rows = flange_rows(arm, T)
    geometry = circle_geometry(FLOAT_OPS, arm.geometry.lengths, rows)
    check_reach(arm, geometry)
    n, L, a, R, _ = geometry
    e1, e2 = reference_basis(FLOAT_OPS, n, arm.geometry.reference, arm.geometry.fallback)
    n = np.array(n)
    S = np.array([0.0, 0.0, arm.d_bs])
    return Circle(
        center=S + a * n,
        radius=R,
        axis=n,
        e1=np.array(e1),
        e2=np.array(e2),
        shoulder=S,
        wrist=S + L * n,
        distance=L,
    )


def check_reach_along(arm: ArmModel, geometry: tuple) -> None:
    """:func:`check_reach` for N poses at once, from their vectorised circle geometry; the
    message names the first pose out of reach."""
    _, L, _, _, (far, near) = geometry
    bad = (far < -REACH_TOL) | (near < -REACH_TOL) | (L < MIN_WRIST_DISTANCE)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        point = (None, float(L[i]), None, None, (float(far[i]), float(near[i])))
        check_reach(arm, point, f"poses[{i}]")


def circle_axes(arm: ArmModel, Ts: object, check: bool = False) -> np.ndarray:
    """Unit shoulder-wrist axes n (N, 3) of N TCP poses (user's base frame), in the model
    frame; with ``check``, :class:`Unreachable` naming the first pose out of reach.

    The path layer measures α along a path from these, on the arm in its model frame (see
    :mod:`resolver.path.mount`), where the model frame is the base frame.
    """
    rows = flange_arrays(arm, Ts)
    geometry = circle_geometry(ARRAY_OPS, arm.geometry.lengths, rows)
    if check:
        check_reach_along(arm, geometry)
    return np.stack(geometry[0], axis=-1)


def transport_reference(axes: np.ndarray, e1_start: np.ndarray) -> np.ndarray:
    """Carry the reference e1 along a sequence of axes by parallel transport.

    Between consecutive axes n_k and n_{k+1}, e1 is turned by the smallest rotation that maps
    n_k onto n_{k+1} (about n_k × n_{k+1}), then re-orthogonalised against n_{k+1}.

    Args:
        axes: (N, 3) unit shoulder-wrist axes.
        e1_start: (3,) reference at the first axis; made normal to it.

    Returns:
        (N, 3) unit vectors, row k normal to axes[k].

    Raises:
        InvalidInput: two consecutive axes are opposite, where the smallest rotation is not
            unique (the path must be sampled more finely there).
    """
    axes = np.asarray(axes, dtype=float)
    out = np.empty_like(axes)
    e = np.asarray(e1_start, dtype=float)
    e = e - (e @ axes[0]) * axes[0]
    norm = np.linalg.norm(e)
    if norm < 1e-9:
        raise InvalidInput("e1_start: expected a vector not parallel to the first axis")
    out[0] = e / norm
    cosines = np.einsum("ki,ki->k", axes[:-1], axes[1:])
    if (cosines < -1.0 + 1e-12).any():
        k = int(np.argmax(cosines < -1.0 + 1e-12)) + 1
        raise InvalidInput(
            f"axes[{k}]: the shoulder-wrist axis reverses between waypoints {k - 1} and {k}; "
            "sample the path more finely"
        )
    crosses = np.cross(axes[:-1], axes[1:])
    # The recursion is sequential, so it runs on plain floats: numpy costs microseconds per
    # call on 3-vectors, which adds up over thousands of waypoints.
    ex, ey, ez = out[0].tolist()
    rows = []
    for c, (vx, vy, vz), (bx, by, bz) in zip(
        cosines.tolist(), crosses.tolist(), axes[1:].tolist(), strict=True
    ):
        # Rodrigues for the rotation taking a to b, written without normalising v.
        ve = (vx * ex + vy * ey + vz * ez) / (1.0 + c)
        ex, ey, ez = (
            ex * c + (vy * ez - vz * ey) + vx * ve,
            ey * c + (vz * ex - vx * ez) + vy * ve,
            ez * c + (vx * ey - vy * ex) + vz * ve,
        )
        eb = ex * bx + ey * by + ez * bz
        ex, ey, ez = ex - eb * bx, ey - eb * by, ez - eb * bz
        norm = math.sqrt(ex * ex + ey * ey + ez * ez)
        ex, ey, ez = ex / norm, ey / norm, ez / norm
        rows.append((ex, ey, ez))
    if rows:
        out[1:] = rows  # one conversion: assigning each row costs more than its arithmetic
    return out


def _wrap(angle: float) -> float:
    """Wrap an angle (rad) into (−π, π]."""
    wrapped = (angle + np.pi) % (2.0 * np.pi) - np.pi
    return np.pi if wrapped == -np.pi else wrapped
