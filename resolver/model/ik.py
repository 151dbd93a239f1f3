"""Closed-form inverse kinematics at a given redundancy angle α, and its inverse (α, config).

The construction is the seed paper's (eqs. 7-19) with the design's sign conventions; see
:func:`resolver.kinematics.solve`. Singular cases and the choices made there:

- Upper arm along base z (q2 = 0): q1 is arbitrary; it keeps ``q_hint[0]`` (default 0) and q3
  takes up the rest.
- Wrist aligned (q6 = 0): q5 is arbitrary; it keeps ``q_hint[4]`` (default 0) and q7 takes up
  the rest.
- Elbow stretched or fully folded (R = 0): the elbow does not move with α, but the arm plane
  does; α then turns the shoulder frame about the shoulder-wrist axis, and (elbow −, α) gives
  the same joints as (elbow +, α + π) for the stretched pose.
- Shoulder-wrist axis parallel to the reference vector: the arm's fallback reference (the base
  axis most normal to the reference) is used, by both :func:`ik` and :func:`arm_angle`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum
from functools import cached_property

import numpy as np

from ..errors import InvalidInput
from ..validate import brief, finite_number
from .circle import MIN_WRIST_DISTANCE, REACH_TOL, check_reach, flange_arrays, flange_rows
from .config import Config, as_config
from .geometry import ArmModel
from .joint_values import is_single, joint_array, joint_floats
from .kinematics import (
    ARRAY_OPS,
    FLOAT_OPS,
    SINGULAR_TOL,
    arm_plane,
    circle_geometry,
    reference_basis,
    solve,
)
from .mounting import model_array, model_values, user_array, user_values

PI = math.pi
TWO_PI = 2.0 * math.pi


class IKStatus(IntEnum):
    """Per-row outcome of :func:`ik_batch`."""

    OK = 0
    TOO_FAR = 1
    TOO_CLOSE = 2


@dataclass(frozen=True)
class IKBatch:
    """Result of :func:`ik_batch`.

    Attributes:
        q: (N, 7) joint values in rad, in (−π, π]; NaN rows where ``ok`` is False.
        ok: (N,) bool, True where the pose was solved.
        status: (N,) :class:`IKStatus` codes.
        distance: (N,) shoulder-wrist distance L of each pose, m.
        reach: (min, max) shoulder-wrist distance of the arm, m.
    """

    q: np.ndarray
    ok: np.ndarray
    status: np.ndarray
    distance: np.ndarray
    reach: tuple[float, float]

    @cached_property
    def reason(self) -> list[str]:
        """Per-row reason: '' where solved, else why the pose is unreachable."""
        lo, hi = self.reach
        out = [""] * len(self.ok)
        for i in np.flatnonzero(~self.ok):
            L = self.distance[i]
            if self.status[i] == IKStatus.TOO_FAR:
                out[i] = f"too far: wrist {L:.6g} m from the shoulder, reach {hi:.6g} m"
            else:
                out[i] = f"too close: wrist {L:.6g} m from the shoulder, minimum {lo:.6g} m"
        return out


def _alpha_float(alpha: object) -> float:
    if type(alpha) is float and math.isfinite(alpha):
        return alpha  # the common case, on the single-call hot path
    return finite_number(alpha, "alpha", "a finite angle in rad")


def _branch(arm: ArmModel, cfg: Config) -> tuple[float, float, float]:
    """Signs of the geometric angles θ2, θ4, θ6 for a configuration."""
    s = arm.geometry.signs
    return s[1] * cfg.shoulder, s[3] * cfg.elbow, s[5] * cfg.wrist


def _hints(arm: ArmModel, q_hint: object) -> tuple[float, float]:
    if q_hint is None:
        return 0.0, 0.0
    try:
        h = np.asarray(q_hint, dtype=float)
    except (TypeError, ValueError, OverflowError):
        h = np.full(1, np.nan)
    if h.shape != (7,) or not np.isfinite(h).all():
        raise InvalidInput(f"q_hint: expected 7 finite joint values in rad, got {brief(q_hint)}")
    h = model_values(arm.geometry, h.tolist())
    return arm.geometry.signs[0] * float(h[0]), arm.geometry.signs[4] * float(h[4])


def to_joint_values(signs, th) -> list[float]:
    """Joint values q = s·θ wrapped into (−π, π]."""
    s1, s2, s3, s4, s5, s6, s7 = signs
    t1, t2, t3, t4, t5, t6, t7 = th
    q = [s1 * t1, s2 * t2, s3 * t3, s4 * t4, s5 * t5, s6 * t6, s7 * t7]
    # atan2 gives [−π, π], so only an exact −π needs moving.
    if min(q) <= -PI:
        q = [v + TWO_PI if v <= -PI else v for v in q]
    return q


def ik(
    arm: ArmModel,
    T: object,
    alpha: float,
    cfg: Config | int = 0,
    q_hint: object = None,
    e1: object = None,
) -> np.ndarray:
    """Joint values (7,) reaching TCP pose T with redundancy angle α in configuration cfg.

    ``e1`` optionally replaces the arm's fixed reference (a unit vector normal to the
    shoulder-wrist axis, e.g. from :func:`resolver.circle.transport_reference`).
    See :meth:`resolver.Arm.ik` for the arguments and errors.
    """
    rows = flange_rows(arm, T)
    a = _alpha_float(alpha)
    # bool is an int: it must not pass as a configuration index.
    branch = arm.geometry.branches.get(cfg) if type(cfg) in (int, Config, tuple) else None
    if branch is None:
        branch = _branch(arm, as_config(cfg))
    lengths = arm.geometry.lengths
    geometry = circle_geometry(FLOAT_OPS, lengths, rows)
    check_reach(arm, geometry)
    if e1 is None:
        e1, e2 = reference_basis(
            FLOAT_OPS, geometry[0], arm.geometry.reference, arm.geometry.fallback
        )
    else:
        e1, e2 = _custom_basis(arm, geometry[0], e1)
    hint1, hint5 = (0.0, 0.0) if q_hint is None else _hints(arm, q_hint)
    th = solve(
        FLOAT_OPS,
        lengths,
        rows,
        geometry,
        e1,
        e2,
        math.cos(a),
        math.sin(a),
        branch,
        hint1,
        hint5,
    )
    q = to_joint_values(arm.geometry.signs, th)
    if arm.geometry.offsets is not None:  # inline test: this is the single-IK hot path
        q = user_values(arm.geometry, q)
    return np.array(q)


def _custom_basis(arm: ArmModel, n, e1: object):
    v = np.asarray(e1, dtype=float)
    if v.shape != (3,) or not np.isfinite(v).all():
        raise InvalidInput(f"e1: expected a finite 3-vector, got {brief(e1)}")
    return reference_basis(FLOAT_OPS, n, tuple(v.tolist()), arm.geometry.fallback)


def ik_all(arm: ArmModel, T: object, alpha: float) -> np.ndarray:
    """All 8 solutions (8, 7) at α; row i is the configuration ``Config.from_index(i)``.

    One solution is computed and the other seven follow from the identity
    Rz(a) Ry(b) Rz(c) = Rz(a + π) Ry(−b) Rz(c + π), applied to the shoulder (q1, q2, q3), the
    elbow (q3, q4, q5) and the wrist (q5, q6, q7). Near a singularity, where that identity
    meets the hint rule, each configuration is solved on its own instead.
    """
    rows = flange_rows(arm, T)
    a = _alpha_float(alpha)
    lengths = arm.geometry.lengths
    geometry = circle_geometry(FLOAT_OPS, lengths, rows)
    check_reach(arm, geometry)
    e1, e2 = reference_basis(FLOAT_OPS, geometry[0], arm.geometry.reference, arm.geometry.fallback)
    ca, sa = math.cos(a), math.sin(a)
    th = solve(FLOAT_OPS, lengths, rows, geometry, e1, e2, ca, sa, _branch(arm, _PLUS), 0.0, 0.0)
    if min(abs(math.sin(th[1])), abs(math.sin(th[5]))) <= 1e3 * SINGULAR_TOL:
        signs = arm.geometry.signs
        return user_array(arm.geometry, np.array(
            [
                to_joint_values(signs, solve(FLOAT_OPS, lengths, rows, geometry, e1, e2, ca, sa,
                                        _branch(arm, cfg), 0.0, 0.0))
                for cfg in Config.all()
            ]
        ))  # fmt: skip
    q1, q2, q3, q4, q5, q6, q7 = to_joint_values(arm.geometry.signs, th)
    # Index bits: shoulder 1, elbow 2, wrist 4; q3 turns with shoulder xor elbow, q5 with
    # elbow xor wrist.
    q1s, q2s = (q1, _plus_pi(q1)), (q2, _negated(q2))
    q3s, q4s = (q3, _plus_pi(q3)), (q4, _negated(q4))
    q5s, q6s, q7s = (q5, _plus_pi(q5)), (q6, _negated(q6)), (q7, _plus_pi(q7))
    out = []
    for wr in (0, 1):
        for el in (0, 1):
            for sh in (0, 1):
                out.append(
                    (q1s[sh], q2s[sh], q3s[sh ^ el], q4s[el], q5s[el ^ wr], q6s[wr], q7s[wr])
                )
    if arm.geometry.offsets is None:
        return np.array(out)
    return user_array(arm.geometry, np.array(out))


def _plus_pi(v: float) -> float:
    """v + π wrapped into (−π, π], for v in (−π, π]."""
    r = v - PI if v > 0.0 else v + PI
    # A tiny positive v rounds v − π to exactly −π.
    return PI if r <= -PI else r


def _negated(v: float) -> float:
    """−v wrapped into (−π, π], for v in (−π, π]."""
    return PI if v >= PI else -v


_PLUS = Config(1, 1, 1)


def ik_batch(
    arm: ArmModel,
    Ts: object,
    alphas: object,
    cfg: Config | int = 0,
    e1: object = None,
) -> IKBatch:
    """Vectorised IK: N poses (N, 4, 4), α (N,) or a scalar, one configuration.

    Malformed poses raise :class:`InvalidInput`; unreachable ones give NaN rows with
    ``ok = False`` and a reason. ``e1`` optionally gives a reference (N, 3) per pose.
    """
    rows = flange_arrays(arm, Ts)
    N = rows[0].shape[0]
    try:
        a = np.asarray(alphas, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise InvalidInput(f"alphas: expected angles in rad, got {brief(alphas)}") from None
    if a.ndim == 0:
        a = np.full(N, float(a))
    if a.shape != (N,):
        raise InvalidInput(f"alphas: expected a scalar or shape ({N},), got {a.shape}")
    if not np.isfinite(a).all():
        bad = int(np.flatnonzero(~np.isfinite(a))[0])
        raise InvalidInput(f"alphas[{bad}]: expected a finite angle in rad, got {a[bad]}")
    config = as_config(cfg)
    lengths = arm.geometry.lengths
    geometry = circle_geometry(ARRAY_OPS, lengths, rows)
    n, L, _, _, (far, near) = geometry
    too_far = far < -REACH_TOL
    too_close = ~too_far & ((near < -REACH_TOL) | (L < MIN_WRIST_DISTANCE))
    ok = ~(too_far | too_close)
    if e1 is None:
        ref = arm.geometry.reference
    else:
        ref_arr = np.asarray(e1, dtype=float)
        if ref_arr.shape != (N, 3) or not np.isfinite(ref_arr).all():
            raise InvalidInput(
                f"e1: expected finite vectors of shape ({N}, 3), got {ref_arr.shape}"
            )
        ref = tuple(ref_arr.T)
    basis = reference_basis(ARRAY_OPS, n, ref, arm.geometry.fallback)
    with np.errstate(invalid="ignore", divide="ignore"):
        th = solve(
            ARRAY_OPS,
            lengths,
            rows,
            geometry,
            basis[0],
            basis[1],
            np.cos(a),
            np.sin(a),
            _branch(arm, config),
            0.0,
            0.0,
        )
    q = np.stack(th, axis=-1) * np.asarray(arm.signs)
    q = user_array(arm.geometry, np.where(q <= -PI, q + TWO_PI, q))
    q[~ok] = np.nan
    status = np.where(too_far, IKStatus.TOO_FAR, np.where(too_close, IKStatus.TOO_CLOSE, 0))
    return IKBatch(q=q, ok=ok, status=status.astype(np.int8), distance=L, reach=arm.reach)


def arm_angle(arm: ArmModel, q: object) -> float | np.ndarray:
    """Redundancy angle α (rad, in (−π, π]) of joint values q (7,) or (N, 7).

    α is measured with the arm's fixed reference, exactly as :func:`ik` uses it, so
    ``ik(fk(q), arm_angle(q), config_of(q))`` returns q (away from singular joints).
    """

    s = arm.geometry.signs
    if is_single(q):
        values = model_values(arm.geometry, joint_floats(q))
        th = [s[i] * values[i] for i in range(7)]
        q4 = values[3]
        if arm.geometry.offsets is not None or not -PI <= q4 <= PI:
            # The elbow's sign is that of the angle: an offset or a limit moved past ±π (the
            # model twin of a URDF arm) may put the value there.
            q4 = (q4 + PI) % TWO_PI - PI
        t4 = s[3] * (-1.0 if q4 < 0.0 else 1.0)
        return _angle(FLOAT_OPS, arm, th, t4)
    Q = model_array(arm.geometry, joint_array(q))
    th = list((Q * np.asarray(arm.signs)).T)
    q4 = Q[:, 3]
    if arm.geometry.offsets is not None:
        # The elbow's sign is that of the model value, wrapped: an offset may move it past ±π.
        q4 = np.remainder(q4 + PI, TWO_PI) - PI
    elif (np.abs(q4) > PI).any():  # limits moved past ±π (the model twin of a URDF arm)
        q4 = np.where(np.abs(q4) > PI, np.remainder(q4 + PI, TWO_PI) - PI, q4)
    t4 = s[3] * np.where(q4 < 0.0, -1.0, 1.0)
    return _angle(ARRAY_OPS, arm, th, t4)


def _angle(ops, arm: ArmModel, th, t4):
    w, W = arm_plane(ops, arm.geometry.lengths, th, t4)
    d_bs = arm.d_bs
    x = (W[0], W[1], W[2] - d_bs)
    L = ops.maximum(ops.sqrt(x[0] * x[0] + x[1] * x[1] + x[2] * x[2]), 1e-300)
    n = (x[0] / L, x[1] / L, x[2] / L)
    e1, e2 = reference_basis(ops, n, arm.geometry.reference, arm.geometry.fallback)
    alpha = ops.atan2(
        w[0] * e2[0] + w[1] * e2[1] + w[2] * e2[2],
        w[0] * e1[0] + w[1] * e1[1] + w[2] * e1[2],
    )
    return ops.where(alpha <= -PI, alpha + TWO_PI, alpha)


def config_of(q: object) -> Config:
    """The configuration of joint values q (7,): signs of q2, q4, q6, where 0 counts as +."""

    values = joint_floats(q)
    # A value past ±π (a joint whose limits are moved by a zero offset) counts by its angle.
    b2, b4, b6 = (v if -PI <= v <= PI else (v + PI) % TWO_PI - PI for v in values[1:6:2])
    return Config.from_index((b2 < 0.0) + 2 * (b4 < 0.0) + 4 * (b6 < 0.0))
