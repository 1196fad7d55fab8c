"""The simulated Kinova driver: the plant behind ``lcmt_jaco_command`` / ``lcmt_jaco_status`` at the
driver's rate (100 Hz by default, ``status_period_s``), the arm tracking the commanded joint
velocities with a joint-velocity loop and gravity compensation of its own, the fingers their
commanded positions, and the command timeout a real driver has.

The velocity loop stands in for the arm's firmware: per joint a reference position integrated
from the commanded velocity (kept within :data:`REFERENCE_WINDOW_RAD` of the measured one, so that a
blocked joint winds nothing up), and the torque ``g(q) + M (k_v (v_ref - v) + k_p (q_ref - q))``
with ``k_p = k_v^2 / 4`` (critically damped), clipped to the effort limits. No fresh command for
``command_timeout_s``: the velocity is zero, the reference frozen (the arm stops and holds where it
is) and the fingers keep their last commanded positions (a held object stays held).
"""

from __future__ import annotations

import drake
import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, Context, DiagramBuilder, LeafSystem
from pydrake.systems.lcm import LcmSubscriberSystem

from sct_drake.control.gains import finger_gains_for
from sct_drake.scene.drivers import JacoLcm
from sct_drake.scene.plant import SceneHandles, make_control_plant
from sct_drake.station.lcm_driver import DriverWatchdog, add_status_publisher, command_timeout_step
from sct_drake.station.lcm_jaco import JacoCommandReceiver, JacoStatusSender, robot_split
from sct_drake.systems.scratch import declare_scratch

#: The arm's velocity loop's bandwidth (1/s): it follows a step of commanded velocity within ~0.1 s.
VELOCITY_LOOP_GAIN = 40.0
#: How far (rad) the loop's reference position may lead the measured one.
REFERENCE_WINDOW_RAD = 0.05


class JacoDriverLoop(LeafSystem):
    """The simulated driver's joint-velocity loop, finger position loop and command timeout.

    Inputs: ``joint_velocity`` (the arm's), ``finger_position``, ``command_utime`` (a new value is
    a fresh command; NaN: none yet), ``robot_state`` (the robot's q, v in its own order). Output:
    ``actuation`` (the robot's actuator order), ``summary`` ({timeouts, held_s, holding}). The
    reference and the timeout advance every ``period``.

    .. pydrake_system::

        name: JacoDriverLoop
        input_ports:
        - joint_velocity
        - finger_position
        - command_utime
        - robot_state
        output_ports:
        - actuation
        - summary
    """

    def __init__(self, handles: SceneHandles, *, period: float, timeout: float, gain: float = VELOCITY_LOOP_GAIN):
        super().__init__()
        plant, robot = handles.plant, handles.robot
        self._plant, self._robot = plant, robot
        self._arm, self._fingers = robot_split(handles)
        self._n = len(self._arm) + len(self._fingers)
        self._period, self._timeout = float(period), float(timeout)
        self._kv, self._kp = float(gain), float(gain) ** 2 / 4.0
        self._B = DriverWatchdog._actuation_matrix(plant, robot)  # robot joints x actuators
        self._effort = np.array([plant.get_joint_actuator(index).effort_limit() for index in plant.GetJointActuatorIndices(robot)])
        self._velocities = plant.GetVelocitiesFromArray(robot, np.arange(plant.num_velocities(), dtype=float)).astype(int)
        gains = finger_gains_for(make_control_plant(handles.scenario), handles.scenario.control.hand)
        self._finger_kp, self._finger_kd = np.asarray(gains.stiffness, dtype=float), np.asarray(gains.damping, dtype=float)
        self._squeeze = np.array(handles.scenario.robot.hand_squeeze, dtype=float)
        self._scratch = declare_scratch(self, "plant scratch", plant.CreateDefaultContext)
        n_arm, n_fingers = len(self._arm), len(self._fingers)
        self._velocity = self.DeclareVectorInputPort("joint_velocity", n_arm)
        self._finger = self.DeclareVectorInputPort("finger_position", n_fingers)
        self._utime = self.DeclareVectorInputPort("command_utime", 1)
        self._state = self.DeclareVectorInputPort("robot_state", 2 * self._n)
        # [holding, last utime, time of the last fresh command, timeouts, time held]
        self._flags = self.DeclareDiscreteState(np.array([1.0, np.nan, 0.0, 0.0, 0.0]))
        self._reference = self.DeclareDiscreteState(np.full(n_arm, np.nan))  # the arm's reference q (NaN: take the measured)
        self._finger_target = self.DeclareDiscreteState(np.full(n_fingers, np.nan))  # NaN: none commanded yet
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self.DeclareVectorOutputPort("actuation", len(self._effort), self._calc_actuation)
        self.DeclareAbstractOutputPort("summary", lambda: AbstractValue.Make({}), self._calc_summary, prerequisites_of_calc={self.all_state_ticket()})

    def _commanded_velocity(self, context: Context) -> np.ndarray:
        holding = context.get_discrete_state(self._flags).get_value()[0]
        v = self._velocity.Eval(context)
        return np.zeros(len(self._arm)) if holding or not np.all(np.isfinite(v)) else v

    def _update(self, context: Context, discrete_state) -> None:
        t = context.get_time()
        flags = command_timeout_step(
            context.get_discrete_state(self._flags).get_value(), self._utime.Eval(context)[0], t, self._timeout, self._period
        )
        discrete_state.get_mutable_vector(self._flags).SetFromVector(flags)
        stale = bool(flags[0])
        q = self._state.Eval(context)[: self._n]
        reference = context.get_discrete_state(self._reference).get_value()
        reference = np.where(np.isfinite(reference), reference, q[self._arm])
        v = np.zeros(len(self._arm)) if stale else self._velocity.Eval(context)
        v = np.where(np.isfinite(v), v, 0.0)
        reference = q[self._arm] + np.clip(reference + self._period * v - q[self._arm], -REFERENCE_WINDOW_RAD, REFERENCE_WINDOW_RAD)
        discrete_state.get_mutable_vector(self._reference).SetFromVector(reference)
        fingers = self._finger.Eval(context)
        if not stale and np.all(np.isfinite(fingers)):
            discrete_state.get_mutable_vector(self._finger_target).SetFromVector(fingers)

    def _calc_actuation(self, context: Context, output: BasicVector) -> None:
        x = self._state.Eval(context)
        q, v = x[: self._n], x[self._n :]
        scratch = self._scratch(context)
        plant, robot = self._plant, self._robot
        plant.SetPositions(scratch, robot, q)
        gravity = -plant.GetVelocitiesFromArray(robot, plant.CalcGravityGeneralizedForces(scratch))
        M = plant.CalcMassMatrix(scratch)[np.ix_(self._velocities, self._velocities)]
        arm = self._arm
        reference = context.get_discrete_state(self._reference).get_value()
        reference = np.where(np.isfinite(reference), reference, q[arm])
        acceleration = np.zeros(self._n)
        acceleration[arm] = self._kv * (self._commanded_velocity(context) - v[arm]) + self._kp * (reference - q[arm])
        tau = gravity + M @ acceleration
        fingers = self._fingers
        target = context.get_discrete_state(self._finger_target).get_value()
        target = np.where(np.isfinite(target), target, q[fingers])
        pd = self._finger_kp * (target - q[fingers]) - self._finger_kd * v[fingers]
        tau[fingers] = gravity[fingers] + np.clip(pd, -self._squeeze, self._squeeze)
        output.SetFromVector(np.clip(self._B.T @ tau, -self._effort, self._effort))

    def _calc_summary(self, context: Context, output) -> None:
        flags = context.get_discrete_state(self._flags).get_value()
        output.set_value({"timeouts": int(flags[3]), "held_s": round(float(flags[4]), 6), "holding": bool(flags[0])})


