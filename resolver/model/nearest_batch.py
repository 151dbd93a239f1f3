"""The nearest valid IK to a seed for many poses at once, vectorised over poses and configurations.

The single-pose routine (:mod:`resolver.model.nearest`) walks interval lists in plain floats;
for N poses the same exact answer is reached with array operations only:

1. For every pose and configuration, the α where some joint reaches one of its limits are the
   roots of a sinusoid ``a sin α + b cos α + c``: ``N cos θ − D sin θ`` for a tangent joint
   (it also vanishes at the joint's singular α) and ``C − cos θ`` for a cosine joint. Between
   two consecutive roots feasibility does not change, so a uniform grid merged with all roots
   partitions the circle into cells whose feasibility one midpoint decides, and whose
   feasible unions are exactly the joint-limit arcs (ends to machine precision).
2. The seed metric is sampled on that merged grid; feasible local minima are bracketed by
   their neighbours, and all brackets of all poses are refined together by the safeguarded
   Newton iteration of the single-pose path (stationary point of the active joint or crossing
   of the two that form the L∞ kink; bisection on the slope sign otherwise).
3. With a scene, the certified free arcs of all poses come from the scene's
   ``obstacle_arcs_along`` (shared refinement rounds) when it has one, else from
   ``free_arcs`` pose by pose; their ends join the roots and the cell test.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..errors import Infeasible, Unreachable
from ..validate import finite_number
from . import batch_forms as _bf
from . import seed_distance as _sd
from .config import Config, as_config
from .joint_arcs import check_margin
from .nearest import ik_nearest
from .seed_minimum import bracketed

if TYPE_CHECKING:
    from resolver.arm import Arm

PI = math.pi
TWO_PI = 2.0 * math.pi
GRID = 32
"""Uniform samples of the circle for the L2 brackets, before the limit roots are merged in."""
LINF_GRID = 8
"""The same for the L∞ cells: any cell between the cuts is certified, and finer cells only
tighten the bounds that skip them; measured fastest on ``bench ik``."""
CHUNK = 1024
"""Poses per vectorised block (bounds the memory: at most CHUNK·8·80·7 floats per array)."""
ITERATIONS = 10
PLAIN_BRACKETS = 40
"""Up to this many brackets, each is refined in plain floats (resolver.model.seed_minimum):
cheaper than the vectorised iterations' numpy calls."""
ALPHA_TOL = 1e-10
MOVING = np.array([0, 1, 2, 4, 5, 6])
"""The joints that move with α; joint 4 is constant and enters the metric as a constant."""


@dataclass(frozen=True)
class NearestIKBatch:
    """Nearest valid IK for N poses.

    Attributes:
        q: (N, 7) joint values, rad; NaN rows where ``ok`` is False.
        alpha: (N,) redundancy angles, rad (NaN where not ok).
        config: (N,) configuration indices 0..7 (−1 where not ok).
        distance: (N,) seed metric from each seed to q, rad (inf where not ok).
        ok: (N,) bool.
        reason: per pose '' or why there is no valid solution (unreachable, joint limits,
            obstacles), worded as the single-pose errors.
        metric: ``"linf"`` or ``"l2"``.
    """

    q: np.ndarray
    alpha: np.ndarray
    config: np.ndarray
    distance: np.ndarray
    ok: np.ndarray
    reason: tuple[str, ...]
    metric: str


