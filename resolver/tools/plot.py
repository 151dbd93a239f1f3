"""Matplotlib figures of a resolution: the feasibility map, joints, clearance and a 3-D snapshot.

Every function draws into a given ``ax`` or, without one, into a new
:class:`matplotlib.figure.Figure`, and returns the figure. Figures are built without pyplot, so
nothing here opens a window or needs a display, and no figure lingers in pyplot's registry;
show one with ``fig.savefig`` or by returning it in a notebook. matplotlib is imported inside
the functions so that ``import resolver`` does not pay for it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from ..errors import InvalidInput
from ..model.arm import Arm
from ..path.feasibility import FeasibilityMap
from ..path.options import ResolveOptions
from ..path.result import Resolution
from ..scene.obstacles import Box, Capsule, Cylinder, Mesh, Obstacle, Plane, PointCloud, Sphere
from ..scene.scene import Scene

if TYPE_CHECKING:
    from os import PathLike

    from matplotlib.axes import Axes
    from matplotlib.figure import Figure, SubFigure
    from mpl_toolkits.mplot3d import Axes3D


ALPHA_BINS = 720
"""Bins of the α axis of the feasibility map: 0.5° each, finer than any panel's pixels."""

MAX_COLUMNS = 1000
"""Time columns of the feasibility map at most; longer or unevenly timed paths are resampled."""

SHADE_OPACITY = 0.45
"""Opacity of a forbidden arc, so that arcs forbidden by several causes show both colours."""

LINK_WIDTH = 80.0
"""Line width in points per m of capsule radius in the 3-D view (0.09 m → 7 pt)."""

PLANE_PATCH = 0.6
"""Half the side of the square drawn for a plane, m, centred where the plane is nearest the base."""

OBSTACLE_COLOUR = "dimgray"

MAX_MESH_OUTLINES = 200
"""Faces of a mesh outlined in the 3-D snapshot (an even sample when it has more)."""
MAX_MESH_FACES = 4000
"""Faces of a mesh filled in the 3-D snapshot."""
MAX_CLOUD_POINTS = 5000
"""Points of a cloud drawn in the 3-D snapshot."""


# ---------------------------------------------------------------- feasibility map


def plot_feasibility(res: Resolution, ax: Axes | None = None) -> Figure | SubFigure:
    """The feasibility map: the forbidden α over time, by cause, and the chosen α(t).

    Time (s) runs along x and α (°, from the transported reference, wrapped into (−180, 180])
    along y. Each cause in the map (``"joint i"``, an obstacle or a self-collision pair) shades
    the arcs it forbids in its own colour and has one legend entry; unshaded α are feasible.
    The chosen α is the black line, broken where it wraps through ±180°.

    Args:
        res: a resolution; without a feasibility map (an unreachable path) the axes say so.
        ax: axes to draw into; a new figure when None.

    Returns:
        The figure drawn into.
    """
    fig, ax = _figure_and_axes(ax, figsize=(9.0, 5.0))
    ax.set_ylim(-180.0, 180.0)
    ax.set_yticks(np.arange(-180, 181, 45))
    ax.set_xlabel("time (s)")
    ax.set_ylabel("α (°)")
    ax.set_title("feasibility map: forbidden α by cause, chosen α(t)")
    t = np.asarray(res.t, dtype=float)
    edges = _cell_edges(t)
    ax.set_xlim(edges[0], edges[-1])
    x, y = _alpha_line(t, res.alpha)
    ax.plot(x, y, color="black", linewidth=1.5, label="chosen α", gid="alpha")
    if res.feasibility is None:
        _note(ax, f"no feasibility map: {res.status.value}")
        return fig
    _shade_causes(ax, res.feasibility, edges)
    if not np.isfinite(res.alpha).any():
        _note(ax, f"no α chosen: {res.status.value}")
    return fig


