"""The planning subsystem (paper sec. V): :class:`PlanningSubsystem`, one call per activation.

Connect, feasibility (A1-A2), refinement (B3-B4) and SCT instantiation (B5) on a planning model of
its own (:class:`~sct_drake.planning.model.PlanningModel`). It satisfies the runtime systems'
:class:`~sct_drake.systems.planner.Planner` protocol: :meth:`PlanningSubsystem.plan` with a copy of
the current configuration, and :meth:`PlanningSubsystem.tasks_at`; it never touches the
simulation's context.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from sct_drake.planning.connect import Connector, Reason
from sct_drake.planning.fallback import FallbackResult, suggest_activation_pose
from sct_drake.planning.feasibility import FeasibilityResult, check_feasibility
from sct_drake.planning.ik import resolve_start_pose
from sct_drake.planning.instantiation import SharedControlTemplate, instantiate
from sct_drake.planning.model import PlanningModel
from sct_drake.planning.reachability_map import ReachabilityMap, planner_map
from sct_drake.planning.refinement import RefinementResult, RefinementSettings, refine
from sct_drake.planning.remaining import RecheckResult, recheck
from sct_drake.scene.scenario import Scenario, ScenarioError
from sct_drake.scene.tasks import tasks_for_scenario


@dataclass
class PlanResult:
    """Everything one activation request produced."""

    task_id: str
    feasibility: FeasibilityResult
    refinement: RefinementResult | None
    sct: SharedControlTemplate | None
    bounds: np.ndarray
    timing_s: dict
    #: Instantiated from the narrow region (the TSR collapsed to the entry sample of the path that
    #: A1-A2 found) while B3-B4 run later (:meth:`PlanningSubsystem.refinement_for`).
    narrow: bool = False

    @property
    def feasible(self) -> bool:
        return self.feasibility.feasible

    @property
    def reason(self) -> Reason | None:
        return self.feasibility.reason

    @property
    def phases_s(self) -> dict:
        """Where the time of each step went (``sct_drake.planning.phases``): ``feasibility`` (A1-A2)
        and ``refinement`` (B3-B4, None when not run), each seconds per phase."""
        return {"feasibility": self.feasibility.phases_s, "refinement": self.refinement.phases_s if self.refinement else None}

    def to_json(self) -> dict:
        """The JSON of ``sct-drake check`` (docs/cli-json.md)."""
        f = self.feasibility
        return {
            "task": self.task_id,
            "feasible": f.feasible,
            "failed_step": f.failed_step,
            "failed_via": f.failed_via,
            "decided_by": f.decided_by,
            "reason": f.reason.to_dict() if f.reason else None,
            "bounds": self.bounds.tolist(),
            "refined_bounds": self.refinement.bounds.tolist() if self.refinement else None,
            "b_entry": f.b_entry.tolist(),
            "timing_s": dict(self.timing_s),
        }


class PlanningSubsystem:
    """Feasibility checks and constraint refinement for the tasks of one scenario."""

    def __init__(self, scenario: Scenario, *, settings: RefinementSettings | None = None, reachability: ReachabilityMap | bool = True):
        """``reachability``: the map whose shell refuses via points out of reach early
        (``planning.reachability``; default: the robot's shell, ``planner_map``; False: none). The
        verdicts are the same with or without it."""
        scenario = resolve_start_pose(scenario)
        self.model = PlanningModel(scenario)
        self.model.check_start()
        self.connector = Connector(self.model)
        if reachability is True:
            reachability = planner_map(self.model.handles)
        self.connector.reachability = reachability or None
        self.connector.prepare_rollout()  # the controller's plant, built with the planner (not in the first check that needs it)
        self.settings = settings or RefinementSettings()
        self.task_ids = list(self.model.tasks())
        self._placement_context = self.model.plant.CreateDefaultContext()
        handles = self.model.handles
        robot_positions = set(handles.plant.GetPositionsFromArray(handles.robot, np.arange(handles.plant.num_positions(), dtype=float)).astype(int))
        self._object_positions = np.array([i for i in range(handles.plant.num_positions()) if i not in robot_positions], dtype=int)
        self._placed = None  # (object positions as bytes, tasks)
        self._checked = None  # ((task, configuration as bytes), map, verdict): the last A1-A2 (see plan)

    def default_task(self) -> str:
        if len(self.task_ids) != 1:
            raise ScenarioError(f"{self.model.scenario.source}: {len(self.task_ids)} tasks ({', '.join(self.task_ids)}); choose one with --task")
        return self.task_ids[0]

    def tasks(self):
        """The tasks placed at the objects' poses in the planning context."""
        return self.model.tasks()

    def tasks_at(self, q_full: np.ndarray):
        """The tasks placed where the objects are in configuration ``q_full``.

        Computed in a placement context of its own (never the planning context, which only
        :meth:`plan` moves) and remembered for the last configuration of the objects, so calling
        it from an output calculation has no effect on anything else.
        """
        q_full = np.asarray(q_full, dtype=float)
        key = q_full[self._object_positions].tobytes()
        if self._placed is None or self._placed[0] != key:
            plant = self.model.plant
            plant.SetPositions(self._placement_context, q_full)
            handles = self.model.handles
            tasks = tasks_for_scenario(self.model.scenario, lambda object_id, frame: handles.frame_pose(self._placement_context, object_id, frame))
            self._placed = (key, tasks)
        return self._placed[1]

    def plan(
        self,
        task_id: str,
        q_full: np.ndarray,
        *,
        settings: RefinementSettings | None = None,
        refine_region: bool = True,
        instantiate_infeasible: bool = False,
        narrow: bool = False,
    ) -> PlanResult:
        """A1-A2, then (if feasible) B3-B4 and B5, from the full plant configuration ``q_full``.

        For the ground truth of the evaluation (sec. VI-A: "an SCT was activated" whatever the
        prediction) ``refine_region=False, instantiate_infeasible=True`` runs only A1-A2 and
        instantiates the SCT from the template's (unrefined) TSR in every case. With ``narrow``
        (the paper's sec. VI-D: activate at once on the path found) a feasible task is
        instantiated from its TSR collapsed to the entry sample ``b_entry``, which the path of
        A1-A2 satisfies, and B3-B4 are left to :meth:`refinement_for`.
        """
        if task_id not in self.task_ids:
            raise ScenarioError(f"{self.model.scenario.source}: unknown task '{task_id}' (tasks: {', '.join(self.task_ids)})")
        q_full = np.asarray(q_full, dtype=float)
        self.connector.set_configuration(q_full)
        task = self.tasks()[task_id]  # placed where the objects are now
        # A1-A2 are a function of the task and the configuration alone (the objects are in it, the
        # planner's model and settings are fixed): asked again from the same configuration (the
        # sweep's prediction, then its activation at t = 0) the last verdict is the answer, with
        # the planning context and the posture as B3-B4 expect them (as refinement_for sets them).
        # (The connector's tolerances, clearance and speeds are set once, at construction; the map
        # is the one attribute callers assign, so the memo holds it and compares it by identity.)
        key = (task_id, q_full.tobytes())
        memo = self._checked
        if memo is not None and memo[0] == key and memo[1] is self.connector.reachability:
            feasibility = memo[2]
            self.connector.set_posture(q_full[self.model.handles.arm_position_indices])
        else:
            feasibility = check_feasibility(self.connector, task, q_full)
            self._checked = (key, self.connector.reachability, feasibility)
        timing = {"feasibility": feasibility.time_s, "refinement": None, "instantiation": None}
        sct = None
        if feasibility.feasible and narrow:
            start = time.perf_counter()
            b = feasibility.b_entry
            sct = instantiate(task, task.tsr.refined(np.column_stack([b, b])), feasibility)  # step B5 on the path alone
            timing["instantiation"] = time.perf_counter() - start
            return PlanResult(task_id, feasibility, None, sct, task.tsr.bounds, timing, narrow=True)
        if feasibility.feasible and refine_region:
            return self._refined(task_id, task, feasibility, settings, timing)
        if feasibility.feasible or instantiate_infeasible:
            start = time.perf_counter()
            sct = instantiate(task, task.tsr, feasibility)  # step B5 on the template's region
            timing["instantiation"] = time.perf_counter() - start
        return PlanResult(task_id, feasibility, None, sct, task.tsr.bounds, timing)

    def _refined(self, task_id: str, task, feasibility: FeasibilityResult, settings: RefinementSettings | None, timing: dict) -> PlanResult:
        """Steps B3-B4 on the planning context as A1-A2 left it, then B5 on the refined region."""
        refinement = refine(self.connector, task, feasibility, settings or self.settings)
        start = time.perf_counter()
        sct = instantiate(task, refinement.refined_tsr, feasibility)  # step B5
        timing = dict(timing) | {"refinement": refinement.time_s, "instantiation": time.perf_counter() - start}
        return PlanResult(task_id, feasibility, refinement, sct, task.tsr.bounds, timing)

    def refinement_for(self, narrow: PlanResult, q_full: np.ndarray, *, settings: RefinementSettings | None = None) -> PlanResult:
        """B3-B4 and B5 for a feasible narrow plan made from ``q_full``: the result :meth:`plan`
        would have given at once (the same roadmap from the same configuration and posture)."""
        if not (narrow.narrow and narrow.feasible):
            raise ValueError("refinement_for needs a feasible narrow plan (plan(..., narrow=True))")
        self.connector.set_configuration(q_full)
        self.connector.set_posture(np.asarray(q_full)[self.model.handles.arm_position_indices])  # as A1-A2 did
        return self._refined(narrow.task_id, self.tasks()[narrow.task_id], narrow.feasibility, settings, narrow.timing_s)

    def recheck(
        self, sct, state_index: int, b, q_full: np.ndarray, *, v_full: np.ndarray | None = None, margin_m: float = 0.0, horizon_s: float = 0.0
    ) -> RecheckResult:
        """A1-A2 again for the states of the active ``sct`` from ``state_index`` on, from ``q_full``
        with the objects and obstacles where they are in it (``sct_drake.planning.remaining``)."""
        self.connector.set_configuration(q_full)
        task = self.tasks()[sct.task.object_id]  # placed where the object is now
        return recheck(self.connector, task, sct, state_index, b, q_full, v_full=v_full, margin_m=margin_m, horizon_s=horizon_s)

    def suggest(self, task_id: str, q_full: np.ndarray, **kwargs) -> FallbackResult:
        """The fallback search after a refusal from ``q_full`` (``sct_drake.planning.fallback``; its
        keyword arguments): a ``FallbackResult``. Moves the planning context only."""
        self.connector.set_configuration(q_full)
        return suggest_activation_pose(self.connector, self.tasks()[task_id], np.asarray(q_full, dtype=float), **kwargs)

    def plan_from_start(self, task_id: str | None = None) -> PlanResult:
        """:meth:`plan` from the scenario's start configuration."""
        q = self.model.plant.GetDefaultPositions()
        return self.plan(task_id or self.default_task(), q)
