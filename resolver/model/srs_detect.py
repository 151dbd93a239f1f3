"""Whether seven joint axes form an SRS arm, and the model's constants when they do.

Only the axes in the zero pose count, as lines in space; where a joint's frame sits along its
own axis does not matter. The arm is SRS when

- the axes of joints 1-3 meet in one point, the shoulder S, and consecutive ones are
  perpendicular;
- joint 4's axis meets joint 3's at the elbow E and is perpendicular to the upper arm S→E;
- the axes of joints 5-7 meet in one point, the wrist W, consecutive ones perpendicular, and
  joint 5's axis runs through E (the forearm E→W), perpendicular to joint 4's.

Then every URDF joint's axis is one of the model chain's (design document, "Geometry") up to a
sign, in a frame where the chain's joints sit at values that are the URDF's zero plus an
offset. By the product of exponentials, equal joint lines at one configuration give equal forward
kinematics at all: ``T_urdf(q) = base · T_model(q + offsets) · tool``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InvalidInput

DEFAULT_TOLERANCE = (1e-6, 1e-6)
"""(m, rad): how far an axis may miss a point, or a right angle, and still count as SRS."""


@dataclass(frozen=True)
class SRSMapping:
    """An SRS chain in the model's terms.

    Attributes:
        lengths: (d_bs, d_se, d_ew, d_wf), m.
        signs: (7,) ±1.
        offsets: (7,) rad; model joint value = URDF joint value + offset.
        base: (4, 4) pose of the model frame in the URDF's base_link frame.
        tool: (4, 4) transform from the model's flange to the tip link (the caller's tool is
            not included).
        shoulder, elbow, wrist: (3,) the points S, E, W in the base_link frame, zero pose, m.
        flange: (3,) the model's flange point W + d_wf · (joint 7's model axis), same frame.
        notes: what was chosen where the URDF leaves a choice (e.g. a d_bs fallback).
    """

    lengths: tuple[float, float, float, float]
    signs: np.ndarray
    offsets: np.ndarray
    base: np.ndarray
    tool: np.ndarray
    shoulder: np.ndarray
    elbow: np.ndarray
    wrist: np.ndarray
    flange: np.ndarray
    notes: tuple[str, ...]


def as_tolerance(tolerance: object) -> tuple[float, float]:
    """``tolerance`` as (m, rad): one number for both, or a pair.

    Raises:
        InvalidInput: not one or two positive finite numbers.
    """
    try:
        values = np.atleast_1d(np.asarray(tolerance, dtype=float))
    except (TypeError, ValueError):
        values = np.array([np.nan])
    if values.shape == (1,):
        values = np.repeat(values, 2)
    if values.shape != (2,) or not np.isfinite(values).all() or (values <= 0.0).any():
        raise InvalidInput(
            f"tolerance: expected a positive number or a pair (m, rad), got {tolerance!r}"
        )
    return float(values[0]), float(values[1])


def detect_srs(
    axes: np.ndarray,
    points: np.ndarray,
    tip: np.ndarray,
    tolerance: tuple[float, float] = DEFAULT_TOLERANCE,
    names: tuple[str, ...] | None = None,
    mount: np.ndarray | None = None,
) -> SRSMapping:
    """Check seven zero-pose joint lines for the SRS structure and map them onto the model.

    Args:
        axes: (7, 3) unit joint axes in the base_link frame.
        points: (7, 3) a point on each axis (the joint frames' origins), m.
        tip: (4, 4) the tip link's zero pose in the base_link frame.
        tolerance: (m, rad) as :func:`as_tolerance`.
        names: the joints' names, for messages.
        mount: the pose of joint 1's parent link (4, 4); the model's base frame sits where its
            origin projects onto joint 1's axis. Default the base_link origin.

    Raises:
        InvalidInput: the chain is not SRS; the message names the first joint that breaks it and
            by how much (mm or degrees).
    """
    try:
        mapping = _detect(axes, points, tip, tolerance)
    except _NotSRS as exc:
        message, joint = exc.args
        if names is not None:
            message += f" (joint {joint} is {names[joint - 1]!r})"
        raise InvalidInput(message) from None
    return _map(*mapping, np.eye(4) if mount is None else np.asarray(mount, dtype=float))


class _NotSRS(Exception):
    """(message, 1-based joint number): raised inside :func:`_detect`, worded by the caller."""


def _detect(axes, points, tip, tolerance) -> tuple:
    tol_m, tol_rad = tolerance
    a = [np.asarray(v, dtype=float) / np.linalg.norm(v) for v in axes]
    p = [np.asarray(v, dtype=float) for v in points]
    label = [f"joint {i + 1}" for i in range(7)]

    def perpendicular(i: int, j: int, what: str) -> None:
        angle = math.degrees(math.acos(min(1.0, abs(float(a[i] @ a[j])))))
        if math.radians(90.0 - angle) > tol_rad:
            raise _NotSRS(
                f"{what}: {label[i]} and {label[j]} are not perpendicular ({angle:.1f}°); an SRS "
                "arm needs consecutive axes of a spherical joint at 90°",
                j + 1,
            )

    perpendicular(0, 1, "shoulder")
    S, gap = _meet(p[0], a[0], p[1], a[1])
    if gap > tol_m:
        raise _NotSRS(
            f"joints 1–3 do not meet in one point: the axis of {label[1]} misses the axis of "
            f"{label[0]} by {1e3 * gap:.1f} mm",
            2,
        )
    perpendicular(1, 2, "shoulder")
    miss = _line_distance(S, p[2], a[2])
    if miss > tol_m:
        raise _NotSRS(
            f"joints 1–3 do not meet in one point: the axis of {label[2]} misses the shoulder by "
            f"{1e3 * miss:.1f} mm",
            3,
        )
    if abs(float(a[2] @ a[3])) > 1.0 - 1e-12:
        raise _NotSRS(f"elbow: the axes of {label[2]} and {label[3]} are parallel", 4)
    E, gap = _meet(p[2], a[2], p[3], a[3])
    if gap > tol_m:
        raise _NotSRS(
            f"elbow: the axis of {label[3]} misses the upper arm (the axis of {label[2]}) by "
            f"{1e3 * gap:.1f} mm",
            4,
        )
    d_se = float(np.linalg.norm(E - S))
    if d_se <= tol_m:
        raise _NotSRS(f"elbow: the axis of {label[3]} runs through the shoulder (d_se = 0)", 4)
    upper = (E - S) / d_se
    angle = math.degrees(math.acos(min(1.0, abs(float(upper @ a[3])))))
    if math.radians(90.0 - angle) > tol_rad:
        raise _NotSRS(f"joint 4's axis is not perpendicular to the upper arm ({angle:.1f}°)", 4)
    perpendicular(4, 5, "wrist")
    W, gap = _meet(p[4], a[4], p[5], a[5])
    if gap > tol_m:
        raise _NotSRS(
            f"joints 5–7 do not meet in one point: the axis of {label[5]} misses the axis of "
            f"{label[4]} by {1e3 * gap:.1f} mm",
            6,
        )
    miss = _line_distance(E, p[4], a[4])
    if miss > tol_m:
        raise _NotSRS(
            f"elbow: the axis of {label[4]} misses the elbow by {1e3 * miss:.1f} mm; the forearm "
            "must run along it",
            5,
        )
    d_ew = float(np.linalg.norm(W - E))
    if d_ew <= tol_m:
        raise _NotSRS(f"wrist: the wrist point lies on the elbow (d_ew = 0, {label[4]})", 5)
    fore = (W - E) / d_ew
    angle = math.degrees(math.acos(min(1.0, abs(float(fore @ a[3])))))
    if math.radians(90.0 - angle) > tol_rad:
        raise _NotSRS(f"joint 4's axis is not perpendicular to the forearm ({angle:.1f}°)", 4)
    perpendicular(5, 6, "wrist")
    miss = _line_distance(W, p[6], a[6])
    if miss > tol_m:
        raise _NotSRS(
            f"joints 5–7 do not meet in one point: the axis of {label[6]} misses the wrist by "
            f"{1e3 * miss:.1f} mm",
            7,
        )
    return a, S, E, W, upper, fore, np.asarray(tip, dtype=float)


def _map(a, S, E, W, upper, fore, tip, mount) -> SRSMapping:
    """Signs, offsets, base and tool for lines already known to be SRS.

    The model frames are built joint by joint at the URDF's zero pose: each joint's model axis
    is its URDF axis times the sign, and each free sign is the one that keeps the next joint's
    offset smallest (zero when the URDF follows the model's convention).
    """
    notes = []
    origin = mount[:3, 3]
    rise = float(a[0] @ (S - origin))
    s1 = -1.0 if rise < 0.0 else 1.0
    z = s1 * a[0]
    d_bs = abs(rise)
    # The model's base frame: z along joint 1, y along joint 2 (no joint-1 offset), the sign of
    # y chosen to keep the base as close as possible to joint 1's parent link's frame.
    candidates = []
    for s2 in (1.0, -1.0):
        y = s2 * a[1]
        y = y - (y @ z) * z
        y /= np.linalg.norm(y)
        R = np.column_stack([np.cross(y, z), y, z])
        candidates.append((float(np.trace(mount[:3, :3].T @ R)), s2, R))
    _, s2, R = max(candidates, key=lambda c: c[0])
    if d_bs < 1e-3:
        # The base_link origin lies (nearly) level with the shoulder on joint 1's axis; the model
        # needs d_bs > 0, and only the base column's capsule depends on it.
        d_bs = 0.1 * float(np.linalg.norm(E - S))
        notes.append(
            f"d_bs: joint 1's parent link is level with the shoulder; d_bs set to {d_bs:.4g} m"
        )
    base = np.eye(4)
    base[:3, :3] = R
    base[:3, 3] = S - d_bs * z
    signs = np.ones(7)
    signs[0], signs[1] = s1, s2
    theta = np.zeros(7)  # model joint values at the URDF zero
    F = R.copy()
    # Joint 2 turns z onto the upper arm, about y.
    theta[1] = _angle_about(F[:, 2], upper, F[:, 1])
    F = F @ _ry(theta[1])
    signs[2] = 1.0 if a[2] @ F[:, 2] >= 0.0 else -1.0
    # Joint 3 turns y onto joint 4's axis (sign chosen for the smaller turn).
    signs[3] = 1.0 if a[3] @ F[:, 1] >= 0.0 else -1.0
    theta[2] = _angle_about(F[:, 1], signs[3] * a[3], F[:, 2])
    F = F @ _rz(theta[2])
    theta[3] = _angle_about(F[:, 2], fore, F[:, 1])
    F = F @ _ry(theta[3])
    signs[4] = 1.0 if a[4] @ F[:, 2] >= 0.0 else -1.0
    signs[5] = 1.0 if a[5] @ F[:, 1] >= 0.0 else -1.0
    theta[4] = _angle_about(F[:, 1], signs[5] * a[5], F[:, 2])
    F = F @ _rz(theta[4])
    signs[6] = 1.0 if a[6] @ F[:, 2] >= 0.0 else -1.0
    theta[5] = _angle_about(F[:, 2], signs[6] * a[6], F[:, 1])
    F = F @ _ry(theta[5])
    # Joint 7's zero is free: the tool takes up its turn.
    hand = F[:, 2]
    d_wf = float(hand @ (tip[:3, 3] - W))
    if d_wf < 1e-3:
        d_wf = 0.1 * float(np.linalg.norm(W - E))
        notes.append(
            f"d_wf: the tip link is not beyond the wrist along joint 7's axis; d_wf set to "
            f"{d_wf:.4g} m and the tool transform takes up the rest"
        )
    flange = np.eye(4)
    flange[:3, :3] = F
    flange[:3, 3] = W + d_wf * hand
    tool = np.linalg.inv(flange) @ tip
    offsets = signs * theta  # θ = s (q + offset) at q = 0
    offsets = np.where(np.abs(offsets) < 1e-15, 0.0, offsets)
    lengths = (d_bs, float(np.linalg.norm(E - S)), float(np.linalg.norm(W - E)), d_wf)
    return SRSMapping(lengths, signs, offsets, base, tool, S, E, W, flange[:3, 3], tuple(notes))


def _meet(p1: np.ndarray, a1: np.ndarray, p2: np.ndarray, a2: np.ndarray):
    """The midpoint of the common perpendicular of two non-parallel lines, and its length."""
    w = p1 - p2
    b = float(a1 @ a2)
    d, e = float(a1 @ w), float(a2 @ w)
    den = 1.0 - b * b
    if den < 1e-24:
        return p1, _line_distance(p1, p2, a2)
    t1 = (b * e - d) / den
    t2 = (e - b * d) / den
    c1, c2 = p1 + t1 * a1, p2 + t2 * a2
    return 0.5 * (c1 + c2), float(np.linalg.norm(c1 - c2))


def _line_distance(x: np.ndarray, p: np.ndarray, a: np.ndarray) -> float:
    """Distance from point x to the line through p along unit a."""
    w = x - p
    return float(np.linalg.norm(w - (w @ a) * a))


def _angle_about(u: np.ndarray, v: np.ndarray, k: np.ndarray) -> float:
    """The angle (rad) turning unit u onto unit v about unit k (both normal to k)."""
    return math.atan2(float(np.cross(u, v) @ k), float(u @ v))


def _rz(t: float) -> np.ndarray:
    c, s = math.cos(t), math.sin(t)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _ry(t: float) -> np.ndarray:
    c, s = math.cos(t), math.sin(t)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
