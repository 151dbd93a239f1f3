"""Reading a URDF with yourdfpy and picking the 7-joint chain of an arm from it.

The result is a :class:`UrdfChain`: the seven revolute (or continuous) joints from ``base_link``
to ``tip_link`` in order, with fixed joints folded in, as lines in space in the zero pose (each
joint's axis and a point on it, in the ``base_link`` frame, m) and the tip's zero pose. Whether
those lines form an SRS arm is :mod:`resolver.model.srs_detect`'s question.
"""

from __future__ import annotations

import io
import os
from dataclasses import dataclass
from pathlib import Path
from xml.etree import ElementTree

import numpy as np

from ..errors import InvalidInput

ACTUATED = ("revolute", "continuous")
"""Joint types that count as the arm's joints; fixed joints are folded into the transforms."""


@dataclass(frozen=True)
class UrdfJoint:
    """One joint of the chain as the URDF gives it.

    Attributes:
        name: the joint's name.
        kind: 'revolute' or 'continuous'.
        axis: (3,) unit axis in the ``base_link`` frame in the zero pose.
        point: (3,) the joint frame's origin in the ``base_link`` frame in the zero pose, m: a
            point on the axis.
        lower, upper: position limits, rad (None for a continuous joint).
        velocity: speed limit, rad/s (None when missing).
        effort: effort limit, N·m (None when missing).
    """

    name: str
    kind: str
    axis: np.ndarray
    point: np.ndarray
    lower: float | None
    upper: float | None
    velocity: float | None
    effort: float | None


@dataclass(frozen=True)
class UrdfChain:
    """The arm's chain in the zero pose.

    Attributes:
        robot: the robot's name in the URDF.
        base_link, tip_link: the chain's ends.
        links: the link names from base to tip.
        joints: the seven actuated joints, base to tip.
        tip: (4, 4) pose of ``tip_link`` in the ``base_link`` frame in the zero pose.
        mount: (4, 4) pose of joint 1's parent link in the ``base_link`` frame: where the arm's
            base column starts.
        collision: per link of the chain, its collision geometries as
            ``(kind, dimensions, pose)``: kind 'box' (size (3,)), 'cylinder' ((radius, length)),
            'sphere' ((radius,)) or 'mesh' (()), pose (4, 4) in the base_link frame at zero.
        stage: per link of the chain, how many of the seven joints lie between base_link and
            it (0 for base_link, 7 for the links beyond joint 7).
    """

    robot: str
    base_link: str
    tip_link: str
    links: tuple[str, ...]
    joints: tuple[UrdfJoint, ...]
    tip: np.ndarray
    mount: np.ndarray
    collision: dict
    stage: dict


def load_robot(source: object):
    """Parse ``source`` (a path to a .urdf file or the XML text) with yourdfpy.

    Raises:
        InvalidInput: a missing file, a xacro file (out of scope: expand it with ``xacro`` first)
            or XML that is not a URDF robot.
    """
    # Imported here, not at module level: yourdfpy pulls in trimesh, which `import resolver`
    # should not pay for. It is a third-party module, not one of the package's own.
    import yourdfpy

    text, where = _read_source(source)
    if "xmlns:xacro" in text or "<xacro:" in text:
        raise InvalidInput(
            f"source: {where} is a xacro file; xacro is not supported: expand it first "
            "(xacro robot.urdf.xacro > robot.urdf) and pass the URDF"
        )
    try:
        # Well-formedness first: yourdfpy would log the parser's error and retry in recovery
        # mode, which can hide where the file is broken.
        root = ElementTree.fromstring(text)
    except ElementTree.ParseError as exc:
        raise InvalidInput(f"source: {where} is not well-formed XML: {exc}") from None
    if root.tag != "robot":
        raise InvalidInput(
            f"source: {where} is not a URDF: expected a <robot> root element, got <{root.tag}>"
        )
    if root.find("link") is None:
        raise InvalidInput(f"source: {where} defines no <link>")
    try:
        urdf = yourdfpy.URDF.load(
            io.BytesIO(text.encode("utf-8")),
            build_scene_graph=False,
            build_collision_scene_graph=False,
            load_meshes=False,
            load_collision_meshes=False,
        )
    except Exception as exc:  # yourdfpy and lxml raise many types; the message says which
        raise InvalidInput(f"source: {where} could not be parsed as a URDF: {exc}") from None
    return urdf.robot


