"""Options of :func:`resolver.resolve`: margins, cost weights, solver settings."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..errors import InvalidInput
from ..validate import brief, finite_number
from .cost import CostWeights
from .qp_backends import QP_SOLVERS

TWO_PI = 2.0 * math.pi
SOLVERS = ("osqp", "casadi")

Progress = Callable[[str, int, int], None]
"""A progress callback: (stage, done, total), e.g. ("feasibility, Config(...)", 500, 2000)."""


CENTERING_WEIGHT = 1e-2


@dataclass(frozen=True)
class NLPOptions:
    """IPOPT settings of :func:`refine`.

    Attributes:
        max_iterations: IPOPT's iteration cap (0 returns the warm start unchanged).
        tolerance: IPOPT's overall tolerance on the scaled problem (the objective is scaled
            to 1 at the warm start).
        hessian: ``"exact"`` (second derivatives by algorithmic differentiation) or
            ``"limited-memory"`` (L-BFGS).
        expand: inline the whole problem as one SX graph. IPOPT's iterations get about 20 %
            faster, but building the solver takes 4 to 5 times longer (1.6 s instead of
            0.35 s at N = 1,000 on a 2-core machine), so it pays only when one cached
            solver serves many paths. By default the SX waypoint kernel is mapped in an MX
            graph.
    """

    max_iterations: int = 100
    tolerance: float = 1e-7
    hessian: str = "exact"
    expand: bool = False

    def __post_init__(self) -> None:
        if (
            not isinstance(self.max_iterations, int)
            or isinstance(self.max_iterations, bool)
            or self.max_iterations < 0
        ):
            raise InvalidInput(
                "NLPOptions.max_iterations: expected an integer ≥ 0, got "
                f"{brief(self.max_iterations)}"
            )
        tol = finite_number(self.tolerance, "NLPOptions.tolerance", "a finite positive number")
        if tol <= 0:
            raise InvalidInput(f"NLPOptions.tolerance: expected a positive number, got {tol}")
        if not isinstance(self.expand, bool):
            raise InvalidInput(
                f"NLPOptions.expand: expected True or False, got {brief(self.expand)}"
            )
        if self.hessian not in ("exact", "limited-memory"):
            raise InvalidInput(
                "NLPOptions.hessian: expected 'exact' or 'limited-memory', got "
                f"{brief(self.hessian)}"
            )


@dataclass(frozen=True)
class ResolveOptions:
    """Settings of :func:`resolve`.

    Attributes:
        joint_margin: rad kept from every joint limit.
        obstacle_margin: m of clearance kept from every obstacle.
        preference: ``"smooth"`` (default), ``"elbow_up"`` (keep the elbow as high as the
            constraints allow, as in the seed's Fig. 8), or a target α in rad.
        joint_weights: (7,) weights of the joints in the smoothness cost.
        velocity_weight: the small velocity term ε.
        preference_weight: λ, the pull towards the preferred α (for elbow_up or a target).
        centering_weight: with ``"smooth"``, the pull towards the middle of the corridor, per
            (rad/s²)² of the acceleration term: it enters the cost times s⁴ (s the mean time
            step), like the accelerations, so it stays a tie-breaker at every sampling rate.
            A smoothness cost hardly changes when the whole α profile shifts, so without it
            the optimum is nearly undetermined; with it, of equally smooth paths the one
            farthest from the corridor's edges wins.
        tolerance: SQP step tolerance, rad.
        max_iterations: SQP iteration cap.
        qp_eps: the QP backend's absolute and relative tolerance, on subproblems whose
            objective is scaled to O(1).
        qp_solver: the QP backend of the SQP's steps: ``"qpalm"`` (default, chosen by
            measurement: see ``resolver bench qp``), ``"osqp"`` or another of
            :data:`resolver.path.qp_backends.QP_SOLVERS` through qpsolvers.
        nlp: IPOPT's settings for ``solver="casadi"`` (:class:`resolver.nlp.NLPOptions`).
    """

    joint_margin: float = 0.0
    obstacle_margin: float = 0.02
    preference: str | float = "smooth"
    joint_weights: tuple[float, ...] = (1.0,) * 7
    velocity_weight: float = 1e-4
    preference_weight: float = 1e-2
    centering_weight: float = CENTERING_WEIGHT
    tolerance: float = 1e-7
    max_iterations: int = 100
    qp_eps: float = 1e-6
    qp_solver: str = "qpalm"
    nlp: NLPOptions = field(default_factory=NLPOptions)

    def __post_init__(self) -> None:
        for name in (
            "joint_margin",
            "obstacle_margin",
            "velocity_weight",
            "preference_weight",
            "centering_weight",
        ):
            finite_number(
                getattr(self, name), f"ResolveOptions.{name}", "a finite value ≥ 0", minimum=0.0
            )
        pref = self.preference
        if isinstance(pref, str):
            if pref not in ("smooth", "elbow_up"):
                raise InvalidInput(
                    f"ResolveOptions.preference: expected 'smooth', 'elbow_up' or a target α in "
                    f"rad, got {brief(pref)}"
                )
        else:
            finite_number(pref, "ResolveOptions.preference", "a finite α in rad")
        try:
            w = np.asarray(self.joint_weights)
            if w.dtype.kind not in "fiu":
                raise TypeError
            w = w.astype(float)
        except (TypeError, ValueError, OverflowError):
            w = np.zeros(0)
        if w.shape != (7,) or (w < 0).any() or not np.isfinite(w).all():
            raise InvalidInput(
                "ResolveOptions.joint_weights: expected 7 values ≥ 0, got "
                f"{brief(self.joint_weights)}"
            )
        if self.qp_solver not in QP_SOLVERS:
            raise InvalidInput(
                f"ResolveOptions.qp_solver: expected one of {QP_SOLVERS}, got {self.qp_solver!r}"
            )
        if (
            not isinstance(self.max_iterations, int)
            or isinstance(self.max_iterations, bool)
            or self.max_iterations < 1
        ):
            raise InvalidInput(
                "ResolveOptions.max_iterations: expected an integer ≥ 1, got "
                f"{brief(self.max_iterations)}"
            )
        for name in ("tolerance", "qp_eps"):
            value = finite_number(
                getattr(self, name), f"ResolveOptions.{name}", "a finite positive number"
            )
            if not value > 0:
                raise InvalidInput(
                    f"ResolveOptions.{name}: expected a positive number, got {value}"
                )
        if not isinstance(self.nlp, NLPOptions):
            raise InvalidInput(
                f"ResolveOptions.nlp: expected an NLPOptions, got {type(self.nlp).__name__}"
            )

    def cost_weights(self, times: np.ndarray) -> CostWeights:
        """The weights of the smoothing objective for waypoint times (N,) in s.

        The acceleration and velocity terms are scaled by powers of the mean time step s (see
        :class:`resolver.qp.PathCost`). A target preference keeps its weight λ as given, so
        that it dominates; the centering pull of ``"smooth"`` is scaled by s⁴ like the
        accelerations, so that it only breaks ties however finely the path is sampled.
        """
        if self.preference == "smooth":
            scale = float(np.mean(np.diff(times)))
            preference = self.centering_weight * scale**4
        else:
            preference = self.preference_weight
        return CostWeights(
            joints=np.asarray(self.joint_weights, dtype=float),
            velocity=self.velocity_weight,
            preference=preference,
        )
