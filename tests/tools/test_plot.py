"""Tests of resolver.plot: every figure draws, and what it draws matches the result.

The Agg backend is selected first, so the tests need no display; the functions themselves
never touch pyplot, which one test checks.
"""

from __future__ import annotations

import dataclasses
import math
import subprocess
import sys

import matplotlib

matplotlib.use("Agg")

import matplotlib.image
import numpy as np
import pytest
from matplotlib.figure import Figure
from matplotlib.image import AxesImage

import resolver as rs
from resolver.errors import InvalidInput
from resolver.tools.bench import line_path, workcell
from resolver.tools.plot import (
    ALPHA_BINS,
    plot_arm_3d,
    plot_clearance,
    plot_feasibility,
    plot_joints,
    summary_figure,
)

N = 100


@pytest.fixture(scope="module")
def arm() -> rs.Arm:
    return rs.Arm.iiwa14()


@pytest.fixture(scope="module")
def path(arm):
    return line_path(arm, N, 4.0)


@pytest.fixture(scope="module")
def crowded(arm, path) -> rs.Scene:
    """The workcell plus two spheres on the middle pose's elbow circle, away from the elbow
    resolve picks without them, so that obstacles forbid arcs next to the joints."""
    poses, times = path
    plain = rs.resolve(arm, poses, times, config=0)
    circle = arm.circle(poses[N // 2])
    chosen = circle.angle_of(plain.elbow[N // 2])
    balls = [
        rs.Sphere(0.05, circle.elbow(chosen + 2.2), name="orb"),
        rs.Sphere(0.04, circle.elbow(chosen + 0.9) + np.array([0.0, 0.0, 0.05]), name="bulb"),
    ]
    return rs.Scene([*workcell().obstacles, *balls])


@pytest.fixture(scope="module")
def solved(arm, path, crowded) -> rs.Resolution:
    res = rs.resolve(arm, *path, scene=crowded, config=0)
    assert res.ok
    return res


@pytest.fixture(scope="module")
def failed(arm) -> rs.Resolution:
    poses, times = line_path(arm, 20, 4.0)
    poses = poses.copy()
    poses[:, :3, 3] *= 3.0  # beyond the reach
    res = rs.resolve(arm, poses, times, config=0)
    assert res.status is rs.Status.UNREACHABLE
    return res


def causes(res: rs.Resolution) -> set[str]:
    return {c for w in res.feasibility.waypoints for c in w.forbidden_by}


def wrapped_degrees(alpha: np.ndarray) -> np.ndarray:
    """α in degrees in (−180, 180], computed independently of the plot module."""
    deg = np.degrees(alpha)
    out = np.mod(deg + 180.0, 360.0) - 180.0
    return np.where(out == -180.0, 180.0, out)


def alpha_line(fig: Figure):
    (line,) = [ln for ax in fig.axes for ln in ax.get_lines() if ln.get_gid() == "alpha"]
    return line


# ---------------------------------------------------------------- feasibility map


def test_feasibility_legend_has_one_entry_per_cause(solved):
    present = causes(solved)
    assert {"orb", "bulb"} <= present and any(c.startswith("joint ") for c in present)
    fig = plot_feasibility(solved)
    assert isinstance(fig, Figure)
    (ax,) = fig.axes
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert len(labels) == len(present)
    assert set(labels) == present
    # One image per cause, not a patch per arc.
    assert len([im for im in ax.get_images() if isinstance(im, AxesImage)]) == len(present)
    assert len(ax.patches) == 0
    fig.savefig(_null())


def test_feasibility_images_match_the_arcs(solved):
    fig = plot_feasibility(solved)
    (ax,) = fig.axes
    order = [t.get_text() for t in ax.get_legend().get_texts()]
    centres = -math.pi + (np.arange(ALPHA_BINS) + 0.5) * 2 * math.pi / ALPHA_BINS
    for image, cause in zip(ax.get_images(), order, strict=True):
        shaded = image.get_array()[..., 3] > 0  # opaque where forbidden: (bins, waypoints)
        assert shaded.shape == (ALPHA_BINS, N)
        for k in (0, N // 2, N - 1):
            arcs = solved.feasibility.waypoints[k].forbidden_by.get(cause, rs.ArcSet.empty())
            np.testing.assert_array_equal(shaded[:, k], arcs.contains(centres))
    assert ax.get_ylim() == (-180.0, 180.0)


def test_alpha_line_is_the_wrapped_alpha(solved):
    line = alpha_line(plot_feasibility(solved))
    np.testing.assert_allclose(line.get_ydata(), wrapped_degrees(solved.alpha), atol=1e-12)
    np.testing.assert_array_equal(line.get_xdata(), solved.t)


def test_alpha_line_breaks_where_it_wraps(solved):
    # Unwrapped α sweeping through +180° twice (the smoother may return α beyond ±π).
    alpha = np.linspace(2.5, 2.5 + 3.0 * math.pi, N)
    line = alpha_line(plot_feasibility(dataclasses.replace(solved, alpha=alpha)))
    x, y = np.asarray(line.get_xdata()), np.asarray(line.get_ydata())
    gaps = np.isnan(y)
    assert gaps.sum() == 2 and np.isnan(x[gaps]).all()
    assert (y[~gaps] > -180.0).all() and (y[~gaps] <= 180.0).all()
    np.testing.assert_allclose(y[~gaps], wrapped_degrees(alpha), atol=1e-9)
    np.testing.assert_array_equal(x[~gaps], solved.t)
    # Between breaks the line is continuous: no step longer than the sweep's own.
    for run in np.split(y, np.flatnonzero(gaps)):
        run = run[np.isfinite(run)]
        assert (np.abs(np.diff(run)) < 10.0).all()


def test_feasibility_with_uneven_times(solved):
    t = 4.0 * np.linspace(0.0, 1.0, N) ** 2
    fig = plot_feasibility(dataclasses.replace(solved, t=t))
    (ax,) = fig.axes
    left, right, _, _ = ax.get_images()[0].get_extent()
    assert left < t[0] and right > t[-1]
    fig.savefig(_null())


def test_feasibility_into_given_axes(solved):
    fig = Figure()
    ax = fig.add_subplot(1, 2, 2)
    assert plot_feasibility(solved, ax=ax) is fig
    assert ax.get_legend() is not None


def test_feasibility_without_a_map(failed):
    fig = plot_feasibility(failed)
    (ax,) = fig.axes
    assert ax.get_legend() is None
    assert any("unreachable" in t.get_text() for t in ax.texts)
    fig.savefig(_null())


# ---------------------------------------------------------------- joints and clearance


def test_joints_one_axes_per_joint(solved, arm):
    fig = plot_joints(solved, arm)
    assert len(fig.axes) == 7
    for j, ax in enumerate(fig.axes):
        data, *limits = ax.get_lines()
        np.testing.assert_allclose(data.get_ydata(), np.degrees(solved.q[:, j]))
        levels = sorted(line.get_ydata()[0] for line in limits)
        np.testing.assert_allclose(levels, np.degrees([arm.lower[j], arm.upper[j]]))
        assert all(line.get_linestyle() == "--" for line in limits)
    fig.savefig(_null())


def test_joints_on_one_axes(solved, arm):
    fig = Figure()
    ax = fig.add_subplot()
    assert plot_joints(solved, arm, ax=ax) is fig
    assert len([ln for ln in ax.get_lines() if ln.get_linestyle() == "--"]) == 14
    assert len(ax.get_legend().get_texts()) == 7


def test_joints_reject_a_wrong_number_of_axes(solved, arm):
    fig = Figure()
    with pytest.raises(InvalidInput, match="7"):
        plot_joints(solved, arm, ax=fig.subplots(3, 1))


def test_clearance(solved):
    fig = plot_clearance(solved, margin=0.03)
    (ax,) = fig.axes
    (curve,) = [ln for ln in ax.get_lines() if ln.get_gid() == "clearance"]
    np.testing.assert_array_equal(curve.get_ydata(), solved.clearance)
    levels = [ln.get_ydata()[0] for ln in ax.get_lines() if ln.get_linestyle() == "--"]
    assert levels == [0.03]
    fig.savefig(_null())


def test_clearance_default_margin_and_no_scene(arm, path):
    res = rs.resolve(arm, *path, config=0)
    fig = plot_clearance(res)
    (ax,) = fig.axes
    levels = [ln.get_ydata()[0] for ln in ax.get_lines() if ln.get_linestyle() == "--"]
    assert levels == [rs.ResolveOptions().obstacle_margin]
    assert any("unbounded" in t.get_text() for t in ax.texts)


# ---------------------------------------------------------------- 3-D snapshot


def every_kind_of_obstacle() -> rs.Scene:
    pose = np.eye(4)
    pose[:3, 3] = [0.5, 0.5, 0.3]
    tetra = np.array([[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0], [0, 0, 0.1]], dtype=float)
    return rs.Scene(
        [
            rs.Sphere(0.1, [0.4, 0.0, 0.9]),
            rs.Box([0.2, 0.1, 0.3], pose),
            rs.Capsule(0.03, 0.4, pose),
            rs.Cylinder(0.05, 0.2, np.eye(4)),
            rs.Plane([0.0, 0.0, 1.0], -0.2),
            rs.Mesh(tetra, np.array([[0, 1, 2], [0, 1, 3], [0, 2, 3], [1, 2, 3]]), pose),
            rs.PointCloud(np.random.default_rng(0).uniform(-0.1, 0.1, (20_000, 3)), 0.005, pose),
        ]
    )


def test_arm_3d(solved, arm):
    q = solved.q[N // 2]
    fig = plot_arm_3d(arm, q, scene=every_kind_of_obstacle())
    (ax,) = fig.axes
    assert ax.name == "3d"
    lines = ax.get_lines()
    links = {ln.get_label(): ln for ln in lines}
    for name, p0, p1, _ in arm.collision_capsules(q):
        x, y, z = links[name].get_data_3d()
        np.testing.assert_allclose(np.column_stack([x, y, z]), np.stack([p0, p1]))
        assert links[name].get_linewidth() > 3.0  # thick: a link, not an outline
    circle = arm.circle(arm.fk(q))
    ring = np.column_stack(links["redundancy circle"].get_data_3d())
    np.testing.assert_allclose(np.linalg.norm(ring - circle.center, axis=1), circle.radius)
    np.testing.assert_allclose((ring - circle.center) @ circle.axis, 0.0, atol=1e-12)
    # The elbow sits on its circle.
    _, elbow, _ = arm.joint_points(q)
    assert np.linalg.norm(ring - elbow, axis=1).min() < 0.02
    names = {t.get_text() for t in ax.texts}
    assert {"sphere_0", "box_1", "capsule_2", "cylinder_3", "plane_4", "mesh_5"} <= names
    assert "point_cloud_6" in names
    # The cloud is drawn as one scatter of at most MAX_CLOUD_POINTS of its 20,000 points.
    sizes = [len(c.get_offsets()) for c in ax.collections if type(c).__name__ == "Path3DCollection"]
    assert [n for n in sizes if n > 100] == [5000]
    fig.savefig(_null())


def test_arm_3d_needs_3d_axes(solved, arm):
    fig = Figure()
    with pytest.raises(InvalidInput, match="3d"):
        plot_arm_3d(arm, solved.q[0], ax=fig.add_subplot())


def test_arm_3d_circle_of_another_pose(solved, arm):
    T = arm.fk(solved.q[-1])
    fig = plot_arm_3d(arm, solved.q[0], T=T)
    (line,) = [ln for ln in fig.axes[0].get_lines() if ln.get_label() == "redundancy circle"]
    ring = np.column_stack(line.get_data_3d())
    circle = arm.circle(T)
    np.testing.assert_allclose(np.linalg.norm(ring - circle.center, axis=1), circle.radius)


# ---------------------------------------------------------------- summary


@pytest.mark.slow
def test_summary_figure_writes_a_png(solved, arm, crowded, tmp_path):
    out = tmp_path / "summary.png"
    fig = summary_figure(solved, arm, scene=crowded, path=out)
    assert isinstance(fig, Figure)
    assert out.stat().st_size > 10_000
    pixels = matplotlib.image.imread(out)
    width, height = fig.get_size_inches() * fig.dpi
    assert pixels.shape[:2] == (round(height), round(width)) == (1000, 1400)
    assert pixels[..., :3].std() > 0.05  # not a blank canvas
    names = {ax.name for ax in fig.axes}
    assert "3d" in names and len(fig.axes) == 1 + 7 + 1 + 1
    line = alpha_line(fig)
    np.testing.assert_allclose(line.get_ydata(), wrapped_degrees(solved.alpha), atol=1e-12)


def test_summary_without_path_or_scene(arm, path):
    res = rs.resolve(arm, *path, config=0)
    assert isinstance(summary_figure(res, arm), Figure)


@pytest.mark.slow
def test_summary_of_a_failed_result(failed, arm, tmp_path):
    out = tmp_path / "failed.png"
    fig = summary_figure(failed, arm, scene=workcell(), path=out)
    assert out.stat().st_size > 0
    assert "unreachable" in fig.get_suptitle()
    assert "too far" in fig.get_suptitle()


# ---------------------------------------------------------------- side effects


def test_no_pyplot_figures_are_left_open(solved, arm):
    import matplotlib.pyplot as plt

    before = plt.get_fignums()
    summary_figure(solved, arm)
    plot_feasibility(solved)
    plot_arm_3d(arm, solved.q[0])
    assert plt.get_fignums() == before


@pytest.mark.slow
def test_import_resolver_does_not_import_matplotlib():
    code = "import sys, resolver, resolver.tools.plot; print('matplotlib' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def _null():
    """A throw-away PNG target: rendering is part of what the tests check."""
    import io

    return io.BytesIO()
