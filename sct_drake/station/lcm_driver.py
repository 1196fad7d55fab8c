"""An arm behind Drake's LCM driver convention: the controller's side (the driver's status in, the
supervised command out) and a simulated driver that stands in for the robot (the plant behind the
same messages, with the command timeout a real driver has).

The messages are Drake's ``lcmt_panda_status`` and ``lcmt_panda_command`` (torque mode), packed and
unpacked by Drake's C++ ``PandaStatusReceiver`` / ``PandaCommandSender`` on the controller's side
and ``PandaCommandReceiver`` / ``PandaStatusSender`` on the driver's; ``num_joints`` is the robot's
joint count (status) and actuator count (command). Both sides meet on one ``DrakeLcm`` bus:
``memq://`` in one process (tests, ``simulate --through-lcm``), a UDP multicast URL between
machines.
"""

from __future__ import annotations

import math
import time

import drake
import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.lcm import DrakeLcm
from pydrake.manipulation import PandaCommandReceiver, PandaCommandSender, PandaControlMode, PandaStatusReceiver, PandaStatusSender
from pydrake.systems.framework import BasicVector, Context, DiagramBuilder, LeafSystem
from pydrake.systems.lcm import LcmInterfaceSystem, LcmPublisherSystem, LcmSubscriberSystem
from pydrake.systems.primitives import ConstantVectorSource, Demultiplexer, MatrixGain, Multiplexer

from sct_drake.scene.drivers import TorqueLcm
from sct_drake.scene.paths import ScenarioError
from sct_drake.scene.plant import SceneHandles
from sct_drake.station.lcm_stamp import PandaTorqueCommandPacker
from sct_drake.systems.scratch import declare_scratch
from sct_drake.systems.supervisor import BRAKE_TIME_S, Supervisor, SupervisorLimits

#: In simulated time, messages go out this long before (the status) and after (the command) each
#: period's start (s): the controller's systems, updating as a period starts, read the status of
#: the state they would read from the plant, and the driver applies their command from the next
#: period on, as the plant in the same diagram would (one period from measurement to torque).
MESSAGE_PHASE_S = 1e-4


def add_lcm_interface(builder: DiagramBuilder, url: str, lcm: DrakeLcm | None = None) -> DrakeLcm:
    """The bus (``lcm``, or a new one on ``url``), pumped by an ``LcmInterfaceSystem`` in
    ``builder`` (messages arrive in simulated time)."""
    lcm = lcm or DrakeLcm(url)
    builder.AddNamedSystem("lcm", LcmInterfaceSystem(lcm))
    return lcm


def robot_sizes(handles: SceneHandles) -> tuple[int, int]:
    """``(joints, actuators)`` of the robot, whose joints must each have one degree of freedom."""
    plant, robot = handles.plant, handles.robot
    nq, nv = plant.num_positions(robot), plant.num_velocities(robot)
    if nq != nv:
        raise ScenarioError(
            f"{handles.scenario.source}: field 'driver': the LCM drivers take robots of one-DOF joints ({nq} positions, {nv} velocities)"
        )
    return nq, len(plant.GetJointActuatorIndices(robot))


class MessageUtime(LeafSystem):
    """A Python-decoded LCM message in, its ``utime`` out (NaN until a message with joints arrived)."""

    def __init__(self, lcm_type, count_field: str):
        super().__init__()
        self._count = count_field
        self.DeclareAbstractInputPort("message", AbstractValue.Make(lcm_type()))
        self.DeclareVectorOutputPort("utime", 1, self._calc)

    def _calc(self, context: Context, output: BasicVector) -> None:
        message = self.get_input_port().Eval(context)
        output.SetFromVector([float(message.utime) if getattr(message, self._count) > 0 else math.nan])


