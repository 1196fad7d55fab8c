"""``sct-drake teleop``: drive the robot yourself in a browser, with shared control.

Keyboard keys and a gamepad drive the joystick; the simulation runs in real time and Meshcat shows
it live, through the session's :class:`~sct_drake.station.live.LiveGate` (``docs/safety.md``). The
page's controls name the keys (:data:`KEY_LABELS`, :data:`HELP_LINES`) and say what the robot
decides; refusals are drawn and start the fallback search, whose suggestion G guides the hand to.
Entry point: :func:`run_teleop`. The session's behaviour in detail: docs/design-notes.md.
"""

from __future__ import annotations

import argparse
import logging
import signal
import sys
import threading
import time
from pathlib import Path

import numpy as np
from pydrake.geometry import Meshcat
from pydrake.systems.analysis import Simulator

from sct_drake.apps import arguments
from sct_drake.apps.demo import backed_off
from sct_drake.apps.simulation import diagram_faults
from sct_drake.apps.teleop_text import HELP_LINES, KEY_LABELS, KEYS_TABLE, LAG_SHOWN_S, LEGEND, NOTICE_S, summary_line
from sct_drake.control.faults import add_counts
from sct_drake.planning import PlanningSubsystem
from sct_drake.scene.joysticks import BrowserJoystick
from sct_drake.scene.scenario import Scenario, load_scenario, replace, with_state_machine
from sct_drake.station import visualization
from sct_drake.station.diagram import MakeSharedControlDiagram
from sct_drake.station.explanation import Caption, WatchedPlanner, describe_status
from sct_drake.station.hosts import LOOPBACK, host_address, is_loopback, open_warning
from sct_drake.station.live import LiveGate
from sct_drake.station.live_page import CAPTIONS_PATH
from sct_drake.station.replay import Narration, overlay_html, with_overlay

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
    """One teleoperation session: the shared-control diagram driven by the page's keyboard (its
    controls labelled with :data:`KEY_LABELS`) and gamepad, its simulator, and the page it keeps up
    to date (:meth:`advance`). ``meshcat`` draws; ``page`` is where the input comes from (a
    :class:`~sct_drake.station.live.LiveGate` in front of ``meshcat``; default ``meshcat`` itself, whose
    own input has no access control: tests on this machine). The page's controls (keys, help,
    status lines) are added through ``page``; a :class:`~sct_drake.station.live.LiveGate` page also
    shows the caption box (:mod:`sct_drake.station.live_page`), open from the start."""

    def __init__(self, scenario: Scenario, meshcat: Meshcat, *, page=None, record=None, planner=None, back_off: bool = True):
        planner = planner or PlanningSubsystem(scenario)
        if back_off:
            scenario = backed_out(scenario, planner)
        self.meshcat = meshcat
        self.page = meshcat if page is None else page
        self.planner = WatchedPlanner(planner, before=self._checking)
        self.narration = Narration(title=f"teleop: {Path(scenario.source).stem}", legend=LEGEND)
        # The page's keys and gamepad drive the joystick; B3-B5 and the re-checks in a worker thread
        # (wall time, as a person sees it); a refusal offers the fallback's guidance.
        scenario = replace(scenario, joystick=BrowserJoystick(key_labels=dict(KEY_LABELS)))
        scenario = with_state_machine(scenario, refinement="background", guidance=True)
        self.built = MakeSharedControlDiagram(scenario, meshcat, planner=self.planner, record=record, page=self.page)
        self.diagram = self.built.diagram
        self._recorder = self.diagram.GetSubsystemByName("joystick_recorder") if record is not None else None
        self.simulator = Simulator(self.diagram)
        self.context = self.simulator.get_mutable_context()
        self.built.initialize(self.context)
        self.status_lines: list[str] = []  # the caption as text, line by line (the log's and the tests')
        self.lag_s = 0.0  # how far the session is behind real time (set by its loop)
        self.max_lag_s = 0.0
        self.latencies_s: list[float] = []  # every activation request to ACTIVE (or refused), wall s
        self._notice_until = -1.0  # "nothing to abort" shown until this simulated time
        self._x_clicks = 0  # the X presses seen so far
        self._caption = None
        self._drawn = None  # the plan result drawn
        self._mode = "DEFAULT"
        self._task = None  # the task last active
        self._ghost = None  # the suggestion drawn
        X = self.built.handles.end_effector_frame.CalcPoseInWorld(self.built.handles.plant.GetMyContextFromRoot(self.context))
        nearest = min(self.planner.tasks().values(), key=lambda task: task.tsr.distance(X))
        visualization.frame_task(meshcat, nearest.tsr.X_0w.translation(), p_hand=X.translation(), shift=0.25)
        if hasattr(self.page, "overlay"):  # the caption box in the live page, fed by _publish
            self.page.overlay.set_html(overlay_html(self.narration, live_url=CAPTIONS_PATH, help_lines=HELP_LINES))
        self.simulator.Initialize()  # the visualizer draws the scene anew at its initialization: tinted after it
        self.diagram.ForcedPublish(self.context)
        visualization.tint_task_objects(meshcat, self.planner.model, list(self.planner.tasks()))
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
            self.status_lines[:] = visualization.status_lines(f"{caption.headline}\n{caption.detail}")
            self.narration.say(self.context.get_time(), caption)
            self._caption = caption
            self._publish()

    def _publish(self) -> None:
        """The captions to the live page's box (nothing waits for the browser: it fetches them)."""
        if hasattr(self.page, "overlay"):
            self.page.overlay.publish(self.narration.to_json(), self.narration.timeline(), self.lag_text())

    def lag_text(self) -> str:
        """The line that says the session is behind real time, and by how much ("" if it keeps up)."""
        if self.lag_s <= LAG_SHOWN_S:
            return ""
        return f"behind real time by {self.lag_s:.1f} s: this machine simulates slower than the clock (the arm moves slower than asked)"

    def set_lag(self, lag_s: float) -> None:
        """How far (wall s) the simulation is behind real time, from the session's loop."""
        shown = self.lag_text()
        self.lag_s, self.max_lag_s = float(lag_s), max(self.max_lag_s, float(lag_s))
        if self.lag_text() != shown:
            self._publish()

    def _checking(self, task_id: str) -> None:
        """The planner was asked (inside the state machine's update): say so. Nothing here waits for
        the browser: the time of this check is the activation latency the caption reports."""
        self._show(Caption(f"checking the {task_id} task...", "A1-A2: can the hand get there from here?", "checking"))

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
        if len(plans) > len(self.latencies_s) and status["activation_latency_s"] is not None:
            self.latencies_s.append(float(status["activation_latency_s"]))
        self._mode = status["mode"]
        self._task = status.get("task") or self._task
        if self.context.get_time() < self._notice_until and status["mode"] == "DEFAULT":
            self._show(Caption("DEFAULT: nothing to abort", "X aborts an active task; no task is active", "default"))
            return
        self._show(describe_status(status, self.built.handles, task=self._task, plan=self.planner.latest_json(), control_mode=self.control_mode()))

    def _draw_suggestion(self, suggestion: dict | None) -> None:
        """The ghost hand and the arrow from the refused hand while a suggestion is offered or taken."""
        if suggestion == self._ghost:
            return
        if suggestion is None:
            self.meshcat.Delete("explanation/suggestion")
        else:
            visualization.draw_suggestion(self.meshcat, self.planner.model, np.array(self.planner.requests[-1][0]), suggestion["q"])
        self._ghost = suggestion

    def _abort_clicks(self) -> int:
        name = KEY_LABELS["KeyX"]
        return self.page.GetButtonClicks(name) if name in self.page.GetButtonNames() else 0

    def advance(self, dt: float) -> None:
        """Simulates ``dt`` more seconds, then brings the page up to date (an X pressed while no task
        was active: "nothing to abort" for :data:`NOTICE_S`)."""
        active = self._mode == "ACTIVE"
        self.simulator.AdvanceTo(self.context.get_time() + dt)
        clicks = self._abort_clicks()
        if clicks > self._x_clicks and not active and self.status()["mode"] == "DEFAULT":
            self._notice_until = self.context.get_time() + NOTICE_S
        self._x_clicks = clicks
        self.update_page()

    def static_html(self) -> str:
        """The page now, as a self-contained snapshot with the session's captions over it."""
        return with_overlay(self.meshcat.StaticHtml(), self.narration, help_lines=HELP_LINES)

    def summary(self, wall_s: float, *, ended: str) -> dict:
        """What the session did: ``ended`` (why), wall and simulated seconds, tasks completed,
        activations, faults by kind (the joystick's bad samples and the page's dropped frames,
        ``sct_drake.station.live``) and the refused connections."""
        status = self.status()
        faults = add_counts(diagram_faults(self.built.diagram, self.context), self.page.faults() if hasattr(self.page, "faults") else {})
        return {
            "ended": ended,
            "wall_s": round(float(wall_s), 3),
            "sim_s": round(self.context.get_time(), 3),
            "tasks_completed": int(status["completed"]),
            "activations": int(status["activations"]),
            "checks": len(self.latencies_s),
            "activation_latency_ms": [round(value * 1e3, 1) for value in self.latencies_s],
            "max_behind_real_time_s": round(self.max_lag_s, 3),
            "faults": dict(sorted(faults.items())),
            "refused_connections": self.page.refused() if hasattr(self.page, "refused") else {},
        }

    def close(self) -> None:
        """Closes the joystick recording (what was recorded stays)."""
        if self._recorder is not None:
            self._recorder.close()


