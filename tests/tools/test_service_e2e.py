"""End to end: `python -m resolver.tools.cli serve` as a subprocess on a free loopback port,
driven by resolver.client.Client; and the durability of jobs across a SIGKILL."""

from __future__ import annotations

import concurrent.futures
import re
import time
from pathlib import Path

import httpx
import numpy as np
import pytest
from service_helpers import PROBLEMS, Server, alive, line_document

import resolver as rs

pytest.importorskip("uvicorn")
from resolver.client import Client, ServiceError

# A live server per test module: the quick loop keeps the in-process service tests
# (test_service.py) and leaves these to the whole suite.
pytestmark = pytest.mark.slow

TOKEN = "e2e-token"
# The client sends CSV tasks inline; arms from URDF files and mesh or point-cloud files are not
# inlined yet, and the service refuses any file a request names, so those problems stay local.
CURATED = [
    p
    for p in sorted(PROBLEMS.glob("*.yaml"))
    if not any(key in p.read_text() for key in ("urdf:", "type: mesh", "type: point_cloud"))
]


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    with Server(tmp_path_factory.mktemp("e2e"), "--workers", "2", token=TOKEN) as s:
        yield s


@pytest.fixture(scope="module")
def client(server):
    with Client(server.url, token=TOKEN) as c:
        yield c


def same(a: np.ndarray, b: np.ndarray, tol: float = 1e-12) -> bool:
    """Equal within tol; NaN matches NaN and inf matches inf."""
    if a.shape != b.shape:
        return False
    with np.errstate(invalid="ignore"):
        close = (a == b) | (np.abs(a - b) <= tol) | (np.isnan(a) & np.isnan(b))
    return bool(np.all(close))


def test_client_ik_and_arcs_match_the_library(client):
    arm = rs.Arm.iiwa14()
    T = arm.fk(np.radians([10, 40, -20, -70, 30, 60, 0]))
    assert same(client.ik(T, 0.3), arm.ik_all(T, 0.3))
    assert same(client.ik(T, -0.2, config=rs.Config(1, -1, 1)), arm.ik(T, -0.2, 2))
    remote = client.arcs(T, joint_margin_deg=1.0)
    local = arm.feasible_arcs_all(T, margin=np.radians(1.0))
    assert all(r.isclose(loc, 1e-12) for r, loc in zip(remote, local, strict=True))
    with pytest.raises(rs.Unreachable):
        client.ik(rs.pose_from_quaternion([1.5, 0, 0.5], [1, 0, 0, 0], "wxyz"), 0.0)


def test_the_token_is_checked_over_http(server):
    with Client(server.url, token="wrong") as bad:
        assert bad.health()["status"] == "ok"
        with pytest.raises(ServiceError) as err:
            bad.arms()
    assert err.value.status == 401 and err.value.kind == "unauthorized"


def test_invalid_problems_raise_problem_error_with_paths(client):
    doc = line_document()
    doc["task"]["line"]["samples"] = 1
    with pytest.raises(rs.ProblemError) as err:
        client.resolve(doc)
    assert err.value.errors[0][0] == "task.line.samples"


@pytest.mark.parametrize("path", CURATED, ids=[p.stem for p in CURATED])
def test_every_curated_problem_through_http_equals_in_process(client, path):
    res = rs.load_problem(path).solve()
    remote = client.resolve(path)  # CSV tasks are read by the client and sent inline
    assert remote.status is res.status
    for name in ("q", "qd", "qdd", "alpha", "t", "clearance"):
        assert same(getattr(remote, name), getattr(res, name)), name
    assert remote.config == res.config and remote.report == res.report


def test_wait_mode_runs_a_job_and_reports_progress(client):
    doc = line_document(samples=8000)
    # The job keeps only its latest report, so polling sees a stage only if it lasts: at 8,000
    # waypoints beside the table the feasibility stage takes about 0.17 s here (at 1,500 it
    # took 17 ms, under one polling interval, since lazy certification got faster).
    doc["scene"] = [
        {"type": "box", "name": "table", "size": [0.8, 1.4, 0.05],
         "pose": {"position": [0.6, 0.0, 0.2], "rpy_deg": [0, 0, 0]}},
    ]  # fmt: skip
    stages = []
    remote = client.resolve(doc, wait=True, progress=lambda *s: stages.append(s), poll=0.01)
    res = rs.parse_problem(doc).solve()
    assert same(remote.q, res.q) and remote.status is res.status
    # Polled, so some reports are missed; the long stage is seen.
    assert any(stage.startswith("feasibility") and total > 0 for stage, _, total in stages)
    assert all(0 <= done <= total for _, done, total in stages if total)


def test_a_full_request_queue_gives_503_with_retry_after(tmp_path):
    doc = line_document(samples=150)
    with Server(tmp_path, "--workers", "1", "--queue-size", "1") as s:

        def post(_):
            return httpx.post(s.url + "/v1/resolve", json=doc, timeout=120)

        with concurrent.futures.ThreadPoolExecutor(5) as pool:
            answers = list(pool.map(post, range(5)))
    codes = sorted(r.status_code for r in answers)
    assert 503 in codes and 200 in codes and set(codes) <= {200, 503}, codes
    busy = next(r for r in answers if r.status_code == 503)
    assert busy.headers["Retry-After"].isdigit() and busy.json()["error"] == "busy"


def test_jobs_survive_a_sigkill_and_finish_equal_to_in_process(tmp_path):
    docs = [line_document(samples=200, y_end=0.1 + 0.01 * k, name=f"job{k}") for k in range(20)]
    server = Server(tmp_path, "--workers", "2").start()
    try:
        with Client(server.url) as c:
            jobs = [c.submit(doc) for doc in docs]
            deadline = time.monotonic() + 120
            while True:  # kill while some are done and some are not (health is one cheap call)
                h = c.health()
                unfinished = h["jobs_queued"] + h["jobs_running"]
                if h["jobs_running"] >= 1 and len(jobs) - unfinished >= 2:
                    break
                assert unfinished > 0 and time.monotonic() < deadline, h
                time.sleep(0.01)
        workers = server.kill()
    finally:
        server.stop()
    # The workers notice that the server is gone and exit.
    deadline = time.monotonic() + 10
    while any(alive(pid) for pid in workers) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not any(alive(pid) for pid in workers)

    with Server(tmp_path, "--workers", "2") as again, Client(again.url) as c:
        deadline = time.monotonic() + 180
        while True:
            bodies = [c.job(j) for j in jobs]
            if all(b["state"] == "done" for b in bodies):
                break
            assert all(b["state"] in ("queued", "running", "done") for b in bodies)
            assert time.monotonic() < deadline, [b["state"] for b in bodies]
            time.sleep(0.2)
    # The restarted server took up the jobs the killed one had not finished.
    resumed = re.search(r"(\d+) resumed", Path(again.log.name).read_text())
    assert resumed and 1 <= int(resumed[1]) <= len(jobs) - 2
    for doc, body in zip(docs, bodies, strict=True):
        res = rs.parse_problem(doc).solve()
        assert same(np.array(body["result"]["q"], dtype=float), res.q)
        assert body["result"]["name"] == doc["name"]
