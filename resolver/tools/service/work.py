"""What the service computes: validated request bodies in, JSON bodies out.

These functions run in the worker processes (resolve, arcs with a scene) or, for the
microsecond-scale requests (IK, arcs without a scene), in the server itself. They take the raw
request document and return the response as JSON bytes; every mistake in the document is a
:class:`resolver.ProblemError` listing ``(path, message)`` pairs, from the same validation as
problem files.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
import orjson
from pydantic import BaseModel, ValidationError

import resolver as rs

from ...problem.load import validation_errors as _validation_errors
from ...problem.schema import ArmSpec
from ..output import SCHEMA_VERSION, config_dict
from .limits import Limits, named_files, over_limits, scene_over_limits
from .models import ArcsRequest, IKRequest

M = TypeVar("M", bound=BaseModel)
Progress = Callable[[str, int, int], None]

_NOWHERE = Path("/nonexistent/resolver-service")
"""The base directory given to :func:`resolver.parse_problem`: no request may read a file."""

_ARMS: dict[bytes, rs.Arm] = {}
_ARM_CACHE_SIZE = 64


def dumps(body: Any) -> bytes:
    """JSON bytes; numpy arrays are written natively, and NaN and ±inf become null."""
    return orjson.dumps(body, option=orjson.OPT_SERIALIZE_NUMPY)


def parse_json(body: bytes) -> Any:
    """The request document of ``body``.

    Raises:
        ProblemError: the body is not JSON (path ``(body)``).
    """
    try:
        return orjson.loads(body)
    except orjson.JSONDecodeError as exc:
        raise rs.ProblemError([("(body)", f"not valid JSON: {exc}")]) from None


def validate(model: type[M], data: Any) -> M:
    """``data`` validated as ``model``, with the problem files' error paths and messages."""
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        raise rs.ProblemError(_validation_errors(exc)) from None


def _arm(data: dict) -> rs.Arm:
    """The arm of a request's ``arm`` section (default ``{preset: iiwa14}``), cached by its
    raw JSON: validating an arm section builds a preset (about 0.5 ms, longer than the IK)."""
    raw = data.get("arm", {"preset": "iiwa14"})
    try:
        key = orjson.dumps(raw, option=orjson.OPT_SORT_KEYS)
    except TypeError:
        key = None
    arm = _ARMS.get(key) if key is not None else None
    if arm is not None:
        return arm
    try:
        spec = ArmSpec.model_validate(raw)
    except ValidationError as exc:
        raise rs.ProblemError([(_under("arm", p), m) for p, m in _validation_errors(exc)]) from None
    try:
        arm = spec.build()
    except rs.InvalidInput as exc:
        raise rs.ProblemError([("arm", str(exc))]) from None
    if key is not None:
        if len(_ARMS) >= _ARM_CACHE_SIZE:
            _ARMS.pop(next(iter(_ARMS)))
        _ARMS[key] = arm
    return arm


def _under(prefix: str, path: str) -> str:
    if path == "(top level)":
        return prefix
    return f"{prefix}{path}" if path.startswith("[") else f"{prefix}.{path}"


def _request(model: type[M], data: Any) -> tuple[M, rs.Arm]:
    """``data`` validated as ``model`` (its ``arm`` left raw) and its arm; the errors of both
    together."""
    errors: list[tuple[str, str]] = []
    req = arm = None
    try:
        req = validate(model, data)
    except rs.ProblemError as exc:
        errors += exc.errors
    if isinstance(data, dict):
        try:
            arm = _arm(data)
        except rs.ProblemError as exc:
            errors += exc.errors
    if errors:
        raise rs.ProblemError(errors)
    return req, arm


class _IKFields(IKRequest):
    """:class:`IKRequest` with its ``arm`` left raw: :func:`_arm` validates it, cached."""

    arm: Any = None


class _ArcsFields(ArcsRequest):
    """:class:`ArcsRequest` with its ``arm`` left raw."""

    arm: Any = None


