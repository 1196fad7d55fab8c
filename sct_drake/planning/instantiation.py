"""SCT instantiation from a (refined) TSR, step B5 of the paper (sec. IV-C and V-B).

Each state of the task template gets its active constraint from the TSR: the first state guides
the EE from the activation pose to the entry e^1_entry (the dashed line of Fig. 3); every later
state lets the user move freely in the TSR region of its ``from_via`` point and along the offset to
its ``to_via`` point (:class:`~sct_drake.geometry.constraints.SweptRegionConstraint`). Built from the
refined TSR, the constraints exclude the paths that B3 found infeasible.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform

from sct_drake.geometry.constraints import GuidanceConstraint, SweptRegionConstraint
from sct_drake.geometry.tsr import TaskSpaceRegion
from sct_drake.planning.feasibility import FeasibilityResult
from sct_drake.scene.tasks import StateTemplate, Task


@dataclass
class ActiveState:
    """One instantiated SCT state: its template and its active constraint."""

    template: StateTemplate
    constraint: object  # GuidanceConstraint | SweptRegionConstraint

    @property
    def name(self) -> str:
        return self.template.name


@dataclass
class SharedControlTemplate:
    """An SCT instantiated for one object from a (refined) TSR."""

    task: Task
    tsr: TaskSpaceRegion
    b_entry: np.ndarray
    X_activation: RigidTransform
    states: list[ActiveState]

    @property
    def state_names(self) -> list[str]:
        return [state.name for state in self.states]


def instantiate(task: Task, tsr: TaskSpaceRegion, feasibility: FeasibilityResult) -> SharedControlTemplate:
    """Step B5: the SCT's active constraints from the refined TSR ``tsr``."""
    b_entry = tsr.clip(feasibility.b_entry)
    entry = tsr.poses(b_entry)[0]
    states = []
    for state in task.template.states:
        if state.constraint == "guidance":
            constraint = GuidanceConstraint(feasibility.X_activation, entry)
        else:
            constraint = SweptRegionConstraint(tsr, state.from_via, state.to_via)
        states.append(ActiveState(state, constraint))
    return SharedControlTemplate(task, tsr, b_entry, feasibility.X_activation, states)
