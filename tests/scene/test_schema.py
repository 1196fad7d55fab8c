"""sct_drake.scene.schema: the field path of a YAML value that does not fit its dataclass."""

from __future__ import annotations

import dataclasses
import re
import types
import typing
from dataclasses import dataclass, field

import pytest

from sct_drake.scene.schema import first_mismatch


@dataclass
class Inner:
    xyz: list[float] = field(default_factory=list)
    name: str = ""


@dataclass
class Outer:
    inner: Inner = field(default_factory=Inner)
    items: list[Inner] = field(default_factory=list)
    table: dict[str, float] = field(default_factory=dict)
    count: int = 0
    flag: bool = False
    maybe: Inner | None = None


def test_a_document_that_fits_has_no_mismatch_and_integers_are_numbers():
    document = {"inner": {"xyz": [1, 2.5, -3], "name": "a"}, "items": [{"xyz": []}], "table": {"k": 1}, "count": 3, "flag": True, "maybe": None}
    assert first_mismatch(Outer, document) is None
    assert first_mismatch(Outer, {"maybe": {"name": "b"}}) is None


def test_the_first_mismatch_is_named_by_its_path():
    assert first_mismatch(Outer, {"inner": {"xyz": [1, "x"]}}) == "field 'inner.xyz[1]' must be a number, got 'x'"
    assert first_mismatch(Outer, {"items": [{}, {"name": 4}]}) == "field 'items[1].name' must be a string, got 4"
    assert first_mismatch(Outer, {"table": {"k": "v"}}) == "field 'table.k' must be a number, got 'v'"
    assert first_mismatch(Outer, {"count": 1.5}) == "field 'count' must be an integer, got 1.5"
    assert first_mismatch(Outer, {"flag": 1}) == "field 'flag' must be true or false, got 1"
    assert first_mismatch(Outer, {"maybe": 3}) == "field 'maybe' must be a mapping of its fields, got 3"
    assert first_mismatch(Outer, {"items": None}) == "field 'items' must be a list, got null"
    assert first_mismatch(Outer, [1]) == "the document must be a mapping of its fields, got list"


def test_a_boolean_is_not_a_number():
    assert first_mismatch(Outer, {"inner": {"xyz": [True]}}) == "field 'inner.xyz[0]' must be a number, got True"


def test_a_string_that_reads_as_a_number_passes_as_the_typed_loader_takes_it():
    # PyYAML reads 1e-3 (no dot) as a string; Drake's loader converts it with float()
    assert first_mismatch(Outer, {"inner": {"xyz": ["1e-3", "2", "-inf"]}, "count": "7", "flag": "true"}) is None
    assert first_mismatch(Outer, {"count": 2.0}) is None  # an integral float is an integer
    assert first_mismatch(Outer, {"count": "2.5"}) == "field 'count' must be an integer, got '2.5'"
    assert first_mismatch(Outer, {"flag": "yes"}) == "field 'flag' must be true or false, got 'yes'"
    assert first_mismatch(Outer, {"inner": {"name": 3}}) == "field 'inner.name' must be a string, got 3"


def test_a_long_value_is_cut_short_in_the_message():
    message = first_mismatch(Outer, {"items": "x" * 10_000})
    assert message.startswith("field 'items' must be a list, got 'xxx") and message.endswith("...") and len(message) < 120


def _container_fields(schema, path=""):
    """(path, 'list' or 'dict') of every list and dict field under a dataclass schema; a list of
    dataclasses is entered at its first element."""

    for item in dataclasses.fields(schema):
        kind = typing.get_type_hints(schema)[item.name]
        if typing.get_origin(kind) in (typing.Union, types.UnionType):  # X | None: X
            kind = next(a for a in typing.get_args(kind) if a is not type(None))
        where = f"{path}.{item.name}" if path else item.name
        origin = typing.get_origin(kind)
        if origin is list:
            yield where, "list"
            (element,) = typing.get_args(kind)
            if dataclasses.is_dataclass(element):
                yield from _container_fields(element, f"{where}[0]")
            elif typing.get_origin(element) is list:
                yield f"{where}[0]", "list"
        elif origin is dict:
            yield where, "dict"
        elif dataclasses.is_dataclass(kind):
            yield from _container_fields(kind, where)


def _document_with(path: str, value):
    """The smallest document that puts ``value`` at ``path`` (``a.b[0].c``)."""
    parts = re.findall(r"[^.\[\]]+|\[\d+\]", path)

    def build(index: int):
        if index == len(parts):
            return value
        return [build(index + 1)] if parts[index].startswith("[") else {parts[index]: build(index + 1)}

    return build(0)


def test_every_list_field_of_the_scenario_schema_given_a_scalar_names_the_field():
    from sct_drake.scene.scenario import Scenario

    fields = list(_container_fields(Scenario))
    lists = [path for path, kind in fields if kind == "list"]
    assert {
        "robot.arm_joints",
        "robot.hand_joints",
        "robot.start_configuration",
        "objects",
        "objects[0].pose.xyz",
        "robot.collision_filters[0]",
        "obstacles[0].waypoints",
        "obstacles[0].waypoints[0].rpy_deg",
    } <= set(lists)
    for path in lists:
        assert first_mismatch(Scenario, _document_with(path, "some_string")) == f"field '{path}' must be a list, got 'some_string'", path
        assert first_mismatch(Scenario, _document_with(path, 3)) == f"field '{path}' must be a list, got 3", path
    for path in (path for path, kind in fields if kind == "dict"):
        assert first_mismatch(Scenario, _document_with(path, "x")) == f"field '{path}' must be a mapping, got 'x'", path


def test_a_scalar_for_a_list_field_of_a_real_scenario_is_refused_naming_it_not_split_into_letters():
    import yaml

    from sct_drake.scene.scenario import DIAGRAMS_DIR, Scenario, ScenarioError, load_scenario_from_string

    base = yaml.safe_load((DIAGRAMS_DIR / "mug_table.yaml").read_text())
    paths = [
        path
        for path, kind in _container_fields(Scenario)  # the fields mug_table holds or could hold at once
        if kind == "list" and ("[0]" not in path or path.startswith("objects[0].")) and not path.startswith("control.")
    ]
    assert len(paths) >= 15
    for path in paths:
        document = yaml.safe_load(yaml.safe_dump(base))
        node, parts = document, path.replace("[0]", ".1").split(".")  # objects[1]: the mug
        for part in parts[:-1]:
            node = node[int(part)] if part.isdigit() else node.setdefault(part, {})
        if isinstance(node, list):
            node[int(parts[-1])] = "some_string"
        else:
            node[parts[-1]] = "some_string"
        with pytest.raises(ScenarioError, match=rf"^m.yaml: field '{re.escape(path.replace('[0]', '[1]'))}' must be a list, got 'some_string'$"):
            load_scenario_from_string(yaml.safe_dump(document), source="m.yaml")
