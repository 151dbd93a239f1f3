"""Problem files: an arm, a scene and a task in YAML (or JSON), validated field by field.

A problem file reads::

    schema_version: 1
    name: table_wiping
    description: Wipe a table under a shelf; the elbow must stay below the shelf.
    arm: {preset: iiwa14, upper_deg: {6: 90}}          # or d_bs, d_se, d_ew, d_wf, signs, ...
    scene:
      - {type: box, name: shelf, size: [0.6, 1.2, 0.02],
         pose: {position: [0.6, 0, 0.9], rpy_deg: [0, 0, 0]}}
    task:
      line: {start: {position: [0.5, -0.3, 0.3], rpy_deg: [180, 0, 0]},
             end: {position: [0.5, 0.3, 0.3], rpy_deg: [180, 0, 0]},
             speed: 0.1, samples: 200}
    solve: {config: auto, options: {preference: elbow_up}}
    expect: {status: solved}

Units are m, s and degrees (only in keys that end in ``_deg``, ``_deg_s`` or ``_deg_s2``).
A pose is one of ``matrix`` (4×4 rows), ``position`` + ``quat`` + ``order`` (``wxyz`` or
``xyzw``: a quaternion is never read without its order) or ``position`` + ``rpy_deg`` (fixed-axis
roll, pitch, yaw about x, y, z). The task is one of ``waypoints`` (poses with times ``t``),
``line``, ``arc``, ``via`` or ``csv``; see :mod:`resolver.tasks`.

Every mistake is reported with the path of the field at fault and what was expected, e.g.
``task.waypoints[12].quat: needs 4 numbers, got 3``, all of them at once in one
:class:`ProblemError`. Poses the arm cannot reach are not mistakes in the file: they are found
by :meth:`Problem.solve`.
"""

from __future__ import annotations

import dataclasses
import difflib
import json
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
import yaml
from pydantic import (
    AfterValidator,
    AllowInfNan,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    PrivateAttr,
    Strict,
    ValidationError,
    field_validator,
    model_validator,
)
from scipy.spatial.transform import Rotation

from . import tasks
from .arm import Arm
from .collision import CollisionModel, ToolCapsule
from .config import Config
from .errors import InvalidInput
from .pose import pose_from_quaternion, pose_rows
from .scene import Box, Capsule, Cylinder, Mesh, Obstacle, Plane, Scene, Sphere
from .trajectory import Progress, Resolution, ResolveOptions, Status, resolve

SCHEMA_VERSION = 1
FILE = "(file)"
"""The path given to errors in the file itself rather than in a field (syntax, missing file)."""


class ProblemError(InvalidInput):
    """A problem file or dict is invalid.

    Attributes:
        errors: ``(path, message)`` pairs, e.g. ``("scene[2].radius", "expected a number > 0,
            got -0.1")``; the exception's message lists them one per line as ``path: message``.
        source: the file, if the problem came from one.
    """

    def __init__(self, errors: Sequence[tuple[str, str]], source: Path | None = None) -> None:
        self.errors = tuple(errors)
        self.source = source
        where = f"{source}: " if source is not None else ""
        count = len(self.errors)
        lines = [f"{where}invalid problem, {count} error{'' if count == 1 else 's'}:"]
        lines += [f"  {path}: {message}" for path, message in self.errors]
        super().__init__("\n".join(lines))


class _FieldError(ValueError):
    """A validator's error about a sub-field: ``loc`` is appended to the validated object's path."""

    def __init__(self, loc: tuple[str | int, ...], message: str) -> None:
        super().__init__(message)
        self.loc = loc


# ---------------------------------------------------------------- field types


def _count(n: int):
    def check(values: list) -> list:
        if len(values) != n:
            raise ValueError(f"needs {n} numbers, got {len(values)}")
        return values

    return check


def _rows(values: list) -> list:
    if len(values) != 4:
        raise ValueError(f"needs 4 rows of 4 numbers, got {len(values)} rows")
    return values