def make_teleop(scenario: Scenario, meshcat: Meshcat, *, page=None, record=None, planner=None, back_off: bool = True) -> TeleopSession:
    """A teleoperation session drawn on ``meshcat``: ``page``: where the input comes from (a
    :class:`~sct_drake.station.live.LiveGate`; default ``meshcat`` itself); ``record``: a path for the
    joystick recording (``sct_drake.systems.recording``); ``planner``: a ``PlanningSubsystem`` of
    the scenario (default: built here); ``back_off``: start back from a start within a task's
    activation distance."""
    return TeleopSession(scenario, meshcat, page=page, record=record, planner=planner, back_off=back_off)


class _StopRequests:
    """SIGINT and SIGTERM (caught while the session runs, in the main thread) or ``event`` set: a
    request to end the session at its next step. A second signal interrupts at once."""

    def __init__(self, event: threading.Event | None = None):
        self.event = event if event is not None else threading.Event()
        self.why = "stopped"
        self._previous = {}

    def __enter__(self) -> "_StopRequests":
        if threading.current_thread() is threading.main_thread():
            for number in (signal.SIGINT, signal.SIGTERM):
                self._previous[number] = signal.signal(number, self._on_signal)
        return self

    def _on_signal(self, number, frame) -> None:
        if self.event.is_set():
            raise KeyboardInterrupt
        self.why = signal.Signals(number).name
        self.event.set()

    def __exit__(self, *exc) -> None:
        for number, handler in self._previous.items():
            signal.signal(number, handler)


