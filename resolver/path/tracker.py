"""Online choice of α, tick by tick, for teleoperation and servoing.

Each :meth:`Tracker.step` carries the α reference from the previous shoulder-wrist axis to the
new one (parallel transport, so α stays smooth), intersects the exact joint-limit arcs with the
certified obstacle arcs, and takes the feasible α nearest the previous one. When reaching it
would move a joint faster than its limit, α moves only as far as the limits allow; when even that
leaves the feasible set, the step says so.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

import numpy as np

from ..errors import InvalidInput, Unreachable
from ..model.arcs import ArcSet
from ..model.arm import Arm
from ..model.config import Config, as_config
from ..model.ik import to_joint_values
from ..model.joint_arcs import check_margin, intersect_intervals, joint_sets
from ..model.joint_functions import branch_coefficients, pose_frame
from ..model.joint_values import joint_floats
from ..model.kinematics import FLOAT_OPS, solve
from ..model.pose import pose_rows
from ..scene.scene import Scene
from ..validate import brief, finite_number
from .mount import Mount

TWO_PI = 2.0 * math.pi
PLACE_TOL = 1e-9
"""rad: a joint this far below its lower limit (rounding at an arc's end) is placed there, not a
turn higher (see :meth:`Tracker._place`)."""


class TrackerStatus(Enum):
    """How a tick went."""

    OK = "ok"
    RATE_LIMITED = "rate limited: α moved as far as the joint speeds allow"
    JUMPED = "jumped: the feasible α is farther than the joint speeds allow in one tick"
    TOO_FAST = "too fast: the pose moves faster than the joints can follow at any feasible α"
    INFEASIBLE = "infeasible: no α keeps the joints within limits and clear of obstacles"
    UNREACHABLE = "unreachable: the pose is out of reach; holding the last joint values"


@dataclass(frozen=True)
class TrackerStep:
    """The result of one tick.

    Attributes:
        q: (7,) joint values to command, rad.
        alpha: the redundancy angle, rad, from the tracker's transported reference.
        status: a :class:`TrackerStatus`.
        message: '' when OK, otherwise what happened with the numbers.
        arcs: the feasible α at this tick, or None when the previous α was still feasible and
            the arcs were not needed (call :meth:`Tracker.feasible_arcs` to get them).
    """

    q: np.ndarray
    alpha: float
    status: TrackerStatus
    message: str
    arcs: ArcSet | None


class Tracker:
    """Follows TCP poses one tick at a time in a fixed configuration.

    Args:
        arm: the arm; with a base transform or joint offsets, poses, obstacles, ``q_start``
            and the commanded q are in the user's base frame and joint coordinates (ticks are
            solved in the model frame, see :mod:`resolver.path.mount`).
        scene: obstacles, or None (joint limits only).
        config: the configuration; taken from ``q_start`` when that is given.
        q_start: (7,) joint values at the first pose; without it the first tick takes the
            middle of the widest feasible arc.
        joint_margin: rad kept from the joint limits.
        obstacle_margin: m of clearance kept from obstacles.
    """

    def __init__(
        self,
        arm: Arm,
        scene: Scene | None = None,
        config: Config | int | None = None,
        q_start: np.ndarray | None = None,
        joint_margin: float = 0.0,
        obstacle_margin: float = 0.02,
    ) -> None:
        if not isinstance(arm, Arm):
            raise InvalidInput(f"arm: expected an rs.Arm, got {type(arm).__name__}")
        if scene is not None and not isinstance(scene, Scene):
            raise InvalidInput(
                f"scene: expected an rs.Scene or None, got {type(scene).__name__} "
                "(wrap obstacles as rs.Scene([...]))"
            )
        self.arm = arm
        self.scene = scene
        # Ticks are solved in the arm's model frame (resolver.path.mount): poses and obstacles
        # mapped in, joint values mapped out.
        self._mount = Mount.of(arm)
        self._model = model = self._mount.model
        self._scene = self._mount.scene(scene)
        self.joint_margin = check_margin(joint_margin)
        self.obstacle_margin = finite_number(
            obstacle_margin, "obstacle_margin", "a finite clearance ≥ 0 m", minimum=0.0
        )
        self._e1: tuple[float, float, float] | None = None
        self._axis: tuple[float, float, float] | None = None
        self.alpha: float | None = None
        self._q: np.ndarray | None = None  # model values (q + offsets)
        if q_start is not None:
            q0 = np.array(joint_floats(q_start, "q_start"))
            self.config = arm.config_of(q0)
            if config is not None and as_config(config) != self.config:
                raise InvalidInput(
                    f"config: {as_config(config)} contradicts q_start's {self.config}"
                )
            q0 = self._mount.joints(q0)
            circle = model.circle(model.fk(q0))
            self._axis = tuple(circle.axis.tolist())
            self._e1 = tuple(circle.e1.tolist())
            self.alpha = float(model.arm_angle(q0))
            self._q = q0
        elif config is None:
            raise InvalidInput("config: give a configuration or q_start")
        else:
            self.config = as_config(config)
        self._windows = model.limit_windows(self.joint_margin)
        self._velocity = model.velocity.tolist()
        # A joint whose range is under a full turn has one value within its limits for each
        # angle: that value is the one commanded (see _place), never a wound one past a limit.
        self._lower = (model.lower - PLACE_TOL).tolist()
        self._multi_turn = (model.upper - model.lower >= TWO_PI).tolist()

    @property
    def q(self) -> np.ndarray | None:
        """The joint values last commanded (7,), rad, in the arm's coordinates; None before the
        first tick without ``q_start``."""
        return None if self._q is None else self._mount.user_joints(self._q)

    def step(self, T: np.ndarray, dt: float) -> TrackerStep:
        """The joint values for the next pose T (4, 4), dt seconds after the previous one."""
        what = "a positive time step in s"
        if not isinstance(dt, (int, float)) or finite_number(dt, "dt", what) <= 0.0:
            raise InvalidInput(f"dt: expected {what}, got {brief(dt)}")
        T = self._model_pose(T)
        try:
            rows, geometry, e1, e2 = self._prepare(T)
        except Unreachable as exc:
            if self._q is None:
                raise
            return self._hold(TrackerStatus.UNREACHABLE, str(exc))
        if self.alpha is not None:
            # Fast path: if the previous α is still feasible it is the nearest feasible α.
            q = self._solve(rows, geometry, e1, e2, self.alpha)
            q = self._place(q)
            if self._inside(q, T, e1) and self._speed_excess(q, dt) <= 1.0:
                self._axis, self._e1 = tuple(geometry[0]), e1
                self._q = q
                return TrackerStep(self.q.copy(), self.alpha, TrackerStatus.OK, "", None)
        arcs = self._arcs(T, rows, geometry, e1, e2)
        if arcs.is_empty:
            self._axis, self._e1 = tuple(geometry[0]), e1
            return self._hold(TrackerStatus.INFEASIBLE, "no feasible α at this pose", arcs)
        previous = self.alpha
        if previous is None:
            lo, hi = max(arcs.arcs, key=lambda a: (a[1] - a[0]) % TWO_PI)
            target = lo + 0.5 * ((hi - lo) % TWO_PI or TWO_PI)
        else:
            target = arcs.nearest(previous)
        q = self._place(self._solve(rows, geometry, e1, e2, target))
        status, message = TrackerStatus.OK, ""
        if self._q is not None:
            excess = self._speed_excess(q, dt)
            if excess > 1.0:
                # Move α only part of the way, as far as the joint speeds allow.
                gap = _wrap(target - previous)
                lo_f, hi_f = 0.0, 1.0
                for _ in range(30):
                    mid = 0.5 * (lo_f + hi_f)
                    if (
                        self._speed_excess(
                            self._place(self._solve(rows, geometry, e1, e2, previous + mid * gap)),
                            dt,
                        )
                        <= 1.0
                    ):
                        lo_f = mid
                    else:
                        hi_f = mid
                partial = previous + lo_f * gap
                if abs(gap) < 1e-12:
                    status = TrackerStatus.TOO_FAST
                    message = f"joints move {excess:.2f}× faster than their limits this tick"
                elif partial in arcs and lo_f > 0.0:
                    target = partial
                    q = self._place(self._solve(rows, geometry, e1, e2, partial))
                    status = TrackerStatus.RATE_LIMITED
                    message = f"α moved {math.degrees(lo_f * gap):.2f}° of {math.degrees(gap):.2f}°"
                else:
                    status = TrackerStatus.JUMPED
                    message = (
                        f"the nearest feasible α is {math.degrees(gap):.2f}° away; joints move "
                        f"{excess:.2f}× faster than their limits this tick"
                    )
        self._axis, self._e1 = tuple(geometry[0]), e1
        self.alpha = _wrap(target)
        self._q = q
        return TrackerStep(self.q.copy(), self.alpha, status, message, arcs)

    def feasible_arcs(self, T: np.ndarray) -> ArcSet:
        """The feasible α at pose T, measured from the reference the next step would use."""
        T = self._model_pose(T)
        rows, geometry, e1, e2 = self._prepare(T)
        return self._arcs(T, rows, geometry, e1, e2)

    # ------------------------------------------------------------ helpers

    def _model_pose(self, T: object) -> object:
        """Pose T (user's base frame) in the model frame; a plain arm's as given (the hot
        path), where the pose is validated on first use."""
        if self._mount.plain:
            return T
        rows = pose_rows(T, "T")
        return self._mount.poses(np.array([*rows, 0.0, 0.0, 0.0, 1.0]).reshape(4, 4))

    def _arcs(self, T, rows, geometry, e1, e2) -> ArcSet:
        arm, config = self._model, self.config
        coef = branch_coefficients(
            arm, rows, geometry, e1, e2, arm.geometry.signs[3] * config.elbow
        )
        sets = joint_sets(arm, coef, config, self._windows)
        arcs = ArcSet.from_normalized(intersect_intervals(sets))
        if self._scene is not None and len(self._scene) and not arcs.is_empty:
            arcs = arcs & self._obstacle_arcs(T, e1)
        return arcs

    def _inside(self, q: np.ndarray, T, e1) -> bool:
        """Whether q, as placed by :meth:`_place`, keeps the joint margins (compared as it is,
        not modulo 2π: it is the value commanded) and, with a scene, the clearance."""
        w = self._windows
        for j, v in enumerate(q.tolist()):
            if not w.full[j] and not w.lo[j] <= v <= w.lo[j] + w.width[j]:
                return False
        if self._scene is not None and len(self._scene):
            clearance = self._scene.clearance_along(self._model, q[None])[0]
            return float(clearance) >= self.obstacle_margin
        return True

    def _prepare(self, T):
        """Pose data with the reference transported from the previous axis."""
        rows, geometry, e1, e2 = pose_frame(self._model, T)
        if self._e1 is None:
            return rows, geometry, e1, e2
        n = geometry[0]
        return rows, geometry, *_basis(n, _transport(self._axis, n, self._e1))

    def _solve(self, rows, geometry, e1, e2, alpha) -> np.ndarray:
        th = solve(
            FLOAT_OPS,
            self._model.geometry.lengths,
            rows,
            geometry,
            e1,
            e2,
            math.cos(alpha),
            math.sin(alpha),
            self._model.geometry.branches[self.config],
            0.0 if self._q is None else self._model.geometry.signs[0] * float(self._q[0]),
            0.0 if self._q is None else self._model.geometry.signs[4] * float(self._q[4]),
        )
        return np.array(to_joint_values(self._model.geometry.signs, th))

    def _speed_excess(self, q: np.ndarray, dt: float) -> float:
        """The largest |Δq| / (q̇max·dt) over the joints for q placed by :meth:`_place`, in
        plain floats (a hot path): the motion the robot makes, not the shortest turn."""
        worst = 0.0
        for a, b, v in zip(q.tolist(), self._q.tolist(), self._velocity, strict=True):
            step = abs(a - b) / (v * dt)
            worst = step if step > worst else worst
        return worst

    def _place(self, q: np.ndarray) -> np.ndarray:
        """The joint values to command for IK angles q in (−π, π]: a joint with less than a
        full turn of range gets its representative in [lower, lower + 2π), the only one that
        can lie within its limits (so a limit is never passed by winding, and its speed is
        measured along the way it really turns); a multi-turn joint stays continuous with the
        previous tick."""
        previous = None if self._q is None else self._q.tolist()
        out = []
        for j, v in enumerate(q.tolist()):
            if not self._multi_turn[j]:
                lo = self._lower[j]
                out.append(lo + (v - lo) % TWO_PI)
            elif previous is None:
                out.append(v)
            else:
                out.append(previous[j] + (v - previous[j] + math.pi) % TWO_PI - math.pi)
        return np.array(out)

    def _obstacle_arcs(self, T, e1) -> ArcSet:
        circle = self._model.circle(T)
        offset = math.atan2(float(np.dot(e1, circle.e2)), float(np.dot(e1, circle.e1)))
        free = self._scene.obstacle_arcs(self._model, T, self.obstacle_margin).free
        if free.is_full or free.is_empty:
            return free
        return ArcSet([(lo - offset, hi - offset) for lo, hi in free.arcs])

    def _hold(self, status: TrackerStatus, message: str, arcs: ArcSet | None = None) -> TrackerStep:
        q = self.q.copy() if self._q is not None else np.full(7, np.nan)
        return TrackerStep(
            q,
            math.nan if self.alpha is None else self.alpha,
            status,
            message,
            arcs or ArcSet.empty(),
        )


def _wrap(a: float) -> float:
    return (a + math.pi) % TWO_PI - math.pi


def _transport(a, b, e):
    """Turn e by the smallest rotation taking unit vector a to unit vector b (plain floats)."""
    c = a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
    v = (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])
    if c <= -1.0 + 1e-12:
        return e  # the axis reversed in one tick: keep e, it is re-orthogonalised next
    ve = v[0] * e[0] + v[1] * e[1] + v[2] * e[2]
    vxe = (v[1] * e[2] - v[2] * e[1], v[2] * e[0] - v[0] * e[2], v[0] * e[1] - v[1] * e[0])
    k = ve / (1.0 + c)
    return tuple(e[i] * c + vxe[i] + v[i] * k for i in range(3))


def _basis(n, e):
    en = e[0] * n[0] + e[1] * n[1] + e[2] * n[2]
    p = [e[i] - en * n[i] for i in range(3)]
    norm = math.sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2])
    e1 = (p[0] / norm, p[1] / norm, p[2] / norm)
    e2 = (n[1] * e1[2] - n[2] * e1[1], n[2] * e1[0] - n[0] * e1[2], n[0] * e1[1] - n[1] * e1[0])
    return e1, e2
