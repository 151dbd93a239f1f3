"""YAML and JSON parsing for problem files: repeated keys refused, YAML 1.2 numbers."""

from __future__ import annotations

import json
import re
from pathlib import Path

import yaml

from ..validate import brief
from .fields import FILE, ProblemError
from .limits import DEFAULT_LIMITS, Limits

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


def parse_yaml(text: str, path: Path, limits: Limits = DEFAULT_LIMITS) -> object:
    """The document in ``text``; its node graph is measured (aliases expanded, nesting depth)
    against ``limits`` before a single value is built from it."""
    loader = None
    try:
        loader = ProblemLoader(text)  # the reader refuses control characters right here
        node = loader.get_single_node()
        if node is None:
            return None
        _check_graph(node, limits, path)
        return loader.construct_document(node)
    except RecursionError:
        raise ProblemError([(FILE, _too_deep(limits))], path) from None
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = " ".join(p for p in (exc.context, exc.problem) if p)
        raise ProblemError([(FILE, f"invalid YAML{where}: {problem}")], path) from None
    except yaml.YAMLError as exc:
        raise ProblemError([(FILE, f"invalid YAML: {brief(str(exc), 200)}")], path) from None
    finally:
        if loader is not None:
            loader.dispose()


def parse_json(text: str, path: Path, limits: Limits = DEFAULT_LIMITS) -> object:
    """The JSON value in ``text``, its size and nesting checked against ``limits``. Integers
    are limited to 4,300 digits (Python's own bound), and NaN or Infinity are refused."""
    try:
        data = json.loads(text, parse_constant=_no_constant)
    except json.JSONDecodeError as exc:
        where = f"line {exc.lineno}, column {exc.colno}"
        raise ProblemError([(FILE, f"invalid JSON at {where}: {exc.msg}")], path) from None
    except RecursionError:
        raise ProblemError([(FILE, _too_deep(limits))], path) from None
    except ValueError as exc:  # an integer past 4,300 digits, or NaN
        raise ProblemError([(FILE, f"invalid JSON: {brief(str(exc), 120)}")], path) from None
    _check_value(data, limits, path)
    return data


def _no_constant(name: str) -> float:
    raise ValueError(f"{name} is not a JSON number")


def _too_deep(limits: Limits) -> str:
    return f"lists and mappings nested more than {limits.depth} deep (Limits.depth)"


def _children(node: yaml.Node) -> list[yaml.Node]:
    if isinstance(node, yaml.MappingNode):
        return [part for pair in node.value for part in pair]
    if isinstance(node, yaml.SequenceNode):
        return list(node.value)
    return []


def _check_graph(root: yaml.Node, limits: Limits, path: Path) -> None:
    """Count the values the node graph stands for with every alias expanded, and its depth,
    in time linear in the distinct nodes (each is measured once, shared ones by reference)."""
    size: dict[int, int] = {}
    depth: dict[int, int] = {}
    open_nodes: set[int] = set()
    stack: list[tuple[yaml.Node, bool]] = [(root, False)]
    while stack:
        node, done = stack.pop()
        key = id(node)
        if done:
            open_nodes.discard(key)
            kids = _children(node)
            size[key] = 1 + sum(size[id(k)] for k in kids)
            depth[key] = 1 + max((depth[id(k)] for k in kids), default=0)
            if size[key] > limits.nodes:
                mark = node.start_mark
                raise ProblemError(
                    [
                        (
                            FILE,
                            f"the value at line {mark.line + 1} expands to more than "
                            f"{limits.nodes:,} values (aliases included; Limits.nodes)",
                        )
                    ],
                    path,
                )
            if depth[key] > limits.depth:
                raise ProblemError([(FILE, _too_deep(limits))], path)
            continue
        if key in size:
            continue
        if key in open_nodes:
            mark = node.start_mark
            raise ProblemError(
                [(FILE, f"a recursive alias at line {mark.line + 1}: a value contains itself")],
                path,
            )
        open_nodes.add(key)
        stack.append((node, True))
        stack.extend((k, False) for k in _children(node) if id(k) not in size)


def _check_value(root: object, limits: Limits, path: Path) -> None:
    """The same bounds on parsed JSON (no sharing there): values counted, depth measured."""
    count = 0
    stack: list[tuple[object, int]] = [(root, 1)]
    while stack:
        value, level = stack.pop()
        count += 1
        if count > limits.nodes:
            raise ProblemError([(FILE, f"more than {limits.nodes:,} values (Limits.nodes)")], path)
        if level > limits.depth:
            raise ProblemError([(FILE, _too_deep(limits))], path)
        if isinstance(value, dict):
            stack.extend((v, level + 1) for kv in value.items() for v in kv)
        elif isinstance(value, list):
            stack.extend((v, level + 1) for v in value)
