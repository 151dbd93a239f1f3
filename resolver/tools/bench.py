"""Benchmark suites behind ``resolver bench``: medians on this machine, never asserted in tests.

Each suite times blocks of calls over distinct random inputs and reports the median block time
divided by the block size, next to the issue's target and a baseline run in the same process.
"""

from __future__ import annotations

import platform
from collections.abc import Callable, Sequence

import numpy as np

from ..errors import InvalidInput
from ..model.arm import Arm
from ..path.resolve import resolve
from ..path.tracker import Tracker
from ..scene.fcl_backend import fcl_capsule
from ..scene.obstacles import Box, Capsule, Cylinder, Plane, Sphere
from ..scene.scene import Scene
from .bench_obstacles import mesh_rows, resolve_row
from .bench_qp import suite_qp
from .bench_robustness import suite_robustness
from .bench_table import Row, format_rows, median_per_call


def _random_poses(arm: Arm, count: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    Q = rng.uniform(arm.lower, arm.upper, (count, 7))
    return Q, arm.fk(Q)


def dls_ik(
    arm: Arm, T: np.ndarray, q0: np.ndarray, iterations: int = 200
) -> tuple[np.ndarray, bool]:
    """Damped-least-squares numerical IK, the usual Jacobian baseline (no redundancy control).

    Returns the joint values and whether the pose error fell below 1e-10 (m, rad).
    """
    from scipy.spatial.transform import Rotation

    q = np.array(q0, dtype=float)
    damping = 1e-2
    for _ in range(iterations):
        current = arm.fk(q)
        dp = T[:3, 3] - current[:3, 3]
        dr = Rotation.from_matrix(T[:3, :3] @ current[:3, :3].T).as_rotvec()
        error = np.concatenate([dp, dr])
        if np.abs(error).max() < 1e-10:
            return q, True
        J = arm.jacobian(q)
        q = q + J.T @ np.linalg.solve(J @ J.T + damping**2 * np.eye(6), error)
    return q, False


def suite_ik(quick: bool = False) -> list[Row]:
    """Single IK, all 8 configurations, batch IK and FK on the iiwa 14."""
    arm = Arm.iiwa14()
    calls, repeats = (200, 5) if quick else (1000, 15)
    Q, Ts = _random_poses(arm, calls, seed=1)
    poses = list(Ts)
    alphas = list(np.random.default_rng(2).uniform(-np.pi, np.pi, calls))
    joints = list(Q)

    def single() -> None:
        for T, a in zip(poses, alphas, strict=True):
            arm.ik(T, a, 0)

    def all8() -> None:
        for T, a in zip(poses, alphas, strict=True):
            arm.ik_all(T, a)

    def forward() -> None:
        for q in joints:
            arm.fk(q)

    n_batch = 20_000 if quick else 100_000
    _, Tb = _random_poses(arm, n_batch, seed=3)
    ab = np.random.default_rng(4).uniform(-np.pi, np.pi, n_batch)
    batch_time = median_per_call(lambda: arm.ik_batch(Tb, ab, 0), n_batch, 3 if quick else 7)

    dls_calls = 20 if quick else 100
    dls_poses = poses[:dls_calls]
    dls_results: list[tuple[np.ndarray, bool]] = []

    def dls() -> None:
        dls_results.clear()
        for T in dls_poses:
            dls_results.append(dls_ik(arm, T, np.zeros(7)))

    dls_time = median_per_call(dls, dls_calls, 3)
    converged = [q for q, ok in dls_results if ok]
    broken = sum(not arm.within_limits(q) for q in converged)

    t_ik = median_per_call(single, calls, repeats)
    return [
        Row("single ik", t_ik * 1e6, "µs", 8.0),
        Row("ik_all (8 configurations)", median_per_call(all8, calls, repeats) * 1e6, "µs", 15.0),
        Row(
            f"ik_batch at N = {n_batch:,}",
            1.0 / batch_time / 1e6,
            "M solutions/s",
            1.0,
            better="higher",
        ),
        Row("single fk", median_per_call(forward, calls, repeats) * 1e6, "µs", 10.0),
        Row(
            "baseline: damped-least-squares IK",
            dls_time * 1e6,
            "µs",
            note=f"{dls_time / t_ik:.0f}x single ik; {len(converged)}/{dls_calls} converged, "
            f"{broken} of those outside the joint limits",
        ),
    ]


def suite_arcs(quick: bool = False) -> list[Row]:
    """Exact joint-limit arcs for one and for all 8 configurations, and q(α) in bulk."""
    arm = Arm.iiwa14()
    calls, repeats = (100, 5) if quick else (500, 15)
    _, Ts = _random_poses(arm, calls, seed=5)
    poses = list(Ts)

    def one() -> None:
        for T in poses:
            arm.feasible_arcs(T, 0)

    def all8() -> None:
        for T in poses:
            arm.feasible_arcs_all(T)

    functions = arm.joint_functions(poses[0], 0)
    alphas = np.linspace(-np.pi, np.pi, 1000, endpoint=False)
    t_one = median_per_call(one, calls, repeats)
    t_q = median_per_call(lambda: functions.q(alphas), 1, 200 if quick else 2000)

    # Baselines: a 360-sample grid through batch IK, and the 16 samples per configuration of
    # sampling IK libraries; both only approximate the arcs.
    grid = np.linspace(-np.pi, np.pi, 360, endpoint=False)
    sixteen = np.linspace(-np.pi, np.pi, 16, endpoint=False)

    def sampled(samples: np.ndarray) -> Callable[[], None]:
        stacked = np.broadcast_to(poses[0], (samples.size, 4, 4))

        def run() -> None:
            for _ in poses:
                arm.within_limits(arm.ik_batch(stacked, samples, 0).q)

        return run

    t_grid = median_per_call(sampled(grid), calls, 3)
    missed = _missed_by_sampling(arm, Ts, sixteen)
    return [
        Row("all 7 joints, one configuration", t_one * 1e6, "µs per pose", 40.0),
        Row(
            "all 8 configurations",
            median_per_call(all8, calls, repeats) * 1e6,
            "µs per pose",
            200.0,
        ),
        Row("q(α) at M = 1,000 α", t_q * 1e6, "µs", 50.0),
        Row(
            "baseline: 360-α grid via ik_batch",
            t_grid * 1e6,
            "µs per pose",
            note=f"{t_grid / t_one:.1f}x the exact arcs; still only approximate",
        ),
        Row(
            "baseline: 16 α per configuration",
            missed * 100.0,
            "% arcs missed",
            note="feasible arcs (all configurations) containing none of the 16 samples",
        ),
    ]


def _missed_by_sampling(arm: Arm, Ts: np.ndarray, samples: np.ndarray) -> float:
    """Fraction of exact feasible arcs that contain none of the sample angles."""
    total = missed = 0
    for T in Ts:
        for arcs in arm.feasible_arcs_all(T):
            for lo, hi in arcs.arcs:
                total += 1
                width = (hi - lo) % (2 * np.pi) or 2 * np.pi
                offsets = (samples - lo) % (2 * np.pi)
                missed += not (offsets <= width).any()
    return missed / max(total, 1)


def cluttered_cell(arm: Arm, T: np.ndarray, count: int = 10, far: int = 0, seed: int = 0):
    """A workcell for the obstacle benchmark: ``count`` obstacles (boxes, spheres, capsules and
    cylinders) placed around the elbow's circle, 0.05-0.25 m from it, plus ``far`` obstacles
    more than 2 m away."""
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(seed)
    circle = arm.circle(T)
    obstacles = []
    for i in range(count + far):
        pose = np.eye(4)
        pose[:3, :3] = Rotation.from_rotvec(rng.normal(0.0, 1.0, 3)).as_matrix()
        if i < count:
            direction = rng.normal(0.0, 1.0, 3)
            direction /= np.linalg.norm(direction)
            pose[:3, 3] = (
                circle.elbow(rng.uniform(-np.pi, np.pi)) + rng.uniform(0.15, 0.3) * direction
            )
        else:
            pose[:3, 3] = rng.uniform(-1.0, 1.0, 3) * 3.0 + np.sign(rng.uniform(-1, 1, 3)) * 2.5
        kind = i % 4
        if kind == 0:
            obstacles.append(Box(rng.uniform(0.05, 0.2, 3), pose))
        elif kind == 1:
            obstacles.append(Sphere(rng.uniform(0.03, 0.08), pose[:3, 3]))
        elif kind == 2:
            obstacles.append(Capsule(rng.uniform(0.01, 0.04), rng.uniform(0.1, 0.3), pose))
        else:
            obstacles.append(Cylinder(rng.uniform(0.01, 0.04), rng.uniform(0.1, 0.3), pose))
    return Scene(obstacles)


def fcl_sweep(scene, arm: Arm, T: np.ndarray, samples: int, margin: float) -> np.ndarray:
    """The grid baseline: clearance of both moving links to every obstacle through python-fcl
    at ``samples`` evenly spaced α; returns the α judged free."""
    import fcl

    circle = arm.circle(T)
    alphas = np.linspace(-np.pi, np.pi, samples, endpoint=False)
    targets = [scene.fcl_object(i) for i in range(len(scene))]
    request = fcl.DistanceRequest(
        enable_signed_distance=True, gjk_solver_type=fcl.GJKSolverType.GST_INDEP
    )
    free = np.ones(samples, dtype=bool)
    model = arm.collision
    for k, a in enumerate(alphas):
        E = circle.elbow(a)
        for p0, p1, r in ((circle.shoulder, E, model.upper_arm), (E, circle.wrist, model.forearm)):
            link = fcl_capsule(p0, p1, r)
            for target in targets:
                if fcl.distance(link, target, request, fcl.DistanceResult()) < margin:
                    free[k] = False
    return alphas[free]


def suite_obstacles(quick: bool = False) -> list[Row]:
    """Certified obstacle arcs on 10-obstacle cells, against a 360-sample FCL sweep."""
    arm = Arm.iiwa14()
    poses = 10 if quick else 40
    rng = np.random.default_rng(6)
    Q = rng.uniform(arm.lower, arm.upper, (poses, 7)) * 0.8
    cases = [(T, cluttered_cell(arm, T, seed=i)) for i, T in enumerate(arm.fk(Q))]
    crowded = [(T, cluttered_cell(arm, T, far=990, seed=i)) for i, (T, _) in enumerate(cases)]
    margin = 0.02
    queries = []

    def certified(scenario) -> Callable[[], None]:
        def run() -> None:
            queries.clear()
            for T, scene in scenario:
                queries.append(scene.obstacle_arcs(arm, T, margin).queries)

        return run

    t_cert = median_per_call(certified(cases), poses, 3 if quick else 7)
    q_cert = float(np.median(queries))
    t_crowded = median_per_call(certified(crowded), poses, 3 if quick else 5)
    sweep_cases = cases[: max(3, poses // 4)]

    def sweep() -> None:
        for T, scene in sweep_cases:
            fcl_sweep(scene, arm, T, 360, margin)

    t_sweep = median_per_call(sweep, len(sweep_cases), 3)
    return [
        Row("certified arcs, 10 obstacles near", t_cert * 1e3, "ms per pose", 2.0),
        Row("queries per pose (closed form + FCL)", q_cert, "queries", note="both moving links"),
        Row(
            "baseline: 360-sample FCL sweep",
            t_sweep * 1e3,
            "ms per pose",
            note=f"certified arcs take {t_cert / t_sweep:.2f}x its time (target ≤ 0.25)",
        ),
        Row(
            "1,000 obstacles, 10 near",
            t_crowded * 1e3,
            "ms per pose",
            2.0 * t_cert * 1e3,
            note=f"{t_crowded / t_cert:.2f}x the 10-obstacle cell (target ≤ 2x)",
        ),
        *mesh_rows(arm, np.array([T for T, _ in cases]), t_cert, quick),
        resolve_row(arm, *line_path(arm, 200 if quick else 1000, 10.0), quick),
    ]


def workcell():
    """Ten obstacles around the benchmark line (:func:`line_path`): a table, a lamp above the
    highest elbow, a pole and a wall on either side of the elbow's circle, a shelf, a post, a
    ball, a crate and a bottle. The lamp, the pole and the wall forbid arcs of α along the
    whole path; the rest only cost queries."""

    def at(x, y, z):
        pose = np.eye(4)
        pose[:3, 3] = [x, y, z]
        return pose

    return Scene(
        [
            Plane([0.0, 0.0, 1.0], -0.15, name="table"),  # the robot stands on a 0.15 m riser
            Sphere(0.08, [0.15, 0.0, 0.93], name="lamp"),
            Capsule(0.03, 1.0, at(0.25, 0.55, 0.5), name="pole"),
            Box([1.0, 0.04, 1.0], at(0.3, -0.55, 0.5), name="wall"),
            Box([0.4, 1.0, 0.02], at(0.6, 0.0, 0.95), name="shelf"),
            Capsule(0.02, 0.8, at(0.9, 0.5, 0.5), name="post"),
            Sphere(0.06, [0.0, 0.35, 0.75], name="ball"),
            Box([0.2, 0.2, 0.2], at(-0.3, 0.3, -0.05), name="crate"),
            Cylinder(0.04, 0.3, at(0.35, -0.25, 0.0), name="bottle"),
            Box([0.3, 1.0, 0.02], at(0.75, 0.0, 0.2), name="board"),
        ]
    )


def line_path(arm: Arm, count: int, duration: float):
    """A straight TCP line with a turning hand, in front of the robot: (poses, times)."""
    from scipy.spatial.transform import Rotation, Slerp

    s = np.linspace(0.0, 1.0, count)
    ends = Rotation.from_euler("xyz", [[180.0, 0.0, 0.0], [150.0, 20.0, 30.0]], degrees=True)
    poses = np.repeat(np.eye(4)[None], count, axis=0)
    poses[:, :3, :3] = Slerp([0.0, 1.0], ends)(s).as_matrix()
    poses[:, :3, 3] = np.outer(1 - s, [0.5, -0.3, 0.4]) + np.outer(s, [0.5, 0.3, 0.6])
    return poses, s * duration


def suite_trajectory(quick: bool = False) -> list[Row]:
    """resolve() end to end at N = 1,000, with and without obstacles, and Tracker.step."""

    arm = Arm.iiwa14()
    N = 1000
    poses, times = line_path(arm, N, 10.0)
    repeats = 3 if quick else 7
    results = []

    def solve_limits() -> None:
        results.append(resolve(arm, poses, times, config=0))

    t_limits = median_per_call(solve_limits, 1, repeats)
    plain = results[-1]
    scene = workcell()
    obstacle_results = []

    def solve_obstacles() -> None:
        obstacle_results.append(resolve(arm, poses, times, scene=scene, config=0))

    t_obstacles = median_per_call(solve_obstacles, 1, 1 if quick else 3)
    with_obstacles = obstacle_results[-1]
    t_auto = median_per_call(lambda: resolve(arm, poses, times), 1, 1 if quick else 3)

    q0 = arm.ik_all(poses[0], -1.1)[0]
    tracker = Tracker(arm, q_start=q0)
    ticks = list(poses[1:])

    def track() -> None:
        for T in ticks:
            tracker.step(T, 0.01)

    t_track = median_per_call(track, len(ticks), 3 if quick else 7)
    return [
        Row(
            "N = 1,000, joint and velocity limits",
            t_limits * 1e3,
            "ms",
            150.0,
            note=f"{plain.status.value}, {plain.iterations} SQP iterations",
        ),
        Row(
            "the same with a 10-obstacle scene",
            t_obstacles * 1e3,
            "ms",
            2000.0,
            note=f"{with_obstacles.status.value}",
        ),
        Row("the same, config='auto' (no obstacles)", t_auto * 1e3, "ms"),
        Row("Tracker.step with joint limits", t_track * 1e6, "µs", 50.0),
    ]


SUITES: dict[str, Callable[[bool], list[Row]]] = {
    "ik": suite_ik,
    "arcs": suite_arcs,
    "obstacles": suite_obstacles,
    "trajectory": suite_trajectory,
    "robustness": suite_robustness,
    "qp": suite_qp,
}


def run(names: Sequence[str], quick: bool = False) -> int:
    """Run the named suites (all when empty) and print their tables; returns 0."""
    unknown = [n for n in names if n not in SUITES]
    if unknown:
        raise InvalidInput(f"bench: unknown suite {unknown[0]!r}, expected one of {sorted(SUITES)}")
    print(
        f"machine: {platform.machine()}, {platform.processor() or 'cpu'}, "
        f"Python {platform.python_version()}, numpy {np.__version__}"
    )
    for name in names or list(SUITES):
        print()
        print(format_rows(f"== {name} ==", SUITES[name](quick)))
    return 0
