"""Batched closed forms of the joint sinusoids for :mod:`resolver.model.nearest_batch`: the
coefficient rows along poses, their values and joint angles on sample arrays, the sign-based
joint-limit test, the roots of ``a sin α + b cos α + c`` and the angle-span bounds."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from .circle import flange_arrays
from .joint_functions import branch_coefficients
from .joint_functions import sinusoids as joint_sinusoids
from .kinematics import ARRAY_OPS, circle_geometry, reference_basis

if TYPE_CHECKING:
    from resolver.arm import Arm

PI = math.pi
TWO_PI = 2.0 * math.pi


def sinusoids(rows, alphas):
    """The 10 sinusoids (K, 10, P) at angles alphas (K, P) for coefficient rows (K, 10, 3)."""
    basis = np.empty((alphas.shape[0], 3, alphas.shape[1]))
    np.sin(alphas, out=basis[:, 0])
    np.cos(alphas, out=basis[:, 1])
    basis[:, 2] = 1.0
    return rows @ basis


def joints(v, q4, sigma):
    """q (K, 7, P) from the sinusoids v (K, 10, P)."""
    K, _, P = v.shape
    Q = np.empty((K, 7, P))
    Q[:, 0:7:2] = np.arctan2(v[:, 0:8:2], v[:, 1:8:2])
    Q[:, 1:7:4] = sigma[..., None] * np.arccos(np.maximum(np.minimum(v[:, 8:], 1.0), -1.0))
    Q[:, 3] = q4[:, None]
    return Q


def inside(win, v, q4, sigma):
    """Whether the joints lie within their limits less the margin, from the sinusoids'
    signs as resolver.limits decides them (no inverse trigonometry): (K, P)."""
    ok = np.ones((v.shape[0], v.shape[2]), dtype=bool)
    for jj, j in enumerate((0, 2, 4, 6)):
        if win.full[j]:
            continue
        if win.empty[j]:
            return np.zeros_like(ok)
        lo, hi = win.lo[j], win.lo[j] + win.width[j]
        num, den = v[:, 2 * jj], v[:, 2 * jj + 1]
        past_lo = num * math.cos(lo) - den * math.sin(lo) >= 0.0
        short_hi = den * math.sin(hi) - num * math.cos(hi) >= 0.0
        ok &= (past_lo & short_hi) if win.width[j] <= PI else (past_lo | short_hi)
    for jj, j in enumerate((1, 5)):
        if win.full[j]:
            continue
        C = v[:, 8 + jj]
        by_sign = {}
        for sign in (1, -1):
            bands = tuple(win.bands[j][sign])
            if bands not in by_sign:
                band_ok = np.zeros_like(ok)
                for a, b in bands:
                    band_ok |= (math.cos(b) <= C) & (math.cos(a) >= C)
                by_sign[bands] = band_ok
        plus, minus = by_sign[tuple(win.bands[j][1])], by_sign[tuple(win.bands[j][-1])]
        ok &= plus if plus is minus else np.where(sigma[:, jj, None] > 0, plus, minus)
    if not win.full[3]:
        ok &= ((q4 - win.lo[3]) % TWO_PI <= win.width[3])[:, None]
    return ok


def span_bounds(
    rows: np.ndarray, configs, seeds: np.ndarray, lower, upper, low: np.ndarray
) -> None:
    """Raise the tangent joints' lower bounds ``low`` (n, k, 7) in place by the angle spans of
    configuration 0's atan2(N, D) over every α (its rows (n, 10, 3)), turned by π for the other
    configurations as in resolver.model.nearest, and cut to the limits ``lower``/``upper`` (7,)
    less the margin; ``seeds`` (n, 7). The span ends are the closed-form tangents from the
    origin to the ellipse (D, N)(α)."""
    turned = np.array(
        [[c.shoulder < 0, (c.shoulder < 0) != (c.elbow < 0), (c.elbow < 0) != (c.wrist < 0),
          c.wrist < 0] for c in configs], dtype=float
    )  # fmt: skip
    for jj, j in enumerate((0, 2, 4, 6)):
        na, nb, nc = rows[:, 2 * jj].T
        da, db, dc = rows[:, 2 * jj + 1].T
        cu, cv, uv = dc * nb - nc * db, dc * na - nc * da, db * na - nb * da
        r = np.hypot(cu, cv)
        ok = (r > 1e-12 * (1.0 + np.abs(uv))) & (np.abs(uv) < r * (1.0 - 1e-12))
        with np.errstate(divide="ignore", invalid="ignore"):
            half = np.arccos(np.clip(-uv / r, -1.0, 1.0))
        phi = np.arctan2(-cu, cv)

        def angle(alpha, na=na, nb=nb, nc=nc, da=da, db=db, dc=dc):
            sn, cs = np.sin(alpha), np.cos(alpha)
            return np.arctan2(na * sn + nb * cs + nc, da * sn + db * cs + dc)

        start, end, inner = angle(phi + half), angle(phi - half), angle(phi)
        width = (end - start) % TWO_PI
        flip = (inner - start) % TWO_PI > width
        start = np.where(flip, end, start) - 1e-12
        width = np.where(flip, TWO_PI - width, width) + 2e-12
        ok &= width < PI - 1e-9
        first = start[:, None] + PI * turned[None, :, jj]  # (n, k)
        first = (first + PI) % TWO_PI - PI
        last = first + width[:, None]
        seed = seeds[:, None, j]
        lo, hi = lower[j], upper[j]
        # The span's values in (−π, π], cut to the limits: one piece, or two through π.
        a1, b1 = np.maximum(first, lo), np.minimum(np.minimum(last, PI), hi)
        a2, b2 = max(-PI, lo), np.minimum(last - TWO_PI, hi)
        d1 = np.where(a1 <= b1, np.maximum(np.maximum(a1 - seed, seed - b1), 0.0), np.inf)
        d2 = np.where((last > PI) & (a2 <= b2),
                      np.maximum(np.maximum(a2 - seed, seed - b2), 0.0), np.inf)  # fmt: skip
        dist = np.minimum(d1, d2)
        low[..., j] = np.maximum(low[..., j], np.where(ok[:, None], dist, 0.0))


def path_rows(arm: Arm, poses: np.ndarray, configs) -> tuple[np.ndarray, np.ndarray]:
    """The sinusoid rows (n, k, 10, 3) and q4 (n, k) of k configurations along n reachable
    poses, as resolver.limits.path_functions builds them, sharing the two elbow branches'
    coefficients among the configurations."""
    flange = flange_arrays(arm, poses)
    geometry = circle_geometry(ARRAY_OPS, arm.geometry.lengths, flange)
    e1, e2 = reference_basis(ARRAY_OPS, geometry[0], arm.geometry.reference, arm.geometry.fallback)
    n = poses.shape[0]
    coef = {}
    rows = np.empty((n, len(configs), 10, 3))
    q4 = np.empty((n, len(configs)))
    for kk, cfg in enumerate(configs):
        if cfg.elbow not in coef:
            t4 = arm.geometry.signs[3] * cfg.elbow
            coef[cfg.elbow] = branch_coefficients(arm, flange, geometry, e1, e2, t4)
        tangent, cosine, q4_k = joint_sinusoids(arm, coef[cfg.elbow], cfg)
        triples = [row for j in (0, 2, 4, 6) for row in tangent[j]] + [cosine[1][0], cosine[5][0]]
        for r, triple in enumerate(triples):
            for col in range(3):
                rows[:, kk, r, col] = triple[col]
        q4[:, kk] = q4_k
    return rows, q4


def roots(abc: np.ndarray) -> np.ndarray:
    """Both roots in [−π, π] of a sin α + b cos α + c (…, 3) → (…, 2); NaN where none."""
    a, b, c = abc[..., 0], abc[..., 1], abc[..., 2]
    r = np.hypot(a, b)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = -c / r
    ok = (r > 1e-15) & (np.abs(ratio) <= 1.0)
    phi = np.arctan2(a, b)
    half = np.arccos(np.clip(ratio, -1.0, 1.0))
    out = np.stack([phi + half, phi - half], axis=-1)
    out = (out + PI) % TWO_PI - PI
    return np.where(ok[..., None], out, np.nan)
