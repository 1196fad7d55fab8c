"""The supervisor between the controller and an arm's driver: it holds the arm on any fault.

Every period it judges the status the driver sent: none yet, none fresh for ``stale_status_s``,
a non-finite value, a position beyond the joint limits, a joint or the tool centre point faster
than its limit, or the emergency stop. On any of them the command is the hold (gravity
compensation and joint damping at the last valid configuration, braking with the arm's mass matrix; the fingers go on with the hand's
controller, or keep their last torques when the status cannot be trusted, so that a held object
stays held) until the fault is gone; the e-stop latches until it is
released and reset. Otherwise the controller's torques pass, clipped to the actuators' effort
limits. ``driver_adds_gravity``: the driver adds gravity compensation itself (Franka), so the
command leaves it out. What it did is counted (``summary``: holds, clipped, estops,
stale_status_s, the reason in force). The judging is :class:`StatusJudge`'s, which the joint-velocity
arm's supervisor (``sct_drake.systems.velocity_supervisor``) shares.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, Context, LeafSystem

from sct_drake.scene.plant import SceneHandles
from sct_drake.systems.scratch import declare_scratch

#: Why the supervisor holds, by code (0: it does not).
REASONS = ("none", "no_status", "stale_status", "status_nonfinite", "status_out_of_range", "overspeed", "tcp_overspeed", "estop")
#: A joint (or the TCP) that went over its limit must slow below this fraction of it before the hold ends.
RELEASE_FRACTION = 0.5
#: A hold brakes the arm with the damping ``M(q) / BRAKE_TIME_S``: its speed decays with this time
#: constant (s), so a moving arm is still within about three of them (a stop of category 1).
BRAKE_TIME_S = 0.1


def brake_torques(plant, context, q: np.ndarray, v: np.ndarray, B: np.ndarray) -> np.ndarray:
    """The actuation ``-B^T M(q) v / BRAKE_TIME_S`` (``B``: the plant's actuation matrix) that brakes
    velocities ``v`` at ``q``; ``context`` is scratch."""
    plant.SetPositions(context, q)
    return -B.T @ (plant.CalcMassMatrix(context) @ v) / BRAKE_TIME_S


@dataclass(frozen=True)
class SupervisorLimits:
    """The supervisor's limits: ``stale_status_s`` (s), ``max_tcp_speed`` (m/s at the tool centre
    point), ``position_margin`` (rad or m beyond a joint limit before a status is out of range)."""

    stale_status_s: float
    max_tcp_speed: float = 0.25
    position_margin: float = 0.05


class StatusJudge(LeafSystem):
    """The supervisors' common part: every ``period`` it judges the driver's status (none yet, stale,
    non-finite, out of range, a joint or the TCP over its speed, the latched e-stop) and counts
    what it did. A subclass declares its command input first, then calls :meth:`_declare_judging`,
    and says in :meth:`_after_judging` what a period does with the reason found."""

    def _declare_judging(self, control: SceneHandles, limits: SupervisorLimits, period: float, offset: float = 0.0) -> None:
        plant = control.plant
        self._plant = plant
        self._frame = control.end_effector_frame
        self.limits = limits
        self.period = period
        self._nq, self._nv = plant.num_positions(), plant.num_velocities()
        self._lower, self._upper = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
        self._arm_v = np.asarray(control.arm_velocity_indices, dtype=int)
        self._speed = plant.GetVelocityUpperLimits()[self._arm_v]  # the arm's joints: the fingers' speed harms no one
        self._scratch = declare_scratch(self, "plant scratch", plant.CreateDefaultContext)
        self._state = self.DeclareVectorInputPort("robot_state", self._nq + self._nv)
        self._utime = self.DeclareVectorInputPort("status_utime", 1)
        self._estop = self.DeclareVectorInputPort("estop", 1)
        self._reset = self.DeclareVectorInputPort("estop_reset", 1)
        # [reason, last utime, time of the last fresh status, latched e-stop, holds, clipped, estops, stale time]
        self._flags = self.DeclareDiscreteState(np.array([1.0, np.nan, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]))
        self._valid_q = self.DeclareDiscreteState(plant.GetPositions(plant.CreateDefaultContext()))
        self.DeclarePeriodicDiscreteUpdateEvent(period, offset, self._update)

    def _declare_outputs(self, command_size: int, command_state: int | None = None) -> None:
        if command_state is None:
            self.DeclareVectorOutputPort("command", command_size, self._calc_command)
        else:  # the command decided at the update, held
            self.DeclareStateOutputPort("command", command_state)
        self.DeclareVectorOutputPort("holding", 1, lambda context, out: out.SetFromVector([self._flag(context, 0)]))
        self.DeclareAbstractOutputPort("summary", lambda: AbstractValue.Make({}), self._calc_summary, prerequisites_of_calc={self.all_state_ticket()})

    def set_start(self, context: Context, q: np.ndarray) -> None:
        """The configuration held until the first valid status (the driver's start)."""
        context.get_mutable_discrete_state(self._valid_q).SetFromVector(np.asarray(q, dtype=float))

    def _flag(self, context: Context, index: int) -> float:
        return float(context.get_discrete_state(self._flags).get_value()[index])

    def _problem(self, context: Context, t: float, x: np.ndarray, flags: np.ndarray) -> int:
        """The reason code of the status's fault (0: none); the freshness from ``flags``."""
        if math.isnan(flags[1]):
            return REASONS.index("no_status")
        if t - flags[2] > self.limits.stale_status_s + 1e-9:
            return REASONS.index("stale_status")
        if not np.all(np.isfinite(x)):
            return REASONS.index("status_nonfinite")
        q, v = x[: self._nq], x[self._nq :]
        margin = self.limits.position_margin
        if np.any(q < self._lower - margin) or np.any(q > self._upper + margin):
            return REASONS.index("status_out_of_range")
        holding = int(flags[0])
        joint_limit = self._speed * (RELEASE_FRACTION if holding == REASONS.index("overspeed") else 1.0)
        if np.any(np.abs(v[self._arm_v]) > joint_limit):
            return REASONS.index("overspeed")
        scratch = self._scratch(context)
        self._plant.SetPositionsAndVelocities(scratch, x)
        tcp = float(np.linalg.norm(self._frame.CalcSpatialVelocityInWorld(scratch).translational()))
        tcp_limit = self.limits.max_tcp_speed * (RELEASE_FRACTION if holding == REASONS.index("tcp_overspeed") else 1.0)
        return REASONS.index("tcp_overspeed") if tcp > tcp_limit else 0

    def _update(self, context: Context, discrete_state) -> None:
        t = context.get_time()
        flags = context.get_discrete_state(self._flags).get_value().copy()
        utime = float(self._utime.Eval(context)[0])
        if math.isfinite(utime) and utime != flags[1]:
            flags[1], flags[2] = utime, t  # a fresh status
        pressed, reset = self._estop.Eval(context)[0] > 0.5, self._reset.Eval(context)[0] > 0.5
        if pressed and not flags[3]:
            flags[3], flags[6] = 1.0, flags[6] + 1
        elif flags[3] and reset and not pressed:
            flags[3] = 0.0
        x = self._state.Eval(context)
        reason = REASONS.index("estop") if flags[3] else self._problem(context, t, x, flags)
        if reason in (REASONS.index("stale_status"), REASONS.index("no_status")):
            flags[7] += self.period
        if reason and not flags[0]:
            flags[4] += 1  # a hold begins
        flags[0] = reason
        trusted = reason in (0, REASONS.index("overspeed"), REASONS.index("tcp_overspeed"), REASONS.index("estop")) and np.all(np.isfinite(x))
        if trusted:
            discrete_state.get_mutable_vector(self._valid_q).SetFromVector(x[: self._nq])
        self._after_judging(context, discrete_state, flags, reason, trusted)
        discrete_state.get_mutable_vector(self._flags).SetFromVector(flags)

    def _after_judging(self, context: Context, discrete_state, flags: np.ndarray, reason: int, trusted: bool) -> None:
        """A subclass's part of the period (``flags[5]``: the periods it clipped); ``trusted``: the status is."""

    def _calc_command(self, context: Context, output: BasicVector) -> None:
        raise NotImplementedError

    def _calc_summary(self, context: Context, output) -> None:
        flags = context.get_discrete_state(self._flags).get_value()
        output.set_value(
            {
                "holds": int(flags[4]),
                "clipped": int(flags[5]),
                "estops": int(flags[6]),
                "stale_status_s": round(float(flags[7]), 6),
                "holding": REASONS[int(flags[0])],
            }
        )


class Supervisor(StatusJudge):
    """Judges the driver's status every ``period`` and passes the controller's ``actuation`` (the
    robot's actuator order) or the hold.

    Inputs: ``actuation``; ``robot_state`` (the robot's q, v as the status reports them);
    ``status_utime`` (1: the status message's timestamp; a new value is a fresh status, NaN: no
    status yet); ``estop`` (1: pressed above 0.5); ``estop_reset`` (1: above 0.5 releases a latched
    e-stop once ``estop`` is released). Outputs: ``command`` (the actuation to send), ``summary``
    (a dict), ``holding`` (1: the reason code in force).

    .. pydrake_system::

        name: Supervisor
        input_ports:
        - actuation
        - robot_state
        - status_utime
        - estop
        - estop_reset
        output_ports:
        - command
        - summary
        - holding
    """

    def __init__(self, control: SceneHandles, limits: SupervisorLimits, *, period: float, joint_damping: float, driver_adds_gravity: bool = False):
        super().__init__()
        plant = control.plant
        self._damping = float(joint_damping)
        self._adds_gravity = bool(driver_adds_gravity)
        self._B = plant.MakeActuationMatrix()  # nv x n_act, 0/1 for the robot's 1-DOF joints
        n_act = self._B.shape[1]
        self._effort = np.array([plant.get_joint_actuator(index).effort_limit() for index in plant.GetJointActuatorIndices()])
        hand_velocities = {j.velocity_start() for j in control.hand_joints}
        self._actuation = self.DeclareVectorInputPort("actuation", n_act)
        self._declare_judging(control, limits, period)
        self._finger = np.array([any(self._B[i, k] and i in hand_velocities for i in range(self._nv)) for k in range(n_act)], dtype=bool)
        self._fingers = self.DeclareDiscreteState(n_act)  # the last finger torques of a valid status
        self._declare_outputs(n_act)

    def _gravity(self, context: Context, q: np.ndarray) -> np.ndarray:
        """The actuation that compensates gravity at ``q`` (zero where the driver adds it)."""
        if self._adds_gravity:
            return np.zeros(self._B.shape[1])
        scratch = self._scratch(context)
        self._plant.SetPositions(scratch, q)
        return -self._B.T @ self._plant.CalcGravityGeneralizedForces(scratch)

    def _after_judging(self, context: Context, discrete_state, flags: np.ndarray, reason: int, trusted: bool) -> None:
        if trusted:
            actuation = self._actuation.Eval(context)
            if np.any((np.abs(actuation) > self._effort) & ~self._finger):
                flags[5] += 1  # the arm's torques clipped (a finger pressing at its limit is how a grasp holds)
            fingers = np.where(self._finger, np.clip(actuation, -self._effort, self._effort), 0.0)
            discrete_state.get_mutable_vector(self._fingers).SetFromVector(fingers)

    def _calc_command(self, context: Context, output: BasicVector) -> None:
        q = context.get_discrete_state(self._valid_q).get_value()
        reason = REASONS[int(self._flag(context, 0))]
        if reason != "none":  # hold: gravity and damping at the last valid q, the fingers as they were
            x = self._state.Eval(context)
            measured = reason not in ("no_status", "stale_status", "status_nonfinite") and np.all(np.isfinite(x))
            v = x[self._nq :] if measured else np.zeros(self._nv)  # no damping on a velocity it cannot trust
            hold = self._gravity(context, q) + brake_torques(self._plant, self._scratch(context), q, v, self._B) - self._damping * (self._B.T @ v)
            # The fingers go on with the hand's controller while the status is valid (a held object
            # stays held), else keep their last torques.
            fingers = (
                np.clip(self._actuation.Eval(context), -self._effort, self._effort)
                if measured
                else context.get_discrete_state(self._fingers).get_value()
            )
            hold = np.where(self._finger, fingers, hold)
            output.SetFromVector(np.clip(hold, -self._effort, self._effort))
            return
        command = np.clip(self._actuation.Eval(context), -self._effort, self._effort)
        if self._adds_gravity:
            x = self._state.Eval(context)
            scratch = self._scratch(context)
            self._plant.SetPositions(scratch, x[: self._nq])
            command = command + self._B.T @ self._plant.CalcGravityGeneralizedForces(scratch)  # the driver adds g(q)
        output.SetFromVector(command)
