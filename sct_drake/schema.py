"""Where a YAML document does not fit a dataclass schema: the field path and what it expected.

Drake's ``yaml_load_typed`` reports a value of the wrong type without the field it sits in
("could not convert string to float: 'fast'"); :func:`first_mismatch` walks the parsed document
against the same dataclasses and names the first field that does not fit, for the one-line error
(``field 'time_step' must be a number, got 'fast'``). It follows the annotations: numbers, strings,
booleans, ``list[...]``, ``dict[str, ...]``, ``X | None`` and nested dataclasses; anything else it
accepts (the typed loader stays the judge).
"""

from __future__ import annotations

import dataclasses
import types
import typing

_NAMES = {float: "a number", int: "an integer", str: "a string", bool: "true or false"}


def _shown(value) -> str:
    return "null" if value is None else repr(value) if not isinstance(value, (dict, list)) else type(value).__name__


def first_mismatch(schema, value, path: str = "") -> str | None:
    """The first ``field 'path' must be ..., got ...`` of ``value`` against the type ``schema``, or None."""
    origin, args = typing.get_origin(schema), typing.get_args(schema)
    where = f"field '{path}'" if path else "the document"
    if origin in (typing.Union, types.UnionType):
        options = [a for a in args if a is not type(None)]
        if value is None and len(options) < len(args):
            return None
        return first_mismatch(options[0], value, path) if len(options) == 1 else None
    children = None  # (type, value, path) of the entries of a mapping or a list
    if dataclasses.is_dataclass(schema):
        if not isinstance(value, dict):
            return f"{where} must be a mapping of its fields, got {_shown(value)}"
        hints = typing.get_type_hints(schema)
        children = [(hints[item.name], value[item.name], f"{path}.{item.name}" if path else item.name)
                    for item in dataclasses.fields(schema) if item.name in value]
    elif origin is list:
        if not isinstance(value, list):
            return f"{where} must be a list, got {_shown(value)}"
        children = [(args[0], entry, f"{path}[{index}]") for index, entry in enumerate(value)] if args else []
    elif origin is dict:
        if not isinstance(value, dict):
            return f"{where} must be a mapping, got {_shown(value)}"
        children = [(args[1], entry, f"{path}.{key}") for key, entry in value.items()] if len(args) == 2 else []
    if children is not None:
        return next((found for found in (first_mismatch(*child) for child in children) if found), None)
    if schema is float:
        ok = isinstance(value, (int, float)) and not isinstance(value, bool)
    elif schema is int:
        ok = isinstance(value, int) and not isinstance(value, bool)
    elif schema in (str, bool):
        ok = isinstance(value, schema)
    else:
        return None
    return None if ok else f"{where} must be {_NAMES[schema]}, got {_shown(value)}"
