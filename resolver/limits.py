"""Joint values as closed-form functions of α, and the exact arcs of α that joint limits allow.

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

Each limit is then the sign of one such sinusoid, and the α where a sinusoid is ≥ 0 is one arc
with closed-form ends (``a sin α + b cos α = r cos(α − φ)``):

- tangent joint, window [lo, hi] of width ≤ π: q is inside exactly when the direction (D, N)
  is left of the direction lo and right of hi, i.e. ``N cos lo − D sin lo ≥ 0`` and
  ``N cos hi − D sin hi ≤ 0``; for a wider window, when either holds. A singular α, where
  N = D = 0 and q jumps by π, is an end of both arcs.
- cosine joint: σ acos(C) in the window ⇔ C between the cosines of the window's ends, after the
  window is reflected for σ = −1 and cut to [0, π].

So the feasible set is an intersection of arcs whose ends are the roots of
``a sin α + b cos α + c = 0``, computed with one atan2 and one acos each: no sampling.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .arcs import ArcSet
from .circle import check_reach, flange_rows
from .config import Config, as_config
from .errors import InvalidInput
from .kinematics import ARRAY_OPS, FLOAT_OPS, circle_geometry, reference_basis
from .validate import finite_number

if TYPE_CHECKING:
    from .arm import Arm

TWO_PI = 2.0 * math.pi
COSINE_JOINTS = (1, 5)
TANGENT_JOINTS = (0, 2, 4, 6)
"""Joints of the form atan2(N(α), D(α)); the cosine joints are σ acos(C(α)), joint 4 is fixed."""


@dataclass(frozen=True)
class JointFunctions:
    """q(α) of one configuration at one TCP pose, in closed form.

    Coefficient rows are (sin α, cos α, 1) weights.

    Attributes:
        tangent: (8, 3): rows N1, D1, N3, D3, N5, D5, N7, D7; q_j = atan2(N_j, D_j).
        cosine: (2, 3): C2, C6; q_j = σ_j acos(C_j).
        cosine_sign: (2,): σ2 and σ6, the configuration's shoulder and wrist signs.
        q4: the constant joint 4 value, rad.
        config: the configuration.
    """

    tangent: np.ndarray
    cosine: np.ndarray
    cosine_sign: np.ndarray
    q4: float
    config: Config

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
        out = np.zeros((alphas.size, 7))
        with np.errstate(divide="ignore", invalid="ignore"):
            num, den = dn * d - n * dd, n * n + d * d
            out[:, 0::2] = ((d2n * d - n * d2d) * den - num * 2.0 * (n * dn + d * dd)) / den**2
            sine2 = 1.0 - np.minimum(cos**2, 1.0)
            out[:, 1::4] = -self.cosine_sign * (d2cos * sine2 + cos * dcos**2) / sine2**1.5
        return out


def path_functions(
    arm: Arm, poses: np.ndarray, cfg: Config | int, e1: np.ndarray | None = None
) -> PathFunctions:
    """:class:`PathFunctions` of configuration cfg along N TCP poses (N, 4, 4), α measured from
    the arm's reference or, with ``e1`` (N, 3), from a reference per pose.

    Raises:
        Unreachable: naming the first pose out of reach.
    """
    from .circle import flange_arrays

    config = as_config(cfg)
    rows = flange_arrays(arm, poses)
    geometry = circle_geometry(ARRAY_OPS, arm._lengths, rows)
    _, L, _, _, (far, near) = geometry
    bad = (far < -1e-12) | (near < -1e-12) | (L < 1e-9)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        point = (None, float(L[i]), None, None, (float(far[i]), float(near[i])))
        check_reach(arm, point, f"poses[{i}]")
    reference = arm._reference if e1 is None else tuple(np.asarray(e1, dtype=float).T)
    e1v, e2v = reference_basis(ARRAY_OPS, geometry[0], reference, arm._fallback)
    coef = _coefficients(arm, rows, geometry, e1v, e2v, arm._signs[3] * config.elbow)
    tangent, cosine, q4 = _sinusoids(arm, coef, config)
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


@dataclass(frozen=True)
class JointArcs:
    """The α that joint limits allow for one pose and configuration, joint by joint.

    Attributes:
        arcs: α (rad) keeping every joint within its limits (less the margin).
        per_joint: seven sets, the α allowed by each joint alone.
        reason: '' when ``arcs`` is not empty, else which joint or joints leave nothing.
    """

    arcs: ArcSet
    per_joint: tuple[ArcSet, ...]
    reason: str


def joint_functions(arm: Arm, T: np.ndarray, cfg: Config | int = 0) -> JointFunctions:
    """The closed-form q(α) of configuration ``cfg`` at TCP pose T (4, 4).

    Raises:
        Unreachable: the pose is out of reach.
        InvalidInput: a malformed pose or configuration.
    """
    config = as_config(cfg)
    rows, geometry, e1, e2 = _prepare(arm, T)
    coef = _coefficients(arm, rows, geometry, e1, e2, arm._signs[3] * config.elbow)
    return _functions(arm, coef, config)


def _functions(arm: Arm, coef, config: Config) -> JointFunctions:
    tangent, cosine, q4 = _sinusoids(arm, coef, config)
    return JointFunctions(
        tangent=np.array([row for j in (0, 2, 4, 6) for row in tangent[j]]),
        cosine=np.array([cosine[1][0], cosine[5][0]]),
        cosine_sign=np.array([config.shoulder, config.wrist], dtype=float),
        q4=q4,
        config=config,
    )


def _limit_window(arm: Arm, margin: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per joint: the lowest allowed value, the window's width and whether it is the full turn."""
    lo = arm.lower + margin
    width = arm.upper - arm.lower - 2.0 * margin
    return lo, width, width >= TWO_PI


