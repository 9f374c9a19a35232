"""Operator documents parsed as JSON or YAML, every way of being bad one line.

Every file the tools read (scenarios, plan JSON, `.plan` missions, journals, mock configs) is
parsed here (and read by `adapters.files.read_text`), so a document that nests deeper than any
real one (`[` x 100000, which would blow Python's recursion limit) is refused with one line
naming the file and the problem instead of a traceback.
"""
from __future__ import annotations

import json
import re
from typing import Any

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


def parse_json(text: str, source: str) -> Any:
    """A JSON document, refused when invalid or nested deeper than MAX_DEPTH."""
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputFileError(f"{source}: not valid JSON: {exc.msg} (line {exc.lineno})") from None
    except RecursionError:
        raise _too_deep(source) from None
    return check_depth(doc, source)


def parse_yaml(text: str, source: str) -> Any:
    """A YAML document (safe loader, scientific notation as in YAML 1.2), refused when invalid or
    nested deeper than MAX_DEPTH."""
    try:
        doc = yaml.load(text, Loader=_Loader)
    except yaml.YAMLError as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise InputFileError(f"{source}: not valid YAML: {first}") from None
    except RecursionError:
        raise _too_deep(source) from None
    return check_depth(doc, source)


def check_depth(doc: Any, source: str) -> Any:
    """`doc` itself when no list or mapping in it is nested deeper than MAX_DEPTH (iterative walk)."""
    stack: list[tuple[Any, int]] = [(doc, 1)]
    while stack:
        node, depth = stack.pop()
        children = node.values() if isinstance(node, dict) else node if isinstance(node, list) else ()
        for child in children:
            if isinstance(child, (dict, list)):
                if depth + 1 > MAX_DEPTH:
                    raise _too_deep(source)
                stack.append((child, depth + 1))
    return doc


def _too_deep(source: str) -> InputFileError:
    return InputFileError(f"{source}: nested deeper than {MAX_DEPTH} levels; not a document this tool reads")