# Strict: a number must be a number in the file ("0.5" or true are mistakes, not 0.5 or 1).
Number = Annotated[float, Strict(), AllowInfNan(False)]
Positive = Annotated[Number, Field(gt=0)]
NonNegative = Annotated[Number, Field(ge=0)]
Count = Annotated[int, Strict(), Field(ge=1)]
Text = Annotated[str, Strict(), Field(min_length=1)]
Vec3 = Annotated[list[Number], AfterValidator(_count(3))]
Vec4 = Annotated[list[Number], AfterValidator(_count(4))]
Vec7 = Annotated[list[Number], AfterValidator(_count(7))]
Matrix4 = Annotated[list[Vec4], AfterValidator(_rows)]


def _joint_values(positive: bool):
    """Seven per-joint values as a list, or some of them as ``{joint number 1..7: value}``."""

    def check(value: object) -> dict[int, float]:
        if isinstance(value, list):
            if len(value) != 7:
                raise ValueError(f"needs 7 numbers (one per joint), got {len(value)}")
            items = list(enumerate(value, start=1))
        elif isinstance(value, dict):
            items = []
            for key, v in value.items():
                joint = int(key) if isinstance(key, str) and key.isdigit() else key
                if isinstance(joint, bool) or joint not in range(1, 8):
                    raise ValueError(f"expected joint numbers 1..7 as keys, got {key!r}")
                items.append((joint, v))
        else:
            raise ValueError(f"expected 7 numbers or {{joint number: value}}, got {_show(value)}")
        out = {}
        for joint, v in items:
            ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
            if not ok or (positive and v <= 0):
                what = "a positive number" if positive else "a finite number"
                raise ValueError(f"joint {joint}: expected {what}, got {_show(v)}")
            out[joint] = float(v)
        return out

    return check


JointValues = Annotated[dict[int, float], BeforeValidator(_joint_values(positive=False))]
JointRates = Annotated[dict[int, float], BeforeValidator(_joint_values(positive=True))]


class _Unknown:
    """Stands in for an unknown key's value and carries the keys its section allows."""

    def __init__(self, allowed: list[str]) -> None:
        self.allowed = allowed


class Spec(BaseModel):
    """Base of the file's sections: unknown keys are errors that name the keys expected."""

    model_config = ConfigDict(extra="forbid")

    @model_validator(mode="before")
    @classmethod
    def _tag_unknown_keys(cls, data: Any) -> Any:
        # pydantic's extra="forbid" reports every unknown key but not which keys were allowed;
        # the value it reports carries them (see _unknown_key).
        if not isinstance(data, dict):
            return data
        allowed = list(cls.model_fields)
        if all(key in allowed for key in data):
            return data
        return {k: v if k in allowed else _Unknown(allowed) for k, v in data.items()}


def _unknown_key(key: object, value: object) -> str:
    if not isinstance(value, _Unknown):
        return "unknown key"
    close = difflib.get_close_matches(str(key), value.allowed, n=1)
    hint = f"did you mean {close[0]!r}? " if close else ""
    return f"unknown key; {hint}expected one of {', '.join(value.allowed)}"


# ---------------------------------------------------------------- poses


class PoseSpec(Spec):
    """A pose in one of three forms.

    Attributes:
        matrix: 4×4 homogeneous transform as rows; translation in m.
        position: (3,) translation in m, with ``quat`` or ``rpy_deg``.
        quat: (4,) quaternion, normalised; needs ``order``.
        order: ``"wxyz"`` (scalar first) or ``"xyzw"`` (scalar last).
        rpy_deg: (3,) roll, pitch, yaw in degrees about the fixed x, y and z axes, applied in
            that order: ``Rotation.from_euler("xyz", rpy_deg, degrees=True)``.
    """

    matrix: Matrix4 | None = None
    position: Vec3 | None = None
    quat: Vec4 | None = None
    order: Literal["wxyz", "xyzw"] | None = None
    rpy_deg: Vec3 | None = None
    _T: np.ndarray = PrivateAttr()

    @model_validator(mode="after")
    def _one_form(self) -> PoseSpec:
        forms = "matrix; position + quat + order; or position + rpy_deg"
        if self.matrix is not None:
            extra = [
                k for k in ("position", "quat", "order", "rpy_deg") if getattr(self, k) is not None
            ]
            if extra:
                raise _FieldError((extra[0],), f"not allowed with matrix; give one of {forms}")
            try:
                rows = pose_rows(self.matrix, "matrix")
            except InvalidInput as exc:
                raise _FieldError(("matrix",), str(exc).removeprefix("matrix: ")) from None
            self._T = np.array([*rows, 0.0, 0.0, 0.0, 1.0]).reshape(4, 4)
            return self
        if self.quat is None and self.rpy_deg is None:
            raise ValueError(f"expected a pose: {forms}")
        if self.quat is not None and self.rpy_deg is not None:
            raise _FieldError(("rpy_deg",), "give quat or rpy_deg, not both")
        if self.position is None:
            raise _FieldError(("position",), "required with quat or rpy_deg (3 numbers, m)")
        if self.quat is not None and self.order is None:
            raise _FieldError(
                ("order",), "required with quat: 'wxyz' (scalar first) or 'xyzw' (scalar last)"
            )
        if self.quat is None and self.order is not None:
            raise _FieldError(("order",), "only used with quat")
        if self.quat is not None:
            try:
                self._T = pose_from_quaternion(self.position, self.quat, self.order)
            except InvalidInput as exc:
                raise _FieldError(("quat",), str(exc).removeprefix("quaternion: ")) from None
        else:
            self._T = np.eye(4)
            self._T[:3, :3] = Rotation.from_euler("xyz", self.rpy_deg, degrees=True).as_matrix()
            self._T[:3, 3] = self.position
        return self

    @property
    def matrix4(self) -> np.ndarray:
        """The pose as a 4×4 homogeneous transform (a copy)."""
        return self._T.copy()


