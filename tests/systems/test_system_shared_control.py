"""SharedControlStateMachine alone: inputs fixed (plant state from the planning plant, joystick
twist and axes, abort, hand state), the periodic unrestricted update driven by a Simulator on the
system alone. One PlanningSubsystem per scenario for the module."""

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from machine_harness import Machine
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.systems.analysis import Simulator

from sct_drake.geometry.constraints import GuidanceConstraint, SweptRegionConstraint
from sct_drake.geometry.interpolation import rotation_angle
from sct_drake.planning import PlanningSubsystem
from sct_drake.scene.joysticks import ExternalJoystick
from sct_drake.scene.scenario import load_scenario
from sct_drake.scene.scenario import replace as replace_fields
from sct_drake.scene.settings import StateMachineSettings
from sct_drake.systems.hand import HAND_CLOSED, HAND_MOVING, HAND_OPEN
from sct_drake.systems.shared_control import Mode

PERIOD = StateMachineSettings().period
RETRY_DISTANCE_M = StateMachineSettings().retry_distance_m


@pytest.fixture(scope="module")
def mug_planner():
    return PlanningSubsystem(load_scenario("mug_table"))


@pytest.fixture(scope="module")
def sideboard_planner():
    return PlanningSubsystem(load_scenario("container_sideboard"))


def _with_object_moved(planner, object_id: str, offset) -> np.ndarray:
    """The start configuration with a free object translated by ``offset``."""
    plant = planner.model.plant
    context = plant.CreateDefaultContext()
    body = plant.get_body(plant.GetBodyIndices(planner.model.handles.objects[object_id])[0])
    X = plant.GetFreeBodyPose(context, body)
    plant.SetFreeBodyPose(context, body, RigidTransform(X.rotation(), X.translation() + np.asarray(offset)))
    return plant.GetPositions(context)


def _assert_same_pose(X_a, X_b, atol=1e-12):
    np.testing.assert_allclose(X_a.GetAsMatrix4(), X_b.GetAsMatrix4(), atol=atol)


# -- start and activation -------------------------------------------------------------------------
def test_the_machine_starts_in_default_mode_at_the_initial_pose(mug_planner):
    machine = Machine(mug_planner)
    assert machine.state().mode is Mode.DEFAULT
    assert machine.output("mode")[0] == Mode.DEFAULT.value
    assert machine.output("reason") is None
    assert machine.output("hand_command")[0] == 0.0
    _assert_same_pose(machine.output("commanded_pose"), machine.X_start)


def test_near_the_mug_one_update_activates_its_task_at_the_activation_pose(mug_planner):
    machine = Machine(mug_planner)
    state = machine.step()
    assert state.mode is Mode.ACTIVE
    assert machine.output("mode")[0] == Mode.ACTIVE.value
    assert len(machine.plans()) == 1 and machine.plans()[0].feasible
    status = machine.output("status")
    assert status["task"] == "mug" and status["sct_state"] == "approach" and status["activations"] == 1
    assert list(state.visited) == ["approach"]
    sct = state.sct
    # The first state's guidance starts at the activation pose, which is where the EE is.
    _assert_same_pose(sct.X_activation, machine.X_start, atol=1e-9)
    _assert_same_pose(machine.output("commanded_pose"), sct.X_activation)
    assert machine.output("hand_command")[0] == 0.0  # approach: open hand
    _assert_same_pose(status["target"], sct.states[0].constraint.X_goal)


def test_axis_zero_advances_along_the_approach_guidance_at_the_user_speed(mug_planner):
    machine = Machine(mug_planner)
    machine.step()
    sct = machine.state().sct
    guidance = sct.states[0].constraint
    X_a, X_b = guidance.X_start, guidance.X_goal
    duration = max(
        np.linalg.norm(X_b.translation() - X_a.translation()) / machine.fsm.max_linear_speed,
        rotation_angle(X_a.rotation(), X_b.rotation()) / machine.fsm.max_angular_speed,
    )
    machine.set_inputs(axes=[0.5, 0.0, 0.0])
    state = machine.step(3)
    assert math.isclose(state.progress, 3 * 0.5 * PERIOD / duration, rel_tol=1e-12)
    _assert_same_pose(state.X_command, guidance.pose_at(state.progress))
    # Pulling back moves back along the guidance, not past its start.
    machine.set_inputs(axes=[-1.0, 0.0, 0.0])
    state = machine.step(5)
    assert state.progress == 0.0
    _assert_same_pose(state.X_command, X_a)


# -- refusal and retry ----------------------------------------------------------------------------
def test_behind_the_sideboard_the_task_is_refused_with_a_reason_that_names_the_sideboard(sideboard_planner):
    machine = Machine(sideboard_planner)
    state = machine.step()
    assert state.mode is Mode.DEFAULT
    reason = machine.output("reason")
    assert reason["task"] == "container" and reason["failed_step"] == "A1"
    assert reason["kind"] == "collision"
    assert "shelf::sideboard" in reason["bodies"] and "sideboard" in reason["detail"]
    assert machine.output("status")["reason"] == reason
    assert len(machine.plans()) == 1


