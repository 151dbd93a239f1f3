"""``resolver bench trajectory --compare``: resolve against the baselines, in one process.

Every method runs on the same problem in the configuration ``resolve`` chose, and is measured
by the same exact check (:mod:`resolver.verify`) and the same objective (:class:`PathCost` with
``resolve``'s targets). Times are wall-clock medians over ``repeats`` runs and include
everything a method needs to produce its joints: ``resolve`` and the grid DP and greedy build
their own feasibility maps; the fixed-α and pseudo-inverse baselines need none, and their
measurement setup is built once, outside the timing.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import ResolverError
from ..model.arm import Arm
from ..model.config import Config
from ..path import casadi_backend
from ..path.options import SOLVERS, ResolveOptions
from ..path.resolve import resolve
from ..path.result import CHECK_TOL, Resolution
from ..problem.load import load_problem
from ..scene.scene import Scene
from .baselines import ProblemSetup, fixed_alpha, greedy, grid_dp, pseudo_inverse, setup_problem
from .bench import line_path, workcell

PROBLEMS = Path(__file__).resolve().parent.parent / "problems"
"""The curated problem files of the source tree (absent from an installed wheel)."""


@dataclass(frozen=True)
class Case:
    """One problem of the comparison: arm, TCP poses (N, 4, 4) in the base frame (m), times
    (N,) in s, scene, configuration (or ``"auto"``) and options."""

    name: str
    arm: Arm
    poses: np.ndarray
    times: np.ndarray
    scene: Scene | None = None
    config: Config | int | str = "auto"
    options: ResolveOptions = field(default_factory=ResolveOptions)


@dataclass(frozen=True)
class CompareRow:
    """One method on one problem.

    Attributes:
        problem, method: names.
        ok: the exact check passed.
        status: the result's status.
        position: (waypoints outside the position limits, worst excess in rad).
        velocity: (steps over a speed limit, worst excess in rad/s), by finite differences.
        fk: the largest TCP position error of fk(q) from the poses, m.
        clearance: the minimum clearance, m (inf without a scene).
        acceleration_sq: Σ_k ‖q̈_k‖², rad²/s⁴, second differences at the interior waypoints.
        jerk_sq: Σ_k ‖q⃛_k‖², rad²/s⁶, differences of those.
        peak_speed: max over joints and steps of |q̇| / limit.
        seconds: wall-clock time, s.
        cost: the objective of ``resolve`` (PathCost) at the result.
        cost_ratio, time_ratio: cost and time over those of the grid DP.
        first_seconds: wall-clock time of the untimed warm-up call, s; for CasADi it includes
            building the solver, which that call starts from an empty cache.
        map_seconds: of the last timed run, the seconds spent on the feasibility map and the
            corridor, which ``resolve`` and the grid DP build alike (nan for the others).
        note: why a method was skipped or failed, or its status detail.
    """

    problem: str
    method: str
    ok: bool
    status: str
    position: tuple[int, float]
    velocity: tuple[int, float]
    fk: float
    clearance: float
    acceleration_sq: float
    jerk_sq: float
    peak_speed: float
    seconds: float
    cost: float
    cost_ratio: float = math.nan
    time_ratio: float = math.nan
    first_seconds: float = math.nan
    map_seconds: float = math.nan
    note: str = ""


DP_METHOD = "DP-360"


def _timed(fn: Callable[[], Resolution], repeats: int) -> tuple[Resolution, float, float]:
    """The last result of ``repeats`` calls, their median wall-clock time and the time of the
    warm-up call before them, s (imports, caches and CasADi's solver build fall in the
    warm-up, which is reported on its own)."""
    started = time.perf_counter()
    result = fn()
    first = time.perf_counter() - started
    times = []
    for _ in range(repeats):
        started = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - started)
    return result, float(np.median(times)), first


def _map_seconds(res: Resolution) -> float:
    """Seconds of the feasibility map and corridor in a result's timings: the grid DP's
    set-up, or resolve's stages of those names."""
    timings = res.timings
    if "setup" in timings:
        return float(timings["setup"])
    if "feasibility" in timings:
        return float(timings["feasibility"] + timings.get("corridor", 0.0))
    return math.nan