def add_jaco_sim_driver(builder: DiagramBuilder, driver: JacoLcm, lcm, handles: SceneHandles) -> JacoDriverLoop:
    """The simulated Kinova driver: the plant of ``handles`` (in ``builder``) behind the driver's
    messages: the command in, through :class:`JacoDriverLoop`, to the robot's actuation; the status
    out every ``driver.status_period_s``. Returns the loop (named ``driver_watchdog``)."""
    plant, robot = handles.plant, handles.robot
    arm, fingers = robot_split(handles)
    command = builder.AddNamedSystem(
        "driver_command_subscriber", LcmSubscriberSystem.Make(channel=driver.command_channel, lcm_type=drake.lcmt_jaco_command, lcm=lcm)
    )
    receiver = builder.AddNamedSystem("driver_command_receiver", JacoCommandReceiver(len(arm), len(fingers)))
    builder.Connect(command.get_output_port(), receiver.get_input_port())
    loop = builder.AddNamedSystem("driver_watchdog", JacoDriverLoop(handles, period=driver.status_period_s, timeout=driver.command_timeout_s))
    for name in ("joint_velocity", "finger_position"):
        builder.Connect(receiver.GetOutputPort(name), loop.GetInputPort(name))
    builder.Connect(receiver.GetOutputPort("utime"), loop.GetInputPort("command_utime"))
    builder.Connect(plant.get_state_output_port(robot), loop.GetInputPort("robot_state"))
    builder.Connect(loop.GetOutputPort("actuation"), plant.get_actuation_input_port(robot))
    sources = {"robot_state": plant.get_state_output_port(robot), "actuation": loop.GetOutputPort("actuation")}
    add_status_publisher(builder, driver, lcm, drake.lcmt_jaco_status, JacoStatusSender(handles), sources, use_cpp_serializer=False)
    return loop