def _config(cfg: rs.Config) -> dict[str, int]:
    return {"shoulder": cfg.shoulder, "elbow": cfg.elbow, "wrist": cfg.wrist, "index": cfg.index}


# ---------------------------------------------------------------- problems


def validate_problem(data: Any, limits: Limits) -> rs.Problem:
    """A problem document checked for file names and size limits, then validated and built
    by :func:`resolver.parse_problem`.

    Raises:
        ProblemError: every refused, oversized or invalid field.
    """
    if not isinstance(data, dict):
        raise rs.ProblemError([("(top level)", "expected a problem document (a JSON object)")])
    errors = named_files(data) + over_limits(data, limits)
    if errors:
        raise rs.ProblemError(errors)
    problem = rs.parse_problem(data, _NOWHERE)
    if len(problem.times) > limits.max_waypoints:
        raise rs.ProblemError(
            [
                (
                    "task",
                    f"{len(problem.times)} waypoints exceed this server's limit of "
                    f"{limits.max_waypoints}",
                )
            ]
        )
    return problem


def resolution_body(res: rs.Resolution, problem: rs.Problem) -> dict[str, Any]:
    """The JSON body of a resolution: the fields of :func:`resolver.output.write_result`'s
    ``.json`` file plus elbow, joint margins, stretch factors and solver details."""
    arrays = ("t", "q", "qd", "qdd", "alpha", "elbow", "clearance", "joint_margin")
    body: dict[str, Any] = {
        "schema_version": SCHEMA_VERSION,
        "name": problem.name,
        "arm": problem.arm.name,
        "status": res.status.value,
        "ok": bool(res.ok),
    }
    body.update(
        {k: np.ascontiguousarray(getattr(res, k), dtype=np.float64) for k in arrays},
    )
    body.update(
        config=config_dict(res),
        report=res.report,
        stretch=[{"first": int(a), "last": int(b), "factor": float(f)} for a, b, f in res.stretch],
        iterations=int(res.iterations),
        cost=float(res.cost),
        solver_status=res.solver_status,
        timings={k: float(v) for k, v in res.timings.items()},
    )
    return body


def solve(data: Any, limits: Limits, progress: Progress | None = None) -> bytes:
    """Validate and resolve a problem document; the resolution as JSON bytes."""
    problem = validate_problem(data, limits)
    return dumps(resolution_body(problem.solve(progress=progress), problem))


# ---------------------------------------------------------------- one pose


def ik(data: Any) -> bytes:
    """``POST /v1/ik``: every (or one) configuration's IK solution at the pose and α."""
    req, arm = _request(_IKFields, data)
    T = req.pose.matrix4
    configs = rs.Config.all() if req.config is None else (req.config,)
    body: dict[str, Any] = {"arm": arm.name, "alpha": req.alpha, "reachable": True, "reason": ""}
    try:
        Q = arm.ik_all(T, req.alpha)
    except rs.Unreachable as exc:
        body.update(reachable=False, reason=str(exc), solutions=[])
        return dumps(body)
    rows = [cfg.index for cfg in configs]
    Q = Q[rows]
    finite = np.isfinite(Q).all(axis=1)
    errors = np.full(len(Q), np.nan)
    if req.fk_error:  # measured by FK, independently of the IK that produced q
        errors = np.abs(arm.fk(np.where(finite[:, None], Q, 0.0)) - T).max(axis=(1, 2))
    inside = arm.within_limits(Q)
    body["solutions"] = [
        {
            "config": _config(cfg),
            "q": Q[k],
            "within_limits": bool(finite[k] and inside[k]),
            "fk_error": float(errors[k]) if finite[k] and req.fk_error else None,
        }
        for k, cfg in enumerate(configs)
    ]
    return dumps(body)


