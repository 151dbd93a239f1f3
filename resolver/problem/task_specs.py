"""The problem schema's poses and tasks (waypoints, line, arc, via points, CSV)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
from pydantic import (
    Field,
    PrivateAttr,
    field_validator,
    model_validator,
)
from scipy.spatial.transform import Rotation

from ..errors import InvalidInput
from ..model.pose import pose_from_quaternion, pose_rows
from . import tasks
from .fields import Count, FieldError, Matrix4, Number, Positive, Spec, Text, Vec3, Vec4, one_of
from .limits import DEFAULT_LIMITS, Limits, data_path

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
                raise FieldError((extra[0],), f"not allowed with matrix; give one of {forms}")
            try:
                rows = pose_rows(self.matrix, "matrix")
            except InvalidInput as exc:
                raise FieldError(("matrix",), str(exc).removeprefix("matrix: ")) from None
            self._T = np.array([*rows, 0.0, 0.0, 0.0, 1.0]).reshape(4, 4)
            return self
        if self.quat is None and self.rpy_deg is None:
            raise ValueError(f"expected a pose: {forms}")
        if self.quat is not None and self.rpy_deg is not None:
            raise FieldError(("rpy_deg",), "give quat or rpy_deg, not both")
        if self.position is None:
            raise FieldError(("position",), "required with quat or rpy_deg (3 numbers, m)")
        if self.quat is not None and self.order is None:
            raise FieldError(
                ("order",), "required with quat: 'wxyz' (scalar first) or 'xyzw' (scalar last)"
            )
        if self.quat is None and self.order is not None:
            raise FieldError(("order",), "only used with quat")
        if self.quat is not None:
            try:
                self._T = pose_from_quaternion(self.position, self.quat, self.order)
            except InvalidInput as exc:
                raise FieldError(("quat",), str(exc).removeprefix("quaternion: ")) from None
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
        one_of(self, ("speed", "duration"))
        return self

    def build(self, limits: Limits = DEFAULT_LIMITS) -> tuple[np.ndarray, np.ndarray]:
        """Poses (N, 4, 4) and times (N,) in s."""
        return tasks.line(
            self.start.matrix4,
            self.end.matrix4,
            self.samples,
            speed=self.speed,
            duration=self.duration,
            limits=limits,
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

    def build(self, limits: Limits = DEFAULT_LIMITS) -> tuple[np.ndarray, np.ndarray]:
        """Poses (N, 4, 4) and times (N,) in s."""
        return tasks.arc(
            self.start.matrix4,
            self.center,
            self.axis,
            math.radians(self.angle_deg),
            self.samples,
            self.duration,
            limits=limits,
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
        one_of(self, ("samples_per_segment", "dt"))
        return self

    def build(self, limits: Limits = DEFAULT_LIMITS) -> tuple[np.ndarray, np.ndarray]:
        """Poses (N, 4, 4) and times (N,) in s."""
        return tasks.via(
            [p.matrix4 for p in self.points],
            self.speed,
            samples_per_segment=self.samples_per_segment,
            dt=self.dt,
            limits=limits,
        )


class CsvSpec(Spec):
    """A CSV table of timed poses; ``file`` is relative to the problem file's folder and, unless
    :attr:`Limits.data_outside`, must stay inside it (no absolute path, no ``..`` or symlink
    leading out); ``columns`` names the header's columns in order. See
    :func:`resolver.tasks.read_csv`."""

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

    def build(
        self, base_dir: Path, limits: Limits = DEFAULT_LIMITS
    ) -> tuple[np.ndarray, np.ndarray]:
        """Poses (N, 4, 4) and times (N,) in s from the file, found from ``base_dir``."""
        path = data_path(base_dir, self.file, limits, "file")
        return tasks.read_csv(path, self.columns, limits=limits)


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
                raise FieldError(
                    (k, "t"),
                    f"times must increase: got {waypoints[k].t:g} s after "
                    f"{waypoints[k - 1].t:g} s at waypoint {k - 1}",
                )
        return waypoints

    @model_validator(mode="after")
    def _one_kind(self) -> TaskSpec:
        one_of(self, TASK_KINDS)
        return self

    def build(
        self, base_dir: Path, limits: Limits = DEFAULT_LIMITS
    ) -> tuple[np.ndarray, np.ndarray]:
        """Poses (N, 4, 4) and times (N,) in s; InvalidInput names the generator's argument."""
        if self.waypoints is not None:
            limits.check("waypoints", len(self.waypoints), "waypoints", "lists poses:")
            poses = np.array([w.matrix4 for w in self.waypoints])
            return poses, np.array([w.t for w in self.waypoints])
        if self.csv is not None:
            return self.csv.build(base_dir, limits)
        return (self.line or self.arc or self.via).build(limits)
