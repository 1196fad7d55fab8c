"""Guidance to the fallback's suggestion in default mode (sct_drake.systems.guidance):
the state machine alone with its inputs fixed (FixValue), on the bench's first refused Mug start
(the demo's), the Automaton taking it, and the closed loop from that start to the completed task;
the null-space posture while guided (GuidancePosture, its status fixed) and in the diagram."""

import dataclasses
import math
import time

import numpy as np
import pytest
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator

from sct_drake.experiments.beyond.suggest import infeasible_starts
from sct_drake.experiments.table2.bench import TASKS, TaskBench
from sct_drake.geometry.interpolation import slerp_pose
from sct_drake.planning import PlanningSubsystem
from sct_drake.scene.joysticks import AutomatonJoystick
from sct_drake.scene.scenario import replace, with_state_machine
from sct_drake.scene.scenario import replace as replace_fields
from sct_drake.scene.settings import StateMachineSettings
from sct_drake.systems.automaton import Automaton
from sct_drake.systems.guidance import REST_FRACTION, SEARCH_DELAY_S, GuidancePosture
from sct_drake.systems.hand import HAND_MOVING
from sct_drake.systems.shared_control import Mode, SharedControlStateMachine

PERIOD = StateMachineSettings().period


@pytest.fixture(scope="module")
def bench():
    return TaskBench(TASKS["mug"])


@pytest.fixture(scope="module")
def refused_start(bench):
    """The demo's refused Mug start: (arm configuration, full configuration)."""
    connector = bench.planner.connector
    connector.set_configuration(bench.q_default)
    draw, q_full, _ = next((d, q, f) for d, q, f in infeasible_starts(bench, 5, 0) if connector.check_configuration(d.q_arm) is None)
    return np.array(draw.q_arm), q_full


class Machine:
    """The state machine alone (guidance on), its inputs fixed; ``step(n)`` runs n updates."""

    def __init__(self, planner, q_full, **kwargs):
        self.planner, self.plant = planner, planner.model.plant
        self.handles = planner.model.handles
        kwargs = {"guidance": True} | kwargs
        self.fsm = SharedControlStateMachine(planner, self.handles, initial_pose=self.ee_pose(q_full), **kwargs)
        self.context = self.fsm.CreateDefaultContext()
        self.set(q=q_full, axes=np.zeros(3), twist=np.zeros(6), abort=0.0, guide=0.0)
        self.fsm.GetInputPort("hand_state").FixValue(self.context, [HAND_MOVING])
        self.simulator = Simulator(self.fsm, self.context)
        self.updates = 0

    def ee_pose(self, q_full) -> RigidTransform:
        context = self.plant.CreateDefaultContext()
        self.plant.SetPositions(context, q_full)
        return self.handles.end_effector_frame.CalcPoseInWorld(context)

    def set(self, *, q=None, axes=None, twist=None, abort=None, guide=None):
        ports = {
            "joystick_axes": axes,
            "joystick_twist": twist,
            "abort": None if abort is None else [abort],
            "guide": None if guide is None else [guide],
        }
        if q is not None:
            ports["plant_state"] = np.concatenate([q, np.zeros(self.plant.num_velocities())])
        for name, value in ports.items():
            if value is not None:
                self.fsm.GetInputPort(name).FixValue(self.context, np.asarray(value, dtype=float))

    def step(self, n: int = 1):
        for _ in range(n):
            self.updates += 1
            self.simulator.AdvanceTo((self.updates - 0.5) * self.fsm.period)
        return self.fsm.machine_state(self.context)

    def status(self) -> dict:
        return self.fsm.GetOutputPort("status").Eval(self.context)

    def offered(self):
        """Steps until the search's suggestion is offered (deferred: SEARCH_DELAY_S after the refusal)."""
        state = self.step()
        assert state.mode is Mode.DEFAULT and state.reason is not None and state.guidance.phase == "searching"
        self.step(round(SEARCH_DELAY_S / PERIOD) + 1)
        assert self.status()["guidance"]["phase"] == "offered"
        return self.fsm.machine_state(self.context)

    def guiding(self):
        """Offered, then a press of guide (and its release): the guidance started."""
        self.offered()
        self.set(guide=1.0)
        state = self.step()
        self.set(guide=0.0)
        assert state.guidance.phase == "guiding"
        return state

    def commanded_to_the_suggestion(self, max_updates: int = 400):
        """Guiding with axis 0 at full deflection until the command reaches the suggestion
        (progress 1); the arm is left where it was."""
        self.guiding()
        self.set(axes=[1.0, 0.0, 0.0])
        for _ in range(max_updates):
            state = self.step()
            if state.guidance.progress >= 1.0:
                return state
        raise AssertionError(f"the command did not reach the suggestion in {max_updates} updates")


