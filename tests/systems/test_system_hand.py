"""HandController alone (FixValue on the command and the robot state, a Simulator on the system for
its periodic updates), then one short closed-loop simulation in the mug_table scene."""

import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantValueSource, ConstantVectorSource

from sct_drake.control.gains import finger_gains_for
from sct_drake.scene.plant import add_scene, make_control_plant
from sct_drake.scene.scenario import load_scenario
from sct_drake.scene.settings import HandGains
from sct_drake.systems.actuation import RobotActuation
from sct_drake.systems.hand import HAND_CLOSED, HAND_MOVING, HAND_OPEN, HandController
from sct_drake.systems.impedance import CartesianImpedanceController

GAINS = HandGains()  # the defaults, which mug_table keeps
CONTROL_PERIOD = GAINS.control_period
PERIOD = GAINS.period
SETTLE_TIME = GAINS.settle_time
# The PD and the settle test derived from the EDAN-like hand (control.gains): 6 Nm/rad, 0.15 Nm s/rad, 0.05 rad/s.
FINGERS = finger_gains_for(make_control_plant(load_scenario("mug_table")), GAINS)
FINGER_STIFFNESS = float(FINGERS.stiffness[0])
FINGER_DAMPING = float(FINGERS.damping[0])
SETTLED_SPEED = float(FINGERS.settled_speed[0])


class Setup:
    def __init__(self):
        self.scenario = load_scenario("mug_table")
        self.control = make_control_plant(self.scenario)
        self.hand = HandController(self.control)
        self.plant = self.control.plant
        self.hand_q = self.control.hand_position_indices
        self.hand_v = self.control.hand_velocity_indices
        self.open = np.array(self.scenario.robot.hand_open)
        self.closed = np.array(self.scenario.robot.hand_closed)
        self.squeeze = np.array(self.scenario.robot.hand_squeeze)

    def state(self, fingers: np.ndarray, finger_speeds=None) -> np.ndarray:
        q = self.plant.GetDefaultPositions()
        q[self.hand_q] = fingers
        v = np.zeros(self.plant.num_velocities())
        if finger_speeds is not None:
            v[self.hand_v] = finger_speeds
        return np.concatenate([q, v])

    def gravity(self, x: np.ndarray) -> np.ndarray:
        context = self.plant.CreateDefaultContext()
        self.plant.SetPositions(context, x[: self.plant.num_positions()])
        return -self.plant.CalcGravityGeneralizedForces(context)[self.hand_v]


@pytest.fixture(scope="module")
def setup():
    return Setup()


class HandStepper:
    """The hand controller alone in a Simulator, inputs fixed and changeable."""

    def __init__(self, setup: Setup, command: float, x: np.ndarray):
        self.hand = setup.hand
        self.context = self.hand.CreateDefaultContext()
        self.set(command, x)
        self.simulator = Simulator(self.hand, self.context)

    def set(self, command: float | None = None, x: np.ndarray | None = None) -> None:
        if command is not None:
            self.hand.GetInputPort("hand_command").FixValue(self.context, [command])
        if x is not None:
            self.hand.GetInputPort("robot_state").FixValue(self.context, x)

    def advance(self, t: float) -> None:
        self.simulator.AdvanceTo(t)

    def hand_state(self) -> float:
        return self.hand.GetOutputPort("hand_state").Eval(self.context)[0]

    def torques(self) -> np.ndarray:
        return self.hand.GetOutputPort("finger_torques").Eval(self.context).copy()


def test_closing_from_open_pushes_every_finger_toward_closed_at_its_squeeze_limit(setup):
    x = setup.state(setup.open)
    tau = setup.hand.compute_torques(x, 1.0)
    # K (closed - open) = 6 * 1.25 = 7.5 Nm exceeds every squeeze limit: each finger saturates.
    assert np.all(FINGER_STIFFNESS * (setup.closed - setup.open) > setup.squeeze)
    np.testing.assert_allclose(tau - setup.gravity(x), setup.squeeze, atol=1e-12)


def test_opening_from_closed_pushes_every_finger_toward_open_at_its_squeeze_limit(setup):
    x = setup.state(setup.closed)
    tau = setup.hand.compute_torques(x, 0.0)
    np.testing.assert_allclose(tau - setup.gravity(x), -setup.squeeze, atol=1e-12)


def test_near_the_target_the_finger_torque_is_the_unsaturated_pd(setup):
    fingers = setup.closed - np.array([0.1, -0.05, 0.2])
    speeds = np.array([0.4, 0.0, -0.2])
    x = setup.state(fingers, speeds)
    tau = setup.hand.compute_torques(x, 1.0)
    expected = FINGER_STIFFNESS * (setup.closed - fingers) - FINGER_DAMPING * speeds
    assert np.all(np.abs(expected) < setup.squeeze)
    np.testing.assert_allclose(tau - setup.gravity(x), expected, atol=1e-12)


