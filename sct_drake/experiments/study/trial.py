"""One trial of the simulated-user study: a simulated user, one condition, one start.

Conditions (:data:`CONDITIONS`): ``default_only`` (a, no shared control), ``distance_only`` (b, the SCT
activated by distance alone), ``full`` (c, the framework) and ``fallback`` (d, the framework with
the fallback's suggestion and guidance on). The user starts outside the activation distance. One
stopping rule for every condition: the trial ends at success, at the common time budget
(``time_limit_s``), at a collision or a joint limit, or when the user gives up (the same rule: no
progress, the EE within :data:`STUCK_M` for :data:`STUCK_S`; or, after a refusal, its retry budget
spent). A refusal does not end a trial. The trial's clock is the simulated time plus the real
latency of each feasibility check (the start's measured A1-A2 time, ``check_latency_s``: the arm
holds while a check runs). The measures: docs/design-notes.md.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import numpy as np
from pydrake.systems.analysis import Simulator

from sct_drake.control.hand import HAND_OPEN
from sct_drake.scene.joysticks import SimulatedUserJoystick
from sct_drake.scene.scenario import load_scenario, replace, with_state_machine

CONDITIONS = {"default_only": "off", "distance_only": "always", "full": "checked", "fallback": "checked"}
#: The conditions with the fallback's suggestion and guidance on.
GUIDED = ("fallback",)
CHECK_S = 0.05
JOINT_LIMIT_MARGIN_RAD = 0.01
STUCK_M, STUCK_S = 0.01, 10.0
DEFAULT_TIME_LIMIT_S = 40.0
REASONS = ("collision", "joint limit", "gave up", "stuck", "time out")


@dataclass(frozen=True)
class StudySpec:
    trial_id: str
    task: str  # the bench task's key (mug, container, drawer_h)
    scenario: str
    start: str  # "feasible_<k>" / "infeasible_<k>": the k-th valid bench draw of that kind
    start_feasible: bool  # the A1-A2 verdict from the start (the bench's classification)
    q_arm: tuple
    condition: str
    impairment: str
    seed: int  # the user's seed: the same for every condition and level of a (task, start, user)
    user: int = 0
    time_limit_s: float = DEFAULT_TIME_LIMIT_S
    check_latency_s: float = 0.0  # the start's measured A1-A2 wall time, charged per check
    experiment: str = "study"


def start_scenario(spec: StudySpec):
    """The task's scenario with the arm at the start (the study judges collisions itself)."""
    scenario = load_scenario(spec.scenario)
    robot = dataclasses.replace(scenario.robot, start_configuration=[float(v) for v in spec.q_arm])
    return replace(scenario, robot=robot, allow_start_in_collision=True)


def freedom_left(plans, template_bounds: np.ndarray) -> float | None:
    """The refined region's volume over the template's, on the template's free rows (the last
    plan with a refinement); None without one."""
    refined = [plan for plan in plans if getattr(plan, "refinement", None) is not None]
    if not refined:
        return None
    widths = template_bounds[:, 1] - template_bounds[:, 0]
    free = widths > 1e-12
    bounds = refined[-1].refinement.bounds
    return float(np.prod((bounds[free, 1] - bounds[free, 0]) / widths[free]))


