"""The CasADi / IPOPT backend: exact results, the same objective as OSQP's, caching, failures."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from conftest import wrap
from trajectory_helpers import (
    TOL,
    Solid,
    check_trajectory,
    clearance,
    elbow_on_circle,
    point_segment,
    segment_segment,
    shoulder_wrist,
)

import resolver as rs
from resolver.model.circle import circle_axes
from resolver.model.joint_functions import path_functions
from resolver.path import casadi_backend as nlp
from resolver.path import casadi_clearance
from resolver.path import corridor as corridors
from resolver.path.cost import CostWeights, PathCost
from resolver.tools import baselines
from resolver.tools.bench import line_path

IIWA = rs.Arm.iiwa14()
TAU = 2.0 * math.pi
SOLIDS = [
    Solid("sphere", "lamp", radius=0.08, p0=(0.15, 0.0, 0.93)),
    Solid("sphere", "ball", radius=0.06, p0=(0.0, 0.35, 0.75)),
    Solid("capsule", "pole", radius=0.03, p0=(0.25, 0.55, 0.0), p1=(0.25, 0.55, 1.0)),
    Solid("capsule", "post", radius=0.02, p0=(0.9, 0.5, 0.1), p1=(0.9, 0.5, 0.9)),
]


def _acceleration_arm() -> rs.Arm:
    """The iiwa with acceleration limits 1.5× the peaks of the limit-free OSQP path."""
    poses, t = line_path(IIWA, 60, 6.0)
    q = rs.resolve(IIWA, poses, t, config=0).q
    acc = PathCost(t, CostWeights(np.ones(7), 0.0, 0.0), None).accelerations(q)
    return dataclasses.replace(IIWA, acceleration=1.5 * np.abs(acc).max(axis=0))


def _second_differences(q: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Interior accelerations by the three-point rule on non-uniform times."""
    h0, h1 = np.diff(t)[:-1, None], np.diff(t)[1:, None]
    return 2.0 * (h0 * q[2:] - (h0 + h1) * q[1:-1] + h1 * q[:-2]) / (h0 * h1 * (h0 + h1))


@pytest.mark.parametrize(
    ("case", "options"),
    [
        ("limits", None),
        ("scene", None),
        ("acceleration", None),
        ("limits", rs.ResolveOptions(max_iterations=1)),  # IPOPT finishes an unconverged SQP
        ("scene", rs.ResolveOptions(max_iterations=1, preference="elbow_up")),
    ],
)
def test_casadi_passes_the_exact_check_and_is_no_worse_than_osqp(case, options):
    arm = _acceleration_arm() if case == "acceleration" else IIWA
    poses, t = line_path(arm, 60, 6.0)
    solids = SOLIDS if case == "scene" else None
    scene = rs.Scene([s.to_resolver() for s in solids]) if solids else None
    osqp = rs.resolve(arm, poses, t, scene=scene, config=0, options=options)
    res = rs.resolve(arm, poses, t, scene=scene, config=0, options=options, solver="casadi")
    check_trajectory(arm, res, poses, t, solids, margin=0.02)
    assert "IPOPT: converged" in res.report, res.report
    assert res.solver_status.endswith("; IPOPT converged (Solve_Succeeded)")
    assert "nlp" in res.timings
    if solids:
        assert clearance(arm, res.q, solids).min() >= 0.02 - TOL
    if arm.acceleration is not None:
        excess = np.abs(_second_differences(res.q, t)) - arm.acceleration
        assert excess.max() <= TOL
    assert osqp.ok
    assert res.cost <= osqp.cost * (1.0 + 1e-9)
    if options is None:
        assert res.cost >= 0.99 * osqp.cost
    else:  # an unconverged SQP leaves room that IPOPT takes, down to the converged SQP's cost
        assert res.cost < osqp.cost * (1.0 - 1e-6)
        settled = dataclasses.replace(options, max_iterations=30)
        converged = rs.resolve(arm, poses, t, scene=scene, config=0, options=settled)
        assert abs(res.cost - converged.cost) <= 0.01 * converged.cost


