"""The SRS chain's arithmetic, written once for plain floats and for numpy arrays.

Forward kinematics and the closed-form IK use only ``+``, ``*`` and the few functions in an
``Ops`` namespace, so the same code runs on Python floats (the fast single-pose path: numpy
costs about 1 µs per call on tiny arrays) and on (N,) arrays (the batch path).

Angles here are the *geometric* angles θᵢ = sᵢ·qᵢ, where sᵢ is the arm's joint sign, so that the
chain reads Tz(d_bs) Rz(θ1) Ry(θ2) Rz(θ3) Tz(d_se) Ry(θ4) Rz(θ5) Tz(d_ew) Ry(θ6) Rz(θ7) Tz(d_wf).
Rotations are flat row-major 9-tuples.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np

SINGULAR_TOL = 1e-12
"""Below this |sin| of q2 or q6 (times the link length for q2) the joint pair is aligned and the
preceding joint (q1 or q5) is arbitrary; it then takes its hint value (default 0)."""

REFERENCE_TOL = 1e-9
"""When the reference vector's component normal to the shoulder-wrist axis is shorter than this,
the arm's fallback reference is used instead."""


def _polar_float(y, x, tol=0.0, hint=0.0):
    """(atan2(y, x), cos, sin) of the direction (x, y); the hint angle where |(x, y)| ≤ tol."""
    r = math.hypot(x, y)
    if r > tol:
        return math.atan2(y, x), x / r, y / r
    return hint, math.cos(hint), math.sin(hint)


def _polar_array(y, x, tol=0.0, hint=0.0):
    r = np.hypot(x, y)
    regular = r > tol
    r = np.where(regular, r, 1.0)
    return (
        np.where(regular, np.arctan2(y, x), hint),
        np.where(regular, x / r, math.cos(hint)),
        np.where(regular, y / r, math.sin(hint)),
    )


FLOAT_OPS = SimpleNamespace(
    sin=math.sin,
    cos=math.cos,
    atan2=math.atan2,
    sqrt=math.sqrt,
    polar=_polar_float,
    where=lambda cond, a, b: a if cond else b,
    maximum=max,
    minimum=min,
)
ARRAY_OPS = SimpleNamespace(
    sin=np.sin,
    cos=np.cos,
    atan2=np.arctan2,
    sqrt=np.sqrt,
    polar=_polar_array,
    where=np.where,
    maximum=np.maximum,
    minimum=np.minimum,
)


def chain(ops, lengths, th):
    """Forward kinematics of the bare chain (no tool).

    Args:
        ops: ``FLOAT_OPS`` or ``ARRAY_OPS``.
        lengths: (d_bs, d_se, d_ew, d_wf) in m.
        th: the 7 geometric angles θ1..θ7 in rad (floats or equally shaped arrays).

    Returns:
        ``(R07, E, W, F)``: the flange rotation (9 entries, row-major), and the elbow, wrist and
        flange positions (3 entries each) in the base frame.
    """
    d_bs, d_se, d_ew, d_wf = lengths
    cos, sin = ops.cos, ops.sin
    x, y, z = upper_arm_frame(ops, th)
    E = (d_se * z[0], d_se * z[1], d_bs + d_se * z[2])
    x, z = _rot_y(x, z, cos(th[3]), sin(th[3]))
    W = (E[0] + d_ew * z[0], E[1] + d_ew * z[1], E[2] + d_ew * z[2])
    x, y = _rot_z(x, y, cos(th[4]), sin(th[4]))
    x, z = _rot_y(x, z, cos(th[5]), sin(th[5]))
    x, y = _rot_z(x, y, cos(th[6]), sin(th[6]))
    F = (W[0] + d_wf * z[0], W[1] + d_wf * z[1], W[2] + d_wf * z[2])
    R = (x[0], y[0], z[0], x[1], y[1], z[1], x[2], y[2], z[2])
    return R, E, W, F


def upper_arm_frame(ops, th):
    """Columns x, y, z of Rz(θ1) Ry(θ2) Rz(θ3), the frame of the upper arm in the model's
    base frame, from the geometric angles ``th`` (the first three are read)."""
    c1, s1 = ops.cos(th[0]), ops.sin(th[0])
    c2, s2 = ops.cos(th[1]), ops.sin(th[1])
    x = (c1 * c2, s1 * c2, -s2)
    y = (-s1, c1, 0.0 * s2)
    z = (c1 * s2, s1 * s2, c2)
    return (*_rot_z(x, y, ops.cos(th[2]), ops.sin(th[2])), z)


