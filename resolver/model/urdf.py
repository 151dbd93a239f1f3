"""Arms from URDF: the chain, the SRS check, and the :class:`resolver.Arm` arguments.

:func:`read_urdf` parses the file with yourdfpy (:mod:`resolver.model.urdf_chain`), decides from
the zero-pose joint axes whether the chain is SRS (:mod:`resolver.model.srs_detect`), and maps
it onto the model: lengths, axis signs, joint zero offsets, the base transform (the model frame
in ``base_link``'s) and the tool (the model's flange to ``tip_link``, times the caller's tool).
Joint limits stay in the URDF's joint coordinates. :meth:`resolver.Arm.from_urdf` builds the arm.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InvalidInput
from .collision import CollisionModel
from .pose import pose_rows
from .srs_detect import DEFAULT_TOLERANCE, SRSMapping, as_tolerance, detect_srs
from .urdf_chain import UrdfChain, load_robot, pick_chain
from .urdf_collision import capsule_radii

CONTINUOUS_LIMIT = 4.0 * math.pi
"""Limits (±, rad) given to continuous joints: two full turns each way, wide enough that the
joint-limit arcs treat them as unbounded (any window of 2π or more allows every α)."""

SNAP = 1e-12
"""Entries of the base and tool within this of the identity's, and offsets within this of
zero (rad), are taken as exact: such an arm then runs the plain model (no mapping at all)."""

IIWA14_REACH = 0.420 + 0.400
"""d_se + d_ew of the iiwa 14, m: the scale for the default link capsule radii."""


@dataclass(frozen=True)
class UrdfArm:
    """What :func:`read_urdf` found.

    Attributes:
        arm_kwargs: the keyword arguments of :class:`resolver.Arm`.
        chain: the URDF's chain (joint names, axes and points in the zero pose, limits).
        mapping: the SRS constants (lengths, signs, offsets, base, URDF tool, S, E, W).
        efforts: (7,) effort limits from the URDF, N·m, NaN where not given.
        collision_note: where the link capsules come from.
    """

    arm_kwargs: dict
    chain: UrdfChain
    mapping: SRSMapping
    efforts: np.ndarray
    collision_note: str


def read_urdf(
    source: object,
    *,
    base_link: str | None = None,
    tip_link: str | None = None,
    tool: np.ndarray | None = None,
    name: str | None = None,
    velocity: object = None,
    tolerance: object = DEFAULT_TOLERANCE,
) -> UrdfArm:
    """Read an SRS arm from a URDF.

    Args:
        source: a path to a .urdf file or the XML text (xacro is not supported).
        base_link: the chain's first link; default the URDF's root link.
        tip_link: the chain's last link; default the single leaf reached from base_link through
            exactly seven revolute or continuous joints.
        tool: optional 4×4 transform from ``tip_link`` to the TCP.
        name: the arm's name; default the URDF robot's.
        velocity: joint speed limits (rad/s), one number or seven, replacing the URDF's; needed
            when the URDF lacks one or gives 0.
        tolerance: (m, rad), or one number for both: how far an axis may miss the shoulder,
            elbow or wrist, or a right angle, for the chain to count as SRS.

    Raises:
        InvalidInput: the file cannot be read, the chain is not found, it is not SRS (naming the
            first joint that breaks it and by how much), or a limit is missing.
    """
    tol = as_tolerance(tolerance)
    chain = pick_chain(load_robot(source), base_link, tip_link)
    joints = chain.joints
    names = tuple(j.name for j in joints)
    mapping = detect_srs(
        np.array([j.axis for j in joints]),
        np.array([j.point for j in joints]),
        chain.tip,
        tol,
        names,
        chain.mount,
    )
    lower = np.array([-CONTINUOUS_LIMIT if j.lower is None else j.lower for j in joints])
    upper = np.array([CONTINUOUS_LIMIT if j.upper is None else j.upper for j in joints])
    for i, j in enumerate(joints):
        if not lower[i] < upper[i]:
            raise InvalidInput(
                f"joint {i + 1} ({j.name!r}): limit lower={lower[i]:.6g} rad is not below "
                f"upper={upper[i]:.6g} rad"
            )
    speeds = _velocities(joints, velocity)
    user_tool = None if tool is None else _matrix(tool, "tool")
    full_tool = mapping.tool if user_tool is None else mapping.tool @ user_tool
    collision, note = _collision(chain, mapping)
    arm_name = name if name is not None else chain.robot
    if not isinstance(arm_name, str):
        raise InvalidInput(f"name: expected a string, got {arm_name!r}")
    kwargs = {
        "d_bs": mapping.lengths[0],
        "d_se": mapping.lengths[1],
        "d_ew": mapping.lengths[2],
        "d_wf": mapping.lengths[3],
        "signs": mapping.signs,
        "lower": lower,
        "upper": upper,
        "velocity": speeds,
        "tool": _snapped(full_tool),
        "name": arm_name,
        "collision": collision,
        "base": _snapped(mapping.base),
        "offsets": np.where(np.abs(mapping.offsets) <= SNAP, 0.0, mapping.offsets),
    }
    efforts = np.array([np.nan if j.effort is None else j.effort for j in joints])
    return UrdfArm(kwargs, chain, mapping, efforts, note)


def _collision(chain: UrdfChain, mapping: SRSMapping) -> tuple[CollisionModel, str]:
    """Capsule radii from the URDF's collision boxes, cylinders and spheres where the chain's
    links have them, else the iiwa 14's scaled to the arm's lengths; and a note saying which."""
    S, E, W = mapping.shoulder, mapping.elbow, mapping.wrist
    segments = {
        "base": (mapping.base[:3, 3], S),
        "upper_arm": (S, E),
        "forearm": (E, W),
        "hand": (W, mapping.flange),
    }
    found, skipped = capsule_radii(chain, segments)
    scale = (mapping.lengths[1] + mapping.lengths[2]) / IIWA14_REACH
    iiwa = CollisionModel.iiwa14()
    radii = {name: found.get(name, getattr(iiwa, name) * scale) for name in segments}
    collision = CollisionModel(**radii)
    from_urdf = [n for n in segments if n in found]
    scaled = [n for n in segments if n not in found]
    parts = []
    if from_urdf:
        parts.append(
            "from the URDF's collision geometry: "
            + ", ".join(f"{n} {radii[n]:.3g}" for n in from_urdf)
        )
    if scaled:
        parts.append(
            f"the iiwa 14's radii scaled by {scale:.3g} to the arm's lengths: "
            + ", ".join(f"{n} {radii[n]:.3g}" for n in scaled)
        )
    note = "link capsules (m): " + "; ".join(parts)
    if skipped:
        note += "; scaled defaults where the URDF has " + ", ".join(skipped)
    return collision, note


def _velocities(joints, velocity: object) -> np.ndarray:
    if velocity is not None:
        try:
            v = np.broadcast_to(np.asarray(velocity, dtype=float), (7,)).copy()
        except (TypeError, ValueError):
            raise InvalidInput(
                f"velocity: expected one speed or seven, rad/s, got {velocity!r}"
            ) from None
        bad = np.flatnonzero(~(np.isfinite(v) & (v > 0.0)))
        if bad.size:
            raise InvalidInput(
                f"velocity: joint {bad[0] + 1} needs a positive speed in rad/s, got {v[bad[0]]}"
            )
        return v
    out = np.empty(7)
    for i, j in enumerate(joints):
        if j.velocity is None or not j.velocity > 0.0 or not math.isfinite(j.velocity):
            given = "no velocity limit" if j.velocity is None else f"velocity {j.velocity}"
            raise InvalidInput(
                f"joint {i + 1} ({j.name!r}): the URDF gives {given}; the arm needs a positive "
                "speed limit in rad/s: add <limit velocity=...> or pass velocity="
            )
        out[i] = j.velocity
    return out


def _matrix(value: object, field: str) -> np.ndarray:
    rows = pose_rows(value, field)
    return np.array([*rows, 0.0, 0.0, 0.0, 1.0]).reshape(4, 4)


def _snapped(T: np.ndarray) -> np.ndarray | None:
    """None for the identity (to SNAP), else T with its rotation re-orthonormalised."""
    if np.abs(T - np.eye(4)).max() <= SNAP:
        return None
    out = T.copy()
    u, _, vt = np.linalg.svd(out[:3, :3])
    out[:3, :3] = u @ vt
    out[np.abs(out) <= 1e-15] = 0.0
    return out


def describe(found: UrdfArm) -> str:
    """A text report of an arm read from a URDF: chain, lengths, signs, offsets, limits."""
    k = found.arm_kwargs
    chain, m = found.chain, found.mapping
    lines = [
        f"{k['name']}: SRS arm from {chain.base_link!r} to {chain.tip_link!r}",
        "  chain: " + " -> ".join(j.name for j in chain.joints),
        f"  lengths (m): d_bs {k['d_bs']:.6g}, d_se {k['d_se']:.6g}, d_ew {k['d_ew']:.6g}, "
        f"d_wf {k['d_wf']:.6g}",
        "  axis signs: " + ", ".join(f"{int(s):+d}" for s in k["signs"]),
        "  zero offsets (deg): " + ", ".join(f"{math.degrees(v):.6g}" for v in k["offsets"]),
        "  shoulder, elbow, wrist at zero (m): "
        + "; ".join(
            f"({p[0]:.4g}, {p[1]:.4g}, {p[2]:.4g})" for p in (m.shoulder, m.elbow, m.wrist)
        ),
        "  base transform: " + ("identity" if k["base"] is None else _pose_text(k["base"])),
        "  tool transform: " + ("identity" if k["tool"] is None else _pose_text(k["tool"])),
        "  joint   name                     lower°     upper°  speed°/s  effort",
    ]
    for i, j in enumerate(chain.joints):
        lo, hi = math.degrees(k["lower"][i]), math.degrees(k["upper"][i])
        kind = " (continuous)" if j.kind == "continuous" else ""
        effort = "-" if math.isnan(found.efforts[i]) else f"{found.efforts[i]:.6g}"
        lines.append(
            f"  {i + 1:<5d}   {j.name:<22s} {lo:9.3f}  {hi:9.3f}  "
            f"{math.degrees(k['velocity'][i]):8.2f}"
            f"  {effort}{kind}"
        )
    lines.append("  " + found.collision_note)
    lines.extend("  note: " + n for n in m.notes)
    return "\n".join(lines)


def _pose_text(T: np.ndarray) -> str:
    R = T[:3, :3]
    angle = math.degrees(math.acos(max(-1.0, min(1.0, (np.trace(R) - 1.0) / 2.0))))
    p = T[:3, 3]
    return f"translation ({p[0]:.6g}, {p[1]:.6g}, {p[2]:.6g}) m, rotation {angle:.6g}°"