def ik_nearest_batch(
    arm: Arm,
    Ts: np.ndarray,
    q_seeds: np.ndarray,
    *,
    scene: object = None,
    margin: float = 0.0,
    obstacle_margin: float = 0.02,
    config: Config | int | None = None,
    metric: str = "linf",
    weights: np.ndarray | None = None,
) -> NearestIKBatch:
    """:func:`resolver.model.nearest.ik_nearest` for N TCP poses (N, 4, 4) and seeds (N, 7)
    (or one seed (7,) for all), vectorised. Poses without a valid solution get ``ok = False``
    and a reason instead of an exception.

    Raises:
        InvalidInput: malformed poses, seeds, margins, configuration, metric or weights.
    """
    margin = check_margin(margin)
    clearance = finite_number(obstacle_margin, "obstacle_margin", "a finite clearance in m")
    reach = arm.ik_batch(Ts, 0.0, 0)  # validates the poses and tells which are in reach
    poses = np.asarray(Ts, dtype=float).reshape(-1, 4, 4)
    N = poses.shape[0]
    seeds = _sd.seed_array(q_seeds, N)
    m = _sd.make_metric(arm, seeds[0] if N else np.zeros(7), metric, weights, margin)
    configs = Config.all() if config is None else (as_config(config, "config"),)
    ok = reach.ok.copy()
    reasons = [f"T[{i}]: {r}" if r else "" for i, r in enumerate(reach.reason)]
    if not ok.all() and ok.any():  # stand-ins keep the arrays rectangular; results discarded
        poses = poses.copy()
        poses[~ok] = poses[int(np.flatnonzero(ok)[0])]
    free = None
    if scene is not None and ok.any():
        free = _free_arcs(arm, scene, poses, clearance)
    q = np.full((N, 7), np.nan)
    alpha = np.full(N, np.nan)
    index = np.full(N, -1)
    distance = np.full(N, np.inf)
    for start in range(0, N if ok.any() else 0, CHUNK):
        sl = slice(start, min(N, start + CHUNK))
        block = _Block(arm, m, poses[sl], seeds[sl], configs, margin)
        block.solve(None if free is None else free[sl])
        q[sl], alpha[sl], index[sl], distance[sl] = block.result()
    found = np.isfinite(distance) & ok
    for i in np.flatnonzero(ok & ~found).tolist():
        # Rare: no valid α, or a degenerate pose the arrays do not resolve (the stretched
        # arm, R = 0): the single-pose routine answers, or words the reason.
        single = _single(arm, poses[i], seeds[i], scene, margin, clearance, config, m)
        if isinstance(single, str):
            reasons[i] = f"T[{i}]: {single[3:] if single.startswith('T: ') else single}"
            continue
        q[i], alpha[i], index[i], distance[i] = (
            single.q,
            single.alpha,
            single.config.index,
            single.distance,
        )
        found[i] = True
    q[~found], alpha[~found], index[~found], distance[~found] = np.nan, np.nan, -1, np.inf
    for a in (q, alpha, index, distance, found):
        a.setflags(write=False)
    return NearestIKBatch(q, alpha, index, distance, found, tuple(reasons), m.kind)


def _free_arcs(arm: Arm, scene, poses: np.ndarray, clearance: float) -> list:
    along = getattr(scene, "obstacle_arcs_along", None)
    if along is not None:
        return [o.free for o in along(arm, poses, margin=clearance)]
    return [scene.free_arcs(arm, T, None, margin=clearance) for T in poses]


def _single(arm, T, seed, scene, margin, clearance, config, m):
    """The single-pose answer for one pose, or the words of its Infeasible/Unreachable."""
    try:
        return ik_nearest(arm, T, seed, scene=scene, margin=margin, obstacle_margin=clearance,
                          config=config, metric=m.kind, weights=m.weights)  # fmt: skip
    except (Infeasible, Unreachable) as exc:
        return str(exc)


# ---------------------------------------------------------------- one block of poses


