"""A seeded battery of paths nobody tuned resolve for: lines, circles, orientation sweeps,
point-to-point moves, paths near the workspace boundary and over the base, on the iiwa 14, the
iiwa 7 and an iiwa 14 with tighter limits, with and without spheres and walls.

Every case is drawn from a seed, so a battery is reproducible; :mod:`resolver.tools.robustness`
confronts resolve's verdict on each case with independent routes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from ..model.arm import Arm
from ..problem.tasks import arc, interpolate
from ..scene.obstacles import Box, Sphere
from ..scene.scene import Scene

KINDS = ("line", "circle", "sweep", "point_to_point", "boundary", "over_base")
ARMS = ("iiwa14", "iiwa7", "iiwa14_tight")


@dataclass(frozen=True)
class Case:
    """One path of the battery.

    Attributes:
        name: ``<index>-<kind>-<arm>[-<scene>]``.
        kind: one of :data:`KINDS`.
        arm: the arm.
        poses: (N, 4, 4) TCP poses, base frame, m.
        times: (N,) s.
        scene: obstacles or None.
    """

    name: str
    kind: str
    arm: Arm
    poses: np.ndarray
    times: np.ndarray
    scene: Scene | None


def make_arm(name: str) -> Arm:
    """One of :data:`ARMS`; ``iiwa14_tight`` has 80 % of the iiwa 14's position limits."""
    if name == "iiwa14":
        return Arm.iiwa14()
    if name == "iiwa7":
        return Arm.iiwa7()
    base = Arm.iiwa14()
    return Arm(
        d_bs=base.d_bs,
        d_se=base.d_se,
        d_ew=base.d_ew,
        d_wf=base.d_wf,
        signs=base.signs,
        lower=0.8 * base.lower,
        upper=0.8 * base.upper,
        velocity=base.velocity,
        name="iiwa14_tight",
    )


