"""Bad input at run time is no command, counted, never a crash or a runaway (``sct_drake.control.faults``):
each guarded LeafSystem alone with FixValue, random joystick streams with faults mixed in, and the
whole diagram driven through NaN, inf, huge values, silences and NaN buttons."""

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from machine_harness import Machine
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.analysis import Simulator

from sct_drake.apps.simulation import diagram_faults
from sct_drake.control.faults import all_finite, checked_axes, checked_buttons, pose_is_finite
from sct_drake.planning import PlanningSubsystem
from sct_drake.scene.joysticks import ExternalJoystick
from sct_drake.scene.plant import make_control_plant
from sct_drake.scene.scenario import load_scenario
from sct_drake.scene.scenario import replace as replace_fields
from sct_drake.station.diagram import MakeSharedControlDiagram
from sct_drake.systems import CartesianImpedanceController, HandController, Mode, SlerpInterpolator
from sct_drake.systems.hand import HAND_CLOSED, HAND_MOVING

NAN_POSE = RigidTransform(RotationMatrix(), [np.nan, 0.0, 0.0])


@pytest.fixture(scope="module")
def mug():
    scenario = load_scenario("mug_table")
    return scenario, make_control_plant(scenario)


@pytest.fixture(scope="module")
def mug_planner():
    return PlanningSubsystem(load_scenario("mug_table"))


@given(st.lists(st.one_of(st.floats(min_value=-1e150, max_value=1e150), st.sampled_from([np.nan, np.inf, -np.inf])), max_size=30))
def test_all_finite_agrees_with_numpy_on_every_entry(values):
    array = np.array(values, dtype=float)
    assert all_finite(array) == bool(np.isfinite(array).all())
    assert all_finite(array.reshape(-1, 1), np.zeros(2)) == bool(np.isfinite(array).all())


@given(st.integers(0, 11), st.sampled_from([np.nan, np.inf, -np.inf]))
def test_a_bad_entry_of_a_matrix_in_any_memory_order_is_not_finite(entry, bad):
    matrix = np.zeros((4, 3))
    assert all_finite(matrix) and all_finite(np.asfortranarray(matrix)) and all_finite(matrix.T[:, ::2])
    matrix.flat[entry] = bad
    assert not all_finite(matrix) and not all_finite(np.asfortranarray(matrix)) and not all_finite(matrix.T)
    assert all_finite(matrix[:, ::2]) == bool(np.isfinite(matrix[:, ::2]).all())  # a strided view: only its own entries


@given(st.integers(0, 2), st.sampled_from([np.nan, np.inf, -np.inf]))
def test_a_pose_with_a_bad_translation_entry_is_not_finite(row, bad):
    translation = np.zeros(3)
    translation[row] = bad
    assert pose_is_finite(RigidTransform()) and not pose_is_finite(RigidTransform(RotationMatrix(), translation))


def _start_state(control) -> np.ndarray:
    plant = control.plant
    return np.concatenate([plant.GetDefaultPositions(), np.zeros(plant.num_velocities())])


# -- the checks ------------------------------------------------------------------------------------
@given(st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=3, max_size=3))
def test_checked_axes_are_always_finite_and_within_one(axes):
    checked, fault = checked_axes(axes)
    assert np.all(np.isfinite(checked)) and np.all(np.abs(checked) <= 1.0)
    assert (fault is None) == (np.all(np.isfinite(axes)) and np.all(np.abs(axes) <= 1.0 + 1e-6))


@given(st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=2, max_size=2))
def test_checked_buttons_are_zero_or_one(buttons):
    pressed, _ = checked_buttons(buttons)
    assert set(pressed.tolist()) <= {0.0, 1.0}