def _row(
    case: Case,
    method: str,
    res: Resolution,
    seconds: float,
    first: float,
    setup: ProblemSetup,
    note: str = "",
) -> CompareRow:
    q, t, arm = res.q, res.t, case.arm
    nan = math.nan
    if not np.isfinite(q).all():
        headline = res.report.split("\n")[1] if "\n" in res.report else res.report
        return CompareRow(
            case.name,
            method,
            False,
            res.status.value,
            position=(0, nan),
            velocity=(0, nan),
            fk=nan,
            clearance=nan,
            acceleration_sq=nan,
            jerk_sq=nan,
            peak_speed=nan,
            seconds=seconds,
            cost=nan,
            first_seconds=first,
            map_seconds=_map_seconds(res),
            note=note or headline.strip(),
        )
    over = np.maximum(arm.lower - q, q - arm.upper).max(axis=1)
    speed = np.abs(np.diff(q, axis=0)) / np.diff(t)[:, None]
    fast = (speed - arm.velocity).max(axis=1)
    acc = setup.cost.accelerations(q)
    jerk = np.diff(acc, axis=0) / np.diff(t[1:-1])[:, None]
    drift = float(np.linalg.norm(arm.fk(q)[:, :3, 3] - case.poses[:, :3, 3], axis=1).max())
    return CompareRow(
        problem=case.name,
        method=method,
        ok=res.ok,
        status=res.status.value,
        position=(int((over > CHECK_TOL).sum()), float(max(over.max(), 0.0))),
        velocity=(int((fast > CHECK_TOL).sum()), float(max(fast.max(), 0.0))),
        fk=drift,
        clearance=float(res.clearance.min()),
        acceleration_sq=float((acc * acc).sum()),
        jerk_sq=float((jerk * jerk).sum()),
        peak_speed=float((speed / arm.velocity).max()),
        seconds=seconds,
        cost=setup.cost.value(q, res.alpha),
        first_seconds=first,
        map_seconds=_map_seconds(res),
        note=note,
    )


def compare_case(case: Case, *, bins: int = 360, repeats: int = 1) -> tuple[list[CompareRow], str]:
    """Run every method on one problem.

    Args:
        case: the problem.
        bins: the grid DP's α grid size.
        repeats: timed runs per method (the median is reported), ≥ 1.

    Returns:
        The rows, in the order of the table, and a note ('' or why methods were skipped).
    """

    repeats = max(1, int(repeats))
    arm, P, t, scene, options = case.arm, case.poses, case.times, case.scene, case.options
    rows: list[tuple[str, Resolution, float, float, str]] = []

    def run_resolve(solver: str) -> Resolution:
        return resolve(arm, P, t, scene=scene, config=case.config, solver=solver, options=options)

    osqp, *osqp_times = _timed(lambda: run_resolve("osqp"), repeats)
    rows.append(("resolve osqp", osqp, *osqp_times, ""))
    notes = []
    if "casadi" in SOLVERS:
        try:
            casadi_backend.clear_cache()  # so the warm-up call pays for building the solver
            casadi, *casadi_times = _timed(lambda: run_resolve("casadi"), repeats)
            rows.append(("resolve casadi", casadi, *casadi_times, ""))
        except (ResolverError, ImportError, RuntimeError) as exc:
            notes.append(f"resolve casadi failed: {exc}")
    else:
        notes.append("resolve casadi skipped: 'casadi' is not in resolver.path.options.SOLVERS")
    if osqp.config is None:
        notes.append(f"baselines skipped: resolve found no configuration ({osqp.status.value})")
        setup = setup_problem(arm, P, t, config=0, scene=scene, options=options)
        return [_row(case, m, r, s, f, setup, n) for m, r, s, f, n in rows], "; ".join(notes)
    cfg = osqp.config
    shared = {"scene": scene, "options": options}
    setup = setup_problem(arm, P, t, config=cfg, **shared)

    def dp() -> Resolution:
        return grid_dp(arm, P, t, config=cfg, bins=bins, scene=scene, options=options)

    dp_res, *dp_times = _timed(dp, repeats)
    dp_label = DP_METHOD if bins == 360 else f"DP-{bins}"
    rows.append((dp_label, dp_res, *dp_times, ""))
    start = next((r.q[0] for r in (osqp, dp_res) if np.isfinite(r.q[0]).all()), None)
    if start is None:
        start = arm.ik(P[0], 0.0, cfg)  # transported α = fixed α at the first pose
    baselines: list[tuple[str, Callable[[], Resolution]]] = [
        ("pseudo-inverse", lambda: pseudo_inverse(arm, P, t, start, **shared, setup=setup)),
        ("fixed α = 0", lambda: fixed_alpha(arm, P, t, config=cfg, **shared, setup=setup)),
        ("greedy", lambda: greedy(arm, P, t, config=cfg, **shared)),
    ]
    for method, fn in baselines:
        rows.append((method, *_timed(fn, repeats), ""))
    out = [_row(case, m, r, s, f, setup, n) for m, r, s, f, n in rows]
    reference = next(r for r in out if r.method == dp_label)
    out = [_ratios(r, reference) for r in out]
    return out, "; ".join(notes)


