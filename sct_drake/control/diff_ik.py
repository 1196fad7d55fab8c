"""Differential IK for a joint-velocity arm: the interpolated, constrained TCP pose tracked by a
damped least-squares step with joint position, velocity and acceleration limits.

One law, two users, as the impedance law has: the runtime ``DiffIkController``
(``sct_drake.systems.diff_ik``) and the planner's ``DiffIkRollout`` (``sct_drake.planning.rollout``)
both call :meth:`DiffIkLaw.velocities` with the same gains (the driver block's, ``!JacoLcm``). Per
period ``h``:

    V   = clip(K e),                            e = (rotation vector, position) of X_d X^-1
    v   = J^T (J J^T + l^2 I)^-1 V + N k_n (q_n - q),   N = I - J^T (J J^T + l^2 I)^-1 J

then, joint by joint, ``v`` kept inside the position limits (``(limit - q) / h`` and the speed from
which ``a_max`` stops the joint at the limit, ``sqrt(2 a_max d)``), scaled as a whole into the
velocity limits (``fraction`` of the model's: the direction of the TCP kept) and its change from the
last command scaled as a whole into ``a_max h``. ``J``: the TCP's spatial velocity Jacobian in the
world over the arm's joints; ``K``: ``tracking_gain``; the translational twist is capped at
``fraction * max_tcp_speed``.
"""

from __future__ import annotations

import numpy as np
from pydrake.math import RigidTransform
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.framework import Context

from sct_drake.geometry.so3 import rotation_vector_into
from sct_drake.scene.plant import SceneHandles

#: The damped least-squares step's damping (m, rad): near a singularity the step stays bounded.
DLS_DAMPING = 0.02
#: The law keeps every joint this far (rad or m) inside its position limits.
POSITION_MARGIN = 0.01


class DiffIkLaw:
    """The differential-IK law of one robot with one set of gains (module docstring).

    ``period`` (s), ``tracking_gain`` (1/s), ``null_space_gain`` (1/s), ``max_joint_acceleration``
    (rad/s^2), ``joint_speed_fraction`` (of each joint's velocity limit), ``max_tcp_speed`` (m/s)."""

    def __init__(
        self,
        control: SceneHandles,
        *,
        period: float,
        tracking_gain: float,
        null_space_gain: float,
        max_joint_acceleration: float,
        joint_speed_fraction: float,
        max_tcp_speed: float,
    ):
        plant = control.plant
        self.plant = plant
        self.period = float(period)
        self.tracking_gain = float(tracking_gain)
        self.null_space_gain = float(null_space_gain)
        self.max_joint_acceleration = float(max_joint_acceleration)
        self.max_linear_speed = float(joint_speed_fraction) * float(max_tcp_speed)
        self._frame = control.end_effector_frame
        self._world = plant.world_frame()
        self.arm_position_indices = np.asarray(control.arm_position_indices, dtype=int)
        self.arm_velocity_indices = np.asarray(control.arm_velocity_indices, dtype=int)
        self.lower, self.upper = control.arm_position_limits()
        #: The speeds the law commands at most (rad/s or m/s per arm joint).
        self.max_speeds = float(joint_speed_fraction) * plant.GetVelocityUpperLimits()[self.arm_velocity_indices]
        self._n = n = len(self.arm_velocity_indices)
        self._identity = np.eye(n)
        self._damping = DLS_DAMPING**2 * np.eye(6)
        self._error = np.empty(6)

    @classmethod
    def for_driver(cls, control: SceneHandles, driver) -> DiffIkLaw:
        """The law with a ``!JacoLcm`` driver's gains and limits, its status period and the
        scenario's TCP speed limit."""
        return cls(
            control,
            period=driver.status_period_s,
            tracking_gain=driver.tracking_gain,
            null_space_gain=driver.null_space_gain,
            max_joint_acceleration=driver.max_joint_acceleration,
            joint_speed_fraction=driver.joint_speed_fraction,
            max_tcp_speed=control.scenario.control.supervisor.max_tcp_speed,
        )

    @property
    def num_joints(self) -> int:
        return self._n

    def create_context(self) -> Context:
        return self.plant.CreateDefaultContext()

    def velocities(self, context: Context, q: np.ndarray, X_desired: RigidTransform, q_posture: np.ndarray, v_last: np.ndarray) -> np.ndarray:
        """The arm's joint velocities to command at the control plant's positions ``q`` toward
        ``X_desired`` (``q_posture``: the null space's target; ``v_last``: the last command). The
        context is left at ``q``."""
        plant = self.plant
        plant.SetPositions(context, q)
        X = self._frame.CalcPoseInWorld(context).GetAsMatrix4()
        T_desired = X_desired.GetAsMatrix4()
        error = self._error
        rotation_vector_into(error, T_desired[:3, :3], X[:3, :3])
        np.subtract(T_desired[:3, 3], X[:3, 3], out=error[3:])
        twist = self.tracking_gain * error
        linear = float(np.linalg.norm(twist[3:]))
        if linear > self.max_linear_speed:
            twist[3:] *= self.max_linear_speed / linear
        J = plant.CalcJacobianSpatialVelocity(context, JacobianWrtVariable.kV, self._frame, np.zeros(3), self._world, self._world)
        J = J[:, self.arm_velocity_indices]
        # eq. of the DLS step: J^T (J J^T + l^2 I)^-1 [V, J] gives the step and the projector at once.
        solved = J.T @ np.linalg.solve(J @ J.T + self._damping, np.column_stack((twist, J)))
        q_arm = q[self.arm_position_indices]
        v = solved[:, 0] + (self._identity - solved[:, 1:]) @ (self.null_space_gain * (q_posture - q_arm))
        return self.limited(v, q_arm, v_last)

    def limited(self, v: np.ndarray, q_arm: np.ndarray, v_last: np.ndarray) -> np.ndarray:
        """``v`` inside the position, velocity and acceleration limits (module docstring)."""
        h, a = self.period, self.max_joint_acceleration
        room_up = np.maximum(self.upper - POSITION_MARGIN - q_arm, 0.0)
        room_down = np.maximum(q_arm - self.lower - POSITION_MARGIN, 0.0)
        v = np.minimum(v, np.minimum(room_up / h, np.sqrt(2.0 * a * room_up)))
        v = np.maximum(v, -np.minimum(room_down / h, np.sqrt(2.0 * a * room_down)))
        ratio = float(np.max(np.abs(v) / self.max_speeds, initial=0.0))
        if ratio > 1.0:
            v = v / ratio
        change = v - v_last
        largest = float(np.max(np.abs(change), initial=0.0))
        if largest > a * h:
            v = v_last + change * (a * h / largest)
        return v


def speed_problem(v: np.ndarray, v_last: np.ndarray, max_speeds: np.ndarray, max_acceleration: float, period: float) -> str | None:
    """Why the command ``v`` after ``v_last`` breaks the limits (a speed above ``max_speeds`` or a
    change above ``max_acceleration * period``, with rounding), or None."""
    if np.any(np.abs(v) > max_speeds * (1 + 1e-9) + 1e-12):
        return "speed"
    if np.any(np.abs(v - v_last) > max_acceleration * period * (1 + 1e-9) + 1e-12):
        return "acceleration"
    return None
