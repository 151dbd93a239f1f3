"""Independent checks shared by the trajectory, QP and tracker tests.

Nothing here calls resolver's kinematics, distances or optimiser to decide a check:

- poses and link points come from the product-of-exponentials FK in ``conftest``;
- clearances are closed forms written here (point-segment and segment-segment distances for
  spheres and capsules, and a 1-D convex search of the signed point-box distance for boxes);
- the optimality reference is a dense dynamic program over an α grid, refined around its own
  path (never around resolve's).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from conftest import poe_fk, poe_points, reference_circle, wrap

import resolver as rs
from resolver.tools.bench import line_path

_IIWA = rs.Arm.iiwa14()


def iiwa_with_limits(name: str, lower, upper) -> rs.Arm:
    """The iiwa 14 geometry and speeds with other joint limits (rad), default collision model."""
    return rs.Arm(
        d_bs=_IIWA.d_bs,
        d_se=_IIWA.d_se,
        d_ew=_IIWA.d_ew,
        d_wf=_IIWA.d_wf,
        signs=_IIWA.signs,
        lower=lower,
        upper=upper,
        velocity=_IIWA.velocity,
        name=name,
    )


def narrow_wrist_arm() -> rs.Arm:
    """|q6| ≤ 30°, everything else free: one narrow feasible arc per pose."""
    limits = np.array([2 * math.pi] * 5 + [math.radians(30), 2 * math.pi])
    return iiwa_with_limits("narrow wrist", -limits, limits)


TOL = 1e-9
"""Tolerance of every exact check (m, rad, rad/s)."""


# ---------------------------------------------------------------- paths


def blind_line(count: int, duration: float):
    """The bench's straight line with a turning hand (``count`` waypoints over ``duration``
    s) and its obstacle-blind resolution in configuration 0: (arm, poses, times, result)."""
    arm = rs.Arm.iiwa14()
    poses, times = line_path(arm, count, duration)
    blind = rs.resolve(arm, poses, times, config=0)
    assert blind.ok, blind.report
    return arm, poses, times, blind


def frame(h, x_hint=(1.0, 0.0, 0.0)) -> np.ndarray:
    """A rotation whose z axis is the unit vector h, x axis as close to ``x_hint`` as it can be."""
    h = np.asarray(h, dtype=float)
    h = h / np.linalg.norm(h)
    x = np.asarray(x_hint, dtype=float)
    if abs(x @ h) > 0.99 * np.linalg.norm(x):
        x = np.eye(3)[int(np.argmin(np.abs(h)))]
    x = x - (x @ h) * h
    x /= np.linalg.norm(x)
    return np.stack([x, np.cross(h, x), h], axis=1)


def wrist_pose(arm: rs.Arm, W, h, x_hint=(1.0, 0.0, 0.0)) -> np.ndarray:
    """The TCP pose (no tool) whose wrist centre is W and whose hand points along h."""
    assert arm.tool is None
    R = frame(h, x_hint)
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = np.asarray(W, dtype=float) + arm.d_wf * R[:, 2]
    return T


def shoulder_wrist(arm: rs.Arm, poses: np.ndarray):
    """Per pose, straight from the design's formulas: S, W, n (N, 3), a (N,), R (N,)."""
    F = np.asarray(poses, dtype=float)
    if arm.tool is not None:
        F = F @ np.linalg.inv(np.asarray(arm.tool))
    S = np.array([0.0, 0.0, arm.d_bs])
    W = F[:, :3, 3] - arm.d_wf * F[:, :3, 2]
    x = W - S
    L = np.linalg.norm(x, axis=1)
    n = x / L[:, None]
    a = (arm.d_se**2 - arm.d_ew**2 + L**2) / (2.0 * L)
    R = np.sqrt(np.maximum(arm.d_se**2 - a**2, 0.0))
    return np.broadcast_to(S, W.shape), W, n, a, R


def elbow_on_circle(arm: rs.Arm, poses: np.ndarray, e1: np.ndarray, alpha) -> np.ndarray:
    """E(α) = M + R (cos α e1 + sin α e2), e2 = n × e1, per pose (N, 3)."""
    S, _, n, a, R = shoulder_wrist(arm, poses)
    e2 = np.cross(n, e1)
    alpha = np.asarray(alpha, dtype=float)
    return (
        S
        + a[:, None] * n
        + R[:, None] * (np.cos(alpha)[:, None] * e1 + np.sin(alpha)[:, None] * e2)
    )