def test_the_casadi_objective_equals_path_cost_at_random_alpha():
    rng = np.random.default_rng(3)
    poses, _ = line_path(IIWA, 40, 4.0)
    t = np.concatenate([[0.0], np.cumsum(rng.uniform(0.05, 0.15, 39))])
    functions = path_functions(IIWA, poses, 2)
    targets = rng.uniform(-1.0, 1.0, 40)
    weights = CostWeights(joints=rng.uniform(0.5, 2.0, 7), velocity=1e-3, preference=1e-2)
    cost = PathCost(t, weights, targets)
    for _ in range(5):
        alpha = -1.0 + np.cumsum(rng.normal(0.0, 0.05, 40))
        expected = cost.value(np.unwrap(functions.q(alpha), axis=0), alpha)
        value = nlp.objective(functions, cost, alpha, IIWA.lower, IIWA.upper)
        assert value == pytest.approx(expected, rel=1e-9, abs=0.0)


def test_the_clearance_rows_are_the_squared_link_distances():
    poses, t = line_path(IIWA, 30, 3.0)
    N = len(poses)
    e1 = rs.transport_reference(circle_axes(IIWA, poses), IIWA.circle(poses[0]).e1)
    slots = casadi_clearance.clearance_slots(
        IIWA, poses, e1, rs.Scene([s.to_resolver() for s in SOLIDS]), 0.02
    )
    assert slots.counts == (2, 2) and set(slots.names) == {"lamp", "ball", "pole", "post"}
    functions = path_functions(IIWA, poses, 0, e1)
    cost = PathCost(t, CostWeights(np.ones(7), 1e-4, 0.0), None)
    alpha = np.random.default_rng(5).uniform(-np.pi, np.pi, N)
    p = nlp.parameters(functions, cost, alpha, IIWA.lower, IIWA.upper, slots)
    rows = nlp._ROWS + 3 * 2 + 6 * 2
    data = p[: N * rows].reshape(N, rows).T
    sigma = np.tile(functions.cosine_sign[:, None], (1, N))
    _, sq = nlp._waypoint_function(2, 2).map(N)(alpha[None, :], data, sigma)
    sq = np.asarray(sq).T  # (N, 2·2 spheres + 2·2·5 capsule candidates)
    S, W, _, _, _ = shoulder_wrist(IIWA, poses)
    E = elbow_on_circle(IIWA, poses, e1, alpha)
    links = [(S, E), (E, W)]
    checked = 0
    for solid in SOLIDS:
        for j in range(2):
            if solid.kind == "sphere":
                at = np.isfinite(slots.sphere_bounds[:, j, 0])
                at &= (slots.spheres[:, j] == solid.p0).all(axis=1)
            else:
                at = np.isfinite(slots.capsule_bounds[:, j, 0])
                at &= (slots.capsules[:, j] == [solid.p0, solid.p1]).all(axis=(1, 2))
            for li, (p0, p1) in enumerate(links):
                if solid.kind == "sphere":
                    found = np.sqrt(sq[at, 2 * j + li])
                    expected = point_segment(np.asarray(solid.p0), p0[at], p1[at])
                else:
                    start = 4 + 10 * j + 5 * li
                    found = np.sqrt(sq[at, start : start + 5].min(axis=1))
                    expected = segment_segment(p0[at], p1[at], solid.p0, solid.p1)
                np.testing.assert_allclose(found, expected, rtol=0.0, atol=1e-12)
            checked += int(at.sum())
    assert checked >= N  # the broad phase keeps every obstacle near somewhere


