"""Issue 19: a fuzz suite. Random structural mutations of every curated problem file and random
bad arguments to the public functions: every failure is a ResolverError (from the CLI: exit 2
and one message), never another exception, within a per-case time limit and bounded memory.

The default run is sized for about 30 s; ``-m slow`` runs a larger variant.
"""

from __future__ import annotations

import contextlib
import copy
import math
import resource
import signal
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, seed, settings
from hypothesis import strategies as st

import resolver as rs
from resolver.problem import tasks
from resolver.problem.load import load_problem, parse_problem
from resolver.tools.cli import main
from resolver.tools.output import read_result, write_result

PROBLEMS = Path(__file__).resolve().parents[2] / "problems"
FILES = sorted(PROBLEMS.glob("*.yaml"))
CASE_SECONDS = 20
MEMORY_GROWTH = 1_500_000  # KiB the whole suite may add to the process's peak RSS

FAST = settings(
    max_examples=80,
    deadline=None,  # the per-case limit below is ours: hypothesis's deadline is flaky under load
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
    database=None,
    derandomize=True,
)
LARGE = settings(FAST, max_examples=300)


@contextlib.contextmanager
def time_limit(seconds: int = CASE_SECONDS):
    """A hang is a failure: SIGALRM raises in the main thread after ``seconds``."""

    def expire(signum, frame):
        raise TimeoutError(f"a fuzz case ran longer than {seconds} s")

    previous = signal.signal(signal.SIGALRM, expire)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)


def only_resolver_errors(call):
    """Run call; a ResolverError is fine, any other exception fails the case."""
    with time_limit():
        try:
            return call()
        except rs.ResolverError as exc:
            assert str(exc), "an error without a message"
            return exc


@pytest.fixture(scope="module", autouse=True)
def bounded_memory():
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    yield
    grown = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before
    assert grown < MEMORY_GROWTH, f"the fuzz cases raised the peak memory by {grown} KiB"


# ---------------------------------------------------------------- junk values

JUNK = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(min_value=-(10**40), max_value=10**40),
    st.sampled_from([10**400, -(10**400), 2**63, 0, -1, 1, 7, 8]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([1e308, -1e308, 1e-320, 1e80, 5e7, 550000.0]),
    st.text(max_size=8),
    st.sampled_from(["auto", "iiwa14", "0.2_44", "1e5", "nan", "", "../etc/passwd", "/dev/zero"]),
    st.complex_numbers(max_magnitude=10, allow_nan=False),
    st.lists(st.floats(-5, 5), max_size=9),
    st.lists(st.lists(st.floats(-2, 2), min_size=4, max_size=4), min_size=3, max_size=5),
    st.dictionaries(st.text(max_size=4), st.integers(), max_size=3),
)


def nested(depth: int):
    value: object = 1
    for _ in range(depth):
        value = [value]
    return value


# ---------------------------------------------------------------- problem files


def paths_of(data, prefix=()):
    """Every path (tuple of keys and indices) into the nested data."""
    yield prefix
    if isinstance(data, dict):
        for key, value in data.items():
            yield from paths_of(value, (*prefix, key))
    elif isinstance(data, list):
        for i, value in enumerate(data[:6]):
            yield from paths_of(value, (*prefix, i))


def get(data, path):
    for part in path:
        data = data[part]
    return data


def mutate(data, path, kind: str, junk):
    data = copy.deepcopy(data)
    if not path:
        return junk if kind == "replace" else data
    parent = get(data, path[:-1])
    key = path[-1]
    if kind == "replace":
        parent[key] = junk
    elif kind == "delete":
        del parent[key]
    elif kind == "wrap":
        parent[key] = [parent[key]]
    elif kind == "deep":
        parent[key] = nested(200)
    elif kind == "repeat" and isinstance(parent[key], list):
        parent[key] = parent[key] * 3
    elif kind == "unknown" and isinstance(parent[key], dict):
        parent[key]["unexpected_key"] = junk
    elif (
        kind == "scale"
        and isinstance(parent[key], (int, float))
        and not isinstance(parent[key], bool)
    ):
        parent[key] = parent[key] * 1e6
    return data


ORIGINALS = {f.name: yaml.safe_load(f.read_text()) for f in FILES}
PATHS = {name: list(paths_of(data)) for name, data in ORIGINALS.items()}
KINDS = ("replace", "delete", "wrap", "deep", "repeat", "unknown", "scale")


def problem_mutations():
    return st.sampled_from(sorted(ORIGINALS)).flatmap(
        lambda name: st.tuples(
            st.just(name),
            st.sampled_from(PATHS[name]),
            st.sampled_from(KINDS),
            JUNK,
            st.integers(1, 3),
        )
    )