def _alpha_line(t: np.ndarray, alpha: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The chosen α as a drawable line: degrees wrapped into (−180, 180], broken at wraps.

    Args:
        t: (N,) times, s.
        alpha: (N,) α, rad, possibly unwrapped beyond ±π.

    Returns:
        x (s) and y (°); where consecutive α are more than 180° apart after wrapping, a NaN
        point is inserted so that the line does not jump across the whole plot.
    """
    wrapped = 180.0 - np.remainder(180.0 - np.degrees(alpha), 360.0)
    breaks = np.flatnonzero(np.abs(np.diff(wrapped)) > 180.0) + 1
    return np.insert(t, breaks, np.nan), np.insert(wrapped, breaks, np.nan)


def _shade_causes(ax: Axes, feasibility: FeasibilityMap, edges: np.ndarray) -> None:
    from matplotlib.colors import to_rgba
    from matplotlib.patches import Patch

    waypoints = feasibility.waypoints
    centres = -math.pi + (np.arange(ALPHA_BINS) + 0.5) * (2.0 * math.pi / ALPHA_BINS)
    columns = _columns(edges)
    handles = []
    for cause, colour in _cause_colours(feasibility).items():
        forbidden = np.zeros((len(waypoints), ALPHA_BINS), dtype=bool)
        for k, w in enumerate(waypoints):
            if cause in w.forbidden_by:
                forbidden[k] = w.forbidden_by[cause].contains(centres)
        # One RGBA image per cause, transparent except in the forbidden bins; 8-bit RGBA
        # renders about twice as fast as a masked array through a colour map.
        image = np.zeros((ALPHA_BINS, columns.size, 4), dtype=np.uint8)
        image[forbidden[columns].T] = np.round(255.0 * np.array(to_rgba(colour, SHADE_OPACITY)))
        ax.imshow(
            image,
            extent=(edges[0], edges[-1], -180.0, 180.0),
            origin="lower",
            aspect="auto",
            interpolation="nearest",
        )
        handles.append(Patch(facecolor=colour, alpha=SHADE_OPACITY, label=cause))
    if handles:
        ax.legend(handles=handles, title="forbidden by", loc="upper right", fontsize="small")


def _cause_colours(feasibility: FeasibilityMap) -> dict[str, tuple[float, ...]]:
    """A colour per cause in the map, joints first (in joint order), then the others in order
    of appearance. Joint i always gets the same colour, as in :func:`plot_joints`."""
    import matplotlib

    seen: dict[str, None] = {}
    for w in feasibility.waypoints:
        seen.update(dict.fromkeys(w.forbidden_by))
    joints = sorted((c for c in seen if _joint_number(c)), key=_joint_number)
    others = [c for c in seen if not _joint_number(c)]
    # The dark shades of tab20b, one per hue before the lighter ones: unlike the joints' tab10.
    shades = matplotlib.colormaps["tab20b"].colors
    palette = [shades[hue + shade] for shade in (0, 2) for hue in range(0, 20, 4)]
    colours = {c: _joint_colour(_joint_number(c)) for c in joints}
    colours.update({c: palette[i % len(palette)] for i, c in enumerate(others)})
    return colours


def _joint_number(cause: str) -> int:
    """i for the cause ``"joint i"``, else 0."""
    head, _, tail = cause.partition(" ")
    return int(tail) if head == "joint" and tail.isdigit() else 0


def _joint_colour(joint: int) -> tuple[float, ...]:
    import matplotlib

    return matplotlib.colormaps["tab10"].colors[joint - 1]


def _cell_edges(t: np.ndarray) -> np.ndarray:
    """(N+1,) edges of the waypoints' time cells: midway between waypoints, half a step
    beyond the ends (s)."""
    if t.size < 2:
        return np.array([t[0] - 0.5, t[0] + 0.5])
    middle = 0.5 * (t[1:] + t[:-1])
    return np.concatenate([[2.0 * t[0] - middle[0]], middle, [2.0 * t[-1] - middle[-1]]])


def _columns(edges: np.ndarray) -> np.ndarray:
    """The waypoint shown in each column of an evenly spaced image over the edges.

    An image's columns are evenly spaced, the waypoints need not be: each column shows the
    waypoint whose cell holds its centre. Evenly timed paths map one column per waypoint.
    """
    cells = edges.size - 1
    steps = np.diff(edges)
    even = np.allclose(steps, steps.mean(), rtol=1e-6, atol=0.0)
    count = cells if even and cells <= MAX_COLUMNS else MAX_COLUMNS
    centres = edges[0] + (np.arange(count) + 0.5) * (edges[-1] - edges[0]) / count
    return np.clip(np.searchsorted(edges, centres, side="right") - 1, 0, cells - 1)


# ---------------------------------------------------------------- joints and clearance


def plot_joints(
    res: Resolution, arm: Arm, ax: Axes | Sequence[Axes] | None = None
) -> Figure | SubFigure:
    """The 7 joint trajectories in degrees, with their position limits as dashed lines.

    Args:
        res: a resolution.
        arm: the arm it was resolved for (for the limits).
        ax: one axes for all joints, a sequence of 7 axes (one per joint), or None for a new
            figure with 7 stacked axes.

    Returns:
        The figure drawn into.

    Raises:
        InvalidInput: ax is a sequence of other than 7 axes.
    """
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    if ax is None:
        fig = Figure(figsize=(8.0, 10.0), layout="constrained")
        axes = list(fig.subplots(7, 1, sharex=True))
    elif isinstance(ax, Axes):
        axes = [ax] * 7
    else:
        axes = list(ax)
        if len(axes) != 7:
            raise InvalidInput(f"ax: expected one axes or 7 (one per joint), got {len(axes)}")
    shared = axes[0] is axes[-1]
    q = np.degrees(res.q)
    lower, upper = np.degrees(arm.lower), np.degrees(arm.upper)
    for j, a in enumerate(axes):
        colour = _joint_colour(j + 1)
        a.plot(res.t, q[:, j], color=colour, label=f"q{j + 1}", gid=f"q{j + 1}")
        for limit in (lower[j], upper[j]):
            a.axhline(limit, color=colour, linestyle="--", linewidth=0.8)
        if not shared:
            a.set_ylabel(f"q{j + 1} (°)")
            a.margins(y=0.15)  # keep the dashed limits off the axes' frame
    if shared:
        axes[0].set_ylabel("q (°)")
        axes[0].legend(ncol=7, fontsize="small", loc="upper center")
    axes[0].set_title("joints and their limits (dashed)")
    axes[-1].set_xlabel("time (s)")
    if not np.isfinite(q).any():
        _note(axes[len(axes) // 2], f"no joint trajectory: {res.status.value}")
    return axes[0].figure


def plot_clearance(
    res: Resolution, margin: float | None = None, ax: Axes | None = None
) -> Figure | SubFigure:
    """The smallest obstacle clearance over time, with the margin it had to keep.

    Args:
        res: a resolution.
        margin: the obstacle margin, m; None for the default of :class:`ResolveOptions`
            (what :func:`resolver.resolve` keeps unless told otherwise).
        ax: axes to draw into; a new figure when None.

    Returns:
        The figure drawn into.
    """
    fig, ax = _figure_and_axes(ax, figsize=(8.0, 4.0))
    margin = ResolveOptions().obstacle_margin if margin is None else float(margin)
    clearance = np.asarray(res.clearance, dtype=float)
    ax.plot(res.t, clearance, color="tab:blue", label="clearance", gid="clearance")
    ax.axhline(margin, color="tab:red", linestyle="--", label=f"margin {1e3 * margin:g} mm")
    ax.axhline(0.0, color="black", linewidth=0.6)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("clearance (m)")
    ax.set_title("smallest clearance to the obstacles")
    ax.legend(loc="upper right", fontsize="small")
    if np.isnan(clearance).all():
        _note(ax, f"no clearance: {res.status.value}")
    elif not np.isfinite(clearance).any():
        _note(ax, "no obstacles: the clearance is unbounded")
    return fig


# ---------------------------------------------------------------- 3-D snapshot


def plot_arm_3d(
    arm: Arm,
    q: np.ndarray,
    T: np.ndarray | None = None,
    scene: Scene | None = None,
    ax: Axes3D | None = None,
) -> Figure | SubFigure:
    """A 3-D snapshot: the arm's capsules, the elbow's redundancy circle and the obstacles.

    The links are drawn as thick lines along their capsule axes (wider for larger radii), the
    shoulder, elbow and wrist centres as dots, the redundancy circle of the pose dashed with
    the shoulder-wrist axis, and the obstacles as outlines: spheres as wireframes, boxes by
    their edges, capsules and cylinders by their axis and three circles, planes as a square
    patch, meshes by their faces.

    Args:
        arm: the arm.
        q: (7,) joint values, rad.
        T: (4, 4) TCP pose whose redundancy circle is drawn; ``fk(q)`` when None.
        scene: obstacles to draw, or None.
        ax: 3-D axes (``projection="3d"``) to draw into; a new figure when None.

    Returns:
        The figure drawn into.

    Raises:
        InvalidInput: ax is not a 3-D axes, or q or T is malformed.
    """
    fig, ax = _figure_and_axes(ax, figsize=(7.0, 7.0), projection="3d")
    points = [_draw_arm(ax, arm, q, arm.fk(q) if T is None else T)]
    if scene is not None:
        points.append(_draw_scene(ax, scene))
    _fit_cube(ax, np.concatenate(points))
    return fig


def _draw_arm(ax: Axes3D, arm: Arm, q: np.ndarray, T: np.ndarray) -> np.ndarray:
    """Draw links, joint centres and the redundancy circle; return the points drawn (m)."""
    capsules = arm.collision_capsules(q)
    for i, (name, p0, p1, radius) in enumerate(capsules):
        ends = np.stack([p0, p1])
        ax.plot(
            *ends.T,
            color=f"C{i % 10}",
            linewidth=LINK_WIDTH * radius,
            solid_capstyle="round",
            alpha=0.8,
            label=name,
        )
    S, E, W = arm.joint_points(q)
    joints = np.stack([S, E, W])
    ax.scatter(*joints.T, color="black", s=15, depthshade=False, zorder=5)
    circle = arm.circle(T)
    ring = circle.elbow(np.linspace(-math.pi, math.pi, 181))
    ax.plot(*ring.T, color="black", linestyle="--", linewidth=1.0, label="redundancy circle")
    axis = np.stack([circle.shoulder, circle.wrist])
    ax.plot(*axis.T, color="black", linestyle=":", linewidth=0.8)
    ax.legend(loc="upper left", fontsize="x-small")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ends = np.concatenate([np.stack([p0, p1]) for _, p0, p1, _ in capsules])
    return np.concatenate([ends, ring])


def _draw_scene(ax: Axes3D, scene: Scene) -> np.ndarray:
    """Draw every obstacle's outline and name; return the points drawn (m)."""
    drawn = [np.zeros((1, 3))]  # the base, so that a scene alone still frames the robot
    for obstacle in scene.obstacles:
        if isinstance(obstacle, PointCloud):
            points = _subsample(obstacle.points, MAX_CLOUD_POINTS)
            ax.scatter(*points.T, s=1.0, color=OBSTACLE_COLOUR, alpha=0.4, depthshade=False)
            ax.text(*points.mean(axis=0), obstacle.name, fontsize=7, color=OBSTACLE_COLOUR)
            drawn.append(points)
            continue
        outline = _outline(obstacle)
        for line in outline:
            ax.plot(*line.T, color=OBSTACLE_COLOUR, linewidth=0.7)
        points = np.concatenate(outline)
        if isinstance(obstacle, (Plane, Mesh)):
            _fill(ax, obstacle, points)
        label_at = points.mean(axis=0)
        ax.text(*label_at, obstacle.name, fontsize=7, color=OBSTACLE_COLOUR)
        drawn.append(points)
    return np.concatenate(drawn)


def _outline(obstacle: Obstacle) -> list[np.ndarray]:
    """Polylines (each (P, 3), m, base frame) that outline an obstacle."""
    if isinstance(obstacle, Sphere):
        return _sphere_lines(obstacle.center, obstacle.radius)
    if isinstance(obstacle, Box):
        corners = np.array(
            [[x, y, z] for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)]
        )
        world = _apply(obstacle.pose, corners * obstacle.size)
        # Corners differing in exactly one coordinate share an edge: 12 of them.
        return [
            world[[i, j]]
            for i in range(8)
            for j in range(i + 1, 8)
            if np.count_nonzero(corners[i] != corners[j]) == 1
        ]
    if isinstance(obstacle, (Capsule, Cylinder)):
        pose, half = obstacle.pose, 0.5 * obstacle.length
        axis = _apply(pose, np.array([[0.0, 0.0, -half], [0.0, 0.0, half]]))
        rings = [_apply(pose, _ring(obstacle.radius, z)) for z in (-half, 0.0, half)]
        return [axis, *rings]
    if isinstance(obstacle, Plane):
        u, v = _normal_basis(obstacle.normal)
        centre = obstacle.offset * obstacle.normal  # the plane's point nearest the base
        square = [(-1, -1), (1, -1), (1, 1), (-1, 1), (-1, -1)]
        return [np.array([centre + PLANE_PATCH * (a * u + b * v) for a, b in square])]
    if isinstance(obstacle, Mesh):
        # Outlines of a sample of the faces: thousands of line artists would stall matplotlib,
        # and the translucent faces (_fill) show the shape.
        world = _apply(obstacle.pose, obstacle.vertices)
        faces = _subsample(obstacle.faces, MAX_MESH_OUTLINES)
        return [world[[*face, face[0]]] for face in faces]
    raise InvalidInput(
        f"scene: cannot draw {obstacle.name!r} of type {type(obstacle).__name__}; expected a "
        "Sphere, Box, Capsule, Cylinder, Plane, Mesh or PointCloud"
    )