def test_the_solver_is_built_once_per_structure_and_reused():
    nlp.clear_cache()
    poses, t = line_path(IIWA, 50, 5.0)
    first = rs.resolve(IIWA, poses, t, config=0, solver="casadi")
    size, builds = nlp.cache_info()
    # Another path of the same length, with other times: same structure, new parameters.
    other = poses.copy()
    other[:, 2, 3] += 0.05
    second = rs.resolve(IIWA, other, 1.2 * t, config=0, solver="casadi")
    assert first.ok and second.ok
    assert nlp.cache_info() == (size, builds)
    assert not np.allclose(first.alpha, second.alpha)


def test_an_unknown_solver_raises_invalid_input_listing_casadi():
    poses, t = line_path(IIWA, 10, 1.0)
    with pytest.raises(rs.InvalidInput, match=r"solver.*casadi.*'ipopt'"):
        rs.resolve(IIWA, poses, t, solver="ipopt")


@pytest.mark.parametrize(
    "bad", [dict(max_iterations=-1), dict(tolerance=0.0), dict(hessian="x"), dict(expand=1)]
)
def test_bad_nlp_options_raise_invalid_input_naming_the_field(bad):
    with pytest.raises(rs.InvalidInput, match=f"NLPOptions.{next(iter(bad))}"):
        nlp.NLPOptions(**bad)


def test_resolve_options_take_only_nlp_options():
    with pytest.raises(
        rs.InvalidInput, match=r"ResolveOptions\.nlp: expected an NLPOptions, got dict"
    ):
        rs.ResolveOptions(nlp={"max_iterations": 5})


def test_the_expanded_sx_problem_and_the_mapped_kernel_find_the_same_alpha():
    """Inlining the whole problem as SX changes how derivatives are formed, not the problem:
    from the same one-iteration SQP warm start both converge to the same optimum."""
    poses, t = line_path(IIWA, 60, 6.0)
    scene = rs.Scene([s.to_resolver() for s in SOLIDS])
    results = []
    for expand in (False, True):
        options = rs.ResolveOptions(max_iterations=1, nlp=rs.NLPOptions(expand=expand))
        results.append(rs.resolve(IIWA, poses, t, scene=scene, config=0, options=options,
                                  solver="casadi"))  # fmt: skip
    mapped, expanded = results
    assert mapped.ok and expanded.ok
    assert "IPOPT: converged" in mapped.report and "IPOPT: converged" in expanded.report
    warm = rs.resolve(IIWA, poses, t, scene=scene, config=0,
                      options=rs.ResolveOptions(max_iterations=1))  # fmt: skip
    assert mapped.cost < warm.cost  # IPOPT did the work, not the warm start
    np.testing.assert_allclose(mapped.alpha, expanded.alpha, atol=1e-6)
    assert mapped.cost == pytest.approx(expanded.cost, rel=1e-6)


def _capture_refine(monkeypatch, options: nlp.NLPOptions | None = None) -> dict:
    """Make resolve call nlp.refine with ``options`` and record the warm start and result."""
    original = nlp.refine
    seen: dict = {}

    def spy(*args, **kwargs):
        seen["warm"] = np.array(args[4])
        seen["witnesses"] = kwargs.get("witnesses")
        seen["result"] = original(*args, **{**kwargs, "options": options})
        return seen["result"]

    monkeypatch.setattr(nlp, "refine", spy)
    return seen


def test_an_ipopt_failure_keeps_the_osqp_alpha_with_a_clear_status(monkeypatch):
    poses, t = line_path(IIWA, 40, 4.0)
    seen = _capture_refine(monkeypatch, nlp.NLPOptions(max_iterations=0))
    res = rs.resolve(IIWA, poses, t, config=0, solver="casadi")
    result = seen["result"]
    assert result.status == "max_iterations"
    assert result.return_status == "Maximum_Iterations_Exceeded"
    np.testing.assert_array_equal(result.alpha, seen["warm"])
    check_trajectory(IIWA, res, poses, t)
    assert "IPOPT: max_iterations (Maximum_Iterations_Exceeded)" in res.report
    assert "kept the OSQP α" in res.report
    assert res.solver_status == "converged; IPOPT max_iterations (Maximum_Iterations_Exceeded)"
    assert res.ok and res.status is rs.Status.SOLVED  # the SQP's α passed the exact check
    np.testing.assert_array_equal(res.alpha, seen["warm"])


