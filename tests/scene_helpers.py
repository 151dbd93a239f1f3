"""Independent reference distances, arm capsules and random scenes for the obstacle tests.

Nothing here calls resolver.distance or resolver.scene's distance code:

- point–segment by projection;
- segment–segment by solving the 2×2 normal equations for the interior critical point and
  taking the best of it and the four end-point cases;
- segment–box, segment–cylinder and segment–convex-set separated distances by a 1-D convex
  minimisation (coarse grid, then golden section) of the point-to-solid distance along the
  segment;
- whether a segment meets a box by slab clipping (Liang–Barsky), and the penetration depth of a
  segment in a box by a separating-axis computation;
- the arm's capsules from the design document's circle formulas (conftest.reference_circle).

Obstacles are described by plain "specs" (tuples) from which both the resolver obstacle and the
reference distance are built.
"""

from __future__ import annotations

import math

import numpy as np
from conftest import custom_arm, flange_of, reference_circle
from scipy.spatial.transform import Rotation

import resolver as rs

GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0


def dot(a, b):
    return np.einsum("...i,...i->...", a, b)


def norm(a):
    return np.sqrt(dot(a, a))


def unit(v):
    return v / np.linalg.norm(v)


def rigid(R, p) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = p
    return T


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    return Rotation.random(random_state=int(rng.integers(2**31))).as_matrix()


def random_unit(rng: np.random.Generator, n: int) -> np.ndarray:
    v = rng.normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


# ---------------------------------------------------------------- point and segment


def ref_point_segment(p0, p1, c):
    """Distance from points c to segments p0-p1 by orthogonal projection: (dist, t, foot)."""
    p0, p1, c = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (p0, p1, c)))
    d = p1 - p0
    dd = dot(d, d)
    t = np.where(dd > 0.0, dot(c - p0, d) / np.where(dd > 0.0, dd, 1.0), 0.0)
    t = np.clip(t, 0.0, 1.0)
    foot = p0 + t[..., None] * d
    return norm(c - foot), t, foot


def ref_segment_segment(p0, p1, q0, q1):
    """Closest points of segment pairs: the interior solution of the normal equations (when it
    lies inside both segments) and the four end-point cases, best of five.

    Returns (dist, point_on_p, point_on_q).
    """
    p0, p1, q0, q1 = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (p0, p1, q0, q1)))
    u, v, w = p1 - p0, q1 - q0, p0 - q0
    a, b, c = dot(u, u), dot(u, v), dot(v, v)
    d, e = dot(u, w), dot(v, w)
    # Normal equations of |w + s u − t v|²: a s − b t = −d, b s − c t = −e.
    M = np.stack([np.stack([a, -b], -1), np.stack([b, -c], -1)], -2)
    rhs = np.stack([-d, -e], -1)
    det = b * b - a * c
    regular = np.abs(det) > 1e-12 * np.maximum(a * c, 1e-300)
    M = np.where(regular[..., None, None], M, np.eye(2))
    st = np.linalg.solve(M, rhs[..., None])[..., 0]
    s_int, t_int = st[..., 0], st[..., 1]
    inside = regular & (s_int >= 0.0) & (s_int <= 1.0) & (t_int >= 0.0) & (t_int <= 1.0)
    s_int = np.where(inside, s_int, 0.0)
    t_int = np.where(inside, t_int, 0.0)
    cands_p = [p0 + s_int[..., None] * u]
    cands_q = [q0 + t_int[..., None] * v]
    dists = [np.where(inside, norm(cands_p[0] - cands_q[0]), np.inf)]
    for point, a0, a1, point_on_p in ((p0, q0, q1, True), (p1, q0, q1, True)):
        dist, _, foot = ref_point_segment(a0, a1, point)
        dists.append(dist)
        cands_p.append(point if point_on_p else foot)
        cands_q.append(foot)
    for point in (q0, q1):
        dist, _, foot = ref_point_segment(p0, p1, point)
        dists.append(dist)
        cands_p.append(foot)
        cands_q.append(point)
    D = np.stack(dists, -1)
    k = np.argmin(D, axis=-1)
    P = np.stack(cands_p, -2)
    Q = np.stack(cands_q, -2)
    idx = k[..., None, None]
    return (
        np.take_along_axis(D, k[..., None], -1)[..., 0],
        np.take_along_axis(P, np.broadcast_to(idx, (*k.shape, 1, 3)), -2)[..., 0, :],
        np.take_along_axis(Q, np.broadcast_to(idx, (*k.shape, 1, 3)), -2)[..., 0, :],
    )


# ---------------------------------------------------------------- convex line search


