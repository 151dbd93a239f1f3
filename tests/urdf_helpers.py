"""URDF descriptions written for the tests, and an independent forward kinematics of a URDF.

The forward kinematics here reads the XML with the standard library's ElementTree (not
yourdfpy, which resolver uses) and composes each joint's origin (xyz, then rpy as
Rz(yaw) Ry(pitch) Rx(roll)) and its rotation about the axis (Rodrigues) from the base link to
the tip link. It shares no code with resolver.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

PI = math.pi
DEG = PI / 180.0


# ---------------------------------------------------------------- writing URDFs


def joint(name, parent, child, xyz=(0, 0, 0), rpy=(0, 0, 0), axis=(0, 0, 1), kind="revolute",
          lower=-2.9, upper=2.9, velocity=1.5, effort=100.0):  # fmt: skip
    """One joint's description as a dict (angles in rad, lengths in m)."""
    return dict(
        name=name, parent=parent, child=child, xyz=xyz, rpy=rpy, axis=axis, kind=kind,
        lower=lower, upper=upper, velocity=velocity, effort=effort,
    )  # fmt: skip


def urdf_text(robot: str, joints: list[dict], collision: dict | None = None) -> str:
    """The URDF XML of a robot made of the given joints (links named by the joints' ends)."""
    links = []
    for j in joints:
        for end in (j["parent"], j["child"]):
            if end not in links:
                links.append(end)
    out = [f'<?xml version="1.0"?>\n<robot name="{robot}">']
    for link in links:
        body = ""
        if collision and link in collision:
            # (radius, length[, xyz, rpy]) of a collision cylinder, or the string "mesh".
            spec = collision[link]
            if spec == "mesh":
                geometry = '<mesh filename="package://arm/link.stl"/>'
                origin = ""
            else:
                r, length, *place = spec
                xyz, rpy = place if place else ((0, 0, 0), (0, 0, 0))
                geometry = f'<cylinder radius="{r}" length="{length}"/>'
                origin = (
                    f'<origin xyz="{" ".join(map(str, xyz))}" rpy="{" ".join(map(str, rpy))}"/>'
                )
            body = f"<collision>{origin}<geometry>{geometry}</geometry></collision>"
        out.append(f'  <link name="{link}">{body}</link>')
    for j in joints:
        xyz = " ".join(repr(float(v)) for v in j["xyz"])
        rpy = " ".join(repr(float(v)) for v in j["rpy"])
        axis = " ".join(repr(float(v)) for v in j["axis"])
        lines = [
            f'  <joint name="{j["name"]}" type="{j["kind"]}">',
            f'    <parent link="{j["parent"]}"/>',
            f'    <child link="{j["child"]}"/>',
            f'    <origin xyz="{xyz}" rpy="{rpy}"/>',
        ]
        if j["kind"] != "fixed":
            lines.append(f'    <axis xyz="{axis}"/>')
            attrs = []
            if j["kind"] == "revolute":
                attrs += [f'lower="{float(j["lower"])!r}"', f'upper="{float(j["upper"])!r}"']
            if j["velocity"] is not None:
                attrs.append(f'velocity="{float(j["velocity"])!r}"')
            if j["effort"] is not None:
                attrs.append(f'effort="{float(j["effort"])!r}"')
            lines.append(f"    <limit {' '.join(attrs)}/>")
        lines.append("  </joint>")
        out.extend(lines)
    out.append("</robot>\n")
    return "\n".join(out)


IIWA_LIMITS = np.radians([170, 120, 170, 120, 170, 120, 175])
IIWA14_SPEEDS = np.radians([85, 85, 100, 75, 130, 135, 135])
IIWA7_SPEEDS = np.radians([98, 98, 100, 130, 140, 180, 180])


