"""The arm's collision model: one capsule per link segment, plus optional tool capsules.

Links (base frame, m):

- ``base``: from the base origin to the shoulder S, fixed;
- ``upper_arm``: S to the elbow E, moves with α;
- ``forearm``: E to the wrist W, moves with α;
- ``hand``: W to the flange, fixed for a given TCP pose;
- tool capsules, given in the flange frame, fixed for a given TCP pose.

Only the upper arm and the forearm move when α changes, and each of their points turns about
the shoulder-wrist axis at most R (the circle's radius) from it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InvalidInput
from ..validate import brief

MOVING_LINKS = ("upper_arm", "forearm")
SELF_PAIRS = (("forearm", "base"), ("hand", "base"), ("hand", "upper_arm"))
"""Link pairs checked for self-collision; neighbours that share a joint are left out."""


@dataclass(frozen=True)
class ToolCapsule:
    """A capsule fixed to the flange: segment p0-p1 in the flange frame (m), radius (m)."""

    name: str
    p0: tuple[float, float, float]
    p1: tuple[float, float, float]
    radius: float

    def __post_init__(self) -> None:
        for field in ("p0", "p1"):
            value = np.asarray(getattr(self, field), dtype=float)
            if value.shape != (3,) or not np.isfinite(value).all():
                raise InvalidInput(
                    f"ToolCapsule({self.name!r}).{field}: expected 3 finite coordinates in m, "
                    f"got {brief(getattr(self, field))}"
                )
            object.__setattr__(self, field, tuple(value.tolist()))
        _check_radius(self.radius, f"ToolCapsule({self.name!r}).radius")


@dataclass(frozen=True)
class CollisionModel:
    """Capsule radii (m) of the arm's links, tool capsules and the self-collision switch.

    Attributes:
        base, upper_arm, forearm, hand: link radii, m, ≥ 0.
        tool: capsules fixed to the flange.
        self_collision: also keep the forearm and hand clear of the base column and the upper
            arm (the pairs in ``SELF_PAIRS``).
    """

    base: float = 0.08
    upper_arm: float = 0.06
    forearm: float = 0.06
    hand: float = 0.05
    tool: tuple[ToolCapsule, ...] = ()
    self_collision: bool = False

    def __post_init__(self) -> None:
        for field in ("base", "upper_arm", "forearm", "hand"):
            _check_radius(getattr(self, field), f"CollisionModel.{field}")
        tool = tuple(self.tool)
        if not all(isinstance(t, ToolCapsule) for t in tool):
            raise InvalidInput("CollisionModel.tool: expected a sequence of ToolCapsule")
        names = [t.name for t in tool]
        clash = set(names) & {"base", "upper_arm", "forearm", "hand"} or {
            n for n in names if names.count(n) > 1
        }
        if clash:
            raise InvalidInput(
                f"CollisionModel.tool: capsule names must be unique and differ from the links, "
                f"got {sorted(clash)}"
            )
        object.__setattr__(self, "tool", tool)

    @classmethod
    def iiwa14(cls) -> CollisionModel:
        """Radii covering the LBR iiwa 14 link housings: base 0.10, upper arm 0.09,
        forearm 0.08 and hand 0.075 m (housing diameters of about 0.16 m near A2-A4 plus the
        axis offsets of up to 0.06 m at A6, rounded up)."""
        return cls(base=0.10, upper_arm=0.09, forearm=0.08, hand=0.075)

    @classmethod
    def iiwa7(cls) -> CollisionModel:
        """Radii covering the LBR iiwa 7 link housings: base 0.09, upper arm 0.08,
        forearm 0.075 and hand 0.07 m."""
        return cls(base=0.09, upper_arm=0.08, forearm=0.075, hand=0.07)

    def radius(self, link: str) -> float:
        """The radius of a link or tool capsule by name."""
        if link in ("base", "upper_arm", "forearm", "hand"):
            return getattr(self, link)
        for t in self.tool:
            if t.name == link:
                return t.radius
        raise InvalidInput(f"link: unknown link {link!r}, expected one of {self.link_names}")

    @property
    def link_names(self) -> tuple[str, ...]:
        return ("base", "upper_arm", "forearm", "hand", *(t.name for t in self.tool))


def _check_radius(value: object, field: str) -> None:
    ok = isinstance(value, (int, float, np.floating)) and not isinstance(value, bool)
    if not ok or not math.isfinite(value) or value < 0.0:
        raise InvalidInput(f"{field}: expected a radius ≥ 0 in m, got {brief(value)}")


def fixed_capsules(
    model: CollisionModel,
    d_bs: float,
    W: np.ndarray,
    flange: np.ndarray,
    base: np.ndarray | None = None,
):
    """The capsules that do not move with α: [(name, p0, p1, radius)] in the base frame.

    Args:
        W: the wrist centre (3,).
        flange: the 4×4 flange pose.
        base: the arm's base transform (4×4) when W and the flange are in the user's frame
            and it is not the identity: the base column runs from its origin along its z.
    """
    p0, p1 = np.zeros(3), np.array([0.0, 0.0, d_bs])
    if base is not None:
        p0, p1 = base[:3, 3].copy(), base[:3, :3] @ p1 + base[:3, 3]
    out = [
        ("base", p0, p1, model.base),
        ("hand", np.asarray(W, dtype=float), flange[:3, 3].copy(), model.hand),
    ]
    R, p = flange[:3, :3], flange[:3, 3]
    for t in model.tool:
        out.append((t.name, p + R @ np.array(t.p0), p + R @ np.array(t.p1), t.radius))
    return out
