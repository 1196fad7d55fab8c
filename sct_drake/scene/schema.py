"""Where a YAML document does not fit a dataclass schema: the field path and what it expected.

Drake's ``yaml_load_typed`` reports a value of the wrong type without the field it sits in
("could not convert string to float: 'fast'"); :func:`first_mismatch` walks the parsed document
against the same dataclasses and names the first field that does not fit, for the one-line error
(``field 'time_step' must be a number, got 'fast'``). It follows the annotations: numbers, strings,
booleans, ``list[...]``, ``dict[str, ...]``, ``X | None``, nested dataclasses and pydrake's bound
structs (``MultibodyPlantConfig``: their ``__fields__``); anything else it
accepts (the typed loader stays the judge). A value passes where the typed loader converts it (a
string that reads as a number, ``1e-3``); one the loader would misread, such as a string where a
list belongs (which it would split into letters), does not.
"""

from __future__ import annotations

import dataclasses
import types
import typing

_NAMES = {float: "a number", int: "an integer", str: "a string", bool: "true or false"}


#: A value shown in a message is cut to this many characters.
_SHOWN_CHARS = 60


def _shown(value) -> str:
    if value is None:
        return "null"
    if isinstance(value, (dict, list)):
        return type(value).__name__
    text = repr(value)
    return text if len(text) <= _SHOWN_CHARS else text[: _SHOWN_CHARS - 3] + "..."


def first_mismatch(schema, value, path: str = "") -> str | None:
    """The first ``field 'path' must be ..., got ...`` of ``value`` against the type ``schema``, or None."""
    origin, args = typing.get_origin(schema), typing.get_args(schema)
    where = f"field '{path}'" if path else "the document"
    if origin in (typing.Union, types.UnionType):
        options = [a for a in args if a is not type(None)]
        if value is None and len(options) < len(args):
            return None
        if len(options) == 1:
            return first_mismatch(options[0], value, path)
        # A tagged union (``!ClassName {...}``): the member the tag names; untagged, the first one.
        tag = getattr(value, "tag", None)
        chosen = next((option for option in options if getattr(option, "__name__", None) == tag), None) if tag else options[0]
        if chosen is None:
            known = ", ".join("!" + getattr(option, "__name__", str(option)) for option in options)
            return f"{where}: unknown type !{tag} (known: {known})"
        return first_mismatch(chosen, value, path)
    children = None  # (type, value, path) of the entries of a mapping or a list
    if dataclasses.is_dataclass(schema):
        if not isinstance(value, dict):
            return f"{where} must be a mapping of its fields, got {_shown(value)}"
        hints = typing.get_type_hints(schema)
        children = [
            (hints[item.name], value[item.name], f"{path}.{item.name}" if path else item.name)
            for item in dataclasses.fields(schema)
            if item.name in value
        ]
    elif hasattr(schema, "__fields__") and isinstance(schema.__fields__, tuple):  # a pydrake struct
        if not isinstance(value, dict):
            return f"{where} must be a mapping of its fields, got {_shown(value)}"
        children = [(item.type, value[item.name], f"{path}.{item.name}" if path else item.name) for item in schema.__fields__ if item.name in value]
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
    if schema in _NAMES:
        ok = _converts(value, schema)
    else:
        return None
    return None if ok else f"{where} must be {_NAMES[schema]}, got {_shown(value)}"


def _converts(value, schema) -> bool:
    """Whether Drake's typed loader takes the plain YAML ``value`` for a field of type ``schema``:
    the same type; an int for a float, an integral float for an int; a string that Python reads as
    the number (PyYAML reads ``1e-3``, without a dot, as a string); ``true``/``false`` as a string."""
    if schema is bool:
        return isinstance(value, bool) or value in ("true", "false")
    if isinstance(value, bool):
        return False
    if schema is str:
        return isinstance(value, str)
    if isinstance(value, str):
        try:
            schema(value)
        except ValueError:
            return False
        return True
    if schema is float:
        return isinstance(value, (int, float))
    return isinstance(value, int) or (isinstance(value, float) and value.is_integer())
