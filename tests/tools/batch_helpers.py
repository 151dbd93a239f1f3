"""Shared inputs of the batch tests: a template, short generated paths, and jobs that kill the
worker process solving them (importable by the workers, which unpickle them by name)."""

from __future__ import annotations

import os
import signal
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import resolver as rs
from resolver.tools.batch.dataset import line_paths
from resolver.tools.batch.pathset import PathJob, Template

TEMPLATE = """\
schema_version: 1
name: lines
description: short random lines for the batch tests
arm: {preset: iiwa14}
solve: {config: auto}
"""

SAMPLES = 12  # waypoints per path: small, so that a test batch takes seconds


def write_template(folder: Path) -> Path:
    path = folder / "template.yaml"
    path.write_text(TEMPLATE, encoding="utf-8")
    return path


def paths(count: int, seed: int = 3, samples: int = SAMPLES):
    return list(line_paths(count, samples, seed=seed))


def unreachable(poses: np.ndarray) -> np.ndarray:
    """The same path moved 2 m away: no pose can be reached."""
    far = poses.copy()
    far[:, 0, 3] += 2.0
    return far


def jobs(template: Template, count: int, bad_at: int | None = None, seed: int = 3):
    """(key, PathJob) pairs; the path at ``bad_at`` is unreachable."""
    out = []
    for k, (key, poses, times) in enumerate(paths(count, seed)):
        if k == bad_at:
            poses = unreachable(poses)
        out.append((key, PathJob(template.problem, key, poses, times)))
    return out


@dataclass(frozen=True)
class KillOnce:
    """Kills the worker that first builds it (SIGKILL, as the kernel's OOM killer would); the
    marker file makes every later attempt build the wrapped job normally."""

    job: PathJob
    marker: str

    def build(self) -> rs.Problem:
        try:
            fd = os.open(self.marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
        except FileExistsError:
            return self.job.build()
        os.close(fd)
        os.kill(os.getpid(), signal.SIGKILL)
        raise AssertionError("unreachable: the process was killed")


@dataclass(frozen=True)
class KillAlways:
    """Kills every worker that builds it."""

    def build(self) -> rs.Problem:
        os.kill(os.getpid(), signal.SIGKILL)
        raise AssertionError("unreachable: the process was killed")
