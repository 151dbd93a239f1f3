"""Reading triangle meshes from STL, OBJ and PLY files (with trimesh) into mesh obstacles.

:func:`read_mesh` gives the raw arrays (vertices in m after scaling, triangles), for any
obstacle type that takes vertices and faces; :func:`load_mesh` builds the exact-distance
:class:`~resolver.scene.mesh_backend.MeshGeometry` from them. Every problem with a file is an
:class:`~resolver.errors.InvalidInput` whose message starts with the file's path.
"""

from __future__ import annotations

import math
import os

import numpy as np
import trimesh

from resolver.errors import InvalidInput
from resolver.scene.mesh_backend import MeshGeometry

DEFAULT_MAX_TRIANGLES = 200_000
"""Largest mesh accepted unless told otherwise: coal's tree grows linearly with it, but a
fixture finer than this is better simplified before planning."""

MESH_SUFFIXES = (".stl", ".obj", ".ply")


def read_mesh(
    path: str | os.PathLike,
    scale: float = 1.0,
    max_triangles: int = DEFAULT_MAX_TRIANGLES,
) -> tuple[np.ndarray, np.ndarray]:
    """The vertices (V, 3), in m after multiplying by ``scale`` (e.g. 0.001 for a file in mm),
    and the triangles (F, 3) of a mesh file; a file with several bodies gives them all.

    Raises:
        InvalidInput: naming the file, when it is missing, of another type, unreadable, has no
            triangles, has non-finite vertices, or has more than ``max_triangles`` triangles;
            or for a scale that is not a positive finite number.
    """
    path = os.fspath(path)
    if isinstance(scale, (str, bytes, bool)) or not isinstance(scale, (int, float, np.number)):
        raise InvalidInput(f"{path}: scale: expected a positive finite factor, got {scale!r}")
    if not math.isfinite(float(scale)) or float(scale) <= 0.0:
        raise InvalidInput(f"{path}: scale: expected a positive finite factor, got {scale!r}")
    if not os.path.isfile(path):
        raise InvalidInput(f"{path}: mesh file not found")
    ext = os.path.splitext(path)[1].lower()
    if ext not in MESH_SUFFIXES:
        raise InvalidInput(
            f"{path}: expected a mesh file {', '.join(MESH_SUFFIXES)}, got {ext or 'no suffix'!r}"
        )
    if os.path.getsize(path) == 0:
        raise InvalidInput(f"{path}: the file is empty")
    try:
        # process=False: keep the file's values, so non-finite vertices are seen, not dropped.
        loaded = trimesh.load(path, force="mesh", process=False)
    except Exception as exc:  # trimesh raises many types on malformed files
        raise InvalidInput(
            f"{path}: not a readable {ext[1:].upper()} mesh ({type(exc).__name__}: {exc})"
        ) from None
    faces = np.asarray(getattr(loaded, "faces", np.zeros((0, 3))))
    vertices = np.asarray(getattr(loaded, "vertices", np.zeros((0, 3))), dtype=float)
    if faces.ndim != 2 or faces.shape[0] == 0:
        raise InvalidInput(f"{path}: the file holds no triangles (not a mesh)")
    if faces.shape[0] > max_triangles:
        raise InvalidInput(
            f"{path}: {faces.shape[0]} triangles, more than the limit of {max_triangles} "
            "(simplify the mesh, or raise max_triangles)"
        )
    bad = ~np.isfinite(vertices).all(axis=1)
    if bad.any():
        raise InvalidInput(
            f"{path}: {int(bad.sum())} vertices are not finite (NaN or inf), first at row "
            f"{int(np.flatnonzero(bad)[0])}"
        )
    return vertices * float(scale), faces.astype(np.int64)


def load_mesh(
    path: str | os.PathLike,
    pose: np.ndarray | None = None,
    scale: float = 1.0,
    convex: bool = False,
    solid: bool | None = None,
    max_triangles: int = DEFAULT_MAX_TRIANGLES,
    name: str | None = None,
) -> MeshGeometry:
    """A :class:`MeshGeometry` from an STL, OBJ or PLY file.

    Args:
        path: the file.
        pose: (4, 4) pose of the file's frame in the base frame; identity when omitted.
        scale: factor from the file's units to m.
        convex: use the convex hull of the vertices.
        solid: as :class:`MeshGeometry` (default: solid when watertight).
        max_triangles: the largest triangle count accepted.
        name: the obstacle's name in messages; the file's name when omitted.

    Raises:
        InvalidInput: as :func:`read_mesh`, and as :class:`MeshGeometry` (prefixed with the
            file's path), e.g. ``solid=True`` for a mesh that is not watertight.
    """
    vertices, faces = read_mesh(path, scale=scale, max_triangles=max_triangles)
    path = os.fspath(path)
    label = name or os.path.basename(path)
    try:
        return MeshGeometry(vertices, faces, convex=convex, solid=solid, pose=pose, name=label)
    except InvalidInput as exc:
        raise InvalidInput(f"{path}: {exc}") from None
