"""``sct-drake teleop``: drive the robot yourself in a browser, with shared control.

Keyboard keys and a gamepad (the browser's Gamepad API) drive the joystick; the simulation runs in
real time and Meshcat shows it live. The page's controls (Meshcat's "Open Controls") name what
each key and gamepad button does (:data:`KEY_LABELS`, :data:`HELP_LINES`) and below them say, in
words, what the robot decides (``sct_drake.explanation``): the mode, the SCT state, the check of
a task while it runs ("checking ..."), a refusal with its failed step and reason, a completed or
aborted task. While a task is active its TSR samples, the refined constraints and the planned path
are drawn; a refused collision turns the bodies involved red and marks where they meet. A refusal
starts the fallback search in the background (``sct_drake.systems.guidance``); its suggestion is
drawn as a ghost hand with an arrow from the refused hand (``visualization.draw_suggestion``), and
G (gamepad button 2) guides the hand there in default mode while W is held (your speed; release to
stop, any other key or X leaves); there the task is checked again.

The arm starts backed off from the scenario's start when that start is already within a task's
activation distance (``back_off``), so the check happens when the user drives there, with the
page open, not before; the session starts once a browser is connected (:func:`run_teleop`).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from pydrake.geometry import Meshcat
from pydrake.systems.analysis import Simulator

from sct_drake import visualization
from sct_drake.demo import backed_off
from sct_drake.diagram import MakeSharedControlDiagram
from sct_drake.explanation import Caption, WatchedPlanner, describe_status
from sct_drake.planning import PlanningSubsystem
from sct_drake.replay import Narration, with_overlay
from sct_drake.scenario import Scenario

#: What each key does, as its control in the page is labelled (the default mode moves the hand in
#: the world frame: x forward from the wheelchair, y to the left, z up).
KEY_LABELS = {
    "KeyW": "W: forward +x (rotate: roll +)", "KeyS": "S: back -x (rotate: roll -)",
    "KeyA": "A: left +y (rotate: pitch +)", "KeyD": "D: right -y (rotate: pitch -)",
    "KeyE": "E: up +z (rotate: yaw +)", "KeyQ": "Q: down -z (rotate: yaw -)",
    "KeyM": "M: switch move / rotate", "KeyX": "X: abort the task",
    "KeyG": "G: guide to the suggestion (then W)",
}
HELP_LINES = ["In a task: W/S go on / back,", "A/D and E/Q slide in its region.",
              "Refused: the cyan ghost is where it would work;", "G guides the hand there while W is held.",
              "Gamepad: left stick = W/S, A/D;", "right stick up/down = E/Q;", "button 0 = M, 1 = X, 2 = G."]
LEGEND = ["blue dots: the task's TSR samples; green lines: its refined constraints",
          "yellow: the path A1-A2 planned; red: the bodies of a refusal, magenta pin: where they meet"]
KEYS_HELP = ("keys: W/S forward/back, A/D left/right, E/Q up/down (in rotate mode roll, pitch, yaw; in a task W/S go on/back "
             "and A/D, E/Q slide in the region), M switches move/rotate, X aborts the task; after a refusal G guides the hand "
             "to the suggested place (the cyan ghost) while W is held; a gamepad works too "
             "(left stick W/S A/D, right stick E/Q, buttons 0 = M, 1 = X, 2 = G). Open the page's controls to see them.")


#: How far back along the hand's approach axis and how far up (m) the arm is tried, in turn, when the
#: scenario starts within a task's activation distance.
BACK_OFF_M = ((0.12, 0.05), (0.2, 0.05), (0.3, 0.05), (0.2, 0.15), (0.3, 0.15), (0.0, 0.3))


def _nearest_task_margin(planner, q_arm=None) -> float:
    """How far (TSR pose distance) outside the nearest task's activation distance the hand is at
    the planner's start configuration (with the arm at ``q_arm``); negative: within."""
    model = planner.model
    context = model.plant.CreateDefaultContext()
    if q_arm is not None:
        model.handles.set_arm_positions(context, np.asarray(q_arm, dtype=float))
    X = model.handles.end_effector_frame.CalcPoseInWorld(context)
    return min(task.tsr.distance(X) - task.template.activation_distance for task in planner.tasks().values())


def backed_out(scenario: Scenario, planner) -> Scenario:
    """The scenario, started back out of every task's activation distance if it starts within one
    (the first of :data:`BACK_OFF_M` that gets there; the farthest reachable otherwise)."""
    if _nearest_task_margin(planner) > 0:
        return scenario
    farthest = scenario
    for back, up in BACK_OFF_M:
        candidate = backed_off(scenario, back_m=back, up_m=up)
        if candidate is scenario:
            continue  # no collision-free configuration there
        farthest = candidate
        if _nearest_task_margin(planner, candidate.robot.start_configuration) > 0:
            break
    return farthest


