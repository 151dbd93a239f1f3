"""The HTTP service through FastAPI's test client: every endpoint, status code and limit.

Numbers are checked against independent routes: FK closure by the product-of-exponentials
reference of tests/conftest.py, arcs by dense sampling of the closed-form IK, resolutions by
an in-process resolve of the same document.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
import yaml
from conftest import poe_fk, reference_alpha
from service_helpers import PROBLEMS, line_document

import resolver as rs

pytest.importorskip("fastapi")
from fastapi.testclient import TestClient

from resolver.tools.service.app import create_app
from resolver.tools.service.limits import Limits, Settings

POSE = {"position": [0.5, 0.1, 0.5], "rpy_deg": [180, 0, 0]}
TOKEN = "s3cret"
LONG = 60_000
"""Waypoints of a line that takes seconds to resolve on any machine: about 4 s here, where
20,000 once took 1.3 s, too close to the tight 1.5 s limit."""


@pytest.fixture(scope="module")
def client(tmp_path_factory):
    limits = Limits(
        max_body=2**20, max_waypoints=3000, max_obstacles=5, max_triangles=100, time_limit=30
    )
    app = create_app(Settings(workers=2, data=tmp_path_factory.mktemp("jobs"), limits=limits))
    with TestClient(app, raise_server_exceptions=False) as c:
        yield c


@pytest.fixture(scope="module")
def tight(tmp_path_factory):
    """One worker, a 1.5 s time limit, queues of 1 and a token."""
    limits = Limits(time_limit=1.5, queue_size=1, job_queue=1)
    settings = Settings(
        workers=1, data=tmp_path_factory.mktemp("tight"), token=TOKEN, limits=limits
    )
    with TestClient(create_app(settings), raise_server_exceptions=False) as c:
        c.headers["Authorization"] = f"Bearer {TOKEN}"
        yield c


def fig8() -> dict:
    return yaml.safe_load((PROBLEMS / "fig8_wrist_vertical.yaml").read_text())


def assert_error(response, status: int, kind: str) -> object:
    assert response.status_code == status, response.text
    body = response.json()
    assert set(body) == {"error", "detail"}
    assert body["error"] == kind
    return body["detail"]


def paths(response) -> list[str]:
    return [d["path"] for d in assert_error(response, 422, "invalid_input")]


def wait_for(client, job: str, seconds: float = 60.0) -> dict:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        body = client.get(f"/v1/jobs/{job}").json()
        if body["state"] in ("done", "failed", "cancelled"):
            return body
        time.sleep(0.05)
    raise AssertionError(f"job {job} did not finish in {seconds} s")


# ---------------------------------------------------------------- health and arms


def test_health_reports_the_workers(client):
    body = client.get("/v1/health").json()
    assert body["status"] == "ok" and body["version"] == rs.__version__
    assert body["workers"] == 2 and body["workers_busy"] + body["workers_free"] == 2


def test_arms_lists_the_presets_with_their_parameters(client):
    arms = client.get("/v1/arms").json()["arms"]
    assert set(arms) == {"iiwa14", "iiwa7"}
    iiwa7 = arms["iiwa7"]
    assert (iiwa7["d_bs"], iiwa7["d_se"], iiwa7["d_ew"], iiwa7["d_wf"]) == (0.34, 0.4, 0.4, 0.126)
    assert iiwa7["signs"] == [1, 1, 1, -1, 1, 1, 1]
    assert np.allclose(np.degrees(iiwa7["upper"]), [170, 120, 170, 120, 170, 120, 175])


# ---------------------------------------------------------------- ik


def test_ik_returns_8_solutions_that_close_by_an_independent_fk(client):
    arm = rs.Arm.iiwa14()
    q0 = np.radians([10, 40, -20, -70, 30, 60, 0])
    T = arm.fk(q0)
    alpha = 0.4
    body = client.post("/v1/ik", json={"pose": {"matrix": T.tolist()}, "alpha": alpha}).json()
    assert body["reachable"] and len(body["solutions"]) == 8
    for i, sol in enumerate(body["solutions"]):
        q = np.array(sol["q"])
        assert sol["config"]["index"] == i == arm.config_of(q).index
        assert np.abs(poe_fk(arm, q) - T).max() <= 1e-10
        measured = float(reference_alpha(arm, q[None])[0])
        assert abs(math.remainder(measured - alpha, 2 * math.pi)) <= 1e-9
        assert sol["within_limits"] == bool(np.all((q >= arm.lower) & (q <= arm.upper)))


def test_ik_one_configuration_from_a_quaternion_with_its_order(client):
    arm = rs.Arm.iiwa7()
    pose = {"position": [0.4, -0.2, 0.6], "quat": [0, 1, 0, 0], "order": "wxyz"}
    body = client.post(
        "/v1/ik", json={"arm": {"preset": "iiwa7"}, "pose": pose, "alpha": -1.0, "config": 5}
    ).json()
    (sol,) = body["solutions"]
    T = rs.pose_from_quaternion(pose["position"], pose["quat"], order="wxyz")
    assert sol["config"] == {"shoulder": -1, "elbow": 1, "wrist": -1, "index": 5}
    assert np.abs(poe_fk(arm, np.array(sol["q"])) - T).max() <= 1e-10


def test_ik_unreachable_pose_is_an_answer_with_the_reason(client):
    pose = {"position": [1.5, 0, 0.5], "rpy_deg": [0, 0, 0]}
    body = client.post("/v1/ik", json={"pose": pose, "alpha": 0}).json()
    assert body["reachable"] is False and "too far" in body["reason"]
    assert body["solutions"] == []


def test_ik_bad_fields_get_422_with_the_problem_files_paths(client):
    pose = {"position": [0.5, 0, 0.5], "quat": [0, 1, 0, 0]}
    r = client.post("/v1/ik", json={"pose": pose, "alpha": "0", "colour": 1})
    detail = assert_error(r, 422, "invalid_input")
    by_path = {d["path"]: d["message"] for d in detail}
    assert "required with quat" in by_path["pose.order"]
    assert by_path["alpha"] == 'expected a number, got "0"'
    assert "unknown key" in by_path["colour"]
    assert paths(client.post("/v1/ik", content=b"{not json")) == ["(body)"]
    assert paths(client.post("/v1/ik", json=[1, 2])) == ["(top level)"]


# ---------------------------------------------------------------- arcs


def test_arcs_agree_with_dense_sampling_of_the_ik(client):
    arm = rs.Arm.iiwa14()
    T = rs.pose_from_quaternion([0.5, 0.1, 0.5], [0, 1, 0, 0], order="wxyz")
    body = client.post("/v1/arcs", json={"pose": POSE, "joint_margin_deg": 2}).json()
    assert len(body["configs"]) == 8
    margin = math.radians(2)
    alphas = np.linspace(-math.pi, math.pi, 721)[:-1] + 1e-4
    for entry in body["configs"]:
        arcs = rs.ArcSet([tuple(a) for a in entry["feasible"]])
        cfg = rs.Config.from_index(entry["config"]["index"])
        inside = np.array([arm.within_limits(arm.ik(T, a, cfg), margin) for a in alphas])
        boundaries = np.array(arcs.boundaries or [10.0])
        far = np.abs(np.remainder(alphas[:, None] - boundaries + np.pi, 2 * np.pi) - np.pi)
        clear = far.min(axis=1) > 1e-6
        assert np.array_equal(arcs.contains(alphas)[clear], inside[clear])
        causes = {f["cause"] for f in entry["forbidden"]}
        assert causes <= {f"joint {j}" for j in range(1, 8)}
        assert math.isclose(entry["measure"], arcs.measure)


def test_arcs_with_a_scene_name_the_obstacle_and_keep_clear(client):
    arm = rs.Arm.iiwa14()
    lamp = {"type": "sphere", "name": "lamp", "radius": 0.08, "center": [0.25, 0.3, 0.75]}
    body = client.post(
        "/v1/arcs", json={"pose": POSE, "config": 0, "scene": [lamp], "obstacle_margin": 0.02}
    ).json()
    (entry,) = body["configs"]
    assert "lamp" in {f["cause"] for f in entry["forbidden"]}
    T = rs.pose_from_quaternion([0.5, 0.1, 0.5], [0, 1, 0, 0], order="wxyz")
    scene = rs.Scene([rs.Sphere(0.08, [0.25, 0.3, 0.75], name="lamp")])
    free = rs.ArcSet([tuple(a) for a in entry["feasible"]])
    for alpha in np.linspace(-math.pi, math.pi, 181):
        if alpha in free:  # clearance from the sphere's closed form, not the certifier
            assert float(scene.clearance(arm, T, alpha, rs.Config.from_index(0))) >= 0.02 - 1e-9


def test_arcs_refuse_mesh_files_and_too_many_obstacles(client):
    mesh = {"type": "mesh", "name": "part", "file": "/etc/passwd"}
    assert "scene[0].file" in paths(client.post("/v1/arcs", json={"pose": POSE, "scene": [mesh]}))
    spheres = [
        {"type": "sphere", "name": f"s{k}", "radius": 0.01, "center": [1, k, 1]} for k in range(6)
    ]
    r = client.post("/v1/arcs", json={"pose": POSE, "scene": spheres})
    detail = assert_error(r, 422, "invalid_input")
    assert detail[0]["path"] == "scene" and "limit of 5" in detail[0]["message"]


# ---------------------------------------------------------------- resolve


def test_resolve_equals_in_process_resolve(client):
    doc = fig8()
    body = client.post("/v1/resolve", json=doc).json()
    res = rs.parse_problem(doc).solve()
    assert body["status"] == res.status.value == "solved"
    assert np.abs(np.array(body["q"]) - res.q).max() <= 1e-12
    assert np.abs(np.array(body["qd"]) - res.qd).max() <= 1e-12
    assert np.abs(np.array(body["alpha"]) - res.alpha).max() <= 1e-12
    assert body["config"]["index"] == res.config.index and body["report"] == res.report
    assert body["clearance"] == [None] * len(res.t)  # no obstacles: inf, written as null


@pytest.mark.slow
def test_infeasible_is_a_200_answer_with_its_status(client):
    doc = yaml.safe_load((PROBLEMS / "infeasible_blocked_reach.yaml").read_text())
    r = client.post("/v1/resolve", json=doc)
    assert r.status_code == 200
    assert r.json()["status"] == doc["expect"]["status"] and r.json()["ok"] is False


def test_too_fast_comes_back_with_its_stretch_factors(client):
    doc = line_document(samples=50)
    doc["task"]["line"]["speed"] = 5.0
    body = client.post("/v1/resolve", json=doc).json()
    assert body["status"] == rs.Status.TOO_FAST.value
    assert body["stretch"] and all(s["factor"] > 1 for s in body["stretch"])


def test_resolve_422_has_the_same_paths_and_messages_as_problem_files(client):
    doc = fig8()
    doc["task"]["line"] = {"samples": 1}
    doc["arm"]["preset"] = "iiwa15"
    r = client.post("/v1/resolve", json=doc)
    with pytest.raises(rs.ProblemError) as err:
        rs.parse_problem(doc)
    expected = [{"path": p, "message": m} for p, m in err.value.errors]
    assert assert_error(r, 422, "invalid_input") == expected


def test_problems_that_name_files_are_refused(client):
    doc = yaml.safe_load((PROBLEMS / "iiwa7_polishing_csv.yaml").read_text())
    assert "task.csv.file" in paths(client.post("/v1/resolve", json=doc))
    assert "task.csv.file" in paths(client.post("/v1/jobs", json=doc))
    doc = fig8()
    doc["scene"] = [{"type": "mesh", "name": "m", "file": "../../etc/shadow"}]
    assert "scene[0].file" in paths(client.post("/v1/resolve", json=doc))


def test_limits_on_waypoints_and_triangles_name_the_limit(client):
    r = client.post("/v1/resolve", json=line_document(samples=10**9))
    detail = assert_error(r, 422, "invalid_input")
    assert detail == [
        {
            "path": "task.line.samples",
            "message": "1000000000 waypoints exceed this server's limit of 3000",
        }
    ]
    doc = line_document()
    doc["scene"] = [
        {
            "type": "mesh",
            "name": "m",
            "vertices": [[2, 0, 0], [2, 1, 0], [2, 0, 1]],
            "faces": [[0, 1, 2]] * 101,
        }
    ]
    detail = assert_error(client.post("/v1/resolve", json=doc), 422, "invalid_input")
    assert "101 mesh triangles exceed this server's limit of 100" in detail[0]["message"]


def test_bodies_over_the_size_limit_get_413(client):
    big = b'{"pad": "' + b"x" * (2**20) + b'"}'
    assert_error(client.post("/v1/resolve", content=big), 413, "too_large")

    def chunks():  # no Content-Length: the limit is enforced while reading
        for _ in range(40):
            yield b"x" * 32768

    assert_error(client.post("/v1/ik", content=chunks()), 413, "too_large")


# ---------------------------------------------------------------- jobs


def test_a_job_runs_to_the_in_process_result(client):
    doc = fig8()
    r = client.post("/v1/jobs", json=doc)
    assert r.status_code == 202 and r.headers["Location"] == r.json()["url"]
    body = wait_for(client, r.json()["id"])
    assert body["state"] == "done" and body["error"] is None
    res = rs.parse_problem(doc).solve()
    assert np.abs(np.array(body["result"]["q"]) - res.q).max() <= 1e-12


def test_unknown_jobs_routes_and_methods_have_the_error_shape(client):
    assert_error(client.get("/v1/jobs/" + "0" * 32), 404, "not_found")
    assert_error(client.delete("/v1/jobs/" + "0" * 32), 404, "not_found")
    assert paths(client.get("/v1/jobs/nope")) == ["path.job_id"]
    assert_error(client.get("/v1/nothing"), 404, "not_found")
    assert_error(client.put("/v1/ik", json={}), 405, "method_not_allowed")


def test_finished_jobs_cannot_be_cancelled(client):
    job = client.post("/v1/jobs", json=line_document(samples=20)).json()["id"]
    assert wait_for(client, job)["state"] == "done"
    assert_error(client.delete(f"/v1/jobs/{job}"), 409, "conflict")


# ---------------------------------------------------------------- time limit, queue, token


@pytest.mark.slow
def test_time_limit_gives_504_and_frees_the_worker(tight):
    doc = line_document(samples=LONG)
    started = time.monotonic()
    assert_error(tight.post("/v1/resolve", json=doc), 504, "timeout")
    assert time.monotonic() - started < 10
    # The one worker was replaced: a short request is served again.
    deadline = time.monotonic() + 60
    while tight.get("/v1/health").json()["workers_free"] < 1 and time.monotonic() < deadline:
        time.sleep(0.1)
    r = tight.post("/v1/resolve", json=line_document(samples=10))
    assert r.status_code == 200 and r.json()["status"] == "solved"


@pytest.mark.slow
def test_a_running_job_is_cancelled_and_its_worker_replaced(tight):
    job = tight.post("/v1/jobs", json=line_document(samples=LONG)).json()["id"]
    deadline = time.monotonic() + 30
    while tight.get(f"/v1/jobs/{job}").json()["state"] == "queued":
        assert time.monotonic() < deadline
        time.sleep(0.02)
    body = tight.delete(f"/v1/jobs/{job}").json()
    assert body["state"] == "cancelled"
    assert tight.get(f"/v1/jobs/{job}").json()["state"] == "cancelled"
    after = tight.post("/v1/jobs", json=line_document(samples=10)).json()["id"]
    assert wait_for(tight, after)["state"] == "done"


def test_a_full_job_queue_gives_503_with_retry_after(tight):
    doc = line_document(samples=LONG)
    answers = [tight.post("/v1/jobs", json=doc) for _ in range(4)]
    full = [r for r in answers if r.status_code == 503]
    assert full, [r.status_code for r in answers]
    assert full[0].headers["Retry-After"].isdigit()
    assert_error(full[0], 503, "busy")
    for r in answers:
        if r.status_code == 202:
            tight.delete(f"/v1/jobs/{r.json()['id']}")


def test_the_token_is_required_everywhere_but_health(tight):
    bare = {"Authorization": ""}
    assert tight.get("/v1/health", headers=bare).status_code == 200
    for method, path in [("GET", "/v1/arms"), ("POST", "/v1/ik"), ("GET", "/v1/jobs/" + "0" * 32)]:
        r = tight.request(method, path, headers=bare)
        assert_error(r, 401, "unauthorized")
        assert r.headers["WWW-Authenticate"] == "Bearer"
    wrong = {"Authorization": "Bearer guess"}
    assert_error(tight.get("/v1/arms", headers=wrong), 401, "unauthorized")
    assert tight.get("/v1/arms").status_code == 200


# ---------------------------------------------------------------- schema


def test_openapi_describes_every_endpoint_and_body(client):
    schema = client.get("/openapi.json").json()
    for path in ["/v1/health", "/v1/arms", "/v1/ik", "/v1/arcs", "/v1/resolve", "/v1/jobs"]:
        assert path in schema["paths"]
    assert {"get", "delete"} <= set(schema["paths"]["/v1/jobs/{job_id}"])
    components = schema["components"]["schemas"]
    for name in ["IKRequest", "ArcsRequest", "ProblemSpec", "ResolutionBody", "ErrorBody"]:
        assert name in components
    # What the validators check is published: counts, forms, the version, the limits.
    position = components["PoseSpec"]["properties"]["position"]["anyOf"][0]
    assert (position["minItems"], position["maxItems"]) == (3, 3)
    assert len(components["PoseSpec"]["oneOf"]) == 3
    assert components["ProblemSpec"]["properties"]["schema_version"]["const"] == 1
    assert "csv" not in components["TaskSpec"]["properties"]
    assert components["LineSpec"]["properties"]["samples"]["maximum"] == 3000
    body = schema["paths"]["/v1/resolve"]["post"]["requestBody"]
    assert body["content"]["application/json"]["schema"]["$ref"].endswith("/ProblemSpec")
    assert client.get("/docs").status_code == 200


# ---------------------------------------------------------------- checks before any work


def test_size_estimates_of_via_tasks_need_no_build():
    from resolver.tools.service.limits import over_limits

    via = {
        "points": [{"position": [0, 0, 0]}, {"position": [1, 0, 0]}, {"position": [1, 1, 0]}],
        "speed": 0.1,
        "dt": 0.001,
    }
    # 1 m at 0.1 m/s in 1 ms steps: 10,000 steps per segment, plus the first pose.
    (error,) = over_limits({"task": {"via": via}}, Limits(max_waypoints=20_000))
    assert error == ("task.via", "20001 waypoints exceed this server's limit of 20000")
    assert over_limits({"task": {"via": via}}, Limits(max_waypoints=20_001)) == []
    via["points"][1]["position"] = [1e308, 0, 0]
    assert over_limits({"task": {"via": via}}, Limits())[0][0] == "task.via"


def test_file_names_are_found_anywhere_in_a_request():
    from resolver.tools.service.limits import named_files

    data = {"arm": {"urdf": "/robot.urdf"}, "scene": [{"type": "mesh", "path": "x.stl"}]}
    assert [p for p, _ in named_files(data)] == ["arm.urdf", "scene[0].path"]
    assert named_files({"task": {"line": {"samples": 3}}}) == []


def test_serve_flags_out_of_range_are_refused_by_name(capsys):
    from resolver.tools.cli import main

    assert main(["serve", "--workers", "0"]) == 2
    assert "--workers: expected a positive number, got 0" in capsys.readouterr().err
