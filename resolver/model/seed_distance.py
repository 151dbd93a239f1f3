"""The joint distance from a seed as a function of the redundancy angle α, in closed form.

For a fixed TCP pose and configuration every joint is a sinusoid-based function of α
(:mod:`resolver.limits`): tangent joints q = atan2(N, D) with N, D = a sin α + b cos α + c,
cosine joints q = σ acos(C), and q4 constant. This module evaluates q, dq/dα and d²q/dα² of
those forms in plain floats (the single-pose path, where numpy's per-call cost dominates) and
the per-joint distance to a seed joint vector:

- a joint whose limits lie within [−π, π] moves without wrapping, so its distance is the plain
  difference |q − s| (rad);
- a joint whose limits exceed ±π may take any winding q + 2πk inside its limits (with the
  margin), and its distance is that of the nearest such winding.

The metric combines them: ``"linf"`` is the largest weighted single-joint move,
max_j w_j d_j; ``"l2"`` is sqrt(Σ w_j² d_j²).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from ..errors import InvalidInput

PI = math.pi
TWO_PI = 2.0 * math.pi
METRICS = ("linf", "l2")
WINDINGS = (-2, -1, 0, 1, 2)
"""Windings tried for a joint whose limits exceed ±π (enough for limits within ±5π)."""
CLUSTER = np.array([0.0, *(x * k for x in (5e-4, 2e-3, 6e-3, 0.015, 0.03, 0.05) for k in (-1, 1))])
"""Offsets (rad) of the extra samples around the α where a cosine joint's C peaks (q2 or q6
nearest 0, the shoulder or wrist singularity): there the tangent joints next to it turn fast,
and their narrow dips fall between uniform samples."""
SINGULAR_STEP = 1e-9
"""Offset (rad) of the cuts either side of a tangent joint's singular α, where it jumps."""
LIMIT_TOL = 1e-12
"""Slack (rad) when testing whether a winding lies inside a joint's limits."""


@dataclass(frozen=True)
class Sinusoids:
    """q(α) of one configuration at one pose as coefficient triples (sin α, cos α, 1).

    Attributes:
        tangent: four (N, D) pairs for joints 1, 3, 5, 7: q = atan2(N, D).
        cosine: two (C, σ) pairs for joints 2 and 6: q = σ acos(C).
        q4: the constant joint 4 value, rad.
    """

    tangent: tuple
    cosine: tuple
    q4: float

    @functools.cached_property
    def matrix(self) -> tuple[np.ndarray, np.ndarray]:
        """Rows (10, 3) of N1, D1, ..., N7, D7, C2, C6 and the cosine joints' signs (2, 1)."""
        rows = [row for pair in self.tangent for row in pair] + [c for c, _ in self.cosine]
        return np.array(rows), np.array([[sigma] for _, sigma in self.cosine], dtype=float)


@dataclass(frozen=True)
class Metric:
    """A validated seed metric: the seed, the per-joint weights, and the joint windows.

    Attributes:
        seed: seven seed joint values, rad.
        weights: seven positive weights (dimensionless).
        kind: ``"linf"`` or ``"l2"``.
        wide: the joints (0-based) whose limits exceed ±π, measured by their nearest winding.
        lo, hi: per joint, the limits less the joint margin, rad.
    """

    seed: tuple[float, ...]
    weights: tuple[float, ...]
    kind: str
    wide: tuple[int, ...]
    lo: tuple[float, ...]
    hi: tuple[float, ...]

    @functools.cached_property
    def columns(self) -> tuple[np.ndarray, np.ndarray | None]:
        """The seed (7, 1) and the weights (7, 1), or None when all weights are 1."""
        w = None if all(x == 1.0 for x in self.weights) else np.array(self.weights)[:, None]
        return np.array(self.seed)[:, None], w


def make_metric(arm, q_seed: object, metric: object, weights: object, margin: float) -> Metric:
    """Validate the seed, the metric name and the weights; see :class:`Metric`.

    Raises:
        InvalidInput: naming ``q_seed``, ``metric`` or ``weights`` with the value received.
    """
    seed = _seven(q_seed, "q_seed", "7 finite joint values in rad")
    if metric not in METRICS:
        raise InvalidInput(f"metric: expected one of {list(METRICS)}, got {metric!r}")
    if weights is None:
        w = (1.0,) * 7
    else:
        w = _seven(weights, "weights", "7 finite positive per-joint weights")
        if min(w) <= 0.0:
            raise InvalidInput(f"weights: expected 7 finite positive per-joint weights, got {w}")
    key = (id(arm), margin)
    windows = _WINDOWS.get(key)
    if windows is None or windows[0] is not arm:
        lower, upper = arm.lower.tolist(), arm.upper.tolist()
        wide = tuple(j for j in range(7) if lower[j] < -PI or upper[j] > PI)
        lo = tuple(v + margin for v in lower)
        hi = tuple(v - margin for v in upper)
        if len(_WINDOWS) > 64:
            _WINDOWS.clear()
        windows = _WINDOWS[key] = (arm, wide, lo, hi)
    return Metric(seed, w, str(metric), *windows[1:])


