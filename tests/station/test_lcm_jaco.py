"""A joint-velocity arm behind Drake's Kinova messages, over the in-process bus only (``memq://``):
the message systems and the simulated driver's velocity loop on their own (FixValue), then the
container task through ``!JacoLcm`` and the faults that end in a hold."""

import math

import drake
import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.systems.analysis import Simulator

from sct_drake.scene.drivers import JacoLcm
from sct_drake.scene.joysticks import ExternalJoystick
from sct_drake.scene.plant import make_control_plant
from sct_drake.scene.scenario import ScenarioError, load_scenario, load_scenario_from_string, replace
from sct_drake.station.diagram import MakeSharedControlDiagram
from sct_drake.station.jaco_sim_driver import JacoDriverLoop
from sct_drake.station.lcm_jaco import JacoCommandReceiver, JacoCommandSender, JacoStatusReceiver, JacoStatusSender, robot_split
from sct_drake.station.sim_driver import MakeSimDriverDiagram

VELOCITY = load_scenario("container_shelf_jaco2_velocity")
CONTROL = make_control_plant(VELOCITY)
ARM, FINGERS = robot_split(CONTROL)


def test_the_jaco2_splits_into_its_seven_arm_joints_and_three_fingers():
    assert len(ARM) == 7 and len(FINGERS) == 3
    assert sorted(np.concatenate([ARM, FINGERS]).tolist()) == list(range(10))


def test_a_command_packed_by_the_sender_is_unpacked_by_the_driver_as_it_was_sent():
    sender = JacoCommandSender(7, 3)
    context = sender.CreateDefaultContext()
    context.SetTime(1.25)
    v, fingers = np.linspace(-0.3, 0.3, 7), np.array([0.1, 0.2, 0.3])
    sender.GetInputPort("joint_velocity").FixValue(context, v)
    sender.GetInputPort("finger_position").FixValue(context, fingers)
    message = sender.get_output_port().Eval(context)
    assert message.utime == 1_250_000 and message.num_joints == 7 and message.num_fingers == 3
    decoded = drake.lcmt_jaco_command.decode(message.encode())  # through the wire format
    receiver = JacoCommandReceiver(7, 3)
    rcontext = receiver.CreateDefaultContext()
    receiver.get_input_port().FixValue(rcontext, AbstractValue.Make(decoded))
    np.testing.assert_allclose(receiver.GetOutputPort("joint_velocity").Eval(rcontext), v)
    np.testing.assert_allclose(receiver.GetOutputPort("finger_position").Eval(rcontext), fingers)
    assert receiver.GetOutputPort("utime").Eval(rcontext)[0] == 1_250_000


def test_a_command_of_another_arm_is_no_command_at_the_driver():
    receiver = JacoCommandReceiver(7, 3)
    context = receiver.CreateDefaultContext()
    message = drake.lcmt_jaco_command()
    message.utime, message.num_joints, message.joint_velocity, message.joint_position = 5, 6, [1.0] * 6, [0.0] * 6
    receiver.get_input_port().FixValue(context, AbstractValue.Make(message))
    assert math.isnan(receiver.GetOutputPort("utime").Eval(context)[0])
    np.testing.assert_array_equal(receiver.GetOutputPort("joint_velocity").Eval(context), 0.0)
    assert np.all(np.isnan(receiver.GetOutputPort("finger_position").Eval(context)))