class MeasuredSceneState(LeafSystem):
    """The robot's measured state (from the driver's status) in, the scene's state out: the model
    plant's default state (the objects where the scenario puts them: nothing perceives them) with
    the robot's positions and velocities in place. For the state machine and the joystick sources,
    which read the scene's state as the simulation plant gives it."""

    def __init__(self, handles: SceneHandles):
        super().__init__()
        plant, robot = handles.plant, handles.robot
        context = plant.CreateDefaultContext()
        self._default = plant.GetPositionsAndVelocities(context).copy()
        nx, nq = plant.num_multibody_states(), plant.num_positions()
        self._q = plant.GetPositionsFromArray(robot, np.arange(nq, dtype=float)).astype(int)
        self._v = nq + plant.GetVelocitiesFromArray(robot, np.arange(plant.num_velocities(), dtype=float)).astype(int)
        self._n = len(self._q)
        self.DeclareVectorInputPort("robot_state", 2 * self._n)
        self.DeclareVectorOutputPort("plant_state", nx, self._calc)

    def _calc(self, context: Context, output: BasicVector) -> None:
        x = self.get_input_port().Eval(context)
        full = self._default.copy()
        full[self._q], full[self._v] = x[: self._n], x[self._n :]
        output.SetFromVector(full)


class PeriodWatch(LeafSystem):
    """The wall-clock time between the controller's periods as the run goes: a measurement of the
    process, not state of the diagram (a copied Context does not copy it). :meth:`summary` gives
    ``{p50, p99, max, n}`` in ms; with the simulator paced at real time it is the controller's
    period and its jitter, otherwise what a period costs."""

    def __init__(self, period: float):
        super().__init__()
        self._last = None
        self._intervals: list[float] = []
        self.DeclarePeriodicPublishEvent(period, 0.0, self._tick)

    def _tick(self, context: Context) -> None:
        now = time.perf_counter()
        if self._last is not None:
            self._intervals.append(now - self._last)
        self._last = now

    def summary(self) -> dict | None:
        if not self._intervals:
            return None
        ms = np.asarray(self._intervals) * 1e3
        return {
            "p50": round(float(np.percentile(ms, 50)), 3),
            "p99": round(float(np.percentile(ms, 99)), 3),
            "max": round(float(ms.max()), 3),
            "n": len(ms),
        }


def add_utime_watch(builder: DiagramBuilder, prefix: str, channel: str, lcm_type, count_field: str, lcm: DrakeLcm):
    """A Python-decoded subscriber of ``channel`` (``<prefix>_watch``) and the ``utime`` of its
    messages (``<prefix>_utime``, :class:`MessageUtime`); returns the latter."""
    watched = builder.AddNamedSystem(f"{prefix}_watch", LcmSubscriberSystem.Make(channel=channel, lcm_type=lcm_type, lcm=lcm))
    utime = builder.AddNamedSystem(f"{prefix}_utime", MessageUtime(lcm_type, count_field))
    builder.Connect(watched.get_output_port(), utime.get_input_port())
    return utime


def add_status_publisher(builder: DiagramBuilder, driver, lcm: DrakeLcm, lcm_type, sender, sources: dict, *, use_cpp_serializer: bool = True) -> None:
    """A simulated driver's status: ``sources`` (``{input port name: output port}``) into the
    status ``sender`` (Drake's C++ one; a Python one with ``use_cpp_serializer=False``),
    published on the driver's status channel every ``status_period_s``, phased just before the
    controller's period (:data:`MESSAGE_PHASE_S`)."""
    sender = builder.AddNamedSystem("driver_status_sender", sender)
    for name, port in sources.items():
        builder.Connect(port, sender.GetInputPort(name))
    publisher = builder.AddNamedSystem(
        "driver_status_publisher",
        LcmPublisherSystem.Make(
            channel=driver.status_channel,
            lcm_type=lcm_type,
            lcm=lcm,
            publish_period=driver.status_period_s,
            publish_offset=driver.status_period_s - MESSAGE_PHASE_S,
            use_cpp_serializer=use_cpp_serializer,
        ),
    )
    builder.Connect(sender.get_output_port(), publisher.get_input_port())


def add_command_publisher(builder: DiagramBuilder, driver, lcm: DrakeLcm, lcm_type, sender, *, period: float, use_cpp_serializer: bool) -> None:
    """The controller's command: the ``sender``'s message published on the driver's command
    channel every ``period``, phased just after the status (:data:`MESSAGE_PHASE_S`; a C++
    sender's message with ``use_cpp_serializer``), and the :class:`PeriodWatch` of that period."""
    publisher = builder.AddNamedSystem(
        "command_publisher",
        LcmPublisherSystem.Make(
            channel=driver.command_channel,
            lcm_type=lcm_type,
            lcm=lcm,
            publish_period=period,
            publish_offset=MESSAGE_PHASE_S,
            use_cpp_serializer=use_cpp_serializer,
        ),
    )
    builder.Connect(sender.get_output_port(), publisher.get_input_port())
    builder.AddNamedSystem("period_watch", PeriodWatch(period))