def _full(bench, q_full, q_arm) -> np.ndarray:
    q = np.array(q_full, dtype=float)
    q[bench.arm_indices] = q_arm
    return q


def test_a_refusal_starts_the_search_and_offers_its_suggestion_in_the_status(bench, refused_start):
    _, q_full = refused_start
    machine = Machine(bench.planner, q_full)
    machine.step()
    status = machine.status()
    assert status["reason"]["task"] == bench.task_id and status["guidance"]["phase"] == "searching" and status["suggestion"] is None
    machine.step(round(SEARCH_DELAY_S / PERIOD) - 2)
    assert machine.status()["guidance"]["phase"] == "searching"  # in force SEARCH_DELAY_S of simulated time later
    machine.step(3)
    status = machine.status()
    assert status["guidance"]["phase"] == "offered" and status["guidance"]["search_s"] == pytest.approx(SEARCH_DELAY_S, abs=PERIOD)
    suggestion = status["suggestion"]
    assert set(suggestion) >= {"xyz", "rpy", "q", "displacement_m", "rotation_rad", "time_s"} and 0 < suggestion["displacement_m"] <= 0.3
    assert machine.fsm.machine_state(machine.context).mode is Mode.DEFAULT


def test_without_guidance_a_refusal_starts_no_search(bench, refused_start):
    _, q_full = refused_start
    machine = Machine(bench.planner, q_full, guidance=False)
    machine.set(guide=1.0)
    state = machine.step(round(SEARCH_DELAY_S / PERIOD) + 5)
    assert state.reason is not None and state.guidance is None and machine.status()["suggestion"] is None
    assert len(state.plans) == 1


def test_guidance_moves_the_command_toward_the_suggestion_at_the_joystick_speed(bench, refused_start):
    _, q_full = refused_start
    machine = Machine(bench.planner, q_full)
    state = machine.guiding()
    X_start, X_goal = state.guidance.X_start, state.guidance.suggestion.pose
    fsm = machine.fsm
    length = max(
        np.linalg.norm(X_goal.translation() - X_start.translation()) / fsm.max_linear_speed,
        math.acos(np.clip((np.trace(X_start.rotation().inverse().multiply(X_goal.rotation()).matrix()) - 1) / 2, -1, 1)) / fsm.max_angular_speed,
    )
    machine.set(axes=[0.5, 0.0, 0.0], twist=[0, 0, 0, 0.5 * fsm.max_linear_speed, 0, 0])  # the twist is not applied
    state = machine.step(4)
    assert state.guidance.phase == "guiding"
    assert state.guidance.progress == pytest.approx(4 * 0.5 * PERIOD / length, rel=1e-9)
    np.testing.assert_allclose(state.X_command.GetAsMatrix4(), slerp_pose(X_start, X_goal, state.guidance.progress).GetAsMatrix4(), atol=1e-12)
    moved = np.linalg.norm(state.X_command.translation() - X_start.translation())
    assert moved <= 4 * 0.5 * fsm.max_linear_speed * PERIOD + 1e-12  # at most half the speed limit: the joystick's half deflection
    toward = (X_goal.translation() - X_start.translation()) / np.linalg.norm(X_goal.translation() - X_start.translation())
    np.testing.assert_allclose(state.X_command.translation() - X_start.translation(), moved * toward, atol=1e-9)
    machine.set(axes=[1.0, 0.0, 0.0])
    before = state.guidance.progress
    state = machine.step(2)
    assert state.guidance.progress - before == pytest.approx(2 * PERIOD / length, rel=1e-9)  # full deflection: twice as fast