def _subsample(rows: np.ndarray, limit: int) -> np.ndarray:
    """At most ``limit`` rows, evenly spread over the array (all of them when fewer)."""
    if len(rows) <= limit:
        return rows
    return rows[np.linspace(0, len(rows) - 1, limit).astype(np.int64)]


def _fill(ax: Axes3D, obstacle: Plane | Mesh, points: np.ndarray) -> None:
    """Translucent faces for a plane's patch or a mesh, whose outline alone reads poorly."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    if isinstance(obstacle, Plane):
        faces = [points[:4]]
    else:
        world = _apply(obstacle.pose, obstacle.vertices)
        faces = list(world[_subsample(obstacle.faces, MAX_MESH_FACES)])
    ax.add_collection3d(Poly3DCollection(faces, facecolor=OBSTACLE_COLOUR, alpha=0.15))


def _sphere_lines(centre: np.ndarray, radius: float) -> list[np.ndarray]:
    """A wireframe: 6 meridians and 5 parallels."""
    s = np.linspace(0.0, 2.0 * math.pi, 49)
    lines = []
    for lon in np.linspace(0.0, math.pi, 6, endpoint=False):
        lines.append(np.column_stack([np.cos(lon) * np.cos(s), np.sin(lon) * np.cos(s), np.sin(s)]))
    for lat in np.linspace(-60.0, 60.0, 5):
        z = math.sin(math.radians(lat))
        rho = math.cos(math.radians(lat))
        lines.append(np.column_stack([rho * np.cos(s), rho * np.sin(s), np.full(s.size, z)]))
    return [centre + radius * line for line in lines]


def _ring(radius: float, z: float) -> np.ndarray:
    s = np.linspace(0.0, 2.0 * math.pi, 49)
    return np.column_stack([radius * np.cos(s), radius * np.sin(s), np.full(s.size, z)])


def _apply(pose: np.ndarray, points: np.ndarray) -> np.ndarray:
    return points @ pose[:3, :3].T + pose[:3, 3]


def _normal_basis(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors spanning the plane normal to the unit vector n."""
    helper = np.eye(3)[int(np.argmin(np.abs(n)))]
    u = np.cross(n, helper)
    u /= np.linalg.norm(u)
    return u, np.cross(n, u)


