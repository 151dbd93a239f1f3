"""The arm's kinematic constants in the plain-float form the closed-form solvers read.

:class:`ArmGeometry` is what IK, the redundancy circle, the joint functions and the joint-limit
arcs need of an arm, computed once when the :class:`resolver.Arm` is built. :class:`ArmModel`
is the protocol those modules take, so that they depend on this value and the limits rather
than on the :class:`resolver.Arm` facade that calls them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from .config import Config


@dataclass(frozen=True)
class ArmGeometry:
    """Plain-float constants of an SRS arm.

    Attributes:
        lengths: (d_bs, d_se, d_ew, d_wf), m.
        signs: the seven joint axis signs, ±1.0.
        reference: the unit vector v that fixes α = 0, in the model frame (the frame of the
            chain's first joint; the user's base frame turned by ``base``).
        fallback: a unit vector normal to ``reference``; the circle's reference when the
            shoulder-wrist axis is parallel to v.
        tool_rows: the top three rows (12 floats, row-major) of the flange-to-TCP transform, or
            None without a tool.
        tool_inv_rows: the same rows of its inverse (TCP to flange), or None.
        branches: per configuration (keyed by :class:`Config` and by index), the signs of the
            geometric θ2, θ4, θ6.
        base_rows: the top three rows of the model frame's pose in the user's base frame, or
            None when it is the identity (then both frames are one).
        base_inv_rows: the same rows of its inverse, or None.
        offsets: the seven joint zero offsets (rad, model value = user value + offset), or None
            when all are zero.
    """

    lengths: tuple[float, float, float, float]
    signs: tuple[float, ...]
    reference: tuple[float, float, float]
    fallback: tuple[float, float, float]
    tool_rows: list[float] | None
    tool_inv_rows: list[float] | None
    branches: dict
    base_rows: list[float] | None = None
    base_inv_rows: list[float] | None = None
    offsets: tuple[float, ...] | None = None

    @classmethod
    def build(
        cls,
        lengths: tuple[float, float, float, float],
        signs: np.ndarray,
        reference: np.ndarray,
        tool: np.ndarray | None,
        base: np.ndarray | None = None,
        offsets: np.ndarray | None = None,
    ) -> ArmGeometry:
        """The constants from validated inputs: ``reference`` a unit 3-vector in the user's
        base frame, ``tool`` and ``base`` 4×4 rigid transforms or None, ``offsets`` (7,) rad or
        None."""
        if base is not None:
            # α is measured in the model frame: the user's reference turned into it.
            reference = base[:3, :3].T @ reference
        fallback = np.eye(3)[int(np.argmin(np.abs(reference)))]
        fallback = fallback - (fallback @ reference) * reference
        fallback /= np.linalg.norm(fallback)
        branches: dict = {}
        for cfg in Config.all():
            branch = (signs[1] * cfg.shoulder, signs[3] * cfg.elbow, signs[5] * cfg.wrist)
            branches[cfg] = branches[cfg.index] = tuple(float(b) for b in branch)
        return cls(
            lengths=tuple(float(v) for v in lengths),
            signs=tuple(float(s) for s in signs),
            reference=tuple(float(v) for v in reference),
            fallback=tuple(float(v) for v in fallback),
            tool_rows=None if tool is None else tool[:3].ravel().tolist(),
            tool_inv_rows=None if tool is None else np.linalg.inv(tool)[:3].ravel().tolist(),
            branches=branches,
            base_rows=None if base is None else base[:3].ravel().tolist(),
            base_inv_rows=None if base is None else np.linalg.inv(base)[:3].ravel().tolist(),
            offsets=None if offsets is None else tuple(float(v) for v in offsets),
        )


class ArmModel(Protocol):
    """What the model's functions read of an arm: its geometry and joint limits (rad)."""

    geometry: ArmGeometry
    lower: np.ndarray
    upper: np.ndarray
    d_bs: float
    d_se: float
    d_ew: float
    d_wf: float
    tool: np.ndarray | None
    base: np.ndarray
    offsets: np.ndarray

    @property
    def reach(self) -> tuple[float, float]:
        """The (min, max) shoulder-to-wrist distance, m."""
        ...

    def limit_windows(self, margin: float) -> object:
        """The joint windows at ``margin`` rad, as :mod:`resolver.model.joint_arcs` builds them."""
        ...