def test_a_refused_task_is_not_planned_again_from_the_same_pose(sideboard_planner):
    machine = Machine(sideboard_planner)
    machine.step()
    state = machine.step(3)
    assert len(machine.plans()) == 1
    assert state.mode is Mode.DEFAULT and state.reason is not None


def test_moving_the_ee_beyond_the_retry_distance_asks_the_planner_again(sideboard_planner):
    machine = Machine(sideboard_planner)
    machine.step()
    arm = machine.handles.arm_position_indices
    task = sideboard_planner.tasks_at(machine.q_start)["container"]

    def moved(delta):
        q = machine.q_start.copy()
        q[arm[0]] += delta
        X = machine.ee_pose(q)
        return q, float(np.linalg.norm(X.translation() - machine.X_start.translation())), task.tsr.distance(X)

    q_near, distance_near, _ = moved(0.03)
    assert distance_near < RETRY_DISTANCE_M
    machine.set_inputs(q=q_near)
    machine.step(2)
    assert len(machine.plans()) == 1
    q_far, distance_far, tsr_distance = moved(0.1)
    assert distance_far > RETRY_DISTANCE_M and tsr_distance < task.template.activation_distance
    machine.set_inputs(q=q_far)
    machine.step()
    assert len(machine.plans()) == 2


def test_an_object_moved_more_than_a_centimetre_asks_the_planner_again(sideboard_planner):
    machine = Machine(sideboard_planner)
    machine.step()
    machine.set_inputs(q=_with_object_moved(sideboard_planner, "container", [0.0, 0.0, 0.005]))  # settling, not a new scene
    machine.step()
    assert len(machine.plans()) == 1
    machine.set_inputs(q=_with_object_moved(sideboard_planner, "container", [0.0, 0.0, 0.015]))
    machine.step()
    assert len(machine.plans()) == 2


# -- default mode ---------------------------------------------------------------------------------
def test_default_mode_integrates_the_linear_twist_into_the_commanded_pose(mug_planner):
    q_far = _with_object_moved(mug_planner, "mug", [0.0, 1.5, 0.0])  # no task in reach
    machine = Machine(mug_planner, q=q_far)
    v = np.array([0.1, -0.05, 0.02])
    machine.set_inputs(twist=np.concatenate([np.zeros(3), v]))
    state = machine.step(4)
    assert state.mode is Mode.DEFAULT and len(machine.plans()) == 0
    np.testing.assert_allclose(state.X_command.translation(), machine.X_start.translation() + 4 * PERIOD * v, atol=1e-12)
    assert rotation_angle(state.X_command.rotation(), machine.X_start.rotation()) < 1e-12


def test_default_mode_integrates_the_angular_twist_about_the_ee(mug_planner):
    q_far = _with_object_moved(mug_planner, "mug", [0.0, 1.5, 0.0])
    machine = Machine(mug_planner, q=q_far)
    machine.set_inputs(twist=[0.0, 0.0, 0.5, 0.0, 0.0, 0.0])
    state = machine.step(4)
    expected = RollPitchYaw(0.0, 0.0, 4 * PERIOD * 0.5).ToRotationMatrix() @ machine.X_start.rotation()
    assert rotation_angle(state.X_command.rotation(), expected) < 1e-9
    np.testing.assert_allclose(state.X_command.translation(), machine.X_start.translation(), atol=1e-12)


# -- active mode: abort and hand transitions ------------------------------------------------------
def test_the_abort_button_returns_to_default_mode(mug_planner):
    machine = Machine(mug_planner)
    machine.step()
    X_active = machine.state().X_command
    machine.set_inputs(abort=1.0)
    state = machine.step()
    assert state.mode is Mode.DEFAULT
    assert machine.output("mode")[0] == Mode.DEFAULT.value
    assert state.visited[-1] == "aborted" and state.completed == 0
    _assert_same_pose(state.X_command, X_active)


def test_the_abort_button_is_ignored_in_default_mode(mug_planner):
    q_far = _with_object_moved(mug_planner, "mug", [0.0, 1.5, 0.0])
    machine = Machine(mug_planner, q=q_far)
    machine.set_inputs(abort=1.0, twist=[0, 0, 0, 0.1, 0, 0])
    state = machine.step(2)
    assert state.mode is Mode.DEFAULT and "aborted" not in state.visited
    np.testing.assert_allclose(state.X_command.translation()[0], machine.X_start.translation()[0] + 2 * PERIOD * 0.1, atol=1e-12)


