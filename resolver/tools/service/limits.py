"""The service's settings and limits, its command-line flags, and the checks a request body
must pass before any work is done on it.

This module imports nothing heavy, so the CLI can build its parser without loading FastAPI.
"""

from __future__ import annotations

import argparse
import itertools
import math
import os
import sys
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ...errors import InvalidInput

FILE_KEYS = ("file", "path", "filename", "urdf", "mesh_file")
"""Keys that would name a file on the server; a request holding any of them is refused."""


def default_data_dir() -> Path:
    """The user's data directory for the job database: ``$XDG_DATA_HOME/resolver`` or
    ``~/.local/share/resolver`` (``~/Library/Application Support`` on macOS,
    ``%LOCALAPPDATA%`` on Windows)."""
    if sys.platform == "win32":
        base = Path(os.environ.get("LOCALAPPDATA", Path.home() / "AppData" / "Local"))
    elif sys.platform == "darwin":
        base = Path.home() / "Library" / "Application Support"
    else:
        base = Path(os.environ.get("XDG_DATA_HOME") or Path.home() / ".local" / "share")
    return base / "resolver"


@dataclass(frozen=True)
class Limits:
    """What one request may ask for.

    Attributes:
        max_body: request body size limit in bytes (413 above it).
        max_waypoints: poses a problem may have (422 above it).
        max_obstacles: obstacles a scene may have.
        max_triangles: faces of all meshes of a scene together.
        time_limit: s one synchronous request may take in a worker (504 above it).
        job_time_limit: s one job may take in a worker (it fails with ``timeout`` above it).
        queue_size: synchronous requests waiting for a worker before 503.
        job_queue: jobs waiting before 503 (they wait on disk, so there can be many).
    """

    max_body: int = 32 * 2**20
    max_waypoints: int = 100_000
    max_obstacles: int = 1_000
    max_triangles: int = 200_000
    time_limit: float = 60.0
    job_time_limit: float = 3600.0
    queue_size: int = 64
    job_queue: int = 10_000


