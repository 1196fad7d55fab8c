"""A torque-controlled arm behind drake-iiwa-driver's messages (``lcmt_iiwa_command`` /
``lcmt_iiwa_status``), packed and unpacked by pydrake's ``IiwaCommandSender`` /
``IiwaStatusReceiver`` on the controller's side and ``IiwaCommandReceiver`` / ``IiwaStatusSender``
on the simulated driver's. The controller is the impedance law through the torque supervisor
(``sct_drake.station.lcm_driver``); KUKA's controller adds gravity compensation, so the command
leaves it out. ``num_joints``: every joint of the robot, torques per joint (the actuators' torques
mapped onto their joints). In ``position_and_torque`` mode the commanded positions are the
measured ones: KUKA's joint impedance then holds nothing against the torques (the simulated
driver applies the torques only, as a zero joint stiffness would).
"""

from __future__ import annotations

import drake
import numpy as np
from pydrake.manipulation import IiwaCommandReceiver, IiwaCommandSender, IiwaStatusReceiver, IiwaStatusSender, ParseIiwaControlMode
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.lcm import LcmSubscriberSystem
from pydrake.systems.primitives import ConstantVectorSource, Demultiplexer, MatrixGain

from sct_drake.scene.drivers import IiwaLcm
from sct_drake.scene.plant import SceneHandles
from sct_drake.station.lcm_driver import DriverWatchdog, add_command_publisher, add_status_publisher, add_status_side, add_utime_watch, robot_sizes
from sct_drake.station.lcm_stamp import IiwaCommandPacker

#: The driver block's control modes by Drake's names (``ParseIiwaControlMode``).
DRAKE_MODE = {"position_and_torque": "position_and_torque", "torque": "torque_only"}


def control_mode(driver: IiwaLcm):
    """Drake's ``IiwaControlMode`` of the driver block's ``control_mode``."""
    return ParseIiwaControlMode(DRAKE_MODE[driver.control_mode])


def add_iiwa_controller_side(
    builder: DiagramBuilder,
    driver: IiwaLcm,
    lcm,
    model: SceneHandles,
    control: SceneHandles,
    *,
    period: float,
    joint_damping: float,
    command_clock: str = "diagram",
):
    """The controller's end of an iiwa bus: status -> ``robot_state``; ``actuation`` -> supervisor
    -> joint torques (and, in ``position_and_torque``, the measured positions) -> command. Returns
    ``(robot_state output port, supervisor)``, as ``add_controller_side`` does."""
    nq, _ = robot_sizes(model)
    mode = control_mode(driver)
    state, receiver, supervisor = add_status_side(
        builder,
        driver,
        lcm,
        model,
        control,
        drake.lcmt_iiwa_status,
        IiwaStatusReceiver(nq),
        "velocity_estimated",
        period=period,
        joint_damping=joint_damping,
    )
    per_joint = builder.AddNamedSystem("command_joint_torques", MatrixGain(DriverWatchdog._actuation_matrix(model.plant, model.robot)))
    builder.Connect(supervisor.GetOutputPort("command"), per_joint.get_input_port())
    wall = command_clock == "wall"  # a real driver's clock (sct_drake.station.lcm_stamp)
    sender = builder.AddNamedSystem(
        "command_sender",
        IiwaCommandPacker(nq, with_position=driver.control_mode == "position_and_torque", clock="wall")
        if wall
        else IiwaCommandSender(num_joints=nq, control_mode=mode),
    )
    builder.Connect(per_joint.get_output_port(), sender.GetInputPort("torque"))
    if sender.HasInputPort("position"):
        builder.Connect(receiver.GetOutputPort("position_measured"), sender.GetInputPort("position"))
    add_command_publisher(builder, driver, lcm, drake.lcmt_iiwa_command, sender, period=period, use_cpp_serializer=not wall)
    return state.get_output_port(), supervisor


def add_iiwa_sim_driver(builder: DiagramBuilder, driver: IiwaLcm, lcm, handles: SceneHandles, *, joint_damping: float) -> DriverWatchdog:
    """The simulated iiwa driver: the plant of ``handles`` behind the iiwa messages, the joint
    torques through the watchdog (gravity added, the command timeout) to the actuation, the status
    out every ``driver.status_period_s``. Returns the watchdog."""
    plant, robot = handles.plant, handles.robot
    nq, _ = robot_sizes(handles)
    B = DriverWatchdog._actuation_matrix(plant, robot)  # joints x actuators
    command = builder.AddNamedSystem(
        "driver_command_subscriber",
        LcmSubscriberSystem.Make(channel=driver.command_channel, lcm_type=drake.lcmt_iiwa_command, lcm=lcm, use_cpp_serializer=True),
    )
    receiver = builder.AddNamedSystem("driver_command_receiver", IiwaCommandReceiver(num_joints=nq, control_mode=control_mode(driver)))
    builder.Connect(command.get_output_port(), receiver.GetInputPort("lcmt_iiwa_command"))
    split = builder.AddNamedSystem("driver_state_split", Demultiplexer([nq, nq]))
    builder.Connect(plant.get_state_output_port(robot), split.get_input_port())
    builder.Connect(split.get_output_port(0), receiver.GetInputPort("position_measured"))
    # "num_torques": there are no positions in torque mode
    utime = add_utime_watch(builder, "driver_command", driver.command_channel, drake.lcmt_iiwa_command, "num_torques", lcm)
    to_actuators = builder.AddNamedSystem("driver_actuator_torques", MatrixGain(B.T))
    builder.Connect(receiver.GetOutputPort("torque"), to_actuators.get_input_port())
    watchdog = builder.AddNamedSystem(
        "driver_watchdog",
        DriverWatchdog(handles, period=driver.status_period_s, timeout=driver.command_timeout_s, joint_damping=joint_damping, adds_gravity=True),
    )
    builder.Connect(to_actuators.get_output_port(), watchdog.GetInputPort("torque"))
    builder.Connect(utime.get_output_port(), watchdog.GetInputPort("command_utime"))
    builder.Connect(plant.get_state_output_port(robot), watchdog.GetInputPort("robot_state"))
    builder.Connect(watchdog.GetOutputPort("actuation"), plant.get_actuation_input_port(robot))
    per_joint = builder.AddNamedSystem("driver_joint_torques", MatrixGain(B))
    builder.Connect(watchdog.GetOutputPort("actuation"), per_joint.get_input_port())
    zeros = builder.AddNamedSystem("driver_zeros", ConstantVectorSource(np.zeros(nq)))
    sources = {
        "position_commanded": split.get_output_port(0),
        "position_measured": split.get_output_port(0),
        "velocity_estimated": split.get_output_port(1),
        "torque_commanded": per_joint.get_output_port(),
        "torque_measured": per_joint.get_output_port(),
        "torque_external": zeros.get_output_port(),
    }
    add_status_publisher(builder, driver, lcm, drake.lcmt_iiwa_status, IiwaStatusSender(nq), sources)
    return watchdog