def iiwa14_ros() -> str:
    """An LBR iiwa 14 R820 in the usual ROS layout: link frames at the joints, turned by
    ±90° between joints so that every joint turns about its own z, and a fixed flange link
    0.045 m beyond joint 7 (0.126 m beyond the wrist)."""
    h = PI / 2
    rows = [
        ("iiwa_joint_1", (0, 0, 0.1575), (0, 0, 0)),
        ("iiwa_joint_2", (0, 0, 0.2025), (h, 0, PI)),
        ("iiwa_joint_3", (0, 0.2045, 0), (h, 0, PI)),
        ("iiwa_joint_4", (0, 0, 0.2155), (h, 0, 0)),
        ("iiwa_joint_5", (0, 0.1845, 0), (-h, PI, 0)),
        ("iiwa_joint_6", (0, 0, 0.2155), (h, 0, 0)),
        ("iiwa_joint_7", (0, 0.081, 0), (-h, PI, 0)),
    ]
    joints = [
        joint(name, f"iiwa_link_{i}", f"iiwa_link_{i + 1}", xyz, rpy, (0, 0, 1),
              lower=-IIWA_LIMITS[i], upper=IIWA_LIMITS[i], velocity=IIWA14_SPEEDS[i], effort=300)
        for i, (name, xyz, rpy) in enumerate(rows)
    ]  # fmt: skip
    joints.append(
        joint("iiwa_joint_ee", "iiwa_link_7", "iiwa_link_ee", (0, 0, 0.045), kind="fixed")
    )
    # A world link above the arm's base, as many descriptions have.
    joints.insert(0, joint("world_fixed", "world", "iiwa_link_0", kind="fixed"))
    return urdf_text("iiwa14", joints)


def straight(
    robot, heights, axes, limits, speeds, lateral=None, tip=0.0, base=None, collision=None
) -> str:
    """An arm whose link frames stay parallel to the base: joint i at height heights[i] above
    the base (m) plus lateral[i] (3,), turning about axes[i]; a fixed tip link ``tip`` above
    joint 7's height. ``base`` (xyz, rpy) puts a fixed mount between 'world' and link 0."""
    lateral = np.zeros((7, 3)) if lateral is None else np.asarray(lateral, dtype=float)
    position = np.zeros(3)
    joints = []
    if base is not None:
        joints.append(joint("mount", "world", "link_0", base[0], base[1], kind="fixed"))
    for i in range(7):
        target = np.array([0.0, 0.0, heights[i]]) + lateral[i]
        joints.append(
            joint(f"joint_{i + 1}", f"link_{i}", f"link_{i + 1}", target - position, (0, 0, 0),
                  axes[i], lower=-limits[i], upper=limits[i], velocity=speeds[i])
        )  # fmt: skip
        position = target
    top = np.array([0.0, 0.0, heights[6] + tip])
    joints.append(joint("joint_flange", "link_7", "flange", top - position, kind="fixed"))
    return urdf_text(robot, joints, collision)


def iiwa7_offset_wrist() -> str:
    """An LBR iiwa 7 R800 whose joint 5 sits 0.21 m below the wrist and joint 6 0.06 m to its
    side, each along its own axis (as some descriptions place them); still SRS."""
    heights = (0.15, 0.34, 0.55, 0.74, 0.93, 1.14, 1.2)
    axes = [(0, 0, 1), (0, 1, 0), (0, 0, 1), (0, -1, 0), (0, 0, 1), (0, 1, 0), (0, 0, 1)]
    lateral = np.zeros((7, 3))
    lateral[5] = (0.0, 0.06, 0.0)
    return straight("iiwa7_offset", heights, axes, IIWA_LIMITS, IIWA7_SPEEDS, lateral, 0.066)


def sia10f_like(collision: dict | None = None) -> str:
    """A Yaskawa SIA10F-like chain: axes z, y, z, −y, −z, −y, −z, lengths 0.36 m; optional
    collision cylinders per link (see :func:`urdf_text`)."""
    heights = (0.2, 0.36, 0.5, 0.72, 0.9, 1.08, 1.12)
    axes = [(0, 0, 1), (0, 1, 0), (0, 0, 1), (0, -1, 0), (0, 0, -1), (0, -1, 0), (0, 0, -1)]
    limits = np.radians([180, 110, 170, 130, 180, 110, 180])
    speeds = np.radians([130, 130, 170, 130, 200, 200, 400])
    return straight("sia10f_like", heights, axes, limits, speeds, tip=0.115, collision=collision)


OFFSETS = np.array([0.3, 0.4, -0.7, 1.1, 0.5, -0.9, 0.6])
"""The joint zero offsets (rad) built into :func:`offset_rotated`; joint 1's and joint 7's are
absorbed by the base and the tool, so only joints 2-6 show as offsets."""

OFFSET_SIGNS = (1, -1, 1, 1, -1, 1, -1)
OFFSET_LENGTHS = (0.31, 0.42, 0.39, 0.13)
MOUNT = ((0.5, -0.2, 0.8), (0.3, -0.4, 1.1))


