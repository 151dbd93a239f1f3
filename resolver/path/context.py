"""What resolve and the baselines build before they choose α: one :class:`PathFrame` per path
(poses, times, the transported reference, the scene's certified arcs) and one
:class:`PathContext` per configuration (feasibility map, corridor, joint functions, cost).

Built once here, so that resolve, the baselines and the benchmarks measure the same problem.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import InvalidInput
from ..model.arm import Arm
from ..model.circle import transport_reference
from ..model.config import Config, as_config
from ..model.joint_functions import PathFunctions, path_functions
from ..model.joint_values import joint_floats
from ..scene.results import ObstacleArcs
from ..scene.scene import Scene
from .corridor import (
    Corridor,
    CorridorBreak,
    find_corridor,
    max_alpha_steps,
    path_geometry,
    preference_targets,
    reference_offsets,
)
from .cost import PathCost
from .feasibility import (
    DeferredWaypoints,
    FeasibilityMap,
    PartialMap,
    build_feasibility,
    check_path_inputs,
)
from .mount import Mount
from .options import Progress, ResolveOptions

TWO_PI = 2.0 * math.pi
LIMIT_TOL = 1e-9
"""rad: how far past a limit a start state may lie (rounding) and still count as inside."""


@dataclass(frozen=True)
class PathFrame:
    """One path, shared by all configurations.

    Everything here is in the model frame of ``mount.model`` (see :mod:`resolver.path.mount`):
    for an arm with a base transform or joint offsets, the poses, obstacles and start state the
    caller gave are mapped in, and results go back through ``mount.resolution``.

    Attributes:
        arm: the arm the path is solved with: ``mount.model``.
        poses: (N, 4, 4) TCP poses, model frame, m.
        times: (N,) strictly increasing times, s.
        scene: obstacles (model frame) or None.
        options: the margins, weights and solver settings.
        e1: (N, 3) the transported reference that measures α.
        offsets: (N,) the angle of e1 in the arm's fixed reference basis, rad.
        steps: (N − 1,) an upper bound on the α step the joint speed limits allow, rad.
        mount: the map between the caller's frame and joint coordinates and the model's.
        q_start: (7,) the start joint state (model values), or None.
        alpha_start: the start state's α in the transported reference, rad, or None.
        obstacle_arcs: per waypoint, the certified obstacle arcs found so far (they do not
            depend on the configuration, so every configuration reuses them).
        joint_arcs: per configuration index, the joint-limit arcs of every waypoint, kept
            for the lazy rounds (:mod:`resolver.path.lazy_obstacles`) and the deferred map.
        functions: per configuration index, the closed-form q(α) along the path, kept for
            the lazy rounds.
    """

    arm: Arm
    poses: np.ndarray
    times: np.ndarray
    scene: Scene | None
    options: ResolveOptions
    e1: np.ndarray
    offsets: np.ndarray
    steps: np.ndarray
    mount: Mount
    q_start: np.ndarray | None = None
    alpha_start: float | None = None
    obstacle_arcs: dict[int, ObstacleArcs] = field(default_factory=dict, repr=False)
    joint_arcs: dict[int, list] = field(default_factory=dict, repr=False)
    functions: dict[int, PathFunctions] = field(default_factory=dict, repr=False)


def path_frame(
    arm: Arm,
    poses: object,
    times: object,
    scene: Scene | None = None,
    options: ResolveOptions | None = None,
    q_start: object = None,
) -> PathFrame:
    """Validate a path and build its :class:`PathFrame`.

    ``arm``, ``poses``, ``scene`` and ``q_start`` are the caller's (user's base frame and joint
    coordinates); the frame holds them mapped into the model frame.

    Raises:
        InvalidInput: malformed poses, times, scene, options or q_start (named).
        Unreachable: a pose out of reach, naming the first.
    """
    if not isinstance(arm, Arm):
        raise InvalidInput(f"arm: expected a resolver.Arm, got {type(arm).__name__}")
    options = ResolveOptions() if options is None else options
    if not isinstance(options, ResolveOptions):
        raise InvalidInput(f"options: expected a ResolveOptions, got {type(options).__name__}")
    if scene is not None and not isinstance(scene, Scene):
        raise InvalidInput(f"scene: expected a Scene or None, got {type(scene).__name__}")
    P, t = check_path_inputs(arm, poses, times)
    # q_start is checked in the caller's coordinates, so a message names the caller's values.
    q0 = None if q_start is None else start_joints(arm, q_start, P[0])
    mount = Mount.of(arm)
    arm, P, scene = mount.model, mount.poses(P), mount.scene(scene)
    q0 = None if q0 is None else mount.joints(q0)
    geometry = path_geometry(arm, P, check=True)  # Unreachable names the first pose out of reach
    e1 = transport_reference(geometry[0], arm.circle(P[0]).e1)
    offsets = reference_offsets(arm, P, e1, geometry)
    alpha_start = None
    if q0 is not None:
        alpha_start = _wrap(float(arm.arm_angle(q0)) - float(offsets[0]))
    steps = max_alpha_steps(arm, P, t, geometry)
    return PathFrame(arm, P, t, scene, options, e1, offsets, steps, mount, q0, alpha_start)


def start_joints(arm: Arm, q_start: object, first_pose: np.ndarray) -> np.ndarray:
    """q_start (7,) as floats, checked to lie within the joint limits and to reach the first
    pose within 1e-6.

    Raises:
        InvalidInput: q_start is malformed, outside the limits, or ``fk(q_start)`` misses the
            first pose.
    """
    q0 = np.array(joint_floats(q_start, "q_start"))
    # A state on a limit, up to the rounding of IK, is inside.
    outside = np.flatnonzero((q0 < arm.lower - LIMIT_TOL) | (q0 > arm.upper + LIMIT_TOL))
    if outside.size:
        j = int(outside[0])
        raise InvalidInput(
            f"q_start: joint {j + 1} is {math.degrees(q0[j]):.3f}°, outside its limits "
            f"[{math.degrees(arm.lower[j]):.3f}°, {math.degrees(arm.upper[j]):.3f}°]"
        )
    mismatch = float(np.abs(arm.fk(q0) - first_pose).max())
    if mismatch > 1e-6:
        raise InvalidInput(
            f"q_start: fk(q_start) differs from poses[0] by {mismatch:.3g} (max entry), "
            "expected ≤ 1e-6"
        )
    return q0


@dataclass(frozen=True)
class PathContext:
    """One configuration of one path, ready to choose α in.

    Attributes:
        frame: the path.
        config: the configuration.
        feasibility: per waypoint, the feasible α (transported reference) and their causes.
        functions: the closed-form q(α) along the path.
        corridor: the channel resolve smooths in, or None when there is none.
        corridor_break: None, or where and why no channel exists (waypoint index, message).
        cost: the smoothing objective (with the preference targets when there is a corridor).
    """

    frame: PathFrame
    config: Config
    feasibility: FeasibilityMap
    functions: PathFunctions
    corridor: Corridor | None
    corridor_break: tuple[int, str] | None
    cost: PathCost

    # Shorthands, so that a context reads like the problem it describes.
    @property
    def poses(self) -> np.ndarray:
        return self.frame.poses

    @property
    def times(self) -> np.ndarray:
        return self.frame.times

    @property
    def scene(self) -> Scene | None:
        return self.frame.scene

    @property
    def options(self) -> ResolveOptions:
        return self.frame.options

    @property
    def e1(self) -> np.ndarray:
        return self.frame.e1

    @property
    def steps(self) -> np.ndarray:
        return self.frame.steps

    @property
    def targets(self) -> np.ndarray | None:
        """(N,) the preferred α of the cost, rad, or None."""
        return self.cost.targets if self.cost.lam else None

    @property
    def empty_waypoints(self) -> list[int]:
        """Waypoints with no feasible α at all."""
        return [k for k, w in enumerate(self.feasibility.waypoints) if w.arcs.is_empty]


def build_context(
    frame: PathFrame,
    config: Config | int,
    progress: Progress | None = None,
    partial: PartialMap | None = None,
) -> PathContext:
    """The feasibility map, corridor and cost of one configuration (see :class:`PathContext`).

    ``partial``: where the map must hold obstacle arcs (elsewhere it holds the joint-limit
    arcs only), or None for everywhere.
    """
    cfg = as_config(config, "config")
    arm, options = frame.arm, frame.options
    functions = frame.functions.get(cfg.index)
    if functions is None:
        functions = frame.functions[cfg.index] = path_functions(arm, frame.poses, cfg, frame.e1)
    feasibility = feasibility_map(frame, cfg, progress, partial)
    corridor = None
    corridor_break = None
    if not any(w.arcs.is_empty for w in feasibility.waypoints):
        try:
            corridor = find_corridor(feasibility, frame.steps, frame.alpha_start)
        except CorridorBreak as exc:
            corridor_break = (exc.index, str(exc))
    targets = None
    if corridor is not None:
        targets = preference_targets(arm, frame.poses, frame.e1, corridor, options)
    cost = PathCost(frame.times, options.cost_weights(frame.times), targets)
    return PathContext(frame, cfg, feasibility, functions, corridor, corridor_break, cost)


def feasibility_map(
    frame: PathFrame,
    config: Config,
    progress: Progress | None = None,
    partial: PartialMap | None = None,
) -> FeasibilityMap:
    """The feasibility map of one configuration along the frame's path, obstacle arcs certified
    where ``partial`` says (everywhere when None), whole circles kept in
    ``frame.obstacle_arcs``."""
    reword = None if frame.mount.plain else frame.mount.joint_reason
    return build_feasibility(
        frame.arm, frame.poses, config, frame.e1, frame.scene, frame.options, frame.offsets,
        progress, frame.obstacle_arcs, reword, partial, frame.joint_arcs,
        frame.functions.get(config.index),
    )  # fmt: skip


def deferred_map(frame: PathFrame, config: Config) -> FeasibilityMap:
    """The whole feasibility map of one configuration, certified on first read."""
    waypoints = DeferredWaypoints(lambda: tuple(feasibility_map(frame, config).waypoints))
    return FeasibilityMap(config, waypoints, frame.e1)


def _wrap(a: float) -> float:
    return (a + math.pi) % TWO_PI - math.pi
