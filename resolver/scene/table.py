"""The obstacles of a scene stacked for vectorised queries, and what the per-pose and per-path
machinery reads of a scene."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from .obstacles import Obstacle
from .results import ObstacleArcs
from .stacked import stacked_parameters


@dataclass(frozen=True)
class ObstacleTable:
    """The obstacles of a scene stacked for vectorised queries, indexed by obstacle number.

    Attributes:
        centers: (n, 3) bounding-sphere centres, base frame, m.
        radii: (n,) bounding-sphere radii, m (infinite for half-spaces).
        kinds: (n,) each obstacle's kind, ``"backend"`` for those without a closed form (meshes
            and point clouds, which answer ``capsule_distances`` themselves).
        params: per closed-form kind, the stacked parameters of :mod:`resolver.scene.stacked`.
    """

    centers: np.ndarray
    radii: np.ndarray
    kinds: np.ndarray
    params: dict[str, dict[str, np.ndarray]]

    @classmethod
    def of(cls, obstacles: Sequence[Obstacle]) -> ObstacleTable:
        """Built once per scene, so a query's cost grows with the obstacles it touches."""
        spheres = [o.bounding_sphere() for o in obstacles]
        return cls(
            centers=np.array([c for c, _ in spheres]).reshape(-1, 3),
            radii=np.array([r for _, r in spheres], dtype=float),
            kinds=np.array(
                [o.kind if o.closed_form else "backend" for o in obstacles], dtype=object
            ),
            params={
                kind: stacked_parameters(kind, [o if o.kind == kind else None for o in obstacles])
                for kind in {o.kind for o in obstacles if o.closed_form}
            },
        )


class SceneView(Protocol):
    """The parts of :class:`resolver.Scene` that the clearance machinery uses."""

    obstacles: tuple[Obstacle, ...]
    table: ObstacleTable

    def obstacle_arcs(self, arm: object, T: np.ndarray, margin: float = 0.0) -> ObstacleArcs:
        """Certified obstacle arcs at one pose."""
        ...
