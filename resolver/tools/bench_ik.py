"""``resolver bench ik``, the planner queries: ik_nearest against ssik's seeded solve.

On the same random (pose, seed) pairs, in the same process, it times
``Arm.ik_nearest(T, q_seed)`` and ssik's tracking idiom
``iiwa14_ik.solve(T, max_solutions=1, q_seed=q_seed)`` (ssik's prebuilt KUKA iiwa 14, whose
geometry and limits are the iiwa14 preset's), call by call and alternately so that both see
the same machine load, and compares their answers in resolver's metric (L∞ of the joint moves;
plain differences, since every iiwa limit lies within ±π). Half the seeds are the pose's own
joint values perturbed by N(0, 0.3 rad) (tracking), half uniform within the limits (re-seeding).

Rows and targets (issue 18): distance minus ssik's ≤ 0 on every pair; ik_nearest time / ssik
≤ 1×; with a 10-obstacle scene, time / the same without ≤ 10×; ik_nearest_batch per pose ≤
0.25× ssik. Medians; the benchmark is never asserted in tests.
"""

from __future__ import annotations

import argparse
import math
import platform
import time
from collections.abc import Callable

import numpy as np

import resolver as rs

from .bench import cluttered_cell
from .bench_table import Row, format_rows

SCENE_OBSTACLES = 10
ROUND_OFF = 1e-10
"""rad: distance gaps this small are the same solution computed by two routes."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``resolver bench ik``."""
    parser.add_argument("--pairs", type=int, default=200, help="random (pose, seed) pairs")
    parser.add_argument("--seed", type=int, default=0, help="random seed of the pairs")
    parser.add_argument("--quick", action="store_true", help="40 pairs, for a smoke test")


def run(args: argparse.Namespace) -> int:
    """Print the table; 0 on success, 2 when ssik is not installed or the options are bad."""
    pairs = 40 if getattr(args, "quick", False) else int(args.pairs)
    if pairs < 2:
        raise rs.InvalidInput(f"--pairs: expected at least 2 pairs, got {pairs}")
    try:
        rows = suite(pairs, int(getattr(args, "seed", 0)))
    except ImportError as exc:
        print(f"resolver bench ik: needs ssik (pip install 'ssik>=8.2'): {exc}")
        return 2
    print(
        f"machine: {platform.machine()}, {platform.processor() or 'cpu'}, "
        f"Python {platform.python_version()}, numpy {np.__version__}"
    )
    print(format_rows(f"== ik: planner queries vs ssik, {pairs} pairs ==", rows))
    return 0