_WINDOWS: dict = {}
"""Per (arm, margin): the joints wider than ±π and the limit windows (arms are immutable)."""


def seed_array(q_seeds: object, N: int) -> np.ndarray:
    """Validate seeds (N, 7) or one seed (7,) for all N poses, rad: an (N, 7) float64 array.

    Raises:
        InvalidInput: naming ``q_seeds`` (and the first bad row) with what was expected.
    """
    try:
        S = np.asarray(q_seeds, dtype=float)
    except (TypeError, ValueError):
        raise InvalidInput(
            f"q_seeds: expected (N, 7) joint values in rad, got {q_seeds!r}"
        ) from None
    if S.shape == (7,):
        S = np.broadcast_to(S, (N, 7))
    if S.shape != (N, 7):
        raise InvalidInput(f"q_seeds: expected shape (7,) or ({N}, 7), got {S.shape}")
    if not np.isfinite(S).all():
        bad = int(np.flatnonzero(~np.isfinite(S).all(axis=1))[0])
        raise InvalidInput(f"q_seeds[{bad}]: expected finite joint values in rad")
    return S


def _seven(value: object, field: str, what: str) -> tuple[float, ...]:
    if type(value) is np.ndarray and value.shape == (7,) and value.dtype == np.float64:
        values = tuple(value.tolist())  # the common case, without a copy through asarray
        if all(math.isfinite(v) for v in values):
            return values
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InvalidInput(f"{field}: expected {what}, got {value!r}") from None
    if arr.shape != (7,) or not np.isfinite(arr).all():
        raise InvalidInput(f"{field}: expected {what}, got {value!r}")
    return tuple(arr.tolist())


def evaluate(fn: Sinusoids, alpha: float) -> tuple[list[float], list[float], list[float]]:
    """q, dq/dα and d²q/dα² (7 floats each) at α (rad), in plain floats.

    The derivatives are infinite where a cosine joint sits at 0 or ±π (acos has a vertical
    tangent there) and undefined at a tangent joint's singular α (N = D = 0).
    """
    s, c = math.sin(alpha), math.cos(alpha)
    q = [0.0] * 7
    dq = [0.0] * 7
    ddq = [0.0] * 7
    for j, ((na, nb, nc), (da, db, dc)) in zip((0, 2, 4, 6), fn.tangent, strict=True):
        n = na * s + nb * c + nc
        d = da * s + db * c + dc
        n1 = na * c - nb * s
        d1 = da * c - db * s
        r = n * n + d * d
        value = math.atan2(n, d)
        q[j] = value + TWO_PI if value <= -PI else value
        if r > 1e-300:
            num = n1 * d - n * d1
            dq[j] = num / r
            # n'' = c_n − n and d'' = c_d − d for a sinusoid plus constant.
            ddq[j] = (((nc - n) * d - n * (dc - d)) * r - 2.0 * num * (n * n1 + d * d1)) / (r * r)
        else:
            dq[j] = ddq[j] = math.nan
    for j, ((ca, cb, cc), sigma) in zip((1, 5), fn.cosine, strict=True):
        arg = ca * s + cb * c + cc
        arg = -1.0 if arg < -1.0 else (1.0 if arg > 1.0 else arg)
        d1 = ca * c - cb * s
        sine2 = 1.0 - arg * arg
        q[j] = sigma * math.acos(arg)
        if sine2 > 1e-300:
            root = math.sqrt(sine2)
            dq[j] = -sigma * d1 / root
            ddq[j] = -sigma * ((cc - arg) * sine2 + arg * d1 * d1) / (sine2 * root)
        else:
            dq[j] = ddq[j] = math.inf
    q[3] = fn.q4
    return q, dq, ddq


