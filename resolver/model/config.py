"""Arm configurations: the signs of the shoulder, elbow and wrist joints (q2, q4, q6)."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..errors import InvalidInput
from ..validate import brief


class _Signs(NamedTuple):
    shoulder: int = 1
    elbow: int = 1
    wrist: int = 1


class Config(_Signs):
    """One of the 8 IK branches at a given redundancy angle.

    Each field is the sign (+1 or −1) of a joint value: ``shoulder`` of q2, ``elbow`` of q4 and
    ``wrist`` of q6. A joint value of exactly 0 counts as +1. The signs are of the joint values
    ``q`` as the robot reports them, after the per-joint sign convention of the arm.

    ``index = (q2 < 0) + 2·(q4 < 0) + 4·(q6 < 0)``, so ``Config(1, 1, 1).index == 0``.

    Raises:
        InvalidInput: a sign other than the integers +1 and −1 (``Config(2, 1, 1)``, a bool).
    """

    __slots__ = ()

    def __new__(cls, shoulder: int = 1, elbow: int = 1, wrist: int = 1) -> Config:
        for name, value in (("shoulder", shoulder), ("elbow", elbow), ("wrist", wrist)):
            if (
                isinstance(value, bool)
                or not isinstance(value, (int, np.integer))
                or value not in (1, -1)
            ):
                raise InvalidInput(f"Config.{name}: expected the sign +1 or -1, got {brief(value)}")
        return super().__new__(cls, int(shoulder), int(elbow), int(wrist))

    @property
    def index(self) -> int:
        """Branch number in 0..7, the row of :meth:`resolver.Arm.ik_all`."""
        return (self.shoulder < 0) + 2 * (self.elbow < 0) + 4 * (self.wrist < 0)

    @classmethod
    def from_index(cls, index: int) -> Config:
        """The configuration with the given branch number (0..7)."""
        if (
            isinstance(index, bool)
            or not isinstance(index, (int, np.integer))
            or not 0 <= index <= 7
        ):
            raise InvalidInput(f"config index: expected an integer in 0..7, got {brief(index)}")
        return _ALL[int(index)]

    @classmethod
    def all(cls) -> tuple[Config, ...]:
        """All 8 configurations in index order."""
        return _ALL

    def __repr__(self) -> str:
        sign = {1: "+", -1: "-"}  # the signs were checked on construction
        return (
            f"Config(shoulder={sign[self.shoulder]}, elbow={sign[self.elbow]}, "
            f"wrist={sign[self.wrist]}, index={self.index})"
        )


def as_config(value: object, field: str = "cfg") -> Config:
    """Accept a :class:`Config`, an index 0..7 or a (shoulder, elbow, wrist) triple of ±1."""
    if isinstance(value, Config):
        return value
    elif isinstance(value, (int, np.integer)) and not isinstance(value, bool):
        if 0 <= value <= 7:
            return _ALL[int(value)]
    elif isinstance(value, (tuple, list)) and len(value) == 3:
        try:
            return Config(*value)
        except InvalidInput:
            pass
    raise InvalidInput(
        f"{field}: expected a Config, an index 0..7 or three signs of ±1, got {brief(value)}"
    )


_ALL = tuple(
    Config(shoulder=-1 if i & 1 else 1, elbow=-1 if i & 2 else 1, wrist=-1 if i & 4 else 1)
    for i in range(8)
)