def test_releasing_the_joystick_stops_the_guidance_where_it_is(bench, refused_start):
    _, q_full = refused_start
    machine = Machine(bench.planner, q_full)
    machine.guiding()
    machine.set(axes=[1.0, 0.0, 0.0])
    state = machine.step(3)
    X_held, progress = state.X_command, state.guidance.progress
    machine.set(axes=np.zeros(3))
    state = machine.step(5)
    assert state.guidance.phase == "guiding" and state.guidance.progress == progress
    np.testing.assert_array_equal(state.X_command.GetAsMatrix4(), X_held.GetAsMatrix4())


@pytest.mark.slow
@pytest.mark.parametrize("other", ["axis 1", "axis 2", "axis 0 back", "abort"])
def test_any_other_input_or_abort_leaves_the_guidance_at_once(bench, refused_start, other):
    _, q_full = refused_start
    machine = Machine(bench.planner, q_full)
    machine.guiding()
    machine.set(axes=[1.0, 0.0, 0.0])
    state = machine.step(3)
    X_left = state.X_command
    speed = machine.fsm.max_linear_speed
    inputs = {
        "axis 1": dict(axes=[1.0, 1.0, 0.0], twist=[0, 0, 0, speed, speed, 0]),
        "axis 2": dict(axes=[0.0, 0.0, -1.0], twist=[0, 0, 0, 0, 0, -speed]),
        "axis 0 back": dict(axes=[-1.0, 0.0, 0.0], twist=[0, 0, 0, -speed, 0, 0]),
        "abort": dict(axes=np.zeros(3), twist=np.zeros(6), abort=1.0),
    }[other]
    machine.set(**inputs)
    state = machine.step()
    assert state.guidance.phase == "offered" and state.guidance.left == 1 and state.mode is Mode.DEFAULT
    # The user's own command in the same update: the twist integrated from where the guidance left.
    expected = X_left.translation() + np.asarray(inputs["twist"][3:]) * PERIOD
    np.testing.assert_allclose(state.X_command.translation(), expected, atol=1e-12)
    assert machine.status()["suggestion"] is not None  # still offered: a new press starts again


def test_a_guide_press_is_its_rising_edge_and_a_bad_sample_is_not_pressed(bench, refused_start):
    _, q_full = refused_start
    machine = Machine(bench.planner, q_full)
    machine.set(guide=1.0)  # held from before the offer: not a press
    machine.step(round(SEARCH_DELAY_S / PERIOD) + 5)
    assert machine.status()["guidance"]["phase"] == "offered"
    machine.set(guide=float("nan"))
    state = machine.step(2)
    assert state.guidance.phase == "offered" and machine.fsm.GetOutputPort("faults").Eval(machine.context).get("buttons_invalid") == 2
    machine.set(guide=1.0)
    assert machine.step().guidance.phase == "guiding"


def test_arriving_at_the_suggestion_rechecks_the_task_and_activates_it(bench, refused_start):
    _, q_full = refused_start
    machine = Machine(bench.planner, q_full)
    state = machine.commanded_to_the_suggestion()
    suggestion = state.guidance.suggestion
    np.testing.assert_allclose(state.X_command.GetAsMatrix4(), suggestion.pose.GetAsMatrix4(), atol=1e-9)
    assert state.guidance.phase == "guiding" and len(state.plans) == 1  # the EE is still at the refused pose: not arrived
    machine.set(q=_full(bench, q_full, suggestion.q))  # the arm at the suggestion's configuration ...
    state = machine.step()
    assert state.guidance.phase == "guiding" and len(state.plans) == 1  # ... having moved there since the last update: not at rest
    state = machine.step()  # at rest there: arrived
    assert state.mode is Mode.ACTIVE and state.guidance is None and "guided" in state.visited
    assert len(state.plans) == 2 and not state.plans[0].feasible and state.plans[1].feasible
    assert machine.status()["guidance"] is None and machine.status()["task"] == bench.task_id