class WaypointSpec(PoseSpec):
    """A pose with its time ``t`` in s."""

    t: Number


# ---------------------------------------------------------------- tasks


class LineSpec(Spec):
    """A straight line; see :func:`resolver.tasks.line`. Give ``speed`` (m/s) or ``duration``
    (s); ``samples`` poses, both ends included."""

    start: PoseSpec
    end: PoseSpec
    speed: Positive | None = None
    duration: Positive | None = None
    samples: Annotated[Count, Field(ge=2)]

    @model_validator(mode="after")
    def _speed_or_duration(self) -> LineSpec:
        _one_of(self, ("speed", "duration"))
        return self

    def build(self) -> tuple[np.ndarray, np.ndarray]:
        """Poses (N, 4, 4) and times (N,) in s."""
        return tasks.line(
            self.start.matrix4,
            self.end.matrix4,
            self.samples,
            speed=self.speed,
            duration=self.duration,
        )


class ArcSpec(Spec):
    """The start pose turned about an axis through ``center`` by ``angle_deg`` (right-handed);
    see :func:`resolver.tasks.arc`."""

    center: Vec3
    axis: Vec3
    start: PoseSpec
    angle_deg: Number
    duration: Positive
    samples: Annotated[Count, Field(ge=2)]

    @field_validator("axis")
    @classmethod
    def _nonzero_axis(cls, axis: list[float]) -> list[float]:
        if math.hypot(*axis) < 1e-9:
            raise ValueError(f"expected a non-zero direction, got {axis}")
        return axis

    @field_validator("angle_deg")
    @classmethod
    def _nonzero_angle(cls, angle: float) -> float:
        if angle == 0.0:
            raise ValueError("expected a non-zero angle in degrees")
        return angle

    def build(self) -> tuple[np.ndarray, np.ndarray]:
        """Poses (N, 4, 4) and times (N,) in s."""
        return tasks.arc(
            self.start.matrix4,
            self.center,
            self.axis,
            math.radians(self.angle_deg),
            self.samples,
            self.duration,
        )


class ViaSpec(Spec):
    """Straight segments through via poses at ``speed`` m/s; give ``samples_per_segment`` or
    the largest time step ``dt`` (s). See :func:`resolver.tasks.via`."""

    points: Annotated[list[PoseSpec], Field(min_length=2)]
    speed: Positive
    samples_per_segment: Count | None = None
    dt: Positive | None = None

    @model_validator(mode="after")
    def _steps(self) -> ViaSpec:
        _one_of(self, ("samples_per_segment", "dt"))
        return self

    def build(self) -> tuple[np.ndarray, np.ndarray]:
        """Poses (N, 4, 4) and times (N,) in s."""
        return tasks.via(
            [p.matrix4 for p in self.points],
            self.speed,
            samples_per_segment=self.samples_per_segment,
            dt=self.dt,
        )


