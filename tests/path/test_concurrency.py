"""Issue 19, items 1 and 2: the public calls are safe from threads. Four threads each make the
same calls; every result equals the single-threaded one bit for bit, and stdout (file
descriptor 1) is neither moved nor lost while they run."""

from __future__ import annotations

import contextlib
import os
import threading

import numpy as np
import pytest

import resolver as rs
from resolver.path import casadi_backend
from resolver.tools.bench import line_path

ARM = rs.Arm.iiwa14()
THREADS = 4
DEADLINE = 600.0  # s for a whole batch: a hang fails the test instead of stalling the suite


def run_threads(work, calls: int) -> list[list]:
    """Run ``work(thread, call)`` for calls × THREADS; the results per thread, in call order."""
    results: list[list] = [[] for _ in range(THREADS)]
    errors: list[BaseException] = []
    start = threading.Barrier(THREADS)

    def body(i: int) -> None:
        try:
            start.wait(timeout=60)
            for k in range(calls):
                results[i].append(work(i, k))
        except BaseException as exc:  # reported below
            errors.append(exc)

    threads = [threading.Thread(target=body, args=(i,), daemon=True) for i in range(THREADS)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(DEADLINE)
    assert not any(t.is_alive() for t in threads), "a thread did not finish"
    if errors:
        raise errors[0]
    return results


def same_resolution(a: rs.Resolution, b: rs.Resolution) -> bool:
    return (
        a.status == b.status
        and np.array_equal(a.q, b.q, equal_nan=True)
        and np.array_equal(a.alpha, b.alpha, equal_nan=True)
        and np.array_equal(a.clearance, b.clearance, equal_nan=True)
    )


@pytest.fixture
def stdout_watch(capfd):
    """Call it around the threads: fails if fd 1 ends up elsewhere (the old OSQP silencer left
    it on /dev/null) or a line printed afterwards is lost."""

    @contextlib.contextmanager
    def watch():
        before = os.fstat(1)
        yield
        after = os.fstat(1)
        assert (before.st_dev, before.st_ino) == (after.st_dev, after.st_ino)
        print("after-the-threads", flush=True)
        assert "after-the-threads" in capfd.readouterr().out

    return watch


def marker_printer(stop: threading.Event) -> threading.Thread:
    def body():
        for k in range(100_000):
            if stop.wait(0.005):
                break
            os.write(1, f"marker {k}\n".encode())

    thread = threading.Thread(target=body, daemon=True)
    thread.start()
    return thread


def _resolve_case(solver: str, calls: int, capfd, watch):
    poses, times = line_path(ARM, 30, 3.0)
    if solver == "casadi":
        casadi_backend.clear_cache()  # the threads race to build the solver too
    reference = rs.resolve(ARM, poses, times, config=0, solver=solver)
    assert reference.ok
    capfd.readouterr()
    stop = threading.Event()
    printer = marker_printer(stop)
    try:
        with watch():
            results = run_threads(
                lambda i, k: rs.resolve(ARM, poses, times, config=0, solver=solver), calls
            )
            stop.set()
            printer.join(10)
            out = capfd.readouterr().out
    finally:
        stop.set()
    for per_thread in results:
        assert all(same_resolution(r, reference) for r in per_thread)
    numbers = [int(line.split()[1]) for line in out.splitlines() if line.startswith("marker")]
    # Every marker written while OSQP/IPOPT ran reached the real stdout, none to /dev/null.
    assert numbers == list(range(len(numbers)))
    assert "olishing" not in out and "Ipopt" not in out  # the solvers printed nothing


@pytest.mark.slow
def test_resolve_with_osqp_from_four_threads(capfd, stdout_watch):
    _resolve_case("osqp", 20, capfd, stdout_watch)


def test_resolve_with_casadi_from_four_threads(capfd, stdout_watch):
    # Before the lock: a segfault in 6 of 6 runs with two threads.
    _resolve_case("casadi", 3, capfd, stdout_watch)


@pytest.mark.slow
def test_resolve_with_casadi_four_threads_twenty_calls(capfd, stdout_watch):
    _resolve_case("casadi", 20, capfd, stdout_watch)


def test_kinematics_and_arcs_from_four_threads(stdout_watch):
    rng = np.random.default_rng(1)
    q = rng.uniform(ARM.lower * 0.8, ARM.upper * 0.8, size=(20, 7))
    poses = ARM.fk(q)
    scene = rs.Scene(
        [rs.Sphere(0.1, [0.4, 0.4, 0.6], name="ball"), rs.Box([0.3, 0.3, 0.3], np.eye(4))]
    )
    cfg = rs.Config(1, 1, 1)

    def work(i, k):
        T = poses[k]
        return (
            ARM.ik_all(T, 0.1 * k),
            ARM.feasible_arcs(T, cfg, margin=0.05).intervals,
            scene.free_arcs(ARM, T, cfg, margin=0.02).intervals,
        )

    reference = [work(0, k) for k in range(20)]
    with stdout_watch():
        results = run_threads(work, 20)
    for per_thread in results:
        for got, want in zip(per_thread, reference, strict=True):
            assert np.array_equal(got[0], want[0], equal_nan=True)
            assert got[1] == want[1] and got[2] == want[2]


def test_one_tracker_per_thread(stdout_watch):
    q0 = np.radians([10, 40, 0, -70, 0, 60, 0])
    path = ARM.fk(q0 + np.linspace(0, 0.2, 20)[:, None] * np.array([1, 0.5, 0, 0.3, 0, 0.2, 0]))
    scene = rs.Scene([rs.Sphere(0.05, [0.2, 0.5, 0.3], name="ball")])

    def trajectory() -> list:
        tracker = rs.Tracker(ARM, scene=scene, q_start=q0)
        return [tracker.step(T, 0.004) for T in path]

    reference = trajectory()
    trackers = [rs.Tracker(ARM, scene=scene, q_start=q0) for _ in range(THREADS)]
    with stdout_watch():
        results = run_threads(lambda i, k: trackers[i].step(path[k], 0.004), len(path))
    for per_thread in results:
        for got, want in zip(per_thread, reference, strict=True):
            assert got.status == want.status
            assert np.array_equal(got.q, want.q)
