"""What :func:`resolver.resolve` returns: the status vocabulary, the resolution and its report."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from ..errors import Infeasible, Unreachable
from ..model.config import Config
from .feasibility import FeasibilityMap

CHECK_TOL = 1e-9


class Status(Enum):
    """Why a :class:`Resolution` is what it is."""

    SOLVED = "solved"
    UNREACHABLE = "unreachable"
    NO_FEASIBLE_ALPHA = "no feasible alpha"
    CORRIDOR_DISCONNECTED = "corridor disconnected"
    TOO_FAST = "too fast for the velocity limits"
    SOLVER_FAILED = "solver failed"
    CHECK_FAILED = "exact check failed"


class BackendStatus(str, Enum):
    """How a smoothing backend (the SQP, IPOPT) ended; a ``str`` so it compares to its value."""

    CONVERGED = "converged"
    REJECTED = "rejected"
    MAX_ITERATIONS = "max_iterations"
    INFEASIBLE = "infeasible"
    SOLVER_ERROR = "solver_error"

    def __str__(self) -> str:
        return self.value


@dataclass(frozen=True)
class BackendReport:
    """One smoothing backend's outcome within a resolve.

    Attributes:
        backend: ``"sqp"`` (the sequential QP and its QP solver) or ``"ipopt"``.
        status: how it ended.
        detail: the backend's own word: the last QP solver status, or IPOPT's return status.
        iterations: its iterations (SQP or IPOPT).
        capped: subproblems that stopped at their iteration cap (0 when none did).
    """

    backend: str
    status: BackendStatus
    detail: str
    iterations: int
    capped: int = 0


@dataclass(frozen=True)
class Violations:
    """The largest remaining violation of each constraint after the exact check (0 = none)."""

    fk: float = 0.0
    position: float = 0.0
    velocity: float = 0.0
    acceleration: float = 0.0
    clearance: float = 0.0
    config_changes: int = 0

    def worst(self) -> float:
        return max(self.fk, self.position, self.velocity, self.acceleration, self.clearance)


@dataclass(frozen=True)
class Resolution:
    """The result of :func:`resolve`.

    Attributes:
        ok: True when every waypoint passed the exact check.
        status: a :class:`Status`.
        q, qd, qdd: (N, 7) joint values, velocities and accelerations (rad, rad/s, rad/s²);
            NaN when nothing was solved.
        t: (N,) times, s.
        alpha: (N,) redundancy angles from the transported reference, rad.
        elbow: (N, 3) elbow positions, m.
        config: the configuration used.
        clearance: (N,) minimum obstacle clearance, m (inf without a scene).
        joint_margin: (N,) smallest distance of any joint to its limits, rad.
        feasibility: the feasibility map of the configuration (None if never built).
        report: a readable multi-line summary.
        violations: the exact check's largest remaining violations.
        iterations: SQP iterations.
        timings: seconds spent per stage.
        cost: the smoothing objective of the result, as the solver minimised it.
        smoothness: its joint terms alone (:meth:`resolver.path.cost.PathCost.smoothness`),
            a property of the trajectory: with the default ``"smooth"`` preference, ``cost``
            also holds the centering pull, which only breaks ties and measures α from the
            middle of the corridor that one solve chose (its start, its lazy windows), so
            trajectories from different calls compare by ``smoothness``.
        stretch: for TOO_FAST, (first, last, factor) ranges of waypoints and how much more
            time each needs.
        solver_status: the backends' own outcome: the SQP's (``"converged"``,
            ``"max_iterations"``, ``"infeasible"``, ...) and, with ``solver="casadi"``,
            ``"; IPOPT <status> (<IPOPT's return status>)"`` with a status of
            :data:`resolver.nlp.STATUSES` (when IPOPT did not converge, ``q`` is the SQP's
            and ``status`` says whether that passed the exact check); '' when no smoothing ran.
        backends: the same outcome, machine-readable: one :class:`BackendReport` per backend
            that ran, in order.
    """

    ok: bool
    status: Status
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    t: np.ndarray
    alpha: np.ndarray
    elbow: np.ndarray
    config: Config | None
    clearance: np.ndarray
    joint_margin: np.ndarray
    feasibility: FeasibilityMap | None
    report: str
    violations: Violations = field(default_factory=Violations)
    iterations: int = 0
    timings: dict[str, float] = field(default_factory=dict)
    cost: float = math.nan
    smoothness: float = math.nan
    stretch: tuple[tuple[int, int, float], ...] = ()
    solver_status: str = ""
    backends: tuple[BackendReport, ...] = ()

    def raise_for_status(self) -> Resolution:
        """Return self when ok, else raise :class:`Unreachable` or :class:`Infeasible`."""
        if self.ok:
            return self
        if self.status is Status.UNREACHABLE:
            raise Unreachable(self.report)
        raise Infeasible(self.report)


def failure_resolution(
    arm, P, t, status, report, timings, cfg=None, feasibility=None
) -> Resolution:
    N = len(P)
    nan = np.full((N, 7), np.nan)
    header = f"resolve: {status.value}" + (f" ({cfg})" if cfg is not None else "")
    return Resolution(
        ok=False,
        status=status,
        q=nan,
        qd=nan.copy(),
        qdd=nan.copy(),
        t=t,
        alpha=np.full(N, np.nan),
        elbow=np.full((N, 3), np.nan),
        config=cfg,
        clearance=np.full(N, np.nan),
        joint_margin=np.full(N, np.nan),
        feasibility=feasibility,
        report=f"{header}\n{report}",
        timings=timings,
    )


def _degrees_within_tolerance(angle: float) -> float:
    """An angle in degrees for a report, where a joint sitting on its limit to within the
    check's tolerance reads 0 rather than −0.000."""
    return 0.0 if -CHECK_TOL <= angle <= 0.0 else math.degrees(angle)


