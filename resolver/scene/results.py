"""What clearance queries return: witnesses, clearances and certified obstacle arcs."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import ResolverError
from ..model.arcs import ArcSet


class CollisionQueryError(ResolverError):
    """python-fcl failed on a query (it raises near touching contact); the message names the
    link and the obstacle."""


# ---------------------------------------------------------------- results


@dataclass(frozen=True)
class Witness:
    """Where the minimum clearance is attained.

    Attributes:
        distance: signed clearance, m (negative when penetrating).
        link: the arm's link (or tool capsule) name.
        obstacle: the obstacle's name, or ``"self:<link>"`` for a self-collision pair.
        point_on_link, point_on_obstacle: the two nearest surface points (3,), base frame.
        derivative: d(distance)/dα in m/rad (0 for links that do not move with α), from the
            velocity of the witness point on the circle along the contact normal. Exact where
            the witness is unique; for a segment inside a box it holds the separating axis
            and the deepest end fixed, so it is only approximate there.
    """

    distance: float
    link: str
    obstacle: str
    point_on_link: np.ndarray
    point_on_obstacle: np.ndarray
    derivative: float


class Clearance(float):
    """A signed clearance in m that also carries its :class:`Witness` as ``.witness``."""

    witness: Witness

    def __new__(cls, witness: Witness) -> Clearance:
        obj = super().__new__(cls, witness.distance)
        obj.witness = witness
        return obj

    def __repr__(self) -> str:
        w = self.witness
        return f"Clearance({float(self):.6g} m, {w.link} ~ {w.obstacle})"


@dataclass(frozen=True)
class ObstacleArcs:
    """Certified obstacle arcs of α for one TCP pose.

    Attributes:
        free: the α whose clearance to every obstacle is at least the margin.
        forbidden_by: for each obstacle (and self-collision pair) that forbids something, the
            arcs it forbids.
        fixed_collision: '' or why the whole circle is forbidden: a link that does not move
            with α (base column, hand, tool) is too close to an obstacle.
        near: names of the obstacles the broad phase kept.
        queries: how many link-obstacle distances were computed (FCL or closed form).
        certified: the α the certificate covers: the whole circle, or the window asked of
            :meth:`resolver.Scene.obstacle_arcs_within`. ``free`` and ``forbidden_by`` lie
            in it; outside it nothing is claimed.
    """

    free: ArcSet
    forbidden_by: dict[str, ArcSet]
    fixed_collision: str
    near: tuple[str, ...]
    queries: int
    certified: ArcSet = field(default_factory=ArcSet.full)


@dataclass(frozen=True)
class FreeWithin:
    """Certified free α within a given set of α, for one TCP pose: only that set is certified,
    and only the transitions of the smallest clearance over all obstacles are located.

    Attributes:
        free: the α of the set whose clearance to every obstacle is at least the margin.
        blockers: names of the obstacles (and self pairs) found closer than the margin at some
            α of the set, in the scene's order; with ``fixed_collision``, the obstacle it
            names.
        fixed_collision: '' or why the whole circle is forbidden, as in :class:`ObstacleArcs`.
        near: names of the obstacles the broad phase kept.
    """

    free: ArcSet
    blockers: tuple[str, ...]
    fixed_collision: str
    near: tuple[str, ...]
