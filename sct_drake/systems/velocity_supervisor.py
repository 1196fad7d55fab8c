"""The supervisor of a joint-velocity arm (Kinova's ``lcmt_jaco_command``): the status judged as
the torque arm's supervisor judges it (``sct_drake.systems.supervisor``), the hold zero velocity.

Every period (at ``offset`` after the controller's update, so that the command it decides is the
one sent) it passes the controller's joint velocities within the limits: scaled as a whole into
every joint's velocity limit (the model's), into the TCP's speed limit (``max_tcp_speed`` at the
measured configuration) and, the change from the last command sent, into
``max_joint_acceleration * period``. On any fault of the status, or the e-stop, the command is
zero (the arm's own velocity loop stops it and holds it against gravity, as a Kinova's does).
``clipped`` counts the periods in which a limit changed the command.
"""

from __future__ import annotations

import numpy as np
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.framework import Context

from sct_drake.scene.plant import SceneHandles
from sct_drake.systems.supervisor import StatusJudge, SupervisorLimits

#: A limit changes the command when it scales it by more than this (rounding).
_ROUNDING = 1e-9


class VelocitySupervisor(StatusJudge):
    """Judges the driver's status every ``period`` and sends the controller's ``velocity`` (the
    arm's joints, the scenario's order) within the limits, or zero.

    Inputs: ``velocity``; ``robot_state``, ``status_utime``, ``estop``, ``estop_reset`` as
    :class:`~sct_drake.systems.supervisor.Supervisor` has them. Outputs: ``command`` (the arm's
    joint velocities to send, decided at each update and held), ``summary``, ``holding``.

    .. pydrake_system::

        name: VelocitySupervisor
        input_ports:
        - velocity
        - robot_state
        - status_utime
        - estop
        - estop_reset
        output_ports:
        - command
        - summary
        - holding
    """

    def __init__(self, control: SceneHandles, limits: SupervisorLimits, *, period: float, max_joint_acceleration: float, offset: float = 0.0):
        super().__init__()
        n = len(control.arm_velocity_indices)
        self._velocity = self.DeclareVectorInputPort("velocity", n)
        self._declare_judging(control, limits, period, offset)
        self.max_joint_acceleration = float(max_joint_acceleration)
        self.max_speeds = self._speed  # the model's velocity limits of the arm's joints
        self._sent = self.DeclareDiscreteState(n)  # the last command sent
        self._declare_outputs(n, command_state=self._sent)

    def limited(self, context: Context, v: np.ndarray, x: np.ndarray, v_last: np.ndarray) -> tuple[np.ndarray, bool]:
        """``(v within the limits at the measured state x, whether a limit changed it)``."""
        scale = 1.0
        ratio = float(np.max(np.abs(v) / self.max_speeds, initial=0.0))
        if ratio > 1.0:
            scale = 1.0 / ratio
        scratch = self._scratch(context)
        self._plant.SetPositions(scratch, x[: self._nq])
        J = self._plant.CalcJacobianTranslationalVelocity(
            scratch, JacobianWrtVariable.kV, self._frame, np.zeros(3), self._plant.world_frame(), self._plant.world_frame()
        )[:, self._arm_v]
        tcp = float(np.linalg.norm(J @ (scale * v)))
        if tcp > self.limits.max_tcp_speed:
            scale *= self.limits.max_tcp_speed / tcp
        command = scale * v
        change = command - v_last
        largest = float(np.max(np.abs(change), initial=0.0))
        step = self.max_joint_acceleration * self.period
        if largest > step:
            command = v_last + change * (step / largest)
        changed = scale < 1.0 - _ROUNDING or largest > step * (1.0 + _ROUNDING)
        return command, changed

    def _after_judging(self, context: Context, discrete_state, flags: np.ndarray, reason: int, trusted: bool) -> None:
        sent = discrete_state.get_mutable_vector(self._sent)
        if reason:  # the hold of a velocity arm: stand still
            sent.SetFromVector(np.zeros(len(self.max_speeds)))
            return
        v = self._velocity.Eval(context)
        if not np.all(np.isfinite(v)):
            sent.SetFromVector(np.zeros(len(self.max_speeds)))
            flags[5] += 1
            return
        command, changed = self.limited(context, v, self._state.Eval(context), context.get_discrete_state(self._sent).get_value())
        flags[5] += 1 if changed else 0
        sent.SetFromVector(command)
