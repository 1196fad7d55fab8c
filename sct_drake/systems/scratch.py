"""Scratch objects (a plant context for forward kinematics, a query context) kept per Context of
a system, in a cache entry that nothing invalidates: Drake's place for a system's working memory,
so that two Contexts of one system (two simulators, a cloned context) never share it."""

from __future__ import annotations

from collections.abc import Callable

from pydrake.common.value import AbstractValue
from pydrake.systems.framework import Context, LeafSystem, ValueProducer


class _Scratch:
    """Holds one scratch object; a copied Context gets a new one (``make()``), not a shared one."""

    def __init__(self, make: Callable[[], object]):
        self.make = make
        self.value = make()

    def __deepcopy__(self, memo) -> "_Scratch":
        return _Scratch(self.make)


def declare_scratch(system: LeafSystem, description: str, make: Callable[[], object]) -> Callable[[Context], object]:
    """Declares a cache entry of ``system`` holding ``make()`` per Context; returns ``get(context)``
    (``context``: the system's own), which gives that Context's object to work in."""
    entry = system.DeclareCacheEntry(
        description, ValueProducer(allocate=lambda: AbstractValue.Make(_Scratch(make)), calc=lambda context, value: None), {system.nothing_ticket()}
    )
    return lambda context: entry.get_mutable_cache_entry_value(context).GetMutableValueOrThrow().value