class _Watch:
    """The trial's success and failure checks on one diagram (docs/design-notes.md)."""

    def __init__(self, built, task_id: str, root):
        from sct_drake.apps.outcome import object_height, slide_joint

        self.built, self.task_id, self.root = built, task_id, root
        handles = built.handles
        self.plant, self.handles = handles.plant, handles
        self.plant_context = self.plant.GetMyContextFromRoot(root)
        self.template = built.planner.tasks()[task_id].template
        self.success = self.template.success
        self.instance = handles.objects[task_id]
        self._height = lambda: object_height(self.plant, self.plant_context, self.instance)
        self.start_height = self._height()
        self.slide = slide_joint(self.plant, self.instance)
        self.allowed = handles.expected_contacts(task_id, self.template.object_frame)
        self.lower, self.upper = handles.arm_position_limits()
        q = self._arm()
        self.at_limit_before = (q - self.lower < JOINT_LIMIT_MARGIN_RAD) | (self.upper - q < JOINT_LIMIT_MARGIN_RAD)
        self.contacts_port = built.diagram.GetOutputPort("contact_results")
        self.hand_system = built.diagram.GetSubsystemByName("hand_controller")
        self.weight = float(
            self.plant.CalcTotalMass(self.plant_context, [self.instance]) * np.linalg.norm(self.plant.gravity_field().gravity_vector())
        )
        self.lifted_since = None
        self.trail: list[tuple[float, np.ndarray]] = []

    def _arm(self) -> np.ndarray:
        return self.plant.GetPositions(self.plant_context)[self.handles.arm_position_indices]

    def failure(self, t: float) -> tuple[str, str] | None:
        from sct_drake.apps.outcome import unexpected_contacts

        pairs = unexpected_contacts(self.handles, self.contacts_port.Eval(self.root), self.allowed, ignore_self_collision=True)
        if pairs:
            return "collision", ", ".join(pairs)
        q = self._arm()
        near = ((q - self.lower < JOINT_LIMIT_MARGIN_RAD) | (self.upper - q < JOINT_LIMIT_MARGIN_RAD)) & ~self.at_limit_before
        if near.any():
            return "joint limit", self.handles.arm_joints[int(np.flatnonzero(near)[0])].name()
        p = self.handles.end_effector_frame.CalcPoseInWorld(self.plant_context).translation()
        self.trail.append((t, p))
        while self.trail and self.trail[0][0] < t - STUCK_S - 1e-9:
            self.trail.pop(0)
        if t >= STUCK_S and self.trail[0][0] <= t - STUCK_S + CHECK_S and max(np.linalg.norm(p - x) for _, x in self.trail) < STUCK_M:
            return "stuck", f"the EE moved less than {STUCK_M * 100:.0f} cm in {STUCK_S:.0f} s"
        return None

    def succeeded(self, t: float) -> tuple[bool, float | None]:
        """(success established, the time it began)."""
        from sct_drake.apps.outcome import grasp_closure, grasp_is_real, hand_normal_force, hand_touches

        contacts = self.contacts_port.Eval(self.root)
        if self.success["kind"] == "lift":
            lifted = self._height() - self.start_height >= self.success["height_m"] and grasp_is_real(
                grasp_closure(self.handles, self.plant_context), hand_normal_force(self.handles, contacts, self.task_id), self.weight
            )
            if not lifted:
                self.lifted_since = None
                return False, None
            self.lifted_since = t if self.lifted_since is None else self.lifted_since
            return t - self.lifted_since >= self.success["hold_s"] - 1e-9, self.lifted_since
        if self.success["kind"] == "open":
            hand = self.hand_system.GetOutputPort("hand_state").Eval(self.hand_system.GetMyContextFromRoot(self.root))[0]
            opened = self.slide is not None and self.slide.get_translation(self.plant_context) >= self.success["distance_m"]
            done = bool(opened and hand == HAND_OPEN and not hand_touches(self.handles, contacts, self.task_id))
            return done, t if done else None
        raise ValueError(f"study: no success criterion of kind '{self.success['kind']}'")