def offset_rotated() -> str:
    """An SRS arm (other lengths and signs) whose URDF zero has every joint turned by OFFSETS
    about its own axis relative to the model's straight-up zero, on a base turned and shifted
    by MOUNT; joint 6's frame sits 5 cm along its axis off the wrist.

    The joint frames are laid out along the model chain at the bent zero pose, each joint
    turning about its local z or y times its sign, and each URDF origin is the previous frame's
    inverse times the next.
    """
    d_bs, d_se, d_ew, d_wf = OFFSET_LENGTHS
    s = OFFSET_SIGNS
    th = [s[i] * OFFSETS[i] for i in range(7)]
    mount = _pose(MOUNT[1], MOUNT[0])
    A = mount
    frames, axes = [], []
    steps = [
        (_tz(0.4 * d_bs), "z", _tz(d_bs) @ _rz4(th[0])),
        (np.eye(4), "y", _ry4(th[1])),
        (_tz(0.5 * d_se), "z", _rz4(th[2]) @ _tz(d_se)),
        (np.eye(4), "y", _ry4(th[3])),
        (_tz(0.45 * d_ew), "z", _rz4(th[4]) @ _tz(d_ew)),
        (_ty(0.05), "y", _ry4(th[5])),
        (_tz(0.07), "z", _rz4(th[6]) @ _tz(d_wf)),
    ]
    for i, (at, axis, move) in enumerate(steps):
        frames.append(A @ at)
        axes.append((0, 0, s[i]) if axis == "z" else (0, s[i], 0))
        A = A @ move
    tip = A @ _pose((0.2, -0.1, 0.3), (0.01, 0.0, 0.04))
    joints = [joint("mount", "world", "link_0", MOUNT[0], MOUNT[1], kind="fixed")]
    previous, parent = mount, "link_0"
    for i, F in enumerate(frames):
        origin = np.linalg.inv(previous) @ F
        joints.append(
            joint(f"j{i + 1}", parent, f"link_{i + 1}", origin[:3, 3], _to_rpy(origin[:3, :3]),
                  axes[i], lower=-2.8, upper=2.8, velocity=1.7 + 0.1 * i)
        )  # fmt: skip
        previous, parent = F, f"link_{i + 1}"
    origin = np.linalg.inv(previous) @ tip
    joints.append(
        joint("jt", parent, "tool0", origin[:3, 3], _to_rpy(origin[:3, :3]), kind="fixed")
    )
    return urdf_text("offset_rotated", joints)


def _pose(rpy, xyz) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = _rpy(rpy)
    T[:3, 3] = xyz
    return T


def _tz(d: float) -> np.ndarray:
    return _pose((0, 0, 0), (0, 0, d))


def _ty(d: float) -> np.ndarray:
    return _pose((0, 0, 0), (0, d, 0))


def _rz4(t: float) -> np.ndarray:
    return _pose((0, 0, t), (0, 0, 0))


def _ry4(t: float) -> np.ndarray:
    return _pose((0, t, 0), (0, 0, 0))


def panda_like() -> str:
    """A Franka Panda-like chain (Craig's convention): 8.25 cm between the axes of joints 3 and 4
    and of joints 4 and 5, 8.8 cm at joint 7. Not SRS."""
    h = PI / 2
    rows = [
        ((0, 0, 0.333), (0, 0, 0)),
        ((0, 0, 0), (-h, 0, 0)),
        ((0, -0.316, 0), (h, 0, 0)),
        ((0.0825, 0, 0), (h, 0, 0)),
        ((-0.0825, 0.384, 0), (-h, 0, 0)),
        ((0, 0, 0), (h, 0, 0)),
        ((0.088, 0, 0), (h, 0, 0)),
    ]
    joints = [
        joint(f"panda_joint{i + 1}", f"panda_link{i}", f"panda_link{i + 1}", xyz, rpy)
        for i, (xyz, rpy) in enumerate(rows)
    ]
    joints.append(joint("panda_joint8", "panda_link7", "panda_link8", (0, 0, 0.107), kind="fixed"))
    return urdf_text("panda_like", joints)


def drifted_wrist(drift: float = 0.012) -> str:
    """The iiwa 7 with joint 7's axis moved ``drift`` m sideways off the wrist: near-SRS."""
    heights = (0.15, 0.34, 0.55, 0.74, 0.93, 1.14, 1.2)
    axes = [(0, 0, 1), (0, 1, 0), (0, 0, 1), (0, -1, 0), (0, 0, 1), (0, 1, 0), (0, 0, 1)]
    lateral = np.zeros((7, 3))
    lateral[6] = (drift, 0.0, 0.0)
    return straight("near_srs", heights, axes, IIWA_LIMITS, IIWA7_SPEEDS, lateral, 0.066)