def add_status_side(
    builder: DiagramBuilder,
    driver,
    lcm: DrakeLcm,
    model: SceneHandles,
    control: SceneHandles,
    status_type,
    receiver,
    velocity_port: str,
    *,
    period: float,
    joint_damping: float,
):
    """A torque arm's status end of the bus: the status (decoded by Drake's ``receiver`` of
    ``status_type``; its velocity output ``velocity_port``) -> ``robot_state`` and the
    :class:`Supervisor` judging it. Returns ``(robot_state multiplexer, receiver, supervisor)``."""
    nq, _ = robot_sizes(model)
    status = builder.AddNamedSystem(
        "status_subscriber", LcmSubscriberSystem.Make(channel=driver.status_channel, lcm_type=status_type, lcm=lcm, use_cpp_serializer=True)
    )
    receiver = builder.AddNamedSystem("status_receiver", receiver)
    builder.Connect(status.get_output_port(), receiver.get_input_port())
    state = builder.AddNamedSystem("robot_state", Multiplexer([nq, nq]))
    builder.Connect(receiver.GetOutputPort("position_measured"), state.get_input_port(0))
    builder.Connect(receiver.GetOutputPort(velocity_port), state.get_input_port(1))
    utime = add_utime_watch(builder, "status", driver.status_channel, status_type, "num_joints", lcm)
    limits = SupervisorLimits(stale_status_s=driver.stale_status_s, max_tcp_speed=control.scenario.control.supervisor.max_tcp_speed)
    supervisor = builder.AddNamedSystem(
        "supervisor", Supervisor(control, limits, period=period, joint_damping=joint_damping, driver_adds_gravity=driver.driver_adds_gravity)
    )
    builder.Connect(state.get_output_port(), supervisor.GetInputPort("robot_state"))
    builder.Connect(utime.get_output_port(), supervisor.GetInputPort("status_utime"))
    return state, receiver, supervisor


def add_controller_side(
    builder: DiagramBuilder,
    driver: TorqueLcm,
    lcm: DrakeLcm,
    model: SceneHandles,
    control: SceneHandles,
    *,
    period: float,
    joint_damping: float,
    command_clock: str = "diagram",
):
    """The controller's end of the bus: status -> ``robot_state``; ``actuation`` -> supervisor ->
    command, stamped by ``command_clock`` (``diagram``: Drake's ``PandaCommandSender``; ``wall``:
    for a real driver, ``sct_drake.station.lcm_stamp``). Returns ``(robot_state output port,
    supervisor)``; connect the controller's actuation to the supervisor's ``actuation`` and the
    e-stop inputs."""
    nq, n_act = robot_sizes(model)
    state, _, supervisor = add_status_side(
        builder,
        driver,
        lcm,
        model,
        control,
        drake.lcmt_panda_status,
        PandaStatusReceiver(nq),
        "velocity_measured",
        period=period,
        joint_damping=joint_damping,
    )
    wall = command_clock == "wall"
    sender = builder.AddNamedSystem(
        "command_sender", PandaTorqueCommandPacker(n_act, clock="wall") if wall else PandaCommandSender(n_act, PandaControlMode.kTorque)
    )
    builder.Connect(supervisor.GetOutputPort("command"), sender.GetInputPort("torque"))
    add_command_publisher(builder, driver, lcm, drake.lcmt_panda_command, sender, period=period, use_cpp_serializer=not wall)
    return state.get_output_port(), supervisor


