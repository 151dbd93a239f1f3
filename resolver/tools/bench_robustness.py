"""``resolver bench robustness``: the battery of :mod:`resolver.tools.battery`, every verdict
audited by :mod:`resolver.tools.robustness`, and seeded per-waypoint tracking with ssik's compiled
closed-form IK (the ``bench`` extra) on the same paths in the same process."""

from __future__ import annotations

import importlib
import math
import time

import numpy as np

from .battery import Case, battery
from .bench_table import Row
from .robustness import Audit, audit

SSIK_MODULES = {"iiwa14": "ssik.prebuilt.kuka.iiwa14_ik", "iiwa7": "ssik.prebuilt.kuka.iiwa7_ik"}


TIMING_REPEATS = 3
"""Runs of the re-solve from ``r.q[0]`` and of the ssik tracking per path; their medians make
the ratio (single runs of a few milliseconds swing by half on this machine)."""


def ssik_tracking(
    case: Case, q_start: np.ndarray, repeats: int = 1
) -> tuple[float, bool, bool] | None:
    """Seeded per-waypoint IK along the case with ssik (each waypoint seeded by the previous
    answer, one solution asked for): (seconds, the median of ``repeats`` runs; broke a
    velocity limit; changed configuration), or None without ssik or for an arm it has no
    module for."""
    name = "iiwa14" if case.arm.name.startswith("iiwa14") else case.arm.name
    try:
        module = importlib.import_module(SSIK_MODULES[name])
    except (KeyError, ImportError):
        return None
    times = []
    for _ in range(max(1, repeats)):
        q = np.empty((len(case.poses), 7))
        seed = np.asarray(q_start, dtype=float)
        started = time.perf_counter()
        for k, T in enumerate(case.poses):
            solutions = module.solve(T, max_solutions=1, q_seed=seed)
            if not solutions:
                return time.perf_counter() - started, True, True
            seed = q[k] = solutions[0].q
        times.append(time.perf_counter() - started)
    seconds = float(np.median(times))
    speed = np.abs(np.diff(q, axis=0)) / np.diff(case.times)[:, None] / case.arm.velocity
    signs = np.where(q[:, [1, 3, 5]] < 0.0, -1, 1)
    return seconds, bool(speed.max() > 1.0 + 1e-9), bool((signs != signs[0]).any())


def _percentile(values: list[float], p: float) -> float:
    finite = [v for v in values if math.isfinite(v)]
    return float(np.percentile(finite, p)) if finite else math.nan


def suite_robustness(quick: bool = False) -> list[Row]:
    """The battery (16 short paths with ``quick``, else 48 up to N = 3,000) and its verdicts."""
    cases = battery(count=16 if quick else 48, seed=7, max_waypoints=400 if quick else 3000)
    audits: list[Audit] = []
    tracking = []
    for i, case in enumerate(cases):
        result = audit(case, seed=i, timing_repeats=TIMING_REPEATS)
        audits.append(result)
        tracked = None
        if result.start is not None:
            tracked = ssik_tracking(case, result.start, TIMING_REPEATS)
            if tracked is not None:
                tracking.append((result, tracked))
        flags = [
            *result.invalid,
            *result.false_infeasible,
            *result.q_start_failures,
            *result.stretch_failures,
            *result.solver_failures,
        ]
        print(
            f"  {case.name:<34} N={len(case.times):>4}  {result.status:<34} "
            f"{result.seconds:6.2f} s  q_start {result.q_start_seconds:6.2f} s"
            + (
                f"  ssik {1e3 * tracked[0]:5.1f} ms ({result.q_start_seconds / tracked[0]:4.1f}×)"
                if tracked is not None and math.isfinite(result.q_start_seconds)
                else ""
            )
            + (f"  capped {result.capped}" if result.capped else "")
            + ("".join(f"\n      ! {f}" for f in flags))
        )
    solved = sum(a.status == "solved" for a in audits)
    auto = [a.seconds for a in audits]
    starts = [a.q_start_seconds for a in audits] + [a.random_start_seconds for a in audits]
    ratios = [
        a.q_start_seconds / t for a, (t, _, _) in tracking if math.isfinite(a.q_start_seconds)
    ]
    auto_over_start = [
        a.seconds / a.q_start_seconds for a in audits if math.isfinite(a.q_start_seconds)
    ]
    plain = [
        seconds
        for case, a in zip(cases, audits, strict=True)
        if case.scene is None
        for seconds in (a.seconds, a.q_start_seconds, a.random_start_seconds)
        if math.isfinite(seconds)
    ]
    rows = [
        Row("paths", len(audits), "count"),
        Row("solved (auto)", solved / len(audits), "fraction"),
        Row("false infeasible verdicts", sum(len(a.false_infeasible) for a in audits), "count", 0),
        Row("invalid trajectories", sum(len(a.invalid) for a in audits), "count", 0),
        Row("q_start=r.q[0] failures", sum(len(a.q_start_failures) for a in audits), "count", 0),
        Row(
            "stretched 'too fast' failures",
            sum(len(a.stretch_failures) for a in audits),
            "count",
            0,
        ),
        Row("solver failures", sum(len(a.solver_failures) for a in audits), "count"),
        Row("subproblems at an iteration cap", sum(a.capped for a in audits), "count", 0),
        Row("auto, median", float(np.median(auto)), "s"),
        Row("auto, p90", _percentile(auto, 90), "s"),
        Row("auto, max", max(auto), "s"),
        Row(
            "slowest call, no obstacles",
            max(plain, default=math.nan),
            "s",
            2.0,
            note="auto, q_start and random starts, N ≤ 3,000",
        ),
        Row("q_start, median", _percentile(starts, 50), "s"),
        Row("q_start, p90", _percentile(starts, 90), "s"),
        Row("q_start, max", _percentile(starts, 100), "s"),
        Row("auto / q_start, median", _percentile(auto_over_start, 50), "ratio", 2.0),
    ]
    if tracking:
        rows += [
            Row("q_start / ssik tracking, median", _percentile(ratios, 50), "ratio", 5.0),
            Row("q_start / ssik tracking, max", _percentile(ratios, 100), "ratio", 15.0),
            Row("ssik tracking, median", _percentile([t for _, (t, _, _) in tracking], 50), "s"),
            Row("ssik breaks a velocity limit", sum(v for _, (_, v, _) in tracking), "paths"),
            Row("ssik changes configuration", sum(c for _, (_, _, c) in tracking), "paths"),
        ]
    else:
        rows.append(Row("ssik tracking", math.nan, "s", note="ssik not installed (bench extra)"))
    return rows