def test_the_status_sent_by_the_driver_gives_the_controller_the_robots_state_in_its_own_order():
    built = MakeSimDriverDiagram(VELOCITY, lcm_url="memq://")
    sender = JacoStatusSender(built.handles)
    context = sender.CreateDefaultContext()
    x = np.concatenate([np.linspace(0.1, 1.0, 10), np.linspace(-0.1, 0.1, 10)])
    sender.GetInputPort("robot_state").FixValue(context, x)
    sender.GetInputPort("actuation").FixValue(context, np.arange(10.0))
    status = drake.lcmt_jaco_status.decode(sender.get_output_port().Eval(context).encode())
    assert (status.num_joints, status.num_fingers) == (7, 3)
    receiver = JacoStatusReceiver(ARM, FINGERS)
    rcontext = receiver.CreateDefaultContext()
    receiver.get_input_port().FixValue(rcontext, AbstractValue.Make(status))
    np.testing.assert_allclose(receiver.GetOutputPort("robot_state").Eval(rcontext), x)
    wrong = drake.lcmt_jaco_status()
    wrong.utime, wrong.num_joints, wrong.joint_position, wrong.joint_velocity = 7, 6, [0.0] * 6, [0.0] * 6
    for name in ("joint_torque", "joint_torque_external", "joint_current"):
        setattr(wrong, name, [0.0] * 6)
    receiver.get_input_port().FixValue(rcontext, AbstractValue.Make(wrong))
    assert np.all(np.isnan(receiver.GetOutputPort("robot_state").Eval(rcontext)))  # the supervisor holds on it


class LoopBench:
    def __init__(self):
        built = MakeSimDriverDiagram(VELOCITY, lcm_url="memq://")
        self.handles = built.handles
        self.system = JacoDriverLoop(built.handles, period=0.01, timeout=0.05)
        self.context = self.system.CreateDefaultContext()
        plant, robot = built.handles.plant, built.handles.robot
        self.q = plant.GetPositions(plant.CreateDefaultContext(), robot)
        self.system.GetInputPort("joint_velocity").FixValue(self.context, np.full(7, 0.1))
        self.system.GetInputPort("finger_position").FixValue(self.context, np.full(3, 0.5))
        self.system.GetInputPort("robot_state").FixValue(self.context, np.concatenate([self.q, np.zeros(10)]))
        self.system.GetInputPort("command_utime").FixValue(self.context, [math.nan])
        self.simulator = Simulator(self.system, self.context)
        self.plant_context = plant.CreateDefaultContext()
        plant.SetPositions(self.plant_context, robot, self.q)

    def gravity(self):
        plant, robot = self.handles.plant, self.handles.robot
        return -plant.GetVelocitiesFromArray(robot, plant.CalcGravityGeneralizedForces(self.plant_context))

    @property
    def actuation(self):
        return self.system.GetOutputPort("actuation").Eval(self.context)


def test_without_a_command_the_driver_holds_the_arm_still_against_gravity():
    bench = LoopBench()
    bench.simulator.AdvanceTo(0.1)
    assert bench.system.GetOutputPort("summary").Eval(bench.context)["holding"]
    np.testing.assert_allclose(bench.actuation[ARM], bench.gravity()[ARM], atol=1e-9)  # the actuators are the joints' order here


def test_a_fresh_command_drives_the_arm_toward_the_commanded_velocity_and_a_timeout_stops_it():
    bench = LoopBench()
    bench.system.GetInputPort("command_utime").FixValue(bench.context, [1.0])
    bench.simulator.AdvanceTo(0.015)
    accelerating = bench.actuation[ARM] - bench.gravity()[ARM]
    plant = bench.handles.plant
    M = plant.CalcMassMatrix(bench.plant_context)[np.ix_(ARM, ARM)]
    assert np.all(np.linalg.solve(M, accelerating) > 0)  # every joint accelerated toward +0.1 rad/s
    bench.simulator.AdvanceTo(0.1)  # no new utime for 0.085 s > the 0.05 s timeout
    summary = bench.system.GetOutputPort("summary").Eval(bench.context)
    assert summary["holding"] and summary["timeouts"] == 1
    assert np.linalg.norm(bench.actuation[ARM] - bench.gravity()[ARM]) < np.linalg.norm(accelerating)


def test_the_fingers_squeeze_toward_their_command_no_harder_than_the_hands_squeeze():
    bench = LoopBench()
    bench.system.GetInputPort("command_utime").FixValue(bench.context, [1.0])
    bench.system.GetInputPort("finger_position").FixValue(bench.context, np.full(3, 1.2))
    bench.simulator.AdvanceTo(0.015)
    squeeze = np.array(VELOCITY.robot.hand_squeeze)
    pressing = bench.actuation[FINGERS] - bench.gravity()[FINGERS]
    assert np.all(pressing > 0) and np.all(pressing <= squeeze + 1e-9)