# -- each guarded system alone ---------------------------------------------------------------------
def test_the_impedance_controller_holds_against_gravity_on_a_nan_desired_pose(mug):
    _, control = mug
    controller = CartesianImpedanceController(control)
    context = controller.CreateDefaultContext()
    x = _start_state(control)
    controller.GetInputPort("robot_state").FixValue(context, x)
    controller.GetInputPort("desired_pose").FixValue(context, NAN_POSE)
    controller.GetInputPort("nullspace_posture").FixValue(context, x[control.arm_position_indices])
    Simulator(controller, context).AdvanceTo(2.5 * controller.gains.period)  # three updates
    torques = controller.GetOutputPort("arm_torques").Eval(context)
    np.testing.assert_allclose(torques, controller.law.hold_torques(controller._scratch, x), atol=1e-12)
    assert np.all(np.abs(torques) <= controller.effort_limits)
    assert controller.GetOutputPort("faults").Eval(context) == {"command_nonfinite": 3}


def test_the_impedance_controller_gives_zero_torques_on_a_nan_state(mug):
    _, control = mug
    controller = CartesianImpedanceController(control)
    context = controller.CreateDefaultContext()
    x = _start_state(control)
    x[3] = np.inf
    controller.GetInputPort("robot_state").FixValue(context, x)
    controller.GetInputPort("desired_pose").FixValue(context, RigidTransform())
    controller.GetInputPort("nullspace_posture").FixValue(context, np.zeros(len(control.arm_position_indices)))
    Simulator(controller, context).AdvanceTo(0.5 * controller.gains.period)
    np.testing.assert_array_equal(controller.GetOutputPort("arm_torques").Eval(context), 0.0)
    assert controller.GetOutputPort("faults").Eval(context) == {"state_nonfinite": 1}


def test_the_interpolator_holds_its_pose_on_a_nan_command():
    X = RigidTransform([0.3, 0.1, 0.9])
    interpolator = SlerpInterpolator(initial_pose=X)
    context = interpolator.CreateDefaultContext()
    interpolator.GetInputPort("commanded_pose").FixValue(context, NAN_POSE)
    Simulator(interpolator, context).AdvanceTo(4.5 * interpolator.period)
    np.testing.assert_array_equal(interpolator.GetOutputPort("pose").Eval(context).GetAsMatrix4(), X.GetAsMatrix4())
    np.testing.assert_array_equal(interpolator.GetOutputPort("speeds").Eval(context), 0.0)
    assert interpolator.GetOutputPort("faults").Eval(context) == {"command_nonfinite": 5}


@pytest.mark.parametrize("bad", [np.nan, -np.inf, 3.0])
def test_the_hand_keeps_its_latest_command_through_a_bad_one(mug, bad):
    _, control = mug
    hand = HandController(control)
    context = hand.CreateDefaultContext()
    hand.GetInputPort("robot_state").FixValue(context, _start_state(control))
    hand.GetInputPort("hand_command").FixValue(context, [1.0])
    simulator = Simulator(hand, context)
    simulator.AdvanceTo(0.05)
    closing = hand.GetOutputPort("finger_torques").Eval(context).copy()
    hand.GetInputPort("hand_command").FixValue(context, [bad])
    simulator.AdvanceTo(0.1)
    np.testing.assert_allclose(hand.GetOutputPort("finger_torques").Eval(context), closing)
    assert hand.GetOutputPort("faults").Eval(context)["hand_command_invalid"] >= 4


def test_the_state_machine_holds_through_a_nan_measured_state(mug_planner):
    machine = Machine(mug_planner)
    state = machine.step()
    assert state.mode is Mode.ACTIVE
    q = machine.q_start.copy()
    q[0] = np.nan
    machine.set_inputs(q=q, axes=[1.0, 0.0, 0.0])
    held = machine.step(3)
    assert held.X_command.IsExactlyEqualTo(state.X_command) and held.progress == state.progress
    assert machine.output("faults") == {"state_nonfinite": 3}


