"""Problems: validated, ready to solve; read from YAML or JSON files or from a mapping."""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydantic import (
    ValidationError,
)

from ..errors import InvalidInput
from ..model.arm import Arm
from ..model.config import Config
from ..path.options import Progress, ResolveOptions
from ..path.resolve import resolve
from ..path.result import Resolution, Status
from ..scene.scene import Scene
from .fields import FILE, FieldError, ProblemError, field_path, show_value, unknown_key_message
from .limits import DEFAULT_LIMITS, Limits, read_bounded
from .scene_specs import OBSTACLE_TYPES
from .schema import ProblemSpec
from .task_specs import TASK_KINDS
from .yaml_loader import parse_json, parse_yaml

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


def load_problem(path: str | Path, limits: Limits = DEFAULT_LIMITS) -> Problem:
    """Read and validate a problem file (``.json`` as JSON, anything else as YAML).

    Args:
        path: the file: a regular file of at most ``limits.file_bytes``.
        limits: the bounds on what the file may ask for (see :class:`Limits`).

    Raises:
        ProblemError: the file is missing, unreadable, not a regular file or too large, has a
            syntax error (with its line), asks for more than ``limits``, or any field is
            invalid; every error carries its field path.
    """
    if not isinstance(limits, Limits):
        raise InvalidInput(f"limits: expected a Limits, got {type(limits).__name__}")
    path = Path(path)
    try:
        raw = read_bounded(path, limits.file_bytes, FILE)
    except InvalidInput as exc:
        raise ProblemError([(FILE, str(exc).removeprefix(f"{FILE}: "))], path) from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        message = f"not UTF-8 text (byte {exc.start}); expected YAML or JSON"
        raise ProblemError([(FILE, message)], path) from None
    if path.suffix.lower() == ".json":
        data = parse_json(text, path, limits)
    else:
        data = parse_yaml(text, path, limits)
    return parse_problem(data, path.parent, source=path, limits=limits)


def parse_problem(
    data: dict,
    base_dir: str | Path = ".",
    *,
    source: Path | None = None,
    limits: Limits = DEFAULT_LIMITS,
) -> Problem:
    """Validate a problem given as a dict (as read from YAML or JSON) and build it.

    Args:
        data: the problem's keys, see the module docstring.
        base_dir: the directory that relative file names (``task.csv.file``) start from;
            unless ``limits.data_outside``, data files must lie inside it.
        source: the file the data came from, for messages.
        limits: the bounds on obstacles, mesh sizes and waypoints (see :class:`Limits`).

    Raises:
        ProblemError: every invalid field, each with its path.
    """
    if not isinstance(limits, Limits):
        raise InvalidInput(f"limits: expected a Limits, got {type(limits).__name__}")
    errors = _size_errors(data, limits)
    if errors:
        raise ProblemError(errors, source)
    try:
        spec = ProblemSpec.model_validate(data)
    except ValidationError as exc:
        raise ProblemError(validation_errors(exc), source) from None
    except RecursionError:
        raise ProblemError([(FILE, "lists and mappings nested too deep")], source) from None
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

    arm = attempt("arm", lambda: spec.arm.build(Path(base_dir)))
    scene = None
    if spec.scene is not None:
        # File-based obstacles (meshes, clouds) read relative to the problem file's folder.
        obstacles = [
            attempt(f"scene[{k}]", lambda o=o: o.build(Path(base_dir)))
            for k, o in enumerate(spec.scene)
        ]
        if None not in obstacles:
            scene = attempt("scene", lambda: Scene(obstacles))
    kind = next(k for k in TASK_KINDS if getattr(spec.task, k) is not None)
    task = attempt(f"task.{kind}", lambda: spec.task.build(Path(base_dir), limits), join=True)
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


def _size_errors(data: object, limits: Limits) -> list[tuple[str, str]]:
    """Counts that bound the work, checked on the raw data before pydantic builds anything."""
    if not isinstance(data, dict):
        return []
    out = []
    scene = data.get("scene")
    if isinstance(scene, list):
        try:
            limits.check("obstacles", len(scene), "scene", "lists obstacles:")
        except InvalidInput as exc:
            out.append(("scene", str(exc).removeprefix("scene: ")))
            return out
        for k, item in enumerate(scene):
            if not isinstance(item, dict):
                continue
            for key, name, what in (
                ("faces", "triangles", "triangles:"),
                ("vertices", "points", "vertices:"),
            ):
                values = item.get(key)
                if isinstance(values, list) and len(values) > getattr(limits, name):
                    field = f"scene[{k}].{key}"
                    try:
                        limits.check(name, len(values), field, what)
                    except InvalidInput as exc:
                        out.append((field, str(exc).removeprefix(f"{field}: ")))
    task = data.get("task")
    if isinstance(task, dict) and isinstance(task.get("waypoints"), list):
        n = len(task["waypoints"])
        if n > limits.waypoints:
            out.append(
                (
                    "task.waypoints",
                    f"lists poses: {n:,}, more than the limit of "
                    f"{limits.waypoints:,} (Limits.waypoints)",
                )
            )
    return out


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


def validation_errors(exc: ValidationError) -> list[tuple[str, str]]:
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
        if isinstance(cause, FieldError):
            loc += cause.loc
            message = str(cause)
        elif kind == "extra_forbidden":
            message = unknown_key_message(loc[-1], error["input"])
        elif kind == "value_error" and cause is not None:
            message = str(cause)
        else:
            try:
                message = _MESSAGES[kind].format(input=show_value(error["input"]), **ctx)
            except KeyError:  # a kind or context without a message of ours
                message = error["msg"]
        if loc == ("schema_version",) and kind != "missing":
            wrong_version = True
            out.insert(0, (field_path(loc), message))
        else:
            out.append((field_path(loc), message))
    # A file of another schema version is judged by that alone: the rest may be valid there.
    return out[:1] if wrong_version else out