class TeleopSession:
    """One teleoperation session: the shared-control diagram driven by Meshcat's keyboard (its
    controls labelled with :data:`KEY_LABELS`) and gamepad, its simulator, and the page it keeps up
    to date (:meth:`advance`)."""

    def __init__(self, scenario: Scenario, meshcat: Meshcat, *, record=None, planner=None, back_off: bool = True):
        planner = planner or PlanningSubsystem(scenario)
        if back_off:
            scenario = backed_out(scenario, planner)
        self.meshcat = meshcat
        self.planner = WatchedPlanner(planner, before=self._checking)
        self.narration = Narration(title=f"teleop: {Path(scenario.source).stem}", legend=LEGEND)
        self.built = MakeSharedControlDiagram(scenario, meshcat, source="keyboard+gamepad", record=record, planner=self.planner,
                                              refinement="background", key_labels=KEY_LABELS, guidance=True)
        self.diagram = self.built.diagram
        for line in HELP_LINES:
            meshcat.AddButton(line)
        self.simulator = Simulator(self.diagram)
        self.context = self.simulator.get_mutable_context()
        self.built.initialize(self.context)
        self.status_lines: list[str] = []  # the status as the page shows it, line by line
        self._caption = None
        self._drawn = None  # the plan result drawn
        self._mode = "DEFAULT"
        self._task = None  # the task last active
        self._ghost = None  # the suggestion drawn
        X = self.built.handles.end_effector_frame.CalcPoseInWorld(self.built.handles.plant.GetMyContextFromRoot(self.context))
        nearest = min(self.planner.tasks().values(), key=lambda task: task.tsr.distance(X))
        visualization.frame_task(meshcat, nearest.tsr.X_0w.translation(), distance=0.9)
        self.diagram.ForcedPublish(self.context)
        self.update_page()

    # -- what the page says ---------------------------------------------------------------------
    def status(self) -> dict:
        return self.diagram.GetOutputPort("status").Eval(self.context)

    def control_mode(self) -> str:
        joystick = self.built.joystick
        mode = joystick.GetOutputPort("control_mode").Eval(joystick.GetMyContextFromRoot(self.context))[0]
        return "rotation" if mode >= 0.5 else "translation"

    def _show(self, caption) -> None:
        if caption != self._caption:
            visualization.show_status(self.meshcat, f"{caption.headline}\n{caption.detail}", previous=self.status_lines)
            self.narration.say(self.context.get_time(), caption)
            self._caption = caption

    def _checking(self, task_id: str) -> None:
        """The planner was asked (inside the state machine's update): say so before it answers."""
        self._show(Caption(f"checking the {task_id} task...", "A1-A2: can the hand get there from here?", "checking"))
        self.meshcat.Flush()

    def update_page(self) -> None:
        """The caption of the current status, and the drawings of the plan in force."""
        status = self.status()
        plans = self.built.plans(self.context)
        latest = plans[-1] if plans else None
        if status["mode"] == "DEFAULT" and self._mode == "ACTIVE" and self._drawn is not None:
            visualization.clear_plan(self.meshcat, self.planner, self._drawn)  # drawn while the task is active
            self._drawn = None
        if latest is not None and latest is not self._drawn and (status["mode"] == "ACTIVE" or not latest.feasible):
            if self._drawn is not None:
                visualization.clear_plan(self.meshcat, self.planner, self._drawn)
            q_full = np.array(self.planner.requests[len(plans) - 1][0])
            visualization.draw_plan(self.meshcat, self.planner, latest, q_full)
            self._drawn = latest
        self._draw_suggestion(status.get("suggestion"))
        self._mode = status["mode"]
        self._task = status.get("task") or self._task
        self._show(describe_status(status, self.built.handles, task=self._task, plan=self.planner.latest_json(),
                                   control_mode=self.control_mode()))

    def _draw_suggestion(self, suggestion: dict | None) -> None:
        """The ghost hand and the arrow from the refused hand while a suggestion is offered or taken."""
        if suggestion == self._ghost:
            return
        if suggestion is None:
            self.meshcat.Delete("explanation/suggestion")
        else:
            visualization.draw_suggestion(self.meshcat, self.planner.model, np.array(self.planner.requests[-1][0]), suggestion["q"])
        self._ghost = suggestion

    def advance(self, dt: float) -> None:
        """Simulates ``dt`` more seconds, then brings the page up to date."""
        self.simulator.AdvanceTo(self.context.get_time() + dt)
        self.update_page()

    def static_html(self) -> str:
        """The page now, as a self-contained snapshot with the session's captions over it."""
        return with_overlay(self.meshcat.StaticHtml(), self.narration)


def make_teleop(scenario: Scenario, meshcat: Meshcat, *, record=None, planner=None, back_off: bool = True) -> TeleopSession:
    """A teleoperation session on ``meshcat``: ``record``: a path for the joystick recording
    (``sct_drake.systems.recording``); ``planner``: a ``PlanningSubsystem`` of the scenario
    (default: built here); ``back_off``: start back from a start within a task's activation
    distance."""
    return TeleopSession(scenario, meshcat, record=record, planner=planner, back_off=back_off)


def run_teleop(scenario: Scenario, *, port: int = 0, duration: float | None = None, record=None, planner=None,
               back_off: bool = True, log=print) -> None:
    meshcat = visualization.start_meshcat(port)
    session = make_teleop(scenario, meshcat, record=record, planner=planner, back_off=back_off)
    if record is not None:
        log(f"recording the joystick to {record}")
    log(f"open {meshcat.web_url()} in a browser")
    log(KEYS_HELP)
    start = time.monotonic()

    def time_left() -> bool:
        return duration is None or time.monotonic() - start < duration

    try:
        if meshcat.GetNumActiveConnections() == 0:
            log("waiting for the browser page (the simulation starts when it is open)")
        while time_left() and meshcat.GetNumActiveConnections() == 0:
            time.sleep(0.1)
        session.simulator.set_target_realtime_rate(1.0)
        last = None
        while time_left():
            session.advance(0.1)
            if session._caption != last:
                last = session._caption
                log(f"{last.headline}: {last.detail}" if last.detail else last.headline)
    except KeyboardInterrupt:
        log("teleop stopped")