def line_minimum(f, p0, p1, grid: int = 9, iterations: int = 64):
    """min over t in [0, 1] of the convex function f(p0 + t (p1 − p0)), for K segments at once.

    f maps points (..., 3) to values (...). A coarse grid brackets the minimiser (convexity: it
    lies next to the best grid point; the grid holds both ends exactly), then golden-section
    search shrinks the bracket by 0.618 per evaluation. Returns (value (K,), t (K,)).
    """
    p0 = np.asarray(p0, dtype=float)
    d = np.asarray(p1, dtype=float) - p0
    ts = np.linspace(0.0, 1.0, grid)
    vals = f(p0[:, None, :] + ts[None, :, None] * d[:, None, :])
    i = np.argmin(vals, axis=1)
    lo = ts[np.maximum(i - 1, 0)]
    hi = ts[np.minimum(i + 1, grid - 1)]
    best_v = vals[np.arange(len(i)), i]
    best_t = ts[i]

    def at(t):
        return f(p0 + t[:, None] * d)

    x1 = hi - GOLDEN * (hi - lo)
    x2 = lo + GOLDEN * (hi - lo)
    f1, f2 = at(x1), at(x2)
    for _ in range(iterations):
        left = f1 <= f2  # the minimiser is in [lo, x2]; else in [x1, hi]
        hi = np.where(left, x2, hi)
        lo = np.where(left, lo, x1)
        new = np.where(left, hi - GOLDEN * (hi - lo), lo + GOLDEN * (hi - lo))
        fn = at(new)
        x1, x2, f1, f2 = (
            np.where(left, new, x2),
            np.where(left, x1, new),
            np.where(left, fn, f2),
            np.where(left, f1, fn),
        )
    for t, v in ((x1, f1), (x2, f2)):
        better = v < best_v
        best_v = np.where(better, v, best_v)
        best_t = np.where(better, t, best_t)
    return best_v, best_t


def point_box(x, half):
    """Distance from points (..., 3) to the box |x_i| ≤ half_i (0 inside)."""
    excess = np.maximum(np.abs(x) - half, 0.0)
    return np.sqrt((excess * excess).sum(-1))


def point_cylinder(x, radius, half_length):
    """Distance from points (..., 3) to the solid cylinder ρ ≤ r, |z| ≤ h (0 inside)."""
    rho = np.hypot(x[..., 0], x[..., 1])
    dr = np.maximum(rho - radius, 0.0)
    dz = np.maximum(np.abs(x[..., 2]) - half_length, 0.0)
    return np.hypot(dr, dz)


def segment_meets_box(p0, p1, half) -> np.ndarray:
    """Whether segments (K, 3) meet the box |x_i| ≤ half_i, by slab clipping."""
    d = p1 - p0
    t_in = np.zeros(len(p0))
    t_out = np.ones(len(p0))
    ok = np.ones(len(p0), dtype=bool)
    half = np.broadcast_to(half, p0.shape)
    for i in range(3):
        flat = np.abs(d[:, i]) < 1e-300
        ok &= ~flat | (np.abs(p0[:, i]) <= half[:, i])
        with np.errstate(divide="ignore", invalid="ignore"):
            ta = (-half[:, i] - p0[:, i]) / d[:, i]
            tb = (half[:, i] - p0[:, i]) / d[:, i]
        lo = np.where(flat, -np.inf, np.minimum(ta, tb))
        hi = np.where(flat, np.inf, np.maximum(ta, tb))
        t_in = np.maximum(t_in, lo)
        t_out = np.minimum(t_out, hi)
    return ok & (t_in <= t_out)


def box_overlap(p0, p1, half, u):
    """Translation along ±u (unit, (..., 3)) that takes the segment out of the box (the smaller
    of the two senses); for a direction that separates them already the value is ≤ 0."""
    box_r = dot(np.abs(u), half)
    a0, a1 = dot(p0, u), dot(p1, u)
    lo, hi = np.minimum(a0, a1), np.maximum(a0, a1)
    return np.minimum(box_r - lo, hi + box_r)


def sat_depth(p0, p1, half):
    """Penetration depth of segments that meet the box: the smallest overlap over the three
    face normals and the three cross products of the segment with the box edges."""
    half = np.broadcast_to(half, p0.shape)
    d = p1 - p0
    axes = [np.broadcast_to(e, p0.shape) for e in np.eye(3)]
    for e in np.eye(3):
        cr = np.cross(d, e)
        n = np.linalg.norm(cr, axis=1, keepdims=True)
        axes.append(np.where(n > 1e-9, cr / np.where(n > 1e-9, n, 1.0), np.nan))
    overlaps = np.stack([box_overlap(p0, p1, half, u) for u in axes], -1)
    return np.nanmin(overlaps, axis=-1)


