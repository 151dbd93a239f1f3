"""The problem schema's top level: the arm, the solve options, the expectation and the file.

See :mod:`resolver.problem` for the file format."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import (
    AfterValidator,
    BeforeValidator,
    PrivateAttr,
    field_validator,
    model_validator,
)

from ..model.arm import Arm
from ..model.collision import CollisionModel
from ..model.config import Config
from ..path.options import ResolveOptions
from ..path.result import Status
from .fields import (
    SCHEMA_VERSION,
    Count,
    FieldError,
    JointRates,
    JointValues,
    NonNegative,
    Positive,
    Spec,
    Text,
    Vec7,
    count_field,
    show_value,
)
from .scene_specs import CollisionSpec, ObstacleSpec
from .task_specs import PoseSpec, TaskSpec

PRESETS = {"iiwa14": Arm.iiwa14, "iiwa7": Arm.iiwa7}
GEOMETRY = ("d_bs", "d_se", "d_ew", "d_wf", "signs")


class ArmSpec(Spec):
    """A preset, optionally with other limits, a custom SRS arm, or an arm from a URDF.

    Attributes:
        preset: ``iiwa14`` or ``iiwa7``; then the lengths and signs are the preset's.
        urdf: a URDF file, relative to the problem file; then the lengths, signs, limits and
            speeds are the URDF's (``velocity_deg_s`` with all seven joints replaces the speeds).
        base_link, tip_link: the URDF chain's ends (defaults: the root, and the single leaf
            reached through seven revolute joints); with ``urdf`` only. ``tool`` then goes from
            ``tip_link`` to the TCP.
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
    signs: Annotated[list[Literal[1, -1]], AfterValidator(count_field(7))] | None = None
    lower_deg: JointValues | None = None
    upper_deg: JointValues | None = None
    velocity_deg_s: JointRates | None = None
    acceleration_deg_s2: JointRates | None = None
    tool: PoseSpec | None = None
    collision: CollisionSpec | None = None
    urdf: Text | None = None
    base_link: Text | None = None
    tip_link: Text | None = None
    _limits: dict[str, np.ndarray | None] = PrivateAttr()

    @model_validator(mode="after")
    def _complete(self) -> ArmSpec:
        if self.urdf is None:
            links = [k for k in ("base_link", "tip_link") if getattr(self, k) is not None]
            if links:
                raise FieldError((links[0],), "only with urdf: the link names a URDF chain's end")
        else:
            return self._complete_urdf()
        if self.preset is not None:
            fixed = [k for k in GEOMETRY if getattr(self, k) is not None]
            if fixed:
                raise FieldError(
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
                raise FieldError((missing[0],), "required for a custom arm (or give a preset)")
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
                raise FieldError((key,), "needs all 7 joints: there are no preset values to change")
            values = np.zeros(7) if default is None else np.array(default, dtype=float)
            for joint, value in given.items():
                values[joint - 1] = value
            limits[key] = values
        bad = np.flatnonzero(limits["lower_deg"] >= limits["upper_deg"])
        if bad.size:
            j = int(bad[0])
            key = "upper_deg" if self.upper_deg is not None else "lower_deg"
            raise FieldError(
                (key,),
                f"joint {j + 1} needs lower < upper, got lower {limits['lower_deg'][j]:g}° and "
                f"upper {limits['upper_deg'][j]:g}°",
            )
        self._limits = limits
        return self

    def _complete_urdf(self) -> ArmSpec:
        fixed = [k for k in ("preset", *GEOMETRY) if getattr(self, k) is not None]
        if fixed:
            raise FieldError((fixed[0],), "not allowed with urdf, which gives the arm's geometry")
        limits = [k for k in ("lower_deg", "upper_deg", "acceleration_deg_s2")]
        given = [k for k in limits if getattr(self, k) is not None]
        if given:
            raise FieldError((given[0],), "not allowed with urdf: the limits are the URDF's")
        if self.velocity_deg_s is not None and len(self.velocity_deg_s) != 7:
            raise FieldError(("velocity_deg_s",), "with urdf, give all 7 joints' speeds")
        self._limits = {}
        return self

    def build(self, base_dir: Path = Path(".")) -> Arm:
        """The arm; InvalidInput from the library passes through (the caller adds the path).

        Args:
            base_dir: the directory a relative ``urdf`` path starts from (the problem file's).
        """
        tool = None if self.tool is None else self.tool.matrix4
        if self.urdf is not None:
            path = Path(self.urdf)
            speeds = None
            if self.velocity_deg_s is not None:
                speeds = np.radians([self.velocity_deg_s[j] for j in range(1, 8)])
            arm = Arm.from_urdf(
                path if path.is_absolute() else Path(base_dir) / path,
                base_link=self.base_link,
                tip_link=self.tip_link,
                tool=tool,
                name=self.name,
                velocity=speeds,
            )
            if self.collision is None:
                return arm
            return dataclasses.replace(arm, collision=self.collision.build(arm.collision))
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


def config_field(value: object) -> Config | str:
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
        f"got {show_value(value)}"
    )


def preference_field(value: object) -> str | float:
    if value in ("smooth", "elbow_up"):
        return value
    if isinstance(value, dict) and list(value) == ["target_alpha_deg"]:
        target = value["target_alpha_deg"]
        ok = isinstance(target, (int, float)) and not isinstance(target, bool)
        if ok and math.isfinite(target):
            return math.radians(target)
    raise ValueError(
        f"expected 'smooth', 'elbow_up' or {{target_alpha_deg: <degrees>}}, got {show_value(value)}"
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
    preference: Annotated[str | float, BeforeValidator(preference_field)] | None = None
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

    config: Annotated[Any, BeforeValidator(config_field)] = "auto"
    q_start_deg: Vec7 | None = None
    solver: Literal["osqp"] = "osqp"
    options: OptionsSpec = OptionsSpec()


def status_field(value: object) -> Status:
    names = [s.value for s in Status]
    if value not in names:
        raise ValueError(
            f"expected one of {', '.join(repr(n) for n in names)}, got {show_value(value)}"
        )
    return Status(value)


class ExpectSpec(Spec):
    """What solving must give: a ``status`` (e.g. ``solved``, ``corridor disconnected``) and
    optionally text the report must contain."""

    status: Annotated[Status, BeforeValidator(status_field)]
    report_contains: Text | None = None


def schema_version_field(value: object) -> int:
    if isinstance(value, bool) or value != SCHEMA_VERSION:
        raise ValueError(
            f"expected {SCHEMA_VERSION} (the only version this library reads), "
            f"got {show_value(value)}"
        )
    return SCHEMA_VERSION


class ProblemSpec(Spec):
    """The whole file, as validated; :func:`parse_problem` turns it into a :class:`Problem`."""

    schema_version: Annotated[int, BeforeValidator(schema_version_field)]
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
                raise FieldError((k, "name"), f"{obstacle.name!r} is already scene[{j}]'s name")
            first[obstacle.name] = k
        return scene