def _rot_z(x, y, c, s):
    """Post-multiply a frame by Rz: its x and y columns turn, z stays."""
    return (
        (c * x[0] + s * y[0], c * x[1] + s * y[1], c * x[2] + s * y[2]),
        (c * y[0] - s * x[0], c * y[1] - s * x[1], c * y[2] - s * x[2]),
    )


def _rot_y(x, z, c, s):
    """Post-multiply a frame by Ry: its z and x columns turn, y stays."""
    return (
        (c * x[0] - s * z[0], c * x[1] - s * z[1], c * x[2] - s * z[2]),
        (s * x[0] + c * z[0], s * x[1] + c * z[1], s * x[2] + c * z[2]),
    )


def circle_geometry(ops, lengths, flange):
    """The redundancy circle of a flange pose, without the reference basis.

    Args:
        flange: the flange pose as 12 entries (top three rows, row-major).

    Returns:
        ``(n, L, a, R, slack)``: the unit shoulder-wrist axis n, the distance L from shoulder to
        wrist (m), the distance a from the shoulder to the circle's centre along n, the radius
        R, and ``slack = (d_se + d_ew − L, L − |d_se − d_ew|)``, both ≥ 0 when reachable.
    """
    d_bs, d_se, d_ew, d_wf = lengths
    wx = flange[3] - d_wf * flange[2]
    wy = flange[7] - d_wf * flange[6]
    wz = flange[11] - d_wf * flange[10] - d_bs
    L = ops.sqrt(wx * wx + wy * wy + wz * wz)
    Ls = ops.maximum(L, 1e-300)
    n = (wx / Ls, wy / Ls, wz / Ls)
    # Heron's product: each factor is computed directly, so R stays accurate when the elbow is
    # nearly stretched or folded, where d_se² − a² would cancel.
    far = d_se + d_ew - L
    near1 = L - d_se + d_ew
    near2 = L + d_se - d_ew
    prod = ops.maximum(far, 0.0) * ops.maximum(near1, 0.0) * ops.maximum(near2, 0.0)
    R = ops.sqrt(prod * (L + d_se + d_ew)) / (2.0 * Ls)
    a = (d_se * d_se - d_ew * d_ew + L * L) / (2.0 * Ls)
    return n, L, a, R, (far, ops.minimum(near1, near2))


def reference_basis(ops, n, reference, fallback):
    """The circle's reference basis (e1, e2) for axis n.

    ``e1`` is the reference vector made normal to n; ``e2 = n × e1``. When the reference is
    parallel to n (within ``REFERENCE_TOL``) the fallback vector is used; it must be normal to
    the reference.
    """
    vx, vy, vz = reference
    vn = vx * n[0] + vy * n[1] + vz * n[2]
    px, py, pz = vx - vn * n[0], vy - vn * n[1], vz - vn * n[2]
    # Where the reference is (nearly) parallel to n, the fallback's normal part is added; both
    # parts are normal to n, and the fallback's dominates after normalising.
    use = (px * px + py * py + pz * pz) < REFERENCE_TOL * REFERENCE_TOL
    fx, fy, fz = fallback
    fn = fx * n[0] + fy * n[1] + fz * n[2]
    px = px + use * (fx - fn * n[0])
    py = py + use * (fy - fn * n[1])
    pz = pz + use * (fz - fn * n[2])
    norm = ops.sqrt(px * px + py * py + pz * pz)
    e1 = (px / norm, py / norm, pz / norm)
    return e1, _cross(n, e1)


def _cross(a, b):
    return (
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    )


