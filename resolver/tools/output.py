"""Writing a :class:`~resolver.trajectory.Resolution` to files, and reading the files back.

The format follows the file's extension:

- ``.json``: the whole result (times, joint values, velocities and accelerations, α, the
  configuration, clearance, status and report), tagged with ``schema_version``.
- ``.csv``: one row per waypoint, ``t,q1,...,q7,alpha``, for spreadsheets and plotting tools.
- ``.npz``: the arrays of the JSON file through :func:`numpy.savez`, for fast reloading.
- ``.ros.json``: a ``trajectory_msgs/JointTrajectory`` message (ROS 2 field names) as JSON, ready
  for rosbridge or a small publisher script.

Units are those of the result: s, rad, rad/s, rad/s², m. JSON has no NaN or infinity, so every
non-finite value is written as ``null``; the files are strict JSON that any parser accepts.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import InvalidInput
from ..model.arm import Arm
from ..path.result import Resolution

if TYPE_CHECKING:
    from os import PathLike


SCHEMA_VERSION = 1
"""Version of the ``.json`` and ``.npz`` layouts; bumped whenever a field changes meaning."""

FORMATS = (".ros.json", ".json", ".csv", ".npz")
"""Supported extensions, the double suffix first because ``.ros.json`` also ends in ``.json``."""

DEFAULT_JOINT_NAMES = tuple(f"iiwa_joint_{i}" for i in range(1, 8))
"""Joint names of the ROS iiwa description, used when no arm is given."""

CSV_HEADER = ",".join(["t", *(f"q{i}" for i in range(1, 8)), "alpha"])

CONFIG_FIELDS = ("shoulder", "elbow", "wrist", "index")

_ARRAYS = ("t", "q", "qd", "qdd", "alpha", "clearance")


def write_result(res: Resolution, path: str | PathLike[str], arm: Arm | None = None) -> Path:
    """Write a resolution in the format given by the extension of ``path``.

    Args:
        res: the result of :func:`resolver.resolve`; failed results are written too, with their
            NaN values as ``null`` (JSON) or ``nan`` (CSV, NPZ).
        path: destination ending in ``.json``, ``.csv``, ``.npz`` or ``.ros.json``.
        arm: optional arm; its name goes into the JSON and NPZ files and names the ROS joints
            (``<name>_joint_<i>``). Without it the ROS joints are ``iiwa_joint_1..7``.

    Returns:
        The path written.

    Raises:
        InvalidInput: the extension is not one of :data:`FORMATS`.
    """
    target = Path(path)
    kind = _format_of(target)
    if kind == ".ros.json":
        _write_json(target, _ros_message(res, arm))
    elif kind == ".json":
        _write_json(target, _result_dict(res, arm))
    elif kind == ".csv":
        table = np.column_stack([res.t, res.q, res.alpha])
        # %.17g keeps every float64 bit, so reading back gives the identical numbers.
        np.savetxt(target, table, fmt="%.17g", delimiter=",", header=CSV_HEADER, comments="")
    else:
        # Through a file object: given a name, numpy appends ".npz" to one ending in ".NPZ".
        with target.open("wb") as f:
            np.savez(f, **_npz_arrays(res, arm))
    return target


def read_result(path: str | PathLike[str]) -> dict[str, Any]:
    """Read a file written by :func:`write_result` back into numpy arrays.

    Args:
        path: a ``.json``, ``.csv``, ``.npz`` or ``.ros.json`` file.

    Returns:
        A dict of the file's contents, with (N,) or (N, 7) float arrays and NaN where the file
        holds ``null``:

        - ``.json`` and ``.npz``: ``schema_version``, ``t``, ``q``, ``qd``, ``qdd``,
          ``alpha``, ``clearance`` (inf where the result had joint values but no
          obstacle to measure), ``config`` (a dict of shoulder, elbow, wrist, index, or None),
          ``status``, ``ok``, ``report`` and ``arm`` (a name or None).
        - ``.csv``: ``t``, ``q`` and ``alpha``.
        - ``.ros.json``: ``joint_names``, ``t`` (time from the first point, s), ``q``, ``qd``
          and ``qdd``.

    Raises:
        InvalidInput: an unsupported extension, or a file whose contents are not what
            :func:`write_result` writes (the message names the file and the problem).
    """
    source = Path(path)
    kind = _format_of(source)
    if kind == ".ros.json":
        return _read_ros(source)
    if kind == ".json":
        return _read_json(source)
    if kind == ".csv":
        return _read_csv(source)
    return _read_npz(source)


# ---------------------------------------------------------------- formats


def _format_of(path: Path) -> str:
    name = path.name.lower()
    for suffix in FORMATS:
        if name.endswith(suffix):
            return suffix
    raise InvalidInput(
        f"path: cannot tell the format of {str(path)!r}; expected a name ending in one of "
        f"{', '.join(FORMATS)}"
    )


def _write_json(path: Path, data: dict[str, Any]) -> None:
    # allow_nan=False makes a NaN that slipped past the null conversion an error, never a
    # non-standard NaN token in the file.
    text = json.dumps(data, allow_nan=False, ensure_ascii=False)
    path.write_text(text + "\n", encoding="utf-8")


def _load_json(path: Path) -> dict[str, Any]:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise InvalidInput(f"{path}: not valid JSON: {exc}") from None
    if not isinstance(data, dict):
        raise InvalidInput(f"{path}: expected a JSON object, got {type(data).__name__}")
    return data


def config_dict(res: Resolution) -> dict[str, int] | None:
    cfg = res.config
    if cfg is None:
        return None
    return dict(zip(CONFIG_FIELDS, (cfg.shoulder, cfg.elbow, cfg.wrist, cfg.index), strict=True))


def _result_dict(res: Resolution, arm: Arm | None) -> dict[str, Any]:
    data: dict[str, Any] = {"schema_version": SCHEMA_VERSION}
    data.update({name: _nullable(getattr(res, name)) for name in _ARRAYS})
    data.update(
        config=config_dict(res),
        status=res.status.value,
        ok=bool(res.ok),
        report=res.report,
        arm=None if arm is None else arm.name,
    )
    return data


def _read_json(path: Path) -> dict[str, Any]:
    data = _load_json(path)
    _check_version(path, data.get("schema_version"))
    _check_fields(path, data, (*_ARRAYS, "config", "status", "ok", "report"))
    out = dict(data)
    for name in _ARRAYS:
        out[name] = _array(data[name], path, name)
    out["clearance"] = _clearance_back(out["clearance"], out["q"])
    out.setdefault("arm", None)
    return out


def _npz_arrays(res: Resolution, arm: Arm | None) -> dict[str, np.ndarray]:
    cfg = config_dict(res)
    arrays = {name: np.asarray(getattr(res, name), dtype=float) for name in _ARRAYS}
    arrays.update(
        schema_version=np.array(SCHEMA_VERSION),
        # An empty array stands for "no configuration": npz holds arrays only, and a None
        # would need pickling, which np.load refuses by default.
        config=np.array([] if cfg is None else list(cfg.values()), dtype=int),
        status=np.array(res.status.value),
        ok=np.array(bool(res.ok)),
        report=np.array(res.report),
        arm=np.array("" if arm is None else arm.name),
    )
    return arrays


def _read_npz(path: Path) -> dict[str, Any]:
    with np.load(path) as npz:
        stored = {name: npz[name] for name in npz.files}
    _check_version(path, int(stored["schema_version"]) if "schema_version" in stored else None)
    _check_fields(path, stored, (*_ARRAYS, "config", "status", "ok", "report", "arm"))
    out: dict[str, Any] = {"schema_version": SCHEMA_VERSION}
    out.update({name: stored[name] for name in _ARRAYS})
    values = stored["config"].tolist()
    out["config"] = dict(zip(CONFIG_FIELDS, values, strict=True)) if values else None
    out.update(
        status=str(stored["status"]),
        ok=bool(stored["ok"]),
        report=str(stored["report"]),
        arm=str(stored["arm"]) or None,
    )
    return out


def _read_csv(path: Path) -> dict[str, Any]:
    with path.open() as f:
        header = f.readline().strip()
    if header != CSV_HEADER:
        raise InvalidInput(f"{path}: expected the header {CSV_HEADER!r}, got {header!r}")
    table = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return {"t": table[:, 0], "q": table[:, 1:8], "alpha": table[:, 8]}


def _ros_message(res: Resolution, arm: Arm | None) -> dict[str, Any]:
    names = DEFAULT_JOINT_NAMES if arm is None else [f"{arm.name}_joint_{i}" for i in range(1, 8)]
    points = [
        {
            "positions": _nullable(q),
            "velocities": _nullable(qd),
            "accelerations": _nullable(qdd),
            "time_from_start": _duration(float(t - res.t[0])),
        }
        for q, qd, qdd, t in zip(res.q, res.qd, res.qdd, res.t, strict=True)
    ]
    return {"joint_names": list(names), "points": points}


def _read_ros(path: Path) -> dict[str, Any]:
    data = _load_json(path)
    try:
        points = data["points"]
        stamps = [p["time_from_start"] for p in points]
        return {
            "joint_names": list(data["joint_names"]),
            "t": np.array([s["sec"] + 1e-9 * s["nanosec"] for s in stamps]),
            "q": _array([p["positions"] for p in points], path, "positions"),
            "qd": _array([p["velocities"] for p in points], path, "velocities"),
            "qdd": _array([p["accelerations"] for p in points], path, "accelerations"),
        }
    except (KeyError, TypeError) as exc:
        raise InvalidInput(f"{path}: not a JointTrajectory message: missing {exc}") from None


def _duration(seconds: float) -> dict[str, int]:
    """A builtin_interfaces/Duration: whole seconds and nanoseconds in [0, 1e9)."""
    total = round(seconds * 1e9)  # integer nanoseconds, so sec and nanosec never disagree
    sec, nanosec = divmod(total, 1_000_000_000)
    return {"sec": int(sec), "nanosec": int(nanosec)}


# ---------------------------------------------------------------- values


def _nullable(values: np.ndarray) -> list[Any]:
    """Nested lists of floats, with None for NaN and ±inf (JSON has no such numbers)."""
    a = np.asarray(values, dtype=float)
    out = a.astype(object)  # Python floats, which json writes with full precision
    out[~np.isfinite(a)] = None
    return out.tolist()


def _array(values: Any, path: Path, name: str) -> np.ndarray:
    try:
        return np.array(values, dtype=float)  # None becomes NaN
    except (TypeError, ValueError):
        raise InvalidInput(f"{path}: field {name!r} is not an array of numbers") from None


def _clearance_back(clearance: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Undo the null of the clearance: inf where joint values exist, NaN where they do not.

    The writer cannot tell the two apart in JSON. A waypoint with joint values always has a
    measured clearance, which is only non-finite (inf) when there was no obstacle; without
    joint values (a failed result) nothing was measured.
    """
    solved = np.isfinite(q).all(axis=1)
    return np.where(np.isnan(clearance) & solved, math.inf, clearance)


def _check_fields(path: Path, data: dict[str, Any], names: tuple[str, ...]) -> None:
    missing = [name for name in names if name not in data]
    if missing:
        raise InvalidInput(f"{path}: missing field(s) {', '.join(missing)}")


def _check_version(path: Path, version: object) -> None:
    if version != SCHEMA_VERSION:
        raise InvalidInput(
            f"{path}: schema_version {version!r} is not supported, expected {SCHEMA_VERSION}"
        )