def alpha_of_q(arm: rs.Arm, q: np.ndarray, e1: np.ndarray) -> np.ndarray:
    """α of joint values (N, 7), measured from the elbow of the independent FK in basis e1."""
    S, E, W = poe_points(arm, np.atleast_2d(q))
    x = W - S
    L = np.linalg.norm(x, axis=1)
    n = x / L[:, None]
    a = (arm.d_se**2 - arm.d_ew**2 + L**2) / (2.0 * L)
    d = E - (S + a[:, None] * n)
    e2 = np.cross(n, e1)
    return np.arctan2((d * e2).sum(1), (d * e1).sum(1))


def highest_elbow_alpha(arm: rs.Arm, poses: np.ndarray, e1: np.ndarray) -> np.ndarray:
    """The α maximising the elbow's height on each circle: atan2(e2_z, e1_z)."""
    _, _, n, _, _ = shoulder_wrist(arm, poses)
    e2 = np.cross(n, e1)
    return np.arctan2(e2[:, 2], e1[:, 2])


def nearest_in_arcs(arcs: rs.ArcSet, alpha: float) -> float:
    """The α of ``arcs`` nearest to ``alpha`` along the circle, from the arcs' ends alone."""
    if arcs.is_full:
        return float(alpha)
    best, best_gap = math.nan, math.inf
    for lo, hi in arcs.arcs:
        width = (hi - lo) % (2 * math.pi)
        if (alpha - lo) % (2 * math.pi) <= width:
            return float(alpha)
        for end in (lo, hi):
            gap = abs(float(wrap(alpha - end)))
            if gap < best_gap:
                best, best_gap = end, gap
    return float(best)


def wrist_bend(arm: rs.Arm, poses: np.ndarray, elbows: np.ndarray) -> np.ndarray:
    """|q6| from geometry: the angle between the forearm (E→W) and the hand's z axis."""
    _, W, _, _, _ = shoulder_wrist(arm, poses)
    f = W - elbows
    f /= np.linalg.norm(f, axis=1)[:, None]
    F = np.asarray(poses, dtype=float)
    if arm.tool is not None:
        F = F @ np.linalg.inv(np.asarray(arm.tool))
    return np.arccos(np.clip((f * F[:, :3, 2]).sum(1), -1.0, 1.0))


# ---------------------------------------------------------------- distances


def point_segment(p, a, b) -> np.ndarray:
    """Distance from points p (N, 3) to segments a-b (N, 3)."""
    ab = b - a
    den = (ab * ab).sum(-1)
    t = np.where(den > 0, ((p - a) * ab).sum(-1) / np.where(den > 0, den, 1.0), 0.0)
    t = np.clip(t, 0.0, 1.0)
    return np.linalg.norm(a + t[..., None] * ab - p, axis=-1)


def segment_segment(a0, a1, b0, b1) -> np.ndarray:
    """Distance between segments (N, 3): the minimum of a convex quadratic on the unit square
    is at its interior stationary point or on an edge, and each edge is a point-segment case."""
    a0, a1, b0, b1 = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (a0, a1, b0, b1)))
    edges = np.stack(
        [
            point_segment(a0, b0, b1),
            point_segment(a1, b0, b1),
            point_segment(b0, a0, a1),
            point_segment(b1, a0, a1),
        ]
    )
    best = edges.min(axis=0)
    u, v, w = a1 - a0, b1 - b0, a0 - b0
    A, B, C = (u * u).sum(-1), (u * v).sum(-1), (v * v).sum(-1)
    D, E = (u * w).sum(-1), (v * w).sum(-1)
    det = A * C - B * B
    ok = det > 1e-14 * np.maximum(A * C, 1e-300)
    safe = np.where(ok, det, 1.0)
    s = (B * E - C * D) / safe
    t = (A * E - B * D) / safe
    inside = ok & (s > 0) & (s < 1) & (t > 0) & (t < 1)
    gap = np.linalg.norm(w + s[..., None] * u - t[..., None] * v, axis=-1)
    return np.where(inside, np.minimum(best, gap), best)


def point_box_signed(p, half, pose) -> np.ndarray:
    """Signed distance from points p (..., 3) to the box of half extents ``half`` at ``pose``."""
    local = (p - pose[:3, 3]) @ pose[:3, :3]
    d = np.abs(local) - half
    outside = np.linalg.norm(np.maximum(d, 0.0), axis=-1)
    inside = np.minimum(d.max(axis=-1), 0.0)
    return outside + inside


