"""Shared pieces of the problem schema: the error type, field validators, unknown-key hints."""

from __future__ import annotations

import difflib
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Annotated, Any

from pydantic import (
    AfterValidator,
    AllowInfNan,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    Strict,
    model_validator,
)

from ..errors import InvalidInput
from ..validate import brief

SCHEMA_VERSION = 1
FILE = "(file)"
"""The path given to errors in the file itself rather than in a field (syntax, missing file)."""


class ProblemError(InvalidInput):
    """A problem file or dict is invalid.

    Attributes:
        errors: ``(path, message)`` pairs, e.g. ``("scene[2].radius", "expected a number > 0,
            got -0.1")``; the exception's message lists them one per line as ``path: message``.
        source: the file, if the problem came from one.
    """

    def __init__(self, errors: Sequence[tuple[str, str]], source: Path | None = None) -> None:
        self.errors = tuple(errors)
        self.source = source
        where = f"{source}: " if source is not None else ""
        count = len(self.errors)
        lines = [f"{where}invalid problem, {count} error{'' if count == 1 else 's'}:"]
        lines += [f"  {path}: {message}" for path, message in self.errors]
        super().__init__("\n".join(lines))


class FieldError(ValueError):
    """A validator's error about a sub-field: ``loc`` is appended to the validated object's path."""

    def __init__(self, loc: tuple[str | int, ...], message: str) -> None:
        super().__init__(message)
        self.loc = loc


# ---------------------------------------------------------------- field types


def count_field(n: int):
    """A validator of lists of exactly ``n`` numbers; ``.count`` says n (for JSON schemas)."""

    def check(values: list) -> list:
        if len(values) != n:
            raise ValueError(f"needs {n} numbers, got {len(values)}")
        return values

    check.count = n
    return check


def matrix_rows(values: list) -> list:
    if len(values) != 4:
        raise ValueError(f"needs 4 rows of 4 numbers, got {len(values)} rows")
    return values


# Strict: a number must be a number in the file ("0.5" or true are mistakes, not 0.5 or 1).
Number = Annotated[float, Strict(), AllowInfNan(False)]
Positive = Annotated[Number, Field(gt=0)]
NonNegative = Annotated[Number, Field(ge=0)]
Count = Annotated[int, Strict(), Field(ge=1)]
Text = Annotated[str, Strict(), Field(min_length=1)]
Vec3 = Annotated[list[Number], AfterValidator(count_field(3))]
Vec4 = Annotated[list[Number], AfterValidator(count_field(4))]
Vec7 = Annotated[list[Number], AfterValidator(count_field(7))]
Matrix4 = Annotated[list[Vec4], AfterValidator(matrix_rows)]


def joint_values_field(positive: bool):
    """Seven per-joint values as a list, or some of them as ``{joint number 1..7: value}``."""

    def check(value: object) -> dict[int, float]:
        if isinstance(value, list):
            if len(value) != 7:
                raise ValueError(f"needs 7 numbers (one per joint), got {len(value)}")
            items = list(enumerate(value, start=1))
        elif isinstance(value, dict):
            items = []
            for key, v in value.items():
                joint = int(key) if isinstance(key, str) and key.isdigit() else key
                if isinstance(joint, bool) or joint not in range(1, 8):
                    raise ValueError(f"expected joint numbers 1..7 as keys, got {key!r}")
                items.append((joint, v))
        else:
            raise ValueError(
                f"expected 7 numbers or {{joint number: value}}, got {show_value(value)}"
            )
        out = {}
        for joint, v in items:
            ok = isinstance(v, (int, float)) and not isinstance(v, bool)
            try:
                ok = ok and math.isfinite(v)
            except OverflowError:  # an integer beyond the float range
                ok = False
            if not ok or (positive and v <= 0):
                what = "a positive number" if positive else "a finite number"
                raise ValueError(f"joint {joint}: expected {what}, got {show_value(v)}")
            out[joint] = float(v)
        return out

    return check


JointValues = Annotated[dict[int, float], BeforeValidator(joint_values_field(positive=False))]
JointRates = Annotated[dict[int, float], BeforeValidator(joint_values_field(positive=True))]


class UnknownKey:
    """Stands in for an unknown key's value and carries the keys its section allows."""

    def __init__(self, allowed: list[str]) -> None:
        self.allowed = allowed


class Spec(BaseModel):
    """Base of the file's sections: unknown keys are errors that name the keys expected."""

    model_config = ConfigDict(extra="forbid")

    @model_validator(mode="before")
    @classmethod
    def _tag_unknown_keys(cls, data: Any) -> Any:
        # pydantic's extra="forbid" reports every unknown key but not which keys were allowed;
        # the value it reports carries them (see unknown_key_message).
        if not isinstance(data, dict):
            return data
        allowed = list(cls.model_fields)
        if all(key in allowed for key in data):
            return data
        return {k: v if k in allowed else UnknownKey(allowed) for k, v in data.items()}


def unknown_key_message(key: object, value: object) -> str:
    if not isinstance(value, UnknownKey):
        return "unknown key"
    close = difflib.get_close_matches(str(key), value.allowed, n=1)
    hint = f"did you mean {close[0]!r}? " if close else ""
    return f"unknown key; {hint}expected one of {', '.join(value.allowed)}"


def field_path(loc: Sequence[str | int]) -> str:
    out = ""
    for part in loc:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out or "(top level)"


def show_value(value: object) -> str:
    """The value for an error message, at most 60 characters, in time independent of its size
    (an alias-expanded YAML value is never serialised whole)."""
    if value is None:
        return "nothing (null)"
    return brief(value, 60, style="json")


def one_of(spec: Spec, keys: Sequence[str]) -> None:
    given = [k for k in keys if getattr(spec, k) is not None]
    if len(given) != 1:
        got = f", got {' and '.join(given)}" if given else ""
        raise ValueError(f"expected exactly one of {', '.join(keys)}{got}")