@pytest.mark.slow
def test_the_guidance_arrives_only_once_the_measured_ee_is_at_rest_within_the_tolerance(bench, refused_start):
    """The arm lags the command: within the tolerance but still moving is not there yet."""
    _, q_full = refused_start
    machine = Machine(bench.planner, q_full)
    state = machine.commanded_to_the_suggestion()
    suggestion = state.guidance.suggestion
    rest_step = REST_FRACTION * machine.fsm.max_linear_speed * PERIOD  # what the EE may move in one update at rest
    swaying = [_full(bench, q_full, np.asarray(suggestion.q) + offset) for offset in (0.002, -0.002)]
    sway = np.linalg.norm(machine.ee_pose(swaying[0]).translation() - machine.ee_pose(swaying[1]).translation())
    assert sway > rest_step
    for k in range(4):  # near the suggestion, within the tolerance, but moving every update
        machine.set(q=swaying[k % 2])
        state = machine.step()
        error = np.linalg.norm(machine.ee_pose(swaying[k % 2]).translation() - suggestion.pose.translation())
        assert error < state.guidance.tolerances.transition_position_m and state.guidance.phase == "guiding"
    machine.set(q=swaying[1])  # held still: at rest
    state = machine.step()
    assert state.guidance is None and "guided" in state.visited


def test_the_background_search_never_blocks_the_update(bench, refused_start):
    _, q_full = refused_start
    settings = dataclasses.replace(StateMachineSettings(), refinement="background")
    machine = Machine(bench.planner, q_full, settings=settings, worker_planner=PlanningSubsystem(bench.scenario))
    started = time.perf_counter()
    state = machine.step()
    refusal_s = time.perf_counter() - started
    assert state.guidance.phase == "searching"
    search_s = None
    for _ in range(500):
        state = machine.step()
        if state.guidance.phase != "searching":
            search_s = state.guidance.search_s
            break
        time.sleep(0.01)
    assert state.guidance.phase == "offered" and search_s is not None
    # The refusing update took the check's time only; the search (its wall time) ran in the worker.
    assert machine.status()["update_ms"]["max"] < 1e3 * refusal_s + 50.0
    assert state.guidance.suggestion.time_s > 0.0


def _automaton_outputs(bench, status, q_full):
    automaton = Automaton(bench.planner, bench.planner.model.handles, bench.task_id)
    context = automaton.CreateDefaultContext()
    automaton.GetInputPort("status").FixValue(context, status)
    automaton.GetInputPort("plant_state").FixValue(context, np.concatenate([q_full, np.zeros(bench.planner.model.plant.num_velocities())]))
    return automaton.GetOutputPort("axes").Eval(context).copy(), automaton.GetOutputPort("guide").Eval(context)[0]


@pytest.mark.parametrize(
    "phase, axes, guide", [("searching", [0, 0, 0], 0.0), ("offered", [0, 0, 0], 1.0), ("guiding", [1, 0, 0], 0.0), ("none", [0, 0, 0], 0.0)]
)
def test_the_automaton_presses_guide_when_offered_and_pushes_until_it_arrives(bench, refused_start, phase, axes, guide):
    _, q_full = refused_start
    status = {
        "mode": "DEFAULT",
        "activations": 0,
        "completed": 0,
        "visited": [],
        "reason": {"task": bench.task_id},
        "guidance": {"phase": phase, "task": bench.task_id},
    }
    got_axes, got_guide = _automaton_outputs(bench, status, q_full)
    np.testing.assert_array_equal(got_axes, axes)
    assert got_guide == guide
    status["guidance"]["task"] = "another"  # another task's guidance is not its own
    other_axes, other_guide = _automaton_outputs(bench, status, q_full)
    np.testing.assert_array_equal(other_axes, np.zeros(3))
    assert other_guide == 0.0


@pytest.mark.slow
def test_from_the_refused_mug_start_the_automaton_takes_the_guidance_and_completes_the_task(bench, refused_start):
    from sct_drake.apps.simulation import RunOptions, run_simulation

    q_arm, _ = refused_start
    scenario = replace(
        bench.scenario, robot=dataclasses.replace(bench.scenario.robot, start_configuration=[float(v) for v in q_arm], start_pose=None)
    )
    report = run_simulation(
        with_state_machine(replace_fields(scenario, joystick=AutomatonJoystick(task=bench.task_id)), guidance=True),
        RunOptions(name="mug_refused", time_limit=30.0),
    )
    assert report.plan_results[0].feasible is False  # refused where it started
    assert report.success and report.details["collision"] is None
    assert report.states[0] == "guided" and report.states[-1] == "completed"
    # Checked again where the arm came to rest, at the suggestion (its posture held): one round.
    assert report.states.count("guided") == 1 and len(report.plan_results) == 2 and report.plan_results[1].feasible