def segment_box_signed(p0, p1, half, pose, iterations: int = 200) -> np.ndarray:
    """min over t ∈ [0, 1] of the signed point-box distance along segments p0-p1 (N, 3).

    The signed distance to a convex set is convex, so along a segment it is a convex function
    of t and a ternary search finds its minimum value.
    """
    lo = np.zeros(len(p0))
    hi = np.ones(len(p0))
    d = p1 - p0

    def f(t):
        return point_box_signed(p0 + t[:, None] * d, half, pose)

    for _ in range(iterations):
        m1 = lo + (hi - lo) / 3.0
        m2 = hi - (hi - lo) / 3.0
        left = f(m1) <= f(m2)
        hi = np.where(left, m2, hi)
        lo = np.where(left, lo, m1)
    ends = np.minimum(f(np.zeros(len(p0))), f(np.ones(len(p0))))
    return np.minimum(f(0.5 * (lo + hi)), ends)


@dataclass(frozen=True)
class Solid:
    """An obstacle described by the test itself: 'sphere' (radius, centre), 'capsule' (radius,
    axis end points) or 'box' (half extents, pose)."""

    kind: str
    name: str
    radius: float = 0.0
    p0: tuple = (0.0, 0.0, 0.0)
    p1: tuple = (0.0, 0.0, 0.0)
    half: tuple = (0.0, 0.0, 0.0)
    pose: tuple = ()

    def to_resolver(self) -> rs.Obstacle:
        if self.kind == "sphere":
            return rs.Sphere(self.radius, np.array(self.p0), name=self.name)
        if self.kind == "capsule":
            a, b = np.array(self.p0), np.array(self.p1)
            axis = b - a
            pose = np.eye(4)
            pose[:3, :3] = frame(axis)
            pose[:3, 3] = 0.5 * (a + b)
            return rs.Capsule(self.radius, float(np.linalg.norm(axis)), pose, name=self.name)
        if self.kind == "box":
            return rs.Box(2.0 * np.array(self.half), np.array(self.pose), name=self.name)
        raise ValueError(self.kind)

    def distance(self, p0, p1) -> np.ndarray:
        """Signed distance from segments p0-p1 (N, 3) to the solid."""
        if self.kind == "sphere":
            return point_segment(np.asarray(self.p0), p0, p1) - self.radius
        if self.kind == "capsule":
            return segment_segment(p0, p1, np.asarray(self.p0), np.asarray(self.p1)) - self.radius
        return segment_box_signed(p0, p1, np.asarray(self.half), np.asarray(self.pose))


def box(name: str, center, size) -> Solid:
    pose = np.eye(4)
    pose[:3, 3] = center
    return Solid("box", name, half=tuple(0.5 * np.asarray(size, dtype=float)), pose=pose.tolist())


def link_segments(arm: rs.Arm, q: np.ndarray) -> list[tuple[str, np.ndarray, np.ndarray, float]]:
    """The arm's capsules from the independent FK: base, upper arm, forearm, hand, tool."""
    Q = np.atleast_2d(q)
    S, E, W = poe_points(arm, Q)
    F = poe_fk(arm, Q)
    if arm.tool is not None:
        F = F @ np.linalg.inv(np.asarray(arm.tool))
    model = arm.collision
    links = [
        ("base", np.zeros_like(S), S, model.base),
        ("upper_arm", S, E, model.upper_arm),
        ("forearm", E, W, model.forearm),
        ("hand", W, F[:, :3, 3], model.hand),
    ]
    for t in model.tool:
        p0 = F[:, :3, 3] + F[:, :3, :3] @ np.array(t.p0)
        p1 = F[:, :3, 3] + F[:, :3, :3] @ np.array(t.p1)
        links.append((t.name, p0, p1, t.radius))
    return links


def clearance(arm: rs.Arm, q: np.ndarray, solids) -> np.ndarray:
    """Minimum signed clearance (N,) of the arm's capsules to the solids."""
    assert not arm.collision.self_collision
    best = np.full(len(np.atleast_2d(q)), np.inf)
    for _, p0, p1, radius in link_segments(arm, q):
        for solid in solids:
            best = np.minimum(best, solid.distance(p0, p1) - radius)
    return best