def joint_offsets(m: Metric, q: list[float]) -> list[float]:
    """Per joint, the signed move from the seed to q (rad): q_j − s_j, or for a joint whose
    limits exceed ±π, q_j + 2πk − s_j of the nearest winding inside the limits (NaN if none)."""
    out = [q[j] - m.seed[j] for j in range(7)]
    for j in m.wide:
        best = math.nan
        for k in WINDINGS:
            v = q[j] + TWO_PI * k
            if m.lo[j] - LIMIT_TOL <= v <= m.hi[j] + LIMIT_TOL:
                delta = v - m.seed[j]
                if not abs(delta) >= abs(best):  # also true while best is NaN
                    best = delta
        out[j] = best
    return out


def value_of(m: Metric, offsets: list[float]) -> float:
    """The metric of per-joint moves (rad)."""
    w = m.weights
    if m.kind == "linf":
        return max(w[j] * abs(offsets[j]) for j in range(7))
    return math.sqrt(sum((w[j] * offsets[j]) ** 2 for j in range(7)))


def components(
    m: Metric, fn: Sinusoids, alpha: float
) -> tuple[float, float, float, list[tuple[float, float, float]]]:
    """The objective near α and its pieces, for the minimiser.

    For ``"linf"`` the pieces are g_j = w_j |Δ_j| with their first and second α-derivatives,
    for every joint that moves with α (joint 4 is constant and is added by the caller); for
    ``"l2"`` the single piece is F = Σ w_j² Δ_j² over the same joints.

    Returns:
        ``(value, left slope, right slope, pieces)``: the upper envelope's value and its
        one-sided derivatives (they differ only at a crossing of two pieces).
    """
    if not m.wide:
        return _plain_components(m, fn, alpha)
    q, dq, ddq = evaluate(fn, alpha)
    delta = joint_offsets(m, q)
    w = m.weights
    if m.kind == "l2":
        F = F1 = F2 = 0.0
        for j in (0, 1, 2, 4, 5, 6):
            ww = w[j] * w[j]
            F += ww * delta[j] * delta[j]
            F1 += 2.0 * ww * delta[j] * dq[j]
            F2 += 2.0 * ww * (dq[j] * dq[j] + delta[j] * ddq[j])
        return F, F1, F1, [(F, F1, F2)]
    pieces = []
    for j in (0, 1, 2, 4, 5, 6):
        sign = -1.0 if delta[j] < 0.0 else 1.0
        pieces.append((w[j] * abs(delta[j]), sign * w[j] * dq[j], sign * w[j] * ddq[j]))
    top = max(p[0] for p in pieces)
    tie = 1e-13 * (1.0 + top)
    slopes = [p[1] for p in pieces if p[0] >= top - tie]
    return top, min(slopes), max(slopes), pieces


def _plain_components(m: Metric, fn: Sinusoids, alpha: float):
    """:func:`components` fused with :func:`evaluate` for arms whose limits all lie within ±π
    (plain differences): the single-pose hot path, in one pass of plain float arithmetic."""
    sn, cs = math.sin(alpha), math.cos(alpha)
    seed, w = m.seed, m.weights
    linf = m.kind == "linf"
    pieces = []
    F = F1 = F2 = 0.0
    for j, ((na, nb, nc), (da, db, dc)) in zip((0, 2, 4, 6), fn.tangent, strict=True):
        n = na * sn + nb * cs + nc
        d = da * sn + db * cs + dc
        n1 = na * cs - nb * sn
        d1 = da * cs - db * sn
        r = n * n + d * d
        value = math.atan2(n, d)
        delta = (value + TWO_PI if value <= -PI else value) - seed[j]
        if r > 1e-300:
            num = n1 * d - n * d1
            g1 = num / r
            g2 = (((nc - n) * d - n * (dc - d)) * r - 2.0 * num * (n * n1 + d * d1)) / (r * r)
        else:
            g1 = g2 = math.nan
        wj = w[j]
        if linf:
            if delta < 0.0:
                pieces.append((-wj * delta, -wj * g1, -wj * g2))
            else:
                pieces.append((wj * delta, wj * g1, wj * g2))
        else:
            ww = wj * wj
            F += ww * delta * delta
            F1 += 2.0 * ww * delta * g1
            F2 += 2.0 * ww * (g1 * g1 + delta * g2)
    for j, ((ca, cb, cc), sigma) in zip((1, 5), fn.cosine, strict=True):
        arg = ca * sn + cb * cs + cc
        arg = -1.0 if arg < -1.0 else (1.0 if arg > 1.0 else arg)
        c1 = ca * cs - cb * sn
        sine2 = 1.0 - arg * arg
        delta = sigma * math.acos(arg) - seed[j]
        if sine2 > 1e-300:
            root = math.sqrt(sine2)
            g1 = -sigma * c1 / root
            g2 = -sigma * ((cc - arg) * sine2 + arg * c1 * c1) / (sine2 * root)
        else:
            g1 = g2 = math.inf
        wj = w[j]
        if linf:
            if delta < 0.0:
                pieces.append((-wj * delta, -wj * g1, -wj * g2))
            else:
                pieces.append((wj * delta, wj * g1, wj * g2))
        else:
            ww = wj * wj
            F += ww * delta * delta
            F1 += 2.0 * ww * delta * g1
            F2 += 2.0 * ww * (g1 * g1 + delta * g2)
    if not linf:
        return F, F1, F1, [(F, F1, F2)]
    top = max(pieces)[0]
    tie = top - 1e-13 * (1.0 + top)
    slopes = [p[1] for p in pieces if p[0] >= tie]
    if len(slopes) == 1:
        return top, slopes[0], slopes[0], pieces
    return top, min(slopes), max(slopes), pieces