class _Block:
    """A block of n poses: its (pose, configuration) pairs are searched as flat arrays, the
    pair with the smallest lower bound of each pose first, then only the pairs whose bound is
    below that pose's best distance so far."""

    def __init__(self, arm: Arm, m: _sd.Metric, poses, seeds, configs, margin: float) -> None:
        self.m = m
        self.n = poses.shape[0]
        self.configs = configs
        self.rows, self.q4 = _bf.path_rows(arm, poses, configs)  # (n, k, 10, 3), (n, k)
        self.sigma = np.array([[c.shoulder, c.wrist] for c in configs], dtype=float)  # (k, 2)
        self.seeds = seeds
        self.lo = np.array(m.lo)
        self.hi = np.array(m.hi)
        self.w = np.array(m.weights)
        self.wide = list(m.wide)
        self.windows = arm.limit_windows(margin)
        self.bound = self._bounds()  # (n, k)
        self.limit_cuts = self._limit_cuts()
        self.best_total = np.full(self.n, np.inf)
        self.best_alpha = np.zeros(self.n)
        self.best_cfg = np.zeros(self.n, dtype=int)

    def _limit_cuts(self):
        """Where a joint reaches one of its limits θ, as sinusoids built from the rows: for
        the tangent joints i (0..3, those not free), N cos θ − D sin θ, given as (i, cos θ,
        sin θ) with (I, 2) arrays; for the cosine joints i (0, 1), C − cos θ, given as (i,
        (I, 2, 3) shifts)."""
        tangent = [
            i for i, j in enumerate((0, 2, 4, 6)) if not self.windows.full[j] or j in self.wide
        ]
        cosine = [i for i, j in enumerate((1, 5)) if not self.windows.full[j] or j in self.wide]
        joint = np.array([(0, 2, 4, 6)[i] for i in tangent], dtype=int)
        theta = np.stack([self.lo[joint], self.hi[joint]], axis=-1)  # (I, 2)
        shifts = np.zeros((len(cosine), 2, 3))
        for k, i in enumerate(cosine):
            shifts[k, :, 2] = np.cos([self.lo[(1, 5)[i]], self.hi[(1, 5)[i]]])
        return (tangent, np.cos(theta), np.sin(theta)), (cosine, shifts)

    def _bounds(self) -> np.ndarray:
        """Per pair, the lower bound of the single-pose path: joint 4 is constant, joints 2
        and 6 lie within the range of their cosines, every joint within its limits."""
        s = self.seeds[:, None, :]
        low = np.maximum(np.maximum(self.lo - s, s - self.hi), 0.0)
        low = np.broadcast_to(low, (*self.q4.shape, 7)).copy()
        for jj, j in enumerate((1, 5)):
            cos = self.rows[:, :, 8 + jj]
            r = np.hypot(cos[..., 0], cos[..., 1])
            near = np.arccos(np.clip(cos[..., 2] + r, -1.0, 1.0))
            far = np.arccos(np.clip(cos[..., 2] - r, -1.0, 1.0))
            sigma = self.sigma[:, jj]
            lo = np.where(sigma > 0, near, -far)
            hi = np.where(sigma > 0, far, -near)
            low[..., j] = np.maximum(low[..., j], np.maximum(lo - s[..., j], s[..., j] - hi))
        d4 = self.offsets(self.q4[..., None, None] * np.eye(7)[3][:, None], s)[..., 3, 0]
        low[..., 3] = np.where(np.isnan(d4), np.inf, np.abs(d4))
        if Config(1, 1, 1) in self.configs:
            k0 = self.configs.index(Config(1, 1, 1))
            _bf.span_bounds(self.rows[:, k0], self.configs, self.seeds, self.lo, self.hi, low)
        for j in self.wide:
            if j != 3:
                low[..., j] = 0.0
        W = low * self.w
        # In the units of the totals: linf distance, l2 squared distance.
        return W.max(axis=-1) if self.m.kind == "linf" else (W * W).sum(axis=-1)

    # -------------------------------------------------------- evaluation

    def offsets(self, Q, seeds):
        """Moves from the seeds (K, 7) to Q (K, 7, P), the nearest valid winding for wide
        joints; NaN where a wide joint has no winding within its limits."""
        D = Q - seeds[..., None]
        for j in self.wide:
            best = np.full(Q[..., j, :].shape, np.inf)
            for k in _sd.WINDINGS:
                v = Q[..., j, :] + TWO_PI * k
                inside = (v >= self.lo[j] - _sd.LIMIT_TOL) & (v <= self.hi[j] + _sd.LIMIT_TOL)
                d = np.where(inside, v - seeds[..., j, None], np.inf)
                best = np.where(np.abs(d) < np.abs(best), d, best)
            D[..., j, :] = np.where(np.isfinite(best), best, np.nan)
        return D

    def envelope(self, D):
        """The metric over the moving joints: linf max, l2 sum of squares (K, P)."""
        W = np.abs(D)
        if self.m.columns[1] is not None:  # weights other than 1
            W *= self.w[:, None]
        W[:, 3] = 0.0  # joint 4 is constant: the caller adds it (a NaN there stays out)
        if self.m.kind == "linf":
            return W.max(axis=1)
        W *= W
        return W.sum(axis=1)

    def _const(self, d4):
        w4 = self.w[3] * np.abs(d4)
        w4 = np.where(np.isnan(w4), np.inf, w4)
        return w4 if self.m.kind == "linf" else w4 * w4

    def _total(self, v, const):
        return np.maximum(v, const) if self.m.kind == "linf" else v + const

    # -------------------------------------------------------- the search

    def solve(self, free) -> None:
        """Search each pose's configurations in order of their bounds: the first, then the
        second where its bound is below the best so far, then all the others that still can
        be (each pass updates the bests the next one prunes with)."""
        n = self.n
        order = np.argsort(self.bound, axis=1)
        self._search(np.arange(n), order[:, 0], free)
        for ranks in (slice(1, 2), slice(2, None)):
            rest_p, rest_r = np.nonzero(np.ones_like(order[:, ranks], dtype=bool))
            rest_c = order[:, ranks][rest_p, rest_r]
            keep = self.bound[rest_p, rest_c] < self.best_total[rest_p]
            keep &= np.isfinite(self.bound[rest_p, rest_c])
            if keep.any():
                self._search(rest_p[keep], rest_c[keep], free)

    def _search(self, p, c, free) -> None:
        """Sample and refine the pairs (pose p, configuration c), updating each pose's best."""
        K = p.size
        rows, q4, sigma, seeds = self.rows[p, c], self.q4[p, c], self.sigma[c], self.seeds[p]
        X = self._points(rows, p, free)  # (K, P)
        P = X.shape[1]
        mids = 0.5 * (X[:, 1:] + X[:, :-1])
        # The sinusoids at the points and at the cells' midpoints, in one call.
        both = _bf.sinusoids(rows, np.concatenate([X, mids], axis=1))
        cell = _bf.inside(self.windows, both[..., P:], q4, sigma)
        cell &= X[:, 1:] - X[:, :-1] > 0.0
        if self.wide:
            Qm = _bf.joints(both[..., P:], q4, sigma)
            cell &= ~np.isnan(self.offsets(Qm, seeds)).any(axis=1)
        if free is not None:
            for kk in range(K):
                cell[kk] &= free[p[kk]].contains(mids[kk])
        point = np.zeros(X.shape, dtype=bool)
        point[:, :-1] |= cell
        point[:, 1:] |= cell
        Q = _bf.joints(both[..., :P], q4, sigma)
        D = self.offsets(Q, seeds)
        with np.errstate(invalid="ignore"):
            v = np.where(point, self.envelope(D), np.inf)
        v = np.where(np.isnan(v), np.inf, v)
        const = self._const(D[:, 3, 0])  # (K,)
        total = self._total(v, const[:, None])
        arg = total.argmin(axis=1)
        self._update(p, c, X[np.arange(K), arg], total[np.arange(K), arg])
        if self.m.kind == "linf":
            self._cells(p, c, X, Q, cell, const, rows, q4, sigma, seeds)
            return
        # Feasible local minima, with neighbours across infeasible cells taken as +inf.
        left = np.full(v.shape, np.inf)
        right = np.full(v.shape, np.inf)
        left[:, 1:] = np.where(cell, v[:, :-1], np.inf)
        right[:, :-1] = np.where(cell, v[:, 1:], np.inf)
        with np.errstate(invalid="ignore"):
            rise = np.maximum(
                np.where(np.isfinite(left), left - v, 0.0),
                np.where(np.isfinite(right), right - v, 0.0),
            )
            hopeful = self._total(v - 3.0 * rise, const[:, None]) <= self.best_total[p][:, None]
        cand = np.isfinite(v) & (v <= left) & (v <= right) & hopeful
        kk, i = np.nonzero(cand)
        if kk.size == 0:
            return
        top = X.shape[1] - 1
        lo = np.where(np.isfinite(left[kk, i]), X[kk, np.maximum(i - 1, 0)], X[kk, i])
        hi = np.where(np.isfinite(right[kk, i]), X[kk, np.minimum(i + 1, top)], X[kk, i])
        # Each side of a sample minimum is its own bracket: where the sample sits on a local
        # maximum between two close minima (it happens at kinks), both are found; the side
        # the envelope rises into closes at the first step.
        mid = X[kk, i]
        both = np.concatenate([kk, kk])
        x, value = self._refine(rows[both], q4[both], sigma[both], seeds[both],
                                np.concatenate([mid, mid]), np.concatenate([lo, mid]),
                                np.concatenate([mid, hi]))  # fmt: skip
        self._update(p[both], c[both], x, self._total(value, const[both]))

    def _cells(self, p, c, X, Q, cell, const, rows, q4, sigma, seeds) -> None:
        """L∞: refine every feasible cell whose lower bound is below its pose's best. The
        points include every joint's stationary α, so each cell's envelope is quasiconvex
        and bounded below by the joints' ranges at its ends (seed_distance.linf_samples)."""
        a, b = Q[..., :-1], Q[..., 1:]
        s = seeds[..., None]
        gap = np.maximum(np.maximum(np.minimum(a, b) - s, s - np.maximum(a, b)), 0.0)
        gap *= self.w[:, None]
        gap[:, 3] = 0.0
        for j in self.wide:
            gap[:, j] = 0.0
        bound = np.where(cell, gap.max(axis=1), np.inf)
        bound = self._total(bound, const[:, None])
        kk, i = np.nonzero(bound < self.best_total[p][:, None])
        if kk.size == 0:
            return
        lo, hi = X[kk, i], X[kk, i + 1]
        x, value = self._refine(rows[kk], q4[kk], sigma[kk], seeds[kk], 0.5 * (lo + hi), lo, hi)
        self._update(p[kk], c[kk], x, self._total(value, const[kk]))

    def _update(self, p, c, alpha, total) -> None:
        """Keep, per pose, the smallest total among the given (pose, config, α) candidates."""
        order = np.lexsort((total, p))
        p, c, alpha, total = p[order], c[order], alpha[order], total[order]
        first = np.ones(p.size, dtype=bool)
        first[1:] = p[1:] != p[:-1]
        p, c, alpha, total = p[first], c[first], alpha[first], total[first]
        better = total < self.best_total[p]
        self.best_total[p[better]] = total[better]
        self.best_alpha[p[better]] = alpha[better]
        self.best_cfg[p[better]] = c[better]

    def _points(self, rows, p, free) -> np.ndarray:
        """Uniform grid merged with every limit root (and free-arc end), sorted: (K, P)."""
        K = rows.shape[0]
        grid = GRID if self.m.kind == "l2" else LINF_GRID
        parts = [np.broadcast_to(np.linspace(-PI, PI, grid + 1), (K, grid + 1))]
        # The L∞ cells need only the cuts (C's extremes among them); the L2 brackets also
        # samples packed around the shoulder's and the wrist's singular α.
        cluster = _sd.CLUSTER if self.m.kind == "l2" else _sd.CLUSTER[:1]
        for jj in (0, 1):
            a, b = rows[:, 8 + jj, 0], rows[:, 8 + jj, 1]
            peak = np.arctan2(a, b)
            parts.append((peak[:, None] + cluster[None, :] + PI) % TWO_PI - PI)
            parts.append(((peak + TWO_PI) % TWO_PI - PI)[:, None])  # C's minimum
        # Every sinusoid whose roots are cuts, stacked (K, R, 3) for one call: each tangent
        # joint's stationary α (see seed_distance), and where a joint reaches a limit.
        num, den = rows[:, 0:8:2], rows[:, 1:8:2]  # (K, 4, 3)
        na, nb, nc = num[..., 0], num[..., 1], num[..., 2]
        da, db, dc = den[..., 0], den[..., 1], den[..., 2]
        sines = [np.stack([nc * db - dc * nb, dc * na - nc * da, db * na - nb * da], axis=-1)]
        tangent, cosine = self.limit_cuts
        if tangent[0]:
            sel, ct, st = tangent
            sines.append(
                (num[:, sel, None, :] * ct[:, :, None] - den[:, sel, None, :] * st[:, :, None])
                .reshape(K, -1, 3)
            )  # fmt: skip
        if cosine[0]:
            sel, shift = cosine
            sines.append((rows[:, 8 + np.array(sel), None, :] - shift).reshape(K, -1, 3))
        parts.append(_bf.roots(np.concatenate(sines, axis=1)).reshape(K, -1))
        for j in (j for j in self.wide if j != 3):  # where the nearest winding changes
            theta = (self.seeds[p, j] + TWO_PI) % TWO_PI - PI  # s + π, wrapped
            ct, st = np.cos(theta)[:, None], np.sin(theta)[:, None]
            if j in (1, 5):
                arg = rows[:, 8 + (1, 5).index(j)]
                parts.append(_bf.roots(arg - np.stack([0 * ct[:, 0], 0 * ct[:, 0], ct[:, 0]], -1)))
            else:
                jj = (0, 2, 4, 6).index(j)
                parts.append(_bf.roots(rows[:, 2 * jj] * ct - rows[:, 2 * jj + 1] * st))
        if free is not None:
            ends = [sorted({e for iv in free[i].intervals for e in iv}) for i in p.tolist()]
            width = max((len(e) for e in ends), default=0)
            extra = np.full((K, width), -PI)
            for kk, e in enumerate(ends):
                extra[kk, : len(e)] = e
            parts.append(extra)
        # Sorted, the missing roots (NaN) come last: the columns only they fill are dropped,
        # and the rest repeat π (empty cells).
        X = np.sort(np.concatenate(parts, axis=-1), axis=-1)
        X = X[:, : int((~np.isnan(X)).sum(axis=1).max())]
        return np.where(np.isnan(X), PI, X)

    # -------------------------------------------------------- refinement

    def _pieces(self, rows, q4, sigma, seeds, x):
        """Pieces (K, J) with first and second α-derivatives at x (K,), as components()."""
        s, c = np.sin(x)[:, None], np.cos(x)[:, None]
        a, b, k0 = rows[..., 0], rows[..., 1], rows[..., 2]
        v = a * s + b * c + k0
        v1 = a * c - b * s
        v2 = k0 - v
        n_, d_ = v[:, 0:8:2], v[:, 1:8:2]
        n1, d1, n2, d2 = v1[:, 0:8:2], v1[:, 1:8:2], v2[:, 0:8:2], v2[:, 1:8:2]
        K = x.size
        q = np.empty((K, 7))
        dq = np.empty((K, 7))
        ddq = np.empty((K, 7))
        with np.errstate(divide="ignore", invalid="ignore"):
            rr = n_ * n_ + d_ * d_
            num = n1 * d_ - n_ * d1
            q[:, 0::2] = np.arctan2(n_, d_)
            dq[:, 0::2] = num / rr
            ddq[:, 0::2] = ((n2 * d_ - n_ * d2) * rr - 2.0 * num * (n_ * n1 + d_ * d1)) / (rr * rr)
            C = np.maximum(np.minimum(v[:, 8:], 1.0), -1.0)  # np.clip costs more
            C1, C2 = v1[:, 8:], v2[:, 8:]
            S2 = 1.0 - C * C
            root = np.sqrt(S2)
            q[:, 1::4] = sigma * np.arccos(C)
            dq[:, 1::4] = -sigma * C1 / root
            ddq[:, 1::4] = -sigma * (C2 * S2 + C * C1 * C1) / (S2 * root)
        q[:, 3] = q4
        D = self.offsets(q[..., None], seeds)[..., 0]
        w = self.w[MOVING]
        D, dq, ddq = D[:, MOVING], dq[:, MOVING], ddq[:, MOVING]
        if self.m.kind == "l2":
            ww = w * w
            F = (ww * D * D).sum(axis=1)
            F1 = (2.0 * ww * D * dq).sum(axis=1)
            F2 = (2.0 * ww * (dq * dq + D * ddq)).sum(axis=1)
            return F[:, None], F1[:, None], F2[:, None]
        sign = np.where(D < 0.0, -1.0, 1.0)
        return w * np.abs(D), sign * w * dq, sign * w * ddq

    def _slopes(self, rows, q4, sigma, seeds, x):
        """The envelope's value and one-sided slopes at x (K,)."""
        g, g1, g2 = self._pieces(rows, q4, sigma, seeds, x)
        top = g.argmax(axis=1)
        value = g[np.arange(x.size), top]
        with np.errstate(invalid="ignore"):
            tie = g >= (value - 1e-13 * (1.0 + value))[:, None]
            slope_l = np.where(tie, g1, np.inf).min(axis=1)
            slope_r = np.where(tie, g1, -np.inf).max(axis=1)
        return g, g1, g2, top, value, slope_l, slope_r

    def _refine(self, rows, q4, sigma, seeds, x, lo, hi):
        """Safeguarded Newton on the envelope's slope sign in [lo, hi], for K brackets.

        The slopes at both bracket ends are taken first, for the fallback step: regula falsi
        on the slope, alternating with bisection.
        """
        K = x.size
        best_x, best_v = x.copy(), np.full(K, np.inf)
        if K <= PLAIN_BRACKETS:
            for k in range(K):
                best_x[k], best_v[k] = self._finish(
                    rows[k], q4[k], sigma[k], seeds[k], x[k], lo[k], hi[k]
                )
            return best_x, best_v
        _, _, _, _, _, _, sl_lo = self._slopes(rows, q4, sigma, seeds, lo)
        _, _, _, _, _, sl_hi, _ = self._slopes(rows, q4, sigma, seeds, hi)
        active = np.ones(K, dtype=bool)
        step_prev = hi - lo
        for it in range(ITERATIONS):
            sub = np.flatnonzero(active)
            g, g1, g2, top, value, slope_l, slope_r = self._slopes(
                rows[sub], q4[sub], sigma[sub], seeds[sub], x[sub]
            )
            j = np.arange(sub.size)
            xs = x[sub]
            improve = value < best_v[sub]
            best_x[sub[improve]], best_v[sub[improve]] = xs[improve], value[improve]
            done = ((slope_l <= 0.0) & (slope_r >= 0.0)) | np.isnan(value)
            right = ~done & (slope_r < 0.0)
            left = ~done & (slope_l > 0.0)
            lo_s = np.where(right, xs, lo[sub])
            hi_s = np.where(left, xs, hi[sub])
            a_s = np.where(right, slope_r, sl_lo[sub])
            b_s = np.where(left, slope_l, sl_hi[sub])
            lo[sub], hi[sub], sl_lo[sub], sl_hi[sub] = lo_s, hi_s, a_s, b_s
            done |= (hi_s - lo_s <= ALPHA_TOL) | (step_prev[sub] <= 0.1 * ALPHA_TOL)
            t1, t2 = g1[j, top], g2[j, top]
            with np.errstate(divide="ignore", invalid="ignore"):
                options = np.where((t2 > 0.0) & np.isfinite(t2), -t1 / t2, np.nan)[:, None]
                if g.shape[1] > 1:
                    cross = (g - value[:, None]) / (t1[:, None] - g1)
                    rising = (g1 * t1[:, None] < 0.0) & (np.arange(g.shape[1]) != top[:, None])
                    options = np.concatenate([options, np.where(rising, cross, np.nan)], axis=1)
                descent = options * t1[:, None] <= 0.0
                options = np.where(descent & np.isfinite(options), np.abs(options), np.inf)
                falsi = lo_s - a_s * (hi_s - lo_s) / (b_s - a_s)
            size = options.min(axis=1)
            target = xs - np.sign(t1) * size
            bad = ~np.isfinite(target) | ~(target > lo_s) | ~(target < hi_s)
            bad |= size > step_prev[sub]
            fallback = 0.5 * (lo_s + hi_s)
            if it % 2 == 0:
                ok = np.isfinite(falsi) & (falsi > lo_s) & (falsi < hi_s)
                fallback = np.where(ok, falsi, fallback)
            target = np.where(bad, fallback, target)
            step_prev[sub] = np.abs(target - xs)
            x[sub] = np.where(done, xs, target)
            active[sub[done]] = False
            if not active.any():
                break
        # The few brackets still open (bisecting towards a kink or a jump) finish in plain
        # floats, where one evaluation costs less than one vectorised iteration's overhead.
        for k in np.flatnonzero(active).tolist():
            x_k, v_k = self._finish(rows[k], q4[k], sigma[k], seeds[k], x[k], lo[k], hi[k])
            if v_k < best_v[k]:
                best_x[k], best_v[k] = x_k, v_k
        return best_x, best_v

    def _finish(self, rows, q4, sigma, seed, x, lo, hi) -> tuple[float, float]:
        """Refine one bracket with the single-pose routine (resolver.model.nearest)."""
        r = rows.tolist()
        fn = _sd.Sinusoids(
            tangent=tuple((tuple(r[2 * i]), tuple(r[2 * i + 1])) for i in range(4)),
            cosine=((tuple(r[8]), float(sigma[0])), (tuple(r[9]), float(sigma[1]))),
            q4=float(q4),
        )
        m = _sd.Metric(tuple(seed.tolist()), self.m.weights, self.m.kind, self.m.wide,
                       self.m.lo, self.m.hi)  # fmt: skip
        x = float(x)
        value, left, right, pieces = _sd.components(m, fn, x)
        if left <= 0.0 <= right:
            return x, value
        return bracketed(m, fn, float(lo), float(hi), x, value, left, right, pieces)

    def result(self):
        """(q (n, 7), α (n,), config index (n,), distance (n,)); inf distance when none."""
        n = self.n
        found = np.isfinite(self.best_total)
        alpha = np.where(found, self.best_alpha, 0.0)
        cfg = self.best_cfg
        rows = self.rows[np.arange(n), cfg]
        q4 = self.q4[np.arange(n), cfg]
        Q = _bf.joints(_bf.sinusoids(rows, alpha[:, None]), q4, self.sigma[cfg])[..., 0]
        D = self.offsets(Q[..., None], self.seeds)[..., 0]
        Q = np.where(Q <= -PI, Q + TWO_PI, Q)
        for j in self.wide:  # the winding the distance was measured to, not wrapped
            Q[:, j] = self.seeds[:, j] + D[:, j]
        W = np.abs(D) * self.w
        dist = W.max(axis=1) if self.m.kind == "linf" else np.sqrt((W * W).sum(axis=1))
        index = np.array([c.index for c in self.configs])[cfg]
        dist = np.where(found, dist, np.inf)
        return Q, np.where(found, alpha, np.nan), np.where(found, index, -1), dist
