"""Cartesian path generators: lines, arcs, via-point paths and pose tables read from CSV.

Every generator returns ``(poses, times)``: TCP poses (N, 4, 4) in the base frame (m) and their
strictly increasing times (N,) in s, starting at 0 (CSV tables keep their own times).
Positions are interpolated linearly (or rotated, for arcs) and orientations by spherical linear
interpolation (slerp), which turns at constant angular speed along the shortest rotation.

Errors are :class:`resolver.InvalidInput` whose message starts with the argument at fault, so
callers such as :mod:`resolver.problem` can prefix their own field path.
"""

from __future__ import annotations

import csv
import math
import re
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from ..errors import InvalidInput
from ..model.pose import as_pose_array
from ..validate import brief, finite_number
from .limits import DEFAULT_LIMITS, Limits, read_bounded

CSV_NAMES = ("t", "x", "y", "z", "qw", "qx", "qy", "qz")
"""The columns a pose table must have, in any order; the quaternion is named by component, so
scalar-first and scalar-last files read alike."""


def interpolate(start: np.ndarray, end: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Poses between two poses: position by linear interpolation, orientation by slerp.

    Args:
        start, end: 4×4 poses.
        s: (N,) path parameters in [0, 1]; 0 gives ``start`` and 1 gives ``end``.

    Returns:
        (N, 4, 4) poses.
    """
    s = np.asarray(s, dtype=float)
    A, B = as_pose_array(np.stack([start, end]), "poses")
    slerp = Slerp([0.0, 1.0], Rotation.from_matrix(np.stack([A[:3, :3], B[:3, :3]])))
    out = np.zeros((s.size, 4, 4))
    out[:, :3, :3] = slerp(s).as_matrix()
    out[:, :3, 3] = (1.0 - s)[:, None] * A[:3, 3] + s[:, None] * B[:3, 3]
    out[:, 3, 3] = 1.0
    # Slerp returns the keys up to rounding; the ends are given exactly.
    out[s == 0.0] = A
    out[s == 1.0] = B
    return out


def line(
    start: np.ndarray,
    end: np.ndarray,
    samples: int,
    *,
    speed: float | None = None,
    duration: float | None = None,
    limits: Limits = DEFAULT_LIMITS,
) -> tuple[np.ndarray, np.ndarray]:
    """A straight line from ``start`` to ``end`` at constant speed, orientation by slerp.

    Args:
        start, end: 4×4 TCP poses.
        samples: number of poses N ≥ 2, both ends included, equally spaced in time and distance.
        speed: TCP speed in m/s; or
        duration: total time in s (needed when the position does not change).
        limits: ``samples`` may not exceed ``limits.waypoints``.

    Returns:
        poses (N, 4, 4) and times (N,) in s from 0.
    """
    A, B = as_pose_array(np.stack([start, end]), "start/end")
    length = float(np.linalg.norm(B[:3, 3] - A[:3, 3]))
    total = _duration(length, speed, duration, "the line")
    s = np.linspace(0.0, 1.0, _samples(samples, "samples", limits=limits))
    return interpolate(A, B, s), total * s


def arc(
    start: np.ndarray,
    center: Sequence[float],
    axis: Sequence[float],
    angle: float,
    samples: int,
    duration: float,
    *,
    limits: Limits = DEFAULT_LIMITS,
) -> tuple[np.ndarray, np.ndarray]:
    """The start pose rotated about an axis through a centre point, at constant angular speed.

    Position and orientation turn together, so a tool that points at the axis keeps pointing
    at it.

    Args:
        start: 4×4 TCP pose at the beginning of the arc.
        center: (3,) a point on the rotation axis, m.
        axis: (3,) the axis direction (normalised here); the arc turns right-handed about it.
        angle: total rotation in rad, non-zero (negative turns the other way).
        samples: number of poses N ≥ 2, both ends included.
        duration: total time in s.
        limits: ``samples`` may not exceed ``limits.waypoints``.

    Returns:
        poses (N, 4, 4) and times (N,) in s from 0.
    """
    T0 = as_pose_array(start, "start")[0]
    c = _vector(center, "center")
    u = _vector(axis, "axis")
    norm = float(np.linalg.norm(u))
    if norm < 1e-9:
        raise InvalidInput(f"axis: expected a non-zero direction, got {u.tolist()}")
    what = "a finite non-zero angle in rad"
    angle = finite_number(angle, "angle", what)
    if angle == 0.0:
        raise InvalidInput(f"angle: expected {what}, got 0")
    total = _positive(duration, "duration", "s")
    s = np.linspace(0.0, 1.0, _samples(samples, "samples", limits=limits))
    turn = Rotation.from_rotvec(np.outer(s * angle, u / norm)).as_matrix()
    out = np.zeros((s.size, 4, 4))
    out[:, :3, :3] = turn @ T0[:3, :3]
    out[:, :3, 3] = c + turn @ (T0[:3, 3] - c)
    out[:, 3, 3] = 1.0
    out[0] = T0
    return out, total * s


def via(
    points: Sequence[np.ndarray],
    speed: float,
    *,
    samples_per_segment: int | None = None,
    dt: float | None = None,
    limits: Limits = DEFAULT_LIMITS,
) -> tuple[np.ndarray, np.ndarray]:
    """Straight segments through via poses at constant TCP speed, orientation slerped per segment.

    Every via pose is a sample, so corners are kept exactly.

    Args:
        points: K ≥ 2 via poses (4×4 each); consecutive positions must differ.
        speed: TCP speed in m/s along the segments.
        samples_per_segment: steps per segment (≥ 1); or
        dt: largest time step in s: each segment gets ``ceil(duration / dt)`` equal steps.
        limits: the whole path's poses, counted before any is made, may not exceed
            ``limits.waypoints``.

    Returns:
        poses (N, 4, 4) and times (N,) in s from 0.
    """
    P = as_pose_array(np.asarray(points, dtype=float), "points")
    if len(P) < 2:
        raise InvalidInput(f"points: expected at least 2 via poses, got {len(P)}")
    v = _positive(speed, "speed", "m/s")
    if (samples_per_segment is None) == (dt is None):
        raise InvalidInput("samples_per_segment: give samples_per_segment or dt, exactly one")
    if dt is not None:
        dt = _positive(dt, "dt", "s")
    else:
        samples_per_segment = _samples(
            samples_per_segment, "samples_per_segment", minimum=1, limits=limits
        )
    plan, total = [], 1
    for k in range(1, len(P)):
        length = float(np.linalg.norm(P[k, :3, 3] - P[k - 1, :3, 3]))
        if length == 0.0:
            raise InvalidInput(
                f"points[{k}]: has the position of points[{k - 1}]; a segment at constant speed "
                "needs a length"
            )
        seconds = length / v
        ratio = seconds / dt if dt is not None else 0.0
        if not math.isfinite(ratio):
            raise InvalidInput(f"dt: {dt!r} s gives no finite number of steps for points[{k}]")
        steps = samples_per_segment if dt is None else max(1, math.ceil(ratio - 1e-9))
        total += steps
        plan.append((k, seconds, steps))
    # Counted before any pose is made: a typo in a via point must not take all the memory.
    limits.check("waypoints", total, "points", "the path would have poses:")
    poses, times, t0 = [P[:1]], [np.zeros(1)], 0.0
    for k, seconds, steps in plan:
        s = np.arange(1, steps + 1) / steps
        poses.append(interpolate(P[k - 1], P[k], s))
        times.append(t0 + seconds * s)
        t0 += seconds
    return np.concatenate(poses), np.concatenate(times)


def read_csv(
    path: str | Path,
    columns: str | Sequence[str] = CSV_NAMES,
    *,
    limits: Limits = DEFAULT_LIMITS,
) -> tuple[np.ndarray, np.ndarray]:
    """Read a table of timed poses: a header row, then one pose per row.

    Args:
        path: the CSV file (comma separated, UTF-8); a regular file of at most
            ``limits.data_bytes`` (FIFOs and devices are refused before reading).
        columns: the column names to read, as a list or a comma-separated string: each of
            ``t, x, y, z, qw, qx, qy, qz`` exactly once, in the order they appear in the header.
            Other header columns are ignored. Times in s, positions in m; each quaternion is
            normalised. Numbers are plain decimals (``0.25``, ``-1e-3``); Python's ``0.2_44``,
            ``inf`` and ``nan`` are refused.
        limits: the file size and the number of rows (``limits.waypoints``) allowed.

    Returns:
        poses (N, 4, 4) and times (N,) in s, as in the file.

    Raises:
        InvalidInput: a missing or non-regular file, one too large, a header that differs from
            ``columns``, a row that is not all numbers, a zero quaternion or times that do not
            increase; the message names the file, the line and the column, but never repeats
            the file's contents (it may be any file).
    """
    names = _column_names(columns)
    path = Path(path)
    raw = read_bounded(path, limits.data_bytes, "file", "data_bytes")
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise InvalidInput(
            f"file: {path.name} is not UTF-8 text (byte {exc.start}); expected a CSV table"
        ) from None
    limits.check("waypoints", text.count("\n") - 1, "file", f"{path.name} has rows:")
    try:
        rows = list(csv.reader(text.splitlines()))
    except csv.Error as exc:
        raise InvalidInput(f"file: {path.name} is not a CSV table ({exc})") from None
    if not rows:
        raise InvalidInput(f"file: {path.name} is empty, expected a header row")
    header = [h.strip() for h in rows[0]]
    missing = [n for n in names if n not in header]
    if missing:
        raise InvalidInput(
            f"columns: {', '.join(missing)} not in the header of {path.name} (its first line, "
            f"{len(header)} column(s), is not repeated here)"
        )
    found = sorted(names, key=header.index)
    if found != names:
        raise InvalidInput(
            f"columns: the header of {path.name} has them in the order {', '.join(found)}, "
            f"not {', '.join(names)}"
        )
    index = [header.index(n) for n in CSV_NAMES]
    table = []
    for line_number, row in enumerate(rows[1:], start=2):
        if not any(cell.strip() for cell in row):
            continue  # blank lines, typically at the end of the file
        values = []
        for name, i in zip(CSV_NAMES, index, strict=True):
            cell = row[i].strip() if i < len(row) else ""
            if not _DECIMAL.fullmatch(cell):
                what = "is missing" if i >= len(row) else "is not a plain decimal number"
                raise InvalidInput(
                    f"file: {path.name} line {line_number}: expected numbers; column {name} {what}"
                )
            values.append(float(cell))
        if not all(math.isfinite(v) for v in values):
            raise InvalidInput(f"file: {path.name} line {line_number}: non-finite value")
        table.append(values)
    if not table:
        raise InvalidInput(f"file: {path.name} has a header but no poses")
    data = np.array(table)
    times, wxyz = data[:, 0], data[:, 4:8]
    norms = np.linalg.norm(wxyz, axis=1)
    if (norms < 1e-9).any():
        k = int(np.flatnonzero(norms < 1e-9)[0])
        raise InvalidInput(f"file: {path.name} line {k + 2}: the quaternion is zero")
    steps = np.diff(times)
    if (steps <= 0.0).any():
        k = int(np.flatnonzero(steps <= 0.0)[0]) + 1
        raise InvalidInput(
            f"file: {path.name} line {k + 2}: t = {times[k]:g} s does not increase on the "
            f"previous row's {times[k - 1]:g} s"
        )
    poses = np.zeros((len(data), 4, 4))
    poses[:, :3, :3] = Rotation.from_quat(np.roll(wxyz / norms[:, None], -1, axis=1)).as_matrix()
    poses[:, :3, 3] = data[:, 1:4]
    poses[:, 3, 3] = 1.0
    return poses, times


_DECIMAL = re.compile(r"[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
"""A plain decimal number: what float() accepts minus underscores, inf, nan and whitespace."""


def _column_names(columns: str | Sequence[str]) -> list[str]:
    names = columns.split(",") if isinstance(columns, str) else list(columns)
    names = [n.strip() for n in names]
    if sorted(names) != sorted(CSV_NAMES):
        raise InvalidInput(
            f"columns: expected each of {', '.join(CSV_NAMES)} exactly once, got {', '.join(names)}"
        )
    return names


def _duration(length: float, speed: float | None, duration: float | None, what: str) -> float:
    if (speed is None) == (duration is None):
        raise InvalidInput("speed: give speed (m/s) or duration (s), exactly one")
    if duration is not None:
        return _positive(duration, "duration", "s")
    v = _positive(speed, "speed", "m/s")
    if length == 0.0:
        raise InvalidInput(f"speed: {what} has zero length, so give a duration (s) instead")
    return length / v


def _positive(value: float, name: str, unit: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0.0:
        raise InvalidInput(f"{name}: expected a positive number in {unit}, got {brief(value)}")
    return finite_number(value, name, f"a finite number in {unit}")


def _samples(value: int, name: str, minimum: int = 2, limits: Limits = DEFAULT_LIMITS) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise InvalidInput(f"{name}: expected an integer ≥ {minimum}, got {brief(value)}")
    limits.check("waypoints", int(value), name, "asks for poses:")
    return int(value)


def _vector(value: Sequence[float], name: str) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise InvalidInput(f"{name}: expected 3 finite numbers, got {brief(value)}") from None
    if arr.shape != (3,) or not np.isfinite(arr).all():
        raise InvalidInput(f"{name}: expected 3 finite numbers, got {brief(value)}")
    return arr
