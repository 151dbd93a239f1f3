"""The nearest-IK planner queries on a mounted arm (a base transform or joint zero offsets).

:func:`resolver.model.nearest.ik_nearest` and
:func:`resolver.model.nearest_batch.ik_nearest_batch` search the closed-form joint functions
of the model frame, where the chain of the design document starts. For an arm with a base
transform or joint offsets (:mod:`resolver.model.mounting`) they are run on its model twin,
``arm.unmounted()``, and everything the caller sees stays in the user's frame and coordinates:

- poses go in as ``base⁻¹ · T``;
- seeds go in as ``q_seed + offsets`` and results come back as ``q − offsets``, not wrapped:
  the twin's limits are the user's moved by the same offsets, so every result lies within the
  user's limits, and a joint whose limits exceed ±π keeps the winding nearest the seed. Moves
  from the seed (the metric) are differences, the same in both coordinates;
- the scene stays in the user's base frame: :class:`UserFrameScene` passes the twin's scene
  queries on with the mounted arm and the poses mapped back (the scene layer maps the mounting
  itself). α is the same in both frames (the twin's reference is the user's turned);
- a reason naming joint limits is worded from the mounted arm, in the user's values.

The presets (no base, no offsets) never come here: :class:`resolver.Arm` calls the searches
directly.
"""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np

from ..errors import Infeasible
from . import nearest as _nearest
from . import nearest_batch as _nearest_batch
from . import seed_distance as _sd
from .config import Config, as_config
from .joint_arcs import check_margin
from .mounting import poses_to_model, poses_to_user, rows_to_model
from .pose import as_pose_array, pose_rows

if TYPE_CHECKING:
    from resolver.arm import Arm

SCENE_QUERIES = frozenset({"pose_view", "obstacle_arcs", "free_arcs", "obstacle_arcs_along"})
"""The scene queries the model layer makes; each takes ``(arm, pose or poses, ...)``."""


class UserFrameScene:
    """A scene whose obstacles are in the user's base frame, queried with the model twin.

    The model layer's searches ask a scene ``query(arm, T, ...)`` (or ``poses`` (N, 4, 4)) with
    the arm they search, here the twin, and its model-frame poses. This passes every such
    query on to ``scene`` with the mounted ``arm`` and the poses in the user's base frame
    (``base · T``, m). It offers exactly the queries of :data:`SCENE_QUERIES` that ``scene``
    has: the searches choose among them with ``hasattr``.
    """

    def __init__(self, scene: object, arm: Arm) -> None:
        self._scene = scene
        self._arm = arm

    def __getattr__(self, name: str):
        if name not in SCENE_QUERIES:
            raise AttributeError(name)
        query = getattr(self._scene, name)  # AttributeError: the scene lacks this query
        arm = self._arm

        def mapped(_twin: Arm, poses: np.ndarray, *args, **kwargs):
            return query(arm, poses_to_user(arm.geometry, np.asarray(poses)), *args, **kwargs)

        return mapped


def ik_nearest(
    arm: Arm,
    T: np.ndarray,
    q_seed: np.ndarray,
    *,
    scene: object = None,
    margin: float = 0.0,
    obstacle_margin: float = 0.02,
    config: Config | int | None = None,
    metric: str = "linf",
    weights: np.ndarray | None = None,
) -> _nearest.NearestIK:
    """:func:`resolver.model.nearest.ik_nearest` for a mounted arm: T (4, 4) in the user's base
    frame (m), ``q_seed`` (7,) and the returned q in the user's joint values (rad), the scene in
    the user's base frame.

    Raises:
        Unreachable, Infeasible, InvalidInput: as the model routine; a joint-limit reason
            quotes the user's joint values and limits.
    """
    margin = check_margin(margin)
    seed = np.array(_sd.make_metric(arm, q_seed, metric, weights, margin).seed)
    rows = rows_to_model(arm.geometry, pose_rows(T, "T"))
    model_T = np.array([*rows, 0.0, 0.0, 0.0, 1.0]).reshape(4, 4)
    offsets = arm.offsets
    try:
        found = _nearest.ik_nearest(
            arm.unmounted(),
            model_T,
            seed + offsets,
            scene=None if scene is None else UserFrameScene(scene, arm),
            margin=margin,
            obstacle_margin=obstacle_margin,
            config=config,
            metric=metric,
            weights=weights,
        )
    except Infeasible:
        configs = _configs(config)
        if all(arm.feasible_arcs(T, c, margin).is_empty for c in configs):
            raise Infeasible(_nearest.limit_reason(arm, T, configs, margin)) from None
        raise  # the obstacles: their reason names them and α, the same in both frames
    q = found.q - offsets
    q.setflags(write=False)
    return replace(found, q=q)


def ik_nearest_batch(
    arm: Arm,
    Ts: np.ndarray,
    q_seeds: np.ndarray,
    *,
    scene: object = None,
    margin: float = 0.0,
    obstacle_margin: float = 0.02,
    config: Config | int | None = None,
    metric: str = "linf",
    weights: np.ndarray | None = None,
) -> _nearest_batch.NearestIKBatch:
    """:func:`resolver.model.nearest_batch.ik_nearest_batch` for a mounted arm: poses (N, 4, 4)
    in the user's base frame (m), seeds (N, 7) or (7,) and the returned q in the user's joint
    values (rad), the scene in the user's base frame. A joint-limit reason quotes the user's
    joint values and limits.

    Raises:
        InvalidInput: malformed poses, seeds, margins, configuration, metric or weights.
    """
    margin = check_margin(margin)
    poses = as_pose_array(Ts, "poses")
    seeds = _sd.seed_array(q_seeds, poses.shape[0])
    found = _nearest_batch.ik_nearest_batch(
        arm.unmounted(),
        poses_to_model(arm.geometry, poses),
        seeds + arm.offsets,
        scene=None if scene is None else UserFrameScene(scene, arm),
        margin=margin,
        obstacle_margin=obstacle_margin,
        config=config,
        metric=metric,
        weights=weights,
    )
    reasons = list(found.reason)
    failed = np.flatnonzero(~found.ok)
    if failed.size:
        configs = _configs(config)
        reach = arm.ik_batch(poses[failed], 0.0, 0).ok
        for i in failed[reach].tolist():
            if all(arm.feasible_arcs(poses[i], c, margin).is_empty for c in configs):
                reasons[i] = f"T[{i}]: " + _nearest.limit_reason(arm, poses[i], configs, margin)[3:]
    q = found.q - arm.offsets
    q.setflags(write=False)
    return replace(found, q=q, reason=tuple(reasons))


def _configs(config: Config | int | None) -> tuple[Config, ...]:
    return Config.all() if config is None else (as_config(config, "config"),)