def _fit_cube(ax: Axes3D, points: np.ndarray) -> None:
    """Equal scales on the three axes, so that circles look round and lengths compare."""
    points = points[np.isfinite(points).all(axis=1)]
    low, high = points.min(axis=0), points.max(axis=0)
    centre = 0.5 * (low + high)
    half = 0.55 * float((high - low).max())
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] - half, centre[2] + half)
    ax.set_box_aspect((1.0, 1.0, 1.0))


# ---------------------------------------------------------------- summary


def summary_figure(
    res: Resolution,
    arm: Arm,
    scene: Scene | None = None,
    path: str | PathLike[str] | None = None,
) -> Figure:
    """Four panels: the feasibility map, the joints, the clearance and a 3-D snapshot of the
    arm at the middle waypoint (marked by a dotted line in the time plots).

    Args:
        res: a resolution.
        arm: the arm it was resolved for.
        scene: the obstacles it was resolved among, or None.
        path: if given, the figure is saved there at 100 dpi (1400 × 1000 pixels), in the
            format of the extension (PNG for ``.png``).

    Returns:
        The figure.
    """
    from matplotlib.figure import Figure

    fig = Figure(figsize=(14.0, 10.0), dpi=100, layout="constrained")
    grid = fig.add_gridspec(2, 2)
    feasibility_ax = fig.add_subplot(grid[0, 0])
    joints_grid = grid[0, 1].subgridspec(7, 1)
    first = fig.add_subplot(joints_grid[0], sharex=feasibility_ax)
    joint_axes = [first, *(fig.add_subplot(joints_grid[j], sharex=first) for j in range(1, 7))]
    for a in joint_axes[:-1]:
        a.tick_params(labelbottom=False)
    # One time axis for the three time plots, so that the snapshot line lines up.
    clearance_ax = fig.add_subplot(grid[1, 0], sharex=feasibility_ax)
    arm_ax = fig.add_subplot(grid[1, 1], projection="3d")

    plot_feasibility(res, ax=feasibility_ax)
    plot_joints(res, arm, ax=joint_axes)
    plot_clearance(res, ax=clearance_ax)
    k = len(res.t) // 2
    for a in (feasibility_ax, clearance_ax, *joint_axes):
        a.axvline(res.t[k], color="gray", linestyle=":", linewidth=1.0)
    if np.isfinite(res.q[k]).all():
        plot_arm_3d(arm, res.q[k], scene=scene, ax=arm_ax)
        arm_ax.set_title(f"waypoint {k} at t = {res.t[k]:.3f} s")
    else:
        _fit_cube(arm_ax, _draw_scene(arm_ax, scene) if scene is not None else np.zeros((1, 3)))
        _note(arm_ax, f"no joint values at waypoint {k}")
    # A failed result's reason is on the report's second line; a solved one's title is enough.
    lines = res.report.splitlines()
    fig.suptitle("\n".join(lines[: 1 if res.ok else 2]))
    if path is not None:
        fig.savefig(path, dpi=fig.dpi)
    return fig


# ---------------------------------------------------------------- helpers


def _figure_and_axes(
    ax: Axes | None, figsize: tuple[float, float], projection: str | None = None
) -> tuple[Figure | SubFigure, Axes]:
    """The given axes and its figure, or a new figure (not registered with pyplot) and axes."""
    if ax is None:
        from matplotlib.figure import Figure

        fig = Figure(figsize=figsize, layout="constrained")
        return fig, fig.add_subplot(projection=projection)
    if projection is not None and ax.name != projection:
        raise InvalidInput(f"ax: expected axes with projection={projection!r}, got {ax.name!r}")
    return ax.figure, ax


def _note(ax: Axes, text: str) -> None:
    """A message in the middle of the axes, for panels with nothing to draw."""
    place = ax.text2D if ax.name == "3d" else ax.text
    place(0.5, 0.5, text, transform=ax.transAxes, ha="center", va="center", color="tab:red")