class CsvSpec(Spec):
    """A CSV table of timed poses; ``file`` is relative to the problem file, ``columns`` names
    the header's columns in order. See :func:`resolver.tasks.read_csv`."""

    file: Text
    columns: Text = ",".join(tasks.CSV_NAMES)

    @field_validator("columns")
    @classmethod
    def _columns(cls, columns: str) -> str:
        names = sorted(n.strip() for n in columns.split(","))
        if names != sorted(tasks.CSV_NAMES):
            raise ValueError(
                f"expected each of {','.join(tasks.CSV_NAMES)} exactly once, got {columns!r}"
            )
        return columns

    def build(self, base_dir: Path) -> tuple[np.ndarray, np.ndarray]:
        """Poses (N, 4, 4) and times (N,) in s from the file, found from ``base_dir``."""
        return tasks.read_csv(base_dir / self.file, self.columns)


TASK_KINDS = ("waypoints", "line", "arc", "via", "csv")


class TaskSpec(Spec):
    """The Cartesian path: exactly one of ``waypoints``, ``line``, ``arc``, ``via`` or ``csv``."""

    waypoints: list[WaypointSpec] | None = None
    line: LineSpec | None = None
    arc: ArcSpec | None = None
    via: ViaSpec | None = None
    csv: CsvSpec | None = None

    @field_validator("waypoints")
    @classmethod
    def _increasing_times(cls, waypoints: list[WaypointSpec] | None) -> list[WaypointSpec] | None:
        for k in range(1, len(waypoints or ())):
            if not waypoints[k].t > waypoints[k - 1].t:
                raise _FieldError(
                    (k, "t"),
                    f"times must increase: got {waypoints[k].t:g} s after "
                    f"{waypoints[k - 1].t:g} s at waypoint {k - 1}",
                )
        return waypoints

    @model_validator(mode="after")
    def _one_kind(self) -> TaskSpec:
        _one_of(self, TASK_KINDS)
        return self

    def build(self, base_dir: Path) -> tuple[np.ndarray, np.ndarray]:
        """Poses (N, 4, 4) and times (N,) in s; InvalidInput names the generator's argument."""
        if self.waypoints is not None:
            poses = np.array([w.matrix4 for w in self.waypoints])
            return poses, np.array([w.t for w in self.waypoints])
        if self.csv is not None:
            return self.csv.build(base_dir)
        return (self.line or self.arc or self.via).build()


def _one_of(spec: Spec, keys: Sequence[str]) -> None:
    given = [k for k in keys if getattr(spec, k) is not None]
    if len(given) != 1:
        got = f", got {' and '.join(given)}" if given else ""
        raise ValueError(f"expected exactly one of {', '.join(keys)}{got}")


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
    size: Annotated[list[Positive], AfterValidator(_count(3))]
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
    faces: list[Annotated[list[Annotated[int, Strict(), Field(ge=0)]], AfterValidator(_count(3))]]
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
    tool_capsules: list[ToolCapsuleSpec] = []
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


PRESETS = {"iiwa14": Arm.iiwa14, "iiwa7": Arm.iiwa7}
GEOMETRY = ("d_bs", "d_se", "d_ew", "d_wf", "signs")


