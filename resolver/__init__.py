"""resolver: closed-form redundancy resolution for 7-DoF SRS arms (KUKA LBR iiwa and similar).

For a fixed end-effector pose the elbow of a spherical-shoulder, spherical-wrist arm can only
move on a circle about the shoulder-wrist axis; its angle α (the redundancy or arm angle) is the
one remaining degree of freedom. resolver computes exact IK at any α, the α that joint limits
and obstacles allow, and smooth α trajectories along Cartesian paths.

The package is layered (see the README's "Where things are"): :mod:`resolver.model` (the arm),
:mod:`resolver.scene` (obstacles), :mod:`resolver.path` (resolve, check, tracker),
:mod:`resolver.problem` (problem files) and :mod:`resolver.tools` (CLI, bench, plots). The arm
layer loads with the package; the others load when one of their names is first used, so that
``import resolver`` stays cheap.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

from .errors import Infeasible, InvalidInput, ResolverError, Unreachable
from .model.arcs import ArcSet
from .model.arm import Arm
from .model.circle import Circle, transport_reference
from .model.collision import CollisionModel, ToolCapsule
from .model.config import Config
from .model.ik import IKBatch, IKStatus
from .model.joint_arcs import JointArcs, joint_arcs_along, seed_wrist_forbidden_arc
from .model.joint_functions import JointFunctions
from .model.nearest import NearestIK
from .model.nearest_batch import NearestIKBatch
from .model.pose import pose_from_quaternion

if TYPE_CHECKING:
    from .path.feasibility import FeasibilityMap
    from .path.options import NLPOptions, ResolveOptions
    from .path.resolve import resolve
    from .path.result import Resolution, Status
    from .path.tracker import Tracker, TrackerStatus, TrackerStep
    from .problem.limits import Limits
    from .problem.load import Problem, ProblemError, load_problem, parse_problem
    from .scene.obstacles import (
        Box,
        Capsule,
        Cylinder,
        Mesh,
        Obstacle,
        Plane,
        PointCloud,
        Sphere,
    )
    from .scene.results import Clearance, CollisionQueryError, ObstacleArcs, Witness
    from .scene.scene import Scene
    from .tools.batch.engine import resolve_many
    from .tools.batch.pathset import PathSet, PathSetError

_LAZY = {
    "FeasibilityMap": "path.feasibility",
    "NLPOptions": "path.options",
    "ResolveOptions": "path.options",
    "resolve": "path.resolve",
    "Resolution": "path.result",
    "Status": "path.result",
    "Tracker": "path.tracker",
    "TrackerStatus": "path.tracker",
    "TrackerStep": "path.tracker",
    "Limits": "problem.limits",
    "resolve_many": "tools.batch.engine",
    "PathSet": "tools.batch.pathset",
    "PathSetError": "tools.batch.pathset",
    "Problem": "problem.load",
    "ProblemError": "problem.load",
    "load_problem": "problem.load",
    "parse_problem": "problem.load",
    "Box": "scene.obstacles",
    "Capsule": "scene.obstacles",
    "Cylinder": "scene.obstacles",
    "Mesh": "scene.obstacles",
    "Obstacle": "scene.obstacles",
    "Plane": "scene.obstacles",
    "PointCloud": "scene.obstacles",
    "Sphere": "scene.obstacles",
    "Clearance": "scene.results",
    "CollisionQueryError": "scene.results",
    "ObstacleArcs": "scene.results",
    "Witness": "scene.results",
    "Scene": "scene.scene",
}
# Modules users reach as attributes of the package, e.g. ``rs.tasks.line(...)``.
_MODULES = {"tasks": "problem.tasks", "baselines": "tools.baselines", "output": "tools.output"}


def __getattr__(name: str) -> object:
    if name in _LAZY:
        value = getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    elif name in _MODULES:
        value = importlib.import_module(f".{_MODULES[name]}", __name__)
    else:
        raise AttributeError(f"module 'resolver' has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *_LAZY, *_MODULES])


__all__ = [
    "ArcSet",
    "Arm",
    "Box",
    "Capsule",
    "Circle",
    "Clearance",
    "CollisionModel",
    "CollisionQueryError",
    "Config",
    "Cylinder",
    "FeasibilityMap",
    "IKBatch",
    "IKStatus",
    "Infeasible",
    "InvalidInput",
    "JointArcs",
    "JointFunctions",
    "Limits",
    "Mesh",
    "NLPOptions",
    "NearestIK",
    "NearestIKBatch",
    "Obstacle",
    "ObstacleArcs",
    "PathSet",
    "PathSetError",
    "Plane",
    "PointCloud",
    "Problem",
    "ProblemError",
    "Resolution",
    "ResolveOptions",
    "ResolverError",
    "Scene",
    "Sphere",
    "Status",
    "ToolCapsule",
    "Tracker",
    "TrackerStatus",
    "TrackerStep",
    "Unreachable",
    "Witness",
    "joint_arcs_along",
    "load_problem",
    "parse_problem",
    "pose_from_quaternion",
    "resolve",
    "resolve_many",
    "seed_wrist_forbidden_arc",
    "transport_reference",
]

__version__ = "0.1.0"
