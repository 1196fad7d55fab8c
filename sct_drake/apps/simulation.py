"""Closed-loop simulation of a scenario: the Automaton drives the joystick through a task.

:func:`run_simulation` builds the shared-control diagram, simulates until the task is complete
and its success can be judged (or the task was refused, or a time limit), and reports what
happened: whether the SCT was activated, the feasibility prediction, the SCT states visited, the
task's success by the template's criterion, and the realtime factor.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field

import numpy as np
from pydrake.systems.analysis import Simulator

from sct_drake.apps.outcome import (
    failure_reason,
    grasp_closure,
    grasp_is_real,
    hand_normal_force,
    hand_touches,
    lift_succeeded,
    object_height,
    obstacle_contacts,
    protected_contacts,
    slide_joint,
    unexpected_contacts,
)
from sct_drake.control.faults import add_counts
from sct_drake.control.hand import HAND_OPEN
from sct_drake.planning.rollout import REST_SPEED_RAD_S
from sct_drake.scene.scenario import Scenario
from sct_drake.station.diagram import MakeSharedControlDiagram
from sct_drake.station.lcm_log import LcmLogRecorder

#: Simulated seconds between checks of the task's progress.
CHECK_INTERVAL_S = 0.1
#: How long a refused task is watched before the run ends (s).
AFTER_REFUSAL_S = 1.0
DEFAULT_TIME_LIMIT_S = 40.0
#: A run driven by a recording goes on this long (s) after its last sample.
AFTER_RECORDING_S = 3.0


@dataclass
class SimulationReport:
    """The JSON of ``sct-drake simulate`` (docs/cli-json.md), with task details."""

    scenario: str
    task: str
    activated: bool
    feasible: bool | None
    success: bool
    states: list[str]
    sim_time_s: float
    wall_time_s: float
    realtime_factor: float
    reason: dict | None
    #: Bad input samples met on the way (``sct_drake.control.faults``), summed over the systems: {kind: count}.
    faults: dict = field(default_factory=dict)
    #: The process's CPU time over the same span as ``wall_time_s`` and ``sim_time_s`` over it: the
    #: simulation's own cost, which other processes on the machine do not inflate (they do inflate
    #: the wall time; caches shared with them still slow it).
    cpu_time_s: float = 0.0
    cpu_realtime_factor: float = 0.0
    #: For lift tasks: ``closure`` (per hand joint, the fraction of the way from open to closed it
    #: moved) and ``normal_force_N`` (the mean normal force of the hand on the object while held up).
    grasp: dict | None = None
    #: Wall time from the (last) activation request to active mode, and from the activation to
    #: its refined region in force (simulated s for the deferred policy, wall s for background).
    activation_latency_s: float | None = None
    refinement_ready_s: float | None = None
    #: The state machine's update wall time, {p50, p99, max} in ms.
    update_ms: dict | None = None
    #: Re-checks while active (``sct_drake.systems.recheck``): ``count``, ``pauses``, ``resumes``,
    #: ``reanchored``, ``paused_s``, ``max_ms``, ``last``; None with re-checks off.
    rechecks: dict | None = None
    #: Contacts of the robot with the moving obstacles: ``obstacle_checks`` (checks at which one
    #: touched the robot), ``first`` ({time_s, pairs} or None). Empty without obstacles.
    contacts: dict = field(default_factory=dict)
    #: Whether the virtual walls were on (the scenario's ``virtual_walls``), and outside a task how
    #: long (simulated s) and how many times they held the commanded pose (``planning.walls``).
    virtual_walls: bool = True
    walls_held_s: float = 0.0
    walls_held: int = 0
    #: Contacts of any robot body with the virtual walls or the wheelchair: ``checks`` (checks at
    #: which one touched), ``first`` ({time_s, pairs} or None).
    walls_contacts: dict = field(default_factory=lambda: {"checks": 0, "first": None})
    #: Over an LCM driver: what the supervisor did ({holds, clipped, estops, stale_status_s,
    #: holding}), what the simulated driver did ({timeouts, held_s, holding}), the log written
    #: ({path, messages: {channel: count}}); None with the plant in the same diagram.
    supervisor: dict | None = None
    driver: dict | None = None
    #: Over an LCM driver: the wall-clock time between the controller's periods, {p50, p99, max, n} ms.
    period_ms: dict | None = None
    lcm_log: dict | None = None
    details: dict = field(default_factory=dict)
    #: The planner's results (``PlanResult``) of every activation request; not in the JSON.
    plan_results: list = field(default_factory=list, repr=False)

    def summary_lines(self, name: str) -> list[str]:
        """The run in a few lines of text (``simulate`` without ``--json``; its timing line is the caller's)."""
        lines = []
        lines.append(f"task '{self.task}' of '{name}': activated {self.activated}, feasible {self.feasible}, success {self.success}")
        lines.append("states: " + " -> ".join(self.states) if self.states else "states: none (shared control stayed off)")
        if self.states and self.states[-1] == "completed" and not self.success:
            lines.append("the SCT ran to its last state, but the task's criterion was not met")
        if self.reason:
            bodies = f" ({', '.join(self.reason['bodies'])})" if self.reason.get("bodies") else ""
            lines.append(f"reason: {self.reason['kind']}: {self.reason['detail']}{bodies}")
        for key in ("lift_height_m", "drawer_opening_m", "hand_released"):
            if key in self.details:
                lines.append(f"{key}: {self.details[key]}")
        if self.rechecks and self.rechecks["pauses"]:
            lines.append(f"re-checks: {self.rechecks['count']}, paused {self.rechecks['pauses']} time(s) for {self.rechecks['paused_s']:.1f} s")
        if self.contacts.get("obstacle_checks"):
            lines.append(
                f"the robot touched a moving obstacle at {self.contacts['first']['time_s']:.1f} s: {', '.join(self.contacts['first']['pairs'])}"
            )
        if not self.virtual_walls:
            lines.append("virtual walls: off (the scenario sets virtual_walls: false): nothing keeps the arm off the user outside a task")
        elif self.walls_held:
            lines.append(f"virtual walls: held the arm {self.walls_held} time(s), {self.walls_held_s:.1f} s in all")
        if self.walls_contacts["checks"]:
            first = self.walls_contacts["first"]
            lines.append(f"the robot touched the virtual walls or the wheelchair at {first['time_s']:.1f} s: {', '.join(first['pairs'])}")
        if self.supervisor is not None:
            held = self.supervisor
            lines.append(
                f"supervisor: {held['holds']} hold(s), {held['clipped']} period(s) clipped, {held['estops']} e-stop(s), "
                f"status stale {held['stale_status_s']:.3f} s; holding: {held['holding']}"
            )
        if self.driver is not None:
            lines.append(f"driver: {self.driver['timeouts']} command timeout(s), held {self.driver['held_s']:.3f} s")
        if self.lcm_log is not None:
            lines.append(f"LCM log: {self.lcm_log['path']} ({sum(self.lcm_log['messages'].values())} messages)")
        if self.faults:
            lines.append("faults (bad input samples, taken as no command): " + ", ".join(f"{k} {v}" for k, v in self.faults.items()))
        return lines

    def to_json(self) -> dict:
        result = asdict(self)
        result.pop("plan_results")
        return result


def _driver_summary(built, root_context) -> dict | None:
    """The simulated driver's summary, when the diagram holds one."""
    if not built.diagram.HasSubsystemNamed("driver_watchdog"):
        return None
    watchdog = built.diagram.GetSubsystemByName("driver_watchdog")
    return watchdog.GetOutputPort("summary").Eval(watchdog.GetMyContextFromRoot(root_context))


def diagram_faults(diagram, root_context) -> dict:
    """The fault counts of every system of ``diagram`` with a ``faults`` output port, summed."""
    total: dict = {}
    for system in diagram.GetSystems():
        if system.HasOutputPort("faults"):
            total = add_counts(total, system.GetOutputPort("faults").Eval(system.GetMyContextFromRoot(root_context)))
    return dict(sorted(total.items()))


class _RestWatch:
    """Whether the whole diagram is at rest, checked at the run's checks (``end_at_rest_s``)."""

    def __init__(self, built, root):
        self._plant, self._plant_context = built.handles.plant, built.handles.plant.GetMyContextFromRoot(root)
        self._pose_port = built.interpolator.GetOutputPort("pose")
        self._pose_context = built.interpolator.GetMyContextFromRoot(root)
        self._built, self._root = built, root
        self._last = None
        self.since = None

    def resting_for(self, t: float, status: dict) -> float:
        """How long (s) everything has been still at this check (0 if something moved since the last)."""
        still = float(np.abs(self._plant.GetVelocities(self._plant_context)).max(initial=0.0)) < REST_SPEED_RAD_S
        pose = self._pose_port.Eval(self._pose_context).GetAsMatrix4()
        marks = (status["sct_state"], self._built.hand_state(self._root))
        unchanged = self._last is not None and marks == self._last[1] and np.allclose(pose, self._last[0], rtol=0.0, atol=1e-9)
        self._last = (pose, marks)
        if not (still and unchanged):
            self.since = None
            return 0.0
        if self.since is None:
            self.since = t
        return t - self.since


@dataclass(frozen=True)
class RunOptions:
    """How :func:`run_simulation` watches and ends a run (what is simulated is the scenario's).

    Fields:
        name: the scenario's name in the report (default: its source).
        time_limit (s): the run ends here; a ``!RecordedJoystick`` run at the latest
            :data:`AFTER_RECORDING_S` after its last sample.
        activation: ``checked``, ``always`` or ``off`` (:func:`MakeSharedControlDiagram`).
        check_interval (s): every so often the contacts are watched and ``progress`` is called;
            the first unexpected contact (anything but the hand on the grasped body) is recorded in
            ``details["collision"]``.
        stop_on_collision: end the run at that contact.
        ignore_self_collision: the robot touching itself is not watched.
        end_at_rest_s (s; the experiments' trials): an active task that has not completed ends once
            nothing has moved for that long: every velocity of the plant below the planner's
            rollout's rest speed (``planning.rollout.REST_SPEED_RAD_S``), the interpolated pose, the
            SCT state and the hand's state unchanged at every check. The Automaton and the state
            machine then see the same inputs at every period, so the run would rest there until
            its time limit (``details["at_rest_s"]``: when the rest began). Not with moving
            obstacles, a recording or guidance, whose inputs change on their own.
        lcm_log: with an LCM driver, every message on its bus is written to this LCM log
            (``sct_drake.station.lcm_log``), stamped with the simulated time.
        realtime: pace the simulation at real time (a rehearsal of the real arm's timing).
    """

    name: str = ""
    time_limit: float = DEFAULT_TIME_LIMIT_S
    activation: str = "checked"
    check_interval: float = CHECK_INTERVAL_S
    stop_on_collision: bool = False
    ignore_self_collision: bool = False
    end_at_rest_s: float | None = None
    lcm_log: str | None = None
    realtime: bool = False


def run_simulation(scenario: Scenario, options: RunOptions | None = None, *, meshcat=None, planner=None, progress=None) -> SimulationReport:
    """Simulates ``scenario`` (its joystick source drives its task; default the Automaton and the
    only task) and reports what happened, watched as ``options`` say.

    With guidance on (``control.state_machine.guidance``) a refusal's fallback search runs and the
    Automaton takes the guidance to its suggestion; the run then does not end at the refusal.
    Robot contacts with moving obstacles are counted at every check (``contacts``), contacts with
    the virtual walls and the wheelchair too (``walls_contacts``). With ``meshcat`` the run is
    recorded for a replay (``meshcat.StaticHtml()`` after this returns). ``planner``: the planning
    subsystem to use (default: one built for the scenario). ``progress(sim_time, status)`` is
    called at every check.
    """
    options = options or RunOptions()
    time_limit, check_interval, end_at_rest_s = options.time_limit, options.check_interval, options.end_at_rest_s
    guidance = scenario.control.state_machine.guidance
    built = MakeSharedControlDiagram(scenario, meshcat, planner=planner, activation=options.activation)
    recorded = built.joystick_end_s is not None
    if recorded:
        time_limit = min(time_limit, built.joystick_end_s + AFTER_RECORDING_S)
    task = built.task
    template = built.planner.tasks()[task].template
    success_spec = template.success
    simulator = Simulator(built.diagram)
    if options.realtime:
        simulator.set_target_realtime_rate(1.0)
    root = simulator.get_mutable_context()
    built.initialize(root)
    recorder = None
    if options.lcm_log is not None and built.lcm is not None:
        recorder = LcmLogRecorder(built.lcm, options.lcm_log, clock=lambda: simulator.get_context().get_time())
    plant = built.handles.plant
    plant_context = plant.GetMyContextFromRoot(root)
    instance = built.handles.objects[task]
    start_height = object_height(plant, plant_context, instance)
    slide = slide_joint(plant, instance)
    status_port = built.diagram.GetOutputPort("status")
    contact_port = built.diagram.GetOutputPort("contact_results")
    if built.visualizer is not None:
        built.visualizer.StartRecording()
    allowed = built.handles.expected_contacts(task, template.object_frame)
    collision = None
    obstacle_bodies = built.handles.obstacle_bodies
    contacts = {"obstacle_checks": 0, "first": None} if obstacle_bodies else {}
    walls_contacts = {"checks": 0, "first": None}
    wall, cpu = time.perf_counter(), time.process_time()
    completed_at = refused_at = None
    lift_minimum = np.inf
    held_forces = []
    max_opening = 0.0
    status = status_port.Eval(root)
    rested_at = None
    rest = _RestWatch(built, root) if end_at_rest_s is not None and not obstacle_bodies and not recorded and not guidance else None
    t = 0.0
    while t < time_limit - 1e-9:
        t = min(t + check_interval, time_limit)
        simulator.AdvanceTo(t)
        status = status_port.Eval(root)
        if obstacle_bodies:
            touching = obstacle_contacts(built.handles, contact_port.Eval(root))
            if touching:
                contacts["obstacle_checks"] += 1
                contacts["first"] = contacts["first"] or {"time_s": float(t), "pairs": touching}
        touching = protected_contacts(built.handles, contact_port.Eval(root))
        if touching:
            walls_contacts["checks"] += 1
            walls_contacts["first"] = walls_contacts["first"] or {"time_s": float(t), "pairs": touching}
        if collision is None:
            pairs = unexpected_contacts(built.handles, contact_port.Eval(root), allowed, ignore_self_collision=options.ignore_self_collision)
            if pairs:
                collision = {"time_s": float(t), "pairs": pairs}
                if options.stop_on_collision:
                    break
        if progress is not None:
            progress(t, status)
        if slide is not None:
            max_opening = max(max_opening, slide.get_translation(plant_context))
        if status["completed"] and completed_at is None:
            completed_at = t
        if status["reason"] is not None and not status["activations"] and refused_at is None:
            refused_at = t
        if completed_at is not None:
            if success_spec["kind"] == "lift":
                lift_minimum = min(lift_minimum, object_height(plant, plant_context, instance) - start_height)
                held_forces.append(hand_normal_force(built.handles, contact_port.Eval(root), task))
                if t - completed_at >= success_spec["hold_s"] - 1e-9:
                    break
            elif success_spec["kind"] == "open":
                if t - completed_at >= 0.5:
                    break
            else:
                break
        if rest is not None and completed_at is None and status["activations"] and rest.resting_for(t, status) >= end_at_rest_s - 1e-9:
            rested_at = rest.since
            break  # at rest short of the goal: nothing would change until the time limit
        # With guidance a refusal is not the end: a suggestion on its way or taken, or the task activated there.
        going_on = guidance and (status["activations"] or (status.get("guidance") or {}).get("phase") not in (None, "none"))
        if refused_at is not None and t - refused_at >= AFTER_REFUSAL_S and not going_on:
            break
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    if recorder is not None:
        recorder.close()
    if built.visualizer is not None:
        built.visualizer.StopRecording()
        built.visualizer.PublishRecording()
    plans = built.plans(root)
    completed = completed_at is not None
    details = {
        "completed": completed,
        "completed_at_s": completed_at,
        "plans": [plan.to_json() for plan in plans],
        "collision": collision,
        "stuck_in": None if completed or not status["activations"] else status["sct_state"],
        "at_rest_s": rested_at,
    }
    if built.world is not None:  # the simulated world's drawn mismatch (scenario.mismatch)
        details["mismatch"] = built.world.drawn
    success = False
    grasp = None
    if completed and success_spec["kind"] == "lift":
        details["lift_height_m"] = float(lift_minimum)
        weight = float(plant.CalcTotalMass(plant_context, [instance]) * np.linalg.norm(plant.gravity_field().gravity_vector()))
        grasp = {
            "closure": grasp_closure(built.handles, plant_context),
            "normal_force_N": float(np.mean(held_forces)) if held_forces else 0.0,
            "object_weight_N": weight,
        }
        details["grasped"] = grasp_is_real(grasp["closure"], grasp["normal_force_N"], weight)
        success = lift_succeeded(lift_minimum, success_spec["height_m"], grasp["closure"], grasp["normal_force_N"], weight)
    elif completed and success_spec["kind"] == "open":
        released = built.hand_state(root) == HAND_OPEN and not hand_touches(built.handles, contact_port.Eval(root), task)
        details.update(drawer_opening_m=float(max_opening), hand_released=bool(released))
        success = bool(max_opening >= success_spec["distance_m"] and released)
    elif completed:
        success = True
    feasible = plans[0].feasible if plans else None
    reason = plans[0].to_json()["reason"] if plans and not plans[0].feasible else None
    if reason is None and not success:  # a run that failed says why, in the planner's reason format
        reason = failure_reason(activated=bool(status["activations"]), details=details, grasp=grasp, spec=success_spec)
    return SimulationReport(
        scenario=options.name or scenario.source,
        task=task,
        activated=bool(status["activations"]),
        feasible=feasible,
        success=success,
        states=list(status["visited"]),
        sim_time_s=float(t),
        wall_time_s=float(wall),
        realtime_factor=float(t / wall) if wall > 0 else float("inf"),
        cpu_time_s=float(cpu),
        cpu_realtime_factor=float(t / cpu) if cpu > 0 else float("inf"),
        reason=reason,
        faults=diagram_faults(built.diagram, root),
        grasp=grasp,
        activation_latency_s=status["activation_latency_s"],
        refinement_ready_s=status["refinement_ready_s"],
        update_ms=status["update_ms"],
        rechecks=status.get("rechecks"),
        contacts=contacts,
        virtual_walls=status.get("walls") is not None,
        walls_held_s=float((status.get("walls") or {}).get("held_s", 0.0)),
        walls_held=int((status.get("walls") or {}).get("count", 0)),
        walls_contacts=walls_contacts,
        supervisor=built.diagram.GetOutputPort("supervisor").Eval(root) if built.diagram.HasOutputPort("supervisor") else None,
        driver=_driver_summary(built, root),
        period_ms=built.diagram.GetSubsystemByName("period_watch").summary() if built.diagram.HasSubsystemNamed("period_watch") else None,
        lcm_log={"path": str(recorder.path), "messages": dict(recorder.count)} if recorder is not None else None,
        details=details,
        plan_results=list(plans),
    )