@pytest.mark.parametrize("command", [0.0, 1.0])
def test_at_its_target_at_rest_the_hand_outputs_gravity_compensation(setup, command):
    x = setup.state(setup.closed if command else setup.open)
    tau = setup.hand.compute_torques(x, command)
    gravity = setup.gravity(x)
    np.testing.assert_allclose(tau, gravity, atol=1e-12)
    assert np.linalg.norm(gravity) > 1e-6  # the light fingers do weigh something (~2e-5 Nm)


def test_the_torques_reach_the_output_through_the_digital_update(setup):
    x = setup.state(setup.open)
    stepper = HandStepper(setup, 1.0, x)
    np.testing.assert_array_equal(stepper.torques(), np.zeros(3))  # zero until the first update
    stepper.advance(0.5 * CONTROL_PERIOD)
    np.testing.assert_allclose(stepper.torques(), setup.hand.compute_torques(x, 1.0), atol=1e-12)


def test_a_closing_command_reports_moving_until_the_fingers_have_been_still_for_the_settle_time(setup):
    stepper = HandStepper(setup, 1.0, setup.state(setup.closed))
    # Updates at 0, PERIOD, ...; the one at t = 0 sees the new command and restarts the clock, so
    # the hand is settled at the update at t = SETTLE_TIME.
    stepper.advance(SETTLE_TIME - 0.5 * PERIOD)
    assert stepper.hand_state() == HAND_MOVING
    stepper.advance(SETTLE_TIME + 0.5 * PERIOD)
    assert stepper.hand_state() == HAND_CLOSED


def test_moving_fingers_keep_the_hand_state_moving(setup):
    speeds = np.array([0.0, 2.0 * SETTLED_SPEED, 0.0])
    on_the_way = setup.closed - 0.2  # not yet at the closed targets
    stepper = HandStepper(setup, 1.0, setup.state(on_the_way, speeds))
    stepper.advance(3.0 * SETTLE_TIME)
    assert stepper.hand_state() == HAND_MOVING
    # They stop: settled SETTLE_TIME later.
    t = stepper.context.get_time()
    stepper.set(x=setup.state(on_the_way, 0.25 * speeds))  # slower than SETTLED_SPEED
    stepper.advance(t + SETTLE_TIME - 1.5 * PERIOD)
    assert stepper.hand_state() == HAND_MOVING
    stepper.advance(t + SETTLE_TIME + 1.5 * PERIOD)
    assert stepper.hand_state() == HAND_CLOSED


def test_a_command_change_resets_the_hand_state_to_moving_then_reports_open(setup):
    stepper = HandStepper(setup, 1.0, setup.state(setup.closed))
    stepper.advance(SETTLE_TIME + 0.05)
    assert stepper.hand_state() == HAND_CLOSED
    t = stepper.context.get_time()
    stepper.set(command=0.0, x=setup.state(setup.open))
    stepper.advance(t + 2.0 * PERIOD)
    assert stepper.hand_state() == HAND_MOVING
    stepper.advance(t + SETTLE_TIME + 2.0 * PERIOD)
    assert stepper.hand_state() == HAND_OPEN


def test_the_open_hand_at_rest_reports_open_after_the_settle_time(setup):
    stepper = HandStepper(setup, 0.0, setup.state(setup.open))
    stepper.advance(SETTLE_TIME - 1.5 * PERIOD)
    assert stepper.hand_state() == HAND_MOVING
    stepper.advance(SETTLE_TIME + 0.5 * PERIOD)
    assert stepper.hand_state() == HAND_OPEN


