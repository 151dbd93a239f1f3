"""resolve_many: every engine gives the serial results, isolates bad paths, streams its input
and survives workers that die."""

from __future__ import annotations

import os
import signal
import threading
import time

import numpy as np
import psutil
import pytest
from batch_helpers import KillAlways, KillOnce, jobs, write_template

import resolver as rs
from resolver.tools.batch.engine import WorkerLost, resolve_many
from resolver.tools.batch.pathset import Template

COUNT = 6
BAD = 3  # the unreachable path in the middle


@pytest.fixture(scope="module")
def template(tmp_path_factory) -> Template:
    return Template.load(write_template(tmp_path_factory.mktemp("template")))


@pytest.fixture(scope="module")
def serial(template):
    return dict(resolve_many(jobs(template, COUNT, bad_at=BAD), engine="serial"))


def assert_same(results: dict, serial: dict) -> None:
    assert sorted(results) == sorted(serial)
    for key, ref in serial.items():
        got = results[key]
        assert isinstance(got, rs.Resolution), (key, got)
        assert got.status is ref.status, key
        assert got.config == ref.config, key
        if ref.ok:
            np.testing.assert_allclose(got.q, ref.q, rtol=0, atol=1e-12)
            np.testing.assert_allclose(got.alpha, ref.alpha, rtol=0, atol=1e-12)


def test_serial_reference_is_the_direct_solve(template, serial):
    # The serial engine must be Problem.solve itself, path by path.
    for key, job in jobs(template, COUNT, bad_at=BAD):
        direct = job.build().solve()
        assert serial[key].status is direct.status
        if direct.ok:
            np.testing.assert_array_equal(serial[key].q, direct.q)
    # ...and the batch holds both outcomes: solved paths and the isolated unreachable one.
    assert serial[jobs(template, COUNT)[BAD][0]].status is rs.Status.UNREACHABLE
    assert sum(r.ok for r in serial.values()) >= COUNT - 2


@pytest.mark.slow
def test_local_pool_equals_serial(template, serial):
    seen = []
    results = {}
    for key, out in resolve_many(
        jobs(template, COUNT, bad_at=BAD), engine=2, progress=lambda *a: seen.append(a)
    ):
        assert key not in results, f"{key} yielded twice"
        results[key] = out
    assert_same(results, serial)
    failed = sum(not r.ok for r in serial.values())
    assert seen[-1] == (COUNT, failed, COUNT)
    assert [s[0] for s in seen] == list(range(1, COUNT + 1))


@pytest.mark.slow
def test_errors_are_yielded_and_isolated(template, tmp_path):
    missing = tmp_path / "missing.yaml"
    bad = tmp_path / "bad.yaml"
    bad.write_text("schema_version: 1\nname: x\n", encoding="utf-8")
    items = [*jobs(template, 2), ("missing", str(missing)), ("bad", bad), ("thing", 42)]
    results = dict(resolve_many(items, engine=2))
    assert results["missing"].__class__ is rs.ProblemError
    assert "not found" in str(results["missing"])
    assert isinstance(results["bad"], rs.ProblemError)
    assert "description" in str(results["bad"]) and "arm" in str(results["bad"])
    assert isinstance(results["thing"], rs.InvalidInput)
    assert "got int" in str(results["thing"])
    for key, _ in jobs(template, 2):
        assert isinstance(results[key], rs.Resolution)


@pytest.mark.slow
def test_input_is_streamed(template):
    # A generator is consumed as workers free up, not all at once: when the first outcome
    # arrives, at most a few items per worker have been taken.
    taken = []

    def source():
        for key, job in jobs(template, COUNT):
            taken.append(key)
            yield key, job

    stream = resolve_many(source(), engine=2)
    next(stream)
    assert len(taken) <= 2 + 2, taken
    stream.close()


def test_bare_items_are_keyed_by_position(template):
    problems = [job.build() for _, job in jobs(template, 2)]
    keys = sorted(k for k, _ in resolve_many(problems, engine="serial"))
    assert keys == [0, 1]


@pytest.mark.parametrize("engine", [0, -1, True, "threads", 2.5])
def test_bad_engine_is_rejected(engine):
    with pytest.raises(rs.InvalidInput, match="engine"):
        next(resolve_many([], engine=engine))


@pytest.mark.slow
def test_local_worker_killed_by_its_path_is_retried(template, serial, tmp_path):
    items = jobs(template, COUNT, bad_at=BAD)
    marker = str(tmp_path / "killed")
    key, job = items[1]
    items[1] = (key, KillOnce(job, marker))
    results = {}
    for k, out in resolve_many(items, engine=2):
        assert k not in results
        results[k] = out
    assert os.path.exists(marker), "the kill never ran"
    assert_same(results, serial)


@pytest.mark.slow
def test_path_that_always_kills_is_reported_once(template, serial):
    items = [*jobs(template, 3), ("poison", KillAlways())]
    results = {}
    for k, out in resolve_many(items, engine=2, retries=1):
        assert k not in results
        results[k] = out
    assert isinstance(results["poison"], WorkerLost)
    assert results["poison"].attempts == 2
    for key, _ in jobs(template, 3):
        assert results[key].ok == serial[key].ok


def _workers_of_this_process() -> list[psutil.Process]:
    # The local engine's workers are forked by its forkserver: grandchildren of this process.
    me = os.getpid()
    return [p for p in psutil.Process(me).children(recursive=True) if p.ppid() != me]


@pytest.mark.slow
def test_local_worker_killed_from_outside(template, serial):
    results = {}
    killed = []
    for k, out in resolve_many(jobs(template, COUNT, bad_at=BAD), engine=2):
        results[k] = out
        if not killed:
            victims = _workers_of_this_process()
            assert victims, "found no worker process"
            victims[0].send_signal(signal.SIGKILL)
            killed.append(victims[0].pid)
    assert killed
    assert_same(results, serial)


# ---------------------------------------------------------------- Dask


@pytest.fixture(scope="module")
def dask_client():
    distributed = pytest.importorskip("distributed")
    cluster = distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    )
    client = distributed.Client(cluster)
    yield client
    client.close()
    cluster.close()


@pytest.mark.slow
def test_dask_equals_serial(template, serial, dask_client):
    results = {}
    for k, out in resolve_many(jobs(template, COUNT, bad_at=BAD), engine=dask_client):
        assert k not in results
        results[k] = out
    assert_same(results, serial)


@pytest.mark.slow
def test_dask_worker_killed_mid_batch(template, serial, dask_client, tmp_path):
    items = jobs(template, COUNT, bad_at=BAD)
    marker = str(tmp_path / "killed")
    key, job = items[2]
    items[2] = (key, KillOnce(job, marker))
    results = {}
    deadline = time.monotonic() + 120
    for k, out in resolve_many(items, engine=dask_client):
        assert k not in results
        results[k] = out
        assert time.monotonic() < deadline
    assert os.path.exists(marker), "the kill never ran"
    assert_same(results, serial)
    # The nanny restarts the killed worker: the cluster is whole again for the next test.
    done = threading.Event()
    for _ in range(100):
        if len(dask_client.scheduler_info()["workers"]) == 2:
            done.set()
            break
        time.sleep(0.1)
    assert done.is_set()