def solve(ops, lengths, flange, geometry, e1, e2, cos_a, sin_a, branch, hint1, hint5):
    """Closed-form IK of the bare chain at one redundancy angle (the seed's eqs. 10–19).

    Each angle is extracted in the frame of the angles already found, so rounding in one angle
    is absorbed by the next and FK closure holds to machine precision, also near singularities.
    Cosines and sines come straight from the vector components, one ``atan2`` per joint.

    Args:
        flange: the flange pose as 12 entries (top three rows, row-major).
        geometry: the output of :func:`circle_geometry` for that pose.
        e1, e2: the circle's reference basis.
        cos_a, sin_a: cos and sin of the redundancy angle α.
        branch: (t2, t4, t6), the signs of the *geometric* angles θ2, θ4, θ6.
        hint1, hint5: θ1 and θ5 to use where they are arbitrary (upper arm along the base z
            axis; wrist aligned, θ6 = 0).

    Returns:
        The 7 geometric angles θ1..θ7 in rad.
    """
    _, d_se, d_ew, _ = lengths
    polar = ops.polar
    n, L, a, R, _ = geometry
    t2, t4, t6 = branch
    # Elbow offset from the axis, w ⊥ n, and the upper arm u = E − S.
    w = (
        cos_a * e1[0] + sin_a * e2[0],
        cos_a * e1[1] + sin_a * e2[1],
        cos_a * e1[2] + sin_a * e2[2],
    )
    ux, uy, uz = a * n[0] + R * w[0], a * n[1] + R * w[1], a * n[2] + R * w[2]

    # θ1, θ2 from the upper arm (eqs. 10-11).
    th1, c1, s1 = polar(t2 * uy, t2 * ux, SINGULAR_TOL * d_se, hint1)
    th2, c2, s2 = polar(t2 * abs(c1 * ux + s1 * uy), uz)

    # θ3 from the arm plane. Its normal y3 = t4 (w × n) is defined even when the elbow is
    # stretched (R = 0), which keeps α meaningful there: it turns the shoulder frame about n.
    y3x = t4 * (w[1] * n[2] - w[2] * n[1])
    y3y = t4 * (w[2] * n[0] - w[0] * n[2])
    y3z = t4 * (w[0] * n[1] - w[1] * n[0])
    th3 = ops.atan2(s2 * y3z - c2 * (c1 * y3x + s1 * y3y), c1 * y3y - s1 * y3x)
    # θ4 from the triangle S-E-W: cos by the law of cosines, |sin| = 2·area / (d_se d_ew).
    c4 = (L * L - d_se * d_se - d_ew * d_ew) / (2.0 * d_se * d_ew)
    s4 = t4 * L * R / (d_se * d_ew)
    th4 = ops.atan2(s4, c4)

    # Frame 3 is (y3 × z3, y3, z3) with z3 along the upper arm; frame 4 turns it by θ4 about y.
    z3x, z3y, z3z = c1 * s2, s1 * s2, c2
    x3x, x3y, x3z = y3y * z3z - y3z * z3y, y3z * z3x - y3x * z3z, y3x * z3y - y3y * z3x
    x4x, x4y, x4z = c4 * x3x - s4 * z3x, c4 * x3y - s4 * z3y, c4 * x3z - s4 * z3z
    z4x, z4y, z4z = s4 * x3x + c4 * z3x, s4 * x3y + c4 * z3y, s4 * x3z + c4 * z3z

    # θ5, θ6 from the hand direction in frame 4 (eqs. 15-17).
    zfx, zfy, zfz = flange[2], flange[6], flange[10]
    hx = x4x * zfx + x4y * zfy + x4z * zfz
    hy = y3x * zfx + y3y * zfy + y3z * zfz
    hz = z4x * zfx + z4y * zfy + z4z * zfz
    th5, c5, s5 = polar(t6 * hy, t6 * hx, SINGULAR_TOL, hint5)
    th6, c6, s6 = polar(t6 * abs(c5 * hx + s5 * hy), hz)

    # θ7 from the flange x axis in frame 6 (eqs. 18-19): x6 = c6 x5 − s6 z4, y6 = y5.
    xfx, xfy, xfz = flange[0], flange[4], flange[8]
    x4f = x4x * xfx + x4y * xfy + x4z * xfz
    y4f = y3x * xfx + y3y * xfy + y3z * xfz
    z4f = z4x * xfx + z4y * xfy + z4z * xfz
    th7 = ops.atan2(c5 * y4f - s5 * x4f, c6 * (c5 * x4f + s5 * y4f) - s6 * z4f)
    return th1, th2, th3, th4, th5, th6, th7


def arm_plane(ops, lengths, th, t4):
    """The elbow's offset direction w (unit, ⊥ the shoulder-wrist axis) at geometric angles th.

    It is ``t4 · (n × y3)``, with y3 the y axis of frame 3 and t4 the branch sign of θ4 (from the
    sign of q4, where 0 counts as +), so it stays defined when the elbow is stretched.

    Returns:
        ``(w, W)``: the offset direction and the wrist position.
    """
    d_bs, d_se, d_ew, _ = lengths
    x, y, z = upper_arm_frame(ops, th)
    c4, s4 = ops.cos(th[3]), ops.sin(th[3])
    W = (
        d_se * z[0] + d_ew * (s4 * x[0] + c4 * z[0]),
        d_se * z[1] + d_ew * (s4 * x[1] + c4 * z[1]),
        d_bs + d_se * z[2] + d_ew * (s4 * x[2] + c4 * z[2]),
    )
    nx, ny, nz = W[0], W[1], W[2] - d_bs
    norm = ops.maximum(ops.sqrt(nx * nx + ny * ny + nz * nz), 1e-300)
    n = (nx / norm, ny / norm, nz / norm)
    w = _cross(n, y)
    return (t4 * w[0], t4 * w[1], t4 * w[2]), W
