"""Checks of scalar arguments shared by the modules: one message style for every field."""

from __future__ import annotations

import math

from .errors import InvalidInput


def finite_number(value: object, field: str, what: str, minimum: float | None = None) -> float:
    """``value`` as a float, or :class:`InvalidInput` naming the field, the value and ``what``
    was expected (e.g. "a finite angle in rad"). Strings and bools are refused, not parsed."""
    if isinstance(value, (str, bytes, bool, complex)) or type(value).__name__ == "bool_":
        raise InvalidInput(f"{field}: expected {what}, got {brief(value)}")
    try:
        number = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError, OverflowError):  # OverflowError: an int beyond float range
        raise InvalidInput(f"{field}: expected {what}, got {brief(value)}") from None
    if not math.isfinite(number) or (minimum is not None and number < minimum):
        raise InvalidInput(f"{field}: expected {what}, got {brief(value)}")
    return number


def brief(value: object, limit: int = 60, style: str = "python") -> str:
    """A short text for ``value`` in messages, at most about ``limit`` characters, written as
    Python's repr writes it (``style="python"``) or as JSON (``style="json"``: null, true).

    It walks the value itself and stops once the budget is spent, so a huge or alias-shared
    structure (a YAML alias bomb expands to billions of items) costs O(limit), and a huge
    integer is described by its size rather than converted to digits.
    """
    out: list[str] = []
    budget = [limit + 1]
    json = style == "json"

    def emit(text: str) -> None:
        out.append(text)
        budget[0] -= len(text)
        if budget[0] <= 0:
            raise _Spent

    def walk(v: object, depth: int) -> None:
        if v is None:
            emit("null" if json else "None")
        elif isinstance(v, bool):
            emit(("true" if v else "false") if json else repr(v))
        elif isinstance(v, int):
            emit(str(v) if abs(v) < 10**30 else f"<an integer of {v.bit_length()} bits>")
        elif isinstance(v, float):
            emit(repr(v))
        elif isinstance(v, str):
            cut = v[: budget[0] + 1]
            if json:
                emit(
                    '"' + cut.replace("\\", "\\\\").replace('"', '\\"') + ('"' if cut == v else "")
                )
            else:
                emit(repr(cut) if cut == v else repr(cut)[:-1])
        elif depth > 8:
            emit("...")
        elif isinstance(v, dict):
            emit("{")
            for i, (k, x) in enumerate(v.items()):
                if i:
                    emit(", ")
                walk(k, depth + 1)
                emit(": ")
                walk(x, depth + 1)
            emit("}")
        elif isinstance(v, (list, tuple)):
            close = ")" if isinstance(v, tuple) and not json else "]"
            emit("(" if close == ")" else "[")
            for i, x in enumerate(v):
                if i:
                    emit(", ")
                walk(x, depth + 1)
            emit("," + close if close == ")" and len(v) == 1 else close)
        else:
            text = object.__repr__(v) if _costly_repr(v) else repr(v)
            emit(text[: budget[0] + 1])

    try:
        walk(value, 0)
    except _Spent:
        text = "".join(out)
        return text[: max(limit - 3, 1)] + "..."
    return "".join(out)


class _Spent(Exception):
    """The message budget of :func:`brief` is spent."""


def _costly_repr(value: object) -> bool:
    # numpy arrays summarise themselves; anything else with a length could be huge.
    if type(value).__module__ == "numpy":
        return False
    try:
        return len(value) > 100  # type: ignore[arg-type]
    except Exception:
        return False
