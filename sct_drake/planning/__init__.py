"""The planning subsystem (paper sec. V): connect, feasibility (A1-A2), refinement (B3-B4), and SCT
instantiation (B5), on a planning model of its own.

The runtime systems use it through the ``Planner`` protocol (``sct_drake.systems.planner``):
:meth:`PlanningSubsystem.plan` with a copy of the current configuration, and
:meth:`PlanningSubsystem.tasks_at`; it never touches the simulation's context.
"""

from sct_drake.planning.connect import Connector, Reason
from sct_drake.planning.feasibility import FeasibilityResult, check_feasibility
from sct_drake.planning.instantiation import SharedControlTemplate, instantiate
from sct_drake.planning.model import PlanningModel
from sct_drake.planning.refinement import RefinementResult, RefinementSettings, refine
from sct_drake.planning.subsystem import PlanningSubsystem, PlanResult

__all__ = [
    "Connector",
    "FeasibilityResult",
    "PlanResult",
    "PlanningModel",
    "PlanningSubsystem",
    "Reason",
    "RefinementResult",
    "RefinementSettings",
    "SharedControlTemplate",
    "check_feasibility",
    "instantiate",
    "refine",
]
