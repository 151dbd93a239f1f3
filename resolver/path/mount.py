"""The path layer's map between a mounted arm's frames and its model frame.

An arm with a base transform or joint zero offsets (one read from a URDF, see
:mod:`resolver.model.mounting`) takes poses, obstacles and joint values in the user's base frame
and coordinates. The path layer works in one frame throughout, the model frame of
``arm.unmounted()``, because its feasibility maps, joint functions and clearance rows combine
link geometry, circle axes and obstacles directly. So at its entry everything is mapped in:

- poses ``T`` → ``base⁻¹ · T``,
- joint values ``q`` → ``q + offsets`` (limits move likewise, so no wrapping is needed),
- obstacles moved by ``base⁻¹`` (rigid, so every clearance is the same to rounding),

and the results are mapped back: joints ``q − offsets`` row by row without wrapping (a
trajectory stays continuous, and lies within the user's limits because the model's were moved
by the same offsets), elbows and the α reference by ``base``. α itself is the same in both
frames: the model arm's reference vector is the user's turned into the model frame.

For an arm without either (the presets), :class:`Mount` passes every input through unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..model.arm import Arm
from ..model.config import Config
from ..model.mounting import (
    is_plain,
    points_to_user,
    poses_to_model,
    poses_to_user,
    vectors_to_user,
)
from ..scene.scene import Scene
from .result import Resolution


@dataclass(frozen=True, eq=False)
class Mount:
    """A user's arm and the arm the path layer solves with.

    Attributes:
        arm: the arm as the caller gave it.
        model: the same arm in its model frame: ``arm.unmounted()``, or ``arm`` itself when it
            has neither a base transform nor joint offsets.
    """

    arm: Arm
    model: Arm

    @classmethod
    def of(cls, arm: Arm) -> Mount:
        """The mount of ``arm`` (a validated :class:`Arm`)."""
        return cls(arm, arm if is_plain(arm.geometry) else arm.unmounted())

    @property
    def plain(self) -> bool:
        """True when the model frame is the user's and there are no offsets."""
        return self.model is self.arm

    def poses(self, P: np.ndarray) -> np.ndarray:
        """TCP poses (..., 4, 4), user's base frame → model frame."""
        return P if self.plain else poses_to_model(self.arm.geometry, P)

    def user_poses(self, P: np.ndarray) -> np.ndarray:
        """TCP poses (..., 4, 4), model frame → user's base frame."""
        return P if self.plain else poses_to_user(self.arm.geometry, P)

    def joint_reason(self, P: np.ndarray, config: Config, margin: float) -> str:
        """Why no α keeps the joints of ``config`` within their limits (less ``margin``, rad)
        at model-frame pose P (4, 4), in the caller's joint values and limits: a report should
        not quote the model's, which the offsets shift ('' when some α is feasible)."""
        return self.arm.joint_arcs(self.user_poses(P), config, margin).reason

    def joints(self, q: np.ndarray) -> np.ndarray:
        """Joint values (..., 7), rad: user's → model's (``q + offsets``)."""
        return q if self.plain else q + self.arm.offsets

    def user_joints(self, q: np.ndarray) -> np.ndarray:
        """Joint values (..., 7), rad: model's → user's (``q − offsets``), not wrapped."""
        return q if self.plain else q - self.arm.offsets

    def vectors(self, v: np.ndarray) -> np.ndarray:
        """Free vectors (..., 3), user's base frame → model frame (rotation only)."""
        return v if self.plain else np.asarray(v) @ self.arm.base[:3, :3]

    def scene(self, scene: Scene | None) -> Scene | None:
        """The obstacles of ``scene`` (user's base frame) moved into the model frame."""
        if self.plain or scene is None or not len(scene):
            return scene
        return scene.moved(np.linalg.inv(self.arm.base))

    def resolution(self, res: Resolution) -> Resolution:
        """A :class:`Resolution` computed on :attr:`model`, in the user's frame and joint
        coordinates. Velocities, accelerations, α, clearances and joint margins are the same
        in both."""
        if self.plain:
            return res
        g = self.arm.geometry
        feasibility = res.feasibility
        if feasibility is not None:
            feasibility = replace(feasibility, e1=vectors_to_user(g, feasibility.e1))
        return replace(
            res,
            q=self.user_joints(res.q),
            elbow=points_to_user(g, res.elbow),
            feasibility=feasibility,
        )
