"""The problem schema's obstacles and collision model."""

from __future__ import annotations

import dataclasses
from typing import Annotated, Literal

import numpy as np
from pydantic import (
    AfterValidator,
    Field,
    Strict,
)

from ..model.collision import CollisionModel, ToolCapsule
from ..scene.obstacles import Box, Capsule, Cylinder, Mesh, Obstacle, Plane, Sphere
from .fields import NonNegative, Number, Positive, Spec, Text, Vec3, count_field
from .task_specs import PoseSpec

# ---------------------------------------------------------------- scene


class SphereSpec(Spec):
    """A solid sphere: ``radius`` (m) and ``center`` (3,) in m."""

    type: Literal["sphere"]
    name: Text
    radius: Positive
    center: Vec3

    def build(self) -> Obstacle:
        """The :class:`resolver.Sphere`."""
        return Sphere(self.radius, self.center, name=self.name)


class BoxSpec(Spec):
    """A solid box: full edge lengths ``size`` (3,) in m, centred at ``pose``."""

    type: Literal["box"]
    name: Text
    size: Annotated[list[Positive], AfterValidator(count_field(3))]
    pose: PoseSpec

    def build(self) -> Obstacle:
        """The :class:`resolver.Box`."""
        return Box(self.size, self.pose.matrix4, name=self.name)


class CapsuleSpec(Spec):
    """A solid capsule: ``radius`` and axis ``length`` (m) along the local z of ``pose``."""

    type: Literal["capsule"]
    name: Text
    radius: Positive
    length: Positive
    pose: PoseSpec

    def build(self) -> Obstacle:
        """The :class:`resolver.Capsule`."""
        return Capsule(self.radius, self.length, self.pose.matrix4, name=self.name)


class CylinderSpec(CapsuleSpec):
    """A solid cylinder: ``radius`` and ``length`` (m) along the local z of ``pose``."""

    type: Literal["cylinder"]

    def build(self) -> Obstacle:
        """The :class:`resolver.Cylinder`."""
        return Cylinder(self.radius, self.length, self.pose.matrix4, name=self.name)


class PlaneSpec(Spec):
    """The solid half-space {x : normal·x ≤ offset}: ``normal`` (3,), ``offset`` in m."""

    type: Literal["plane"]
    name: Text
    normal: Vec3
    offset: Number = 0.0

    def build(self) -> Obstacle:
        """The :class:`resolver.Plane`."""
        return Plane(self.normal, self.offset, name=self.name)


class MeshSpec(Spec):
    """A triangle mesh: ``vertices`` (V, 3) in m, ``faces`` (F, 3) of vertex indices from 0,
    an optional ``pose`` and ``convex`` (use the convex hull; default true)."""

    type: Literal["mesh"]
    name: Text
    vertices: list[Vec3]
    faces: list[
        Annotated[list[Annotated[int, Strict(), Field(ge=0)]], AfterValidator(count_field(3))]
    ]
    pose: PoseSpec | None = None
    convex: Annotated[bool, Strict()] = True

    def build(self) -> Obstacle:
        """The :class:`resolver.Mesh`."""
        pose = None if self.pose is None else self.pose.matrix4
        return Mesh(
            np.array(self.vertices), np.array(self.faces), pose, self.convex, name=self.name
        )


ObstacleSpec = Annotated[
    SphereSpec | BoxSpec | CapsuleSpec | CylinderSpec | PlaneSpec | MeshSpec,
    Field(discriminator="type"),
]
OBSTACLE_TYPES = ("sphere", "box", "capsule", "cylinder", "plane", "mesh")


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