def test_the_close_hand_state_waits_for_hand_closed_then_moves_on(mug_planner):
    machine = Machine(mug_planner)
    machine.step()
    sct = machine.state().sct
    close = sct.state_names.index("close_hand")
    machine.fsm.set_machine_state(machine.context, replace(machine.state(), state_index=close, progress=0.0))
    for hand_state in (HAND_MOVING, HAND_OPEN):
        machine.set_inputs(hand_state=hand_state)
        state = machine.step()
        assert state.mode is Mode.ACTIVE and state.state_index == close, hand_state
        assert machine.output("hand_command")[0] == 1.0
    machine.set_inputs(hand_state=HAND_CLOSED)
    state = machine.step()
    assert sct.state_names[state.state_index] == "lift"
    assert state.visited[-1] == "lift" and state.progress == 0.0
    assert machine.output("hand_command")[0] == 1.0
    assert machine.output("status")["sct_state"] == "lift"
    _assert_same_pose(state.X_command, sct.states[state.state_index].constraint.pose_at(np.array(state.b), 0.0))


# -- active mode: the command satisfies the active constraint -------------------------------------
@pytest.fixture(scope="module")
def activated(mug_planner):
    """A machine activated on the mug once; the examples restart from its state."""
    machine = Machine(mug_planner)
    machine.step()
    assert machine.state().mode is Mode.ACTIVE
    return machine.fsm, machine.state()


axes_strategy = st.lists(st.tuples(*(st.floats(-1.0, 1.0) for _ in range(3))), min_size=1, max_size=8)


@pytest.mark.slow
@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(state_index=st.integers(0, 4), progress=st.floats(0.0, 1.0), axes_sequence=axes_strategy)
def test_in_active_mode_the_commanded_pose_always_satisfies_the_active_constraint(mug_planner, activated, state_index, progress, axes_sequence):
    fsm, state = activated
    machine = Machine(mug_planner, fsm=fsm)
    fsm.set_machine_state(machine.context, replace(state, state_index=state_index, progress=progress))
    for axes in axes_sequence:
        machine.set_inputs(axes=axes)
        state_now = machine.step()
        assert state_now.mode is Mode.ACTIVE
        active = fsm.active_state(state_now)
        assert isinstance(active.constraint, (GuidanceConstraint, SweptRegionConstraint))
        X = machine.output("commanded_pose")
        assert active.constraint.contains(X, tolerance=1e-6), (active.name, axes)
        assert 0.0 <= state_now.progress <= 1.0


def test_after_an_abort_the_task_is_not_activated_again_from_the_same_pose(mug_planner):
    machine = Machine(mug_planner)
    machine.step()
    machine.set_inputs(abort=1.0)
    machine.step()
    state = machine.step(3)  # the abort button still held
    assert state.mode is Mode.DEFAULT
    assert len(machine.plans()) == 1


def test_after_a_refusal_the_user_keeps_driving_in_default_mode(sideboard_planner):
    machine = Machine(sideboard_planner)
    machine.step()
    X_refused = machine.state().X_command
    v = np.array([-0.1, 0.0, 0.05])
    machine.set_inputs(twist=np.concatenate([np.zeros(3), v]))
    state = machine.step(3)
    assert state.mode is Mode.DEFAULT and state.reason is not None
    np.testing.assert_allclose(state.X_command.translation(), X_refused.translation() + 3 * PERIOD * v, atol=1e-12)


# -- inside the shared-control diagram ------------------------------------------------------------
def test_in_the_diagram_the_mug_task_activates_and_axis_zero_moves_the_ee_toward_the_entry(mug_planner):
    from sct_drake.station.diagram import MakeSharedControlDiagram

    built = MakeSharedControlDiagram(replace_fields(load_scenario("mug_table"), joystick=ExternalJoystick()), planner=mug_planner)
    diagram = built.diagram
    simulator = Simulator(diagram)
    root = simulator.get_mutable_context()
    diagram.GetInputPort("joystick_axes").FixValue(root, np.zeros(3))
    diagram.GetInputPort("joystick_buttons").FixValue(root, np.zeros(2))
    built.initialize(root)
    simulator.AdvanceTo(0.1)
    status = diagram.GetOutputPort("status").Eval(root)
    assert status["mode"] == "ACTIVE" and status["sct_state"] == "approach" and status["progress"] == 0.0
    entry = status["target"].translation()
    plant_context = built.handles.plant.GetMyContextFromRoot(root)
    start_distance = np.linalg.norm(built.handles.end_effector_frame.CalcPoseInWorld(plant_context).translation() - entry)
    diagram.GetInputPort("joystick_axes").FixValue(root, np.array([1.0, 0.0, 0.0]))
    simulator.AdvanceTo(0.5)
    status = diagram.GetOutputPort("status").Eval(root)
    assert status["mode"] == "ACTIVE" and status["progress"] > 0.1
    distance = np.linalg.norm(built.handles.end_effector_frame.CalcPoseInWorld(plant_context).translation() - entry)
    # The command is on the guidance at the progress made; the EE follows it (behind the
    # interpolator's ramp and the impedance).
    _assert_same_pose(
        diagram.GetOutputPort("commanded_pose").Eval(root),
        built.state_machine.machine_state(built.state_machine.GetMyContextFromRoot(root)).sct.states[0].constraint.pose_at(status["progress"]),
    )
    assert distance < start_distance - 0.005
