"""declare_scratch: a scratch object per Context of a system, in a cache entry."""

from pydrake.systems.framework import LeafSystem

from sct_drake.systems.scratch import declare_scratch


class Counter:
    made = 0

    def __init__(self):
        Counter.made += 1
        self.uses = 0


class Holder(LeafSystem):
    def __init__(self):
        super().__init__()
        self.scratch = declare_scratch(self, "a counter", Counter)


def test_each_context_has_its_own_scratch_and_keeps_it():
    system = Holder()
    first, second = system.CreateDefaultContext(), system.CreateDefaultContext()
    assert system.scratch(first) is system.scratch(first)
    assert system.scratch(first) is not system.scratch(second)
    system.scratch(first).uses += 1
    assert system.scratch(first).uses == 1 and system.scratch(second).uses == 0


def test_a_cloned_context_gets_a_new_scratch_not_the_original():
    system = Holder()
    context = system.CreateDefaultContext()
    system.scratch(context).uses = 5
    clone = context.Clone()
    assert system.scratch(clone) is not system.scratch(context)
    assert system.scratch(clone).uses == 0 and system.scratch(context).uses == 5
