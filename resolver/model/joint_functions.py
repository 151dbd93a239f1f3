"""Joint values as closed-form functions of the redundancy angle α.

For a fixed TCP pose and configuration, moving the elbow by α turns the shoulder frame rigidly
about the shoulder-wrist axis, so the frame vectors are affine in (sin α, cos α):

    z3 = (R sin α e2 + R cos α e1 + a n) / d_se        (upper arm)
    y3 = t4 (sin α e1 − cos α e2)                       (normal of the arm plane)
    x3 = y3 × z3 = t4 (R n − a sin α e2 − a cos α e1) / d_se
    z4 = sin θ4 x3 + cos θ4 z3,  x4 = cos θ4 x3 − sin θ4 z3   (forearm frame; θ4 is constant)

and every joint is one of

- tangent type, q = atan2(N(α), D(α)) with N, D of the form ``a sin α + b cos α + c``
  (joints 1, 3, 5, 7),
- cosine type, q = σ acos(C(α)) with σ the configuration's sign (joints 2 and 6),
- constant (joint 4).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, replace
from typing import NamedTuple

import numpy as np

from .circle import check_reach, check_reach_along, flange_arrays, flange_rows
from .config import Config, as_config
from .geometry import ArmModel
from .kinematics import ARRAY_OPS, FLOAT_OPS, circle_geometry, reference_basis

TWO_PI = 2.0 * math.pi


class PoseFrame(NamedTuple):
    """One pose prepared for the closed forms, in plain floats.

    Attributes:
        rows: the flange pose's top three rows, 12 floats (base frame, m).
        circle: ``(n, L, a, R, (far, near))`` from
            :func:`resolver.model.kinematics.circle_geometry`.
        e1, e2: the reference basis normal to n that measures α.
    """

    rows: list
    circle: tuple
    e1: tuple
    e2: tuple


@dataclass(frozen=True)
class JointFunctions:
    """q(α) of one configuration at one TCP pose, in closed form.

    Coefficient rows are (sin α, cos α, 1) weights.

    Attributes:
        tangent: (8, 3): rows N1, D1, N3, D3, N5, D5, N7, D7; q_j = atan2(N_j, D_j).
        cosine: (2, 3): C2, C6; q_j = σ_j acos(C_j).
        cosine_sign: (2,): σ2 and σ6, the configuration's shoulder and wrist signs.
        q4: the constant joint 4 value, rad, in model coordinates (the user's value plus the
            arm's joint 4 offset; the same without offsets).
        config: the configuration.
        offsets: the arm's joint zero offsets (rad), or None when zero; :meth:`q` returns the
            user's values, model value − offset.
    """

    tangent: np.ndarray
    cosine: np.ndarray
    cosine_sign: np.ndarray
    q4: float
    config: Config
    offsets: tuple[float, ...] | None = None

    def q(self, alphas: np.ndarray) -> np.ndarray:
        """Joint values (M, 7) in (−π, π] at M redundancy angles (rad); (7,) for a scalar."""
        a = np.asarray(alphas, dtype=float)
        flat = a.ravel()
        trig = np.empty((2, flat.size))
        np.sin(flat, out=trig[0])
        np.cos(flat, out=trig[1])
        both = self._rows @ trig
        both += self._const
        tan, cos = both[:8], both[8:]
        out = np.empty((7, flat.size))
        np.arctan2(tan[0::2], tan[1::2], out=out[0::2])
        np.arccos(np.clip(cos, -1.0, 1.0, out=cos), out=out[1::4])
        out[1::4] *= self.cosine_sign[:, None]
        out[3] = self.q4
        if self.offsets is not None:
            out -= np.asarray(self.offsets)[:, None]
            out += math.pi
            np.remainder(out, TWO_PI, out=out)
            out -= math.pi
            np.putmask(out, out <= -math.pi, math.pi)
        # atan2 of a −0.0 numerator and −acos(−1) give −π; the contract is (−π, π].
        np.putmask(out, out == -math.pi, math.pi)
        return out.T[0] if a.ndim == 0 else out.T

    @property
    def _rows(self) -> np.ndarray:
        return self._stacked[0]

    @property
    def _const(self) -> np.ndarray:
        return self._stacked[1]

    @functools.cached_property
    def _stacked(self) -> tuple[np.ndarray, np.ndarray]:
        """(sin, cos) weights (10, 2) and constants (10, 1) of N1, D1, ..., D7, C2, C6."""
        rows = np.vstack([self.tangent, self.cosine])
        return np.ascontiguousarray(rows[:, :2]), np.ascontiguousarray(rows[:, 2:])

    def dq(self, alphas: np.ndarray) -> np.ndarray:
        """Analytic dq/dα (M, 7) at M redundancy angles; (7,) for a scalar.

        Infinite where a cosine-type joint is at 0 or ±π (its acos has a vertical tangent) and
        undefined at a tangent-type joint's singular α.
        """
        a = np.asarray(alphas, dtype=float)
        s, c = np.sin(a.ravel()), np.cos(a.ravel())
        basis = np.stack([s, c, np.ones(a.size)])
        slope = np.stack([c, -s, np.zeros(a.size)])
        tan, dtan = self.tangent @ basis, self.tangent @ slope
        cos, dcos = self.cosine @ basis, self.cosine @ slope
        n, d, dn, dd = tan[0::2], tan[1::2], dtan[0::2], dtan[1::2]
        out = np.zeros((7, a.size))
        with np.errstate(divide="ignore", invalid="ignore"):
            out[0::2] = (dn * d - n * dd) / (n * n + d * d)
            out[1::4] = -self.cosine_sign[:, None] * dcos / np.sqrt(1.0 - np.minimum(cos**2, 1.0))
        return out.T[0] if a.ndim == 0 else out.T


@dataclass(frozen=True)
class PathFunctions:
    """q(α) of one configuration along N poses, each pose with its own α: the batched form of
    :class:`JointFunctions` that the trajectory optimiser evaluates every iteration.

    Attributes:
        tangent: (N, 8, 3), cosine: (N, 2, 3), q4: (N,), as in :class:`JointFunctions`.
        cosine_sign: (2,): σ2 and σ6.
        config: the configuration.
    """

    tangent: np.ndarray
    cosine: np.ndarray
    cosine_sign: np.ndarray
    q4: np.ndarray
    config: Config

    def rows(self, start: int, end: int) -> PathFunctions:
        """The functions of poses ``start``..``end − 1``."""
        return replace(
            self,
            tangent=self.tangent[start:end],
            cosine=self.cosine[start:end],
            q4=self.q4[start:end],
        )

    def q(self, alphas: np.ndarray) -> np.ndarray:
        """Joint values (N, 7) in (−π, π], pose k at α_k (rad)."""
        s, c = np.sin(alphas), np.cos(alphas)
        tan = self.tangent[..., 0] * s[:, None] + self.tangent[..., 1] * c[:, None]
        tan += self.tangent[..., 2]
        tan[:, 0::2] += 0.0  # −0.0 numerators would give −π
        cos = self.cosine[..., 0] * s[:, None] + self.cosine[..., 1] * c[:, None]
        cos += self.cosine[..., 2]
        out = np.empty((alphas.size, 7))
        out[:, 0::2] = np.arctan2(tan[:, 0::2], tan[:, 1::2])
        out[:, 1::4] = self.cosine_sign * np.arccos(np.clip(cos, -1.0, 1.0))
        out[:, 3] = self.q4
        np.putmask(out, out <= -math.pi, out + TWO_PI)
        return out

    def dq(self, alphas: np.ndarray) -> np.ndarray:
        """dq/dα (N, 7), pose k at α_k; see :meth:`JointFunctions.dq` for where it is infinite."""
        s, c = np.sin(alphas)[:, None], np.cos(alphas)[:, None]
        t = self.tangent
        tan = t[..., 0] * s + t[..., 1] * c + t[..., 2]
        dtan = t[..., 0] * c - t[..., 1] * s
        k = self.cosine
        cos = k[..., 0] * s + k[..., 1] * c + k[..., 2]
        dcos = k[..., 0] * c - k[..., 1] * s
        n, d, dn, dd = tan[:, 0::2], tan[:, 1::2], dtan[:, 0::2], dtan[:, 1::2]
        out = np.zeros((alphas.size, 7))
        with np.errstate(divide="ignore", invalid="ignore"):
            out[:, 0::2] = (dn * d - n * dd) / (n * n + d * d)
            out[:, 1::4] = -self.cosine_sign * dcos / np.sqrt(1.0 - np.minimum(cos**2, 1.0))
        return out

    def ddq(self, alphas: np.ndarray) -> np.ndarray:
        """d²q/dα² (N, 7), pose k at α_k; infinite where :meth:`dq` is.

        For q = atan2(n, d) with n, d affine in (sin α, cos α): q' = (n'd − nd')/(n² + d²) and,
        since n'' = n₂ − n (n₂ the constant term) and likewise for d, the numerator's
        derivative is n''d − nd''. For q = σ·acos(c): q'' = −σ (c''(1 − c²) + c c'²)/(1 − c²)^{3/2}.
        """
        return self.derivatives(alphas)[1]

    def derivatives(self, alphas: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(:meth:`dq`, :meth:`ddq`) at once, (N, 7) each: the same values, from one
        evaluation of the sinusoids (the SQP needs both at every iteration)."""
        s, c = np.sin(alphas)[:, None], np.cos(alphas)[:, None]
        t = self.tangent
        tan = t[..., 0] * s + t[..., 1] * c + t[..., 2]
        dtan = t[..., 0] * c - t[..., 1] * s
        d2tan = t[..., 2] - tan
        n, d, dn, dd = tan[:, 0::2], tan[:, 1::2], dtan[:, 0::2], dtan[:, 1::2]
        d2n, d2d = d2tan[:, 0::2], d2tan[:, 1::2]
        k = self.cosine
        cos = k[..., 0] * s + k[..., 1] * c + k[..., 2]
        dcos = k[..., 0] * c - k[..., 1] * s
        d2cos = k[..., 2] - cos
        first = np.zeros((alphas.size, 7))
        second = np.zeros((alphas.size, 7))
        with np.errstate(divide="ignore", invalid="ignore"):
            num, den = dn * d - n * dd, n * n + d * d
            first[:, 0::2] = num / den
            second[:, 0::2] = ((d2n * d - n * d2d) * den - num * 2.0 * (n * dn + d * dd)) / den**2
            sine2 = 1.0 - np.minimum(cos**2, 1.0)
            first[:, 1::4] = -self.cosine_sign * dcos / np.sqrt(sine2)
            second[:, 1::4] = -self.cosine_sign * (d2cos * sine2 + cos * dcos**2) / sine2**1.5
        return first, second


def path_functions(
    arm: ArmModel, poses: np.ndarray, cfg: Config | int, e1: np.ndarray | None = None
) -> PathFunctions:
    """:class:`PathFunctions` of configuration cfg along N TCP poses (N, 4, 4), α measured from
    the arm's reference or, with ``e1`` (N, 3), from a reference per pose.

    Raises:
        Unreachable: naming the first pose out of reach.
    """
    config = as_config(cfg)
    rows = flange_arrays(arm, poses)
    geometry = circle_geometry(ARRAY_OPS, arm.geometry.lengths, rows)
    check_reach_along(arm, geometry)
    reference = arm.geometry.reference if e1 is None else tuple(np.asarray(e1, dtype=float).T)
    e1v, e2v = reference_basis(ARRAY_OPS, geometry[0], reference, arm.geometry.fallback)
    coef = branch_coefficients(arm, rows, geometry, e1v, e2v, arm.geometry.signs[3] * config.elbow)
    tangent, cosine, q4 = sinusoids(arm, coef, config)
    N = rows[0].shape[0]

    def triple(v):
        return np.stack([np.broadcast_to(np.asarray(x, dtype=float), (N,)) for x in v], axis=-1)

    return PathFunctions(
        tangent=np.stack([triple(row) for j in (0, 2, 4, 6) for row in tangent[j]], axis=1),
        cosine=np.stack([triple(cosine[1][0]), triple(cosine[5][0])], axis=1),
        cosine_sign=np.array([config.shoulder, config.wrist], dtype=float),
        q4=np.asarray(q4, dtype=float),
        config=config,
    )


def joint_functions(arm: ArmModel, T: np.ndarray, cfg: Config | int = 0) -> JointFunctions:
    """The closed-form q(α) of configuration ``cfg`` at TCP pose T (4, 4).

    Raises:
        Unreachable: the pose is out of reach.
        InvalidInput: a malformed pose or configuration.
    """
    config = as_config(cfg)
    rows, geometry, e1, e2 = pose_frame(arm, T)
    coef = branch_coefficients(arm, rows, geometry, e1, e2, arm.geometry.signs[3] * config.elbow)
    return functions_from_coefficients(arm, coef, config)


def functions_from_coefficients(arm: ArmModel, coef, config: Config) -> JointFunctions:
    tangent, cosine, q4 = sinusoids(arm, coef, config)
    return JointFunctions(
        tangent=np.array([row for j in (0, 2, 4, 6) for row in tangent[j]]),
        cosine=np.array([cosine[1][0], cosine[5][0]]),
        cosine_sign=np.array([config.shoulder, config.wrist], dtype=float),
        q4=q4,
        config=config,
        offsets=arm.geometry.offsets,
    )


def branch_coefficients(arm: ArmModel, rows, geometry, e1, e2, t4: float):
    """Sinusoid coefficients of the frame vectors for one elbow branch, in plain floats.

    Returns the (sin, cos, const) rows, each a 3-vector, of the joint quantities that do not
    depend on the shoulder and wrist branches: (z3x, z3y, z3z, y3z, x3z, y3·zf, x4·zf, z4·zf,
    z4·yf, z4·xf) and the constant q4 geometric angle's (sin, cos).
    """
    _, d_se, d_ew, _ = arm.geometry.lengths
    n, L, a, R, _ = geometry
    c4 = (L * L - d_se * d_se - d_ew * d_ew) / (2.0 * d_se * d_ew)
    s4 = t4 * L * R / (d_se * d_ew)
    k = 1.0 / d_se
    Rk, ak = R * k, a * k
    # Each vector as three (sin, cos, const) columns of its x, y, z components, written out
    # (this runs once per pose and elbow branch, on floats or on arrays of poses).
    z3 = [(Rk * e2[i], Rk * e1[i], ak * n[i]) for i in range(3)]
    y3 = [(t4 * e1[i], -t4 * e2[i], 0.0) for i in range(3)]
    x3 = [(-t4 * a * k * e2[i], -t4 * a * k * e1[i], t4 * R * k * n[i]) for i in range(3)]
    z4 = [
        (s4 * x[0] + c4 * z[0], s4 * x[1] + c4 * z[1], s4 * x[2] + c4 * z[2])
        for x, z in zip(x3, z3, strict=True)
    ]
    x4 = [
        (c4 * x[0] - s4 * z[0], c4 * x[1] - s4 * z[1], c4 * x[2] - s4 * z[2])
        for x, z in zip(x3, z3, strict=True)
    ]
    xf = (rows[0], rows[4], rows[8])
    yf = (rows[1], rows[5], rows[9])
    zf = (rows[2], rows[6], rows[10])

    def dot(v, f):
        (a0, b0, c0), (a1, b1, c1), (a2, b2, c2) = v
        f0, f1, f2 = f
        return (
            a0 * f0 + a1 * f1 + a2 * f2,
            b0 * f0 + b1 * f1 + b2 * f2,
            c0 * f0 + c1 * f1 + c2 * f2,
        )

    return (
        z3[0], z3[1], z3[2], y3[2], x3[2],
        dot(y3, zf), dot(x4, zf), dot(z4, zf), dot(z4, yf), dot(z4, xf),
        (s4, c4),
    )  # fmt: skip


def _scaled(v, k: float):
    return (k * v[0], k * v[1], k * v[2])


def sinusoids(arm: ArmModel, coef, config: Config):
    """The joints of one configuration as sinusoids of α.

    Returns:
        ``(tangent, cosine, q4)``: ``tangent[j] = (N, D)`` for j = 0, 2, 4, 6 with
        q_j = atan2(N, D); ``cosine[j] = (C, σ)`` for j = 1, 5 with q_j = σ acos(C); and the
        constant q4 in (−π, π]. Each N, D, C is a (sin α, cos α, 1) coefficient triple.
    """
    sg = arm.geometry.signs
    z3x, z3y, z3z, y3z, x3z, y3zf, x4zf, z4zf, z4yf, z4xf, (s4, c4) = coef
    t2 = sg[1] * config.shoulder
    t6 = sg[5] * config.wrist
    tangent = {
        0: (_scaled(z3y, sg[0] * t2), _scaled(z3x, t2)),
        2: (_scaled(y3z, sg[2] * t2), _scaled(x3z, -t2)),
        4: (_scaled(y3zf, sg[4] * t6), _scaled(x4zf, t6)),
        6: (_scaled(z4yf, sg[6] * t6), _scaled(z4xf, -t6)),
    }
    cosine = {1: (z3z, config.shoulder), 5: (z4zf, config.wrist)}
    if isinstance(s4, float):
        q4 = sg[3] * math.atan2(s4, c4)
        return tangent, cosine, (q4 + TWO_PI if q4 <= -math.pi else q4)
    q4 = sg[3] * np.arctan2(s4, c4)  # one pose per entry (PathFunctions)
    return tangent, cosine, np.where(q4 <= -math.pi, q4 + TWO_PI, q4)


def pose_frame(arm: ArmModel, T: np.ndarray, e1: np.ndarray | None = None) -> PoseFrame:
    """Flange rows, circle geometry and reference basis of one pose; ``e1`` optionally replaces
    the arm's fixed reference (e.g. a transported one)."""
    rows = flange_rows(arm, T)
    geometry = circle_geometry(FLOAT_OPS, arm.geometry.lengths, rows)
    check_reach(arm, geometry)
    reference = arm.geometry.reference if e1 is None else tuple(float(v) for v in e1)
    e1, e2 = reference_basis(FLOAT_OPS, geometry[0], reference, arm.geometry.fallback)
    return PoseFrame(rows, geometry, e1, e2)
