"""What the runtime systems need of a planner: the :class:`Planner` protocol.

The state machine and the Automaton depend on this protocol, not on the planning package; the
diagram builder (``sct_drake.station.diagram``) hands them ``sct_drake.planning.PlanningSubsystem``, which
satisfies it. A planner works on a model of its own: it never touches the simulation's context,
and it is given configurations by value.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Protocol, runtime_checkable

import numpy as np

from sct_drake.scene.tasks import Task


@runtime_checkable
class PlanOutcome(Protocol):
    """One activation request's result: ``sct`` (the instantiated SCT, or None when refused),
    ``feasible``, and ``to_json()`` (the JSON of ``sct-drake check``: ``reason``, ``failed_step``, ...)."""

    sct: object | None

    @property
    def feasible(self) -> bool: ...

    def to_json(self) -> dict: ...


@runtime_checkable
class Planner(Protocol):
    """Feasibility checks and constraint refinement (paper sec. V) behind two calls."""

    def plan(
        self, task_id: str, q_full: np.ndarray, *, refine_region: bool = True, instantiate_infeasible: bool = False, narrow: bool = False
    ) -> PlanOutcome:
        """Steps A1-A2 and, if feasible, B3-B5 from the full plant configuration ``q_full``; with
        ``narrow``, B5 on the path of A1-A2 alone (its TSR collapsed to the entry sample)."""
        ...

    def refinement_for(self, narrow: PlanOutcome, q_full: np.ndarray) -> PlanOutcome:
        """B3-B5 for a feasible narrow plan made from ``q_full`` (what :meth:`plan` gives at once)."""
        ...

    def recheck(
        self, sct: object, state_index: int, b, q_full: np.ndarray, *, v_full: np.ndarray | None = None, margin_m: float = 0.0, horizon_s: float = 0.0
    ) -> PlanOutcome:
        """A1-A2 again, while ``sct`` is active in state ``state_index`` at TSR sample ``b``, for
        the states still to come from ``q_full`` (velocities ``v_full``) with the objects and
        obstacles where they are in it: a result with ``feasible``, ``to_json()`` and ``sct`` (the
        SCT re-anchored at its object's new place, or None). Moving obstacles keep ``margin_m``
        clearance where they are and will be within ``horizon_s``."""
        ...

    def tasks_at(self, q_full: np.ndarray) -> Mapping[str, Task]:
        """The tasks placed where the objects are in configuration ``q_full`` (no side effect on
        the planner's planning context)."""
        ...