def trajectory_report(
    arm, cfg, t, alpha, q, margin, clearance, violations, status, costs, iterations
) -> str:
    """The readable summary of a checked trajectory; ``costs`` is (smoothness, objective)."""
    smoothness, objective = costs
    # The objective differs visibly only with a preference's pull (elbow_up, a target).
    shown = f"smoothness cost {smoothness:.6g}"
    if not math.isclose(objective, smoothness, rel_tol=1e-3):
        shown += f" (objective with the preference {objective:.6g})"
    qd = np.abs(np.diff(q, axis=0)) / np.diff(t)[:, None]
    peak = (qd / arm.velocity).max(axis=0)
    tightest = int(np.argmin(np.minimum(q - arm.lower, arm.upper - q).min(axis=0))) + 1
    v = violations
    lines = [
        f"resolve: {status.value} — {arm.name}, {cfg}, {len(t)} waypoints over "
        f"{t[-1] - t[0]:.3f} s",
        f"  α from {math.degrees(alpha.min()):.2f}° to {math.degrees(alpha.max()):.2f}°, "
        + shown
        + (f", {iterations} SQP iterations" if iterations else ""),
        # Baselines and imported trajectories come without SQP iterations.
        f"  joint margin ≥ {_degrees_within_tolerance(margin.min()):.3f}° (joint {tightest})",
        "  peak |q̇| / limit per joint: " + " ".join(f"{p:.2f}" for p in peak),
    ]
    if np.isfinite(clearance).any():
        lines.append(f"  clearance ≥ {clearance.min():.4f} m")
    lines.append(
        f"  exact check: FK {v.fk:.1e}, position {v.position:.1e} rad, velocity "
        f"{v.velocity:.1e} rad/s, acceleration {v.acceleration:.1e} rad/s², clearance "
        f"{v.clearance:.1e} m, configuration changes {v.config_changes}"
    )
    return "\n".join(lines)
