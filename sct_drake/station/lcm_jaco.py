"""A joint-velocity arm behind Drake's Kinova messages (``lcmt_jaco_command`` / ``lcmt_jaco_status``):
the controller's side (the status in, differential IK's joint velocities through the velocity
supervisor out, with the fingers' positions) and a simulated driver standing in for the arm (the
plant behind the same messages, tracking the commanded velocities with a joint-velocity loop and
gravity compensation of its own, as a Kinova's firmware does).

pydrake has the message types but no Jaco sender or receiver systems: the four small systems here
pack and unpack them. ``num_joints``: the scenario's ``arm_joints`` in their order;
``num_fingers``: its ``hand_joints`` (positions in the model's units, rad).
"""

from __future__ import annotations

import math

import drake
import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, Context, DiagramBuilder, LeafSystem
from pydrake.systems.lcm import LcmSubscriberSystem

from sct_drake.scene.drivers import JacoLcm
from sct_drake.scene.paths import ScenarioError
from sct_drake.scene.plant import SceneHandles
from sct_drake.station.lcm_driver import MESSAGE_PHASE_S, add_command_publisher, robot_sizes
from sct_drake.station.lcm_stamp import command_utime
from sct_drake.systems.supervisor import SupervisorLimits
from sct_drake.systems.velocity_supervisor import VelocitySupervisor


def robot_split(handles: SceneHandles) -> tuple[np.ndarray, np.ndarray]:
    """The robot's (arm, finger) position indices in its own state order (the control plant's),
    which must together be all of its joints (a Kinova's status has nothing else)."""
    plant, robot = handles.plant, handles.robot
    nq, _ = robot_sizes(handles)
    robot_index = plant.GetPositionsFromArray(robot, np.arange(plant.num_positions(), dtype=float)).astype(int)
    where = {int(full): i for i, full in enumerate(robot_index)}
    arm = np.array([where[j.position_start()] for j in handles.arm_joints], dtype=int)
    fingers = np.array([where[j.position_start()] for j in handles.hand_joints], dtype=int)
    if len(arm) + len(fingers) != nq:
        raise ScenarioError(
            f"{handles.scenario.source}: field 'driver': !JacoLcm takes a robot of arm and hand joints only ({nq} joints, "
            f"{len(arm)} arm and {len(fingers)} hand joints)"
        )
    return arm, fingers


class JacoStatusReceiver(LeafSystem):
    """An ``lcmt_jaco_status`` in; ``robot_state`` (the robot's q, v in its own order) and
    ``utime`` (NaN until a status with joints came) out. A status whose joint or finger count is not
    the robot's gives a non-finite state (the supervisor holds on it)."""

    def __init__(self, arm: np.ndarray, fingers: np.ndarray):
        super().__init__()
        self._arm, self._fingers = np.asarray(arm, dtype=int), np.asarray(fingers, dtype=int)
        self._n = len(self._arm) + len(self._fingers)
        self.DeclareAbstractInputPort("lcmt_jaco_status", AbstractValue.Make(drake.lcmt_jaco_status()))
        self.DeclareVectorOutputPort("robot_state", 2 * self._n, self._calc_state)
        self.DeclareVectorOutputPort("utime", 1, self._calc_utime)

    def _calc_state(self, context: Context, output: BasicVector) -> None:
        message = self.get_input_port().Eval(context)
        x = np.full(2 * self._n, math.nan)
        if message.num_joints == len(self._arm) and message.num_fingers == len(self._fingers):
            x[self._arm], x[self._n + self._arm] = message.joint_position, message.joint_velocity
            x[self._fingers], x[self._n + self._fingers] = message.finger_position, message.finger_velocity
        elif message.num_joints == 0:  # no status yet: the state is the caller's start (the supervisor holds)
            x[:] = 0.0
        output.SetFromVector(x)

    def _calc_utime(self, context: Context, output: BasicVector) -> None:
        message = self.get_input_port().Eval(context)
        output.SetFromVector([float(message.utime) if message.num_joints > 0 else math.nan])


class JacoCommandSender(LeafSystem):
    """``joint_velocity`` (the arm's) and ``finger_position`` in, an ``lcmt_jaco_command`` stamped
    by ``clock`` (``sct_drake.station.lcm_stamp``: the diagram's time, or the wall clock for a
    real driver) out."""

    def __init__(self, num_joints: int, num_fingers: int, *, clock: str = "diagram"):
        super().__init__()
        self._joints, self._fingers, self._clock = num_joints, num_fingers, clock
        self.DeclareVectorInputPort("joint_velocity", num_joints)
        self.DeclareVectorInputPort("finger_position", num_fingers)
        self.DeclareAbstractOutputPort("lcmt_jaco_command", lambda: AbstractValue.Make(drake.lcmt_jaco_command()), self._calc)

    def _calc(self, context: Context, output) -> None:
        message = drake.lcmt_jaco_command()
        message.utime = command_utime(context, self._clock)
        message.num_joints = self._joints
        message.joint_position = [0.0] * self._joints  # a velocity command: positions unused
        message.joint_velocity = [float(v) for v in self.GetInputPort("joint_velocity").Eval(context)]
        message.num_fingers = self._fingers
        message.finger_position = [float(p) for p in self.GetInputPort("finger_position").Eval(context)]
        message.finger_velocity = [0.0] * self._fingers
        output.set_value(message)


