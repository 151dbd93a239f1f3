"""The smoothing objective of an α trajectory: weighted finite differences of the joints."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class CostWeights:
    """Weights of the smoothing objective.

    Attributes:
        joints: (7,) weight of each joint in the acceleration and velocity terms.
        velocity: ε, a small velocity term that makes the optimum unique.
        preference: λ, the pull towards the preferred α.
    """

    joints: np.ndarray
    velocity: float
    preference: float


class PathCost:
    """The exact objective, its Gauss-Newton model and the finite-difference operators."""

    def __init__(self, times: np.ndarray, weights: CostWeights, targets: np.ndarray | None):
        self.times = times
        dt = np.diff(times)
        self.dt = dt
        self.scale = float(np.mean(dt))
        # a_k = cm·q_{k-1} + c0·q_k + cp·q_{k+1} for interior k.
        span = dt[:-1] + dt[1:]
        self.cm = 2.0 / (span * dt[:-1])
        self.cp = 2.0 / (span * dt[1:])
        self.c0 = -(self.cm + self.cp)
        self.w = weights.joints
        self.eps = weights.velocity
        self.lam = weights.preference if targets is not None else 0.0
        self.targets = targets

    def accelerations(self, q: np.ndarray) -> np.ndarray:
        return self.cm[:, None] * q[:-2] + self.c0[:, None] * q[1:-1] + self.cp[:, None] * q[2:]

    def velocities(self, q: np.ndarray) -> np.ndarray:
        return np.diff(q, axis=0) / self.dt[:, None]

    def smoothness(self, q: np.ndarray) -> float:
        """The objective's joint terms (accelerations and the small velocity term) for
        unwrapped joint values q (N, 7): a property of the trajectory alone."""
        s = self.scale
        acc = self.accelerations(q) * s * s
        vel = self.velocities(q) * s
        return float((acc * acc * self.w).sum()) + self.eps * float((vel * vel * self.w).sum())

    def value(self, q: np.ndarray, alpha: np.ndarray) -> float:
        """The exact objective for unwrapped joint values q (N, 7) and α (N,): the
        smoothness and the pull of α (rad) towards the targets."""
        total = self.smoothness(q)
        if self.lam:
            total += self.lam * float(((alpha - self.targets) ** 2).sum())
        return total


def unwrap_q(q: np.ndarray) -> np.ndarray:
    """Joint values (N, 7), rad, made continuous along the path (no 2π jumps): the values of
    ``np.unwrap(q, axis=0)``, without its general-purpose overhead (the SQP unwraps at every
    evaluation of its merit), and ``q`` itself where no step jumps by π or more."""
    step = np.diff(q, axis=0)
    if not (np.abs(step) >= np.pi).any():
        return q
    wrapped = np.mod(step + np.pi, 2.0 * np.pi) - np.pi
    # A step of exactly +π stays +π, as np.unwrap keeps it.
    np.copyto(wrapped, np.pi, where=(wrapped == -np.pi) & (step > 0.0))
    correction = wrapped - step
    np.copyto(correction, 0.0, where=np.abs(step) < np.pi)  # not even rounding moves those
    out = q.copy()
    out[1:] += np.cumsum(correction, axis=0)
    return out
