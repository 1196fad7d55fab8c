"""Where the planner's time goes: seconds spent in each kind of work.

A :class:`PhaseTimes` lives on each :class:`~sct_drake.planning.connect.Connector` and only grows; a
step takes a :meth:`PhaseTimes.snapshot` when it starts and reports :meth:`PhaseTimes.since` when it
ends. The phases are exclusive: ``ik``, ``collision``, ``rollout``, ``map`` and ``other``
(what each counts: docs/design-notes.md).
"""

from __future__ import annotations

PHASES = ("ik", "collision", "rollout", "map")


class PhaseTimes:
    """Accumulated seconds per phase (attributes ``ik``, ``collision``, ``rollout``, ``map``)."""

    __slots__ = PHASES

    def __init__(self):
        for name in PHASES:
            setattr(self, name, 0.0)

    def snapshot(self) -> tuple[float, ...]:
        """The accumulated seconds now, to hand to :meth:`since`."""
        return tuple(getattr(self, name) for name in PHASES)

    def since(self, snapshot: tuple[float, ...], total_s: float) -> dict[str, float]:
        """The seconds per phase since ``snapshot``, and ``other``: ``total_s`` less their sum (at
        least 0)."""
        spent = {name: getattr(self, name) - before for name, before in zip(PHASES, snapshot)}
        spent["other"] = max(total_s - sum(spent.values()), 0.0)
        return spent


def add_phases(*parts: dict | None) -> dict[str, float]:
    """The phase seconds of several steps added (None and empty parts skipped)."""
    total: dict[str, float] = {}
    for part in parts:
        for name, seconds in (part or {}).items():
            total[name] = total.get(name, 0.0) + seconds
    return total