def _read_source(source: object) -> tuple[str, str]:
    if isinstance(source, Path) or (
        isinstance(source, str) and "<" not in source and len(source) < 4096
    ):
        path = Path(source)
        if not path.is_file():
            raise InvalidInput(
                f"source: expected a URDF file or its XML text, got {str(source)!r} (no such file)"
            )
        if path.suffix == ".xacro":
            raise InvalidInput(
                f"source: {path} is a xacro file; xacro is not supported: expand it first "
                "(xacro robot.urdf.xacro > robot.urdf) and pass the URDF"
            )
        return path.read_text(encoding="utf-8"), str(path)
    if isinstance(source, bytes):
        source = source.decode("utf-8")
    if not isinstance(source, str):
        raise InvalidInput(
            f"source: expected a path or the URDF's XML text, got {type(source).__name__}"
        )
    return source, "the XML text"


def pick_chain(robot, base_link: str | None, tip_link: str | None) -> UrdfChain:
    """The chain of seven actuated joints from ``base_link`` (default: the root link) to
    ``tip_link`` (default: the single leaf below base_link reached through exactly seven).

    Raises:
        InvalidInput: an unknown link, several roots, a tip that is not below the base, a
            prismatic or floating joint on the way, a chain with other than seven actuated
            joints, or several candidate tips (listed, to pass one as tip_link).
    """
    links = [link.name for link in robot.links]
    by_child = {}
    children: dict[str, list] = {name: [] for name in links}
    for joint in robot.joints:
        for end in (joint.parent, joint.child):
            if end not in children:
                raise InvalidInput(f"joint {joint.name!r}: link {end!r} is not defined")
        by_child[joint.child] = joint
        children[joint.parent].append(joint)
    roots = [name for name in links if name not in by_child]
    if base_link is None:
        if len(roots) != 1:
            raise InvalidInput(
                f"base_link: the URDF has {len(roots)} root links {roots}; pass base_link"
            )
        base_link = roots[0]
    for field, name in (("base_link", base_link), ("tip_link", tip_link)):
        if name is not None and name not in children:
            raise InvalidInput(f"{field}: no link {name!r} in the URDF; links: {links}")
    if tip_link is None:
        tip_link = _default_tip(base_link, children)
    path = []
    link = tip_link
    while link != base_link:
        joint = by_child.get(link)
        if joint is None:
            raise InvalidInput(f"tip_link: {tip_link!r} is not below base_link {base_link!r}")
        path.append(joint)
        link = joint.parent
    path.reverse()
    for joint in path:
        if joint.type not in (*ACTUATED, "fixed"):
            raise InvalidInput(
                f"joint {joint.name!r}: a {joint.type} joint lies between {base_link!r} and "
                f"{tip_link!r}; an SRS arm has seven revolute joints and fixed ones"
            )
        if joint.mimic is not None:
            raise InvalidInput(f"joint {joint.name!r}: mimic joints are not supported in the arm")
    actuated = [j for j in path if j.type in ACTUATED]
    if len(actuated) != 7:
        raise InvalidInput(
            f"tip_link: the chain from {base_link!r} to {tip_link!r} has {len(actuated)} revolute "
            f"joints {[j.name for j in actuated]}, expected 7"
        )
    frame = np.eye(4)
    mount = None
    joints = []
    poses = {base_link: np.eye(4)}
    stage = {base_link: 0}
    for joint in path:
        if mount is None and joint.type in ACTUATED:
            mount = frame.copy()
        origin = np.eye(4) if joint.origin is None else np.asarray(joint.origin, dtype=float)
        frame = frame @ origin
        poses[joint.child] = frame.copy()
        stage[joint.child] = len(joints) + (joint.type in ACTUATED)
        if joint.type not in ACTUATED:
            continue
        axis = np.array([1.0, 0.0, 0.0]) if joint.axis is None else np.asarray(joint.axis, float)
        norm = float(np.linalg.norm(axis))
        if not np.isfinite(axis).all() or norm < 1e-12:
            raise InvalidInput(f"joint {joint.name!r}: axis {axis.tolist()} is not a direction")
        joints.append(_joint(joint, frame[:3, :3] @ (axis / norm), frame[:3, 3].copy()))
    collision = {
        link.name: [_geometry(c, poses[link.name]) for c in link.collisions]
        for link in robot.links
        if link.collisions and link.name in poses
    }
    return UrdfChain(
        robot=robot.name or "urdf",
        base_link=base_link,
        tip_link=tip_link,
        links=(base_link, *(j.child for j in path)),
        joints=tuple(joints),
        tip=frame,
        mount=mount,
        collision=collision,
        stage=stage,
    )