def arcs_need_worker(data: Any) -> bool:
    """True when an arcs request has obstacles (certified arcs take milliseconds and more);
    without, it is answered in microseconds in the server."""
    return isinstance(data, dict) and bool(data.get("scene"))


def arcs(data: Any, limits: Limits) -> bytes:
    """``POST /v1/arcs``: the feasible α of a pose per configuration, with the causes."""
    errors = named_files(data) if isinstance(data, dict) else []
    if isinstance(data, dict):
        errors += scene_over_limits(data.get("scene"), limits, "scene")
    if errors:
        raise rs.ProblemError(errors)
    req, arm = _request(_ArcsFields, data)
    T = req.pose.matrix4
    scene = None
    if req.scene:
        built, errors = [], []
        for k, spec in enumerate(req.scene):
            try:
                built.append(spec.build())
            except rs.InvalidInput as exc:
                errors.append((f"scene[{k}]", str(exc)))
        if errors:
            raise rs.ProblemError(errors)
        try:
            scene = rs.Scene(built)
        except rs.InvalidInput as exc:
            raise rs.ProblemError([("scene", str(exc))]) from None
    configs = rs.Config.all() if req.config is None else (req.config,)
    body: dict[str, Any] = {"arm": arm.name, "reachable": True, "reason": "", "fixed_collision": ""}
    margin = float(np.radians(req.joint_margin_deg))
    try:
        per_config = [(cfg, arm.joint_arcs(T, cfg, margin)) for cfg in configs]
    except rs.Unreachable as exc:
        body.update(reachable=False, reason=str(exc), configs=[])
        return dumps(body)
    obstacles = None
    if scene is not None:
        obstacles = scene.obstacle_arcs(arm, T, req.obstacle_margin)
        body["fixed_collision"] = obstacles.fixed_collision
    out = []
    for cfg, breakdown in per_config:
        feasible = breakdown.arcs
        forbidden = [
            {"cause": f"joint {j + 1}", "arcs": (~allowed).intervals}
            for j, allowed in enumerate(breakdown.per_joint)
            if not allowed.is_full
        ]
        reason = breakdown.reason
        if obstacles is not None:
            feasible = feasible & obstacles.free
            forbidden += [
                {"cause": name, "arcs": arcs_.intervals}
                for name, arcs_ in obstacles.forbidden_by.items()
            ]
            if feasible.is_empty and not reason:
                reason = obstacles.fixed_collision or "the joint limits and obstacles leave no α"
        out.append(
            {
                "config": _config(cfg),
                "feasible": feasible.intervals,
                "measure": feasible.measure,
                "forbidden": forbidden,
                "reason": reason,
            }
        )
    body["configs"] = out
    return dumps(body)


# ---------------------------------------------------------------- in a worker


def run_in_worker(kind: str, body: bytes, limits: Limits, progress: Progress) -> bytes:
    """What a worker process does with one task: ``resolve`` or ``arcs`` of a raw body."""
    data = parse_json(body)
    if kind == "resolve":
        return solve(data, limits, progress)
    if kind == "arcs":
        return arcs(data, limits)
    raise rs.InvalidInput(f"kind: expected 'resolve' or 'arcs', got {kind!r}")


WARM_UP = {
    "schema_version": 1,
    "name": "warm_up",
    "description": "A short line, solved once by each new worker.",
    "arm": {"preset": "iiwa14"},
    "task": {
        "line": {
            "start": {"position": [0.5, -0.1, 0.4], "rpy_deg": [180, 0, 0]},
            "end": {"position": [0.5, 0.1, 0.4], "rpy_deg": [180, 0, 0]},
            "speed": 0.1,
            "samples": 20,
        }
    },
}


def warm_up() -> None:
    """Solve a short problem once, so that a worker's first request does not pay the first
    call's costs (imports inside the solvers, caches)."""
    with contextlib.suppress(rs.ResolverError):  # a failed warm-up only slows the first request
        solve(WARM_UP, Limits())