def battery(count: int = 48, seed: int = 0, max_waypoints: int = 3000) -> list[Case]:
    """``count`` cases cycling through the kinds, arms and scenes, drawn from ``seed``.

    Waypoint counts are drawn log-uniformly from 100 to ``max_waypoints``.
    """
    rng = np.random.default_rng(seed)
    cases = []
    for i in range(count):
        kind = KINDS[i % len(KINDS)]
        arm_name = ARMS[(i // len(KINDS)) % len(ARMS)]
        arm = make_arm(arm_name)
        N = round(math.exp(rng.uniform(math.log(100), math.log(max(max_waypoints, 101)))))
        poses, length = _path(kind, arm, N, rng)
        speed = rng.uniform(0.05, 0.3)  # m/s (or rad/s for sweeps)
        duration = max(length / speed, 1.0)
        s = np.linspace(0.0, 1.0, N)
        times = duration * s
        scene_kind = ("none", "spheres", "walls")[(i // (len(KINDS) * len(ARMS))) % 3]
        scene = _scene(scene_kind, arm, poses, rng)
        label = f"{i:02d}-{kind}-{arm_name}" + ("" if scene is None else f"-{scene_kind}")
        cases.append(Case(label, kind, arm, poses, times, scene))
    return cases


def _tool_down(rng: np.random.Generator, tilt_deg: float = 25.0) -> np.ndarray:
    """A tool pointing roughly down, tilted at random by up to ``tilt_deg``."""
    down = Rotation.from_euler("y", 180.0, degrees=True)
    tilt = Rotation.from_rotvec(np.radians(tilt_deg) * rng.uniform(-1, 1, 3) / math.sqrt(3))
    yaw = Rotation.from_euler("z", rng.uniform(-180, 180), degrees=True)
    return (yaw * tilt * down).as_matrix()


def _pose(R: np.ndarray, p: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = p
    return T


def _min_jerk(N: int) -> np.ndarray:
    s = np.linspace(0.0, 1.0, N)
    return s**3 * (10.0 - 15.0 * s + 6.0 * s * s)


def _random_q(arm: Arm, rng: np.random.Generator) -> np.ndarray:
    return rng.uniform(0.85 * arm.lower, 0.85 * arm.upper)


def _path(kind: str, arm: Arm, N: int, rng: np.random.Generator) -> tuple[np.ndarray, float]:
    """Poses of one kind and the path's length (m, or rad for pure rotations)."""
    reach = arm.d_se + arm.d_ew
    shoulder = np.array([0.0, 0.0, arm.d_bs])
    if kind == "line":
        R = _tool_down(rng)
        a = np.array([rng.uniform(0.35, 0.6), rng.uniform(-0.5, 0.5), rng.uniform(0.15, 0.5)])
        b = a + rng.uniform(-0.35, 0.35, 3) * [0.6, 1.5, 0.6]
        poses = interpolate(_pose(R, a), _pose(R, b), _min_jerk(N))
        return poses, float(np.linalg.norm(b - a))
    if kind == "circle":
        R = _tool_down(rng, 10.0)
        center = np.array([rng.uniform(0.4, 0.6), rng.uniform(-0.2, 0.2), rng.uniform(0.2, 0.45)])
        radius = rng.uniform(0.05, 0.15)
        start = _pose(R, center + np.array([radius, 0.0, 0.0]))
        angle = rng.uniform(math.pi, 2.0 * math.pi)
        poses, _ = arc(start, center, [0.0, 0.0, 1.0], angle, N, duration=1.0)
        return poses, radius * angle
    if kind == "sweep":
        p = np.array([rng.uniform(0.4, 0.6), rng.uniform(-0.3, 0.3), rng.uniform(0.25, 0.55)])
        R0 = Rotation.from_matrix(_tool_down(rng, 10.0))
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        angle = np.radians(rng.uniform(40.0, 120.0))
        end = Rotation.from_rotvec(angle * axis) * R0
        poses = interpolate(_pose(R0.as_matrix(), p), _pose(end.as_matrix(), p), _min_jerk(N))
        return poses, 0.3 * angle  # a tool 0.3 m long sweeps this far
    if kind == "point_to_point":
        A = arm.fk(_random_q(arm, rng))
        B = arm.fk(_random_q(arm, rng))
        poses = interpolate(A, B, _min_jerk(N))
        turn = Rotation.from_matrix(A[:3, :3].T @ B[:3, :3]).magnitude()
        return poses, float(np.linalg.norm(B[:3, 3] - A[:3, 3])) + 0.3 * turn
    if kind == "boundary":
        # The wrist near the edge of the reach: an arc of the 95 % shell in front of the robot.
        R = _tool_down(rng, 15.0)
        heading = rng.uniform(-0.8, 0.8)
        span = rng.uniform(0.3, 0.8)
        angles = heading + span * (_min_jerk(N) - 0.5)
        r = 0.95 * reach
        wrists = shoulder + np.stack(
            [r * np.cos(angles) * 0.9, r * np.sin(angles) * 0.9, np.full(N, -0.2)], axis=1
        )
        flange_offset = R @ [0.0, 0.0, arm.d_wf]
        poses = np.repeat(np.eye(4)[None], N, axis=0)
        poses[:, :3, :3] = R
        poses[:, :3, 3] = wrists + flange_offset
        return poses, float(r * span)
    # over the base: a line across the base axis, high up
    R = _tool_down(rng, 20.0)
    z = arm.d_bs + rng.uniform(0.25, 0.5)
    heading = rng.uniform(-math.pi, math.pi)
    half = rng.uniform(0.15, 0.3)
    direction = np.array([math.cos(heading), math.sin(heading), 0.0])
    a, b = -half * direction + [0, 0, z], half * direction + [0, 0, z]
    return interpolate(_pose(R, a), _pose(R, b), _min_jerk(N)), 2.0 * half


def _scene(kind: str, arm: Arm, poses: np.ndarray, rng: np.random.Generator) -> Scene | None:
    if kind == "none":
        return None
    middle = poses[len(poses) // 2, :3, 3]
    if kind == "spheres":
        spheres = []
        for j in range(3):
            direction = rng.normal(size=3)
            direction /= np.linalg.norm(direction)
            center = middle + rng.uniform(0.2, 0.35) * direction
            center[2] = max(center[2], 0.1)
            spheres.append(Sphere(rng.uniform(0.03, 0.07), center, name=f"sphere_{j}"))
        return Scene(spheres)
    side = rng.choice([-1.0, 1.0])
    wall = np.eye(4)
    wall[:3, 3] = [middle[0], middle[1] + side * rng.uniform(0.3, 0.45), 0.5]
    back = np.eye(4)
    back[:3, 3] = [-0.45, 0.0, 0.5]
    walls = [Box([0.8, 0.03, 1.0], wall, name="side_wall")]
    walls.append(Box([0.03, 1.2, 1.0], back, name="back_wall"))
    return Scene(walls)
