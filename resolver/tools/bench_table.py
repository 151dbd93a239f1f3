"""Rows and tables of ``resolver bench``: a measured median next to its target and verdict."""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Row:
    """One benchmark measurement; ``value`` in ``unit``, compared with ``target`` by ``better``."""

    measure: str
    value: float
    unit: str
    target: float | None = None
    better: str = "lower"
    note: str = ""

    @property
    def verdict(self) -> str:
        if self.target is None:
            return ""
        met = self.value <= self.target if self.better == "lower" else self.value >= self.target
        return "meets" if met else "MISSES"


def median_per_call(fn: Callable[[], object], calls: int, repeats: int) -> float:
    """Median over ``repeats`` runs of ``fn`` (which makes ``calls`` calls), in s per call."""
    fn()  # warm-up
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times)) / calls


def format_rows(title: str, rows: Sequence[Row]) -> str:
    """A plain-text table of benchmark rows."""
    lines = [title, f"{'measure':<36}{'median':>12}  {'unit':<14}{'target':>10}  verdict  note"]
    for r in rows:
        target = (
            "" if r.target is None else ("≤ " if r.better == "lower" else "≥ ") + f"{r.target:g}"
        )
        lines.append(
            f"{r.measure:<36}{r.value:>12.3f}  {r.unit:<14}{target:>10}  {r.verdict:<7}  {r.note}"
        )
    return "\n".join(lines)