def command_timeout_step(flags: np.ndarray, utime: float, t: float, timeout: float, period: float) -> np.ndarray:
    """A simulated driver's command timeout, one status period on: ``flags`` ``[holding, last
    utime, time of the last fresh command, timeouts, time held]`` after a command stamped
    ``utime`` (NaN: none yet) at time ``t``. A command is fresh when its ``utime`` changed; with
    none fresh for ``timeout`` the driver holds (a timeout counted once per hold)."""
    flags = np.array(flags, dtype=float)
    utime = float(utime)
    if math.isfinite(utime) and utime != flags[1]:
        flags[1], flags[2] = utime, t
    stale = math.isnan(flags[1]) or t - flags[2] > timeout + 1e-9
    if stale and not flags[0] and not math.isnan(flags[1]):
        flags[3] += 1  # a timeout: the commands stopped
    flags[0] = 1.0 if stale else 0.0
    flags[4] += period if stale else 0.0
    return flags


class DriverWatchdog(LeafSystem):
    """The simulated driver's command timeout. While a fresh command came within ``timeout`` the
    commanded torques pass (plus gravity compensation where the driver adds it), clipped to the
    effort limits; otherwise the driver holds: gravity compensation and joint damping. Checked
    every ``period`` (the status period). ``summary``: the timeouts and the time held.

    .. pydrake_system::

        name: DriverWatchdog
        input_ports:
        - torque
        - command_utime
        - robot_state
        output_ports:
        - actuation
        - summary
    """

    def __init__(self, handles: SceneHandles, *, period: float, timeout: float, joint_damping: float, adds_gravity: bool):
        super().__init__()
        plant, robot = handles.plant, handles.robot
        self._plant, self._robot = plant, robot
        n_act = len(plant.GetJointActuatorIndices(robot))
        self._B = self._actuation_matrix(plant, robot)
        self._effort = np.array([plant.get_joint_actuator(index).effort_limit() for index in plant.GetJointActuatorIndices(robot)])
        self._period, self._timeout, self._damping, self._adds_gravity = period, timeout, float(joint_damping), bool(adds_gravity)
        self._nq = plant.num_positions(robot)
        self._velocities = plant.GetVelocitiesFromArray(robot, np.arange(plant.num_velocities(), dtype=float)).astype(int)
        self._scratch = declare_scratch(self, "plant scratch", plant.CreateDefaultContext)
        self._torque = self.DeclareVectorInputPort("torque", n_act)
        self._utime = self.DeclareVectorInputPort("command_utime", 1)
        self._state = self.DeclareVectorInputPort("robot_state", 2 * self._nq)
        # [holding, last utime, time of the last fresh command, timeouts, time held]
        self._flags = self.DeclareDiscreteState(np.array([1.0, np.nan, 0.0, 0.0, 0.0]))
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self.DeclareVectorOutputPort("actuation", n_act, self._calc_actuation)
        self.DeclareAbstractOutputPort("summary", lambda: AbstractValue.Make({}), self._calc_summary, prerequisites_of_calc={self.all_state_ticket()})

    @staticmethod
    def _actuation_matrix(plant, robot) -> np.ndarray:
        """The robot's joint velocities x its actuators: 1 where an actuator drives a joint."""
        velocities = plant.GetVelocitiesFromArray(robot, np.arange(plant.num_velocities(), dtype=float)).astype(int)
        actuators = [plant.get_joint_actuator(index) for index in plant.GetJointActuatorIndices(robot)]
        B = np.zeros((len(velocities), len(actuators)))
        row = {int(v): i for i, v in enumerate(velocities)}
        for k, actuator in enumerate(actuators):
            B[row[actuator.joint().velocity_start()], k] = 1.0
        return B

    def _compensation(self, context: Context) -> np.ndarray:
        scratch = self._scratch(context)
        x = self._state.Eval(context)
        self._plant.SetPositions(scratch, self._robot, x[: self._nq])
        gravity = self._plant.GetVelocitiesFromArray(self._robot, self._plant.CalcGravityGeneralizedForces(scratch))
        return -self._B.T @ gravity, x[self._nq :]

    def _update(self, context: Context, discrete_state) -> None:
        flags = command_timeout_step(
            context.get_discrete_state(self._flags).get_value(), self._utime.Eval(context)[0], context.get_time(), self._timeout, self._period
        )
        discrete_state.get_mutable_vector(self._flags).SetFromVector(flags)

    def _calc_actuation(self, context: Context, output: BasicVector) -> None:
        holding = context.get_discrete_state(self._flags).get_value()[0]
        if not holding and not self._adds_gravity:  # the command as it came: no model evaluated per plant step
            output.SetFromVector(np.clip(self._torque.Eval(context), -self._effort, self._effort))
            return
        compensation, v = self._compensation(context)
        if holding:  # hold: brake (as a driver's stop does) and carry the arm
            M = self._plant.CalcMassMatrix(self._scratch(context))[np.ix_(self._velocities, self._velocities)]
            tau = compensation - self._B.T @ (M @ v) / BRAKE_TIME_S - self._damping * (self._B.T @ v)
        else:
            tau = self._torque.Eval(context) + compensation
        output.SetFromVector(np.clip(tau, -self._effort, self._effort))

    def _calc_summary(self, context: Context, output) -> None:
        flags = context.get_discrete_state(self._flags).get_value()
        output.set_value({"timeouts": int(flags[3]), "held_s": round(float(flags[4]), 6), "holding": bool(flags[0])})


