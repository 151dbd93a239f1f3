"""The SRS arm model: geometry, joint conventions, limits, presets, tool, FK and Jacobian.

The chain (design document, "Geometry") is

    T(q) = Tz(d_bs) Rz(s1 q1) Ry(s2 q2) Rz(s3 q3) Tz(d_se) Ry(s4 q4) Rz(s5 q5) Tz(d_ew)
           Ry(s6 q6) Rz(s7 q7) Tz(d_wf) · T_tool

with lengths in m and angles in rad; in the zero pose the arm points straight up along base z.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import InvalidInput
from ..validate import brief, finite_number
from . import ik as _ik
from . import joint_arcs as _joint_arcs
from . import mounted_nearest as _mounted_nearest
from . import nearest as _nearest
from . import nearest_batch as _nearest_batch
from . import sampling as _sampling
from .arcs import ArcSet
from .circle import Circle, redundancy_circle
from .collision import CollisionModel, fixed_capsules
from .config import Config
from .geometry import ArmGeometry
from .ik import IKBatch
from .joint_arcs import JointArcs, LimitWindows
from .joint_functions import JointFunctions, joint_functions
from .joint_values import is_single, joint_array, joint_floats
from .kinematics import ARRAY_OPS, FLOAT_OPS, chain
from .mounting import (
    base_matrix,
    is_plain,
    model_array,
    model_values,
    points_to_user,
    poses_to_model,
    poses_to_user,
    rows_to_user,
    vectors_to_user,
)
from .pose import compose_rows, pose_rows
from .srs_detect import DEFAULT_TOLERANCE
from .urdf import read_urdf

IIWA_LIMITS_DEG = (170.0, 120.0, 170.0, 120.0, 170.0, 120.0, 175.0)
IIWA_SIGNS = (1, 1, 1, -1, 1, 1, 1)
IIWA_PRESETS = {
    # name: d_bs, d_se, d_ew, d_wf (m, media flange), max joint speeds (deg/s)
    "iiwa14": (0.360, 0.420, 0.400, 0.126, (85.0, 85.0, 100.0, 75.0, 130.0, 135.0, 135.0)),
    "iiwa7": (0.340, 0.400, 0.400, 0.126, (98.0, 98.0, 100.0, 130.0, 140.0, 180.0, 180.0)),
}


@dataclass(frozen=True, eq=False)
class Arm:
    """A 7-DoF arm with spherical shoulder, revolute elbow and spherical wrist.

    Args:
        d_bs: base to shoulder, m.
        d_se: shoulder to elbow, m.
        d_ew: elbow to wrist, m.
        d_wf: wrist to flange, m.
        signs: (7,) ±1; joint i turns by ``signs[i] * q[i]`` about its axis in the chain above.
        lower, upper: (7,) joint position limits, rad; lower < upper. Limits wider than ±π are
            allowed (multi-turn joints).
        velocity: (7,) joint speed limits, rad/s, positive.
        acceleration: optional (7,) joint acceleration limits, rad/s², positive.
        tool: optional 4×4 transform from the flange to the tool centre point (TCP). IK takes
            and FK returns TCP poses.
        reference: the vector v (base frame) that fixes α = 0: the elbow on the side of the
            redundancy circle towards v. Default base +z: α = 0 is the highest elbow.
        name: a label for messages and reports.
        collision: the links' capsule radii, tool capsules and self-collision switch; the
            presets use the iiwa models, a custom arm :class:`CollisionModel`'s defaults.
        base: optional 4×4 pose of the model frame (the chain above starts there, joint 1 about
            its z) in the user's base frame; default identity. Poses, points and vectors that
            the arm takes and returns are in the user's base frame.
        offsets: optional (7,) joint zero offsets, rad: the chain turns joint i by
            ``signs[i] * (q[i] + offsets[i])``. Joint values and limits are the user's q.

    Attributes:
        geometry: the :class:`ArmGeometry` (plain-float lengths, signs, reference, tool rows)
            that IK, the circle and the joint arcs read; derived, not an argument.

    Raises:
        InvalidInput: a non-positive length, a sign other than ±1, lower ≥ upper, a wrong shape,
            a non-finite value or an invalid tool transform; the message names the field.
    """

    d_bs: float
    d_se: float
    d_ew: float
    d_wf: float
    signs: np.ndarray = field(default_factory=lambda: np.array(IIWA_SIGNS, dtype=float))
    lower: np.ndarray = field(default_factory=lambda: -np.radians(IIWA_LIMITS_DEG))
    upper: np.ndarray = field(default_factory=lambda: np.radians(IIWA_LIMITS_DEG))
    velocity: np.ndarray = field(default_factory=lambda: np.full(7, math.pi))
    acceleration: np.ndarray | None = None
    tool: np.ndarray | None = None
    reference: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))
    name: str = "custom"
    collision: CollisionModel = field(default_factory=CollisionModel)
    base: np.ndarray | None = None
    offsets: np.ndarray | None = None
    geometry: ArmGeometry = field(init=False, repr=False)

    def __post_init__(self) -> None:
        for length_name in ("d_bs", "d_se", "d_ew", "d_wf"):
            value = getattr(self, length_name)
            what = "a positive finite length in m"
            number = finite_number(value, f"Arm.{length_name}", what)
            if number <= 0.0:
                raise InvalidInput(f"Arm.{length_name}: expected {what}, got {brief(value)}")
            object.__setattr__(self, length_name, number)
        signs = _vector7(self.signs, "signs")
        if not np.all(np.isin(signs, (-1.0, 1.0))):
            raise InvalidInput(
                f"Arm.signs: expected seven values of +1 or -1, got {signs.tolist()}"
            )
        lower = _vector7(self.lower, "lower")
        upper = _vector7(self.upper, "upper")
        bad = np.flatnonzero(lower >= upper)
        if bad.size:
            i = int(bad[0])
            raise InvalidInput(
                f"Arm.lower/upper: joint {i + 1} needs lower < upper, got lower={lower[i]:.6g} "
                f"rad, upper={upper[i]:.6g} rad"
            )
        velocity = _positive7(self.velocity, "velocity", "rad/s")
        acceleration = (
            None
            if self.acceleration is None
            else _positive7(self.acceleration, "acceleration", "rad/s²")
        )
        tool = None
        if self.tool is not None:
            rows = pose_rows(self.tool, "Arm.tool")
            tool = np.array([*rows, 0.0, 0.0, 0.0, 1.0]).reshape(4, 4)
        try:
            reference = np.asarray(self.reference, dtype=float)
        except (TypeError, ValueError, OverflowError):
            reference = np.full(1, np.nan)
        if reference.shape != (3,) or not np.isfinite(reference).all():
            raise InvalidInput(
                "Arm.reference: expected a finite 3-vector, got "
                f"{brief(np.asarray(self.reference))}"
            )
        ref_norm = float(np.linalg.norm(reference))
        if ref_norm < 1e-9:
            raise InvalidInput(f"Arm.reference: expected a non-zero vector, got {reference}")
        reference = reference / ref_norm
        base = np.eye(4)
        if self.base is not None:
            rows = pose_rows(self.base, "Arm.base")
            base = np.array([*rows, 0.0, 0.0, 0.0, 1.0]).reshape(4, 4)
        offsets = np.zeros(7) if self.offsets is None else _vector7(self.offsets, "offsets")
        if not isinstance(self.collision, CollisionModel):
            raise InvalidInput(
                f"Arm.collision: expected a CollisionModel, got {type(self.collision).__name__}"
            )
        if not isinstance(self.name, str):
            raise InvalidInput(f"Arm.name: expected a string, got {self.name!r}")
        for attr, value in (
            ("signs", signs),
            ("lower", lower),
            ("upper", upper),
            ("velocity", velocity),
            ("acceleration", acceleration),
            ("tool", tool),
            ("reference", reference),
            ("base", base),
            ("offsets", offsets),
        ):
            if value is not None:
                value.setflags(write=False)
            object.__setattr__(self, attr, value)
        object.__setattr__(
            self,
            "geometry",
            ArmGeometry.build(
                (self.d_bs, self.d_se, self.d_ew, self.d_wf),
                signs,
                reference,
                tool,
                # Exactly the identity and zeros stay None, so that such arms (the presets) run
                # the very operations they ran before base and offsets existed.
                None if np.array_equal(base, np.eye(4)) else base,
                None if not offsets.any() else offsets,
            ),
        )
        object.__setattr__(self, "_window_cache", {})
        object.__setattr__(self, "_unmounted", None)

    # ------------------------------------------------------------------ presets

    @classmethod
    def iiwa14(cls, tool: np.ndarray | None = None, collision: CollisionModel | None = None) -> Arm:
        """KUKA LBR iiwa 14 R820 with the media flange (d_wf = 0.126 m)."""
        return cls._iiwa("iiwa14", tool, collision or CollisionModel.iiwa14())

    @classmethod
    def iiwa7(cls, tool: np.ndarray | None = None, collision: CollisionModel | None = None) -> Arm:
        """KUKA LBR iiwa 7 R800 with the media flange (d_wf = 0.126 m)."""
        return cls._iiwa("iiwa7", tool, collision or CollisionModel.iiwa7())

    @classmethod
    def _iiwa(cls, name: str, tool, collision: CollisionModel) -> Arm:
        d_bs, d_se, d_ew, d_wf, speeds = IIWA_PRESETS[name]
        return cls(
            d_bs=d_bs,
            d_se=d_se,
            d_ew=d_ew,
            d_wf=d_wf,
            signs=np.array(IIWA_SIGNS, dtype=float),
            lower=-np.radians(IIWA_LIMITS_DEG),
            upper=np.radians(IIWA_LIMITS_DEG),
            velocity=np.radians(speeds),
            tool=tool,
            name=name,
            collision=collision,
        )

    @classmethod
    def from_urdf(
        cls,
        source: object,
        *,
        base_link: str | None = None,
        tip_link: str | None = None,
        tool: np.ndarray | None = None,
        name: str | None = None,
        velocity: object = None,
        tolerance: object = DEFAULT_TOLERANCE,
    ) -> Arm:
        """An SRS arm read from a URDF (a path or the XML text; not xacro).

        The chain runs from ``base_link`` (default: the root) to ``tip_link`` (default: the
        single leaf reached through exactly seven revolute joints); the SRS structure is
        decided from the joint axes in the zero pose. Poses are in ``base_link``'s frame, the
        TCP is ``tip_link`` times ``tool``, joint values and limits are the URDF's. Link
        capsules come from the chain links' collision boxes, cylinders and spheres, else are
        the iiwa 14's scaled to the lengths. See
        :func:`resolver.model.urdf.read_urdf` for the arguments, and
        :func:`resolver.model.urdf.describe` for a report of what was found.

        Raises:
            InvalidInput: the file cannot be read, the chain is not found or not SRS (naming
                the first joint that breaks it and by how much), or a limit is missing.
        """
        found = read_urdf(
            source,
            base_link=base_link,
            tip_link=tip_link,
            tool=tool,
            name=name,
            velocity=velocity,
            tolerance=tolerance,
        )
        return cls(**found.arm_kwargs)

    def unmounted(self) -> Arm:
        """The same arm seen from its model frame: no base transform, no joint offsets.

        Its poses are ``base⁻¹ · T`` of this arm's (``self.base``), its joint values
        ``q + self.offsets`` and its limits moved likewise; α is the same (its reference is
        this arm's turned into the model frame). The path layer (resolve, Tracker) solves on
        this one and maps its joint values back as ``q − self.offsets``
        (:mod:`resolver.path.mount`). Built once per arm (both are immutable).
        """
        if self._unmounted is not None:
            return self._unmounted
        twin = Arm(
            d_bs=self.d_bs,
            d_se=self.d_se,
            d_ew=self.d_ew,
            d_wf=self.d_wf,
            signs=self.signs,
            lower=self.lower + self.offsets,
            upper=self.upper + self.offsets,
            velocity=self.velocity,
            acceleration=self.acceleration,
            tool=self.tool,
            reference=np.array(self.geometry.reference),
            name=self.name,
            collision=self.collision,
        )
        object.__setattr__(self, "_unmounted", twin)
        return twin

    # ------------------------------------------------------------------ geometry

    @property
    def reach(self) -> tuple[float, float]:
        """The (min, max) shoulder-to-wrist distance in m: |d_se − d_ew| and d_se + d_ew."""
        return abs(self.d_se - self.d_ew), self.d_se + self.d_ew

    @property
    def shoulder(self) -> np.ndarray:
        """Shoulder centre S in the user's base frame, m: (0, 0, d_bs) in the model frame."""
        return points_to_user(self.geometry, np.array([0.0, 0.0, self.d_bs]))

    def within_limits(self, q: np.ndarray, margin: float = 0.0) -> np.ndarray | bool:
        """Whether q (7,) or (N,7) lies in [lower + margin, upper − margin] for every joint."""
        q = np.asarray(q, dtype=float)
        ok = (q >= self.lower + margin) & (q <= self.upper - margin)
        return bool(ok.all()) if q.ndim == 1 else ok.all(axis=-1)

    # ------------------------------------------------------------------ forward kinematics

    def fk(self, q: np.ndarray) -> np.ndarray:
        """TCP pose for joint values q.

        Args:
            q: (7,) or (N, 7) joint values in rad.

        Returns:
            (4, 4) or (N, 4, 4) homogeneous transform(s) in the base frame, m.
        """
        if is_single(q):
            values = joint_floats(q)
            if self.geometry.offsets is not None:
                values = model_values(self.geometry, values)
            s = self.geometry.signs
            th = [s[i] * values[i] for i in range(7)]
            R, _, _, F = chain(FLOAT_OPS, self.geometry.lengths, th)
            rows = [R[0], R[1], R[2], F[0], R[3], R[4], R[5], F[1], R[6], R[7], R[8], F[2]]
            if self.geometry.tool_rows is not None:
                rows = compose_rows(rows, self.geometry.tool_rows)
            if self.geometry.base_rows is not None:
                rows = rows_to_user(self.geometry, rows)
            rows.extend((0.0, 0.0, 0.0, 1.0))
            return np.array(rows).reshape(4, 4)
        Q = model_array(self.geometry, joint_array(q))
        th = (Q * np.asarray(self.signs)).T
        R, _, _, F = chain(ARRAY_OPS, self.geometry.lengths, th)
        T = np.zeros((Q.shape[0], 4, 4))
        T[:, :3, :3] = np.stack(R, axis=-1).reshape(-1, 3, 3)
        T[:, :3, 3] = np.stack(F, axis=-1)
        T[:, 3, 3] = 1.0
        if self.tool is not None:
            T = T @ self.tool
        return poses_to_user(self.geometry, T)

    def joint_points(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Shoulder, elbow, wrist centres S, E, W in m, user's base frame: (3,) each for q (7,),
        (N, 3) for (N, 7)."""
        Q = model_array(self.geometry, joint_array(q))
        th = (Q * np.asarray(self.signs)).T
        _, E, W, _ = chain(ARRAY_OPS, self.geometry.lengths, th)
        E = points_to_user(self.geometry, np.stack(E, axis=-1))
        W = points_to_user(self.geometry, np.stack(W, axis=-1))
        S = np.broadcast_to(self.shoulder, E.shape).copy()
        if np.ndim(q) == 1:
            return S[0], E[0], W[0]
        return S, E, W

    def collision_capsules(self, q: np.ndarray) -> list[tuple[str, np.ndarray, np.ndarray, float]]:
        """The arm's capsules at joint values q (7,): [(link, p0 (3,), p1 (3,), radius)], base
        frame, m; base column, upper arm, forearm, hand (wrist to flange), then tool capsules."""
        S, E, W = self.joint_points(q)
        flange = self.fk(q)
        if self.tool is not None:
            flange = flange @ np.linalg.inv(self.tool)
        fixed = fixed_capsules(self.collision, self.d_bs, W, flange, base_matrix(self.geometry))
        moving = [
            ("upper_arm", S, E, self.collision.upper_arm),
            ("forearm", E, W, self.collision.forearm),
        ]
        return [fixed[0], *moving, *fixed[1:]]

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """Geometric Jacobian (6, 7) at the TCP, user's base frame: rows (v; ω) per unit joint
        rate."""
        values = np.array(joint_floats(q))
        th = model_array(self.geometry, values) * self.signs
        frame = np.eye(3)
        origin = np.array([0.0, 0.0, self.d_bs])
        axes, points = [], []
        offsets = (0.0, 0.0, self.d_se, 0.0, self.d_ew, 0.0, 0.0)
        for i in range(7):
            origin = origin + offsets[i] * frame[:, 2]
            axis_index = 2 if i % 2 == 0 else 1
            axes.append(frame[:, axis_index] * self.signs[i])
            points.append(origin)
            frame = frame @ (_rz(th[i]) if axis_index == 2 else _ry(th[i]))
        tcp = poses_to_model(self.geometry, self.fk(values))[:3, 3]
        J = np.zeros((6, 7))
        for i in range(7):
            J[:3, i] = np.cross(axes[i], tcp - points[i])
            J[3:, i] = axes[i]
        if self.geometry.base_rows is None:
            return J
        return np.vstack(
            [vectors_to_user(self.geometry, J[:3].T).T, vectors_to_user(self.geometry, J[3:].T).T]
        )

    # ------------------------------------------------------------------ redundancy

    def circle(self, T: np.ndarray) -> Circle:
        """The elbow's redundancy circle for TCP pose T (4, 4); see :class:`resolver.Circle`."""
        return redundancy_circle(self, T)

    def ik(
        self, T: np.ndarray, alpha: float, cfg: Config | int = 0, q_hint: np.ndarray | None = None
    ) -> np.ndarray:
        """Closed-form IK: the joint values reaching TCP pose T with redundancy angle α.

        Args:
            T: (4, 4) TCP pose in the base frame.
            alpha: redundancy angle α in rad.
            cfg: the configuration (a :class:`Config` or its index 0..7).
            q_hint: optional (7,) joint values; at a shoulder singularity (upper arm along base
                z) q1 keeps ``q_hint[0]``, and at a wrist singularity (q6 = 0) q5 keeps
                ``q_hint[4]``. Without a hint those joints are 0.

        Returns:
            (7,) joint values in (−π, π], rad.

        Raises:
            Unreachable: the wrist is too far from or too close to the shoulder.
            InvalidInput: a malformed pose, α or configuration.
        """
        return _ik.ik(self, T, alpha, cfg, q_hint)

    def ik_all(self, T: np.ndarray, alpha: float) -> np.ndarray:
        """All 8 IK solutions at α, shape (8, 7); row i is ``Config.from_index(i)``."""
        return _ik.ik_all(self, T, alpha)

    def ik_batch(
        self, Ts: np.ndarray, alphas: np.ndarray | float, cfg: Config | int = 0
    ) -> IKBatch:
        """Vectorised IK for N poses (N, 4, 4), one α each (N,) or one α for all.

        Returns an :class:`resolver.IKBatch` with ``q`` (N, 7) (NaN rows where unreachable),
        ``ok`` (N,) and a per-row ``reason``.
        """
        return _ik.ik_batch(self, Ts, alphas, cfg)

    def arm_angle(self, q: np.ndarray) -> float | np.ndarray:
        """Redundancy angle α (rad, in (−π, π]) of q (7,) or (N, 7); the inverse of :meth:`ik`."""
        return _ik.arm_angle(self, q)

    def config_of(self, q: np.ndarray) -> Config:
        """The configuration of q (7,): the signs of q2, q4 and q6, with 0 counting as +.

        With joint zero offsets, the signs of the model values q + offsets (wrapped into
        (−π, π]): the configuration is the geometric branch, as :meth:`ik` takes it.
        """
        if self.geometry.offsets is None:
            return _ik.config_of(q)
        model = np.array(model_values(self.geometry, joint_floats(q)))
        return _ik.config_of(np.remainder(model + math.pi, 2.0 * math.pi) - math.pi)

    def joint_functions(self, T: np.ndarray, cfg: Config | int = 0) -> JointFunctions:
        """q(α) and dq/dα of configuration cfg at TCP pose T in closed form (vectorised in α)."""
        return joint_functions(self, T, cfg)

    def feasible_arcs(self, T: np.ndarray, cfg: Config | int = 0, margin: float = 0.0) -> ArcSet:
        """The exact set of α (rad) keeping every joint of cfg in [lower + margin, upper − margin].

        Limits wider than ±π count any winding of the joint value. See
        :meth:`joint_arcs` for the per-joint breakdown and the reason when the set is empty.
        """
        return _joint_arcs.feasible_arcs(self, T, cfg, margin)

    def feasible_arcs_all(self, T: np.ndarray, margin: float = 0.0) -> list[ArcSet]:
        """:meth:`feasible_arcs` for the 8 configurations, in index order."""
        return _joint_arcs.feasible_arcs_all(self, T, margin)

    def joint_arcs(self, T: np.ndarray, cfg: Config | int = 0, margin: float = 0.0) -> JointArcs:
        """The α each joint allows on its own, their intersection, and why it is empty if so."""
        return _joint_arcs.joint_arcs(self, T, cfg, margin)

    def limit_windows(self, margin: float) -> LimitWindows:
        """The joint windows [lower + margin, upper − margin] (rad) prepared for the joint-arc
        routines, cached per margin."""
        windows = self._window_cache.get(margin)
        if windows is None:
            windows = self._window_cache[margin] = LimitWindows(self, margin)
        return windows

    def ik_nearest(self, T: np.ndarray, q_seed: np.ndarray, **options) -> _nearest.NearestIK:
        """The valid IK solution nearest to ``q_seed``, exact over α and the configurations.

        Options: ``scene``, ``margin`` (rad), ``obstacle_margin`` (m), ``config``, ``metric``
        (``"linf"`` or ``"l2"``), ``weights``; see :func:`resolver.model.nearest.ik_nearest`.
        T is in the user's base frame, ``q_seed`` and the result's q in the user's joint
        values, the scene's obstacles in the user's base frame
        (:mod:`resolver.model.mounted_nearest` for an arm with a base or offsets).
        """
        if is_plain(self.geometry):
            return _nearest.ik_nearest(self, T, q_seed, **options)
        return _mounted_nearest.ik_nearest(self, T, q_seed, **options)

    def ik_sample(self, T: np.ndarray, n: int, **options) -> np.ndarray:
        """n valid IK solutions (n, 7), uniform by α measure over all configurations.

        Options: ``scene``, ``margin`` (rad), ``obstacle_margin`` (m), ``rng``; see
        :func:`resolver.model.sampling.ik_sample`. T and the scene's obstacles are in the user's
        base frame, the samples in the user's joint values (the limit arcs and q(α) it reads
        map the mounting).
        """
        return _sampling.ik_sample(self, T, n, **options)

    def ik_nearest_batch(
        self, Ts: np.ndarray, q_seeds: np.ndarray, **options
    ) -> _nearest_batch.NearestIKBatch:
        """:meth:`ik_nearest` for N poses (N, 4, 4) and seeds (N, 7), vectorised; see
        :func:`resolver.model.nearest_batch.ik_nearest_batch`; frames and joint values as
        :meth:`ik_nearest`."""
        if is_plain(self.geometry):
            return _nearest_batch.ik_nearest_batch(self, Ts, q_seeds, **options)
        return _mounted_nearest.ik_nearest_batch(self, Ts, q_seeds, **options)

    def __repr__(self) -> str:
        return (
            f"Arm({self.name!r}, d_bs={self.d_bs}, d_se={self.d_se}, d_ew={self.d_ew}, "
            f"d_wf={self.d_wf}, tool={'yes' if self.tool is not None else 'no'})"
        )


def _vector7(value: object, name: str) -> np.ndarray:
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise InvalidInput(f"Arm.{name}: expected 7 numbers, got {brief(value)}") from None
    if arr.shape != (7,):
        raise InvalidInput(f"Arm.{name}: expected shape (7,), got {arr.shape}")
    if not np.isfinite(arr).all():
        raise InvalidInput(f"Arm.{name}: expected finite values, got {arr.tolist()}")
    return arr


def _positive7(value: object, name: str, unit: str) -> np.ndarray:
    arr = _vector7(value, name)
    bad = np.flatnonzero(arr <= 0.0)
    if bad.size:
        i = int(bad[0])
        raise InvalidInput(
            f"Arm.{name}: joint {i + 1} needs a positive limit in {unit}, got {arr[i]:.6g}"
        )
    return arr


def _rz(t: float) -> np.ndarray:
    c, s = math.cos(t), math.sin(t)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _ry(t: float) -> np.ndarray:
    c, s = math.cos(t), math.sin(t)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