def test_a_nan_twist_in_default_mode_leaves_the_command_where_it_was(mug_planner):
    machine = Machine(mug_planner)
    fsm = machine.fsm
    fsm.set_machine_state(machine.context, replace(machine.state(), done_tasks=("mug",)))  # stay in default mode
    machine.set_inputs(twist=[0.0, 0.0, 0.0, np.nan, 0.0, 0.0])
    state = machine.step(2)
    assert state.mode is Mode.DEFAULT and state.X_command.IsExactlyEqualTo(machine.X_start)
    assert machine.output("faults") == {"command_nonfinite": 2}


# -- random streams with faults mixed in -----------------------------------------------------------
bad_float = st.sampled_from([np.nan, np.inf, -np.inf, 1e300, -2.0])
axis = st.one_of(st.floats(-1.0, 1.0), bad_float)
sample = st.tuples(
    st.tuples(axis, axis, axis), st.one_of(st.sampled_from([0.0, 1.0]), bad_float), st.sampled_from([HAND_MOVING, HAND_CLOSED, np.nan])
)


@pytest.mark.slow
@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(stream=st.lists(sample, min_size=1, max_size=10))
def test_any_stream_with_faults_keeps_the_command_finite_and_inside_the_active_constraint(mug_planner, stream):
    machine = Machine(mug_planner)
    machine.step()
    for axes, abort, hand in stream:
        machine.set_inputs(axes=axes, abort=abort, hand_state=hand)
        state = machine.step()
        X = machine.output("commanded_pose")
        assert np.all(np.isfinite(X.GetAsMatrix4()))
        if state.mode is Mode.ACTIVE:
            assert machine.fsm.active_state(state).constraint.contains(X, tolerance=1e-6)


# -- the whole diagram -----------------------------------------------------------------------------
@pytest.mark.slow
def test_the_diagram_keeps_running_through_bad_joystick_samples_with_finite_bounded_torques():
    scenario = load_scenario("mug_table")
    built = MakeSharedControlDiagram(replace_fields(scenario, joystick=ExternalJoystick()))
    diagram = built.diagram
    simulator = Simulator(diagram)
    root = simulator.get_mutable_context()
    built.initialize(root)
    axes_port, buttons_port = diagram.GetInputPort("joystick_axes"), diagram.GetInputPort("joystick_buttons")
    impedance = diagram.GetSubsystemByName("impedance_controller")
    limits = impedance.effort_limits
    bad = [np.nan, np.inf, -np.inf, 1e300]
    t = 0.0
    for step in range(60):  # 3 s in 50 ms steps: good pushes, bad values, silences, NaN buttons
        kind = step % 4
        axes = np.array([1.0, 0.0, 0.0]) if kind == 0 else np.zeros(3)
        if kind == 1:
            axes[(step // 4) % 3] = bad[(step // 4) % 4]
        buttons = np.array([0.0, np.nan]) if kind == 2 else np.zeros(2)
        axes_port.FixValue(root, axes)
        buttons_port.FixValue(root, buttons)
        t += 0.05
        simulator.AdvanceTo(t)
        torques = impedance.GetOutputPort("arm_torques").Eval(impedance.GetMyContextFromRoot(root))
        assert np.all(np.isfinite(torques)) and np.all(np.abs(torques) <= limits + 1e-9)
        assert np.all(np.isfinite(diagram.GetOutputPort("plant_state").Eval(root)))
        status = diagram.GetOutputPort("status").Eval(root)
        if status["mode"] == "ACTIVE":
            state = built.state_machine.machine_state(built.state_machine.GetMyContextFromRoot(root))
            assert built.state_machine.active_state(state).constraint.contains(state.X_command, tolerance=1e-6)
    faults = diagram_faults(diagram, root)
    assert faults.get("axes_nonfinite", 0) > 0 and faults.get("axes_out_of_range", 0) > 0 and faults.get("buttons_invalid", 0) > 0
    assert diagram.GetOutputPort("status").Eval(root)["activations"] == 1  # the good pushes still drove the task