def seed_metric_value(m: Metric, q: list[float]) -> float:
    """The distance (rad, weighted) from the seed to joint values q (7 floats)."""
    return value_of(m, joint_offsets(m, q))


def sinusoids_of(tangent: dict, cosine: dict, q4: float) -> Sinusoids:
    """Pack :func:`resolver.model.joint_functions.sinusoids`' output as :class:`Sinusoids`."""
    return Sinusoids(
        tangent=tuple(tangent[j] for j in (0, 2, 4, 6)),
        cosine=(cosine[1], cosine[5]),
        q4=float(q4),
    )


def grid_values(m: Metric, fn: Sinusoids, alphas: np.ndarray) -> np.ndarray:
    """The objective at M angles (M,) with numpy: the seed metric of q(α) over the joints that
    move with α (``"l2"`` squared), as :func:`components` sees it, for bracketing minima."""
    Q = _sampled_joints(m, fn, alphas)
    D = np.subtract(Q, m.columns[0], out=Q)
    for j in m.wide:
        D[j] = _wide_offsets(m, j, Q[j] + m.seed[j])
    if m.columns[1] is not None:
        D *= m.columns[1]
    if m.kind == "linf":
        return np.abs(D, out=D).max(axis=0)
    D *= D
    return D.sum(axis=0)


def linf_samples(m: Metric, fn: Sinusoids, alphas: np.ndarray) -> tuple[list, list]:
    """The L∞ objective at M sorted angles (rad, as :func:`grid_values`) and lower bounds on
    it over the M − 1 cells between consecutive angles, as two lists.

    A cell's bound holds where every joint is monotone on it: each joint's move is then
    smallest at an end, or zero where the seed lies between the ends (the moves at the ends
    differ in sign). Joint 4 (constant) and joints whose limits exceed ±π count 0 (a valid
    bound).
    """
    Q = _sampled_joints(m, fn, alphas)
    D = np.subtract(Q, m.columns[0], out=Q)  # row 3 (joint 4) is 0
    A = np.abs(D)
    if m.columns[1] is not None:
        A *= m.columns[1]
    a, b = A[:, :-1], A[:, 1:]
    gap = np.where(D[:, :-1] * D[:, 1:] > 0.0, np.minimum(a, b), 0.0)
    for j in m.wide:
        gap[j] = 0.0
        A[j] = np.abs(_wide_offsets(m, j, D[j] + m.seed[j])) * m.weights[j]
    return A.max(axis=0).tolist(), gap.max(axis=0).tolist()


def _sampled_joints(m: Metric, fn: Sinusoids, alphas: np.ndarray) -> np.ndarray:
    """q(α) (7, M) at M angles, joint 4 set to the seed's (the callers add its constant)."""
    basis = np.empty((3, alphas.size))
    np.sin(alphas, out=basis[0])
    np.cos(alphas, out=basis[1])
    basis[2] = 1.0
    rows, signs = fn.matrix
    values = rows @ basis  # N1, D1, N3, D3, N5, D5, N7, D7, C2, C6
    Q = np.empty((7, alphas.size))
    np.arctan2(values[0:8:2], values[1:8:2], out=Q[0::2])
    cosines = values[8:]
    np.minimum(cosines, 1.0, out=cosines)  # |C| may pass 1 by round-off (np.clip costs more)
    np.maximum(cosines, -1.0, out=cosines)
    np.arccos(cosines, out=Q[1::4])
    Q[1::4] *= signs
    Q[3] = m.seed[3]
    return Q


