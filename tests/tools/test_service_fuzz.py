"""Property-based fuzzing of the whole API from its own OpenAPI schema (schemathesis): valid and
invalid bodies, parameters and methods against a live `resolver serve`; no response may be a
5xx other than the documented 503 and 504, and every response must match the schema."""

from __future__ import annotations

import collections

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from service_helpers import Server

# A live server per test module: the quick loop keeps the in-process service tests
# (test_service.py) and leaves these to the whole suite.
pytestmark = pytest.mark.slow

schemathesis = pytest.importorskip("schemathesis")
pytest.importorskip("uvicorn")
from schemathesis.checks import (  # noqa: E402
    content_type_conformance,
    not_a_server_error,
    response_schema_conformance,
    status_code_conformance,
)

EXAMPLES = 30
"""Examples per operation; the seed is fixed (derandomize), so runs are repeatable."""


@pytest.fixture(scope="module")
def api_schema(tmp_path_factory):
    # Small limits keep generated problems quick to solve; the limits themselves are fuzzed.
    args = ["--workers", "2", "--max-waypoints", "60", "--max-obstacles", "4"]
    args += ["--max-triangles", "40", "--time-limit", "5", "--max-body-mb", "1"]
    with Server(tmp_path_factory.mktemp("fuzz"), *args) as server:
        yield schemathesis.openapi.from_url(server.url + "/openapi.json")


OPERATIONS = [
    "GET /v1/health",
    "GET /v1/arms",
    "POST /v1/ik",
    "POST /v1/arcs",
    "POST /v1/resolve",
    "POST /v1/jobs",
    "GET /v1/jobs/{job_id}",
    "DELETE /v1/jobs/{job_id}",
]


def test_the_schema_lists_exactly_these_operations(api_schema):
    labels = {op.ok().label for op in api_schema.get_all_operations()}
    assert labels == set(OPERATIONS)


# schemathesis' own pytest plugin (from_fixture) does not run under this pytest, so each
# operation's strategies are driven by hypothesis directly.
# Operations without parameters or body have no invalid requests to generate.
CASES = [
    (label, mode)
    for label in OPERATIONS
    for mode in schemathesis.GenerationMode
    if label.startswith(("POST", "DELETE")) or "{" in label or mode.value == "positive"
]


@pytest.mark.parametrize(("label", "mode"), CASES, ids=[f"{lb}-{m.value}" for lb, m in CASES])
def test_no_server_errors_and_responses_match_the_schema(api_schema, label, mode):
    operation = api_schema.find_operation_by_label(label)
    seen: list[int] = []

    @given(case=operation.as_strategy(generation_mode=mode))
    @settings(
        max_examples=EXAMPLES,
        deadline=None,
        derandomize=True,
        database=None,
        suppress_health_check=list(HealthCheck),
    )
    def check(case) -> None:
        response = case.call(timeout=60)
        seen.append(response.status_code)
        # 503 (queue full) and 504 (time limit) are documented answers, not failures.
        checks = [content_type_conformance, response_schema_conformance, status_code_conformance]
        if response.status_code not in (503, 504):
            checks.append(not_a_server_error)
        case.validate_response(response, checks=checks)
        assert response.status_code < 500 or response.status_code in (503, 504)

    check()
    assert seen  # the strategy produced requests
    print(label, mode.value, dict(collections.Counter(seen)))


def _pose(position, rpy):
    return {"position": list(position), "rpy_deg": list(rpy)}


coordinate = st.floats(-0.6, 0.6, allow_nan=False)
height = st.floats(0.15, 0.9, allow_nan=False)
angle = st.floats(-180, 180, allow_nan=False)
lines = st.builds(
    lambda a, b, ra, rb, n, v: {
        "schema_version": 1,
        "name": "fuzzed_line",
        "description": "A line between two random poses.",
        "arm": {"preset": "iiwa14"},
        "task": {
            "line": {
                "start": _pose(a, ra),
                "end": _pose(b, rb),
                "duration": v,
                "samples": n,
            }
        },
    },
    st.tuples(coordinate, coordinate, height),
    st.tuples(coordinate, coordinate, height),
    st.tuples(angle, angle, angle),
    st.tuples(angle, angle, angle),
    st.integers(3, 40),
    st.floats(0.5, 20.0),
)


def test_valid_problems_get_a_resolution_that_matches_the_schema(api_schema):
    """Schema-driven bodies are mostly invalid (their rules are not all expressible in JSON
    Schema); valid ones come from this strategy: random lines, reachable or not."""
    operation = api_schema.find_operation_by_label("POST /v1/resolve")
    statuses: collections.Counter = collections.Counter()

    @given(doc=lines)
    @settings(max_examples=EXAMPLES, deadline=None, derandomize=True, database=None)
    def check(doc) -> None:
        case = operation.Case(body=doc, media_type="application/json")
        response = case.call(timeout=60)
        statuses[response.status_code] += 1
        checks = [content_type_conformance, response_schema_conformance, status_code_conformance]
        case.validate_response(response, checks=[*checks, not_a_server_error])
        assert response.status_code in (200, 504)  # valid documents: an answer or the limit
        if response.status_code == 200:
            statuses[response.json()["status"]] += 1

    check()
    print(dict(statuses))
    assert statuses[200] > 0