def start_viewer() -> Meshcat:
    """Drake's Meshcat behind the gate: this machine only, any free port, its own address not
    announced (the gate's is the one to open)."""
    drake_log = logging.getLogger("drake")
    level = drake_log.level
    drake_log.setLevel(logging.WARNING)
    try:
        return visualization.start_meshcat(0, host=LOOPBACK)
    finally:
        drake_log.setLevel(level)


def run_teleop(
    scenario: Scenario,
    *,
    port: int = 0,
    host: str = LOOPBACK,
    duration: float | None = None,
    record=None,
    planner=None,
    back_off: bool = True,
    log=print,
    warn=None,
    stop: threading.Event | None = None,
) -> dict:
    """Runs a session in real time until ``duration`` wall seconds, SIGINT or SIGTERM (in the main
    thread) or ``stop`` is set; returns its :meth:`TeleopSession.summary`, also logged as one line.
    The page is served by a :class:`~sct_drake.station.live.LiveGate` on ``host:port`` (``port`` 0: any
    free one); a ``host`` beyond this machine is said with a warning (``warn``, default ``log``).
    The simulation starts once a page is connected; without one the arm holds."""
    warn = warn or log
    with _StopRequests(stop) as requests:  # a signal while the session is built ends it once built
        meshcat = start_viewer()
        gate = LiveGate(meshcat, host=host, port=port)
        session = None
        try:
            if not is_loopback(host):
                warn(open_warning(host, drives=True))
            session = make_teleop(scenario, meshcat, page=gate, record=record, planner=planner, back_off=back_off)
            if record is not None:
                log(f"recording the joystick to {record}")
            log(f"open {gate.web_url()} in a browser")
            log(KEYS_TABLE)
            start = time.monotonic()
            ended = "an error"
            try:
                ended = _drive(session, gate, requests, lambda: duration is None or time.monotonic() - start < duration, log)
            except KeyboardInterrupt:  # a second signal while the session was ending
                ended = "SIGINT"
            finally:  # whatever ended it, the summary
                summary = session.summary(time.monotonic() - start, ended=ended)
                log(summary_line(summary))
            return summary
        finally:
            if session is not None:
                session.close()
            gate.close()


