"""The problem schema's obstacles and collision model."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
from pydantic import (
    AfterValidator,
    Field,
    Strict,
    model_validator,
)

from ..errors import InvalidInput
from ..model.collision import CollisionModel, ToolCapsule
from ..scene.mesh_file import DEFAULT_MAX_TRIANGLES
from ..scene.obstacles import Box, Capsule, Cylinder, Mesh, Obstacle, Plane, PointCloud, Sphere
from .fields import Count, NonNegative, Number, Positive, Spec, Text, Vec3, count_field, one_of
from .task_specs import PoseSpec

# ---------------------------------------------------------------- scene


class SphereSpec(Spec):
    """A solid sphere: ``radius`` (m) and ``center`` (3,) in m."""

    type: Literal["sphere"]
    name: Text
    radius: Positive
    center: Vec3

    def build(self, base_dir: Path = Path(".")) -> Obstacle:
        """The :class:`resolver.Sphere`."""
        return Sphere(self.radius, self.center, name=self.name)


class BoxSpec(Spec):
    """A solid box: full edge lengths ``size`` (3,) in m, centred at ``pose``."""

    type: Literal["box"]
    name: Text
    size: Annotated[list[Positive], AfterValidator(count_field(3))]
    pose: PoseSpec

    def build(self, base_dir: Path = Path(".")) -> Obstacle:
        """The :class:`resolver.Box`."""
        return Box(self.size, self.pose.matrix4, name=self.name)


class CapsuleSpec(Spec):
    """A solid capsule: ``radius`` and axis ``length`` (m) along the local z of ``pose``."""

    type: Literal["capsule"]
    name: Text
    radius: Positive
    length: Positive
    pose: PoseSpec

    def build(self, base_dir: Path = Path(".")) -> Obstacle:
        """The :class:`resolver.Capsule`."""
        return Capsule(self.radius, self.length, self.pose.matrix4, name=self.name)


class CylinderSpec(CapsuleSpec):
    """A solid cylinder: ``radius`` and ``length`` (m) along the local z of ``pose``."""

    type: Literal["cylinder"]

    def build(self, base_dir: Path = Path(".")) -> Obstacle:
        """The :class:`resolver.Cylinder`."""
        return Cylinder(self.radius, self.length, self.pose.matrix4, name=self.name)


class PlaneSpec(Spec):
    """The solid half-space {x : normal·x ≤ offset}: ``normal`` (3,), ``offset`` in m."""

    type: Literal["plane"]
    name: Text
    normal: Vec3
    offset: Number = 0.0

    def build(self, base_dir: Path = Path(".")) -> Obstacle:
        """The :class:`resolver.Plane`."""
        return Plane(self.normal, self.offset, name=self.name)


PROBLEM_MAX_POINTS = 2_000_000
"""Default bound on the points of a cloud in a problem file (``max_points`` raises it)."""


def problem_file(base_dir: Path, name: str, field: str = "file") -> Path:
    """The file ``name`` relative to the problem's folder ``base_dir``.

    Refused (:class:`InvalidInput` naming the field and the value): absolute paths, paths
    that lead out of the problem's folder (``..``, or a symbolic link pointing elsewhere),
    and anything that is not an existing regular file. A problem file then reads only what
    sits beside or below it, which matters when problems come from a service.
    """
    if Path(name).is_absolute() or name.startswith("~"):
        raise InvalidInput(
            f"{field}: expected a path relative to the problem file's folder, got the absolute "
            f"path {name!r}"
        )
    root = Path(base_dir).resolve()
    path = (root / name).resolve()
    if not path.is_relative_to(root):
        raise InvalidInput(
            f"{field}: {name!r} leads out of the problem file's folder {str(root)!r}; expected "
            "a file beside or below it"
        )
    if not path.exists():
        raise InvalidInput(f"{field}: {name!r} not found in {str(root)!r}")
    if not path.is_file():
        raise InvalidInput(f"{field}: {name!r} is not a regular file")
    return path


class MeshSpec(Spec):
    """A triangle mesh, inline or from a file, placed by an optional ``pose``.

    Inline: ``vertices`` (V, 3) in m and ``faces`` (F, 3) of vertex indices from 0; ``convex``
    defaults to true (the convex hull). From a file: ``file`` (STL, OBJ or PLY, relative to
    the problem file), ``scale`` (e.g. 0.001 for mm) and ``max_triangles``; ``convex``
    defaults to false (the triangles themselves). ``solid``: whether a watertight mesh
    encloses a volume (default: solid when watertight; true on an open mesh is an error).
    """

    type: Literal["mesh"]
    name: Text
    vertices: list[Vec3] | None = None
    faces: (
        list[Annotated[list[Annotated[int, Strict(), Field(ge=0)]], AfterValidator(count_field(3))]]
        | None
    ) = None
    file: Text | None = None
    scale: Positive = 1.0
    max_triangles: Count = DEFAULT_MAX_TRIANGLES
    pose: PoseSpec | None = None
    convex: Annotated[bool, Strict()] | None = None
    solid: Annotated[bool, Strict()] | None = None

    @model_validator(mode="after")
    def _one_source(self) -> MeshSpec:
        one_of(self, ("vertices", "file"))
        if (self.vertices is None) != (self.faces is None):
            raise ValueError("inline meshes need both vertices and faces")
        if self.file is None and "scale" in self.model_fields_set:
            raise ValueError("scale applies to mesh files only")
        return self

    def build(self, base_dir: Path = Path(".")) -> Obstacle:
        """The :class:`resolver.Mesh`."""
        pose = None if self.pose is None else self.pose.matrix4
        if self.file is None:
            convex = True if self.convex is None else self.convex
            return Mesh(
                np.array(self.vertices),
                np.array(self.faces),
                pose,
                convex,
                self.solid,
                name=self.name,
            )
        path = problem_file(base_dir, self.file)
        return Mesh.from_file(
            str(path),
            pose,
            self.scale,
            bool(self.convex),
            self.solid,
            max_triangles=self.max_triangles,
            name=self.name,
        )


class PointCloudSpec(Spec):
    """A point cloud from ``file`` (``.npy``: a (P, 3) array in m; ``.ply``: its vertices),
    relative to the problem file; each point a sphere of ``radius`` (m); optional ``pose``;
    at most ``max_points`` points."""

    type: Literal["point_cloud"]
    name: Text
    file: Text
    radius: NonNegative
    pose: PoseSpec | None = None
    max_points: Count = PROBLEM_MAX_POINTS

    def build(self, base_dir: Path = Path(".")) -> Obstacle:
        """The :class:`resolver.PointCloud`."""
        pose = None if self.pose is None else self.pose.matrix4
        path = problem_file(base_dir, self.file)
        return PointCloud.from_file(
            str(path), self.radius, pose, max_points=self.max_points, name=self.name
        )


ObstacleSpec = Annotated[
    SphereSpec | BoxSpec | CapsuleSpec | CylinderSpec | PlaneSpec | MeshSpec | PointCloudSpec,
    Field(discriminator="type"),
]
OBSTACLE_TYPES = ("sphere", "box", "capsule", "cylinder", "plane", "mesh", "point_cloud")


# ---------------------------------------------------------------- arm


class ToolCapsuleSpec(Spec):
    """A capsule fixed to the flange: segment ``p0``-``p1`` in the flange frame and ``radius``,
    all in m."""

    name: Text
    p0: Vec3
    p1: Vec3
    radius: NonNegative


class CollisionSpec(Spec):
    """Capsule radii of the links in m (each defaults to the preset's, or to
    :class:`resolver.CollisionModel`'s for a custom arm), tool capsules and self-collision."""

    base: NonNegative | None = None
    upper_arm: NonNegative | None = None
    forearm: NonNegative | None = None
    hand: NonNegative | None = None
    tool_capsules: list[ToolCapsuleSpec] = Field(default_factory=list)
    self_collision: Annotated[bool, Strict()] | None = None

    def build(self, default: CollisionModel) -> CollisionModel:
        """``default`` (the preset's model) with these radii and the tool capsules added."""
        changes = {
            k: getattr(self, k)
            for k in ("base", "upper_arm", "forearm", "hand", "self_collision")
            if getattr(self, k) is not None
        }
        capsules = tuple(
            ToolCapsule(t.name, tuple(t.p0), tuple(t.p1), t.radius) for t in self.tool_capsules
        )
        return dataclasses.replace(default, tool=default.tool + capsules, **changes)