def ref_segment_box(p0, p1, half):
    """Signed distance of segments to a box in its own frame: line search outside, −SAT depth
    inside."""
    half = np.broadcast_to(np.asarray(half, dtype=float), p0.shape)
    meets = segment_meets_box(p0, p1, half)
    sep, _ = line_minimum(lambda x: point_box(x, half[:, None, :] if x.ndim == 3 else half), p0, p1)
    out = sep.copy()
    if meets.any():
        out[meets] = -sat_depth(p0[meets], p1[meets], half[meets])
    return out, meets


# ---------------------------------------------------------------- obstacle specs


def make_obstacle(spec, name=None):
    kind = spec[0]
    if kind == "sphere":
        return rs.Sphere(spec[1], spec[2], name=name)
    if kind == "capsule":
        return rs.Capsule(spec[1], spec[2], spec[3], name=name)
    if kind == "box":
        return rs.Box(spec[1], spec[2], name=name)
    if kind == "cylinder":
        return rs.Cylinder(spec[1], spec[2], spec[3], name=name)
    if kind == "boxmesh":
        vertices, faces = box_mesh(spec[1])
        return rs.Mesh(vertices, faces, spec[2], convex=True, name=name)
    if kind == "plane":
        return rs.Plane(spec[1], spec[2], name=name)
    raise AssertionError(kind)


def box_mesh(size):
    """The 8 corners and 12 triangles of a box of full edge lengths ``size``, centred at 0."""
    h = 0.5 * np.asarray(size, dtype=float)
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * h
    faces = np.array(
        [
            [0, 1, 3],
            [0, 3, 2],
            [4, 6, 7],
            [4, 7, 5],
            [0, 4, 5],
            [0, 5, 1],
            [2, 3, 7],
            [2, 7, 6],
            [0, 2, 6],
            [0, 6, 4],
            [1, 5, 7],
            [1, 7, 3],
        ]
    )
    return corners, faces


def ref_axis_distance(spec, p0, p1):
    """Signed distance (K,) from segments (K, 3) to the obstacle of ``spec``, before any link
    radius. Cylinders and box meshes: separated distances only (0 when the segment meets them),
    which decides "≥ margin" exactly for margins ≥ 0."""
    kind = spec[0]
    if kind == "sphere":
        return ref_point_segment(p0, p1, spec[2])[0] - spec[1]
    if kind == "capsule":
        T = spec[3]
        half = 0.5 * spec[2] * T[:3, 2]
        a, b = T[:3, 3] - half, T[:3, 3] + half
        return ref_segment_segment(p0, p1, a, b)[0] - spec[1]
    if kind in ("box", "boxmesh"):
        T = spec[2]
        R, t = T[:3, :3], T[:3, 3]
        l0, l1 = (p0 - t) @ R, (p1 - t) @ R
        if kind == "box":
            return ref_segment_box(l0, l1, 0.5 * np.asarray(spec[1]))[0]
        half = 0.5 * np.asarray(spec[1])
        return line_minimum(lambda x: point_box(x, half), l0, l1)[0]
    if kind == "cylinder":
        T = spec[3]
        R, t = T[:3, :3], T[:3, 3]
        l0, l1 = (p0 - t) @ R, (p1 - t) @ R
        return line_minimum(lambda x: point_cylinder(x, spec[1], 0.5 * spec[2]), l0, l1)[0]
    if kind == "plane":
        n = np.asarray(spec[1], dtype=float)
        n_len = np.linalg.norm(n)
        return np.minimum(p0 @ n, p1 @ n) / n_len - spec[2] / n_len
    raise AssertionError(kind)


def ref_meets_box(spec, p0, p1):
    """Whether segments meet the box of a ("box", ...) spec."""
    T = spec[2]
    R, t = T[:3, :3], T[:3, 3]
    return segment_meets_box((p0 - t) @ R, (p1 - t) @ R, 0.5 * np.asarray(spec[1]))


# ---------------------------------------------------------------- the arm's capsules


