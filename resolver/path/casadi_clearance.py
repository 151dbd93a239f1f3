"""Obstacle clearance inside the CasADi backend: per-waypoint sphere and capsule slots, linearised
rows at witnesses, and which obstacles shape the corridor's edges."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from ..model.arm import Arm
from ..model.circle import flange_arrays
from ..model.joint_functions import PathFunctions
from ..model.kinematics import ARRAY_OPS, circle_geometry
from ..scene.obstacles import Capsule, Sphere
from ..scene.scene import Scene

TWO_PI = 2.0 * math.pi
NEIGHBOUR_ARC = 0.1
"""rad: obstacles whose forbidden arcs come this close to the corridor get exact constraints."""
WITNESS_ROUNDS = 4
"""Re-solves the witness loop may add for the obstacles without exact constraints."""
WITNESS_BAND = 5e-3
"""m: waypoints this close to the margin get a linearised row once any waypoint is too close."""
WITNESS_BACKOFF = 1e-6
"""m: rows ask for this much more than the margin, so the linearisation error of the next
solve (second order in its step) does not leave the true clearance just below the margin."""


@dataclass(frozen=True)
class ClearanceSlots:
    """Obstacle constraints per waypoint, padded to the same count at every waypoint.

    Attributes:
        geometry: (N, 5, 3) per waypoint M, R e1, R e2, S and W in the base frame, m
            (e1 the transported reference, e2 = n × e1).
        spheres: (N, S, 3) sphere centres, m.
        sphere_bounds: (N, S, 2) the least squared distance (m²) of the upper arm and the
            forearm segment to each centre; −inf for padding slots.
        capsules: (N, C, 2, 3) the ends of each capsule's axis segment, m.
        capsule_bounds: (N, C, 2) as ``sphere_bounds``, for the axis segments.
        names: the obstacles that got constraints.
    """

    geometry: np.ndarray
    spheres: np.ndarray
    sphere_bounds: np.ndarray
    capsules: np.ndarray
    capsule_bounds: np.ndarray
    names: tuple[str, ...]

    @property
    def counts(self) -> tuple[int, int]:
        return self.spheres.shape[1], self.capsules.shape[1]


@dataclass(frozen=True)
class LinearRows:
    """Linearised clearance rows per waypoint, ``gradient[k, j] · α_k ≥ bound[k, j]``,
    padded to the same count at every waypoint (padding: gradient 0, bound −inf).

    Attributes:
        gradient: (N, L) d(clearance)/dα at the linearisation point, m/rad.
        bound: (N, L) the right-hand side, m.
    """

    gradient: np.ndarray
    bound: np.ndarray

    @property
    def count(self) -> int:
        return self.gradient.shape[1]

    @classmethod
    def none(cls, N: int) -> LinearRows:
        return cls(np.zeros((N, 0)), np.zeros((N, 0)))

    def plus(self, gradient: np.ndarray, bound: np.ndarray) -> LinearRows:
        """These rows and one more per waypoint ((N,) each; −inf bounds for none)."""
        return LinearRows(
            np.column_stack([self.gradient, gradient]), np.column_stack([self.bound, bound])
        )


@dataclass(frozen=True)
class WitnessSource:
    """The obstacles that get no exact constraints (boxes, cylinders, planes, meshes), for the
    outer loop of :func:`refine`: their clearance is measured at IPOPT's α and, where it falls
    below the margin, linearised from the witness of the nearest obstacle
    (:meth:`resolver.scene.Scene.clearances`) into rows for the next solve.

    Attributes:
        arm: the arm.
        poses: (N, 4, 4) TCP poses, base frame, m.
        offsets: (N,) the fixed-reference α of each waypoint minus its transported α, rad.
        scene: a scene of those obstacles alone.
        margin: clearance to keep, m.
    """

    arm: Arm
    poses: np.ndarray
    offsets: np.ndarray
    scene: Scene
    margin: float

    def clearance(self, functions: PathFunctions, alpha: np.ndarray) -> np.ndarray:
        """(N,) clearance (m) at transported α, through the joint values and FK."""
        return self.scene.clearance_along(self.arm, functions.q(alpha))

    def rows(
        self, functions: PathFunctions, alpha: np.ndarray, clearance: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """One new row per waypoint whose clearance (N,) at α is within ``WITNESS_BAND`` of
        the margin: (gradient (N,), bound (N,)), −inf bounds elsewhere."""
        gradient = np.zeros(alpha.size)
        bound = np.full(alpha.size, -np.inf)
        for k in np.flatnonzero(clearance < self.margin + WITNESS_BAND):
            at = alpha[k] + self.offsets[k]
            value, slope = (
                float(x[0]) for x in self.scene.clearances(self.arm, self.poses[k], [at])
            )
            # A fixed link (slope 0) or a self pair (no slope): α cannot help, leave it out.
            if math.isfinite(slope) and abs(slope) > 1e-12:
                gradient[k] = slope
                bound[k] = self.margin + WITNESS_BACKOFF - value + slope * alpha[k]
        return gradient, bound


def clearance_slots(
    arm: Arm,
    poses: np.ndarray,
    e1: np.ndarray,
    scene: Scene | None,
    margin: float,
    relevant: Mapping[str, np.ndarray] | None = None,
) -> ClearanceSlots:
    """The sphere and capsule obstacles of ``scene`` near each waypoint's moving links.

    An obstacle gets constraints at waypoint k unless it is provably farther than the margin
    from both moving links for every α: every point of the upper arm and the forearm lies
    within ρ_k = max(|S − M|, |W − M|, R) of the circle's centre M, so the bound is
    |c − M| − r_bound − ρ_k − r_link with (c, r_bound) the obstacle's bounding sphere.

    Args:
        poses: (N, 4, 4) TCP poses, base frame, m.
        e1: (N, 3) the transported reference of α.
        margin: clearance to keep, m.
        relevant: optional per obstacle name an (N,) mask of the waypoints where its
            constraints are wanted (see :func:`corridor_neighbours`); obstacles not named get
            none. Without it, every near waypoint gets them.
    """

    n, L, a, R, _ = circle_geometry(ARRAY_OPS, arm.geometry.lengths, flange_arrays(arm, poses))
    n = np.stack(n, -1)
    S = np.broadcast_to(arm.shoulder, n.shape)
    M = S + a[:, None] * n
    W = S + L[:, None] * n
    e2 = np.cross(n, e1)
    geometry = np.stack([M, R[:, None] * e1, R[:, None] * e2, S, W], axis=1)
    N = len(n)
    model = arm.collision
    links = np.array([model.upper_arm, model.forearm])
    rho = np.maximum.reduce(
        [np.linalg.norm(S - M, axis=1), np.linalg.norm(W - M, axis=1), np.asarray(R)]
    )
    kinds = {"sphere": [], "capsule": []}
    names = []
    obstacles = [] if scene is None else scene.obstacles
    for o in obstacles:
        if not isinstance(o, (Sphere, Capsule)):
            continue
        centre, bound = o.bounding_sphere()
        near = np.linalg.norm(centre - M, axis=1) - bound - rho - links.max() < margin + 1e-3
        if relevant is not None:
            near &= relevant.get(o.name, np.zeros(N, dtype=bool))
        if not near.any():
            continue
        names.append(o.name)
        need = (links + o.radius + margin) ** 2
        data = o.center if isinstance(o, Sphere) else np.stack(o.axis_segment())
        kinds[o.kind].append((near, data, need))

    def pad(entries, shape):
        per_k = np.zeros(N, dtype=int)
        for near, _, _ in entries:
            per_k += near
        count = int(per_k.max()) if entries else 0
        data = np.zeros((N, count, *shape))
        bounds = np.full((N, count, 2), -np.inf)
        used = np.zeros(N, dtype=int)
        for near, value, need in entries:
            ks = np.flatnonzero(near)
            data[ks, used[ks]] = value
            bounds[ks, used[ks]] = need
            used[ks] += 1
        # Padding slots keep zero data and bounds of −inf: inactive constraints.
        return data, bounds

    spheres, sphere_bounds = pad(kinds["sphere"], (3,))
    capsules, capsule_bounds = pad(kinds["capsule"], (2, 3))
    capsules = _separate_padding_ends(capsules)
    return ClearanceSlots(geometry, spheres, sphere_bounds, capsules, capsule_bounds, tuple(names))


def corridor_neighbours(
    feasibility, lo: np.ndarray, hi: np.ndarray, within: float = NEIGHBOUR_ARC
) -> dict[str, np.ndarray]:
    """Per obstacle name, the waypoints where its forbidden arcs come within ``within`` rad
    of the corridor [lo_k, hi_k] (transported α).

    The corridor lies inside every obstacle's certified free arcs, so inside the variable
    bounds no obstacle constraint can bind; only the obstacles that shape the corridor's
    edges are worth stating exactly, and leaving out the rest keeps the solver small (each
    constraint slot at every waypoint costs seconds of building at N = 1,000).
    """
    out: dict[str, np.ndarray] = {}
    N = len(feasibility.waypoints)
    for k, waypoint in enumerate(feasibility.waypoints):
        for name, forbidden in waypoint.forbidden_by.items():
            if name.startswith("joint ") or forbidden.is_empty:
                continue
            if min(forbidden.distance(lo[k]), forbidden.distance(hi[k])) <= within:
                out.setdefault(name, np.zeros(N, dtype=bool))[k] = True
    return out


def _separate_padding_ends(capsules: np.ndarray) -> np.ndarray:
    """Give padding capsule slots (both ends at the origin) a unit axis, so no division by a
    zero axis length ever happens in the distance graph."""
    out = capsules.copy()
    degenerate = np.linalg.norm(out[..., 1, :] - out[..., 0, :], axis=-1) == 0.0
    out[..., 1, 2] = np.where(degenerate, out[..., 0, 2] + 1.0, out[..., 1, 2])
    return out


# ---------------------------------------------------------------- the CasADi graph


def _clip01(ca, x):
    return ca.fmin(ca.fmax(x, 0.0), 1.0)


def _point_segment_sq(ca, p0, p1, c):
    """Squared distances (1, N) from points c to segments p0-p1 (3, N); p1 ≠ p0."""
    u = p1 - p0
    w = c - p0
    t = _clip01(ca, ca.sum1(w * u) / ca.sum1(u * u))
    r = w - ca.repmat(t, 3, 1) * u
    return ca.sum1(r * r)


def _segment_segment_candidates(ca, p0, p1, q0, q1):
    """Five squared distances (1, N) between point pairs on segments p0-p1 and q0-q1 (3, N),
    both of length > 0, whose minimum is the squared distance of the segments.

    The minimum over the unit square of (s, t) is at the interior stationary point or on an
    edge: the clipped stationary point and the best point of each edge are all pairs of points
    on the two segments, so the smallest is the distance, and nearly parallel pairs need no
    special case (an edge candidate wins). "distance ≥ r" is then "every candidate ≥ r": five
    smooth constraints instead of one with a minimum inside.
    """
    u, v, w0 = p1 - p0, q1 - q0, p0 - q0
    a, b, c = ca.sum1(u * u), ca.sum1(u * v), ca.sum1(v * v)
    d, e = ca.sum1(u * w0), ca.sum1(v * w0)
    denom = ca.fmax(a * c - b * b, 1e-12 * a * c)
    candidates = [
        (_clip01(ca, (b * e - c * d) / denom), _clip01(ca, (a * e - b * d) / denom)),
        (0.0, _clip01(ca, e / c)),
        (1.0, _clip01(ca, (b + e) / c)),
        (_clip01(ca, -d / a), 0.0),
        (_clip01(ca, (b - d) / a), 1.0),
    ]
    out = []
    for s, t in candidates:
        r = w0 + s * u - t * v
        out.append(ca.sum1(r * r))
    return out