def run_study_trial(spec: StudySpec) -> dict:
    """Runs one trial (docs/design-notes.md) and returns its CSV row."""
    from sct_drake.planning import PlanningSubsystem
    from sct_drake.station.diagram import MakeSharedControlDiagram

    started = time.perf_counter()
    if spec.condition not in CONDITIONS:
        raise ValueError(f"unknown condition '{spec.condition}' (conditions: {', '.join(CONDITIONS)})")
    scenario = with_state_machine(start_scenario(spec), guidance=spec.condition in GUIDED)
    planner = PlanningSubsystem(scenario)
    task_id = next(t for t, task in planner.tasks().items() if task.template.name == spec.task)
    scenario = replace(scenario, joystick=SimulatedUserJoystick(impairment=spec.impairment, seed=spec.seed, task=task_id))
    built = MakeSharedControlDiagram(scenario, planner=planner, activation=CONDITIONS[spec.condition])
    simulator = Simulator(built.diagram)
    root = simulator.get_mutable_context()
    built.initialize(root)
    watch = _Watch(built, task_id, root)
    status_port = built.diagram.GetOutputPort("status")
    impaired = built.diagram.GetSubsystemByName("impaired_input")
    user = built.diagram.GetSubsystemByName("user")
    user_context = user.GetMyContextFromRoot(root)
    success, began, reason, detail = False, None, "time out", ""
    t, checks, refusals, last_refusal, first_verdict = 0.0, 0, 0, None, None
    clock = 0.0  # simulated time + charged check latency
    while clock < spec.time_limit_s - 1e-9:
        t += CHECK_S
        simulator.AdvanceTo(t)
        status = status_port.Eval(root)
        new_checks = int(status.get("checks", 0))
        refused_now = new_checks - int(status.get("activations", 0))
        if new_checks > checks and first_verdict is None:
            first_verdict = "refused" if refused_now > 0 else "activated"
        checks = new_checks
        clock = t + checks * spec.check_latency_s
        if refused_now > refusals:
            refusals, last_refusal = refused_now, clock
        done, began = watch.succeeded(t)
        if done:
            success, reason, detail = True, "", ""
            began = began + checks * spec.check_latency_s
            break
        failure = watch.failure(t)
        if failure is not None:
            reason, detail = failure
            reason = "gave up" if reason == "stuck" else reason
            break
        if user.memory(user_context).gave_up:
            reason, detail = "gave up", f"after {refusals} refusal{'s' if refusals != 1 else ''}"
            break
    clock = min(clock, spec.time_limit_s) if not success else clock
    if reason == "time out" and not success:
        detail = f"{spec.time_limit_s:g} s"
    memory = user.memory(user_context)
    plans = built.plans(root)
    template_bounds = built.planner.tasks()[task_id].tsr.bounds
    freedom = None if spec.condition == "default_only" else (1.0 if spec.condition == "distance_only" else freedom_left(plans, template_bounds))
    visited = list(status.get("visited", []))
    port = lambda name: float(impaired.GetOutputPort(name).Eval(impaired.GetMyContextFromRoot(root))[0])  # noqa: E731
    trial_time = float(began) if success else float(clock)
    return {
        "trial_id": spec.trial_id,
        "experiment": spec.experiment,
        "seed": spec.seed,
        "scenario": spec.scenario,
        "task": spec.task,
        "start": spec.start,
        "start_feasible": bool(spec.start_feasible),
        "condition": spec.condition,
        "impairment": spec.impairment,
        "user": spec.user,
        "success": bool(success),
        "failed": not success,
        "predicted_fail": not spec.start_feasible,
        "reason": reason if not success else "",
        "detail": detail,
        "collision_bodies": detail if reason == "collision" else "",
        "time_s": float(began) if success else None,
        "futile_s": (float(last_refusal) if last_refusal is not None else 0.0) if success else float(clock),
        "sim_time_s": float(clock),
        "checks": checks,
        "charged_latency_s": checks * spec.check_latency_s,
        "first_check": first_verdict or "",
        "refusals": refusals,
        "retried": bool(refusals > 0 and (success or refusals > 1 or memory.retry_pose is not None)),
        "success_after_refusal": bool(success and refusals > 0),
        "guided": bool(memory.guided),
        "gave_up": bool(memory.gave_up) or reason == "gave up",
        "effort": port("effort"),
        "intended_effort": port("intended_effort"),
        "mode_switches": int(memory.mode_switches),
        "mode_presses": int(memory.presses),
        "switching_s": float(memory.switching_s),
        "switch_time_share": float(memory.switching_s / trial_time) if trial_time > 0 else 0.0,
        "free_axis_s": float(memory.free_axis_s),
        "freedom": freedom,
        "activations": int(status.get("activations", 0)),
        "aborts": visited.count("aborted"),
        "states": " > ".join(visited),
        "time_limit_s": spec.time_limit_s,
        "wall_time_s": time.perf_counter() - started,
    }
