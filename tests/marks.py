"""Test marks shared by the suites."""

from __future__ import annotations

from collections.abc import Iterable

import pytest


def quick_first(values: Iterable, keep: int = 1, unpack: bool = False) -> list:
    """Parameter values for ``pytest.mark.parametrize`` whose first ``keep`` run in the quick
    loop and the rest only in the whole suite (marked ``slow``); ``unpack`` for values that
    are tuples of several argument names."""
    out = []
    for i, value in enumerate(values):
        if i < keep:
            out.append(value)
        else:
            args = value if unpack else (value,)
            out.append(pytest.param(*args, marks=pytest.mark.slow))
    return out