def test_a_jaco_driver_block_with_a_gain_too_high_for_its_period_is_refused():
    text = open(VELOCITY.source).read().replace("driver: !JacoLcm {}", "driver: !JacoLcm {tracking_gain: 200.0}")
    with pytest.raises(ScenarioError, match="driver.tracking_gain"):
        load_scenario_from_string(text)


@pytest.mark.slow
def test_the_container_task_completes_through_a_joint_velocity_driver():
    from sct_drake.apps.simulation import RunOptions, run_simulation

    report = run_simulation(VELOCITY, RunOptions(time_limit=15.0))
    assert report.success and report.states[-1] == "completed"
    assert report.supervisor["holds"] == 0 and report.supervisor["holding"] == "none"
    assert report.driver["timeouts"] == 0


def _holding(built, root):
    return built.diagram.GetOutputPort("supervisor").Eval(root)["holding"]


def _publish_status(bus, channel, q, utime):
    status = drake.lcmt_jaco_status()
    status.utime, status.num_joints, status.num_fingers = int(utime), len(ARM), len(FINGERS)
    status.joint_position, status.finger_position = list(q[ARM]), list(q[FINGERS])
    for name in ("joint_velocity", "joint_torque", "joint_torque_external", "joint_current"):
        setattr(status, name, [0.0] * len(ARM))
    for name in ("finger_velocity", "finger_torque", "finger_torque_external", "finger_current"):
        setattr(status, name, [0.0] * len(FINGERS))
    bus.Publish(channel, status.encode())


def _external(built):
    simulator = Simulator(built.diagram)
    root = simulator.get_mutable_context()
    for name in ("joystick_axes", "joystick_buttons", "joystick_guide"):
        port = built.diagram.GetInputPort(name)
        port.FixValue(root, np.zeros(port.size()))
    return simulator, root


@pytest.mark.slow
@pytest.mark.parametrize("fault", ["stops", "nan"])
def test_a_velocity_arms_status_that_stops_or_turns_nan_ends_in_zero_velocity_within_three_status_periods(fault):
    driver = JacoLcm()
    built = MakeSharedControlDiagram(replace(VELOCITY, driver=driver, joystick=ExternalJoystick()), sim_driver=False)
    simulator, root = _external(built)
    q = CONTROL.plant.GetDefaultPositions()
    built.initialize(root, q_robot=q)
    period = driver.status_period_s
    for k in range(30):
        _publish_status(built.lcm, driver.status_channel, q, k * period * 1e6)
        simulator.AdvanceTo(k * period + 1e-3)
    assert _holding(built, root) == "none"
    fault_at = simulator.get_context().get_time()
    for k in range(30, 40):
        if fault == "nan":
            _publish_status(built.lcm, driver.status_channel, q * np.nan, k * period * 1e6)
        simulator.AdvanceTo(k * period + 1e-3)
        if _holding(built, root) != "none":
            break
    assert _holding(built, root) == ("stale_status" if fault == "stops" else "status_nonfinite")
    assert simulator.get_context().get_time() - fault_at <= 3 * period + 1e-9
    command = built.diagram.GetSubsystemByName("supervisor").GetOutputPort("command")
    np.testing.assert_array_equal(command.Eval(built.diagram.GetSubsystemByName("supervisor").GetMyContextFromRoot(root)), 0.0)


@pytest.mark.slow
def test_the_estop_stops_a_velocity_arm_within_three_status_periods_and_it_stays_where_it_stopped():
    driver = JacoLcm()
    built = MakeSharedControlDiagram(VELOCITY)
    simulator = Simulator(built.diagram)
    root = simulator.get_mutable_context()
    built.initialize(root)
    simulator.AdvanceTo(1.0)
    assert built.diagram.GetOutputPort("status").Eval(root)["mode"] == "ACTIVE"
    message = drake.lcmt_drake_signal()
    message.dim, message.val, message.coord = 2, [1.0, 0.0], ["estop", "reset"]
    built.lcm.Publish(driver.estop_channel, message.encode())
    simulator.AdvanceTo(1.0 + 3 * driver.status_period_s)
    assert _holding(built, root) == "estop"
    plant_context = built.handles.plant.GetMyContextFromRoot(root)
    frame = built.handles.end_effector_frame
    simulator.AdvanceTo(1.5)  # the arm's velocity loop brakes it
    stopped = frame.CalcPoseInWorld(plant_context).translation()
    simulator.AdvanceTo(2.5)
    assert np.linalg.norm(frame.CalcPoseInWorld(plant_context).translation() - stopped) < 0.005