def _drive(session: TeleopSession, gate: LiveGate, requests: _StopRequests, time_left, log) -> str:
    """The session's loop: why it ended."""

    def ending() -> str | None:
        if requests.event.is_set():
            return requests.why
        if not time_left():
            return "duration reached"
        if not gate.alive():
            return "the live gate stopped"
        return None

    if gate.GetNumActiveConnections() == 0:
        log("waiting for the browser page (the simulation starts when it is open)")
    while (why := ending()) is None and gate.GetNumActiveConnections() == 0:
        requests.event.wait(0.1)
    session.simulator.set_target_realtime_rate(1.0)
    session.simulator.ResetStatistics()  # real time from here (not from the session's start: no catching up)
    wall_0, sim_0 = time.monotonic(), session.context.get_time()
    last, connected = None, True
    while why is None:
        session.advance(0.1)
        session.set_lag((time.monotonic() - wall_0) - (session.context.get_time() - sim_0))
        if session._caption != last:
            last = session._caption
            log(f"{last.headline}: {last.detail}" if last.detail else last.headline)
        if connected != (gate.GetNumActiveConnections() > 0):
            connected = not connected
            log("the browser page is back" if connected else "the browser page is gone: the arm holds until it is back")
        why = ending()
    return why


def add_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """The options of ``sct-drake teleop``; its help ends with the keys (:data:`KEYS_TABLE`)."""
    parser.description = (
        "Interactive shared control in the browser: open the printed URL (its token is what lets the page "
        "drive the arm). The session ends on --duration, Ctrl-C or SIGTERM with a one-line summary."
    )
    parser.formatter_class = argparse.RawDescriptionHelpFormatter  # the keys' table as it is
    parser.epilog = KEYS_TABLE
    parser.add_argument("scenario", help="scenario name (diagrams/NAME.yaml) or file")
    parser.add_argument("--port", type=arguments.port, default=0, help="the page's port (default: any free port)")
    parser.add_argument(
        "--host",
        type=host_address,
        default=LOOPBACK,
        metavar="ADDRESS",
        help="listen on ADDRESS (e.g. 0.0.0.0: every interface, to drive from another device; anyone who can "
        "reach it can see the scene, driving needs the token; default: %(default)s, this machine only)",
    )
    parser.add_argument("--duration", type=arguments.positive_seconds, help="stop after this many wall-clock seconds (default: until Ctrl-C)")
    parser.add_argument(
        "--record", type=arguments.output_file, metavar="FILE.csv", help="record the joystick to FILE.csv (replay it with simulate --joystick)"
    )
    parser.add_argument("--overwrite", action="store_true", help="--record: replace FILE.csv if it exists (refused otherwise)")
    parser.add_argument(
        "--from-start",
        action="store_true",
        help="start at the scenario's start configuration even within a task's activation distance "
        "(by default the arm first backs out of it, so that the user drives the approach)",
    )
    parser.set_defaults(run=run_command)
    return parser


def run_command(args) -> int:
    """``sct-drake teleop``: the options checked before anything is built (an existing ``--record``
    file is refused without ``--overwrite``), then :func:`run_teleop`; the log on stdout, warnings
    on stderr."""
    if args.record is not None and args.record.exists() and not args.overwrite:
        raise arguments.OptionError(f"--record {args.record}: the file exists; pass --overwrite to replace it")
    arguments.check_port_free(args.port)
    scenario = load_scenario(args.scenario)
    planner = PlanningSubsystem(scenario)  # refuses a start in collision before the page opens
    run_teleop(
        scenario,
        port=args.port,
        host=args.host,
        duration=args.duration,
        record=args.record,
        planner=planner,
        back_off=not args.from_start,
        log=lambda m: print(m, flush=True),
        warn=lambda m: print(m, file=sys.stderr, flush=True),
    )
    return 0