class ArmSpec(Spec):
    """A preset, optionally with other limits, or a custom SRS arm.

    Attributes:
        preset: ``iiwa14`` or ``iiwa7``; then the lengths and signs are the preset's.
        name: label for reports (default: the preset's name, or ``custom``).
        d_bs, d_se, d_ew, d_wf: a custom arm's lengths, m.
        signs: a custom arm's seven joint signs, ±1.
        lower_deg, upper_deg: joint limits in degrees: seven numbers, or with a preset
            ``{joint number 1..7: value}`` to change only those joints.
        velocity_deg_s: joint speed limits in deg/s, given like the limits.
        acceleration_deg_s2: optional joint acceleration limits in deg/s².
        tool: the flange-to-TCP pose.
        collision: the collision model, see :class:`CollisionSpec`.
    """

    preset: Literal["iiwa14", "iiwa7"] | None = None
    name: Text | None = None
    d_bs: Positive | None = None
    d_se: Positive | None = None
    d_ew: Positive | None = None
    d_wf: Positive | None = None
    signs: Annotated[list[Literal[1, -1]], AfterValidator(_count(7))] | None = None
    lower_deg: JointValues | None = None
    upper_deg: JointValues | None = None
    velocity_deg_s: JointRates | None = None
    acceleration_deg_s2: JointRates | None = None
    tool: PoseSpec | None = None
    collision: CollisionSpec | None = None
    _limits: dict[str, np.ndarray | None] = PrivateAttr()

    @model_validator(mode="after")
    def _complete(self) -> ArmSpec:
        if self.preset is not None:
            fixed = [k for k in GEOMETRY if getattr(self, k) is not None]
            if fixed:
                raise _FieldError(
                    (fixed[0],),
                    f"not allowed with preset {self.preset!r}, which fixes the lengths and signs",
                )
            base = PRESETS[self.preset]()
            defaults = {
                "lower_deg": np.degrees(base.lower),
                "upper_deg": np.degrees(base.upper),
                "velocity_deg_s": np.degrees(base.velocity),
                "acceleration_deg_s2": None,
            }
        else:
            required = [*GEOMETRY, "lower_deg", "upper_deg", "velocity_deg_s"]
            missing = [k for k in required if getattr(self, k) is None]
            if len(missing) == 1:
                raise _FieldError((missing[0],), "required for a custom arm (or give a preset)")
            if missing:
                raise ValueError(
                    f"a custom arm needs {', '.join(missing)}; or give preset: iiwa14 or iiwa7"
                )
            defaults = dict.fromkeys(("lower_deg", "upper_deg", "velocity_deg_s"))
            defaults["acceleration_deg_s2"] = None
        limits = {}
        for key, default in defaults.items():
            given = getattr(self, key)
            if given is None:
                limits[key] = default
                continue
            if default is None and len(given) != 7:
                raise _FieldError(
                    (key,), "needs all 7 joints: there are no preset values to change"
                )
            values = np.zeros(7) if default is None else np.array(default, dtype=float)
            for joint, value in given.items():
                values[joint - 1] = value
            limits[key] = values
        bad = np.flatnonzero(limits["lower_deg"] >= limits["upper_deg"])
        if bad.size:
            j = int(bad[0])
            key = "upper_deg" if self.upper_deg is not None else "lower_deg"
            raise _FieldError(
                (key,),
                f"joint {j + 1} needs lower < upper, got lower {limits['lower_deg'][j]:g}° and "
                f"upper {limits['upper_deg'][j]:g}°",
            )
        self._limits = limits
        return self

    def build(self) -> Arm:
        """The arm; InvalidInput from the library passes through (the caller adds the path)."""
        tool = None if self.tool is None else self.tool.matrix4
        if self.preset is not None:
            base = PRESETS[self.preset]()
            lengths = {k: getattr(base, k) for k in GEOMETRY}
            collision, name = base.collision, base.name
        else:
            lengths = {k: getattr(self, k) for k in GEOMETRY}
            collision, name = CollisionModel(), "custom"
        if self.collision is not None:
            collision = self.collision.build(collision)
        acceleration = self._limits["acceleration_deg_s2"]
        return Arm(
            **lengths,
            lower=np.radians(self._limits["lower_deg"]),
            upper=np.radians(self._limits["upper_deg"]),
            velocity=np.radians(self._limits["velocity_deg_s"]),
            acceleration=None if acceleration is None else np.radians(acceleration),
            tool=tool,
            name=self.name or name,
            collision=collision,
        )


# ---------------------------------------------------------------- solve and expect


def _config(value: object) -> Config | str:
    if value == "auto":
        return "auto"
    if isinstance(value, int) and not isinstance(value, bool) and 0 <= value <= 7:
        return Config.from_index(value)
    if isinstance(value, dict) and set(value) == {"shoulder", "elbow", "wrist"}:
        signs = [value[k] for k in ("shoulder", "elbow", "wrist")]
        if all(s in (1, -1) and not isinstance(s, bool) for s in signs):
            return Config(*signs)
    raise ValueError(
        "expected 'auto', an index 0..7 or {shoulder: ±1, elbow: ±1, wrist: ±1}, "
        f"got {_show(value)}"
    )


def _preference(value: object) -> str | float:
    if value in ("smooth", "elbow_up"):
        return value
    if isinstance(value, dict) and list(value) == ["target_alpha_deg"]:
        target = value["target_alpha_deg"]
        ok = isinstance(target, (int, float)) and not isinstance(target, bool)
        if ok and math.isfinite(target):
            return math.radians(target)
    raise ValueError(
        f"expected 'smooth', 'elbow_up' or {{target_alpha_deg: <degrees>}}, got {_show(value)}"
    )


