"""YAML and JSON parsing for problem files: repeated keys refused, YAML 1.2 numbers."""

from __future__ import annotations

import json
import re
from pathlib import Path

import yaml

from .fields import FILE, ProblemError

# ---------------------------------------------------------------- YAML and JSON


class ProblemLoader(yaml.SafeLoader):
    """PyYAML's safe loader, rejecting repeated keys and reading ``1e-3`` as a number (YAML 1.2;
    PyYAML alone reads it as text)."""


def _mapping(loader: ProblemLoader, node: yaml.MappingNode, deep: bool = False) -> dict:
    loader.flatten_mapping(node)
    seen: dict[object, yaml.Mark] = {}
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=deep)
        try:
            first = seen.get(key)
        except TypeError:
            continue  # unhashable: construct_mapping reports it
        if first is not None:
            # Marks, not line numbers: a flow mapping repeats a key on one line.
            where = f"line {first.line + 1}, column {first.column + 1}"
            raise yaml.constructor.ConstructorError(
                None, None, f"repeated key {key!r} (first at {where})", key_node.start_mark
            )
        seen[key] = key_node.start_mark
    return loader.construct_mapping(node, deep=deep)


ProblemLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _mapping)
ProblemLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?[0-9][0-9_]*(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"),
)


def parse_yaml(text: str, path: Path) -> object:
    try:
        return yaml.load(text, Loader=ProblemLoader)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = " ".join(p for p in (exc.context, exc.problem) if p)
        raise ProblemError([(FILE, f"invalid YAML{where}: {problem}")], path) from None
    except yaml.YAMLError as exc:
        raise ProblemError([(FILE, f"invalid YAML: {exc}")], path) from None


def parse_json(text: str, path: Path) -> object:
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        where = f"line {exc.lineno}, column {exc.colno}"
        raise ProblemError([(FILE, f"invalid JSON at {where}: {exc.msg}")], path) from None
