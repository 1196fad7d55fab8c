"""sct_drake.scene.yaml_limits: size, nesting depth and value count of a user's YAML, checked without recursion."""

from __future__ import annotations

import sys
import time

import pytest

from sct_drake.errors import SctDrakeError
from sct_drake.scene import yaml_limits
from sct_drake.scene.yaml_limits import MAX_YAML_BYTES, MAX_YAML_DEPTH, MAX_YAML_NODES, UNPARSED, check_yaml_limits, load_plain


def nested_lists(depth: int) -> str:
    """A mapping (level 1) whose value is ``depth - 1`` nested flow lists."""
    return "a: " + "[" * (depth - 1) + "]" * (depth - 1) + "\n"


def nested_maps(depth: int) -> str:
    return "a: " + "{b: " * (depth - 1) + "1" + "}" * (depth - 1) + "\n"


def nested_block(depth: int) -> str:
    return "a:\n" + "".join(" " * (2 * i) + "-\n" for i in range(depth - 1))


@pytest.mark.parametrize("make", [nested_lists, nested_maps, nested_block], ids=["flow lists", "flow maps", "block lists"])
def test_the_depth_cap_takes_64_levels_and_refuses_65(make):
    check_yaml_limits(make(MAX_YAML_DEPTH), source="ok.yaml")
    with pytest.raises(SctDrakeError, match=r"^deep.yaml: line \d+: mappings and lists nested more than 64 levels deep .*MAX_YAML_DEPTH"):
        check_yaml_limits(make(MAX_YAML_DEPTH + 1), source="deep.yaml")


@pytest.mark.parametrize("depth", [1000, 1001, 5000, 100_000])
def test_nesting_beyond_libyamls_own_limit_is_refused_by_the_depth_cap_not_a_recursion_error(depth):
    limit = sys.getrecursionlimit()
    started = time.perf_counter()
    with pytest.raises(SctDrakeError, match="nested more than 64 levels deep"):
        check_yaml_limits(nested_lists(depth), source="deep.yaml")
    assert time.perf_counter() - started < 2.0 and sys.getrecursionlimit() == limit


def test_the_pure_python_parser_finds_the_same_depth_without_recursion(monkeypatch):
    import yaml

    monkeypatch.setattr(yaml_limits, "_loader_base", lambda: yaml.SafeLoader)
    check_yaml_limits(nested_maps(MAX_YAML_DEPTH), source="ok.yaml")
    with pytest.raises(SctDrakeError, match="nested more than 64 levels deep"):
        check_yaml_limits(nested_lists(5000), source="deep.yaml")


def test_an_alias_counts_as_deep_as_the_node_it_names():
    anchor = "_x: &x " + "[" * 40 + "]" * 40 + "\n"  # 41 levels under the root
    check_yaml_limits(anchor + "a: " + "[" * 23 + "*x" + "]" * 23 + "\n", source="ok.yaml")  # 1 + 23 + 40 = 64
    with pytest.raises(SctDrakeError, match="line 2: mappings and lists nested more than 64"):
        check_yaml_limits(anchor + "a: " + "[" * 24 + "*x" + "]" * 24 + "\n", source="deep.yaml")


def test_aliases_are_counted_expanded_against_the_value_cap():
    laughs = "".join(f"_l{k}: &l{k} [" + ", ".join([f"*l{k - 1}" if k else "1"] * 10) + "]\n" for k in range(6))
    assert len(laughs) < 400
    with pytest.raises(SctDrakeError, match=f"more than {MAX_YAML_NODES} values .aliases expanded.*MAX_YAML_NODES"):
        check_yaml_limits(laughs, source="laughs.yaml")
    check_yaml_limits("a: &a [1, 2, 3]\nb: [*a, *a]\n", source="ok.yaml")


def test_the_value_cap_counts_scalars_mappings_and_lists():
    values = MAX_YAML_NODES - 2  # the root mapping, its key, the list: 3 more
    check_yaml_limits("a: [" + ", ".join(["1"] * (values - 1)) + "]\n", source="ok.yaml")
    with pytest.raises(SctDrakeError, match="MAX_YAML_NODES"):
        check_yaml_limits("a: [" + ", ".join(["1"] * values) + "]\n", source="many.yaml")


def test_the_size_cap_is_checked_before_parsing_and_names_the_limit(monkeypatch):
    import yaml

    def no_parse(*args, **kwargs):
        raise AssertionError("parsed")

    monkeypatch.setattr(yaml, "parse", no_parse)
    started = time.perf_counter()
    with pytest.raises(SctDrakeError, match=r"^big.yaml: the YAML document is 5.0 MiB, more than the limit of 256 KiB \(MAX_YAML_BYTES\)"):
        check_yaml_limits("# " + "x" * (5 * 2**20 - 2), source="big.yaml")
    assert time.perf_counter() - started < 0.5
    with pytest.raises(SctDrakeError, match="MAX_YAML_BYTES"):
        check_yaml_limits("#" + "x" * MAX_YAML_BYTES, source="big.yaml")


def test_a_file_is_refused_by_its_size_on_disk_before_it_is_read(tmp_path):
    path = tmp_path / "big.yaml"
    with open(path, "wb") as file:
        file.truncate(2**30)  # a sparse 1 GiB file: reading it would take a while
    started = time.perf_counter()
    with pytest.raises(SctDrakeError, match=f"{path}: the YAML document is 1024.0 MiB"):
        yaml_limits.check_yaml_file_size(path)
    assert time.perf_counter() - started < 0.5
    yaml_limits.check_yaml_file_size(tmp_path / "missing.yaml")  # reading it says why


def test_a_syntax_error_passes_the_limits_for_the_loader_to_report():
    check_yaml_limits("a: [unclosed\n", source="bad.yaml")
    assert load_plain("a: [unclosed\n", source="bad.yaml") is UNPARSED
    assert load_plain("a: !Custom {b: 3}\nc: !Other [1]\n", source="tag.yaml") == {"a": {"b": 3}, "c": [1]}  # a tagged union's value


def test_load_plain_refuses_a_key_given_twice_in_one_mapping_by_its_line():
    assert load_plain("a: 1\nb: {c: 2}\n", source="ok.yaml") == {"a": 1, "b": {"c": 2}}
    with pytest.raises(SctDrakeError, match=r"^twice.yaml: line 4: duplicate key 'c'$"):
        load_plain("a: 1\nb:\n  c: 2\n  c: 3\n", source="twice.yaml")


def test_the_limits_are_far_above_every_shipped_scenario():
    import yaml

    from sct_drake.scene.scenario import DIAGRAMS_DIR

    for path in DIAGRAMS_DIR.glob("*.yaml"):
        text = path.read_text()
        events = list(yaml.parse(text, Loader=yaml.SafeLoader))
        depth = deepest = 0
        for event in events:
            depth += isinstance(event, yaml.CollectionStartEvent) - isinstance(event, yaml.CollectionEndEvent)
            deepest = max(deepest, depth)
        assert len(text.encode()) * 50 < MAX_YAML_BYTES and deepest * 8 < MAX_YAML_DEPTH, path
        assert sum(isinstance(e, (yaml.ScalarEvent, yaml.CollectionStartEvent)) for e in events) * 50 < MAX_YAML_NODES, path
