"""resolver: closed-form redundancy resolution for 7-DoF SRS arms (KUKA LBR iiwa and similar).

For a fixed end-effector pose the elbow of a spherical-shoulder, spherical-wrist arm can only
move on a circle about the shoulder-wrist axis; its angle α (the redundancy or arm angle) is the
one remaining degree of freedom. resolver computes exact IK at any α, the α that joint limits
and obstacles allow, and smooth α trajectories along Cartesian paths.
"""

from .arcs import ArcSet
from .arm import Arm
from .circle import Circle, transport_reference
from .collision import CollisionModel, ToolCapsule
from .config import Config
from .errors import Infeasible, InvalidInput, ResolverError, Unreachable
from .ik import IKBatch, IKStatus
from .limits import JointArcs, JointFunctions, seed_wrist_forbidden_arc
from .nlp import NLPOptions
from .pose import pose_from_quaternion
from .problem import Problem, ProblemError, load_problem, parse_problem
from .scene import (
    Box,
    Capsule,
    Clearance,
    CollisionQueryError,
    Cylinder,
    Mesh,
    Obstacle,
    ObstacleArcs,
    Plane,
    Scene,
    Sphere,
    Witness,
)
from .tracker import Tracker, TrackerStatus, TrackerStep
from .trajectory import FeasibilityMap, Resolution, ResolveOptions, Status, resolve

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
    "Mesh",
    "NLPOptions",
    "Obstacle",
    "ObstacleArcs",
    "Plane",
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
    "load_problem",
    "parse_problem",
    "pose_from_quaternion",
    "resolve",
    "seed_wrist_forbidden_arc",
    "transport_reference",
]

__version__ = "0.1.0"