def tilted_elbow(degrees: float = 5.8) -> str:
    """The iiwa 7 with joint 4's axis tilted ``degrees`` out of the plane normal to the upper
    arm: not SRS."""
    heights = (0.15, 0.34, 0.55, 0.74, 0.93, 1.14, 1.2)
    t = math.radians(degrees)
    axes = [(0, 0, 1), (0, 1, 0), (0, 0, 1), (0, -math.cos(t), math.sin(t)), (0, 0, 1),
            (0, 1, 0), (0, 0, 1)]  # fmt: skip
    return straight("tilted", heights, axes, IIWA_LIMITS, IIWA7_SPEEDS, tip=0.066)


def write(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


# ---------------------------------------------------------------- independent FK


def _rpy(rpy) -> np.ndarray:
    r, p, y = (float(v) for v in rpy)
    cr, sr, cp, sp, cy, sy = (
        math.cos(r),
        math.sin(r),
        math.cos(p),
        math.sin(p),
        math.cos(y),
        math.sin(y),
    )
    Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def _to_rpy(R: np.ndarray) -> tuple[float, float, float]:
    """rpy with R = Rz(y) Ry(p) Rx(r) (away from p = ±π/2)."""
    p = -math.asin(max(-1.0, min(1.0, R[2, 0])))
    r = math.atan2(R[2, 1], R[2, 2])
    y = math.atan2(R[1, 0], R[0, 0])
    return (r, p, y)


def rot(axis, angle: float) -> np.ndarray:
    k = np.asarray(axis, dtype=float)
    k = k / np.linalg.norm(k)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(angle) * K + (1.0 - math.cos(angle)) * (K @ K)


class UrdfFK:
    """Forward kinematics of a URDF from its XML alone: base link to tip link."""

    def __init__(self, text: str, base_link: str, tip_link: str) -> None:
        root = ET.fromstring(text)
        by_child = {}
        for j in root.iter("joint"):
            origin = j.find("origin")
            xyz = (
                [0.0, 0.0, 0.0]
                if origin is None
                else [float(v) for v in origin.get("xyz", "0 0 0").split()]
            )
            rpy = (
                [0.0, 0.0, 0.0]
                if origin is None
                else [float(v) for v in origin.get("rpy", "0 0 0").split()]
            )
            axis_el = j.find("axis")
            axis = (
                [1.0, 0.0, 0.0]
                if axis_el is None
                else [float(v) for v in axis_el.get("xyz").split()]
            )
            T = np.eye(4)
            T[:3, :3] = _rpy(rpy)
            T[:3, 3] = xyz
            by_child[j.find("child").get("link")] = (
                j.find("parent").get("link"), j.get("type"), T, np.array(axis)
            )  # fmt: skip
        path = []
        link = tip_link
        while link != base_link:
            parent, kind, T, axis = by_child[link]
            path.append((kind, T, axis))
            link = parent
        self.path = path[::-1]

    def __call__(self, q: np.ndarray) -> np.ndarray:
        """Tip pose (4, 4) at joint values q (7,), rad, in the base link's frame."""
        T = np.eye(4)
        i = 0
        for kind, origin, axis in self.path:
            T = T @ origin
            if kind in ("revolute", "continuous"):
                J = np.eye(4)
                J[:3, :3] = rot(axis, float(q[i]))
                T = T @ J
                i += 1
        return T

    def many(self, Q: np.ndarray) -> np.ndarray:
        return np.array([self(q) for q in Q])


def urdf_limits(text: str) -> tuple[np.ndarray, np.ndarray]:
    """The revolute joints' (lower, upper) limits in document order, rad, from the XML."""
    root = ET.fromstring(text)
    lower, upper = [], []
    for j in root.iter("joint"):
        if j.get("type") == "revolute":
            limit = j.find("limit")
            lower.append(float(limit.get("lower")))
            upper.append(float(limit.get("upper")))
    return np.array(lower), np.array(upper)


def joint_frames(text: str, base_link: str, tip_link: str, q: np.ndarray):
    """Per actuated joint at q: (a point on its axis, its unit axis) in the base link's frame."""
    fk = UrdfFK(text, base_link, tip_link)
    T = np.eye(4)
    out = []
    i = 0
    for kind, origin, axis in fk.path:
        T = T @ origin
        if kind in ("revolute", "continuous"):
            a = T[:3, :3] @ (axis / np.linalg.norm(axis))
            out.append((T[:3, 3].copy(), a))
            J = np.eye(4)
            J[:3, :3] = rot(axis, float(q[i]))
            T = T @ J
            i += 1
    return out
