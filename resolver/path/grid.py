"""The smoothing objective minimised over α restricted to a uniform grid, by dynamic programming.

Independent of the SQP: it enumerates, it does not linearise. resolve falls back on it when the
SQP cannot find a trajectory within the speed limits, and the grid-DP baseline is built on it.

The grid α_b = α_0 + 2πb/bins (transported reference) gives, at each waypoint, the joints of
the closed form. A node is feasible when every joint is within its limits less the joint margin
(any winding, for limits wider than ±π) and α lies in the waypoint's feasible arcs (which hold
the certified obstacle arcs). An edge between consecutive waypoints is feasible when no joint
exceeds its speed limit (and acceleration limit, if the arm has them). The acceleration term of
the cost couples three waypoints, so the DP state is the pair (bin at k−1, step into k), and
only the bin steps the speed limits could allow are enumerated: the least of two upper
bounds, ``PathFrame.steps`` (from the elbow's travel, loose where the elbow circle is small)
and the shoulder frame's turn (see :func:`_shoulder_band`). On one battery path the first
allowed 152 bins a step where no feasible edge took more than 5, and the DP took 38 s.
The preference term measures α to its target the short way round the circle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InvalidInput
from ..model.arm import Arm
from ..model.kinematics import ARRAY_OPS, upper_arm_frame
from ..model.mounting import model_array
from .context import PathContext
from .cost import PathCost

TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class GridPath:
    """Outcome of :func:`grid_alpha`.

    Attributes:
        alpha: (N,) the optimal grid α (unwrapped, transported reference), or None.
        failed_at: None, or the first waypoint no feasible grid path reaches.
        no_node: True when that waypoint has no feasible grid node at all.
    """

    alpha: np.ndarray | None
    failed_at: int | None = None
    no_node: bool = False


def grid_alpha(
    ctx: PathContext,
    bins: int = 360,
    alpha_start: float | None = None,
    union: list[PathContext] | None = None,
) -> GridPath:
    """The optimum of the context's cost over the grid of ``bins`` α per waypoint.

    Args:
        ctx: the configuration's context.
        bins: grid size (≥ 3); 360 is a 1° grid.
        alpha_start: optional α at the first waypoint (transported reference, rad), as a start
            joint state fixes it: the grid is laid from it and every path starts there.
        union: contexts of other configurations of the same path: a node is then feasible
            when it is in any of them. Joint speeds and the smoothness cost are the same in
            every configuration (their joint values differ by half turns and sign flips), so
            this relaxes the problem (a path may change configuration): when it finds no path,
            none of the configurations has one.
    """
    if not isinstance(bins, (int, np.integer)) or isinstance(bins, bool) or bins < 3:
        raise InvalidInput(f"bins: expected an integer ≥ 3, got {bins!r}")
    bins = int(bins)
    arm, options, cost = ctx.frame.arm, ctx.options, ctx.cost
    h = TWO_PI / bins
    start = -math.pi if alpha_start is None else float(alpha_start)
    grid = _wrapped(start + h * np.arange(bins))
    N = len(ctx.times)
    # Joint values at every node: (N, bins, 7), one vectorised call per grid angle.
    nodes = np.stack([ctx.functions.q(np.full(N, a)) for a in grid], axis=1)
    lo = arm.lower + options.joint_margin
    width = arm.upper - arm.lower - 2.0 * options.joint_margin
    inside = ((nodes - lo) % TWO_PI <= width) | (width >= TWO_PI)
    node_ok = inside.all(axis=2)
    node_ok &= np.array([w.arcs.contains(grid) for w in ctx.feasibility.waypoints])
    for other in union or ():
        node_ok |= np.array([w.arcs.contains(grid) for w in other.feasibility.waypoints])
    if alpha_start is not None:
        node_ok[0, 1:] = False
    node_cost = np.where(node_ok, 0.0, math.inf)
    if cost.lam:
        gap = (grid[None, :] - cost.targets[:, None] + math.pi) % TWO_PI - math.pi
        node_cost = node_cost + cost.lam * gap**2
    band = min(int(np.ceil(float(ctx.steps.max()) / h - 1e-9)), bins // 2)
    band = min(band, _shoulder_band(arm, nodes, node_ok, arm.velocity * cost.dt[:, None]))
    offsets = np.arange(-band, band + 1)
    path = _grid_path(arm, nodes, node_cost, cost, offsets)
    if isinstance(path, int):
        return GridPath(None, path, not bool(node_ok[path].any()))
    first, steps = path
    alpha = grid[first] + h * np.concatenate([[0.0], np.cumsum(offsets[steps])])
    return GridPath(alpha)


def _shoulder_band(arm: Arm, Q: np.ndarray, node_ok: np.ndarray, limits: np.ndarray) -> int:
    """Bins (the grid's step h = 2π/bins): an upper bound of the bin step |o| of any edge
    between feasible nodes within the speed limits.

    At one pose, a change of α turns the frame of the upper arm (joints 1–3) about the
    shoulder–wrist axis by exactly that change, while a step of joints 1–3 turns it by at most
    Σ|Δq₁..₃|. So an edge from bin i at k−1 to bin i + o at k keeps the limits only if
    |o|·h ≤ Σ_{j≤3} limits[k−1, j] + c, with c the angle between the frames of bin i at k−1
    and at k (the pose's own turn).

    Args:
        Q: (N, bins, 7) joint values at the nodes, rad (model frame).
        node_ok: (N, bins) the feasible nodes.
        limits: (N − 1, 7) the largest joint step of each interval, rad.
    """
    N, bins, _ = Q.shape
    geometric = model_array(arm.geometry, Q.reshape(-1, 7)) * np.asarray(arm.signs)
    frame = upper_arm_frame(ARRAY_OPS, geometric.T)
    columns = [np.stack(column, -1).reshape(N, bins, 3) for column in frame]
    trace = sum((c[1:] * c[:-1]).sum(axis=2) for c in columns)
    turn = np.arccos(np.clip(0.5 * (trace - 1.0), -1.0, 1.0))
    reach = np.where(node_ok[:-1], limits[:, :3].sum(axis=1)[:, None] + turn, 0.0)
    # One bin more than the bound: rounding must never drop a feasible step.
    return int(np.floor(float(reach.max()) / (TWO_PI / bins))) + 1


def _wrapped(x: np.ndarray) -> np.ndarray:
    return (x + math.pi) % TWO_PI - math.pi


def _grid_path(
    arm: Arm, Q: np.ndarray, node_cost: np.ndarray, cost: PathCost, offsets: np.ndarray
) -> tuple[int, np.ndarray] | int:
    """The DP over (bin at k−1, step to k) states.

    Args:
        Q: (N, bins, 7) joint values at the nodes, rad.
        node_cost: (N, bins) node terms, inf where infeasible.
        offsets: (D,) the allowed bin steps.

    Returns:
        (first bin, (N−1,) indices into ``offsets`` of the steps) of the optimum, or the first
        waypoint no feasible path reaches.
    """
    N, bins, _ = Q.shape
    D = offsets.size
    rows = np.arange(bins)
    ahead = (rows[:, None] + offsets[None, :]) % bins  # bin after a step from bin i
    behind = (rows[:, None] - offsets[None, :]) % bins  # bin before a step into bin j
    columns = np.arange(D)[None, :]
    w = cost.w
    s2 = cost.scale**2
    vmax = arm.velocity
    amax = arm.acceleration

    def edges(k: int) -> tuple[np.ndarray, np.ndarray]:
        """Joint steps (bins, D, 7) from bin i at k−1 by each offset, and their edge cost."""
        delta = _wrapped(Q[k][ahead] - Q[k - 1][:, None, :])
        dt = cost.dt[k - 1]
        speed_ok = (np.abs(delta) <= vmax * dt).all(axis=2)
        velocity = cost.eps * s2 * (w * delta * delta).sum(axis=2) / (dt * dt)
        return delta, np.where(speed_ok, velocity, math.inf) + node_cost[k][ahead]

    delta, edge = edges(1)
    value = node_cost[0][:, None] + edge  # U_1[i, e]: path to waypoint 1 ending with step e
    if not np.isfinite(value).any():
        return 0 if not np.isfinite(node_cost[0]).any() else 1
    choice = np.empty((N, bins, D), dtype=np.int16)
    for k in range(1, N - 1):
        # Acceleration at k couples the step into k (d, seen from bin j at k) with the step
        # out of k (e): Σ w (−cm Δ_in + cp Δ_out)², expanded so the cross term is one matmul.
        into = delta[behind, columns]  # (bins j, D d, 7)
        reach = value[behind, columns]
        out, edge = edges(k + 1)  # out[j, e]: step from bin j at k
        cm, cp = cost.cm[k - 1], cost.cp[k - 1]
        s4 = s2 * s2
        wi = w * into
        total = (
            reach[:, :, None]
            + (s4 * cm * cm) * (wi * into).sum(axis=2)[:, :, None]
            + (s4 * cp * cp) * (w * out * out).sum(axis=2)[:, None, :]
            - (2.0 * s4 * cm * cp) * np.matmul(wi, out.transpose(0, 2, 1))
        )
        if amax is not None:
            acc = -cm * into[:, :, None, :] + cp * out[:, None, :, :]
            total = np.where((np.abs(acc) <= amax).all(axis=3), total, math.inf)
        best = np.argmin(total, axis=1)  # (bins j, D e): the best step into j
        choice[k + 1] = best
        value = np.take_along_axis(total, best[:, None, :], axis=1)[:, 0, :] + edge
        delta = out
        if not np.isfinite(value).any():
            return k + 1
    i, e = np.unravel_index(int(np.argmin(value)), value.shape)
    steps = np.empty(N - 1, dtype=np.int64)
    for k in range(N - 1, 0, -1):
        # State (i = bin at k−1, e = step into k); its predecessor steps into i by choice[k].
        steps[k - 1] = e
        if k > 1:
            e = int(choice[k][i, e])
            i = int((i - offsets[e]) % bins)
    return int(i), steps