@dataclass(frozen=True)
class Settings:
    """How ``resolver serve`` runs.

    Attributes:
        host, port: where uvicorn listens (loopback by default).
        workers: worker processes for the CPU-bound work.
        data: the folder of the job database.
        token: when set, every endpoint but ``/v1/health`` needs ``Authorization: Bearer``.
        limits: the request limits.
        worker_niceness: added to the worker processes' nice value (Unix): the server's event
            loop is served first when every core is busy, at the cost of slower solves when
            other programs compete for the CPU.
    """

    host: str = "127.0.0.1"
    port: int = 8000
    workers: int = field(default_factory=lambda: os.cpu_count() or 1)
    data: Path = field(default_factory=default_data_dir)
    token: str | None = None
    limits: Limits = Limits()
    worker_niceness: int = 10


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``resolver serve`` flags to ``parser``."""
    d = Limits()
    parser.add_argument("--host", default="127.0.0.1", help="address to bind (default loopback)")
    parser.add_argument("--port", type=int, default=8000, help="TCP port (default 8000)")
    parser.add_argument(
        "--workers", type=int, default=None, help="worker processes (default: the CPU count)"
    )
    parser.add_argument(
        "--data", default=None, help=f"folder of the job database (default {default_data_dir()})"
    )
    parser.add_argument(
        "--token", default=None, help="require 'Authorization: Bearer TOKEN' (or RESOLVER_TOKEN)"
    )
    parser.add_argument(
        "--worker-nice", type=int, default=10, help="added to the workers' nice value (default 10)"
    )
    parser.add_argument("--max-body-mb", type=float, default=d.max_body / 2**20)
    parser.add_argument("--max-waypoints", type=int, default=d.max_waypoints)
    parser.add_argument("--max-obstacles", type=int, default=d.max_obstacles)
    parser.add_argument("--max-triangles", type=int, default=d.max_triangles)
    parser.add_argument(
        "--time-limit", type=float, default=d.time_limit, help="s per synchronous request"
    )
    parser.add_argument("--job-time-limit", type=float, default=d.job_time_limit, help="s per job")
    parser.add_argument(
        "--queue-size", type=int, default=d.queue_size, help="requests waiting before 503"
    )
    parser.add_argument(
        "--job-queue", type=int, default=d.job_queue, help="jobs waiting before 503"
    )


def settings_from_args(args: argparse.Namespace) -> Settings:
    """The :class:`Settings` of parsed ``resolver serve`` flags.

    Raises:
        InvalidInput: a flag out of range (the message names it).
    """

    def positive(name: str, value: float) -> None:
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise InvalidInput(f"--{name}: expected a positive number, got {value!r}")

    checks = {
        "port": args.port,
        "max-body-mb": args.max_body_mb,
        "max-waypoints": args.max_waypoints,
        "max-obstacles": args.max_obstacles,
        "max-triangles": args.max_triangles,
        "time-limit": args.time_limit,
        "job-time-limit": args.job_time_limit,
        "queue-size": args.queue_size,
        "job-queue": args.job_queue,
    }
    if args.workers is not None:
        checks["workers"] = args.workers
    for name, value in checks.items():
        positive(name, value)
    token = args.token or os.environ.get("RESOLVER_TOKEN") or None
    return Settings(
        host=args.host,
        port=args.port,
        workers=args.workers or os.cpu_count() or 1,
        data=Path(args.data) if args.data else default_data_dir(),
        token=token,
        worker_niceness=args.worker_nice,
        limits=Limits(
            max_body=int(args.max_body_mb * 2**20),
            max_waypoints=args.max_waypoints,
            max_obstacles=args.max_obstacles,
            max_triangles=args.max_triangles,
            time_limit=args.time_limit,
            job_time_limit=args.job_time_limit,
            queue_size=args.queue_size,
            job_queue=args.job_queue,
        ),
    )


# ---------------------------------------------------------------- request checks


def _walk(value: Any, path: str) -> Iterator[tuple[str, str, Any]]:
    if isinstance(value, dict):
        for key, item in value.items():
            sub = f"{path}.{key}" if path else str(key)
            yield sub, str(key), item
            yield from _walk(item, sub)
    elif isinstance(value, list):
        for k, item in enumerate(value):
            yield from _walk(item, f"{path}[{k}]")


def named_files(data: Any) -> list[tuple[str, str]]:
    """``(path, message)`` for every place in a request that names a file on the server: a
    CSV task, and any key of :data:`FILE_KEYS` (a mesh or URDF file). The service reads inline
    data only."""
    errors = []
    task = data.get("task") if isinstance(data, dict) else None
    if isinstance(task, dict) and "csv" in task:
        named = isinstance(task["csv"], dict) and "file" in task["csv"]
        errors.append(
            (
                "task.csv.file" if named else "task.csv",
                "refused: a CSV task reads a file on the server; the service takes inline data "
                "only, so give the poses as task.waypoints",
            )
        )
    for path, key, _ in _walk(data, ""):
        if key in FILE_KEYS and not path.startswith("task.csv"):
            errors.append(
                (path, "refused: the service reads no files; give the data inline in the request")
            )
    return errors


def _int(value: Any) -> int | None:
    return value if isinstance(value, int) and not isinstance(value, bool) else None


def _via_samples(via: dict) -> int | None:
    points = via.get("points")
    if not isinstance(points, list):
        return None
    per = _int(via.get("samples_per_segment"))
    if per is not None:
        return 1 + per * max(len(points) - 1, 0)
    speed, dt = via.get("speed"), via.get("dt")
    if not all(isinstance(v, (int, float)) and v > 0 for v in (speed, dt)):
        return None
    try:
        xyz = []
        for p in points:
            if "position" in p:
                xyz.append([float(c) for c in p["position"]][:3])
            else:
                xyz.append([float(row[3]) for row in p["matrix"][:3]])
        steps = 1
        for a, b in itertools.pairwise(xyz):
            ratio = math.dist(a, b) / speed / dt
            if not ratio < 2.0**62:  # inf, nan or beyond any limit: no int conversion
                return 2**62
            steps += max(1, math.ceil(ratio))
        return steps
    except (KeyError, TypeError, ValueError, IndexError):
        return None  # malformed: the schema's validation reports it


def over_limits(data: Any, limits: Limits) -> list[tuple[str, str]]:
    """``(path, message)`` for every count in a problem document beyond ``limits``, found from
    the raw document before anything is built (so an oversized task never allocates)."""
    if not isinstance(data, dict):
        return []
    errors = []
    task = data.get("task")
    if isinstance(task, dict):
        counts: list[tuple[str, int | None]] = []
        if isinstance(task.get("waypoints"), list):
            counts.append(("task.waypoints", len(task["waypoints"])))
        for kind in ("line", "arc"):
            if isinstance(task.get(kind), dict):
                counts.append((f"task.{kind}.samples", _int(task[kind].get("samples"))))
        if isinstance(task.get("via"), dict):
            counts.append(("task.via", _via_samples(task["via"])))
        for path, count in counts:
            if count is not None and count > limits.max_waypoints:
                limit = limits.max_waypoints
                errors.append((path, f"{count} waypoints exceed this server's limit of {limit}"))
    errors += scene_over_limits(data.get("scene"), limits, "scene")
    return errors


def scene_over_limits(scene: Any, limits: Limits, path: str) -> list[tuple[str, str]]:
    """The obstacle and mesh-triangle counts of a raw ``scene`` list beyond ``limits``."""
    if not isinstance(scene, list):
        return []
    errors = []
    if len(scene) > limits.max_obstacles:
        errors.append(
            (path, f"{len(scene)} obstacles exceed this server's limit of {limits.max_obstacles}")
        )
    triangles = sum(
        len(o["faces"]) for o in scene if isinstance(o, dict) and isinstance(o.get("faces"), list)
    )
    if triangles > limits.max_triangles:
        errors.append(
            (
                path,
                f"{triangles} mesh triangles exceed this server's limit of {limits.max_triangles}",
            )
        )
    return errors