def _ratios(row: CompareRow, reference: CompareRow) -> CompareRow:
    from dataclasses import replace

    cost = row.cost / reference.cost if reference.cost > 0 else math.nan
    return replace(row, cost_ratio=cost, time_ratio=row.seconds / reference.seconds)


def standard_cases(quick: bool = False) -> tuple[list[Case], list[str]]:
    """The four problems of the comparison, and notes on any that are missing.

    The benchmark line (:func:`resolver.bench.line_path`, N = 1,000 over 10 s, or 200 with
    ``quick``) with and without :func:`resolver.bench.workcell`, and the problem files
    ``fig8_wrist_vertical`` and ``window_between_boxes``.
    """

    arm = Arm.iiwa14()
    N = 200 if quick else 1000
    poses, times = line_path(arm, N, 10.0)
    cases = [
        Case(f"line N={N}", arm, poses, times, config=0),
        Case(f"line N={N} + workcell", arm, poses, times, scene=workcell(), config=0),
    ]
    notes = []
    for name in ("fig8_wrist_vertical", "window_between_boxes"):
        path = PROBLEMS / f"{name}.yaml"
        if not path.exists():
            notes.append(f"{name} skipped: {path} not found")
            continue
        problem = load_problem(path)
        cases.append(
            Case(
                name,
                problem.arm,
                problem.poses,
                problem.times,
                problem.scene,
                problem.config,
                problem.options,
            )
        )
    return cases, notes


def _number(value: float, width: int, spec: str) -> str:
    if not math.isfinite(value):
        return f"{'—' if math.isnan(value) else '∞':>{width}}"
    return f"{value:>{width}{spec}}"


COLUMNS = (
    ("method", 15),
    ("ok", 4),
    ("pos viol", 13),
    ("vel viol", 13),
    ("FK m", 8),
    ("min clr m", 10),
    ("Σ‖q̈‖²", 9),
    ("Σ‖jerk‖²", 9),
    ("|q̇|/lim", 9),
    ("time s", 8),
    ("first s", 8),
    ("cost", 9),
    ("cost/DP", 8),
    ("time/DP", 8),
)


