"""sct_drake.schema: the field path of a YAML value that does not fit its dataclass."""

from __future__ import annotations

from dataclasses import dataclass, field

from sct_drake.schema import first_mismatch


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