def make_pairs(arm: rs.Arm, count: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """count poses (count, 4, 4) from random joint values and seeds (count, 7): even rows
    near the pose's own joints (N(0, 0.3 rad)), odd rows uniform within the limits."""
    rng = np.random.default_rng(seed)
    Q = rng.uniform(arm.lower, arm.upper, (count, 7))
    near = Q + rng.normal(0.0, 0.3, (count, 7))
    far = rng.uniform(arm.lower, arm.upper, (count, 7))
    seeds = np.where((np.arange(count) % 2 == 0)[:, None], near, far)
    return arm.fk(Q), seeds


def _best_of(fn: Callable[[], object], repeats: int = 3) -> tuple[float, object]:
    """The fastest of ``repeats`` calls (s) and the last result (or the exception raised)."""
    best, out = math.inf, None
    for _ in range(repeats):
        t0 = time.perf_counter()
        try:
            out = fn()
        except rs.ResolverError as exc:
            out = exc
        best = min(best, time.perf_counter() - t0)
    return best, out


def _linf(q: np.ndarray, seed: np.ndarray) -> float:
    return float(np.abs(np.asarray(q) - seed).max())


def suite(count: int = 200, seed: int = 0) -> list[Row]:
    """The rows of the comparison; raises ImportError without ssik."""
    from ssik.prebuilt.kuka import iiwa14_ik as ssik_iiwa14

    arm = rs.Arm.iiwa14()
    Ts, seeds = make_pairs(arm, count, seed)
    scenes = [
        cluttered_cell(arm, T, count=SCENE_OBSTACLES, seed=seed + i) for i, T in enumerate(Ts)
    ]
    ours, theirs, cluttered = [], [], []
    gaps, ssik_empty, ours_only, both_none = [], 0, 0, 0
    ssik_invalid = scene_none = 0
    for i in range(count):
        T, s = Ts[i], seeds[i]
        t_ours, r = _best_of(lambda T=T, s=s: arm.ik_nearest(T, s))
        t_ssik, sols = _best_of(lambda T=T, s=s: ssik_iiwa14.solve(T, max_solutions=1, q_seed=s))
        t_scene, rs_scene = _best_of(lambda T=T, s=s, i=i: arm.ik_nearest(T, s, scene=scenes[i]))
        scene_none += isinstance(rs_scene, Exception)
        ours.append(t_ours)
        theirs.append(t_ssik)
        cluttered.append(t_scene)
        found = not isinstance(r, Exception)
        if not sols:
            ssik_empty += 1
            both_none += not found
            ours_only += found
            continue
        q_ssik = np.asarray(sols[0].q, dtype=float)
        if not arm.within_limits(q_ssik, -1e-9) or np.abs(arm.fk(q_ssik) - T).max() > 1e-8:
            ssik_invalid += 1
        if not found:
            gaps.append(math.inf)  # ssik found one and we did not: a failure of ours
            continue
        gaps.append(r.distance - _linf(q_ssik, s))
    gaps_arr = np.array(gaps) if gaps else np.zeros(1)
    worse = int((gaps_arr > ROUND_OFF).sum())
    # Where joint 4 (constant in α) sets the distance, both answers hold the same joint-4
    # value computed by two routes (ssik's FK residual reaches 1e-11 m): within ROUND_OFF
    # the gap is shown as 0, and the raw maximum is in the note.
    beyond = np.where(np.abs(gaps_arr) <= ROUND_OFF, 0.0, gaps_arr)
    ratio = np.array(ours) / np.array(theirs)
    scene_ratio = np.array(cluttered) / np.array(ours)
    t_batch, batch_ratio = _batch_ratio(arm, Ts, seeds, ssik_iiwa14.solve)
    ours_m, ssik_m, scene_m = (float(np.median(x)) for x in (ours, theirs, cluttered))
    near = slice(0, count, 2)
    far = slice(1, count, 2)
    return [
        Row("nearest − ssik distance, max", float(beyond.max()), "rad (L∞)", 0.0,
            note=f"raw max {float(gaps_arr.max()):.2g}; {worse} of {len(gaps)} pairs worse "
            f"than ssik by > {ROUND_OFF:g}; median "
            f"{float(np.median(gaps_arr)):.3g}; ssik empty on {ssik_empty} (we found "
            f"{ours_only}); ssik outside limits/FK on {ssik_invalid}"),
        Row("ik_nearest / ssik seeded solve", ours_m / ssik_m, "×", 1.0,
            note=f"{ours_m * 1e6:.0f} µs vs {ssik_m * 1e6:.0f} µs (ratio of medians; median "
            f"of per-pair ratios {float(np.median(ratio)):.2f}); tracking seeds "
            f"{np.median(ours[near]) * 1e6:.0f} vs {np.median(theirs[near]) * 1e6:.0f} µs, "
            f"random seeds {np.median(ours[far]) * 1e6:.0f} vs "
            f"{np.median(theirs[far]) * 1e6:.0f} µs"),
        Row(f"ik_nearest, {SCENE_OBSTACLES} obstacles / none", scene_m / ours_m, "×", 10.0,
            note=f"{scene_m * 1e6:.0f} µs with the scene (resolver.bench.cluttered_cell; "
            f"median of per-pair ratios {float(np.median(scene_ratio)):.1f}; no valid "
            f"solution with the scene on {scene_none} of {count} pairs)"),
        Row("ik_nearest_batch per pose / ssik", batch_ratio, "×", 0.25,
            note=f"{t_batch * 1e6:.0f} µs per pose over {count} poses, ssik timed just "
            "before and after each batch call"),
    ]  # fmt: skip


def _batch_ratio(arm: rs.Arm, Ts: np.ndarray, seeds: np.ndarray, ssik_solve, repeats: int = 3):
    """(median time per pose of one ik_nearest_batch call over all pairs, s; median ratio to
    ssik's per-call time measured just before and after each batch call, so both see the
    same machine load)."""
    arm.ik_nearest_batch(Ts[:4], seeds[:4])  # warm-up
    per_pose, ratios = [], []

    def ssik_loop() -> float:
        t0 = time.perf_counter()
        for T, s in zip(Ts, seeds, strict=True):
            ssik_solve(T, max_solutions=1, q_seed=s)
        return (time.perf_counter() - t0) / len(Ts)

    for _ in range(repeats):
        before = ssik_loop()
        t0 = time.perf_counter()
        arm.ik_nearest_batch(Ts, seeds)
        batch = (time.perf_counter() - t0) / len(Ts)
        after = ssik_loop()
        per_pose.append(batch)
        ratios.append(batch / (0.5 * (before + after)))
    return float(np.median(per_pose)), float(np.median(ratios))


def main(argv: list[str] | None = None) -> int:
    """Stand-alone entry: ``python -m resolver.tools.bench_ik [--pairs N] [--quick]``."""
    parser = argparse.ArgumentParser(prog="resolver bench ik", description=__doc__.split("\n")[0])
    add_arguments(parser)
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    raise SystemExit(main())
