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

Every file is written atomically: into a temporary file in the same folder, flushed to disk and
then renamed over the destination, so a crash or a kill at any moment leaves either the old file
or the new one, complete. :func:`read_result` refuses incomplete files: a JSON or NPZ file cut
short does not parse (NPZ members also carry CRCs), and a CSV file ends in a line
``# end: N rows`` that a cut file lacks.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import tempfile
import zipfile
import zlib
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import InvalidInput
from ..model.arm import Arm
from ..path.result import Resolution
from ..validate import brief

if TYPE_CHECKING:
    from os import PathLike


SCHEMA_VERSION = 1
"""Version of the ``.json`` and ``.npz`` layouts; bumped whenever a field changes meaning."""

FORMATS = (".ros.json", ".json", ".csv", ".npz")
"""Supported extensions, the double suffix first because ``.ros.json`` also ends in ``.json``."""

DEFAULT_JOINT_NAMES = tuple(f"iiwa_joint_{i}" for i in range(1, 8))
"""Joint names of the ROS iiwa description, used when no arm is given."""

CSV_HEADER = ",".join(["t", *(f"q{i}" for i in range(1, 8)), "alpha"])

CSV_TRAILER = "# end: {rows} rows"
"""Last line of a CSV file; its absence or a wrong count means the file was cut short."""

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
        OSError: the file cannot be written (missing folder, a directory, no permission,
            disk full); the destination is then left as it was.
    """
    if not isinstance(res, Resolution):
        raise InvalidInput(f"res: expected a Resolution, got {type(res).__name__}")
    if arm is not None and not isinstance(arm, Arm):
        raise InvalidInput(f"arm: expected an rs.Arm or None, got {type(arm).__name__}")
    target = _as_path(path)
    kind = _format_of(target)
    if kind == ".ros.json":
        data = _json_bytes(_ros_message(res, arm))
        _atomic_write(target, lambda f: f.write(data))
    elif kind == ".json":
        data = _json_bytes(_result_dict(res, arm))
        _atomic_write(target, lambda f: f.write(data))
    elif kind == ".csv":
        table = np.column_stack([res.t, res.q, res.alpha])
        trailer = CSV_TRAILER.format(rows=len(table))

        def csv(f):
            # %.17g keeps every float64 bit, so reading back gives the identical numbers.
            np.savetxt(f, table, fmt="%.17g", delimiter=",", header=CSV_HEADER, comments="")
            f.write((trailer + "\n").encode("ascii"))

        _atomic_write(target, csv)
    else:
        # Through a file object: given a name, numpy appends ".npz" to one ending in ".NPZ".
        arrays = _npz_arrays(res, arm)
        _atomic_write(target, lambda f: np.savez(f, **arrays))
    return target


def check_destination(path: str | PathLike[str]) -> Path:
    """Check, before any work, that :func:`write_result` could write ``path``: a known
    extension, an existing folder, and not a directory itself.

    Raises:
        InvalidInput: the extension is not one of :data:`FORMATS`.
        OSError: the folder is missing or not writable, or ``path`` is a directory.
    """
    target = _as_path(path)
    _format_of(target)
    folder = target.parent
    if not folder.is_dir():
        raise FileNotFoundError(f"{target}: the folder {str(folder)!r} does not exist")
    if target.is_dir():
        raise IsADirectoryError(f"{target}: is a directory")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise PermissionError(f"{target}: the folder {str(folder)!r} is not writable")
    return target


def _atomic_write(target: Path, write) -> None:
    """Run ``write(binary file)`` on a temporary file next to ``target``, flush it to disk and
    rename it over ``target`` (atomic on POSIX and Windows): readers and crashes see the old
    file or the new one, never a part. The temporary file is removed on any failure."""
    if target.is_dir():
        raise IsADirectoryError(f"{target}: is a directory")
    fd, temp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        # mkstemp makes the file private (0600); give it the mode a plain open would.
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(temp, 0o666 & ~umask)
        os.replace(temp, target)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(temp)
        raise
    with contextlib.suppress(OSError):  # make the rename itself durable where the OS allows it
        dir_fd = os.open(target.parent, os.O_RDONLY)
        try:
            os.fsync(dir_fd)
        finally:
            os.close(dir_fd)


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
    source = _as_path(path)
    kind = _format_of(source)
    if not source.is_file():
        raise InvalidInput(f"{source}: not a regular file (or it does not exist)")
    reader = {".ros.json": _read_ros, ".json": _read_json, ".csv": _read_csv}.get(kind, _read_npz)
    try:
        return reader(source)
    except InvalidInput:
        raise
    except (
        OSError,
        ValueError,
        TypeError,
        KeyError,
        IndexError,
        AttributeError,
        EOFError,
        NotImplementedError,  # zipfile: an unknown compression method
        RuntimeError,  # zipfile: an encrypted or otherwise unreadable member
        RecursionError,
        OverflowError,
        zipfile.BadZipFile,
        zlib.error,
    ) as exc:
        # Corrupted or foreign files: one message naming the file, never a traceback.
        raise InvalidInput(
            f"{source}: not a complete {kind} file written by write_result ({type(exc).__name__})"
        ) from None


# ---------------------------------------------------------------- formats


def _as_path(path: object) -> Path:
    if not isinstance(path, (str, os.PathLike)) or not str(path):
        raise InvalidInput(f"path: expected a file name, got {brief(path)}")
    return Path(path)


def _format_of(path: Path) -> str:
    name = path.name.lower()
    for suffix in FORMATS:
        if name.endswith(suffix):
            return suffix
    raise InvalidInput(
        f"path: cannot tell the format of {str(path)!r}; expected a name ending in one of "
        f"{', '.join(FORMATS)}"
    )


def _json_bytes(data: dict[str, Any]) -> bytes:
    # allow_nan=False makes a NaN that slipped past the null conversion an error, never a
    # non-standard NaN token in the file.
    text = json.dumps(data, allow_nan=False, ensure_ascii=False)
    return (text + "\n").encode("utf-8")


def _load_json(path: Path) -> dict[str, Any]:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise InvalidInput(f"{path}: not valid JSON (cut short?): {exc}") from None
    except UnicodeDecodeError:
        raise InvalidInput(f"{path}: not UTF-8 text") from None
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
    _check_shapes(path, out)
    config = data["config"]
    if config is not None and (
        not isinstance(config, dict) or sorted(config) != sorted(CONFIG_FIELDS)
    ):
        raise InvalidInput(f"{path}: field 'config' is not a configuration")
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
    with np.load(path, allow_pickle=False) as npz:
        stored = {name: npz[name] for name in npz.files}  # CRCs are checked as members load
    _check_version(path, int(stored["schema_version"]) if "schema_version" in stored else None)
    _check_fields(path, stored, (*_ARRAYS, "config", "status", "ok", "report", "arm"))
    out: dict[str, Any] = {"schema_version": SCHEMA_VERSION}
    out.update({name: _array(stored[name], path, name) for name in _ARRAYS})
    _check_shapes(path, out)
    values = stored["config"].tolist()
    if values and len(values) != len(CONFIG_FIELDS):
        raise InvalidInput(f"{path}: field 'config' is not a configuration")
    out["config"] = dict(zip(CONFIG_FIELDS, values, strict=True)) if values else None
    out.update(
        status=str(stored["status"]),
        ok=bool(stored["ok"]),
        report=str(stored["report"]),
        arm=str(stored["arm"]) or None,
    )
    return out


def _read_csv(path: Path) -> dict[str, Any]:
    try:
        lines = path.read_text(encoding="ascii").splitlines()
    except UnicodeDecodeError:
        raise InvalidInput(f"{path}: not a CSV file written by write_result (not ASCII)") from None
    if not lines or lines[0].strip() != CSV_HEADER:
        # The line itself is not echoed: the file may be anything.
        raise InvalidInput(f"{path}: expected the header {CSV_HEADER!r} on the first line")
    rows = lines[1:-1]
    if len(lines) < 2 or lines[-1].strip() != CSV_TRAILER.format(rows=len(rows)):
        raise InvalidInput(
            f"{path}: cut short or altered: expected its last line to be "
            f"{CSV_TRAILER.format(rows=len(rows))!r}"
        )
    table = np.loadtxt(rows, delimiter=",", ndmin=2) if rows else np.zeros((0, 9))
    if table.shape[1] != 9:
        raise InvalidInput(f"{path}: expected 9 columns, got {table.shape[1]}")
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
    except (TypeError, ValueError, OverflowError):
        raise InvalidInput(f"{path}: field {name!r} is not an array of numbers") from None


def _clearance_back(clearance: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Undo the null of the clearance: inf where joint values exist, NaN where they do not.

    The writer cannot tell the two apart in JSON. A waypoint with joint values always has a
    measured clearance, which is only non-finite (inf) when there was no obstacle; without
    joint values (a failed result) nothing was measured.
    """
    solved = np.isfinite(q).all(axis=1)
    return np.where(np.isnan(clearance) & solved, math.inf, clearance)


def _check_shapes(path: Path, out: dict[str, Any]) -> None:
    n = out["t"].shape[0] if out["t"].ndim == 1 else -1
    expected = {"t": (n,), "q": (n, 7), "qd": (n, 7), "qdd": (n, 7), "alpha": (n,)}
    expected["clearance"] = (n,)
    for name, shape in expected.items():
        if out[name].shape != shape:
            raise InvalidInput(
                f"{path}: field {name!r} has shape {out[name].shape}, expected {shape}"
            )


def _check_fields(path: Path, data: dict[str, Any], names: tuple[str, ...]) -> None:
    missing = [name for name in names if name not in data]
    if missing:
        raise InvalidInput(f"{path}: missing field(s) {', '.join(missing)}")


def _check_version(path: Path, version: object) -> None:
    if version != SCHEMA_VERSION:
        raise InvalidInput(
            f"{path}: schema_version {brief(version)} is not supported, expected {SCHEMA_VERSION}"
        )