def format_table(rows: Sequence[CompareRow]) -> str:
    """The rows as a plain-text table, one block per problem, each with the target's verdict.

    Position violations are given as waypoints (worst excess in degrees), velocity violations
    as steps (worst excess in rad/s); "first s" is the warm-up call's time.
    """
    header = " ".join(
        f"{name:>{width}}" if i else f"{name:<{width}}" for i, (name, width) in enumerate(COLUMNS)
    )
    lines = []
    for problem in dict.fromkeys(r.problem for r in rows):
        block = [r for r in rows if r.problem == problem]
        lines += ["", f"== {problem} ==", header]
        for r in block:
            cells = [f"{r.method:<15}", f"{'yes' if r.ok else 'no':>4}"]
            for count, worst, scale in (
                (*r.position, math.degrees(1.0)),
                (*r.velocity, 1.0),
            ):
                if math.isnan(worst):
                    text = "—"
                else:
                    text = f"{count} ({worst * scale:.2g})" if count else "0"
                cells.append(f"{text:>13}")
            cells += [
                _number(r.fk, 8, ".1e"),
                _number(r.clearance, 10, ".4f"),
                _number(r.acceleration_sq, 9, ".3g"),
                _number(r.jerk_sq, 9, ".3g"),
                _number(r.peak_speed, 9, ".3f"),
                _number(r.seconds, 8, ".3f"),
                _number(r.first_seconds, 8, ".3f"),
                _number(r.cost, 9, ".3g"),
                _number(r.cost_ratio, 8, ".3g"),
                _number(r.time_ratio, 8, ".3g"),
            ]
            line = " ".join(cells)
            if r.note:
                line += f"  {r.note}"
            lines.append(line)
        lines += _verdicts(block)
    return "\n".join(lines)


def _verdicts(block: Sequence[CompareRow]) -> list[str]:
    """The issue's targets for one problem: resolve with OSQP against the grid DP on cost,
    violations and time (≤ 0.1×), and resolve with CasADi on time (≤ 1×, warm and on the
    first call, which builds the solver)."""
    found = {r.method: r for r in block}
    osqp = found.get("resolve osqp")
    dp = next((r for r in block if r.method.startswith("DP-")), None)
    if osqp is None or dp is None or not math.isfinite(osqp.cost_ratio):
        return ["target: not assessed (resolve or the grid DP has no result)"]

    def verdict(met: bool) -> str:
        return "meets" if met else "MISSES"

    lines = [
        f"target for resolve osqp: cost ≤ {dp.method} {verdict(osqp.cost_ratio <= 1.0)}, "
        f"no violations {verdict(osqp.ok)}, time ≤ 0.1 × {dp.method} "
        f"{verdict(osqp.time_ratio <= 0.1)} (cost ratio {osqp.cost_ratio:.3f}, time ratio "
        f"{osqp.time_ratio:.3f})"
    ]
    if osqp.time_ratio > 0.1 and math.isfinite(osqp.map_seconds + dp.map_seconds):
        rest, dp_rest = osqp.seconds - osqp.map_seconds, dp.seconds - dp.map_seconds
        lines.append(
            f"  the feasibility map and corridor, built alike by both, take {osqp.map_seconds:.3f}"
            f" s of resolve's {osqp.seconds:.3f} s and {dp.map_seconds:.3f} s of {dp.method}'s "
            f"{dp.seconds:.3f} s; the rest takes {rest:.3f} s against {dp_rest:.3f} s "
            f"({rest / dp_rest:.3f}×)"
        )
    casadi = found.get("resolve casadi")
    if casadi is not None and math.isfinite(casadi.time_ratio):
        first_ratio = casadi.first_seconds / dp.seconds
        met = casadi.ok and casadi.time_ratio <= 1.0 and first_ratio <= 1.0
        lines.append(
            f"target for resolve casadi: passes and time ≤ 1 × {dp.method} {verdict(met)} "
            f"(time ratio {casadi.time_ratio:.3f}, first call {first_ratio:.3f})"
        )
    return lines


def run_compare(quick: bool = False) -> int:
    """Print the comparison of every method on the standard problems; returns 0."""
    import platform

    print(
        f"machine: {platform.machine()}, {platform.processor() or 'cpu'}, "
        f"Python {platform.python_version()}, numpy {np.__version__}"
    )
    cases, notes = standard_cases(quick)
    repeats = 1 if quick else 3
    print(
        f"times: median of {repeats} run(s) after a warm-up run, s. pos viol: waypoints outside "
        "the position limits "
        "(worst, °); vel viol: steps over a speed limit (worst excess, rad/s); costs are "
        "resolve's objective"
    )
    rows = []
    for case in cases:
        found, note = compare_case(case, repeats=repeats)
        rows += found
        if note:
            notes.append(f"{case.name}: {note}")
    print(format_table(rows))
    for note in notes:
        print(f"note: {note}")
    return 0
