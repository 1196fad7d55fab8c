"""Limits on a user's YAML document (a scenario, a task template), checked before it is loaded.

A document longer than :data:`MAX_YAML_BYTES`, nested deeper than :data:`MAX_YAML_DEPTH` or with more
than :data:`MAX_YAML_NODES` values (aliases expanded) is refused with a one-line error naming the
limit, measured in one non-recursive pass over the parser's events. :func:`load_plain` loads a
document and refuses a key given twice. Why these limits: docs/design-notes.md.
"""

from __future__ import annotations

import os

from sct_drake.errors import SctDrakeError

#: Largest YAML document accepted (bytes).
MAX_YAML_BYTES = 256 * 1024
#: Deepest nesting of mappings and lists accepted (the document's top-level mapping is level 1).
MAX_YAML_DEPTH = 64
#: Most values (scalars, mappings and lists, aliases expanded) in one document.
MAX_YAML_NODES = 20_000


def _yaml_module():
    import yaml

    return yaml


def _loader_base():
    """libyaml's SafeLoader when PyYAML was built with it (some 10 times faster), else PyYAML's own."""
    yaml = _yaml_module()
    return getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def _size_text(size: int) -> str:
    return f"{size / 1024 / 1024:.1f} MiB" if size >= 1024 * 1024 else f"{size / 1024:.0f} KiB" if size >= 1024 else f"{size} bytes"


def check_yaml_size(size: int, *, source: str, error: type[Exception] = SctDrakeError) -> None:
    """``error`` naming :data:`MAX_YAML_BYTES` when a document of ``size`` bytes is too long."""
    if size > MAX_YAML_BYTES:
        raise error(f"{source}: the YAML document is {_size_text(size)}, more than the limit of {_size_text(MAX_YAML_BYTES)} (MAX_YAML_BYTES)")


def check_yaml_file_size(path: str | os.PathLike, *, error: type[Exception] = SctDrakeError) -> None:
    """:func:`check_yaml_size` of a file, by its size on disk (nothing is read); a file that
    cannot be examined passes (reading it reports why)."""
    try:
        size = os.stat(path).st_size
    except OSError:
        return
    check_yaml_size(size, source=str(path), error=error)


def check_yaml_limits(data: str, *, source: str, error: type[Exception] = SctDrakeError) -> None:
    """``error`` naming the limit when ``data`` is longer than :data:`MAX_YAML_BYTES`, nested
    deeper than :data:`MAX_YAML_DEPTH` or holds more than :data:`MAX_YAML_NODES` values."""
    yaml = _yaml_module()
    check_yaml_size(len(data.encode("utf-8", errors="replace")), source=source, error=error)
    # Per open collection: [its anchor, the node count before it, the height of its tallest child].
    stack: list[list] = []
    anchors: dict[str, tuple[int, int]] = {}  # anchor -> (nodes, height) of the node it names
    nodes = 0

    def refuse_depth(mark) -> None:
        raise error(
            f"{source}: line {mark.line + 1}: mappings and lists nested more than {MAX_YAML_DEPTH} "
            f"levels deep (the limit of a YAML document, MAX_YAML_DEPTH)"
        )

    def child(height: int) -> None:
        if stack:
            stack[-1][2] = max(stack[-1][2], height)

    try:
        for event in yaml.parse(data, Loader=_loader_base()):
            if isinstance(event, yaml.ScalarEvent):
                nodes += 1
                if event.anchor:
                    anchors[event.anchor] = (1, 0)
                child(0)
            elif isinstance(event, (yaml.SequenceStartEvent, yaml.MappingStartEvent)):
                stack.append([event.anchor, nodes, 0])
                nodes += 1
                if len(stack) > MAX_YAML_DEPTH:
                    refuse_depth(event.start_mark)
            elif isinstance(event, (yaml.SequenceEndEvent, yaml.MappingEndEvent)):
                anchor, before, tallest = stack.pop()
                if anchor:
                    anchors[anchor] = (nodes - before, tallest + 1)
                child(tallest + 1)
            elif isinstance(event, yaml.AliasEvent):
                count, height = anchors.get(event.anchor, (1, 0))  # an unknown alias: the loader says so
                nodes += count
                if len(stack) + height > MAX_YAML_DEPTH:
                    refuse_depth(event.start_mark)
                child(height)
            else:
                continue
            if nodes > MAX_YAML_NODES:
                raise error(
                    f"{source}: line {event.start_mark.line + 1}: more than {MAX_YAML_NODES} values "
                    f"(aliases expanded; the limit of a YAML document, MAX_YAML_NODES)"
                )
    except yaml.YAMLError as problem:
        # libyaml's scanner looks ahead and stops at its own nesting limit (1000) before the
        # events of the first levels arrive; anything else is a syntax error that the loader reports
        if "nesting depth" in str(getattr(problem, "problem", "")) and getattr(problem, "problem_mark", None) is not None:
            refuse_depth(problem.problem_mark)


class _Unparsed:
    """What :func:`load_plain` returns for a document that does not parse."""


UNPARSED = _Unparsed()


class TaggedMapping(dict):
    """A mapping that was tagged ``!tag`` in the YAML (the member of a tagged union it names)."""

    def __init__(self, items, *, tag: str):
        super().__init__(items)
        self.tag = tag


def load_plain(data: str, *, source: str, error: type[Exception] = SctDrakeError):
    """The plain data of ``data`` (dicts, lists, scalars; a local tag such as ``!RecordedJoystick``
    dropped, its value kept), or :data:`UNPARSED` when it does not parse; ``error`` naming the line of the
    first key given twice in one mapping (YAML would keep the last silently). Call it after
    :func:`check_yaml_limits`: building the data recurses as deep as the document."""
    yaml = _yaml_module()
    base = _loader_base()

    class _Loader(base):
        pass

    def construct_mapping(loader, node, deep=False):
        seen = set()
        for key_node, _ in node.value:
            key = loader.construct_object(key_node, deep=deep)
            try:
                duplicate = key in seen
                seen.add(key)
            except TypeError:  # an unhashable key: the loader refuses it
                continue
            if duplicate:
                raise error(f"{source}: line {key_node.start_mark.line + 1}: duplicate key '{key}'")
        return yaml.SafeLoader.construct_mapping(loader, node, deep=deep)

    _Loader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, construct_mapping)

    def construct_tagged(loader, suffix, node):  # a tagged union's ``!ClassName {...}``: its plain data
        if isinstance(node, yaml.MappingNode):
            return TaggedMapping(construct_mapping(loader, node, deep=True), tag=suffix)
        if isinstance(node, yaml.SequenceNode):
            return loader.construct_sequence(node, deep=True)
        return loader.construct_scalar(node)

    _Loader.add_multi_constructor("!", construct_tagged)
    try:
        return yaml.load(data, Loader=_Loader)
    except yaml.YAMLError:
        return UNPARSED
