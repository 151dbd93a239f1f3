"""Shared arms and independent reference implementations for the kinematics tests.

The references here never call resolver's kinematics: forward kinematics is a product of
exponentials built with scipy's rotation-vector exponential, and the redundancy circle is
computed directly from the design document's formulas with numpy.
"""

from __future__ import annotations

import math
import os

# One BLAS thread per test process (unless the caller set otherwise), as resolver's own batch
# workers do (resolver.tools.batch.engine.THREAD_VARIABLES): the suite runs two xdist workers
# on two cores, and OpenBLAS's two threads per worker then spin against the other worker. On
# this 2-core machine, with the other core busy, test_box_qp_leaves_a_long_pressed_stretch_at_once
# took 21.4 s with two threads and 6.8 s with one (its scipy BVLS reference is all LAPACK).
# Set before numpy and scipy are first imported (nothing imports them before this conftest);
# subprocesses of the tests inherit it.
for _name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_name, "1")

import numpy as np  # noqa: E402
from scipy.spatial.transform import Rotation  # noqa: E402

import resolver as rs  # noqa: E402

PI = math.pi
TAU = 2.0 * math.pi

CUSTOM_SIGNS = (-1, 1, -1, 1, 1, -1, 1)
CUSTOM_LOWER = np.array([-2.9, -1.8, -2.5, -2.0, -2.8, -1.9, -3.0])
CUSTOM_UPPER = np.array([2.6, 2.0, 2.9, 1.7, 2.4, 2.1, 2.8])


def custom_tool() -> np.ndarray:
    """A non-trivial flange-to-TCP transform: a rotation and a ~0.11 m offset."""
    tool = np.eye(4)
    tool[:3, :3] = Rotation.from_rotvec([0.3, -0.5, 0.7]).as_matrix()
    tool[:3, 3] = [0.1, 0.02, 0.05]
    return tool


def custom_arm(**overrides) -> rs.Arm:
    """An SRS arm with other lengths, other joint signs, asymmetric limits and a tool."""
    kwargs = dict(
        d_bs=0.30,
        d_se=0.45,
        d_ew=0.38,
        d_wf=0.15,
        signs=CUSTOM_SIGNS,
        lower=CUSTOM_LOWER,
        upper=CUSTOM_UPPER,
        velocity=np.full(7, 2.0),
        tool=custom_tool(),
        name="custom",
    )
    kwargs.update(overrides)
    return rs.Arm(**kwargs)


ARM_FACTORIES = {"iiwa14": rs.Arm.iiwa14, "iiwa7": rs.Arm.iiwa7, "custom": custom_arm}
ARM_NAMES = tuple(ARM_FACTORIES)


def random_q(arm: rs.Arm, rng: np.random.Generator, n: int) -> np.ndarray:
    """(n, 7) joint values uniformly within the arm's limits."""
    return rng.uniform(np.asarray(arm.lower), np.asarray(arm.upper), size=(n, 7))


def wrap(angle):
    """Angles wrapped into [-pi, pi) (for comparing angles modulo 2 pi)."""
    return (np.asarray(angle) + PI) % TAU - PI


def max_abs(a, b) -> float:
    return float(np.max(np.abs(np.asarray(a, dtype=float) - np.asarray(b, dtype=float))))


# ---------------------------------------------------------------- product of exponentials


def _joint_axes(arm: rs.Arm) -> tuple[np.ndarray, np.ndarray]:
    """Unit joint axes (times the joint signs) and a point on each, in the zero pose."""
    z, y = np.array([0.0, 0.0, 1.0]), np.array([0.0, 1.0, 0.0])
    h_s = arm.d_bs
    h_e = h_s + arm.d_se
    h_w = h_e + arm.d_ew
    axes = np.array([z, y, z, y, z, y, z]) * np.asarray(arm.signs, dtype=float)[:, None]
    heights = [0.0, h_s, h_s, h_e, h_e, h_w, h_w]
    points = np.array([[0.0, 0.0, h] for h in heights])
    return axes, points