def test_a_casadi_exception_becomes_a_solver_error(monkeypatch):
    poses, t = line_path(IIWA, 40, 4.0)
    seen = _capture_refine(monkeypatch)

    def broken(key):
        raise RuntimeError("Error in Function::call for 'resolver_alpha'")

    monkeypatch.setattr(nlp, "_solver_for", broken)
    res = rs.resolve(IIWA, poses, t, config=0, solver="casadi")
    assert seen["result"].status == "solver_error"
    assert "RuntimeError" in seen["result"].return_status
    check_trajectory(IIWA, res, poses, t)
    assert "IPOPT: solver_error" in res.report


def test_obstacles_that_shape_the_corridor_get_exact_constraints_and_the_rest_none():
    """corridor_neighbours marks exactly the (obstacle, waypoint) pairs whose forbidden arcs
    come within NEIGHBOUR_ARC of the corridor, checked here from the arcs' end points; only
    those obstacles get slots, and the casadi result still passes the independent check."""
    poses, t = line_path(IIWA, 40, 4.0)
    scene = rs.Scene([s.to_resolver() for s in SOLIDS])
    res = rs.resolve(IIWA, poses, t, scene=scene, config=0)
    assert res.ok
    feasibility = res.feasibility
    corridor = corridors.find_corridor(feasibility, corridors.max_alpha_steps(IIWA, poses, t), None)
    lo, hi = corridor.lo, corridor.hi
    marked = casadi_clearance.corridor_neighbours(feasibility, lo, hi)
    assert marked and all(mask.any() for mask in marked.values())

    def gap(arcs: rs.ArcSet, angle: float) -> float:
        # Circular distance from angle to the arcs, from their end points.
        best = math.inf
        for a, b in arcs.arcs:
            if (angle - a) % TAU <= (b - a) % TAU:
                return 0.0
            best = min(best, abs(wrap(angle - a)), abs(wrap(angle - b)))
        return best

    for k, waypoint in enumerate(feasibility.waypoints):
        for name in ("lamp", "ball", "pole", "post"):
            forbidden = waypoint.forbidden_by.get(name)
            near = forbidden is not None and min(gap(forbidden, lo[k]), gap(forbidden, hi[k]))
            expected = bool(near is not False and near <= casadi_clearance.NEIGHBOUR_ARC)
            got = bool(marked.get(name, np.zeros(len(poses), bool))[k])
            assert got == expected, (k, name, near)
    e1 = feasibility.e1
    slots = casadi_clearance.clearance_slots(IIWA, poses, e1, scene, 0.02, marked)
    assert set(slots.names) <= set(marked)
    fine = rs.resolve(IIWA, poses, t, scene=scene, config=0, solver="casadi")
    check_trajectory(IIWA, fine, poses, t, SOLIDS, 0.02)
    assert fine.cost <= res.cost * (1.0 + 1e-9)