def _default_tip(base_link: str, children: dict) -> str:
    """The single leaf below base_link whose path from it has exactly seven actuated joints."""
    found: list[tuple[str, int]] = []
    stack = [(base_link, 0)]
    visited = 0
    while stack:
        visited += 1
        if visited > 100_000:  # a malformed tree with a loop
            raise InvalidInput("source: the URDF's joints do not form a tree")
        link, count = stack.pop()
        if not children[link]:
            found.append((link, count))
        for joint in children[link]:
            stack.append((joint.child, count + (joint.type in ACTUATED)))
    seven = sorted(name for name, count in found if count == 7)
    if len(seven) == 1:
        return seven[0]
    if not seven:
        counts = sorted({count for _, count in found})
        raise InvalidInput(
            f"tip_link: no leaf below {base_link!r} ends a chain of exactly 7 revolute joints "
            f"(the leaves' chains have {counts}); pass tip_link"
        )
    raise InvalidInput(
        f"tip_link: several leaves end a chain of 7 revolute joints: {seven}; pass one as tip_link"
    )


def _joint(joint, axis: np.ndarray, point: np.ndarray) -> UrdfJoint:
    limit = joint.limit
    lower = upper = velocity = effort = None
    if limit is not None:
        velocity = None if limit.velocity is None else float(limit.velocity)
        effort = None if limit.effort is None else float(limit.effort)
        if joint.type == "revolute":
            lower = None if limit.lower is None else float(limit.lower)
            upper = None if limit.upper is None else float(limit.upper)
    if joint.type == "revolute" and (lower is None or upper is None):
        raise InvalidInput(
            f"joint {joint.name!r}: a revolute joint needs <limit lower=... upper=...> in rad"
        )
    return UrdfJoint(joint.name, joint.type, axis, point, lower, upper, velocity, effort)


def _geometry(collision, link_pose: np.ndarray) -> tuple[str, tuple, np.ndarray]:
    """One <collision> element as (kind, dimensions, pose in the base_link frame at zero)."""
    origin = np.eye(4) if collision.origin is None else np.asarray(collision.origin, float)
    pose = link_pose @ origin
    g = collision.geometry
    if g.box is not None:
        return "box", tuple(float(v) for v in g.box.size), pose
    if g.cylinder is not None:
        return "cylinder", (float(g.cylinder.radius), float(g.cylinder.length)), pose
    if g.sphere is not None:
        return "sphere", (float(g.sphere.radius),), pose
    return "mesh", (), pose


def source_label(source: object) -> str:
    """A short label for messages: the file's name, or 'XML text'."""
    if isinstance(source, (str, Path)) and "<" not in str(source):
        return os.path.basename(str(source))
    return "XML text"