class OptionsSpec(Spec):
    """Settings of :func:`resolver.resolve`; those left out keep :class:`resolver.ResolveOptions`'
    defaults.

    Attributes:
        joint_margin_deg: kept from every joint limit, degrees.
        obstacle_margin: clearance kept from every obstacle, m.
        preference: ``smooth``, ``elbow_up`` or ``{target_alpha_deg: x}`` (degrees).
        preference_weight, centering_weight: weights of the pull towards the preference or the
            corridor's middle.
        max_iterations: SQP iteration cap.
    """

    joint_margin_deg: NonNegative | None = None
    obstacle_margin: NonNegative | None = None
    preference: Annotated[str | float, BeforeValidator(_preference)] | None = None
    preference_weight: NonNegative | None = None
    centering_weight: NonNegative | None = None
    max_iterations: Count | None = None

    def build(self) -> ResolveOptions:
        """The :class:`resolver.ResolveOptions`, in rad where the file has degrees."""
        given = {k: v for k, v in self.model_dump().items() if v is not None}
        if "joint_margin_deg" in given:
            given["joint_margin"] = math.radians(given.pop("joint_margin_deg"))
        return ResolveOptions(**given)


class SolveSpec(Spec):
    """How to solve: ``config`` (``auto``, an index 0..7 or the three signs), the start joint
    values ``q_start_deg`` (degrees; their FK must be the first pose), ``solver`` and
    ``options``."""

    config: Annotated[Any, BeforeValidator(_config)] = "auto"
    q_start_deg: Vec7 | None = None
    solver: Literal["osqp"] = "osqp"
    options: OptionsSpec = OptionsSpec()


def _status(value: object) -> Status:
    names = [s.value for s in Status]
    if value not in names:
        raise ValueError(f"expected one of {', '.join(repr(n) for n in names)}, got {_show(value)}")
    return Status(value)


class ExpectSpec(Spec):
    """What solving must give: a ``status`` (e.g. ``solved``, ``corridor disconnected``) and
    optionally text the report must contain."""

    status: Annotated[Status, BeforeValidator(_status)]
    report_contains: Text | None = None


def _schema_version(value: object) -> int:
    if isinstance(value, bool) or value != SCHEMA_VERSION:
        raise ValueError(
            f"expected {SCHEMA_VERSION} (the only version this library reads), got {_show(value)}"
        )
    return SCHEMA_VERSION


class ProblemSpec(Spec):
    """The whole file, as validated; :func:`parse_problem` turns it into a :class:`Problem`."""

    schema_version: Annotated[int, BeforeValidator(_schema_version)]
    name: Text
    description: Text
    arm: ArmSpec
    scene: list[ObstacleSpec] | None = None
    task: TaskSpec
    solve: SolveSpec = SolveSpec()
    expect: ExpectSpec | None = None

    @field_validator("scene")
    @classmethod
    def _unique_names(cls, scene: list | None) -> list | None:
        first: dict[str, int] = {}
        for k, obstacle in enumerate(scene or ()):
            if obstacle.name in first:
                j = first[obstacle.name]
                raise _FieldError((k, "name"), f"{obstacle.name!r} is already scene[{j}]'s name")
            first[obstacle.name] = k
        return scene


# ---------------------------------------------------------------- the problem


@dataclass(frozen=True)
class Expectation:
    """What solving a problem must give.

    Attributes:
        status: the expected :class:`resolver.Status`.
        report_contains: text the report must contain, or None.
    """

    status: Status = Status.SOLVED
    report_contains: str | None = None

    def unmet(self, resolution: Resolution) -> str:
        """'' when ``resolution`` meets the expectation, else what differs."""
        if resolution.status is not self.status:
            return (
                f"expected status {self.status.value!r}, got {resolution.status.value!r}:\n"
                f"{resolution.report}"
            )
        if self.report_contains is not None and self.report_contains not in resolution.report:
            return f"the report lacks {self.report_contains!r}:\n{resolution.report}"
        return ""