def _screw(axis: np.ndarray, point: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """exp([S] θ) for a revolute joint about ``axis`` through ``point``: (N, 4, 4)."""
    R = Rotation.from_rotvec(theta[:, None] * axis[None, :]).as_matrix()
    T = np.zeros((theta.shape[0], 4, 4))
    T[:, :3, :3] = R
    T[:, :3, 3] = point - R @ point
    T[:, 3, 3] = 1.0
    return T


def _home(arm: rs.Arm) -> np.ndarray:
    M = np.eye(4)
    M[2, 3] = arm.d_bs + arm.d_se + arm.d_ew + arm.d_wf
    if arm.tool is not None:
        M = M @ np.asarray(arm.tool)
    return M


def poe_fk(arm: rs.Arm, q) -> np.ndarray:
    """Independent TCP pose(s): (7,) -> (4, 4), (N, 7) -> (N, 4, 4)."""
    Q = np.atleast_2d(np.asarray(q, dtype=float))
    axes, points = _joint_axes(arm)
    T = np.broadcast_to(np.eye(4), (Q.shape[0], 4, 4)).copy()
    for i in range(7):
        T = T @ _screw(axes[i], points[i], Q[:, i])
    T = T @ _home(arm)
    return T[0] if np.ndim(q) == 1 else T


def poe_points(arm: rs.Arm, q) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Independent shoulder, elbow and wrist centres, (N, 3) each (or (3,) for (7,))."""
    Q = np.atleast_2d(np.asarray(q, dtype=float))
    axes, points = _joint_axes(arm)
    T = np.broadcast_to(np.eye(4), (Q.shape[0], 4, 4)).copy()
    out = {}
    for i in range(7):
        T = T @ _screw(axes[i], points[i], Q[:, i])
        if i == 2:  # the elbow moves with joints 1-3 only
            out["E"] = T[:, :3, :3] @ points[3] + T[:, :3, 3]
        if i == 4:  # the wrist with joints 1-5
            out["W"] = T[:, :3, :3] @ points[5] + T[:, :3, 3]
    S = np.broadcast_to(points[1], out["E"].shape).copy()
    if np.ndim(q) == 1:
        return S[0], out["E"][0], out["W"][0]
    return S, out["E"], out["W"]


# ---------------------------------------------------------------- redundancy circle


def flange_of(arm: rs.Arm, T: np.ndarray) -> np.ndarray:
    """Flange pose(s) of TCP pose(s) T."""
    T = np.asarray(T, dtype=float)
    if arm.tool is None:
        return T
    return T @ np.linalg.inv(np.asarray(arm.tool))


def reference_circle(arm: rs.Arm, T: np.ndarray, reference=None) -> dict:
    """The redundancy circle straight from the design document's formulas (one pose)."""
    F = flange_of(arm, T)
    S = np.array([0.0, 0.0, arm.d_bs])
    W = F[:3, 3] - arm.d_wf * F[:3, 2]
    x = W - S
    L = float(np.linalg.norm(x))
    n = x / L
    a = (arm.d_se**2 - arm.d_ew**2 + L**2) / (2.0 * L)
    R = math.sqrt(max(arm.d_se**2 - a**2, 0.0))
    v = np.asarray(arm.reference if reference is None else reference, dtype=float)
    e1 = v - (v @ n) * n
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    return dict(S=S, W=W, L=L, n=n, a=a, R=R, M=S + a * n, e1=e1, e2=e2)


def reference_alpha(arm: rs.Arm, q: np.ndarray) -> np.ndarray:
    """α of joint values (N, 7) from the independent elbow/wrist points and the design's basis."""
    S, E, W = poe_points(arm, np.atleast_2d(q))
    v = np.asarray(arm.reference, dtype=float)
    x = W - S
    L = np.linalg.norm(x, axis=1)
    n = x / L[:, None]
    a = (arm.d_se**2 - arm.d_ew**2 + L**2) / (2.0 * L)
    M = S + a[:, None] * n
    e1 = v[None, :] - (n @ v)[:, None] * n
    e1 /= np.linalg.norm(e1, axis=1)[:, None]
    e2 = np.cross(n, e1)
    d = E - M
    return np.arctan2(np.sum(d * e2, axis=1), np.sum(d * e1, axis=1))


def pose(R: np.ndarray, p) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = p
    return T


def pose_with_wrist(arm: rs.Arm, W, R) -> np.ndarray:
    """The TCP pose whose wrist centre is W and whose flange rotation is R."""
    F = pose(R, np.asarray(W, dtype=float) + arm.d_wf * np.asarray(R)[:, 2])
    return F if arm.tool is None else F @ np.asarray(arm.tool)