def check_problem_mutation(case, tmp_path_factory):
    name, path, kind, junk, times = case
    data = ORIGINALS[name]
    for _ in range(times):
        try:
            data = mutate(data, path, kind, junk)
        except (KeyError, IndexError, TypeError):
            break  # the first mutation removed or replaced what the path leads to
    only_resolver_errors(lambda: parse_problem(data, PROBLEMS))
    # Through a file and the CLI as well: exit 0 or 2, and no exception escapes main.
    folder = tmp_path_factory.mktemp("fuzz")
    (folder / "data").symlink_to(PROBLEMS / "data")
    target = folder / name
    try:
        text = yaml.safe_dump(data)
    except (yaml.YAMLError, RecursionError):
        return
    target.write_text(text)
    with time_limit():
        assert main(["check", str(target)]) in (0, 2)


@seed(19)
@FAST
@given(case=problem_mutations())
@pytest.mark.slow
def test_mutated_problem_files(tmp_path_factory, case):
    check_problem_mutation(case, tmp_path_factory)


@pytest.mark.slow
@seed(20)
@LARGE
@given(case=problem_mutations())
def test_mutated_problem_files_many(tmp_path_factory, case):
    check_problem_mutation(case, tmp_path_factory)


@seed(21)
@FAST
@given(source=st.sampled_from(FILES), at=st.integers(0, 10**6), splice=st.binary(max_size=12))
def test_cut_and_spliced_problem_text(tmp_path_factory, source, at, splice):
    text = source.read_bytes()
    at %= max(len(text), 1)
    folder = tmp_path_factory.mktemp("text")
    (folder / "data").symlink_to(PROBLEMS / "data")
    target = folder / source.name
    target.write_bytes(text[:at] + splice + text[at + len(splice) :])
    only_resolver_errors(lambda: load_problem(target))


# ---------------------------------------------------------------- public functions

ARM = rs.Arm.iiwa14()
T0 = ARM.fk(np.radians([10, 40, -20, -70, 30, 60, 0]))
POSES, TIMES = tasks.line(T0, T0 @ np.diag([1, 1, 1, 1.0]), 5, duration=1.0)
POSES[:, 0, 3] += np.linspace(0, 0.05, 5)
SCENE = rs.Scene([rs.Sphere(0.05, [0.3, 0.4, 0.3], name="ball")])
CFG = rs.Config(1, 1, 1)


