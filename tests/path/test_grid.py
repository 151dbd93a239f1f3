"""The grid DP's band of α steps: the shoulder-frame bound keeps every speed-feasible edge, so
the DP over it finds the same optimum as over every step the elbow bound allows."""

from __future__ import annotations

import math

import numpy as np
import pytest

import resolver as rs
from resolver.model.kinematics import ARRAY_OPS, upper_arm_frame
from resolver.path import grid
from resolver.path.context import build_context, path_frame

TWO_PI = 2.0 * math.pi


def _joint_path(arm: rs.Arm, q_from, q_to, N: int, seconds: float):
    """Poses along a straight line in joint space, and their times."""
    s = np.linspace(0.0, 1.0, N)[:, None]
    q = (1.0 - s) * np.asarray(q_from) + s * np.asarray(q_to)
    return arm.fk(q), np.linspace(0.0, seconds, N), q[0]


def _stretched(arm: rs.Arm):
    """Through an almost straight elbow (q4 near 0: a tiny elbow circle), fast enough that the
    speed limits bind: the elbow bound of the α step is loose there."""
    return _joint_path(
        arm, [0.3, 0.6, -0.2, -0.35, 0.4, 0.8, 0.1], [0.9, 0.4, 0.5, -0.04, -0.3, 1.1, 0.6], 40, 1.2
    )


def _ordinary(arm: rs.Arm):
    return _joint_path(
        arm, [-0.4, 0.7, 0.3, -1.4, 0.2, 0.9, -0.5], [0.5, 0.5, -0.4, -1.0, -0.6, 1.2, 0.4], 40, 4.0
    )


def _nodes(ctx, bins: int) -> np.ndarray:
    """Joint values (N, bins, 7) at the grid α = −π + 2πb/bins."""
    alphas = -math.pi + TWO_PI * np.arange(bins) / bins
    N = len(ctx.times)
    return np.stack([ctx.functions.q(np.full(N, a)) for a in alphas], axis=1)


def _widest_feasible_step(Q: np.ndarray, limits: np.ndarray) -> int:
    """Exhaustively, over every pair of bins at every step: the largest |bin step| of an edge
    within the speed limits (0 when only staying put, or nothing, keeps them)."""
    N, bins, _ = Q.shape
    widest = 0
    shift = np.arange(bins)[None, :] - np.arange(bins)[:, None]
    steps = np.abs((shift + bins // 2) % bins - bins // 2)
    for k in range(N - 1):
        delta = np.abs((Q[k + 1][None, :, :] - Q[k][:, None, :] + math.pi) % TWO_PI - math.pi)
        ok = (delta <= limits[k]).all(axis=2)
        if ok.any():
            widest = max(widest, int(steps[ok].max()))
    return widest


def test_alpha_turns_the_upper_arm_frame_by_exactly_its_change():
    arm = rs.Arm.iiwa14()
    rng = np.random.default_rng(3)
    T = arm.fk([0.2, 0.8, -0.3, -1.2, 0.5, 0.7, -0.2])
    for _ in range(20):
        a, b = rng.uniform(-math.pi, math.pi, 2)
        frames = []
        for alpha in (a, b):
            q = arm.ik(T, alpha, 0)
            th = (np.asarray(q) * np.asarray(arm.signs))[:, None]
            frames.append([np.array(column)[:, 0] for column in upper_arm_frame(ARRAY_OPS, th)])
        trace = sum(float(x @ y) for x, y in zip(*frames, strict=True))
        angle = math.acos(max(-1.0, min(1.0, 0.5 * (trace - 1.0))))
        assert angle == pytest.approx(abs((b - a + math.pi) % TWO_PI - math.pi), abs=1e-7)


@pytest.mark.parametrize("make", [_stretched, _ordinary])
def test_the_shoulder_band_holds_every_speed_feasible_edge(make):
    arm = rs.Arm.iiwa14()
    poses, times, q0 = make(arm)
    ctx = build_context(path_frame(arm, poses, times), arm.config_of(q0))
    bins = 120
    Q = _nodes(ctx, bins)
    limits = arm.velocity * ctx.cost.dt[:, None]
    band = grid._shoulder_band(arm, Q, np.ones(Q.shape[:2], dtype=bool), limits)
    widest = _widest_feasible_step(Q, limits)
    assert 1 <= widest <= band
    elbow_band = math.ceil(float(ctx.steps.max()) / (TWO_PI / bins))
    if make is _stretched:
        # The case the bound is for: the elbow's allows several times the steps.
        assert elbow_band >= 3 * band


@pytest.mark.parametrize("make", [_stretched, _ordinary])
def test_the_band_leaves_the_grid_optimum_unchanged(make, monkeypatch):
    arm = rs.Arm.iiwa14()
    poses, times, q0 = make(arm)
    frame = path_frame(arm, poses, times)
    ctx = build_context(frame, arm.config_of(q0))
    banded = grid.grid_alpha(ctx, 120)
    monkeypatch.setattr(grid, "_shoulder_band", lambda *args: 120)
    full = grid.grid_alpha(ctx, 120)
    assert (banded.alpha is None) == (full.alpha is None)
    assert banded.failed_at == full.failed_at
    if full.alpha is not None:
        np.testing.assert_allclose(banded.alpha, full.alpha, atol=1e-12)
