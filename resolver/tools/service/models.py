"""Request and response bodies of the HTTP service, as pydantic models.

The request bodies reuse the problem file's own field types (:mod:`resolver.problem`): an arm
is written as in a problem file's ``arm:`` section, a pose as in its ``pose:`` keys, an obstacle
as one ``scene:`` entry, and ``/v1/resolve`` takes a whole problem document. So a request is
validated by the same code, and with the same messages, as a problem file.

Units: m, s and rad unless the key ends in ``_deg`` (degrees), as in problem files.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, Strict

from ...problem.fields import NonNegative, Number, Spec
from ...problem.scene_specs import ObstacleSpec
from ...problem.schema import ArmSpec, ProblemSpec
from ...problem.schema import config_field as _config
from ...problem.task_specs import PoseSpec

ERROR_KINDS = (
    "invalid_input",
    "unauthorized",
    "not_found",
    "method_not_allowed",
    "conflict",
    "too_large",
    "busy",
    "timeout",
    "internal",
)
"""The ``error`` values of an :class:`ErrorBody`."""


# ---------------------------------------------------------------- requests


def _default_arm() -> ArmSpec:
    return ArmSpec(preset="iiwa14")


class IKRequest(Spec):
    """``POST /v1/ik``: the IK solutions of one TCP pose at one redundancy angle.

    Attributes:
        arm: as a problem file's ``arm`` section (default ``{preset: iiwa14}``).
        pose: the TCP pose in the base frame: ``matrix`` (4×4 rows, m), ``position`` +
            ``quat`` + ``order`` (``wxyz`` or ``xyzw``), or ``position`` + ``rpy_deg``.
        alpha: the redundancy angle α, rad.
        config: one configuration (an index 0..7 or ``{shoulder, elbow, wrist}`` signs); left
            out, all 8 are returned in index order.
        fk_error: also measure each solution's FK closure error (costs about as much as the
            IK itself, so it is off by default).
    """

    arm: ArmSpec = Field(default_factory=_default_arm)
    pose: PoseSpec
    alpha: Number
    config: Annotated[Any, BeforeValidator(_config)] | None = None
    fk_error: Annotated[bool, Strict()] = False


class ArcsRequest(Spec):
    """``POST /v1/arcs``: the feasible α of one TCP pose, with the cause of every forbidden arc.

    Attributes:
        arm: as a problem file's ``arm`` section (default ``{preset: iiwa14}``).
        pose: the TCP pose in the base frame, as in :class:`IKRequest`.
        config: one configuration; left out, all 8.
        scene: obstacles, as a problem file's ``scene`` list (inline data only).
        joint_margin_deg: kept from every joint limit, degrees.
        obstacle_margin: clearance kept from every obstacle, m.
    """

    arm: ArmSpec = Field(default_factory=_default_arm)
    pose: PoseSpec
    config: Annotated[Any, BeforeValidator(_config)] | None = None
    scene: list[ObstacleSpec] | None = None
    joint_margin_deg: NonNegative = 0.0
    obstacle_margin: NonNegative = 0.0


ProblemBody = ProblemSpec
"""``POST /v1/resolve`` and ``POST /v1/jobs``: a problem document, the YAML schema as JSON."""


# ---------------------------------------------------------------- responses


class _Out(BaseModel):
    model_config = ConfigDict(extra="forbid")


class FieldError(_Out):
    """One invalid field: its path (``task.line.samples``) and what was expected."""

    path: str
    message: str


class ErrorBody(_Out):
    """Every error response: a kind (see :data:`ERROR_KINDS`) and a detail, the list of
    invalid fields for ``invalid_input`` and a sentence otherwise."""

    error: str
    detail: str | list[FieldError]


class Health(_Out):
    """``GET /v1/health``."""

    status: Literal["ok"]
    version: str
    workers: int
    workers_busy: int
    workers_free: int
    requests_queued: int
    jobs_queued: int
    jobs_running: int


class ArmInfo(_Out):
    """A preset's parameters: lengths in m, limits in rad, speeds in rad/s."""

    name: str
    d_bs: float
    d_se: float
    d_ew: float
    d_wf: float
    signs: list[int]
    lower: list[float]
    upper: list[float]
    velocity: list[float]


