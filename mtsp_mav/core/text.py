"""Operator documents parsed as JSON or YAML, every way of being bad one line.

Every file the tools read (scenarios, plan JSON, `.plan` missions, journals, mock configs) is
parsed here (and read by `adapters.files.read_text`), so a document that nests deeper than any
real one (`[` x 100000, which would blow Python's recursion limit) is refused with one line
naming the file and the problem instead of a traceback.
"""
from __future__ import annotations

import json
import re
from typing import Any, Callable

import yaml

from .errors import InputError

MAX_DEPTH = 64      # nesting levels: a scenario or a mission file needs fewer than 10


class _Loader(yaml.SafeLoader):
    """PyYAML's safe loader reading scientific notation as YAML 1.2 and JSON do.

    PyYAML implements YAML 1.1, whose floats need a dot and a signed exponent, so `1e3`,
    `3.5e1` and `2E-3` were strings, and a scenario that gave a speed as `1e1` was refused as
    "not a valid number" (yaml/pyyaml#173). Forms YAML 1.1 already reads resolve as before."""


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$"),
    list("-+0123456789."))


class InputFileError(InputError, ValueError):
    """A file that cannot be used: the message is one line naming the file and the problem."""


def _unique_pairs(source: str) -> Callable[[list[tuple[str, Any]]], dict[str, Any]]:
    """json.loads' object hook for `source`: a JSON object whose keys are all distinct (json.loads
    alone keeps the last of two silently)."""
    def pairs(items: list[tuple[str, Any]]) -> dict[str, Any]:
        doc: dict[str, Any] = {}
        for key, value in items:
            if key in doc:
                raise InputFileError(f"{source}: key {key!r} given twice in one object (the first would be "
                                     f"ignored)")
            doc[key] = value
        return doc
    return pairs


def parse_json(text: str, source: str) -> Any:
    """A JSON document, refused when invalid, with a key twice in one object, or nested deeper than
    MAX_DEPTH."""
    try:
        doc = json.loads(text, object_pairs_hook=_unique_pairs(source))
    except json.JSONDecodeError as exc:
        raise InputFileError(f"{source}: not valid JSON: {exc.msg} (line {exc.lineno})") from None
    except RecursionError:
        raise _too_deep(source) from None
    return check_depth(doc, source)


def _check_unique_keys(root: yaml.Node, source: str) -> None:
    """Refuse a mapping that gives one key twice: PyYAML keeps the last silently, so a second
    `targets:` dropped the first list. Keys brought in by a merge (`<<: *defaults`) may be given
    again, as YAML means them to be overridden."""
    seen_nodes: set[int] = set()
    stack = [root]
    while stack:
        node = stack.pop()
        if id(node) in seen_nodes:
            continue
        seen_nodes.add(id(node))
        if isinstance(node, yaml.MappingNode):
            keys: dict[tuple[str, str], yaml.Node] = {}
            for key, value in node.value:
                if isinstance(key, yaml.ScalarNode) and key.tag != "tag:yaml.org,2002:merge":
                    if (key.tag, key.value) in keys:
                        raise InputFileError(f"{source}: line {key.start_mark.line + 1}: key {key.value!r} given "
                                             f"twice in one mapping (first on line "
                                             f"{keys[key.tag, key.value].start_mark.line + 1})")
                    keys[key.tag, key.value] = key
                stack.extend((key, value))
        elif isinstance(node, yaml.SequenceNode):
            stack.extend(node.value)


def parse_yaml(text: str, source: str) -> Any:
    """A YAML document (safe loader, scientific notation as in YAML 1.2), refused when invalid, with a
    key twice in one mapping, or nested deeper than MAX_DEPTH."""
    try:
        loader = _Loader(text)
        try:
            node = loader.get_single_node()
            if node is not None:
                _check_unique_keys(node, source)
            doc = loader.construct_document(node) if node is not None else None
        finally:
            loader.dispose()
    except yaml.YAMLError as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise InputFileError(f"{source}: not valid YAML: {first}") from None
    except RecursionError:
        raise _too_deep(source) from None
    return check_depth(doc, source)


def _containers(node: Any) -> list[Any]:
    children = node.values() if isinstance(node, dict) else node if isinstance(node, list) else ()
    return [c for c in children if isinstance(c, (dict, list))]


def check_depth(doc: Any, source: str) -> Any:
    """`doc` itself when no list or mapping in it is nested deeper than MAX_DEPTH (iterative walk).

    A YAML alias is the anchored object itself, not a copy, so each list or mapping is measured once
    (its height: the longest chain of containers below it). Walking every path instead took forever on
    a "billion laughs" file (nine lists of ten aliases of the one before: 1e9 paths in a few hundred
    bytes). A document that contains itself (`&a [*a]`) is infinitely deep."""
    height: dict[int, int] = {}
    on_path: set[int] = set()
    stack: list[tuple[Any, bool]] = [(doc, False)]
    while stack:
        node, children_done = stack.pop()
        key = id(node)
        if children_done:
            on_path.discard(key)
            height[key] = 1 + max((height[id(c)] for c in _containers(node)), default=0)
            if height[key] > MAX_DEPTH:
                raise _too_deep(source)
        elif key in on_path:
            raise _too_deep(source)
        elif key not in height:
            on_path.add(key)
            stack.append((node, True))
            stack.extend((c, False) for c in _containers(node) if id(c) not in height)
    return doc


def _too_deep(source: str) -> InputFileError:
    return InputFileError(f"{source}: nested deeper than {MAX_DEPTH} levels; not a document this tool reads")
