"""Checks of scalar arguments shared by the modules: one message style for every field."""

from __future__ import annotations

import math

from .errors import InvalidInput


def finite_number(value: object, field: str, what: str, minimum: float | None = None) -> float:
    """``value`` as a float, or :class:`InvalidInput` naming the field, the value and ``what``
    was expected (e.g. "a finite angle in rad"). Strings and bools are refused, not parsed."""
    if isinstance(value, (str, bytes, bool)):
        raise InvalidInput(f"{field}: expected {what}, got {value!r}")
    try:
        number = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise InvalidInput(f"{field}: expected {what}, got {value!r}") from None
    if not math.isfinite(number) or (minimum is not None and number < minimum):
        raise InvalidInput(f"{field}: expected {what}, got {value!r}")
    return number