def add_sim_driver(builder: DiagramBuilder, driver: TorqueLcm, lcm: DrakeLcm, handles: SceneHandles, *, joint_damping: float) -> DriverWatchdog:
    """The simulated driver: the plant of ``handles`` (in ``builder``) behind the driver's messages
    at its rate: the command in, through the watchdog, to the robot's actuation; the status out
    every ``driver.status_period_s``. Returns the watchdog."""
    plant, robot = handles.plant, handles.robot
    nq, n_act = robot_sizes(handles)
    command = builder.AddNamedSystem(
        "driver_command_subscriber",
        LcmSubscriberSystem.Make(channel=driver.command_channel, lcm_type=drake.lcmt_panda_command, lcm=lcm, use_cpp_serializer=True),
    )
    receiver = builder.AddNamedSystem("driver_command_receiver", PandaCommandReceiver(n_act, PandaControlMode.kTorque))
    builder.Connect(command.get_output_port(), receiver.GetInputPort("lcmt_panda_command"))
    builder.Connect(
        builder.AddNamedSystem("driver_no_position", ConstantVectorSource(np.zeros(n_act))).get_output_port(),
        receiver.GetInputPort("position_measured"),
    )
    utime = add_utime_watch(builder, "driver_command", driver.command_channel, drake.lcmt_panda_command, "num_joint_torque", lcm)
    watchdog = builder.AddNamedSystem(
        "driver_watchdog",
        DriverWatchdog(
            handles,
            period=driver.status_period_s,
            timeout=driver.command_timeout_s,
            joint_damping=joint_damping,
            adds_gravity=driver.driver_adds_gravity,
        ),
    )
    builder.Connect(receiver.GetOutputPort("torque"), watchdog.GetInputPort("torque"))
    builder.Connect(utime.get_output_port(), watchdog.GetInputPort("command_utime"))
    builder.Connect(plant.get_state_output_port(robot), watchdog.GetInputPort("robot_state"))
    builder.Connect(watchdog.GetOutputPort("actuation"), plant.get_actuation_input_port(robot))
    # The status: measured positions and velocities, the applied torques per joint, nothing external.
    split = builder.AddNamedSystem("driver_state_split", Demultiplexer([nq, nq]))
    builder.Connect(plant.get_state_output_port(robot), split.get_input_port())
    per_joint = builder.AddNamedSystem("driver_joint_torques", MatrixGain(DriverWatchdog._actuation_matrix(plant, robot)))
    builder.Connect(watchdog.GetOutputPort("actuation"), per_joint.get_input_port())
    zeros = builder.AddNamedSystem("driver_zeros", ConstantVectorSource(np.zeros(nq)))
    sources = {
        "position_commanded": split.get_output_port(0),
        "position_measured": split.get_output_port(0),
        "velocity_commanded": zeros.get_output_port(),
        "velocity_measured": split.get_output_port(1),
        "acceleration_commanded": zeros.get_output_port(),
        "torque_commanded": per_joint.get_output_port(),
        "torque_measured": per_joint.get_output_port(),
        "torque_external": zeros.get_output_port(),
    }
    add_status_publisher(builder, driver, lcm, drake.lcmt_panda_status, PandaStatusSender(nq), sources)
    return watchdog
