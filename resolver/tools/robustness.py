"""Every verdict of resolve on a battery of paths, confronted with an independent route.

- A trajectory it returns is re-checked here from the joint values alone: FK closure, joint
  limits with the margin, joint speeds by forward differences, one configuration and, with a
  scene, clearance through forward kinematics.
- A verdict of infeasibility (no feasible α, corridor broken, too fast, solver failed, check
  failed) is confronted with the grid dynamic program of :func:`resolver.tools.baselines.grid_dp`
  over every configuration: a grid path that passes the exact check is a false verdict.
- "Too fast, k× more time" is re-solved with the times stretched by k: it must solve.
- A solved path is re-solved from its own first joint state (``q_start = r.q[0]``): it must
  solve at a cost no worse than 1.01× r's, costs compared by ``Resolution.smoothness`` (the
  trajectory's own; the tie-breaking centering pull in ``cost`` is measured from each solve's
  own corridor).
- A random valid joint state at the first pose as ``q_start``, against the grid DP started there.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..model.arm import Arm
from ..model.config import Config
from ..path.check import transported_reference
from ..path.corridor import reference_offsets
from ..path.options import ResolveOptions
from ..path.resolve import resolve
from ..path.result import Resolution, Status
from ..scene.scene import Scene
from .baselines import grid_dp
from .battery import Case

CHECK_TOL = 1e-9
COST_RATIO = 1.01


@dataclass
class Audit:
    """What the battery found on one case.

    Attributes:
        case: the case's name.
        status: resolve's status (auto configuration).
        seconds: resolve's time (auto), s.
        q_start_seconds: time of the re-solve from ``r.q[0]`` (NaN when not solved), s.
        random_start_seconds: time of the solve from a random valid start (NaN if none), s.
        invalid: problems of a returned trajectory (empty when valid).
        false_infeasible: verdicts that an independent route refutes.
        solver_failures: verdicts that are solver failures, not claims about the path.
        q_start_failures: re-solves from ``r.q[0]`` that failed or cost more than 1.01×.
        stretch_failures: "too fast" factors whose stretched re-solve did not solve.
        capped: backend subproblems that stopped at an iteration cap.
        start: the joint state of the q_start re-solve (r.q[0], else the random start), rad.
    """

    case: str
    status: str
    seconds: float
    q_start_seconds: float = math.nan
    random_start_seconds: float = math.nan
    invalid: list[str] = field(default_factory=list)
    false_infeasible: list[str] = field(default_factory=list)
    solver_failures: list[str] = field(default_factory=list)
    q_start_failures: list[str] = field(default_factory=list)
    stretch_failures: list[str] = field(default_factory=list)
    capped: int = 0
    start: np.ndarray | None = None


def validate(
    arm: Arm,
    poses: np.ndarray,
    times: np.ndarray,
    q: np.ndarray,
    scene: Scene | None,
    options: ResolveOptions,
) -> list[str]:
    """Problems of joint values q (N, 7) as a trajectory through ``poses`` at ``times``, checked
    from q alone (nothing of resolve's α machinery): '' entries never; empty when valid."""
    problems = []
    if not np.isfinite(q).all():
        return ["non-finite joint values"]
    fk = float(np.abs(arm.fk(q) - poses).max())
    if fk > CHECK_TOL:
        problems.append(f"FK closure {fk:.2e}")
    low = arm.lower + options.joint_margin - CHECK_TOL
    high = arm.upper - options.joint_margin + CHECK_TOL
    outside = (q < low) | (q > high)
    if outside.any():
        k, j = np.argwhere(outside)[0]
        problems.append(f"joint {j + 1} at waypoint {k} outside its limits: {q[k, j]:.6f} rad")
    speed = np.abs(np.diff(q, axis=0)) / np.diff(times)[:, None] / arm.velocity
    if speed.max() > 1.0 + CHECK_TOL:
        problems.append(f"joint speed {speed.max():.4f}× its limit")
    signs = np.where(q[:, [1, 3, 5]] < 0.0, -1, 1)
    if (signs != signs[0]).any():
        problems.append("configuration changes")
    if scene is not None and len(scene):
        clearance = scene.clearance_along(arm, q)
        if clearance.min() < options.obstacle_margin - CHECK_TOL:
            problems.append(f"clearance {clearance.min():.4f} m below the margin")
    return problems


def backend_caps(res: Resolution) -> int:
    """Subproblems of ``res``'s backends that stopped at an iteration cap."""
    return sum(b.capped for b in res.backends)


def grid_refutes(
    arm: Arm,
    case: Case,
    options: ResolveOptions,
    configs: list[Config],
    alpha_start: float | None = None,
    bins: int = 360,
) -> Resolution | None:
    """A grid-DP trajectory over ``configs`` that passes the independent check, or None."""
    for cfg in configs:
        grid = grid_dp(
            arm,
            case.poses,
            case.times,
            config=cfg,
            bins=bins,
            scene=case.scene,
            options=options,
            alpha_start=alpha_start,
        )
        if grid.ok and not validate(arm, case.poses, case.times, grid.q, case.scene, options):
            return grid
    return None


def random_start(
    arm: Arm, case: Case, options: ResolveOptions, rng: np.random.Generator
) -> np.ndarray | None:
    """A random joint state at the first pose inside the limits with margin and, with a scene,
    clear by the margin: a configuration drawn among those with feasible α, α uniform there."""
    T = case.poses[0]
    choices = []
    for index, arcs in enumerate(arm.feasible_arcs_all(T, margin=options.joint_margin)):
        if case.scene is not None and len(case.scene) and not arcs.is_empty:
            arcs = arcs & case.scene.free_arcs(arm, T, margin=options.obstacle_margin)
        if not arcs.is_empty:
            choices.append((index, arcs))
    if not choices:
        return None
    index, arcs = choices[int(rng.integers(len(choices)))]
    spans = np.array([hi - lo for lo, hi in arcs.intervals])
    pick = int(rng.choice(len(spans), p=spans / spans.sum()))
    lo, hi = arcs.intervals[pick]
    # Keep off the ends: a start on a limit leaves the smoother no room to be honest about.
    alpha = rng.uniform(lo + 0.05 * (hi - lo), hi - 0.05 * (hi - lo))
    return arm.ik(T, alpha, index)


def audit(
    case: Case,
    options: ResolveOptions | None = None,
    seed: int = 0,
    refute: bool = True,
    timing_repeats: int = 1,
) -> Audit:
    """Run every check of the module docstring on one case; the re-solve from ``r.q[0]`` is
    timed ``timing_repeats`` times (each on a fresh scene) and its median kept, the first
    run's result checked."""
    options = options or ResolveOptions()
    arm, P, t, scene = case.arm, case.poses, case.times, case.scene
    started = time.perf_counter()
    r = resolve(arm, P, t, scene=scene, options=options)
    out = Audit(case.name, r.status.value, time.perf_counter() - started, capped=backend_caps(r))
    if r.ok:
        out.start = r.q[0]
        out.invalid += validate(arm, P, t, r.q, scene, options)
        started = time.perf_counter()
        again = resolve(arm, P, t, scene=_cold(scene), q_start=r.q[0], options=options)
        times = [time.perf_counter() - started]
        for _ in range(timing_repeats - 1):  # for the timing only
            started = time.perf_counter()
            resolve(arm, P, t, scene=_cold(scene), q_start=r.q[0], options=options)
            times.append(time.perf_counter() - started)
        out.q_start_seconds = float(np.median(times))
        out.capped += backend_caps(again)
        if not again.ok:
            out.q_start_failures.append(f"from r.q[0]: {again.status.value}")
        elif again.smoothness > COST_RATIO * r.smoothness + 1e-12:
            ratio = again.smoothness / r.smoothness
            out.q_start_failures.append(f"from r.q[0]: smoothness cost {ratio:.3f}× r's")
        else:
            out.invalid += validate(arm, P, t, again.q, scene, options)
    elif r.status is not Status.UNREACHABLE:
        _confront(out, case, r, options, list(Config.all()), None, None, refute)
    rng = np.random.default_rng(seed)
    q0 = random_start(arm, case, options, rng) if r.status is not Status.UNREACHABLE else None
    if q0 is not None:
        out.start = q0 if out.start is None else out.start
        started = time.perf_counter()
        s = resolve(arm, P, t, scene=_cold(scene), q_start=q0, options=options)
        out.random_start_seconds = time.perf_counter() - started
        out.capped += backend_caps(s)
        if s.ok:
            out.invalid += validate(arm, P, t, s.q, scene, options)
            if np.abs(s.q[0] - q0).max() > 1e-9:
                out.invalid.append("q[0] differs from q_start")
        else:
            offset = reference_offsets(arm, P, transported_reference(arm, P))[0]
            alpha0 = float((arm.arm_angle(q0) - offset + math.pi) % math.tau - math.pi)
            _confront(
                out, case, s, options, [arm.config_of(q0)], alpha0, q0, refute, "random start"
            )
    return out


def _cold(scene: Scene | None) -> Scene | None:
    """The same obstacles in a new Scene: a Scene keeps the certified arcs of the paths it
    has seen, and a re-solve timed against the first call must not reuse them."""
    return None if scene is None else Scene(list(scene.obstacles))


def _confront(out, case, r, options, configs, alpha_start, q_start, refute, label="auto"):
    """Stretch a "too fast" verdict by its factor; refute any verdict by the grid DP."""
    arm = case.arm
    if r.status is Status.TOO_FAST:
        factor = max((f for _, _, f in r.stretch), default=math.nan)
        if not math.isfinite(factor):
            out.stretch_failures.append(f"{label}: too fast without a factor")
        else:
            t = case.times[0] + (case.times - case.times[0]) * factor
            stretched = resolve(arm, case.poses, t, scene=case.scene, options=options,
                                q_start=q_start)  # fmt: skip
            if not stretched.ok:
                out.stretch_failures.append(
                    f"{label}: stretched {factor:.3g}× still {stretched.status.value}"
                )
    if r.status is Status.SOLVER_FAILED:
        out.solver_failures.append(f"{label}: {r.solver_status}")
    if refute:
        grid = grid_refutes(arm, case, options, configs, alpha_start)
        if grid is not None:
            out.false_infeasible.append(
                f"{label}: resolve said {r.status.value!r}, grid DP found {grid.config} valid"
            )