# ---------------------------------------------------------------- the exact check


def check_trajectory(
    arm: rs.Arm,
    res: rs.Resolution,
    poses: np.ndarray,
    times: np.ndarray,
    solids=None,
    margin: float = 0.02,
) -> None:
    """Everything an ok Resolution promises, checked from the joint values alone."""
    assert res.ok, res.report
    assert res.status is rs.Status.SOLVED
    N = len(poses)
    q = np.asarray(res.q)
    assert q.shape == (N, 7)
    assert np.isfinite(q).all()
    np.testing.assert_array_equal(res.t, times)
    # FK closure with the independent forward kinematics.
    fk = float(np.abs(poe_fk(arm, q) - poses).max())
    assert fk <= TOL, f"FK closure {fk:.3g}"
    # Position limits.
    low = float(np.max(arm.lower - q))
    high = float(np.max(q - arm.upper))
    assert low <= TOL and high <= TOL, f"position limits broken by {max(low, high):.3g} rad"
    # Velocity limits by finite differences over the given times.
    speed = np.abs(np.diff(q, axis=0)) / np.diff(times)[:, None]
    excess = float(np.max(speed - arm.velocity))
    assert excess <= TOL, f"velocity limit broken by {excess:.3g} rad/s"
    # One configuration throughout, and the one reported.
    signed = q[:, [1, 3, 5]]
    for j, expected in enumerate((res.config.shoulder, res.config.elbow, res.config.wrist)):
        values = signed[:, j]
        significant = values[np.abs(values) >= 1e-9]
        assert (np.sign(significant) == expected).all(), (
            f"joint {2 * j + 2} changes sign along the path"
        )
    # α and elbows agree with the geometry of the joint values.
    e1 = res.feasibility.e1
    np.testing.assert_allclose(np.linalg.norm(e1, axis=1), 1.0, atol=1e-12)
    _, _, n, _, _ = shoulder_wrist(arm, poses)
    assert np.abs((e1 * n).sum(1)).max() <= 1e-12
    start = reference_circle(arm, poses[0])["e1"]
    assert np.abs(e1 - transported_references(arm, poses, start)).max() <= 1e-9
    alpha_error = float(np.abs(wrap(alpha_of_q(arm, q, e1) - res.alpha)).max())
    assert alpha_error <= 1e-8, f"alpha differs from the elbow's by {alpha_error:.3g} rad"
    assert np.abs(poe_points(arm, q)[1] - res.elbow).max() <= TOL
    if solids:
        d = clearance(arm, q, solids)
        assert d.min() >= margin - TOL, f"clearance {d.min():.6g} m < margin {margin} m"
        np.testing.assert_allclose(res.clearance, d, atol=1e-6)


# ---------------------------------------------------------------- optimality by DP


@dataclass(frozen=True)
class DPResult:
    alpha: np.ndarray
    q: np.ndarray
    cost: float
    stages: int


def _dp_once(qs, alphas, dt, cm, cp, s, w, eps, lam, targets, vmax):
    """Exact minimum over the product grid. qs[k]: (G_k, 7), alphas[k]: (G_k,)."""
    N = len(qs)
    s4 = s**4

    def diffs(k):  # D[j, l, m] = q_{k+1}[l, m] - q_k[j, m]
        return qs[k + 1][None, :, :] - qs[k][:, None, :]

    def step_cost(k, D):  # ε-velocity term of step k, and feasibility of the pair
        vel = eps * s * s * ((D / dt[k]) ** 2 * w).sum(-1)
        bad = (np.abs(D) > vmax * dt[k]).any(-1)
        return np.where(bad, np.inf, vel)

    pref = [lam * (alphas[k] - targets[k]) ** 2 for k in range(N)]
    D_prev = diffs(0)
    V = pref[0][:, None] + pref[1][None, :] + step_cost(0, D_prev)
    back = []
    for k in range(1, N - 1):
        D = diffs(k)
        sq_prev = (D_prev**2 * w).sum(-1)  # (i, j)
        sq = (D**2 * w).sum(-1)  # (j, l)
        cross = np.matmul(D_prev.transpose(1, 0, 2), (D * w).transpose(0, 2, 1))  # (j, i, l)
        acc = s4 * (
            cp[k - 1] ** 2 * sq[:, None, :]
            + cm[k - 1] ** 2 * sq_prev.T[:, :, None]
            - 2.0 * cp[k - 1] * cm[k - 1] * cross
        )
        total = V.T[:, :, None] + acc  # (j, i, l)
        arg = np.argmin(total, axis=1)  # (j, l)
        best = np.take_along_axis(total, arg[:, None, :], axis=1)[:, 0, :]
        V = best + step_cost(k, D) + pref[k + 1][None, :]
        back.append(arg)
        D_prev = D
    last = np.unravel_index(int(np.argmin(V)), V.shape)
    index = [0] * N
    index[N - 2], index[N - 1] = int(last[0]), int(last[1])
    for k in range(N - 3, -1, -1):
        index[k] = int(back[k][index[k + 1], index[k + 2]])
    alpha = np.array([alphas[k][index[k]] for k in range(N)])
    return alpha, float(V.min())