def test_the_caption_says_the_search_the_suggestion_in_words_and_the_guidance():
    from sct_drake.station.explanation import describe_status

    reason = {"kind": "collision", "detail": "edan::edan_palm penetrates table::table by 3.0 mm", "bodies": [], "task": "mug", "failed_step": "A1"}
    suggestion = {
        "xyz": [0.5, 0.1, 0.9],
        "rpy": [0.0, 0.0, 0.0],
        "q": [0.0] * 7,
        "displacement_m": 0.05,
        "rotation_rad": 0.0,
        "time_s": 0.4,
        "offset_xyz": [0.0, 0.03, 0.04],
        "distance_m": 0.05,
        "source": "user",
    }
    status = {"mode": "DEFAULT", "reason": reason, "visited": [], "activation_latency_s": None}
    searching = describe_status(status | {"guidance": {"phase": "searching", "task": "mug"}})
    assert searching.kind == "refused" and "looking for a place nearby" in searching.detail
    offered = describe_status(status | {"guidance": {"phase": "offered", "task": "mug"}, "suggestion": suggestion})
    assert "feasible from 3 cm to the left and 4 cm higher" in offered.detail and "press guide" in offered.detail
    guiding = describe_status(status | {"guidance": {"phase": "guiding", "task": "mug", "progress": 0.5}, "suggestion": suggestion})
    assert guiding.kind == "guiding" and guiding.headline == "DEFAULT: guiding the hand to where the mug task is feasible"
    none = describe_status(status | {"guidance": {"phase": "none", "task": "mug", "reason": "nothing within 0.3 m"}})
    assert "no place nearby found (nothing within 0.3 m)" in none.detail


@pytest.mark.slow
def test_in_teleop_the_ghost_is_drawn_on_refusal_and_g_then_w_guide_the_hand_to_the_task(bench, refused_start):
    from meshcat_input import press_key
    from pydrake.geometry import Meshcat, MeshcatParams

    from sct_drake.apps.teleop import make_teleop

    q_arm, _ = refused_start
    scenario = replace(
        bench.scenario, robot=dataclasses.replace(bench.scenario.robot, start_configuration=[float(v) for v in q_arm], start_pose=None)
    )
    meshcat = Meshcat(MeshcatParams(port=0))
    session = make_teleop(scenario, meshcat, back_off=False)
    deadline = time.monotonic() + 30.0
    while session.status().get("suggestion") is None and time.monotonic() < deadline:  # the search runs in the worker thread
        session.advance(0.1)
        time.sleep(0.02)
    assert session.status()["guidance"]["phase"] == "offered"
    assert meshcat.HasPath("/drake/explanation/suggestion/ghost") and "press guide" in session._caption.detail
    press_key(meshcat, "KeyG")
    session.advance(0.1)
    assert session.status()["guidance"]["phase"] == "guiding" and session._caption.kind == "guiding"
    for _ in range(200):  # W held (pressed again and again) while guided; G again if refused where it arrived
        status = session.status()
        if status["mode"] == "ACTIVE":
            break
        press_key(meshcat, "KeyG" if (status["guidance"] or {}).get("phase") == "offered" else "KeyW")
        session.advance(0.2)
        time.sleep(0.01 if (status["guidance"] or {}).get("phase") == "searching" else 0.0)
    status = session.status()
    assert status["mode"] == "ACTIVE" and "guided" in status["visited"] and status["task"] == bench.task_id
    assert not meshcat.HasPath("/drake/explanation/suggestion/ghost")  # the ghost is gone once activated


# -- the null-space posture while guided (GuidancePosture) ---------------------------------------
Q_DEFAULT = np.array([0.1, -0.2, 0.3, 0.4, -0.5, 0.6, 0.7])
Q_SUGGESTED = np.array([0.5, 0.4, -0.3, 1.2, 0.1, -0.6, 0.2])