def _wide_offsets(m: Metric, j: int, qj: np.ndarray) -> np.ndarray:
    """Vectorised :func:`joint_offsets` for one joint whose limits exceed ±π."""
    best = np.full(qj.shape, np.inf)
    for k in WINDINGS:
        v = qj + TWO_PI * k
        ok = (v >= m.lo[j] - LIMIT_TOL) & (v <= m.hi[j] + LIMIT_TOL)
        delta = np.where(ok, v - m.seed[j], np.inf)
        best = np.where(np.abs(delta) < np.abs(best), delta, best)
    return np.where(np.isfinite(best), best, np.nan)


def winding_breaks(m: Metric, fn: Sinusoids) -> list[float]:
    """The α (rad) where a joint whose limits exceed ±π reaches one of its limits modulo 2π:
    there the set of windings inside the limits changes, so the distance may jump.

    A tangent joint reaches the angle θ where N cos θ − D sin θ = 0 with N sin θ + D cos θ > 0;
    a cosine joint where C = cos θ, if θ has the configuration's sign.
    """
    out: list[float] = []
    for j in m.wide:
        if j == 3:
            continue  # joint 4 is constant in α: its windings never change
        for limit in (m.lo[j], m.hi[j]):
            theta = math.remainder(limit, TWO_PI)
            ct, st = math.cos(theta), math.sin(theta)
            if j in (1, 5):
                (ca, cb, cc), sigma = fn.cosine[(1, 5).index(j)]
                if sigma * theta < 0.0:
                    continue
                out.extend(_roots(ca, cb, cc - ct))
                continue
            (na, nb, nc), (da, db, dc) = fn.tangent[(0, 2, 4, 6).index(j)]
            for alpha in _roots(na * ct - da * st, nb * ct - db * st, nc * ct - dc * st):
                s, c = math.sin(alpha), math.cos(alpha)
                if (na * s + nb * c + nc) * st + (da * s + db * c + dc) * ct > 0.0:
                    out.append(alpha)
    return out


def _roots(a: float, b: float, c: float) -> list[float]:
    """The α in (−π, π] with a sin α + b cos α + c = 0 (none for a constant sinusoid)."""
    r = math.hypot(a, b)
    if r <= 1e-15 or abs(c) > r:
        return []
    phi = math.atan2(a, b)  # a sin α + b cos α = r cos(α − φ)
    half = math.acos(-c / r)
    return [math.remainder(phi + half, TWO_PI), math.remainder(phi - half, TWO_PI)]


def stationary_alphas(m: Metric, fn: Sinusoids) -> list[float]:
    """The α (rad) where some joint's value is stationary, plus, for a joint whose limits
    exceed ±π, where its nearest winding to the seed changes (q ≡ s + π).

    Between two consecutive such α every joint is monotone in α, so each w_j |Δ_j| is
    quasiconvex there and so is their maximum, the L∞ envelope: one local minimum per cell.
    A tangent joint atan2(N, D) is stationary where (D, N) × (D, N)' = 0, i.e.
    −(C×U) sin α + (C×V) cos α + U×V = 0 for (D, N) = C + U cos α + V sin α; a cosine joint
    where its C is extreme, at atan2(a, b) and that + π.
    """
    out: list[float] = []
    for (na, nb, nc), (da, db, dc) in fn.tangent:
        cu = dc * nb - nc * db
        cv = dc * na - nc * da
        uv = db * na - nb * da
        scale = na * na + nb * nb + nc * nc + da * da + db * db + dc * dc
        for alpha in _roots(-cu, cv, uv):
            s, c = math.sin(alpha), math.cos(alpha)
            n, d = na * s + nb * c + nc, da * s + db * c + dc
            if n * n + d * d > 1e-16 * scale:
                out.append(alpha)
            else:  # a singular α (N = D = 0): the joint jumps by π; cut just either side
                out.extend((alpha - SINGULAR_STEP, alpha + SINGULAR_STEP))
    for (ca, cb, _), _sigma in fn.cosine:
        if math.hypot(ca, cb) > 1e-15:
            peak = math.atan2(ca, cb)
            out.extend((peak, math.remainder(peak + PI, TWO_PI)))
    for j in m.wide:
        if j == 3:
            continue  # joint 4 is constant in α
        theta = math.remainder(m.seed[j] + PI, TWO_PI)
        ct, st = math.cos(theta), math.sin(theta)
        if j in (1, 5):
            (ca, cb, cc), _ = fn.cosine[(1, 5).index(j)]
            out.extend(_roots(ca, cb, cc - ct))
        else:
            (na, nb, nc), (da, db, dc) = fn.tangent[(0, 2, 4, 6).index(j)]
            out.extend(_roots(na * ct - da * st, nb * ct - db * st, nc * ct - dc * st))
    return out
