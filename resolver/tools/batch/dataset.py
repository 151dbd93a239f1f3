"""Generated path sets for benchmarks, tests and studies, and writers for the table formats.

:func:`line_paths` draws straight TCP lines with a turning hand in front of an iiwa (all
reachable; how many are feasible depends on the limits and the scene). :func:`write_table`
writes paths as a Parquet, CSV or NPZ path set that :class:`PathSet` reads back.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

import resolver as rs

QUAT_ORDERS = {"wxyz": ("qw", "qx", "qy", "qz"), "xyzw": ("qx", "qy", "qz", "qw")}


def line_path(
    rng: np.random.Generator, samples: int, speed: float = 0.1
) -> tuple[np.ndarray, np.ndarray]:
    """One random line: positions in a box in front of the robot (m, base frame), the hand
    pointing down and turning by up to 30° about each axis; constant speed in m/s."""
    start = rng.uniform([0.45, -0.35, 0.25], [0.65, 0.0, 0.6])
    end = start + rng.uniform([-0.1, 0.15, -0.15], [0.1, 0.35, 0.15])
    rpy0 = [180.0, 0.0, rng.uniform(-30.0, 30.0)]
    rpy1 = np.add(rpy0, rng.uniform(-30.0, 30.0, 3))
    s = np.linspace(0.0, 1.0, samples)
    poses = np.repeat(np.eye(4)[None], samples, axis=0)
    ends = Rotation.from_euler("xyz", [rpy0, rpy1], degrees=True)
    poses[:, :3, :3] = Slerp([0.0, 1.0], ends)(s).as_matrix()
    poses[:, :3, 3] = np.outer(1 - s, start) + np.outer(s, end)
    duration = max(float(np.linalg.norm(end - start)) / speed, 1.0)
    return poses, s * duration


def line_paths(
    count: int, samples: int, seed: int = 0, speed: float = 0.1
) -> Iterator[tuple[str, np.ndarray, np.ndarray]]:
    """``count`` random lines as ``(key, poses (N, 4, 4), times (N,))``, generated lazily."""
    rng = np.random.default_rng(seed)
    width = len(str(max(count - 1, 0)))
    for p in range(count):
        poses, times = line_path(rng, samples, speed)
        yield f"line_{p:0{width}d}", poses, times


def obstacle_scene() -> rs.Scene:
    """A lamp above where the elbow rises for these lines and a post beside the robot: they
    forbid arcs of α on many paths and leave most of them feasible."""
    post = np.eye(4)
    post[:3, 3] = [0.1, -0.5, 0.5]
    return rs.Scene(
        [
            rs.Sphere(0.1, [0.3, -0.05, 0.82], name="lamp"),
            rs.Capsule(0.05, 0.8, post, name="post"),
        ]
    )


def write_table(
    path: str | Path, paths: Iterable[tuple[str, np.ndarray, np.ndarray]], order: str = "wxyz"
) -> Path:
    """Write paths as a path-set table: ``.parquet`` or ``.csv`` with the columns
    ``path_id, t, x, y, z`` and the quaternion in ``order`` (``wxyz`` or ``xyzw``), or
    ``.npz`` with ``poses`` (P, N, 4, 4), ``times`` (P, N) and ``path_id`` (all paths the
    same length). Parquet is written one row group per path (streams any count)."""
    path = Path(path)
    quat = QUAT_ORDERS[order]
    suffix = path.suffix.lower()
    if suffix == ".npz":
        keys, P, T = zip(*paths, strict=True)
        np.savez(path, poses=np.stack(P), times=np.stack(T), path_id=np.array(keys))
        return path
    import pyarrow as pa

    names = ["path_id", "t", "x", "y", "z", *quat]
    writer = None
    try:
        for key, poses, times in paths:
            xyzw = Rotation.from_matrix(poses[:, :3, :3]).as_quat()
            comps = dict(zip(("qx", "qy", "qz", "qw"), xyzw.T, strict=True))
            cols = [
                pa.array([key] * len(times)),
                pa.array(times),
                *(pa.array(poses[:, :3, 3][:, i]) for i in range(3)),
                *(pa.array(comps[c]) for c in quat),
            ]
            batch = pa.record_batch(cols, names=names)
            if writer is None:
                writer = _writer(path, suffix, batch.schema)
            writer.write_batch(batch)
    finally:
        if writer is not None:
            writer.close()
    return path


def _writer(path: Path, suffix: str, schema):
    if suffix == ".parquet":
        import pyarrow.parquet as pq

        return pq.ParquetWriter(path, schema)
    if suffix == ".csv":
        import pyarrow.csv as pacsv

        return pacsv.CSVWriter(path, schema)
    raise rs.InvalidInput(f"path: expected .parquet, .csv or .npz, got {str(path)!r}")