def _grazed_box_problem():
    """The benchmark line (60 waypoints), the corridor of the joint limits alone, and a 5 cm
    cube beside the elbow's circle that the smooth α passes closer than the margin: at
    waypoint 30 it sits 0.17 m along the elbow's tangent, and 7 waypoints come within 0.02 m."""
    poses, t = line_path(IIWA, 60, 6.0)
    free = rs.resolve(IIWA, poses, t, config=0)
    setup = baselines.setup_problem(IIWA, poses, t, config=0)
    functions = path_functions(IIWA, poses, setup.config, setup.e1)
    elbow = IIWA.joint_points(free.q)[1][30]
    circle = IIWA.circle(poses[30])
    tangent = np.cross(circle.axis, elbow - circle.center)
    pose = np.eye(4)
    pose[:3, 3] = elbow + 0.17 * tangent / np.linalg.norm(tangent)
    solid = Solid("box", "block", half=(0.025, 0.025, 0.025), pose=tuple(map(tuple, pose)))
    source = nlp.WitnessSource(
        IIWA,
        poses,
        corridors.reference_offsets(IIWA, poses, setup.e1),
        rs.Scene([solid.to_resolver()]),
        0.02,
    )
    args = (functions, setup.cost, setup.corridor.lo, setup.corridor.hi, free.alpha,
            IIWA.velocity, None, IIWA.lower, IIWA.upper)  # fmt: skip
    return free, functions, solid, source, args


def test_the_witness_loop_moves_alpha_clear_of_an_obstacle_the_corridor_ignores():
    free, functions, solid, source, args = _grazed_box_problem()
    before = clearance(IIWA, free.q, [solid])
    assert 0.0 < before.min() < 0.02 - 5e-3
    plain = nlp.refine(*args)
    result = nlp.refine(*args, witnesses=source)
    assert plain.status == result.status == "converged"
    assert result.witness_rounds >= 1
    # Measured with the test's own box distance, from the joint values.
    plain_q = nlp.unwrapped_q(functions, plain.alpha, IIWA.lower, IIWA.upper)
    q = nlp.unwrapped_q(functions, result.alpha, IIWA.lower, IIWA.upper)
    assert clearance(IIWA, plain_q, [solid]).min() < 0.02 - 5e-3  # nothing else moves α
    assert clearance(IIWA, q, [solid]).min() >= 0.02 - 1e-9
    speed = np.abs(np.diff(q, axis=0)) / np.diff(free.t)[:, None]
    assert (speed <= IIWA.velocity + 1e-9).all()
    assert result.cost > plain.cost  # moving away costs smoothness


def test_a_witness_loop_out_of_rounds_is_rejected_and_keeps_the_warm_start(monkeypatch):
    free, _, _, source, args = _grazed_box_problem()
    monkeypatch.setattr(nlp, "WITNESS_ROUNDS", 0)
    result = nlp.refine(*args, witnesses=source)
    assert result.status == "rejected"
    assert "after 0 witness rounds the clearance is still" in result.return_status
    np.testing.assert_array_equal(result.alpha, np.clip(free.alpha, args[2], args[3]))


def test_boxes_that_shape_the_corridor_are_watched_by_the_witness_loop(monkeypatch):
    """Through resolve: the window's walls bound the corridor, so they go to the witness loop;
    inside the certified corridor its first measurement finds them clear (no extra round)."""
    problem = rs.load_problem(
        Path(__file__).resolve().parents[2] / "problems" / "window_between_boxes.yaml"
    )
    seen = _capture_refine(monkeypatch)
    solved = {}
    for solver in ("osqp", "casadi"):
        solved[solver] = rs.resolve(
            problem.arm,
            problem.poses,
            problem.times,
            scene=problem.scene,
            config=problem.config,
            options=problem.options,
            solver=solver,
        )
    watched = seen["witnesses"]
    assert sorted(o.name for o in watched.scene.obstacles) == ["left_wall", "right_wall"]
    assert seen["result"].status == "converged" and seen["result"].witness_rounds == 0
    assert solved["casadi"].ok and "IPOPT: converged" in solved["casadi"].report
    # The same optimum to 0.1 %: IPOPT stops at its own tolerance, and the SQP, whose box
    # steps are exact, may end a little lower (1.5189e-6 against IPOPT's 1.5194e-6 here).
    assert solved["casadi"].cost == pytest.approx(solved["osqp"].cost, rel=1e-3)
    assert solved["casadi"].clearance.min() >= problem.options.obstacle_margin - 1e-9