def _calls():
    """(name, function of one junk value): each puts the junk in one argument."""
    tracker = lambda: rs.Tracker(ARM, q_start=np.radians([10, 40, -20, -70, 30, 60, 0]))  # noqa: E731
    return {
        "Arm.d_bs": lambda j: rs.Arm(d_bs=j, d_se=0.4, d_ew=0.4, d_wf=0.1),
        "Arm.lower": lambda j: rs.Arm(d_bs=0.3, d_se=0.4, d_ew=0.4, d_wf=0.1, lower=j),
        "Arm.velocity": lambda j: rs.Arm(d_bs=0.3, d_se=0.4, d_ew=0.4, d_wf=0.1, velocity=j),
        "fk": lambda j: ARM.fk(j),
        "joint_points": lambda j: ARM.joint_points(j),
        "arm_angle": lambda j: ARM.arm_angle(j),
        "config_of": lambda j: ARM.config_of(j),
        "ik.T": lambda j: ARM.ik(j, 0.0, CFG),
        "ik.alpha": lambda j: ARM.ik(T0, j, CFG),
        "ik.cfg": lambda j: ARM.ik(T0, 0.0, j),
        "ik_all.T": lambda j: ARM.ik_all(j, 0.0),
        "ik_all.alpha": lambda j: ARM.ik_all(T0, j),
        "ik_batch.alphas": lambda j: ARM.ik_batch(POSES, j, CFG),
        "ik_batch.poses": lambda j: ARM.ik_batch(j, np.zeros(5), CFG),
        "circle": lambda j: ARM.circle(j),
        "feasible_arcs.margin": lambda j: ARM.feasible_arcs(T0, CFG, margin=j),
        "feasible_arcs.cfg": lambda j: ARM.feasible_arcs(T0, j),
        "feasible_arcs_all": lambda j: ARM.feasible_arcs_all(j),
        "joint_arcs": lambda j: ARM.joint_arcs(T0, CFG, j),
        "collision_capsules": lambda j: ARM.collision_capsules(j),
        "Config": lambda j: rs.Config(j, 1, 1),
        "Config.from_index": lambda j: rs.Config.from_index(j),
        "ArcSet": lambda j: rs.ArcSet(j),
        "ArcSet.pair": lambda j: rs.ArcSet([(0.0, j)]),
        "ArcSet.contains": lambda j: j in rs.ArcSet([(0.0, 1.0)]),
        "ArcSet.nearest": lambda j: rs.ArcSet([(0.0, 1.0)]).nearest(j),
        "Sphere.radius": lambda j: rs.Sphere(j, [0, 0, 0]),
        "Sphere.center": lambda j: rs.Sphere(0.1, j),
        "Box.size": lambda j: rs.Box(j, np.eye(4)),
        "Box.pose": lambda j: rs.Box([0.1, 0.1, 0.1], j),
        "Capsule": lambda j: rs.Capsule(0.1, j, np.eye(4)),
        "Cylinder": lambda j: rs.Cylinder(j, 0.2, np.eye(4)),
        "Plane": lambda j: rs.Plane(j),
        "Scene": lambda j: rs.Scene(j),
        "Scene.list": lambda j: rs.Scene([j]),
        "clearance.alpha": lambda j: SCENE.clearance(ARM, T0, j, CFG),
        "clearance.T": lambda j: SCENE.clearance(ARM, j, 0.0, CFG),
        "free_arcs.margin": lambda j: SCENE.free_arcs(ARM, T0, CFG, margin=j),
        "obstacle_arcs": lambda j: SCENE.obstacle_arcs(ARM, T0, j),
        "resolve.arm": lambda j: rs.resolve(j, POSES, TIMES),
        "resolve.poses": lambda j: rs.resolve(ARM, j, TIMES),
        "resolve.times": lambda j: rs.resolve(ARM, POSES, j),
        "resolve.scene": lambda j: rs.resolve(ARM, POSES, TIMES, scene=j),
        "resolve.config": lambda j: rs.resolve(ARM, POSES, TIMES, config=j),
        "resolve.q_start": lambda j: rs.resolve(ARM, POSES, TIMES, q_start=j),
        "resolve.solver": lambda j: rs.resolve(ARM, POSES, TIMES, solver=j),
        "resolve.options": lambda j: rs.resolve(ARM, POSES, TIMES, options=j),
        "ResolveOptions.joint_margin": lambda j: rs.ResolveOptions(joint_margin=j),
        "ResolveOptions.preference": lambda j: rs.ResolveOptions(preference=j),
        "ResolveOptions.max_iterations": lambda j: rs.ResolveOptions(max_iterations=j),
        "NLPOptions.max_iterations": lambda j: rs.NLPOptions(max_iterations=j),
        "Tracker.margin": lambda j: rs.Tracker(ARM, config=0, obstacle_margin=j),
        "Tracker.config": lambda j: rs.Tracker(ARM, config=j),
        "Tracker.q_start": lambda j: rs.Tracker(ARM, q_start=j),
        "Tracker.step.T": lambda j: tracker().step(j, 0.004),
        "Tracker.step.dt": lambda j: tracker().step(T0, j),
        "pose_from_quaternion": lambda j: rs.pose_from_quaternion([0, 0, 0], j, "wxyz"),
        "pose_from_quaternion.order": lambda j: rs.pose_from_quaternion([0, 0, 0], [1, 0, 0, 0], j),
        "tasks.line.samples": lambda j: tasks.line(T0, T0, j, duration=1.0),
        "tasks.line.speed": lambda j: tasks.line(T0, POSES[-1], 5, speed=j),
        "tasks.arc.angle": lambda j: tasks.arc(T0, [0, 0, 0], [0, 0, 1], j, 5, 1.0),
        "tasks.via.dt": lambda j: tasks.via([T0, POSES[-1]], 0.1, dt=j),
        "tasks.read_csv": lambda j: tasks.read_csv(j) if isinstance(j, str) else None,
        "load_problem": lambda j: load_problem(j) if isinstance(j, str) and j else None,
        "parse_problem": lambda j: parse_problem(j),
        "write_result": lambda j: write_result(j, "/nonexistent/x.json"),
        "read_result": lambda j: read_result(j) if isinstance(j, str) and j else None,
        "Limits": lambda j: rs.Limits(waypoints=j),
    }


CALLS = _calls()


@seed(22)
@settings(FAST, max_examples=len(CALLS) * 6)
@given(name=st.sampled_from(sorted(CALLS)), junk=JUNK)
def test_public_functions_with_junk(name, junk):
    only_resolver_errors(lambda: CALLS[name](junk))


@pytest.mark.slow
@seed(23)
@settings(LARGE, max_examples=len(CALLS) * 40)
@given(name=st.sampled_from(sorted(CALLS)), junk=JUNK)
def test_public_functions_with_junk_many(name, junk):
    only_resolver_errors(lambda: CALLS[name](junk))


@pytest.mark.parametrize("name", sorted(CALLS))
@pytest.mark.parametrize(
    "junk",
    [None, True, 10**400, math.nan, "x", 1j, nested(3000), np.zeros((2, 3), dtype=complex)],
    ids=["none", "bool", "hugeint", "nan", "text", "complex", "deep", "complexarray"],
)
def test_every_public_function_with_classic_junk(name, junk):
    only_resolver_errors(lambda: CALLS[name](junk))