class JacoCommandReceiver(LeafSystem):
    """The driver's side: an ``lcmt_jaco_command`` in; ``joint_velocity``, ``finger_position`` and
    ``utime`` out (zero velocities, NaN finger positions and utime until a command of the robot's
    joint and finger counts came)."""

    def __init__(self, num_joints: int, num_fingers: int):
        super().__init__()
        self._joints, self._fingers = num_joints, num_fingers
        self.DeclareAbstractInputPort("lcmt_jaco_command", AbstractValue.Make(drake.lcmt_jaco_command()))
        self.DeclareVectorOutputPort("joint_velocity", num_joints, lambda c, out: out.SetFromVector(self._read(c, "joint_velocity", 0.0)))
        self.DeclareVectorOutputPort("finger_position", num_fingers, lambda c, out: out.SetFromVector(self._read(c, "finger_position", math.nan)))
        self.DeclareVectorOutputPort("utime", 1, lambda c, out: out.SetFromVector([float(self._message(c).utime) if self._valid(c) else math.nan]))

    def _message(self, context: Context):
        return self.get_input_port().Eval(context)

    def _valid(self, context: Context) -> bool:
        message = self._message(context)
        return message.num_joints == self._joints and message.num_fingers == self._fingers and message.num_joints > 0

    def _read(self, context: Context, field: str, missing: float) -> np.ndarray:
        size = self._joints if field.startswith("joint") else self._fingers
        if not self._valid(context):
            return np.full(size, missing)
        return np.asarray(getattr(self._message(context), field), dtype=float)


class JacoStatusSender(LeafSystem):
    """The driver's side: the robot's ``robot_state`` (its own order) and the ``actuation`` applied
    (actuator order) in, an ``lcmt_jaco_status`` stamped with the context's time out."""

    def __init__(self, handles: SceneHandles):
        super().__init__()
        self._arm, self._fingers = robot_split(handles)
        plant, robot = handles.plant, handles.robot
        self._n = len(self._arm) + len(self._fingers)
        velocities = plant.GetVelocitiesFromArray(robot, np.arange(plant.num_velocities(), dtype=float)).astype(int)
        row = {int(v): i for i, v in enumerate(velocities)}
        actuators = [plant.get_joint_actuator(index) for index in plant.GetJointActuatorIndices(robot)]
        self._joint_of_actuator = np.array([row[a.joint().velocity_start()] for a in actuators], dtype=int)
        self.DeclareVectorInputPort("robot_state", 2 * self._n)
        self.DeclareVectorInputPort("actuation", len(actuators))
        self.DeclareAbstractOutputPort("lcmt_jaco_status", lambda: AbstractValue.Make(drake.lcmt_jaco_status()), self._calc)

    def _calc(self, context: Context, output) -> None:
        x = self.GetInputPort("robot_state").Eval(context)
        torque = np.zeros(self._n)
        torque[self._joint_of_actuator] = self.GetInputPort("actuation").Eval(context)
        q, v = x[: self._n], x[self._n :]
        message = drake.lcmt_jaco_status()
        message.utime = int(round(context.get_time() * 1e6))
        arm, fingers = self._arm, self._fingers
        message.num_joints, message.num_fingers = len(arm), len(fingers)
        message.joint_position, message.joint_velocity, message.joint_torque = q[arm].tolist(), v[arm].tolist(), torque[arm].tolist()
        message.joint_torque_external, message.joint_current = [0.0] * len(arm), [0.0] * len(arm)
        message.finger_position, message.finger_velocity, message.finger_torque = q[fingers].tolist(), v[fingers].tolist(), torque[fingers].tolist()
        message.finger_torque_external, message.finger_current = [0.0] * len(fingers), [0.0] * len(fingers)
        output.set_value(message)


def add_jaco_controller_side(
    builder: DiagramBuilder, driver: JacoLcm, lcm, model: SceneHandles, control: SceneHandles, *, command_clock: str = "diagram"
):
    """The controller's end of a Kinova bus: status -> ``robot_state``; joint velocities ->
    :class:`VelocitySupervisor` -> command (with the fingers' positions). Returns ``(robot_state
    output port, supervisor, the sender's finger_position input)``; connect the controller's
    velocities to the supervisor's ``velocity`` and the e-stop inputs."""
    arm, fingers = robot_split(model)
    status = builder.AddNamedSystem(
        "status_subscriber", LcmSubscriberSystem.Make(channel=driver.status_channel, lcm_type=drake.lcmt_jaco_status, lcm=lcm)
    )
    receiver = builder.AddNamedSystem("status_receiver", JacoStatusReceiver(arm, fingers))
    builder.Connect(status.get_output_port(), receiver.get_input_port())
    limits = SupervisorLimits(stale_status_s=driver.stale_status_s, max_tcp_speed=control.scenario.control.supervisor.max_tcp_speed)
    supervisor = builder.AddNamedSystem(
        "supervisor",
        VelocitySupervisor(
            control, limits, period=driver.status_period_s, max_joint_acceleration=driver.max_joint_acceleration, offset=MESSAGE_PHASE_S / 2
        ),
    )
    builder.Connect(receiver.GetOutputPort("robot_state"), supervisor.GetInputPort("robot_state"))
    builder.Connect(receiver.GetOutputPort("utime"), supervisor.GetInputPort("status_utime"))
    sender = builder.AddNamedSystem("command_sender", JacoCommandSender(len(arm), len(fingers), clock=command_clock))
    builder.Connect(supervisor.GetOutputPort("command"), sender.GetInputPort("joint_velocity"))
    add_command_publisher(builder, driver, lcm, drake.lcmt_jaco_command, sender, period=driver.status_period_s, use_cpp_serializer=False)
    return receiver.GetOutputPort("robot_state"), supervisor, sender.GetInputPort("finger_position")


def status_positions(message, handles: SceneHandles) -> np.ndarray:
    """The robot's positions (its own order) in an ``lcmt_jaco_status``."""
    arm, fingers = robot_split(handles)
    q = np.zeros(len(arm) + len(fingers))
    q[arm], q[fingers] = message.joint_position, message.finger_position
    return q
