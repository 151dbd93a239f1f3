"""The JSON schemas of the request bodies, as published in ``/openapi.json``.

pydantic's schema of the problem file's models leaves out what their validators check: item
counts (a position has 3 numbers), which keys go together (a pose is one of three forms, a task
is one kind), the schema version, and this server's limits. This module writes those into the
published schema, so clients and generated tests see the document the server accepts. The
validation itself stays the problem files' (:mod:`resolver.problem`); where a rule cannot be
written in JSON Schema (joint limits in order, unit quaternions) the schema is wider than the
validation, never narrower.
"""

from __future__ import annotations

import copy
from typing import Any

from pydantic.json_schema import GenerateJsonSchema, models_json_schema

import resolver as rs

from ...problem.fields import matrix_rows as _rows
from ...problem.schema import GEOMETRY
from ...problem.schema import config_field as _config
from ...problem.schema import preference_field as _preference
from ...problem.schema import schema_version_field as _schema_version
from .limits import Limits
from .models import ArcsRequest, IKRequest, ProblemBody

REF = "#/components/schemas/{model}"
_SIGN = {"enum": [-1, 1], "type": "integer"}


def _fixed_count(function: Any) -> int | None:
    """The n of a ``resolver.problem.fields.count_field(n)`` validator, or 4 for matrix rows."""
    if function is _rows:
        return 4
    count = getattr(function, "count", None)
    return int(count) if isinstance(count, int) else None


class _Generate(GenerateJsonSchema):
    def function_after_schema(self, schema):
        out = super().function_after_schema(schema)
        n = _fixed_count(schema["function"]["function"])
        if n is not None and out.get("type") == "array":
            out = {**out, "minItems": n, "maxItems": n}
        return out

    def function_before_schema(self, schema):
        function = schema["function"]["function"]
        if function is _schema_version:
            return {"const": 1, "type": "integer"}
        if function is _config:
            signs = {k: _SIGN for k in ("shoulder", "elbow", "wrist")}
            return {
                "anyOf": [
                    {"const": "auto", "type": "string"},
                    {"minimum": 0, "maximum": 7, "type": "integer"},
                    {
                        "type": "object",
                        "properties": signs,
                        "required": list(signs),
                        "additionalProperties": False,
                    },
                ]
            }
        if function is _preference:
            return {
                "anyOf": [
                    {"enum": ["smooth", "elbow_up"], "type": "string"},
                    {
                        "type": "object",
                        "properties": {"target_alpha_deg": {"type": "number"}},
                        "required": ["target_alpha_deg"],
                        "additionalProperties": False,
                    },
                ]
            }
        if getattr(function, "__qualname__", "") == "_joint_values.<locals>.check":
            number = {"type": "number"}
            return {
                "anyOf": [
                    {"type": "array", "items": number, "minItems": 7, "maxItems": 7},
                    {
                        "type": "object",
                        "propertyNames": {"enum": [str(j) for j in range(1, 8)]},
                        "additionalProperties": number,
                    },
                ]
            }
        if getattr(function, "__name__", "") == "_status":
            return {"enum": [s.value for s in rs.Status], "type": "string"}
        return super().function_before_schema(schema)


def _given(key: str) -> dict:
    return {"required": [key], "properties": {key: {"not": {"type": "null"}}}}


def _forms(schema: dict, forms: list[list[str]]) -> None:
    """Exactly one of ``forms`` (lists of keys that go together) is given (not null)."""
    keys = sorted({k for form in forms for k in form})
    schema["oneOf"] = [
        {
            "allOf": [_given(k) for k in form],
            "not": {"anyOf": [_given(k) for k in keys if k not in form]},
        }
        for form in forms
    ]


def _limit(prop: dict, **bounds: int) -> None:
    target = next(s for s in prop.get("anyOf", [prop]) if s.get("type") in ("array", "integer"))
    target.update(bounds)


def _publish(defs: dict[str, Any], limits: Limits) -> None:
    for name in ("PoseSpec", "WaypointSpec"):
        _forms(defs[name], [["matrix"], ["position", "quat", "order"], ["position", "rpy_deg"]])
    task = defs["TaskSpec"]
    task["properties"].pop("csv")  # refused: it reads a file on the server
    defs.pop("CsvSpec", None)
    _forms(task, [[kind] for kind in task["properties"]])
    _forms(defs["LineSpec"], [["speed"], ["duration"]])
    _forms(defs["ViaSpec"], [["samples_per_segment"], ["dt"]])
    arm = defs["ArmSpec"]
    _forms(arm, [["preset"], [*GEOMETRY, "lower_deg", "upper_deg", "velocity_deg_s"]])
    n = limits.max_waypoints
    _limit(task["properties"]["waypoints"], minItems=3, maxItems=n)
    for spec in ("LineSpec", "ArcSpec"):
        _limit(defs[spec]["properties"]["samples"], maximum=n)
    _limit(defs["ViaSpec"]["properties"]["samples_per_segment"], maximum=n)
    _limit(defs["ViaSpec"]["properties"]["points"], maxItems=n)
    _limit(defs["MeshSpec"]["properties"]["faces"], maxItems=limits.max_triangles)
    _limit(defs["MeshSpec"]["properties"]["vertices"], minItems=1)
    for model in ("ProblemSpec", "ArcsRequest"):
        _limit(defs[model]["properties"]["scene"], maxItems=limits.max_obstacles)


def request_schemas(limits: Limits) -> dict[str, Any]:
    """The component schemas of ``IKRequest``, ``ArcsRequest`` and ``ProblemSpec`` and every
    model they use, by name, with the references of an OpenAPI document."""
    models = [(m, "validation") for m in (IKRequest, ArcsRequest, ProblemBody)]
    _, top = models_json_schema(models, ref_template=REF, schema_generator=_Generate)
    defs = copy.deepcopy(top["$defs"])
    _publish(defs, limits)
    return defs