def test_closed_loop_the_hand_closes_and_reports_closed_while_the_arm_holds_its_pose():
    scenario = load_scenario("mug_table")
    builder = DiagramBuilder()
    handles, _ = add_scene(builder, scenario)
    plant = handles.plant
    control = make_control_plant(scenario)
    X_start = control.end_effector_frame.CalcPoseInWorld(control.plant.CreateDefaultContext())
    impedance = builder.AddNamedSystem("impedance_controller", CartesianImpedanceController(control))
    hand = builder.AddNamedSystem("hand_controller", HandController(control))
    actuation = builder.AddNamedSystem("robot_actuation", RobotActuation(handles))
    desired = builder.AddNamedSystem("desired_pose", ConstantValueSource(AbstractValue.Make(X_start)))
    posture = builder.AddNamedSystem("posture", ConstantVectorSource(np.array(scenario.robot.start_configuration)))
    command = builder.AddNamedSystem("hand_command", ConstantVectorSource([1.0]))
    robot_state = plant.get_state_output_port(handles.robot)
    builder.Connect(robot_state, impedance.GetInputPort("robot_state"))
    builder.Connect(robot_state, hand.GetInputPort("robot_state"))
    builder.Connect(desired.get_output_port(), impedance.GetInputPort("desired_pose"))
    builder.Connect(posture.get_output_port(), impedance.GetInputPort("nullspace_posture"))
    builder.Connect(command.get_output_port(), hand.GetInputPort("hand_command"))
    builder.Connect(impedance.GetOutputPort("arm_torques"), actuation.GetInputPort("arm_torques"))
    builder.Connect(hand.GetOutputPort("finger_torques"), actuation.GetInputPort("finger_torques"))
    builder.Connect(actuation.GetOutputPort("actuation"), plant.get_actuation_input_port(handles.robot))
    diagram = builder.Build()
    simulator = Simulator(diagram)
    root = simulator.get_mutable_context()
    plant_context = plant.GetMyContextFromRoot(root)
    hand_context = hand.GetMyContextFromRoot(root)
    simulator.AdvanceTo(0.8)
    fingers = plant.GetPositions(plant_context)[handles.hand_position_indices]
    np.testing.assert_allclose(fingers, scenario.robot.hand_closed, atol=5e-3)
    assert hand.GetOutputPort("hand_state").Eval(hand_context)[0] == HAND_CLOSED
    X = handles.end_effector_frame.CalcPoseInWorld(plant_context)
    assert np.linalg.norm(X.translation() - X_start.translation()) < 2e-3


def test_fingers_at_their_targets_count_as_settled_even_while_they_vibrate(setup):
    # A hand closing on nothing (the Drawer-V bar has no geometry) reaches its targets and may
    # keep a small limit cycle there: it is closed.
    vibrating = np.array([0.2, -0.15, 0.1])
    stepper = HandStepper(setup, 1.0, setup.state(setup.closed + 0.005, vibrating))
    stepper.advance(SETTLE_TIME + 1.5 * PERIOD)
    assert stepper.hand_state() == HAND_CLOSED


@pytest.fixture(scope="module")
def speed_limited():
    """The mug_table hand with a declared closing speed (``robot.hand_speed``, rad/s)."""
    import dataclasses

    scenario = load_scenario("mug_table")
    scenario = dataclasses.replace(scenario, robot=dataclasses.replace(scenario.robot, hand_speed=[0.5, 0.5, 0.5]))
    control = make_control_plant(scenario)
    return HandController(control), control, scenario


def test_with_a_hand_speed_the_set_point_moves_from_the_measured_fingers_by_at_most_speed_times_period_per_update(speed_limited):
    hand, control, scenario = speed_limited
    opened, closed = np.array(scenario.robot.hand_open), np.array(scenario.robot.hand_closed)
    plant = control.plant
    q = plant.GetDefaultPositions()
    q[control.hand_position_indices] = opened
    x = np.concatenate([q, np.zeros(plant.num_velocities())])
    context = hand.CreateDefaultContext()
    hand.GetInputPort("hand_command").FixValue(context, [1.0])
    hand.GetInputPort("robot_state").FixValue(context, x)
    simulator = Simulator(hand, context)
    step = 0.5 * CONTROL_PERIOD
    simulator.AdvanceTo(0.5 * CONTROL_PERIOD)  # the update at t = 0
    set_point = context.get_discrete_state(2).get_value().copy()
    np.testing.assert_allclose(set_point, opened + np.sign(closed - opened) * step, atol=1e-12)
    simulator.AdvanceTo(10.5 * CONTROL_PERIOD)  # ten more updates
    set_point = context.get_discrete_state(2).get_value().copy()
    np.testing.assert_allclose(set_point, opened + np.sign(closed - opened) * 11 * step, atol=1e-12)
    # The PD pulls toward the set point, not toward closed: far below the squeeze on the way.
    tau = hand.GetOutputPort("finger_torques").Eval(context)
    assert np.all(np.abs(tau) < np.array(scenario.robot.hand_squeeze))


def test_with_a_hand_speed_the_set_point_stops_at_the_target_and_without_one_it_is_the_target(speed_limited, setup):
    hand = speed_limited[0]
    closed = hand.law.targets(1.0)
    np.testing.assert_allclose(hand.law.next_set_point(closed - 1e-4, 1.0, closed), closed)
    assert not setup.hand.law.rate_limited
    np.testing.assert_allclose(setup.hand.law.next_set_point(np.full(3, np.nan), 1.0, setup.open), setup.closed)