class RefArm:
    """The arm's capsules for one TCP pose from the design document's formulas."""

    def __init__(self, arm: rs.Arm, T: np.ndarray) -> None:
        c = reference_circle(arm, T)
        self.S, self.W, self.M, self.R = c["S"], c["W"], c["M"], c["R"]
        self.e1, self.e2, self.n = c["e1"], c["e2"], c["n"]
        F = flange_of(arm, T)
        model = arm.collision
        self.model = model
        self.fixed = [
            ("base", np.zeros(3), np.array([0.0, 0.0, arm.d_bs]), model.base),
            ("hand", self.W, F[:3, 3].copy(), model.hand),
        ]
        for tool in model.tool:
            p0 = F[:3, :3] @ np.asarray(tool.p0) + F[:3, 3]
            p1 = F[:3, :3] @ np.asarray(tool.p1) + F[:3, 3]
            self.fixed.append((tool.name, p0, p1, tool.radius))

    def elbow(self, alphas):
        a = np.asarray(alphas, dtype=float).reshape(-1)
        return self.M + self.R * (np.cos(a)[:, None] * self.e1 + np.sin(a)[:, None] * self.e2)

    def moving(self, alphas):
        E = self.elbow(alphas)
        S = np.broadcast_to(self.S, E.shape)
        W = np.broadcast_to(self.W, E.shape)
        return [
            ("upper_arm", S, E, self.model.upper_arm),
            ("forearm", E, W, self.model.forearm),
        ]

    def link_clearances(self, spec, alphas) -> dict[str, np.ndarray]:
        """Signed clearance (M,) of every capsule to one obstacle (one batched reference call)."""
        K = np.asarray(alphas).size
        links = self.moving(alphas) + [(n, p0[None], p1[None], r) for n, p0, p1, r in self.fixed]
        d = ref_axis_distance(
            spec, np.concatenate([x[1] for x in links]), np.concatenate([x[2] for x in links])
        )
        out, k = {}, 0
        for name, p0, _, r in links:
            values = d[k : k + len(p0)] - r
            out[name] = values if len(p0) == K else np.full(K, values[0])
            k += len(p0)
        return out

    def clearance(self, specs, alphas, fixed=True) -> np.ndarray:
        """Minimum over capsules and obstacles (M,)."""
        K = np.asarray(alphas).size
        best = np.full(K, np.inf)
        for spec in specs:
            for name, d in self.link_clearances(spec, alphas).items():
                if fixed or name in ("upper_arm", "forearm"):
                    best = np.minimum(best, d)
        return best

    def fixed_clearance(self, specs) -> float:
        best = math.inf
        for spec in specs:
            for _, p0, p1, r in self.fixed:
                best = min(best, float(ref_axis_distance(spec, p0[None], p1[None])[0] - r))
        return best


# ---------------------------------------------------------------- random poses and scenes

TOOL_MODEL = rs.CollisionModel(
    base=0.09,
    upper_arm=0.07,
    forearm=0.065,
    hand=0.055,
    tool=(
        rs.ToolCapsule("gripper", (0.0, 0.0, 0.0), (0.0, 0.0, 0.12), 0.04),
        rs.ToolCapsule("finger", (0.02, 0.0, 0.1), (0.06, 0.0, 0.16), 0.015),
    ),
)

ARMS = {
    "iiwa14": rs.Arm.iiwa14(),
    "iiwa7": rs.Arm.iiwa7(),
    "custom": custom_arm(collision=TOOL_MODEL),
}


def random_pose(arm: rs.Arm, rng: np.random.Generator, min_radius: float = 0.08) -> np.ndarray:
    """A reachable TCP pose whose redundancy circle has radius ≥ min_radius."""
    while True:
        q = rng.uniform(arm.lower, arm.upper)
        T = arm.fk(q)
        if reference_circle(arm, T)["R"] >= min_radius:
            return T


def random_spec(rng: np.random.Generator, kind: str, center: np.ndarray):
    if kind == "sphere":
        return ("sphere", float(rng.uniform(0.02, 0.1)), center)
    if kind == "capsule":
        return (
            "capsule",
            float(rng.uniform(0.015, 0.07)),
            float(rng.uniform(0.02, 0.3)),
            rigid(random_rotation(rng), center),
        )
    if kind == "box":
        return ("box", rng.uniform(0.02, 0.2, 3), rigid(random_rotation(rng), center))
    if kind == "cylinder":
        return (
            "cylinder",
            float(rng.uniform(0.02, 0.07)),
            float(rng.uniform(0.04, 0.25)),
            rigid(random_rotation(rng), center),
        )
    if kind == "boxmesh":
        return ("boxmesh", rng.uniform(0.03, 0.15, 3), rigid(random_rotation(rng), center))
    raise AssertionError(kind)


def point_near_moving_links(ref: RefArm, rng: np.random.Generator, spread: float) -> np.ndarray:
    """A point at a random distance up to ``spread`` from a random point of the upper arm or
    forearm at a random α: obstacles there forbid part of the circle."""
    alpha = rng.uniform(-math.pi, math.pi)
    E = ref.elbow(alpha)[0]
    u = rng.uniform(0.15, 1.0)
    point = ref.S + u * (E - ref.S) if rng.random() < 0.5 else E + u * (ref.W - E)
    return point + random_unit(rng, 1)[0] * rng.uniform(0.0, spread)


def arc_samples(lo: float, hi: float, count: int) -> np.ndarray:
    """count α from lo counter-clockwise to hi, both ends included."""
    if hi < lo:
        hi += 2.0 * math.pi
    return np.linspace(lo, hi, count)