@dataclass(frozen=True, eq=False)
class Problem:
    """A validated problem, ready to solve.

    Attributes:
        name, description: from the file.
        arm: the arm.
        scene: the obstacles, or None.
        poses: (N, 4, 4) TCP poses in the base frame, m.
        times: (N,) strictly increasing times, s.
        config: ``"auto"`` or a :class:`resolver.Config`.
        q_start: (7,) start joint values in rad, or None.
        solver: the :func:`resolver.resolve` backend.
        options: the :class:`resolver.ResolveOptions`.
        expect: what solving must give (status solved unless the file says otherwise).
        source: the file the problem was read from, or None.
    """

    name: str
    description: str
    arm: Arm
    scene: Scene | None
    poses: np.ndarray
    times: np.ndarray
    config: Config | str
    q_start: np.ndarray | None
    solver: str
    options: ResolveOptions
    expect: Expectation
    source: Path | None = None

    def solve(self, progress: Progress | None = None) -> Resolution:
        """Run :func:`resolver.resolve` on the problem; ``progress`` as there."""
        return resolve(
            self.arm,
            self.poses,
            self.times,
            scene=self.scene,
            config=self.config,
            q_start=self.q_start,
            solver=self.solver,
            options=self.options,
            progress=progress,
        )


def load_problem(path: str | Path) -> Problem:
    """Read and validate a problem file (``.json`` as JSON, anything else as YAML).

    Raises:
        ProblemError: the file is missing or unreadable, has a syntax error (with its line),
            or any field is invalid; every error carries its field path.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ProblemError([(FILE, f"not found: {path}")], path) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ProblemError([(FILE, f"cannot read {path}: {exc}")], path) from None
    data = _parse_json(text, path) if path.suffix.lower() == ".json" else _parse_yaml(text, path)
    return parse_problem(data, path.parent, source=path)


def parse_problem(data: dict, base_dir: str | Path = ".", *, source: Path | None = None) -> Problem:
    """Validate a problem given as a dict (as read from YAML or JSON) and build it.

    Args:
        data: the problem's keys, see the module docstring.
        base_dir: the directory that relative file names (``task.csv.file``) start from.
        source: the file the data came from, for messages.

    Raises:
        ProblemError: every invalid field, each with its path.
    """
    try:
        spec = ProblemSpec.model_validate(data)
    except ValidationError as exc:
        raise ProblemError(_validation_errors(exc), source) from None
    errors: list[tuple[str, str]] = []

    def attempt(path: str, build, join: bool = False):
        try:
            return build()
        except InvalidInput as exc:
            message = str(exc)
            # tasks' messages start with the argument at fault, which extends the path.
            field, sep, rest = message.partition(": ")
            if join and sep and re.fullmatch(r"[\w\[\]]+", field):
                errors.append((f"{path}.{field}", rest))
            else:
                errors.append((path, message))
            return None

    arm = attempt("arm", spec.arm.build)
    scene = None
    if spec.scene is not None:
        obstacles = [attempt(f"scene[{k}]", o.build) for k, o in enumerate(spec.scene)]
        if None not in obstacles:
            scene = attempt("scene", lambda: Scene(obstacles))
    kind = next(k for k in TASK_KINDS if getattr(spec.task, k) is not None)
    task = attempt(f"task.{kind}", lambda: spec.task.build(Path(base_dir)), join=True)
    if task is not None and len(task[0]) < 3:
        errors.append(("task", f"resolve needs at least 3 poses, the task gives {len(task[0])}"))
    q_start = None
    if spec.solve.q_start_deg is not None:
        q_start = np.radians(spec.solve.q_start_deg)
        if arm is not None and task is not None:
            gap = float(np.abs(arm.fk(q_start) - task[0][0]).max())
            if gap > 1e-6:
                errors.append(
                    (
                        "solve.q_start_deg",
                        f"fk(q_start) differs from the task's first pose by {gap:.3g} (largest "
                        "entry, m or rotation); resolve needs ≤ 1e-6",
                    )
                )
    if errors:
        raise ProblemError(errors, source)
    expect = Expectation()
    if spec.expect is not None:
        expect = Expectation(spec.expect.status, spec.expect.report_contains)
    return Problem(
        name=spec.name,
        description=spec.description,
        arm=arm,
        scene=scene,
        poses=task[0],
        times=task[1],
        config=spec.solve.config,
        q_start=q_start,
        solver=spec.solve.solver,
        options=spec.solve.options.build(),
        expect=expect,
        source=source,
    )


# ---------------------------------------------------------------- errors


_MESSAGES = {
    "missing": "required key is missing",
    "float_type": "expected a number, got {input}",
    "float_parsing": "expected a number, got {input}",
    "finite_number": "expected a finite number, got {input}",
    "int_type": "expected an integer, got {input}",
    "int_parsing": "expected an integer, got {input}",
    "int_from_float": "expected an integer, got {input}",
    "greater_than": "expected a number > {gt:g}, got {input}",
    "greater_than_equal": "expected a number ≥ {ge:g}, got {input}",
    "literal_error": "expected {expected}, got {input}",
    "list_type": "expected a list, got {input}",
    "too_short": "expected at least {min_length} items, got {actual_length}",
    "model_type": "expected a mapping of keys, got {input}",
    "model_attributes_type": "expected a mapping of keys, got {input}",
    "dict_type": "expected a mapping of keys, got {input}",
    "string_type": "expected text, got {input}",
    "string_too_short": "expected non-empty text",
    "bool_type": "expected true or false, got {input}",
    "union_tag_invalid": "expected one of {expected_tags}, got {tag!r}",
    "union_tag_not_found": "required key is missing: one of " + ", ".join(OBSTACLE_TYPES),
}


def _validation_errors(exc: ValidationError) -> list[tuple[str, str]]:
    out, wrong_version = [], False
    for error in exc.errors():
        loc = tuple(error["loc"])
        ctx = error.get("ctx", {})
        # A discriminated union puts the member's tag in the path: scene[2].box.size.
        if len(loc) > 2 and loc[0] == "scene" and loc[2] in OBSTACLE_TYPES:
            loc = loc[:2] + loc[3:]
        kind = error["type"]
        if kind in ("union_tag_invalid", "union_tag_not_found"):
            loc += ("type",)
        cause = ctx.get("error")
        if isinstance(cause, _FieldError):
            loc += cause.loc
            message = str(cause)
        elif kind == "extra_forbidden":
            message = _unknown_key(loc[-1], error["input"])
        elif kind == "value_error" and cause is not None:
            message = str(cause)
        else:
            try:
                message = _MESSAGES[kind].format(input=_show(error["input"]), **ctx)
            except KeyError:  # a kind or context without a message of ours
                message = error["msg"]
        if loc == ("schema_version",) and kind != "missing":
            wrong_version = True
            out.insert(0, (_path(loc), message))
        else:
            out.append((_path(loc), message))
    # A file of another schema version is judged by that alone: the rest may be valid there.
    return out[:1] if wrong_version else out


def _path(loc: Sequence[str | int]) -> str:
    out = ""
    for part in loc:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out or "(top level)"


def _show(value: object) -> str:
    if value is None:
        return "nothing (null)"
    try:
        text = json.dumps(value)
    except (TypeError, ValueError):
        text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


# ---------------------------------------------------------------- YAML and JSON


class _Loader(yaml.SafeLoader):
    """PyYAML's safe loader, rejecting repeated keys and reading ``1e-3`` as a number (YAML 1.2;
    PyYAML alone reads it as text)."""


def _mapping(loader: _Loader, node: yaml.MappingNode, deep: bool = False) -> dict:
    loader.flatten_mapping(node)
    seen: dict[object, int] = {}
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=deep)
        try:
            first = seen.setdefault(key, key_node.start_mark.line)
        except TypeError:
            continue  # unhashable: construct_mapping reports it
        if first != key_node.start_mark.line:
            raise yaml.constructor.ConstructorError(
                None, None, f"repeated key {key!r} (first at line {first + 1})", key_node.start_mark
            )
    return loader.construct_mapping(node, deep=deep)


_Loader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _mapping)
_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?[0-9][0-9_]*(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"),
)


def _parse_yaml(text: str, path: Path) -> object:
    try:
        return yaml.load(text, Loader=_Loader)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = " ".join(p for p in (exc.context, exc.problem) if p)
        raise ProblemError([(FILE, f"invalid YAML{where}: {problem}")], path) from None
    except yaml.YAMLError as exc:
        raise ProblemError([(FILE, f"invalid YAML: {exc}")], path) from None


def _parse_json(text: str, path: Path) -> object:
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        where = f"line {exc.lineno}, column {exc.colno}"
        raise ProblemError([(FILE, f"invalid JSON at {where}: {exc.msg}")], path) from None