@pytest.mark.slow
def test_commands_that_stop_coming_make_the_simulated_kinova_driver_hold_within_its_timeout():
    from pydrake.lcm import DrakeLcm

    driver = JacoLcm()
    bus = DrakeLcm("memq://")
    built = MakeSimDriverDiagram(VELOCITY, lcm=bus)
    simulator = Simulator(built.diagram)
    root = simulator.get_mutable_context()
    period = driver.status_period_s
    for k in range(20):
        message = drake.lcmt_jaco_command()
        message.utime, message.num_joints, message.num_fingers = int(k * period * 1e6), 7, 3
        message.joint_position, message.joint_velocity = [0.0] * 7, [0.0] * 7
        message.finger_position, message.finger_velocity = [0.0] * 3, [0.0] * 3
        bus.Publish(driver.command_channel, message.encode())
        simulator.AdvanceTo(k * period + 1e-3)
    summary = built.diagram.GetOutputPort("driver")
    assert not summary.Eval(root)["holding"]
    stopped_at = simulator.get_context().get_time()
    while not summary.Eval(root)["holding"]:
        simulator.AdvanceTo(simulator.get_context().get_time() + period)
    assert simulator.get_context().get_time() - stopped_at <= driver.command_timeout_s + 2 * period
    assert summary.Eval(root)["timeouts"] == 1


@pytest.mark.slow
def test_run_and_sim_driver_as_two_diagrams_on_one_bus_complete_the_container_task_through_jaco_messages():
    import threading

    from pydrake.lcm import DrakeLcm

    from sct_drake.apps.run_command import wait_for_status
    from sct_drake.station.log_replay import status_positions

    bus = DrakeLcm("memq://")  # one bus, two simulators: sct-drake run and sct-drake sim-driver, in one process
    robot_side = MakeSimDriverDiagram(VELOCITY, lcm=bus)
    controller = MakeSharedControlDiagram(VELOCITY, sim_driver=False, lcm=bus, command_clock="wall")  # as run stamps them
    robot_sim, control_sim = Simulator(robot_side.diagram), Simulator(controller.diagram)
    plant_context = robot_side.handles.plant.GetMyContextFromRoot(robot_sim.get_mutable_context())
    q0 = robot_side.handles.plant.GetPositions(plant_context, robot_side.handles.robot)
    waiting = threading.Thread(target=lambda: first.append(wait_for_status(bus, "KINOVA_JACO_STATUS", 5.0, drake.lcmt_jaco_status)))
    first = []
    waiting.start()
    robot_sim.AdvanceTo(0.02)  # the driver's first statuses
    waiting.join()
    np.testing.assert_allclose(status_positions(first[0], controller.handles), q0, atol=1e-6)  # run's start: the status's positions
    controller.initialize(control_sim.get_mutable_context(), q_robot=status_positions(first[0], controller.handles))
    status = controller.diagram.GetOutputPort("status")
    t = 0.02
    control_sim.AdvanceTo(t)
    while t < 15.0 and not status.Eval(control_sim.get_context())["completed"]:
        t += 0.005
        robot_sim.AdvanceTo(t)
        control_sim.AdvanceTo(t)
    assert status.Eval(control_sim.get_context())["completed"]
    container = robot_side.handles.objects["container"]
    lifted = robot_side.handles.plant.GetPositions(plant_context, container)[6]
    start = robot_side.handles.plant.GetPositions(robot_side.handles.plant.CreateDefaultContext(), container)[6]
    assert lifted - start > 0.05  # the driver's container was lifted