# ---------------------------------------------------------------- arcs in plain floats
# Intervals are lists of (lo, hi) within [−π, π], sorted and disjoint, as ArcSet.intervals.

_FULL = [(-math.pi, math.pi)]
_TOL = ArcSet.TOL


def _centred(phi: float, half: float) -> list[tuple[float, float]]:
    """Intervals of the arc [φ − half, φ + half], 0 < half < π."""
    lo = (phi - half + math.pi) % TWO_PI - math.pi
    hi = lo + 2.0 * half
    if hi <= math.pi:
        return [(lo, hi)]
    return [(-math.pi, hi - TWO_PI), (lo, math.pi)]


def _nonnegative(a: float, b: float, c: float) -> list[tuple[float, float]]:
    """Intervals where ``a sin α + b cos α + c ≥ 0``."""
    r = math.hypot(a, b)
    if r <= 1e-15 + 1e-12 * abs(c):
        return _FULL if c >= 0.0 else []
    ratio = -c / r
    if ratio <= -1.0:
        return _FULL
    if ratio >= 1.0:
        return []
    return _centred(math.atan2(a, b), math.acos(ratio))


def _nonnegative_rows(abc: np.ndarray) -> list[list[tuple[float, float]]]:
    """:func:`_nonnegative` for N coefficient rows (N, 3) at once: the interval list of each."""
    a, b, c = abc[:, 0], abc[:, 1], abc[:, 2]
    r = np.hypot(a, b)
    flat = r <= 1e-15 + 1e-12 * np.abs(c)
    ratio = -c / np.where(flat, 1.0, r)
    full = np.where(flat, c >= 0.0, ratio <= -1.0)
    empty = np.where(flat, c < 0.0, ratio >= 1.0)
    half = np.arccos(np.clip(ratio, -1.0, 1.0))
    lo = (np.arctan2(a, b) - half + math.pi) % TWO_PI - math.pi
    hi = lo + 2.0 * half
    out: list[list[tuple[float, float]]] = []
    for f, e, x, y in zip(full.tolist(), empty.tolist(), lo.tolist(), hi.tolist(), strict=True):
        if f:
            out.append(_FULL)
        elif e:
            out.append([])
        elif y <= math.pi:
            out.append([(x, y)])
        else:
            out.append([(-math.pi, y - TWO_PI), (x, math.pi)])
    return out


def _intersect(sets: list[list[tuple[float, float]]]) -> list[tuple[float, float]]:
    """Intersection of interval lists, by a sweep over their ends (each list is disjoint)."""
    need = len(sets)
    events = []
    for intervals in sets:
        if not intervals:
            return []
        for lo, hi in intervals:
            events.append((lo, 0))
            events.append((hi, 1))
    events.sort()  # at equal angles starts come first: closed arcs that touch do meet
    out = []
    depth = 0
    start = 0.0
    for x, kind in events:
        if kind == 0:
            depth += 1
            if depth == need:
                start = x
        else:
            if depth == need and x - start > _TOL:
                if out and start - out[-1][1] <= _TOL:
                    out[-1] = (out[-1][0], x)
                else:
                    out.append((start, x))
            depth -= 1
    return out