class Posture:
    """A GuidancePosture alone, its status fixed; ``step(n)`` runs n updates."""

    def __init__(self, connect: bool = True):
        self.system = GuidancePosture(Q_DEFAULT, period=PERIOD)
        self.context = self.system.CreateDefaultContext()
        if connect:
            self.set({})
        self.simulator = Simulator(self.system, self.context)
        self.updates = 0

    def set(self, status: dict) -> None:
        self.system.GetInputPort("status").FixValue(self.context, status)

    def step(self, n: int = 1) -> np.ndarray:
        for _ in range(n):
            self.updates += 1
            self.simulator.AdvanceTo((self.updates - 0.5) * PERIOD)
        return self.system.GetOutputPort("nullspace_posture").Eval(self.context).copy()


def _status(phase, q=Q_SUGGESTED) -> dict:
    return {
        "mode": "DEFAULT",
        "guidance": None if phase is None else {"phase": phase, "task": "mug"},
        "suggestion": None if q is None else {"q": list(q), "xyz": [0.5, 0.0, 0.9]},
    }


def test_the_posture_is_the_start_configuration_until_the_guidance_starts():
    posture = Posture()
    np.testing.assert_array_equal(posture.system.GetOutputPort("nullspace_posture").Eval(posture.context), Q_DEFAULT)
    for phase in (None, "searching", "offered", "none"):  # offered: shown, not taken
        posture.set(_status(phase, None if phase in (None, "searching") else Q_SUGGESTED))
        np.testing.assert_array_equal(posture.step(3), Q_DEFAULT)


def test_guided_the_posture_is_the_suggestion_s_configuration_and_it_holds_after_the_arrival():
    posture = Posture()
    posture.set(_status("guiding"))
    np.testing.assert_array_equal(posture.step(), Q_SUGGESTED)  # the first update that sees the guidance
    posture.set(_status(None, None))  # arrived: the guidance is over, the task checked and activated there
    np.testing.assert_array_equal(posture.step(5), Q_SUGGESTED)
    posture.set(_status("offered", -Q_SUGGESTED))  # another suggestion, offered only
    np.testing.assert_array_equal(posture.step(2), Q_SUGGESTED)
    posture.set(_status("guiding", -Q_SUGGESTED))  # ... and taken
    np.testing.assert_array_equal(posture.step(), -Q_SUGGESTED)


@pytest.mark.parametrize("q", [np.full(7, np.nan), np.ones(6), ["a"] * 7, None])
def test_a_bad_suggested_configuration_leaves_the_posture_as_it_was(q):
    posture = Posture()
    posture.set(_status("guiding", q))
    np.testing.assert_array_equal(posture.step(2), Q_DEFAULT)


def test_without_a_status_connected_the_posture_holds():
    posture = Posture(connect=False)
    np.testing.assert_array_equal(posture.step(3), Q_DEFAULT)


@pytest.mark.parametrize("kwargs", [{"q_default": [np.nan] * 7}, {"q_default": np.zeros((2, 7))}, {"period": 0.0}, {"period": np.inf}])
def test_bad_posture_arguments_are_refused(kwargs):
    arguments = {"q_default": Q_DEFAULT, "period": PERIOD} | kwargs
    with pytest.raises(ValueError):
        GuidancePosture(arguments.pop("q_default"), **arguments)


def test_with_guidance_the_diagram_feeds_the_state_machine_s_status_to_the_impedance_controller_s_posture(bench):
    from sct_drake.station.diagram import MakeSharedControlDiagram

    guided = MakeSharedControlDiagram(with_state_machine(bench.scenario, guidance=True), planner=bench.planner).diagram
    posture = guided.GetSubsystemByName("nullspace_posture")
    assert isinstance(posture, GuidancePosture)
    context = guided.CreateDefaultContext()
    np.testing.assert_array_equal(
        posture.GetOutputPort("nullspace_posture").Eval(posture.GetMyContextFromRoot(context)), bench.scenario.robot.start_configuration
    )
    # Without guidance and without the virtual walls' hold the posture is a constant.
    unwalled = dataclasses.replace(bench.scenario, virtual_walls=False)
    plain = MakeSharedControlDiagram(unwalled, planner=PlanningSubsystem(unwalled)).diagram
    assert not isinstance(plain.GetSubsystemByName("nullspace_posture"), GuidancePosture)