class Arms(_Out):
    """``GET /v1/arms``: the presets by name."""

    arms: dict[str, ArmInfo]


class ConfigBody(_Out):
    """A configuration: the signs of q2, q4 and q6 and its index."""

    shoulder: int
    elbow: int
    wrist: int
    index: int


class IKSolution(_Out):
    """One configuration's solution: ``q`` in rad (null entries when it does not exist),
    whether it is inside the joint limits, and, when asked for, its FK closure error (largest
    entry of fk(q) − T: m and rotation)."""

    config: ConfigBody
    q: list[float | None]
    within_limits: bool
    fk_error: float | None


class IKResponse(_Out):
    """``POST /v1/ik``. An unreachable pose is an answer (``reachable`` false, with the
    reason), not an error."""

    arm: str
    alpha: float
    reachable: bool
    reason: str
    solutions: list[IKSolution]


Interval = Annotated[list[float], Field(min_length=2, max_length=2)]
"""An arc ``[lo, hi]`` of α in rad, within [-π, π]."""


class Forbidden(_Out):
    """Arcs of α forbidden by one cause: ``joint 3`` or an obstacle's name."""

    cause: str
    arcs: list[Interval]


class ConfigArcs(_Out):
    """One configuration's feasible α (joint limits and obstacles together), its measure in
    rad, the forbidden arcs by cause, and the reason when nothing is feasible."""

    config: ConfigBody
    feasible: list[Interval]
    measure: float
    forbidden: list[Forbidden]
    reason: str


class ArcsResponse(_Out):
    """``POST /v1/arcs``. ``fixed_collision`` says why obstacles forbid the whole circle (a
    link that does not move with α is too close), '' otherwise."""

    arm: str
    reachable: bool
    reason: str
    fixed_collision: str
    configs: list[ConfigArcs]


class Stretch(_Out):
    """For a path too fast for the velocity limits: waypoints ``first``..``last`` need
    ``factor`` times more time."""

    first: int
    last: int
    factor: float


class ResolutionBody(_Out):
    """A :class:`resolver.Resolution` (``/v1/resolve``, and a done job's ``result``).

    ``t`` in s, ``q`` rad, ``qd`` rad/s, ``qdd`` rad/s², ``alpha`` rad, ``elbow`` m,
    ``clearance`` m (null where there is no obstacle to measure or no solution), and
    ``joint_margin`` rad; values that do not exist are null. ``status`` is one of
    :class:`resolver.Status`'s values; infeasible is an answer, not an error.
    """

    schema_version: int
    name: str
    arm: str | None
    status: str
    ok: bool
    t: list[float | None]
    q: list[list[float | None]]
    qd: list[list[float | None]]
    qdd: list[list[float | None]]
    alpha: list[float | None]
    elbow: list[list[float | None]]
    clearance: list[float | None]
    joint_margin: list[float | None]
    config: ConfigBody | None
    report: str
    stretch: list[Stretch]
    iterations: int
    cost: float | None
    solver_status: str
    timings: dict[str, float | None]


JobState = Literal["queued", "running", "done", "failed", "cancelled"]


class JobProgress(_Out):
    """Where a running job is: the stage of :func:`resolver.resolve` and its counts."""

    stage: str
    done: int
    total: int


class JobAccepted(_Out):
    """``POST /v1/jobs``: the id and where to poll."""

    id: str
    state: JobState
    url: str


class JobBody(_Out):
    """``GET /v1/jobs/{id}``: state, progress, and the resolution once done (or the error of a
    failed job). Times are Unix seconds."""

    id: str
    state: JobState
    created: float
    updated: float
    progress: JobProgress | None
    error: ErrorBody | None
    result: ResolutionBody | None