def _union(a: list[tuple[float, float]], b: list[tuple[float, float]]) -> list[tuple[float, float]]:
    out: list[tuple[float, float]] = []
    for lo, hi in sorted(a + b):
        if out and lo - out[-1][1] <= _TOL:
            if hi > out[-1][1]:
                out[-1] = (out[-1][0], hi)
        else:
            out.append((lo, hi))
    return out


def _tangent_set(num, den, lo: float, width: float) -> list[tuple[float, float]]:
    """α with atan2(N, D) in the window [lo, lo + width] (mod 2π), width < 2π."""
    cl, sl = math.cos(lo), math.sin(lo)
    hi = lo + width
    ch, sh = math.cos(hi), math.sin(hi)
    left_of_lo = _nonnegative(
        num[0] * cl - den[0] * sl, num[1] * cl - den[1] * sl, num[2] * cl - den[2] * sl
    )
    right_of_hi = _nonnegative(
        den[0] * sh - num[0] * ch, den[1] * sh - num[1] * ch, den[2] * sh - num[2] * ch
    )
    if width <= math.pi:
        return _intersect([left_of_lo, right_of_hi])
    return _union(left_of_lo, right_of_hi)


def _cosine_set(arg, bands: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """α with acos(C) in one of the bands [θa, θb] ⊂ [0, π]."""
    out: list[tuple[float, float]] = []
    a, b, c = arg
    for theta_lo, theta_hi in bands:
        parts = []
        if theta_hi < math.pi:
            parts.append(_nonnegative(a, b, c - math.cos(theta_hi)))
        if theta_lo > 0.0:
            parts.append(_nonnegative(-a, -b, math.cos(theta_lo) - c))
        band = _intersect(parts) if parts else _FULL
        out = _union(out, band) if out else band
    return out


class _Windows:
    """The joint windows of an arm at one margin, prepared for the per-joint sets.

    ``bands[j][σ]`` lists the ranges of acos(C) in [0, π] for the cosine joints j = 1, 5 with
    configuration sign σ; the window is reflected for σ = −1.
    """

    def __init__(self, arm: Arm, margin: float) -> None:
        lo, width, full = _limit_window(arm, margin)
        self.lo = lo.tolist()
        self.width = width.tolist()
        self.full = full.tolist()
        self.empty = [w < 0.0 for w in self.width]
        half_turn = ArcSet([(0.0, math.pi)])
        self.bands = {}
        for j in COSINE_JOINTS:
            hi = self.lo[j] + self.width[j]
            if self.full[j] or self.empty[j]:
                self.bands[j] = {1: [(0.0, math.pi)], -1: [(0.0, math.pi)]}
                continue
            self.bands[j] = {
                1: (ArcSet([(self.lo[j], hi)]) & half_turn).intervals,
                -1: (ArcSet([(-hi, -self.lo[j])]) & half_turn).intervals,
            }


def _windows(arm: Arm, margin: float) -> _Windows:
    cache = arm._window_cache
    windows = cache.get(margin)
    if windows is None:
        windows = cache[margin] = _Windows(arm, margin)
    return windows


def _coefficients(arm: Arm, rows, geometry, e1, e2, t4: float):
    """Sinusoid coefficients of the frame vectors for one elbow branch, in plain floats.

    Returns the (sin, cos, const) rows, each a 3-vector, of the joint quantities that do not
    depend on the shoulder and wrist branches: (z3x, z3y, z3z, y3z, x3z, y3·zf, x4·zf, z4·zf,
    z4·yf, z4·xf) and the constant q4 geometric angle's (sin, cos).
    """
    _, d_se, d_ew, _ = arm._lengths
    n, L, a, R, _ = geometry
    c4 = (L * L - d_se * d_se - d_ew * d_ew) / (2.0 * d_se * d_ew)
    s4 = t4 * L * R / (d_se * d_ew)
    k = 1.0 / d_se
    # Each vector as three (sin, cos, const) columns of its x, y, z components.
    z3 = [(R * k * e2[i], R * k * e1[i], a * k * n[i]) for i in range(3)]
    y3 = [(t4 * e1[i], -t4 * e2[i], 0.0) for i in range(3)]
    x3 = [(-t4 * a * k * e2[i], -t4 * a * k * e1[i], t4 * R * k * n[i]) for i in range(3)]
    z4 = [tuple(s4 * x3[i][m] + c4 * z3[i][m] for m in range(3)) for i in range(3)]
    x4 = [tuple(c4 * x3[i][m] - s4 * z3[i][m] for m in range(3)) for i in range(3)]
    xf = (rows[0], rows[4], rows[8])
    yf = (rows[1], rows[5], rows[9])
    zf = (rows[2], rows[6], rows[10])

    def dot(v, f):
        return tuple(v[0][m] * f[0] + v[1][m] * f[1] + v[2][m] * f[2] for m in range(3))

    return (
        z3[0], z3[1], z3[2], y3[2], x3[2],
        dot(y3, zf), dot(x4, zf), dot(z4, zf), dot(z4, yf), dot(z4, xf),
        (s4, c4),
    )  # fmt: skip


def _scaled(v, k: float):
    return (k * v[0], k * v[1], k * v[2])


def _sinusoids(arm: Arm, coef, config: Config):
    """The joints of one configuration as sinusoids of α.

    Returns:
        ``(tangent, cosine, q4)``: ``tangent[j] = (N, D)`` for j = 0, 2, 4, 6 with
        q_j = atan2(N, D); ``cosine[j] = (C, σ)`` for j = 1, 5 with q_j = σ acos(C); and the
        constant q4 in (−π, π]. Each N, D, C is a (sin α, cos α, 1) coefficient triple.
    """
    sg = arm._signs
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


def _joint_sets(arm: Arm, coef, config: Config, windows: _Windows) -> list:
    """The seven per-joint interval lists of one configuration."""
    tangent, cosine, q4 = _sinusoids(arm, coef, config)
    sets = []
    for j in range(7):
        if windows.empty[j]:
            sets.append([])
        elif windows.full[j]:
            sets.append(_FULL)
        elif j == 3:
            inside = (q4 - windows.lo[3]) % TWO_PI <= windows.width[3]
            sets.append(_FULL if inside else [])
        elif j in tangent:
            num, den = tangent[j]
            sets.append(_tangent_set(num, den, windows.lo[j], windows.width[j]))
        else:
            arg, sigma = cosine[j]
            sets.append(_cosine_set(arg, windows.bands[j][sigma]))
    return sets


def _prepare(arm: Arm, T: np.ndarray, e1: np.ndarray | None = None):
    """Flange rows, circle geometry and reference basis of one pose; ``e1`` optionally replaces
    the arm's fixed reference (e.g. a transported one)."""
    rows = flange_rows(arm, T)
    geometry = circle_geometry(FLOAT_OPS, arm._lengths, rows)
    check_reach(arm, geometry)
    reference = arm._reference if e1 is None else tuple(float(v) for v in e1)
    e1, e2 = reference_basis(FLOAT_OPS, geometry[0], reference, arm._fallback)
    return rows, geometry, e1, e2


def feasible_arcs(
    arm: Arm,
    T: np.ndarray,
    cfg: Config | int = 0,
    margin: float = 0.0,
    e1: np.ndarray | None = None,
) -> ArcSet:
    """The α (rad) at which configuration cfg reaches T with every joint in
    ``[lower + margin, upper − margin]`` (any winding, for limits wider than ±π).

    ``e1`` optionally measures α from another reference than the arm's (a unit vector normal
    to the shoulder-wrist axis, such as a transported one).

    Raises:
        Unreachable: the pose is out of reach.
        InvalidInput: a malformed pose, configuration or margin.
    """
    config = cfg if type(cfg) is Config else as_config(cfg)
    windows = _windows(arm, _margin(margin))
    rows, geometry, e1, e2 = _prepare(arm, T, e1)
    coef = _coefficients(arm, rows, geometry, e1, e2, arm._signs[3] * config.elbow)
    return ArcSet._from_intervals(_intersect(_joint_sets(arm, coef, config, windows)))


def feasible_arcs_all(arm: Arm, T: np.ndarray, margin: float = 0.0) -> list[ArcSet]:
    """:func:`feasible_arcs` for all 8 configurations, in index order, sharing the work."""
    windows = _windows(arm, _margin(margin))
    rows, geometry, e1, e2 = _prepare(arm, T)
    sg3 = arm._signs[3]
    coef = {el: _coefficients(arm, rows, geometry, e1, e2, sg3 * el) for el in (1, -1)}
    # Joint sets depend on one or two branch signs each, so 14 distinct sets serve all 8.
    cache: dict = {}
    out = []
    for config in Config.all():
        key = config.elbow
        if (key, config.shoulder, config.wrist) not in cache:
            cache[key, config.shoulder, config.wrist] = _joint_sets(arm, coef[key], config, windows)
        out.append(ArcSet._from_intervals(_intersect(cache[key, config.shoulder, config.wrist])))
    return out


def joint_arcs(
    arm: Arm,
    T: np.ndarray,
    cfg: Config | int = 0,
    margin: float = 0.0,
    e1: np.ndarray | None = None,
) -> JointArcs:
    """Per-joint breakdown of :func:`feasible_arcs`, with a reason when nothing is feasible."""
    config = as_config(cfg)
    windows = _windows(arm, _margin(margin))
    rows, geometry, e1, e2 = _prepare(arm, T, e1)
    coef = _coefficients(arm, rows, geometry, e1, e2, arm._signs[3] * config.elbow)
    sets = _joint_sets(arm, coef, config, windows)
    per_joint = tuple(ArcSet._from_intervals(s) for s in sets)
    arcs = ArcSet._from_intervals(_intersect(sets))
    reason = ""
    if arcs.is_empty:
        functions = _functions(arm, coef, config)
        reason = _reason(arm, functions, list(per_joint), margin)
    return JointArcs(arcs=arcs, per_joint=per_joint, reason=reason)


def joint_arcs_along(
    arm: Arm,
    poses: np.ndarray,
    cfg: Config | int = 0,
    margin: float = 0.0,
    e1: np.ndarray | None = None,
) -> list[JointArcs]:
    """:func:`joint_arcs` at each of N TCP poses (N, 4, 4), α measured from ``e1`` (N, 3) or
    the arm's reference: the sinusoids and the half-circle tests are computed for all poses at
    once, and only the interval bookkeeping runs pose by pose.

    Raises:
        Unreachable: naming the first pose out of reach.
        InvalidInput: a malformed configuration or margin.
    """
    config = as_config(cfg)
    margin = _margin(margin)
    windows = _windows(arm, margin)
    functions = path_functions(arm, poses, config, e1)
    N = functions.q4.size
    sets: list[list] = []  # per joint, the N interval lists
    for j in range(7):
        if windows.empty[j] or windows.full[j]:
            sets.append([[] if windows.empty[j] else _FULL] * N)
        elif j == 3:
            inside = (functions.q4 - windows.lo[3]) % TWO_PI <= windows.width[3]
            sets.append([_FULL if x else [] for x in inside.tolist()])
        elif j in TANGENT_JOINTS:
            i = TANGENT_JOINTS.index(j)
            num, den = functions.tangent[:, 2 * i], functions.tangent[:, 2 * i + 1]
            lo, width = windows.lo[j], windows.width[j]
            hi = lo + width
            # As _tangent_set: atan2(N, D) is past lo and short of hi.
            left = _nonnegative_rows(num * math.cos(lo) - den * math.sin(lo))
            right = _nonnegative_rows(den * math.sin(hi) - num * math.cos(hi))
            if width <= math.pi:
                sets.append([_intersect([x, y]) for x, y in zip(left, right, strict=True)])
            else:
                sets.append([_union(x, y) for x, y in zip(left, right, strict=True)])
        else:
            # As _cosine_set: acos(C) in one of the joint's bands.
            arg = functions.cosine[:, COSINE_JOINTS.index(j)]
            sigma = config.shoulder if j == 1 else config.wrist
            joint: list | None = None
            for theta_lo, theta_hi in windows.bands[j][sigma]:
                parts = []
                if theta_hi < math.pi:
                    parts.append(_nonnegative_rows(arg - np.array([0.0, 0.0, math.cos(theta_hi)])))
                if theta_lo > 0.0:
                    parts.append(_nonnegative_rows(np.array([0.0, 0.0, math.cos(theta_lo)]) - arg))
                if not parts:
                    band = [_FULL] * N
                elif len(parts) == 1:
                    band = parts[0]
                else:
                    band = [_intersect([x, y]) for x, y in zip(*parts, strict=True)]
                joint = band if joint is None else [
                    _union(x, y) if x else y for x, y in zip(joint, band, strict=True)
                ]  # fmt: skip
            sets.append(joint)
    out = []
    for k in range(N):
        own = [per_pose[k] for per_pose in sets]
        arcs = ArcSet._from_intervals(_intersect(own))
        if arcs.is_empty:  # rare: the single-pose routine words the reason
            reference = None if e1 is None else e1[k]
            out.append(joint_arcs(arm, poses[k], config, margin, e1=reference))
            continue
        out.append(JointArcs(arcs, tuple(ArcSet._from_intervals(x) for x in own), ""))
    return out


def _margin(margin: object) -> float:
    return finite_number(margin, "margin", "a finite joint margin ≥ 0 rad", minimum=0.0)


def _reason(arm: Arm, functions: JointFunctions, per_joint: list[ArcSet], margin: float) -> str:
    """Name the joint(s) that leave no feasible α."""
    lo_deg = np.degrees(arm.lower + margin)
    hi_deg = np.degrees(arm.upper - margin)
    empty = [j for j, s in enumerate(per_joint) if s.is_empty]
    if empty:
        parts = []
        samples = functions.q(np.linspace(-math.pi, math.pi, 721))
        for j in empty:
            if j == 3:
                parts.append(
                    f"joint 4 needs {math.degrees(functions.q4):.1f}°, "
                    f"limits [{lo_deg[3]:.1f}°, {hi_deg[3]:.1f}°]"
                )
            else:
                values = np.degrees(samples[:, j])
                parts.append(
                    f"joint {j + 1} stays within [{values.min():.1f}°, {values.max():.1f}°] for "
                    f"every α, limits [{lo_deg[j]:.1f}°, {hi_deg[j]:.1f}°]"
                )
        return "; ".join(parts)
    for i in range(7):
        for j in range(i + 1, 7):
            if (per_joint[i] & per_joint[j]).is_empty:
                return f"joint {i + 1} and joint {j + 1} leave no common arc"
    return "the joints' allowed arcs have no common α"


def seed_wrist_forbidden_arc(arm: Arm, T: np.ndarray, limit: float = math.pi / 2) -> ArcSet:
    """The seed paper's construction (eqs. 20-25) of the α that break |q6| ≤ limit.

    With the shoulder-wrist axis n, the hand direction h at angle φ to it (eq. 22), κ the
    direction of h projected on the circle's plane and c = L − a the distance from the circle's
    centre to the wrist (eq. 24), the forearm is f = (c·n − R·w(α)) / d_ew and

        f·h = (c cos φ − R sin φ cos(α − κ)) / d_ew.

    |q6| ≤ π/2 means f·h ≥ 0, i.e. R cos(α − κ) ≤ h_r = c·tan ψ with ψ = π/2 − φ (eqs. 23, 25),
    so α in [κ − δ, κ + δ], δ = acos(h_r / R) (eq. 21), is forbidden. For a tighter limit,
    h_r = (c cos φ − d_ew cos(limit)) / sin φ.

    Returns:
        The forbidden α: the arc [κ − δ, κ + δ], the full circle or the empty set.
    """
    if not 0.0 < limit <= math.pi / 2:
        raise InvalidInput(f"limit: the construction needs 0 < limit ≤ π/2 rad, got {limit}")
    circle = arm.circle(T)
    rows = flange_rows(arm, T)
    hand = np.array([rows[2], rows[6], rows[10]])
    cos_phi = float(np.clip(hand @ circle.axis, -1.0, 1.0))
    sin_phi = math.sqrt(1.0 - cos_phi * cos_phi)
    kappa = math.atan2(float(hand @ circle.e2), float(hand @ circle.e1))
    c = circle.distance - float((circle.center - circle.shoulder) @ circle.axis)
    R = circle.radius
    if sin_phi < 1e-15 or R < 1e-15:
        # The forearm-hand angle does not depend on α.
        angle = math.acos(max(-1.0, min(1.0, c * cos_phi / arm.d_ew)))
        return ArcSet.full() if angle > limit else ArcSet.empty()
    if limit == math.pi / 2:
        psi = math.pi / 2 - math.acos(cos_phi)
        h_r = c * math.tan(psi)
    else:
        h_r = (c * cos_phi - arm.d_ew * math.cos(limit)) / sin_phi
    if h_r >= R:
        return ArcSet.empty()
    if h_r <= -R:
        return ArcSet.full()
    delta = math.acos(h_r / R)
    return ArcSet([(kappa - delta, kappa + delta)])