def dp_optimum(
    functions,
    cost,
    lo: np.ndarray,
    hi: np.ndarray,
    velocity: np.ndarray,
    coarse: int = 81,
    fine: int = 25,
    max_stages: int = 80,
) -> DPResult:
    """The cheapest α path on a grid within [lo_k, hi_k], subject to the velocity limits.

    Stage 0 covers each interval with ``coarse`` points. Each later stage puts ``fine`` points
    in a box of ±4 previous spacings around the DP's own path (always containing it), and
    shrinks the box only when the path stays off the box's inner edges. Joint values come from
    ``functions.q`` at the grid points; the DP's path is verified independently by the caller.
    """
    N = lo.size
    dt = np.diff(cost.times)
    span = dt[:-1] + dt[1:]
    cm = 2.0 / (span * dt[:-1])
    cp = 2.0 / (span * dt[1:])
    s = float(np.mean(dt))
    w = np.asarray(cost.w, dtype=float)
    lam = cost.lam
    targets = np.zeros(N) if cost.targets is None else np.asarray(cost.targets)

    def grid_q(alphas):
        G = max(a.size for a in alphas)
        padded = np.stack([np.resize(a, G) for a in alphas], axis=1)  # (G, N)
        Q = np.stack([functions.q(padded[g]) for g in range(G)], axis=1)  # (N, G, 7)
        return [Q[k, : alphas[k].size] for k in range(N)]

    alphas = [np.linspace(lo[k], hi[k], coarse) for k in range(N)]
    path, value = _dp_once(grid_q(alphas), alphas, dt, cm, cp, s, w, cost.eps, lam, targets,
                           velocity)  # fmt: skip
    half = 4.0 * (hi - lo) / (coarse - 1)
    stages = 1
    offsets = np.linspace(-1.0, 1.0, fine)
    while stages < max_stages and half.max() > 1e-9:
        alphas = [np.clip(path[k] + half[k] * offsets, lo[k], hi[k]) for k in range(N)]
        new_path, value = _dp_once(
            grid_q(alphas), alphas, dt, cm, cp, s, w, cost.eps, lam, targets, velocity
        )
        stages += 1
        moved = np.abs(new_path - path)
        at_edge = (moved >= 0.999 * half) & (new_path > lo + 1e-15) & (new_path < hi - 1e-15)
        path = new_path
        # A path that ran into the box's edge may want to go farther: widen; else zoom in.
        half = np.minimum(2.0 * half, hi - lo) if at_edge.any() else 0.25 * half
    q = functions.q(path)
    return DPResult(path, q, value, stages)


def transported_references(arm: rs.Arm, poses: np.ndarray, e1_start) -> np.ndarray:
    """e1 carried along the poses' shoulder-wrist axes, each step the rotation about n_k × n_k+1
    by the angle between them (scipy's rotation vectors, not resolver's Rodrigues)."""
    from scipy.spatial.transform import Rotation

    _, _, n, _, _ = shoulder_wrist(arm, poses)
    out = np.empty_like(n)
    e = np.asarray(e1_start, dtype=float)
    e = e - (e @ n[0]) * n[0]
    out[0] = e / np.linalg.norm(e)
    for k in range(1, len(n)):
        axis = np.cross(n[k - 1], n[k])
        s = np.linalg.norm(axis)
        angle = math.atan2(s, float(n[k - 1] @ n[k]))
        e = out[k - 1]
        if s > 0:
            e = Rotation.from_rotvec(axis / s * angle).apply(e)
        e = e - (e @ n[k]) * n[k]
        out[k] = e / np.linalg.norm(e)
    return out
